"""Reference trajectories: (q_d, dq_d, ddq_d) at time t, in joint coordinates.

A reference samples three vectors of size nv at a time t; the simulator calls it at
every integration stage, so the common kinds evaluate in one compiled call.
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numba
import numpy as np

from ..core.errors import ConfigError

if TYPE_CHECKING:
    from ..core.arrays import ArrayLike

__all__ = [
    "Excitation",
    "Hold",
    "Quintic",
    "Reference",
    "Sinusoid",
    "Waypoints",
    "paper_reference",
]


class Reference(ABC):
    """A desired trajectory in joint coordinates (angles for revolute joints) [rad]."""

    def __init__(self, nv: int) -> None:
        self.nv = nv
        self._out = np.zeros((3, nv))

    @abstractmethod
    def sample_into(self, t: float, out: np.ndarray) -> None:
        """Write q_d, dq_d, ddq_d at ``t`` [s] into the rows of ``out`` (3 x nv)."""

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d [rad], dq_d [rad/s], ddq_d [rad/s^2] at time ``t`` [s], new arrays."""
        out = np.zeros((3, self.nv))
        self.sample_into(t, out)
        return out[0], out[1], out[2]

    def sample_many(self, times: np.ndarray) -> np.ndarray:
        """The reference at each of ``times``, shape (len(times), 3, nv)."""
        out = np.zeros((len(times), 3, self.nv))
        for i, t in enumerate(times):
            self.sample_into(float(t), out[i])
        return out


@numba.njit(cache=True)
def _sines(t, offset, amplitude, omega, phase, out):  # pragma: no cover - compiled
    n = offset.shape[0]
    for j in range(n):
        out[0, j] = offset[j]
        out[1, j] = 0.0
        out[2, j] = 0.0
    for j in range(n):
        for k in range(amplitude.shape[1]):
            w = omega[j, k]
            a = amplitude[j, k]
            arg = w * t + phase[j, k]
            s = math.sin(arg)
            c = math.cos(arg)
            out[0, j] += a * s
            out[1, j] += a * w * c
            out[2, j] -= a * w * w * s


class Sinusoid(Reference):
    """q_d,j(t) = offset_j + Σ_k A_jk sin(ω_jk t + φ_jk).

    Args:
        offset: Per-joint offset [rad], (nv,).
        amplitude: Amplitudes [rad], (nv,) or (nv, K).
        omega: Angular frequencies [rad/s], same shape as ``amplitude`` or scalar.
        phase: Phases [rad], same shape or scalar.
    """

    def __init__(
        self, offset: ArrayLike, amplitude: ArrayLike, omega: ArrayLike, phase: ArrayLike = 0.0
    ) -> None:
        # own writeable copies: the kernel compiles once whatever the caller's arrays are
        offset = np.array(offset, dtype=float)
        super().__init__(offset.shape[0])
        amplitude = np.array(amplitude, dtype=float).reshape(self.nv, -1)
        self.offset = offset
        self.amplitude = amplitude
        self.omega = _per_term(omega, amplitude.shape)
        self.phase = _per_term(phase, amplitude.shape)

    def sample_into(self, t: float, out: np.ndarray) -> None:
        _sines(t, self.offset, self.amplitude, self.omega, self.phase, out)

    def sample_many(self, times: np.ndarray) -> np.ndarray:
        arg = self.omega[None] * np.asarray(times, dtype=float)[:, None, None] + self.phase[None]
        s, c = np.sin(arg), np.cos(arg)
        out = np.empty((len(times), 3, self.nv))
        out[:, 0] = self.offset + np.sum(self.amplitude * s, axis=2)
        out[:, 1] = np.sum(self.amplitude * self.omega * c, axis=2)
        out[:, 2] = -np.sum(self.amplitude * self.omega**2 * s, axis=2)
        return out


class Excitation(Sinusoid):
    """A finite Fourier series, the classic excitation trajectory for identification:

        q_d,j(t) = offset_j + Σ_{k=1..K} a_jk sin(k ω_f t) + b_jk cos(k ω_f t),

    periodic with period 2π/ω_f. :func:`arsmc.signals.excitation.excitation` chooses the
    coefficients for a low condition number of the regressor along it.

    Args:
        offset: Per-joint offset [rad], (nv,).
        sine, cosine: Coefficients a, b [rad], (nv, K).
        base_frequency: ω_f [rad/s].
    """

    def __init__(
        self, offset: ArrayLike, sine: ArrayLike, cosine: ArrayLike, base_frequency: float
    ) -> None:
        sine = np.atleast_2d(np.asarray(sine, dtype=float))
        cosine = np.atleast_2d(np.asarray(cosine, dtype=float))
        harmonics = np.arange(1, sine.shape[1] + 1, dtype=float)
        super().__init__(
            offset,
            np.hypot(sine, cosine),
            np.broadcast_to(base_frequency * harmonics, sine.shape),
            np.arctan2(cosine, sine),
        )
        self.sine, self.cosine, self.base_frequency = sine, cosine, float(base_frequency)


def _per_term(value, shape: tuple[int, int]) -> np.ndarray:
    """Broadcast a scalar, a per-joint vector or a full (nv, K) array to (nv, K)."""
    value = np.asarray(value, dtype=float)
    if value.ndim == 1:
        value = value.reshape(-1, 1)
    return np.array(np.broadcast_to(value, shape))  # a writeable copy


def paper_reference(omega: float = 1.0) -> Sinusoid:
    """Eq. (20): q_d = (π/2 + sin(ω t), cos(ω t)) [rad]; ω is not given (decisions §1)."""
    return Sinusoid(
        offset=[math.pi / 2, 0.0],
        amplitude=[1.0, 1.0],
        omega=[omega, omega],
        phase=[0.0, math.pi / 2],
    )


