"""Gains: validated per-joint diagonals, and the defaults derived from an arm.

Every gain is the diagonal of a diagonal matrix, one value per joint (or per parameter
for γ). Validation names the key (``controller.Kp``) and says what was expected.

γ is diagonal in the coordinates of θ̂, so the law depends on that basis (decisions §10).
For the paper's arm θ̂ is the paper's θ = [θ1, θ2, θ3, b1, b2, θ4, θ5] (``basis =
"paper"``), with θ̂(0) and γ as published. For any other arm the default basis
(``basis = "auto"`` → ``"base"``) is the QR base set of the URDF's inertial
parameters plus one viscous term per joint (and a Coulomb term where the URDF gives
friction); ``arsmc.base_parameters(robot).names`` lists the coordinates γ is given in.

Defaults. For the paper's arm they are the paper's (§5, :mod:`arsmc.signals.paper`); each law's
configuration (``defaults(robot)``) chooses. For any other arm they are derived from
its model over the postures its default reference visits (the reference's range, not
only home; :func:`reference_postures`, :func:`joint_inertia`, :func:`smallest_inertia`)
and from the URDF's damping and friction (:func:`friction_gain`, :func:`coulomb_gain`),
with m_j the largest M(q)_jj over those postures, each joint's own
(:data:`INERTIA_FLOOR`):

- Λ_j = 20 1/s, β_j = 100 1/s²: once S = 0, e'' + Λ e' + β e = 0 is critically damped
  at ω_n = 10 rad/s, the error dynamics of the computed-torque default. S reaches
  e through s / (s² + Λ s + β): at the reference's 1 rad/s that is 1/100, against
  1/7 with Λ = 5, β = 6 (roots 2 and 3), which left the light, damped wrists of
  the z1, the xarm6 with gripper and TALOS's arm 30-40 % of the amplitude off,
- K_D,j = 0.3 μ with μ the smallest eigenvalue of M(q) over those postures (so
  |eig(M⁻¹K_D)| stays below 0.3 and a sampled 1 kHz loop can realize the K_D dS
  term, decisions §4),
- K_p,j = 50 (m_j + K_D,j) + b_j, b_j the URDF's damping of joint j: S decays at about
  50 1/s, and the gain on S dominates any error of the viscous estimate up to
  100 % of b_j (an estimate above b_j is negative damping, which on a 1e-4 kg m²
  wrist with b = 2 N m s/rad is far faster than 50 (m_j + K_D,j)); and at least
  :func:`coulomb_gain`, so that the joint turns against its Coulomb friction where
  the reference reverses,
- Γ_j = 5000 m_j (the paper's Γ is about 6000 times its arm's inertia),
- γ_i = 0.02 max(|θ̂_i(0)|, 1e-3 max_k |θ̂_k(0)|): each parameter adapts at a rate in
  proportion to its own size. A uniform γ = 1 lets the light wrist links'
  estimates run away (kinova diverges in 0.8 s); with 0.5 |θ̂(0)| kinova drifts
  off after 4 s (the published θ̂ law does not identify, decisions §11). λ_min = 1,
- computed torque: critically damped, ω_n at least 10 rad/s and high enough that what
  its model leaves stays within :data:`TRACKING_SHARE` (:func:`computed_torque_gains`),
- PD + gravity: K_p,j at least ω_n² m_j with ω_n = 15 rad/s and high enough that what
  it does not model stays within :data:`TRACKING_SHARE`, critically damped on m_j
  (:func:`pd_gravity_gains`). Neither has integral action; gains below these are run
  with a warning saying so (:func:`arsmc.control.model_based.structure_note`).

Model error. The nominal θ̂(0) (``theta0_scale``) and the baselines' model
(``model_error``) over-estimate the inertias by their factor f but never the friction:
its estimate is the URDF's times min(f, 1/f) (:func:`estimate_factors`). An
over-estimated viscous friction is negative damping: with 1.2 on everything, computed
torque diverged on pybullet's kuka_iiwa at t = 0.11 s (its 0.5 N m s/rad on a
1e-3 kg m² wrist), and every law left the xArm wrists far off or diverged.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.config import vector
from ..core.errors import ConfigError

if TYPE_CHECKING:
    from ..core.arrays import ArrayLike, FloatArray
    from ..model.robot import Robot

__all__ = [
    "COMPUTED_TORQUE_OMEGA",
    "INERTIA_FLOOR",
    "MODEL_ERROR",
    "PD_OMEGA",
    "REFERENCE_OMEGA",
    "TRACKING_SHARE",
    "adaptation_rates",
    "computed_torque_gains",
    "coulomb_gain",
    "diagonal",
    "estimate_factors",
    "friction_gain",
    "joint_inertia",
    "model_error_torque",
    "pd_gravity_gains",
    "positive_scalar",
    "reference_postures",
    "sliding_gains",
    "smallest_inertia",
]


INERTIA_FLOOR = 1e-9
"""Floor of m_j relative to the arm's largest, against a joint that moves (nearly) no
mass [-]. The gains follow each joint's own inertia: a floor at 1e-3 of the largest gave
the IRB 2400's inferred wrist (7.6e-5 kg m², 41 kg m² at the shoulder) a K_p 27 times its
inertia per millisecond, which no 1 kHz loop runs, and PD plus gravity a K_d that RK4
needs 0.1 ms for."""


MODEL_ERROR = 1.2
"""The baselines' default ``model_error`` and the nominal θ̂(0)'s ``theta0_scale`` [-]."""

TRACKING_SHARE = 0.025
"""Error the default gains allow for what a law's model leaves, as a fraction of the
joint's amplitude [-]: a quarter of the corpus's tolerance of 0.1, because the friction
part of it changes sign where the joint reverses, and the error swings from one side to
the other with some overshoot (computed torque, designed for 0.05 on a 2e-3 kg m² wrist
with 0.2 N m of Coulomb friction, peaked at 0.10 in the reversal)."""

COMPUTED_TORQUE_OMEGA = 10.0
"""Smallest ω_n of computed torque's default error dynamics [rad/s]."""

