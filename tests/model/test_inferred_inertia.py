"""Kinematic-only descriptions: the inertia of links without <inertial>, from geometry.

Ground truth: MuJoCo's compiler with ``inertiafromgeom="true"`` on the same URDF (its
mass, centre of mass and inertia of every body), and the closed forms of boxes,
cylinders and spheres where MuJoCo does otherwise (a visual shape, a non-convex mesh).

MuJoCo and trimesh are imported by the tests that use them, not at collection: trimesh's
import takes about a second, which every test worker would pay.
"""

from __future__ import annotations

import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from arsmc import load_robot
from arsmc.core.errors import ConfigError, RobotFileError, UnsupportedRobotError
from arsmc.model.inferred_inertia import DEFAULT_DENSITY
from arsmc.run.sections import RobotConfig

ARM = Path(__file__).parents[1] / "data" / "kinematic_only" / "three_link.urdf"
MUJOCO = '<mujoco><compiler inertiafromgeom="true" discardvisual="true"/></mujoco></robot>'


def cylinder(mass: float, radius: float, length: float) -> np.ndarray:
    side = mass * (3 * radius**2 + length**2) / 12
    return np.diag([side, side, mass * radius**2 / 2])


def box(mass: float, a: float, b: float, c: float) -> np.ndarray:
    return mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)


def loaded(path: Path, **options) -> tuple[object, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = load_robot(path, **options)
    return robot, [str(w.message) for w in caught]


def mujoco_bodies(path: Path, names: list[str]) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass, com, inertia about the com in body axes) of each body, MuJoCo's.

    MuJoCo reads collision shapes only: the wrist's visual cylinder is made one."""
    mujoco = pytest.importorskip("mujoco")
    text = path.read_text()
    start = text.index('<link name="wrist">')
    end = text.index("</link>", start)
    wrist = text[start:end].replace("<visual>", "<collision>").replace("</visual>", "</collision>")
    text = text[:start] + wrist + text[end:]
    copy = path.with_name(path.stem + "_mujoco.urdf")
    copy.write_text(text.replace("</robot>", MUJOCO))
    model = mujoco.MjModel.from_xml_path(str(copy))
    out = []
    for name in names:
        body = model.body(name)
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, body.iquat)
        rotation = rotation.reshape(3, 3)
        out.append(
            (float(body.mass[0]), body.ipos.copy(), rotation @ np.diag(body.inertia) @ rotation.T)
        )
    return out


def assert_same_body(
    robot, body: int, mass: float, com: np.ndarray, inertia: np.ndarray, rel: float = 1e-9
) -> None:
    """Same mass, centre and inertia; ``rel`` 1e-6 for an STL file (float32 vertices)."""
    actual = robot.model.inertias[body]
    assert actual.mass == pytest.approx(mass, rel=rel)
    np.testing.assert_allclose(actual.lever, com, atol=rel * 1e-3)
    np.testing.assert_allclose(actual.inertia, inertia, rtol=rel, atol=rel * np.abs(inertia).max())


def with_mesh_wrist(tmp_path: Path, mesh, filename: str, scale: str = "") -> Path:
    """The fixture arm with the wrist's shape replaced by a collision mesh."""
    mesh.export(tmp_path / Path(filename).name)
    text = ARM.read_text()
    start, end = (
        text.index('<link name="wrist">'),
        text.index("</link>", text.index('<link name="wrist">')),
    )
    scale_attribute = f' scale="{scale}"' if scale else ""
    wrist = (
        '<link name="wrist"><collision><origin xyz="0 0.02 0" rpy="0 0 0.5"/>'
        f'<geometry><mesh filename="{filename}"{scale_attribute}/></geometry></collision>'
    )
    path = tmp_path / "arm.urdf"
    path.write_text(text[:start] + wrist + text[end:])
    return path


