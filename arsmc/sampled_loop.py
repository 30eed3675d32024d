"""The compiled sampled loop: the digital controller's period and the plant between
samples, with no Python inside.

:func:`period` is one period of :class:`~arsmc.digital.SampledController` for B runs
in one compiled call, made of the kernels the Python path calls:

1. the encoder pipeline (:func:`arsmc.sensors.measure`);
2. the law: for the regressor laws the sliding surface, the polarization triple
   (Pinocchio's ``computeJointTorqueRegressor`` through the native library's C
   function) and ``combine`` (:func:`arsmc.compiled._regress`), then a momentum
   observer's residual (:func:`_observe`: the observer's own kernels around its seven
   regressor calls), then the law's own kernel; or the PD kernel and Pinocchio's RNEA
   for the model-based laws (:func:`arsmc.compiled._command`);
3. the acceleration estimate, saturation, torque step and delay line
   (:func:`arsmc.digital._actuate`), the observer's torque input, and the state's
   Euler step (:func:`arsmc.digital._advance`).

No law is written here: the laws are their kernels, the ones the Python path and the
continuous compiled loop call. :meth:`SampledController.__call__
<arsmc.digital.SampledController.__call__>`, and so ``DigitalController.step()``, is
one call of :func:`period`; a sampled simulation (:func:`integrate`) runs chunks of
periods and, between them, the plant's RK4 substeps under the held torque (the
plant's forces kernel and Pinocchio's ABA by C call) and the records, all in
:func:`_run`, which calls the same :func:`period`. The reference at the sampling
instants and the measurement noise come in tables filled per chunk in Python, with
the calls the Python path makes per period (``reference.sample_into``, the same
generator's ``standard_normal`` in the same order): a seed gives the same run on both
paths, bit for bit.

Served (:func:`plan`): configurations that add (nq = nv), the extension built with
its dynamics entry points, the laws of the package (the regressor laws with or
without the observer, computed torque, PD plus gravity, none), RK4 for the plant.
Everything else (continuous joints, ``controller.physical``, a law from outside the
package, Euler) runs the Python path, which gives the same results to round-off; so
does ``ARSMC_COMPILED=0``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from . import compiled, native
from .compiled import _call5, _command, _regress, _triples
from .controllers.arsmc_law import ArsmcController
from .controllers.observer import (
    _dot_theta,
    _drift_triple,
    _momentum_triple,
    _observer_rates,
    _shifted,
    _steps,
)
from .digital import _actuate, _advance
from .integrators import _axpy, _over, _reporting, _rk4_finish
from .plant import EXTERNAL, _forces
from .polarization import combine
from .recording import _record
from .sensors import measure

if TYPE_CHECKING:
    from collections.abc import Callable

    from .arrays import FloatArray
    from .closed_loop import ClosedLoop
    from .digital import SampledController
    from .lockstep import SimulatorSettings
    from .recording import Recorder

__all__ = ["Packs", "integrate", "period", "plan"]


@numba.njit(cache=True)
def _momenta(triple, regressor, arms, q, zeros, dq, raw):  # pragma: no cover
    """raw[b, 0] = R_F(q_b, 0, dq_b), the columns of M̂(q_b) dq_b: one regressor call
    where the build has it, else the triple (whose second call, R_F(q, 0, 0), is zero
    on the gravity-free arm and is not read)."""
    if regressor == 0:
        _triples(triple, arms, q, zeros, zeros, dq, raw)
        return
    for b in range(q.shape[0]):
        _call5(
            regressor,
            arms[0],
            q[b].ctypes.data,
            zeros[b].ctypes.data,
            dq[b].ctypes.data,
            raw[b].ctypes.data,
        )


@numba.njit(cache=True)
def _observe(q, dq, z, dz, observer, residual):  # pragma: no cover
    """The momentum observer's residual r into ``residual`` and the rate of its integral
    (without the applied torque) into dz: :meth:`MomentumObserver.bind
    <arsmc.controllers.observer.MomentumObserver.bind>`'s steps, in compiled code."""
    triple, here_arms, shifted_arms, at, gain = (
        observer[0],
        observer[1],
        observer[2],
        observer[3],
        observer[4],
    )
    zeros, h, q_plus, q_minus = observer[5], observer[6], observer[7], observer[8]
    here, ahead, behind, raw, zero_raw = (
        observer[9],
        observer[10],
        observer[11],
        observer[12],
        observer[13],
    )
    Y, spec, options, transform, selected = (
        observer[14],
        observer[15],
        observer[16],
        observer[17],
        observer[18],
    )
    momentum, drift, friction, regressor = observer[19], observer[20], observer[21], observer[22]
    i_theta, p, i_integral, i_p0 = at[0], at[1], at[2], at[3]
    nv = dq.shape[1]
    theta = z[:, i_theta : i_theta + p]
    # p̂ = M̂(q) dq, and the triple (M̂ dq, Ĉ dq, ĝ) at q
    _triples(triple, here_arms, q, zeros, dq, dq, here)
    _momentum_triple(here, raw)
    combine(raw, zeros, spec, options, transform, selected, Y)
    _dot_theta(Y, theta, momentum)
    # Ṁ̂ dq by a central difference of M̂(q ± h dq) dq
    _steps(dq, h)
    _shifted(q, dq, h, q_plus, q_minus)
    _momenta(triple, regressor, shifted_arms, q_plus, zeros, dq, ahead)
    _momenta(triple, regressor, shifted_arms, q_minus, zeros, dq, behind)
    _drift_triple(here, ahead, behind, h, raw)
    combine(raw, zeros, spec, options, transform, selected, Y)
    _dot_theta(Y, theta, drift)
    combine(zero_raw, dq, spec, options, transform, selected, Y)
    _dot_theta(Y, theta, friction)
    _observer_rates(
        momentum,
        z[:, i_p0 : i_p0 + nv],
        z[:, i_integral : i_integral + nv],
        gain,
        drift,
        friction,
        residual,
        dz[:, i_integral : i_integral + nv],
    )


