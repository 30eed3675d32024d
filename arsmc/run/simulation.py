"""From a scenario to a result: build the robot, plant, controller and reference, run.

:func:`build` turns a resolved scenario (:mod:`arsmc.run.scenario`) into the objects of a
run; :func:`simulate` runs it and returns a :class:`~arsmc.run.result.SimulationResult`.
The builder is the experimenter: it may read the URDF to set a nominal θ̂(0) or a
baseline's model, and it hands each object only what it is allowed to know.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np

from ..control.base import Controller
from ..control.model_based import structure_note
from ..control.sensors import actuators_from, sensors_from
from ..core.errors import (
    ConfigError,
    OracleUnavailableError,
    RealizabilityError,
    SimulationDivergedError,
)
from ..core.notices import recorded
from ..model.parameters import base_parameters
from ..model.payload import (
    PLANT_MODEL_KEYS,
    parse_plant_difference,
    plant_model,
    true_base_parameters,
)
from ..model.robot import Robot
from ..signals import disturbances as dist
from ..signals import paper
from ..signals import references as refs
from ..signals.joint_ranges import fit_sinusoid, leaves_limits
from ..sim.lockstep import Trajectory
from ..sim.metrics import compute_metrics
from ..sim.plant import Plant
from ..sim.validation import check_run
from .confirmation import confirm_sampled
from .experiment import Experiment, make_controller
from .result import SimulationResult
from .scenario import apply_overrides, configure, load_scenario, resolve
from .sections import PlantConfig, ReferenceConfig
from .step_size import choose_step


class Watcher(Protocol):
    """What ``simulate(..., live=)`` takes: an object whose ``watch`` streams a run while
    it runs (:class:`arsmc.viz.LiveViewer` is one). The context it gives is the run's
    progress callback, and its ``finish(result)`` is called once the result is made."""

    def watch(
        self,
        experiment: Experiment,
        speed: float | None = None,
        progress: Callable[[int, int], None] | None = None,
        **options: Any,
    ) -> AbstractContextManager[Any]: ...


__all__ = [
    "Watcher",
    "build",
    "gains_chosen",
    "realizable_defaults",
    "run_metrics",
    "simulate",
    "to_result",
]


def _disturbance_peak(plant: Plant, duration: float) -> np.ndarray | None:
    """The largest |τ_d| per joint over the run (65 samples), None without one.

    A disturbance that is the user's own function is not sampled ahead of its run (it may
    keep state, read a file or wait on something; it is called as the run reaches each
    time): None, and the structure note counts the friction alone.
    """
    if plant.disturbance.is_zero or isinstance(plant.disturbance, dist.FunctionDisturbance):
        return None
    times = np.linspace(0.0, duration, 65)
    peak = np.max([np.abs(plant.disturbance(float(t))) for t in times], axis=0)
    return peak * float(np.max(np.abs(plant.disturbance_scale)))


def make_disturbance(config: PlantConfig, nv: int) -> dist.Disturbance:
    """The disturbance τ_d that ``[plant]`` describes."""
    kind = config.disturbance
    if kind == "none":
        return dist.NoDisturbance(nv)
    if kind == "paper":
        return paper.disturbance(nv)
    if kind == "step":
        amplitude = np.asarray(config.disturbance_amplitude)
        if amplitude.shape != (nv, 1):
            raise ConfigError(
                "plant.disturbance_amplitude",
                f"a step takes one torque per joint, got shape {amplitude.shape}",
            )
        return dist.Step(amplitude[:, 0], onset=float(config.disturbance_onset or 0.0))
    if kind == "sines":
        amplitude = np.asarray(config.disturbance_amplitude)
        try:
            omega = np.broadcast_to(np.asarray(config.disturbance_omega), amplitude.shape)
            phase = np.broadcast_to(np.asarray(config.disturbance_phase), amplitude.shape)
        except ValueError:
            raise ConfigError(
                "plant.disturbance_omega",
                f"frequencies and phases must match the amplitudes' shape {amplitude.shape}",
            ) from None
        return dist.SumOfSines(amplitude, omega, phase)
    spec = str(config.disturbance_function)  # "function"
    return dist.FunctionDisturbance(nv, dist.load_function(spec), spec)


def make_reference(
    robot: Robot,
    config: ReferenceConfig,
    q0: np.ndarray | None,
    duration: float,
    notes: list[str] | None = None,
) -> refs.Reference:
    """The reference q_d(t) that ``[reference]`` describes; q0 fills start and position.

    A sinusoid's (or an excitation's) amplitude and offset that are not given are fitted
    inside each joint's range (:func:`arsmc.signals.joint_ranges.fit_sinusoid`); what was fitted
    is appended to ``notes``.
    """
    notes = [] if notes is None else notes
    nv = robot.nv
    kind = config.kind
    if kind == "paper":
        return paper.reference(nv, float(cast(float, config.omega)))
    if kind == "sinusoid":
        amplitude, offset, fitted = fit_sinusoid(robot, config.amplitude, config.offset)
        notes.extend(fitted)
        return refs.Sinusoid(
            offset=np.asarray(offset, dtype=float),
            amplitude=amplitude,
            omega=np.asarray(config.omega),
            phase=np.asarray(config.phase),
        )
    if kind == "excitation":
        return _excitation(robot, config)
    if kind == "cartesian":
        from ..signals.task_reference import from_config

        return from_config(robot, config, q0, notes)
    if kind == "file":
        from .bags import file_reference

        return file_reference(str(config.file), robot, config.topic)
    here = np.zeros(nv) if q0 is None else q0
    if kind == "quintic":
        start = here if config.start is None else config.start
        motion = 0.5 * duration if config.duration is None else config.duration
        return refs.Quintic(np.asarray(start), np.asarray(config.goal), float(motion))
    if kind == "waypoints":
        return refs.Waypoints.from_csv(str(config.file), nv)
    return refs.Hold(np.asarray(here if config.position is None else config.position))


def _excitation(robot: Robot, config: ReferenceConfig) -> refs.Reference:
    """The Fourier series of lowest condition number
    (:func:`arsmc.signals.excitation.excitation`)."""
    from ..signals.excitation import excitation

    nv = robot.nv
    amplitude, offset, _ = fit_sinusoid(robot, config.amplitude, config.offset)
    omega = np.asarray(config.omega, dtype=float)
    reference, _ = excitation(
        robot,
        base_parameters(robot),
        offset=np.broadcast_to(np.asarray(offset, dtype=float), (nv,)),
        amplitude=amplitude,
        base_frequency=float(omega.flat[0]),
        harmonics=int(cast(int, config.harmonics)),
        candidates=int(cast(int, config.candidates)),
        seed=int(cast(int, config.seed)),
    )
    return reference


def _gains_used(controller, law_config) -> dict[str, Any]:
    """The law's gains as plain lists, for the settings line, metrics.json and result.npz."""
    keys = ("Lambda", "beta", "Kp", "KD", "Kd", "Gamma", "K", "gamma", "lambda_min")
    gains = {}
    for key in keys:
        value = getattr(law_config, key, None)
        if value is None:
            value = getattr(controller, key, None)
        if value is not None and not isinstance(value, str):
            gains[key] = np.asarray(value, dtype=float).tolist()
    Ki = getattr(law_config, "Ki", None)  # the baselines' integral action, when it acts
    if Ki is not None and np.any(np.asarray(Ki) > 0):
        gains["Ki"] = np.asarray(Ki, dtype=float).tolist()
    return gains


