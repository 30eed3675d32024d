"""The vendor corpus's runs, split over test modules so that a run of the suite on
several workers (pytest-xdist hands out a module at a time) shares them out."""

from __future__ import annotations

import numpy as np

from arsmc.study.corpus import RUNS

SLIDING = [r for r in RUNS if r[2] == "continuous" and r[1] in ("arsmc", "slotine-li")]
"""The sliding laws in continuous time (the heaviest runs: the smallest steps)."""
BASELINES = [r for r in RUNS if r[2] == "continuous" and r not in SLIDING]
"""The model-based baselines in continuous time."""
SAMPLED = [r for r in RUNS if r[2] == "sampled"]
"""The proposed law sampled at 1 kHz."""
SMALLEST_STEPS = ["xarm6", "xarm7"]
"""The arms whose sliding laws need the smallest steps (2e-5 s: 1-2 N m of Coulomb
friction on 1e-4 kg m^2 wrists), about half the corpus's time: a module of their own."""


def failures(check, runs) -> list[str]:
    """Each run of ``check`` that does not track, as a line that says how far off it is."""
    failed = []
    for run, (_, _, _, must_track) in zip(check.runs, runs, strict=True):
        if must_track:
            assert np.isfinite(run.worst) or run.status != "ok"
        if not run.tracks:
            failed.append(f"{run.label}: {run.status} {run.worst:.3g} at {run.joint} {run.message}")
    return failed
