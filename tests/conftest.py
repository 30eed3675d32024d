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
from types import ModuleType
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pytest

from arsmc import Robot, load_robot
from arsmc.model.catalog import resolve_robot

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
    from arsmc.model.catalog import known_robots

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


# -- the fast tier: pytest -m "not slow" ------------------------------------------------
# `pytest -q` runs every test; `pytest -q -m "not slow"` leaves out the ones named here,
# and runs in under a minute on two workers when the machine is quick (962 tests, 49-51 s
# on this project's 2-core machine, 2026-12-25; 88-93 s in a slow spell): the ground truth of
# every layer (the model's dynamics and regressors, the laws and their contract, the
# plant and both loops, runs, studies' logic, the viewer's scene and stream) stays in
# it. What is slow is named in this one table, with why: whole modules by a reason, or
# a module's tests under their reason.
# A name that is not a test of its module is an error, so a rename cannot move a slow
# test into the fast tier unseen.
SLOW: dict[str, str | dict[str, tuple[str, ...]]] = {
    "test_corpus": "tracking runs of every vendor arm under the sliding laws",
    "test_corpus_smallest_steps": "the sliding laws on the arms with the smallest steps",
    "test_corpus_baselines": "tracking runs of every vendor arm: baselines, and sampled at 1 kHz",
    "test_mujoco": "the same loops on MuJoCo and on arsmc, then show and view of the result",
    "test_vendor_verdicts": "sampled runs of a 7-DOF vendor arm (the Jaco v2), 2 s each",
    "test_properties": "hypothesis: a hundred generated scenarios and URDFs through the CLI",
    "test_api_reference": {
        "sphinx-build of the whole documentation, every module imported": (
            "test_the_reference_builds_with_warnings_as_errors_and_has_a_page_per_layer",
            "test_every_public_name_is_in_the_reference_where_it_is_defined",
        ),
    },
    "test_warnings_once": "arsmc compare of two laws in a child process",
    "test_paper_claims": "the paper's claims on its own runs (20 s each, one with the observer)",
    "test_layers": "lint-imports on the checkout and on copies with a planted import",
    "test_code_layout": "scans of every module's source for the layout's conventions",
    "test_native_build": "objdump of each built module",
    "test_xacro_sources": {
        "arsmc simulate of a xacro arm in child processes": (
            "test_the_command_line_runs_a_xacro_arm_and_reports_a_failure_in_one_line",
        ),
    },
    "test_signals": {
        "commands in child processes, signalled (sweeps with workers, viewers)": (
            "test_signals_stop_view_its_bridge_and_free_the_port",
            "test_signals_stop_sweeps_their_workers_and_helpers",
            "test_a_held_lock_is_refused_with_its_holder",
            "test_sigterm_stops_a_sweep_on_a_local_dask_cluster",
            "test_a_closed_pipe_on_stdout_ends_the_command_silently",
        ),
    },
    "test_live": {
        "a meshcat server process and a page's websocket": (
            "test_published_samples_reach_the_page_as_joint_poses",
            "test_simulate_live_streams_the_run_and_leaves_a_replay",
            "test_a_diverged_run_replays_up_to_where_it_diverged",
            "test_a_robot_whose_configuration_is_not_its_coordinates_streams_as_pinocchio_places_it",
            "test_simulate_paced_to_real_time_takes_the_wall_time",
            "test_a_digital_controller_loop_on_mujoco_streams_through_the_same_viewer",
        ),
        "arsmc simulate --live in a child process": (
            "test_a_cli_run_that_cannot_keep_up_says_by_how_much",
            "test_sigterm_during_a_live_run_stops_it_and_its_server",
        ),
        "headless Chromium": ("test_the_live_page_shows_the_arm_moving_and_everything_stops",),
    },
    "test_viz": {
        "the panda's and ur5's pages, with their meshes": (
            "test_panda_meshes_are_embedded_as_parsed_geometry",
            "test_page_sizes_of_a_20_s_run",
            "test_ur5_builds_one_mesh_object_per_visual",
        ),
        "headless Chromium": (
            "test_the_kelly_page_renders_the_arm_in_its_colours",
            "test_the_panda_page_renders_its_meshes",
            "test_the_live_viewer_serves_the_animation",
        ),
    },
    "test_viz_fallback": {
        "headless Chromium": ("test_the_page_with_a_mixed_obj_loads_in_the_browser",),
    },
    "test_joint_ranges": {
        "headless Chromium": ("test_the_live_readout_labels_a_prismatic_joint_in_m_and_n",),
    },
    "test_cli_outputs": {
        "arsmc simulate and show end to end, with plots": (
            "test_simulate_writes_result_metrics_and_plots",
            "test_a_diverged_run_says_so_above_its_table",
            "test_show_prints_and_plots_a_saved_run",
            "test_a_diverged_run_is_saved_and_exit_1",
            "test_an_output_that_is_a_file_is_bad_input",  # the same module fixture's run
        ),
    },
    "test_default_gains": {
        "a 6-DOF arm of 1.5 s under every default law, four laws on each of three arms": (
            "test_shipped_vendor_arms_track_under_every_default",
        ),
        "an inferred industrial arm sampled at 1 kHz with the observer": (
            "test_an_inferred_industrial_arm_runs_the_default_law_sampled_at_1_khz",
        ),
    },
    "test_simulator": {
        "arsmc simulate end to end": (
            "test_cli_simulate_writes_results_and_speaks_errors",
            "test_cli_diverged_run_exits_1_and_saves_the_partial_result",
        ),
        "a study: the panda sampled against continuous": (
            "test_sampled_panda_tracks_like_continuous",
        ),
        "5 s of the stiff compared method until it diverges": (
            "test_divergence_is_reported_with_the_partial_result",
        ),
    },
    "test_compare": {
        "arsmc compare of every law end to end (one module fixture)": (
            "test_compare_writes_tables_plots_and_results",
            "test_csv_numbers_are_the_metrics",
            "test_markdown_numbers_are_the_metrics",
        ),
    },
    "test_tuning": {
        "tuned and matched comparisons of every law on the paper's arm and panda (27 runs)": (
            "test_no_law_is_tuned_above_its_matched_error",
            "test_every_law_gets_the_same_budget_of_trials",
            "test_tuning_computed_torque_with_integral_action_beats_its_matched_gains_on_panda",
        ),
        "three tunings of panda's computed torque, three trials each": (
            "test_a_seed_gives_the_same_trials_and_another_seed_others",
        ),
        "worker processes and a Dask LocalCluster started for three trials": (
            "test_the_trials_are_the_same_on_every_executor_of_the_sweep_engine",
        ),
    },
    "test_reproduce": {
        "arsmc reproduce --quick end to end (one module fixture)": (
            "test_reproduce_writes_the_report_and_its_figures",
            "test_report_verdicts_are_the_computed_ones",
            "test_report_runs_table_has_every_run_and_joint",
        ),
    },
    "test_realizability": {
        "a study: the digital reproduction's runs": (
            "test_the_digital_reproduction_uses_the_proposed_gains",
        ),
        "arsmc gains end to end": ("test_gains_command_prints_each_law_with_its_margin",),
    },
    "test_identification": {
        "a study: 20 s of panda excitation, identified, then runs from it": (
            "test_panda_payload_identification_meets_the_target",
            "test_theta0_from_identification_shortens_the_transient",
        ),
        "identification from a log, and arsmc identify end to end": (
            "test_identify_recovers_parameters_from_exact_torques",
            "test_identify_command_from_a_result_and_from_a_csv",
        ),
    },
    "test_sweep": {
        "a sweep end to end, with its table and plots (the module's grid fixture)": (
            "test_sweep_table_plots_and_status",
            "test_parquet_matches_csv",
            "test_resume_skips_stored_runs_and_matches_one_shot",
            "test_cli_limit_and_batch",
            "test_single_runs_give_the_batched_rows",
        ),
        "sweeps and executors in worker processes (local and Dask)": (
            "test_a_short_sweep_uses_every_worker",
            "test_local_executor_survives_a_dead_worker",
            "test_executors_give_the_same_table",
            "test_local_workers_run_the_arsmc_of_the_sweep",
            "test_dask_scheduler_unreachable",
        ),
    },
    "test_sweep_crash": {
        "a worker process killed": ("test_killing_one_worker_fails_only_its_own_task",),
    },
    "test_payload": {
        "arsmc sweep end to end, in a worker process": (
            "test_a_sweep_varies_the_payload_and_the_seeded_plant",
        ),
    },
    "test_paths": {
        "arsmc sweep, simulate and show end to end": (
            "test_relative_paths_in_a_study_are_the_files_beside_it",
            "test_show_says_when_the_urdf_changed_only_in_its_inertias",
        ),
    },
    "test_plots": {
        "every figure of a set written as PNG": (
            "test_standard_set_is_written_as_valid_pngs",
            "test_laws_without_estimates_skip_the_parameter_plot",
            "test_comparison_set",
        ),
    },
    "test_result_views": {
        "every figure of a set written as PNG": ("test_plot_writes_the_standard_plots",),
    },
    "test_laws_from_outside": {
        "the documented commands end to end": ("test_the_documented_commands_run",),
    },
    "test_readme": {
        "the README's example end to end (the paper's run, the panda's)": (
            "test_readme_python_example_runs",
        ),
    },
    "test_errors": {
        "arsmc simulate end to end, with its plots": (
            "test_a_second_run_replaces_the_output_folder_whole",
        ),
        "arsmc simulate in a child process": (
            "test_a_bad_mplbackend_is_one_line_before_the_run_and_no_plots_needs_none",
        ),
    },
    "test_faults_round3": {
        "identification from 3 s logs": (
            "test_a_log_of_constant_signals_is_refused_with_its_rank",
        ),
        "arsmc simulate in child processes, one killed": (
            "test_the_stage_of_a_killed_run_is_removed_by_the_next",
        ),
        "URDFs of 10,000 joints through the commands": (
            "test_a_chain_of_too_many_joints_is_refused",
        ),
    },
    "test_urdf_files": {
        "arsmc simulate in a child process": (
            "test_a_link_with_two_parents_does_not_reach_pinocchio",
        ),
    },
    "test_bags": {
        "identification from a bag": ("test_identify_reads_a_bag",),
    },
    "test_integral_action": {
        "4 s of a drive held at its limit": (
            "test_the_integral_stops_where_the_drive_clips_and_the_error_pushes_further",
        ),
    },
    "test_compiled": {
        "5 s of the stiff compared method until it diverges": (
            "test_divergence_is_caught_in_the_compiled_loop",
        ),
    },
    "test_confirmation": {
        "runs confirming a verdict (the scenario's whole 20 s, every scale of the gains)": (
            "test_default_gains_that_diverge_at_every_scale_are_refused_saying_so",
            "test_paper_digital_kp_40_20_passes_linear_and_is_refused",
        ),
    },
    "test_task_metrics": {
        "the meshcat page of a Cartesian run": (
            "test_the_offline_view_traces_the_reference_frame",
        ),
    },
    "test_robot_loading": {
        "every named robot loaded": ("test_cli_lists_robots_with_joint_counts",),
    },
    "test_nesting": {
        "20,000 generated texts for each seed": (
            "test_the_depth_is_the_character_scanner_s_on_generated_texts",
        ),
    },
    "test_startup": {
        "imports measured in child processes": ("test_a_name_loads_what_it_needs",),
    },
    "test_sampled_loop": {
        "five sampled runs, the types of their kernels' calls recorded": (
            "test_every_served_sampled_run_has_the_warm_up_runs_types",
        ),
    },
    "test_digital": {
        "two sweeps end to end": ("test_a_sweep_varies_sensor_and_actuator_keys",),
    },
    "test_lanes": {
        "a batch in a child process on each build": (
            "test_the_avx2_build_gives_the_bits_of_the_baseline_build",
        ),
    },
}


