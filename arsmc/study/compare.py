"""Several controllers (or scenarios) on the same task, run and tabulated.

:func:`plan_comparison` turns scenario files and controller names into the runs to
make, checking every one of them before anything runs (a bad key fails at once, not
after minutes of simulation). :func:`run_comparison` runs them; a run that diverges is
kept, marked, not raised.

Step size per controller: :func:`arsmc.run.step_size.choose_step`, as ``arsmc simulate``
does. Unless the user set ``simulator.dt``, each run's dt is made small enough for its
law and its arm; samples are recorded at the scenario's spacing, so every run shares
one time grid. Each run's :attr:`PlannedRun.note` says what was chosen and why.

Gains. By default (``gains = "matched"``) every law's feedback gains that the scenario
file and the overrides do not set are matched to the same closed-loop error dynamics
(:mod:`arsmc.study.matching`: the same ω_n and damping, integral action where the law has
it); :attr:`PlannedRun.gains` lists what was set. ``gains = "defaults"`` keeps each
law's own defaults. ``gains = "tuned"`` starts from the matched gains and searches every
law's open feedback gains (and the baselines' integral gain ``Ki``) on the scenario
itself, with the same procedure and the same budget of trials for every law
(:mod:`arsmc.study.tuning`); :attr:`PlannedRun.tuning` holds the search. The paper's
case (a), run when no file is given, counts as set. :data:`GAIN_MEANINGS` says in one
line what each mode's gains mean, :data:`SAMPLED_VERDICT` what a sampled run's verdict
rests on.
"""

from __future__ import annotations

import copy
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..control.registry import find_controller
from ..core.errors import ConfigError, read_text
from ..core.nesting import check_toml
from ..run.experiment import Experiment
from ..run.result import SimulationResult
from ..run.scenario import (
    apply_overrides,
    controller_class,
    controller_table,
    controller_tables,
    load_scenario,
    paper_scenario,
)
from ..run.sections import RobotConfig
from ..run.simulation import build, simulate
from ..run.step_size import choose_step, velocity_rate
from ..sim.settings import SimulatorSettings
from .matching import MATCHED_KEYS, RULE, matched_gains, reference_inertia
from .sweep.executors import Executor, check_executor
from .tuning import INTEGRAL_KEYS, Problem, Tuning, tune

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "GAIN_MEANINGS",
    "GAIN_MODES",
    "SAMPLED_VERDICT",
    "Comparison",
    "PlannedRun",
    "gain_rule",
    "match_gains",
    "parse_controllers",
    "plan_comparison",
    "run_comparison",
    "velocity_rate",
]

GAIN_MODES = ("matched", "defaults", "tuned")
"""How :func:`plan_comparison` sets the gains a scenario leaves open."""

GAIN_MEANINGS = {
    "matched": "matched: every law has the same disturbance-free error dynamics "
    "(an exact model, no disturbance); under a disturbance each law meets it with what its "
    "form gives it",
    "defaults": "defaults: each law's own default gains, as arsmc simulate runs it",
    "tuned": "tuned: each law's best of {budget} trials of the same search on this scenario "
    "(seed {seed}): its matched gains, then Latin hypercubes in log factors of them "
    "(and of Ki for the baselines), cost the worst joint's tail max |e|, a run that diverges, "
    "is refused or goes over the shared torque limit infeasible",
}
"""What each gains mode's gains mean, one line each (``{budget}``, ``{seed}``: tuned)."""

SAMPLED_VERDICT = (
    "a sampled run's verdict rests on the linear test of the sampled loop (at the initial "
    "states and the postures along the reference) and on the run itself, the scenario's "
    "whole duration under its own conditions: gains the test refuses do not run, a run "
    "that diverges is a row saying so"
)
"""What a sampled run's verdict rests on, for the report of a comparison in sampled mode."""

_SETTINGS = {f.name for f in fields(SimulatorSettings)}


@dataclass(frozen=True)
class PlannedRun:
    """One run of a comparison, fully resolved.

    Attributes:
        label: Name in tables and legends.
        controller: The controller's registry name.
        scenario: The resolved scenario (what is run).
        source: The scenario file, or None for the paper's case (a).
        note: How the step size was chosen, when it differs from the scenario's.
        gains: The gains matched to the common error dynamics, or tuned (empty if none
            were).
        tuning: The search of ``gains = "tuned"`` (None otherwise).
    """

    label: str
    controller: str
    scenario: dict[str, Any]
    source: str | None
    note: str = ""
    gains: dict[str, list[float]] = field(default_factory=dict)
    tuning: Tuning | None = None


@dataclass
class Comparison:
    """Planned runs and their results (same order).

    Attributes:
        runs: What was run.
        results: The result of each run (diverged runs marked by ``status``).
        runtimes: Wall-clock time of each run [s].
    """

    runs: list[PlannedRun]
    results: list[SimulationResult]
    runtimes: list[float]

    def labelled(self) -> dict[str, SimulationResult]:
        """Results by label, in run order."""
        return {run.label: result for run, result in zip(self.runs, self.results, strict=True)}

    @property
    def diverged(self) -> list[str]:
        """Labels of the runs that diverged."""
        return [
            run.label
            for run, result in zip(self.runs, self.results, strict=True)
            if result.status == "diverged"
        ]