class Hold(Reference):
    """A constant reference q_d = q_hold (regulation)."""

    def __init__(self, position: ArrayLike) -> None:
        position = np.asarray(position, dtype=float)
        super().__init__(position.shape[0])
        self.position = position

    def sample_into(self, t: float, out: np.ndarray) -> None:
        out[0] = self.position
        out[1] = 0.0
        out[2] = 0.0


class Quintic(Reference):
    """Point-to-point motion with zero velocity and acceleration at both ends.

    Args:
        start: Initial joint coordinates [rad], (nv,).
        goal: Final joint coordinates [rad], (nv,).
        duration: Motion time T [s]; the reference holds ``goal`` after it.
        t0: Start time [s].
    """

    def __init__(self, start: ArrayLike, goal: ArrayLike, duration: float, t0: float = 0.0) -> None:
        start = np.asarray(start, dtype=float)
        super().__init__(start.shape[0])
        if not duration > 0:
            raise ConfigError("reference.duration", f"must be positive, got {duration}")
        self.start = start
        self.delta = np.asarray(goal, dtype=float) - start
        self.duration = float(duration)
        self.t0 = float(t0)

    def sample_into(self, t: float, out: np.ndarray) -> None:
        T = self.duration
        s = min(max((t - self.t0) / T, 0.0), 1.0)
        inside = 0.0 < s < 1.0
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if inside else 0.0
        curve = (60 * s - 180 * s**2 + 120 * s**3) / T**2 if inside else 0.0
        out[0] = self.start + shape * self.delta
        out[1] = rate * self.delta
        out[2] = curve * self.delta


class Waypoints(Reference):
    """A C2 cubic spline through waypoints (clamped: zero velocity at both ends).

    Args:
        times: Strictly increasing waypoint times [s], (K,).
        positions: Waypoints in joint coordinates [rad], (K, nv).
    """

    def __init__(self, times: ArrayLike, positions: ArrayLike) -> None:
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[0] != times.shape[0] or len(times) < 2:
            raise ConfigError(
                "reference.file",
                f"need at least 2 waypoints of equal length, got {positions.shape}",
            )
        if np.any(np.diff(times) <= 0):
            raise ConfigError("reference.file", "waypoint times must be strictly increasing")
        super().__init__(positions.shape[1])
        import scipy.interpolate  # only waypoint references need it (0.3-0.6 s to import)

        self.spline = scipy.interpolate.CubicSpline(times, positions, bc_type="clamped")
        self._d1 = self.spline.derivative(1)
        self._d2 = self.spline.derivative(2)
        self.t_end = float(times[-1])
        self.t_start = float(times[0])

    @classmethod
    def from_csv(cls, path: str | Path, nv: int) -> Waypoints:
        """Read ``time, q1, ..., q_nv`` rows (a header line is allowed)."""
        from ..core.errors import read_text

        path = Path(path)
        source = str(path)
        text = read_text(path, "reference.file")  # missing, a folder, unreadable, not UTF-8
        rows: list[list[float]] = []
        for number, row in enumerate(csv.reader(text.splitlines()), start=1):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                values = [float(x) for x in row]
            except ValueError:
                if not rows and number == 1:
                    continue  # header
                raise ConfigError(
                    "reference.file", f"line {number}: not numbers: {row}", source
                ) from None
            if len(values) != nv + 1:
                raise ConfigError(
                    "reference.file",
                    f"line {number}: expected time and {nv} joint values, "
                    f"got {len(values)} columns",
                    source,
                )
            if not all(math.isfinite(v) for v in values):
                raise ConfigError(
                    "reference.file", f"line {number}: values must be finite, got {row}", source
                )
            if rows and values[0] <= rows[-1][0]:
                raise ConfigError(
                    "reference.file",
                    f"line {number}: times must be strictly increasing, {values[0]:g} follows "
                    f"{rows[-1][0]:g}",
                    source,
                )
            rows.append(values)
        data = np.array(rows)
        if data.shape[0] < 2:
            raise ConfigError("reference.file", "need at least 2 waypoints", source)
        return cls(data[:, 0], data[:, 1:])

    def sample_into(self, t: float, out: np.ndarray) -> None:
        tc = min(max(t, self.t_start), self.t_end)
        out[0] = self.spline(tc)
        if self.t_start < t < self.t_end:
            out[1] = self._d1(tc)
            out[2] = self._d2(tc)
        else:
            out[1] = 0.0
            out[2] = 0.0


class TimeTable:
    """Values of a function of time on the half-step grid t_k = k h / 2, filled in blocks.

    A fixed-step integrator evaluates time-only signals (reference, disturbance) at
    t_n, t_n + h/2 and t_n + h. Filling a block of them in one vectorized call and
    indexing it afterwards costs a fraction of one call per stage.

    Args:
        fill: ``fill(times) -> array (len(times), ...)``, vectorized over times.
        h: Integration step [s].
        block: Grid points per block.
    """

    def __init__(
        self, fill: Callable[[np.ndarray], np.ndarray], h: float, block: int = 8192
    ) -> None:
        self.fill = fill
        self.half = 0.5 * float(h)
        self.block = int(block)
        self.start = 0
        self.values = fill(np.arange(self.block) * self.half)

    def __getitem__(self, k: int) -> np.ndarray:
        """The value at grid point k (time k h / 2); a view into the table."""
        i = k - self.start
        if not 0 <= i < self.block:
            self.start = k
            self.values = self.fill((k + np.arange(self.block)) * self.half)
            i = 0
        return self.values[i]
