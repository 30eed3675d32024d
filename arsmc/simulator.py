"""Fixed-step simulation of a plant under a controller, for one run or a batch.

Two modes (NOTES 2.4):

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

import numba
import numpy as np
import pinocchio as pin

from .controllers.base import Controller
from .errors import ConfigError, RealizabilityError
from .plant import Plant
from .references import Reference, TimeTable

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


@dataclass
class Trajectory:
    """Recorded arrays of a batch, each with leading axes (B, N).

    Attributes:
        t: (N,) times [s].
        q, dq, ddq, tau, S, z, perturbation, disturbance, reference: recorded states
            and signals (``reference`` is (N, 3, nv), shared by the batch).
        diverged_at: Time of divergence per run [s], NaN where the run finished.
        diverged_reason: Why, per run; empty where it finished.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    S: np.ndarray
    z: np.ndarray
    perturbation: np.ndarray
    disturbance: np.ndarray
    reference: np.ndarray
    diverged_at: np.ndarray
    diverged_reason: list[str]


@numba.njit(cache=True)
def _axpy(out, x, h, k):  # pragma: no cover
    B, n = x.shape
    for b in range(B):
        for i in range(n):
            out[b, i] = x[b, i] + h * k[b, i]


@numba.njit(cache=True)
def _rk4_finish(x, h, k1, k2, k3, k4, nq, nv, worst):  # pragma: no cover
    """x += h/6 (k1 + 2 k2 + 2 k3 + k4); worst = the largest |dq| per run (NaN if not finite)."""
    B, n = x.shape
    c = h / 6.0
    for b in range(B):
        finite = True
        for i in range(n):
            value = x[b, i] + c * (k1[b, i] + 2.0 * k2[b, i] + 2.0 * k3[b, i] + k4[b, i])
            x[b, i] = value
            if not math.isfinite(value):
                finite = False
        m = 0.0
        for i in range(nq, nq + nv):
            a = abs(x[b, i])
            if a > m:
                m = a
        worst[b] = m if finite else np.nan


@numba.njit(cache=True)
def _over(worst, limit):  # pragma: no cover
    """True if any run's worst speed is over the limit or not finite."""
    for b in range(worst.shape[0]):  # noqa: SIM110 (no generators in compiled code)
        if not worst[b] <= limit:
            return True
    return False


@numba.njit(cache=True)
def _record(
    i, t, ref, X, ddq, u, S, forces, alive, out_t, out_ref, out_state, out_signals
):  # pragma: no cover
    """Copy the state (B, nx) and the signals of the runs still alive into row i.

    Signals, in the order of ``_Recorder.SIGNALS``: ddq, u, S, and from the plant's
    force rows (friction, F̃, external, τ_d) the perturbation F̃ and τ_d.
    """
    B, n = ddq.shape
    out_t[i] = t
    for r in range(3):
        for j in range(n):
            out_ref[i, r, j] = ref[r, j]
    for b in range(B):
        if not alive[b]:
            continue
        for k in range(X.shape[1]):
            out_state[b, i, k] = X[b, k]
        for j in range(n):
            out_signals[b, i, 0, j] = ddq[b, j]
            out_signals[b, i, 1, j] = u[b, j]
            out_signals[b, i, 2, j] = S[b, j]
            out_signals[b, i, 3, j] = forces[1, b, j]
            out_signals[b, i, 4, j] = forces[3, b, j]


