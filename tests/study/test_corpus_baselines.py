"""The vendor corpus (see test_corpus): computed torque and PD plus gravity in continuous
time, and the proposed law sampled at 1 kHz, each within 10 % of every joint's reference
amplitude over the second half of 5 s."""

from __future__ import annotations

from corpus_runs import BASELINES, SAMPLED, failures

from arsmc.study.corpus import check_arm


def test_corpus_baselines_track_in_continuous_time(vendor_arm):
    check = check_arm(vendor_arm.name, runs=BASELINES)
    assert not (failed := failures(check, BASELINES)), failed


def test_corpus_arm_tracks_sampled_at_1_khz(vendor_arm):
    """Where the sampled loop cannot run the defaults, simulate scales them (and says so)."""
    check = check_arm(vendor_arm.name, runs=SAMPLED)
    assert not (failed := failures(check, SAMPLED)), failed
