"""reference.kind = "cartesian": the joint references that inverse kinematics makes of
a path lie on it (Pinocchio's forward kinematics against the path's closed form), are
consistent (finite differences) and stay within the limits; bad paths are errors."""

from __future__ import annotations

import itertools
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest

from arsmc.core.errors import ConfigError
from arsmc.model.robot import load_robot
from arsmc.run.sections import ReferenceConfig
from arsmc.signals.cartesian import frame_poses, tool_frame
from arsmc.signals.task_reference import cartesian_reference


@pytest.fixture(scope="module")
def arms():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {name: load_robot(name) for name in ("kelly_2dof", "panda", "ur5")}


@pytest.fixture(scope="module")
def starts(arms):
    """Where each arm's default path starts: the frame's position [m] and q0, from one
    default circle per arm (the posture search is the costly part of a path)."""
    out = {}
    for name, robot in arms.items():
        reference = cartesian_reference(robot, limits=False)
        out[name] = (reference.path.positions(np.array([0.0]))[0], reference.sample(0.0)[0])
    return out


def _fk(robot, frame, coords):
    """Forward kinematics with a model and data of the test's own."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    out = []
    for row in coords:
        pin.framesForwardKinematics(model, data, robot.configuration(row))
        out.append(data.oMf[fid].copy())
    return out


def _off_grid(reference, turns: float = 2.0, n: int = 1201) -> np.ndarray:
    """Times that fall between the solved points (an irrational offset)."""
    return np.linspace(0.0, turns * reference.period, n) + np.sqrt(2) * 1e-3


@pytest.mark.parametrize("name", ["kelly_2dof", "panda", "ur5"])
def test_circle_lies_on_the_circle(arms, name):
    robot = arms[name]
    reference = cartesian_reference(robot, radius=0.1, period=4.0, limits=False)
    times = _off_grid(reference)
    q_d = reference.sample_many(times)[:, 0]
    poses = _fk(robot, reference.frame, q_d)
    points = np.array([p.translation for p in poses])
    circle = reference.path
    d = points - circle.center
    axial = d @ circle.normal
    planar = np.linalg.norm(d - axial[:, None] * circle.normal, axis=1)
    assert np.max(np.abs(axial)) < 1e-6
    assert np.max(np.abs(planar - 0.1)) < 1e-6
    # it goes round at constant speed: the angle about the centre grows as 2π t / T
    angle = np.unwrap(np.arctan2(d @ circle.v, d @ circle.u))
    assert np.max(np.abs(angle - angle[0] - 2 * np.pi * (times - times[0]) / 4.0)) < 1e-5
    # the centre is the start's position offset by the radius: q_d(0) puts the frame there
    start = _fk(robot, reference.frame, reference.sample_many(np.array([0.0]))[:, 0])[0]
    assert np.linalg.norm(start.translation - circle.center) == pytest.approx(0.1, abs=1e-9)
    if robot.nv >= 6:  # the orientation is held at the start's
        angles = [np.linalg.norm(pin.log3(start.rotation.T @ p.rotation)) for p in poses]
        assert max(angles) < 1e-6


def test_a_planar_arm_turns_in_its_own_plane(arms):
    robot = arms["kelly_2dof"]
    reference = cartesian_reference(robot, radius=0.1, limits=False)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, robot.configuration(np.array([0.3, 1.0])))
    J = pin.getFrameJacobian(
        robot.model, data, robot.model.getFrameId("tool"), pin.LOCAL_WORLD_ALIGNED
    )[:3]
    assert np.allclose(J.T @ reference.path.normal, 0.0, atol=1e-12)


def test_line_through_targets_and_back(arms, starts):
    robot = arms["ur5"]
    start, q0 = starts["ur5"]
    targets = [start + np.array([0.1, 0.0, 0.0]), start + np.array([0.1, 0.1, -0.05])]
    reference = cartesian_reference(
        robot, shape="line", target=targets, period=3.0, limits=False, q0=q0
    )
    times = _off_grid(reference, turns=1.0)
    points = frame_poses(robot, reference.frame, reference.sample_many(times)[:, 0])[0]
    corners = np.vstack([start, targets, start])
    distance = np.full(len(points), np.inf)
    for a, b in itertools.pairwise(corners):
        s = np.clip((points - a) @ (b - a) / np.sum((b - a) ** 2), 0, 1)
        distance = np.minimum(distance, np.linalg.norm(points - a - s[:, None] * (b - a), axis=1))
    assert distance.max() < 1e-6
    # each target is reached (at rest) at the end of its segment
    reached = [np.min(np.linalg.norm(points - t, axis=1)) for t in targets]
    assert max(reached) < 1e-3


def test_waypoints_from_csv_pass_through_each_row(arms, starts, tmp_path):
    robot = arms["panda"]
    start, q0 = starts["panda"]
    rows = [
        (0.0, *start),
        (1.5, *(start + np.array([0.05, 0.05, 0.0]))),
        (3.0, *(start + np.array([0.0, 0.1, 0.05]))),
    ]
    path = tmp_path / "tool.csv"
    path.write_text("t,x,y,z\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows))
    reference = cartesian_reference(robot, shape="waypoints", file=str(path), limits=False, q0=q0)
    times = np.array([r[0] for r in rows])
    points = frame_poses(robot, reference.frame, reference.sample_many(times)[:, 0])[0]
    assert np.max(np.linalg.norm(points - np.array([r[1:] for r in rows]), axis=1)) < 1e-6
    # held at the last row after it, at rest
    late = reference.sample_many(np.array([3.5, 5.0]))
    assert np.allclose(late[0, 0], late[1, 0]) and np.allclose(late[:, 1:], 0.0)


def test_waypoint_orientations_are_reached(arms, starts, tmp_path):
    robot = arms["ur5"]
    start, q_start = starts["ur5"]
    R0 = _fk(robot, "tool0", [q_start])[0].rotation
    turn = R0 @ pin.exp3(np.array([0.0, 0.0, 0.3]))
    quaternion = pin.Quaternion(turn).coeffs()  # x, y, z, w
    q0 = pin.Quaternion(R0).coeffs()
    path = tmp_path / "pose.csv"
    path.write_text(
        f"0,{start[0]},{start[1]},{start[2]},{q0[0]},{q0[1]},{q0[2]},{q0[3]}\n"
        f"2,{start[0]},{start[1]},{start[2] + 0.05},"
        f"{quaternion[0]},{quaternion[1]},{quaternion[2]},{quaternion[3]}\n"
    )
    reference = cartesian_reference(
        robot, shape="waypoints", file=str(path), limits=False, q0=q_start
    )
    end = _fk(robot, reference.frame, [reference.sample(2.0)[0]])[0]
    assert np.linalg.norm(pin.log3(end.rotation.T @ turn)) < 1e-6
    assert np.linalg.norm(end.translation - start - [0, 0, 0.05]) < 1e-6


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_derivatives_match_finite_differences(arms, name):
    reference = cartesian_reference(arms[name], radius=0.1, period=2.0)
    h = 1e-4
    times = np.linspace(0.05, 3.9, 97)
    centre = reference.sample_many(times)
    ahead, behind = reference.sample_many(times + h), reference.sample_many(times - h)
    dq_fd = (ahead[:, 0] - behind[:, 0]) / (2 * h)
    ddq_fd = (ahead[:, 1] - behind[:, 1]) / (2 * h)
    assert np.max(np.abs(dq_fd - centre[:, 1])) < 1e-6 * max(1.0, np.abs(centre[:, 1]).max())
    assert np.max(np.abs(ddq_fd - centre[:, 2])) < 1e-5 * max(1.0, np.abs(centre[:, 2]).max())


def test_a_fast_circle_is_stretched_within_the_limits(arms):
    robot = arms["panda"]
    with pytest.warns(UserWarning, match=r"stretched .*x \(0\.5 s -> .* s\) to keep joint") as w:
        reference = cartesian_reference(robot, radius=0.1, period=0.5)
    factor = float(re.search(r"stretched ([0-9.]+)x", str(w[0].message)).group(1))
    assert reference.stretch == pytest.approx(factor, rel=1e-2) and reference.stretch > 1.5
    amax = np.asarray([float(x) for x in np.atleast_1d(_derived_acceleration(robot, reference))])
    times = np.linspace(0.0, reference.period, 20001)  # 20 times finer than the check
    samples = reference.sample_many(times)
    assert np.all(np.abs(samples[:, 1]) <= robot.velocity_limit * (1 + 1e-9))
    assert np.all(np.abs(samples[:, 2]) <= amax * (1 + 1e-9))
    # the binding limit is met to within the margin: the stretch is no larger than needed
    use = max(
        np.max(np.abs(samples[:, 1]) / robot.velocity_limit),
        np.max(np.abs(samples[:, 2]) / amax),
    )
    assert use > 0.99
    # and the path is the same circle, at the slower pace
    points = frame_poses(robot, reference.frame, samples[::50, 0])[0]
    assert reference.path.distance(points).max() < 1e-6


def _derived_acceleration(robot, reference):
    """The acceleration limits derived from the effort limits, computed here from their
    definition: (τ_max - max |g|) / max M_jj over the reference's postures."""
    model, data = robot.model, robot.model.createData()
    coords = reference.sample_many(np.linspace(0, reference.period, 401))[:, 0]
    M = np.max([np.diag(pin.crba(model, data, robot.configuration(x))) for x in coords], axis=0)
    g = np.max(
        [
            np.abs(pin.computeGeneralizedGravity(model, data, robot.configuration(x)))
            for x in coords
        ],
        axis=0,
    )
    return (robot.effort_limit - g) / M