# -- against MuJoCo ---------------------------------------------------------------------
def test_boxes_cylinders_and_spheres_match_mujoco_inertiafromgeom(tmp_path):
    path = tmp_path / "arm.urdf"
    shutil.copy(ARM, path)
    robot, _ = loaded(path)
    bodies = mujoco_bodies(path, ["upper_arm", "forearm", "wrist"])
    for body, (mass, com, inertia) in enumerate(bodies, 1):
        assert mass > 0.1  # MuJoCo did infer them
        assert_same_body(robot, body, mass, com, inertia)


def test_a_scaled_mesh_matches_mujoco(tmp_path):
    import trimesh

    # A convex mesh in millimetres, off its origin: every convention of MuJoCo's agrees.
    mesh = trimesh.creation.cylinder(radius=40.0, height=200.0, sections=48)
    mesh.apply_translation([10.0, 0.0, 100.0])
    path = with_mesh_wrist(tmp_path, mesh, "wrist.stl", "0.001 0.001 0.001")
    robot, _ = loaded(path)
    ((mass, com, inertia),) = mujoco_bodies(path, ["wrist"])
    assert mass == pytest.approx(DEFAULT_DENSITY * mesh.volume * 1e-9, rel=1e-6)
    assert_same_body(robot, 3, mass, com, inertia, rel=1e-6)  # STL: float32 vertices


def test_a_non_convex_closed_mesh_is_exact_where_mujoco_counts_its_hull(tmp_path):
    """Two separate boxes in one closed mesh: the exact solid is the two boxes (closed
    form, parallel axis theorem); MuJoCo's default ('legacy') mesh inertia differs."""
    import trimesh

    size_a, size_b = (0.04, 0.04, 0.1), (0.1, 0.04, 0.04)
    at_a, at_b = np.array([0.0, 0.0, 0.05]), np.array([0.08, 0.0, 0.12])
    parts = [trimesh.creation.box(extents=size_a), trimesh.creation.box(extents=size_b)]
    parts[0].apply_translation(at_a)
    parts[1].apply_translation(at_b)
    path = with_mesh_wrist(tmp_path, trimesh.util.concatenate(parts), "two_boxes.stl")
    robot, messages = loaded(path)
    rotation, offset = rpy(0, 0, 0.5), np.array([0.0, 0.02, 0.0])
    masses = [DEFAULT_DENSITY * math.prod(s) for s in (size_a, size_b)]
    centres = [rotation @ c + offset for c in (at_a, at_b)]
    total = sum(masses)
    com = (masses[0] * centres[0] + masses[1] * centres[1]) / total
    inertia = sum(
        rotation @ box(m, *s) @ rotation.T
        + m * ((c - com) @ (c - com) * np.eye(3) - np.outer(c - com, c - com))
        for m, s, c in zip(masses, (size_a, size_b), centres, strict=True)
    )
    assert_same_body(robot, 3, total, com, inertia, rel=1e-6)  # STL: float32 vertices
    assert not any("convex hull" in m for m in messages)
    ((mujoco_mass, *_),) = mujoco_bodies(path, ["wrist"])
    assert mujoco_mass != pytest.approx(total, rel=0.01)  # the difference docs/robots.md notes


# -- the closed forms ---------------------------------------------------------------------
def test_a_link_without_collision_geometry_takes_its_visual_geometry():
    robot, messages = loaded(ARM)
    mass = DEFAULT_DENSITY * math.pi * 0.03**2 * 0.1
    rotation = rpy(0, 0, 0.5)
    assert_same_body(
        robot,
        3,
        mass,
        np.array([0.0, 0.02, 0.05]),
        rotation @ cylinder(mass, 0.03, 0.1) @ rotation.T,
    )
    # upper_arm has both: its collision cylinder is the one used
    assert "upper_arm 2.36 kg (collision cylinder)" in " ".join(messages)
    assert "wrist 0.283 kg (visual cylinder)" in " ".join(messages)


def test_one_report_names_every_inferred_link_and_the_total():
    _, messages = loaded(ARM)
    reports = [m for m in messages if "without <inertial>" in m]
    assert len(reports) == 1 and "\n" not in reports[0]
    total = DEFAULT_DENSITY * (
        math.pi * 0.05**2 * 0.3
        + 0.06 * 0.05 * 0.2
        + 4 / 3 * math.pi * 0.04**3
        + math.pi * 0.03**2 * 0.1
    )
    assert f"{total:.4g} kg in all at 1000 kg/m^3" in reports[0]
    assert "tool0" not in reports[0]  # a frame without geometry stays massless, unnamed