def parse_controllers(text: str | Sequence[str] | None) -> list[str] | None:
    """``"arsmc,compared"`` -> ["arsmc", "compared"], each checked against the registry.

    Raises:
        ConfigError: An empty list or an unknown name (key ``--controllers``).
    """
    if text is None:
        return None
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text)]
    names = [n for n in names if n]
    if not names:
        raise ConfigError("--controllers", "expected a comma-separated list of controllers")
    for name in names:
        find_controller(name, "--controllers")  # a registered name, an entry point or file.py:Class
    return names


def _raw(
    path: str | None, overrides: Sequence[str], laws: tuple[str, ...] | None = None
) -> dict[str, Any]:
    """What the user wrote (file plus overrides), before defaults are merged in; with no
    file, the paper's case (a), whose gains are the paper's choice."""
    data: dict[str, Any] = {}
    if path is None:
        data = {"controller": paper_scenario("a")["controller"]}
    else:
        text = read_text(path, "scenario")
        check_toml(text, "scenario", str(path))
        data = tomllib.loads(text)
    return apply_overrides(data, list(overrides), laws)


def match_gains(
    experiment: Experiment, raw: dict[str, Any], omega_n: float, damping: float
) -> dict[str, list[float]]:
    """The matched gains (:mod:`arsmc.study.matching`) of the experiment's law that ``raw``
    (what the user wrote) leaves open."""
    name = experiment.controller.name
    given = raw.get("controller", {})
    open_keys = [k for k in MATCHED_KEYS.get(name, ()) if k not in given]
    if not open_keys:
        return {}
    times = np.linspace(0.0, experiment.settings.duration, 16)
    robot = experiment.robot
    postures = [robot.configuration(experiment.reference.sample(t)[0]) for t in times]
    KD = getattr(experiment.controller, "KD", None)
    gains = matched_gains(
        name, reference_inertia(robot, postures), omega_n=omega_n, damping=damping, KD=KD
    )
    return {k: gains[k] for k in open_keys if k in gains}


def gain_rule(omega_n: float = 10.0, damping: float = 1.0) -> str:
    """The matching rule in one line, as ``arsmc compare`` prints it."""
    return RULE.format(omega_n=omega_n, damping=damping)


def _with_law(
    base: dict[str, Any], name: str, robot: Any, source: str | None
) -> tuple[dict[str, Any], list[str], Any]:
    """``base`` under the law ``name``: the controller keys that law does not take are
    left out (and named), as is ``plant.perturbation`` if it is handed no F̃."""
    scenario = copy.deepcopy(base)
    own = scenario.get("controller", {})
    if robot is None:
        robot = RobotConfig.from_table(base.get("robot", {}), None, source).load()
    law = controller_class(name)
    keys = law.Config.options()
    mine, laws = controller_tables(own)
    dropped = [f"controller.{k}" for k in mine if k != "name" and k not in keys]
    table = {k: v for k, v in mine.items() if k in keys}
    scenario["controller"] = {"name": name, **table, **laws}
    plant = scenario.get("plant", {})
    table = controller_table(scenario["controller"], name)
    if "perturbation" in plant and not law.Config.from_table(table, robot).uses_perturbation:
        del plant["perturbation"]
        dropped.append("plant.perturbation")
    return scenario, dropped, robot


def _step(experiment: Experiment, raw: dict[str, Any]) -> tuple[dict, str]:
    return choose_step(experiment, "dt" in raw.get("simulator", {}))


