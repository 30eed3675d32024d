"""What the three regressor-based sliding laws share: S, Y in a basis, θ̂ and ∫e."""

from __future__ import annotations

import numpy as np

from ..basis_regressor import BasisRegressor
from ..errors import ConfigError
from ..parameters import ParameterBasis
from .base import Controller, StateLayout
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
        self.uses_estimate = False  # True where _target computes an estimate (observer)
        self._integral = slice(0, robot.nv)  # every layout starts with ∫e

    def _set_layout(self, *extra: tuple[str, int]) -> None:
        """State ∫e, θ̂, then ``extra`` parts; ``_offsets``: where each part starts (the
        compiled laws index z by them)."""
        self.layout = StateLayout((("integral", self.nv), ("theta_hat", self.basis.size), *extra))
        self._offsets = np.array([start.start for start in self.layout.slices.values()])

    def _target(self, q, dq, z, perturbation):
        """What sign(E) compares F_est with: the oracle's F̃, unless ``uses_estimate``."""
        return perturbation

    def _law(self, Y, z, dz, target, w) -> None:
        """w and dz from the regressor Y and the surface's current buffers."""
        self._bind_law(Y, z, dz, w)(target)

    def _bind_law(self, Y, z, dz, w):
        """``law(target)``: the law's compiled kernel with every argument but the target
        bound (the target may change per call: the oracle's F̃ buffer or an observer's r)."""
        raise NotImplementedError

    def evaluate(self, t, q, x, dq, reference, z, perturbation, w, dz) -> None:
        surface = self.surface
        surface.evaluate(x, dq, z[:, self._integral], reference)
        Y = self.regressor.evaluate(
            q, dq, surface.dq_r, surface.ddq_r, surface.v_plus, surface.v_minus
        )
        target = self._target(q, dq, z, perturbation) if self.uses_estimate else perturbation
        self._law(Y, z, dz, target, w)

    def bind(self, q, x, dq, z, dz, w):
        surface = self.surface
        slide = surface.bind(x, dq, z[:, self._integral])
        regress = self.regressor.bind(q, dq, surface.v_plus, surface.v_minus, surface.ddq_r)
        law = self._bind_law(self.regressor.Y, z, dz, w)
        if not self.uses_estimate:  # the target is the oracle's F̃ buffer itself

            def step(t, reference, perturbation):
                slide(reference)
                regress()
                law(perturbation)

            return step
        target = self._target

        def observed_step(t, reference, perturbation):
            slide(reference)
            regress()
            law(target(q, dq, z, perturbation))

        return observed_step

    def _zero_state_with_theta0(self) -> np.ndarray:
        """z(0) with ∫e = 0, θ̂ = θ̂(0) and every other part zero."""
        z = np.zeros((self.batch, self.state_size))
        z[:, self.layout.slices["theta_hat"]] = self.theta0
        return z
