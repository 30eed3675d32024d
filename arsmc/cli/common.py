"""Helpers the sub-commands share: writing files atomically, describing and printing runs."""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from typing import Any

from ..atomic import write_text
from ..errors import ConfigError
from ..progress import ProgressBar, progress_enabled
from ..result import SimulationResult

__all__ = [
    "add_common_options",
    "describe",
    "format_metrics",
    "output_folder",
    "progress_bar",
    "write_json",
    "write_text",
]


def add_common_options(
    parser: argparse.ArgumentParser,
    *,
    out_help: str = "output folder",
    overrides: bool = True,
    plots: bool = True,
) -> None:
    """``--set``, ``--out``, ``--no-plots`` and ``--quiet``, worded alike everywhere."""
    if overrides:
        parser.add_argument(
            "--set",
            dest="overrides",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override one scenario key, e.g. controller.lambda_min=70 (repeatable)",
        )
    parser.add_argument("--out", type=Path, default=None, metavar="DIR", help=out_help)
    if plots:
        parser.add_argument(
            "--no-plots", dest="plots", action="store_false", help="write no PNG plots"
        )
    parser.add_argument(
        "--quiet", action="store_true", help="print nothing but errors, no progress bar"
    )


def output_folder(path: Path) -> Path:
    """Check, before anything runs, that the output folder can be written, or fail naming
    ``--out``. Nothing is created: a run that fails on bad input leaves no empty folder.

    Raises:
        ConfigError: The path is a file, or sits in a place that cannot be written.
    """
    if path.exists() and not path.is_dir():
        raise ConfigError("--out", f"{path} exists and is not a folder")
    ancestor = path.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError("--out", f"cannot create {path}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError("--out", f"cannot create {path}: {ancestor} is not writable")
    return path


def progress_bar(label: str, quiet: bool) -> ProgressBar:
    """A progress bar on stderr for runs over about a second; silent if quiet or not a tty."""
    return ProgressBar(label, progress_enabled(quiet))


def describe(result: SimulationResult) -> str:
    """One line: robot, controller, estimator, λ_min, integration."""
    info = result.info
    scenario = result.scenario
    parts = [f"robot {scenario['robot']['source']}", f"controller {info['controller']}"]
    if info.get("estimator"):
        parts.append(f"estimator {info['estimator']}")
    if info.get("lambda_min") is not None:
        parts.append(f"lambda_min = {info['lambda_min']:g}")
    sim = scenario["simulator"]  # complete: the defaults are in it
    parts.append(f"{sim['mode']} {sim['integrator']}, dt = {sim['dt']:g} s, {sim['duration']:g} s")
    return ", ".join(parts)


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically; NaN and inf become null."""
    return write_text(path, json.dumps(_clean(data), indent=2) + "\n")


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _number(value: Any, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}g}"


def format_metrics(result: SimulationResult) -> str:
    """A short per-joint table of the main metrics."""
    m = result.metrics
    names = result.joint_names
    header = (
        f"{'joint':<14}{'max|e| tail':>13}{'rms e tail':>12}{'peak |tau|':>12}"
        f"{'limit':>8}{'t over':>9}"
    )
    lines = [
        f"tail: the last {100 * m.get('tail', 0.5):.0f}% of the run (from t = "
        f"{_number(m.get('tail_start'))} s); errors in rad, torques in N m, times in s",
        header,
    ]
    for j, name in enumerate(names):
        lines.append(
            f"{name:<14}{_number(m['max_abs_error_tail'][j]):>13}{_number(m['rms_error_tail'][j]):>12}"
            f"{_number(m['peak_torque'][j]):>12}{_number(m['torque_limit'][j]):>8}"
            f"{_number(m['time_over_limit'][j]):>9}"
        )
    return "\n".join(lines)
