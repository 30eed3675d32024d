"""``reference.kind = "cartesian"``: from the scenario's keys to a
:class:`~arsmc.signals.cartesian.CartesianReference` within the arm's limits.

The path starts from q0 (``plant.q0``) or, where none is given, from the posture of
greatest manipulability near the arm's neutral one inside its limits (the neutral
posture of most arms is a singularity: stretched out, or with aligned axes). A circle's
centre defaults to the frame's position there offset by the radius towards the arm's
base, in the plane normal to ``normal`` (z, or the plane a planar arm moves in); a
line runs from there through its targets and back. The orientation is held at the
start's on an arm of six joints or more, and free on one of fewer.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..core.errors import ConfigError
from .cartesian import GRID_STEP, CartesianReference, frame_id, solve_path, tool_frame
from .joint_ranges import fit_sinusoid
from .retiming import acceleration_limits, stretch_factor
from .task_paths import Circle, Line, PoseWaypoints, TaskPath, rotation_from_rpy

if TYPE_CHECKING:
    from ..model.robot import Robot

__all__ = ["cartesian_reference", "from_config", "home_posture", "task_rank"]


def task_rank(robot: Robot, fid: int, rows: slice, samples: int = 8) -> int:
    """The largest rank the frame's task Jacobian (its ``rows``) takes on the arm: 2 for
    the position of a planar arm, 6 for the pose of a six-joint arm."""
    rng = np.random.default_rng(0)
    data = robot.model.createData()
    rank = 0
    for _ in range(samples):
        x = rng.uniform(-math.pi, math.pi, robot.nv)
        x = np.clip(x, robot.position_lower, robot.position_upper)
        J = _jacobian(robot, fid, x, data)[rows]
        s = np.linalg.svd(J, compute_uv=False)
        rank = max(rank, int(np.sum(s > 1e-8 * s[0])))
    return rank


def _jacobian(robot: Robot, fid: int, x: np.ndarray, data: Any) -> np.ndarray:
    q = robot.configuration(x)
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)


_HOMES: dict[bytes, np.ndarray] = {}


def _kinematics_key(robot: Robot, fid: int, rows: slice) -> bytes:
    """What :func:`home_posture` depends on: the joints' kinds, parents and placements,
    the frame's parent and placement, the limits and the rows."""
    import hashlib

    model = robot.model
    digest = hashlib.sha1(repr((fid, rows.start, rows.stop, rows.step)).encode())
    for i in range(1, model.njoints):
        digest.update(f"{model.joints[i].shortname()} {model.parents[i]}".encode())
        digest.update(np.asarray(model.jointPlacements[i].homogeneous).tobytes())
    frame = model.frames[fid]
    digest.update(f"{frame.parentJoint}".encode())
    digest.update(np.asarray(frame.placement.homogeneous).tobytes())
    for array in (robot.position_lower, robot.position_upper):
        digest.update(np.asarray(array, dtype=float).tobytes())
    return digest.digest()


def home_posture(robot: Robot, fid: int, rows: slice) -> np.ndarray:
    """The posture of greatest manipulability near the middle of the joints' ranges:
    the ascent of Σ log σ_i of the task Jacobian, less a weak pull (0.01 |x - x_m|²)
    to x_m, the middle of each range (the neutral posture where a joint has none),
    from x_m + 0.2 rad per joint (the middle is often a saddle of the manipulability,
    a singularity it cannot leave by its gradient), inside the limits with 10 % of
    each range kept free.

    The ascent (0.2-0.7 s) is made once per arm, frame and rows in a process: the
    posture is kept by what it depends on (:func:`_kinematics_key`), so the same arm
    loaded again, or every run of a sweep, finds it."""
    key = _kinematics_key(robot, fid, rows)
    if key not in _HOMES:
        _HOMES[key] = _ascend(robot, fid, rows)
    return _HOMES[key].copy()