@numba.njit(cache=True)
def period(ref, q, dq, noise, sense, control, observer, act, z, dz):  # pragma: no cover
    """One period of the digital controller for B runs, from the true q, dq (B, nv).

    ``ref`` (3, nv): q_d, dq_d, ddq_d at the sampling instant; ``noise`` (2, B, nv)
    scaled draws, or (0, B, nv) for none. The packs (:class:`Packs`) hold the buffers
    of :class:`~arsmc.digital.SampledController`: the measured x and v, the law's w
    and S, the torque to hold, the delay line; z advances by T dz.
    """
    resolution, source, alpha_v, T, previous, velocity, x, v = (
        sense[0],
        sense[1],
        sense[2],
        sense[3],
        sense[4],
        sense[5],
        sense[6],
        sense[7],
    )
    measure(q, dq, noise, resolution, source, alpha_v, T, previous, velocity, x, v)
    target = act[12]
    _regress(x, v, z, ref, control)
    if observer[3][1] > 0:  # the observer's θ̂ size: zero when the law has none
        _observe(x, v, z, dz, observer, target)
    _command(x, v, z, dz, ref, target, control)
    last_v, accel, alpha, gain, flags = act[0], act[1], act[2], act[3], act[4]
    saturate, limit, step, queue, tau = act[5], act[6], act[7], act[8], act[9]
    unsaturated, slot = act[10], act[11]
    flags[0] = _actuate(
        control[16],
        v,
        last_v,
        accel,
        alpha,
        T,
        gain,
        flags[1] != 0,
        saturate,
        limit,
        step,
        queue,
        flags[0],
        tau,
        unsaturated,
    )
    flags[1] = 1
    B, n = tau.shape
    if slot[1] > 0:  # the applied torque into the observer's integral
        for b in range(B):
            for j in range(n):
                dz[b, slot[0] + j] += tau[b, j]
    _advance(z, dz, T)


