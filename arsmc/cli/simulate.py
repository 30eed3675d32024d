"""``arsmc simulate``: one run of a scenario, saved with its metrics and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..experiment import simulate
from ..plots import plot_result
from ..scenario import load_scenario
from .common import (
    add_common_options,
    describe,
    format_metrics,
    output_folder,
    progress_bar,
    write_json,
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "simulate",
        help="run a scenario (default: the paper's case (a), worst condition)",
        description=(
            "Run one scenario and write DIR/result.npz, DIR/metrics.json and PNG plots "
            "(tracking errors, sliding variables, torques against their limits, phase "
            "portraits, end effector, θ̂ and F_est against the true perturbation)."
        ),
    )
    parser.add_argument(
        "scenario", nargs="?", help="scenario TOML file (default: the paper's case a)"
    )
    add_common_options(parser, out_help="output folder (default: out/<scenario name>)")
    parser.add_argument(
        "--view",
        action="store_true",
        help="after the run, animate it in a live local meshcat viewer until Ctrl-C",
    )
    parser.add_argument(
        "--html",
        type=Path,
        metavar="FILE",
        help="after the run, write a standalone HTML animation that opens offline",
    )
    parser.add_argument(
        "--port", type=int, help="web port of the live viewer (default: the first free from 7000)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = args.out or Path("out") / (Path(args.scenario).stem if args.scenario else "paper_case_a")
    scenario = load_scenario(args.scenario, args.overrides)  # bad input fails before any file
    output_folder(out)
    with progress_bar("simulate", args.quiet) as bar:
        result = simulate(scenario, progress=bar, raise_on_divergence=False)
    status = 1 if result.status == "diverged" else 0
    result.save(out / "result.npz")
    write_json(out / "metrics.json", result.metrics)
    plots = plot_result(result, out) if args.plots else []
    if not args.quiet:
        print(describe(result))
        if args.scenario is None and not args.overrides:
            print(
                "the paper's case (a): eq. (21) disturbance plus Coulomb 50 / 30 N m; "
                "lambda_min = 1 is the value that reproduces the published bound "
                "|e1| <= 0.06, |e2| <= 0.03 rad (docs/decisions.md §2)"
            )
        print(format_metrics(result))
        written = ", ".join(p.name for p in plots)
        print(
            f"wrote {out / 'result.npz'}, {out / 'metrics.json'}"
            + (f" and plots {written}" if plots else "")
        )
    if status:
        print(f"arsmc simulate: {result.message}; partial result saved in {out}", file=sys.stderr)
    if args.view or args.html is not None:
        from .view import present

        shown = present(result, html=args.html, serve=args.view, port=args.port)
        status = status or shown
    return status
