"""The compiled run loop: RK4 steps of a continuous run with no Python between stages.

A continuous run spends most of its time in the glue between calls when it is driven
from Python: per RK4 stage a dozen calls (Pinocchio's, compiled kernels', closures),
each costing about a microsecond of argument handling. This module runs whole chunks
of steps in one compiled call. Per stage it makes, in compiled code:

* the plant's forces: :func:`arsmc.sim.plant._forces`, the plant's own kernel;
* the controller: the sliding surface's kernel, the polarization identity's regressor
  (a C function of :mod:`arsmc.model.native`: one pass on Pinocchio's joint and
  body-regressor code for the whole batch on lanes, ``arsmc_polarized_lanes``, four
  runs per call; without lanes the same pass, ``arsmc_polarized``, or the triple of
  ``computeJointTorqueRegressor`` calls, run by run), :func:`arsmc.model.polarization.combine`,
  and the law's own kernel (``controller.kernel``, the one the Python path calls); or,
  for the model-based baselines, their PD kernel and Pinocchio's RNEA;
* the plant's acceleration: Pinocchio's ABA (C, on the plant's model with the
  acceleration feedback in its armature, in the plant's WORLD convention), for the
  whole batch on lanes (``arsmc_aba_lanes``; a run's bits are the same alone or in a
  batch, and the Python path's to round-off) or run by run (the Python path's bits);

then the RK4 combination and the recording (the integrators' and the recorder's
kernels). The C functions are called by address (:func:`_call5` to :func:`_call10`), so
the loop is cached on disk like every other kernel. No law has a second
implementation here: a law is a kernel with the common signature ``kernel(Y, z, dz,
at, e, S, ddq_r, target, gains, rates, w)``, and the loop calls the same function.

What it serves (:func:`plan`): continuous mode, RK4, joints of one coordinate or
continuous (:func:`joint_map`), no torque saturation, the extension built with its
dynamics entry points, and a controller it knows: the three regressor laws with the
``oracle`` estimator or (joints of one coordinate) the momentum observer
(:func:`_observe`, the digital period's), computed torque, PD plus gravity, none.
Everything else (a law from outside the package, saturation, a joint of another kind,
the observer on continuous joints, Euler)
runs the Python path of :mod:`arsmc.sim.integrators`, which gives the same results to
round-off; so does ``ARSMC_COMPILED=0``.

Continuous joints: a continuous joint's configuration is (cos θ, sin θ) and the Python
path steps it by ``pin.integrate``, a rotation by the stage's angle increment. The loop
steps the angle θ itself instead (its state holds the joint angles, nv of them, so
RK4's stages are sums as for any other joint) and makes each stage's configuration
(cos θ, sin θ) for Pinocchio's calls and the coordinate within π of the reference for
the law (:func:`_configure`): the same rotations, to round-off. The records keep
configurations, as the Python path's do. Sampled mode has its own compiled loop,
:mod:`arsmc.sim.sampled_loop`, on the same :func:`_regress` and :func:`_command`.

Inlined: :func:`_law`, :func:`_regress` and :func:`_command` are inlined into their
callers at Numba's level (``inline="always"``), not called: as functions of their own
they cost a run alone about an eighth of its time (the paper run, 20 s, 0.25-0.26 s
against 0.21-0.23 s inlined; computed torque on panda, 10 s, 0.17 against 0.16 s), and
the first compile takes no longer. :func:`_stage` is inlined too, from one call site
in a loop over RK4's four stages, so that it is compiled once: the first compile of the
paper's run takes 28 s of CPU against 38 s when it was a function of its own (compiled
twice: for the first stage, which also writes the applied torque, and for the other
three), and the runs take the same time (xArm 6 under the proposed law, panda
under computed torque, the paper's run: within 3 %). Four inlined copies ran 6-16 %
faster, but their first compile took 47 s.

Reference counts: this loop (:func:`_run`), the sampled loop and the digital period are
compiled without Numba's reference counting of arrays (its ``_nrt`` option,
:data:`_NO_REFCOUNTS`). Every array a compiled function takes out of a tuple, slices or
passes on costs two atomic operations, one when it is bound and one when it dies, and
the packs are tuples of dozens of arrays read at every stage: on xArm 6 under the
proposed law a fifth of the run went to them. The loops own no array (every one comes
from Python, which keeps it alive for the call), so they need none. A kernel they call
is compiled in the same mode when they compile it first (Numba keeps one build per
signature, whichever caller made it), so the kernels follow two rules: they allocate
nothing (Numba refuses to compile an allocation there, but only when a loop compiles
the kernel first), and they return no array they were given (their callers would
release a count never taken); ``tests/sim/test_kernel_rules.py`` reads them for both.
A kernel compiled first by the Python path keeps its counts, which act on nothing:
arrays reach the loops without a count of their own. Runs, kernels loaded (the same
steps, the same bits): xArm 6 under the proposed law, 1 s at 2e-5 s steps, 1.85 s
against 2.41 s; under Slotine-Li, at 1e-5 s, 3.53 s against 4.54 s; panda under
computed torque, 5 s, 0.18 s against 0.23 s; the paper's run, 20 s, 0.29 s against
0.51 s. The first compile of the paper's run: 26 s of CPU. Where a Numba does not know
the option, the loops count references as before.

Between chunks (``progress.every`` steps, else about a hundredth of the run) it fills
the reference and disturbance tables of the next chunk, marks diverged runs and calls
``progress(step, steps)``: the live viewer's callback sees the samples so far.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, cast

import numba
import numba.core.cpu
import numpy as np
from llvmlite import ir
from numba.extending import intrinsic

from ..control.arsmc_law import ArsmcController, arsmc_law
from ..control.compared import ComparedController, compared_law
from ..control.model_based import (
    ComputedTorqueController,
    PassiveController,
    PdGravityController,
    _integral_rate,
    _pd,
)
from ..control.observer import (
    _dot_theta,
    _drift_triple,
    _momentum_triple,
    _observer_rates,
    _shifted,
    _steps,
)
from ..control.sliding import sliding_kernel
from ..control.slotine_li import SlotineLiController, slotine_li_law
from ..model import native
from ..model.polarization import combine
from .integrators import _axpy, _over, _reporting, _rk4_finish
from .plant import EXTERNAL, PERTURBATION, _forces
from .recording import _record

if TYPE_CHECKING:
    import pinocchio as pin

    from ..control.base import Controller
    from ..control.observer import MomentumObserver
    from ..core.arrays import FloatArray
    from .closed_loop import ClosedLoop
    from .recording import Recorder
    from .settings import SimulatorSettings

__all__ = ["enabled", "integrate_compiled", "plan"]

_PASSIVE, _COMPUTED_TORQUE, _PD_GRAVITY, _ADAPTIVE = 0, 1, 2, 3
_NO_REFCOUNTS: dict[str, bool] = (
    {"_nrt": False} if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt") else {}
)
"""The loop's compile option that leaves out Numba's reference counts (see the module
doc, "Reference counts"); nothing where a Numba does not know it."""
_LAWS = (arsmc_law, compared_law, slotine_li_law)  # law index in the compiled switch
_ADAPTIVE_BIND = ArsmcController.bind  # the regressor laws' one step (AdaptiveSliding.bind)


def _caller(arity: int):
    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        function = ir.FunctionType(ir.VoidType(), [i64] * arity)
        pointer = builder.inttoptr(args[0], function.as_pointer())
        builder.call(pointer, [builder.zext(a, i64) if a.type != i64 else a for a in args[1:]])
        return context.get_dummy_value()

    return codegen


@intrinsic
def _call5(typingctx, fn, a0, a1, a2, a3, a4):  # pragma: no cover
    """fn(a0, ..., a4): a C function at address fn whose five arguments are pointers."""
    return numba.types.void(fn, a0, a1, a2, a3, a4), _caller(5)


@intrinsic
def _call8(typingctx, fn, a0, a1, a2, a3, a4, a5, a6, a7):  # pragma: no cover
    """fn(a0, ..., a7): a C function at address fn whose eight arguments are pointers."""
    return numba.types.void(fn, a0, a1, a2, a3, a4, a5, a6, a7), _caller(8)


@intrinsic
def _call9(typingctx, fn, a0, a1, a2, a3, a4, a5, a6, a7, a8):  # pragma: no cover
    """fn(a0, ..., a8): a C function at address fn whose nine arguments are pointers or
    64-bit integers."""
    return numba.types.void(fn, a0, a1, a2, a3, a4, a5, a6, a7, a8), _caller(9)


@intrinsic
def _call10(typingctx, fn, a0, a1, a2, a3, a4, a5, a6, a7, a8, a9):  # pragma: no cover
    """fn(a0, ..., a9): as :func:`_call9`, ten arguments."""
    return numba.types.void(fn, a0, a1, a2, a3, a4, a5, a6, a7, a8, a9), _caller(10)


@numba.njit(cache=True)
def _triples(triple, arms, q, v_plus, v_minus, a, raw):  # pragma: no cover
    """The polarization triple of every run b by the native library's C function."""
    for b in range(q.shape[0]):
        _call8(
            triple,
            arms[0],
            arms[1],
            arms[2],
            q[b].ctypes.data,
            v_plus[b].ctypes.data,
            v_minus[b].ctypes.data,
            a[b].ctypes.data,
            raw[b].ctypes.data,
        )


