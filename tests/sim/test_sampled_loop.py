"""The compiled sampled loop against the Python path: the same sampled runs to round-off
(sensors, actuators, the observer, computed torque, a batch, a divergence), the digital
controller's step on the same compiled period, and what it leaves to Python."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import REALIZABLE, sampled_paper

import arsmc
from arsmc.run.scenario import resolve
from arsmc.run.simulation import build, simulate
from arsmc.sim import compiled
from arsmc.sim.digital import SampledController

pytestmark = pytest.mark.skipif(
    not compiled.enabled(), reason="the extension is not built with the compiled loop's calls"
)

FIELDS = ("q", "dq", "ddq", "tau", "S", "controller_state", "perturbation", "disturbance")


def _paper(sensors=None, actuators=None, duration=0.3, **plant):
    return sampled_paper(sensors, actuators, duration, plant=plant)


def _python(monkeypatch, run):
    monkeypatch.setenv("ARSMC_COMPILED", "0")
    try:
        return run()
    finally:
        monkeypatch.delenv("ARSMC_COMPILED")


def _close(fast, slow, fields=FIELDS, atol=1e-10):
    for field in fields:
        a, b = getattr(fast, field), getattr(slow, field)
        scale = max(1.0, float(np.nanmax(np.abs(b)))) if b.size else 1.0
        np.testing.assert_allclose(a, b, rtol=0, atol=atol * scale, err_msg=field)


@pytest.mark.parametrize(
    "scenario",
    [
        _paper(),
        _paper({"counts_per_revolution": 2**17, "velocity": "difference"}, {"delay": 1}),
        _paper(
            {"counts_per_revolution": 2**17, "velocity": "filtered", "position_noise": 1e-5},
            {"torque_resolution": 0.01},
            saturation=True,
        ),
        _paper({"velocity_noise": 1e-3, "seed": 7}, {"delay": 2}, disturbance="paper"),
        {
            "robot": {"source": "panda"},
            "controller": {"name": "computed-torque"},
            "sensors": {"position_noise": 1e-4, "seed": 3},
            "simulator": {"mode": "sampled", "control_dt": 2e-3, "duration": 0.3},
        },
        {
            "controller": {"name": "pd-gravity", "Kp": [400.0, 40.0], "Kd": [40.0, 4.0]},
            "simulator": {"mode": "sampled", "control_dt": 1e-3, "duration": 0.3},
        },
        {
            "plant": {"q0": [np.pi / 2, 1.0]},
            "controller": {"name": "slotine-li", "Kp": [20.0, 10.0]},
            "sensors": {"velocity": "difference"},
            "simulator": {"mode": "sampled", "control_dt": 1e-3, "duration": 0.3},
        },
    ],
    ids=["observer", "encoder-delay", "filtered-noise-step", "noise-delay2", "ct", "pdg", "sl"],
)
def test_compiled_sampled_run_is_the_python_run(scenario, monkeypatch):
    """Noise included: the tables drawn per chunk are the Python path's draws (a
    different stream would differ by the noise itself, 1e-5 and more)."""
    fast = simulate(scenario)
    assert _served(scenario)
    slow = _python(monkeypatch, lambda: simulate(scenario))
    np.testing.assert_array_equal(fast.t, slow.t)
    _close(fast, slow)


def _served(scenario) -> bool:
    ex = build(resolve(scenario))
    return ex.sampled_controller().packs is not None


def test_a_compiled_sampled_batch_is_its_runs(monkeypatch):
    """Three runs in lock-step, with noise and delay, compiled against Python."""
    scenario = resolve(_paper({"position_noise": 1e-4, "seed": 5}, {"delay": 1}, duration=0.2))

    def run():
        ex = build(scenario, batch=3)
        ex.q0 = np.array([[np.pi / 2, 1.0], [1.5, 1.1], [1.6, 0.9]])
        return ex.run()

    fast = run()
    slow = _python(monkeypatch, run)
    for field in ("q", "dq", "tau", "S", "z"):
        a, b = getattr(fast, field), getattr(slow, field)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.max(np.abs(b)), err_msg=field)
    assert np.max(np.abs(fast.q[0] - fast.q[1])) > 1e-3  # three different runs


def test_a_divergence_in_the_compiled_sampled_loop(monkeypatch):
    """max eig(M⁻¹K_D) = 8 diverges at 1 kHz (docs/decisions.md §14). Two noisy runs of
    a batch diverge at different times: the first stops a chunk early, the second goes
    on with the noise rows drawn for it, as on the Python path."""
    scenario = resolve(
        {
            **_paper({"position_noise": 1e-4, "seed": 2}, duration=1.0),
            "controller": {**REALIZABLE, "KD": [2.0, 0.6]},
            "simulator": {
                "mode": "sampled",
                "control_dt": 1e-3,
                "duration": 1.0,
                "realizability": "warn",
            },
        }
    )

    def run():
        ex = build(scenario, batch=2)
        ex.q0 = np.array([[np.pi / 2, 1.0], [1.2, 1.4]])
        with pytest.warns(UserWarning, match="spectral radius"):
            return ex.run()

    fast = run()
    slow = _python(monkeypatch, run)
    np.testing.assert_array_equal(fast.diverged_at, slow.diverged_at)
    assert np.all(np.isfinite(fast.diverged_at)) and fast.diverged_at[0] != fast.diverged_at[1]
    alive = np.isfinite(slow.q[..., 0])
    np.testing.assert_array_equal(np.isfinite(fast.q[..., 0]), alive)
    np.testing.assert_allclose(fast.q[alive], slow.q[alive], rtol=0, atol=1e-8)


def test_step_runs_the_compiled_period(monkeypatch):
    """The digital controller's step is one call of the compiled period; with
    ARSMC_COMPILED=0 it is the Python period, with the same torques to round-off."""
    scenario = _paper(
        {"counts_per_revolution": 2**17, "velocity": "filtered", "position_noise": 1e-5},
        {"delay": 1, "torque_resolution": 0.01},
    )
    fast = arsmc.digital_controller(scenario)
    slow = _python(monkeypatch, lambda: arsmc.digital_controller(scenario))
    assert fast.sampled.packs is not None and slow.sampled.packs is None
    rng = np.random.default_rng(0)
    q, dq = np.array([np.pi / 2, 1.0]), np.zeros(2)
    for digital in (fast, slow):
        digital.reset(q, dq)
    for k in range(200):
        q = q + 1e-3 * dq
        dq = dq + 1e-2 * rng.standard_normal(2)
        a, b = fast.step(k * 1e-3, q, dq), slow.step(k * 1e-3, q, dq)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(1.0, np.max(np.abs(b))))
    for key in ("integral", "theta_hat", "F_est", "observer_integral"):
        np.testing.assert_allclose(fast.state[key], slow.state[key], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(
    "scenario",
    [
        {
            "robot": {"source": "kinova"},
            "controller": {"name": "computed-torque"},
            "simulator": {"mode": "sampled"},
        },
        {"controller": {**REALIZABLE, "physical": True}, "simulator": {"mode": "sampled"}},
    ],
    ids=["continuous joints", "physical"],
)
def test_what_the_compiled_period_leaves_to_python(scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ex = build(resolve(scenario))
    sampled = SampledController(
        ex.robot, ex.controller, ex.reference, 1e-3, ex.sensors, ex.actuators
    )
    assert sampled.packs is None


def test_the_observer_on_a_build_without_the_single_regressor_call():
    """An extension of interface 2 has no one-call regressor: the observer's shifted
    momenta then take the triple's call (and its unused second one), same torques."""
    scenario = _paper({"velocity": "difference"})
    single, triple = arsmc.digital_controller(scenario), arsmc.digital_controller(scenario)
    packs = triple.sampled.packs
    if packs.observer[-1] == 0:
        pytest.skip("this build of the extension (interface 2) has no one-call regressor")
    packs.observer = (*packs.observer[:-1], 0)
    q, dq = np.array([np.pi / 2, 1.0]), np.array([0.3, -0.2])
    for k in range(50):
        q = q + 1e-3 * dq
        np.testing.assert_allclose(
            single.step(k * 1e-3, q, dq), triple.step(k * 1e-3, q, dq), rtol=1e-12, atol=1e-12
        )


