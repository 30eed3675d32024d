"""Identification of the base parameters from a run or a log, and the excitation for it.

:func:`identify` estimates θ in a :class:`~arsmc.model.basis.ParameterBasis` from
samples of t, q, dq and τ by weighted least squares (Gautier 1990):

1. the signals are low-pass filtered without phase lag (4th-order Butterworth, forward
   and backward, cut-off ``cutoff``); the acceleration is the derivative of the
   filtered velocity; τ is filtered by the same filter, so both sides of
   τ = Y(q, dq, ddq) θ see the same lag-free smoothing;
2. the filtered samples, decimated, stack into W θ = τ with W the regressor in the
   basis at (q, dq, dq, ddq);
3. ordinary least squares gives the residual variance σ_j² of each joint; every row of
   joint j is then weighted by 1/σ_j and the system solved again; the standard
   deviation of each estimate comes from the weighted system's covariance
   s² (WᵀW)⁻¹, and the condition number is the weighted W's.

With the plant's true parameters known (a simulated run), ``relative_error`` is
||θ̂ - θ|| / ||θ|| against them (:func:`arsmc.model.payload.true_base_parameters`).

A run's logged q and dq are the true state; the scenario's ``[sensors]`` section (the
encoders and noise of a digital controller, :mod:`arsmc.control.sensors`) is applied to them
by :func:`measured_signals` before identification, so the estimate sees what a robot's
encoders would give.

:func:`excitation` designs the reference ``kind = "excitation"``: a finite Fourier
series whose coefficients, among seeded random candidates scaled into the joint
limits, give the lowest condition number of the regressor along one period.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import ConfigError

if TYPE_CHECKING:
    from ..model.basis import ParameterBasis
    from ..model.robot import Robot
    from ..run.result import SimulationResult

__all__ = [
    "Identification",
    "identify",
    "identify_result",
    "measured_signals",
    "read_log",
    "write_identification",
]


@dataclass(frozen=True)
class Identification:
    """The estimate and how good it is.

    Attributes:
        basis: The basis' name. names: one per parameter.
        base_parameters: θ̂ (p,). std: standard deviation of each [same units].
        condition_number: Of the weighted regressor [-].
        relative_error: ||θ̂ - θ|| / ||θ|| against the plant's truth, None if unknown.
        true_parameters: That truth, if known.
        samples: Samples used (after decimation). cutoff: filter cut-off [Hz].
        joint_std: Residual standard deviation of each joint's torque [N m].
    """

    basis: str
    names: list[str]
    base_parameters: list[float]
    std: list[float]
    condition_number: float
    relative_error: float | None
    true_parameters: list[float] | None
    samples: int
    cutoff: float
    joint_std: list[float]

    def to_json(self) -> str:
        """The file ``identification.json``: strict JSON (a number that is not finite
        is written null, never ``Infinity`` or ``NaN``)."""
        return json.dumps(_finite(asdict(self)), indent=2, allow_nan=False) + "\n"


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _lowpass(x: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    nyquist = 0.5 / dt
    if cutoff >= nyquist:
        raise ConfigError("--cutoff", f"must be below the Nyquist frequency {nyquist:g} Hz")
    import scipy.signal  # here: its import takes 1-2 s (SciPy parses its docstrings)

    b, a = scipy.signal.butter(4, cutoff / nyquist)
    return scipy.signal.filtfilt(b, a, x, axis=0)


def identify(
    robot: Robot,
    basis: ParameterBasis,
    t: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    *,
    cutoff: float = 5.0,
    step: float = 0.005,
    truth: np.ndarray | None = None,
    skip: float = 0.5,
) -> Identification:
    """Weighted least squares on filtered samples (module docstring).

    Args:
        robot: The arm (its kinematics; its parameters are not used).
        basis: The coordinates to estimate in.
        t: Uniform sample times (N,) [s]. q: joint coordinates (N, nv) [rad].
        dq: Velocities (N, nv) [rad/s]. tau: Motor torques (N, nv) [N m].
        cutoff: Filter cut-off [Hz].
        step: Spacing of the samples kept after filtering [s].
        truth: The true parameters in ``basis``, if known.
        skip: Time dropped at each end, where the zero-phase filter has no past or
            future [s].

    Raises:
        ConfigError: Too few samples, a non-uniform time grid, non-finite values.
        IdentificationError: Samples that are not a log of an arm, or a log that does
            not excite every parameter (:mod:`arsmc.study.identifiability`).
    """
    from .identifiability import check_excitation, check_log

    t = np.asarray(t, dtype=float)
    arrays = [np.asarray(a, dtype=float) for a in (q, dq, tau)]
    nv = robot.nv
    for name, array in zip(("q", "dq", "tau"), arrays, strict=True):
        if array.shape != (len(t), nv):
            raise ConfigError(name, f"expected ({len(t)}, {nv}) samples, got {array.shape}")
    good = np.all(np.isfinite(np.hstack(arrays)), axis=1) & np.isfinite(t)
    if not good.all():
        raise ConfigError("log", f"{int((~good).sum())} samples are not finite")
    check_log(t, dict(zip(("q", "dq", "tau"), arrays, strict=True)))
    dt = float(np.median(np.diff(t)))
    if len(t) < 50 or not np.allclose(np.diff(t), dt, rtol=1e-3, atol=1e-9):
        raise ConfigError("log", "identification needs at least 50 samples on a uniform grid")
    q_f, dq_f, tau_f = (_lowpass(a, dt, cutoff) for a in arrays)
    ddq_f = np.gradient(dq_f, dt, axis=0)
    every = max(1, round(step / dt))
    keep = np.nonzero((t >= t[0] + skip) & (t <= t[-1] - skip))[0][::every]
    if len(keep) * nv < 2 * basis.size:
        raise ConfigError("log", f"{len(keep)} samples are too few for {basis.size} parameters")
    regressor = robot.regressor_function(split_gravity=basis.split_gravity)
    rows = [
        basis.project(regressor(robot.configuration(q_f[k]), dq_f[k], dq_f[k], ddq_f[k]))
        for k in keep
    ]
    W = np.vstack(rows)
    check_excitation(W, basis.names)  # else the estimate below means nothing
    y = tau_f[keep].reshape(-1)
    theta, *_ = np.linalg.lstsq(W, y, rcond=None)
    residual = (y - W @ theta).reshape(-1, nv)
    sigma = np.sqrt(np.mean(residual**2, axis=0))
    sigma = np.maximum(sigma, 1e-12 * max(sigma.max(), 1e-300))
    weights = np.tile(1.0 / sigma, len(keep))
    Ww, yw = W * weights[:, None], y * weights
    theta, *_ = np.linalg.lstsq(Ww, yw, rcond=None)
    dof = max(len(yw) - basis.size, 1)
    s2 = float(np.sum((yw - Ww @ theta) ** 2) / dof)
    covariance = s2 * np.linalg.pinv(Ww.T @ Ww)
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    error = None
    if truth is not None:
        truth = np.asarray(truth, dtype=float)
        error = float(np.linalg.norm(theta - truth) / np.linalg.norm(truth))
    return Identification(
        basis=basis.name,
        names=list(basis.names),
        base_parameters=theta.tolist(),
        std=std.tolist(),
        condition_number=float(np.linalg.cond(Ww)),
        relative_error=error,
        true_parameters=None if truth is None else truth.tolist(),
        samples=len(keep),
        cutoff=float(cutoff),
        joint_std=sigma.tolist(),
    )


def measured_signals(result: SimulationResult, sensors: dict[str, Any] | None = None):
    """(q, dq) of a run as the scenario's ``[sensors]`` would measure them.

    Encoder quantization (``counts_per_revolution`` / ``metres_per_count``) and seeded
    Gaussian ``position_noise`` on q; dq is the measured velocity plus
    ``velocity_noise`` (``velocity = "measured"``) or the difference of the measured q
    (``"difference"``, ``"filtered"``: identification filters it anyway).
    """
    from ..control.sensors import sensors_from

    table = result.scenario.get("sensors", {}) if sensors is None else sensors
    robot = result.load_robot()
    spec = sensors_from(table, robot)
    rng = np.random.default_rng(spec.seed)
    q = np.array(result.q_coordinates, dtype=float)
    resolution = np.asarray(spec.resolution, dtype=float)
    quantized = np.where(
        resolution > 0, np.round(q / np.where(resolution > 0, resolution, 1.0)) * resolution, q
    )
    q_meas = quantized + rng.normal(0.0, 1.0, q.shape) * np.asarray(
        spec.position_noise, dtype=float
    )
    if spec.velocity == "measured":
        noise = 0.0 if spec.velocity_noise is None else np.asarray(spec.velocity_noise, dtype=float)
        dq_meas = result.dq + rng.normal(0.0, 1.0, q.shape) * noise
    else:
        dq_meas = np.gradient(q_meas, result.t, axis=0)
    return q_meas, dq_meas


def _basis_for(result, robot):
    from ..control.adaptive import parameter_basis

    name = result.info.get("basis") or result.scenario.get("controller", {}).get("basis", "auto")
    return parameter_basis(robot, name)


def identify_result(
    result: SimulationResult, *, cutoff: float = 5.0, sensors: bool = True
) -> Identification:
    """:func:`identify` on a simulated run, in the controller's basis (or the URDF's base
    set for a law without one), against the plant's true parameters; the scenario's
    ``[sensors]`` applied to the logged q and dq unless ``sensors`` is False."""
    from ..model.payload import parse_plant_difference, plant_model, true_base_parameters

    robot = result.load_robot()
    basis = _basis_for(result, robot)
    difference = parse_plant_difference(result.scenario.get("plant", {}), robot.model)
    truth, _ = true_base_parameters(robot, basis, plant_model(robot.model, difference))
    if sensors:
        q, dq = measured_signals(result)
    else:
        q, dq = result.q_coordinates, result.dq
    return identify(robot, basis, result.t, q, dq, result.tau, cutoff=cutoff, truth=truth)


def read_log(path: str | Path, nv: int) -> tuple[np.ndarray, ...]:
    """t, q, dq, τ from a CSV log: a header row, then t, q1..qn, dq1..dqn, τ1..τn.

    Raises:
        ConfigError: Missing file, not UTF-8 text, wrong column count, non-numbers.
    """
    import io

    from ..core.errors import read_text

    path = Path(path)
    rows = list(csv.reader(io.StringIO(read_text(path, "log"), newline="")))
    if len(rows) < 2:
        raise ConfigError("log", f"{path}: expected a header and samples")
    try:
        data = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    except ValueError as exc:
        raise ConfigError("log", f"{path}: {exc}") from None
    if data.ndim != 2 or data.shape[1] != 1 + 3 * nv:
        raise ConfigError(
            "log",
            f"{path}: expected {1 + 3 * nv} columns (t, {nv} q, {nv} dq, {nv} tau), "
            f"got {data.shape[1] if data.ndim == 2 else 0}",
        )
    return data[:, 0], data[:, 1 : 1 + nv], data[:, 1 + nv : 1 + 2 * nv], data[:, 1 + 2 * nv :]


def write_identification(identification: Identification, out: str | Path) -> Path:
    """Write ``out/identification.json`` (atomically) and return its path."""
    from ..core.atomic import write_text

    return write_text(Path(out) / "identification.json", identification.to_json())
