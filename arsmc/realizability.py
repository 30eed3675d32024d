"""Can a law run sampled? The spectral radius of its linearized sampled loop.

A digital controller (:mod:`arsmc.digital`) closes the loop once per period T through
its sensors, its acceleration estimate and a delay. Gains that are fine in continuous
time can make that loop unstable. The test here linearizes the whole sampled loop at
postures along the reference (and at the initial states) and asks whether the
spectral radius of its one-period map is at most one (decisions §14):

* the plant: ddq = ABA(q, dq, τ) linearized by Pinocchio's ABA derivatives about
  (q*, dq*) and the torque that keeps ddq = ddq_d, viscous friction included,
  discretized exactly under a zero-order hold over T;
* the law: the Jacobians of its torque w and of its state derivative dz with respect
  to the measured coordinates, velocities, its whole state z (∫e, θ̂, F_est, the
  observer) and the applied torque, by central differences on the law's own
  evaluation (so every law is covered, its regressor feedforward and its adaptation
  included), and its acceleration gain K_a (K_D for ``arsmc``) on the estimated
  acceleration; z advances by forward Euler, as the digital controller does;
* the encoder pipeline (measured, finite-difference or filtered velocity), the
  first-order acceleration filter and the delay line.

Every posture is linearized on a motion through it (e = 0, S = 0): the reference's
at sampled times, and one through each initial state. There the sign laws of the
paper (θ̂ and F_est change as sign(·)|S|) have no first-order part, while linear
adaptation (Slotine-Li's -γ Yᵀ S) and the observer do; switching terms (sign(E) where
E = 0) have no derivative and are held. Quantization
and noise are left out (they do not move poles). A refusal names the radius and the
largest common factor on the law's feedback gains (K_p, K_D, K_d) that passes at that
period.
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
    "Assessment",
    "Linearization",
    "Realizability",
    "assess",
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
    """Φ (2nv, 2nv), Γ (2nv, nv) of the linearized plant under a torque held over T,
    and that torque (the one that keeps ddq on the reference)."""
    data = model.createData()
    tau = pin.rnea(model, data, q, dq, ddq) + damping * dq
    pin.computeABADerivatives(model, data, q, dq, tau)
    applied = tau.copy()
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
    return E[: 2 * nv, : 2 * nv], E[: 2 * nv, 2 * nv :], applied


@dataclass(frozen=True)
class LawJacobians:
    """The law linearized at one state: its torque w and its state derivative dz.

    Attributes:
        w_x, w_v, w_z: ∂w/∂x, ∂w/∂v, ∂w/∂z (measured coordinates, velocity, state).
        z_x, z_v, z_z, z_u: ∂dz/∂x, ∂dz/∂v, ∂dz/∂z, ∂dz/∂u (u: the applied torque,
            which an observer integrates).
    """

    w_x: np.ndarray
    w_v: np.ndarray
    w_z: np.ndarray
    z_x: np.ndarray
    z_v: np.ndarray
    z_z: np.ndarray
    z_u: np.ndarray

    def plus(self, factor: float, slope: LawJacobians) -> LawJacobians:
        """These Jacobians with ``factor`` times the torque part of ``slope`` added."""
        return LawJacobians(
            self.w_x + factor * slope.w_x,
            self.w_v + factor * slope.w_v,
            self.w_z + factor * slope.w_z,
            self.z_x,
            self.z_v,
            self.z_z,
            self.z_u,
        )

    def minus(self, other: LawJacobians) -> LawJacobians:
        return LawJacobians(  # type: ignore[call-arg]  # seven fields, unpacked
            *(getattr(self, f) - getattr(other, f) for f in ("w_x", "w_v", "w_z")),
            self.z_x,
            self.z_v,
            self.z_z,
            self.z_u,
        )


def sampled_loop_matrix(
    Phi, Gamma, law: LawJacobians, gain, period, sensors: Sensors, delay: int, alpha: float
) -> np.ndarray:
    """The one-period map of the linearized sampled loop.

    State: e, de (plant), the law's state z, the last encoder sample, the last
    filtered velocity, the last velocity estimate, the acceleration estimate, and the
    ``delay`` commands not yet applied (oldest first).
    """
    nv, nz = law.w_x.shape[0], law.w_z.shape[1]
    sizes = [("e", nv), ("de", nv), ("z", nz), ("xp", nv), ("vf", nv), ("vl", nv), ("a", nv)]
    sizes += [(f"u{k}", nv) for k in range(delay)]
    idx, start = {}, 0
    for name, size in sizes:
        idx[name] = slice(start, start + size)
        start += size
    n = start
    eye = np.eye(n)
    X = {name: eye[s] for name, s in idx.items()}
    e, de, z = X["e"], X["de"], X["z"]
    T = period
    if sensors.velocity == "measured":
        v = de
    elif sensors.velocity == "difference":
        v = (e - X["xp"]) / T
    else:
        v = X["vf"] + sensors.velocity_alpha(T) * ((e - X["xp"]) / T - X["vf"])
    a = X["a"] + alpha * ((v - X["vl"]) / T - X["a"])
    u = law.w_x @ e + law.w_v @ v + law.w_z @ z - gain[:, None] * a
    applied = X["u0"] if delay else u
    plant = Phi @ np.vstack([e, de]) + Gamma @ applied
    out = np.zeros((n, n))
    out[idx["e"]], out[idx["de"]] = plant[:nv], plant[nv:]
    out[idx["z"]] = z + T * (law.z_x @ e + law.z_v @ v + law.z_z @ z + law.z_u @ applied)
    out[idx["xp"]], out[idx["vf"]], out[idx["vl"]], out[idx["a"]] = e, v, v, a
    for k in range(delay):
        out[idx[f"u{k}"]] = X[f"u{k + 1}"] if k + 1 < delay else u
    return out


def _jacobians(robot, controller: Controller, t, ref, x, dq, z, u) -> LawJacobians:
    """The law's Jacobians at one state by central differences, several perturbations
    per evaluation (one per row of its batch).

    A column whose two step sizes (h and 10 h) disagree is a switching term (sign(E)
    where E = 0): its derivative is not defined there and it is held (zero).
    """
    nv, nz, B = robot.nv, z.shape[0], controller.batch
    groups = (("x", nv), ("v", nv), ("z", nz), ("u", nv))
    cases = [
        (g, j, s, h)
        for g, n in groups
        for j in range(n)
        for h in (_STEP, 10 * _STEP)
        for s in (1.0, -1.0)
    ]
    W = np.zeros((len(cases), nv))
    D = np.zeros((len(cases), nz))
    rows = {g: np.zeros((B, v.shape[0])) for g, v in (("x", x), ("v", dq), ("z", z), ("u", u))}
    Q = rows["x"] if robot.nq == nv else np.zeros((B, robot.nq))
    io = ControlIO.around(Q, rows["x"], rows["v"], rows["z"], np.zeros((B, nv)))
    step = controller.bind(io)  # bound once: every evaluation writes into io.w, io.dz
    slot = controller.torque_slot(io.dz)
    ref = np.asarray(ref, dtype=float)
    for start in range(0, len(cases), B):
        chunk = cases[start : start + B]
        for g, v in (("x", x), ("v", dq), ("z", z), ("u", u)):
            rows[g][:] = v[None]
        for r, (g, j, s, h) in enumerate(chunk):
            rows[g][r, j] += s * h
        if robot.nq != nv:
            Q[:] = [robot.configuration(row) for row in rows["x"]]
        step(t, ref)
        if slot is not None:
            slot += rows["u"]
        W[start : start + len(chunk)] = io.w[: len(chunk)]
        D[start : start + len(chunk)] = io.dz[: len(chunk)]
    out = {}
    for g, n in groups:
        jw, jd = np.zeros((nv, n)), np.zeros((nz, n))
        for j in range(n):
            i = cases.index((g, j, 1.0, _STEP))
            fine_w, fine_d = (W[i] - W[i + 1]) / (2 * _STEP), (D[i] - D[i + 1]) / (2 * _STEP)
            wide_w = (W[i + 2] - W[i + 3]) / (20 * _STEP)
            wide_d = (D[i + 2] - D[i + 3]) / (20 * _STEP)
            smooth_w = np.abs(fine_w - wide_w) <= 1e-3 * (1.0 + np.abs(wide_w))
            smooth_d = np.abs(fine_d - wide_d) <= 1e-3 * (1.0 + np.abs(wide_d))
            jw[:, j] = np.where(smooth_w, fine_w, 0.0)
            jd[:, j] = np.where(smooth_d, fine_d, 0.0)
        out[g] = (jw, jd)
    law = LawJacobians(
        out["x"][0], out["v"][0], out["z"][0], out["x"][1], out["v"][1], out["z"][1], out["u"][1]
    )
    for part in getattr(controller, "switching_parts", ()):
        rows = controller.layout.slices[part]  # type: ignore[assignment]
        for block in (law.z_x, law.z_v, law.z_z, law.z_u):
            block[rows] = 0.0  # type: ignore[call-overload]
    return law


@dataclass(frozen=True)
class Linearization:
    """The sampled loop linearized at its postures, ready for any scale of the gains.

    Attributes:
        postures: Per posture: label (reference time [s], None for an initial
            state), Φ, Γ (plant), the law's :class:`LawJacobians`.
        gain: The acceleration gain K_a (nv,); it scales with ``acceleration_key``.
        period, sensors, delay, alpha: The loop's sampling, pipeline, delay, filter.
        slopes: Per feedback-gain key, per posture, the change of the torque's
            Jacobians per unit of that gain's scale (the torque is affine in its gains).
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
        for k, (label, Phi, Gamma, law) in enumerate(self.postures):
            for key, factor in scales.items():
                if factor != 1.0:
                    law = law.plus(factor - 1.0, self.slopes[key][k])
            A = sampled_loop_matrix(
                Phi, Gamma, law, self.gain * k_a, self.period, self.sensors, self.delay, self.alpha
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
            np.any(law.w_x) or np.any(law.w_v) for *_, law in self.postures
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
            return {keys[0]: largest_scale(lambda s: self.radius(s * margin).radius)}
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
        for q, dq in sorted({(tuple(a), tuple(b)) for a, b in zip(q0, dq0, strict=True)}):
            q, dq = np.array(q), np.array(dq)
            # on a motion through the initial state: the error and S are zero there
            ref0 = np.stack([robot.coordinates(q), dq, np.zeros(nv)])
            postures.append((None, 0.0, ref0, q, dq, np.zeros(nv), z0))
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
        ref = ref.copy()
        ref[1] = away  # the motion through the posture moves with it: S stays zero
        x = robot.coordinates(q)
        Phi, Gamma, tau = _plant_map(robot.model, damping, q, dq, ddq, period)
        law = _jacobians(robot, controller, t, ref, x, away, z, tau)
        postures.append((label, Phi, Gamma, law))
        for key, half in halved.items():
            slopes[key].append(_slope(law, _jacobians(robot, half, t, ref, x, away, z, tau)))
    gain = np.asarray(controller.acceleration_gain, dtype=float)
    return Linearization(
        postures, gain, period, sensors, actuators.delay, alpha, slopes, acceleration_key
    )


def _slope(full: LawJacobians, half: LawJacobians) -> LawJacobians:
    """Per unit of gain scale: 2 (J(1) - J(1/2)) for the torque's Jacobians."""
    d = full.minus(half)
    return LawJacobians(2 * d.w_x, 2 * d.w_v, 2 * d.w_z, d.z_x, d.z_v, d.z_z, d.z_u)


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


@dataclass(frozen=True)
class Assessment:
    """A law's gains judged for a sampled loop.

    Attributes:
        law: Registry name.
        gains: Its feedback gains by scenario key (K_p, K_D or K_d).
        verdict: The radius at the gains as they are.
        gain_margin: The largest common factor on those gains that passes (≥ 1: the
            gains pass with that margin; < 1: they fail; None for a law without
            feedback).
        nearest: Per key, the gains nearest these (log distance) that pass with every
            gain ``margin`` times larger; None when the gains already do.
        margin: The factor ``nearest`` keeps in hand.
    """

    law: str
    gains: dict[str, np.ndarray]
    verdict: Realizability
    gain_margin: float | None
    nearest: dict[str, np.ndarray] | None
    margin: float


def assess(experiment, margin: float = 2.0) -> Assessment:
    """Judge the feedback gains of an experiment's law at its ``control_dt``, with its
    sensors and actuators: radius, gain margin, and the nearest gains that pass with
    ``margin`` in hand (:meth:`Linearization.nearest`)."""
    from .lockstep import feedback_gains

    robot, controller, settings = experiment.robot, experiment.controller, experiment.settings
    period = settings.dt * settings.control_every
    gains = {k: v for k, v in feedback_gains(controller).items() if np.any(v)}
    key_a = "KD" if "KD" in gains and np.any(controller.acceleration_gain) else None
    loop = linearize(
        robot,
        controller,
        experiment.reference,
        period,
        experiment.sensors,
        experiment.actuators,
        settings.acceleration_cutoff,
        settings.duration,
        experiment.q0,
        experiment.dq0,
        experiment.plant.damping,
        {k: experiment.rescaled_controller({k: 0.5}) for k in gains},
        key_a,
    )
    verdict = loop.radius()
    if not loop.feedback:
        return Assessment(experiment.info["controller"], gains, verdict, None, None, margin)
    factor = loop.gain_margin()
    nearest = None
    if factor < margin:
        scales = loop.nearest(margin)
        nearest = {k: gains[k] * scales[k] for k in gains}
    return Assessment(experiment.info["controller"], gains, verdict, factor, nearest, margin)


def assess_defaults(
    robot: str, control_dt: float, overrides=(), laws=None, margin: float = 2.0
) -> list[Assessment]:
    """:func:`assess` for each law's default gains on ``robot`` at ``control_dt`` [s]
    (the ``arsmc`` law with its observer: a sampled loop has no oracle). ``overrides``:
    ``SECTION.KEY=VALUE`` strings (sensors, actuators, the reference, ...)."""
    import warnings

    from .controllers import CONTROLLERS
    from .scenario import apply_overrides, resolve
    from .simulation import build

    results = []
    for law in laws or CONTROLLERS:
        data = {
            "robot": {"source": robot},
            "controller": {"name": law, **({"estimator": "observer"} if law == "arsmc" else {})},
            "simulator": {
                "mode": "sampled",
                "dt": control_dt,
                "control_dt": control_dt,
                "realizability": "warn",
            },
        }
        scenario = resolve(apply_overrides(data, list(overrides)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results.append(assess(build(scenario), margin))
    return results
