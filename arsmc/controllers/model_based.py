"""Baselines on a fixed model: computed torque, PD plus gravity, and no control.

Their model is handed to them (``nominal``): a Pinocchio model whose parameters are
the experimenter's estimate, e.g. the URDF's scaled by a model-error factor. They
never see the plant's own model.
"""

from __future__ import annotations

from typing import ClassVar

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


class _ModelBased(Controller):
    def __init__(self, robot, nominal: pin.Model, batch: int = 1) -> None:
        super().__init__(robot.nq, robot.nv, batch)
        self.nominal = nominal
        self.data = nominal.createData()
        self.damping = np.asarray(nominal.damping, dtype=float).copy()
        self._e = np.zeros((self.batch, robot.nv))
        self._de = np.zeros((self.batch, robot.nv))

    def initial_state(self, q0, dq0):
        return np.zeros((self.batch, 0))

    def _errors(self, x, dq, reference) -> None:
        np.subtract(x, reference[0], out=self._e)
        np.subtract(dq, reference[1], out=self._de)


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
        self._a = np.zeros(robot.nv)

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        self._errors(x, dq, reference)
        for b in range(self.batch):
            a = reference[2] - self.Kd * self._de[b] - self.Kp * self._e[b]
            w[b] = pin.rnea(self.nominal, self.data, q[b], dq[b], a) + self.damping * dq[b]


class PdGravity(_ModelBased):
    """u = -K_p e - K_d de + ĝ(q) (``pd-gravity``); K_p [N m/rad], K_d [N m s/rad]."""

    name: ClassVar[str] = "pd-gravity"

    def __init__(self, robot, nominal, *, Kp, Kd, batch: int = 1) -> None:
        super().__init__(robot, nominal, batch)
        self.Kp = diagonal("controller.Kp", Kp, robot.nv)
        self.Kd = diagonal("controller.Kd", Kd, robot.nv, allow_zero=True)

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        self._errors(x, dq, reference)
        for b in range(self.batch):
            gravity = pin.computeGeneralizedGravity(self.nominal, self.data, q[b])
            w[b] = gravity - self.Kp * self._e[b] - self.Kd * self._de[b]


class PassiveController(Controller):
    """u = 0 (``none``): the passive arm, for conservation checks and free motion."""

    name: ClassVar[str] = "none"

    def __init__(self, robot, batch: int = 1) -> None:
        super().__init__(robot.nq, robot.nv, batch)

    def initial_state(self, q0, dq0):
        return np.zeros((self.batch, 0))

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        w[:] = 0.0
