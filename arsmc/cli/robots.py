"""``arsmc robots``: the arms that can be loaded by name."""

from __future__ import annotations

import argparse
import warnings

from ..catalog import known_robots
from ..errors import ArsmcError
from ..robot import load_robot


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("robots", help="list the shipped and example-robot-data arms")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    rows = []
    for name, entry in known_robots().items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                joints = str(load_robot(name).nv)
            except ArsmcError as exc:
                joints = f"unusable: {exc}"
        rows.append((name, joints, entry.origin, entry.description))
    width = max(len(r[0]) for r in rows)
    print(f"{'name':<{width}}  joints  source              description")
    for name, joints, origin, description in rows:
        print(f"{name:<{width}}  {joints:>6}  {origin:<18}  {description}")
    return 0
