"""The Slotine-Li regressor in a parameter basis, for a batch of states.

A controller needs Y(q, dq, dq_r, ddq_r) in its own coordinates at every stage. This
evaluator makes the three Pinocchio calls of the polarization identity (decisions §13), then
selects and combines the basis columns in one compiled call. It holds a kinematic copy
of the model: the regressor depends on the kinematics only, and the controller must
not carry the true inertias.

A batch takes the compiled loop over Pinocchio's regressor (:mod:`arsmc.native`) where
it is built: one call for all runs, about 0.3 µs per run and evaluation of the
algorithm. Without it, a batch of a small arm is served in chunks of K runs, each chunk
by the same three calls on a composite of K copies of the arm (:mod:`arsmc.composite`):
on the paper's arm 0.6 µs per run and call instead of 1 µs. ``backend`` says which.
"""

from __future__ import annotations

import numba
import numpy as np
import pinocchio as pin

from .composite import chunk_size, chunk_starts, composite_model
from .native import NativeTriples
from .parameters import ParameterBasis

__all__ = ["BasisRegressor", "kinematic_model"]

_INERTIAL, _COMBINED, _GRAVITY, _VISCOUS, _COULOMB = 0, 1, 2, 3, 4


def kinematic_model(model: pin.Model) -> pin.Model:
    """A copy of ``model`` with every inertia, damping and friction value erased.

    What a controller may know of the arm: its kinematics. Regressor calls do not
    depend on the inertias, so they give the same result on this copy.
    """
    copy = model.copy()
    for i in range(copy.njoints):
        copy.inertias[i] = pin.Inertia.Zero()
    copy.damping[:] = 0.0
    copy.friction[:] = 0.0
    copy.armature[:] = 0.0
    return copy


@numba.njit(cache=True)
def _project_run(A, Bm, C, dq, spec, options, transform, selected, out):  # pragma: no cover
    """One run: basis columns from the raw triple (A, Bm, C) and dq, into out (nv, p).

    ``spec`` rows: column kind, column index; ``options``: [use transform, Coulomb
    smoothing]. (Packed: a compiled call costs per argument.)
    """
    nv = A.shape[0]
    kind = spec[0]
    index = spec[1]
    use_transform = options[0] != 0.0
    smoothing = options[1]
    ps = kind.shape[0]
    p = out.shape[1]
    for i in range(nv):
        for c in range(ps):
            k = kind[c]
            col = index[c]
            if k == 0:
                value = A[i, col] - Bm[i, col]
            elif k == 1:
                value = A[i, col] - Bm[i, col] + C[i, col]
            elif k == 2:
                value = C[i, col]
            elif col != i:
                value = 0.0
            elif k == 3:
                value = dq[i]
            elif smoothing > 0.0:
                value = np.tanh(dq[i] / smoothing)
            else:
                v = dq[i]
                value = (v > 0.0) - (v < 0.0)
            selected[i, c] = value
    if use_transform:
        for i in range(nv):
            for c in range(p):
                acc = 0.0
                for s in range(ps):
                    acc += selected[i, s] * transform[s, c]
                out[i, c] = acc
    else:
        for i in range(nv):
            for c in range(p):
                out[i, c] = selected[i, c]


@numba.njit(cache=True)
def _project(raw, dq, spec, options, transform, selected, out):  # pragma: no cover
    for b in range(raw.shape[0]):
        _project_run(
            raw[b, 0], raw[b, 1], raw[b, 2], dq[b], spec, options, transform, selected[b], out[b]
        )


@numba.njit(cache=True)
def _project_chunk(A, Bm, C, dq, at, spec, options, transform, selected, out):  # pragma: no cover
    """Runs at..at+K from a composite's block-diagonal raw triple (K nv, K ncol)."""
    nv = out.shape[1]
    copies = A.shape[0] // nv
    ncol = A.shape[1] // copies
    for k in range(copies):
        rows = slice(k * nv, (k + 1) * nv)
        cols = slice(k * ncol, (k + 1) * ncol)
        b = at + k
        _project_run(
            A[rows, cols],
            Bm[rows, cols],
            C[rows, cols],
            dq[b],
            spec,
            options,
            transform,
            selected[b],
            out[b],
        )


@numba.njit(cache=True)
def _polarize(dq, dq_r, plus, minus):  # pragma: no cover
    B, n = dq.shape
    for b in range(B):
        for j in range(n):
            plus[b, j] = 0.5 * (dq[b, j] + dq_r[b, j])
            minus[b, j] = 0.5 * (dq[b, j] - dq_r[b, j])


