"""Gains: validated per-joint diagonals, and the defaults derived from an arm.

Every gain is the diagonal of a diagonal matrix, one value per joint (or per parameter
for γ). Validation names the key (``controller.Kp``) and says what was expected.

γ is diagonal in the coordinates of θ̂, so the law depends on that basis (decisions §10).
For the paper's arm θ̂ is the paper's θ = [θ1, θ2, θ3, b1, b2, θ4, θ5] (``basis =
"paper"``), with θ̂(0) and γ as published. For any other arm the default basis
(``basis = "auto"`` → ``"base"``) is the QR base set of the URDF's inertial
parameters plus one viscous term per joint (and a Coulomb term where the URDF gives
friction); ``arsmc.base_parameters(robot).names`` lists the coordinates γ is given in.

Defaults. For the paper's arm they are the paper's (§5, :mod:`arsmc.paper`); each law's
configuration (``defaults(robot)``) chooses. For any other arm they are scaled by its
inertia at the home posture, m_j = M(q_home)_jj (floored at 1e-3 max_j m_j so that
light wrist joints still get a usable gain):

    Λ_j = 5 1/s, β_j = 6 1/s² (e converges like (s + 2)(s + 3) once S = 0),
    K_D,j = 0.3 μ with μ the smallest eigenvalue of M(q_home) (so |eig(M⁻¹K_D)| stays
        near 0.3 and a sampled 1 kHz loop can realize the K_D dS term, decisions §4),
    K_p,j = 50 (m_j + K_D,j) (S decays at about 50 1/s),
    Γ_j = 5000 m_j (the paper's Γ is about 6000 times its arm's inertia),
    γ_i = 0.02 max(|θ̂_i(0)|, 1e-3 max_k |θ̂_k(0)|): each parameter adapts at a rate in
        proportion to its own size. A uniform γ = 1 lets the light wrist links'
        estimates run away (kinova diverges in 0.8 s); with 0.5 |θ̂(0)| kinova drifts
        off after 4 s (the published θ̂ law does not identify, decisions §11); 0.02 gave
        max|e| over the second half of 10 s of 0.006 (panda), 0.002 (ur5), 0.02
        (kinova) rad. λ_min = 1,
    computed torque: ω_n = 10 rad/s, critically damped (K_p = 100, K_d = 20 per joint),
    PD + gravity: K_p,j = ω_n² m_j, K_d,j = 2 ω_n m_j with ω_n = 15 rad/s.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = [
    "adaptation_rates",
    "computed_torque_gains",
    "diagonal",
    "pd_gravity_gains",
    "positive_scalar",
    "sliding_gains",
]


def diagonal(key: str, value, size: int, *, allow_zero: bool = False) -> np.ndarray:
    """A validated diagonal: ``size`` finite values, positive (or non-negative).

    A scalar is repeated on every joint.

    Raises:
        ConfigError: Wrong size, not finite, or not positive definite.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(key, f"expected numbers, got {value!r}") from None
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise ConfigError(key, f"expected {size} values, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(key, f"values must be finite, got {array.tolist()}")
    bad = array < 0 if allow_zero else array <= 0
    if np.any(bad):
        kind = "non-negative" if allow_zero else "positive (the matrix must be positive definite)"
        raise ConfigError(key, f"values must be {kind}, got {array.tolist()}")
    return array


def positive_scalar(key: str, value) -> float:
    """A validated positive finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(key, f"expected a number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise ConfigError(key, f"must be positive and finite, got {value!r}")
    return number


def _home_inertia(robot) -> np.ndarray:
    m = np.diag(robot.mass_matrix(robot.neutral())).copy()
    return np.maximum(m, 1e-3 * m.max())


def sliding_gains(robot) -> dict[str, float | np.ndarray]:
    """Λ, β, K_p, K_D and Γ of a sliding law on an arm (see the module docstring)."""
    m = _home_inertia(robot)
    nv = robot.nv
    KD = np.full(nv, 0.3 * np.linalg.eigvalsh(robot.mass_matrix(robot.neutral()))[0])
    return {
        "Lambda": 5.0,
        "beta": 6.0,
        "Kp": 50.0 * (m + KD),
        "KD": KD,
        "Gamma": 5000.0 * m,
    }


def adaptation_rates(theta0) -> np.ndarray:
    """γ from θ̂(0), (p,) or (B, p): 0.02 max(|θ̂_i(0)|, 1e-3 max_k |θ̂_k(0)|)."""
    theta = np.abs(np.atleast_2d(np.asarray(theta0, dtype=float))).max(axis=0)
    floor = 1e-3 * theta.max() if theta.size else 0.0
    return 0.02 * np.maximum(theta, floor)


def computed_torque_gains(robot) -> dict[str, float]:
    """K_p = 100 1/s², K_d = 20 1/s on every joint: ω_n = 10 rad/s, critically damped."""
    return {"Kp": 100.0, "Kd": 20.0}


def pd_gravity_gains(robot) -> dict[str, np.ndarray]:
    """K_p,j = ω_n² m_j, K_d,j = 2 ω_n m_j with ω_n = 15 rad/s."""
    m = _home_inertia(robot)
    return {"Kp": 225.0 * m, "Kd": 30.0 * m}