def build(
    scenario: dict[str, Any],
    *,
    batch: int = 1,
    robot: Robot | None = None,
    q0: np.ndarray | None = None,
    theta0: np.ndarray | None = None,
    disturbance_scale: np.ndarray | None = None,
    source: str | None = None,
) -> Experiment:
    """The objects of a run (or of B runs that differ only in the per-run arrays).

    Args:
        scenario: The user's scenario (:func:`arsmc.run.scenario.load_scenario`); each
            section is completed with its defaults here.
        batch: Number of runs B.
        robot: The robot, if already loaded (must match the scenario's).
        q0: Per-run initial joint coordinates (B, nv), overriding ``plant.q0``.
        theta0: Per-run θ̂(0) (B, p), overriding ``controller.theta0``.
        disturbance_scale: Per-run factor on τ_d (B,), times ``plant.disturbance_scale``.
        source: The scenario's file, for error messages.

    Raises:
        ConfigError: Any inconsistent or invalid setting, naming its key.
    """
    config, robot = configure(scenario, robot, source)
    nv = robot.nv
    plant_config, settings = config.plant, config.simulator
    check_run(settings, nv, batch, source)  # the record fits in memory, before it is made

    per_run = np.ones(batch) if disturbance_scale is None else np.asarray(disturbance_scale, float)
    given = {k: getattr(plant_config, k) for k in PLANT_MODEL_KEYS}
    difference = parse_plant_difference(
        {k: v for k, v in given.items() if v is not None}, robot.model
    )
    true_model = None if difference is None else plant_model(robot.model, difference)
    plant = Plant(
        robot,
        model=true_model,
        batch=batch,
        coulomb=plant_config.coulomb,
        coulomb_smoothing=plant_config.coulomb_smoothing,
        disturbance=make_disturbance(plant_config, nv),
        disturbance_scale=plant_config.disturbance_scale * per_run,
        saturate=plant_config.saturation,
        perturbation=plant_config.perturbation,
    )
    plant.supplies_perturbation = plant_config.report_perturbation

    reference_notes: list[str] = []
    reference = make_reference(
        robot, config.reference, plant_config.q0, settings.duration, reference_notes
    )
    for line in leaves_limits(robot, reference, settings.duration):
        warnings.warn(line, stacklevel=2)
    q0_coords = reference.sample(0.0)[0] if plant_config.q0 is None else plant_config.q0
    coords = np.broadcast_to(q0_coords if q0 is None else np.asarray(q0, float), (batch, nv))
    q0_config = np.array([robot.configuration(row) for row in coords])
    dq0 = np.broadcast_to(plant_config.dq0, (batch, nv)).copy()

    controller = make_controller(config, robot, batch, theta0)
    _check_oracle(controller, plant_config)
    limitation = structure_note(
        controller,
        robot,
        reference,
        settings.duration,
        coulomb=plant.coulomb,
        external=lambda: _disturbance_peak(plant, settings.duration),  # for a judged law only
    )
    if limitation:
        warnings.warn(limitation, stacklevel=2)

    info: dict[str, Any] = {
        "controller": controller.name,
        "robot_path": str(robot.path),
        "robot_hash": robot.content_hash,
        "gains": _gains_used(controller, config.controller),
    }
    if reference_notes:
        info["reference_notes"] = reference_notes
    if hasattr(reference, "frame"):  # a path of one frame (arsmc.signals.cartesian)
        info.update(task_frame=reference.frame, path_stretch=getattr(reference, "stretch", 1.0))
    basis = getattr(controller, "basis", None)
    if basis is not None:
        info.update(
            basis=basis.name, parameter_names=list(basis.names), theta_true=basis.values.tolist()
        )
        if true_model is not None:
            truth, residual = true_base_parameters(robot, basis, true_model)
            info.update(theta_true=truth.tolist(), theta_true_residual=residual)
    if getattr(controller, "projection", None) is not None:
        info["theta0_physical_distance"] = cast(Any, controller).theta0_distance.tolist()
    if hasattr(config.controller, "model_error"):
        info["model_error"] = config.controller.model_error
    info.update(
        estimator=getattr(controller, "estimator", None),
        lambda_min=getattr(controller, "lambda_min", None),
        effort_limit=[float(x) for x in robot.effort_limit],
    )
    user = resolve(scenario, source)  # what the user set, apart from the defaults
    sensors = sensors_from(user.get("sensors"), robot)
    actuators = actuators_from(user.get("actuators"), robot, plant.saturate)
    if settings.mode == "continuous":
        for section in ("sensors", "actuators"):
            if user.get(section):
                key = next(iter(user[section]))
                raise ConfigError(
                    f"{section}.{key}",
                    "sensors and actuators act in sampled mode only "
                    "(simulator.mode = 'sampled'); continuous mode sees the exact state",
                )
    return Experiment(
        config.to_dict(),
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
        config,
    )


