"""The digital controller: a law as a robot runs it, one sample per period.

:class:`SampledController` is one period of any registered law for B runs in
lock-step; :class:`DigitalController` is that step for one run, with numpy (nv,)
arrays in and out, for a robot's loop or another simulator. ``simulator.mode =
"sampled"`` runs :class:`SampledController` itself between the plant's steps, so a
sampled simulation tests the code a robot would run. Where the native extension is
built, a period is one call of the compiled :func:`arsmc.sim.period.period` (made of
this module's and the laws' kernels); otherwise, and with ``ARSMC_COMPILED=0``, it is
the Python period of :meth:`SampledController.__call__`, with the same results to
round-off.

One period at t_k, from what a robot has at that instant:

1. the encoder pipeline (:mod:`arsmc.control.sensors`) turns the true (q, dq) into the
   measured coordinates x_k and velocity v_k;
2. the acceleration of the K_D dS term is estimated from the controller's own velocity
   samples, â_k = â_(k-1) + α ((v_k - v_(k-1))/T - â_(k-1)), α = 1 - exp(-2π f_a T)
   with f_a = ``simulator.acceleration_cutoff`` (docs/decisions.md §14);
3. the law gives w_k and dz_k from (x_k, v_k, q_d(t_k), z_k); the command is
   u_k = w_k - K_D â_k, clipped at the effort limits when the plant saturates and
   rounded to the drive's torque step;
4. the torque applied over [t_k, t_(k+1)) is u_(k-d) (d = ``actuators.delay``; zero
   before the first command), and an observer is completed with it: the controller
   knows the torque it sent;
5. the state advances by forward Euler over the period: z_(k+1) = z_k + T dz_k.

It never reads the plant: an ``oracle`` estimator (the plant's true perturbation) is
refused.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..control.base import ControlIO, Controller
from ..control.sensors import VELOCITY_SOURCES, Actuators, Sensors, filter_coefficient, measure
from ..core.errors import OracleUnavailableError
from ..signals.references import Reference
from . import compiled
from .period import _actuate, _advance
from .period import period as period_kernel

if TYPE_CHECKING:
    from ..core.arrays import ArrayLike
    from ..model.robot import Robot

__all__ = ["DigitalController", "Packs", "SampledController", "plan"]


class SampledController:
    """One period of a law for B runs: measure, estimate, command, delay, advance.

    Args:
        robot: The arm (sizes; coordinates of continuous joints).
        controller: The law, built for B runs; not an ``oracle`` estimator.
        reference: q_d, dq_d, ddq_d of t.
        period: Controller period T [s].
        sensors: The encoder pipeline.
        actuators: Delay, torque step, saturation.
        acceleration_cutoff: f_a of the acceleration estimate [Hz].

    Raises:
        OracleUnavailableError: The law needs the plant's true perturbation.
    """

    def __init__(
        self,
        robot: Robot,
        controller: Controller,
        reference: Reference,
        period: float,
        sensors: Sensors,
        actuators: Actuators,
        acceleration_cutoff: float = 50.0,
    ) -> None:
        if controller.needs_perturbation:
            raise OracleUnavailableError(
                "controller.estimator",
                "a digital controller sees only what a robot measures (positions, velocities, "
                "its own torques); the 'oracle' estimator reads the plant's true perturbation "
                "F̃. Use estimator = 'observer' (or mode = 'continuous' for the oracle)",
            )
        B, nq, nv = controller.batch, robot.nq, robot.nv
        self.robot, self.controller, self.reference = robot, controller, reference
        self.period = float(period)
        self.sensors, self.actuators = sensors, actuators
        self.batch, self.nq, self.nv = B, nq, nv
        self.euclidean = nq == nv
        self.alpha = filter_coefficient(acceleration_cutoff, self.period)
        self.alpha_v = sensors.velocity_alpha(self.period)
        self._source = VELOCITY_SOURCES.index(sensors.velocity)
        self._rng = np.random.default_rng(sensors.seed)
        scale = np.stack(
            [
                sensors.position_noise,
                sensors.velocity_noise if sensors.velocity_noise is not None else np.zeros(nv),
            ]
        )
        self._noise_scale = scale[:, None, :]
        self._no_noise = np.zeros((0, B, nv))
        self._noisy = sensors.noisy
        self.x = np.zeros((B, nv))  # measured coordinates
        self.q = self.x if self.euclidean else np.zeros((B, nq))  # measured configuration
        self.v = np.zeros((B, nv))  # velocity estimate
        self._x_true = np.zeros((B, nv))
        self._previous = np.zeros((B, nv))
        self._velocity = np.zeros((B, nv))
        self._last_v = np.zeros((B, nv))
        self.acceleration = np.zeros((B, nv))
        self.z = np.zeros((B, controller.state_size))
        self.dz = np.zeros_like(self.z)
        self.w = np.zeros((B, nv))
        self.S = np.zeros((B, nv))
        self.tau = np.zeros((B, nv))
        self.unsaturated = np.zeros((B, nv))
        self._queue = np.zeros((actuators.delay, B, nv))
        self._flags = np.zeros(2, dtype=np.int64)  # the delay line's head; 1 once started
        self.ref = np.zeros((3, nv))
        self._gain = np.array(controller.acceleration_gain, dtype=float)  # writeable, as the pack's
        io = ControlIO(self.q, self.x, self.v, self.z, None, self.w, self.dz, self.S)
        self._control = controller.bind(io)
        self._torque_slot = controller.torque_slot(self.dz)
        self.packs = plan(self)
        """The compiled period's packs (:mod:`arsmc.sim.sampled_loop`), or None: Python."""

    def _coordinates(self, q: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        """Joint coordinates of the true q, continuous joints within π of ``anchor``
        (the reference's angle: the error is the shortest angle)."""
        if self.euclidean:
            return q
        for b in range(self.batch):
            self._x_true[b] = self.robot.coordinates_near(q[b], anchor)
        return self._x_true

    def reset(self, q: np.ndarray, dq: np.ndarray, t: float = 0.0) -> None:
        """Start at configurations q (B, nq) and velocities dq (B, nv) at time t [s].

        The law's state is its initial state there; the velocity pipeline starts at dq
        (the encoder's previous sample is taken one period back along dq), the
        acceleration estimate at zero, the delay line empty (zero torque).
        """
        q = np.asarray(q, dtype=float).reshape(self.batch, self.nq)
        dq = np.asarray(dq, dtype=float).reshape(self.batch, self.nv)
        self.reference.sample_into(float(t), self.ref)
        x = self._coordinates(q, self.ref[0])
        self._previous[:] = x - self.period * dq
        self._velocity[:] = dq
        self._last_v[:] = dq
        self.acceleration[:] = 0.0
        self.z[:] = self.controller.initial_state(q, dq)
        self.dz[:] = 0.0
        self._queue[:] = 0.0
        self._flags[:] = 0
        self._rng = np.random.default_rng(self.sensors.seed)
        self.t = float(t)

    def __call__(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """One period at t [s] from the true q (B, nq), dq (B, nv); the torque (B, nv).

        Returns ``self.tau``, the torque to hold over [t, t + T) (overwritten by the
        next call).
        """
        sensors = self.sensors
        noise = (
            self._rng.standard_normal((2, self.batch, self.nv)) * self._noise_scale
            if self._noisy
            else self._no_noise
        )
        packs = self.packs
        if packs is not None:  # the compiled period (arsmc.sim.period), one call
            self.reference.sample_into(t, self.ref)
            period_kernel(
                self.ref,
                np.ascontiguousarray(q),  # as the compiled loop hands them: one signature
                np.ascontiguousarray(dq),
                noise,
                packs.sense,
                packs.control,
                packs.observer,
                packs.act,
                self.z,
                self.dz,
            )
            self.t = t
            return self.tau
        self.reference.sample_into(t, self.ref)
        measure(
            self._coordinates(q, self.ref[0]),
            dq,
            noise,
            sensors.resolution,
            self._source,
            self.alpha_v,
            self.period,
            self._previous,
            self._velocity,
            self.x,
            self.v,
        )
        if not self.euclidean:
            for b in range(self.batch):
                self.q[b] = self.robot.configuration(self.x[b])
        self._control(t, self.ref)
        actuators, flags = self.actuators, self._flags
        flags[0] = _actuate(
            self.w,
            self.v,
            self._last_v,
            self.acceleration,
            self.alpha,
            self.period,
            self._gain,
            bool(flags[1]),
            actuators.saturation,
            actuators.effort_limit,
            actuators.torque_resolution,
            self._queue,
            int(flags[0]),
            self.tau,
            self.unsaturated,
        )
        flags[1] = 1
        if self._torque_slot is not None:
            self._torque_slot += self.tau
        _advance(self.z, self.dz, self.period)
        self.t = t
        return self.tau


class DigitalController:
    """A law for one robot's loop: ``tau = step(t, q, dq)`` once per :attr:`period`.

    Build it with :func:`digital_controller`. Call :meth:`reset` with the first
    measurement, then :meth:`step` at every sampling instant; hold the returned torque
    until the next.

    Attributes:
        period: The sampling period T [s] it was designed for.
        sampled: The batched step it runs (B = 1), the one sampled simulations run.
    """

    def __init__(self, sampled: SampledController) -> None:
        if sampled.batch != 1:
            raise ValueError(f"a digital controller runs one arm, got a batch of {sampled.batch}")
        self.sampled = sampled
        self.period = sampled.period
        self.nq, self.nv = sampled.nq, sampled.nv
        self._q = np.zeros((1, self.nq))
        self._dq = np.zeros((1, self.nv))
        self._tau = sampled.tau[0]
        self.reset(sampled.robot.neutral(), np.zeros(self.nv))

    def reset(self, q: ArrayLike, dq: ArrayLike, t: float = 0.0) -> None:
        """Start from the measured configuration q (nq,) [rad] and velocity dq (nv,) at t [s]."""
        self.sampled.reset(self._row(q, self.nq, "q"), self._row(dq, self.nv, "dq"), t)

    @staticmethod
    def _row(value, size: int, name: str) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        if array.shape != (size,):
            raise ValueError(f"{name}: expected shape ({size},), got {array.shape}")
        return array.reshape(1, size)

    def step(self, t: float, q: ArrayLike, dq: ArrayLike) -> np.ndarray:
        """The torque [N m], (nv,), to apply from t [s] for one period.

        Args:
            t: The sampling instant [s].
            q: The joint configuration the robot reports (nq,) [rad or m].
            dq: The joint velocities the drives report (nv,) [rad/s]; used only when
                ``sensors.velocity = "measured"``.
        """
        self._q[0] = q
        self._dq[0] = dq
        self.sampled(t, self._q, self._dq)
        return self._tau.copy()

    @property
    def state(self) -> dict[str, np.ndarray]:
        """The law's state by part (``integral`` = ∫e, ``theta_hat``, ``F_est``,
        ``observer_*``), copies, as it stands for the next step."""
        return {k: v.copy() for k, v in self.sampled.controller.parts(self.sampled.z[0]).items()}

    @property
    def last(self) -> dict[str, np.ndarray]:
        """What the last step computed, for logging: ``e`` [rad], ``S`` [rad/s], ``q_d``
        [rad], ``dq_measured`` [rad/s], ``acceleration`` (its estimate) [rad/s²],
        ``tau_unsaturated`` (before the clip, rounding and delay) [N m], ``tau`` [N m]."""
        s = self.sampled
        return {
            "e": s.x[0] - s.ref[0],
            "S": s.S[0].copy(),
            "q_d": s.ref[0].copy(),
            "dq_measured": s.v[0].copy(),
            "acceleration": s.acceleration[0].copy(),
            "tau_unsaturated": s.unsaturated[0].copy(),
            "tau": s.tau[0].copy(),
        }


class Packs:
    """The compiled period's packs over a :class:`~arsmc.sim.digital.SampledController`'s
    own buffers (its x, v, w, S, z, dz, torque and delay line), and the objects whose
    C handles they hold."""

    def __init__(
        self, sense: tuple, control: tuple, observer: tuple, act: tuple, keep: list[Any]
    ) -> None:
        self.sense, self.control, self.observer, self.act = sense, control, observer, act
        self._keep = keep


def plan(sampled: SampledController) -> Packs | None:
    """The compiled period for ``sampled``'s buffers, or None where it does not serve
    (see the module doc; the controller then runs its Python period)."""
    if not (compiled.enabled() and sampled.euclidean):
        return None
    controller = sampled.controller
    packed = compiled.control_pack(controller)
    if packed is None:
        return None
    control, keep = packed
    slot = compiled.torque_slot(controller)
    if slot is None:
        return None
    observer = getattr(controller, "observer", None)
    B, nv = sampled.batch, sampled.nv
    # the law's S and w are the controller's own buffers
    control = (*control[:4], sampled.S, *control[5:16], sampled.w, *control[17:])
    observer_pack = compiled.observer_pack(controller, observer, B, nv)
    if observer_pack is None:
        return None
    observer_pack, observer_keep = observer_pack
    sensors, actuators = sampled.sensors, sampled.actuators
    sense = (
        np.array(sensors.resolution, dtype=float),
        sampled._source,
        sampled.alpha_v,
        sampled.period,
        sampled._previous,
        sampled._velocity,
        sampled.x,
        sampled.v,
    )
    act = (
        sampled._last_v,
        sampled.acceleration,
        sampled.alpha,
        np.array(sampled._gain, dtype=float),
        sampled._flags,
        bool(actuators.saturation),
        np.array(actuators.effort_limit, dtype=float),
        np.array(actuators.torque_resolution, dtype=float),
        sampled._queue,
        sampled.tau,
        sampled.unsaturated,
        slot,
        np.zeros((B, nv)),  # sign(E)'s target: the observer's residual (zero without)
    )
    return Packs(sense, control, observer_pack, act, [*keep, *observer_keep])
