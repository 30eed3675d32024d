"""A generalized-momentum disturbance observer on the controller's own model (NOTES 2.3).

De Luca and Mattone (2003); Haddadin et al. (2017), "Robot collisions: a survey". With
p̂ = M̂(q) dq,

    r = K_O (p̂(t) - p̂(0) - ∫ (u + Ĉᵀ(q, dq) dq - ĝ(q) - F̂(dq) + r) dt)

tracks, with bandwidth K_O, everything the model does not explain: the external
disturbance, the Coulomb friction the model leaves out, and the model error itself.
M̂, Ĉ, ĝ, F̂ come from the regressor at the current estimate θ̂, never from the plant.
Ĉᵀ dq = Ṁ̂ dq - Ĉ dq, with Ṁ̂ dq from a central difference of M̂(q) dq along dq (step
1e-5 rad: truncation about 1e-10 relative, far below what the observer resolves).
"""

from __future__ import annotations

import numba
import numpy as np
import pinocchio as pin

from ..basis_regressor import BasisRegressor

__all__ = ["MomentumObserver"]

_STEP = 1e-5


@numba.njit(cache=True)
def _dot_theta(Y, theta, out):  # pragma: no cover
    B, n, p = Y.shape
    for b in range(B):
        for i in range(n):
            acc = 0.0
            for c in range(p):
                acc += Y[b, i, c] * theta[b, c]
            out[b, i] = acc


class MomentumObserver:
    """Momentum observer state (∫ and p̂(0)) and its residual r, for a batch.

    Args:
        regressor: The controller's basis regressor (kinematic model, basis).
        gain: K_O per joint [1/s], (nv,).
    """

    def __init__(self, regressor: BasisRegressor, gain: np.ndarray) -> None:
        self.regressor = regressor
        self.gain = np.asarray(gain, dtype=float)
        B, nv, p = regressor.Y.shape
        self.model = regressor.model
        self.data = self.model.createData()
        self._raw = np.zeros_like(regressor.raw)
        self._Y = np.zeros((B, nv, p))
        self._zero = np.zeros(nv)
        self._zeros = np.zeros((B, nv))
        self.momentum = np.zeros((B, nv))
        self.drift = np.zeros((B, nv))
        self.friction = np.zeros((B, nv))
        self.residual = np.zeros((B, nv))

    def _momentum(self, q, dq, theta) -> np.ndarray:
        """p̂ = M̂(q) dq, (B, nv)."""
        raw, model, data, zero = self._raw, self.model, self.data, self._zero
        raw[:, 2] = 0.0
        for b in range(q.shape[0]):
            raw[b, 0] = pin.computeJointTorqueRegressor(model, data, q[b], zero, dq[b])
            raw[b, 1] = pin.computeJointTorqueRegressor(model, data, q[b], zero, zero)
        _dot_theta(self.regressor.project(raw, self._zeros, self._Y), theta, self.momentum)
        return self.momentum

    def initial_momentum(self, q0, dq0, theta0) -> np.ndarray:
        """p̂(0), (B, nv)."""
        return self._momentum(q0, dq0, theta0).copy()

    def evaluate(self, q, dq, theta, integral, p0) -> np.ndarray:
        """r (B, nv) at the current state; also prepares the drift for :meth:`derivative`."""
        raw, model, data, zero = self._raw, self.model, self.data, self._zero
        regressor = pin.computeJointTorqueRegressor
        self._momentum(q, dq, theta)
        # Ĉᵀ dq - ĝ = (Ṁ̂ dq - Ĉ dq) - ĝ, as one raw triple (A - B in inertial columns, C gravity)
        for b in range(q.shape[0]):
            qb, vb = q[b], dq[b]
            speed = float(np.sqrt(vb @ vb))
            static = regressor(model, data, qb, zero, zero)
            coriolis = regressor(model, data, qb, vb, zero)
            if speed > 0.0:
                h = _STEP / speed
                q_plus = pin.integrate(model, qb, h * vb)
                q_minus = pin.integrate(model, qb, -h * vb)
                a_plus = regressor(model, data, q_plus, zero, vb)
                b_plus = regressor(model, data, q_plus, zero, zero)
                a_minus = regressor(model, data, q_minus, zero, vb)
                b_minus = regressor(model, data, q_minus, zero, zero)
                raw[b, 0] = (a_plus - a_minus) / (2 * h) - coriolis
                raw[b, 1] = (b_plus - b_minus) / (2 * h) - static
            else:
                raw[b, 0] = 0.0
                raw[b, 1] = 0.0
            raw[b, 2] = -static
        _dot_theta(self.regressor.project(raw, self._zeros, self._Y), theta, self.drift)
        raw[:] = 0.0
        _dot_theta(self.regressor.project(raw, dq, self._Y), theta, self.friction)
        np.subtract(self.momentum, p0, out=self.residual)
        self.residual -= integral
        self.residual *= self.gain
        return self.residual

    def derivative(self, u, out) -> None:
        """d/dt ∫ = u + Ĉᵀ dq - ĝ - F̂ + r, into ``out`` (B, nv)."""
        np.add(u, self.drift, out=out)
        out -= self.friction
        out += self.residual
