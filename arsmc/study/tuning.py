"""Tuned gains: every law's feedback searched by one procedure, on the scenario itself.

Matched gains (:mod:`arsmc.study.matching`) make the laws equal where no disturbance
acts; under one they are not: each law meets it with what its form gives it. Tuning
asks instead what each law reaches at its best on this scenario, every law searched
the same way with the same number of trials (the budget):

* **What is searched.** The gains the matching sets (``MATCHED_KEYS``), and the
  integral gain ``Ki`` of the laws that take one (computed torque, PD plus gravity),
  each one a factor on its matched value, the same for every joint (the matching's
  per-joint shape is kept). ``Ki`` has no matched value: its factor is on ω_n times
  the matched ``Kp`` (the triple pole (s + ω_n)³ of PID would be ω_n³ for computed
  torque), and the matched point has ``Ki = 0``.
* **The search.** Trial 0 is the matched point. The others come in rounds
  (:data:`ROUNDS`, their sizes as equal as the budget allows): each round is a Latin
  hypercube in the logarithms of the factors, over the whole box in round 1 (a
  matched gain's factor within :data:`SPAN` decades either way, ``Ki``'s within
  :data:`INTEGRAL_SPAN` decades), then
  around the best trial so far in a box halved in width each round. A Latin hypercube
  covers every factor's range evenly with few trials whatever their number (a grid of
  three factors at 20 trials has under three values each); the later rounds spend the
  rest of the budget on the region the first one found. Draws come from
  ``numpy.random.default_rng([seed, round])``: a seed gives the same trials, and
  laws with as many factors the same draws.
* **A trial** is one run of the scenario itself (its reference, disturbance,
  friction, sensors, delay, torque limits, duration), with the law's step chosen for
  its gains as ``compare`` chooses it (unless ``simulator.dt`` is set), run as a task
  of the sweep engine (:mod:`arsmc.study.sweep`: inline, local processes or Dask).
* **Its cost** is the worst joint's tail max |e| [rad] (the ``max_abs_error_tail``
  that ``compare`` and ``sweep`` report). A trial is infeasible (cost inf) if it
  diverged, if it could not run (in sampled mode: the linear test refused its gains,
  ``simulator.realizability = "error"``; so a sampled trial that counts rests on the
  linear test and on its own whole run, docs/decisions.md §14), or if its peak |τ|
  on a joint is above the torque limit every law shares: the URDF's effort limit or,
  where some law's matched run already needs more, the largest matched peak on that
  joint (so every matched point is feasible, and tuning cannot buy its error with
  torque no matched law used). Where the plant clips (``plant.saturation``), the clip
  is the limit.

The matched point is a trial, so no law's tuned cost is above its matched cost.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ..core.errors import ConfigError
from ..run.scenario import set_key
from ..run.sections import RobotConfig
from ..run.simulation import build
from ..run.step_size import choose_step
from .sweep.executors import Executor, make_executor
from .sweep.plan import Batch, Run
from .sweep.study import Study
from .sweep.task import execute_batch

if TYPE_CHECKING:
    from ..core.arrays import FloatArray

__all__ = [
    "INTEGRAL_KEYS",
    "INTEGRAL_SPAN",
    "ROUNDS",
    "SPAN",
    "Problem",
    "Trial",
    "Tuning",
    "latin_hypercube",
    "tune",
]

SPAN = 1.0
"""Half-width of the search box of a matched gain's factor [decades]: 0.1x to 10x."""

INTEGRAL_SPAN = (-2.0, 1.0)
"""The search box of ``Ki``'s factor on ω_n K_p [decades]."""

ROUNDS = 3
"""Rounds of the search after the matched trial (fewer when the budget is small)."""

INTEGRAL_KEYS: dict[str, tuple[str, ...]] = {
    "computed-torque": ("Ki",),
    "pd-gravity": ("Ki",),
}
"""The integral gains tuning adds to the matched ones, by law."""


