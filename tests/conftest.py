"""Shared fixtures: loaded robots (cached for the session), URDF copies with friction,
and random states drawn independently of the library's own sampler.

Ground truth in these tests is Pinocchio's M (crba), Christoffel C
(computeCoriolisMatrix) and g (computeGeneralizedGravity), evaluated on a Data of the
test's own, never the Robot's.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pytest

from arsmc import Robot, load_robot
from arsmc.catalog import resolve_robot

ARMS = ("kelly_2dof", "panda", "ur5", "double_pendulum", "so100", "kinova")
"""Robots the dynamics identities are checked on (kinova: continuous joints, nq != nv)."""

_MOVABLE = {"revolute", "continuous", "prismatic"}


def friction_values(nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct nonzero viscous [N m s/rad] and Coulomb [N m] coefficients per joint."""
    joints = np.arange(nv)
    return 0.3 + 0.1 * joints, 0.5 + 0.25 * joints


def write_with_friction(source: Path, target: Path) -> Path:
    """Copy a URDF, giving every movable joint the ``<dynamics>`` of friction_values."""
    tree = ET.parse(source)
    movable = [j for j in tree.getroot().findall("joint") if j.get("type") in _MOVABLE]
    damping, coulomb = friction_values(len(movable))
    for joint, b, fc in zip(movable, damping, coulomb, strict=True):
        dynamics = joint.find("dynamics")
        if dynamics is None:
            dynamics = ET.SubElement(joint, "dynamics")
        dynamics.set("damping", repr(float(b)))
        dynamics.set("friction", repr(float(fc)))
    tree.write(target, xml_declaration=True, encoding="utf-8")
    return target


class RobotCache:
    """Loads each (robot, locked joints, friction) once per session."""

    def __init__(self, folder: Path) -> None:
        self._folder = folder
        self._robots: dict[tuple, Robot] = {}

    def get(
        self, name: str, lock_joints: tuple[str, ...] | None = None, friction: bool = False
    ) -> Robot:
        key = (name, lock_joints, friction)
        if key not in self._robots:
            source: str | Path = name
            if friction:
                entry = resolve_robot(name)
                target = self._folder / f"{name}_friction.urdf"
                source = write_with_friction(entry.path, target)
                # A file has no default locks; keep the named robot's (the panda's fingers).
                lock_joints = entry.lock_joints if lock_joints is None else lock_joints
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # double_pendulum's notes; tested on their own
                self._robots[key] = load_robot(source, lock_joints)
        return self._robots[key]


@pytest.fixture(scope="session")
def robots(tmp_path_factory: pytest.TempPathFactory) -> RobotCache:
    """Session cache of loaded robots: ``robots.get("panda", friction=True)``."""
    return RobotCache(tmp_path_factory.mktemp("urdf"))


@pytest.fixture(
    scope="session",
    params=[(name, friction) for name in ARMS for friction in (False, True)],
    ids=lambda p: p[0] + ("+friction" if p[1] else ""),
)
def arm(request: pytest.FixtureRequest, robots: RobotCache) -> Robot:
    """Every arm of ARMS, as shipped and with nonzero viscous and Coulomb friction."""
    name, friction = request.param
    return robots.get(name, friction=friction)