class _Dynamics:
    """The closed loop f(t, X) of plant and controller, with its buffers."""

    def __init__(self, plant: Plant, controller: Controller, reference: Reference) -> None:
        self.plant, self.controller, self.reference = plant, controller, reference
        B, nq, nv = plant.batch, plant.nq, plant.nv
        self.nq, self.nv = nq, nv
        self.euclidean = nq == nv
        self.model = plant.model
        self._ref_buffer = np.zeros((3, nv))
        self.ref = self._ref_buffer
        self.w = np.zeros((B, nv))
        self.u = np.zeros((B, nv))
        self.x = np.zeros((B, nv))
        self.nx = nq + nv + controller.state_size
        self.nk = 2 * nv + controller.state_size
        self._cache: dict = {}
        self._stages: dict = {}
        self.table: TimeTable | None = None
        self.worst = np.zeros(B)
        self.always_torque = controller.needs_applied_torque or plant.saturate

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        if self.euclidean:
            return q
        neutral = pin.neutral(self.model)
        for b in range(q.shape[0]):
            self.x[b] = pin.difference(self.model, neutral, q[b])
        return self.x

    def _views(self, X: np.ndarray, K: np.ndarray):
        # The integrators pass the same few buffers over and over: slice them once.
        key = (id(X), id(K))
        views = self._cache.get(key)
        if views is None:
            nq, nv = self.nq, self.nv
            views = (
                X,
                K,
                X[:, :nq],
                X[:, nq : nq + nv],
                X[:, nq + nv :],
                K[:, :nv],
                K[:, nv : 2 * nv],
                K[:, 2 * nv :],
            )
            self._cache[key] = views
        return views

    def use_time_grid(self, h: float) -> None:
        """Tabulate the reference (and the plant its disturbance) on the half-step grid."""
        self.table = TimeTable(self.reference.sample_many, h)
        self.plant.use_time_grid(h)

    def _stage(self, X: np.ndarray, K: np.ndarray):
        """f for one (state, derivative) buffer pair, with plant and controller bound."""
        key = (id(X), id(K))
        cached = self._stages.get(key)
        if cached is not None:
            return cached
        _, _, q, dq, z, dq_out, ddq, dz = self._views(X, K)
        plant, controller = self.plant, self.controller
        x = q if self.euclidean else self.x
        forces, accelerate = plant.bind(q, dq, ddq)
        control = controller.bind(q, x, dq, z, dz, self.w)
        w, u = self.w, self.u
        perturbation = plant.perturbation if controller.needs_perturbation else None
        always = self.always_torque
        complete = controller.complete if controller.needs_applied_torque else None
        coordinates = None if self.euclidean else self.coordinates

        def stage(t, torque, k):
            table = self.table
            if k is not None and table is not None:
                i = k - table.start
                self.ref = table.values[i] if 0 <= i < table.block else table[k]
            else:
                self.reference.sample_into(t, self._ref_buffer)
                self.ref = self._ref_buffer
            forces(t, k)
            if coordinates is not None:
                coordinates(q)
            control(t, self.ref, perturbation)
            accelerate(w, u if torque or always else None)
            if complete is not None:
                complete(q, dq, z, u, dz)
            dq_out[:] = dq

        self._stages[key] = stage
        return stage

    def __call__(
        self, t: float, X: np.ndarray, K: np.ndarray, torque: bool = True, k: int | None = None
    ) -> None:
        """Write dX/dt (tangent: dq, ddq, dz) of the state X into K.

        ``torque``: also compute the applied torque ``self.u`` (needed for records,
        observers and saturation; skipped on the other RK4 stages). ``k``: the index of
        t on the half-step grid, if :meth:`use_time_grid` was called.
        """
        self._stage(X, K)(t, torque, k)

    def evaluate(
        self, t: float, X: np.ndarray, K: np.ndarray, torque: bool = True, k: int | None = None
    ) -> None:
        """The same as calling f, through every object's general method (no binding)."""
        _, _, q, dq, z, dq_out, ddq, dz = self._views(X, K)
        plant, controller = self.plant, self.controller
        if k is not None and self.table is not None:
            self.ref = self.table[k]
        else:
            self.reference.sample_into(t, self._ref_buffer)
            self.ref = self._ref_buffer
        plant.forces(t, dq, k)
        controller.evaluate(
            t,
            q,
            q if self.euclidean else self.coordinates(q),
            dq,
            self.ref,
            z,
            plant.perturbation if controller.needs_perturbation else None,
            self.w,
            dz,
        )
        plant.acceleration(q, dq, self.w, ddq, self.u if torque or self.always_torque else None)
        if controller.needs_applied_torque:
            controller.complete(q, dq, z, self.u, dz)
        dq_out[:] = dq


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
    f = _Dynamics(plant, controller, reference)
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
    rec = _Recorder(B, n_out, nq, nv, nz)
    stepper = _continuous if settings.mode == "continuous" else _sampled
    stepper(f, X, settings, rec, progress)
    return rec.trajectory()


