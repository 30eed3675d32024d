"""Plots read a SimulationResult and write complete PNG files, atomically."""

from __future__ import annotations

import numpy as np
import pytest
from png_files import assert_figure, leftovers

from arsmc.plots import (
    STANDARD_PLOTS,
    end_effector_paths,
    plot_comparison,
    plot_end_effector,
    plot_phase_portrait,
    plot_result,
    plot_torques,
    plot_tracking_errors,
    save_figure,
)
from arsmc.plots.overlay import default_window
from arsmc.run.result import SimulationResult
from arsmc.run.scenario import paper_scenario
from arsmc.run.simulation import simulate


@pytest.fixture(scope="module")
def short_run() -> SimulationResult:
    """The paper's case (a), 0.5 s."""
    return simulate(paper_scenario("a"), overrides=["simulator.duration=0.5"])


def synthetic(nv: int, samples: int = 400, status: str = "ok", scale: float = 1.0):
    """A result with known arrays: e_j(t) = scale (j + 1) 0.01 sin(t), τ_j = 10 (j + 1) t."""
    t = np.linspace(0.0, 4.0, samples)
    joints = np.arange(1, nv + 1)
    q_d = np.outer(np.cos(t), np.ones(nv))
    error = scale * 0.01 * np.outer(np.sin(t), joints)
    zeros = np.zeros((samples, nv))
    result = SimulationResult(
        t=t,
        q=q_d + error,
        dq=zeros,
        ddq=zeros,
        tau=10.0 * np.outer(t, joints),
        q_d=q_d,
        dq_d=zeros,
        ddq_d=zeros,
        S=error,
        theta_hat=np.zeros((samples, 0)),
        F_est=np.zeros((samples, 0)),
        perturbation=zeros,
        disturbance=zeros,
        controller_state=np.zeros((samples, 0)),
        q_coordinates=q_d + error,
        joint_names=[f"j{i}" for i in joints],
        joint_units=["rad"] * nv,
        info={
            "controller": "test",
            "effort_limit": [30.0] * nv,
        },
        metrics={"tail_start": 2.0},
        status=status,
        message="diverged at t = 1.0 s" if status == "diverged" else "",
    )
    return result


def test_standard_set_is_written_as_valid_pngs(short_run, tmp_path):
    paths = plot_result(short_run, tmp_path)
    assert [p.name for p in paths] == list(STANDARD_PLOTS)  # arsmc adapts θ̂: every plot
    for path in paths:
        assert_figure(path)
    assert leftovers(tmp_path) == []


def test_laws_without_estimates_skip_the_parameter_plot(tmp_path):
    scenario = {**paper_scenario("a"), "controller": {"name": "pd-gravity"}}
    result = simulate(scenario, overrides=["simulator.duration=0.2"])
    names = [p.name for p in plot_result(result, tmp_path)]
    assert "parameters.png" not in names
    assert "perturbation.png" in names  # the true F̃ is still worth seeing


@pytest.mark.parametrize("nv", [1, 2, 3, 7])
def test_one_axis_per_joint_whatever_the_arm(nv):
    fig = plot_tracking_errors(synthetic(nv))
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == nv
    assert [ax.get_ylabel() for ax in visible] == [f"e j{j} [rad]" for j in range(1, nv + 1)]


def test_curves_are_the_errors_of_the_result():
    result = synthetic(2)
    fig = plot_tracking_errors(result)
    for j, ax in enumerate(fig.axes):
        x, y = ax.lines[0].get_data()
        np.testing.assert_array_equal(x, result.t)
        np.testing.assert_allclose(y, result.error[:, j])


def test_zoom_holds_the_tail_and_the_bounds():
    result = synthetic(2)
    fig = plot_tracking_errors(result, zoom=True, bounds=[0.05, 0.01])
    for j, ax in enumerate(fig.axes):
        low, high = ax.get_ylim()
        tail = np.abs(result.error[result.t >= 2.0, j]).max()
        assert high >= max(tail, [0.05, 0.01][j]) and low <= -max(tail, [0.05, 0.01][j])
        # zoomed: no more than the margin above what must be shown
        assert high <= 1.3 * max(tail, [0.05, 0.01][j])


def test_torque_limits_are_drawn():
    fig = plot_torques(synthetic(2))
    ax = fig.axes[0]
    levels = sorted(line.get_ydata()[0] for line in ax.lines[1:])
    assert levels == [-30.0, 30.0]


