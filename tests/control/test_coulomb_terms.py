"""Which laws put the URDF's Coulomb friction in θ̂ (docs/decisions.md §15).

The proposed law with the oracle estimates F̃ = τ_d - F_c (eq. 6), all the Coulomb
torque, so its θ̂ has no Coulomb terms; with the observer, and for the other sliding laws,
the base set keeps one per joint with URDF friction.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from urdf_text import joint, link, urdf

from arsmc.control.arsmc_law import ArsmcConfig, ArsmcController
from arsmc.control.slotine_li import SlotineLiController
from arsmc.model.parameters import base_parameters
from arsmc.model.robot import load_robot

FRICTION = '<dynamics damping="0.003" friction="0.2"/>'
AXIS = '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="20" velocity="2"/>'


@pytest.fixture
def arm(write_urdf):
    text = urdf(
        link("l1", "2.0"),
        joint("j1", "revolute", "base", "l1", AXIS + FRICTION),
        link("l2", "0.2", ("0.002", "0.002", "0.002")),
        joint("j2", "revolute", "l1", "l2", AXIS),  # no friction: no Coulomb term
    )
    return load_robot(str(write_urdf("friction.urdf", text)))


def _coulomb(controller) -> list[str]:
    return [n for n in controller.basis.names if n.endswith(".coulomb")]


def test_only_the_oracle_law_leaves_the_coulomb_terms_out(arm):
    oracle = ArsmcController(arm, ArsmcConfig.for_robot(arm))
    observer = ArsmcController(arm, ArsmcConfig.for_robot(arm, estimator="observer"))
    assert _coulomb(oracle) == []
    assert _coulomb(observer) == _coulomb(SlotineLiController(arm)) == ["j1.coulomb"]
    full = base_parameters(arm)
    assert oracle.basis.names == tuple(n for n in full.names if n != "j1.coulomb")
    # the rest of the basis is the same reduction: the same rows of the same transform
    keep = [i for i, n in enumerate(full.names) if n != "j1.coulomb"]
    np.testing.assert_array_equal(oracle.basis.to_basis, full.to_basis[keep])
    # θ̂(0) nominal: the URDF's values × 1.2 (inertial), × 1/1.2 (friction)
    assert observer.theta0[0, full.names.index("j1.coulomb")] == pytest.approx(0.2 / 1.2)


def test_an_identification_with_coulomb_terms_serves_the_oracle_law(arm, tmp_path):
    full = base_parameters(arm)
    values = np.arange(1.0, full.size + 1.0)
    path = tmp_path / "identification.json"
    path.write_text(json.dumps({"names": list(full.names), "base_parameters": list(values)}))
    oracle = ArsmcController(arm, ArsmcConfig.for_robot(arm, theta0=str(path)))
    expected = [v for n, v in zip(full.names, values, strict=True) if n != "j1.coulomb"]
    np.testing.assert_array_equal(oracle.theta0[0], expected)