def _check_oracle(controller: Controller, plant: PlantConfig) -> None:
    """An oracle needs a plant that hands over the true F̃ (decisions §3)."""
    if controller.needs_perturbation and not plant.report_perturbation:
        raise OracleUnavailableError(
            "controller.estimator",
            "the 'oracle' estimator needs the true perturbation F̃ and this plant does not "
            "report it (plant.report_perturbation = false); use estimator = 'observer'",
        )


def to_result(experiment: Experiment, trajectory: Trajectory, run: int = 0) -> SimulationResult:
    """The :class:`SimulationResult` of run ``run`` of a batch, with its metrics."""
    robot, tr = experiment.robot, trajectory
    q = tr.q[run]
    coords = _coordinates(robot, q, tr.reference[:, 0])  # q itself where nq = nv
    z = tr.z[run]
    parts = experiment.controller.parts(z)
    theta_hat = parts.get("theta_hat", np.zeros((len(tr.t), 0)))
    metrics = _metrics(experiment, tr, run, coords, theta_hat)
    diverged = metrics["status"] == "diverged"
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
        theta_hat=theta_hat,
        F_est=parts.get("F_est", np.zeros((len(tr.t), 0))),
        perturbation=tr.perturbation[run],
        disturbance=tr.disturbance[run],
        controller_state=z,
        q_coordinates=coords,
        joint_names=list(robot.joint_names),
        joint_units=list(robot.units),
        scenario=experiment.scenario,
        info=dict(experiment.info),
        status=metrics["status"],
        message=(
            f"diverged at t = {tr.diverged_at[run]:.4f} s: {tr.diverged_reason[run]}"
            if diverged
            else ""
        ),
    )
    result.metrics = metrics
    return result


