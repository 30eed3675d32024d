"""Can a law run sampled? The spectral radius of its linearized sampled loop.

A digital controller (:mod:`arsmc.digital`) closes the loop once per period T through
its sensors, its acceleration estimate and a delay. Gains that are fine in continuous
time can make that loop unstable. The test here linearizes the whole sampled loop at
postures along the reference (and at the initial states) and asks whether the
spectral radius of its one-period map is at most one (docs/decisions.md §14):

* the plant: ddq = ABA(q, dq, τ) linearized by Pinocchio's ABA derivatives about
  (q*, dq*) and the torque that keeps ddq = ddq_d, viscous friction included,
  discretized exactly under a zero-order hold over T;
* the law: the Jacobians of its torque w with respect to the measured coordinates,
  velocities and ∫e, by central differences on the law's own evaluation (so every
  law is covered, its regressor feedforward included), and its acceleration gain
  K_a (K_D for ``arsmc``) on the estimated acceleration;
* the encoder pipeline (measured, finite-difference or filtered velocity), the
  first-order acceleration filter, the delay line, and ∫e by forward Euler.

The adaptation of θ̂ and F_est (sign terms) and the observer are held fixed: they are
slow or switching, not linear. Quantization and noise are left out (they do not move
poles). A refusal names the radius and the largest common factor on the law's
feedback gains (K_p, K_D, K_d) that passes at that period.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.linalg import expm

from .controllers.base import ControlIO, Controller
from .references import Reference
from .sensors import Actuators, Sensors

__all__ = [
    "FEEDBACK_GAINS",
    "Linearization",
    "Realizability",
    "largest_scale",
    "linearize",
    "loop_radius",
    "sampled_loop_matrix",
]

TOLERANCE = 1e-6
"""A radius up to 1 + TOLERANCE passes (a law without feedback leaves the plant's
double integrator at exactly one)."""

FEEDBACK_GAINS = ("Kp", "KD", "Kd")
"""The gain keys a refusal scales down to find what passes."""

_STEP = 1e-6
_AWAY_FROM_REST = 1e-3  # linearize off dq = 0, where Coulomb columns switch sign


@dataclass(frozen=True)
class Realizability:
    """The verdict on a sampled loop.

    Attributes:
        radius: The largest spectral radius of the one-period map over the postures.
        time: Reference time of the worst posture [s] (None: an initial state).
        period: Controller period T [s].
        scale: The largest common factor on the feedback gains that passes (None if
            not searched).
    """

    radius: float
    time: float | None
    period: float
    scale: float | None = None

    @property
    def passes(self) -> bool:
        return self.radius <= 1.0 + TOLERANCE

    @property
    def margin(self) -> float:
        """1 - radius: positive when the loop is stable."""
        return 1.0 - self.radius


def _plant_map(model, damping, q, dq, ddq, period):
    """Φ (2nv, 2nv), Γ (2nv, nv) of the linearized plant under a torque held over T."""
    data = model.createData()
    tau = pin.rnea(model, data, q, dq, ddq) + damping * dq
    pin.computeABADerivatives(model, data, q, dq, tau)
    nv = model.nv
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    Minv = np.linalg.inv(M)
    A = np.zeros((3 * nv, 3 * nv))
    A[:nv, nv : 2 * nv] = np.eye(nv)
    A[nv : 2 * nv, :nv] = data.ddq_dq
    A[nv : 2 * nv, nv : 2 * nv] = data.ddq_dv - Minv * damping[None, :]
    A[nv : 2 * nv, 2 * nv :] = Minv
    E = expm(A * period)
    return E[: 2 * nv, : 2 * nv], E[: 2 * nv, 2 * nv :]


def sampled_loop_matrix(
    Phi, Gamma, Jx, Jv, Ji, gain, period, sensors: Sensors, delay: int, alpha: float
) -> np.ndarray:
    """The one-period map of the linearized sampled loop.

    State: e, de (plant), ∫e (if ``Ji`` is given), the last encoder sample, the last
    filtered velocity, the last velocity estimate, the acceleration estimate, and the
    ``delay`` commands not yet applied (oldest first).
    """
    nv = Jx.shape[0]
    blocks = 6 + (Ji is not None) + delay
    n = blocks * nv
    eye = np.eye(n)
    at = iter(range(blocks))
    idx = {}
    for name in ("e", "de", *(("I",) if Ji is not None else ()), "xp", "vf", "vl", "a"):
        k = next(at)
        idx[name] = slice(k * nv, (k + 1) * nv)
    queue = [slice(k * nv, (k + 1) * nv) for k in at]
    X = {name: eye[s] for name, s in idx.items()}
    Q = [eye[s] for s in queue]
    e, de = X["e"], X["de"]
    T = period
    if sensors.velocity == "measured":
        v = de
    elif sensors.velocity == "difference":
        v = (e - X["xp"]) / T
    else:
        v = X["vf"] + sensors.velocity_alpha(T) * ((e - X["xp"]) / T - X["vf"])
    a = X["a"] + alpha * ((v - X["vl"]) / T - X["a"])
    u = Jx @ e + Jv @ v - gain[:, None] * a
    if Ji is not None:
        u = u + Ji @ X["I"]
    applied = Q[0] if delay else u
    plant = Phi @ np.vstack([e, de]) + Gamma @ applied
    out = np.zeros((n, n))
    out[idx["e"]], out[idx["de"]] = plant[:nv], plant[nv:]
    if Ji is not None:
        out[idx["I"]] = X["I"] + T * e
    out[idx["xp"]], out[idx["vf"]], out[idx["vl"]], out[idx["a"]] = e, v, v, a
    for k in range(delay):
        out[queue[k]] = Q[k + 1] if k + 1 < delay else u
    return out


def _jacobians(robot, controller: Controller, t, ref, x, dq, z):
    """∂w/∂x, ∂w/∂dq, ∂w/∂∫e (None without ∫e) at one state, by central differences,
    several perturbations per evaluation (one per row of the law's batch)."""
    nv, B = robot.nv, controller.batch
    has_integral = "integral" in controller.layout
    groups = ("x", "dq", "I") if has_integral else ("x", "dq")
    cases = [(g, j, s) for g in groups for j in range(nv) for s in (1.0, -1.0)]
    W = np.zeros((len(cases), nv))
    integral = controller.layout.slices.get("integral")
    zeros = np.zeros((B, nv))
    X, V, Z = np.zeros((B, nv)), np.zeros((B, nv)), np.zeros((B, z.shape[0]))
    Q = X if robot.nq == nv else np.zeros((B, robot.nq))
    io = ControlIO.around(Q, X, V, Z, zeros)
    step = controller.bind(io)  # bound once: every evaluation writes into io.w
    for start in range(0, len(cases), B):
        chunk = cases[start : start + B]
        X[:], V[:], Z[:] = x[None], dq[None], z[None]
        for r, (g, j, s) in enumerate(chunk):
            if g == "x":
                X[r, j] += s * _STEP
            elif g == "dq":
                V[r, j] += s * _STEP
            else:
                Z[r, integral.start + j] += s * _STEP
        if robot.nq != nv:
            Q[:] = [robot.configuration(row) for row in X]
        step(t, ref)
        w = io.w
        W[start : start + len(chunk)] = w[: len(chunk)]
    J = {}
    for g in groups:
        cols = []
        for j in range(nv):
            plus = cases.index((g, j, 1.0))
            cols.append((W[plus] - W[plus + 1]) / (2 * _STEP))
        J[g] = np.array(cols).T
    return J["x"], J["dq"], J.get("I")


@dataclass(frozen=True)
class Linearization:
    """The sampled loop linearized at its postures, ready for any scale of the gains.

    Attributes:
        postures: Per posture: label (reference time [s], None for an initial
            state), Φ, Γ (plant), J_x, J_v, J_i (law; J_i None without ∫e).
        gain: The acceleration gain K_a (nv,); it scales with ``acceleration_key``.
        period, sensors, delay, alpha: The loop's sampling, pipeline, delay, filter.
        slopes: Per feedback-gain key, per posture, the change of (J_x, J_v, J_i) per
            unit of that gain's scale (the law's torque is affine in its gains).
        acceleration_key: The gain key K_a belongs to (``KD``), or None.
    """

    postures: list
    gain: np.ndarray
    period: float
    sensors: Sensors
    delay: int
    alpha: float
    slopes: dict = field(default_factory=dict)
    acceleration_key: str | None = None

    def radius(self, scales: dict[str, float] | float = 1.0) -> Realizability:
        """The worst spectral radius with the feedback gains scaled: one factor for
        all of them, or one per key (missing keys: 1)."""
        if not isinstance(scales, dict):
            scales = dict.fromkeys(self.slopes, float(scales))
        unknown = [k for k, v in scales.items() if v != 1.0 and k not in self.slopes]
        if unknown:
            raise ValueError(f"no slope for {unknown}: linearize with the rescaled laws")
        k_a = scales.get(self.acceleration_key, 1.0) if self.acceleration_key else 1.0
        worst, when = 0.0, None
        for k, (label, Phi, Gamma, Jx, Jv, Ji) in enumerate(self.postures):
            for key, factor in scales.items():
                if factor == 1.0:
                    continue
                dJx, dJv, dJi = self.slopes[key][k]
                Jx, Jv = Jx + (factor - 1.0) * dJx, Jv + (factor - 1.0) * dJv
                Ji = None if Ji is None else Ji + (factor - 1.0) * dJi
            A = sampled_loop_matrix(
                Phi,
                Gamma,
                Jx,
                Jv,
                Ji,
                self.gain * k_a,
                self.period,
                self.sensors,
                self.delay,
                self.alpha,
            )
            radius = float(np.max(np.abs(np.linalg.eigvals(A))))
            if not radius <= worst:  # NaN counts as the worst
                worst, when = radius, label
        return Realizability(worst, when, self.period)

    @property
    def feedback(self) -> bool:
        """False for a law whose torque does not depend on the measured state (the
        passive arm): then the loop is the plant's and nothing is to be realized."""
        return bool(np.any(self.gain)) or any(
            np.any(J) for _, _, _, *Js in self.postures for J in Js if J is not None
        )

    def passes(self, scales: dict[str, float] | float = 1.0) -> bool:
        return self.radius(scales).passes

    def gain_margin(self, high: float = 1e4) -> float:
        """The largest common factor on the feedback gains that still passes (below
        one: the gains as they are fail; 0: even 1e-4 of them fails)."""
        return largest_scale(lambda s: self.radius(s).radius, high=high)

    def nearest(self, margin: float = 2.0, points: int = 25) -> dict[str, float]:
        """The per-key factors nearest the gains as they are (in log distance) whose
        loop still passes with every gain ``margin`` times larger."""
        keys = list(self.slopes)
        if not keys:
            return {}
        if len(keys) == 1:
            factor = largest_scale(lambda s: self.radius(s * margin).radius)
            return {keys[0]: factor}
        first, second = keys[0], keys[1]
        best, best_distance = None, math.inf
        for log_a in np.linspace(math.log(1e-4), 0.0, points):
            a = math.exp(log_a)

            def radius_at(b, a=a):
                return self.radius({first: a * margin, second: b * margin}).radius

            b = largest_scale(radius_at)
            if b <= 0:
                continue
            distance = log_a**2 + math.log(b) ** 2
            if distance < best_distance:
                best, best_distance = {first: a, second: b}, distance
        return best or dict.fromkeys(keys, 0.0)


def _postures(robot, controller, reference, duration, q0, dq0, samples):
    nv, B = robot.nv, controller.batch
    postures = []
    if q0 is not None:
        q0 = np.atleast_2d(q0)
        dq0 = np.zeros((q0.shape[0], nv)) if dq0 is None else np.atleast_2d(dq0)
        z0 = controller.initial_state(np.repeat(q0[:1], B, 0), np.repeat(dq0[:1], B, 0))[0]
        ref0 = np.zeros((3, nv))
        reference.sample_into(0.0, ref0)
        for q, dq in sorted({(tuple(a), tuple(b)) for a, b in zip(q0, dq0, strict=True)}):
            postures.append((None, 0.0, ref0.copy(), np.array(q), np.array(dq), np.zeros(nv), z0))
    z_ref = None
    for t in np.linspace(0.0, duration, samples):
        ref = np.zeros((3, nv))
        reference.sample_into(float(t), ref)
        q = robot.configuration(ref[0])
        if z_ref is None:
            z_ref = controller.initial_state(np.repeat(q[None], B, 0), np.repeat(ref[1:2], B, 0))[0]
        postures.append((float(t), float(t), ref, q, ref[1].copy(), ref[2].copy(), z_ref))
    return postures


def linearize(
    robot,
    controller: Controller,
    reference: Reference,
    period: float,
    sensors: Sensors,
    actuators: Actuators,
    acceleration_cutoff: float,
    duration: float,
    q0: np.ndarray | None = None,
    dq0: np.ndarray | None = None,
    damping: np.ndarray | None = None,
    halved: dict[str, Controller] | None = None,
    acceleration_key: str | None = None,
    samples: int = 21,
) -> Linearization:
    """The sampled loop linearized at the initial states and along the reference.

    Args:
        robot: The arm; its model is the plant's (``damping``: its viscous friction,
            the URDF's by default).
        controller: The law (its current gains and initial state).
        reference: The desired motion; postures at ``samples`` times over ``duration``.
        period: Controller period T [s].
        sensors, actuators: The encoder pipeline and the delay.
        acceleration_cutoff: Cut-off of the acceleration estimate [Hz].
        q0, dq0: Initial states (B, nq), (B, nv), also checked; None: none.
        halved: Per feedback-gain key, the same law with that gain halved: gives
            the Jacobians' slope in its scale, for :meth:`Linearization.radius` at
            other scales.
        acceleration_key: The key whose scale also scales K_a (``KD``).
    """
    damping = np.asarray(robot.damping if damping is None else damping, dtype=float)
    alpha = 1.0 - math.exp(-2.0 * math.pi * acceleration_cutoff * period)
    halved = halved or {}
    postures: list = []
    slopes: dict[str, list] = {key: [] for key in halved}
    for label, t, ref, q, dq, ddq, z in _postures(
        robot, controller, reference, duration, q0, dq0, samples
    ):
        away = np.where(np.abs(dq) < _AWAY_FROM_REST, _AWAY_FROM_REST, dq)
        x = robot.coordinates(q)
        Jx, Jv, Ji = _jacobians(robot, controller, t, ref, x, away, z)
        Phi, Gamma = _plant_map(robot.model, damping, q, dq, ddq, period)
        postures.append((label, Phi, Gamma, Jx, Jv, Ji))
        for key, law in halved.items():
            hx, hv, hi = _jacobians(robot, law, t, ref, x, away, z)
            slopes[key].append(
                (2 * (Jx - hx), 2 * (Jv - hv), None if Ji is None else 2 * (Ji - hi))
            )
    gain = np.asarray(controller.acceleration_gain, dtype=float)
    return Linearization(
        postures, gain, period, sensors, actuators.delay, alpha, slopes, acceleration_key
    )


def loop_radius(*args, **kwargs) -> Realizability:
    """The worst spectral radius of the sampled loop (:func:`linearize`'s arguments)."""
    return linearize(*args, **kwargs).radius()


def largest_scale(
    radius_at: Callable[[float], float], low: float = 1e-4, high: float = 1.0, steps: int = 24
) -> float:
    """The largest factor s in [low, high] with radius_at(s) ≤ 1; 0.0 if none is found.

    Halves s from ``high`` until the loop passes, then bisects in log s between that
    factor and the failing one above it. (Very small gains need not pass either: with
    θ̂(0) unlike θ the model's own feedforward can leave the loop marginally unstable.)
    """

    def ok(s: float) -> bool:
        return radius_at(s) <= 1.0 + TOLERANCE

    if ok(high):
        return high
    above, below = high, high / 2.0
    while not ok(below):
        if below < low:
            return 0.0
        above, below = below, below / 2.0
    lo, hi = math.log(below), math.log(above)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if ok(math.exp(mid)):
            lo = mid
        else:
            hi = mid
    return math.exp(lo)