class _Recorder:
    """Preallocated records; one compiled copy per output sample."""

    SIGNALS = ("ddq", "tau", "S", "perturbation", "disturbance")

    def __init__(self, B, n, nq, nv, nz) -> None:
        self.i = 0
        self.nq, self.nv = nq, nv
        self.state = np.full((B, n, nq + nv + nz), np.nan)
        self.signals = np.full((B, n, len(self.SIGNALS), nv), np.nan)
        self.reference = np.full((n, 3, nv), np.nan)
        self.t = np.full(n, np.nan)
        self.diverged_at = np.full(B, np.nan)
        self.reason = [""] * B
        self.alive = np.ones(B, dtype=bool)

    def record(self, t, X, ddq, f: _Dynamics) -> None:
        i = self.i
        if i >= self.t.shape[0]:
            return
        _record(
            i,
            t,
            f.ref,
            X,
            ddq,
            f.u,
            f.controller.sliding,
            f.plant._forces,
            self.alive,
            self.t,
            self.reference,
            self.state,
            self.signals,
        )
        self.i += 1

    def check(self, t, worst, limit, X, X0, joint_names=None) -> None:
        """Mark runs whose worst |dq| is over the limit or not finite; freeze them."""
        bad = ~(worst <= limit) & self.alive
        if not bad.any():
            return
        for b in np.nonzero(bad)[0]:
            self.alive[b] = False
            self.diverged_at[b] = t
            self.reason[b] = (
                "state is not finite"
                if not np.isfinite(worst[b])
                else f"joint speed {worst[b]:.4g} rad/s over the limit {limit:g}"
            )
            X[b] = X0[b]  # park it on a finite state; its records stay NaN from here

    def trajectory(self) -> Trajectory:
        nq, nv = self.nq, self.nv
        signal = {name: self.signals[:, :, k] for k, name in enumerate(self.SIGNALS)}
        return Trajectory(
            t=self.t,
            q=self.state[:, :, :nq],
            dq=self.state[:, :, nq : nq + nv],
            z=self.state[:, :, nq + nv :],
            reference=self.reference,
            diverged_at=self.diverged_at,
            diverged_reason=self.reason,
            **signal,
        )


def _step_configuration(f: _Dynamics, out, X, h, K) -> None:
    """out = X ⊕ h K: configurations by pin.integrate, the rest by addition."""
    nq, nv = f.nq, f.nv
    for b in range(X.shape[0]):
        out[b, :nq] = pin.integrate(f.model, X[b, :nq], h * K[b, :nv])
    out[:, nq:] = X[:, nq:] + h * K[:, nv:]


