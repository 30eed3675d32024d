"""The vendor corpus: every named arm, as shipped, under every law's defaults.

:func:`check_arm` loads an arm and runs :data:`RUNS` (5 s of the default reference each:
the proposed law and Slotine-Li in continuous time, the proposed law sampled at 1 kHz
(with the momentum observer, since a digital controller has no oracle; where the
sampled loop cannot run the default gains, simulate scales them down and says so),
computed torque and PD plus gravity) and measures, per joint, the largest tracking
error over the second half against that joint's reference amplitude. Every law passes
when every joint stays within :data:`TOLERANCE` of its amplitude: the model-based
baselines too, whose default gains hold what their model leaves (the default model
error, the friction it under-estimates) within a quarter of it
(:mod:`arsmc.control.gains`). :func:`robots_table` writes the table of
docs/robots.md (``arsmc robots --table docs/robots.md``); the tests check the same rows.

Every arm runs with the defaults a user gets, with one exception, said in the table:
the paper's gains on the Kelly arm cannot be realized by a 1 kHz loop (its K_D is 800
times its inertia, docs/decisions.md §4), so its sampled row uses the gains derived for
any other arm (``controller.basis = "base"``).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.errors import ArsmcError
from ..model.catalog import known_robots
from ..model.robot import load_robot
from ..signals.paper import is_paper_arm

__all__ = [
    "RUNS",
    "TOLERANCE",
    "ArmCheck",
    "RunCheck",
    "check_arm",
    "corpus_scenario",
    "robots_table",
]

TOLERANCE = 0.1
"""Largest tracking error over the second half, as a fraction of the joint's amplitude."""

DURATION = 5.0
"""Length of each run [s]."""

RUNS: tuple[tuple[str, str, str, bool], ...] = (
    ("arsmc", "arsmc", "continuous", True),
    ("slotine-li", "slotine-li", "continuous", True),
    ("arsmc sampled 1 kHz", "arsmc", "sampled", True),
    ("computed-torque", "computed-torque", "continuous", True),
    ("pd-gravity", "pd-gravity", "continuous", True),
)
"""(label, law, mode, must track) of each run."""


@dataclass
class RunCheck:
    """One run of :func:`check_arm`.

    Attributes:
        label: Column label. status: ``"ok"``, ``"diverged"`` or ``"error"``.
        worst: Largest error over the second half / amplitude, over joints [-].
        joint: The joint where it occurs. dt: The step used [s]. seconds: Wall time [s].
        tracks: Finished within :data:`TOLERANCE` (or finished, for a run not held to it).
        message: Why it failed, if it did.
    """

    label: str
    status: str
    worst: float = float("nan")
    joint: str = ""
    dt: float = float("nan")
    seconds: float = 0.0
    tracks: bool = False
    message: str = ""


@dataclass
class ArmCheck:
    """An arm of the corpus and its runs."""

    name: str
    origin: str
    joints: int
    locked: tuple[str, ...]
    problems: tuple[str, ...]
    runs: list[RunCheck] = field(default_factory=list)


def corpus_scenario(
    name: str,
    law: str,
    mode: str,
    duration: float = DURATION,
    robot: dict[str, Any] | None = None,
) -> dict:
    """The scenario of one corpus run: the arm's defaults, ``law`` in ``mode``, 5 s.

    The Kelly arm, whose defaults are the paper's case (a), gets the default reference
    and plant of any arm (a sinusoid fitted inside its limits, no disturbance, the
    URDF's friction); it keeps the paper's gains except in sampled mode (module
    docstring), where it takes those derived for any arm.

    Args:
        name: The arm's name (``arsmc robots``), or a label when ``robot`` is given.
        law: ``controller.name``.
        mode: ``simulator.mode``: ``continuous`` or ``sampled`` (at 1 kHz).
        duration: Length of the run [s].
        robot: The ``[robot]`` table (e.g. a vendor file's ``source`` and
            ``xacro_args``); None: ``{"source": name}``.
    """
    scenario: dict[str, Any] = {
        "robot": dict(robot) if robot is not None else {"source": name},
        "controller": {"name": law},
        "simulator": {"duration": duration, "mode": mode},
    }
    if mode == "sampled":
        scenario["simulator"]["control_dt"] = 1e-3
        if law == "arsmc":  # a digital controller has no oracle: its estimate is observed
            scenario["controller"]["estimator"] = "observer"
    if is_paper_arm(name):
        scenario["reference"] = {"kind": "sinusoid"}
        scenario["plant"] = {"disturbance": "none", "coulomb": 0.0}
        if mode == "sampled":
            scenario["controller"].update(_generic_sliding(name))
    return scenario


