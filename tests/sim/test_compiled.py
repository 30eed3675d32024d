"""The compiled run loop against the Python path: the same runs to round-off (the loop's
ABA and one-pass regressor run Pinocchio's algorithms on lanes, whose sums Eigen orders
otherwise than in Pinocchio's own build; without lanes, the model-based laws to the last
bit); a batch's rows its runs alone, bit for bit; the runs it leaves to the Python path,
and the callback between its chunks."""

from __future__ import annotations

import numpy as np
import pytest

from arsmc.model import native
from arsmc.run.scenario import paper_scenario, resolve
from arsmc.run.simulation import build, simulate
from arsmc.sim import compiled
from arsmc.sim.closed_loop import ClosedLoop

pytestmark = pytest.mark.skipif(
    not compiled.enabled(), reason="the extension is not built with the compiled loop's calls"
)

FIELDS = ("q", "dq", "ddq", "tau", "S", "controller_state", "perturbation", "disturbance")


def _both(scenario, monkeypatch):
    fast = simulate(scenario, raise_on_divergence=False)
    monkeypatch.setenv("ARSMC_COMPILED", "0")
    slow = simulate(scenario, raise_on_divergence=False)
    monkeypatch.delenv("ARSMC_COMPILED")
    return fast, slow


def _served(scenario) -> bool:
    ex = build(resolve(scenario))
    ex.plant.close_loop(ex.controller.acceleration_gain)
    return compiled.plan(ClosedLoop(ex.plant, ex.controller, ex.reference), ex.settings) is not None


@pytest.mark.parametrize(
    "scenario",
    [
        {"simulator": {"duration": 0.3}},
        {"controller": {"name": "compared"}, "simulator": {"duration": 0.05, "dt": 1e-4}},
        {"controller": {"name": "slotine-li"}, "simulator": {"duration": 0.3}},
        {"controller": {"name": "pd-gravity"}, "simulator": {"duration": 0.3}},
        {"controller": {"name": "none"}, "simulator": {"duration": 0.3}},
        {
            "robot": {"source": "panda"},
            "controller": {"name": "computed-torque", "model_error": 1.2},
            "simulator": {"duration": 0.3},
        },
        {"robot": {"source": "ur5"}, "simulator": {"duration": 0.2}},
        {"robot": {"source": "kinova"}, "simulator": {"duration": 0.3}},
        {"controller": {"estimator": "observer"}, "simulator": {"duration": 0.3}},
        {
            "robot": {"source": "panda"},
            "controller": {"estimator": "observer"},
            "plant": {"disturbance": "step", "disturbance_amplitude": [1.0] * 7},
            "simulator": {"duration": 0.3},
        },
        {
            "robot": {"source": "double_pendulum_continuous"},
            "controller": {"name": "pd-gravity"},
            "reference": {"kind": "sinusoid", "amplitude": [0.5, 0.3], "offset": [3.0, 0.0]},
            "plant": {"q0": [3.0, 0.0]},
            "simulator": {"duration": 1.0},
        },
    ],
    ids=[
        "paper",
        "compared",
        "slotine-li",
        "pd-gravity",
        "none",
        "computed-torque",
        "ur5",
        "kinova",
        "observer",
        "observer on panda",
        "through pi",
    ],
)
def test_compiled_run_is_the_python_run(scenario, monkeypatch):
    """To round-off: 1e-10 of each record's size (measured: under 1e-13). Continuous
    joints too (kinova: three of six; the double pendulum's two, with a reference that
    crosses ±π): the loop steps their angles, the Python path their (cos, sin) by
    ``pin.integrate``, which is the same rotation."""
    assert _served(scenario)
    fast, slow = _both(scenario, monkeypatch)
    np.testing.assert_array_equal(fast.t, slow.t)
    for field in FIELDS:
        a, b = getattr(fast, field), getattr(slow, field)
        scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * scale, err_msg=field)


