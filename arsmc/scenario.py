"""Scenarios: everything a run depends on, as TOML, validated.

A scenario has the sections ``[robot]``, ``[plant]``, ``[reference]``,
``[controller]``, ``[simulator]`` and ``[metrics]``; docs/scenario.md lists every key
with its unit and default (a test keeps the two in step). A file is merged over the
defaults of its robot: for the paper's arm ``kelly_2dof`` (also when no robot is
named) those are the paper's case (a) in the worst condition, so a file says only
what differs; for any other arm they are generic (see :func:`defaults_for`).

Unknown sections or keys are errors, as are values of the wrong type. Sizes and
signs are checked where the values are used (gains, times), with the dotted key
named in the message.
"""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .sensors import ACTUATOR_KEYS, SENSOR_KEYS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SCHEMA",
    "apply_overrides",
    "defaults_for",
    "is_key",
    "load_scenario",
    "paper_scenario",
    "parse_override",
    "resolve",
    "set_key",
]

_NUMBER = (int, float)
_LIST_OR_NUMBER = (list, int, float)

# section -> key -> (accepted types, description [unit])
SCHEMA: dict[str, dict[str, tuple[tuple[type, ...], str]]] = {
    "robot": {
        "source": ((str,), "URDF path, shipped robot or example-robot-data name"),
        "lock_joints": ((list,), "joints frozen at their neutral position"),
    },
    "plant": {
        "coulomb": (_LIST_OR_NUMBER, "Coulomb friction per joint [N m]; omitted: the URDF's"),
        "coulomb_smoothing": (_NUMBER, "tanh velocity scale of Coulomb friction [rad/s]; 0: sign"),
        "disturbance": ((str,), "none | paper | step | sines | function"),
        "disturbance_amplitude": (
            _LIST_OR_NUMBER,
            "step: torque per joint; sines: amplitudes per joint and term [N m]",
        ),
        "disturbance_omega": (_LIST_OR_NUMBER, "sines: angular frequencies [rad/s]"),
        "disturbance_phase": (_LIST_OR_NUMBER, "sines: phases [rad]"),
        "disturbance_onset": (_NUMBER, "step: switch-on time [s]"),
        "disturbance_function": ((str,), "function: 'module:function' or 'file.py:function'"),
        "disturbance_scale": (_NUMBER, "factor on the whole disturbance [-]"),
        "saturation": ((bool,), "clip motor torques at the URDF effort limits"),
        "perturbation": (
            (str,),
            "what F̃ is: lumped (τ_d - F_c, case a) | disturbance (τ_d, case b)",
        ),
        "report_perturbation": ((bool,), "the plant can hand F̃ to an oracle estimator"),
        "q0": (_LIST_OR_NUMBER, "initial joint coordinates [rad]"),
        "dq0": (_LIST_OR_NUMBER, "initial joint velocities [rad/s]"),
        "payload": ((dict,), "a payload the controller does not know: mass, com, inertia, link"),
        "mass_factor": (_LIST_OR_NUMBER, "plant: factor on each link's mass, per link [-]"),
        "inertia_factor": (
            _LIST_OR_NUMBER,
            "plant: factor on each link's inertia about its centre of mass, per link [-]",
        ),
        "parameter_spread": (_NUMBER, "plant: seeded random spread of the factors [-]"),
        "seed": ((int,), "plant: seed of parameter_spread's draws"),
    },
    "reference": {
        "kind": ((str,), "paper | sinusoid | quintic | waypoints | hold"),
        "omega": (_LIST_OR_NUMBER, "paper, sinusoid: angular frequency [rad/s]"),
        "offset": (_LIST_OR_NUMBER, "sinusoid: offset per joint [rad]"),
        "amplitude": (_LIST_OR_NUMBER, "sinusoid: amplitude per joint [rad]"),
        "phase": (_LIST_OR_NUMBER, "sinusoid: phase per joint [rad]"),
        "start": (_LIST_OR_NUMBER, "quintic: start [rad]; omitted: q0"),
        "goal": (_LIST_OR_NUMBER, "quintic: goal [rad]"),
        "duration": (_NUMBER, "quintic: motion time [s]"),
        "file": ((str,), "waypoints: CSV of time, q1..qn rows"),
        "position": (_LIST_OR_NUMBER, "hold: constant position [rad]"),
    },
    "controller": {
        "name": ((str,), "arsmc | compared | slotine-li | computed-torque | pd-gravity | none"),
        "estimator": ((str,), "arsmc: oracle | observer"),
        "lambda_min": (_NUMBER, "arsmc: λ_min of eq. (11) [-]"),
        "Lambda": (_LIST_OR_NUMBER, "diagonal of Λ [1/s]"),
        "beta": (_LIST_OR_NUMBER, "diagonal of β [1/s^2]"),
        "Kp": (
            _LIST_OR_NUMBER,
            "diagonal of K_p [N m s/rad]; computed-torque [1/s^2], pd-gravity [N m/rad]",
        ),
        "KD": (_LIST_OR_NUMBER, "arsmc: diagonal of K_D [N m s^2/rad]"),
        "Kd": (_LIST_OR_NUMBER, "computed-torque [1/s], pd-gravity [N m s/rad]: derivative gain"),
        "Gamma": (_LIST_OR_NUMBER, "diagonal of Γ, F_est adaptation [N m/rad]"),
        "gamma": (_LIST_OR_NUMBER, "diagonal of γ, θ̂ adaptation, one per parameter"),
        "theta0": ((list, str), "θ̂(0): a list, or 'nominal' (the URDF's times theta0_scale)"),
        "theta0_scale": (_NUMBER, "factor on the nominal θ̂(0) [-]"),
        "basis": ((str,), "coordinates of θ̂: auto | paper | base | base-split"),
        "observer_gain": (_LIST_OR_NUMBER, "observer: K_O per joint [1/s]"),
        "F0": (_LIST_OR_NUMBER, "F_est(0) [N m]"),
        "model_error": (_NUMBER, "computed-torque, pd-gravity: factor on the model's inertias [-]"),
        "coulomb_smoothing": (_NUMBER, "tanh scale of the regressor's Coulomb columns [rad/s]"),
        "physical": ((bool,), "adaptive laws: keep θ̂ physically consistent (M̂ positive definite)"),
    },
    "simulator": {
        "mode": ((str,), "continuous | sampled"),
        "integrator": ((str,), "rk4 | euler"),
        "dt": (_NUMBER, "integration step [s]"),
        "control_dt": (_NUMBER, "sampled: controller period, a multiple of dt [s]"),
        "duration": (_NUMBER, "simulated time [s]"),
        "output_dt": (_NUMBER, "spacing of recorded samples, a multiple of dt [s]"),
        "divergence_limit": (_NUMBER, "joint speed that counts as divergence [rad/s]"),
        "acceleration_cutoff": (_NUMBER, "sampled: acceleration filter cut-off [Hz]"),
        "realizability": ((str,), "sampled, the loop cannot be stable: error | warn"),
    },
    "metrics": {
        "tail": (_NUMBER, "fraction of the run, at its end, that tail metrics cover [-]"),
    },
    "sensors": SENSOR_KEYS,
    "actuators": ACTUATOR_KEYS,
}

