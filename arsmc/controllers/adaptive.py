"""What the three regressor-based sliding laws share: S, Y in a basis, θ̂ and ∫e."""

from __future__ import annotations

import numpy as np

from ..basis_regressor import BasisRegressor
from ..errors import ConfigError
from ..parameters import ParameterBasis
from .base import ControlIO, Controller, StateLayout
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
        self._integral = slice(0, robot.nv)  # every layout starts with ∫e
        self._robot = robot  # for keep_physical (kinematics and the URDF's start only)
        self.projection = None  # a PhysicalProjection once keep_physical() is called

    def _set_layout(self, *extra: tuple[str, int]) -> None:
        """State ∫e, θ̂, then ``extra`` parts; ``_offsets``: where each part starts (the
        compiled laws index z by them)."""
        self.layout = StateLayout((("integral", self.nv), ("theta_hat", self.basis.size), *extra))
        self._offsets = np.array([start.start for start in self.layout.slices.values()])

    def keep_physical(self) -> None:
        """Keep θ̂ physically consistent from now on (:mod:`arsmc.projection`).

        Adds the log-Cholesky witness φ to the state; θ̂(0) becomes the closest
        physical point to the given one (``theta0_distance``: how far that was). Call
        before :meth:`initial_state`.
        """
        from ..projection import PhysicalProjection

        if self.projection is not None:
            return
        gamma = getattr(self, "gamma", np.ones(self.basis.size))
        projection = PhysicalProjection(self._robot, self.basis, gamma)
        phi0, theta0, distance = projection.initial(self.theta0)
        self.projection = projection
        self.witness0 = np.broadcast_to(phi0, (self.batch, projection.size)).copy()
        self.theta0_given = self.theta0.copy()
        self.theta0 = np.broadcast_to(theta0, self.theta0.shape).copy()
        self.theta0_distance = distance
        self.layout = StateLayout((*self.layout.parts, ("physical_witness", projection.size)))
        self._offsets = np.array([part.start for part in self.layout.slices.values()])

    def _projected(self, law, io: ControlIO):
        """``law`` followed by the projection of its θ̂ derivative (keep_physical)."""
        theta = self.layout.slices["theta_hat"]
        witness = self.layout.slices["physical_witness"]
        derivative = self.projection.derivative
        z, dz = io.z, io.dz
        raw = np.zeros((self.batch, self.basis.size))

        def projected():
            law()
            raw[:] = dz[:, theta]
            derivative(z[:, theta], z[:, witness], raw, dz[:, theta], dz[:, witness])

        return projected

    def _bind_estimate(self, io: ControlIO, target: np.ndarray):
        """``estimate()`` writing what sign(E) compares F_est with into ``target`` (an
        observer's residual), or None: the target is the oracle's F̃, ``io.perturbation``."""
        return None

    def _bind_law(self, Y, io: ControlIO, target):
        """``law()``: the law's compiled kernel with its arguments bound: Y, the surface's
        buffers, ``target`` (see :meth:`_bind_estimate`) and the outputs of ``io``."""
        raise NotImplementedError

    def bind(self, io: ControlIO):
        """The step of every regressor law: the surface, then Y, then the law's kernel."""
        surface, regressor = self.surface, self.regressor
        slide = surface.bind(io.x, io.dq, io.z[:, self._integral], io.S)
        Y = regressor.new_output()
        regress = regressor.bind(io.q, io.dq, surface.v_plus, surface.v_minus, surface.ddq_r, Y)
        target = np.zeros((self.batch, self.nv))
        estimate = self._bind_estimate(io, target)
        law = self._bind_law(Y, io, target if estimate is not None else io.perturbation)
        if self.projection is not None:
            law = self._projected(law, io)
        if estimate is None:

            def step(t, reference):
                slide(reference)
                regress()
                law()

            return step

        def observed_step(t, reference):
            slide(reference)
            regress()
            estimate()
            law()

        return observed_step

    def _zero_state_with_theta0(self) -> np.ndarray:
        """z(0) with ∫e = 0, θ̂ = θ̂(0) and every other part zero."""
        z = np.zeros((self.batch, self.state_size))
        z[:, self.layout.slices["theta_hat"]] = self.theta0
        if self.projection is not None:
            z[:, self.layout.slices["physical_witness"]] = self.witness0
        return z
