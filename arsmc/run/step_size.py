"""The integration step an arm and a law need, chosen for the user unless they set one.

Fixed-step RK4 is stable on a real eigenvalue -λ only for dt < 2.79 / λ. Two things
make a closed loop that fast: a sliding law whose gain K_p on S is large against the
inertia it acts on (:func:`velocity_rate`), and the plant's own viscous friction on a
light link (a 1e-4 kg m² wrist with 2 N m s/rad of URDF damping decays at 2e4 1/s,
:func:`friction_rate`). The compared method with the paper's Γ also needs 1e-4 s
(docs/decisions.md §12). Unless ``simulator.dt`` is set (in the file or with
``--set``), :func:`choose_step` takes the smallest of the scenario's step,
:data:`arsmc.signals.paper.STIFF_STEPS` for the law, and 1.4 / λ, rounded down to 1, 2
or 5 times a power
of ten (1.4 / λ for a law's rate, 2 / λ for the plant's friction) that divides the
output (and controller) period, so the samples stay where
they would have been. Both ``arsmc simulate`` and ``arsmc compare`` use it and say
what they chose.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..signals.paper import STIFF_STEPS

if TYPE_CHECKING:
    from .experiment import Experiment

__all__ = ["choose_step", "friction_rate", "ladder", "velocity_rate"]

RK4_MARGIN = 1.4
"""dt <= this / λ for a law's feedback: half of RK4's real-axis stability limit 2.79 / λ."""

FRICTION_MARGIN = 2.0
"""dt <= this / λ for the plant's viscous decay, an exact real eigenvalue: RK4 still damps
it by a factor 3 per step, and the decay itself is far faster than anything tracked."""


_BASELINE_RATES = {"pd-gravity": "M⁻¹ K_d", "computed-torque": "f K_d"}
"""What :func:`velocity_rate` measures for the model-based laws, for the step's note."""


def _postures(experiment, samples: int) -> list[np.ndarray]:
    robot = experiment.robot
    duration = experiment.settings.duration
    return [experiment.q0[0]] + [
        robot.configuration(experiment.reference.sample(t)[0])
        for t in np.linspace(0.0, duration, samples)
    ]


def velocity_rate(experiment: Experiment, samples: int = 16) -> float | None:
    """Fastest rate of a law's velocity feedback [1/s].

    A sliding law: max |eig((M + K_a)⁻¹ K)| with K the gain on S (``Kp``), K_a the
    acceleration feedback (K_D of the proposed law, zero otherwise), M the true inertia at
    q(0) and along the reference. PD plus gravity: max |eig(M⁻¹ K_d)|. Computed torque:
    f max K_d, its model's inertia f M acting on K_d (both bound the error dynamics'
    eigenvalues, critically damped or not). None for other laws.
    """
    from ..control import AdaptiveSliding
    from ..control.model_based import ComputedTorqueController, PdGravityController

    controller = experiment.controller
    if isinstance(controller, ComputedTorqueController):
        return controller.config.model_error * float(np.max(controller.Kd))
    if isinstance(controller, PdGravityController):
        return max(
            float(np.abs(np.linalg.eigvals(np.linalg.solve(M, np.diag(controller.Kd)))).max())
            for M in (experiment.robot.mass_matrix(q) for q in _postures(experiment, samples))
        )
    if not isinstance(controller, AdaptiveSliding):
        return None
    gain = getattr(controller, "Kp", getattr(controller, "K", None))
    if gain is None:
        return None
    armature = np.diag(np.asarray(controller.acceleration_gain, dtype=float))
    rate = 0.0
    for q in _postures(experiment, samples):
        M = experiment.robot.mass_matrix(q) + armature
        eig = np.linalg.eigvals(np.linalg.solve(M, np.diag(gain)))
        rate = max(rate, float(np.abs(eig).max()))
    return rate


def friction_rate(experiment: Experiment, samples: int = 16) -> float:
    """Fastest decay of the plant's viscous friction, max |eig(M⁻¹ diag(b))| [1/s]."""
    damping = np.asarray(experiment.plant.damping, dtype=float)
    if not np.any(damping):
        return 0.0
    rate = 0.0
    for q in _postures(experiment, samples):
        eig = np.linalg.eigvals(np.linalg.solve(experiment.robot.mass_matrix(q), np.diag(damping)))
        rate = max(rate, float(np.abs(eig).max()))
    return rate


def ladder(bound: float, *periods: float) -> float:
    """The largest 1-2-5 step not above ``bound`` that divides every period [s]."""
    exponent = int(np.floor(np.log10(bound)))
    for power in range(exponent, exponent - 6, -1):
        for mantissa in (5.0, 2.0, 1.0):
            dt = mantissa * 10.0**power
            ratios = [p / dt for p in periods]
            if dt <= bound * (1 + 1e-9) and all(abs(r - round(r)) < 1e-6 for r in ratios):
                return dt
    return bound


def choose_step(experiment: Experiment, user_set_dt: bool) -> tuple[dict[str, Any], str]:
    """The simulator section to run with, and a note if its step was made smaller.

    Args:
        experiment: The built run (:func:`arsmc.run.simulation.build`).
        user_set_dt: The user gave ``simulator.dt``: it is kept as given.

    Returns:
        (simulator section, note); the note is empty when nothing changed.
    """
    controller = experiment.controller.name
    simulator = dict(experiment.scenario["simulator"])
    if user_set_dt:
        return simulator, ""
    base = float(simulator.get("dt", 1e-3))
    sampled = simulator.get("mode", "continuous") == "sampled"
    output = float(simulator.get("output_dt") or (max(base, 1e-3)))
    periods = [output]
    if sampled and simulator.get("control_dt"):
        periods.append(float(simulator["control_dt"]))
    reasons, bound = [], base
    if controller in STIFF_STEPS and STIFF_STEPS[controller] < bound:
        bound = STIFF_STEPS[controller]
        reasons.append("stiff with its Γ, docs/decisions.md §12")
    rate = None if sampled else velocity_rate(experiment)
    if rate and RK4_MARGIN / rate < bound:
        bound = RK4_MARGIN / rate
        law = _BASELINE_RATES.get(controller, "(M + K_D)⁻¹ K_p")
        reasons.append(f"max |eig({law})| = {rate:.0f} 1/s")
    friction = friction_rate(experiment)
    if friction and FRICTION_MARGIN / friction < bound:
        bound = FRICTION_MARGIN / friction
        reasons.append(f"the URDF damping of a light link decays at {friction:.0f} 1/s")
    if bound >= base:
        return simulator, ""
    dt = ladder(bound, *periods)
    simulator["dt"] = dt
    simulator["output_dt"] = output
    note = (
        f"{controller}: dt = {dt:g} s instead of {base:g} s ({'; '.join(reasons)}: RK4 "
        f"needs a smaller step; set simulator.dt to choose), samples every {output:g} s"
    )
    return simulator, note