def test_the_noise_tables_are_the_python_periods_draws():
    """Drawn ahead by chunk, the noise is the stream of one (2, B, nv) draw per period
    that the Python period makes, bit for bit, also across a chunk cut short."""
    from arsmc.sim.sampled_loop import _NoiseTable

    scenario = _paper({"position_noise": 1e-3, "velocity_noise": [2e-3, 1e-3], "seed": 11})
    sampled = arsmc.digital_controller(scenario).sampled
    sampled.reset(np.array([[np.pi / 2, 1.0]]), np.zeros((1, 2)))
    table = _NoiseTable(sampled)
    first = table.rows(0, 3)
    table.consumed(2)  # a divergence stopped the chunk after two periods
    second = table.rows(2, 4)
    rng = np.random.default_rng(11)
    expected = np.array([rng.standard_normal((2, 1, 2)) * sampled._noise_scale for _ in range(6)])
    np.testing.assert_array_equal(first, expected[:3])
    np.testing.assert_array_equal(second, expected[2:6])


def test_every_served_sampled_run_has_the_warm_up_runs_types(monkeypatch):
    """The install compiles the sampled loop once, on the warm-up's run (the paper's arm
    under computed torque, arsmc/cli/warmup.py), for every later sampled run: each law,
    arm, batch and [sensors]/[actuators] setting hands the loop arguments of the same
    Numba types, or a run would compile it again (about 25 s of CPU)."""
    import numba

    from arsmc.cli.warmup import RUNS
    from arsmc.run.scenario import apply_overrides
    from arsmc.sim import sampled_loop

    seen = []
    run = sampled_loop._run

    def typed(*args):
        seen.append(tuple(numba.typeof(a) for a in args))
        return run(*args)

    monkeypatch.setattr(sampled_loop, "_run", typed)
    warm_up = next(r for r in RUNS if "simulator.mode=sampled" in r)
    overrides = [warm_up[i + 1] for i, a in enumerate(warm_up) if a == "--set"]
    cases = [
        (apply_overrides({}, overrides), 1),
        ({"robot": {"source": "panda"}, "controller": {"estimator": "observer"}}, 1),
        ({"robot": {"source": "ur5"}, "controller": {"name": "slotine-li"}}, 3),
        ({"robot": {"source": "panda"}, "controller": {"name": "pd-gravity", "Ki": 1.0}}, 2),
        (
            {
                "robot": {"source": "panda"},
                "controller": {"name": "computed-torque"},
                "sensors": {"counts_per_revolution": 2**17, "position_noise": 1e-5, "seed": 1},
                "actuators": {"delay": 1, "torque_resolution": 0.01},
                "plant": {"saturation": True},
            },
            1,
        ),
    ]
    first = []
    for scenario, batch in cases:
        scenario = resolve(scenario)
        scenario.setdefault("simulator", {}).update(mode="sampled", control_dt=1e-3, duration=0.02)
        first.append(len(seen))
        build(scenario, batch=batch).run()
        assert len(seen) > first[-1], scenario  # the compiled sampled loop ran it
    others = [i for i, start in enumerate(first) if any(t != seen[0] for t in seen[start:])]
    assert not others, f"cases {others} compile the sampled loop for other types"