def test_an_open_mesh_is_taken_as_its_convex_hull_and_the_report_says_so(tmp_path):
    import trimesh

    mesh = trimesh.creation.box(extents=(0.05, 0.06, 0.2))
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)  # one triangle gone: not closed
    assert not mesh.is_watertight
    robot, messages = loaded(with_mesh_wrist(tmp_path, mesh, "open.stl"))
    mass = DEFAULT_DENSITY * 0.05 * 0.06 * 0.2
    rotation = rpy(0, 0, 0.5)
    assert_same_body(
        robot,
        3,
        mass,
        np.array([0.0, 0.02, 0.0]),
        rotation @ box(mass, 0.05, 0.06, 0.2) @ rotation.T,
        rel=1e-6,
    )
    assert "'open.stl' is not closed: its convex hull" in " ".join(messages)


def volumes() -> np.ndarray:
    return np.array(
        [
            math.pi * 0.05**2 * 0.3,
            0.06 * 0.05 * 0.2 + 4 / 3 * math.pi * 0.04**3,
            math.pi * 0.03**2 * 0.1,
        ]
    )


def masses(robot) -> np.ndarray:
    return np.array([robot.model.inertias[i].mass for i in range(1, robot.model.njoints)])


def test_density_total_mass_and_link_masses():
    robot, _ = loaded(ARM, density=2700.0)
    np.testing.assert_allclose(masses(robot), 2700.0 * volumes(), rtol=1e-12)
    robot, messages = loaded(ARM, mass=12.0)  # shared by volume
    np.testing.assert_allclose(masses(robot), 12.0 * volumes() / volumes().sum(), rtol=1e-12)
    assert "(robot.mass;" in " ".join(messages)
    robot, _ = loaded(ARM, mass=12.0, link_masses={"wrist": 2.0})  # the rest shared
    expected = np.append(10.0 * volumes()[:2] / volumes()[:2].sum(), 2.0)
    np.testing.assert_allclose(masses(robot), expected, rtol=1e-12)
    # a link's given mass scales its inertia, the shape stays
    rotation = rpy(0, 0, 0.5)
    assert_same_body(
        robot, 3, 2.0, np.array([0.0, 0.02, 0.05]), rotation @ cylinder(2.0, 0.03, 0.1) @ rotation.T
    )


def test_bad_mass_keys_name_themselves():
    with pytest.raises(ConfigError, match=r"robot\.mass.*not both"):
        load_robot(ARM, mass=3.0, density=1000.0)
    with pytest.raises(ConfigError, match=r"robot.link_masses.elbow.*not a link"):
        load_robot(ARM, link_masses={"elbow": 1.0})
    with pytest.raises(ConfigError, match=r"robot.link_masses.link1.*has an <inertial>"):
        load_robot("kelly_2dof", link_masses={"link1": 1.0})
    with pytest.raises(ConfigError, match=r"robot\.density"):
        RobotConfig.from_table({"source": str(ARM), "density": -5.0}, None)
    with pytest.raises(ConfigError, match=r"robot.link_masses.wrist"):
        RobotConfig.from_table({"source": str(ARM), "link_masses": {"wrist": "heavy"}}, None)


def test_a_file_with_inertials_is_left_as_its_vendor_wrote_it():
    """kelly_2dof's tool is a visual marker without <inertial>: it stays massless."""
    robot = load_robot("kelly_2dof")
    reference = pin.buildModelFromUrdf(str(robot.path))
    for i in range(1, reference.njoints):
        assert robot.model.inertias[i].mass == pytest.approx(reference.inertias[i].mass, rel=1e-12)
    assert not any("without <inertial>" in note for note in robot.notes)


def test_strict_refuses_to_infer_unless_asked():
    with pytest.raises(RobotFileError, match=r"kinematic-only.*robot\.strict = true"):
        load_robot(ARM, strict=True)
    assert load_robot(ARM, strict=True, density=1000.0).nv == 3  # asked for: no repair


