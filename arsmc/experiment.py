"""From a scenario to a result: build the robot, plant, controller and reference, run.

:func:`build` turns a resolved scenario (:mod:`arsmc.scenario`) into the objects of a
run; :func:`simulate` runs it and returns a :class:`~arsmc.result.SimulationResult`.
The builder is the experimenter: it may read the URDF to set a nominal θ̂(0) or a
baseline's model, and it hands each object only what it is allowed to know.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import disturbances as dist
from . import references as refs
from .controllers import ADAPTIVE, CONTROLLERS, default_gains, scaled_model
from .controllers.base import Controller
from .errors import ConfigError, OracleUnavailableError, SimulationDivergedError
from .metrics import compute_metrics
from .parameters import ParameterBasis, base_parameters
from .payload import parse_plant_difference, plant_model, true_base_parameters
from .plant import Plant
from .result import SimulationResult
from .robot import Robot, load_robot
from .scenario import load_scenario, resolve
from .sensors import Actuators, Sensors, actuators_from, sensors_from
from .simulator import SimulatorSettings, Trajectory, run_batch

if TYPE_CHECKING:
    from .viz.server import LiveViewer

__all__ = ["Experiment", "build", "simulate", "to_result"]

_SIMULATOR_KEYS = (
    "mode",
    "integrator",
    "dt",
    "control_dt",
    "duration",
    "output_dt",
    "divergence_limit",
    "acceleration_cutoff",
    "realizability",
)
_GAIN_KEYS = ("Lambda", "beta", "Kp", "KD", "Kd", "Gamma", "gamma", "lambda_min")


@dataclass
class Experiment:
    """The objects of one batch of runs, built from a scenario.

    Attributes:
        scenario: The resolved scenario (plain dictionary).
        robot, plant, controller, reference, settings: What :func:`run_batch` needs.
        q0: Initial configurations (B, nq). dq0: initial velocities (B, nv).
        basis: The controller's parameter basis, for the adaptive laws.
        info: Labels for the result (names, λ_min, unused keys, ...).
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

    def run(self, progress: Callable[[int, int], None] | None = None) -> Trajectory:
        """Integrate the batch (:func:`~arsmc.simulator.run_batch`)."""
        return run_batch(
            self.robot,
            self.plant,
            self.controller,
            self.reference,
            self.settings,
            self.q0,
            self.dq0,
            progress,
            sensors=self.sensors,
            actuators=self.actuators,
            rescale=self.rescaled_controller,
        )

    def rescaled_controller(self, factors: dict[str, float]) -> Controller:
        """The same law with some feedback gains (``{"Kp": 0.5}``) scaled, for the
        realizability search (:mod:`arsmc.realizability`)."""
        from .realizability import FEEDBACK_GAINS
        from .scenario import apply_overrides

        name = self.info["controller"]
        accepted = set(inspect.signature(CONTROLLERS[name].__init__).parameters)
        gains = default_gains(self.robot, name, getattr(self.controller, "theta0", None))
        gains.update(self.scenario.get("controller", {}))
        scaled = [
            f"controller.{k}={(np.asarray(gains[k], dtype=float) * factors[k]).tolist()}"
            for k in FEEDBACK_GAINS
            if k in gains and k in accepted and k in factors
        ]
        return build(
            apply_overrides(self.scenario, scaled), batch=self.controller.batch, robot=self.robot
        ).controller

    def sampled_controller(self):
        """The law as a digital controller for this batch
        (:class:`~arsmc.digital.SampledController`), its realizability checked."""
        from .simulator import sampled_controller

        return sampled_controller(
            self.robot,
            self.plant,
            self.controller,
            self.reference,
            self.settings,
            self.q0,
            self.dq0,
            self.sensors,
            self.actuators,
            self.rescaled_controller,
        )


