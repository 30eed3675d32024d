"""Fair comparisons: matched gains give every law the same closed-loop error dynamics."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arsmc.cli import main
from arsmc.study.compare import plan_comparison, run_comparison
from arsmc.study.matching import matched_gains

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_matched_gains_follow_the_rule():
    m = np.array([2.0, 0.5])
    w, z = 8.0, 0.7
    ct = matched_gains("computed-torque", m, omega_n=w, damping=z)
    assert ct == {"Kp": [64.0, 64.0], "Kd": [2 * z * w] * 2}
    sl = matched_gains("slotine-li", m, omega_n=w, damping=z)
    assert sl["Lambda"] == [2 * z * w] * 2 and sl["beta"] == [64.0] * 2
    np.testing.assert_allclose(sl["Kp"], w * m)
    ar = matched_gains("arsmc", m, omega_n=w, damping=z, KD=np.array([1.0, 1.0]))
    np.testing.assert_allclose(ar["Kp"], w * (m + 1.0))
    co = matched_gains("compared", m, omega_n=w, damping=z)
    np.testing.assert_allclose(co["Kp"], 2 * z * w * m)
    np.testing.assert_allclose(co["Gamma"], w * w * m)
    pd = matched_gains("pd-gravity", m, omega_n=w, damping=z)
    np.testing.assert_allclose(pd["Kp"], w * w * m)
    assert matched_gains("none", m) == {}


def test_matched_laws_share_one_error_trajectory(tmp_path):
    """Exact model, no friction or disturbance, a held reference, S(0) = 0: computed
    torque and Slotine-Li (γ = 0) both give e(t) = e0 (1 - ω_n t) exp(-ω_n t)."""
    w, e0 = 6.0, np.array([0.05, -0.03])
    hold = np.array([np.pi / 2, 0.5])
    file = tmp_path / "hold.toml"
    file.write_text(
        f"""[robot]
source = "kelly_2dof"
[plant]
coulomb = 0.0
disturbance = "none"
q0 = {(hold + e0).tolist()}
dq0 = {(-2 * w * e0).tolist()}
[reference]
kind = "hold"
position = {hold.tolist()}
[controller]
theta0 = "nominal"
theta0_scale = 1.0
gamma = 0.0
[controller.computed-torque]
model_error = 1.0
[simulator]
duration = 1.0
"""
    )
    plan = plan_comparison([file], "computed-torque,slotine-li", omega_n=w, damping=1.0)
    assert plan[0].gains == {"Kp": [w * w] * 2, "Kd": [2 * w] * 2}
    assert plan[1].gains["Lambda"] == [2 * w] * 2 and plan[1].gains["beta"] == [w * w] * 2
    t = None
    for run in run_comparison(plan).results:
        t = run.t
        expected = e0 * ((1 - w * t) * np.exp(-w * t))[:, None]
        np.testing.assert_allclose(run.q_coordinates - run.q_d, expected, atol=1e-3 * 0.05)
    # the paper's case (no file) keeps the paper's gains: nothing is left open
    assert not plan_comparison([None], "slotine-li")[0].gains
    assert not plan_comparison([file], "slotine-li", gains="defaults")[0].gains


def test_compare_states_the_rule_and_writes_matched_gains(tmp_path, capsys):
    status = main(
        [
            "compare",
            str(SCENARIOS / "panda_payload.toml"),
            "--controllers",
            "slotine-li,computed-torque",
            "--omega-n",
            "12",
            "--set",
            "simulator.duration=0.2",
            "--set",
            "controller.Kd=30",
            "--no-plots",
            "--out",
            str(tmp_path),
        ]
    )
    assert status == 0
    printed = capsys.readouterr().out
    assert "gains matched (omega_n = 12 rad/s, damping 1)" in printed
    markdown = (tmp_path / "metrics.md").read_text()
    assert "Gains matched (omega_n = 12 rad/s" in markdown
    ct = next(line for line in markdown.splitlines() if line.startswith("| computed-torque |"))
    assert "Kp = [144, " in ct and "Kd" not in ct  # --set keeps Kd = 30
    assert main(["compare", "--gains", "best"]) == 2  # a bad command line: one line, exit 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--gains: invalid choice: 'best'" in err[0]
