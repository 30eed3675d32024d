"""``arsmc sweep``: run a study (a grid or random samples of a scenario) into a folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .common import (
    add_common_options,
    add_executor_options,
    add_overrides,
    at_least,
    output_folder,
    path_argument,
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "sweep",
        help="run a study: many runs over a grid or random samples, resumable",
        description=(
            "Run the runs of STUDY.toml that DIR does not hold yet and write DIR/runs.csv, "
            "summary.json, basin.png and histograms.png. Running again into the same DIR "
            "resumes; a DIR made by another study is refused. See docs/sweeps.md."
        ),
    )
    parser.add_argument("study", type=path_argument, help="study TOML file")
    add_overrides(
        parser,
        "override a base-scenario key (SECTION.KEY=VALUE), a study key (study.KEY=VALUE) "
        "or an axis key (axis.N.KEY=VALUE, N from 1); repeatable; changes the study's hash",
    )
    parser.add_argument(
        "--limit",
        type=at_least(0),
        default=None,
        metavar="N",
        help="run the first N runs of the study only",
    )
    add_executor_options(parser)
    parser.add_argument(
        "--batch",
        type=at_least(1),
        default=None,
        metavar="B",
        help="runs per batch at most (default: the study's, else 64)",
    )
    parser.add_argument(
        "--retry-errors", action="store_true", help="run again the runs stored as 'error'"
    )
    add_common_options(parser, out_help="sweep folder (default: out/<study name>)", overrides=False)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..study.sweep import load_study, run_sweep
    from ..study.sweep.executors import check_executor

    check_executor(args.executor, args.scheduler, args.workers)  # before the study is built
    study = load_study(args.study, args.overrides)
    out = output_folder(args.out or Path("out") / study.name)
    started = time.perf_counter()

    def progress(done: int, total: int, batch_id: str, counts: dict[str, int]) -> None:
        rate = done / max(time.perf_counter() - started, 1e-9)
        tally = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
        print(f"[{done}/{total}] batch {batch_id}: {tally} ({rate:.2f} runs/s)", flush=True)

    if not args.quiet:
        print(f"study {study.name}: {study.size} runs, hash {study.hash[:12]}, into {out}")
    report = run_sweep(
        study,
        out,
        executor=args.executor,
        workers=args.workers,
        scheduler=args.scheduler,
        batch=args.batch,
        limit=args.limit,
        retry_errors=args.retry_errors,
        plots=args.plots,
        progress=None if args.quiet else progress,
    )
    if args.quiet:
        return 0
    counts = report.summary["counts"]
    finished = report.summary["runs_finished"]
    if report.ran:
        print(
            f"ran {report.ran} runs in {report.batches} batches on {report.executor} "
            f"in {report.elapsed:.1f} s ({report.throughput:.2f} runs/s); "
            f"{report.skipped} already stored"
        )
    else:
        print(f"nothing to run: the {report.skipped} runs asked for are stored already")
    print(
        f"{finished} of {report.runs_in_study} runs stored: "
        + ", ".join(f"{n} {s}" for s, n in counts.items())
        + f"; converged = tail max|e| < {report.summary['converged_below']} rad"
    )
    if finished:
        print(f"fraction converged: {counts['converged'] / finished:.3f}")
    if counts.get("error"):
        print(
            f"{counts['error']} runs failed with an error (see the reason column); "
            "--retry-errors runs them again",
            file=sys.stderr,
        )
    print("wrote " + ", ".join(str(p) for p in report.files.values()))
    return 0
