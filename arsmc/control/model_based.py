"""Baselines on a fixed model: computed torque, PD plus gravity, and no control.

Their model is handed to them (``nominal``): a Pinocchio model whose parameters are
the experimenter's estimate, e.g. the URDF's scaled by a model-error factor. They
never see the plant's own model.

Integral action. Both baselines take ``Ki`` (default 0: no integral, no state), the
standard fair form under a constant disturbance: with K_i > 0 the law integrates
e = q - q_d into its state (``integral``) and adds -K_i ∫e beside -K_p e, so a
constant disturbance leaves no steady error (without it PD plus gravity keeps
e = -f/K_p, computed torque e = -(M̂⁻¹f)/K_p). Anti-windup is conditional
integration (clamping): where the drives clip (``plant.saturation``), joint j's
integral stops while the law's torque w_j is beyond its effort limit and e_j would
push it further out (w_j e_j < 0, since -K_i ∫e enters u_j with a positive factor,
M̂_jj for computed torque); it resumes as soon as the command comes back inside or
the error turns. Where the drives do not clip the integral runs free.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numba
import numpy as np
import pinocchio as pin

from ..core.config import JOINTS, NUMBER, LawConfig, joints, number, option
from .base import Controller, StateLayout
from .gains import (
    MODEL_ERROR,
    TRACKING_SHARE,
    computed_torque_gains,
    estimate_factors,
    model_error_torque,
    pd_gravity_gains,
    reference_postures,
)

if TYPE_CHECKING:
    from ..core.arrays import FloatArray
    from ..model.robot import Robot
    from .base import ControlIO

__all__ = [
    "ComputedTorqueConfig",
    "ComputedTorqueController",
    "PassiveConfig",
    "PassiveController",
    "PdGravityConfig",
    "PdGravityController",
    "scaled_model",
    "structure_note",
]


def scaled_model(model: pin.Model, factor: float, friction: float | None = None) -> pin.Model:
    """A copy of ``model``: masses, first moments, inertias × ``factor``, damping and
    friction × ``friction`` (default: ``factor`` too)."""
    friction = factor if friction is None else friction
    copy = model.copy()
    for i in range(1, copy.njoints):
        copy.inertias[i] = pin.Inertia.FromDynamicParameters(
            factor * copy.inertias[i].toDynamicParameters()
        )
    copy.damping[:] = friction * np.asarray(copy.damping)
    copy.friction[:] = friction * np.asarray(copy.friction)
    return copy


@numba.njit(cache=True)
def _pd(x, dq, z, ref, gains, out):  # pragma: no cover
    """out[0] = ddq_d - K_d de - K_p e - K_i ∫e (computed torque), out[1] = -K_p e -
    K_d de - K_i ∫e (PD); out[2] = F̂_v dq + F̂_c sign(dq). ``gains`` rows: K_p, K_d,
    F̂_v, K_i, the clip limit, F̂_c; z (B, nv) holds ∫e, or (B, 0) for a law without
    integral action."""
    B, n = dq.shape
    integral = z.shape[1] > 0
    for b in range(B):
        for j in range(n):
            e = x[b, j] - ref[0, j]
            de = dq[b, j] - ref[1, j]
            feedback = -gains[0, j] * e - gains[1, j] * de
            if integral:
                feedback -= gains[3, j] * z[b, j]
            out[0, b, j] = ref[2, j] + feedback
            out[1, b, j] = feedback
            direction = (dq[b, j] > 0.0) - (dq[b, j] < 0.0)
            out[2, b, j] = gains[2, j] * dq[b, j] + gains[5, j] * direction


@numba.njit(cache=True)
def _integral_rate(x, ref, w, gains, dz):  # pragma: no cover
    """d∫e/dt = e into dz (B, nv), held at 0 on a joint whose torque w is beyond the
    clip limit (``gains`` row 4, inf where the drives do not clip) while e pushes it
    further out: conditional integration (module doc). Nothing for dz of width 0."""
    B, n = dz.shape
    for b in range(B):
        for j in range(n):
            e = x[b, j] - ref[0, j]
            limit = gains[4, j]
            if (w[b, j] > limit and e < 0.0) or (w[b, j] < -limit and e > 0.0):
                dz[b, j] = 0.0
            else:
                dz[b, j] = e


_MODEL_ERROR = option(
    "factor on the controller model's inertias and damping [-]", NUMBER, number("positive")
)


@dataclass(frozen=True, eq=False)
class ComputedTorqueConfig(LawConfig):
    """Computed torque (``controller.name = "computed-torque"``) on a wrong model.

    Attributes:
        Kp: Stiffness of the commanded error dynamics [1/s²].
        Kd: Damping of the commanded error dynamics [1/s].
        Ki: Integral gain of the commanded error dynamics [1/s³]; 0 (the default)
            is the law without integral action (module doc: the anti-windup).
        model_error: Factor f on the inertias of the controller's model; its friction is
            the URDF's × min(f, 1/f), never over-estimated [-].
    """

    label: ClassVar[str] = "the computed-torque law"

    Kp: np.ndarray = option("stiffness per joint [1/s^2]", JOINTS, joints("positive"))
    Kd: np.ndarray = option("damping per joint [1/s]", JOINTS, joints("non-negative"))
    Ki: np.ndarray = option(
        "integral gain per joint [1/s^3] (0: no integral action)", JOINTS, joints("non-negative")
    )
    model_error: float = _MODEL_ERROR

    @classmethod
    def defaults(cls, robot: Any) -> dict[str, Any]:
        return {**computed_torque_gains(robot), "Ki": 0.0, "model_error": MODEL_ERROR}


@dataclass(frozen=True, eq=False)
class PdGravityConfig(LawConfig):
    """PD plus gravity (``controller.name = "pd-gravity"``) on a wrong model.

    Attributes:
        Kp: Proportional gain per joint [N m/rad].
        Kd: Derivative gain per joint [N m s/rad].
        Ki: Integral gain per joint [N m/(rad s)]; 0 (the default) is the law without
            integral action (module doc: the anti-windup).
        model_error: Factor f on the inertias of the controller's model; its friction is
            the URDF's × min(f, 1/f), never over-estimated [-].
    """

    label: ClassVar[str] = "the pd-gravity law"

    Kp: np.ndarray = option("proportional gain per joint [N m/rad]", JOINTS, joints("positive"))
    Kd: np.ndarray = option("derivative gain per joint [N m s/rad]", JOINTS, joints("non-negative"))
    Ki: np.ndarray = option(
        "integral gain per joint [N m/(rad s)] (0: no integral action)",
        JOINTS,
        joints("non-negative"),
    )
    model_error: float = _MODEL_ERROR

    @classmethod
    def defaults(cls, robot: Any) -> dict[str, Any]:
        return {**pd_gravity_gains(robot), "Ki": 0.0, "model_error": MODEL_ERROR}


@dataclass(frozen=True, eq=False)
class PassiveConfig(LawConfig):
    """No control (``controller.name = "none"``): the law takes no keys."""

    label: ClassVar[str] = "the none law"


class _ModelBased(Controller):
    """The experimenter hands these laws a model: the URDF's scaled by ``model_error``."""

    _gains: np.ndarray  # rows K_p, K_d, F̂_v, K_i, clip limit, F̂_c (the subclass sets F̂_v, F̂_c)
    config: ComputedTorqueConfig | PdGravityConfig

    def __init__(self, robot, config=None, *, batch: int = 1) -> None:
        super().__init__(robot.nq, robot.nv, batch)
        config = self.Config.for_robot(robot) if config is None else config
        self.config = config
        # inertias over-estimated, friction never: decisions in controllers/gains.py
        nominal = scaled_model(robot.model, *estimate_factors(config.model_error))
        self.nominal = nominal
        self.data = nominal.createData()
        self.damping = np.asarray(nominal.damping, dtype=float).copy()
        self.coulomb = np.asarray(nominal.friction, dtype=float).copy()
        self.Kp, self.Kd = config.Kp, config.Kd
        self.Ki = np.zeros(robot.nv) if config.Ki is None else np.asarray(config.Ki, float)
        if np.any(self.Ki > 0.0):
            self.layout = StateLayout((("integral", self.nv),))
        self._gains = np.stack(
            [
                self.Kp,
                self.Kd,
                np.zeros(robot.nv),
                self.Ki,
                np.full(robot.nv, np.inf),
                np.zeros(robot.nv),
            ]
        )

    def clip_at(self, limit: FloatArray) -> None:
        """The drives clip the torque at ``limit`` (nv,) [N m]: the integral's
        anti-windup acts there (module doc). Called before the first ``bind``."""
        self._gains[4] = np.asarray(limit, dtype=float)

    def initial_state(self, q0: FloatArray, dq0: FloatArray) -> FloatArray:
        return np.zeros((self.batch, self.state_size))

    def _bind_rows(self, io, model_term):
        """``step``: the PD terms in one compiled call, then per run w = model_term(q_b,
        dq_b, terms_b) + the law's row (``self._row``: 0 commanded acceleration, 1 PD
        torque) of the model's viscous torque, then the integral's rate from w."""
        terms = np.zeros((3, self.batch, self.nv))
        gains, x, dq, z, w, dz = self._gains, io.x, io.dq, io.z, io.w, io.dz
        rows = [
            (io.q[b], dq[b], io.w[b], terms[0, b], terms[1, b], terms[2, b])
            for b in range(self.batch)
        ]
        add = np.add

        def step(t, reference):
            _pd(x, dq, z, reference, gains, terms)
            for q_b, dq_b, w_b, acceleration, feedback, viscous in rows:
                add(model_term(q_b, dq_b, acceleration, feedback), viscous, out=w_b)
            _integral_rate(x, reference, w, gains, dz)

        return step


