"""The one place the regressor calls are made: every slot of every backend against
Pinocchio's own calls, and the identity it serves."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from arsmc import native
from arsmc.basis_regressor import kinematic_model
from arsmc.polarization import Polarization, gravity_free

BACKENDS = [False] + ([True] if native.available() else [])


@pytest.mark.parametrize("use_native", BACKENDS)
@pytest.mark.parametrize(("split", "gravity"), [(True, True), (False, True), (False, False)])
@pytest.mark.parametrize(("name", "batch"), [("kelly_2dof", 11), ("kinova", 3), ("panda", 1)])
def test_each_slot_is_pinocchios_call(robots, use_native, split, gravity, name, batch):
    robot = robots.get(name)
    model = kinematic_model(robot.model)
    pol = Polarization(model, batch, split, native=use_native, gravity=gravity)
    assert pol.backend == ("native" if use_native else "python")
    q, v_plus, v_minus, a = robot.random_states(batch, seed=batch)
    raw = pol.new_raw()
    pol.bind(q, v_plus, v_minus, a, raw)()
    free, full = gravity_free(model), model
    plus = free if split or not gravity else full
    zero = np.zeros(model.nv)
    for b in range(batch):
        expected = [
            pin.computeJointTorqueRegressor(plus, plus.createData(), q[b], v_plus[b], a[b]),
            pin.computeJointTorqueRegressor(free, free.createData(), q[b], v_minus[b], zero),
            pin.computeJointTorqueRegressor(full, full.createData(), q[b], zero, zero)
            if split
            else np.zeros_like(raw[b, 2]),
        ]
        for slot in range(3):
            np.testing.assert_allclose(raw[b, slot], expected[slot], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("use_native", BACKENDS)
def test_the_identity_gives_the_christoffel_term(robots, use_native):
    """A - B + C with v± = (dq ± dq_r)/2 is M ddq_r + C(q, dq) dq_r + g (decisions §13)."""
    robot = robots.get("ur5")
    model = kinematic_model(robot.model)
    pol = Polarization(model, 4, True, native=use_native)
    q, dq, dq_r, ddq_r = robot.random_states(4, seed=2)
    raw = pol.new_raw()
    pol.bind(q, 0.5 * (dq + dq_r), 0.5 * (dq - dq_r), ddq_r, raw)()
    pi = np.concatenate(
        [robot.model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    )
    for b in range(4):
        Y = raw[b, 0] - raw[b, 1] + raw[b, 2]
        tau = robot.mass_matrix(q[b]) @ ddq_r[b] + robot.coriolis_matrix(q[b], dq[b]) @ dq_r[b]
        np.testing.assert_allclose(Y @ pi, tau + robot.gravity(q[b]), rtol=1e-10, atol=1e-10)


@pytest.mark.skipif(
    not native.dynamics_available(), reason="the extension is not built with its one pass"
)
@pytest.mark.parametrize("split", [True, False])
@pytest.mark.parametrize("name", ["kelly_2dof", "panda", "kinova"])
def test_the_one_pass_is_the_difference_of_the_calls(robots, split, name):
    """arsmc_polarized (the compiled run loop's regressor): A - B of Pinocchio's calls
    in slot 0 to round-off, zeros in slot 1, the gravity call in slot 2."""
    robot = robots.get(name)
    model = kinematic_model(robot.model)
    pol = Polarization(model, 4, split, difference=True)
    assert pol.native is not None and pol.native.polarized and pol.native.polarized_agrees
    q, v_plus, v_minus, a = robot.random_states(4, seed=11)
    raw = pol.new_raw()
    pol.bind(q, v_plus, v_minus, a, raw)()
    free = gravity_free(model)
    plus = free if split else model
    zero = np.zeros(model.nv)
    for b in range(4):
        A = pin.computeJointTorqueRegressor(plus, plus.createData(), q[b], v_plus[b], a[b])
        B = pin.computeJointTorqueRegressor(free, free.createData(), q[b], v_minus[b], zero)
        scale = np.maximum(np.abs(A), np.abs(B)) + 1.0
        assert np.all(np.abs(raw[b, 0] - (A - B)) <= 1e-13 * scale)
        assert not np.any(raw[b, 1])
        if split:
            C = pin.computeJointTorqueRegressor(model, model.createData(), q[b], zero, zero)
            np.testing.assert_allclose(raw[b, 2], C, rtol=1e-13, atol=1e-13)