def plan_comparison(
    scenarios: Sequence[str | Path | None] = (None,),
    controllers: str | Sequence[str] | None = None,
    overrides: Sequence[str] = (),
    *,
    gains: str = "matched",
    omega_n: float = 10.0,
    damping: float = 1.0,
    budget: int = 20,
    seed: int = 0,
    executor: str | Executor = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[PlannedRun]:
    """The runs of a comparison, each resolved and built once to check it; with
    ``gains = "tuned"`` each law's gains are searched here (runs of the scenario).

    Args:
        scenarios: Scenario files (None: the paper's case (a)).
        controllers: Controller names (a list or ``"a,b"``); each scenario runs under
            each. None runs each scenario with its own controller.
        overrides: ``SECTION.KEY=VALUE`` strings applied to every run.
        gains: ``"matched"``: the gains no file or override sets are matched to the
            same error dynamics (:func:`gain_rule`); ``"defaults"``: each law's own;
            ``"tuned"``: the matched gains and the baselines' ``Ki``, searched
            (:func:`arsmc.study.tuning.tune`).
        omega_n: Natural frequency of the matched error dynamics [rad/s].
        damping: Damping ratio of the matched error dynamics [-].
        budget: Trials per law of the tuned search, the matched one included.
        seed: Seed of the tuned search.
        executor: Where the search's trials run: ``"local"``, ``"dask"``, ``"inline"``,
            or an executor to use.
        workers: The executor's worker processes (default: every core).
        scheduler: A running Dask scheduler's address (``executor = "dask"``).
        progress: Called with a line as each round of the search starts.

    Raises:
        ConfigError: Any bad file, key or controller name, before anything runs.
    """
    if gains not in GAIN_MODES:
        raise ConfigError("--gains", f"expected one of {', '.join(GAIN_MODES)}, got '{gains}'")
    if gains == "tuned":
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise ConfigError("--budget", f"expected a whole number of trials >= 1, got {budget!r}")
        if isinstance(executor, str):  # an unknown executor or scheduler, before any run
            check_executor(executor, scheduler, workers)
    scenarios = list(scenarios) or [None]
    if controllers is not None:
        controllers = parse_controllers(controllers)
    planned: list[PlannedRun] = []
    problems: list[Problem] = []
    for path in scenarios:
        source = None if path is None else str(path)
        laws = None if controllers is None else tuple(controllers)
        base = load_scenario(source, list(overrides), laws)
        raw = _raw(source, overrides, laws)
        names = controllers or [base.get("controller", {}).get("name", "arsmc")]
        stem = Path(source).stem if source else "paper_case_a"
        robot = None
        for name in names:
            scenario, dropped, robot = _with_law(base, name, robot, source)
            experiment = build(scenario, robot=robot, source=source)  # bad keys fail now
            matched = {}
            if gains in ("matched", "tuned"):
                matched = match_gains(experiment, raw, omega_n, damping)
                if matched:
                    scenario.setdefault("controller", {"name": name}).update(matched)
                    experiment = build(scenario, robot=robot, source=source)
            simulator, note = _step(experiment, raw)
            if dropped:
                note = "; ".join(
                    part
                    for part in (f"{name}: without {', '.join(dropped)} (not its keys)", note)
                    if part
                )
            scenario = {**experiment.scenario, "simulator": simulator}
            if len(scenarios) > 1 and controllers is not None and len(controllers) > 1:
                label = f"{stem} {name}"
            else:
                label = stem if len(scenarios) > 1 else name
            SimulatorSettings(**{k: v for k, v in simulator.items() if k in _SETTINGS})
            planned.append(PlannedRun(label, name, scenario, source, note, matched))
            if gains == "tuned":
                problems.append(_problem(planned[-1], experiment, raw, omega_n))
    if gains == "tuned":
        tunings = tune(
            problems,
            budget,
            seed,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
        )
        planned = [_tuned(run, tuning) for run, tuning in zip(planned, tunings, strict=True)]
    seen: dict[str, int] = {}
    unique = []
    for run in planned:
        count = seen[run.label] = seen.get(run.label, 0) + 1
        label = run.label if count == 1 else f"{run.label} ({count})"
        unique.append(replace(run, label=label))
    return unique


def _problem(run: PlannedRun, experiment: Experiment, raw: dict, omega_n: float) -> Problem:
    """The tuning problem of a planned run: its matched gains, and ``Ki`` where the law
    takes it and the user left it open (its scale ω_n K_p)."""
    given = raw.get("controller", {})
    integral = None
    if "Ki" in INTEGRAL_KEYS.get(run.controller, ()) and "Ki" not in given:
        stiffness = np.asarray(cast(Any, experiment.controller).Kp, dtype=float)
        integral = [omega_n * float(k) for k in stiffness]
    dt_given = "dt" in raw.get("simulator", {})
    return Problem(run.label, run.controller, run.scenario, run.gains, integral, dt_given)


def _tuned(run: PlannedRun, tuning: Tuning) -> PlannedRun:
    """The planned run at its tuned gains and their step."""
    best = tuning.best
    scenario = copy.deepcopy(run.scenario)
    scenario.setdefault("controller", {"name": run.controller}).update(best.gains)
    before = float(run.scenario["simulator"]["dt"])
    scenario["simulator"] = dict(best.simulator)
    note = run.note
    if best.dt != before:
        note = "; ".join(part for part in (note, f"dt = {best.dt:g} s for the tuned gains") if part)
    return replace(run, scenario=scenario, note=note, gains=dict(best.gains), tuning=tuning)


def run_comparison(
    runs: Sequence[PlannedRun],
    progress: Callable[[PlannedRun], Callable[[int, int], None] | None] | None = None,
) -> Comparison:
    """Run every planned run; divergence is recorded in the result, not raised.

    Args:
        runs: From :func:`plan_comparison`.
        progress: Gives the ``progress(step, steps)`` callback of each run (or None).
            If the callback has a ``close()``, it is called when the run ends.
    """
    results, runtimes = [], []
    for run in runs:
        callback = progress(run) if progress is not None else None
        start = time.perf_counter()
        try:
            results.append(simulate(run.scenario, progress=callback, raise_on_divergence=False))
        finally:
            close = getattr(callback, "close", None)
            if close is not None:
                close()
        runtimes.append(time.perf_counter() - start)
    return Comparison(list(runs), results, runtimes)
