"""The exact Slotine-Li regressor from three Pinocchio calls (decisions §13).

``pin.computeJointTorqueRegressor(q, v, a)`` gives Y with Y π = M a + C(q, v) v + g.
Passing (q, dq_r, ddq_r) would give C(q, dq_r) dq_r, the wrong term for an adaptive
law. The Christoffel C(q, v) w is symmetric in (v, w), so polarization gives

    Y_SL = Y(q, (dq + dq_r)/2, ddq_r) - Y(q, (dq - dq_r)/2, 0) + Y(q, 0, 0)

with Y_SL π = M ddq_r + C(q, dq) dq_r + g. The first two terms carry no gravity
(it cancels) and the last is gravity alone, so the same three calls also give the
"split" regressor, in which the gravity part has parameters of its own (the paper's
θ4, θ5 are such gravity-only parameters).

Evaluation takes two calls when gravity is not split: the second term is evaluated
on a copy of the model without gravity, so the gravity of the first call is kept
instead of being cancelled and added back, and Y(q, 0, 0) is not needed.

Columns: the 10 standard parameters of every body (m, m c, Ixx, Ixy, Iyy, Ixz, Iyz,
Izz about the joint frame, Pinocchio's ``toDynamicParameters`` order), twice when
split (inertial part, then gravity part), then one viscous column diag(dq) and one
Coulomb column diag(sign(dq)) per joint.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = [
    "SlotineLiRegressor",
    "coulomb_shape",
    "standard_parameter_names",
    "standard_parameters",
]

_INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def coulomb_shape(dq: np.ndarray, smoothing: float = 0.0) -> np.ndarray:
    """sign(dq), or tanh(dq / smoothing) when ``smoothing`` [rad/s] is positive."""
    if smoothing > 0.0:
        return np.tanh(dq / smoothing)
    return np.sign(dq)


def standard_parameters(
    model: pin.Model, damping: np.ndarray, coulomb: np.ndarray, split_gravity: bool = False
) -> np.ndarray:
    """The parameter vector of the standard (or split) regressor for a model's inertias."""
    inertial = [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    rigid = inertial * 2 if split_gravity else inertial
    return np.concatenate([*rigid, np.asarray(damping, float), np.asarray(coulomb, float)])


def standard_parameter_names(model: pin.Model, split_gravity: bool = False) -> tuple[str, ...]:
    """Column names of the standard (or split) regressor, ``body.m``, ``joint.viscous``, ..."""
    bodies = [model.names[i] for i in range(1, model.njoints)]
    inertial = [f"{b}.{p}" for b in bodies for p in _INERTIAL_NAMES]
    names = inertial + [f"gravity:{n}" for n in inertial] if split_gravity else inertial
    joints = bodies  # one body per 1-DOF joint, named after its joint
    names += [f"{j}.viscous" for j in joints] + [f"{j}.coulomb" for j in joints]
    return tuple(names)


class SlotineLiRegressor:
    """Evaluates the Slotine-Li regressor, reusing its own Pinocchio data and buffers.

    The model is copied once, without gravity, for the velocity-only term: later changes
    to its kinematics are not seen (changes to ``model.gravity`` are).

    Args:
        model: Pinocchio model; its kinematics and gravity enter the regressor.
        split_gravity: Give the gravity part its own copy of the inertial columns.
        smoothing: Velocity scale of a tanh Coulomb column [rad/s]; 0 for sign(dq).
    """

    def __init__(self, model: pin.Model, split_gravity: bool = False, smoothing: float = 0.0):
        self.model = model
        self.data = model.createData()
        self.split_gravity = split_gravity
        self.smoothing = float(smoothing)
        nv = model.nv
        self.n_inertial = 10 * (model.njoints - 1)
        n_rigid = self.n_inertial * (2 if split_gravity else 1)
        self.n_columns = n_rigid + 2 * nv
        # The velocity-only term of the polarization, without gravity (see module doc).
        self._free_model = pin.Model(model)
        self._free_model.gravity = pin.Motion.Zero()
        self._free_data = self._free_model.createData()
        self._buffer = np.zeros((nv, self.n_columns))
        self._zero = np.zeros(nv)
        self._v_plus = np.zeros(nv)
        self._v_minus = np.zeros(nv)
        # Views into the buffer, so that each call writes in place: the inertial block,
        # the gravity block and the diagonals of the viscous and Coulomb blocks.
        Y = self._buffer
        self._rigid = Y[:, : self.n_inertial]
        self._gravity = Y[:, self.n_inertial : n_rigid] if split_gravity else None
        flat = Y.reshape(-1)
        self._viscous = flat[n_rigid :: self.n_columns + 1][:nv]
        self._coulomb = flat[n_rigid + nv :: self.n_columns + 1][:nv]

    def __call__(
        self, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray, ddq_r: np.ndarray
    ) -> np.ndarray:
        """Y(q, dq, dq_r, ddq_r), a new array [nv x n_columns]."""
        return self.evaluate(q, dq, dq_r, ddq_r).copy()

    def evaluate(
        self, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray, ddq_r: np.ndarray
    ) -> np.ndarray:
        """Y(q, dq, dq_r, ddq_r) in an internal buffer that the next call overwrites."""
        regressor = pin.computeJointTorqueRegressor
        zero, v_plus, v_minus = self._zero, self._v_plus, self._v_minus
        np.add(dq, dq_r, out=v_plus)
        v_plus *= 0.5
        np.subtract(v_plus, dq_r, out=v_minus)
        minus = regressor(self._free_model, self._free_data, q, v_minus, zero)
        if self._gravity is None:
            plus = regressor(self.model, self.data, q, v_plus, ddq_r)
        else:
            plus = regressor(self._free_model, self._free_data, q, v_plus, ddq_r)
            self._gravity[...] = regressor(self.model, self.data, q, zero, zero)
        np.subtract(plus, minus, out=self._rigid)
        self._viscous[...] = dq
        if self.smoothing > 0.0:
            np.tanh(np.divide(dq, self.smoothing), out=self._coulomb)
        else:
            np.sign(dq, out=self._coulomb)
        return self._buffer
