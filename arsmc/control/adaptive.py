"""What the three regressor-based sliding laws share: S, Y in a basis, θ̂ and ∫e."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..core.config import (
    JOINTS,
    NUMBER,
    TEXT,
    LawConfig,
    choice,
    joints,
    number,
    option,
    parameters,
)
from ..core.errors import ConfigError
from ..model.basis import ParameterBasis
from ..model.basis_regressor import BasisRegressor
from ..model.parameters import base_parameters
from ..signals import paper
from .base import ControlIO, Controller, StateLayout
from .gains import MODEL_ERROR, adaptation_rates, diagonal, sliding_gains
from .sliding import SlidingSurface

if TYPE_CHECKING:
    from ..core.arrays import ArrayLike, FloatArray
    from ..model.projection import PhysicalProjection
    from ..model.robot import Robot

__all__ = ["AdaptiveSliding", "SlidingConfig", "parameter_basis"]

BASES = ("auto", "paper", "base", "base-split")


def _theta0(key: str, value: Any, context: Any) -> Any:
    if isinstance(value, str):
        if value != "nominal" and not value.endswith(".json"):
            raise ConfigError(
                key, f"expected a list, 'nominal' or an identification.json, got '{value}'"
            )
        return value
    return parameters()(key, value, context)


@dataclass(frozen=True, eq=False)
class SlidingConfig(LawConfig):
    """What every regressor-based sliding law takes: the surface and θ̂'s coordinates.

    Attributes:
        Lambda: Diagonal of Λ in S = de + Λ e + β ∫e [1/s].
        beta: Diagonal of β [1/s²].
        basis: Coordinates of θ̂: ``auto`` (the paper's θ on the paper's arm, else
            ``base``), ``paper``, ``base`` (QR base set plus friction) or ``base-split``
            (decisions §10).
        theta0: θ̂(0) in that basis, or ``"nominal"``: the URDF's values × theta0_scale.
        theta0_scale: Factor on the nominal θ̂(0) [-] (only with theta0 = "nominal").
        coulomb_smoothing: tanh scale of the regressor's Coulomb columns [rad/s]; 0: sign.
        physical: Keep θ̂ physically consistent (:mod:`arsmc.model.projection`); off by default.
    """

    Lambda: np.ndarray = option("diagonal of Λ [1/s]", JOINTS, joints("positive"))
    beta: np.ndarray = option("diagonal of β [1/s^2]", JOINTS, joints("positive"))
    basis: str = option("coordinates of θ̂: auto | paper | base | base-split", TEXT, choice(*BASES))
    theta0: Any = option(
        "θ̂(0): a list, 'nominal' (the URDF's times theta0_scale) or an identification.json",
        (list, str),
        _theta0,
        path=True,
    )
    theta0_scale: float | None = option(
        "factor on the nominal θ̂(0) [-]",
        NUMBER,
        number("positive"),
        only={"theta0": ("nominal",)},
    )
    coulomb_smoothing: float = option(
        "tanh scale of the regressor's Coulomb columns [rad/s]", NUMBER, number("non-negative")
    )
    physical: bool = option(
        "keep θ̂ physically consistent (M̂ positive definite)", (bool,), default=False
    )

    @classmethod
    def defaults(cls, robot: Any) -> dict[str, Any]:
        generic = {
            **sliding_gains(robot),
            "basis": "auto",
            "theta0": "nominal",
            "theta0_scale": MODEL_ERROR,
            "coulomb_smoothing": 0.0,
            "physical": False,
        }
        if paper.is_paper_arm(robot):
            return cls.mine({**generic, "theta0_scale": 1.0, **paper.CONTROLLER})
        return cls.mine(generic)


def parameter_basis(robot: Robot, name: str, coulomb: bool = True) -> ParameterBasis:
    """The coordinates θ̂ is adapted in (``controller.basis``, decisions §10).

    Args:
        robot: The arm.
        name: ``auto``, ``paper``, ``base`` or ``base-split``.
        coulomb: The base sets have a Coulomb term per joint with URDF friction; False
            leaves them out (:func:`~arsmc.model.parameters.base_parameters`).
    """
    if name == "auto":
        name = "paper" if paper.is_paper_arm(robot) else "base"
    if name == "paper":
        try:
            return paper.paper_basis(robot)
        except ValueError as exc:
            raise ConfigError("controller.basis", str(exc)) from None
    if name in ("base", "base-split"):
        return base_parameters(robot, split_gravity=name == "base-split", coulomb=coulomb)
    raise ConfigError("controller.basis", f"expected one of {', '.join(BASES)}, got '{name}'")


def nominal_factors(basis: ParameterBasis, scale: float) -> np.ndarray:
    """Factors of the nominal θ̂(0): ``scale`` on inertial coordinates, and on friction
    coordinates never above 1 (:func:`~arsmc.control.gains.estimate_factors`)."""
    from .gains import estimate_factors

    inertial, friction = estimate_factors(scale)
    is_friction = np.array([n.endswith((".viscous", ".coulomb")) for n in basis.names], bool)
    return np.where(is_friction, friction, inertial)


def identified_theta0(path: str, basis: ParameterBasis) -> np.ndarray:
    """θ̂(0) from the ``identification.json`` of ``arsmc identify``, in the same basis."""
    import json
    from pathlib import Path

    file = Path(path)
    if not file.is_file():
        raise ConfigError("controller.theta0", f"no such file: {file}")
    try:
        data = json.loads(file.read_text())
        names, values = data["names"], data["base_parameters"]
    except (ValueError, KeyError, TypeError):
        raise ConfigError(
            "controller.theta0", f"{file}: not an identification.json of arsmc identify"
        ) from None
    if list(names) != list(basis.names) and set(basis.names) <= set(names):
        by_name = dict(zip(names, values, strict=True))  # a basis without Coulomb terms
        return np.array([by_name[n] for n in basis.names], dtype=float)
    if list(names) != list(basis.names):
        raise ConfigError(
            "controller.theta0",
            f"{file}: identified in another basis ({data.get('basis')}, {len(names)} "
            f"parameters) than the controller's ({basis.name}, {basis.size})",
        )
    return np.asarray(values, dtype=float)


class AdaptiveSliding(Controller):
    """Base of ``arsmc``, ``compared`` and ``slotine-li``.

    The constructor is the experimenter's side: it picks θ̂'s coordinates and, for
    ``theta0 = "nominal"``, reads the URDF's values as the initial estimate. The law
    itself sees only the kinematics and sizes of the arm.

    Args:
        robot: The arm.
        config: The law's configuration (its ``Config``); None: the defaults on ``robot``.
        batch: Number of runs.
        theta0: Per-run θ̂(0) (B, p), overriding ``config.theta0`` (sweeps).
        basis: θ̂'s coordinates if already found, instead of ``config.basis``.
    """

    config: SlidingConfig
    kernel: Callable[..., None]
    """The law's compiled kernel (the common signature of :mod:`arsmc.sim.compiled`)."""
    kernel_gains: tuple[np.ndarray, np.ndarray]
    """Its per-joint gain rows and per-parameter rates."""
    F0: np.ndarray
    """F_est(0) (B, nv), for a law with an ``F_est`` part."""

    @classmethod
    def models_coulomb(cls, config: SlidingConfig) -> bool:
        """Whether θ̂ has the URDF's Coulomb terms (base sets only): True unless the law
        estimates Coulomb friction as part of its perturbation (the proposed law with
        the oracle, whose target F̃ = τ_d - F_c holds all of it)."""
        return True

    def __init__(
        self,
        robot: Robot,
        config: SlidingConfig | None = None,
        *,
        batch: int = 1,
        theta0: np.ndarray | None = None,
        basis: ParameterBasis | None = None,
    ) -> None:
        super().__init__(robot.nq, robot.nv, batch)
        if config is None:
            config = cast(SlidingConfig, self.Config.for_robot(robot))
        self.config = config
        if basis is None:
            basis = parameter_basis(robot, config.basis, self.models_coulomb(config))
        self.basis = basis
        self.surface = SlidingSurface(config.Lambda, config.beta, batch)
        self.regressor = BasisRegressor(robot.model, basis, batch, config.coulomb_smoothing)
        if theta0 is None:
            if isinstance(config.theta0, str) and config.theta0.endswith(".json"):
                theta0 = identified_theta0(config.theta0, basis)
            elif isinstance(config.theta0, str):  # "nominal": the URDF's values, scaled
                scale = 1.0 if config.theta0_scale is None else config.theta0_scale
                theta0 = basis.values * nominal_factors(basis, scale)
            else:
                theta0 = config.theta0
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
        self.projection: PhysicalProjection | None = None  # set by keep_physical()
        self._setup_law(robot)

    def _setup_law(self, robot: Robot) -> None:
        """The law's own part of the constructor, from ``self.config``: its gains, its
        state layout (:meth:`_set_layout`), ``kernel`` and ``kernel_gains``."""
        raise NotImplementedError

    def _adaptation_rates(self, gamma: ArrayLike | None) -> np.ndarray:
        """γ (p,): ``gamma`` as given, or 0.02 |θ̂(0)| per parameter when None."""
        rates = adaptation_rates(self.theta0) if gamma is None else gamma
        return diagonal("controller.gamma", rates, self.basis.size, allow_zero=True)

    def _set_layout(self, *extra: tuple[str, int]) -> None:
        """State ∫e, θ̂, then ``extra`` parts; ``_offsets``: where each part starts (the
        compiled laws index z by them)."""
        self.layout = StateLayout((("integral", self.nv), ("theta_hat", self.basis.size), *extra))
        self._offsets = np.array([start.start for start in self.layout.slices.values()])

    def keep_physical(self) -> None:
        """Keep θ̂ physically consistent from now on (:mod:`arsmc.model.projection`).

        Adds the log-Cholesky witness φ to the state; θ̂(0) becomes the closest
        physical point to the given one (``theta0_distance``: how far that was). Call
        before :meth:`initial_state`.
        """
        from ..model.projection import PhysicalProjection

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
        if self.projection is None:
            raise RuntimeError("_projected needs keep_physical() first")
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

    def _bind_law(self, Y: np.ndarray, io: ControlIO, target: np.ndarray | None):
        """``law()``: the law's compiled kernel with its arguments bound: Y, the surface's
        buffers, ``target`` (see :meth:`_bind_estimate`) and the outputs of ``io``."""
        s, kernel = self.surface, self.kernel
        e, S, ddq_r, offsets = s.e, io.S, s.ddq_r, self._offsets
        gains, rates = self.kernel_gains
        z, dz, w = io.z, io.dz, io.w

        def law():
            kernel(Y, z, dz, offsets, e, S, ddq_r, target, gains, rates, w)

        return law

    def initial_state(self, q0: FloatArray, dq0: FloatArray) -> FloatArray:
        """z(0): ∫e = 0, θ̂ = θ̂(0), F_est = F0 (laws with an estimate), the rest zero."""
        return self._zero_state_with_theta0()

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
        if "F_est" in self.layout:
            z[:, self.layout.slices["F_est"]] = self.F0
        if self.projection is not None:
            z[:, self.layout.slices["physical_witness"]] = self.witness0
        return z
