"""What watching costs: the paper's 20 s run with and without the live viewer.

Runs :func:`arsmc.simulate` on the paper's case (a) (20 s, 1 ms steps, not paced)
alternately without and with ``live=viewer`` (what ``arsmc simulate --live`` does
without ``--realtime``), in interleaved rounds so that a slow phase of the machine
favours neither, and reports the best and the median of each and their ratio. The
live figures are split into the run loop (the integrator while the publisher thread
streams) and the fixed costs around it: drawing the scene before the run and sending
the replay after it. The viewer's own start (a server process, once per command) is
reported apart. On a busy machine wall times are noisy; the CPU time of this process
(all its threads: the run and the publisher) is a steadier measure of the work added,
and the server's CPU time is what the other process spends. No browser is attached, as
when nobody has opened the page yet; a page costs the browser's process, not this one::

    python benchmarks/bench_live.py
    python benchmarks/bench_live.py --rounds 9 --robot panda
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import psutil

import arsmc
from arsmc.scenario import load_scenario
from arsmc.simulation import build, to_result
from arsmc.viz import start_viewer
from arsmc.viz.live import watch_run


def plain_run(scenario, server) -> dict[str, float]:
    start, cpu = time.perf_counter(), time.process_time()
    experiment = build(scenario)
    built, cpu_built = time.perf_counter(), time.process_time()
    trajectory = experiment.run()
    ran, cpu_ran = time.perf_counter(), time.process_time()
    to_result(experiment, trajectory)
    done, cpu_done = time.perf_counter(), time.process_time()
    return {
        "total": done - start,
        "loop": ran - built,
        "cpu loop": cpu_ran - cpu_built,
        "cpu total": cpu_done - cpu,
    }


def live_run(scenario, viewer, server) -> dict[str, float]:
    server_cpu = _cpu(server)
    start, cpu = time.perf_counter(), time.process_time()
    experiment = build(scenario)
    built = time.perf_counter()
    with watch_run(viewer, experiment) as monitor:
        drawn, cpu_drawn = time.perf_counter(), time.process_time()
        trajectory = experiment.run(monitor)
        ran, cpu_ran = time.perf_counter(), time.process_time()
        result = to_result(experiment, trajectory)
        monitor.finish(result)
    done, cpu_done = time.perf_counter(), time.process_time()
    return {
        "total": done - start,
        "loop": ran - drawn,
        "scene": drawn - built,
        "replay": done - ran,
        "frames": monitor.stream.frames,
        "cpu loop": cpu_ran - cpu_drawn,
        "cpu total": cpu_done - cpu,
        "server cpu": _cpu(server) - server_cpu,
    }


def _cpu(process: psutil.Process) -> float:
    times = process.cpu_times()
    return times.user + times.system


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    parser.add_argument("--robot", default=None, help="another robot (default: the paper's)")
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario(None)
        if args.robot is not None:
            scenario = arsmc.load_scenario(None, [f"robot.source={args.robot!r}"])
    start = time.perf_counter()
    viewer = start_viewer()
    started = time.perf_counter() - start
    plain: list[dict[str, float]] = []
    live: list[dict[str, float]] = []
    server = psutil.Process(viewer._process.pid)
    with viewer, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain_run(scenario, server), live_run(scenario, viewer, server)  # compile, warm up
        for _ in range(args.rounds):
            plain.append(plain_run(scenario, server))
            live.append(live_run(scenario, viewer, server))

    def best(rows, key):
        return min(r[key] for r in rows)

    def median(rows, key):
        return statistics.median(r[key] for r in rows)

    duration = scenario.get("simulator", {}).get("duration", 20.0)
    print(f"{args.robot or 'the paper case (a)'}: {duration:g} s simulated, {args.rounds} rounds")
    print(f"viewer start (once per command): {started:.2f} s")
    print("                       best [s]  median [s]")
    for label, rows, key in (
        ("plain run loop", plain, "loop"),
        ("live run loop", live, "loop"),
        ("plain total", plain, "total"),
        ("live total", live, "total"),
        ("  live: scene", live, "scene"),
        ("  live: replay", live, "replay"),
        ("plain CPU, run loop", plain, "cpu loop"),
        ("live CPU, run loop", live, "cpu loop"),
        ("plain CPU, total", plain, "cpu total"),
        ("live CPU, total", live, "cpu total"),
        ("  server CPU (live)", live, "server cpu"),
    ):
        print(f"{label:<22} {best(rows, key):8.3f}  {median(rows, key):10.3f}")
    frames = median(live, "frames")
    rate = frames / median(live, "loop")
    print(f"frames sent per live run (median): {frames:.0f}, {rate:.0f} per s")
    for key, label in (
        ("loop", "run loop"),
        ("total", "whole run"),
        ("cpu loop", "CPU time of the run loop"),
        ("cpu total", "CPU time of the whole run"),
    ):
        ratio_best = best(live, key) / best(plain, key)
        ratio_median = median(live, key) / median(plain, key)
        print(
            f"overhead of --live on the {label}: {100 * (ratio_best - 1):+.1f} % (best), "
            f"{100 * (ratio_median - 1):+.1f} % (median)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
