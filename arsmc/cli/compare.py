"""``arsmc compare``: one task under several controllers (or several scenarios), overlaid."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..compare import Comparison, plan_comparison, run_comparison
from ..plots import plot_comparison
from ..reproduction.claims import PAPER_BOUND
from ..tables import metrics_table
from .common import add_common_options, output_folder, progress_bar, write_text


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "compare",
        help="run one scenario under several controllers (or several scenarios), overlaid",
        description=(
            "Run each SCENARIO under each controller of --controllers (or, without it, each "
            "SCENARIO as written), then write DIR/metrics.csv, DIR/metrics.md and overlaid "
            "plots in the layout of the paper's figures 2-4. Unless simulator.dt is set, "
            "a stiff law gets a smaller step: the compared method 1e-4 s "
            "(docs/decisions.md §12), a sliding law whose K_p is large against the arm's "
            "inertia 1.4 / max |eig((M + K_D)^-1 K_p)|; the output says so. A run that "
            "diverges is a row saying so."
        ),
    )
    parser.add_argument(
        "scenarios",
        nargs="*",
        metavar="SCENARIO",
        help="scenario TOML files (default: the paper's case a)",
    )
    parser.add_argument(
        "--controllers",
        default=None,
        metavar="NAMES",
        help="comma-separated controller names, e.g. arsmc,compared,slotine-li "
        "(default: arsmc,compared with one scenario, each scenario's own with several)",
    )
    add_common_options(parser, out_help="output folder (default: out/compare_<scenario names>)")
    parser.add_argument(
        "--save-results",
        action="store_true",
        help="also write each run as DIR/<run>.npz (for arsmc show)",
    )
    parser.set_defaults(func=run)


def _default_out(scenarios: list[str]) -> Path:
    if not scenarios:
        return Path("out") / "compare_paper_case_a"
    return Path("out") / ("compare_" + "_".join(Path(s).stem for s in scenarios[:3]))


def _bounds(comparison: Comparison) -> tuple[float, ...] | None:
    """The paper's bound on the zoomed view when every run is the paper's task."""
    for run in comparison.runs:
        scenario = run.scenario
        if scenario["robot"].get("source") != "kelly_2dof":
            return None
        if scenario["reference"].get("kind") != "paper":
            return None
    return PAPER_BOUND


def _file_name(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label) + ".npz"


def run(args: argparse.Namespace) -> int:
    scenarios = list(args.scenarios)
    controllers = args.controllers
    if controllers is None and len(scenarios) <= 1:
        controllers = "arsmc,compared"
    plan = plan_comparison(scenarios or [None], controllers, args.overrides)
    out = output_folder(args.out or _default_out(scenarios))
    if not args.quiet:
        for run_ in plan:
            if run_.note:
                print(run_.note)
    comparison = run_comparison(plan, lambda r: progress_bar(r.label, args.quiet))
    labelled = list(comparison.labelled().items())
    table = metrics_table(labelled, comparison.runtimes)
    written = []
    if args.plots:
        written += plot_comparison(comparison.labelled(), out, bounds=_bounds(comparison))
    if args.save_results:
        written += [result.save(out / _file_name(label)) for label, result in labelled]
    written.append(write_text(out / "metrics.csv", table.to_csv()))
    written.append(write_text(out / "metrics.md", _markdown(comparison, table.to_markdown())))
    if not args.quiet:
        print(table.to_text())
        for label in comparison.diverged:
            print(f"{label}: {comparison.labelled()[label].message}")
        print(f"wrote {len(written)} files into {out}: {', '.join(p.name for p in written)}")
    return 0


def _markdown(comparison: Comparison, table: str) -> str:
    lines = ["# Comparison", "", "| run | controller | scenario | step |", "|---|---|---|---|"]
    for run in comparison.runs:
        simulator = run.scenario["simulator"]
        step = f"dt = {simulator['dt']:g} s" + (f" ({run.note})" if run.note else "")
        lines.append(
            f"| {run.label} | {run.controller} | {run.source or 'paper case a'} | {step} |"
        )
    return "\n".join(lines) + "\n\nMetrics, one row per joint:\n\n" + table