@numba.njit(cache=True, inline="always")  # see the module doc, "Inlined"
def _law(index, Y, z, dz, at, e, S, ddq_r, target, gains, rates, w):  # pragma: no cover
    if index == 0:
        arsmc_law(Y, z, dz, at, e, S, ddq_r, target, gains, rates, w)
    elif index == 1:
        compared_law(Y, z, dz, at, e, S, ddq_r, target, gains, rates, w)
    else:
        slotine_li_law(Y, z, dz, at, e, S, ddq_r, target, gains, rates, w)


@numba.njit(cache=True, inline="always")  # see the module doc, "Inlined"
def _regress(x, q, dq, z, ref, control):  # pragma: no cover
    """A regressor law's first half at (x, dq, z): the sliding surface (S and its rows in
    ``control``'s buffers), the polarization triple by Pinocchio's C calls at the
    configuration q (x itself where the configurations add), Y by ``combine``. Nothing
    for the model-based laws (their work is in :func:`_command`)."""
    if control[0] != _ADAPTIVE:
        return
    surface_gains, surface, S = control[2], control[3], control[4]
    triple, arms, raw, spec, options = control[5], control[6], control[7], control[8], control[9]
    transform, selected, Y = control[10], control[11], control[12]
    nv = dq.shape[1]
    sliding_kernel(x, dq, z[:, :nv], ref, surface_gains, S, surface)
    if control[22]:  # the polarized pass of the whole batch on lanes, q rows strided
        _call10(
            triple,
            arms[0],
            arms[1],
            arms[2],
            q.shape[0],
            q.ctypes.data,
            q.strides[0] // 8,
            surface[3].ctypes.data,
            surface[4].ctypes.data,
            surface[2].ctypes.data,
            raw.ctypes.data,
        )
    else:
        _triples(triple, arms, q, surface[3], surface[4], surface[2], raw)
    combine(raw, dq, spec, options, transform, selected, Y)


