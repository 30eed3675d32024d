"""Compile the kernels of the first runs ahead of them: ``python -m arsmc.cli.warmup``.

arsmc's kernels are Numba functions cached on disk beside their modules
(``cache=True``): the first run that needs a kernel compiles it (most of the first
``arsmc simulate``: about 12 s of CPU), every later run loads it (a few ms). Numba
checks a cached kernel against a hash of its module's source, its Numba version and the
processor it was compiled for, so a cache made for this package on this machine is valid
wherever the same files are installed on it.

``pip install`` runs this module on the package it has just built (setup.py), so the
wheel carries the compiled kernels of the README's first command and of the sampled
loop: the first run after an install loads them instead of compiling. Each of
:data:`RUNS` is one process (``python -m arsmc.cli.warmup N`` runs the N-th alone), and
setup.py runs them side by side: the two loops compile on two cores in the time of
the longer. Where the kernels cannot serve (another Numba or processor, a read-only
install folder), Numba compiles as before; nothing else depends on them.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Sequence

__all__ = ["RUNS", "main", "warm"]

RUNS: tuple[tuple[str, ...], ...] = (
    # The README's first command, the paper's case (a), as `arsmc simulate` runs it
    # (continuous RK4 on the compiled loop, metrics, result file), a short stretch.
    ("simulate", "--no-plots", "--quiet", "--set", "simulator.duration=0.05"),
    # The sampled loop and the digital controller's period (a robot's loop, every
    # sampled run): the paper's arm under computed torque, since its own gains cannot
    # run at 1 kHz (docs/decisions.md §4). Every law, arm, batch and [sensors] setting
    # hands the sampled loop the same Numba types (tests/sim/test_sampled_loop.py), so
    # this one compile serves them all.
    (
        "simulate",
        "--no-plots",
        "--quiet",
        "--set",
        "simulator.mode=sampled",
        "--set",
        "controller.name=computed-torque",
        "--set",
        "simulator.duration=0.05",
    ),
)
"""Command lines of ``arsmc`` whose kernels are compiled (each with its own ``--out``)."""


def warm(runs: Sequence[Sequence[str]] = RUNS) -> list[tuple[str, int, float]]:
    """Run each command line in this process, so its kernels are compiled and cached.

    Returns:
        Per run: its command, its exit status and the seconds it took [s].
    """
    from . import main as cli

    done = []
    with tempfile.TemporaryDirectory(prefix="arsmc-warmup-") as folder:
        for index, args in enumerate(runs):
            start = time.perf_counter()
            status = cli([*args, "--out", f"{folder}/{index}"])
            done.append((f"arsmc {' '.join(args)}", status, time.perf_counter() - start))
    return done


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m arsmc.cli.warmup [N ...]``: compile the kernels of :data:`RUNS` (or of
    its N-th runs only) by :func:`warm` and print each command's status and time."""
    chosen = sys.argv[1:] if argv is None else argv
    try:
        runs = [RUNS[int(i)] for i in chosen] if chosen else list(RUNS)
    except (ValueError, IndexError):
        print(f"arsmc warmup: runs are numbered 0 to {len(RUNS) - 1}, got {' '.join(chosen)}")
        return 2
    done = warm(runs)
    for command, status, seconds in done:
        print(f"arsmc warmup: {command}: status {status}, {seconds:.1f} s")
    return 0 if all(status == 0 for _, status, _ in done) else 1


if __name__ == "__main__":
    sys.exit(main())