def _rk4(f: _Dynamics, func, t, X, h, k, Xs, g: int) -> np.ndarray:
    """One RK4 step of X in place, k1 = k[0] already evaluated at (t, X).

    ``g`` is the half-step grid index of t (2n). Returns the largest |dq| per run
    (NaN where the state is not finite).
    """
    k1, k2, k3, k4 = k
    nq, nv = f.nq, f.nv
    if f.euclidean:
        _axpy(Xs, X, 0.5 * h, k1)
        func(t + 0.5 * h, Xs, k2, False, g + 1)
        _axpy(Xs, X, 0.5 * h, k2)
        func(t + 0.5 * h, Xs, k3, False, g + 1)
        _axpy(Xs, X, h, k3)
        func(t + h, Xs, k4, False, g + 2)
        worst = f.worst
        _rk4_finish(X, h, k1, k2, k3, k4, nq, nv, worst)
        return worst
    _step_configuration(f, Xs, X, 0.5 * h, k1)
    func(t + 0.5 * h, Xs, k2, False, g + 1)
    _step_configuration(f, Xs, X, 0.5 * h, k2)
    func(t + 0.5 * h, Xs, k3, False, g + 1)
    _step_configuration(f, Xs, X, h, k3)
    func(t + h, Xs, k4, False, g + 2)
    _step_configuration(f, Xs, X, h, (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0)
    X[:] = Xs
    return _worst(X, nq, nv)


def _continuous(f: _Dynamics, X, settings: SimulatorSettings, rec: _Recorder, progress) -> None:
    h, steps, every = settings.dt, settings.steps, settings.output_every
    limit = settings.divergence_limit
    nv = f.nv
    X0 = X.copy()
    k = tuple(np.zeros((X.shape[0], f.nk)) for _ in range(4))
    Xs = np.empty_like(X)
    rk4 = settings.integrator == "rk4"
    report = max(1, steps // 100)
    f.use_time_grid(h)
    for n in range(steps + 1):
        t = n * h
        f(t, X, k[0], True, 2 * n)
        if n % every == 0:
            rec.record(t, X, k[0][:, nv : 2 * nv], f)
        if n == steps:
            break
        if rk4:
            worst = _rk4(f, f, t, X, h, k, Xs, 2 * n)
        else:
            _semi_implicit(f, X, h, k[0])
            worst = _worst(X, f.nq, nv)
        if _over(worst, limit):
            rec.check(t + h, worst, limit, X, X0)
        if progress is not None and n % report == 0:
            progress(n, steps)
    if progress is not None:
        progress(steps, steps)


def _worst(X, nq, nv) -> np.ndarray:
    dq = X[:, nq : nq + nv]
    worst = np.max(np.abs(dq), axis=1)
    worst[~np.all(np.isfinite(X), axis=1)] = np.nan
    return worst


def _semi_implicit(f: _Dynamics, X, h, K) -> None:
    """dq += h ddq; q ⊕= h dq (new); z += h dz."""
    nq, nv = f.nq, f.nv
    X[:, nq : nq + nv] += h * K[:, nv : 2 * nv]
    X[:, nq + nv :] += h * K[:, 2 * nv :]
    if f.euclidean:
        X[:, :nq] += h * X[:, nq : nq + nv]
    else:
        for b in range(X.shape[0]):
            X[b, :nq] = pin.integrate(f.model, X[b, :nq], h * X[b, nq : nq + nv])


class _PlantOnly:
    """f(t, X) of the plant alone under a held motor command (sampled mode)."""

    def __init__(self, f: _Dynamics) -> None:
        self.f = f
        self.command = np.zeros_like(f.w)
        self.u = np.zeros_like(f.w)
        self._bound: dict = {}

    def __call__(self, t, X, K, torque: bool = True, k: int | None = None) -> None:
        key = (id(X), id(K))
        bound = self._bound.get(key)
        if bound is None:
            nq, nv = self.f.nq, self.f.nv
            q, dq = X[:, :nq], X[:, nq : nq + nv]
            bound = (*self.f.plant.bind(q, dq, K[:, nv : 2 * nv]), dq, K[:, :nv])
            self._bound[key] = bound
        forces, accelerate, dq, dq_out = bound
        forces(t, k)
        accelerate(self.command, self.u)
        dq_out[:] = dq


def _sampled(f: _Dynamics, X, settings: SimulatorSettings, rec: _Recorder, progress) -> None:
    h, steps, every = settings.dt, settings.steps, settings.output_every
    period = settings.control_every
    T = h * period
    limit = settings.divergence_limit
    nq, nv = f.nq, f.nv
    B = X.shape[0]
    controller, plant = f.controller, f.plant
    X0 = X.copy()
    nk = 2 * nv  # the plant state alone is integrated between control ticks
    P = np.ascontiguousarray(X[:, : nq + nv])
    k = tuple(np.zeros((B, nk)) for _ in range(4))
    Ps = np.empty_like(P)
    z = np.ascontiguousarray(X[:, nq + nv :])
    dz = np.zeros_like(z)
    plant_only = _PlantOnly(f)
    alpha = 1.0 - math.exp(-2.0 * math.pi * settings.acceleration_cutoff * T)
    dq_previous = P[:, nq:].copy()
    accel = np.zeros((B, nv))
    gain = controller.acceleration_gain
    rk4 = settings.integrator == "rk4"
    report = max(1, steps // 100)
    Xview = np.empty_like(X)
    f.use_time_grid(h)
    q, dq = P[:, :nq], P[:, nq:]
    control = controller.bind(q, q if f.euclidean else f.x, dq, z, dz, f.w)
    perturbation = plant.perturbation if controller.needs_perturbation else None
    table = f.table
    assert table is not None  # set by use_time_grid
    for n in range(steps + 1):
        t = n * h
        if n % period == 0:
            if n > 0:
                accel += alpha * ((dq - dq_previous) / T - accel)
            dq_previous[:] = dq
            f.ref = table[2 * n]
            plant.forces(t, dq, 2 * n)
            if not f.euclidean:
                f.coordinates(q)
            control(t, f.ref, perturbation)
            np.subtract(f.w, gain * accel, out=plant_only.command)
        plant_only(t, P, k[0], True, 2 * n)
        f.u[:] = plant_only.u
        if n % period == 0 and controller.needs_applied_torque:
            controller.complete(q, dq, z, f.u, dz)
        if n % every == 0:
            Xview[:, : nq + nv], Xview[:, nq + nv :] = P, z
            rec.record(t, Xview, k[0][:, nv:], f)
        if n == steps:
            break
        if n % period == 0:
            z += T * dz
        if rk4:
            worst = _rk4(f, plant_only, t, P, h, k, Ps, 2 * n)
        else:
            _semi_implicit(f, P, h, k[0])
            worst = _worst(P, nq, nv)
        if _over(worst, limit):
            state = np.concatenate([P, z], axis=1)
            rec.check(t + h, worst, limit, state, X0)
            P[:], z[:] = state[:, : nq + nv], state[:, nq + nv :]
        if progress is not None and n % report == 0:
            progress(n, steps)
    if progress is not None:
        progress(steps, steps)
