"""The sampled loop: the digital controller's periods and the plant between samples,
compiled with no Python inside (:func:`integrate`) or in Python (:func:`integrate_sampled`).

:func:`~arsmc.sim.period.period` (:mod:`arsmc.sim.period`) is one period of
:class:`~arsmc.sim.digital.SampledController` for B runs in one compiled call, made of
the kernels the Python path calls.

No law is written here: the laws are their kernels, the ones the Python path and the
continuous compiled loop call. :meth:`SampledController.__call__
<arsmc.sim.digital.SampledController.__call__>`, and so ``DigitalController.step()``, is
one call of that period; a sampled simulation (:func:`integrate`) runs chunks of
periods and, between them, the plant's RK4 substeps under the held torque (the
plant's forces kernel and Pinocchio's ABA by C call) and the records, all in
:func:`_run`, which calls the same period. The reference at the sampling
instants and the measurement noise come in tables filled per chunk in Python, with
the calls the Python path makes per period (``reference.sample_into``, the same
generator's ``standard_normal`` in the same order): a seed gives the same run on both
paths, bit for bit.

Served (:func:`arsmc.sim.digital.plan`): configurations that add (nq = nv), the extension built with
its dynamics entry points, the laws of the package (the regressor laws with or
without the observer, computed torque, PD plus gravity, none), RK4 for the plant.
Everything else (continuous joints, ``controller.physical``, a law from outside the
package, Euler) runs the Python path (:func:`integrate_sampled`), which gives the same
results to round-off; so does ``ARSMC_COMPILED=0``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np

from ..model import native
from . import compiled
from .closed_loop import PlantOnly
from .compiled import _call5, _triples
from .digital import SampledController
from .integrators import (
    _axpy,
    _over,
    _reporting,
    _rk4_finish,
    rk4_step,
    semi_implicit_step,
    worst_speed,
)
from .period import period
from .plant import EXTERNAL, _forces
from .recording import _record

if TYPE_CHECKING:
    from collections.abc import Callable

    from ..core.arrays import FloatArray
    from .closed_loop import ClosedLoop
    from .recording import Recorder
    from .settings import SimulatorSettings

__all__ = ["integrate", "integrate_sampled"]


@numba.njit(cache=True)
def _plant_stage(P, K, tau_d, command, nq, nv, plant):  # pragma: no cover
    """dP/dt of the plant alone under the held ``command`` (as
    :class:`arsmc.sim.closed_loop.PlantStage`): its forces, then ABA."""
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


@numba.njit(cache=True, nogil=True, **compiled._NO_REFCOUNTS)  # nogil: a live viewer's thread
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
    sense, control, observer, act, z, dz, q_now, dq_now = controller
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
                for c in range(nq):
                    q_now[b, c] = P[b, c]
                for c in range(nv):
                    dq_now[b, c] = P[b, nq + c]
            period(
                references[i],
                q_now,
                dq_now,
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
    (_triples, _plant_stage, _run),
    (
        *compiled._INLINED,
        "arsmc.sim.compiled",
        "arsmc.sim.period",
        "arsmc.control.sensors",
        "arsmc.control.observer",
    ),
    "sampled_loop",
)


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
    # the period's q and dq in buffers of their own: contiguous, as the Python path hands
    # them (SampledController.__call__), so that the period compiles once for both
    measured = (np.zeros((B, nq)), np.zeros((B, nv)))
    controller = (
        packs.sense,
        packs.control,
        packs.observer,
        packs.act,
        sampled.z,
        sampled.dz,
        *measured,
    )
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


def integrate_sampled(
    f: ClosedLoop,
    X: FloatArray,
    settings: SimulatorSettings,
    rec: Recorder,
    progress: Callable[[int, int], None] | None,
    controller: SampledController,
) -> None:
    """The plant by RK4 or Euler; the digital controller every ``control_dt``, its
    torque held between (:class:`~arsmc.sim.digital.SampledController`, already reset to X).

    The controller's state lives in the controller; X's controller part is only the
    record's copy (z at the last sampling instant, the state the torque came from).
    """
    h, steps, every = settings.dt, settings.steps, settings.output_every
    period = settings.control_every
    limit = settings.divergence_limit
    nq, nv = f.nq, f.nv
    B = X.shape[0]
    X0 = X.copy()
    P = np.ascontiguousarray(X[:, : nq + nv])
    k = tuple(np.zeros((B, 2 * nv)) for _ in range(4))
    Ps = np.empty_like(P)
    plant_only = PlantOnly(f, controller.tau)
    rk4 = settings.integrator == "rk4"
    report = _reporting(progress, rec, steps)
    Xview = np.empty_like(X)
    z_used = Xview[:, nq + nv :]
    z_used[:] = controller.z
    f.use_time_grid(h)
    speeds = np.zeros(B)
    stages = (plant_only.bind(P, k[0]), *(plant_only.bind(Ps, k[i]) for i in (1, 2, 3)))
    first = stages[0]
    q, dq = P[:, :nq], P[:, nq:]
    for n in range(steps + 1):
        t = n * h
        if n % period == 0:
            z_used[:] = controller.z
            controller(t, q, dq)
        first.run(t, 2 * n, True)
        if n % every == 0:
            Xview[:, : nq + nv] = P
            rec.record(t, controller.ref, Xview, first.ddq, first.u, controller.S, first.forces)
        if n == steps:
            break
        if rk4:
            worst = rk4_step(f, stages, t, P, h, k, Ps, 2 * n, speeds)
        else:
            semi_implicit_step(f, P, h, k[0])
            worst = worst_speed(P, nq, nv)
        if _over(worst, limit):
            state = np.concatenate([P, controller.z], axis=1)
            rec.check(t + h, worst, limit, state, X0)
            P[:], controller.z[:] = state[:, : nq + nv], state[:, nq + nv :]
        if progress is not None and n % report == 0:
            progress(n, steps)
    if progress is not None:
        progress(steps, steps)
