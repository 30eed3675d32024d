"""Task-space references: a path of one frame becomes q_d(t), dq_d, ddq_d.

The path (:mod:`arsmc.signals.task_paths`) is solved for joint coordinates by inverse
kinematics on the arm's own Pinocchio model, on a grid of nominal times, each point
warm-started from the one before. A quintic spline through the solutions is q_d as a
function of nominal time, and its derivatives are dq_d and ddq_d, so the three are
consistent by construction and continuous (C4). The timing is then stretched, if it
must be, so that q_d stays within the joints' velocity and acceleration limits
(:mod:`arsmc.signals.retiming`).

The solver is damped least squares (Levenberg-Marquardt) on the frame's position and,
where held, its orientation, with a posture task in the null space that pulls a
redundant arm towards its starting posture. Each point is solved to 1e-10 m: unlike a
differential IK step (pink, mink: one velocity QP per control tick, whose integral
drifts from the path), the path is known ahead, so every sample can be converged,
and the posture task makes the solution a smooth function of the path point (the
nearest to the start on the self-motion manifold), the same after every turn of a
closed path.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..core.errors import ConfigError
from .references import Reference
from .task_paths import TaskPath

if TYPE_CHECKING:
    from ..model.robot import Robot

__all__ = ["CartesianReference", "IKPoint", "frame_poses", "solve_ik", "solve_path", "tool_frame"]

POSITION_TOLERANCE = 1e-10
"""What a solved point may miss its target by [m]."""
ROTATION_TOLERANCE = 1e-9
"""... and its orientation by [rad]."""
SINGULAR_RATIO = 1e-3
"""A point whose task Jacobian has σ_min / σ_max below this is a singularity [-]."""
GRID_STEP = 0.01
"""Nominal time between solved points [s] (at least 200 per path)."""

_TOOL_NAMES = (r"tcp", r"tool", r"(^|_)ee(_|$)", r"end_?effector", r"flange", r"hand", r"gripper")


def tool_frame(robot: Robot) -> str:
    """The frame a Cartesian path moves by default: of the frames on the arm's last
    joint, the last one named like a tool (tcp, tool, ee, end_effector, flange, hand,
    gripper, in that order of preference), else the last link on it."""
    model = robot.model
    last = model.njoints - 1
    bodies = [f.name for f in model.frames if f.parentJoint == last and f.type == pin.BODY]
    for pattern in _TOOL_NAMES:
        named = [name for name in bodies if re.search(pattern, name, re.IGNORECASE)]
        if named:
            return named[-1]
    if bodies:
        return bodies[-1]
    return model.frames[model.nframes - 1].name


def frame_id(robot: Robot, frame: str) -> int:
    """The index of ``frame`` in the arm's model.

    Raises:
        ConfigError: No such frame (naming the links the arm has).
    """
    model = robot.model
    if not model.existFrame(frame):
        links = [f.name for f in model.frames if f.type == pin.BODY]
        raise ConfigError(
            "reference.frame",
            f"no frame '{frame}' in {robot.path.name}; its links are " + ", ".join(links),
        )
    return int(model.getFrameId(frame))


def frame_poses(
    robot: Robot, frame: str, coords: np.ndarray, data: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) [m] and rotations (N, 3, 3) of ``frame`` at joint coordinates
    ``coords`` (N, nv); rows that are not finite give NaN."""
    return poses_at(robot, frame_id(robot, frame), coords, data)


