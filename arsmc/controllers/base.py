"""What every controller is: a state size, the torque, the state derivative.

A controller's integrated state z (θ̂, F_est, ∫e, observer states) is handed to it
explicitly at every evaluation and never kept inside; the simulator integrates it with
the plant's. Arrays carry a leading batch axis B, so one implementation serves one run
and many in lock-step.

The torque is returned in two parts, u = w - diag(K_a) ddq: ``w`` from the state, and
a constant acceleration-feedback gain K_a (the K_D dS term of the paper's law,
decisions §4). Continuous mode closes that loop exactly in the plant; sampled mode feeds
back a filtered measured acceleration instead.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

__all__ = ["Controller", "StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """Named slices of a controller's state vector.

    Attributes:
        parts: (name, size) in order: ``integral``, ``theta_hat``, ``F_est``, ...
    """

    parts: tuple[tuple[str, int], ...] = ()
    slices: dict[str, slice] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        slices, start = {}, 0
        for name, size in self.parts:
            slices[name] = slice(start, start + size)
            start += size
        object.__setattr__(self, "slices", slices)

    @property
    def size(self) -> int:
        """Total state size nz."""
        return sum(size for _, size in self.parts)

    def __contains__(self, name: str) -> bool:
        return name in self.slices

    def get(self, z: np.ndarray, name: str) -> np.ndarray:
        """The named part of z (a view); an empty array if the part is absent."""
        if name not in self.slices:
            return z[..., :0]
        return z[..., self.slices[name]]


class Controller(ABC):
    """A joint-torque controller for a fixed-base arm.

    Subclasses set ``layout`` in their constructor and implement :meth:`initial_state`
    and :meth:`evaluate`. Attributes that the simulator reads after :meth:`evaluate`:
    ``sliding`` (B, nv), the sliding variable if the law has one.

    Attributes:
        name: Registry name (``arsmc``, ``compared``, ...).
        needs_perturbation: True if :meth:`evaluate` uses the true perturbation
            (``oracle`` estimator; simulation only).
        needs_applied_torque: True if :meth:`complete` must be called with u.
    """

    name: ClassVar[str] = ""
    needs_perturbation: bool = False
    needs_applied_torque: bool = False

    def __init__(self, nq: int, nv: int, batch: int = 1) -> None:
        self.nq, self.nv, self.batch = nq, nv, int(batch)
        self.layout = StateLayout()
        self.acceleration_gain = np.zeros(nv)
        self.sliding = np.zeros((self.batch, nv))

    @property
    def state_size(self) -> int:
        """Size nz of the controller's integrated state."""
        return self.layout.size

    @abstractmethod
    def initial_state(self, q0: np.ndarray, dq0: np.ndarray) -> np.ndarray:
        """z(0) (B, nz) for runs starting at configurations q0 (B, nq), velocities dq0 (B, nv)."""

    @abstractmethod
    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        x: np.ndarray,
        dq: np.ndarray,
        reference: np.ndarray,
        z: np.ndarray,
        perturbation: np.ndarray | None,
        w: np.ndarray,
        dz: np.ndarray,
    ) -> None:
        """Torque and state derivative at one instant, for every run of the batch.

        Args:
            t: Time [s].
            q: Configurations (B, nq), for Pinocchio calls.
            x: Joint coordinates of q (B, nv) [rad], for errors.
            dq: Joint velocities (B, nv) [rad/s].
            reference: q_d, dq_d, ddq_d as rows (3, nv).
            z: Controller states (B, nz).
            perturbation: The true F̃ (B, nv) if ``needs_perturbation``, else None.
            w: Output, the torque without the acceleration feedback (B, nv) [N m].
            dz: Output, dz/dt (B, nz).
        """

    def bind(self, q, x, dq, z, dz, w):
        """A callable ``step(t, reference, perturbation)`` for fixed state buffers.

        The integrators hand the controller the same few buffers (views of their state
        arrays) at every stage; binding them once spares the per-call handling of
        :meth:`evaluate`'s nine arguments. ``step`` writes w and dz exactly as
        :meth:`evaluate` would for the buffers' current contents.
        """
        evaluate = self.evaluate

        def step(t, reference, perturbation):
            evaluate(t, q, x, dq, reference, z, perturbation, w, dz)

        return step

    def complete(  # noqa: B027 (optional hook; most controllers need nothing here)
        self, q: np.ndarray, dq: np.ndarray, z: np.ndarray, u: np.ndarray, dz: np.ndarray
    ) -> None:
        """Finish dz once the applied torque u (B, nv) is known (observers need it)."""

    def parts(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """The named parts of a state array (..., nz)."""
        return {name: self.layout.get(z, name) for name, _ in self.layout.parts}