class ComputedTorqueController(_ModelBased):
    """u = M̂(q)(ddq_d - K_d de - K_p e - K_i ∫e) + Ĉ(q, dq) dq + ĝ(q) + F̂_v dq
    + F̂_c sign(dq) (``computed-torque``; K_i = 0 by default).

    The model's Coulomb friction acts along the measured velocity, as the plant's does:
    fed forward along the reference's (sign(dq_d)) it flipped before the joint reversed,
    and the z1's 2 N m wrist then lagged 0.17 of its amplitude (0.04 along sign(dq)).

    Args:
        robot: The arm; the controller's model is its URDF's × ``config.model_error``.
        config: Its gains (:class:`ComputedTorqueConfig`); None: the defaults.
        batch: Number of runs.
    """

    name: ClassVar[str] = "computed-torque"
    Config: ClassVar[type[ComputedTorqueConfig]] = ComputedTorqueConfig

    def __init__(
        self, robot: Robot, config: ComputedTorqueConfig | None = None, *, batch: int = 1
    ) -> None:
        super().__init__(robot, config, batch=batch)
        self._gains[2] = self.damping
        self._gains[5] = self.coulomb

    def bind(self, io: ControlIO):
        nominal, data, rnea = self.nominal, self.data, pin.rnea

        def model_term(q, dq, acceleration, feedback):
            return rnea(nominal, data, q, dq, acceleration)

        return self._bind_rows(io, model_term)


