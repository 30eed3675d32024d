"""Adaptation that stays physical: θ̂ kept on the physically consistent parameters.

The published θ̂ law (eq. (11)) and the classic gradient laws move θ̂ anywhere: on the
paper's arm over 80 s θ̂ leaves every set of masses and inertias, and the model's
M̂(q, θ̂) stops being positive definite (docs/method.md). This module keeps θ̂ on the
image of a map that only produces physical arms:

    θ̂ = Φ(φ) = K π(φ),

φ the log-Cholesky parameters of every link (Rucker and Wensing 2022; Pinocchio's
``LogCholeskyParameters``): any φ gives a pseudo-inertia J = U Uᵀ that is positive
definite, i.e. a positive mass, a positive definite rotational inertia obeying the
triangle inequality; viscous (and Coulomb) coefficients are exp(φ_f) > 0; K maps the
standard parameters π to the controller's basis (:class:`~arsmc.model.basis.ParameterBasis`;
a basis with gravity split off uses the same π for both copies, so the paper's θ5 stays
g θ2 / l1). Any physically consistent π gives a positive definite M(q), so M̂ stays
positive definite along the run.

The law's own derivative d = dθ̂/dt is projected onto the tangent of that set in the
metric of γ⁻¹ (the metric of the Lyapunov function's θ̃ᵀγ⁻¹θ̃ term), by damped
weighted least squares:

    dφ/dt = (Jᵀ W J + diag μ)⁻¹ Jᵀ W d,    dθ̂/dt = J dφ/dt + k_c (Φ(φ) - θ̂),

J = ∂Φ/∂φ, W = γ⁻¹. In the interior J J⁺ d = d for every direction the set allows;
μ (diagonal, 1e-4 of Jᵀ W J's diagonal at the start) slows θ̂ smoothly where a mass or a
principal inertia heads to zero, instead of letting φ run to -∞; the whole dφ/dt is
scaled down where its largest entry would exceed ρ = 20 1/s (the law's first instants
on the paper's arm ask for far more); k_c pulls the
integrated θ̂ back onto Φ(φ) against the integrator's round-off. The witness φ is
part of the controller's integrated state.

:func:`estimated_mass_matrix` gives M̂(q, θ̂) from the regressor, for measuring PD-ness.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba
import numpy as np
import pinocchio as pin

from ..core.errors import ConfigError
from .regressor import standard_parameters

if TYPE_CHECKING:
    from ..core.arrays import ArrayLike, FloatArray
    from .basis import ParameterBasis
    from .basis_regressor import SlotineLiRegressor
    from .robot import Robot

_I3 = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
"""(row, column) of Ixx, Ixy, Iyy, Ixz, Iyz, Izz in the 3 x 3 inertia."""


@numba.njit(cache=True)
def _link(phi, pi, dpi):  # pragma: no cover - compiled
    """π (10,) and ∂π/∂φ (10, 10) of one link from its log-Cholesky φ (10,).

    U = e^α [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]],
    pseudo-inertia P = U Uᵀ = [[Σ, h], [hᵀ, m]], I = tr(Σ) 1 - Σ; ∂P = ∂U Uᵀ + U ∂Uᵀ.
    The products and copies are loops: an array assigned to a slice (``a[:] = b``) costs
    Numba 4-5 s to compile (its broadcasting and shape-error code), once per kernel.
    """
    scale = math.exp(phi[0])
    U = np.zeros((4, 4))
    U[0, 0], U[1, 1], U[2, 2], U[3, 3] = math.exp(phi[1]), math.exp(phi[2]), math.exp(phi[3]), 1.0
    U[0, 1], U[1, 2], U[0, 2] = phi[4], phi[5], phi[6]
    U[0, 3], U[1, 3], U[2, 3] = phi[7], phi[8], phi[9]
    U *= scale
    where = ((0, 0), (0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
    P = np.zeros((4, 4))
    dU = np.zeros((4, 4))
    out = np.zeros(10)
    for k in range(11):
        if k > 0:
            dU[:, :] = 0.0
            if k == 1:
                for i in range(4):
                    for j in range(4):
                        dU[i, j] = U[i, j]
            else:
                r, c = where[k - 1]
                dU[r, c] = U[r, c] if k <= 4 else scale
        for i in range(4):
            for j in range(4):
                total = 0.0
                for m in range(4):
                    if k == 0:
                        total += U[i, m] * U[j, m]
                    else:
                        total += dU[i, m] * U[j, m] + U[i, m] * dU[j, m]
                P[i, j] = total
        trace = P[0, 0] + P[1, 1] + P[2, 2]
        out[0] = P[3, 3]
        out[1], out[2], out[3] = P[0, 3], P[1, 3], P[2, 3]
        out[4] = trace - P[0, 0]
        out[5] = -P[0, 1]
        out[6] = trace - P[1, 1]
        out[7] = -P[0, 2]
        out[8] = -P[1, 2]
        out[9] = trace - P[2, 2]
        for r in range(10):
            if k == 0:
                pi[r] = out[r]
            else:
                dpi[r, k - 1] = out[r]


@numba.njit(cache=True)
def _map(phi, spec, K, theta, J):  # pragma: no cover - compiled
    """Φ(φ) and ∂Φ/∂φ into theta (p,) and J (p, size)."""
    entries, gravity_copy, links = spec
    size = phi.shape[0]
    n_full = K.shape[1]
    pi = np.zeros(n_full)
    dpi = np.zeros((n_full, size))
    local = np.zeros(10)
    link_pi = np.zeros(10)
    link_dpi = np.zeros((10, 10))
    for link in range(links):
        local[:] = 0.0
        for c in range(size):
            if entries[0, c] == link:
                local[entries[1, c]] = phi[c]
        _link(local, link_pi, link_dpi)
        for copy in range(2):
            if copy == 1 and gravity_copy < 0:
                break
            base = 10 * link + (gravity_copy if copy == 1 else 0)
            for r in range(10):
                pi[base + r] = link_pi[r]
                for c in range(size):
                    if entries[0, c] == link:
                        dpi[base + r, c] = link_dpi[r, entries[1, c]]
    for c in range(size):
        if entries[0, c] < 0:
            value = math.exp(phi[c])
            pi[entries[1, c]] = value
            dpi[entries[1, c], c] = value
    for r in range(K.shape[0]):  # theta = K pi, J = K dpi (loops: see _link)
        total = 0.0
        for m in range(n_full):
            total += K[r, m] * pi[m]
        theta[r] = total
        for c in range(size):
            total = 0.0
            for m in range(n_full):
                total += K[r, m] * dpi[m, c]
            J[r, c] = total


@numba.njit(cache=True)
def _cholesky_solve(A, rhs, L, x):  # pragma: no cover - compiled
    """x = A⁻¹ rhs for a symmetric positive definite A (n, n), by its Cholesky factor L
    (lower, overwritten). Loops, not ``np.linalg.solve``: LAPACK's wrapper and its
    checks took Numba about 10 s to compile."""
    n = rhs.shape[0]
    for j in range(n):
        total = A[j, j]
        for k in range(j):
            total -= L[j, k] * L[j, k]
        if not total > 0.0:
            raise ValueError("the projection's normal matrix is not positive definite")
        L[j, j] = math.sqrt(total)
        for i in range(j + 1, n):
            total = A[i, j]
            for k in range(j):
                total -= L[i, k] * L[j, k]
            L[i, j] = total / L[j, j]
    for i in range(n):  # L y = rhs
        total = rhs[i]
        for k in range(i):
            total -= L[i, k] * x[k]
        x[i] = total / L[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        total = x[i]
        for k in range(i + 1, n):
            total -= L[k, i] * x[k]
        x[i] = total / L[i, i]


@numba.njit(cache=True)
def _project(theta, phi, d, spec, K, W, mu, rate, correction, dtheta, dphi):  # pragma: no cover
    """dφ = (Jᵀ W J + diag μ)⁻¹ Jᵀ W d, scaled to at most ``rate``; dθ̂ = J dφ + k_c (Φ - θ̂).

    Jᵀ W J + diag μ is positive definite (W = γ⁻¹ > 0, μ > 0 once the projection has
    started), so it is solved by its Cholesky factor."""
    p, size = K.shape[0], phi.shape[1]
    mapped = np.zeros(p)
    J = np.zeros((p, size))
    A = np.zeros((size, size))
    L = np.zeros((size, size))
    rhs = np.zeros(size)
    step = np.zeros(size)
    for b in range(theta.shape[0]):
        _map(phi[b], spec, K, mapped, J)
        for i in range(size):  # A = Jᵀ W J + diag μ, rhs = Jᵀ W d (loops: see _link)
            total = 0.0
            for r in range(p):
                total += J[r, i] * W[r] * d[b, r]
            rhs[i] = total
            for j in range(i + 1):
                total = 0.0
                for r in range(p):
                    total += J[r, i] * W[r] * J[r, j]
                A[i, j] = total
                A[j, i] = total
            A[i, i] += mu[i]
        _cholesky_solve(A, rhs, L, step)
        fastest = 0.0
        for c in range(size):
            fastest = max(fastest, abs(step[c]))
        scale = rate / fastest if fastest > rate else 1.0
        for c in range(size):
            step[c] *= scale
            dphi[b, c] = step[c]
        for r in range(p):
            total = correction * (mapped[r] - theta[b, r])
            for c in range(size):
                total += J[r, c] * step[c]
            dtheta[b, r] = total


__all__ = [
    "PhysicalProjection",
    "estimated_mass_matrix",
    "log_cholesky",
    "smallest_mass_eigenvalue",
]

_N_LINK = 10
_CORRECTION = 100.0
"""k_c [1/s]: pull of the integrated θ̂ back onto Φ(φ)."""
_RATE = 20.0
"""ρ [1/s]: the fastest rate of any φ entry (a mass or inertia changes by at most a
factor e^(ρ dt) per step; the published law's first instants would otherwise ask for
factors of e^5 per millisecond, which no fixed step integrates)."""
_DAMPING = 1e-4
"""μ_k as a fraction of the k-th diagonal entry of Jᵀ W J at φ(0)."""


def log_cholesky(dynamic_parameters: np.ndarray, floor: float = 1e-9) -> np.ndarray:
    """φ (10,) of one link from its 10 dynamic parameters (m, m c, I about the joint).

    A pseudo-inertia that is only semidefinite (a point mass, a thin rod) is lifted by
    ``floor`` times its largest entry on the diagonal first.
    """
    inertia = pin.Inertia.FromDynamicParameters(np.asarray(dynamic_parameters, dtype=float))
    P = inertia.toPseudoInertia().toMatrix()
    P = P + floor * max(np.abs(P).max(), 1e-12) * np.eye(4)
    L = np.linalg.cholesky(P[::-1, ::-1])
    U = L[::-1, ::-1]
    alpha = np.log(U[3, 3])
    V = U / U[3, 3]
    return np.array(
        [
            alpha,
            np.log(V[0, 0]),
            np.log(V[1, 1]),
            np.log(V[2, 2]),
            V[0, 1],
            V[1, 2],
            V[0, 2],
            V[0, 3],
            V[1, 3],
            V[2, 3],
        ]
    )


class PhysicalProjection:
    """The map Φ, its Jacobian, and the projected derivative, for one basis.

    Args:
        robot: The arm (its URDF parameters set the zero pattern and the start).
        basis: The controller's basis.
        gamma: The law's adaptation gains γ (p,): the projection's metric.

    Raises:
        ConfigError: The basis assumes zeros (known-zero parameters of the URDF) that a
            log-Cholesky link cannot keep zero.
    """

    def __init__(self, robot: Robot, basis: ParameterBasis, gamma: ArrayLike) -> None:
        model = robot.model
        self.basis = basis
        self.links = model.njoints - 1
        nv = robot.nv
        self.nv = nv
        pi = standard_parameters(model, robot.damping, robot.coulomb, basis.split_gravity)
        self._n_rigid = _N_LINK * self.links
        self._offset_friction = self._n_rigid * (2 if basis.split_gravity else 1)
        used = np.any(basis.to_basis[:, self._offset_friction :] != 0, axis=0)
        self._friction_cols = np.nonzero(used)[0]
        self._pi_urdf = pi
        phis = [log_cholesky(pi[_N_LINK * i : _N_LINK * (i + 1)]) for i in range(self.links)]
        # off-diagonal log-Cholesky entries the URDF has at zero stay zero: that keeps the
        # URDF's known-zero parameters zero for the usual patterns (checked below)
        free = []
        for i, phi in enumerate(phis):
            for k in range(_N_LINK):
                if k < 4 or abs(phi[k]) > 1e-12:
                    free.append(_N_LINK * i + k)
        self._free = np.array(free, dtype=int)
        self.size = len(free) + len(self._friction_cols)
        self._phi_urdf = np.concatenate(phis)
        # spec rows: for each φ entry, its link (-1: friction) and its entry (or the
        # friction column of π); then where the rigid block and its gravity copy start
        n_free = len(free)
        spec = np.zeros((2, self.size), dtype=np.int64)
        spec[0, :n_free] = self._free // _N_LINK
        spec[1, :n_free] = self._free % _N_LINK
        spec[0, n_free:] = -1
        spec[1, n_free:] = self._offset_friction + self._friction_cols
        self._spec = (spec, self._n_rigid if basis.split_gravity else -1, self.links)
        self._K = np.array(basis.to_basis, dtype=float)  # writeable: one compiled signature
        self._check_zero_pattern(pi)
        gamma = np.asarray(gamma, dtype=float)
        self._weight = 1.0 / np.maximum(gamma, 1e-9 * max(gamma.max(), 1e-300))
        self._mu = None

    # -- the map ---------------------------------------------------------------------
    def map(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Φ(φ) (p,), J = ∂Φ/∂φ (p, size)) for one witness φ (size,)."""
        theta = np.zeros(self.basis.size)
        J = np.zeros((self.basis.size, self.size))
        _map(np.asarray(phi, dtype=float), self._spec, self._K, theta, J)
        return theta, J

    def theta(self, phi: np.ndarray) -> np.ndarray:
        """Φ(φ) = K π(φ), in the controller's basis."""
        return self.map(phi)[0]

    def jacobian(self, phi: np.ndarray) -> np.ndarray:
        """J = ∂Φ/∂φ (p, size)."""
        return self.map(phi)[1]

    # -- start -------------------------------------------------------------------------
    def initial(self, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(φ(0), Φ(φ(0)), relative distance) for θ̂(0) (B, p), one row per run.

        φ(0) is the closest physical point to θ̂(0) in the γ⁻¹ metric, from the URDF's
        φ scaled to θ̂(0)'s size. A physical θ̂(0) is reached to solver precision; an
        unphysical one (the paper's θ̂(0) breaks θ5 = g θ2 / l1 by 0.5 %) starts from
        the closest physical point, and the distance says by how much.
        """
        theta0 = np.atleast_2d(np.asarray(theta0, dtype=float))
        start = np.concatenate([self._phi_urdf[self._free], np.log(self._friction_values())])
        rows, projected, distance = [], [], []
        sqrt_w = np.sqrt(self._weight)
        values = self.basis.values
        for target in theta0:
            scale = float(np.dot(target, values) / max(np.dot(values, values), 1e-300))
            guess = start.copy()
            if scale > 0:
                guess[: len(self._free)] = self._scaled(guess[: len(self._free)], scale)
                guess[len(self._free) :] += np.log(scale)
            import scipy.optimize  # only a fit needs it

            fit = scipy.optimize.least_squares(
                lambda phi, t=target: sqrt_w * (self.theta(phi) - t),
                guess,
                jac=lambda phi: sqrt_w[:, None] * self.jacobian(phi),
                xtol=1e-15,
                ftol=1e-15,
                gtol=1e-15,
                max_nfev=200,
            )
            theta = self.theta(fit.x)
            rows.append(fit.x)
            projected.append(theta)
            distance.append(
                float(np.linalg.norm(theta - target) / max(np.linalg.norm(target), 1e-300))
            )
        J0 = self.jacobian(rows[0])
        diagonal = np.einsum("ij,i,ij->j", J0, self._weight, J0)
        self._mu = _DAMPING * np.maximum(diagonal, 1e-12 * max(diagonal.max(), 1e-300))
        return np.array(rows), np.array(projected), np.array(distance)

    def _scaled(self, rigid_free: np.ndarray, scale: float) -> np.ndarray:
        """All masses and inertias times ``scale``: α += log(scale)/2 per link."""
        out = rigid_free.copy()
        alpha_positions = [c for c, index in enumerate(self._free) if index % _N_LINK == 0]
        out[alpha_positions] += 0.5 * np.log(scale)
        return out

    def _friction_values(self) -> np.ndarray:
        values = self._pi_urdf[self._offset_friction + self._friction_cols]
        return np.maximum(values, 1e-9)

    # -- the projected derivative --------------------------------------------------------
    def derivative(
        self,
        theta: np.ndarray,
        phi: np.ndarray,
        d: np.ndarray,
        dtheta: FloatArray,
        dphi: FloatArray,
    ) -> None:
        """dθ̂/dt and dφ/dt (B rows) from the law's own derivative d (B, p)."""
        mu = self._mu if self._mu is not None else np.zeros(self.size)
        _project(
            theta, phi, d, self._spec, self._K, self._weight, mu, _RATE, _CORRECTION, dtheta, dphi
        )

    def _check_zero_pattern(self, pi: np.ndarray) -> None:
        rng = np.random.default_rng(0)
        n_rigid = self._n_rigid
        known_zero = np.nonzero(pi[:n_rigid] == 0.0)[0]
        used = np.nonzero(np.any(self.basis.to_basis[:, :n_rigid] != 0, axis=0))[0]
        for _ in range(3):
            phi = self._phi_urdf[self._free] + rng.normal(0, 0.3, len(self._free))
            rigid = np.zeros(self._n_rigid)
            rigid[self._free] = phi
            values = np.concatenate(
                [
                    pin.LogCholeskyParameters(
                        rigid[_N_LINK * i : _N_LINK * (i + 1)]
                    ).toDynamicParameters()
                    for i in range(self.links)
                ]
            )
            broken = [k for k in known_zero if abs(values[k]) > 1e-9 and k not in used]
            if broken:
                raise ConfigError(
                    "controller.physical",
                    "this arm's URDF has zero inertial parameters in a pattern a "
                    "log-Cholesky link cannot keep at zero; use controller.basis = 'base' "
                    "on a URDF without exact zeros",
                )


def estimated_mass_matrix(
    regressor: SlotineLiRegressor, basis: ParameterBasis, q: np.ndarray, theta: np.ndarray
) -> np.ndarray:
    """M̂(q, θ̂) (nv, nv): columns Y(q, 0, 0, e_k) θ̂ - Y(q, 0, 0, 0) θ̂ in the basis."""
    nv = regressor.model.nv
    zero = np.zeros(nv)
    gravity = basis.project(regressor(q, zero, zero, zero)) @ theta
    columns = [
        basis.project(regressor(q, zero, zero, np.eye(nv)[k])) @ theta - gravity for k in range(nv)
    ]
    M = np.array(columns).T
    return 0.5 * (M + M.T)


def smallest_mass_eigenvalue(
    robot: Robot, basis: ParameterBasis, q: np.ndarray, theta: np.ndarray, every: int = 10
) -> np.ndarray:
    """The smallest eigenvalue of M̂(q_k, θ̂_k) at every ``every``-th sample (K,) [kg m²]."""
    regressor = robot.regressor_function(split_gravity=basis.split_gravity)
    values = []
    for k in range(0, len(q), every):
        if not (np.all(np.isfinite(q[k])) and np.all(np.isfinite(theta[k]))):
            values.append(np.nan)
            continue
        values.append(
            np.linalg.eigvalsh(estimated_mass_matrix(regressor, basis, q[k], theta[k]))[0]
        )
    return np.array(values)
