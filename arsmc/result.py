"""The record of one simulated run: arrays, the scenario that produced it, its metrics.

Simulate, then look: plots, animations and reports read a :class:`SimulationResult`
after the run. It saves to and loads from a single ``.npz`` file; the scenario and
the metrics travel inside it as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .errors import ConfigError

__all__ = ["SimulationResult"]

_ARRAYS = (
    "t",
    "q",
    "dq",
    "ddq",
    "tau",
    "q_d",
    "dq_d",
    "ddq_d",
    "S",
    "theta_hat",
    "F_est",
    "perturbation",
    "disturbance",
    "controller_state",
)


@dataclass
class SimulationResult:
    """Arrays sampled at the output times, and what produced them.

    Attributes:
        t: Output times [s], shape (N,).
        q: Configurations, (N, nq) (nq may differ from nv for continuous joints).
        dq: Joint velocities [rad/s], (N, nv).
        ddq: Joint accelerations [rad/s^2], (N, nv).
        tau: Motor torques applied to the plant [N m], (N, nv).
        q_d, dq_d, ddq_d: The reference in joint coordinates, (N, nv) each.
        S: Sliding variable (zero for controllers without one), (N, nv).
        theta_hat: Parameter estimate θ̂ in the controller's basis, (N, p); p may be 0.
        F_est: Perturbation estimate, (N, nv) or (N, 0).
        perturbation: The true lumped perturbation F̃ the plant reports, (N, nv).
        disturbance: The external disturbance torque τ_d alone, (N, nv).
        controller_state: The controller's whole integrated state, (N, nz).
        scenario: The full scenario as a plain dictionary (TOML-compatible).
        metrics: Metrics computed from the arrays (see :mod:`arsmc.metrics`).
        info: Labels: joint and parameter names, controller name, λ_min, ...
        status: ``"ok"`` or ``"diverged"``.
        message: Why a run stopped early; empty otherwise.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    q_d: np.ndarray
    dq_d: np.ndarray
    ddq_d: np.ndarray
    S: np.ndarray
    theta_hat: np.ndarray
    F_est: np.ndarray
    perturbation: np.ndarray
    disturbance: np.ndarray
    controller_state: np.ndarray
    scenario: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    status: str = "ok"
    message: str = ""

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = q - q_d in joint coordinates [rad], (N, nv)."""
        return self.q_coordinates - self.q_d

    @property
    def q_coordinates(self) -> np.ndarray:
        """Joint coordinates of :attr:`q` (equal to q when nq == nv) [rad], (N, nv)."""
        coords = self.info.get("q_coordinates")
        if coords is not None:
            return np.asarray(coords)
        return self.q

    @property
    def joint_names(self) -> list[str]:
        """Names of the joints, in velocity order."""
        return list(
            self.info.get("joint_names", [f"joint{i + 1}" for i in range(self.dq.shape[1])])
        )

    @property
    def joint_units(self) -> list[str]:
        """Unit of each joint coordinate: ``"m"`` on prismatic joints, else ``"rad"``."""
        return list(self.info.get("joint_units") or ["rad"] * self.dq.shape[1])

    @property
    def effort_units(self) -> list[str]:
        """Unit of each joint's torque or force: ``"N"`` on prismatic joints, else ``"N m"``."""
        return ["N" if unit == "m" else "N m" for unit in self.joint_units]

    def check_robot(self) -> bool:
        """Warn if the run's URDF file changed since the run (its content hash differs).

        Returns:
            True if it changed; False if it is the same, or no file or hash was recorded.
        """
        import hashlib
        import warnings

        path = self.info.get("robot_path")
        if not (path and Path(path).is_file() and self.info.get("robot_hash")):
            return False
        if hashlib.sha256(Path(path).read_bytes()).hexdigest() == self.info["robot_hash"]:
            return False
        warnings.warn(
            f"{path} changed since the run (its content hash differs): the robot "
            "drawn and measured now is not the one simulated",
            stacklevel=3,
        )
        return True

    def load_robot(self):
        """The robot of the run's scenario, loaded afresh (warning if its file changed)."""
        from .robot import load_robot
        from .sections import RobotConfig

        robot = RobotConfig.from_table(self.scenario.get("robot", {}), None)
        path = self.info.get("robot_path")
        source = path if path and Path(path).is_file() else robot.source
        self.check_robot()
        return load_robot(
            source, robot.lock_joints, strict=robot.strict, package_dirs=robot.package_dirs
        )

    def plot(self, folder: str | Path) -> list[Path]:
        """Write the standard plots into ``folder`` (:func:`arsmc.plots.plot_result`)."""
        from .plots import plot_result

        return plot_result(self, folder)

    def to_dataframe(self) -> Any:
        """The time series as a pandas DataFrame, one row per sample, indexed by t [s].

        Columns ``q.JOINT``, ``dq.JOINT``, ``tau.JOINT``, ``q_d.JOINT``, ``e.JOINT`` and
        ``S.JOINT`` (joint coordinates for q and e), then ``theta_hat.i`` and ``F_est.JOINT``
        for an adaptive law.

        Raises:
            ImportError: pandas is not installed (``pip install pandas``).
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError(
                "SimulationResult.to_dataframe needs pandas, which is not installed: "
                "pip install pandas"
            ) from None
        names = self.joint_names
        columns: dict[str, np.ndarray] = {}
        series = {
            "q": self.q_coordinates,
            "dq": self.dq,
            "tau": self.tau,
            "q_d": self.q_d,
            "e": self.error,
            "S": self.S,
            "F_est": self.F_est,
        }
        for label, values in series.items():
            values = np.asarray(values)
            if values.ndim == 2 and values.shape[1] == len(names):
                for j, name in enumerate(names):
                    columns[f"{label}.{name}"] = values[:, j]
        theta = np.asarray(self.theta_hat)
        for i in range(theta.shape[1] if theta.ndim == 2 else 0):
            columns[f"theta_hat.{i}"] = theta[:, i]
        return pd.DataFrame(columns, index=pd.Index(np.asarray(self.t), name="t"))

    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (``.npz``), atomically: a temporary name, then rename."""
        path = Path(path)
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        meta = {
            "scenario": self.scenario,
            "metrics": self.metrics,
            "info": {k: v for k, v in self.info.items() if k != "q_coordinates"},
            "status": self.status,
            "message": self.message,
        }
        if "q_coordinates" in self.info:
            arrays["q_coordinates"] = np.asarray(self.info["q_coordinates"])
        arrays["meta"] = np.array(json.dumps(meta, default=_jsonable))
        with atomic_path(path) as tmp, tmp.open("wb") as handle:
            np.savez_compressed(handle, **arrays)  # type: ignore[arg-type]  # numpy's stub
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`.

        Raises:
            ConfigError: The file is missing or is not an arsmc result.
        """
        import zipfile

        path = Path(path)
        source = str(path)
        if not path.exists():
            raise ConfigError("result", "no such file", source)
        if path.is_dir():
            raise ConfigError("result", "is a folder, not a result file", source)
        if not zipfile.is_zipfile(path):
            raise ConfigError(
                "result",
                "is not an arsmc result (not an .npz archive: written by "
                "'arsmc simulate' or 'arsmc compare --save-results'?)",
                source,
            )
        try:
            with np.load(path, allow_pickle=False) as data:
                missing = [name for name in (*_ARRAYS, "meta") if name not in data.files]
                if missing:
                    raise ConfigError(
                        "result", f"is not an arsmc result (no {', '.join(missing)})", source
                    )
                arrays = {name: data[name] for name in _ARRAYS}
                meta = json.loads(str(data["meta"]))
                coords = data["q_coordinates"] if "q_coordinates" in data.files else None
        except ConfigError:
            raise
        except Exception as exc:  # a damaged archive: BadZipFile, zlib.error, EOFError, ...
            reason = " ".join(str(exc).split())
            raise ConfigError(
                "result",
                f"is damaged or not an arsmc result ({type(exc).__name__}: {reason})",
                source,
            ) from None
        if not isinstance(meta, dict):
            raise ConfigError("result", "is not an arsmc result (its meta is not a table)", source)
        _check_arrays(arrays, meta, source)
        info = dict(meta.get("info", {}))
        if coords is not None:
            info["q_coordinates"] = coords
        known = {f.name for f in fields(cls)}
        extra = {k: meta[k] for k in ("scenario", "metrics", "status", "message") if k in known}
        return cls(**arrays, info=info, **extra)


def _check_arrays(arrays: dict[str, np.ndarray], meta: dict, source: str) -> None:
    """Refuse a result whose arrays do not fit together (an archive edited or damaged)."""
    t = arrays["t"]
    if t.ndim != 1 or t.size == 0 or t.dtype.kind not in "fiu":
        raise ConfigError("result", f"is damaged (t has shape {t.shape}, {t.dtype})", source)
    for name, array in arrays.items():
        if array.dtype.kind not in "fiub":
            raise ConfigError("result", f"is damaged ({name} holds {array.dtype})", source)
        if name != "t" and (array.ndim != 2 or array.shape[0] != t.size):
            raise ConfigError(
                "result",
                f"is damaged ({name} has shape {array.shape}, expected ({t.size}, n))",
                source,
            )
    for name in ("tau", "q_d", "S"):
        if arrays[name].shape[1] != arrays["dq"].shape[1]:
            raise ConfigError(
                "result", f"is damaged ({name} has {arrays[name].shape[1]} columns)", source
            )
    for key in ("scenario", "info", "metrics"):
        if key in meta and not isinstance(meta[key], dict):
            raise ConfigError("result", f"is damaged (its {key} is not a table)", source)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot store {type(value).__name__} in a result")
