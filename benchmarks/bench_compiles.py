"""What Numba compiles while a selection of the tests runs: each kernel, its signatures
and the CPU seconds they cost, with an empty kernel cache.

    python benchmarks/bench_compiles.py tests/sim tests/control -m "not slow"
    python benchmarks/bench_compiles.py --cache DIR tests/sim   # the cache kept in DIR

The arguments after the options are pytest's; the tests run in this process (no
``-n``), with ``NUMBA_CACHE_DIR`` pointed at a new temporary folder (removed after),
so every kernel the selection needs is compiled once, as a fresh install's first runs
compile what its wheel does not carry. Only the outermost compiles are counted (a
kernel that compiles the kernels it calls is charged for them), so the column adds up
to the compiling's share of the run's CPU.

A kernel with more than one signature compiles again for each: that is where the time
of a suite goes when callers hand a kernel arrays that differ in a flag (read-only,
layout), and what docs/install.md's "Tests and CI" reports.
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import sys
import tempfile
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", help="Numba's cache folder (default: a new temporary one)")
    parser.add_argument("--top", type=int, default=25, help="kernels listed [25]")
    options, pytest_args = parser.parse_known_args()
    folder = options.cache or tempfile.mkdtemp(prefix="arsmc-numba-cache-")
    os.environ["NUMBA_CACHE_DIR"] = folder  # before Numba is imported

    import pytest
    from numba.core import event

    active: list[float] = []
    seconds: collections.Counter[str] = collections.Counter()
    signatures: dict[str, set[str]] = collections.defaultdict(set)

    class Compiles(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            active.append(time.process_time())

        def on_end(self, ev: event.Event) -> None:
            start = active.pop()
            if active:  # inside an outer compile: charged to it
                return
            dispatcher = ev.data["dispatcher"]
            name = f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}"
            seconds[name] += time.process_time() - start
            signatures[name].add(str(ev.data["args"]))

    event.register("numba:compile", Compiles())
    begun = time.process_time()
    status = pytest.main(["-q", "-p", "no:cacheprovider", *pytest_args])
    total = time.process_time() - begun

    compiled = sum(seconds.values())
    if options.cache:
        print(f"\ncache kept in {folder}")
    else:
        shutil.rmtree(folder, ignore_errors=True)
    print(f"CPU: {total:.1f} s in all, {compiled:.1f} s of it compiling")
    print(f"{'CPU s':>8} {'signatures':>10}  kernel")
    for name, spent in seconds.most_common(options.top):
        print(f"{spent:8.2f} {len(signatures[name]):10d}  {name}")
    return int(status)


if __name__ == "__main__":
    sys.exit(main())
