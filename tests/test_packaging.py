"""The wheel ships every subpackage and the robots, and the tests run against it."""

from __future__ import annotations

import sys
from pathlib import Path

import arsmc
from arsmc.model.catalog import known_robots

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {"arsmc"} | {
        "arsmc." + ".".join(p.parent.relative_to(ROOT / "arsmc").parts)
        for p in (ROOT / "arsmc").rglob("__init__.py")
        if p.parent != ROOT / "arsmc"
    }
    missing = found - listed
    assert not missing, f"add {sorted(missing)} to [tool.setuptools] packages"
    assert "arsmc._robots" in listed


def test_the_shipped_arm_is_found():
    entry = known_robots()["kelly_2dof"]
    assert entry.path.is_file() and entry.path.name == "kelly_2dof.urdf"
    assert Path(arsmc.__file__).is_file()


def test_a_hung_test_dumps_every_threads_traceback(pytestconfig):
    """pyproject's faulthandler_timeout: a test that hangs (one in a Dask LocalCluster sat
    silent in a futex) prints where every thread waits, well after the slowest test
    finishes (about 60 s: test_reproduce's report fixture)."""
    assert pytestconfig.pluginmanager.has_plugin("faulthandler")
    timeout = float(pytestconfig.getini("faulthandler_timeout"))  # a str in some pytests
    assert 120 <= timeout <= 600  # twice the slowest test at least; a hang speaks in minutes
