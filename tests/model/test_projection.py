"""Adaptation that stays physical: the log-Cholesky map, its Jacobian, and a run."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from arsmc.core.errors import ConfigError
from arsmc.model.projection import (
    PhysicalProjection,
    _link,
    estimated_mass_matrix,
    log_cholesky,
    smallest_mass_eigenvalue,
)
from arsmc.run.scenario import apply_overrides, paper_scenario, resolve
from arsmc.run.simulation import build, simulate
from arsmc.signals.paper import GAINS, THETA0, paper_basis


def test_link_map_and_jacobian_are_pinocchios():
    rng = np.random.default_rng(2)
    for _ in range(5):
        phi = rng.normal(0.0, 0.7, 10)
        pi, dpi = np.zeros(10), np.zeros((10, 10))
        _link(phi, pi, dpi)
        reference = pin.LogCholeskyParameters(phi)
        np.testing.assert_allclose(pi, reference.toDynamicParameters(), atol=1e-13)
        np.testing.assert_allclose(dpi, reference.calculateJacobian(), atol=1e-12)
        inertia = pin.LogCholeskyParameters(rng.normal(0.0, 0.7, 10)).toInertia()
        back = pin.LogCholeskyParameters(log_cholesky(inertia.toDynamicParameters(), floor=0))
        np.testing.assert_allclose(
            back.toDynamicParameters(), inertia.toDynamicParameters(), atol=1e-12
        )


def test_the_map_covers_the_urdf_and_keeps_the_papers_coupling(robots):
    robot = robots.get("kelly_2dof")
    basis = paper_basis(robot)
    projection = PhysicalProjection(robot, basis, GAINS["gamma"])
    phi, theta, distance = projection.initial(basis.values)
    assert distance[0] < 1e-12
    np.testing.assert_allclose(theta[0], basis.values, rtol=1e-12)
    J = projection.jacobian(phi[0])
    h = 1e-6
    numeric = np.array(
        [
            (projection.theta(phi[0] + h * e) - projection.theta(phi[0] - h * e)) / (2 * h)
            for e in np.eye(projection.size)
        ]
    ).T
    np.testing.assert_allclose(J, numeric, atol=1e-7)
    # the paper's θ̂(0) breaks θ5 = g θ2 / l1 slightly: it starts from the closest point
    _, start, distance = projection.initial(THETA0)
    assert 1e-6 < distance[0] < 1e-3
    ratio = start[0][6] / start[0][1]
    assert ratio == pytest.approx(basis.values[6] / basis.values[1], rel=1e-9)
    # an interior direction passes unchanged; one that breaks the coupling does not
    d = np.zeros((1, basis.size))
    d[0, 0] = 1.0
    dtheta, dphi = np.zeros_like(d), np.zeros((1, projection.size))
    projection.derivative(theta, phi, d, dtheta, dphi)
    np.testing.assert_allclose(dtheta, d, atol=1e-3)
    d = np.zeros((1, basis.size))
    d[0, 6] = 1.0
    projection.derivative(theta, phi, d, dtheta, dphi)
    assert dtheta[0, 6] / dtheta[0, 1] == pytest.approx(basis.values[6] / basis.values[1], rel=1e-6)


def test_estimated_mass_matrix_is_pinocchios_at_the_true_parameters(robots):
    robot = robots.get("kelly_2dof")
    basis = paper_basis(robot)
    regressor = robot.regressor_function(split_gravity=basis.split_gravity)
    for q in np.random.default_rng(0).uniform(-3, 3, (4, 2)):
        np.testing.assert_allclose(
            estimated_mass_matrix(regressor, basis, q, basis.values),
            robot.mass_matrix(q),
            atol=1e-12,
        )


def test_physical_option_keeps_the_model_positive_definite():
    """Case (a), 2 s: M̂(q, θ̂) loses positive definiteness within 0.1 s with the
    published law, never with the option; θ̂ stays on Φ(φ)."""
    overrides = ["simulator.duration=2.0", "simulator.output_dt=0.01"]
    scenario = resolve(apply_overrides(paper_scenario("a"), overrides))
    plain = simulate(scenario)
    physical = simulate(resolve(apply_overrides(scenario, ["controller.physical=true"])))
    robot = plain.load_robot()
    basis = paper_basis(robot)
    lowest_plain = smallest_mass_eigenvalue(robot, basis, plain.q, plain.theta_hat, every=1)
    lowest = smallest_mass_eigenvalue(robot, basis, physical.q, physical.theta_hat, every=1)
    assert np.mean(lowest_plain <= 0) > 0.5
    assert np.all(lowest > 0)
    experiment = build(resolve(apply_overrides(scenario, ["controller.physical=true"])))
    witness = physical.controller_state[:, experiment.controller.layout.slices["physical_witness"]]
    projection = experiment.controller.projection
    for k in (0, len(physical.t) // 2, -1):
        np.testing.assert_allclose(
            projection.theta(witness[k]), physical.theta_hat[k], rtol=1e-6, atol=1e-6
        )
    tail = np.abs(physical.q_coordinates - physical.q_d)[-50:].max(axis=0)
    tail_plain = np.abs(plain.q_coordinates - plain.q_d)[-50:].max(axis=0)
    assert np.all(tail < 1.2 * tail_plain + 0.01)
    with pytest.raises(ConfigError, match=r"controller\.physical: unknown key"):
        build(resolve({"controller": {"name": "computed-torque", "physical": True}}))


@pytest.mark.parametrize("robot_name", ["kelly_2dof", "panda"])
def test_the_projected_derivative_is_the_damped_least_squares_step(robot_name):
    """dφ = (Jᵀ W J + diag μ)⁻¹ Jᵀ W d, scaled to the rate; dθ̂ = J dφ + k_c (Φ - θ̂); at
    random witnesses and laws' derivatives. The kernel solves the normal equations by its
    own Cholesky factor: its residual is round-off (backward error under 1e-12), and it
    agrees with NumPy's solve to what the matrix's condition number allows."""
    from arsmc.model import projection as module

    scenario = {"controller": {"physical": True}}
    if robot_name != "kelly_2dof":
        scenario["robot"] = {"source": robot_name}
    experiment = build(resolve(scenario))
    projection = experiment.controller.projection
    rng = np.random.default_rng(3)
    B = 3
    start = experiment.controller.witness0[:1]  # the run's own φ(0), where μ is set
    phi = start + rng.normal(0.0, 0.2, (B, projection.size))
    theta = np.array([projection.theta(row) for row in phi]) + rng.normal(0, 1e-3, (B, 1))
    W = projection._weight
    for size in (1e-3, 1e3):  # below and above the rate limit
        d = rng.normal(0.0, size, theta.shape)
        dtheta, dphi = np.zeros_like(theta), np.zeros_like(phi)
        projection.derivative(theta, phi, d, dtheta, dphi)
        for b in range(B):
            J = projection.jacobian(phi[b])
            A = J.T @ (W[:, None] * J) + np.diag(projection._mu)
            rhs = J.T @ (W * d[b])
            exact = np.linalg.solve(A, rhs)
            scale = min(1.0, module._RATE / np.abs(exact).max())
            assert abs(np.abs(dphi[b]).max() - module._RATE) < 1e-9 * module._RATE or scale == 1
            step = dphi[b] / scale  # the solve, before the rate's scaling
            residual = np.linalg.norm(A @ step - rhs)
            norm = np.linalg.norm(A, 2) * np.linalg.norm(step) + np.linalg.norm(rhs)
            assert residual <= 1e-12 * norm
            condition = np.linalg.cond(A)
            np.testing.assert_allclose(
                step, exact, rtol=0, atol=100 * condition * 2.2e-16 * np.abs(exact).max()
            )
            expected = J @ dphi[b] + module._CORRECTION * (projection.theta(phi[b]) - theta[b])
            np.testing.assert_allclose(
                dtheta[b], expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max()
            )