def run_metrics(experiment: Experiment, trajectory: Trajectory, run: int = 0) -> dict[str, Any]:
    """The metrics of run ``run`` of a batch, as ``to_result(...).metrics`` has them,
    without building (and checking) its result: a sweep keeps only these, and the
    result's arrays and checks cost as much as the metrics themselves."""
    tr = trajectory
    coords = _coordinates(experiment.robot, tr.q[run], tr.reference[:, 0])
    theta_hat = experiment.controller.parts(tr.z[run]).get("theta_hat")
    return _metrics(experiment, tr, run, coords, theta_hat)


def _coordinates(robot: Robot, q: np.ndarray, q_d: np.ndarray) -> np.ndarray:
    """The joint coordinates of configurations ``q`` (``q`` itself where they are the
    same), each row the one nearest its reference row of ``q_d`` (a continuous joint's
    angle a turn away is the same angle)."""
    if robot.nq == robot.nv:
        return q
    return np.array(
        [
            robot.coordinates_near(row, row_d)
            if np.all(np.isfinite(row))
            else np.full(robot.nv, np.nan)
            for row, row_d in zip(q, q_d, strict=True)
        ]
    )


def _metrics(
    experiment: Experiment,
    tr: Trajectory,
    run: int,
    coords: np.ndarray,
    theta_hat: np.ndarray | None,
) -> dict[str, Any]:
    """What :func:`to_result` and :func:`run_metrics` give as a run's metrics."""
    robot, info = experiment.robot, experiment.info
    metrics = compute_metrics(
        tr.t,
        coords - tr.reference[:, 0],
        tr.tau[run],
        tr.S[run],
        robot.effort_limit,
        tail=experiment.config.metrics.tail if experiment.config else 0.5,
        theta_hat=theta_hat,
        theta_true=info.get("theta_true"),
    )
    metrics["status"] = "diverged" if np.isfinite(tr.diverged_at[run]) else "ok"
    if "task_frame" in info:  # a Cartesian reference: its frame's errors too
        from ..sim.task_metrics import task_metrics

        metrics.update(
            task_metrics(
                robot, info["task_frame"], tr.t, coords, tr.reference[:, 0], metrics["tail"]
            )
        )
    metrics["joint_units"] = [str(unit) for unit in robot.units]
    metrics["gains"] = info.get("gains", {})
    return metrics


def gains_chosen(experiment: Experiment, given: dict) -> bool:
    """Whether the law's feedback gains were chosen (by the user in ``given``, or by
    the paper on its arm) rather than defaults derived from the arm."""
    from ..sim.realizability import FEEDBACK_GAINS

    if paper.is_paper_arm(experiment.robot):
        return True
    user = given.get("controller", {})
    tables = [user] + [v for v in user.values() if isinstance(v, dict)]
    return any(k in table for table in tables for k in FEEDBACK_GAINS)