def random_states(
    model: pin.Model, count: int, seed: int, speed: float = 2.0
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Seeded (q, dq, dq_r, ddq_r): joint coordinates in [-π, π], rates in [-speed, speed]."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
        dq, dq_r, ddq_r = rng.uniform(-speed, speed, (3, model.nv))
        states.append((q, dq, dq_r, ddq_r))
    return states


def mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """M(q) from crba, which fills the upper triangle only."""
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def reference_torque_terms(
    robot: Robot, data: pin.Data, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray, ddq_r: np.ndarray
) -> list[np.ndarray]:
    """The terms of M ddq_r + C(q, dq) dq_r + g + damping dq + coulomb sign(dq)."""
    model = robot.model
    C = pin.computeCoriolisMatrix(model, data, q, dq)
    return [
        mass_matrix(model, data, q) @ ddq_r,
        C @ dq_r,
        pin.computeGeneralizedGravity(model, data, q).copy(),
        robot.damping * dq + robot.coulomb * np.sign(dq),
    ]


def relative_error(value: np.ndarray, terms: list[np.ndarray]) -> float:
    """max |value - sum(terms)| over the largest term, so cancellation cannot hide errors."""
    scale = max(float(np.abs(t).max()) for t in terms)
    return float(np.abs(value - sum(terms)).max()) / scale


@pytest.fixture
def write_urdf(tmp_path: Path) -> Callable[[str, str], Path]:
    """Write a small URDF text to ``tmp_path/<name>.urdf`` and return its path."""

    def write(name: str, text: str) -> Path:
        path = tmp_path / f"{name}.urdf"
        path.write_text(text)
        return path

    return write


# The vendor corpus: name -> (joints tracked, joints locked by default). pybullet's and
# airo-models' arms are skipped, with the reason, when the package is absent.
VENDOR_ARMS: dict[str, tuple[int, tuple[str, ...]]] = {
    "kelly_2dof": (2, ()),
    "panda": (7, ("panda_finger_joint1", "panda_finger_joint2")),
    "ur3": (6, ()),
    "ur5": (6, ()),
    "ur10": (6, ()),
    "double_pendulum": (2, ()),
    "double_pendulum_continuous": (2, ()),
    "so100": (5, ("gripper",)),
    "so101": (5, ("gripper",)),
    "finger_edu": (3, ()),
    "talos_left_arm": (7, ()),
    "z1": (6, ("jointGripper",)),
    "xarm7": (7, ()),
    "kinova": (6, ()),
    "asr_twodof": (2, ()),
    "kuka_iiwa": (7, ()),
    "franka_panda": (7, ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm6": (6, ()),
    "xarm6_gripper": (
        6,
        (
            "drive_joint",
            "left_finger_joint",
            "left_inner_knuckle_joint",
            "right_outer_knuckle_joint",
            "right_finger_joint",
            "right_inner_knuckle_joint",
        ),
    ),
    "ur3e": (6, ()),
    "ur5e": (6, ()),
}


class VendorArm(NamedTuple):
    name: str
    path: Path
    nv: int
    locked: tuple[str, ...]


@pytest.fixture(params=sorted(VENDOR_ARMS))
def vendor_arm(request: pytest.FixtureRequest) -> VendorArm:
    """Each arm of the corpus, as shipped (skipped if its package is not installed)."""
    from arsmc.catalog import known_robots

    name = request.param
    known = known_robots()
    if name not in known:
        package = {
            "kuka_iiwa": "pybullet",
            "franka_panda": "pybullet",
            "xarm6": "pybullet",
            "xarm6_gripper": "pybullet",
            "ur3e": "airo-models",
            "ur5e": "airo-models",
        }
        pytest.skip(f"{name}: {package.get(name, 'example-robot-data')} is not installed")
    nv, locked = VENDOR_ARMS[name]
    return VendorArm(name, known[name].path, nv, locked)


# The paper's arm at 1 kHz with gains its sampled loop realizes (docs/decisions.md §14).
REALIZABLE = {"estimator": "observer", "Kp": [40.0, 20.0], "KD": [0.28, 0.13]}
ON_THE_REFERENCE = [np.pi / 2, 1.0]  # q_d(0) of the paper's reference


def sampled_paper(
    sensors: dict | None = None,
    actuators: dict | None = None,
    duration: float = 0.5,
    plant: dict | None = None,
    controller: dict | None = None,
) -> dict:
    """A sampled run of the paper's arm from q_d(0) with the realizable gains (plus
    ``controller``'s keys), optional [sensors] / [actuators] and ``plant``'s keys."""
    scenario = {
        "plant": {"q0": ON_THE_REFERENCE, **(plant or {})},
        "controller": {**REALIZABLE, **(controller or {})},
        "simulator": {"mode": "sampled", "control_dt": 1e-3, "duration": duration},
    }
    if sensors:
        scenario["sensors"] = sensors
    if actuators:
        scenario["actuators"] = actuators
    return scenario
