"""One period of the digital controller for B runs, compiled: :func:`period`.

Made of the kernels the Python period calls
(:meth:`SampledController.__call__ <arsmc.sim.digital.SampledController.__call__>`):

1. the encoder pipeline (:func:`arsmc.control.sensors.measure`);
2. the law: for the regressor laws the sliding surface, the polarization triple
   (Pinocchio's ``computeJointTorqueRegressor`` through the native library's C
   function) and ``combine`` (:func:`arsmc.sim.compiled._regress`), then a momentum
   observer's residual (:func:`_observe`: the observer's own kernels around its seven
   regressor calls), then the law's own kernel; or the PD kernel and Pinocchio's RNEA
   for the model-based laws (:func:`arsmc.sim.compiled._command`);
3. the acceleration estimate, saturation, torque step and delay line
   (:func:`_actuate`), the observer's torque input, and the state's Euler step
   (:func:`_advance`).

No law is written here: the laws are their kernels, the ones the Python path and the
continuous compiled loop call. The sampled simulation (:mod:`arsmc.sim.sampled_loop`)
runs this same :func:`period` between the plant's substeps.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.observer import (
    _dot_theta,
    _drift_triple,
    _momentum_triple,
    _observer_rates,
    _shifted,
    _steps,
)
from ..control.sensors import measure
from ..model.polarization import combine
from . import compiled
from .compiled import _call5, _command, _regress, _triples

__all__ = ["period"]


@numba.njit(cache=True)
def _actuate(
    w,
    v,
    last_v,
    accel,
    alpha,
    period,
    gain,
    update,
    saturate,
    limit,
    resolution,
    queue,
    head,
    out,
    unsaturated,
):  # pragma: no cover
    """Steps 2-4 for a batch: the acceleration estimate, the command, its delay.

    ``queue`` (d, B, nv) holds the d commands not yet applied, oldest at ``head``.
    Returns the new head.
    """
    B, n = w.shape
    d = queue.shape[0]
    for b in range(B):
        for j in range(n):
            if update:
                accel[b, j] += alpha * ((v[b, j] - last_v[b, j]) / period - accel[b, j])
            last_v[b, j] = v[b, j]
            u = w[b, j] - gain[j] * accel[b, j]
            unsaturated[b, j] = u
            step = resolution[j]
            if step > 0.0:
                u = step * np.floor(u / step + 0.5)
            if saturate:
                u = min(max(u, -limit[j]), limit[j])
            if d == 0:
                out[b, j] = u
            else:
                out[b, j] = queue[head, b, j]
                queue[head, b, j] = u
    return head if d == 0 else (head + 1) % d


@numba.njit(cache=True)
def _advance(z, dz, period):  # pragma: no cover
    B, n = z.shape
    for b in range(B):
        for i in range(n):
            z[b, i] += period * dz[b, i]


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
def period(ref, q, dq, noise, sense, control, observer, act, z, dz):  # pragma: no cover
    """One period of the digital controller for B runs, from the true q, dq (B, nv).

    ``ref`` (3, nv): q_d, dq_d, ddq_d at the sampling instant; ``noise`` (2, B, nv)
    scaled draws, or (0, B, nv) for none. The packs (:class:`Packs`) hold the buffers
    of :class:`~arsmc.sim.digital.SampledController`: the measured x and v, the law's w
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
    _regress(x, x, v, z, ref, control)
    if observer[3][1] > 0:  # the observer's θ̂ size: zero when the law has none
        _observe(x, v, z, dz, observer, target)
    _command(x, x, v, z, dz, ref, target, control)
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


compiled.flush_stale(
    (_momenta, _observe, period),
    (
        *compiled._INLINED,
        "arsmc.sim.compiled",
        "arsmc.control.sensors",
        "arsmc.control.observer",
    ),
    "period",
)
