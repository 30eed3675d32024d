"""The standard Slotine-Li regressor, its parameter vector and its column names.

``pin.computeJointTorqueRegressor(q, v, a)`` gives Y with Y π = M a + C(q, v) v + g.
Passing (q, dq_r, ddq_r) would give C(q, dq_r) dq_r, the wrong term for an adaptive
law; the exact regressor Y π = M ddq_r + C(q, dq) dq_r + g comes from the polarization
identity of :mod:`arsmc.polarization` (decisions §13), whose calls this module makes
through the same :class:`~arsmc.basis_regressor.BasisRegressor` as the controllers, in
the standard basis (every column, no transform).

Columns: the 10 standard parameters of every body (m, m c, Ixx, Ixy, Iyy, Ixz, Iyz,
Izz about the joint frame, Pinocchio's ``toDynamicParameters`` order), twice when
split (inertial part, then gravity part: the paper's θ4, θ5 are such gravity-only
parameters), then one viscous column diag(dq) and one Coulomb column diag(sign(dq))
per joint.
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
    """Evaluates the standard Slotine-Li regressor of one state, in a buffer it reuses.

    The model's kinematics and gravity are copied once: later changes to the model are
    not seen.

    Args:
        model: Pinocchio model; its kinematics and gravity enter the regressor.
        split_gravity: Give the gravity part its own copy of the inertial columns.
        smoothing: Velocity scale of a tanh Coulomb column [rad/s]; 0 for sign(dq).
    """

    def __init__(self, model: pin.Model, split_gravity: bool = False, smoothing: float = 0.0):
        from .basis_regressor import BasisRegressor
        from .parameters import ParameterBasis

        self.model = model
        self.split_gravity = split_gravity
        self.smoothing = float(smoothing)
        nv = model.nv
        self.n_inertial = 10 * (model.njoints - 1)
        self.n_columns = self.n_inertial * (2 if split_gravity else 1) + 2 * nv
        names = standard_parameter_names(model, split_gravity)
        standard = ParameterBasis(
            name="standard",
            names=names,
            split_gravity=split_gravity,
            selection=np.arange(self.n_columns),
            transform=None,
            to_basis=np.eye(self.n_columns),
            values=np.zeros(self.n_columns),
        )
        self._regressor = BasisRegressor(model, standard, batch=1, smoothing=smoothing)
        # one run's buffers: q, and the rows dq, (dq + dq_r)/2, (dq - dq_r)/2, ddq_r
        self._q = np.zeros((1, model.nq))
        self._rows = np.zeros((4, 1, nv))
        Y = self._regressor.new_output()
        self._Y = Y[0]
        dq, v_plus, v_minus, ddq_r = self._rows
        self._regress = self._regressor.bind(self._q, dq, v_plus, v_minus, ddq_r, Y)

    def __call__(
        self, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray, ddq_r: np.ndarray
    ) -> np.ndarray:
        """Y(q, dq, dq_r, ddq_r), a new array [nv x n_columns]."""
        return self.evaluate(q, dq, dq_r, ddq_r).copy()

    def evaluate(
        self, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray, ddq_r: np.ndarray
    ) -> np.ndarray:
        """Y(q, dq, dq_r, ddq_r) in an internal buffer that the next call overwrites."""
        dq_row, v_plus, v_minus, ddq_r_row = self._rows[:, 0]
        self._q[0] = q
        dq_row[:] = dq
        np.add(dq, dq_r, out=v_plus)
        v_plus *= 0.5
        np.subtract(dq, dq_r, out=v_minus)
        v_minus *= 0.5
        ddq_r_row[:] = ddq_r
        self._regress()
        return self._Y
