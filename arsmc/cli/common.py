"""Helpers the sub-commands share: writing files atomically, printing metrics."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from ..result import SimulationResult

__all__ = ["format_metrics", "write_json", "write_text"]


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (a temporary name in the same folder, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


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