def _generic_sliding(name: str) -> dict[str, Any]:
    """The sliding-law gains of any arm on ``name``, in the URDF's base parameters."""
    from ..control.adaptive import nominal_factors
    from ..control.gains import adaptation_rates, sliding_gains
    from ..model.parameters import base_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(name)
    basis = base_parameters(robot)
    theta0 = basis.values * nominal_factors(basis, 1.2)
    gains = {k: np.asarray(v, dtype=float).tolist() for k, v in sliding_gains(robot).items()}
    return {
        **gains,
        "basis": "base",
        "theta0": theta0.tolist(),
        "gamma": adaptation_rates(theta0).tolist(),
    }


def check_arm(
    name: str,
    duration: float = DURATION,
    runs: tuple[tuple[str, str, str, bool], ...] = RUNS,
    robot_table: dict[str, Any] | None = None,
) -> ArmCheck:
    """Load the arm ``name`` and make its runs (see the module docstring).

    Args:
        name: The arm's name (``arsmc robots``), or a label when ``robot_table`` is given.
        duration: Length of each run [s].
        runs: (label, law, mode, must track) of each run.
        robot_table: The ``[robot]`` table of a file that does not load by name (its
            ``source``, ``xacro_args``, ...); None: the arm ``name``.
    """
    from ..run.sections import RobotConfig
    from ..run.simulation import simulate

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if robot_table is None:
            robot = load_robot(name)
            origin = known_robots()[name].origin
        else:
            robot = RobotConfig.from_table(dict(robot_table), None, None).load()
            origin = str(robot_table.get("source", ""))
    check = ArmCheck(
        name,
        origin,
        robot.nv,
        robot.locked_joints,
        tuple(str(w.message) for w in caught),
    )
    for label, law, mode, must_track in runs:
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = simulate(
                    corpus_scenario(name, law, mode, duration, robot_table),
                    raise_on_divergence=False,
                )
        except ArsmcError as exc:
            check.runs.append(RunCheck(label, "error", message=str(exc)))
            continue
        seconds = time.perf_counter() - start
        half = result.t >= result.t[-1] / 2
        amplitude = np.maximum(np.ptp(result.q_d, axis=0) / 2, 1e-12)
        relative = np.abs(result.error[half]).max(axis=0) / amplitude
        worst = int(np.nanargmax(relative)) if np.isfinite(relative).any() else 0
        run = RunCheck(
            label,
            result.status,
            float(np.max(relative)),
            robot.joint_names[worst],
            float(result.scenario["simulator"]["dt"]),
            seconds,
            message=result.message,
        )
        finished = result.status == "ok" and bool(np.all(np.isfinite(relative)))
        run.tracks = finished and (run.worst <= TOLERANCE or not must_track)
        check.runs.append(run)
    return check


def _cell(run: RunCheck) -> str:
    if run.status == "error":
        return "error"
    if run.status != "ok":
        return f"**{run.message or 'diverged'}**"
    text = f"{run.worst:.3f}"
    if run.dt != 1e-3:
        text += f" (dt {run.dt:g} s)"
    return text if run.tracks else f"**{text}**"


def robots_table(names: list[str] | None = None, duration: float = DURATION) -> str:
    """The Markdown of docs/robots.md: every named arm and its corpus runs."""
    names = list(known_robots()) if names is None else names
    checks = [check_arm(name, duration) for name in names]
    labels = [label for label, *_ in RUNS]
    lines = [
        "# Robots",
        "",
        "Every arm that arsmc loads by name, as its vendor ships it, under each law's "
        "defaults: the largest tracking error over the second half of a "
        f"{duration:g} s run of the default reference, as a fraction of that joint's "
        f"reference amplitude (worst joint; every law must stay within {TOLERANCE:g}; a "
        "cell in bold fails). The step "
        "is 1 ms unless the arm needs a smaller one (chosen by `arsmc simulate`). "
        "pybullet's and airo-models' arms are listed when those packages are installed.",
        "",
        "Regenerate with `arsmc robots --table docs/robots.md` (a few minutes).",
        "",
        "| arm | source | joints | locked | " + " | ".join(labels) + " |",
        "|---|---|---|---|" + "---|" * len(labels),
    ]
    for check in checks:
        locked = ", ".join(check.locked) if check.locked else "-"
        cells = " | ".join(_cell(run) for run in check.runs)
        lines.append(f"| {check.name} | {check.origin} | {check.joints} | {locked} | {cells} |")
    lines += ["", "What loading said about each file (repairs, locked joints, notes):", ""]
    for check in checks:
        if check.problems:
            lines.append(f"- **{check.name}**:")
            lines += [f"  - {p.split(': ', 1)[-1]}" for p in check.problems]
    lines += [
        "",
        "The Kelly arm's sampled row uses the gains derived for any arm: the paper's K_D "
        "cannot be realized by a 1 kHz loop (docs/decisions.md §4).",
        "",
        "What arsmc does to each kind of file a user brings (kinematic-only URDFs, xacro "
        "sources, missing meshes), and vendor files tried as their repositories ship them "
        "(ABB, FANUC, Motoman, Franka, Kinova, Trossen, UFactory): "
        "[robot_files.md](robot_files.md).",
        "",
    ]
    return "\n".join(lines)