def test_without_lanes_the_model_based_laws_are_pinocchios_bits(monkeypatch):
    """The per-run C calls (an extension without lanes) are Pinocchio's own build: the
    model-based laws give the Python path's numbers to the last bit."""
    scenario = {
        "robot": {"source": "panda"},
        "controller": {"name": "computed-torque", "model_error": 1.2},
        "simulator": {"duration": 0.1},
    }
    addresses = native.addresses()
    monkeypatch.setattr(
        native, "addresses", lambda: {**addresses, "aba_lanes": 0, "polarized_lanes": 0}
    )
    fast, slow = _both(scenario, monkeypatch)
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(fast, field), getattr(slow, field), err_msg=field)


def _batch(scenario, q0, monkeypatch, compiled_loop="1", extension="1"):
    monkeypatch.setenv("ARSMC_COMPILED", compiled_loop)
    monkeypatch.setenv("ARSMC_NATIVE", extension)
    ex = build(scenario, batch=len(q0))
    ex.q0 = q0
    return ex.run()


def test_a_compiled_batch_is_its_runs(monkeypatch):
    """A sweep-like batch of W + 1 runs (on lanes: a call of W and one alone):
    compiled, each run alone gives the batch's numbers to the last bit; the Python path,
    with or without the extension, to round-off."""
    scenario = resolve({"simulator": {"duration": 0.2}})
    arm = native.NativeDynamics.create(build(scenario).plant.model)
    runs = (arm.lanes if arm is not None else 4) + 1
    q0 = np.stack([np.linspace(-2.5, 2.5, runs), np.linspace(2.0, -2.2, runs)], axis=1)
    batch = _batch(scenario, q0, monkeypatch)
    assert _served({"simulator": {"duration": 0.2}})
    python = _batch(scenario, q0, monkeypatch, compiled_loop="0")
    alone = [_batch(scenario, q0[b : b + 1], monkeypatch) for b in range(len(q0))]
    without = _batch(scenario, q0, monkeypatch, compiled_loop="0", extension="0")
    for field in ("q", "dq", "ddq", "tau", "S", "z"):
        runs = getattr(batch, field)
        for b in range(len(q0)):
            np.testing.assert_array_equal(runs[b], getattr(alone[b], field)[0], err_msg=field)
        scale = max(1.0, float(np.max(np.abs(runs))))
        for other in (python, without):
            np.testing.assert_allclose(
                runs, getattr(other, field), rtol=0, atol=1e-9 * scale, err_msg=field
            )
        np.testing.assert_array_equal(getattr(python, field), getattr(without, field))


@pytest.mark.parametrize(
    "scenario",
    [
        {"robot": {"source": "kinova"}, "controller": {"estimator": "observer"}},
        {"plant": {"saturation": True}},
        {"simulator": {"integrator": "euler"}},
        {"controller": {"physical": True}},
    ],
    ids=["observer on continuous joints", "saturation", "euler", "physical"],
)
def test_what_the_compiled_loop_leaves_to_python(scenario):
    assert not _served(scenario)


def test_the_joint_map_serves_continuous_joints_and_no_other_kind():
    """(cos, sin) pairs are mapped; a joint whose configuration is not one angle or one
    pair (a spherical joint: nq 4, nv 3) leaves the run to the Python path."""
    import pinocchio as pin

    from arsmc.model.robot import load_robot

    kinova = load_robot("kinova").model
    joints = compiled.joint_map(kinova)
    assert joints is not None and joints.shape == (kinova.nv, 2)
    for joint in list(kinova.joints)[1:]:
        assert tuple(joints[joint.idx_v]) == (joint.idx_q, int(joint.nq == 2))
    assert compiled.joint_map(load_robot("panda").model).shape == (0, 2)
    ball = pin.Model()
    ball.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert compiled.joint_map(ball) is None


