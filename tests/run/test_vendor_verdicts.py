"""The sampled verdict on a vendor arm as shipped: the Kinova Jaco v2 of Drake's models
(tests/data/vendor/drake-models-jaco), whose 0.001 kg last link makes its sampled loop
stiff. With the default law and the momentum observer, sampled at 1 and 2 kHz, the
verdict passes and the run tracks; gains its sampled loop cannot run are refused before a
result is handed back, saying what the verdict rests on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arsmc.core.errors import RealizabilityError
from arsmc.run.simulation import simulate

JACO = (
    Path(__file__).resolve().parents[1]
    / "data/vendor/drake-models-jaco/jaco_description/urdf/j2s7s300_arm.urdf"
)


def _sampled(control_dt: float, duration: float) -> dict:
    return {
        "robot": {"source": str(JACO)},
        "controller": {"estimator": "observer"},
        "simulator": {
            "mode": "sampled",
            "control_dt": control_dt,
            "dt": control_dt / 5,
            "duration": duration,
        },
    }


@pytest.mark.parametrize("control_dt", [1e-3, 5e-4])
@pytest.mark.filterwarnings("ignore")  # its meshes are not shipped here
def test_the_default_law_runs_sampled_and_tracks(control_dt):
    """The verdict passes the defaults (they follow the 0.001 kg link) and the run it is
    about tracks: every joint within 10 % of its reference amplitude over the tail."""
    result = simulate(_sampled(control_dt, 2.0))
    assert result.status == "ok"
    assert result.info["verdict"]  # what the pass rests on is recorded
    amplitude = np.ptp(result.q_d, axis=0) / 2
    tail = np.asarray(result.metrics["max_abs_error_tail"])
    assert np.all(np.isfinite(tail)) and np.all(tail < 0.1 * amplitude), tail / amplitude


@pytest.mark.filterwarnings("ignore")
def test_gains_the_sampled_loop_cannot_run_are_refused_saying_why():
    """K_p = 100 on every joint, the 0.001 kg link's included (its default is about 1e-4):
    refused before a result is handed back, naming what the verdict rests on."""
    scenario = _sampled(1e-3, 1.0)
    scenario["controller"]["Kp"] = [100.0] * 7
    with pytest.raises(RealizabilityError) as refused:
        simulate(scenario)
    message = str(refused.value)
    assert "cannot run sampled at control_dt = 0.001 s" in message
    assert "linearized sampled loop" in message
    assert "postures along the reference" in message
