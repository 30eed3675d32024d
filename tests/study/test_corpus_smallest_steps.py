"""The vendor corpus (see test_corpus): the sliding laws on the arms whose defaults need
the smallest steps, in a module of their own so that another worker runs the rest."""

from __future__ import annotations

import pytest
from corpus_runs import SLIDING, SMALLEST_STEPS, failures

from arsmc.study.corpus import check_arm


@pytest.mark.parametrize("vendor_arm", SMALLEST_STEPS, indirect=True)
def test_corpus_arm_tracks_in_continuous_time(vendor_arm):
    check = check_arm(vendor_arm.name, runs=SLIDING)
    assert check.joints == vendor_arm.nv and check.locked == vendor_arm.locked
    assert not (failed := failures(check, SLIDING)), failed
