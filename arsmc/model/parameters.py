"""Parameter bases: the coordinates an adaptive controller estimates θ̂ in.

The 10-per-body standard parameters are not identifiable: many combinations leave the
torques unchanged. :func:`base_parameters` reduces them to a minimal set by QR with
column pivoting on regressors stacked at seeded random states (Gautier 1990):

    Y_full = Y_base K,      θ_base = K π_full,      Y_base = Y_full P,     K P = I.

A :class:`ParameterBasis` holds P and K, so a regressor in base coordinates costs one
selection (and, for a basis other than the QR one, one small product) after the
three Pinocchio calls.

Two choices shape the set (decisions §10):

* ``known_zeros``: standard inertial parameters that the URDF gives as exactly zero
  (products of inertia of a symmetric link, a centre of mass on the link axis) are
  taken as known and left out. For the paper's arm this is what its model assumes.
* ``split_gravity``: the gravity part of the regressor gets parameters of its own, as
  in the paper, whose θ4, θ5 multiply gravity alone.

Viscous friction columns are always kept; Coulomb columns only for joints whose URDF
gives a friction level.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np

from .basis import ParameterBasis
from .regressor import standard_parameter_names, standard_parameters

if TYPE_CHECKING:
    from .robot import Robot

__all__ = ["ParameterBasis", "base_parameters", "change_basis"]


def _stacked_regressor(robot, split_gravity: bool, samples: int, seed: int) -> np.ndarray:
    Y = robot.regressor_function(split_gravity=split_gravity)
    q, dq, dq_r, ddq_r = robot.random_states(samples, seed=seed)
    return np.vstack([Y(*state) for state in zip(q, dq, dq_r, ddq_r, strict=True)])


_CACHE: dict[tuple, ParameterBasis] = {}


def _fingerprint(robot) -> bytes:
    """What the basis depends on: joint types and placements, inertias, friction."""
    model = robot.model
    digest = hashlib.sha1()
    for i in range(1, model.njoints):
        digest.update(model.joints[i].shortname().encode())
        digest.update(np.asarray(model.jointPlacements[i].homogeneous).tobytes())
        digest.update(np.asarray(model.inertias[i].toDynamicParameters()).tobytes())
    digest.update(np.asarray(robot.damping, float).tobytes())
    digest.update(np.asarray(robot.coulomb, float).tobytes())
    digest.update(np.asarray(model.gravity.linear).tobytes())
    return digest.digest()


def base_parameters(
    robot: Robot,
    *,
    split_gravity: bool = False,
    known_zeros: bool = True,
    samples: int | None = None,
    seed: int = 0,
    tol: float = 1e-9,
    coulomb: bool = True,
) -> ParameterBasis:
    """A minimal identifiable parameter set of a robot plus its friction terms.

    The result is cached by the robot's content (kinematics, inertias, friction) and the
    arguments, so loading the same arm again does not repeat the reduction; its arrays
    are read-only.

    Args:
        robot: The :class:`~arsmc.model.robot.Robot`.
        split_gravity: Give gravity its own parameters (see the module docstring).
        known_zeros: Leave out standard inertial parameters that are zero in the URDF.
        samples: Number of random states stacked; by default enough for four rows per
            column of the full regressor (and at least 20).
        seed: Seed of the random states; the same seed gives the same basis.
        tol: Relative threshold on |R_ii| / |R_00| below which a column is dependent.
        coulomb: Append a Coulomb term for each joint whose URDF gives friction; False
            leaves Coulomb friction out of the model, for a law that treats it as part
            of the perturbation it estimates (the paper's θ has no Coulomb entries).
    """
    key = (_fingerprint(robot), split_gravity, known_zeros, samples, seed, tol, coulomb)
    if key not in _CACHE:
        basis = _reduce(robot, split_gravity, known_zeros, samples, seed, tol, coulomb)
        for array in (basis.selection, basis.to_basis, basis.values):
            array.setflags(write=False)
        _CACHE[key] = basis
    return _CACHE[key]


def _reduce(robot, split_gravity, known_zeros, samples, seed, tol, coulomb) -> ParameterBasis:
    nv = robot.nv
    names_full = standard_parameter_names(robot.model, split_gravity)
    values_full = standard_parameters(robot.model, robot.damping, robot.coulomb, split_gravity)
    n_full = len(names_full)
    n_rigid = n_full - 2 * nv
    if samples is None:
        samples = max(20, -(-4 * n_full // nv))
    W = _stacked_regressor(robot, split_gravity, samples, seed)

    candidates = np.arange(n_rigid)
    if known_zeros:
        candidates = candidates[values_full[:n_rigid] != 0.0]
    Wc = W[:, candidates]
    scale = np.linalg.norm(Wc, axis=0)
    live = scale > tol * max(scale.max(), 1e-300)
    candidates, Wc, scale = candidates[live], Wc[:, live], scale[live]
    import scipy.linalg  # only arms without a given basis reduce theirs (0.2 s to import)

    _, R, piv = scipy.linalg.qr(Wc / scale, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > tol * diag[0]))
    independent = np.sort(piv[:rank])
    dependent = np.setdiff1d(np.arange(len(candidates)), independent)
    # W_dep = W_ind beta, so W π = W_ind (π_ind + beta π_dep)
    beta, *_ = np.linalg.lstsq(Wc[:, independent], Wc[:, dependent], rcond=None)
    rigid_cols = candidates[independent]

    friction_cols = [n_rigid + j for j in range(nv)]
    if coulomb:
        friction_cols += [n_rigid + nv + j for j in range(nv) if robot.coulomb[j] != 0.0]
    selection = np.concatenate([rigid_cols, friction_cols]).astype(int)

    K = np.zeros((len(selection), n_full))
    K[np.arange(rank), rigid_cols] = 1.0
    K[:rank, candidates[dependent]] = beta
    K[np.arange(rank, len(selection)), friction_cols] = 1.0

    names = []
    for row in range(rank):
        terms = [names_full[rigid_cols[row]]]
        terms += [
            names_full[c]
            for c, b in zip(candidates[dependent], beta[row], strict=True)
            if abs(b) > 1e-12
        ]
        names.append(" + ".join(terms[:1]) + (" (regrouped)" if len(terms) > 1 else ""))
    names += [names_full[c] for c in friction_cols]
    return ParameterBasis(
        name="base",
        names=tuple(names),
        split_gravity=split_gravity,
        selection=selection,
        transform=None,
        to_basis=K,
        values=K @ values_full,
    )


def change_basis(
    basis: ParameterBasis, T: np.ndarray, name: str, names: tuple[str, ...]
) -> ParameterBasis:
    """The same parameters in coordinates θ_new = T θ_basis (T square and invertible).

    The regressor becomes Y_new = Y_basis T⁻¹, so that Y_new θ_new = Y_basis θ_basis.

    Args:
        basis: The basis the parameters are in now.
        T: The change of coordinates [p x p].
        name: The new basis's name.
        names: One name per new coordinate.

    Raises:
        ValueError: T is not p x p, or ``names`` does not have p entries.
    """
    T = np.asarray(T, dtype=float)
    if T.shape != (basis.size, basis.size):
        raise ValueError(f"T must be {basis.size}x{basis.size}, got {T.shape}")
    if len(names) != basis.size:
        raise ValueError(f"expected {basis.size} names, got {len(names)}")
    T_inv = np.linalg.inv(T)
    transform = T_inv if basis.transform is None else basis.transform @ T_inv
    return ParameterBasis(
        name=name,
        names=tuple(names),
        split_gravity=basis.split_gravity,
        selection=basis.selection,
        transform=transform,
        to_basis=T @ basis.to_basis,
        values=T @ basis.values,
    )