def _contiguous(*arrays: np.ndarray) -> tuple[list[np.ndarray], list[tuple]]:
    """The arrays as C-contiguous (B, n) buffers: each array itself where it is one,
    else a copy; ``copies`` lists the (copy, source) pairs to refresh before each use.
    (Pinocchio and the compiled loop take a batch's rows end to end.)"""
    inputs, copies = [], []
    for x in arrays:
        if not x.flags.c_contiguous:
            copies.append((np.empty(x.shape), x))
            x = copies[-1][0]
        inputs.append(x)
    return inputs, copies


class BasisRegressor:
    """Y(q, dq, dq_r, ddq_r) in a :class:`ParameterBasis`, batched.

    Args:
        model: The robot's Pinocchio model (only its kinematics are kept).
        basis: The coordinates of θ̂.
        batch: Number of runs evaluated together.
        smoothing: Velocity scale of a tanh Coulomb column [rad/s]; 0 for sign(dq).
        native: Let a batch use the compiled loop of :mod:`arsmc.native` if it is
            built (``backend`` says which path a batch takes).
    """

    def __init__(
        self,
        model: pin.Model,
        basis: ParameterBasis,
        batch: int = 1,
        smoothing=0.0,
        native: bool = True,
    ):
        self.model = kinematic_model(model)
        self.data = self.model.createData()
        # The velocity-only terms run on a gravity-free copy: gravity then needs no
        # cancelling, and an unsplit basis needs two calls instead of three.
        self._free = self.model.copy()
        self._free.gravity = pin.Motion.Zero()
        self._free_data = self._free.createData()
        self.basis = basis
        self.batch = int(batch)
        nv = self.model.nv
        self.nv = nv
        n_inertial = 10 * (self.model.njoints - 1)
        n_rigid = n_inertial * (2 if basis.split_gravity else 1)
        kind = np.empty(len(basis.selection), dtype=np.int64)
        index = np.empty(len(basis.selection), dtype=np.int64)
        for c, col in enumerate(basis.selection):
            if col < n_inertial:
                kind[c] = _INERTIAL if basis.split_gravity else _COMBINED
                index[c] = col
            elif col < n_rigid:
                kind[c], index[c] = _GRAVITY, col - n_inertial
            elif col < n_rigid + nv:
                kind[c], index[c] = _VISCOUS, col - n_rigid
            else:
                kind[c], index[c] = _COULOMB, col - n_rigid - nv
        self._use_transform = basis.transform is not None
        self.smoothing = float(smoothing)
        self._spec = np.stack([kind, index])
        self._options = np.array([float(self._use_transform), self.smoothing])
        self._transform = (
            np.ascontiguousarray(basis.transform, dtype=float)
            if basis.transform is not None
            else np.zeros((1, 1))
        )
        self.raw = np.zeros((self.batch, 3, nv, n_inertial))
        self._selected = np.zeros((self.batch, nv, len(kind)))
        self.Y = np.zeros((self.batch, nv, basis.size))
        self._plus = np.zeros((self.batch, nv))
        self._minus = np.zeros((self.batch, nv))
        # Runs are served in chunks of K: K = 1 on the models themselves, K > 1 on
        # composites of K copies (small arms, B > 1).
        self.chunk = chunk_size(self.model, self.batch)
        self._chunk_starts = chunk_starts(self.batch, self.chunk)
        # A batch takes the compiled loop (arsmc.native) where it is built and agrees.
        self._native = (
            NativeTriples.create(
                self._free if basis.split_gravity else self.model,
                self._free,
                self.model if basis.split_gravity else None,
            )
            if self.batch > 1 and native
            else None
        )
        if self.chunk > 1 and self._native is None:
            self._chunk_model = composite_model(self.model, self.chunk)
            self._chunk_free = composite_model(self._free, self.chunk)
            self._chunk_data = self._chunk_model.createData()
            self._chunk_free_data = self._chunk_free.createData()
        else:
            self._chunk_model, self._chunk_data = self.model, self.data
            self._chunk_free, self._chunk_free_data = self._free, self._free_data
        self._chunk_zero = np.zeros(self.chunk * nv)
        self._chunk_zero_block = np.zeros((self.chunk * nv, self.chunk * n_inertial))

    @property
    def size(self) -> int:
        """Number of parameters p."""
        return self.basis.size

    @property
    def backend(self) -> str:
        """The path of the regressor calls: ``single`` (one run), ``native`` (the compiled
        loop), ``composite`` (chunks of K > 1 runs) or ``loop`` (one run at a time)."""
        if self.batch == 1:
            return "single"
        if self._native is not None:
            return "native"
        return "composite" if self.chunk > 1 else "loop"

    def evaluate(self, q, dq, dq_r, ddq_r, v_plus=None, v_minus=None) -> np.ndarray:
        """Y for every run, (B, nv, p), in a buffer the next call overwrites.

        ``v_plus`` and ``v_minus`` are (dq ± dq_r)/2 if the caller has them already
        (the sliding surface does); they are computed otherwise.
        """
        if v_plus is None or v_minus is None:
            v_plus, v_minus = self._plus, self._minus
            _polarize(dq, dq_r, v_plus, v_minus)
        return self.bind(q, dq, v_plus, v_minus, ddq_r)()

    def bind(self, q, dq, v_plus, v_minus, ddq_r):
        """``regress()``: :meth:`evaluate` into ``self.Y`` for fixed (B, n) buffers, with
        every view and constant taken once: the buffers must stay the same arrays (their
        contents may change)."""
        if self.batch == 1:
            return self._bind_single(q, dq, v_plus, v_minus, ddq_r)
        inputs, copies = _contiguous(q, v_plus, v_minus, ddq_r)
        spec, options, transform = self._spec, self._options, self._transform
        selected, Y = self._selected, self.Y
        if self._native is not None:
            fill, raw = self._native.bind(*inputs, self.raw), self.raw

            def regress_native():
                for buffer, source in copies:
                    buffer[...] = source
                fill()
                _project(raw, dq, spec, options, transform, selected, Y)
                return Y

            return regress_native
        regressor = pin.computeJointTorqueRegressor
        free, free_data = self._chunk_free, self._chunk_free_data
        model, data = self._chunk_model, self._chunk_data
        zero, zero_block = self._chunk_zero, self._chunk_zero_block
        split = self.basis.split_gravity
        # split: both velocity terms gravity-free, gravity alone from the third call;
        # unsplit: gravity rides on the first term and the third block is zero.
        plus_model, plus_data = (free, free_data) if split else (model, data)
        k = self.chunk
        chunks = [
            (start, *(x[start : start + k].reshape(-1) for x in inputs))
            for start in self._chunk_starts
        ]

        def regress():
            for buffer, source in copies:
                buffer[...] = source
            for start, q_k, plus_k, minus_k, ddq_r_k in chunks:
                _project_chunk(
                    regressor(plus_model, plus_data, q_k, plus_k, ddq_r_k),
                    regressor(free, free_data, q_k, minus_k, zero),
                    regressor(model, data, q_k, zero, zero) if split else zero_block,
                    dq,
                    start,
                    spec,
                    options,
                    transform,
                    selected,
                    Y,
                )
            return Y

        return regress

    def _bind_single(self, q, dq, v_plus, v_minus, ddq_r):
        """:meth:`bind` for one run: its row views straight into the calls (a loop over
        one chunk costs a single run about 8 % of its speed)."""
        regressor = pin.computeJointTorqueRegressor
        free, free_data, model, data = self._free, self._free_data, self.model, self.data
        zero, zero_block = self._chunk_zero, self._chunk_zero_block
        plus_model, plus_data = (free, free_data) if self.basis.split_gravity else (model, data)
        q0, dq0, plus0, minus0, ddq_r0 = q[0], dq[0], v_plus[0], v_minus[0], ddq_r[0]
        spec, options, transform = self._spec, self._options, self._transform
        selected, Y, Y0 = self._selected[0], self.Y, self.Y[0]
        split = self.basis.split_gravity

        def regress():
            _project_run(
                regressor(plus_model, plus_data, q0, plus0, ddq_r0),
                regressor(free, free_data, q0, minus0, zero),
                regressor(model, data, q0, zero, zero) if split else zero_block,
                dq0,
                spec,
                options,
                transform,
                selected,
                Y0,
            )
            return Y

        return regress

    def project(self, raw: np.ndarray, dq: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Basis columns of raw regressor triples (B, 3, nv, 10 n_bodies) into ``out``.

        The triple (A, B, C) stands for A - B in the inertial columns, C in the gravity
        columns (A - B + C unsplit), and ``dq`` (B, nv) fills the friction columns. The
        observer builds M dq, C dq and g this way from its own Pinocchio calls.
        """
        _project(raw, dq, self._spec, self._options, self._transform, self._selected, out)
        return out