@dataclass(frozen=True)
class Problem:
    """One law on one scenario, to tune.

    Attributes:
        label: The run's label (in tables and messages).
        controller: The law's registry name.
        scenario: The resolved scenario at the matched gains (what trial 0 runs).
        start: The matched gains of the keys to tune (``Ki`` absent: it starts at 0).
        integral: ``Ki``'s reference value per joint (ω_n K_p), or None if not tuned.
        dt_given: The user set ``simulator.dt``: every trial keeps it.
    """

    label: str
    controller: str
    scenario: dict[str, Any]
    start: dict[str, list[float]]
    integral: list[float] | None = None
    dt_given: bool = False

    @property
    def keys(self) -> tuple[str, ...]:
        """The searched factors' gains, in order (``Ki`` last where tuned)."""
        return (*self.start, *(("Ki",) if self.integral is not None else ()))


@dataclass(frozen=True)
class Trial:
    """One trial of a search.

    Attributes:
        index: Its number within its law's search (0: the matched point).
        round: Its round (0: the matched point).
        factors: log10 of each key's factor (``Ki`` of the matched point: -inf).
        gains: The gains it ran with, by key, per joint.
        cost: The worst joint's tail max |e| [rad]; inf if infeasible.
        status: The sweep row's status, or ``over_limit`` where its torque broke the
            shared limit.
        reason: Why it is infeasible ("" if it is not).
        peak_torque: Its peak |τ| per joint [N m] (NaN where it did not run).
        simulator: Its ``[simulator]`` section (the step chosen for its gains).
    """

    index: int
    round: int
    factors: tuple[float, ...]
    gains: dict[str, list[float]]
    cost: float
    status: str
    reason: str
    peak_torque: tuple[float, ...]
    simulator: dict[str, Any]

    @property
    def dt(self) -> float:
        """Its integration step [s]."""
        return float(self.simulator["dt"])

    @property
    def feasible(self) -> bool:
        """It ran, within the torque limit."""
        return math.isfinite(self.cost)


@dataclass(frozen=True)
class Tuning:
    """One law's search and what it found.

    Attributes:
        label: The run's label.
        controller: The law.
        trials: Every trial, in order (trial 0: the matched point).
        budget: Trials allowed.
        torque_limit: The shared torque limit per joint [N m].
    """

    label: str
    controller: str
    trials: tuple[Trial, ...]
    budget: int
    torque_limit: tuple[float, ...]

    @property
    def best(self) -> Trial:
        """The feasible trial of least cost (the earliest among equals), else trial 0."""
        return _best(self.trials)

    @property
    def gains(self) -> dict[str, list[float]]:
        """The tuned gains."""
        return self.best.gains

    @property
    def cost(self) -> float:
        """The tuned cost [rad] (inf: no trial was feasible)."""
        return self.best.cost

    @property
    def matched_cost(self) -> float:
        """The matched point's cost [rad]."""
        return self.trials[0].cost

    @property
    def used(self) -> int:
        """Trials run."""
        return len(self.trials)

    @property
    def feasible(self) -> int:
        """Trials that ran within the torque limit."""
        return sum(trial.feasible for trial in self.trials)


def latin_hypercube(
    rng: np.random.Generator, n: int, low: FloatArray, high: FloatArray
) -> np.ndarray:
    """``n`` points (n, d) of a Latin hypercube on the box [low, high]: along every
    axis each of n equal slices holds one point, at a uniform place within it."""
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    d = low.shape[0]
    u = np.empty((n, d))
    for k in range(d):
        u[:, k] = (rng.permutation(n) + rng.uniform(size=n)) / n
    return low + u * (high - low)