def test_a_batch_with_continuous_joints_parks_its_diverged_run(monkeypatch):
    """Two runs of the double pendulum, uncontrolled, under a speed limit that the one
    released from rest near the bottom crosses as it swings (t = 0.39 s) and the one
    thrown from near the top does not: the compiled loop stops the first where the Python
    path does (its angles parked at its initial configuration) and the other runs on."""
    scenario = resolve(
        {
            "robot": {"source": "double_pendulum_continuous"},
            "controller": {"name": "none"},
            "simulator": {"duration": 0.5, "divergence_limit": 8.0},
        }
    )

    def run():
        ex = build(scenario, batch=2)
        ex.q0 = np.array([ex.robot.configuration(x) for x in ([0.3, 0.1], [3.0, -3.0])])
        ex.dq0 = np.array([[0.0, 0.0], [6.0, -6.0]])
        assert ex.q0.shape == (2, 4)
        return ex.run()

    fast = run()
    monkeypatch.setenv("ARSMC_COMPILED", "0")
    slow = run()
    assert 0.3 < fast.diverged_at[0] < 0.5 and np.isnan(fast.diverged_at[1])
    np.testing.assert_array_equal(fast.diverged_at, slow.diverged_at)
    for field in ("q", "dq", "tau"):
        a, b = getattr(fast, field), getattr(slow, field)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10, err_msg=field)


def test_progress_between_chunks_sees_the_records(monkeypatch):
    seen = []

    class Watch:
        every = 50

        def attach(self, rec):
            self.rec = rec

        def __call__(self, step, steps):
            seen.append((step, self.rec.i))

    simulate({"simulator": {"duration": 0.3}}, progress=Watch())
    steps = [s for s, _ in seen]
    assert steps[-1] == 300 and steps == sorted(steps) and len(steps) >= 6
    assert all(i >= step for step, i in seen)  # 1 kHz records: sample n is step n


def test_divergence_is_caught_in_the_compiled_loop(monkeypatch):
    """The compared method is stiff: RK4 at 1 ms diverges (decisions §12)."""
    scenario = paper_scenario("c")
    scenario["simulator"].update(dt=1e-3, duration=5.0)
    scenario["simulator"].pop("output_dt")
    assert _served(scenario)
    fast, slow = _both(scenario, monkeypatch)
    assert fast.status == slow.status == "diverged"
    assert fast.message == slow.message


@pytest.mark.parametrize(
    "scenario",
    [
        {},
        {"controller": {"name": "slotine-li"}},
        {"controller": {"name": "compared"}},
        {"controller": {"name": "pd-gravity"}},
        {"robot": {"source": "panda"}, "controller": {"name": "computed-torque"}},
        {"robot": {"source": "ur5"}},
        {"robot": {"source": "kinova"}},
        {"robot": {"source": "panda"}, "controller": {"estimator": "observer"}},
    ],
    ids=[
        "paper",
        "slotine-li",
        "compared",
        "pd-gravity",
        "computed-torque",
        "ur5",
        "kinova",
        "observer",
    ],
)
@pytest.mark.parametrize("batch", [1, 3])
def test_every_served_run_has_the_paper_runs_compiled_signature(scenario, batch):
    """The loop is compiled once for all (about 20 s of CPU each time; the install ships
    the paper run's): every law, arm and batch hands it packs of the same Numba types,
    read-only inputs (a frozen feedback gain) included."""
    import numba

    def signature(given, batch=1, frozen=False):
        ex = build(resolve(given), batch=batch)
        ex.plant.close_loop(ex.controller.acceleration_gain)
        if frozen:  # as a caller's read-only array arrives
            ex.plant.feedback_gain.setflags(write=False)
        packs = compiled.plan(ClosedLoop(ex.plant, ex.controller, ex.reference), ex.settings)
        assert packs is not None
        return numba.typeof(packs[:2])

    assert signature(scenario, batch) == signature({})
    assert signature(scenario, batch, frozen=True) == signature({})