def _vector(key: str, value, nv: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(nv, float(array))
    if array.shape != (nv,):
        raise ConfigError(key, f"expected {nv} values (one per joint), got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(key, "values must be finite")
    return array


def _terms(key: str, value, nv: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim <= 1:
        array = _vector(key, array, nv).reshape(nv, 1)
    if array.ndim != 2 or array.shape[0] != nv:
        raise ConfigError(key, f"expected {nv} rows (one per joint), got shape {array.shape}")
    return array


def _basis(robot: Robot, name: str) -> ParameterBasis:
    from .paper import paper_basis

    if name == "auto":
        name = "paper" if robot.name == "kelly_2dof" else "base"
    if name == "paper":
        try:
            return paper_basis(robot)
        except ValueError as exc:
            raise ConfigError("controller.basis", str(exc)) from None
    if name in ("base", "base-split"):
        return base_parameters(robot, split_gravity=name == "base-split")
    raise ConfigError("controller.basis", f"expected auto, paper, base or base-split, got '{name}'")


def _disturbance(plant: dict[str, Any], nv: int) -> dist.Disturbance:
    kind = plant.get("disturbance", "none")
    if kind == "none":
        return dist.NoDisturbance(nv)
    if kind == "paper":
        if nv != 2:
            raise ConfigError(
                "plant.disturbance", f"'paper' is eq. (21) for 2 joints, the robot has {nv}"
            )
        return dist.paper_disturbance()
    if kind == "step":
        if "disturbance_amplitude" not in plant:
            raise ConfigError("plant.disturbance_amplitude", "a step disturbance needs its torques")
        amplitude = _vector("plant.disturbance_amplitude", plant["disturbance_amplitude"], nv)
        return dist.Step(amplitude, onset=float(plant.get("disturbance_onset", 0.0)))
    if kind == "sines":
        for key in ("disturbance_amplitude", "disturbance_omega"):
            if key not in plant:
                raise ConfigError(f"plant.{key}", "a sines disturbance needs it")
        amplitude = _terms("plant.disturbance_amplitude", plant["disturbance_amplitude"], nv)
        omega = np.broadcast_to(
            _terms("plant.disturbance_omega", plant["disturbance_omega"], nv), amplitude.shape
        )
        phase = np.broadcast_to(
            _terms("plant.disturbance_phase", plant.get("disturbance_phase", 0.0), nv),
            amplitude.shape,
        )
        return dist.SumOfSines(amplitude, omega, phase)
    if kind == "function":
        if "disturbance_function" not in plant:
            raise ConfigError("plant.disturbance_function", "needed for disturbance = 'function'")
        spec = plant["disturbance_function"]
        return dist.FunctionDisturbance(nv, dist.load_function(spec), spec)
    raise ConfigError(
        "plant.disturbance", f"expected none, paper, step, sines or function, got '{kind}'"
    )


def _reference(robot: Robot, section: dict[str, Any], q0, duration: float) -> refs.Reference:
    nv = robot.nv
    kind = section.get("kind", "sinusoid")
    if kind == "paper":
        if nv != 2:
            raise ConfigError(
                "reference.kind", f"'paper' is eq. (20) for 2 joints, the robot has {nv}"
            )
        omega = float(section.get("omega", 1.0))
        if not omega > 0:
            raise ConfigError("reference.omega", f"must be positive, got {omega}")
        return refs.paper_reference(omega)
    if kind == "sinusoid":
        amplitude = _vector("reference.amplitude", section.get("amplitude", 0.3), nv)
        offset = section.get("offset")
        if offset is None:
            # about the neutral posture, pulled inside the limits by the amplitude plus 0.1 rad
            low = robot.position_lower + amplitude + 0.1
            high = robot.position_upper - amplitude - 0.1
            offset = np.clip(np.zeros(nv), low, np.maximum(low, high))
        return refs.Sinusoid(
            offset=_vector("reference.offset", offset, nv),
            amplitude=amplitude,
            omega=_vector("reference.omega", section.get("omega", 1.0), nv),
            phase=_vector("reference.phase", section.get("phase", 0.0), nv),
        )
    if kind == "quintic":
        if "goal" not in section:
            raise ConfigError("reference.goal", "a quintic reference needs its goal")
        start = section.get("start", q0)
        if start is None:
            start = np.zeros(nv)
        return refs.Quintic(
            _vector("reference.start", start, nv),
            _vector("reference.goal", section["goal"], nv),
            float(section.get("duration", 0.5 * duration)),
        )
    if kind == "waypoints":
        if "file" not in section:
            raise ConfigError("reference.file", "a waypoints reference needs its CSV file")
        return refs.Waypoints.from_csv(section["file"], nv)
    if kind == "hold":
        position = section.get("position", q0 if q0 is not None else np.zeros(nv))
        return refs.Hold(_vector("reference.position", position, nv))
    raise ConfigError(
        "reference.kind", f"expected paper, sinusoid, quintic, waypoints or hold, got '{kind}'"
    )


def _settings(section: dict[str, Any]) -> SimulatorSettings:
    values = {k: section[k] for k in _SIMULATOR_KEYS if k in section}
    return SimulatorSettings(**values)


def build(
    scenario: dict[str, Any],
    *,
    batch: int = 1,
    robot: Robot | None = None,
    q0: np.ndarray | None = None,
    theta0: np.ndarray | None = None,
    disturbance_scale: np.ndarray | None = None,
) -> Experiment:
    """The objects of a run (or of B runs that differ only in the per-run arrays).

    Args:
        scenario: A resolved scenario (:func:`arsmc.scenario.resolve`).
        batch: Number of runs B.
        robot: The robot, if already loaded (must match the scenario's).
        q0: Per-run initial joint coordinates (B, nv), overriding ``plant.q0``.
        theta0: Per-run θ̂(0) (B, p), overriding ``controller.theta0``.
        disturbance_scale: Per-run factor on τ_d (B,), times ``plant.disturbance_scale``.

    Raises:
        ConfigError: Any inconsistent or invalid setting, naming its key.
    """
    section = {
        name: dict(scenario.get(name, {}))
        for name in ("robot", "plant", "reference", "controller", "simulator", "metrics")
    }
    if robot is None:
        lock = section["robot"].get("lock_joints")
        robot = load_robot(
            section["robot"].get("source", "kelly_2dof"), None if lock is None else tuple(lock)
        )
    nv = robot.nv
    settings = _settings(section["simulator"])
    plant_cfg, ctrl_cfg = section["plant"], section["controller"]

    scale = float(plant_cfg.get("disturbance_scale", 1.0))
    per_run = np.ones(batch) if disturbance_scale is None else np.asarray(disturbance_scale, float)
    difference = parse_plant_difference(plant_cfg, robot.model)
    true_model = None if difference is None else plant_model(robot.model, difference)
    plant = Plant(
        robot,
        model=true_model,
        batch=batch,
        coulomb=plant_cfg.get("coulomb"),
        coulomb_smoothing=float(plant_cfg.get("coulomb_smoothing", 0.0)),
        disturbance=_disturbance(plant_cfg, nv),
        disturbance_scale=scale * per_run,
        saturate=bool(plant_cfg.get("saturation", False)),
        perturbation=plant_cfg.get("perturbation", "lumped"),
    )
    plant.supplies_perturbation = bool(plant_cfg.get("report_perturbation", True))

    q0_coords = None if plant_cfg.get("q0") is None else _vector("plant.q0", plant_cfg["q0"], nv)
    reference = _reference(robot, section["reference"], q0_coords, settings.duration)
    if q0_coords is None:
        q0_coords = reference.sample(0.0)[0]
    dq0_coords = _vector("plant.dq0", plant_cfg.get("dq0", 0.0), nv)
    coords = np.broadcast_to(q0_coords if q0 is None else np.asarray(q0, float), (batch, nv))
    q0_config = np.array([robot.configuration(row) for row in coords])
    dq0 = np.broadcast_to(dq0_coords, (batch, nv)).copy()

    name = ctrl_cfg.get("name", "arsmc")
    if name not in CONTROLLERS:
        raise ConfigError(
            "controller.name", f"expected one of {', '.join(CONTROLLERS)}, got '{name}'"
        )
    cls: Any = CONTROLLERS[name]  # each law's constructor takes its own gains
    info: dict[str, Any] = {"controller": name, "joint_names": list(robot.joint_names)}
    kwargs: dict[str, Any] = {"batch": batch}
    basis = None
    if name in ADAPTIVE:
        basis = _basis(robot, ctrl_cfg.get("basis", "auto"))
        start = ctrl_cfg.get("theta0", "nominal")
        if theta0 is not None:
            start = np.asarray(theta0, dtype=float)
        elif isinstance(start, str):
            if start != "nominal":
                raise ConfigError(
                    "controller.theta0", f"expected a list or 'nominal', got '{start}'"
                )
            start = basis.values * float(ctrl_cfg.get("theta0_scale", 1.0))
        kwargs.update(
            basis=basis,
            theta0=start,
            coulomb_smoothing=float(ctrl_cfg.get("coulomb_smoothing", 0.0)),
        )
        info.update(
            basis=basis.name, parameter_names=list(basis.names), theta_true=basis.values.tolist()
        )
        if true_model is not None:
            truth, residual = true_base_parameters(robot, basis, true_model)
            info.update(theta_true=truth.tolist(), theta_true_residual=residual)
    elif name in ("computed-torque", "pd-gravity"):
        factor = float(ctrl_cfg.get("model_error", 1.2))
        if not (math.isfinite(factor) and factor > 0):
            raise ConfigError("controller.model_error", f"must be positive, got {factor}")
        kwargs["nominal"] = scaled_model(robot.model, factor)
        info["model_error"] = factor
    accepted = set(inspect.signature(cls.__init__).parameters)
    gains = default_gains(robot, name, kwargs.get("theta0"))
    gains.update({k: ctrl_cfg[k] for k in _GAIN_KEYS if k in ctrl_cfg})
    for key in ("estimator", "observer_gain", "F0"):
        if key in ctrl_cfg:
            gains[key] = ctrl_cfg[key]
    unused = sorted(k for k in gains if k not in accepted)
    kwargs.update({k: v for k, v in gains.items() if k in accepted})
    controller = cls(robot, **kwargs)
    if bool(ctrl_cfg.get("physical", False)):
        if name not in ADAPTIVE:
            raise ConfigError(
                "controller.physical", f"only for the adaptive laws ({', '.join(ADAPTIVE)})"
            )
        controller.keep_physical()
        info["theta0_physical_distance"] = controller.theta0_distance.tolist()
    if controller.needs_perturbation and not plant.supplies_perturbation:
        raise OracleUnavailableError(
            "controller.estimator",
            "the 'oracle' estimator needs the true perturbation F̃ and this plant does not "
            "report it (plant.report_perturbation = false); use estimator = 'observer'",
        )
    info.update(
        unused_keys=unused,
        estimator=getattr(controller, "estimator", None),
        lambda_min=getattr(controller, "lambda_min", None),
        effort_limit=[float(x) for x in robot.effort_limit],
    )
    sensors = sensors_from(scenario.get("sensors"), robot)
    actuators = actuators_from(scenario.get("actuators"), robot, plant.saturate)
    if settings.mode == "continuous":
        for section in ("sensors", "actuators"):
            if scenario.get(section):
                key = next(iter(scenario[section]))
                raise ConfigError(
                    f"{section}.{key}",
                    "sensors and actuators act in sampled mode only "
                    "(simulator.mode = 'sampled'); continuous mode sees the exact state",
                )
    return Experiment(
        scenario,
        robot,
        plant,
        controller,
        reference,
        settings,
        q0_config,
        dq0,
        basis,
        info,
        sensors,
        actuators,
    )


def to_result(experiment: Experiment, trajectory: Trajectory, run: int = 0) -> SimulationResult:
    """The :class:`SimulationResult` of run ``run`` of a batch, with its metrics."""
    robot, controller = experiment.robot, experiment.controller
    tr = trajectory
    q = tr.q[run]
    if robot.nq == robot.nv:
        coords = q
    else:
        coords = np.array(
            [
                robot.coordinates(row) if np.all(np.isfinite(row)) else np.full(robot.nv, np.nan)
                for row in q
            ]
        )
    z = tr.z[run]
    parts = controller.parts(z)
    info = dict(experiment.info)
    if robot.nq != robot.nv:
        info["q_coordinates"] = coords
    result = SimulationResult(
        t=tr.t,
        q=q,
        dq=tr.dq[run],
        ddq=tr.ddq[run],
        tau=tr.tau[run],
        q_d=tr.reference[:, 0],
        dq_d=tr.reference[:, 1],
        ddq_d=tr.reference[:, 2],
        S=tr.S[run],
        theta_hat=parts.get("theta_hat", np.zeros((len(tr.t), 0))),
        F_est=parts.get("F_est", np.zeros((len(tr.t), 0))),
        perturbation=tr.perturbation[run],
        disturbance=tr.disturbance[run],
        controller_state=z,
        scenario=experiment.scenario,
        info=info,
    )
    if np.isfinite(tr.diverged_at[run]):
        result.status = "diverged"
        result.message = f"diverged at t = {tr.diverged_at[run]:.4f} s: {tr.diverged_reason[run]}"
    result.metrics = compute_metrics(
        result.t,
        coords - result.q_d,
        result.tau,
        result.S,
        robot.effort_limit,
        tail=float(experiment.scenario.get("metrics", {}).get("tail", 0.5)),
        theta_hat=result.theta_hat,
        theta_true=info.get("theta_true"),
    )
    result.metrics["status"] = result.status
    return result


def simulate(
    scenario: dict[str, Any] | str | Path | None = None,
    *,
    overrides: list[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
    raise_on_divergence: bool = True,
    live: LiveViewer | None = None,
    speed: float | None = None,
    live_options: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run one scenario.

    Args:
        scenario: A scenario dictionary (merged over its robot's defaults), a TOML path,
            or None for the paper's case (a).
        overrides: ``SECTION.KEY=VALUE`` strings, as the CLI's ``--set``.
        progress: Called as progress(step, steps).
        raise_on_divergence: Raise :class:`SimulationDivergedError` (carrying the partial
            result as ``.result``) when the run diverges; else return it marked.
        live: A viewer (:func:`arsmc.viz.start_viewer`) to watch the run in while it
            runs; when it ends the page replays the whole run.
        speed: Pace the run to this many times real time (1.0: real time); None for as
            fast as it goes. Only with ``live``.
        live_options: More options of the live stream
            (:class:`arsmc.viz.live.LiveStream`: ``error_bound``, ``fps``, ...).
    """
    if live is None and (speed is not None or live_options):
        raise ConfigError(
            "speed", "pacing and live options need a viewer: simulate(..., live=viewer)"
        )
    if isinstance(scenario, (str, Path)) or scenario is None:
        resolved = load_scenario(scenario, overrides)
    else:
        from .scenario import apply_overrides

        resolved = resolve(apply_overrides(scenario, overrides or []))
    experiment = build(resolved)
    if live is None:
        trajectory = experiment.run(progress)
        result = to_result(experiment, trajectory)
    else:
        from .viz.live import watch_run

        with watch_run(live, experiment, speed, progress, **(live_options or {})) as monitor:
            trajectory = experiment.run(monitor)
            result = to_result(experiment, trajectory)
            monitor.finish(result)
    if result.status == "diverged" and raise_on_divergence:
        t_div = float(trajectory.diverged_at[0])
        index = int(np.argmax(~np.isfinite(result.t) | (result.t >= t_div))) - 1
        dq = result.dq[max(index, 0)]
        joint = int(np.nanargmax(np.abs(dq))) if np.isfinite(dq).any() else 0
        error = SimulationDivergedError(
            t_div,
            experiment.robot.joint_names[joint],
            "speed",
            float(np.abs(dq[joint])) if np.isfinite(dq).any() else np.nan,
        )
        error.result = result
        raise error
    return result