def test_given_acceleration_limits_hold(arms):
    robot = arms["ur5"]
    with pytest.warns(UserWarning, match="acceleration limit 0.5 rad/s"):
        reference = cartesian_reference(robot, radius=0.1, period=4.0, acceleration_limit=0.5)
    samples = reference.sample_many(np.linspace(0, reference.period, 20001))
    assert np.max(np.abs(samples[:, 2])) <= 0.5 * (1 + 1e-9)
    assert np.max(np.abs(samples[:, 2])) > 0.49


def test_a_closed_path_repeats(arms):
    reference = cartesian_reference(arms["panda"], radius=0.1, period=4.0, limits=False)
    times = np.linspace(0, 4.0, 51)
    assert np.allclose(reference.sample_many(times), reference.sample_many(times + 8.0), atol=1e-9)


def test_out_of_reach_names_the_target_and_the_distance(arms, starts):
    robot = arms["kelly_2dof"]  # two links: its reach is their length, in closed form
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.configuration(np.zeros(2)))
    shoulder = data.oMi[1].translation
    reach = np.linalg.norm(data.oMf[model.getFrameId("tool")].translation - shoulder)
    start, q0 = starts["kelly_2dof"]
    direction = (start - shoulder) / np.linalg.norm(start - shoulder)
    target = shoulder + (reach + 0.3) * direction
    with pytest.raises(ConfigError, match=r"reference\.target: target 1 .* out of reach") as e:
        cartesian_reference(robot, shape="line", target=target, limits=False, q0=q0)
    distance = float(re.search(r"gets to it is ([0-9.e-]+) m away", str(e.value)).group(1))
    assert distance == pytest.approx(0.3, abs=1e-4)


