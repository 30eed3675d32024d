"""The vendor corpus, as shipped: every arm loads and tracks under every law's defaults.

Each arm gets 5 s of its default reference under the proposed law and Slotine-Li
(continuous), the proposed law sampled at 1 kHz, computed torque and PD plus gravity
(:mod:`arsmc.study.corpus`, the same runs as docs/robots.md). Every law, the model-based
baselines too, must keep every joint within 10 % of that joint's reference amplitude over
the second half.
"""

from __future__ import annotations

import numpy as np

from arsmc.study.corpus import RUNS, check_arm

CONTINUOUS = [r for r in RUNS if r[2] == "continuous"]
SAMPLED = [r for r in RUNS if r[2] == "sampled"]


def _failures(check, runs) -> list[str]:
    failed = []
    for run, (_, _, _, must_track) in zip(check.runs, runs, strict=True):
        if must_track:
            assert np.isfinite(run.worst) or run.status != "ok"
        if not run.tracks:
            failed.append(f"{run.label}: {run.status} {run.worst:.3g} at {run.joint} {run.message}")
    return failed


def test_corpus_arm_tracks_in_continuous_time(vendor_arm):
    check = check_arm(vendor_arm.name, runs=CONTINUOUS)
    assert check.joints == vendor_arm.nv and check.locked == vendor_arm.locked
    assert not (failed := _failures(check, CONTINUOUS)), failed


def test_corpus_arm_tracks_sampled_at_1_khz(vendor_arm):
    """Where the sampled loop cannot run the defaults, simulate scales them (and says so)."""
    check = check_arm(vendor_arm.name, runs=SAMPLED)
    assert not (failed := _failures(check, SAMPLED)), failed
