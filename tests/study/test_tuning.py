"""``compare --gains tuned``: one search for every law, the matched point among its
trials, the budget counted, a seed's determinism, the sampled verdict, the report."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arsmc.cli import main
from arsmc.study.compare import plan_comparison, run_comparison
from arsmc.study.sweep.executors import InlineExecutor
from arsmc.study.tuning import Problem, latin_hypercube, tune

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PANDA = str(SCENARIOS / "panda_sinusoid.toml")
BUDGET = 3


class CountingExecutor(InlineExecutor):
    """The inline executor, counting the tasks (trials) it is handed."""

    def __init__(self) -> None:
        self.tasks = 0

    def run(self, fn, tasks):
        self.tasks += len(tasks)
        yield from super().run(fn, tasks)


def _worst_tail(result) -> float:
    return float(np.max(result.metrics["max_abs_error_tail"]))


def _compare(scenario: str, laws: str, overrides: list[str]) -> dict:
    executor = CountingExecutor()
    tuned = plan_comparison(
        [scenario], laws, overrides, gains="tuned", budget=BUDGET, executor=executor
    )
    matched = plan_comparison([scenario], laws, overrides, gains="matched")
    return {
        "tasks": executor.tasks,
        "tuned": tuned,
        "tuned_results": run_comparison(tuned).results,
        "matched_results": run_comparison(matched).results,
    }


@pytest.fixture(scope="module")
def kelly(tmp_path_factory):
    # the paper's arm with its own defaults (the paper's case a) and every gain open
    path = tmp_path_factory.mktemp("kelly") / "kelly.toml"
    path.write_text('[robot]\nsource = "kelly_2dof"\n')
    laws = "arsmc,compared,slotine-li,computed-torque,pd-gravity"
    return _compare(str(path), laws, ["simulator.duration=1"])


@pytest.fixture(scope="module")
def panda():
    laws = "arsmc,slotine-li,computed-torque,pd-gravity"
    return _compare(PANDA, laws, ["simulator.duration=1"])


@pytest.mark.parametrize("arm", ["kelly", "panda"])
def test_no_law_is_tuned_above_its_matched_error(request, arm):
    case = request.getfixturevalue(arm)
    for run, tuned, matched in zip(
        case["tuned"], case["tuned_results"], case["matched_results"], strict=True
    ):
        tuning = run.tuning
        # trial 0 is the matched point: its cost is the matched comparison's own error
        if matched.status == "diverged":
            assert tuning.matched_cost == math.inf, run.label
        else:
            assert tuning.matched_cost == pytest.approx(_worst_tail(matched), rel=1e-9)
        if tuning.cost == math.inf:  # nothing ran: the matched gains are kept
            assert run.gains == tuning.trials[0].gains
            continue
        # the tuned run is the best trial again, and no worse than the matched run
        assert _worst_tail(tuned) == pytest.approx(tuning.cost, rel=1e-9), run.label
        assert tuning.cost <= tuning.matched_cost, run.label
        if matched.status != "diverged":
            assert _worst_tail(tuned) <= _worst_tail(matched) * (1 + 1e-9), run.label


@pytest.mark.parametrize("arm", ["kelly", "panda"])
def test_every_law_gets_the_same_budget_of_trials(request, arm):
    case = request.getfixturevalue(arm)
    runs = case["tuned"]
    assert case["tasks"] == BUDGET * len(runs)  # every trial a task of the sweep engine
    for run in runs:
        trials = run.tuning.trials
        assert run.tuning.used == BUDGET == len(trials)
        assert [t.index for t in trials] == list(range(BUDGET))
        assert trials[0].round == 0 and all(t.round == 1 for t in trials[1:])


def test_tuning_computed_torque_with_integral_action_beats_its_matched_gains_on_panda(panda):
    run = next(r for r in panda["tuned"] if r.controller == "computed-torque")
    matched = panda["matched_results"][panda["tuned"].index(run)]
    tuned = panda["tuned_results"][panda["tuned"].index(run)]
    assert "Ki" in run.gains  # the search includes the integral gain
    # under the 2 N m disturbance the matched K_p = 100 leaves the wrist about 1 rad off
    assert _worst_tail(matched) > 0.5
    assert _worst_tail(tuned) < 0.8 * _worst_tail(matched)


def _problem(seed_scenario: dict) -> Problem:
    return Problem(
        "computed-torque",
        "computed-torque",
        seed_scenario,
        {"Kp": [100.0] * 7, "Kd": [20.0] * 7},
        integral=[1000.0] * 7,
    )


@pytest.fixture(scope="module")
def panda_ct_scenario():
    plan = plan_comparison([PANDA], "computed-torque", ["simulator.duration=0.4"])
    return plan[0].scenario


def test_a_seed_gives_the_same_trials_and_another_seed_others(panda_ct_scenario):
    problem = _problem(panda_ct_scenario)
    first = tune([problem], 3, seed=4, executor="inline")[0]
    again = tune([problem], 3, seed=4, executor="inline")[0]
    other = tune([problem], 3, seed=5, executor="inline")[0]
    assert [(t.factors, t.cost) for t in first.trials] == [
        (t.factors, t.cost) for t in again.trials
    ]
    assert first.trials[0].factors == other.trials[0].factors  # the matched point
    assert first.trials[1].factors != other.trials[1].factors


def test_a_sampled_trial_the_linear_test_refuses_is_infeasible(panda_ct_scenario):
    scenario = {
        **panda_ct_scenario,
        "simulator": {**panda_ct_scenario["simulator"], "mode": "sampled", "control_dt": 1e-3},
    }
    # K_p = 1e6 1/s² at 1 kHz: T² K_p = 1, far past what a sampled loop realizes
    problem = Problem("ct", "computed-torque", scenario, {"Kp": [1e6] * 7, "Kd": [20.0] * 7})
    tuning = tune([problem], 1, executor="inline")[0]
    (trial,) = tuning.trials
    assert not trial.feasible and trial.status == "error"
    assert "cannot run sampled" in trial.reason
    assert tuning.cost == math.inf and tuning.gains == trial.gains


def test_a_latin_hypercube_puts_one_point_in_every_slice_of_every_axis():
    rng = np.random.default_rng(0)
    low, high = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 1.0, 5.0])
    points = latin_hypercube(rng, 8, low, high)
    assert points.shape == (8, 3)
    for k in range(3):
        slices = np.floor((points[:, k] - low[k]) / (high[k] - low[k]) * 8).astype(int)
        assert sorted(slices) == list(range(8))


def test_a_budget_below_one_is_refused_naming_the_flag(panda_ct_scenario):
    from arsmc.core.errors import ConfigError

    with pytest.raises(ConfigError, match="--budget"):
        tune([_problem(panda_ct_scenario)], 0, executor="inline")


@pytest.mark.parametrize(
    "mode, line",
    [
        ("matched", "Gains matched: every law has the same disturbance-free error dynamics"),
        ("defaults", "Gains defaults: each law's own default gains"),
        ("tuned", "Gains tuned: each law's best of 2 trials of the same search on this scenario"),
    ],
)
def test_the_report_says_what_the_gains_and_a_sampled_verdict_rest_on(tmp_path, mode, line):
    args = ["compare", PANDA, "--controllers", "computed-torque", "--gains", mode]
    args += ["--budget", "2", "--executor", "inline", "--no-plots", "--quiet"]
    args += ["--set", "simulator.duration=0.2", "--set", "simulator.mode=sampled"]
    args += ["--set", "simulator.control_dt=0.001", "--out", str(tmp_path)]
    assert main(args) == 0
    text = (tmp_path / "metrics.md").read_text()
    assert line in text
    assert "A sampled run's verdict rests on the linear test of the sampled loop" in text
    tuning_header = "| run | tuned cost [rad] | matched cost [rad] | trials used / budget |"
    assert (tuning_header in text) == (mode == "tuned")
    if mode == "tuned":
        row = next(
            r for r in text.splitlines() if r.startswith("| computed-torque | ") and "/ 2" in r
        )
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[3] == "2 / 2"
        assert float(cells[1]) <= float(cells[2])
        assert "Ki = [" in cells[6]


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_the_trials_are_the_same_on_every_executor_of_the_sweep_engine(panda_ct_scenario, executor):
    if executor == "dask":
        pytest.importorskip("dask.distributed")
    problem = _problem(panda_ct_scenario)
    inline = tune([problem], 3, seed=1, executor="inline")[0]
    other = tune([problem], 3, seed=1, executor=executor, workers=2)[0]
    assert [(t.factors, t.cost, t.status) for t in other.trials] == [
        (t.factors, t.cost, t.status) for t in inline.trials
    ]
