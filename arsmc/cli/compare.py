"""``arsmc compare``: one task under several controllers (or several scenarios), overlaid."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from .common import (
    add_common_options,
    add_executor_options,
    at_least,
    output_folder,
    progress_bar,
    staged_output,
    write_text,
)

if TYPE_CHECKING:
    from ..study.compare import Comparison


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "compare",
        help="run one scenario under several controllers (or several scenarios), overlaid",
        describe=_description,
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
    parser.add_argument(
        "--gains",
        choices=("matched", "defaults", "tuned"),
        default="matched",
        help="matched: the same error dynamics for every law (default); defaults: each "
        "law's own default gains; tuned: each law's best of --budget trials of the same "
        "search on the scenario",
    )
    parser.add_argument(
        "--budget",
        type=at_least(1),
        default=20,
        metavar="N",
        help="trials per law of --gains tuned, the matched one included (default 20)",
    )
    parser.add_argument(
        "--seed",
        type=at_least(0),
        default=0,
        metavar="S",
        help="seed of the --gains tuned search (default 0)",
    )
    add_executor_options(
        parser, "where --gains tuned runs its trials", "worker processes of the search"
    )
    parser.add_argument(
        "--omega-n",
        type=float,
        default=10.0,
        metavar="RAD_S",
        help="natural frequency of the matched error dynamics [rad/s] (default 10)",
    )
    parser.add_argument(
        "--damping",
        type=float,
        default=1.0,
        metavar="ZETA",
        help="damping ratio of the matched error dynamics (default 1)",
    )
    add_common_options(parser, out_help="output folder (default: out/compare_<scenario names>)")
    parser.add_argument(
        "--save-results",
        action="store_true",
        help="also write each run as DIR/<run>.npz (for arsmc show)",
    )
    parser.set_defaults(func=run)


def _description() -> str:
    """The help's description; it quotes the compared method's step from :mod:`arsmc.signals.paper`
    (numpy), so it is written only when the help is shown, not whenever the parser is built."""
    from ..signals import paper

    return (
        "Run each SCENARIO under each controller of --controllers (or, without it, each "
        "SCENARIO as written), then write DIR/metrics.csv, DIR/metrics.md and overlaid "
        "plots in the layout of the paper's figures 2-4. Unless simulator.dt is set, a "
        "stiff law gets a smaller step: the compared method "
        f"{paper.STIFF_STEPS['compared']:g} s "
        "(docs/decisions.md §12), a sliding law whose K_p is large against the arm's "
        "inertia 1.4 / max |eig((M + K_D)^-1 K_p)|; the output says so. A run that "
        "diverges is a row saying so. By default every law's feedback gains that the "
        "scenario and --set leave open are matched to the same closed-loop error dynamics "
        "e'' + 2 zeta omega_n e' + omega_n^2 e = 0 (sliding laws: Lambda = 2 zeta "
        "omega_n, beta = omega_n^2, S decays at omega_n; computed torque: Kp = "
        "omega_n^2, Kd = 2 zeta omega_n); --gains defaults keeps each law's own; --gains "
        "tuned gives each law its best of --budget trials of the same seeded search on the "
        "scenario itself (factors on the matched gains and on the baselines' Ki, cost the "
        "worst joint's tail max |e|), the trials run on the sweep engine's executors."
    )


def _default_out(scenarios: list[str], overrides: list[str]) -> Path:
    """out/compare_<scenario names>; without a scenario, out/compare_paper_case_a for the
    paper's case as it is (no --set), else out/compare_<robot>: never another one's."""
    if scenarios:
        return Path("out") / ("compare_" + "_".join(Path(s).stem for s in scenarios[:3]))
    if not overrides:
        return Path("out") / "compare_paper_case_a"
    from ..run.scenario import load_scenario

    return Path("out") / f"compare_{_robot_name(load_scenario(None, overrides))}"


def _robot_name(scenario: dict) -> str:
    from ..signals.paper import ARM

    return Path(str(scenario.get("robot", {}).get("source", ARM))).stem


def _what(run) -> str:
    """What a run ran: its scenario file, else its robot's defaults (the paper's case a
    on the paper's arm)."""
    from ..signals.paper import ARM

    if run.source:
        return str(run.source)
    robot = _robot_name(run.scenario)
    return "paper case a" if robot == ARM else f"{robot} defaults"


def _bounds(comparison: Comparison) -> tuple[float, ...] | None:
    """The paper's bound on the zoomed view when every run is the paper's task."""
    from ..signals import paper

    if all(paper.is_paper_task(run.scenario) for run in comparison.runs):
        return paper.BOUND
    return None


def _file_name(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label) + ".npz"


OUTPUTS = ("*.png", "*.npz", "metrics.csv", "metrics.md")
"""What ``compare`` writes into its folder (an older comparison's folder is replaced whole)."""