def _round_sizes(budget: int) -> list[int]:
    rest = budget - 1
    rounds = max(1, min(ROUNDS, rest // 2)) if rest > 0 else 0
    return [rest // rounds + (i < rest % rounds) for i in range(rounds)]


def _box(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    low = [-SPAN] * len(problem.start)
    high = [SPAN] * len(problem.start)
    if problem.integral is not None:
        low.append(INTEGRAL_SPAN[0])
        high.append(INTEGRAL_SPAN[1])
    return np.array(low), np.array(high)


def _gains(problem: Problem, factors: Sequence[float]) -> dict[str, list[float]]:
    gains = {}
    for key, x in zip(problem.keys, factors, strict=True):
        base = problem.integral if key == "Ki" else problem.start[key]
        scale = 0.0 if x == -math.inf else 10.0**x
        gains[key] = [float(v * scale) for v in base or ()]
    return gains


def _trial_scenario(problem: Problem, gains: dict[str, list[float]], robot: Any) -> dict[str, Any]:
    """The scenario of a trial: the problem's with these gains and, unless the user set
    it, the step ``compare`` would choose for them; a sampled trial is refused by the
    linear test, not run past it."""
    scenario = copy.deepcopy(problem.scenario)
    for key, value in gains.items():
        set_key(scenario, "controller", key, value)
    if scenario.get("simulator", {}).get("mode") == "sampled":
        set_key(scenario, "simulator", "realizability", "error")
    if not problem.dt_given:
        simulator, _ = choose_step(build(scenario, robot=robot), False)
        scenario["simulator"] = simulator
    return scenario


def _study(problem: Problem, robot: Any) -> Study:
    """The sweep engine's study of a problem's trials: no axes (each trial is a batch
    with its own scenario), no convergence threshold (the cost decides)."""
    names = tuple(robot.joint_names)
    return Study(
        name=f"tune {problem.label}",
        description="trials of a gain search",
        source=None,
        scenario=problem.scenario,
        axes=(),
        samples=1,
        seed=0,
        converged_below=(math.inf,) * len(names),
        batch=1,
        basin=None,
        joint_names=names,
    )


class _Planned(NamedTuple):
    number: int  # the problem's
    trial: int  # the trial's index
    round: int
    factors: tuple[float, ...]
    gains: dict[str, list[float]]
    scenario: dict[str, Any]


def _trial(
    study: Study, planned: _Planned, row: dict[str, Any] | None, error: BaseException | None
) -> Trial:
    """A trial from its sweep row (or the executor's exception)."""
    nv = len(study.joint_names)
    head = (planned.trial, planned.round, planned.factors, planned.gains)
    simulator = dict(planned.scenario["simulator"])
    if row is None or row.get("status") == "error":
        reason = str(error) if row is None else str(row.get("reason", ""))
        return Trial(*head, math.inf, "error", reason, (math.nan,) * nv, simulator)
    peaks = tuple(float(row[f"peak_torque.{j}"]) for j in study.joint_names)
    if row["status"] == "diverged":
        return Trial(*head, math.inf, "diverged", str(row["reason"]), peaks, simulator)
    cost = float(row["max_abs_error_tail"])
    if not math.isfinite(cost):
        return Trial(*head, math.inf, "no_tail", "no finite tail error", peaks, simulator)
    return Trial(*head, cost, "ran", "", peaks, simulator)


def _within(trial: Trial, limit: Sequence[float]) -> Trial:
    """The trial, made infeasible if its torque is over the shared limit."""
    if not trial.feasible:
        return trial
    for j, (peak, bound) in enumerate(zip(trial.peak_torque, limit, strict=True)):
        if peak > bound * (1 + 1e-9):
            reason = f"peak |τ| {peak:.4g} N m on joint {j + 1} over the limit {bound:.4g} N m"
            return replace(trial, cost=math.inf, status="over_limit", reason=reason)
    return trial


def _run_round(executor: Executor, planned: list[_Planned], studies: list[Study]) -> list[Trial]:
    """Each planned trial as one task of the sweep engine (a batch of one run)."""
    tasks = [
        (studies[p.number], Batch(f"{p.trial:06d}", p.scenario, (Run(p.trial, {}),), 1))
        for p in planned
    ]
    outcomes: dict[int, tuple[Any, BaseException | None]] = {}
    for position, result, error in executor.run(execute_batch, tasks):
        outcomes[position] = (result[0] if result else None, error)
    return [_trial(studies[p.number], p, *outcomes[position]) for position, p in enumerate(planned)]


def _best(trials: Sequence[Trial]) -> Trial:
    feasible = [t for t in trials if t.feasible]
    return min(feasible, key=lambda t: (t.cost, t.index)) if feasible else trials[0]


def tune(
    problems: Sequence[Problem],
    budget: int = 20,
    seed: int = 0,
    *,
    executor: str | Executor = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Tuning]:
    """Search every problem's gains with the same procedure and budget (module doc).

    Args:
        problems: The laws on their scenarios (the laws of one robot share its torque
            limit: give them together).
        budget: Trials per law, the matched one included (at least 1).
        seed: Seed of the search's draws.
        executor: ``"local"``, ``"dask"``, ``"inline"``, or an executor to use.
        workers: Worker processes (local, or a Dask LocalCluster).
        scheduler: A running Dask scheduler's address.
        progress: Called with a line as each round starts.

    Returns:
        One :class:`Tuning` per problem, in order.

    Raises:
        ConfigError: A budget below 1.
    """
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ConfigError("--budget", f"expected a whole number of trials >= 1, got {budget!r}")
    robots = [RobotConfig.from_table(p.scenario.get("robot", {}), None).load() for p in problems]
    studies = [_study(p, robot) for p, robot in zip(problems, robots, strict=True)]

    def plan(number: int, index: int, round_: int, factors: tuple[float, ...]) -> _Planned:
        problem = problems[number]
        gains = _gains(problem, factors)
        scenario = _trial_scenario(problem, gains, robots[number])
        return _Planned(number, index, round_, factors, gains, scenario)

    own = isinstance(executor, str)
    pool = make_executor(executor, workers, scheduler) if isinstance(executor, str) else executor
    try:
        if progress:
            progress(f"tuning {len(problems)} laws, {budget} trials each: the matched points")
        matched = _run_round(
            pool,
            [plan(n, 0, 0, _matched_factors(p)) for n, p in enumerate(problems)],
            studies,
        )
        limits = _limits(robots, matched)
        trials = [[_within(t, limits[n])] for n, t in enumerate(matched)]
        for round_, size in enumerate(_round_sizes(budget), start=1):
            if progress:
                progress(f"round {round_} of the search: {size} trials per law")
            planned = []
            for n, problem in enumerate(problems):
                if not problem.keys:  # nothing open to search: the matched run is all
                    continue
                low, high = _box(problem)
                if round_ > 1:  # around the best so far, in a box halved each round
                    centre = np.clip(np.array(_best(trials[n]).factors), low, high)
                    half = (high - low) / 2 * 0.5 ** (round_ - 1)
                    low, high = np.maximum(low, centre - half), np.minimum(high, centre + half)
                rng = np.random.default_rng([seed, round_])
                for k, point in enumerate(latin_hypercube(rng, size, low, high)):
                    planned.append(plan(n, len(trials[n]) + k, round_, tuple(map(float, point))))
            for trial, p in zip(_run_round(pool, planned, studies), planned, strict=True):
                trials[p.number].append(_within(trial, limits[p.number]))
    finally:
        if own:
            pool.close()
    return [
        Tuning(p.label, p.controller, tuple(ts), budget, limits[n])
        for n, (p, ts) in enumerate(zip(problems, trials, strict=True))
    ]


def _matched_factors(problem: Problem) -> tuple[float, ...]:
    """The matched point's factors: 10^0 on every matched gain, ``Ki`` off."""
    return (0.0,) * len(problem.start) + ((-math.inf,) if problem.integral is not None else ())


def _limits(robots: Sequence[Any], matched: Sequence[Trial]) -> list[tuple[float, ...]]:
    """The torque limit of each problem: per joint the larger of the URDF's effort limit
    and the largest peak of the matched trials on the same robot that ran."""
    out = []
    for robot in robots:
        limit = np.array(robot.effort_limit, dtype=float)
        for other, trial in zip(robots, matched, strict=True):
            if other.content_hash == robot.content_hash and trial.feasible:
                limit = np.maximum(limit, np.nan_to_num(trial.peak_torque, nan=0.0))
        out.append(tuple(float(x) for x in limit))
    return out