PD_OMEGA = 15.0
"""Smallest ω_n of PD plus gravity's default gains on each joint's inertia [rad/s]."""

REFERENCE_OMEGA = 1.0
"""ω of the default sinusoid [rad/s] (decisions §1)."""


def diagonal(key: str, value: ArrayLike, size: int, *, allow_zero: bool = False) -> np.ndarray:
    """A validated diagonal, one value per parameter: ``size`` finite values, positive
    (or non-negative); a scalar is repeated.

    Raises:
        ConfigError: Wrong size, not finite, or not positive (non-negative).
    """
    return vector(key, value, size, "non-negative" if allow_zero else "positive", "parameter")


def positive_scalar(key: str, value: Any) -> float:
    """A validated positive finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(key, f"expected a number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise ConfigError(key, f"must be positive and finite, got {value!r}")
    return number


def reference_postures(robot: Robot, samples: int = 16) -> list[np.ndarray]:
    """Configurations the default reference visits: each joint at its fitted offset,
    the amplitude swept with the joints in and out of phase (:mod:`arsmc.signals.joint_ranges`)."""
    from ..signals.joint_ranges import fit_sinusoid

    amplitude, offset, _ = fit_sinusoid(robot)
    phases = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    signs = np.where(np.arange(robot.nv) % 2 == 0, 1.0, -1.0)
    postures = [robot.configuration(offset + amplitude * np.sin(p)) for p in phases]
    postures += [robot.configuration(offset + signs * amplitude * np.sin(p)) for p in phases]
    return postures


def joint_inertia(robot: Robot, postures: Sequence[FloatArray] | None = None) -> np.ndarray:
    """m_j: the largest M(q)_jj over the postures (the default reference's if None),
    floored at :data:`INERTIA_FLOOR` max_j m_j [kg m² or kg]."""
    postures = reference_postures(robot) if postures is None else postures
    diagonals = np.array([np.diag(robot.mass_matrix(q)) for q in postures])
    m = diagonals.max(axis=0)
    return np.maximum(m, INERTIA_FLOOR * m.max())


def smallest_inertia(robot: Robot, postures: Sequence[FloatArray] | None = None) -> float:
    """μ: the smallest eigenvalue of M(q) over the postures [kg m²]."""
    postures = reference_postures(robot) if postures is None else postures
    return min(float(np.linalg.eigvalsh(robot.mass_matrix(q))[0]) for q in postures)


def friction_gain(robot: Robot) -> np.ndarray:
    """The part of K_p that dominates the viscous estimate's error: b_j [N m s/rad]."""
    return np.asarray(robot.damping, dtype=float).copy()


def coulomb_gain(robot: Robot, Lambda: float = 20.0) -> np.ndarray:
    """The K_p on S that turns a joint against its Coulomb friction: F_c,j / (Λ ε A_j)
    [N m s/rad], ε = :data:`TRACKING_SHARE`, A_j the default reference's amplitude.

    Where the reference reverses, the Coulomb torque flips by 2 F_c before the joint
    does, while the compensation (F_est, or θ̂'s Coulomb term) still pushes the old way:
    the joint sticks until K_p S outgrows it, and the error meanwhile grows as S / Λ.
    With K_p = 50 m_j, a 2e-3 kg m² wrist with the FR3's 0.2 N m of Coulomb friction
    lagged 0.07 rad at the reversal, 0.23 of its 0.3 rad amplitude; this gain keeps it
    near 0.015 rad.
    """
    return np.asarray(robot.coulomb, dtype=float) / (Lambda * TRACKING_SHARE * _amplitude(robot))


def estimate_factors(factor: float) -> tuple[float, float]:
    """(inertia factor, friction factor) of a model error ``factor``: (f, min(f, 1/f))."""
    return factor, min(factor, 1.0 / factor)


def sliding_gains(robot: Robot) -> dict[str, float | np.ndarray]:
    """Λ, β, K_p, K_D and Γ of a sliding law on an arm (see the module docstring)."""
    postures = reference_postures(robot)
    m = joint_inertia(robot, postures)
    nv = robot.nv
    KD = np.full(nv, 0.3 * smallest_inertia(robot, postures))
    Lambda = 20.0
    return {
        "Lambda": Lambda,
        "beta": 100.0,
        "Kp": np.maximum(50.0 * (m + KD) + friction_gain(robot), coulomb_gain(robot, Lambda)),
        "KD": KD,
        "Gamma": 5000.0 * m,
    }


def adaptation_rates(theta0: ArrayLike) -> np.ndarray:
    """γ from θ̂(0), (p,) or (B, p): 0.02 max(|θ̂_i(0)|, 1e-3 max_k |θ̂_k(0)|)."""
    theta = np.abs(np.atleast_2d(np.asarray(theta0, dtype=float))).max(axis=0)
    floor = 1e-3 * theta.max() if theta.size else 0.0
    return 0.02 * np.maximum(theta, floor)


def model_error_torque(
    robot: Robot,
    postures: Sequence[FloatArray] | None = None,
    factor: float = MODEL_ERROR,
    feedforward: bool = True,
    velocity: ArrayLike | None = None,
    acceleration: ArrayLike | None = None,
    coulomb: ArrayLike | None = None,
    external: ArrayLike | None = None,
) -> np.ndarray:
    """What a fixed model with model error ``factor`` leaves uncompensated, per posture
    and joint, on a reference [N m or N].

    The model's inertias are the URDF's × f, its friction × min(f, 1/f)
    (:func:`estimate_factors`): (f - 1) |g(q)| + (f - 1) |M(q)| a + (1 - min(f, 1/f))
    (F_c + b v), each term at its worst sign, with v and a the reference's largest speed
    and acceleration per joint. Without ``feedforward`` (a law that compensates gravity
    alone) the whole |M(q)| a and F_c + b v are left. Where the plant's Coulomb friction
    is not the URDF's, the part left is |F_c,plant - min(f, 1/f) F_c,URDF|; a torque
    no model knows (a disturbance) is left whole.

    Args:
        robot: The arm (its URDF friction).
        postures: Configurations along the reference; None: the default reference's.
        factor: The model error f [-].
        feedforward: The law feeds the model's inertia and friction forward.
        velocity: v per joint [rad/s or m/s]; None: the default sinusoid's, A ω.
        acceleration: a per joint [rad/s² or m/s²]; None: the default sinusoid's, A ω².
        coulomb: The plant's Coulomb friction per joint [N m or N]; None: the URDF's.
        external: Peak torque per joint that no model has, e.g. a disturbance [N m or N].

    Returns:
        (postures, nv) torques.
    """
    postures = reference_postures(robot) if postures is None else postures
    amplitude = _amplitude(robot)
    speed = amplitude * REFERENCE_OMEGA if velocity is None else np.abs(velocity)
    peak = amplitude * REFERENCE_OMEGA**2 if acceleration is None else np.abs(acceleration)
    inertia, friction = estimate_factors(factor)
    urdf = np.asarray(robot.coulomb, dtype=float)
    plant = urdf if coulomb is None else np.asarray(coulomb, dtype=float)
    kept = friction if feedforward else 0.0
    missing = np.abs(plant - kept * urdf) + (1.0 - kept) * np.asarray(robot.damping) * speed
    if external is not None:
        missing = missing + np.abs(np.asarray(external, dtype=float))
    share = inertia - 1.0 if feedforward else 1.0
    rows = []
    for q in postures:
        M = robot.mass_matrix(q)
        gravity = (inertia - 1.0) * np.abs(robot.gravity(q))
        rows.append(gravity + share * np.abs(M) @ peak + missing)
    return np.array(rows)


def _amplitude(robot: Robot) -> np.ndarray:
    from ..signals.joint_ranges import fit_sinusoid

    return np.maximum(fit_sinusoid(robot)[0], 1e-9)


def computed_torque_gains(robot: Robot) -> dict[str, np.ndarray]:
    """K_p,j = max(ω_n², a_j / (f ε A_j)), K_d,j = 2 √K_p,j: critically damped, ω_n =
    10 rad/s at least.

    Computed torque has no integral action: what its model leaves, a = M⁻¹ Δτ
    (:func:`model_error_torque` through the true inverse inertia, worst posture), stays
    as a steady error a_j / (f K_p,j) (its feedback is scaled by the model's f). K_p is
    raised on the joints where that error would exceed ε = :data:`TRACKING_SHARE` of the
    amplitude A_j: on the FR3's and the WX250s' light last joints the Coulomb friction the
    model under-estimates (0.17 of 0.1-0.2 N m) alone left 1.0-1.1 amplitudes with
    ω_n = 10 rad/s.
    """
    postures = reference_postures(robot)
    torque = model_error_torque(robot, postures)
    acceleration = np.max(
        [
            np.abs(np.linalg.inv(robot.mass_matrix(q))) @ t
            for q, t in zip(postures, torque, strict=True)
        ],
        axis=0,
    )
    Kp = np.maximum(
        COMPUTED_TORQUE_OMEGA**2,
        acceleration / (MODEL_ERROR * TRACKING_SHARE * _amplitude(robot)),
    )
    return {"Kp": Kp, "Kd": 2.0 * np.sqrt(Kp)}


def pd_gravity_gains(robot: Robot) -> dict[str, np.ndarray]:
    """K_p,j = max(ω_n² m_j, τ_j / (ε A_j)), K_d,j = 2 √(K_p,j m_j): ω_n = 15 rad/s
    at least, critically damped on the joint's own inertia m_j.

    PD plus gravity has neither integral action nor a model of inertia or friction: the
    torque it does not feed forward, τ_j (:func:`model_error_torque` without the
    inertial model, worst posture), is met by K_p e alone, a steady error τ_j / K_p,j.
    K_p is raised where that would exceed ε = :data:`TRACKING_SHARE` of the amplitude
    A_j (the FR3's 0.2 N m of Coulomb friction on a 2e-3 kg m² wrist left 0.85
    amplitudes with ω_n = 15 rad/s).
    """
    postures = reference_postures(robot)
    m = joint_inertia(robot, postures)
    torque = model_error_torque(robot, postures, feedforward=False).max(axis=0)
    Kp = np.maximum(PD_OMEGA**2 * m, torque / (TRACKING_SHARE * _amplitude(robot)))
    return {"Kp": Kp, "Kd": 2.0 * np.sqrt(Kp * m)}