@numba.njit(cache=True)
def _plant_stage(P, K, tau_d, command, nq, nv, plant):  # pragma: no cover
    """dP/dt of the plant alone under the held ``command`` (as
    :class:`arsmc.closed_loop.PlantStage`): its forces, then ABA."""
    aba, arm, scale, coefficients, smoothing = plant[0], plant[1], plant[2], plant[3], plant[4]
    lumped, forces, drive = plant[5], plant[6], plant[7]
    dq = P[:, nq : nq + nv]
    _forces(dq, tau_d, scale, coefficients, smoothing, lumped, forces)
    for b in range(P.shape[0]):
        for j in range(nv):
            drive[b, j] = command[b, j] + forces[EXTERNAL, b, j]
        _call5(
            aba,
            arm,
            P[b, :nq].ctypes.data,
            P[b, nq:].ctypes.data,
            drive[b].ctypes.data,
            K[b, nv:].ctypes.data,
        )
        for j in range(nv):
            K[b, j] = P[b, nq + j]


@numba.njit(cache=True, nogil=True)  # a live viewer's thread runs while a chunk does
def _run(
    n0,
    n1,
    steps,
    h,
    every,
    period_every,
    limit,
    i0,
    g0,
    references,
    noises,
    disturbances,
    P,
    k,
    Ps,
    worst,
    nq,
    plant,
    controller,
    X,
    record,
):  # pragma: no cover
    """Steps n0..n1 (the last one included): the controller's period at every
    ``period_every``-th step, the plant's RK4 step under the held torque, the records.
    ``references``, ``noises``: per period from index i0; ``disturbances``: per half
    step from grid index g0. Returns the first step not done (early, with ``worst``
    set, if a run diverged)."""
    k1, k2, k3, k4 = k
    sense, control, observer, act, z, dz = controller
    counter, alive, out_t, out_ref, out_state, out_signals, rows = record
    forces = plant[6]
    tau, S = act[9], control[4]
    nv = k1.shape[1] // 2
    i = 0
    for n in range(n0, n1 + 1):
        t = n * h
        g = 2 * n - g0
        if n % period_every == 0:
            i = n // period_every - i0
            for b in range(X.shape[0]):  # the record's z: the state the torque came from
                for c in range(z.shape[1]):
                    X[b, nq + nv + c] = z[b, c]
            period(
                references[i],
                P[:, :nq],
                P[:, nq:],
                noises[i],
                sense,
                control,
                observer,
                act,
                z,
                dz,
            )
        _plant_stage(P, k1, disturbances[g], tau, nq, nv, plant)
        if n % every == 0 and counter[0] < out_t.shape[0]:
            for b in range(X.shape[0]):
                for c in range(nq + nv):
                    X[b, c] = P[b, c]
            _record(
                counter[0],
                t,
                references[i],
                X,
                k1[:, nv:],
                tau,
                S,
                forces,
                rows,
                alive,
                out_t,
                out_ref,
                out_state,
                out_signals,
            )
            counter[0] += 1
        if n == steps:
            return n + 1
        _axpy(Ps, P, 0.5 * h, k1)
        _plant_stage(Ps, k2, disturbances[g + 1], tau, nq, nv, plant)
        _axpy(Ps, P, 0.5 * h, k2)
        _plant_stage(Ps, k3, disturbances[g + 1], tau, nq, nv, plant)
        _axpy(Ps, P, h, k3)
        _plant_stage(Ps, k4, disturbances[g + 2], tau, nq, nv, plant)
        _rk4_finish(P, h, k1, k2, k3, k4, nq, nv, worst)
        if _over(worst, limit):
            return n + 1
    return n1 + 1


compiled.flush_stale(
    (_triples, _momenta, _observe, period, _plant_stage, _run),
    (
        *compiled._INLINED,
        "arsmc.compiled",
        "arsmc.digital",
        "arsmc.sensors",
        "arsmc.controllers.observer",
    ),
    "sampled_loop",
)


