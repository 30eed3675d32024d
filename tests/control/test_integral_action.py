"""The baselines' integral action (``controller.Ki``): the closed forms of a held posture
under a constant disturbance, the compiled loops against the Python path, and the
anti-windup where the drives clip."""

from __future__ import annotations

import numpy as np
import pytest

from arsmc.control.model_based import _integral_rate
from arsmc.run.scenario import resolve
from arsmc.run.simulation import build, simulate

HOLD = [0.5, 0.3]  # [rad], on the paper's arm
FORCE = np.array([20.0, 5.0])  # the constant disturbance [N m]


def _scenario(law: str, duration: float = 8.0, **controller) -> dict:
    return {
        "controller": {"name": law, "model_error": 1.0, **controller},  # ĝ = g, M̂ = M
        "plant": {"disturbance": "step", "disturbance_amplitude": FORCE.tolist(), "coulomb": 0.0},
        "reference": {"kind": "hold", "position": HOLD},
        "simulator": {"duration": duration},
    }


def _gains(law: str) -> dict[str, np.ndarray]:
    config = build(resolve(_scenario(law))).config.controller
    return {"Kp": np.asarray(config.Kp), "Kd": np.asarray(config.Kd)}


def test_pd_gravity_keeps_the_offset_f_over_kp_without_ki_and_none_with_it():
    Kp = _gains("pd-gravity")["Kp"]
    without = simulate(_scenario("pd-gravity"))
    # at rest -K_p e + ĝ(q) - g(q) + f = 0 with an exact gravity model: e = f / K_p
    np.testing.assert_allclose(without.q[-1] - without.q_d[-1], FORCE / Kp, rtol=1e-4)
    assert without.controller_state.shape[1] == 0  # Ki = 0: no state, nothing changes
    assert "Ki" not in without.metrics["gains"]
    # Ki = 5 K_p: the slow pole near -5 1/s, so e(8 s) ~ exp(-40) of the offset
    with_ki = simulate(_scenario("pd-gravity", Ki=(5 * Kp).tolist()))
    error = with_ki.q[-1] - with_ki.q_d[-1]
    assert np.all(np.abs(error) < 1e-6 * FORCE / Kp), error
    # what the integral holds is the disturbance: K_i ∫e = f at rest
    np.testing.assert_allclose(5 * Kp * with_ki.controller_state[-1], FORCE, rtol=1e-5)
    assert with_ki.metrics["gains"]["Ki"] == pytest.approx((5 * Kp).tolist())


def test_computed_torque_keeps_m_inverse_f_over_kp_without_ki_and_none_with_it(robots):
    robot = robots.get("kelly_2dof")
    Kp = _gains("computed-torque")["Kp"]
    without = simulate(_scenario("computed-torque"))
    q = without.q[-1]
    # M̂(ddq_d - K_p e) + ... = M ddq - f at rest: e = M(q)⁻¹ f / K_p
    expected = np.linalg.solve(robot.mass_matrix(q), FORCE) / Kp
    np.testing.assert_allclose(q - without.q_d[-1], expected, rtol=1e-4)
    with_ki = simulate(_scenario("computed-torque", Ki=(5 * Kp).tolist()))  # per joint
    error = with_ki.q[-1] - with_ki.q_d[-1]
    assert np.all(np.abs(error) < 1e-6 * np.abs(expected)), error


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
@pytest.mark.parametrize("law", ["pd-gravity", "computed-torque"])
def test_the_compiled_loops_run_the_integral_as_the_python_path(monkeypatch, law, mode):
    scenario = _scenario(law, duration=0.5, Ki=50.0)
    if mode == "sampled":
        scenario["simulator"].update(mode="sampled", dt=1e-3, control_dt=1e-3)
    compiled = simulate(scenario)
    monkeypatch.setenv("ARSMC_COMPILED", "0")
    python = simulate(scenario)
    assert compiled.controller_state.shape[1] == 2
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        compiled.controller_state, python.controller_state, rtol=0, atol=1e-12
    )


def test_the_integral_stops_where_the_drive_clips_and_the_error_pushes_further():
    # joint 2's drive clips at 15 N m; 40 N m on it cannot be held, so its torque stays
    # at the limit and, without anti-windup, ∫e would grow for the whole run
    scenario = _scenario("pd-gravity", duration=4.0, Ki=200.0)
    scenario["plant"].update(disturbance_amplitude=[0.0, 40.0], saturation=True)
    clipped = simulate(scenario)
    tail = clipped.t >= 2.0
    assert np.all(np.abs(clipped.tau[tail, 1]) >= 15.0 - 1e-9)  # at the clip all along
    integral = clipped.controller_state[tail, 1]
    assert np.ptp(integral) < 1e-12  # frozen while the command is beyond the limit
    scenario["plant"]["saturation"] = False
    free = simulate(scenario)  # unclipped, the integral comes to hold it: K_i ∫e = f
    assert 200.0 * free.controller_state[-1, 1] == pytest.approx(40.0, rel=1e-3)


def test_the_integral_rate_is_e_except_beyond_the_limit_pushing_out():
    gains = np.zeros((5, 4))
    gains[4] = 10.0
    x = np.array([[1.0, -1.0, 1.0, -1.0]])  # e = x (q_d = 0)
    ref = np.zeros((3, 4))
    w = np.array([[11.0, 11.0, -11.0, -11.0]])
    dz = np.full((1, 4), np.nan)
    _integral_rate(x, ref, w, gains, dz)
    # w > limit and e < 0 (the integral raises w further): held; e > 0 brings it back
    np.testing.assert_array_equal(dz, [[1.0, 0.0, 0.0, -1.0]])
    _integral_rate(x, ref, np.full((1, 4), 9.0), gains, dz)
    np.testing.assert_array_equal(dz, x)  # inside the limit: always e
