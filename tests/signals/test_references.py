"""References and disturbances: the paper's formulas, and derivatives by finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arsmc.core.errors import ConfigError
from arsmc.signals.disturbances import Step, SumOfSines, paper_disturbance
from arsmc.signals.references import Hold, Quintic, Sinusoid, Waypoints, paper_reference


def _check_derivatives(reference, times, h=1e-5, tol=1e-6):
    for t in times:
        q_m, dq_m, _ = reference.sample(t - h)
        q_p, dq_p, _ = reference.sample(t + h)
        _, dq, ddq = reference.sample(t)
        np.testing.assert_allclose((q_p - q_m) / (2 * h), dq, atol=tol)
        np.testing.assert_allclose((dq_p - dq_m) / (2 * h), ddq, atol=tol)


def test_paper_reference_is_eq_20():
    omega = 1.7
    reference = paper_reference(omega)
    for t in (0.0, 0.4, 3.3):
        q, dq, _ddq = reference.sample(t)
        np.testing.assert_allclose(
            q, [math.pi / 2 + math.sin(omega * t), math.cos(omega * t)], atol=1e-14
        )
        np.testing.assert_allclose(
            dq, [omega * math.cos(omega * t), -omega * math.sin(omega * t)], atol=1e-14
        )
    np.testing.assert_allclose(paper_reference().sample(0.0)[0], [1.5707963, 1.0], atol=1e-7)
    _check_derivatives(reference, [0.1, 1.0, 5.0])


def test_sinusoid_with_several_terms():
    reference = Sinusoid(
        offset=[0.1, -0.2],
        amplitude=[[0.3, 0.1], [0.2, 0.05]],
        omega=[[1.0, 5.0], [2.0, 7.0]],
        phase=[[0.0, 1.0], [0.5, 0.0]],
    )
    q = reference.sample(0.9)[0]
    assert q[0] == pytest.approx(0.1 + 0.3 * math.sin(0.9) + 0.1 * math.sin(4.5 + 1.0))
    _check_derivatives(reference, [0.2, 2.0])


def test_quintic_reaches_the_goal_at_rest():
    reference = Quintic([0.0, 1.0], [1.0, -1.0], duration=2.0)
    np.testing.assert_allclose(reference.sample(0.0)[0], [0.0, 1.0])
    q, dq, _ddq = reference.sample(2.0)
    np.testing.assert_allclose(q, [1.0, -1.0])
    np.testing.assert_allclose(dq, 0.0, atol=1e-12)
    np.testing.assert_allclose(reference.sample(1.0)[0], [0.5, 0.0])  # symmetric midpoint
    _check_derivatives(reference, [0.3, 1.0, 1.7])


def test_waypoints_from_csv(tmp_path):
    path = tmp_path / "path.csv"
    path.write_text("t,q1,q2\n0,0,0\n1,0.5,-0.2\n2,1.0,0.3\n3,0.2,0.0\n")
    reference = Waypoints.from_csv(path, nv=2)
    np.testing.assert_allclose(reference.sample(1.0)[0], [0.5, -0.2])
    np.testing.assert_allclose(reference.sample(0.0)[1], 0.0, atol=1e-12)  # clamped ends
    np.testing.assert_allclose(reference.sample(5.0)[0], [0.2, 0.0], atol=1e-14)  # holds the end
    _check_derivatives(reference, [0.5, 1.5, 2.5], tol=1e-5)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,q1\n0,0\n1,1\n", "expected time and 2 joint values"),
        ("0,0,0\n", "at least 2 waypoints"),
        ("0,0,0\n0,1,1\n", "strictly increasing"),
        ("0,0,0\n1,a,1\n", "not numbers"),
    ],
)
def test_waypoints_reject_bad_files(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        Waypoints.from_csv(path, nv=2)


def test_hold_and_step():
    q, dq, ddq = Hold([0.2, 0.3]).sample(4.0)
    np.testing.assert_allclose(q, [0.2, 0.3])
    assert not dq.any() and not ddq.any()
    step = Step([400.0, 200.0], onset=1.0)
    np.testing.assert_allclose(step(0.5), 0.0)
    np.testing.assert_allclose(step(1.0), [400.0, 200.0])


def test_paper_disturbance_is_eq_21():
    d = paper_disturbance()
    for t in (0.0, 0.37, 2.5, 11.0):
        expected = [
            200 * math.cos(1.7 * math.pi * (t + 12)) + 300 * math.sin(math.pi * t),
            100 * math.sin(1.35 * math.pi * (t + 12)) + 50 * math.cos(2 * t),
        ]
        np.testing.assert_allclose(d(t), expected, rtol=1e-10, atol=1e-9)
    peak = max(abs(d(t)[0]) for t in np.linspace(0, 20, 20001))
    assert 480 < peak < 500  # decisions §8: about 500 N m on joint 1


def test_sum_of_sines_offset():
    d = SumOfSines(
        amplitude=[[1.0], [2.0]], omega=[[1.0], [1.0]], phase=[[0.0], [0.0]], offset=[5.0, -5.0]
    )
    np.testing.assert_allclose(d(math.pi / 2), [6.0, -3.0])


def test_the_sines_kernel_sees_one_type_whatever_arrays_it_is_given():
    """Read-only or broadcast inputs (a frozen scenario's arrays) are copied: the kernel
    compiles once, not once per flag combination (it compiled five times in a CI run)."""
    import numba

    def frozen(values):
        array = np.array(values, dtype=float)
        array.setflags(write=False)
        return array

    given = Sinusoid(frozen([0.1, 0.2]), frozen([1.0, 2.0]), frozen([1.0, 3.0]))
    plain = Sinusoid([0.1, 0.2], [1.0, 2.0], 1.0, 0.5)
    arrays = ("offset", "amplitude", "omega", "phase")
    assert [numba.typeof(getattr(given, a)) for a in arrays] == [
        numba.typeof(getattr(plain, a)) for a in arrays
    ]
    noise = SumOfSines(frozen([[1.0], [2.0]]), frozen([[1.0], [3.0]]), 0.0, frozen([0.0, 1.0]))
    other = SumOfSines([[1.0], [2.0]], [[1.0], [3.0]], [[0.0], [0.5]])
    assert [numba.typeof(getattr(noise, a)) for a in arrays] == [
        numba.typeof(getattr(other, a)) for a in arrays
    ]
    expected = [0.1 + np.sin(0.3), 0.2 + 2.0 * np.sin(0.9)]  # q_d = offset + A sin(w t)
    np.testing.assert_allclose(given.sample(0.3)[0], expected, rtol=1e-12)