def _ascend(robot: Robot, fid: int, rows: slice) -> np.ndarray:
    _, neutral, _ = fit_sinusoid(robot)
    rank = task_rank(robot, fid, rows)
    data = robot.model.createData()
    lower, upper = robot.position_lower, robot.position_upper
    margin = 0.25 * (upper - lower)
    bounded = np.isfinite(margin)
    low = np.where(bounded, lower + margin, -np.inf)
    high = np.where(bounded, upper - margin, np.inf)
    middle = np.where(bounded, 0.5 * (lower + upper), neutral)

    def cost(x: np.ndarray) -> float:
        s = np.linalg.svd(_jacobian(robot, fid, x, data)[rows], compute_uv=False)[:rank]
        return float(np.sum(np.log(s**2 + 1e-12))) - 0.01 * float(np.sum((x - middle) ** 2))

    # Gradient ascent in steps of at most 0.05 rad: it stays on the neutral posture's
    # slope (a line search leaps across the steep walls of log σ near a singularity).
    x = np.clip(middle + 0.2, low, high)
    eye = 1e-6 * np.eye(robot.nv)
    for _ in range(400):
        here = cost(x)
        gradient = np.array([(cost(x + d) - here) / 1e-6 for d in eye])
        step = 0.05 * gradient / max(np.linalg.norm(gradient), 1.0)
        if np.linalg.norm(step) < 1e-5:
            break
        x = np.clip(x + step, low, high)
    return x


def _normal(robot: Robot, fid: int, x: np.ndarray) -> np.ndarray:
    """z, or for an arm whose frame moves in a plane, that plane's normal."""
    if task_rank(robot, fid, slice(0, 3)) >= 3:
        return np.array([0.0, 0.0, 1.0])
    U, _, _ = np.linalg.svd(_jacobian(robot, fid, x, robot.model.createData())[:3])
    return U[:, 2]


def _vector3(key: str, value: Any) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,):
        raise ConfigError(key, f"expected 3 numbers [x, y, z], got {np.shape(value)}")
    return array


def cartesian_reference(
    robot: Robot,
    *,
    shape: str = "circle",
    frame: str | None = None,
    center: Any = None,
    radius: float = 0.05,
    period: float = 4.0,
    normal: Any = None,
    target: Any = None,
    file: str | None = None,
    orientation: Any = None,
    limits: bool = True,
    acceleration_limit: Any = None,
    q0: np.ndarray | None = None,
    notes: list[str] | None = None,
) -> CartesianReference:
    """A path of ``frame`` as joint references within the arm's limits.

    Args:
        robot: The arm. shape: ``circle``, ``line`` or ``waypoints``.
        frame: The frame that follows the path; None: :func:`~arsmc.signals.cartesian.tool_frame`.
        center, radius, period, normal: The circle [m, m, s, -] (a line's period too).
        target: A line's target [m], (3,), or several, (K, 3).
        file: The CSV of a waypoint path (:meth:`~arsmc.signals.task_paths.PoseWaypoints.from_csv`).
        orientation: ``"hold"`` (the start's), ``"free"``, or roll, pitch, yaw [rad];
            None: held on an arm of six joints or more, free on one of fewer.
        limits: Stretch the timing to keep the velocity and acceleration limits, and
            refuse a path beyond the position limits.
        acceleration_limit: Per joint [rad/s^2]; None: from the effort limits
            (:func:`arsmc.signals.retiming.acceleration_limits`).
        q0: The start [rad]; None: :func:`home_posture`.
        notes: Lines describing what was derived are appended here.

    Raises:
        ConfigError: An unknown frame, a held orientation on an arm of fewer than six
            joints, a point out of reach or through a singularity, a position limit.
    """
    notes = [] if notes is None else notes
    frame = tool_frame(robot) if frame is None else frame
    fid = frame_id(robot, frame)
    if orientation is None:
        orientation = "hold" if robot.nv >= 6 else "free"
    held = not (isinstance(orientation, str) and orientation == "free")
    if held and robot.nv < 6:
        raise ConfigError(
            "reference.orientation",
            f"an arm of {robot.nv} joints cannot hold the frame's orientation while it moves "
            'it (six are needed); use orientation = "free"',
        )
    rows = slice(0, 6) if held else slice(0, 3)
    if q0 is None:
        start = home_posture(robot, fid, rows)
        what = {"circle": "circle", "line": "line"}.get(shape, "waypoint path")
        notes.append(
            f"the {what} starts from the posture of greatest manipulability near the middle "
            f"of the joint ranges, q0 = [{', '.join(f'{v:.4g}' for v in start)}] (plant.q0 "
            "sets another)"
        )
    else:
        start = np.asarray(q0, dtype=float)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(start))
    here, rotation = data.oMf[fid].translation.copy(), data.oMf[fid].rotation.copy()
    hold = None
    if held:
        hold = rotation if isinstance(orientation, str) else rotation_from_rpy(orientation)
    path = _path(robot, fid, shape, start, here, center, radius, period, normal, target, file)
    times = _grid(path)
    coords, _ = solve_path(robot, fid, path, times, start, hold, frame)
    if path.periodic and np.max(np.abs(coords[-1] - coords[0])) > 1e-6:
        raise ConfigError(
            path.key,
            f"the {path.name} ends {np.max(np.abs(coords[-1] - coords[0])):.3g} rad away from "
            "where it started in joint space: it does not repeat",
        )
    reference = CartesianReference(robot, frame, path, times, coords)
    if not limits:
        return reference
    _check_positions(robot, path, times, coords)
    if acceleration_limit is None:
        acceleration, derived = acceleration_limits(robot, coords)
        notes.extend(derived)
    else:
        acceleration = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (robot.nv,))
    fine = np.linspace(times[0], times[-1], 8 * (len(times) - 1) + 1)
    nominal = reference.sample_many(fine)
    stretch = stretch_factor(nominal[:, 1], nominal[:, 2], robot.velocity_limit, acceleration)
    if stretch.factor > 1.0:
        joint = robot.joint_names[int(stretch.joint or 0)]
        unit = "rad/s" if stretch.limit == "velocity" else "rad/s^2"
        warnings.warn(
            f"reference: the {path.name}'s timing is stretched {stretch.factor:.3g}x "
            f"({path.span:g} s -> {path.span * stretch.factor:.4g} s) to keep joint '{joint}' "
            f"within its {stretch.limit} limit {stretch.bound:.4g} {unit} (it needed "
            f"{stretch.peak:.4g} {unit})",
            stacklevel=2,
        )
        reference.stretch = stretch.factor
    return reference


