"""One period of the digital controller for B runs, compiled: :func:`period`.

Made of the kernels the Python period calls
(:meth:`SampledController.__call__ <arsmc.sim.digital.SampledController.__call__>`):

1. the encoder pipeline (:func:`arsmc.control.sensors.measure`);
2. the law: for the regressor laws the sliding surface, the polarization triple
   (Pinocchio's ``computeJointTorqueRegressor`` through the native library's C
   function) and ``combine`` (:func:`arsmc.sim.compiled._regress`), then a momentum
   observer's residual (:func:`arsmc.sim.compiled._observe`: the observer's own
   kernels around its seven regressor calls), then the law's own kernel; or the PD
   kernel and Pinocchio's RNEA for the model-based laws
   (:func:`arsmc.sim.compiled._command`);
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

from ..control.sensors import measure
from . import compiled
from .compiled import _NO_REFCOUNTS, _command, _observe, _regress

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


@numba.njit(cache=True, **_NO_REFCOUNTS)  # no reference counts (arsmc.sim.compiled's doc)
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
    (period,),
    (
        *compiled._INLINED,
        "arsmc.sim.compiled",
        "arsmc.control.sensors",
        "arsmc.control.observer",
    ),
    "period",
)
