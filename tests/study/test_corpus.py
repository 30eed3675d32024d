"""The vendor corpus, as shipped: every arm loads and tracks under every law's defaults.

Each arm gets 5 s of its default reference under the proposed law and Slotine-Li
(continuous), the proposed law sampled at 1 kHz, computed torque and PD plus gravity
(:mod:`arsmc.study.corpus`, the same runs as docs/robots.md). Every law, the model-based
baselines too, must keep every joint within 10 % of that joint's reference amplitude over
the second half. This module runs the sliding laws (test_corpus_smallest_steps on the two
arms that need the smallest steps); test_corpus_baselines the others.
"""

from __future__ import annotations

import pytest
from conftest import VENDOR_ARMS
from corpus_runs import SLIDING, SMALLEST_STEPS, failures

from arsmc.study.corpus import check_arm


@pytest.mark.parametrize(
    "vendor_arm", [a for a in sorted(VENDOR_ARMS) if a not in SMALLEST_STEPS], indirect=True
)
def test_corpus_arm_tracks_in_continuous_time(vendor_arm):
    check = check_arm(vendor_arm.name, runs=SLIDING)
    assert check.joints == vendor_arm.nv and check.locked == vendor_arm.locked
    assert not (failed := failures(check, SLIDING)), failed
