"""The classic adaptive law of Slotine and Li, on the same sliding variable.

    u = Y θ̂ - K S,     dθ̂/dt = -γ Yᵀ S.

With the Christoffel C (Ṁ - 2C skew) it gives S → 0 and bounded θ̂ for any
constant parameters; it has no term for a perturbation.
"""

from __future__ import annotations

from typing import ClassVar

import numba

from .adaptive import AdaptiveSliding
from .gains import diagonal

__all__ = ["SlotineLiController"]


@numba.njit(cache=True)
def _slotine_li_law(Y, z, dz, at, e, S, K, gamma, w):  # pragma: no cover
    B, n, p = Y.shape
    i_int, i_theta = at[0], at[1]
    for b in range(B):
        for i in range(n):
            acc = 0.0
            for c in range(p):
                acc += Y[b, i, c] * z[b, i_theta + c]
            w[b, i] = acc - K[i] * S[b, i]
            dz[b, i_int + i] = e[b, i]
        for c in range(p):
            acc = 0.0
            for i in range(n):
                acc += Y[b, i, c] * S[b, i]
            dz[b, i_theta + c] = -gamma[c] * acc


class SlotineLiController(AdaptiveSliding):
    """Slotine-Li adaptive control (``slotine-li``); K is the ``Kp`` gain."""

    name: ClassVar[str] = "slotine-li"

    def __init__(
        self,
        robot,
        basis,
        theta0,
        *,
        Lambda,
        beta,
        Kp,
        gamma,
        batch: int = 1,
        coulomb_smoothing: float = 0.0,
    ) -> None:
        super().__init__(
            robot,
            basis,
            theta0,
            Lambda=Lambda,
            beta=beta,
            batch=batch,
            coulomb_smoothing=coulomb_smoothing,
        )
        nv, p = robot.nv, basis.size
        self.K = diagonal("controller.Kp", Kp, nv)
        self.gamma = diagonal("controller.gamma", gamma, p, allow_zero=True)
        self._set_layout()

    def initial_state(self, q0, dq0):
        return self._zero_state_with_theta0()

    def _bind_law(self, Y, io, target):
        e, S, offsets, K, gamma = self.surface.e, io.S, self._offsets, self.K, self.gamma
        z, dz, w = io.z, io.dz, io.w

        def law():
            _slotine_li_law(Y, z, dz, offsets, e, S, K, gamma, w)

        return law