class PdGravityController(_ModelBased):
    """u = -K_p e - K_d de - K_i ∫e + ĝ(q) (``pd-gravity``; K_i = 0 by default); see
    :class:`PdGravityConfig`."""

    name: ClassVar[str] = "pd-gravity"
    Config: ClassVar[type[PdGravityConfig]] = PdGravityConfig

    def __init__(
        self, robot: Robot, config: PdGravityConfig | None = None, *, batch: int = 1
    ) -> None:
        super().__init__(robot, config, batch=batch)

    def bind(self, io: ControlIO):
        nominal, data, gravity, add = self.nominal, self.data, pin.computeGeneralizedGravity, np.add

        def model_term(q, dq, acceleration, feedback):
            return add(gravity(nominal, data, q), feedback)

        return self._bind_rows(io, model_term)


class PassiveController(Controller):
    """u = 0 (``none``): the passive arm, for conservation checks and free motion."""

    name: ClassVar[str] = "none"
    Config: ClassVar[type[PassiveConfig]] = PassiveConfig

    def __init__(
        self, robot: Robot, config: PassiveConfig | None = None, *, batch: int = 1
    ) -> None:
        super().__init__(robot.nq, robot.nv, batch)
        self.config = PassiveConfig() if config is None else config

    def initial_state(self, q0: FloatArray, dq0: FloatArray) -> FloatArray:
        return np.zeros((self.batch, 0))

    def bind(self, io: ControlIO):
        w = io.w

        def step(t, reference):
            w[:] = 0.0

        return step


