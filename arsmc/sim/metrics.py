"""Metrics of a run, computed from its recorded arrays.

Per joint (lists, in joint order):

- ``max_abs_error_tail``, ``rms_error_tail``: max |e| and RMS e over the tail window,
  the last ``tail`` fraction of the run (default: the second half) [rad].
- ``max_abs_error``: max |e| over the whole run [rad].
- ``peak_torque``: max |τ| [N m]; ``torque_limit``: the URDF effort limit;
  ``time_over_limit``: time spent with |τ| above it [s].
- ``torque_variation_per_s``: total variation of τ per second, Σ|Δτ| / T [N m/s], a
  chattering measure (a smooth signal has small variation at a given amplitude).
- ``sliding_max_abs_tail``: max |S| over the tail [rad/s].

And ``theta_hat_final`` against ``theta_true`` (the URDF's parameters in the
controller's basis) where the controller adapts θ̂.

The samples where t or e is not finite (a diverged run's end) are left out; a peak
(max |·|) is taken over the values that are not NaN, and is NaN where there are none.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

__all__ = ["compute_metrics", "tail_mask"]


def tail_mask(t: np.ndarray, tail: float) -> np.ndarray:
    """Samples in the last ``tail`` fraction of the time span."""
    t = np.asarray(t)
    finite = np.isfinite(t)
    if not finite.any():
        return finite
    start = t[finite][0] + (1.0 - tail) * (t[finite][-1] - t[finite][0])
    return finite & (t >= start - 1e-12)


# Rows of _joint_pass's output, per joint.
_TAIL_MAX, _TAIL_SQUARES, _MAX, _PEAK, _OVER, _VARIATION, _SLIDING = range(7)


@numba.njit(cache=True)
def _joint_pass(error, tau, S, valid, tail, limit, out):  # pragma: no cover
    """The per-joint sums and peaks of :func:`compute_metrics` in one pass over the rows
    that are ``valid``, in row order, into ``out`` (7, nv) (rows as named above): max |e|
    in the ``tail``, Σ e² there, max |e|, max |τ|, samples with |τ| > limit (the last
    valid one left out: each sample stands for the interval that follows it), Σ |Δτ|
    between consecutive valid rows, max |S| in the tail. A peak is taken over the values
    that are not NaN; it is NaN where there are none. (One pass: a run's metrics are
    computed for every run of a sweep, and a dozen numpy reductions over a (N, nv)
    array cost more than the run's post-processing otherwise does.)
    """
    n, nv = error.shape
    last = -1
    for i in range(n):
        if valid[i]:
            last = i
    out[:] = 0.0
    for j in (_TAIL_MAX, _MAX, _PEAK, _SLIDING):
        out[j, :] = -1.0  # below any |x|: none seen yet
    previous = -1
    for i in range(n):
        if not valid[i]:
            continue
        for j in range(nv):
            e, torque, s = abs(error[i, j]), abs(tau[i, j]), abs(S[i, j])
            if e > out[_MAX, j]:
                out[_MAX, j] = e
            if torque > out[_PEAK, j]:
                out[_PEAK, j] = torque
            if i != last and torque > limit[j]:
                out[_OVER, j] += 1.0
            if previous >= 0:
                out[_VARIATION, j] += abs(tau[i, j] - tau[previous, j])
            if tail[i]:
                out[_TAIL_SQUARES, j] += error[i, j] * error[i, j]
                if e > out[_TAIL_MAX, j]:
                    out[_TAIL_MAX, j] = e
                if s > out[_SLIDING, j]:
                    out[_SLIDING, j] = s
        previous = i
    for j in (_TAIL_MAX, _MAX, _PEAK, _SLIDING):
        for k in range(nv):
            if out[j, k] < 0.0:
                out[j, k] = np.nan


def compute_metrics(
    t: np.ndarray,
    error: np.ndarray,
    tau: np.ndarray,
    S: np.ndarray,
    effort_limit: np.ndarray,
    *,
    tail: float = 0.5,
    theta_hat: np.ndarray | None = None,
    theta_true: np.ndarray | None = None,
) -> dict[str, Any]:
    """Metrics of one run (see the module docstring).

    Args:
        t: Times (N,) [s]. error: e = q - q_d (N, nv) [rad]. tau: torques (N, nv) [N m].
        S: Sliding variable (N, nv). effort_limit: (nv,) [N m], inf where absent.
        tail: Fraction of the run the tail metrics cover, in (0, 1].
        theta_hat: θ̂ history (N, p), if any. theta_true: θ in the same basis (p,).
    """
    t = np.asarray(t, dtype=float)
    # contiguous: the kernel compiles once for recorded arrays and slices of them
    error, tau, S = (np.ascontiguousarray(x, dtype=float) for x in (error, tau, S))
    valid = np.isfinite(t) & np.isfinite(error).all(axis=1)
    times = t[valid]
    mask = valid.copy()  # the tail of the valid samples
    mask[valid] = tail_mask(times, tail)
    span = float(times[-1] - times[0]) if times.size > 1 else 0.0
    step = float(np.median(np.diff(times))) if times.size > 1 else 0.0
    limit = np.asarray(effort_limit, dtype=float)
    out = np.empty((7, error.shape[1]))
    _joint_pass(error, tau, S, valid, mask, limit, out)
    nan = [float("nan")] * error.shape[1]
    tail_count = int(np.count_nonzero(mask))
    metrics: dict[str, Any] = {
        "duration": span,
        "tail": tail,
        "tail_start": float(t[mask][0]) if tail_count else float("nan"),
        "max_abs_error_tail": out[_TAIL_MAX].tolist(),
        "rms_error_tail": (
            np.sqrt(out[_TAIL_SQUARES] / tail_count).tolist() if tail_count else nan
        ),
        "max_abs_error": out[_MAX].tolist(),
        "peak_torque": out[_PEAK].tolist(),
        "torque_limit": [float(x) if np.isfinite(x) else None for x in limit],
        # each sample stands for the interval that follows it (N samples, N - 1 intervals)
        "time_over_limit": (out[_OVER] * step).tolist(),
        "torque_variation_per_s": (
            out[_VARIATION] / span if span > 0 else 0 * out[_VARIATION]
        ).tolist(),
        "sliding_max_abs_tail": out[_SLIDING].tolist(),
    }
    if theta_hat is not None and theta_hat.shape[1] > 0:
        final = theta_hat[valid][-1]
        metrics["theta_hat_final"] = final.tolist()
        if theta_true is not None:
            truth = np.asarray(theta_true, dtype=float)
            metrics["theta_true"] = truth.tolist()
            with np.errstate(divide="ignore", invalid="ignore"):
                relative = np.where(truth != 0, (final - truth) / np.abs(truth), np.nan)
            metrics["theta_relative_error"] = relative.tolist()
    return metrics