def _slow_tests(module: ModuleType) -> tuple[str, ...] | None:
    """The names of ``module``'s slow tests; None for all of them (and none: ())."""
    name = module.__name__.rpartition(".")[2]
    entry = SLOW.get(name, {})
    if isinstance(entry, str):
        return None
    names = tuple(test for tests in entry.values() for test in tests)
    unknown = [test for test in names if not callable(getattr(module, test, None))]
    if unknown:
        raise pytest.UsageError(f"tests/conftest.py SLOW: {name} has no test {', '.join(unknown)}")
    return names


LONGEST_FIRST = (
    "test_corpus_smallest_steps",
    "test_api_reference",
    "test_corpus_baselines",
    "test_viz",
    "test_signals",
    "test_tuning",
    "test_corpus",
    "test_sweep",
    "test_live",
    "test_reproduce",
    "test_simulator",
    "test_realizability",
)
"""The modules that take longest (14-53 s of a worker's time each in a run of the whole
suite on two workers, 2026-12-25, longest first), run before the others: pytest-xdist
hands a worker one module at a time in this order (pyproject's --no-loadscope-reorder),
so that the workers end together instead of one finishing a long module alone."""


def _run_the_longest_first(items: list[pytest.Item]) -> None:
    rank = {name: index for index, name in enumerate(LONGEST_FIRST)}
    unknown = sorted(set(rank) - {path.stem for path in Path(__file__).parent.rglob("test_*.py")})
    if unknown:
        raise pytest.UsageError(f"tests/conftest.py LONGEST_FIRST: no module {', '.join(unknown)}")
    items.sort(key=lambda item: rank.get(item.path.stem, len(rank)))  # stable: else as collected


@pytest.hookimpl(tryfirst=True)  # before -m deselects by the marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    _run_the_longest_first(items)
    unknown = sorted(set(SLOW) - {path.stem for path in Path(__file__).parent.rglob("test_*.py")})
    if unknown:
        raise pytest.UsageError(f"tests/conftest.py SLOW: no module {', '.join(unknown)}")
    slow: dict[ModuleType, tuple[str, ...] | None] = {}
    for item in items:
        module = getattr(item, "module", None)
        if module is None:
            continue
        if module not in slow:
            slow[module] = _slow_tests(module)
        names = slow[module]
        if names is None or getattr(item, "originalname", item.name) in names:
            item.add_marker(pytest.mark.slow)
