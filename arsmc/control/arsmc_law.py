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

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numba
import numpy as np

from ..core.config import JOINTS, NUMBER, TEXT, choice, joints, number, option, parameters
from .adaptive import AdaptiveSliding, SlidingConfig
from .observer import MomentumObserver

if TYPE_CHECKING:
    from ..core.arrays import FloatArray
    from ..model.robot import Robot

__all__ = ["ArsmcConfig", "ArsmcController"]

ESTIMATORS = ("oracle", "observer")


@numba.njit(cache=True)
def arsmc_law(Y, z, dz, at, e, S, ddq_r, target, joint, rate_theta, w):  # pragma: no cover
    """w and dz of eqs. (10)-(11); ``at`` = offsets of ∫e, θ̂, F_est in z; ``joint`` =
    rows K_p, K_D, Γ/λ_min; ``rate_theta`` γ/λ_min (the laws' common kernel signature,
    see :mod:`arsmc.sim.compiled`)."""
    B, n, p = Y.shape
    i_int, i_theta, i_F = at[0], at[1], at[2]
    for b in range(B):
        for c in range(p):
            dz[b, i_theta + c] = 0.0
        for i in range(n):
            acc = 0.0
            for c in range(p):
                acc += Y[b, i, c] * z[b, i_theta + c]
            w[b, i] = acc - joint[0, i] * S[b, i] + joint[1, i] * ddq_r[b, i] - z[b, i_F + i]
            dz[b, i_int + i] = e[b, i]
            # sign(Y θ̂)_i |S_i| into each parameter's sum, joint by joint (no array of
            # its own: the compiled loop has no reference counts, so it cannot allocate)
            sgn = (acc > 0.0) - (acc < 0.0)
            for c in range(p):
                dz[b, i_theta + c] += Y[b, i, c] * sgn * abs(S[b, i])
        for c in range(p):
            dz[b, i_theta + c] = -rate_theta[c] * dz[b, i_theta + c]
        for i in range(n):
            E = z[b, i_F + i] - target[b, i]
            sgn = (E > 0.0) - (E < 0.0)
            dz[b, i_F + i] = -joint[2, i] * sgn * abs(S[b, i])


@dataclass(frozen=True, eq=False)
class ArsmcConfig(SlidingConfig):
    """The paper's law (``controller.name = "arsmc"``), eqs. (10)-(12).

    Attributes:
        Lambda, beta, basis, theta0, theta0_scale, coulomb_smoothing: As for every
            sliding law (:class:`~arsmc.control.adaptive.SlidingConfig`).
        Kp: Diagonal of K_p [N m s/rad].
        KD: Diagonal of K_D, the acceleration feedback [N m s²/rad] (decisions §4).
        Gamma: Diagonal of Γ, the F_est adaptation rate [N m/rad].
        gamma: Diagonal of γ, the θ̂ adaptation rate, one per parameter of the basis;
            None: 0.02 |θ̂(0)| per parameter (:func:`~arsmc.control.gains.adaptation_rates`).
        lambda_min: λ_min of eq. (11) [-] (decisions §2).
        estimator: Where sign(E) comes from: ``oracle`` or ``observer`` (decisions §3).
        observer_gain: The observer's K_O per joint [1/s] (only with the observer).
        F0: F_est(0) [N m].
    """

    label: ClassVar[str] = "the arsmc law"

    Kp: np.ndarray = option("diagonal of K_p [N m s/rad]", JOINTS, joints("positive"))
    KD: np.ndarray = option("diagonal of K_D [N m s^2/rad]", JOINTS, joints("non-negative"))
    Gamma: np.ndarray = option(
        "diagonal of Γ, F_est adaptation [N m/rad]", JOINTS, joints("positive")
    )
    gamma: np.ndarray | None = option(
        "diagonal of γ, θ̂ adaptation, one per parameter",
        JOINTS,
        parameters("non-negative"),
        derived="0.02 |θ̂(0)|",
    )
    lambda_min: float = option("λ_min of eq. (11) [-]", NUMBER, number("positive"))
    estimator: str = option("oracle | observer", TEXT, choice(*ESTIMATORS))
    observer_gain: np.ndarray | None = option(
        "observer: K_O per joint [1/s]",
        JOINTS,
        joints("positive"),
        only={"estimator": ("observer",)},
    )
    F0: np.ndarray = option("F_est(0) [N m]", JOINTS, joints())

    @property
    def uses_perturbation(self) -> bool:
        return self.estimator == "oracle"

    @classmethod
    def defaults(cls, robot: Any) -> dict[str, Any]:
        own = {"lambda_min": 1.0, "estimator": "oracle", "observer_gain": 100.0, "F0": 0.0}
        return {**own, **super().defaults(robot)}  # the shared gains, the paper's on its arm


class ArsmcController(AdaptiveSliding):
    """The paper's law (``arsmc``); see :class:`ArsmcConfig` for its gains.

    Args:
        robot: The arm (kinematics and sizes only).
        config: Its configuration; None: the defaults on ``robot``.
        batch: Number of runs.
        theta0: Per-run θ̂(0) (B, p), overriding ``config.theta0``.
    """

    name: ClassVar[str] = "arsmc"
    switching_parts: ClassVar[tuple[str, ...]] = ("theta_hat", "F_est")
    """State parts that change as sign(·)|S|: no first-order part on S = 0 (the
    realizability test holds them, decisions §14)."""
    constant_parts: ClassVar[tuple[str, ...]] = ("observer_p0",)
    """State parts that never change (the observer's initial momentum): the realizability
    test need not perturb them (decisions §14)."""
    Config: ClassVar[type[ArsmcConfig]] = ArsmcConfig
    config: ArsmcConfig

    @classmethod
    def models_coulomb(cls, config: SlidingConfig) -> bool:
        """False with the oracle: its F̃ = τ_d - F_c (eq. 6) is the whole Coulomb torque,
        so F_est compensates all of it and a Coulomb term in Y θ̂ would compensate it a
        second time (on the FR3's 2e-3 kg m² last joint, 0.2 N m of URDF friction, the
        tail error was 16 % of the amplitude with it, 5 % without). The observer's
        residual is what the model leaves, so with it the model keeps its Coulomb terms."""
        return getattr(config, "estimator", "oracle") != "oracle"

    def _setup_law(self, robot: Robot) -> None:
        config, nv = self.config, robot.nv
        self.Kp = config.Kp
        self.KD = config.KD
        self.Gamma = config.Gamma
        self.gamma = self._adaptation_rates(config.gamma)
        self.lambda_min = config.lambda_min
        estimator = config.estimator
        self.estimator = estimator
        self.F0 = np.broadcast_to(config.F0, (self.batch, nv)).copy()
        self.acceleration_gain = self.KD
        self._rate_theta = self.gamma / self.lambda_min
        self._rate_F = self.Gamma / self.lambda_min
        parts = [("F_est", nv)]
        self.observer: MomentumObserver | None = None
        if estimator == "observer":
            self.observer = MomentumObserver(self.regressor, np.array(config.observer_gain))
            parts += [("observer_integral", nv), ("observer_p0", nv)]
            self.torque_input = "observer_integral"
        else:
            self.needs_perturbation = True
        self._set_layout(*parts)
        self.kernel = arsmc_law
        self.kernel_gains = (np.stack([self.Kp, self.KD, self._rate_F]), self._rate_theta)

    def initial_state(self, q0: FloatArray, dq0: FloatArray) -> FloatArray:
        z = self._zero_state_with_theta0()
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