def realizable_defaults(
    experiment: Experiment, given: dict, source: str | None = None
) -> Experiment:
    """In sampled mode, default feedback gains that the sampled loop cannot run are scaled
    down together to 0.9 times the largest factor that passes, with a note. Gains someone
    chose (the user, or the paper on its arm) are refused instead, as before. The linear
    test alone: :func:`arsmc.run.confirmation.confirm_sampled` confirms the pass by a run."""
    from ..core.errors import RealizabilityError
    from ..sim.realizability import FEEDBACK_GAINS

    if experiment.settings.mode != "sampled" or gains_chosen(experiment, given):
        return experiment
    user = given.get("controller", {})
    try:
        experiment.sampled_controller()
    except RealizabilityError as exc:
        factor = 0.9 * float(getattr(exc, "scale", 0.0))
        if not factor > 0:
            raise
        if experiment.config is None:
            raise
        law = experiment.config.controller
        scaled = {
            k: (np.asarray(getattr(law, k), dtype=float) * factor).tolist()
            for k in FEEDBACK_GAINS
            if k in law.options() and getattr(law, k) is not None
        }
        given = {**given, "controller": {**user, **scaled}}
        experiment = build(given, source=source)
        experiment.info["gain_note"] = (
            f"sampled every {experiment.settings.control_dt or experiment.settings.dt:g} s: the "
            f"default feedback gains ({', '.join(scaled)}) scaled by {factor:.3g}, 0.9 times "
            "the largest factor the sampled loop passes with; set them to choose"
        )
    return experiment


def simulate(
    scenario: dict[str, Any] | str | Path | None = None,
    *,
    overrides: list[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
    raise_on_divergence: bool = True,
    live: Watcher | None = None,
    speed: float | None = None,
    live_options: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run one scenario.

    Args:
        scenario: A scenario dictionary (completed with its robot's defaults), a TOML
            path, or None for the paper's case (a).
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

    Unless the scenario sets ``simulator.dt``, the step is made smaller when the arm or
    the law needs it (:func:`arsmc.run.step_size.choose_step`; ``result.info["step_note"]``
    says so); in sampled mode, default gains the loop cannot run are scaled down
    (``result.info["gain_note"]``), and a pass of the sampled loop's linear test is
    confirmed by the run itself (:func:`arsmc.run.confirmation.confirm_sampled`): gains
    someone chose whose run diverges are refused (:class:`RealizabilityError` carrying
    the run as ``.result``; with ``raise_on_divergence=False`` the diverged result,
    its message saying so), defaults are scaled down until they run;
    ``result.info["verdict"]`` says what the verdict rests on.
    """
    if live is None and (speed is not None or live_options):
        raise ConfigError(
            "speed", "pacing and live options need a viewer: simulate(..., live=viewer)"
        )
    source = None
    if isinstance(scenario, (str, Path)) or scenario is None:
        source = None if scenario is None else str(scenario)
        given = load_scenario(scenario, overrides)
    else:
        given = resolve(apply_overrides(scenario, overrides or []))
    with recorded() as messages:  # kept with the run, and raised again for the caller
        experiment = build(given, source=source)
        simulator, note = choose_step(experiment, "dt" in given.get("simulator", {}))
        if note:  # rebuilt with the smaller step: the gains and the reference are the same
            chosen = {"dt": simulator["dt"], "output_dt": simulator["output_dt"]}
            given = {**given, "simulator": {**given.get("simulator", {}), **chosen}}
            experiment = build(given, source=source)
            experiment.info["step_note"] = note
        experiment = realizable_defaults(experiment, given, source)
        # the linear test's pass confirmed by the run itself (docs/decisions.md §14)
        experiment, confirmed, refusal = confirm_sampled(
            experiment,
            given,
            source,
            gains_chosen(experiment, given),
            progress if live is None else None,
            build=build,
        )
        if confirmed is not None and confirmed.trajectory is not None and live is None:
            trajectory = confirmed.trajectory
        elif live is None:
            trajectory = experiment.run(progress)
        else:
            with live.watch(experiment, speed, progress, **(live_options or {})) as monitor:
                trajectory = experiment.run(monitor)
                result = to_result(experiment, trajectory)
                monitor.finish(result)
    if live is None:
        result = to_result(experiment, trajectory)
    if refusal:
        result.message = f"{result.message}; refused: {refusal}"
        if raise_on_divergence:
            gain = "KD" if np.any(experiment.controller.acceleration_gain) else "Kp"
            radius = confirmed.bound if confirmed else np.nan
            refused = RealizabilityError(f"controller.{gain}", refusal, radius, source)
            refused.result = result  # type: ignore[attr-defined]  # the run that diverged
            raise refused
    result.metrics["warnings"] = messages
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
