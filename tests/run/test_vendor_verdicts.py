"""The sampled verdict on a vendor arm as shipped: the Kinova Jaco v2 of Drake's models
(tests/data/vendor/drake-models-jaco), whose 0.001 kg last link makes its sampled loop
stiff. With the default law and the momentum observer at 1 kHz, arsmc must either run it
without diverging or refuse it before handing back a result, saying why and what the
verdict rests on; a shorter control period that the verdict passes must run.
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


@pytest.mark.filterwarnings("ignore")  # its meshes are not shipped here
def test_the_default_law_at_1_khz_runs_or_is_refused_saying_why():
    try:
        result = simulate(_sampled(1e-3, 2.0))
    except RealizabilityError as refused:
        message = str(refused)
        # what the verdict rests on: the linear test along the reference, then the run
        assert "linearized sampled loop" in message and "postures along the reference" in message
        assert "nonlinear sampled run" in message and "diverged at t =" in message
        assert "use other gains" in message
    else:  # a pass: the run it is about does not diverge
        assert result.status == "ok"
        assert np.all(np.isfinite(result.q))


@pytest.mark.filterwarnings("ignore")
def test_at_2_khz_the_verdict_passes_and_the_run_tracks():
    result = simulate(_sampled(5e-4, 2.0))
    assert result.status == "ok"
    # every joint within 10 % of its reference amplitude over the run's tail
    amplitude = np.ptp(result.q_d, axis=0) / 2
    tail = np.asarray(result.metrics["max_abs_error_tail"])
    assert np.all(np.isfinite(tail)) and np.all(tail < 0.1 * amplitude), tail / amplitude
