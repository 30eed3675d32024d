"""The end effector in the workspace: its path against the desired one (the paper's fig. 7).

The end effector is the origin of the model's last frame (Assumption 4: a point at the
end of the final link). Its path is drawn in the plane of the two world axes along
which the desired and actual paths spread most (x-z for the paper's arm, whose joints
turn about y).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..model.robot import Robot
from ..run.result import SimulationResult
from ..signals.cartesian import poses_at
from .figure import Runs, as_runs, color_of, finish, new_figure, shown

__all__ = ["end_effector_paths", "plot_end_effector"]

_AXES = "xyz"


def end_effector_paths(
    result: SimulationResult, robot: Robot | None = None, frame: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the end effector, actual and desired, each (N, 3) [m].

    Args:
        result: The run.
        robot: Its robot, if already loaded (else loaded from the scenario).
        frame: Frame whose origin is the end effector; the model's last frame by default.
    """
    robot = robot if robot is not None else result.load_robot()
    model = robot.model
    data = model.createData()
    fid = model.nframes - 1 if frame is None else model.getFrameId(frame)
    actual, desired = (poses_at(robot, fid, c, data)[0] for c in (result.q_coordinates, result.q_d))
    return actual, desired


def plot_end_effector(
    results: SimulationResult | Runs,
    *,
    robot: Robot | None = None,
    colors: Sequence[str] | None = None,
    title: str = "End effector",
) -> Figure:
    """The end-effector path against the desired path, and the distance between them.

    Args:
        results: One result, or labelled results of the same robot to overlay.
        robot: The robot, if already loaded.
        colors: Colours of the runs, in order.
        title: Figure title.
    """
    runs, notes = shown(as_runs(results))
    fig, grid = new_figure(1, 2, width=9.0, row_height=3.6, sharex=False)
    plane, error_ax = grid[0]
    paths = {}
    for label, result in runs.items():
        if robot is None:
            robot = result.load_robot()
        paths[label] = end_effector_paths(result, robot)
    if paths:
        both = np.vstack([p for pair in paths.values() for p in pair])
        spread = np.nanmax(both, axis=0) - np.nanmin(both, axis=0)
        a, b = sorted(int(i) for i in np.argsort(spread)[-2:])
        for index, (label, (actual, desired)) in enumerate(paths.items()):
            color = color_of(index, colors)
            plane.plot(actual[:, a], actual[:, b], color=color, lw=0.9, label=label)
            plane.plot(actual[:1, a], actual[:1, b], "o", color=color, ms=4)
            distance = np.linalg.norm(actual - desired, axis=1)
            error_ax.plot(runs[label].t, distance, color=color, lw=0.9, label=label)
        plane.plot(desired[:, a], desired[:, b], "k--", lw=0.9, label="desired")
        plane.set_xlabel(f"{_AXES[a]} [m]")
        plane.set_ylabel(f"{_AXES[b]} [m]")
    plane.set_aspect("equal", adjustable="datalim")
    plane.grid(alpha=0.3)
    if paths:
        plane.legend(fontsize=7, loc="best")
    plane.set_title("path (o: start)", fontsize=9)
    error_ax.set_xlabel("t [s]")
    error_ax.set_ylabel("|p - p_d| [m]")
    error_ax.set_yscale("log")
    error_ax.grid(alpha=0.3)
    error_ax.set_title("distance to the desired point", fontsize=9)
    return finish(fig, title, notes)
