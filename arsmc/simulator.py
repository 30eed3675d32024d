"""Fixed-step simulation of a plant under a controller, for one run or a batch.

Two modes (decisions §4):

* ``continuous``: the controller is evaluated at every integration stage and its
  acceleration feedback (the K_D dS term) is closed exactly by the plant. This is the
  paper's continuous-time closed loop.
* ``sampled``: the controller runs at its own period ``control_dt`` with a zero-order
  hold, its state advances by forward Euler at that period, and the acceleration it
  feeds back is a low-pass-filtered difference of measured velocities. With a one-sample
  delay that loop is ddq_k ≈ -M⁻¹K_D ddq_(k-1): unstable whenever max|eig(M⁻¹K_D)| ≥ 1.
  The simulator checks this bound along the reference before it starts and refuses
  (or warns, if asked) with the value named.

Integrators: classic RK4, or semi-implicit Euler. Configurations step with
``pin.integrate`` when nq differs from nv (continuous joints).

Every state array has a leading batch axis: B runs of one robot and one controller
advance in lock-step. A run whose velocity leaves the divergence bound, or whose state
stops being finite, is recorded as diverged at that time and frozen; the others go on.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .closed_loop import ClosedLoop
from .controllers.base import Controller
from .errors import ConfigError, RealizabilityError
from .integrators import integrate_continuous, integrate_sampled
from .plant import Plant
from .recording import Recorder, Trajectory
from .references import Reference

__all__ = ["SimulatorSettings", "Trajectory", "run_batch"]

MODES = ("continuous", "sampled")
INTEGRATORS = ("rk4", "euler")


@dataclass(frozen=True)
class SimulatorSettings:
    """How a run is integrated.

    Attributes:
        mode: ``"continuous"`` or ``"sampled"``.
        integrator: ``"rk4"`` or ``"euler"`` (semi-implicit).
        dt: Integration step [s].
        duration: Simulated time [s].
        control_dt: Controller period in sampled mode [s]; a multiple of ``dt``.
        output_dt: Spacing of the recorded samples [s]; a multiple of ``dt``.
        divergence_limit: A joint speed above this counts as divergence [rad/s].
        acceleration_cutoff: Cut-off of the sampled acceleration filter [Hz].
        realizability: ``"error"`` or ``"warn"`` when sampled K_D dS cannot be stable.
    """

    mode: str = "continuous"
    integrator: str = "rk4"
    dt: float = 1e-3
    duration: float = 20.0
    control_dt: float | None = None
    output_dt: float | None = None
    divergence_limit: float = 1e3
    acceleration_cutoff: float = 50.0
    realizability: str = "error"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError("simulator.mode", f"expected one of {MODES}, got '{self.mode}'")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(
                "simulator.integrator", f"expected one of {INTEGRATORS}, got '{self.integrator}'"
            )
        for key in ("dt", "duration", "divergence_limit", "acceleration_cutoff"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"simulator.{key}", f"must be positive and finite, got {value!r}")
        for key in ("control_dt", "output_dt"):
            value = getattr(self, key)
            if value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"simulator.{key}", f"must be positive and finite, got {value!r}")
            ratio = value / self.dt
            if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
                raise ConfigError(
                    f"simulator.{key}",
                    f"must be a multiple of dt = {self.dt:g} s, got {value:g} s",
                )
        if self.realizability not in ("error", "warn"):
            raise ConfigError(
                "simulator.realizability", f"expected 'error' or 'warn', got '{self.realizability}'"
            )
        if self.duration < self.dt:
            raise ConfigError(
                "simulator.duration", f"must be at least dt = {self.dt:g} s, got {self.duration:g}"
            )

    @property
    def steps(self) -> int:
        """Number of integration steps."""
        return round(self.duration / self.dt)

    @property
    def control_every(self) -> int:
        """Integration steps per controller period (sampled mode)."""
        period = self.control_dt if self.control_dt is not None else self.dt
        return round(period / self.dt)

    @property
    def output_every(self) -> int:
        """Integration steps per recorded sample."""
        if self.output_dt is not None:
            return round(self.output_dt / self.dt)
        every = max(1, round(1e-3 / self.dt))  # 1 kHz records by default
        if self.mode == "sampled":
            every = max(every, self.control_every)
            every -= every % self.control_every
        return every


def _realizability(robot, controller: Controller, reference: Reference, settings, q0) -> float:
    """max |eig(M⁻¹ K_a)| at the initial states and along the reference."""
    gain = controller.acceleration_gain
    if not np.any(gain):
        return 0.0
    times = np.linspace(0.0, settings.duration, 41)
    configurations = [row for row in q0]
    configurations += [robot.configuration(reference.sample(t)[0]) for t in times]
    worst = 0.0
    for q in configurations:
        M = robot.mass_matrix(q)
        worst = max(
            worst, float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(M, np.diag(gain))))))
        )
    return worst


_RK4_REAL_LIMIT = 2.785  # RK4 is stable for h λ in [-2.785, 0] on the real axis


def _friction_stiffness(robot, plant: Plant, q0: np.ndarray) -> float:
    """The fastest decay rate of the plant's viscous friction, max eig(M⁻¹ diag(b)) [1/s]."""
    if not np.any(plant.damping):
        return 0.0
    rates = [
        np.linalg.eigvals(np.linalg.solve(robot.mass_matrix(q), np.diag(plant.damping)))
        for q in q0[:1]
    ]
    return float(np.max(np.real(rates)))