def poses_at(
    robot: Robot, fid: int, coords: np.ndarray, data: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`frame_poses` of the frame of index ``fid``."""
    model = robot.model
    data = model.createData() if data is None else data
    coords = np.atleast_2d(np.asarray(coords, dtype=float))
    positions = np.full((len(coords), 3), np.nan)
    rotations = np.full((len(coords), 3, 3), np.nan)
    for i in np.flatnonzero(np.isfinite(coords).all(axis=1)):
        # the joints' placements, then this frame's alone (all frames: ten times the cost)
        pin.forwardKinematics(model, data, robot.configuration(coords[i]))
        placement = pin.updateFramePlacement(model, data, fid)
        positions[i], rotations[i] = placement.translation, placement.rotation
    return positions, rotations


@dataclass(frozen=True)
class IKPoint:
    """One solved point.

    Attributes:
        coords: Joint coordinates [rad or m], (nv,).
        position_error: Distance of the frame from its target [m].
        rotation_error: Angle between the frame's orientation and its target [rad].
        sigma: Singular values of the task Jacobian there, largest first.
    """

    coords: np.ndarray
    position_error: float
    rotation_error: float
    sigma: np.ndarray

    @property
    def converged(self) -> bool:
        """Whether the point reached its target within the tolerances."""
        return self.position_error < POSITION_TOLERANCE and self.rotation_error < (
            ROTATION_TOLERANCE
        )


def solve_ik(
    robot: Robot,
    fid: int,
    position: np.ndarray,
    rotation: np.ndarray | None,
    start: np.ndarray,
    posture: np.ndarray,
    data: Any = None,
    iterations: int = 200,
) -> IKPoint:
    """Joint coordinates that put frame ``fid`` at ``position`` (and ``rotation``).

    Levenberg-Marquardt steps on the task error (world-frame position error and the
    rotation vector log(R* Rᵀ)), with damping λ² = 1e-3 |e|² that vanishes at the
    solution (quadratic convergence) and keeps the steps bounded far from it; in the
    task's null space a step towards ``posture``. Ends when both the task error and the
    posture's null-space residual are below the tolerances, or after ``iterations``:
    then the result is the nearest the frame got (``converged`` is False).

    Args:
        robot: The arm. fid: The frame's index.
        position: Target [m], (3,). rotation: Target (3, 3), or None: position only.
        start: Joint coordinates to start from, (nv,). posture: The null space's pull.
    """
    model = robot.model
    data = model.createData() if data is None else data
    rows = slice(0, 6) if rotation is not None else slice(0, 3)
    x = np.array(start, dtype=float)
    error = np.zeros(6)
    for _ in range(iterations):
        q = robot.configuration(x)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        placement = data.oMf[fid]
        error[:3] = position - placement.translation
        if rotation is not None:
            error[3:] = pin.log3(rotation @ placement.rotation.T)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[rows]
        e = error[rows]
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        rank = int(np.sum(s > 1e-9 * max(s[0], 1.0)))
        pull = posture - x
        null = pull - Vt[:rank].T @ (Vt[:rank] @ pull)
        size = float(np.linalg.norm(e))
        position_error = float(np.linalg.norm(error[:3]))
        rotation_error = float(np.linalg.norm(error[3:]))
        if (
            position_error < POSITION_TOLERANCE
            and rotation_error < ROTATION_TOLERANCE
            and np.linalg.norm(null) < 1e-9
        ):
            break
        damping = 1e-3 * size**2
        step = Vt.T @ (s / (s**2 + damping) * (U.T @ e)) + null
        norm = float(np.linalg.norm(step))
        if norm > 0.5:  # far from the target: a bounded step, the linearization holds
            step *= 0.5 / norm
        x += step
    return IKPoint(x, position_error, rotation_error, s)


def solve_path(
    robot: Robot,
    fid: int,
    path: TaskPath,
    times: np.ndarray,
    start: np.ndarray,
    hold: np.ndarray | None,
    frame: str,
) -> tuple[np.ndarray, np.ndarray]:
    """The joint coordinates (N, nv) along ``path`` at nominal ``times`` (N,), each
    point warm-started from the one before, the first from ``start``, and the
    singular values of each point's task Jacobian (N, rank).

    Args:
        hold: The rotation to hold where the path gives none, or None: position only.

    Raises:
        ConfigError: A point out of reach (naming the waypoint it heads for and how
            far the frame stays from it), or a singularity on the way.
    """
    data = robot.model.createData()
    positions = path.positions(times)
    rotations = path.rotations(times)
    coords = np.zeros((len(times), robot.nv))
    sigmas = []
    x = np.asarray(start, dtype=float)
    for i, tau in enumerate(times):
        rotation = rotations[i] if rotations is not None else hold
        point = solve_ik(robot, fid, positions[i], rotation, x, start, data)
        if not point.converged:
            raise _out_of_reach(robot, fid, path, float(tau), x, start, hold, data, frame)
        ratio = point.sigma[-1] / point.sigma[0]
        if ratio < SINGULAR_RATIO:
            name = path.landmark(float(tau))[0]
            raise ConfigError(
                path.key,
                f"{path.describe(float(tau))}, on the way to {name}, passes through a "
                f"singularity of frame '{frame}': the task Jacobian's smallest singular "
                f"value is {point.sigma[-1]:.3g} ({ratio:.2g} of its largest); move the path "
                "or start from another posture (plant.q0)",
                path.source,
            )
        x = point.coords
        coords[i] = x
        sigmas.append(point.sigma)
    return coords, np.array(sigmas)


def nearest(
    robot: Robot,
    fid: int,
    position: np.ndarray,
    rotation: np.ndarray | None,
    start: np.ndarray,
    data: Any = None,
) -> IKPoint:
    """The posture nearest to putting frame ``fid`` at the target: a local minimum of
    the task error from ``start`` (scipy's trust-region least squares, which keeps
    converging at the stretched-out singularity an unreachable target pulls the arm
    into, where the damped steps of :func:`solve_ik` slow down)."""
    import scipy.optimize

    model = robot.model
    data = model.createData() if data is None else data
    rows = slice(0, 6) if rotation is not None else slice(0, 3)

    def error(x: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, robot.configuration(x))
        placement = data.oMf[fid]
        e = np.zeros(6)
        e[:3] = position - placement.translation
        if rotation is not None:
            e[3:] = pin.log3(rotation @ placement.rotation.T)
        return e[rows]

    def jacobian(x: np.ndarray) -> np.ndarray:
        q = robot.configuration(x)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return -pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[rows]

    found = scipy.optimize.least_squares(error, start, jac=jacobian, xtol=1e-12, ftol=1e-12)
    e = np.zeros(6)
    e[rows] = error(found.x)
    s = np.linalg.svd(jacobian(found.x), compute_uv=False)
    return IKPoint(found.x, float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])), s)


def _out_of_reach(robot, fid, path, tau, x, start, hold, data, frame) -> ConfigError:
    """The error for a path point the frame cannot reach: how far the frame stays from
    the waypoint the path heads for there."""
    name, target, rotation = path.landmark(tau)
    there = nearest(robot, fid, target, rotation if rotation is not None else hold, x, data)
    here = path.describe(tau)
    what = f"{there.position_error:.4g} m"
    if hold is not None or rotation is not None:
        what += f" and {there.rotation_error:.3g} rad"
    return ConfigError(
        path.key,
        f"{name} is out of reach of frame '{frame}' (from {here} on): the nearest the frame "
        f"gets to it is {what} away; nothing is clipped, move the path or the arm's start "
        "(plant.q0)",
        path.source,
    )


class CartesianReference(Reference):
    """q_d(t) = Q(t / k): a quintic spline Q through the inverse kinematics of a path,
    on its nominal time, stretched by k ≥ 1 (:mod:`arsmc.signals.retiming`).

    A closed path repeats every ``period`` = k × its nominal span; an open one holds its
    last point. The path, the frame and what was stretched stay with the reference, for
    the task-space metrics, plots and views.

    Args:
        robot: The arm (its sizes). frame: The frame that follows the path.
        path: The path. times: Its nominal times the coordinates were solved at (N,).
        coords: Joint coordinates there (N, nv). stretch: k.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        path: TaskPath,
        times: np.ndarray,
        coords: np.ndarray,
        stretch: float = 1.0,
    ) -> None:
        import scipy.interpolate

        super().__init__(robot.nv)
        self.frame, self.path, self.stretch = frame, path, float(stretch)
        self.span = float(times[-1])
        self.periodic = path.periodic
        if self.periodic:
            coords = coords.copy()
            coords[-1] = coords[0]
        self.spline = scipy.interpolate.make_interp_spline(
            times, coords, k=5, bc_type="periodic" if self.periodic else None
        )
        self._d1 = self.spline.derivative(1)
        self._d2 = self.spline.derivative(2)
        self.start = float(times[0])

    @property
    def period(self) -> float:
        """How long the path takes on the stretched timing [s]."""
        return self.span * self.stretch

    def nominal_time(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The path's nominal time τ at each of ``times`` [s], and whether the path
        moves there (an open path is held before its start and after its end)."""
        tau = np.asarray(times, dtype=float) / self.stretch
        if self.periodic:
            return np.mod(tau, self.span), np.ones(tau.shape, dtype=bool)
        moving = (tau > self.start) & (tau < self.span)
        return np.clip(tau, self.start, self.span), moving

    def desired_positions(self, times: np.ndarray) -> np.ndarray:
        """The path's point at each of ``times`` on the stretched timing, (N, 3) [m]."""
        tau, _ = self.nominal_time(times)
        return self.path.positions(tau)

    def sample_into(self, t: float, out: np.ndarray) -> None:
        out[:] = self.sample_many(np.array([t]))[0]

    def sample_many(self, times: np.ndarray) -> np.ndarray:
        tau, moving = self.nominal_time(times)
        k = self.stretch
        out = np.empty((len(tau), 3, self.nv))
        out[:, 0] = self.spline(tau)
        out[:, 1] = self._d1(tau) / k * moving[:, None]
        out[:, 2] = self._d2(tau) / k**2 * moving[:, None]
        return out


def warn(message: str) -> None:
    """A notice about the reference (recorded with the run, :mod:`arsmc.core.notices`)."""
    warnings.warn(message, stacklevel=3)
