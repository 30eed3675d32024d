"""What the three regressor-based sliding laws share: S, Y in a basis, θ̂ and ∫e."""

from __future__ import annotations

import numpy as np

from ..basis_regressor import BasisRegressor
from ..errors import ConfigError
from ..parameters import ParameterBasis
from .base import Controller
from .gains import diagonal
from .sliding import SlidingSurface

__all__ = ["AdaptiveSliding"]


class AdaptiveSliding(Controller):
    """Base of ``arsmc``, ``compared`` and ``slotine-li``.

    Args:
        robot: The arm (only its kinematics and sizes are used).
        basis: Coordinates of θ̂.
        theta0: θ̂(0), (p,) or one row per run (B, p).
        Lambda, beta: Sliding-surface diagonals, (nv,).
        batch: Number of runs.
        coulomb_smoothing: tanh scale of the regressor's Coulomb columns [rad/s]; 0: sign.
    """

    def __init__(
        self,
        robot,
        basis: ParameterBasis,
        theta0,
        *,
        Lambda,
        beta,
        batch: int = 1,
        coulomb_smoothing: float = 0.0,
    ) -> None:
        super().__init__(robot.nq, robot.nv, batch)
        nv = robot.nv
        self.basis = basis
        self.surface = SlidingSurface(
            diagonal("controller.Lambda", Lambda, nv), diagonal("controller.beta", beta, nv), batch
        )
        self.regressor = BasisRegressor(robot.model, basis, batch, coulomb_smoothing)
        theta0 = np.asarray(theta0, dtype=float)
        if theta0.shape not in ((basis.size,), (self.batch, basis.size)):
            raise ConfigError(
                "controller.theta0",
                f"expected {basis.size} values ({', '.join(basis.names)}), "
                f"got shape {theta0.shape}",
            )
        if not np.all(np.isfinite(theta0)):
            raise ConfigError("controller.theta0", "values must be finite")
        self.theta0 = np.broadcast_to(theta0, (self.batch, basis.size)).copy()
        self.sliding = self.surface.S

    def _zero_state_with_theta0(self) -> np.ndarray:
        """z(0) with ∫e = 0, θ̂ = θ̂(0) and every other part zero."""
        z = np.zeros((self.batch, self.state_size))
        z[:, self.layout.slices["theta_hat"]] = self.theta0
        return z
