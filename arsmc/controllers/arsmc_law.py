"""The paper's adaptive robust sliding-mode law, eqs. (4)-(13), as published.

    u = Y(q, dq, dq_r, ddq_r) θ̂ - K_p S - K_D dS - F_est                      (10)
    dθ̂/dt    = -(γ/λ_min) Yᵀ diag(sign(Y θ̂)) |S|                            (11)
    dF_est/dt = -(Γ/λ_min) diag(sign(E)) |S|,    E = F_est - F̃               (11, 12)

The K_D dS term feeds back the acceleration: u = w - K_D ddq with
w = Y θ̂ - K_p S + K_D ddq_r - F_est (decisions §4). sign(E) needs the true perturbation
F̃, which a real robot does not measure (decisions §3); the estimator provides it:
``oracle`` (the simulator's true F̃; simulation only) or ``observer`` (a momentum
observer's residual r on the controller's own model, E ≈ F_est - r).

λ_min is a positive design constant. The paper defines it as the smallest eigenvalue
of μ_m I + K_D (at least 70 for its gains), but its published figures are reached
only with λ_min near 1 (decisions §2); the default is 1.
"""

from __future__ import annotations

from typing import ClassVar

import numba
import numpy as np

from ..errors import ConfigError
from .adaptive import AdaptiveSliding
from .gains import diagonal, positive_scalar
from .observer import MomentumObserver

__all__ = ["ArsmcController"]

ESTIMATORS = ("oracle", "observer")


@numba.njit(cache=True)
def _arsmc_law(Y, z, dz, at, e, S, ddq_r, target, joint, rate_theta, w):  # pragma: no cover
    """w and dz of eqs. (10)-(11); ``at`` = offsets of ∫e, θ̂, F_est in z; ``joint`` =
    rows K_p, K_D, Γ/λ_min."""
    B, n, p = Y.shape
    i_int, i_theta, i_F = at[0], at[1], at[2]
    y_theta = np.empty(n)
    for b in range(B):
        for i in range(n):
            acc = 0.0
            for c in range(p):
                acc += Y[b, i, c] * z[b, i_theta + c]
            y_theta[i] = acc
            w[b, i] = acc - joint[0, i] * S[b, i] + joint[1, i] * ddq_r[b, i] - z[b, i_F + i]
            dz[b, i_int + i] = e[b, i]
        for c in range(p):
            acc = 0.0
            for i in range(n):
                sgn = (y_theta[i] > 0.0) - (y_theta[i] < 0.0)
                acc += Y[b, i, c] * sgn * abs(S[b, i])
            dz[b, i_theta + c] = -rate_theta[c] * acc
        for i in range(n):
            E = z[b, i_F + i] - target[b, i]
            sgn = (E > 0.0) - (E < 0.0)
            dz[b, i_F + i] = -joint[2, i] * sgn * abs(S[b, i])


class ArsmcController(AdaptiveSliding):
    """The paper's law (``arsmc``).

    Args:
        robot: The arm (kinematics and sizes only).
        basis: Coordinates of θ̂ (the paper's θ for its arm, decisions §10).
        theta0: θ̂(0), (p,) or (B, p).
        Lambda, beta, Kp, KD, Gamma: Per-joint diagonals.
        gamma: Per-parameter diagonal, (p,).
        lambda_min: The positive scalar λ_min of (11).
        estimator: ``"oracle"`` or ``"observer"``.
        observer_gain: K_O per joint [1/s] (observer only).
        F0: F_est(0) [N m]; zero by default.
        batch: Number of runs.
        coulomb_smoothing: tanh scale of the regressor's Coulomb columns [rad/s].
    """

    name: ClassVar[str] = "arsmc"
    switching_parts: ClassVar[tuple[str, ...]] = ("theta_hat", "F_est")
    """State parts that change as sign(·)|S|: no first-order part on S = 0 (the
    realizability test holds them, decisions §14)."""

    def __init__(
        self,
        robot,
        basis,
        theta0,
        *,
        Lambda,
        beta,
        Kp,
        KD,
        Gamma,
        gamma,
        lambda_min: float = 1.0,
        estimator: str = "oracle",
        observer_gain=100.0,
        F0=0.0,
        batch: int = 1,
        coulomb_smoothing: float = 0.0,
    ) -> None:
        super().__init__(
            robot,
            basis,
            theta0,
            Lambda=Lambda,
            beta=beta,
            batch=batch,
            coulomb_smoothing=coulomb_smoothing,
        )
        nv, p = robot.nv, basis.size
        self.Kp = diagonal("controller.Kp", Kp, nv)
        self.KD = diagonal("controller.KD", KD, nv, allow_zero=True)
        self.Gamma = diagonal("controller.Gamma", Gamma, nv)
        self.gamma = diagonal("controller.gamma", gamma, p, allow_zero=True)
        self.lambda_min = positive_scalar("controller.lambda_min", lambda_min)
        if estimator not in ESTIMATORS:
            raise ConfigError(
                "controller.estimator", f"expected one of {ESTIMATORS}, got '{estimator}'"
            )
        self.estimator = estimator
        self.F0 = np.broadcast_to(np.asarray(F0, dtype=float), (self.batch, nv)).copy()
        self.acceleration_gain = self.KD
        self._rate_theta = self.gamma / self.lambda_min
        self._rate_F = self.Gamma / self.lambda_min
        parts = [("F_est", nv)]
        self.observer: MomentumObserver | None = None
        if estimator == "observer":
            self.observer = MomentumObserver(
                self.regressor, diagonal("controller.observer_gain", observer_gain, nv)
            )
            parts += [("observer_integral", nv), ("observer_p0", nv)]
            self.torque_input = "observer_integral"
        else:
            self.needs_perturbation = True
        self._set_layout(*parts)
        self._joint_gains = np.stack([self.Kp, self.KD, self._rate_F])

    def initial_state(self, q0: np.ndarray, dq0: np.ndarray) -> np.ndarray:
        z = self._zero_state_with_theta0()
        z[:, self.layout.slices["F_est"]] = self.F0
        if self.observer is not None:
            z[:, self.layout.slices["observer_p0"]] = self.observer.initial_momentum(
                q0, dq0, self.theta0
            )
        return z

    def _bind_estimate(self, io, target):
        if self.observer is None:
            return None
        sl = self.layout.slices
        z, dz = io.z, io.dz
        return self.observer.bind(
            io.q,
            io.dq,
            z[:, sl["theta_hat"]],
            z[:, sl["observer_integral"]],
            z[:, sl["observer_p0"]],
            target,
            dz[:, sl["observer_integral"]],
        )

    def _bind_law(self, Y, io, target):
        s = self.surface
        e, S, ddq_r = s.e, io.S, s.ddq_r
        z, dz, w = io.z, io.dz, io.w
        offsets, joint, rate = self._offsets, self._joint_gains, self._rate_theta

        def law():
            _arsmc_law(Y, z, dz, offsets, e, S, ddq_r, target, joint, rate, w)

        return law
