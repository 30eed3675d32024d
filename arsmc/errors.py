"""The exceptions of arsmc: one root, specific subclasses that carry the offending values.

Every error that bad input can cause derives from :class:`ArsmcError`; the command
line turns it into one line on stderr and exit status 2. Anything else is a bug.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class ArsmcError(Exception):
    """Root of every error arsmc raises on bad input or a failed run."""


class RobotFileError(ArsmcError, ValueError):
    """A robot description that cannot be read: missing file, malformed XML.

    Attributes:
        path: The file that was read.
        reason: What is wrong with it.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class UnsupportedRobotError(RobotFileError):
    """A valid URDF that describes something other than a fixed-base serial arm."""


class InvalidInertiaError(RobotFileError):
    """A link whose mass or inertia is not physical.

    Attributes:
        link: Name of the offending link.
    """

    def __init__(self, path: str, link: str, reason: str) -> None:
        self.link = link
        super().__init__(path, f"link '{link}': {reason}")


class UnknownRobotError(ArsmcError, ValueError):
    """A robot name that is neither a file, a shipped robot nor an example-robot-data arm.

    Attributes:
        name: The name asked for.
        known: The names that would have worked.
    """

    def __init__(self, name: str, known: Iterable[str]) -> None:
        self.name = name
        self.known = sorted(known)
        super().__init__(
            f"unknown robot '{name}': not a file, and not one of {', '.join(self.known)}"
        )


class UnknownJointError(ArsmcError, ValueError):
    """A joint name that the model does not have.

    Attributes:
        joint: The name asked for.
        known: The model's movable joints.
    """

    def __init__(self, path: str, joint: str, known: Iterable[str]) -> None:
        self.path = path
        self.joint = joint
        self.known = list(known)
        super().__init__(
            f"{path}: no joint '{joint}' to lock; the movable joints are {', '.join(self.known)}"
        )


class ConfigError(ArsmcError, ValueError):
    """A configuration value that is missing, unknown or out of range.

    Attributes:
        key: Dotted path of the offending key (``controller.Kp``).
        reason: What was expected and what was got.
        source: The file the value came from, if any.
    """

    def __init__(self, key: str, reason: str, source: str | None = None) -> None:
        self.key = key
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key}: {reason}")


class OracleUnavailableError(ConfigError):
    """The ``oracle`` estimator was chosen for a plant that cannot hand over the perturbation."""


class RealizabilityError(ConfigError):
    """A sampled controller whose acceleration feedback loop cannot be stable.

    Attributes:
        bound: The quantity that must stay below one (``max |eig(M^-1 K_D)|``).
    """

    def __init__(self, key: str, reason: str, bound: float) -> None:
        self.bound = bound
        super().__init__(key, reason)


class SimulationDivergedError(ArsmcError, RuntimeError):
    """A run whose state left the finite range or exceeded the divergence bound.

    Attributes:
        time: Simulation time at which it was detected [s].
        joint: Name of the first offending joint.
        value: The offending value.
        result: What was computed up to that time (a ``SimulationResult``), if kept.
    """

    def __init__(self, time: float, joint: str, quantity: str, value: float) -> None:
        self.time = time
        self.joint = joint
        self.quantity = quantity
        self.value = value
        self.result: Any = None  # the partial SimulationResult, set by simulate()
        super().__init__(
            f"run diverged at t = {time:.4f} s: {quantity} of joint '{joint}' is {value:.4g}"
        )


class ViewerError(ArsmcError, RuntimeError):
    """The live viewer could not be started or stopped answering.

    Attributes:
        reason: What went wrong (a port in use, a server that did not start in time).
        port: The web port asked for, if any.
    """

    def __init__(self, reason: str, port: int | None = None) -> None:
        self.reason = reason
        self.port = port
        super().__init__(f"viewer: {reason}")


class StudyError(ConfigError):
    """A study file (``arsmc sweep``) that is malformed: unknown key, bad axis, bad value.

    Attributes:
        key: Dotted path of the offending key (``axis.2.num``, ``study.samples``).
        reason: What was expected and what was got.
        source: The study file, if any.
    """


class SweepError(ArsmcError, RuntimeError):
    """A sweep that cannot go on: a folder made by another study, an executor that fails.

    Attributes:
        reason: What went wrong.
        path: The sweep folder concerned, if any.
    """

    def __init__(self, reason: str, path: str | None = None) -> None:
        self.reason = reason
        self.path = None if path is None else str(path)
        where = f"{self.path}: " if self.path else ""
        super().__init__(f"{where}{reason}")