def _path(robot, fid, shape, start, here, center, radius, period, normal, target, file) -> TaskPath:
    if shape == "circle":
        n = _normal(robot, fid, start) if normal is None else _vector3("reference.normal", normal)
        n = n / np.linalg.norm(n)
        if center is None:
            base = _base(robot)
            radial = here - base
            radial -= n * (radial @ n)
            if np.linalg.norm(radial) < 1e-9:
                radial = np.cross(n, [1.0, 0.0, 0.0])
            centre = here - radius * radial / np.linalg.norm(radial)
        else:
            centre = _vector3("reference.center", center)
        return Circle(centre, radius, period, n, here)
    if shape == "line":
        if target is None:
            raise ConfigError("reference.target", "a line needs its target [x, y, z] [m]")
        return Line(here, target, period)
    if file is None:
        raise ConfigError("reference.file", "a waypoint path needs its CSV of t, x, y, z rows")
    return PoseWaypoints.from_csv(file)


def _base(robot: Robot) -> np.ndarray:
    """Where the arm's first joint is, at any posture [m]."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.configuration(np.zeros(robot.nv)))
    return np.asarray(data.oMi[1].translation, dtype=float)


def _grid(path: TaskPath) -> np.ndarray:
    start = float(getattr(path, "times", [0.0])[0])
    intervals = max(200, math.ceil((path.span - start) / GRID_STEP))
    return np.linspace(start, path.span, intervals + 1)


def _check_positions(robot: Robot, path: TaskPath, times: np.ndarray, coords: np.ndarray) -> None:
    """A path that takes a joint beyond its position limits is refused, naming where."""
    lower, upper = robot.position_lower, robot.position_upper
    beyond = np.maximum(lower - coords, coords - upper)
    i, j = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
    if beyond[i, j] > 1e-9:
        name, unit = robot.joint_names[j], robot.units[j]
        raise ConfigError(
            path.key,
            f"{path.describe(float(times[i]))} needs joint '{name}' at {coords[i, j]:.4g} "
            f"{unit}, {beyond[i, j]:.3g} {unit} beyond its limits [{lower[j]:.4g}, "
            f"{upper[j]:.4g}] {unit}; nothing is clipped: move the path or start from another "
            "posture (plant.q0)",
            path.source,
        )


def from_config(
    robot: Robot, config: Any, q0: np.ndarray | None, notes: list[str]
) -> CartesianReference:
    """The reference that a ``[reference]`` section of kind ``cartesian`` describes."""
    return cartesian_reference(
        robot,
        shape=config.shape,
        frame=config.frame,
        center=config.center,
        radius=config.radius,
        period=config.period,
        normal=config.normal,
        target=config.target,
        file=config.file,
        orientation=config.orientation,
        limits=config.limits,
        acceleration_limit=config.acceleration_limit,
        q0=q0,
        notes=notes,
    )
