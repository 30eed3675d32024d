"""The objects of one batch of runs (:class:`Experiment`), as
:func:`arsmc.run.simulation.build` makes them from a scenario, and the law a scenario
names (:func:`make_controller`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control.base import Controller
from ..control.sensors import Actuators, Sensors
from ..core.errors import ConfigError
from ..model.basis import ParameterBasis
from ..model.robot import Robot
from ..signals import references as refs
from ..sim.lockstep import Trajectory, run_batch
from ..sim.plant import Plant
from ..sim.settings import SimulatorSettings

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["Experiment", "make_controller"]


@dataclass
class Experiment:
    """The objects of one batch of runs, built from a scenario.

    Attributes:
        scenario: The complete scenario (plain dictionary, defaults included).
        robot, plant, controller, reference, settings: What :func:`run_batch` needs.
        q0: Initial configurations (B, nq). dq0: initial velocities (B, nv).
        basis: The controller's parameter basis, for the adaptive laws.
        info: Labels for the result (names, λ_min, ...).
        config: The typed scenario (every section's dataclass).
        sensors: The encoder pipeline of a sampled run (None: continuous mode).
        actuators: The drives of a sampled run: delay, torque step, saturation (None:
            continuous mode).
    """

    scenario: dict[str, Any]
    robot: Robot
    plant: Plant
    controller: Controller
    reference: refs.Reference
    settings: SimulatorSettings
    q0: np.ndarray
    dq0: np.ndarray
    basis: ParameterBasis | None = None
    info: dict[str, Any] = field(default_factory=dict)
    sensors: Sensors | None = None
    actuators: Actuators | None = None
    config: Scenario | None = None

    def run(self, progress: Callable[[int, int], None] | None = None) -> Trajectory:
        """Integrate the batch (:func:`~arsmc.sim.lockstep.run_batch`)."""
        return run_batch(
            *self._loop(),
            progress,
            sensors=self.sensors,
            actuators=self.actuators,
            rescale=self.rescaled_controller,
        )

    def rescaled_controller(self, factors: dict[str, float]) -> Controller:
        """The same law with some feedback gains (``{"Kp": 0.5}``) scaled, for the
        realizability search (:mod:`arsmc.sim.realizability`)."""
        from ..sim.realizability import FEEDBACK_GAINS

        if self.config is None:
            raise TypeError("rescaled_controller needs an Experiment made by build()")
        config = self.config.controller
        keys = config.options()
        scaled = {
            k: np.asarray(getattr(config, k), dtype=float) * factors[k]
            for k in FEEDBACK_GAINS
            if k in keys and k in factors and getattr(config, k) is not None
        }
        rescaled = dataclasses.replace(
            self.config, controller=dataclasses.replace(config, **scaled)
        )
        return make_controller(rescaled, self.robot, self.controller.batch)

    def sampled_controller(self):
        """The law as a digital controller for this batch
        (:class:`~arsmc.sim.digital.SampledController`), its realizability checked."""
        from ..sim.lockstep import sampled_controller

        return sampled_controller(
            *self._loop(), self.sensors, self.actuators, self.rescaled_controller
        )

    def _loop(self) -> tuple[Robot, Plant, Controller, refs.Reference, SimulatorSettings, Any, Any]:
        """What a loop over this batch is made of, in the order run_batch and
        sampled_controller take it: robot, plant, law, reference, settings, q0, dq0."""
        return (
            self.robot,
            self.plant,
            self.controller,
            self.reference,
            self.settings,
            self.q0,
            self.dq0,
        )


def make_controller(
    scenario: Scenario, robot: Robot, batch: int, theta0: np.ndarray | None = None
) -> Controller:
    """The law ``controller.name`` names, built from its configuration.

    Raises:
        ConfigError: Per-run θ̂(0) for a law without θ̂.
    """
    law: Any = scenario.law
    if theta0 is None:
        controller = law(robot, scenario.controller, batch=batch)
    elif "theta0" not in law.Config.options():
        raise ConfigError("controller.theta0", f"the {law.name} law has no θ̂ to start")
    else:
        start = np.asarray(theta0, dtype=float)
        controller = law(robot, scenario.controller, batch=batch, theta0=start)
    if getattr(scenario.controller, "physical", False):
        controller.keep_physical()  # adds the witness φ to the state before z(0) is made
    clip_at = getattr(controller, "clip_at", None)
    if clip_at is not None and scenario.plant.saturation:  # the integral's anti-windup
        clip_at(robot.effort_limit)
    return controller