class Packs:
    """The compiled period's packs over a :class:`~arsmc.digital.SampledController`'s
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
    observer = getattr(controller, "observer", None)
    if controller.torque_input is not None and not (
        isinstance(controller, ArsmcController)
        and observer is not None
        and controller.torque_input == "observer_integral"
    ):
        return None
    B, nv = sampled.batch, sampled.nv
    # the law's S and w are the controller's own buffers
    control = (*control[:4], sampled.S, *control[5:16], sampled.w, *control[17:])
    observer_pack = _observer_pack(controller, observer, B, nv)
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
    slot = np.zeros(2, dtype=np.int64)
    if controller.torque_input is not None:
        part = controller.layout.slices[controller.torque_input]
        slot[:] = part.start, part.stop - part.start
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


def _observer_pack(controller, observer, B: int, nv: int) -> tuple | None:
    """The observer's pack for :func:`_observe` (an inert one, θ̂ size 0, without)."""
    calls = native.addresses()
    triple, single = calls["triple"], calls["regressor"]
    if observer is None:
        none2, none4 = np.zeros((B, nv)), np.zeros((B, 3, nv, 1))
        at = np.zeros(4, dtype=np.int64)
        arms = np.zeros(3, dtype=np.int64)
        return (
            (triple, arms, arms, at, np.zeros(nv), none2, np.zeros(B), none2, none2)
            + (none4,) * 5
            + (
                np.zeros((B, nv, 1)),
                np.zeros((2, 1), dtype=np.int64),
                np.zeros(2),
                np.zeros((1, 1)),
                np.zeros((B, nv, 1)),
                none2,
                none2,
                none2,
                0,
            ),
            [],
        )
    here, shifted = observer.polarization.native, observer._shifted.native
    if here is None or shifted is None:
        return None
    regressor = observer.regressor
    sl = controller.layout.slices
    theta = sl["theta_hat"]
    starts = (sl["observer_integral"].start, sl["observer_p0"].start)
    at = np.array([theta.start, theta.stop - theta.start, *starts], dtype=np.int64)
    pol = observer.polarization
    pack = (
        triple,
        here.handles,
        shifted.handles,
        at,
        np.array(observer.gain, dtype=float),
        np.zeros((B, nv)),
        np.zeros(B),
        np.zeros((B, nv)),
        np.zeros((B, nv)),
        pol.new_raw(),
        pol.new_raw(),
        pol.new_raw(),
        pol.new_raw(),
        pol.new_raw(),
        regressor.new_output(),
        np.array(regressor.spec),
        np.array(regressor.options),
        np.array(regressor.transform),
        np.zeros_like(regressor._selected),
        np.zeros((B, nv)),
        np.zeros((B, nv)),
        np.zeros((B, nv)),
        single,
    )
    return pack, [here, shifted]


