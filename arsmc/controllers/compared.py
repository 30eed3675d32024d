"""The paper's compared method: Table 1, "new" column (reference [12] as adapted).

    u = Y θ̂ - K_p S - F_est,     dθ̂/dt = -γ Yᵀ S,     dF_est/dt = Γ S.

No acceleration feedback and no λ_min. With the paper's Γ = diag(15000, 10000) the
closed loop is stiff: fixed-step RK4 needs dt = 1e-4 s (decisions §12).
"""

from __future__ import annotations

from typing import ClassVar

import numba
import numpy as np

from .adaptive import AdaptiveSliding
from .gains import diagonal

__all__ = ["ComparedController"]


@numba.njit(cache=True)
def _compared_law(Y, z, dz, at, e, S, Kp, Gamma, gamma, w):  # pragma: no cover
    B, n, p = Y.shape
    i_int, i_theta, i_F = at[0], at[1], at[2]
    for b in range(B):
        for i in range(n):
            acc = 0.0
            for c in range(p):
                acc += Y[b, i, c] * z[b, i_theta + c]
            w[b, i] = acc - Kp[i] * S[b, i] - z[b, i_F + i]
            dz[b, i_F + i] = Gamma[i] * S[b, i]
            dz[b, i_int + i] = e[b, i]
        for c in range(p):
            acc = 0.0
            for i in range(n):
                acc += Y[b, i, c] * S[b, i]
            dz[b, i_theta + c] = -gamma[c] * acc


class ComparedController(AdaptiveSliding):
    """The compared method (``compared``).

    Args:
        robot, basis, theta0, Lambda, beta, batch, coulomb_smoothing: As for
            :class:`~arsmc.controllers.adaptive.AdaptiveSliding`.
        Kp: Per-joint diagonal of K_p.
        Gamma: Per-joint adaptation rate of F_est.
        gamma: Per-parameter adaptation rate of θ̂.
        F0: F_est(0) [N m].
    """

    name: ClassVar[str] = "compared"

    def __init__(
        self,
        robot,
        basis,
        theta0,
        *,
        Lambda,
        beta,
        Kp,
        Gamma,
        gamma,
        F0=0.0,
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
        self.Kp = diagonal("controller.Kp", Kp, nv)
        self.Gamma = diagonal("controller.Gamma", Gamma, nv)
        self.gamma = diagonal("controller.gamma", gamma, p, allow_zero=True)
        self.F0 = np.broadcast_to(np.asarray(F0, dtype=float), (self.batch, nv)).copy()
        self._set_layout(("F_est", nv))

    def initial_state(self, q0, dq0):
        z = self._zero_state_with_theta0()
        z[:, self.layout.slices["F_est"]] = self.F0
        return z

    def _bind_law(self, Y, io, target):
        e, S, offsets = self.surface.e, io.S, self._offsets
        Kp, Gamma, gamma = self.Kp, self.Gamma, self.gamma
        z, dz, w = io.z, io.dz, io.w

        def law():
            _compared_law(Y, z, dz, offsets, e, S, Kp, Gamma, gamma, w)

        return law
