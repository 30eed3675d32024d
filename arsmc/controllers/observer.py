"""A generalized-momentum disturbance observer on the controller's own model (decisions §3).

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
from ..composite import chunk_starts, composite_model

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


@numba.njit(cache=True)
def _steps(dq, out):  # pragma: no cover
    """Per run the finite-difference step h = STEP / |dq| along dq (0 at rest), and
    h dq into ``out`` (B, nv)."""
    B, n = dq.shape
    h = np.zeros(B)
    for b in range(B):
        square = 0.0
        for j in range(n):
            square += dq[b, j] * dq[b, j]
        speed = np.sqrt(square)
        if speed > 0.0:
            h[b] = _STEP / speed
        for j in range(n):
            out[b, j] = h[b] * dq[b, j]
    return h


@numba.njit(cache=True)
def _momentum_blocks(velocity, static, at, raw):  # pragma: no cover
    """raw[b] = (R(q, 0, dq), R(q, 0, 0), 0) for the runs of one chunk (block diagonals)."""
    nv, ncol = raw.shape[2], raw.shape[3]
    for k in range(velocity.shape[0] // nv):
        b = at + k
        for i in range(nv):
            for j in range(ncol):
                raw[b, 0, i, j] = velocity[k * nv + i, k * ncol + j]
                raw[b, 1, i, j] = static[k * nv + i, k * ncol + j]
                raw[b, 2, i, j] = 0.0


@numba.njit(cache=True)
def _drift_blocks(a_plus, a_minus, b_plus, b_minus, cor, static, h, at, raw):  # pragma: no cover
    """raw[b] = (A, B, C) for the runs of one chunk: A - B = Ṁ̂ dq - Ĉ dq by central
    differences over ±h[b] along dq (gravity cancels between A and B; both zero at
    rest), C = -ĝ."""
    nv, ncol = raw.shape[2], raw.shape[3]
    for k in range(a_plus.shape[0] // nv):
        b = at + k
        width = 2.0 * h[b]
        for i in range(nv):
            r = k * nv + i
            for j in range(ncol):
                c = k * ncol + j
                if h[b] > 0.0:
                    raw[b, 0, i, j] = (a_plus[r, c] - a_minus[r, c]) / width - cor[r, c]
                    raw[b, 1, i, j] = (b_plus[r, c] - b_minus[r, c]) / width - static[r, c]
                else:
                    raw[b, 0, i, j] = 0.0
                    raw[b, 1, i, j] = 0.0
                raw[b, 2, i, j] = -static[r, c]


class MomentumObserver:
    """Momentum observer state (∫ and p̂(0)) and its residual r, for a batch.

    Its Pinocchio calls run in the basis regressor's chunks, on a composite of as many
    copies of the kinematic model (:mod:`arsmc.composite`; one copy for one run).

    Args:
        regressor: The controller's basis regressor (kinematic model, basis).
        gain: K_O per joint [1/s], (nv,).
    """

    def __init__(self, regressor: BasisRegressor, gain: np.ndarray) -> None:
        self.regressor = regressor
        self.gain = np.asarray(gain, dtype=float)
        B, nv, p = regressor.Y.shape
        self.model = composite_model(regressor.model, regressor.chunk)
        self.data = self.model.createData()
        self._chunk = regressor.chunk
        self._starts = chunk_starts(B, regressor.chunk)
        self._raw = np.zeros_like(regressor.raw)
        self._Y = np.zeros((B, nv, p))
        self._zero = np.zeros(self.model.nv)
        self._zeros = np.zeros((B, nv))
        self._step = np.zeros((B, nv))
        self._static: list[np.ndarray] = []
        self.momentum = np.zeros((B, nv))
        self.drift = np.zeros((B, nv))
        self.friction = np.zeros((B, nv))
        self.residual = np.zeros((B, nv))

    def _rows(self, x: np.ndarray, start: int) -> np.ndarray:
        """One chunk's rows of a (B, n) array as the composite's vector."""
        return np.ascontiguousarray(x[start : start + self._chunk]).reshape(-1)

    def _momentum(self, q, dq, theta) -> np.ndarray:
        """p̂ = M̂(q) dq, (B, nv); keeps each chunk's R(q, 0, 0) for :meth:`evaluate`."""
        raw, model, data, zero = self._raw, self.model, self.data, self._zero
        regressor = pin.computeJointTorqueRegressor
        self._static = []
        for start in self._starts:
            q_k, dq_k = self._rows(q, start), self._rows(dq, start)
            static = regressor(model, data, q_k, zero, zero)
            _momentum_blocks(regressor(model, data, q_k, zero, dq_k), static, start, raw)
            self._static.append(static)
        _dot_theta(self.regressor.project(raw, self._zeros, self._Y), theta, self.momentum)
        return self.momentum

    def initial_momentum(self, q0, dq0, theta0) -> np.ndarray:
        """p̂(0), (B, nv)."""
        return self._momentum(q0, dq0, theta0).copy()

    def evaluate(self, q, dq, theta, integral, p0) -> np.ndarray:
        """r (B, nv) at the current state; also prepares the drift for :meth:`derivative`."""
        raw, model, data, zero = self._raw, self.model, self.data, self._zero
        regressor, integrate = pin.computeJointTorqueRegressor, pin.integrate
        self._momentum(q, dq, theta)
        # Ĉᵀ dq - ĝ = (Ṁ̂ dq - Ĉ dq) - ĝ, as one raw triple (A - B in inertial columns, C gravity)
        h = _steps(dq, self._step)
        for start, static in zip(self._starts, self._static, strict=True):
            q_k, dq_k, step_k = (self._rows(x, start) for x in (q, dq, self._step))
            q_plus, q_minus = integrate(model, q_k, step_k), integrate(model, q_k, -step_k)
            _drift_blocks(
                regressor(model, data, q_plus, zero, dq_k),
                regressor(model, data, q_minus, zero, dq_k),
                regressor(model, data, q_plus, zero, zero),
                regressor(model, data, q_minus, zero, zero),
                regressor(model, data, q_k, dq_k, zero),
                static,
                h,
                start,
                raw,
            )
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