def test_diverged_runs_are_named_not_drawn():
    good, bad = synthetic(2), synthetic(2, status="diverged", scale=1e6)
    fig = plot_tracking_errors({"good": good, "bad": bad}, zoom=True)
    assert "bad: diverged at t = 1.0 s (not shown)" in fig._suptitle.get_text()
    assert all(len(ax.lines) == 1 for ax in fig.axes)
    assert fig.axes[0].get_ylim()[1] < 1.0  # the exploded run does not set the scale


def test_phase_portrait_starts_at_the_initial_error(short_run):
    fig = plot_phase_portrait(short_run)
    x, y = fig.axes[0].lines[1].get_data()  # the start marker
    assert x[0] == pytest.approx(short_run.error[0, 0])
    assert y[0] == pytest.approx(short_run.dq[0, 0] - short_run.dq_d[0, 0])


def test_end_effector_is_the_tool_frame(short_run):
    actual, desired = end_effector_paths(short_run)

    def tip(q):  # kelly_2dof: two 0.45 m links turning about +y, q = 0 hanging down (-z)
        return -0.45 * np.array(
            [np.sin(q[0]) + np.sin(q[0] + q[1]), 0.0, np.cos(q[0]) + np.cos(q[0] + q[1])]
        )

    for k in (0, len(short_run.t) // 2, -1):
        np.testing.assert_allclose(actual[k], tip(short_run.q[k]), atol=1e-12)
        np.testing.assert_allclose(desired[k], tip(short_run.q_d[k]), atol=1e-12)
    fig = plot_end_effector(short_run)
    assert fig.axes[0].get_xlabel() == "x [m]" and fig.axes[0].get_ylabel() == "z [m]"


def test_end_effector_paths_are_pinocchio_s_frame_through_continuous_joints(robots):
    """kinova (three continuous joints of six: configuration is not coordinates) at
    angles beyond ±π, with a row that is not finite: each point is the last frame's origin
    (and, from frame_poses, its rotation) from Pinocchio's frames' kinematics on the
    configuration of those angles."""
    from types import SimpleNamespace

    import pinocchio as pin

    from arsmc.signals.cartesian import frame_poses

    robot = robots.get("kinova")
    model = robot.model
    assert model.nq != model.nv
    rng = np.random.default_rng(3)
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, (2, 6, model.nv))
    angles[0, 2, 1] = np.nan
    run = SimpleNamespace(t=np.arange(6.0), q_coordinates=angles[0], q_d=angles[1])
    actual, desired = end_effector_paths(run, robot)  # type: ignore[arg-type]
    positions, rotations = frame_poses(robot, model.frames[model.nframes - 1].name, angles[0])
    data = model.createData()
    for path, rows in ((actual, angles[0]), (desired, angles[1])):
        for k, x in enumerate(rows):
            if not np.all(np.isfinite(x)):
                assert np.all(np.isnan(path[k])) and np.all(np.isnan(positions[k]))
                continue
            pin.framesForwardKinematics(model, data, pin.integrate(model, pin.neutral(model), x))
            tool = data.oMf[model.nframes - 1]
            np.testing.assert_allclose(path[k], tool.translation, atol=1e-14)
            if path is actual:
                np.testing.assert_allclose(positions[k], tool.translation, atol=1e-14)
                np.testing.assert_allclose(rotations[k], tool.rotation, atol=1e-14)


def test_zoom_window_is_where_runs_differ():
    a, b = synthetic(2), synthetic(2)
    b.tau = a.tau.copy()
    b.tau[300, :] += 50.0  # t = 3.0 s, inside the tail
    start, end = default_window({"a": a, "b": b}, length=0.6)
    assert start <= a.t[300] <= end and end - start == pytest.approx(0.6)


def test_comparison_set(short_run, tmp_path):
    paths = plot_comparison({"one": short_run, "two": short_run}, tmp_path, bounds=(0.06, 0.03))
    assert {p.name for p in paths} == {
        "phase_and_torques.png",
        "tracking_and_sliding.png",
        "tracking_and_sliding_zoom.png",
        "torques.png",
    }
    for path in paths:
        assert_figure(path)


def test_a_failed_save_leaves_nothing(tmp_path, monkeypatch):
    fig = plot_tracking_errors(synthetic(2))

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(fig, "savefig", broken)
    with pytest.raises(RuntimeError):
        save_figure(fig, tmp_path / "errors.png")
    assert list(tmp_path.iterdir()) == []


def test_a_diverged_run_alone_is_drawn_and_named():
    fig = plot_tracking_errors(synthetic(2, status="diverged"))
    title = fig._suptitle.get_text()
    assert "test: diverged at t = 1.0 s" in title and "not shown" not in title
    assert all(len(ax.lines) == 1 for ax in fig.axes)
