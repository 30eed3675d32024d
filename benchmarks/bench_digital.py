"""The digital controller's step on panda with the observer, against the law alone.

    python benchmarks/bench_digital.py [--calls N] [--sensors]

Measures, in the same run and interleaved:

1. ``DigitalController.step(t, q, dq)``: everything a robot's loop calls once per
   period (encoder pipeline, reference, the law, acceleration estimate, delay line,
   observer's torque input, the state's Euler step, numpy in and out);
2. the law's bound evaluation alone on the same buffers (what the law costs);
3. the Pinocchio calls the law makes alone: the ceiling.

Prints the median and the 99th percentile per call [µs], the share of a 1 kHz period
that stays free, and the ratios 1/2 (the glue) and 1/3. The target: a median of at
most 100 µs (90 % of a 1 kHz period free), 30 µs aimed at.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

import arsmc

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--sensors", action="store_true", help="2^17-count encoders, delay 1")
    args = parser.parse_args()
    scenario = {**SCENARIO, **(REAL_SENSORS if args.sensors else {})}
    digital = arsmc.digital_controller(scenario)
    sampled = digital.sampled
    t, q, dq = _trajectory(digital, args.calls)
    digital.reset(q[0], dq[0])

    law, ref = sampled._control, sampled.ref
    model = sampled.controller.regressor.model if hasattr(sampled.controller, "regressor") else None
    data = model.createData() if model is not None else None
    zero = np.zeros(digital.nv)

    def pinocchio_calls(k):
        # the law's regressor calls (three of the polarization) plus the observer's seven
        for _ in range(10):
            pin.computeJointTorqueRegressor(model, data, q[k], dq[k], zero)

    step_times, law_times, pin_times = [], [], []
    for k in range(args.calls):
        start = time.perf_counter()
        digital.step(t[k], q[k], dq[k])
        middle = time.perf_counter()
        law(t[k], ref)
        end = time.perf_counter()
        if data is not None:
            pinocchio_calls(k)
        pin_times.append(time.perf_counter() - end)
        step_times.append(middle - start)
        law_times.append(end - middle)
    skip = min(200, args.calls // 10)  # compilation and caches warm up
    step_us = np.array(step_times[skip:]) * 1e6
    law_us = np.array(law_times[skip:]) * 1e6
    pin_us = np.array(pin_times[skip:]) * 1e6
    median = float(np.median(step_us))
    print(f"panda, arsmc with observer, {'2^17 encoders + delay 1' if args.sensors else 'ideal'}")
    print(f"  step()           median {median:6.1f} µs   p99 {np.percentile(step_us, 99):6.1f} µs")
    print(f"  law alone        median {np.median(law_us):6.1f} µs")
    print(f"  Pinocchio alone  median {np.median(pin_us):6.1f} µs  (10 regressor calls)")
    print(
        f"  step / law = {median / np.median(law_us):.2f}   step / Pinocchio = "
        f"{median / np.median(pin_us):.2f}"
    )
    print(f"  1 kHz period free: {1 - median / 1000:.1%}  (target >= 90 %, median <= 100 µs)")


if __name__ == "__main__":
    main()
