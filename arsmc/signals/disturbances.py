"""External disturbance torques τ_d(t) acting on the plant's joints [N m].

The controller never sees them; the plant adds them to the motor torque and reports
the lumped perturbation to an ``oracle`` estimator only (decisions §3).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import ConfigError
from .references import _sines

if TYPE_CHECKING:
    from ..core.arrays import ArrayLike

__all__ = [
    "Disturbance",
    "FunctionDisturbance",
    "NoDisturbance",
    "Step",
    "SumOfSines",
    "load_function",
    "paper_disturbance",
]


class Disturbance(ABC):
    """τ_d(t), one torque per joint."""

    def __init__(self, nv: int) -> None:
        self.nv = nv

    @abstractmethod
    def value_into(self, t: float, out: np.ndarray) -> None:
        """Write τ_d(t) [N m] into ``out`` (nv,)."""

    def __call__(self, t: float) -> np.ndarray:
        """τ_d(t) [N m], a new array."""
        out = np.zeros(self.nv)
        self.value_into(t, out)
        return out

    def values(self, times: np.ndarray) -> np.ndarray:
        """τ_d at each of ``times``, shape (len(times), nv)."""
        out = np.zeros((len(times), self.nv))
        for i, t in enumerate(times):
            self.value_into(float(t), out[i])
        return out

    @property
    def is_zero(self) -> bool:
        """True when the disturbance is identically zero (the plant can skip it)."""
        return False


class NoDisturbance(Disturbance):
    """τ_d = 0."""

    def value_into(self, t: float, out: np.ndarray) -> None:
        out[:] = 0.0

    @property
    def is_zero(self) -> bool:
        return True


class Step(Disturbance):
    """A constant torque switched on at ``onset`` [s] (figure 1: (400, 200) N m from t = 0)."""

    def __init__(self, amplitude: ArrayLike, onset: float = 0.0) -> None:
        amplitude = np.asarray(amplitude, dtype=float)
        super().__init__(amplitude.shape[0])
        self.amplitude = amplitude
        self.onset = float(onset)

    def value_into(self, t: float, out: np.ndarray) -> None:
        if t >= self.onset:
            out[:] = self.amplitude
        else:
            out[:] = 0.0

    def values(self, times: np.ndarray) -> np.ndarray:
        on = np.asarray(times, dtype=float)[:, None] >= self.onset
        return np.where(on, self.amplitude[None], 0.0)


class SumOfSines(Disturbance):
    """τ_d,j(t) = offset_j + Σ_k A_jk sin(ω_jk t + φ_jk).

    Args:
        amplitude: [N m], (nv, K).
        omega: [rad/s], (nv, K).
        phase: [rad], (nv, K).
        offset: [N m], (nv,); zero by default.
    """

    def __init__(
        self,
        amplitude: ArrayLike,
        omega: ArrayLike,
        phase: ArrayLike,
        offset: ArrayLike | None = None,
    ) -> None:
        # own writeable C copies: the kernel compiles once whatever the caller's arrays are
        amplitude = np.atleast_2d(np.array(amplitude, dtype=float))
        super().__init__(amplitude.shape[0])
        self.amplitude = amplitude
        self.omega = np.array(np.broadcast_to(np.asarray(omega, float), amplitude.shape))
        self.phase = np.array(np.broadcast_to(np.asarray(phase, float), amplitude.shape))
        self.offset = np.zeros(self.nv) if offset is None else np.array(offset, dtype=float)
        self._scratch = np.zeros((3, self.nv))

    def value_into(self, t: float, out: np.ndarray) -> None:
        _sines(t, self.offset, self.amplitude, self.omega, self.phase, self._scratch)
        out[:] = self._scratch[0]

    def values(self, times: np.ndarray) -> np.ndarray:
        arg = self.omega[None] * np.asarray(times, dtype=float)[:, None, None] + self.phase[None]
        return self.offset + np.sum(self.amplitude * np.sin(arg), axis=2)


def paper_disturbance() -> SumOfSines:
    """Eq. (21), written as sines.

    d1 = 200 cos(1.7π(t + 12)) + 300 sin(π t),  d2 = 100 sin(1.35π(t + 12)) + 50 cos(2 t).
    """
    half = math.pi / 2
    return SumOfSines(
        amplitude=[[200.0, 300.0], [100.0, 50.0]],
        omega=[[1.7 * math.pi, math.pi], [1.35 * math.pi, 2.0]],
        phase=[[1.7 * math.pi * 12 + half, 0.0], [1.35 * math.pi * 12, half]],
    )


class FunctionDisturbance(Disturbance):
    """A user function ``f(t) -> sequence of nv torques`` [N m].

    The function is called once at t = 0 when this is made, so a function that raises
    or returns the wrong number of torques is refused before any run starts.
    """

    def __init__(
        self,
        nv: int,
        function: Callable[[float], np.ndarray],
        name: str = "",
        key: str = "plant.disturbance_function",
    ) -> None:
        super().__init__(nv)
        self.function = function
        file, sep, attribute = name.partition(":")
        if sep and file.endswith(".py"):
            name = f"{_shown(file)}:{attribute}"
        self.name = name or getattr(function, "__name__", "function")
        self.key = key
        self.value_into(0.0, np.zeros(nv))

    def value_into(self, t: float, out: np.ndarray) -> None:
        try:
            value = np.asarray(self.function(t), dtype=float)
        except Exception as exc:
            from ..core.user_code import user_frame

            reason = " ".join(str(exc).split())
            found = user_frame(exc)
            line = f" on line {found[1]}" if found else ""
            raise ConfigError(
                self.key,
                f"{self.name}(t) raised at t = {t:g} s{line}: {type(exc).__name__}: {reason}",
            ) from None
        if value.shape != (self.nv,):
            raise ConfigError(
                self.key, f"{self.name}(t) must return {self.nv} torques, got shape {value.shape}"
            )
        if not np.all(np.isfinite(value)):
            raise ConfigError(self.key, f"{self.name}(t) returned {value.tolist()} at t = {t:g} s")
        out[:] = value


def _shown(path: str) -> str:
    """A scenario's file keys are absolute (joined to its folder): messages name a file
    under the current folder as the user would type it."""
    import os

    relative = os.path.relpath(path) if os.path.isabs(path) else path
    return path if relative.startswith("..") else relative


def load_function(spec: str, key: str = "plant.disturbance_function") -> Callable:
    """Import ``module:attribute`` (or ``path/to/file.py:attribute``).

    Raises:
        ConfigError: A malformed spec, a module that cannot be found or imported (a
            syntax error in it, an error while it runs), a missing or non-callable
            attribute; naming the key and the file.
    """
    import importlib
    import importlib.util

    module_name, sep, attribute = spec.partition(":")
    if not sep or not module_name or not attribute:
        raise ConfigError(key, f"expected 'module:function' or 'file.py:function', got '{spec}'")
    try:
        if module_name.endswith(".py"):
            from ..core.errors import read_text

            module_name = _shown(module_name)

            source = read_text(module_name, key)  # missing, unreadable, not UTF-8
            spec_ = importlib.util.spec_from_file_location("arsmc_user_disturbance", module_name)
            if spec_ is None or spec_.loader is None:
                raise ImportError(module_name)
            module = importlib.util.module_from_spec(spec_)
            exec(compile(source, module_name, "exec"), module.__dict__)
        else:
            module = importlib.import_module(module_name)
        function = getattr(module, attribute)
    except ConfigError:
        raise
    except SyntaxError as exc:
        raise ConfigError(
            key, f"{exc.filename}, line {exc.lineno}: syntax error: {exc.msg}"
        ) from None
    except (ImportError, AttributeError) as exc:
        raise ConfigError(key, f"cannot import '{spec}': {exc}") from None
    except Exception as exc:  # the module's own code raised while it was imported
        raise ConfigError(
            key, f"importing '{module_name}' raised {type(exc).__name__}: {exc}"
        ) from None
    if not callable(function):
        raise ConfigError(key, f"'{spec}' is not callable")
    if not module.__name__.startswith("arsmc."):  # its errors are the user's (arsmc.core.user_code)
        from ..core.user_code import register

        register(getattr(module, "__file__", None) or module_name, "the disturbance function")
    return function
