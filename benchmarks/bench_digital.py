"""The digital controller's step on panda with the observer: compiled, Python, and the
Pinocchio calls it makes.

    python benchmarks/bench_digital.py [--calls N] [--sensors] [--rounds R]

Measures, in the same run and interleaved, per call:

1. ``DigitalController.step(t, q, dq)``: everything a robot's loop calls once per
   period (encoder pipeline, reference, the law, acceleration estimate, delay line,
   observer's torque input, the state's Euler step, numpy in and out), on the compiled
   period of :mod:`arsmc.sim.sampled_loop` where it is built;
2. the same step on the Python path (a controller built with ``ARSMC_COMPILED=0``);
3. the Pinocchio regressor calls the compiled period makes (the law's polarization
   triple, the observer's triple and its two shifted momenta), alone in a compiled
   loop: the ceiling.

Prints the median and the 99th percentile per call [µs], the share of a 1 kHz period
that stays free, and the ratios. The target: a median of at most 100 µs (90 % of a
1 kHz period free), 30 µs aimed at.

Then the realizability check against the run it guards, in the same process, ``R``
rounds (medians): a 10 s sampled run of panda with the observer and its default gains
(which the check refuses at 1 kHz and scales, decisions §15), cold (the process's store
of linearizations emptied): the check (linearization, slopes, the scale search, the
check of the scaled gains) against the run's loop. The target: the check at most 10 %
of the run.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numba
import numpy as np

import arsmc
from arsmc.sim import compiled

SCENARIO = {
    "robot": {"source": "panda"},
    "controller": {"estimator": "observer"},
    "simulator": {"mode": "sampled", "control_dt": 1e-3},
}
REAL_SENSORS = {
    "sensors": {"counts_per_revolution": 2**17, "velocity": "difference"},
    "actuators": {"delay": 1},
}


def _trajectory(digital, n):
    robot_nv = digital.nv
    t = np.arange(n) * digital.period
    q = 0.2 * np.sin(np.outer(t, np.ones(robot_nv)) + np.arange(robot_nv))
    dq = 0.2 * np.cos(np.outer(t, np.ones(robot_nv)) + np.arange(robot_nv))
    return t, q, dq


@numba.njit
def _regressor_calls(control, observer, x, v):  # pragma: no cover
    """The compiled period's regressor calls, with their arguments, and nothing else."""
    surface = control[3]
    compiled._triples(control[5], control[6], x, surface[3], surface[4], surface[2], control[7])
    zeros = observer[5]
    compiled._triples(observer[0], observer[1], x, zeros, v, v, observer[9])
    compiled._momenta(observer[0], observer[22], observer[2], x, zeros, v, observer[10])
    compiled._momenta(observer[0], observer[22], observer[2], x, zeros, v, observer[11])


def _python_controller(scenario):
    saved = os.environ.get("ARSMC_COMPILED")
    os.environ["ARSMC_COMPILED"] = "0"
    try:
        return arsmc.digital_controller(scenario)
    finally:
        if saved is None:
            del os.environ["ARSMC_COMPILED"]
        else:
            os.environ["ARSMC_COMPILED"] = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--sensors", action="store_true", help="2^17-count encoders, delay 1")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the check vs the run")
    args = parser.parse_args()
    scenario = {**SCENARIO, **(REAL_SENSORS if args.sensors else {})}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        digital = arsmc.digital_controller(scenario)
        python = _python_controller(scenario)
    packs = digital.sampled.packs
    if packs is None:
        print("the compiled period is not built here (no extension): step() runs in Python")
    t, q, dq = _trajectory(digital, args.calls)
    digital.reset(q[0], dq[0])
    python.reset(q[0], dq[0])
    x, v = digital.sampled.x, digital.sampled.v

    step_times, python_times, pin_times = [], [], []
    for k in range(args.calls):
        start = time.perf_counter()
        digital.step(t[k], q[k], dq[k])
        middle = time.perf_counter()
        python.step(t[k], q[k], dq[k])
        end = time.perf_counter()
        if packs is not None:
            _regressor_calls(packs.control, packs.observer, x, v)
        pin_times.append(time.perf_counter() - end)
        step_times.append(middle - start)
        python_times.append(end - middle)
    skip = min(200, args.calls // 10)  # compilation and caches warm up
    step_us = np.array(step_times[skip:]) * 1e6
    python_us = np.array(python_times[skip:]) * 1e6
    pin_us = np.array(pin_times[skip:]) * 1e6
    median = float(np.median(step_us))
    print(f"panda, arsmc with observer, {'2^17 encoders + delay 1' if args.sensors else 'ideal'}")
    p99 = np.percentile(step_us, 99)
    print(f"  step()             median {median:6.1f} µs   p99 {p99:6.1f} µs")
    print(f"  step(), Python     median {np.median(python_us):6.1f} µs")
    if packs is not None:
        calls = 7 if packs.observer[22] else 9
        print(f"  regressor calls    median {np.median(pin_us):6.1f} µs  ({calls} calls, compiled)")
        print(
            f"  Python / step = {np.median(python_us) / median:.2f}   step / calls = "
            f"{median / np.median(pin_us):.2f}"
        )
    print(f"  1 kHz period free: {1 - median / 1000:.1%}  (target >= 90 %, median <= 100 µs)")
    check_against_run(args.rounds)


def check_against_run(rounds: int) -> None:
    """The realizability check of a 10 s panda sampled run against the run's loop."""
    from arsmc.run.scenario import resolve
    from arsmc.run.simulation import build, realizable_defaults
    from arsmc.sim import realizability

    given = resolve({**SCENARIO, "simulator": {**SCENARIO["simulator"], "duration": 10.0}})
    checks, runs = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(rounds + 1):  # the first round loads the compiled code
            realizability.clear_cache()
            start = time.perf_counter()
            experiment = realizable_defaults(build(given), given)
            middle = time.perf_counter()
            experiment.run()  # its own check reads the store: the loop alone
            end = time.perf_counter()
            checks.append(middle - start)
            runs.append(end - middle)
    check, run = float(np.median(checks[1:])), float(np.median(runs[1:]))
    print("\nrealizability check vs the 10 s panda sampled run it guards (cold store)")
    print(f"  check (build, linearize, scale, recheck)  median {check:6.3f} s")
    print(f"  run                                       median {run:6.3f} s")
    print(f"  check / run = {check / run:.1%}  (target <= 10 %)")


if __name__ == "__main__":
    main()