_PAPER_ARM = "kelly_2dof"


def paper_scenario(case: str = "a") -> dict[str, Any]:
    """The paper's §5 worst condition on its arm, for case (a), (b) or (c) (decisions §9).

    (a) the proposed law, F̃ = τ_d - F_c; (b) the proposed law, F̃ = τ_d alone (Coulomb
    acts but the estimate does not target it); (c) the compared method (dt = 1e-4 s,
    decisions §12). λ_min = 1 reproduces the published bound (decisions §2).
    """
    from . import paper

    if case not in ("a", "b", "c"):
        raise ConfigError("case", f"expected a, b or c, got '{case}'")
    gains = {k: v.tolist() for k, v in paper.GAINS.items()}
    scenario: dict[str, Any] = {
        "robot": {"source": _PAPER_ARM},
        "plant": {
            "coulomb": paper.COULOMB.tolist(),
            "disturbance": "paper",
            "perturbation": "lumped",
            "saturation": False,
            "q0": [0.0, 0.0],
            "dq0": [0.0, 0.0],
        },
        "reference": {"kind": "paper", "omega": 1.0},
        "controller": {
            "name": "arsmc",
            "estimator": "oracle",
            "lambda_min": 1.0,
            "basis": "paper",
            "theta0": paper.THETA0.tolist(),
            **gains,
        },
        "simulator": {"mode": "continuous", "integrator": "rk4", "dt": 1e-3, "duration": 20.0},
        "metrics": {"tail": 0.5},
    }
    if case == "b":
        scenario["plant"]["perturbation"] = "disturbance"
    if case == "c":
        scenario["controller"]["name"] = "compared"
        scenario["simulator"]["dt"] = 1e-4
        scenario["simulator"]["output_dt"] = 1e-3
    return scenario


