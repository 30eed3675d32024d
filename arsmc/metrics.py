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
"""

from __future__ import annotations

from typing import Any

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


def _nanmax_abs(x: np.ndarray) -> list[float]:
    if x.shape[0] == 0 or not np.isfinite(x).any():
        return [float("nan")] * x.shape[1]
    return np.nanmax(np.abs(x), axis=0).tolist()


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
    valid = np.isfinite(t) & np.all(np.isfinite(error), axis=1)
    t, error, tau, S = t[valid], error[valid], tau[valid], S[valid]
    mask = tail_mask(t, tail)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    limit = np.asarray(effort_limit, dtype=float)
    over = np.abs(tau) > limit
    variation = np.sum(np.abs(np.diff(tau, axis=0)), axis=0) / span if span > 0 else tau[0] * 0
    metrics: dict[str, Any] = {
        "duration": span,
        "tail": tail,
        "tail_start": float(t[mask][0]) if mask.any() else float("nan"),
        "max_abs_error_tail": _nanmax_abs(error[mask]),
        "rms_error_tail": (
            np.sqrt(np.mean(error[mask] ** 2, axis=0)).tolist()
            if mask.any()
            else [float("nan")] * error.shape[1]
        ),
        "max_abs_error": _nanmax_abs(error),
        "peak_torque": _nanmax_abs(tau),
        "torque_limit": [float(x) if np.isfinite(x) else None for x in limit],
        # each sample stands for the interval that follows it (N samples, N - 1 intervals)
        "time_over_limit": (over[:-1].sum(axis=0) * step).tolist(),
        "torque_variation_per_s": np.asarray(variation, dtype=float).tolist(),
        "sliding_max_abs_tail": _nanmax_abs(S[mask]),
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
