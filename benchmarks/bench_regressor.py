"""Cost of the exact Slotine-Li regressor against the raw Pinocchio calls it is built on.

``SlotineLiRegressor.evaluate`` polarizes ``pin.computeJointTorqueRegressor`` (decisions §13):
the textbook form takes three calls, Y(q, (dq+dq_r)/2, ddq_r), Y(q, (dq-dq_r)/2, 0) and
Y(q, 0, 0). The baseline here is those three raw calls with their velocities computed
beforehand, so the ratio is what the evaluator costs on top of plain Pinocchio: the
velocity sums, the subtraction into the output buffer and the friction columns. The
target is a ratio of at most 1.5 for the default (gravity not split) regressor.

Both are timed in the same run, over the same states, best of several repeats::

    python benchmarks/bench_regressor.py            # panda
    python benchmarks/bench_regressor.py --robot ur5 --repeat 9
"""

from __future__ import annotations

import argparse
import timeit
import warnings

import numpy as np
import pinocchio as pin

from arsmc import load_robot

TARGET_RATIO = 1.5


def _best_per_call(func, n_states: int, number: int, repeat: int) -> float:
    """Best time of one evaluation over ``repeat`` runs of ``number`` sweeps [s]."""
    runs = timeit.repeat(func, number=number, repeat=repeat)
    return min(runs) / (number * n_states)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda", help="robot name or URDF (default panda)")
    parser.add_argument("--states", type=int, default=50, help="states swept per run")
    parser.add_argument("--number", type=int, default=100, help="sweeps per timed run")
    parser.add_argument("--repeat", type=int, default=7, help="timed runs; the best is kept")
    args = parser.parse_args(argv)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # degenerate-limit notes are not the point here
        robot = load_robot(args.robot)
    model, data = robot.model, robot.model.createData()
    states = list(zip(*robot.random_states(args.states, seed=0), strict=True))
    zero = np.zeros(robot.nv)
    raw_inputs = [(q, 0.5 * (dq + dq_r), 0.5 * (dq - dq_r), ddq_r) for q, dq, dq_r, ddq_r in states]

    def raw_three_calls() -> None:
        for q, v_plus, v_minus, ddq_r in raw_inputs:
            pin.computeJointTorqueRegressor(model, data, q, v_plus, ddq_r)
            pin.computeJointTorqueRegressor(model, data, q, v_minus, zero)
            pin.computeJointTorqueRegressor(model, data, q, zero, zero)

    def sweep(regressor) -> None:
        evaluate = regressor.evaluate
        for q, dq, dq_r, ddq_r in states:
            evaluate(q, dq, dq_r, ddq_r)

    evaluators = {
        "evaluate": robot.regressor_function(),
        "evaluate (split gravity)": robot.regressor_function(split_gravity=True),
    }
    timing = (args.states, args.number, args.repeat)
    # Interleave, so that a slow phase of the machine does not favour either side.
    best = {"raw": np.inf, **{name: np.inf for name in evaluators}}
    for _ in range(3):
        best["raw"] = min(best["raw"], _best_per_call(raw_three_calls, *timing))
        for name, regressor in evaluators.items():
            best[name] = min(best[name], _best_per_call(lambda r=regressor: sweep(r), *timing))

    print(
        f"{robot.name}: nv = {robot.nv}, {robot.n_bodies} bodies, Y is "
        f"{robot.nv} x {evaluators['evaluate'].n_columns}; best of {3 * args.repeat} runs "
        f"of {args.number} x {args.states} states"
    )
    print(f"  3 raw computeJointTorqueRegressor calls  {best['raw'] * 1e6:8.2f} us")
    for name in evaluators:
        ratio = best[name] / best["raw"]
        print(f"  {name:<39} {best[name] * 1e6:8.2f} us   ratio {ratio:.2f}")
    verdict = "met" if best["evaluate"] / best["raw"] <= TARGET_RATIO else "NOT met"
    print(f"  target ratio <= {TARGET_RATIO} for evaluate: {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