def run_batch(
    robot,
    plant: Plant,
    controller: Controller,
    reference: Reference,
    settings: SimulatorSettings,
    q0: np.ndarray,
    dq0: np.ndarray,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Integrate B runs in lock-step and record them.

    Args:
        robot: The arm (sizes, and the realizability check of sampled mode).
        plant: The plant, built for ``B`` runs.
        controller: The controller, built for the same ``B``.
        reference: The desired trajectory, shared by the batch.
        settings: Step, duration, mode and integrator.
        q0: Initial configurations (B, nq). dq0: initial velocities (B, nv).
        progress: Called as progress(step, steps) about a hundred times.

    Returns:
        The recorded :class:`Trajectory`; runs that diverged are marked in it.

    Raises:
        RealizabilityError: Sampled mode with K_D beyond the bound and realizability="error".
    """
    B, nq, nv = plant.batch, plant.nq, plant.nv
    if controller.batch != B:
        raise ValueError(f"plant has batch {B}, controller {controller.batch}")
    q0 = np.asarray(q0, dtype=float).reshape(B, nq)
    dq0 = np.asarray(dq0, dtype=float).reshape(B, nv)
    f = ClosedLoop(plant, controller, reference)
    nz = controller.state_size
    X = np.zeros((B, f.nx))
    X[:, :nq], X[:, nq : nq + nv] = q0, dq0
    X[:, nq + nv :] = controller.initial_state(q0, dq0)

    rate = _friction_stiffness(robot, plant, q0)
    if settings.integrator == "rk4" and rate * settings.dt > _RK4_REAL_LIMIT:
        warnings.warn(
            f"dt = {settings.dt:g} s is beyond the RK4 stability limit of the plant's viscous "
            f"friction: its fastest mode decays at {rate:.3g} 1/s and needs dt < "
            f"{_RK4_REAL_LIMIT / rate:.2g} s (a light link with a large URDF damping)",
            stacklevel=2,
        )
    if settings.mode == "continuous":
        plant.close_loop(controller.acceleration_gain)
    else:
        plant.close_loop(np.zeros(nv))
        bound = _realizability(robot, controller, reference, settings, q0)
        if bound >= 1.0:
            message = (
                f"sampled mode cannot realize the K_D dS term: max|eig(M⁻¹K_D)| = {bound:.3g} "
                "≥ 1 along the reference, so the filtered-acceleration loop "
                "ddq_k ≈ -M⁻¹K_D ddq_(k-1) is unstable; use mode = 'continuous' or a smaller K_D"
            )
            if settings.realizability == "error":
                raise RealizabilityError("controller.KD", message, bound)
            warnings.warn(message, stacklevel=2)

    steps = settings.steps
    every = settings.output_every
    n_out = steps // every + 1
    rec = Recorder(B, n_out, nq, nv, nz)
    stepper = integrate_continuous if settings.mode == "continuous" else integrate_sampled
    stepper(f, X, settings, rec, progress)
    return rec.trajectory()
