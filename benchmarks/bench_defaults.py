"""Every law's defaults on the vendor files and the named arms: the corpus table's columns.

Runs :data:`arsmc.study.corpus.RUNS` (5 s of the default reference: arsmc and Slotine-Li
continuous, arsmc sampled at 1 kHz with the observer, computed torque, PD plus gravity)
on the vendor description files of docs/robot_files.md, checked out as their
repositories ship them under VENDOR (one folder per repository, named ``owner+name``),
and on arms that load by name. Prints one row per arm (the worst joint's tail error /
amplitude, the step when it is not 1 ms, a divergence's time) and, with ``--json``,
saves every run.

    python benchmarks/bench_defaults.py VENDOR [--arms kelly_2dof,panda,...] [--jobs 2]
    python benchmarks/bench_defaults.py VENDOR --only fr3,wx250s --runs arsmc,pd-gravity
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

VENDOR_FILES: dict[str, tuple[str, dict]] = {
    "irb2400": ("ros-industrial+abb/abb_irb2400_support/urdf/irb2400.xacro", {}),
    "m10ia": ("ros-industrial+fanuc/fanuc_m10ia_support/urdf/m10ia.xacro", {}),
    "mh5": ("ros-industrial+motoman/motoman_mh5_support/urdf/mh5.xacro", {}),
    "fr3": ("frankaemika+franka_description/robots/fr3/fr3.urdf.xacro", {}),
    "gen3": ("Kinovarobotics+ros_kortex/kortex_description/robots/gen3.xacro", {}),
    "gen3_lite": (
        "Kinovarobotics+ros_kortex/kortex_description/robots/gen3_lite_gen3_lite_2f.xacro",
        {},
    ),
    "wx250s": (
        "Interbotix+interbotix_ros_manipulators/interbotix_ros_xsarms/"
        "interbotix_xsarm_descriptions/urdf/wx250s.urdf.xacro",
        {},
    ),
    "px100": (
        "Interbotix+interbotix_ros_manipulators/interbotix_ros_xsarms/"
        "interbotix_xsarm_descriptions/urdf/px100.urdf.xacro",
        {},
    ),
    "lite6": (
        "xArm-Developer+xarm_ros2/xarm_description/urdf/xarm_device.urdf.xacro",
        {"robot_type": "lite", "dof": "6"},
    ),
}
"""label -> (file under VENDOR, xacro arguments)."""

NAMED = (
    "kelly_2dof,panda,ur5,ur10,double_pendulum,so100,finger_edu,talos_left_arm,z1,"
    "xarm7,kinova,kuka_iiwa,franka_panda,xarm6,xarm6_gripper,ur3e,ur5e"
)
"""Arms loaded by name (example-robot-data, shipped, pybullet_data, airo-models)."""


def _one(label: str, table: dict | None, runs: tuple) -> dict:
    import warnings

    from arsmc.study.corpus import check_arm

    warnings.simplefilter("ignore")
    start = time.perf_counter()
    try:
        check = check_arm(label, runs=runs, robot_table=table)
    except Exception as exc:  # a file that does not load is a row too
        return {"name": label, "error": f"{type(exc).__name__}: {exc}"}
    row = dataclasses.asdict(check)
    row["seconds"] = time.perf_counter() - start
    return row


def _cell(run: dict) -> str:
    if run["status"] == "error":
        return "error: " + run["message"][:60]
    if run["status"] != "ok":
        return f"DIVERGED ({run['message'][:40]})"
    text = f"{run['worst']:.3f} {run['joint']}"
    if abs(run["dt"] - 1e-3) > 1e-12:
        text += f" dt={run['dt']:g}"
    return text if run["tracks"] else text + " FAIL"


def main(argv: list[str] | None = None) -> int:
    from arsmc.study.corpus import RUNS

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("vendor", type=Path, help="folder of the vendor repositories")
    parser.add_argument("--arms", default=NAMED, help="arms by name ('' for none)")
    parser.add_argument("--only", help="a comma-separated subset of the vendor labels")
    parser.add_argument("--runs", help="a comma-separated subset of the run labels")
    parser.add_argument("--jobs", type=int, default=1, help="processes")
    parser.add_argument("--json", type=Path, help="save every run here")
    args = parser.parse_args(argv)
    runs = RUNS
    if args.runs:
        wanted = [r.strip() for r in args.runs.split(",")]
        runs = tuple(r for r in RUNS if r[0] in wanted or r[1] in wanted)
    vendor = (
        {k: v for k, v in VENDOR_FILES.items() if k in args.only.split(",")}
        if args.only
        else VENDOR_FILES
    )
    tasks: list[tuple[str, dict | None]] = []
    for label, (path, xacro_args) in vendor.items():
        table: dict = {"source": str(args.vendor / path)}
        if xacro_args:
            table["xacro_args"] = xacro_args
        tasks.append((label, table))
    if not args.only:
        tasks += [(name, None) for name in args.arms.split(",") if name.strip()]
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(_one, label, table, runs) for label, table in tasks]
        rows = []
        for future in futures:
            row = future.result()
            rows.append(row)
            if "error" in row:
                print(f"{row['name']:>16}: {row['error']}", flush=True)
                continue
            cells = " | ".join(_cell(r) for r in row["runs"])
            print(f"{row['name']:>16} ({row['seconds']:.0f} s): {cells}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
