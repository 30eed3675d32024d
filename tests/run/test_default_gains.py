"""Every law's defaults track on arms unlike the paper's: light, friction-heavy wrists,
inferred inertia, a 1 kHz loop (docs/decisions.md §15).

The measure is the corpus's (:mod:`arsmc.study.corpus`): the largest error over the second
half of the run, per joint, over that joint's reference amplitude, at most 0.1. The runs
are short (1.5-2 s of the default 1 rad/s sinusoid): the laws' transients are over within
0.5 s, and the tail still spans a quarter period, where the velocity and the friction
reverse.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from urdf_text import joint, link, urdf

from arsmc.control.gains import (
    TRACKING_SHARE,
    computed_torque_gains,
    model_error_torque,
    pd_gravity_gains,
)
from arsmc.control.model_based import structure_note
from arsmc.model.robot import load_robot
from arsmc.run.simulation import build, simulate
from arsmc.study.corpus import TOLERANCE, corpus_scenario

FRICTION = '<dynamics damping="0.003" friction="0.2"/>'
AXIS = '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="20" velocity="2"/>'
LIGHT_WRIST = urdf(
    link("l1", "4.0", ("0.05", "0.05", "0.05")),
    joint("j1", "revolute", "base", "l1", AXIS + FRICTION),
    link("l2", "0.5", ("0.003", "0.003", "0.003")),
    joint("j2", "revolute", "l1", "l2", AXIS + FRICTION),
    link("l3", "0.05", ("0.002", "0.002", "0.002")),
    joint("j3", "revolute", "l2", "l3", AXIS.replace("0 1 0", "0 0 1") + FRICTION),
)
"""A shoulder, an elbow and a 2e-3 kg m² wrist, each with the FR3's URDF friction (0.2 N m
Coulomb, 0.003 N m s/rad viscous): the case where the defaults failed."""

ABB = Path(__file__).parents[1] / "data" / "vendor" / "ros-industrial-abb"
IRB2400 = ABB / "abb_irb2400_support" / "urdf" / "irb2400.xacro"


def _tail_share(result) -> np.ndarray:
    """Largest error over the second half / amplitude, per joint (the corpus's measure)."""
    half = result.t >= result.t[-1] / 2
    amplitude = np.ptp(result.q_d, axis=0) / 2
    return np.abs(result.error[half]).max(axis=0) / amplitude


def _run(source, law, mode="continuous", duration=2.0, **controller):
    scenario = corpus_scenario(str(source), law, mode, duration)
    scenario["controller"].update(controller)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate(scenario, raise_on_divergence=False)
    return result, [str(w.message) for w in caught]


@pytest.fixture
def light_wrist(write_urdf) -> Path:
    return write_urdf("light_wrist.urdf", LIGHT_WRIST)


@pytest.mark.parametrize("law", ["arsmc", "slotine-li", "computed-torque", "pd-gravity"])
def test_every_law_tracks_a_light_friction_heavy_wrist_with_its_defaults(light_wrist, law):
    result, _ = _run(light_wrist, law)
    assert result.status == "ok", result.message
    share = _tail_share(result)
    assert np.all(share <= TOLERANCE), (law, share)


def test_baseline_gains_hold_what_their_model_leaves_within_their_share(light_wrist):
    """The steady error of computed torque, a / (f K_p), and of PD plus gravity, τ / K_p,
    from the torque the model leaves computed here from Pinocchio's M and g directly."""
    robot = load_robot(str(light_wrist))
    amplitude = 0.3  # the default sinusoid's, inside these joints' ±3 rad
    postures = [robot.configuration(np.array([a, -a, a])) for a in np.linspace(-0.3, 0.3, 7)]
    ct, pd = computed_torque_gains(robot), pd_gravity_gains(robot)
    worst_ct, worst_pd = np.zeros(3), np.zeros(3)
    for q in postures:
        M, g = robot.mass_matrix(q), robot.gravity(q)
        left = 0.2 * np.abs(g) + 0.2 * np.abs(M) @ np.full(3, amplitude)  # f = 1.2
        left += (1 - 1 / 1.2) * (0.2 + 0.003 * amplitude)  # friction × 1/1.2
        worst_ct = np.maximum(worst_ct, np.abs(np.linalg.inv(M)) @ left / (1.2 * ct["Kp"]))
        whole = 0.2 * np.abs(g) + np.abs(M) @ np.full(3, amplitude) + 0.2 + 0.003 * amplitude
        worst_pd = np.maximum(worst_pd, whole / pd["Kp"])
    assert np.all(worst_ct <= TRACKING_SHARE * amplitude * 1.05), worst_ct / amplitude
    assert np.all(worst_pd <= TRACKING_SHARE * amplitude * 1.05), worst_pd / amplitude
    # the joint that sets the gain is at the bound, not far inside it
    assert worst_ct.max() >= TRACKING_SHARE * amplitude * 0.5
    assert model_error_torque(robot).shape == (32, 3)


def test_gains_set_too_low_for_the_friction_say_why_the_baseline_cannot_track(light_wrist):
    robot = load_robot(str(light_wrist))
    experiment = build(
        {"robot": {"source": str(light_wrist)}, "controller": {"name": "pd-gravity", "Kp": 1.0}}
    )
    note = structure_note(experiment.controller, robot)
    assert "no integral action" in note and "models neither inertia nor friction" in note
    # K_p = 1 on every joint: the shoulder's gravity error (0.2 g) sets the worst error
    worst = max(
        (0.2 * np.abs(robot.gravity(robot.configuration(np.array([a, -a, a]))))[0] + 0.2)
        for a in np.linspace(-0.3, 0.3, 7)
    )
    assert "on joint 'j1'" in note
    assert float(note.split("steady error up to ")[1].split(" ")[0]) >= worst * 0.95
    default = build({"robot": {"source": str(light_wrist)}, "controller": {"name": "pd-gravity"}})
    assert structure_note(default.controller, robot) == ""
    result, caught = _run(light_wrist, "computed-torque", Kp=100.0, Kd=20.0)
    assert result.status == "ok"
    said = [m for m in caught if m.startswith("computed-torque has no integral action")]
    assert said, caught
    assert _tail_share(result).max() > TOLERANCE  # what the note warned of


def test_an_inferred_industrial_arm_runs_the_default_law_sampled_at_1_khz():
    """The IRB 2400 as shipped, its inertia inferred at 1000 kg/m^3 (a 7.6e-5 kg m² wrist
    against 41 kg m² at the shoulder): the default gains follow each joint's own inertia,
    so the 1 kHz loop with the observer runs them (it diverged at t = 0.018 s)."""
    result, _ = _run(IRB2400, "arsmc", "sampled", duration=1.0)
    assert result.status == "ok", result.message
    assert np.all(_tail_share(result) <= TOLERANCE)


@pytest.mark.parametrize("name", ["xarm6", "ur5e", "z1"])
def test_shipped_vendor_arms_track_under_every_default(name):
    """pybullet_data's xArm 6 (1-2 N m of URDF friction on 1e-4 kg m² wrists), airo-models'
    UR5e (a wrist 4e-5 of its shoulder) and example-robot-data's z1, as shipped."""
    from arsmc.model.catalog import known_robots

    if name not in known_robots():
        pytest.skip(f"{name}: its package is not installed")
    for law, mode in [
        ("arsmc", "continuous"),
        ("arsmc", "sampled"),
        ("computed-torque", "continuous"),
        ("pd-gravity", "continuous"),
    ]:
        result, _ = _run(name, law, mode, duration=1.5)
        assert result.status == "ok", (law, mode, result.message)
        assert np.all(_tail_share(result) <= TOLERANCE), (law, mode, _tail_share(result))


def test_a_disturbance_no_model_has_is_said_with_the_steady_error_it_leaves(light_wrist):
    """A 0.5 N m step on the wrist: computed torque at its default K_p holds it with
    K_p e through M̂, a steady error a / (f K_p), a = M⁻¹ τ_d, on top of its model error."""
    scenario = {
        "robot": {"source": str(light_wrist)},
        "controller": {"name": "computed-torque"},
        "plant": {"disturbance": "step", "disturbance_amplitude": [0.0, 0.0, 0.5]},
    }
    with pytest.warns(UserWarning, match="no model has the disturbance") as record:
        experiment = build(scenario)
    note = next(str(w.message) for w in record if "no integral action" in str(w.message))
    assert "on joint 'j3'" in note
    robot = experiment.robot
    kp = experiment.controller.Kp[2]
    inverse = np.linalg.inv(robot.mass_matrix(robot.configuration(np.zeros(3))))
    alone = abs(inverse[2, 2]) * 0.5 / (1.2 * kp)  # the disturbance's share alone
    stated = float(note.split("steady error up to ")[1].split(" ")[0])
    assert stated > alone
    assert stated < alone + 2 * TRACKING_SHARE * 0.3  # and the model error within its share


@pytest.mark.parametrize("law", ["arsmc", "pd-gravity"])
def test_a_disturbance_function_is_not_called_before_its_run(tmp_path, law):
    """The note on what a baseline's model leaves samples a built-in disturbance, never the
    user's function, which may keep state or wait on something (it is called as the run
    reaches each time): building the run calls it once, at t = 0, to check its shape."""
    calls = tmp_path / "calls.txt"
    (tmp_path / "pushes.py").write_text(
        "import numpy as np\n"
        f"CALLS = {str(calls)!r}\n"
        "def torque(t):\n"
        "    with open(CALLS, 'a') as f:\n"
        "        f.write(f'{t}\\n')\n"
        "    return np.zeros(2)\n"
    )
    scenario = {
        "controller": {"name": law},
        "plant": {
            "disturbance": "function",
            "disturbance_function": f"{tmp_path / 'pushes.py'}:torque",
        },
        "simulator": {"duration": 0.01},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        build(scenario)
    assert calls.read_text().split() == ["0.0"]
