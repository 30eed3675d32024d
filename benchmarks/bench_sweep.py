"""Throughput of a sweep: batched lock-step runs against single runs, and worker scaling.

The study is the paper's arm, case (a) (the default base scenario), over a grid of
initial positions q(0) with a shorter duration than the shipped domain-of-attraction
study (``--duration``, default 2 s; the cost per simulated second is the same). In one
run of this script it measures, in runs per second of wall time:

* ``single``: runs with batch = 1, one after another, in this process (one core);
* ``batched``: the same study with batch = ``--batch`` (64), in this process;
* ``local 1``, ``local 2``: batched on 1 and 2 local worker processes;
* ``local 2, batch 1``: single runs on the same 2 workers (the fair comparison for
  ``local 2``);
* ``dask 1``, ``dask 2``: batched on a Dask LocalCluster of 1 and 2 workers (skipped
  if dask is not installed).

Executors are started (and their workers warmed up on a small sweep) before the
timing, so the numbers are steady-state throughput. The target: ``batched`` at least
5x ``single``. Then a cProfile of one batch shows where the time goes. The machine's
load average is printed: other processes on the same cores make every number noisy,
so each figure is the best of ``--repeat`` timings, and the in-process ones are also
given per second of this process's CPU time, which other processes do not change::

    python benchmarks/bench_sweep.py
    python benchmarks/bench_sweep.py --runs 256 --duration 5 --repeat 3
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import tempfile
import time
from pathlib import Path

from arsmc.sweep import InlineExecutor, LocalExecutor, execute_batch, parse_study, run_sweep
from arsmc.sweep.runs import expand, make_batches

TARGET = 5.0


def _study(runs: int, duration: float):
    side = max(2, round(runs**0.5))
    grid = {"start": -3.0, "stop": 3.0, "num": side}
    data = {
        "study": {"name": "bench"},
        "scenario": {"simulator": {"duration": duration}},
        "axis": [
            {"vary": "q0", "joint": 1, **grid},
            {"vary": "q0", "joint": 2, **grid},
        ],
    }
    return parse_study(data)


def _throughput(study, executor, batch: int, limit: int, repeat: int) -> tuple[float, float]:
    """Best runs per second of wall time, and per second of this process's CPU time."""
    wall, cpu = 0.0, 0.0
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as folder:
            started = time.process_time()
            report = run_sweep(
                study, folder, executor=executor, batch=batch, limit=limit, plots=False
            )
            used = time.process_time() - started
        wall = max(wall, report.throughput)
        cpu = max(cpu, report.ran / used if used > 0 else 0.0)
    return wall, cpu


def _warm(study, executor) -> None:
    with tempfile.TemporaryDirectory() as folder:
        run_sweep(
            study,
            folder,
            executor=executor,
            batch=1,
            limit=4 * max(1, _workers(executor)),
            plots=False,
        )


def _workers(executor) -> int:
    return getattr(executor, "workers", 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=128, help="runs of the batched timings")
    parser.add_argument("--single", type=int, default=16, help="runs of the single-run timings")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--batch", type=int, default=64, help="runs per batch")
    parser.add_argument("--repeat", type=int, default=2, help="timings per figure; best kept")
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask timings")
    args = parser.parse_args(argv)

    study = _study(args.runs, args.duration)
    warm = _study(16, 0.05)
    print(
        f"paper arm, case (a), {args.duration:g} s per run, dt = "
        f"{study.scenario['simulator']['dt']:g} s; {os.cpu_count()} cores; "
        f"load average {os.getloadavg()[0]:.2f} at start"
    )
    results: dict[str, float] = {}
    cpu: dict[str, float] = {}

    inline = InlineExecutor()
    _warm(warm, inline)
    results["single"], cpu["single"] = _throughput(study, inline, 1, args.single, args.repeat)
    results["batched"], cpu["batched"] = _throughput(
        study, inline, args.batch, args.runs, args.repeat
    )
    for workers in (1, 2):
        with LocalExecutor(workers) as local:
            _warm(warm, local)
            results[f"local {workers}"], _ = _throughput(
                study, local, args.batch, args.runs, args.repeat
            )
            if workers == 2:
                results["local 2, batch 1"], _ = _throughput(
                    study, local, 1, args.single * workers, args.repeat
                )
    if not args.no_dask:
        try:
            from arsmc.sweep import DaskExecutor

            for workers in (1, 2):
                with DaskExecutor(workers) as dask:
                    _warm(warm, dask)
                    results[f"dask {workers}"], _ = _throughput(
                        study, dask, args.batch, args.runs, args.repeat
                    )
        except Exception as exc:  # dask missing or failing: report, keep the rest
            print(f"dask skipped: {exc}")

    print(f"\n{'configuration':<20}{'runs/s':>10}{'sim s / s':>11}{'runs/CPU s':>12}")
    for name, value in results.items():
        own = f"{cpu[name]:>12.2f}" if name in cpu else f"{'':>12}"
        print(f"{name:<20}{value:>10.2f}{value * args.duration:>11.2f}{own}")
    ratio = results["batched"] / results["single"]
    print(
        f"\nbatched (B = {args.batch}) / single, one core: {ratio:.2f}x in wall time, "
        f"{cpu['batched'] / cpu['single']:.2f}x in CPU time "
        f"(target {TARGET:g}x: {'met' if ratio >= TARGET else 'not met'})"
    )
    if "local 2, batch 1" in results:
        print(
            f"local 2 workers, batched / single: "
            f"{results['local 2'] / results['local 2, batch 1']:.2f}x"
        )
    print(f"local scaling 1 -> 2 workers: {results['local 2'] / results['local 1']:.2f}x")
    if "dask 2" in results:
        print(f"dask scaling 1 -> 2 workers: {results['dask 2'] / results['dask 1']:.2f}x")
        print(f"dask 2 / local 2: {results['dask 2'] / results['local 2']:.2f}")

    batch = make_batches(study, expand(study, args.batch), args.batch)[0]
    profile = cProfile.Profile()
    started = time.perf_counter()
    profile.runcall(execute_batch, study, batch)
    print(
        f"\ncProfile of one batch of {len(batch.runs)} runs "
        f"({time.perf_counter() - started:.2f} s under the profiler), by own time:"
    )
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats("tottime").print_stats(12)
    lines = text.getvalue().splitlines()
    start = next(i for i, line in enumerate(lines) if "ncalls" in line)
    root = str(Path(__file__).resolve().parents[1]) + os.sep
    print("\n".join(line.replace(root, "") for line in lines[start:] if line.strip()))
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