def integrate(
    f: ClosedLoop,
    X: FloatArray,
    settings: SimulatorSettings,
    rec: Recorder,
    progress: Callable[[int, int], None] | None,
    sampled: SampledController,
) -> bool:
    """The sampled run in compiled chunks, if :func:`plan` served ``sampled`` and the
    plant can be (RK4, its ABA rebuilt natively); False, having done nothing, if not.

    ``sampled`` is already reset to X; as on the Python path, X's controller part in
    the records is z at the last sampling instant.
    """
    packs = sampled.packs
    plant = f.plant
    if packs is None or settings.integrator != "rk4":
        return False
    arm = native.NativeDynamics.create(plant._loop_model)
    if arm is None:
        return False
    h, steps, every = settings.dt, settings.steps, settings.output_every
    per = settings.control_every
    limit = settings.divergence_limit
    B, nq, nv = f.batch, f.nq, f.nv
    X0 = X.copy()
    P = np.ascontiguousarray(X[:, : nq + nv])
    Ps, worst = np.empty_like(P), np.zeros(B)
    k = tuple(np.zeros((B, 2 * nv)) for _ in range(4))
    Xrec = np.ascontiguousarray(X.copy())
    plant_pack = (
        native.addresses()["aba"],
        arm.handle,
        np.array(plant.disturbance_scale, dtype=float),
        np.array(plant._coefficients, dtype=float),
        plant.coulomb_smoothing,
        plant._lumped,
        plant.new_forces(),
        np.zeros((B, nv)),
    )
    controller = (packs.sense, packs.control, packs.observer, packs.act, sampled.z, sampled.dz)
    counter = np.array([rec.i], dtype=np.int64)
    record = (counter, rec.alive, rec.t, rec.reference, rec.state, rec.signals, rec._rows)
    report = _reporting(progress, rec, steps)
    chunk = report if progress is not None else max(1, steps // 100)
    chunk = min(max(chunk, 1), 4096)
    reference, disturbance = sampled.reference, plant.disturbance
    noise = _NoiseTable(sampled)
    n = 0
    while n <= steps:
        last = min(n + chunk - 1, steps)
        first_period, last_period = -(-n // per), last // per
        count = max(0, last_period - first_period + 1)
        references = np.zeros((max(count, 1), 3, nv))
        for i in range(count):
            reference.sample_into((first_period + i) * per * h, references[i])
        if count:
            sampled.ref[:] = references[count - 1]
        noises = noise.rows(first_period, max(count, 1))
        times = np.arange(2 * n, 2 * last + 3) * (0.5 * h)
        disturbances = (
            np.zeros((len(times), nv))
            if disturbance.is_zero
            else np.ascontiguousarray(disturbance.values(times))
        )
        n_next = _run(
            n,
            last,
            steps,
            h,
            every,
            per,
            limit,
            first_period,
            2 * n,
            references,
            noises,
            disturbances,
            P,
            k,
            Ps,
            worst,
            nq,
            plant_pack,
            controller,
            Xrec,
            record,
        )
        rec.i = int(counter[0])
        done = -(-n_next // per) - first_period  # periods of this chunk that ran
        if done < count:
            sampled.ref[:] = references[max(done - 1, 0)]
        noise.consumed(first_period + done)
        if (n_next <= last and n_next <= steps) or _over(worst, limit):
            state = np.concatenate([P, sampled.z], axis=1)
            rec.check(n_next * h, worst, limit, state, X0)
            P[:], sampled.z[:] = state[:, : nq + nv], state[:, nq + nv :]
            worst[:] = 0.0
        if progress is not None:
            progress(min(n_next, steps), steps)
            # A callback may change its chunk length as it goes (the live viewer keeps a
            # chunk near 1/60 s of wall time).
            chunk = min(max(int(getattr(progress, "every", None) or chunk), 1), 4096)
        n = n_next
    sampled.t = (steps // per) * per * h
    return True


class _NoiseTable:
    """The controller's measurement noise per period, drawn ahead by chunk from its own
    generator with the draws its Python period makes (one (2, B, nv) standard normal per
    period, scaled), so that a seed gives the same noise on both paths."""

    def __init__(self, sampled: SampledController) -> None:
        self.sampled = sampled
        self.noisy = sampled.sensors.noisy
        self.start = 0  # period index of the first row kept
        B, nv = sampled.batch, sampled.nv
        self.table = np.zeros((0, 2 if self.noisy else 0, B, nv))

    def rows(self, first: int, count: int) -> np.ndarray:
        """Rows for periods first..first+count-1 (drawn now where not yet drawn)."""
        s = self.sampled
        have = self.start + len(self.table)
        offset = first - self.start
        if not self.noisy:
            return np.zeros((count, 0, s.batch, s.nv))
        need = first + count - have
        if need > 0:
            draws = s._rng.standard_normal((need, 2, s.batch, s.nv)) * s._noise_scale[None]
            self.table = np.concatenate([self.table, draws]) if len(self.table) else draws
        return np.ascontiguousarray(self.table[offset : offset + count])

    def consumed(self, upto: int) -> None:
        """Forget the rows of periods before ``upto``."""
        if self.noisy:
            self.table = self.table[upto - self.start :]
            self.start = upto
