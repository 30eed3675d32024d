"""Realizability: the spectral radius of the linearized sampled loop decides as runs do.

The cases are the ones measured on the paper's arm (docs/decisions.md §14): at 1 kHz
with the 50 Hz acceleration filter and K_p = (40, 20), max eig(M⁻¹K_D) of 3 and 5.5
run stable and 8 diverges; the paper's K_p with K_D = 0 diverges at 1 kHz and runs at
0.2 ms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arsmc.realizability import LawJacobians, linearize, sampled_loop_matrix
from arsmc.scenario import resolve
from arsmc.sensors import Sensors
from arsmc.simulation import build, simulate

PAPER_KD = np.array([150.0, 70.0])


def _max_eig_kd(experiment) -> float:
    """max eig(M⁻¹ K_D) along the reference, for the paper's K_D."""
    robot, reference = experiment.robot, experiment.reference
    worst = 0.0
    for t in np.linspace(0.0, experiment.settings.duration, 41):
        M = robot.mass_matrix(robot.configuration(reference.sample(t)[0]))
        worst = max(worst, np.max(np.abs(np.linalg.eigvals(np.linalg.solve(M, np.diag(PAPER_KD))))))
    return worst


def _scenario(control_dt=1e-3, **controller):
    return {
        "controller": {"estimator": "observer", **controller},
        "simulator": {
            "mode": "sampled",
            "dt": control_dt,
            "control_dt": control_dt,
            "duration": 2.0,
            "realizability": "warn",
        },
    }


def _radius(scenario) -> float:
    experiment = build(resolve(scenario))
    s = experiment.settings
    return (
        linearize(
            experiment.robot,
            experiment.controller,
            experiment.reference,
            s.control_dt,
            experiment.sensors,
            experiment.actuators,
            s.acceleration_cutoff,
            s.duration,
            experiment.q0,
            experiment.dq0,
            experiment.plant.damping,
        )
        .radius()
        .radius
    )


@pytest.fixture(scope="module")
def eig_scale():
    return _max_eig_kd(build(resolve(_scenario())))


@pytest.mark.parametrize(("eig", "stable"), [(3.0, True), (5.5, True), (8.0, False)])
def test_kd_cases_decided_as_measured(eig_scale, eig, stable):
    KD = (PAPER_KD * eig / eig_scale).tolist()
    radius = _radius(_scenario(Kp=[40.0, 20.0], KD=KD))
    assert (radius <= 1.0 + 1e-6) == stable, radius
    if eig == 8.0:
        assert radius > 1.5  # not a marginal call


@pytest.mark.parametrize(("control_dt", "stable"), [(1e-3, False), (2e-4, True)])
def test_paper_kp_without_kd_decided_as_measured(control_dt, stable):
    radius = _radius(_scenario(control_dt, KD=[0.0, 0.0]))
    assert (radius <= 1.0 + 1e-6) == stable, radius


def test_the_verdict_is_what_the_runs_do(eig_scale):
    """One stable and one unstable case, run: the radius is right about both."""
    KD = PAPER_KD / eig_scale
    ok = simulate(_scenario(Kp=[40.0, 20.0], KD=(5.5 * KD).tolist()))
    assert ok.status == "ok" and max(ok.metrics["max_abs_error_tail"]) < 0.5
    with pytest.warns(UserWarning, match="spectral radius"):
        bad = simulate(
            _scenario(Kp=[40.0, 20.0], KD=(8.0 * KD).tolist()), raise_on_divergence=False
        )
    assert bad.status == "diverged"


def test_filter_bound_of_the_acceleration_loop_alone():
    """With the plant reduced to its inertia (no K_p, no delay, the drive's velocity),
    the filtered loop a_k = [(1 - α) - α K_D/M] a_(k-1) is stable for
    K_D/M < 2/α - 1 (6.42 for 50 Hz at 1 kHz), and the loop matrix says so."""
    T, M = 1e-3, 1.0
    alpha = 1.0 - np.exp(-2 * np.pi * 50 * T)
    bound = 2.0 / alpha - 1.0
    assert bound == pytest.approx(6.42, abs=0.01)
    law = LawJacobians(
        np.zeros((1, 1)),
        np.zeros((1, 1)),
        np.zeros((1, 0)),
        np.zeros((0, 1)),
        np.zeros((0, 1)),
        np.zeros((0, 0)),
        np.zeros((0, 1)),
    )
    Phi = np.array([[1.0, T], [0.0, 1.0]])
    Gamma = np.array([[T * T / (2 * M)], [T / M]])
    ideal = Sensors(resolution=np.zeros(1), position_noise=np.zeros(1))
    for ratio, stable in ((0.95, True), (1.05, False)):
        A = sampled_loop_matrix(Phi, Gamma, law, np.array([ratio * bound * M]), T, ideal, 0, alpha)
        radius = np.max(np.abs(np.linalg.eigvals(A)))
        assert (radius <= 1.0 + 1e-6) == stable, (ratio, radius)


def test_gains_command_prints_each_law_with_its_margin(capsys):
    from arsmc.cli import main

    assert (
        main(
            [
                "gains",
                "kelly_2dof",
                "--control-dt",
                "0.001",
                "--law",
                "arsmc",
                "--law",
                "computed-torque",
                "--law",
                "none",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    arsmc_part, rest = out.split("computed-torque:")
    assert "Kp = [400, 200]" in arsmc_part and "REFUSED" in arsmc_part
    assert "gain margin 0.0077x" in arsmc_part
    # the nearest realizable K_p is a tenth of the paper's, as measured by hand
    assert "nearest gains that pass with 2x in hand: Kp = [40, 20]" in arsmc_part
    assert "passes" in rest.split("none:")[0]
    assert "nothing to realize" in rest


def test_the_digital_reproduction_uses_the_proposed_gains():
    """scenarios/paper_digital.toml carries the gains `arsmc gains` proposes for its
    loop (nearest the paper's, a factor 2 in hand), cut to three digits."""
    from arsmc.lockstep import _round_down
    from arsmc.realizability import assess
    from arsmc.scenario import load_scenario

    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / "paper_digital.toml")
    shipped = dict(scenario["controller"])
    proposal = assess(build(scenario)).nearest  # judged at the shipped gains...
    assert proposal is None or all(
        np.all(v <= np.asarray(shipped[k]) * 1.001) for k, v in proposal.items()
    )
    paper = load_scenario(
        None,
        [
            "controller.estimator=observer",
            "simulator.mode=sampled",
            "sensors.counts_per_revolution=131072",
            "sensors.velocity=difference",
            "actuators.delay=1",
        ],
    )
    nearest = assess(build(paper)).nearest  # ...and from the paper's gains
    for key in ("Kp", "KD"):
        assert [_round_down(x) for x in nearest[key]] == shipped[key], key
