"""``arsmc simulate``: one run of a scenario, saved with its metrics."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import SimulationDiverged
from ..experiment import simulate
from .common import format_metrics, write_json


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "simulate",
        help="run a scenario (default: the paper's case (a), worst condition)",
        description="Run one scenario and write DIR/result.npz and DIR/metrics.json.",
    )
    parser.add_argument("scenario", nargs="?", help="scenario TOML file (default: paper case a)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one key, e.g. controller.lambda_min=70",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: out/<scenario name>)"
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    parser.set_defaults(func=run)


def _describe(result) -> str:
    info = result.info
    scenario = result.scenario
    parts = [f"robot {scenario['robot']['source']}", f"controller {info['controller']}"]
    if info.get("estimator"):
        parts.append(f"estimator {info['estimator']}")
    if info.get("lambda_min") is not None:
        parts.append(f"lambda_min = {info['lambda_min']:g}")
    sim = scenario["simulator"]
    parts.append(
        f"{sim.get('mode', 'continuous')} {sim.get('integrator', 'rk4')}, "
        f"dt = {sim.get('dt', 1e-3):g} s, {sim.get('duration'):g} s"
    )
    return ", ".join(parts)


def run(args: argparse.Namespace) -> int:
    out = args.out or Path("out") / (Path(args.scenario).stem if args.scenario else "paper_case_a")
    status = 0
    try:
        result = simulate(args.scenario, overrides=args.overrides)
    except SimulationDiverged as exc:
        result = exc.result
        status = 1
        if result is None:
            raise
    result.save(out / "result.npz")
    write_json(out / "metrics.json", result.metrics)
    if not args.quiet:
        print(_describe(result))
        if args.scenario is None and not args.overrides:
            print(
                "the paper's case (a): eq. (21) disturbance plus Coulomb 50 / 30 N m; "
                "lambda_min = 1 is the value that reproduces the published bound "
                "|e1| <= 0.06, |e2| <= 0.03 rad (NOTES 2.2)"
            )
        print(format_metrics(result))
        print(f"wrote {out / 'result.npz'} and {out / 'metrics.json'}")
    if status:
        import sys

        print(f"arsmc simulate: {result.message}; partial result saved in {out}", file=sys.stderr)
    return status