def test_a_path_through_a_singularity_is_an_error(arms, starts):
    robot = arms["kelly_2dof"]
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.configuration(np.zeros(2)))
    shoulder = data.oMi[1].translation
    reach = np.linalg.norm(data.oMf[model.getFrameId("tool")].translation - shoulder)
    start, q0 = starts["kelly_2dof"]
    target = shoulder + reach * (start - shoulder) / np.linalg.norm(start - shoulder)
    with pytest.raises(ConfigError, match="singularity of frame 'tool'"):
        cartesian_reference(robot, shape="line", target=target, limits=False, q0=q0)


def test_position_limits_are_refused_not_clipped(arms):
    robot = arms["panda"]
    with pytest.raises(ConfigError, match=r"needs joint 'panda_joint\d' at .* beyond its limits"):
        cartesian_reference(robot, radius=0.3, period=4.0)


def test_the_default_frame_is_the_tool(arms):
    assert tool_frame(arms["panda"]) == "panda_hand_tcp"
    assert tool_frame(arms["ur5"]) == "tool0"
    assert tool_frame(arms["kelly_2dof"]) == "tool"


@pytest.mark.parametrize(
    ("table", "key", "words"),
    [
        ({"kind": "cartesian", "frame": "nose"}, "reference.frame", "no frame 'nose'"),
        ({"kind": "cartesian", "shape": "line"}, "reference.target", "needs its target"),
        ({"kind": "cartesian", "file": "a.csv"}, "reference.file", "takes no file"),
        ({"kind": "cartesian", "radius": -1.0}, "reference.radius", "positive"),
        ({"kind": "cartesian", "center": [1, 2]}, "reference.center", "expected 3 values"),
        ({"kind": "sinusoid", "radius": 0.1}, "reference.radius", "only with kind"),
        ({"kind": "cartesian", "orientation": "spin"}, "reference.orientation", "hold, free"),
    ],
)
def test_config_errors(arms, table, key, words):
    from arsmc.run.simulation import make_reference

    with pytest.raises(ConfigError, match=words) as e:
        config = ReferenceConfig.from_table(table, arms["panda"])
        make_reference(arms["panda"], config, None, 4.0)
    assert e.value.key == key


