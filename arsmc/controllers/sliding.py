"""The sliding variable with an integral term, eqs. (4)-(5), shared by the adaptive laws.

    e = q - q_d,     S = de + Λ e + β ∫e,
    dq_r = dq_d - Λ e - β ∫e,     ddq_r = ddq_d - Λ de - β e,     S = dq - dq_r.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["SlidingSurface"]


@numba.njit(cache=True)
def _sliding(x, dq, integral, ref, Lam, beta, e, S, dq_r, ddq_r):  # pragma: no cover
    B, n = dq.shape
    for b in range(B):
        for j in range(n):
            ej = x[b, j] - ref[0, j]
            dej = dq[b, j] - ref[1, j]
            e[b, j] = ej
            r = ref[1, j] - Lam[j] * ej - beta[j] * integral[b, j]
            dq_r[b, j] = r
            ddq_r[b, j] = ref[2, j] - Lam[j] * dej - beta[j] * ej
            S[b, j] = dq[b, j] - r


class SlidingSurface:
    """Evaluates e, S, dq_r and ddq_r for a batch, into its own buffers.

    Args:
        Lambda: Diagonal of Λ [1/s], (nv,).
        beta: Diagonal of β [1/s^2], (nv,).
        batch: Number of runs.
    """

    def __init__(self, Lambda: np.ndarray, beta: np.ndarray, batch: int = 1) -> None:
        self.Lambda = np.ascontiguousarray(Lambda, dtype=float)
        self.beta = np.ascontiguousarray(beta, dtype=float)
        nv = self.Lambda.shape[0]
        self.e = np.zeros((batch, nv))
        self.S = np.zeros((batch, nv))
        self.dq_r = np.zeros((batch, nv))
        self.ddq_r = np.zeros((batch, nv))

    def evaluate(self, x, dq, integral, reference) -> None:
        """Fill e, S, dq_r, ddq_r from coordinates x, velocities dq and ∫e (all (B, nv))."""
        _sliding(
            x, dq, integral, reference, self.Lambda, self.beta, self.e, self.S, self.dq_r,
            self.ddq_r,
        )