def run(args: argparse.Namespace) -> int:
    from ..run.tables import metrics_table
    from ..study.compare import plan_comparison, run_comparison

    scenarios = list(args.scenarios)
    controllers = args.controllers
    if controllers is None and len(scenarios) <= 1:
        controllers = "arsmc,compared"
    if args.gains == "tuned":
        from ..study.sweep.executors import check_executor

        check_executor(args.executor, args.scheduler, args.workers)  # before anything runs
    plan = plan_comparison(
        scenarios or [None],
        controllers,
        args.overrides,
        gains=args.gains,
        omega_n=args.omega_n,
        damping=args.damping,
        budget=args.budget,
        seed=args.seed,
        executor=args.executor,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=None if args.quiet else print,
    )
    out = output_folder(args.out or _default_out(scenarios, args.overrides))
    rule = _rule(plan, args)
    if not args.quiet:
        for line in _meaning(plan, args):
            print(line)
        for run_ in plan:
            if run_.gains:
                print(f"{run_.label}: {_gain_text(run_.gains)}")
            if run_.tuning is not None:
                print(f"{run_.label}: {_tuning_text(run_.tuning)}")
            if run_.note:
                print(run_.note)
    with staged_output(out, OUTPUTS) as stage:  # out is replaced whole, or left as it was
        comparison = run_comparison(plan, lambda r: progress_bar(r.label, args.quiet))
        labelled = list(comparison.labelled().items())
        table = metrics_table(labelled, comparison.runtimes)
        written = []
        if args.plots:  # matplotlib is loaded for the plots alone (not with --no-plots)
            from ..plots import plot_comparison

            written += plot_comparison(comparison.labelled(), stage, bounds=_bounds(comparison))
        if args.save_results:
            written += [result.save(stage / _file_name(label)) for label, result in labelled]
        written.append(write_text(stage / "metrics.csv", table.to_csv()))
        written.append(
            write_text(
                stage / "metrics.md",
                _markdown(
                    comparison, table.to_markdown(), rule, args.overrides, _meaning(plan, args)
                ),
            )
        )
    if not args.quiet:
        print(table.to_text())
        for label in comparison.diverged:
            print(f"{label}: {comparison.labelled()[label].message}")
        print(f"wrote {len(written)} files into {out}: {', '.join(p.name for p in written)}")
    return 0


def _meaning(plan, args) -> list[str]:
    """The report's lines on what the gains mean: the rule, what the mode's matching
    means, what a sampled verdict rests on (when a run is sampled)."""
    from ..study.compare import GAIN_MEANINGS, SAMPLED_VERDICT

    lines = [_rule(plan, args)]
    lines.append("gains " + GAIN_MEANINGS[args.gains].format(budget=args.budget, seed=args.seed))
    if any(r.scenario.get("simulator", {}).get("mode") == "sampled" for r in plan):
        lines.append(SAMPLED_VERDICT[0].upper() + SAMPLED_VERDICT[1:])
    return lines


def _tuning_text(tuning) -> str:
    matched = tuning.matched_cost
    return (
        f"tuned cost {tuning.cost:.4g} rad (matched {matched:.4g} rad), "
        f"{tuning.used} of {tuning.budget} trials, {tuning.used - tuning.feasible} infeasible"
    )


def _rule(plan, args) -> str:
    if args.gains == "tuned":
        from ..study.compare import gain_rule

        return "the tuned search starts from the " + gain_rule(args.omega_n, args.damping)
    if args.gains == "defaults":
        return "gains: each law's own defaults (--gains defaults), and what the scenario sets"
    if not any(run_.gains for run_ in plan):
        return "gains: as the scenarios set them (nothing left open to match)"
    from ..study.compare import gain_rule

    return gain_rule(args.omega_n, args.damping)


def _gain_text(gains: dict[str, list[float]]) -> str:
    return ", ".join(
        f"{k} = [{', '.join(f'{v:.4g}' for v in values)}]" for k, values in gains.items()
    )


def _markdown(
    comparison: Comparison,
    table: str,
    rule: str = "",
    overrides: list[str] | None = None,
    meaning: list[str] | None = None,
) -> str:
    lines = ["# Comparison", ""]
    for line in meaning or ([rule] if rule else []):
        lines += [line[0].upper() + line[1:] + ".", ""]
    if overrides:
        lines += ["Every run with " + ", ".join(f"`--set {o}`" for o in overrides) + ".", ""]
    lines += [
        "| run | controller | scenario | step | matched gains |",
        "|---|---|---|---|---|",
    ]
    for run in comparison.runs:
        simulator = run.scenario["simulator"]
        step = f"dt = {simulator['dt']:g} s" + (f" ({run.note})" if run.note else "")
        matched = run.gains if run.tuning is None else run.tuning.trials[0].gains
        lines.append(
            f"| {run.label} | {run.controller} | {_what(run)} | {step} "
            f"| {_gain_text(matched) or '-'} |"
        )
    tuned = [(run, run.tuning) for run in comparison.runs if run.tuning is not None]
    if tuned:
        lines += [
            "",
            "Tuning: cost = the worst joint's tail max |e| [rad] (inf: infeasible).",
            "",
            "| run | tuned cost [rad] | matched cost [rad] | trials used / budget "
            "| infeasible | torque limit [N m] | tuned gains |",
            "|---|---|---|---|---|---|---|",
        ]
        for run, t in tuned:
            infeasible = t.used - t.feasible
            limit = ", ".join(f"{x:.4g}" for x in t.torque_limit)
            lines.append(
                f"| {run.label} | {t.cost:.4g} | {t.matched_cost:.4g} | {t.used} / {t.budget} "
                f"| {infeasible} | {limit} | {_gain_text(t.gains)} |"
            )
    return "\n".join(lines) + "\n\nMetrics, one row per joint:\n\n" + table
