"""The simulator: scenarios and their errors, divergence, sampled mode, results and metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from arsmc.cli import main
from arsmc.core.errors import (
    ConfigError,
    OracleUnavailableError,
    RealizabilityError,
    SimulationDivergedError,
)
from arsmc.run.result import SimulationResult
from arsmc.run.scenario import load_scenario, paper_scenario, parse_override, resolve
from arsmc.run.simulation import build, simulate
from arsmc.sim.metrics import compute_metrics
from arsmc.sim.settings import SimulatorSettings


@pytest.mark.parametrize(
    ("data", "key", "message"),
    [
        ({"controler": {}}, "controler", "unknown section"),
        ({"controller": {"kp": 1}}, "controller.kp", "the arsmc law does not take 'kp'"),
        (
            {"controller": {"Kp": [1.0, 2.0, 3.0]}},
            "controller.Kp",
            "expected 2 values (one per joint), got 3",
        ),
        ({"controller": {"Kp": [400.0, -1.0]}}, "controller.Kp", "must be positive"),
        ({"controller": {"lambda_min": 0}}, "controller.lambda_min", "positive"),
        ({"controller": {"gamma": [1.0] * 6}}, "controller.gamma", "expected 7 values"),
        ({"controller": {"name": "pid"}}, "controller.name", "expected one of"),
        ({"controller": {"estimator": "kalman"}}, "controller.estimator", "oracle"),
        ({"simulator": {"dt": 0.0}}, "simulator.dt", "positive"),
        ({"simulator": {"dt": -1e-3}}, "simulator.dt", "positive"),
        ({"simulator": {"duration": float("nan")}}, "simulator.duration", "finite"),
        (
            {"simulator": {"mode": "sampled", "control_dt": 1.5e-3}},
            "simulator.control_dt",
            "multiple of dt",
        ),
        ({"simulator": {"dt": "fast"}}, "simulator.dt", "expected number, got str"),
        ({"plant": {"q0": [0.0]}}, "plant.q0", "expected 2 values"),
        ({"plant": {"disturbance": "wind"}}, "plant.disturbance", "expected one of none, paper"),
        ({"plant": {"disturbance": "step"}}, "plant.disturbance_amplitude", "needs its amplitudes"),
        ({"reference": {"kind": "circle"}}, "reference.kind", "expected one of paper, sinusoid"),
        (
            {"robot": {"source": "panda"}, "reference": {"kind": "paper"}},
            "reference.kind",
            "for 2 joints",
        ),
    ],
)
def test_bad_scenarios_name_their_key(data, key, message):
    with pytest.raises(ConfigError) as info:
        build(resolve(data))
    assert info.value.key == key
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("data", "key", "message"),
    [
        (
            {"controller": {"name": "pd-gravity", "Lambda": 3.0}},
            "controller.Lambda",
            "the pd-gravity law does not take 'Lambda'; it takes Kp, Kd, Ki, model_error",
        ),
        (
            {"controller": {"name": "slotine-li", "estimator": "observer"}},
            "controller.estimator",
            "the slotine-li law does not take 'estimator'",
        ),
        (
            {"simulator": {"mode": "continuous", "control_dt": 1e-3}},
            "simulator.control_dt",
            "takes 'control_dt' only with mode = 'sampled'; here mode = 'continuous'",
        ),
        (  # the mode is the default: found when the section is configured
            {"simulator": {"acceleration_cutoff": 20.0}},
            "simulator.acceleration_cutoff",
            "only with mode = 'sampled'",
        ),
        (
            {"controller": {"estimator": "observer"}, "plant": {"perturbation": "disturbance"}},
            "plant.perturbation",
            "the observer estimates the perturbation itself",
        ),
        (
            {"controller": {"name": "compared"}, "plant": {"perturbation": "lumped"}},
            "plant.perturbation",
            "the compared law is handed no F̃",
        ),
        (
            {"controller": {"observer_gain": 50.0}},
            "controller.observer_gain",
            "only with estimator = 'observer'",
        ),
        (
            {"controller": {"theta0_scale": 2.0}},  # the paper's arm: θ̂(0) is the list of §5
            "controller.theta0_scale",
            "only with theta0 = 'nominal'",
        ),
        ({"plant": {"disturbance_omega": 1.0}}, "plant.disturbance_omega", "disturbance = 'sines'"),
        ({"reference": {"goal": [1.0, 1.0]}}, "reference.goal", "kind = 'quintic'"),
        ({"metrics": {"tail": 1.5}}, "metrics.tail", "at most 1"),
        ({"metrics": {"tail": 0.0}}, "metrics.tail", "positive"),
    ],
)
def test_keys_the_chosen_law_kind_or_mode_does_not_take_are_errors(data, key, message):
    with pytest.raises(ConfigError) as info:
        build(resolve(data))
    assert info.value.key == key
    assert message in str(info.value)


def test_a_complete_scenario_reruns_as_it_is():
    """What a result records (defaults included) is itself a valid scenario."""
    for data in (
        {},
        {"controller": {"name": "compared"}},
        {"controller": {"estimator": "observer"}},
        {"robot": {"source": "double_pendulum"}, "controller": {"name": "pd-gravity"}},
        {"simulator": {"mode": "sampled", "realizability": "warn"}},
    ):
        complete = build(resolve(data)).scenario
        assert build(resolve(complete)).scenario == complete


def test_oracle_needs_a_plant_that_reports_the_perturbation():
    with pytest.raises(OracleUnavailableError, match="observer"):
        build(resolve({"plant": {"report_perturbation": False}}))
    experiment = build(
        resolve({"plant": {"report_perturbation": False}, "controller": {"estimator": "observer"}})
    )
    assert experiment.controller.needs_perturbation is False


def test_overrides_and_files(tmp_path):
    assert parse_override("controller.lambda_min=70") == ("controller", "lambda_min", 70)
    assert parse_override("plant.q0=[4, 5]") == ("plant", "q0", [4, 5])
    assert parse_override("controller.estimator=observer")[2] == "observer"
    path = tmp_path / "s.toml"
    path.write_text("[controller]\nlambda_min = 70\n[plant]\nq0 = [4.0, 5.0]\n")
    scenario = load_scenario(path, ["simulator.duration=3"])
    assert scenario["controller"]["lambda_min"] == 70
    assert scenario["plant"]["q0"] == [4.0, 5.0]
    assert scenario["simulator"]["duration"] == 3
    assert "coulomb" not in scenario["plant"]  # the user's keys only, defaults come later
    assert build(scenario).scenario["plant"]["coulomb"] == [50.0, 30.0]  # the paper's (a)
    path.write_text("[controller\n")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_scenario(path)
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "missing.toml")


def test_settings_steps():
    s = SimulatorSettings(dt=1e-4, duration=2.0, mode="sampled", control_dt=1e-3)
    assert s.steps == 20000 and s.control_every == 10 and s.output_every == 10


def test_divergence_is_reported_with_the_partial_result():
    # The compared method is stiff: RK4 at 1 ms diverges (decisions §12).
    scenario = paper_scenario("c")
    scenario["simulator"].update(dt=1e-3, duration=5.0)
    scenario["simulator"].pop("output_dt")
    with pytest.raises(SimulationDivergedError) as info:
        simulate(scenario)
    result = info.value.result
    assert result.status == "diverged"
    assert 0.0 < info.value.time < 5.0
    finite = np.isfinite(result.t) & np.all(np.isfinite(result.q), axis=1)
    assert finite.sum() > 10  # what was computed before is kept
    assert not finite[-1]
    assert "diverged at t =" in str(info.value)


def test_sampled_mode_refuses_an_unrealizable_loop_and_names_the_radius():
    observer = {"controller": {"estimator": "observer"}}
    with pytest.raises(RealizabilityError) as info:
        simulate({**observer, "simulator": {"mode": "sampled", "duration": 1.0}})
    assert info.value.key == "controller.KD"
    assert info.value.bound > 100  # the paper's gains are far beyond a 1 kHz loop (§14)
    assert "spectral radius" in str(info.value)
    with pytest.warns(UserWarning, match="cannot run sampled"):
        result = simulate(
            {
                **observer,
                "simulator": {"mode": "sampled", "duration": 1.0, "realizability": "warn"},
            },
            raise_on_divergence=False,
        )
    assert result.status == "diverged"  # as the radius predicts


def test_sampled_mode_refuses_the_oracle():
    with pytest.raises(OracleUnavailableError, match="what a robot measures"):
        simulate({"simulator": {"mode": "sampled", "duration": 0.1}})


def test_sampled_panda_tracks_like_continuous():
    scenario = {
        "robot": {"source": "panda"},
        "controller": {"estimator": "observer"},
        "simulator": {"duration": 6.0},
    }
    continuous = simulate(scenario)
    sampled = simulate(
        {**scenario, "simulator": {"duration": 6.0, "mode": "sampled", "control_dt": 1e-3}}
    )
    e_c = np.array(continuous.metrics["max_abs_error_tail"])
    e_s = np.array(sampled.metrics["max_abs_error_tail"])
    assert np.all(e_c < 0.05) and np.all(e_s < 0.05)
    np.testing.assert_allclose(e_s, e_c, rtol=0.2, atol=2e-3)


@pytest.mark.parametrize("robot_name", ["panda", "ur5"])
def test_derived_gains_track_a_smooth_reference(robot_name):
    """Default gains scaled from the arm: max |e| over the second half below 0.05 rad."""
    result = simulate({"robot": {"source": robot_name}, "simulator": {"duration": 6.0}})
    assert result.status == "ok"
    assert max(result.metrics["max_abs_error_tail"]) < 0.05
    assert max(result.metrics["max_abs_error"]) < 0.2


def test_result_roundtrip(tmp_path):
    result = simulate({"simulator": {"duration": 0.5}})
    path = result.save(tmp_path / "run" / "result.npz")
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".")]  # no temp left
    loaded = SimulationResult.load(path)
    for name in ("t", "q", "tau", "q_d", "theta_hat", "F_est", "S"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    assert loaded.scenario == json.loads(json.dumps(result.scenario))
    assert loaded.metrics["max_abs_error_tail"] == result.metrics["max_abs_error_tail"]
    assert loaded.joint_names == ["shoulder", "elbow"]
    with pytest.raises(ConfigError, match="not an arsmc result"):
        bad = tmp_path / "bad.npz"
        np.savez(bad, x=np.zeros(3))
        SimulationResult.load(bad)


def test_metrics_on_known_signals():
    t = np.linspace(0.0, 10.0, 10001)
    error = np.stack([0.1 * np.sin(t), np.where(t >= 5, 0.01, 1.0)], axis=1)
    tau = np.stack([300.0 * np.sin(2 * np.pi * t), np.full_like(t, 5.0)], axis=1)
    m = compute_metrics(t, error, tau, error, np.array([200.0, np.inf]), tail=0.5)
    assert m["tail_start"] == pytest.approx(5.0)
    assert m["max_abs_error_tail"][0] == pytest.approx(0.1, rel=1e-4)
    assert m["max_abs_error_tail"][1] == pytest.approx(0.01)
    assert m["max_abs_error"][1] == pytest.approx(1.0)
    assert m["rms_error_tail"][1] == pytest.approx(0.01)
    # |300 sin| > 200 for a fraction 1 - (2/π) asin(2/3) of each period
    fraction = 1 - 2 / np.pi * np.arcsin(2 / 3)
    # counted in 1 ms samples: each of the 20 crossings may be off by one sample
    assert m["time_over_limit"][0] == pytest.approx(10 * fraction, abs=0.02)
    assert m["time_over_limit"][1] == 0
    assert m["torque_variation_per_s"][0] == pytest.approx(4 * 300.0, rel=1e-3)
    assert m["torque_limit"] == [200.0, None]


def test_cli_simulate_writes_results_and_speaks_errors(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--set", "simulator.duration=0.5", "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("max_abs_error_tail", "rms_error_tail", "peak_torque"):
        assert len(metrics[key]) == 2
    with np.load(out / "result.npz") as data:
        for name in ("t", "q", "dq", "tau", "q_d"):
            assert name in data.files
    capsys.readouterr()
    assert main(["simulate", "--set", "controller.Kp=[1, 2, 3]", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.Kp" in err[0] and "expected 2 values" in err[0]
    assert not (tmp_path / "x").exists()


def test_cli_diverged_run_exits_1_and_saves_the_partial_result(tmp_path, capsys):
    out = tmp_path / "div"
    code = main(
        [
            "simulate",
            "--set",
            "controller.name=compared",
            "--set",
            "simulator.duration=3",
            "--set",
            "simulator.dt=1e-3",  # set, so kept: simulate would choose 1e-4 for this law
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 1
    assert (out / "result.npz").is_file()
    assert json.loads((out / "metrics.json").read_text())["status"] == "diverged"
    assert "diverged" in capsys.readouterr().err


def test_stiff_urdf_damping_gets_a_smaller_step_or_a_warning():
    """xarm7's URDF damping on light links decays at ~1.5e4 1/s: RK4 at 1 ms cannot. The
    passive arm, so that the plant's decay alone sets the step (the default law's K_p,
    which turns the 1 N m of Coulomb friction on its 1e-4 kg m² wrists, is faster still)."""
    passive = {"controller": {"name": "none"}}
    result = simulate({"robot": {"source": "xarm7"}, "simulator": {"duration": 0.05}, **passive})
    assert result.scenario["simulator"]["dt"] == 1e-4  # 2 / 1.46e4 = 1.37e-4, rounded down
    assert "dt = 0.0001 s instead of 0.001 s" in result.info["step_note"]
    assert "RK4 needs a smaller step; set simulator.dt to choose" in result.info["step_note"]
    assert result.status == "ok"
    np.testing.assert_allclose(np.diff(result.t), 1e-3)  # samples where they would be
    # A step the user sets is kept, and warned about.
    with pytest.warns(UserWarning, match="beyond the RK4 stability limit") as record:
        result = simulate(
            {"robot": {"source": "xarm7"}, "simulator": {"duration": 0.3, "dt": 1e-3}, **passive},
            raise_on_divergence=False,
        )
    message = str(record[0].message)
    assert "decays at 1.46e+04 1/s and needs dt < 0.00019 s" in message
    assert result.status == "diverged"  # as warned


def test_cli_simulate_html_writes_a_standalone_animation(tmp_path, capsys):
    out, page = tmp_path / "run", tmp_path / "run.html"
    code = main(
        [
            "simulate",
            "--set",
            "simulator.duration=1",
            "--out",
            str(out),
            "--quiet",
            "--no-plots",
            "--html",
            str(page),
        ]
    )
    assert code == 0
    text = page.read_text()
    assert text.startswith("<!DOCTYPE html>") and len(text) > 100_000  # viewer + scene inside
    assert "31 frames" in capsys.readouterr().out  # 1 s at 30 fps, both ends
    assert (out / "result.npz").stat().st_mode & 0o044  # readable by others, like any file


@pytest.mark.parametrize(
    "controller",
    [{}, {"estimator": "observer"}, {"name": "computed-torque"}],
    ids=["oracle", "observer", "computed-torque"],
)
def test_a_batch_simulates_what_its_runs_do_alone(controller):
    """End to end: 11 lanes in lock-step (composite regressor chunks of 8, the last
    overlapping; the batched ABA writing into the integrator's views) against each run
    simulated alone. The single-run path differs in round-off only."""
    scenario = paper_scenario("a")
    if "name" in controller:  # another law: its own keys, not the paper law's
        scenario["controller"] = dict(controller)
    else:
        scenario["controller"].update(controller)
    scenario["simulator"]["duration"] = 0.4
    scenario = resolve(scenario)
    B = 11
    rng = np.random.default_rng(2)
    q0 = rng.uniform(-2, 2, (B, 2))
    scale = rng.uniform(0.5, 1.5, B)
    batch = build(scenario, batch=B, q0=q0, disturbance_scale=scale).run()
    for b in (0, 5, 10):
        one = build(scenario, q0=q0[b : b + 1], disturbance_scale=scale[b : b + 1]).run()
        assert batch.q.shape[0] == B and one.q.shape[0] == 1
        np.testing.assert_allclose(batch.q[b], one.q[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(batch.tau[b], one.tau[0], rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(batch.z[b], one.z[0], rtol=1e-9, atol=1e-9)
