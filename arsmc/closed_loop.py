"""The closed loop f(t, X) of a plant and a controller, as the integrators call it.

:class:`ClosedLoop` evaluates dX/dt for a batch of states: the plant's forces, the
controller's torque and state derivative, the plant's acceleration under that torque
(the K_D dS loop closed exactly, decisions §4). Plant and controller are bound once to each
(state, derivative) buffer pair the integrator uses, so a stage makes no per-call
argument handling. :class:`PlantOnly` is the plant alone under a held command, for the
sampled mode.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .controllers.base import Controller
from .plant import Plant
from .references import Reference, TimeTable

__all__ = ["ClosedLoop", "PlantOnly"]


class ClosedLoop:
    """The closed loop f(t, X) of plant and controller, with its buffers."""

    def __init__(self, plant: Plant, controller: Controller, reference: Reference) -> None:
        self.plant, self.controller, self.reference = plant, controller, reference
        B, nq, nv = plant.batch, plant.nq, plant.nv
        self.nq, self.nv = nq, nv
        self.euclidean = nq == nv
        self.model = plant.model
        self._ref_buffer = np.zeros((3, nv))
        self.ref = self._ref_buffer
        self.w = np.zeros((B, nv))
        self.u = np.zeros((B, nv))
        self.x = np.zeros((B, nv))
        self.nx = nq + nv + controller.state_size
        self.nk = 2 * nv + controller.state_size
        self._cache: dict = {}
        self._stages: dict = {}
        self.table: TimeTable | None = None
        self.worst = np.zeros(B)
        self.always_torque = controller.needs_applied_torque or plant.saturate

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        if self.euclidean:
            return q
        neutral = pin.neutral(self.model)
        for b in range(q.shape[0]):
            self.x[b] = pin.difference(self.model, neutral, q[b])
        return self.x

    def _views(self, X: np.ndarray, K: np.ndarray):
        # The integrators pass the same few buffers over and over: slice them once.
        key = (id(X), id(K))
        views = self._cache.get(key)
        if views is None:
            nq, nv = self.nq, self.nv
            views = (
                X,
                K,
                X[:, :nq],
                X[:, nq : nq + nv],
                X[:, nq + nv :],
                K[:, :nv],
                K[:, nv : 2 * nv],
                K[:, 2 * nv :],
            )
            self._cache[key] = views
        return views

    def use_time_grid(self, h: float) -> None:
        """Tabulate the reference (and the plant its disturbance) on the half-step grid."""
        self.table = TimeTable(self.reference.sample_many, h)
        self.plant.use_time_grid(h)

    def _stage(self, X: np.ndarray, K: np.ndarray):
        """f for one (state, derivative) buffer pair, with plant and controller bound."""
        key = (id(X), id(K))
        cached = self._stages.get(key)
        if cached is not None:
            return cached
        _, _, q, dq, z, dq_out, ddq, dz = self._views(X, K)
        plant, controller = self.plant, self.controller
        x = q if self.euclidean else self.x
        forces, accelerate = plant.bind(q, dq, ddq)
        control = controller.bind(q, x, dq, z, dz, self.w)
        w, u = self.w, self.u
        perturbation = plant.perturbation if controller.needs_perturbation else None
        always = self.always_torque
        complete = controller.complete if controller.needs_applied_torque else None
        coordinates = None if self.euclidean else self.coordinates

        def stage(t, torque, k):
            table = self.table
            if k is not None and table is not None:
                i = k - table.start
                self.ref = table.values[i] if 0 <= i < table.block else table[k]
            else:
                self.reference.sample_into(t, self._ref_buffer)
                self.ref = self._ref_buffer
            forces(t, k)
            if coordinates is not None:
                coordinates(q)
            control(t, self.ref, perturbation)
            accelerate(w, u if torque or always else None)
            if complete is not None:
                complete(q, dq, z, u, dz)
            dq_out[:] = dq

        self._stages[key] = stage
        return stage

    def __call__(
        self, t: float, X: np.ndarray, K: np.ndarray, torque: bool = True, k: int | None = None
    ) -> None:
        """Write dX/dt (tangent: dq, ddq, dz) of the state X into K.

        ``torque``: also compute the applied torque ``self.u`` (needed for records,
        observers and saturation; skipped on the other RK4 stages). ``k``: the index of
        t on the half-step grid, if :meth:`use_time_grid` was called.
        """
        self._stage(X, K)(t, torque, k)

    def evaluate(
        self, t: float, X: np.ndarray, K: np.ndarray, torque: bool = True, k: int | None = None
    ) -> None:
        """The same as calling f, through every object's general method (no binding)."""
        _, _, q, dq, z, dq_out, ddq, dz = self._views(X, K)
        plant, controller = self.plant, self.controller
        if k is not None and self.table is not None:
            self.ref = self.table[k]
        else:
            self.reference.sample_into(t, self._ref_buffer)
            self.ref = self._ref_buffer
        plant.forces(t, dq, k)
        controller.evaluate(
            t,
            q,
            q if self.euclidean else self.coordinates(q),
            dq,
            self.ref,
            z,
            plant.perturbation if controller.needs_perturbation else None,
            self.w,
            dz,
        )
        plant.acceleration(q, dq, self.w, ddq, self.u if torque or self.always_torque else None)
        if controller.needs_applied_torque:
            controller.complete(q, dq, z, self.u, dz)
        dq_out[:] = dq


class PlantOnly:
    """f(t, X) of the plant alone under a held motor command (sampled mode).

    Args:
        f: The closed loop (plant, sizes, buffers).
        command: The held command (B, nv), read at every stage: the digital
            controller's torque buffer.
    """

    def __init__(self, f: ClosedLoop, command: np.ndarray) -> None:
        self.f = f
        self.command = command
        self.u = np.zeros_like(f.w)
        self._bound: dict = {}

    def __call__(self, t, X, K, torque: bool = True, k: int | None = None) -> None:
        key = (id(X), id(K))
        bound = self._bound.get(key)
        if bound is None:
            nq, nv = self.f.nq, self.f.nv
            q, dq = X[:, :nq], X[:, nq : nq + nv]
            bound = (*self.f.plant.bind(q, dq, K[:, nv : 2 * nv]), dq, K[:, :nv])
            self._bound[key] = bound
        forces, accelerate, dq, dq_out = bound
        forces(t, k)
        accelerate(self.command, self.u)
        dq_out[:] = dq
