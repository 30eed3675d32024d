"""Baselines on a fixed model: computed torque, PD plus gravity, and no control.

Their model is handed to them (``nominal``): a Pinocchio model whose parameters are
the experimenter's estimate, e.g. the URDF's scaled by a model-error factor. They
never see the plant's own model.
"""

from __future__ import annotations

from typing import ClassVar

import numba
import numpy as np
import pinocchio as pin

from .base import Controller
from .gains import diagonal

__all__ = ["ComputedTorque", "PassiveController", "PdGravity", "scaled_model"]


def scaled_model(model: pin.Model, factor: float) -> pin.Model:
    """A copy of ``model`` with every mass, first moment, inertia and damping × ``factor``."""
    copy = model.copy()
    for i in range(1, copy.njoints):
        copy.inertias[i] = pin.Inertia.FromDynamicParameters(
            factor * copy.inertias[i].toDynamicParameters()
        )
    copy.damping[:] = factor * np.asarray(copy.damping)
    copy.friction[:] = factor * np.asarray(copy.friction)
    return copy


@numba.njit(cache=True)
def _pd(x, dq, ref, gains, out):  # pragma: no cover
    """out[0] = ddq_d - K_d de - K_p e (computed torque), out[1] = -K_p e - K_d de (PD);
    out[2] = F̂_v dq. ``gains`` rows: K_p, K_d, F̂_v."""
    B, n = dq.shape
    for b in range(B):
        for j in range(n):
            e = x[b, j] - ref[0, j]
            de = dq[b, j] - ref[1, j]
            feedback = -gains[0, j] * e - gains[1, j] * de
            out[0, b, j] = ref[2, j] + feedback
            out[1, b, j] = feedback
            out[2, b, j] = gains[2, j] * dq[b, j]


class _ModelBased(Controller):
    _gains: np.ndarray  # rows K_p, K_d, F̂_v of the subclass

    def __init__(self, robot, nominal: pin.Model, batch: int = 1) -> None:
        super().__init__(robot.nq, robot.nv, batch)
        self.nominal = nominal
        self.data = nominal.createData()
        self.damping = np.asarray(nominal.damping, dtype=float).copy()

    def initial_state(self, q0, dq0):
        return np.zeros((self.batch, 0))

    def _bind_rows(self, io, model_term):
        """``step``: the PD terms in one compiled call, then per run w = model_term(q_b,
        dq_b, terms_b) + the law's row (``self._row``: 0 commanded acceleration, 1 PD
        torque) of the model's viscous torque."""
        terms = np.zeros((3, self.batch, self.nv))
        gains, x, dq = self._gains, io.x, io.dq
        rows = [
            (io.q[b], dq[b], io.w[b], terms[0, b], terms[1, b], terms[2, b])
            for b in range(self.batch)
        ]
        add = np.add

        def step(t, reference):
            _pd(x, dq, reference, gains, terms)
            for q_b, dq_b, w_b, acceleration, feedback, viscous in rows:
                add(model_term(q_b, dq_b, acceleration, feedback), viscous, out=w_b)

        return step


class ComputedTorque(_ModelBased):
    """u = M̂(q)(ddq_d - K_d de - K_p e) + Ĉ(q, dq) dq + ĝ(q) + F̂_v dq (``computed-torque``).

    Args:
        robot: The arm (sizes).
        nominal: The controller's model.
        Kp: Per-joint stiffness [1/s^2]. Kd: per-joint damping [1/s].
    """

    name: ClassVar[str] = "computed-torque"

    def __init__(self, robot, nominal, *, Kp, Kd, batch: int = 1) -> None:
        super().__init__(robot, nominal, batch)
        self.Kp = diagonal("controller.Kp", Kp, robot.nv)
        self.Kd = diagonal("controller.Kd", Kd, robot.nv, allow_zero=True)
        self._gains = np.stack([self.Kp, self.Kd, self.damping])

    def bind(self, io):
        nominal, data, rnea = self.nominal, self.data, pin.rnea

        def model_term(q, dq, acceleration, feedback):
            return rnea(nominal, data, q, dq, acceleration)

        return self._bind_rows(io, model_term)


class PdGravity(_ModelBased):
    """u = -K_p e - K_d de + ĝ(q) (``pd-gravity``); K_p [N m/rad], K_d [N m s/rad]."""

    name: ClassVar[str] = "pd-gravity"

    def __init__(self, robot, nominal, *, Kp, Kd, batch: int = 1) -> None:
        super().__init__(robot, nominal, batch)
        self.Kp = diagonal("controller.Kp", Kp, robot.nv)
        self.Kd = diagonal("controller.Kd", Kd, robot.nv, allow_zero=True)
        self._gains = np.stack([self.Kp, self.Kd, np.zeros(robot.nv)])

    def bind(self, io):
        nominal, data, gravity, add = self.nominal, self.data, pin.computeGeneralizedGravity, np.add

        def model_term(q, dq, acceleration, feedback):
            return add(gravity(nominal, data, q), feedback)

        return self._bind_rows(io, model_term)


class PassiveController(Controller):
    """u = 0 (``none``): the passive arm, for conservation checks and free motion."""

    name: ClassVar[str] = "none"

    def __init__(self, robot, batch: int = 1) -> None:
        super().__init__(robot.nq, robot.nv, batch)

    def initial_state(self, q0, dq0):
        return np.zeros((self.batch, 0))

    def bind(self, io):
        w = io.w

        def step(t, reference):
            w[:] = 0.0

        return step