# -- meshes not found ---------------------------------------------------------------------
def test_meshes_not_found_name_the_links_the_files_and_the_keys(tmp_path):
    import trimesh

    mesh = trimesh.creation.box(extents=(0.05, 0.06, 0.2))
    path = with_mesh_wrist(tmp_path, mesh, "package://demo_meshes/wrist.stl")
    package = tmp_path / "vendor" / "demo_meshes"
    package.mkdir(parents=True)
    shutil.move(tmp_path / "wrist.stl", package / "wrist.stl")  # not beside the file
    with pytest.raises(UnsupportedRobotError) as info:
        load_robot(path)
    message = str(info.value)
    assert "joint 'wrist_joint' moves no mass" in message
    assert "wrist (mesh 'package://demo_meshes/wrist.stl' not found)" in message
    assert "robot.package_dirs" in message and "robot.link_masses" in message
    # Either key is the fix: the package's folder ...
    robot, _ = loaded(path, package_dirs=[tmp_path / "vendor"])
    assert robot.model.inertias[3].mass == pytest.approx(
        DEFAULT_DENSITY * 0.05 * 0.06 * 0.2, rel=1e-6
    )
    # ... or a mass for the link: a solid of that mass stands in, and the report says so.
    shutil.rmtree(tmp_path / "vendor")
    robot, messages = loaded(path, link_masses={"wrist": 0.5})
    assert robot.model.inertias[3].mass == pytest.approx(0.5, rel=1e-12)
    assert (
        "wrist 0.5 kg (a cylinder to its child joint, robot.link_masses; meshes not found)"
        in " ".join(messages)
    )
    # the stand-in: a cylinder of 0.5 kg at 1000 kg/m^3 from the origin to tool0 (0.1 m up z)
    radius = math.sqrt(0.5 / DEFAULT_DENSITY / (math.pi * 0.1))
    assert_same_body(robot, 3, 0.5, np.array([0.0, 0.0, 0.05]), cylinder(0.5, radius, 0.1))


# -- a kinematic-only arm runs ------------------------------------------------------------
def test_a_kinematic_only_arm_simulates_and_tracks(tmp_path):
    from arsmc import simulate

    result = simulate(
        {
            "robot": {"source": str(ARM)},
            "controller": {"name": "slotine-li"},
            "simulator": {"duration": 2.0},
        }
    )
    amplitude = np.ptp(result.q_d, axis=0) / 2
    half = result.t >= result.t[-1] / 2
    assert (np.abs(result.error[half]).max(axis=0) < 0.1 * amplitude).all()
    assert result.load_robot().model.inertias[1].mass == pytest.approx(masses(load_robot(ARM))[0])


def test_the_viewer_draws_a_kinematic_only_arm(tmp_path):
    from arsmc import simulate
    from arsmc.viz import Animation

    result = simulate({"robot": {"source": str(ARM)}, "simulator": {"duration": 0.2}})
    animation = Animation.from_result(result, fps=10)
    drawn = {obj.joint for obj in animation.scene()}
    assert drawn == {0, 1, 3}  # the visual shapes: the base, upper arm and wrist have one
    page = animation.save(tmp_path / "arm.html")
    assert page.stat().st_size > 10_000


# -- a vendor's kinematic-only xacro, as shipped ------------------------------------------
ABB = Path(__file__).parents[1] / "data" / "vendor" / "ros-industrial-abb" / "abb_irb2400_support"
IRB2400 = ABB / "urdf" / "irb2400.xacro"