def test_holding_the_orientation_needs_six_joints(arms):
    config = ReferenceConfig.from_table({"kind": "cartesian"}, arms["kelly_2dof"])
    assert config.orientation == "free"
    with pytest.raises(ConfigError, match="cannot hold the frame's orientation"):
        cartesian_reference(arms["kelly_2dof"], orientation="hold")


def test_bad_waypoint_files(arms, starts, tmp_path):
    cases = {
        "t,x,y\n0,1,2\n1,1,2\n": "4, 7 or 8 columns",
        "0,0.5,0,0.5\n": "at least 2 waypoints",
        "0,0.5,0,0.5\n0,0.5,0,0.6\n": "strictly increasing",
        "-1,0.5,0,0.5\n1,0.5,0,0.6\n": "start at 0 or later",
        "0,0.5,0,0.5,0,0,0,2\n1,0.5,0,0.5,0,0,0,1\n": "of norm 1",
    }
    for i, (text, words) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.csv"
        path.write_text(text)
        with pytest.raises(ConfigError, match=words) as e:
            cartesian_reference(
                arms["panda"], shape="waypoints", file=str(path), q0=starts["panda"][1]
            )
        assert e.value.source == str(path)


def test_the_home_posture_is_the_ascent_kept_per_arm_frame_and_limits(arms, starts):
    """The posture search runs once per arm, frame and rows (``starts`` made ur5's): what
    is kept is the ascent's own result, a caller's change to it does not reach the kept
    one, and an arm whose limits differ gets its own."""
    import dataclasses

    from arsmc.signals import task_reference
    from arsmc.signals.cartesian import frame_id

    robot = arms["ur5"]
    fid, rows = frame_id(robot, tool_frame(robot)), slice(0, 6)
    ascent = task_reference._ascend(robot, fid, rows)
    kept = task_reference.home_posture(robot, fid, rows)
    np.testing.assert_array_equal(kept, ascent)
    kept[:] = 0.0
    np.testing.assert_array_equal(task_reference.home_posture(robot, fid, rows), ascent)
    narrower = dataclasses.replace(robot, position_upper=robot.position_upper - 1.0)
    assert np.abs(task_reference.home_posture(narrower, fid, rows) - ascent).max() > 1e-3