def defaults_for(source: str) -> dict[str, Any]:
    """The defaults a scenario for ``source`` is merged over.

    For the paper's arm: :func:`paper_scenario` (case a). For any other arm: no extra
    friction or disturbance, a per-joint sinusoid of 0.3 rad at 1 rad/s about a
    posture inside the joint limits (resolved when the robot is loaded), the ``arsmc``
    law with gains derived from the arm (:mod:`arsmc.controllers.gains`), θ̂(0) the
    URDF's base parameters times 1.2, continuous RK4 at 1 ms for 10 s.
    """
    if source == _PAPER_ARM:
        return paper_scenario("a")
    return {
        "robot": {"source": source},
        "plant": {"disturbance": "none", "perturbation": "lumped", "saturation": False},
        "reference": {"kind": "sinusoid", "amplitude": 0.3, "omega": 1.0, "phase": 0.0},
        "controller": {
            "name": "arsmc",
            "estimator": "oracle",
            "basis": "auto",
            "theta0": "nominal",
            "theta0_scale": 1.2,
        },
        "simulator": {"mode": "continuous", "integrator": "rk4", "dt": 1e-3, "duration": 10.0},
        "metrics": {"tail": 0.5},
    }


def _check_types(data: dict[str, Any], source: str | None) -> None:
    if not isinstance(data, dict):
        raise ConfigError("scenario", "expected a table of sections", source)
    for section, table in data.items():
        if section not in SCHEMA:
            raise ConfigError(
                section, f"unknown section; expected one of {', '.join(SCHEMA)}", source
            )
        if not isinstance(table, dict):
            raise ConfigError(section, "expected a table of keys", source)
        for key, value in table.items():
            if key not in SCHEMA[section]:
                raise ConfigError(
                    f"{section}.{key}",
                    f"unknown key; expected one of {', '.join(SCHEMA[section])}",
                    source,
                )
            types, _ = SCHEMA[section][key]
            if isinstance(value, bool) and bool not in types:
                raise ConfigError(f"{section}.{key}", f"expected a number, got {value!r}", source)
            if not isinstance(value, types):
                names = " or ".join(t.__name__ for t in types)
                raise ConfigError(
                    f"{section}.{key}",
                    f"expected {names}, got {type(value).__name__} {value!r}",
                    source,
                )
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{section}.{key}", f"must be finite, got {value}", source)


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    merged = copy.deepcopy(base)
    for section, table in update.items():
        merged.setdefault(section, {}).update(copy.deepcopy(table))
    return merged


def resolve(data: dict[str, Any] | None = None, source: str | None = None) -> dict[str, Any]:
    """A complete scenario: ``data`` checked, then merged over its robot's defaults."""
    data = data or {}
    _check_types(data, source)
    robot = data.get("robot", {}).get("source", _PAPER_ARM)
    return _merge(defaults_for(robot), data)


def load_scenario(path: str | Path | None = None, overrides: list[str] | None = None) -> dict:
    """Read a scenario file (or none: the paper's case a), apply ``--set`` overrides.

    Raises:
        ConfigError: Missing file, malformed TOML, unknown keys, wrong types.
    """
    data: dict[str, Any] = {}
    where = None
    if path is not None:
        where = str(path)
        path = Path(path)
        if not path.is_file():
            raise ConfigError("scenario", f"no such file: {path}")
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("scenario", f"malformed TOML: {exc}", where) from None
        _check_types(data, where)
    data = apply_overrides(data, overrides or [])
    return resolve(data, where)


def parse_override(text: str) -> tuple[str, str, Any]:
    """``section.key=value`` -> (section, key, value); the value is read as TOML."""
    path, sep, raw = text.partition("=")
    section, dot, key = path.strip().partition(".")
    if not sep or not dot or not section or not key:
        raise ConfigError("--set", f"expected SECTION.KEY=VALUE, got '{text}'")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word: a string
    return section, key, value


def is_key(section: str, key: str) -> bool:
    """True for a key of the schema, or ``table.sub`` under a table-valued key
    (``plant.payload.mass``: the sub-table's own keys are checked where it is used)."""
    table = SCHEMA.get(section, {})
    head, dot, _ = key.partition(".")
    if not dot:
        return key in table
    return head in table and dict in table[head][0]


def set_key(data: dict[str, Any], section: str, key: str, value: Any) -> None:
    """``data[section][key] = value``; ``table.sub`` keys go into the sub-table."""
    head, dot, sub = key.partition(".")
    if dot and is_key(section, key):
        table = data.setdefault(section, {}).get(head)
        table = dict(table) if isinstance(table, dict) else {}
        table[sub] = value
        data[section][head] = table
    else:
        data.setdefault(section, {})[key] = value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``--set SECTION.KEY=VALUE`` overrides (checked like file keys);
    ``--set plant.payload.mass=2`` sets one key of a sub-table."""
    data = copy.deepcopy(data)
    for text in overrides:
        section, key, value = parse_override(text)
        check: dict[str, Any] = {}
        set_key(check, section, key, value)
        _check_types(check, "--set")
        set_key(data, section, key, value)
    return data
