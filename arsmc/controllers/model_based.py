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
        self._terms = np.zeros((3, self.batch, robot.nv))

    def initial_state(self, q0, dq0):
        return np.zeros((self.batch, 0))

    def _feedback(self, x, dq, reference) -> np.ndarray:
        """Rows: commanded acceleration, PD torque, model viscous torque (each (B, nv))."""
        _pd(x, dq, reference, self._gains, self._terms)
        return self._terms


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

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        acceleration, _, viscous = self._feedback(x, dq, reference)
        nominal, data = self.nominal, self.data
        for b in range(self.batch):
            np.add(pin.rnea(nominal, data, q[b], dq[b], acceleration[b]), viscous[b], out=w[b])


class PdGravity(_ModelBased):
    """u = -K_p e - K_d de + ĝ(q) (``pd-gravity``); K_p [N m/rad], K_d [N m s/rad]."""

    name: ClassVar[str] = "pd-gravity"

    def __init__(self, robot, nominal, *, Kp, Kd, batch: int = 1) -> None:
        super().__init__(robot, nominal, batch)
        self.Kp = diagonal("controller.Kp", Kp, robot.nv)
        self.Kd = diagonal("controller.Kd", Kd, robot.nv, allow_zero=True)
        self._gains = np.stack([self.Kp, self.Kd, np.zeros(robot.nv)])

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        _, feedback, _ = self._feedback(x, dq, reference)
        nominal, data = self.nominal, self.data
        for b in range(self.batch):
            np.add(pin.computeGeneralizedGravity(nominal, data, q[b]), feedback[b], out=w[b])


class PassiveController(Controller):
    """u = 0 (``none``): the passive arm, for conservation checks and free motion."""

    name: ClassVar[str] = "none"

    def __init__(self, robot, batch: int = 1) -> None:
        super().__init__(robot.nq, robot.nv, batch)

    def initial_state(self, q0, dq0):
        return np.zeros((self.batch, 0))

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        w[:] = 0.0