@numba.njit(cache=True, inline="always")  # see the module doc, "Inlined"
def _command(x, q, dq, z, dz, ref, target, control):  # pragma: no cover
    """The law's torque w (``control[16]``) and dz: the regressor law's own kernel on the
    Y of :func:`_regress` (``target``: what sign(E) compares F_est with), or the PD
    kernel on the coordinates x and Pinocchio's RNEA at the configuration q for the
    model-based laws (and their integral's rate), or zero."""
    kind, law, surface, S = control[0], control[1], control[3], control[4]
    Y, at, gains, rates, w = control[12], control[13], control[14], control[15], control[16]
    rnea, nominal, pd_gains = control[17], control[18], control[19]
    terms, drive = control[20], control[21]
    B, nv = dq.shape
    if kind == _ADAPTIVE:
        _law(law, Y, z, dz, at, surface[0], S, surface[2], target, gains, rates, w)
    elif kind == _PASSIVE:
        w[:] = 0.0
    else:
        _pd(x, dq, z, ref, pd_gains, terms)
        for b in range(B):
            if kind == _COMPUTED_TORQUE:
                _call5(
                    rnea,
                    nominal,
                    q[b].ctypes.data,
                    dq[b].ctypes.data,
                    terms[0, b].ctypes.data,
                    w[b].ctypes.data,
                )
                for j in range(nv):
                    w[b, j] += terms[2, b, j]
            else:
                for j in range(nv):
                    drive[b, j] = 0.0
                _call5(
                    rnea,
                    nominal,
                    q[b].ctypes.data,
                    drive[b].ctypes.data,
                    drive[b].ctypes.data,
                    w[b].ctypes.data,
                )
                for j in range(nv):
                    w[b, j] += terms[1, b, j]
        _integral_rate(x, ref, w, pd_gains, dz)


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
    <arsmc.control.observer.MomentumObserver.bind>`'s steps, in compiled code."""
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
def _configure(theta, q_d, joints, q, x):  # pragma: no cover
    """The configurations q (B, nq) of the joint angles theta (B, nv), and the coordinates
    x (B, nv) the law sees: a continuous joint's (cos, sin) in q and its angle within π
    of the reference's q_d in x (as :meth:`arsmc.sim.closed_loop.ClosedLoop.coordinates`
    takes it); any other joint's angle or position in both. ``joints`` (nv, 2): each
    joint's index in q and 1 if it is continuous."""
    two_pi = 2.0 * np.pi
    for b in range(theta.shape[0]):
        for j in range(theta.shape[1]):
            value, i = theta[b, j], joints[j, 0]
            if joints[j, 1]:
                q[b, i] = math.cos(value)
                q[b, i + 1] = math.sin(value)
                value += two_pi * math.floor((q_d[j] - value) / two_pi + 0.5)
            else:
                q[b, i] = value
            x[b, j] = value


@numba.njit(cache=True, inline="always")  # see the module doc, "Inlined"
def _stage(X, K, ref, tau_d, torque, observing, nq, nv, plant, control):  # pragma: no cover
    """dX/dt of X into K (as :class:`arsmc.sim.closed_loop.Stage` does); ``torque``: also the
    applied torque into the plant pack's ``u``. With continuous joints X holds the joint
    angles (nq = nv here) and the plant pack's map gives the configurations that
    Pinocchio's calls take (:func:`_configure`)."""
    aba, arm, scale, coefficients, smoothing = plant[0], plant[1], plant[2], plant[3], plant[4]
    lumped, gain, forces, drive, u = plant[5], plant[6], plant[7], plant[8], plant[9]
    joints, slot, residual = plant[11], plant[16], plant[17]
    w = control[16]
    B = X.shape[0]
    x = X[:, :nq]
    q = x
    if joints.shape[0]:  # continuous joints: the configurations of the angles
        _configure(x, ref[0], joints, plant[12], plant[13])
        q, x = plant[12], plant[13]
    dq = X[:, nq : nq + nv]
    z = X[:, nq + nv :]
    dz = K[:, 2 * nv :]
    _forces(dq, tau_d, scale, coefficients, smoothing, lumped, forces)
    _regress(x, q, dq, z, ref, control)
    target = forces[PERTURBATION]  # what sign(E) compares F_est with: the oracle's F̃
    if observing:  # or the momentum observer's residual
        _observe(q, dq, z, dz, plant[15], residual)
        target = residual
    _command(x, q, dq, z, dz, ref, target, control)
    for b in range(B):
        for j in range(nv):
            drive[b, j] = w[b, j] + forces[EXTERNAL, b, j]
    if plant[10]:  # the whole batch on lanes, rows of q, X and K strided
        _call9(
            plant[10],
            arm,
            B,
            q.ctypes.data,
            q.strides[0] // 8,
            dq.ctypes.data,
            X.strides[0] // 8,
            drive.ctypes.data,
            K[:, nv : 2 * nv].ctypes.data,
            K.strides[0] // 8,
        )
    else:
        for b in range(B):
            _call5(
                aba,
                arm,
                q[b].ctypes.data,
                dq[b].ctypes.data,
                drive[b].ctypes.data,
                K[b, nv : 2 * nv].ctypes.data,
            )
    for b in range(B):
        for j in range(nv):
            if torque or slot[1]:
                u[b, j] = w[b, j] - gain[j] * K[b, nv + j]
            K[b, j] = dq[b, j]
        for j in range(slot[1]):  # the applied torque into the observer's integral
            dz[b, slot[0] + j] += u[b, j]


@numba.njit(cache=True)
def _stack(q, rest, out):  # pragma: no cover
    """out = [q | rest] row by row."""
    m = q.shape[1]
    for b in range(out.shape[0]):
        for i in range(m):
            out[b, i] = q[b, i]
        for i in range(rest.shape[1]):
            out[b, m + i] = rest[b, i]


@numba.njit(cache=True, nogil=True, **_NO_REFCOUNTS)  # nogil: a live viewer's thread runs
def _run(
    n0,
    n1,
    steps,
    h,
    every,
    limit,
    g0,
    references,
    disturbances,
    X,
    k,
    Xs,
    worst,
    nq,
    plant,
    control,
    record,
):  # pragma: no cover
    """Steps n0..n1 (the last one included): returns the first step not done, with
    ``worst`` set if a run diverged in the step before it (then it stops early)."""
    k1, k2, k3, k4 = k
    counter, alive, out_t, out_ref, out_state, out_signals, rows = record
    forces, u, S = plant[7], plant[9], control[4]
    nv = k1.shape[1] - X.shape[1] + nq
    observing = plant[15][3][1] > 0  # the momentum observer's θ̂ size: 0 without one
    for n in range(n0, n1 + 1):
        t = n * h
        g = 2 * n - g0
        for s in range(4):  # one call site: the inlined stage is compiled once, not four times
            half = g + (s + 1) // 2  # the samples at t, t + h/2 (twice) and t + h
            _stage(
                X if s == 0 else Xs,
                k[s],
                references[half],
                disturbances[half],
                s == 0,
                observing,
                nq,
                nv,
                plant,
                control,
            )
            if s == 0:
                if n % every == 0 and counter[0] < out_t.shape[0]:
                    recorded = X
                    if plant[11].shape[0]:  # the record keeps configurations (from this stage)
                        recorded = plant[14]
                        _stack(plant[12], X[:, nq:], recorded)
                    _record(
                        counter[0],
                        t,
                        references[g],
                        recorded,
                        k1[:, nv : 2 * nv],
                        u,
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
            if s < 3:  # the next stage's state: X + h/2 k1, X + h/2 k2, X + h k3
                _axpy(Xs, X, (0.5 if s < 2 else 1.0) * h, k[s])
        _rk4_finish(X, h, k1, k2, k3, k4, nq, nv, worst)
        if _over(worst, limit):
            return n + 1
    return n1 + 1


_INLINED = (
    "arsmc.sim.plant",
    "arsmc.model.polarization",
    "arsmc.sim.recording",
    "arsmc.sim.integrators",
    "arsmc.control.sliding",
    "arsmc.control.arsmc_law",
    "arsmc.control.compared",
    "arsmc.control.slotine_li",
    "arsmc.control.model_based",
    "arsmc.control.observer",
)
"""Modules whose kernels this module's loop inlines or calls."""


def flush_stale(kernels: Sequence[object], modules: Iterable[str], tag: str) -> None:
    """Empty the on-disk cache of ``kernels`` when one of ``modules`` (names), whose
    kernels they inline, has changed: numba checks only the file of the function it
    caches, and a stale loop would run a law's old kernel. ``tag`` names the marker
    file that keeps the modules' digest beside the cache."""
    import hashlib
    import sys
    from pathlib import Path

    stamp = hashlib.sha256()
    for name in modules:
        path = Path(str(sys.modules[name].__file__))
        stamp.update(path.read_bytes())
    marker = Path(cast(Any, kernels[-1])._cache._cache_path) / f"{tag}.dependencies"
    digest = stamp.hexdigest()
    try:
        if marker.read_text() == digest:
            return
    except OSError:
        pass
    for kernel in kernels:
        cast(Any, kernel)._cache.flush()
    with contextlib.suppress(OSError):  # a read-only install: its cache came with it
        marker.write_text(digest)


flush_stale(
    (_law, _regress, _command, _momenta, _observe, _configure, _stage, _stack, _run),
    _INLINED,
    "compiled",
)


def enabled() -> bool:
    """The compiled loop is built and not turned off (``ARSMC_COMPILED=0``)."""
    return os.environ.get("ARSMC_COMPILED", "1") != "0" and native.dynamics_available()


def _law_index(controller) -> int | None:
    kernel = getattr(controller, "kernel", None)
    for index, known in enumerate(_LAWS):
        if kernel is known:
            return index
    return None


def control_pack(controller: Controller, polarized: bool = False) -> tuple | None:
    """The compiled controller pack of :func:`_regress` and :func:`_command` for a law
    (B runs), with the objects its C handles belong to (keep them alive), or None where
    the compiled loop does not know the law (it then takes the Python path).

    ``polarized``: the regressor by the extension's one pass (``arsmc_polarized``, A - B
    to round-off, about 0.6 of the three calls' cost) instead of the triple of
    Pinocchio's calls (the Python path's numbers to the last bit)."""
    B, nv = controller.batch, controller.nv
    calls = native.addresses()
    keep: list = []
    no_int = np.zeros(3, dtype=np.int64)
    dummy2, dummy3 = np.zeros((1, 1)), np.zeros((1, 1, 1))
    surface_gains, surface, raw, spec = dummy2, np.zeros((5, B, nv)), np.zeros((B, 3, 1, 1)), None
    options, transform, selected, Y = np.zeros(2), dummy2, dummy3, np.zeros((B, nv, 1))
    at, gains, rates = np.zeros(3, dtype=np.int64), dummy2, np.zeros(1)
    nominal, pd_gains, terms = 0, np.zeros((6, nv)), np.zeros((3, B, nv))
    law, regress, lanes = 0, calls["triple"], 0
    if isinstance(controller, (ArsmcController, ComparedController, SlotineLiController)):
        index = _law_index(controller)
        regressor = controller.regressor
        triples = regressor.polarization.native
        parts = tuple(name for name, _ in controller.layout.parts)
        if (
            index is None
            or triples is None
            or type(controller).bind is not _ADAPTIVE_BIND
            or getattr(controller, "projection", None) is not None  # keep_physical: Python
            or parts[:3] not in (("integral", "theta_hat", "F_est"), ("integral", "theta_hat"))
        ):
            return None
        kind, law = _ADAPTIVE, index
        surface_gains, surface = controller.surface.gains, np.zeros((5, B, nv))
        raw, spec, options = regressor.polarization.new_raw(), regressor.spec, regressor.options
        transform, selected = regressor.transform, np.zeros_like(regressor._selected)
        Y, at = regressor.new_output(), controller._offsets
        gains, rates = controller.kernel_gains
        arms = triples.handles
        if polarized and triples.lanes_agree and calls["polarized_lanes"]:
            regress, lanes = calls["polarized_lanes"], 1
        elif polarized and triples.polarized_agrees:
            regress = calls["polarized"]
        keep.append(triples)
    elif type(controller) in (ComputedTorqueController, PdGravityController):
        model_based = cast(
            "ComputedTorqueController | PdGravityController", controller
        )  # by the type test
        model_arm = native.NativeDynamics.create(model_based.nominal)
        if model_arm is None:
            return None
        keep.append(model_arm)
        kind = _COMPUTED_TORQUE if type(controller) is ComputedTorqueController else _PD_GRAVITY
        nominal, pd_gains, arms = model_arm.handle, model_based._gains, no_int
    elif type(controller) is PassiveController:
        kind, arms = _PASSIVE, no_int
    else:
        return None
    if spec is None:
        spec = np.zeros((2, 1), dtype=np.int64)
    # writeable copies of the constants: one compiled signature whatever their origin
    surface_gains, spec, options, transform, at, gains, rates, pd_gains = (
        np.array(cast(Any, a))
        for a in (surface_gains, spec, options, transform, at, gains, rates, pd_gains)
    )
    S, w = np.zeros((B, nv)), np.zeros((B, nv))
    pack = (
        kind,
        law,
        surface_gains,
        surface,
        S,
        regress,
        arms,
        raw,
        spec,
        options,
        transform,
        selected,
        Y,
        at,
        gains,
        rates,
        w,
        calls["rnea"],
        nominal,
        pd_gains,
        terms,
        np.zeros((B, nv)),
        lanes,
    )
    return pack, keep


def torque_slot(controller: Controller) -> np.ndarray | None:
    """Where the compiled loops add the applied torque into dz: (start, size) of the
    momentum observer's integral in the law's state, (0, 0) for a law without a torque
    input, or None for a torque input they do not know (the Python path)."""
    slot = np.zeros(2, dtype=np.int64)
    if controller.torque_input is None:
        return slot
    if not (
        isinstance(controller, ArsmcController)
        and getattr(controller, "observer", None) is not None
        and controller.torque_input == "observer_integral"
    ):
        return None
    part = controller.layout.slices[controller.torque_input]
    slot[:] = part.start, part.stop - part.start
    return slot


def observer_pack(
    controller: Controller, observer: MomentumObserver | None, B: int, nv: int
) -> tuple | None:
    """The momentum observer's pack for :func:`_observe`, with the objects its C handles
    belong to, an inert one (θ̂ size 0) for a law without, or None where the observer's
    native triples are not built."""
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


def plan(f: ClosedLoop, settings: SimulatorSettings) -> tuple | None:
    """The compiled loop's plant and controller packs for this run, or None where it
    does not serve (see the module doc; the run then takes the Python path)."""
    plant, controller = f.plant, f.controller
    if not (
        enabled()
        and settings.mode == "continuous"
        and settings.integrator == "rk4"
        and not plant.saturate
    ):
        return None
    B, nv = f.batch, f.nv
    joints = joint_map(f.model)
    slot = torque_slot(controller)
    if joints is None or slot is None or (slot[1] and joints.shape[0]):
        return None  # (the observer's shifted configurations must add: nq = nv)
    arm = native.NativeDynamics.create(plant._loop_model)
    if arm is None:
        return None
    packed = control_pack(controller, polarized=True)
    if packed is None:
        return None
    control, keep = packed
    observed = observer_pack(controller, getattr(controller, "observer", None), B, nv)
    if observed is None:
        return None
    observing, observer_keep = observed
    forces, u = plant.new_forces(), np.zeros((B, nv))
    plant_pack = (
        native.addresses()["aba"],
        arm.handle,
        plant.disturbance_scale,
        plant._coefficients,
        plant.coulomb_smoothing,
        plant._lumped,
        np.array(plant.feedback_gain, dtype=float),  # writeable: one compiled signature
        forces,
        np.zeros((B, nv)),
        u,
        native.addresses()["aba_lanes"] if arm.lanes else 0,
        joints,
        np.zeros((B, f.nq)),  # the configurations of a stage's angles
        np.zeros((B, nv)),  # the coordinates the law sees
        np.zeros((B, f.nx)),  # a recorded state, configurations first
        observing,
        slot,  # where the applied torque goes into dz (the observer's integral), and its size
        np.zeros((B, nv)),  # the observer's residual
    )
    return plant_pack, control, [arm, *keep, *observer_keep]


_UNBOUNDED = re.compile(r"JointModel(RUB[XYZ]|RevoluteUnbounded)")
"""Pinocchio's continuous joints: the aligned RUBX/Y/Z and RevoluteUnboundedUnaligned."""


def joint_map(model: pin.Model) -> np.ndarray | None:
    """The compiled loop's map of a model's joints (nv, 2): each joint's index in q and 1
    for a continuous joint ((cos, sin) in q, nq 2, nv 1); empty where every
    configuration adds (nq = nv); None for any other joint (the Python path)."""
    if model.nq == model.nv:
        return np.zeros((0, 2), dtype=np.int64)
    rows = np.zeros((model.nv, 2), dtype=np.int64)
    for joint in list(model.joints)[1:]:
        if joint.nq == 1 and joint.nv == 1:
            rows[joint.idx_v] = (joint.idx_q, 0)
        elif joint.nq == 2 and joint.nv == 1 and _UNBOUNDED.match(joint.shortname()):
            rows[joint.idx_v] = (joint.idx_q, 1)
        elif joint.nv:
            return None
    return rows


def _angles(X: FloatArray, joints: np.ndarray, nq: int, out: FloatArray) -> None:
    """The state X (B, nq + nv + nz), configurations first, as joint angles into ``out``
    (B, 2 nv + nz): a continuous joint's angle in (-π, π]."""
    nv = joints.shape[0]
    index, turns = joints[:, 0], joints[:, 1] == 1
    out[:, :nv] = X[:, index]
    out[:, :nv][:, turns] = np.arctan2(X[:, index[turns] + 1], X[:, index[turns]])
    out[:, nv:] = X[:, nq:]


def _configurations(A: FloatArray, joints: np.ndarray, nq: int, out: FloatArray) -> None:
    """The inverse of :func:`_angles`: the state of angles A as configurations into ``out``."""
    nv = joints.shape[0]
    index, turns = joints[:, 0], joints[:, 1] == 1
    out[:, index] = A[:, :nv]
    out[:, index[turns]] = np.cos(A[:, :nv][:, turns])
    out[:, index[turns] + 1] = np.sin(A[:, :nv][:, turns])
    out[:, nq:] = A[:, nv:]


def integrate_compiled(
    f: ClosedLoop,
    X: FloatArray,
    settings: SimulatorSettings,
    rec: Recorder,
    progress: Callable[[int, int], None] | None,
    packs: tuple,
) -> None:
    """RK4 with the controller at every stage, in compiled chunks (:func:`plan`)."""
    plant_pack, control_pack, _keep = packs
    h, steps, every = settings.dt, settings.steps, settings.output_every
    B, nq, nv = f.batch, f.nq, f.nv
    X0 = X.copy()
    joints, state = plant_pack[11], X
    if joints.shape[0]:  # continuous joints: the loop steps their angles (module doc)
        state = np.zeros((B, f.nk))
        _angles(X, joints, nq, state)
    k = tuple(np.zeros((B, f.nk)) for _ in range(4))
    Xs, worst = np.empty_like(state), np.zeros(B)
    counter = np.array([rec.i], dtype=np.int64)
    record = (counter, rec.alive, rec.t, rec.reference, rec.state, rec.signals, rec._rows)
    report = _reporting(progress, rec, steps)
    chunk = report if progress is not None else max(1, steps // 100)
    chunk = min(max(chunk, 1), 4096)
    reference, disturbance = f.reference, f.plant.disturbance
    n = 0
    while n <= steps:
        last = min(n + chunk - 1, steps)
        times = np.arange(2 * n, 2 * last + 3) * (0.5 * h)
        references = np.ascontiguousarray(reference.sample_many(times))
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
            settings.divergence_limit,
            2 * n,
            references,
            disturbances,
            state,
            k,
            Xs,
            worst,
            nv,  # the loop's configurations: nq = nv, or the joint angles
            plant_pack,
            control_pack,
            record,
        )
        rec.i = int(counter[0])
        if joints.shape[0]:
            _configurations(state, joints, nq, X)
        if (n_next <= last and n_next <= steps) or _over(worst, settings.divergence_limit):
            alive = rec.alive.copy()
            rec.check(n_next * h, worst, settings.divergence_limit, X, X0)
            worst[:] = 0.0
            parked = alive & ~rec.alive  # set back to X0
            if joints.shape[0] and parked.any():
                angles = np.zeros((int(parked.sum()), f.nk))
                _angles(X[parked], joints, nq, angles)
                state[parked] = angles
        if progress is not None:
            progress(min(n_next, steps), steps)
            # A callback may change its chunk length as it goes (the live viewer keeps a
            # chunk near 1/60 s of wall time).
            chunk = min(max(int(getattr(progress, "every", None) or chunk), 1), 4096)
        n = n_next