def structure_note(
    controller: Controller,
    robot: Robot,
    reference: Any = None,
    duration: float = 0.0,
    coulomb: FloatArray | None = None,
    external: FloatArray | Callable[[], FloatArray | None] | None = None,
) -> str:
    """Why a model-based law will not track a reference within twice
    :data:`~arsmc.control.gains.TRACKING_SHARE` of its amplitude at its gains, or "".

    Without integral action (``Ki = 0``, the default) neither computed torque nor PD plus
    gravity removes a steady error: what its model leaves
    (:func:`~arsmc.control.gains.model_error_torque` at the law's ``model_error``: the
    model's gravity and inertia error, the friction it under-estimates or, for PD plus
    gravity, does not model) is met by K_p e alone, a steady error of about a / (f K_p)
    (computed torque, a = M⁻¹ Δτ) or τ / K_p (PD plus gravity). The default gains keep it
    within :data:`~arsmc.control.gains.TRACKING_SHARE` on the default reference; gains set
    lower, or a faster reference, may not. A joint with integral action is not judged.

    Args:
        controller: The law (any; only computed torque and PD plus gravity are judged).
        robot: The arm.
        reference: The run's reference (a :class:`~arsmc.signals.references.Reference`),
            sampled over ``duration``; None: the default sinusoid. A joint the reference
            does not move is not judged.
        duration: The run's length [s].
        coulomb: The plant's Coulomb friction per joint [N m]; None: the URDF's.
        external: Peak torque per joint no model has (the disturbance) [N m], or a
            function that returns it, called only for a law this judges (sampling a
            disturbance costs runs of it).
    """
    if not isinstance(controller, _ModelBased):
        return ""
    if callable(external):
        external = external()
    from ..signals.joint_ranges import fit_sinusoid

    config = controller.config
    if reference is None:
        postures = reference_postures(robot)
        amplitude = fit_sinusoid(robot)[0]
        velocity = acceleration = None
    else:
        samples = reference.sample_many(np.linspace(0.0, duration, 65))
        postures = [robot.configuration(q) for q in samples[::2, 0]]
        amplitude = np.ptp(samples[:, 0], axis=0) / 2
        velocity = np.abs(samples[:, 1]).max(axis=0)
        acceleration = np.abs(samples[:, 2]).max(axis=0)
    pd = isinstance(controller, PdGravityController)
    torque = model_error_torque(
        robot, postures, config.model_error, not pd, velocity, acceleration, coulomb, external
    )
    if pd:
        error = torque.max(axis=0) / controller.Kp
    else:
        inverse = [np.abs(np.linalg.inv(robot.mass_matrix(q))) for q in postures]
        acceleration = np.max([M @ t for M, t in zip(inverse, torque, strict=True)], axis=0)
        error = acceleration / (config.model_error * controller.Kp)
    moving = (amplitude > 1e-9) & ~(controller.Ki > 0.0)  # integral action: no steady error
    if not np.any(moving):
        return ""
    share = np.where(moving, error / np.where(moving, amplitude, 1.0), 0.0)
    j = int(np.argmax(share))
    if share[j] <= 2 * TRACKING_SHARE:
        return ""
    what = (
        "models neither inertia nor friction"
        if pd
        else f"its model has {config.model_error:g} times the inertias, at most the URDF's friction"
    )
    if external is not None and np.any(external):
        what += ", and no model has the disturbance"
    return (
        f"{controller.name} has no integral action and {what}: on joint "
        f"'{robot.joint_names[j]}' what its model leaves holds a steady error up to "
        f"{error[j]:.3g} {robot.units[j]} at K_p = {controller.Kp[j]:.4g}, {share[j]:.2f} of "
        "the reference's amplitude; raise controller.Kp, or give it integral action "
        "(controller.Ki)"
    )