def test_abbs_irb2400_loads_as_shipped_and_matches_mujoco(tmp_path):
    """ROS-Industrial's IRB 2400: xacro only, $(find abb_resources) a sibling package,
    no <inertial> at all, visual meshes absent. Its collision meshes are convex, so
    MuJoCo's inertiafromgeom on the same expansion gives the same bodies."""
    mujoco = pytest.importorskip("mujoco")
    import re

    from arsmc.model.xacro import expand_xacro

    robot, messages = loaded(IRB2400)
    assert robot.joint_names == tuple(f"joint_{i}" for i in range(1, 7))
    report = [m for m in messages if "without <inertial>" in m]
    assert len(report) == 1 and "6 links without <inertial>" in report[0]
    assert len([m for m in messages if "mesh files not found" in m]) == 1  # the visuals
    text, _ = expand_xacro(IRB2400)
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = text.replace("package://abb_irb2400_support/", f"{ABB}/")
    compiler = '<compiler inertiafromgeom="true" strippath="false" fusestatic="false"/>'
    path = tmp_path / "irb2400_mujoco.urdf"
    path.write_text(text.replace("</robot>", f"<mujoco>{compiler}</mujoco></robot>"))
    model = mujoco.MjModel.from_xml_path(str(path))
    for body in range(1, 7):
        mj = model.body(f"link_{body}")
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, mj.iquat)
        rotation = rotation.reshape(3, 3)
        inertia = rotation @ np.diag(mj.inertia) @ rotation.T
        assert_same_body(robot, body, float(mj.mass[0]), mj.ipos, inertia, rel=1e-6)


def test_abbs_irb2400_tracks_with_a_datasheet_mass():
    from arsmc import simulate

    robot, _ = loaded(IRB2400, mass=380.0)  # the datasheet's, base included: an upper bound
    assert masses(robot).sum() == pytest.approx(380.0, rel=1e-12)
    result = simulate(
        {
            "robot": {"source": str(IRB2400), "mass": 380.0},
            "controller": {"name": "slotine-li"},
            "simulator": {"duration": 1.0},
        }
    )
    amplitude = np.ptp(result.q_d, axis=0) / 2
    half = result.t >= result.t[-1] / 2
    assert result.status == "ok"
    assert (np.abs(result.error[half]).max(axis=0) < 0.1 * amplitude).all()


def test_an_arm_without_any_mesh_found_is_drawn_from_its_kinematics(tmp_path):
    import re

    from arsmc import simulate
    from arsmc.viz import Animation

    text = re.sub(
        r"<geometry>.*?</geometry>",
        '<geometry><mesh filename="package://absent_meshes/part.stl"/></geometry>',
        ARM.read_text(),
    )
    path = tmp_path / "bare.urdf"
    path.write_text(text)
    given = {"upper_arm": 2.0, "forearm": 1.0, "wrist": 0.3}
    scenario = {"robot": {"source": str(path), "link_masses": given}}
    result = simulate({**scenario, "simulator": {"duration": 0.1}})
    np.testing.assert_allclose(masses(result.load_robot()), list(given.values()), rtol=1e-12)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        animation = Animation.from_result(result, fps=10)
        drawn = {obj.joint for obj in animation.scene()}
    assert drawn == {1, 2, 3}  # a ball per joint and rods, on every moving joint
    assert any("drawn from its kinematics alone" in str(w.message) for w in caught)
    assert animation.save(tmp_path / "bare.html").stat().st_size > 10_000


def test_the_skeletons_rods_end_at_the_child_joints():
    from arsmc.viz.skeleton import skeleton_model

    model = load_robot(ARM).model
    ends = []
    for rod in skeleton_model(model).geometryObjects:
        if rod.name.startswith("skeleton_link"):
            half = rod.geometry.halfLength
            tip = rod.placement.act(np.array([0.0, 0.0, half]))
            foot = rod.placement.act(np.array([0.0, 0.0, -half]))
            np.testing.assert_allclose(foot, 0.0, atol=1e-12)  # from the joint itself
            ends.append((rod.parentJoint, tip))
    # elbow 0.3 m up the upper arm, wrist 0.25 m along the forearm, tool0 0.1 m above
    expected = [(1, [0.0, 0.0, 0.3]), (2, [0.25, 0.0, 0.0]), (3, [0.0, 0.0, 0.1])]
    assert [j for j, _ in ends] == [j for j, _ in expected]
    for (_, tip), (_, want) in zip(ends, expected, strict=True):
        np.testing.assert_allclose(tip, want, atol=1e-12)
