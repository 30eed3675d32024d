"""The classic adaptive law of Slotine and Li, on the same sliding variable.

    u = Y θ̂ - K S,     dθ̂/dt = -γ Yᵀ S.

With the Christoffel C (Ṁ - 2C skew) it gives S → 0 and bounded θ̂ for any
constant parameters; it has no term for a perturbation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numba
import numpy as np

from ..config import JOINTS, joints, option, parameters
from ..parameters import ParameterBasis
from .adaptive import AdaptiveSliding, SlidingConfig
from .gains import adaptation_rates, diagonal

if TYPE_CHECKING:
    import numpy.typing as npt

    from ..arrays import FloatArray
    from ..robot import Robot

__all__ = ["SlotineLiConfig", "SlotineLiController"]


@numba.njit(cache=True)
def slotine_li_law(  # pragma: no cover
    Y: FloatArray,
    z: FloatArray,
    dz: FloatArray,
    at: npt.NDArray[np.int64],
    e: FloatArray,
    S: FloatArray,
    ddq_r: FloatArray,
    target: FloatArray,
    gains: FloatArray,
    rates: FloatArray,
    w: FloatArray,
) -> None:
    """w and dz; ``gains`` row K; ``rates`` γ (the laws' common kernel signature, see
    :mod:`arsmc.compiled`)."""
    B, n, p = Y.shape
    K, gamma = gains[0], rates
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


@dataclass(frozen=True, eq=False)
class SlotineLiConfig(SlidingConfig):
    """The Slotine-Li law (``controller.name = "slotine-li"``).

    Attributes:
        Lambda, beta, basis, theta0, theta0_scale, coulomb_smoothing: As for every
            sliding law (:class:`~arsmc.controllers.adaptive.SlidingConfig`).
        Kp: Diagonal of K in u = Y θ̂ - K S [N m s/rad].
        gamma: Diagonal of γ, one per parameter; None: 0.02 |θ̂(0)| per parameter.
    """

    label: ClassVar[str] = "the slotine-li law"

    Kp: np.ndarray = option("diagonal of K [N m s/rad]", JOINTS, joints("positive"))
    gamma: np.ndarray | None = option(
        "diagonal of γ, θ̂ adaptation, one per parameter",
        JOINTS,
        parameters("non-negative"),
        derived="0.02 |θ̂(0)|",
    )


class SlotineLiController(AdaptiveSliding):
    """Slotine-Li adaptive control (``slotine-li``); see :class:`SlotineLiConfig`."""

    name: ClassVar[str] = "slotine-li"
    Config: ClassVar[type[SlotineLiConfig]] = SlotineLiConfig
    config: SlotineLiConfig

    def __init__(
        self,
        robot: Robot,
        config: SlotineLiConfig | None = None,
        *,
        batch: int = 1,
        theta0: np.ndarray | None = None,
        basis: ParameterBasis | None = None,
    ) -> None:
        super().__init__(robot, config, batch=batch, theta0=theta0, basis=basis)
        config = self.config
        p = self.basis.size
        self.K = config.Kp
        gamma = adaptation_rates(self.theta0) if config.gamma is None else config.gamma
        self.gamma = diagonal("controller.gamma", gamma, p, allow_zero=True)
        self._set_layout()
        self.kernel = slotine_li_law
        self.kernel_gains = (self.K[None].copy(), self.gamma)

    def initial_state(self, q0: FloatArray, dq0: FloatArray) -> FloatArray:
        return self._zero_state_with_theta0()

    def _bind_law(self, Y, io, target):
        s = self.surface
        e, S, ddq_r, offsets = s.e, io.S, s.ddq_r, self._offsets
        gains, rates = self.kernel_gains
        z, dz, w = io.z, io.dz, io.w

        def law():
            slotine_li_law(Y, z, dz, offsets, e, S, ddq_r, target, gains, rates, w)

        return law
