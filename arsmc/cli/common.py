"""Helpers the sub-commands share: checking the command line, writing output folders
whole, describing and printing runs.

Every parser is built from these, so this module imports nothing heavy (no numpy):
``arsmc --help`` loads it and little else.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import fnmatch
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core.atomic import write_text
from ..core.errors import ConfigError
from ..core.output_paths import remove_stale, temporary_prefix, through_link

if TYPE_CHECKING:
    from ..core.progress import ProgressBar
    from ..run.result import SimulationResult

__all__ = [
    "add_common_options",
    "at_least",
    "describe",
    "format_gains",
    "format_metrics",
    "free_port",
    "output_file",
    "output_folder",
    "path_argument",
    "port_number",
    "positive_number",
    "progress_bar",
    "staged_entries",
    "staged_output",
    "write_json",
    "write_text",
]


def add_common_options(
    parser: argparse.ArgumentParser,
    *,
    out_help: str = "output folder",
    overrides: bool = True,
    plots: bool = True,
) -> None:
    """``--set``, ``--out``, ``--no-plots`` and ``--quiet``, worded alike everywhere."""
    if overrides:
        add_overrides(parser)
    add_out(parser, out_help)
    if plots:
        parser.add_argument(
            "--no-plots", dest="plots", action="store_false", help="write no PNG plots"
        )
    parser.add_argument(
        "--quiet", action="store_true", help="print nothing but errors, no progress bar"
    )


def add_overrides(
    parser: argparse.ArgumentParser,
    help: str = "override one scenario key, e.g. controller.lambda_min=70 (repeatable)",
) -> None:
    """``--set KEY=VALUE`` (repeatable), into ``args.overrides``."""
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help
    )


def add_out(parser: argparse.ArgumentParser, help: str = "output folder") -> None:
    """``--out DIR`` (a non-empty path; None when not given), into ``args.out``."""
    parser.add_argument("--out", type=path_argument, default=None, metavar="DIR", help=help)


# -- the command line's values, checked by argparse before anything runs ----------------
def at_least(minimum: int):
    """An argparse type: an integer of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got '{text}'") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def add_executor_options(
    parser: argparse.ArgumentParser, purpose: str = "", workers: str = "worker processes"
) -> None:
    """``--executor``, ``--scheduler`` and ``--workers``: where a command's runs go
    (:mod:`arsmc.study.sweep.executors`), for ``sweep`` and ``compare --gains tuned``.

    Args:
        parser: The command's parser.
        purpose: What the runs are, opening ``--executor``'s help ("" for none).
        workers: What ``--workers`` counts.
    """
    from ..study.sweep.executors import EXECUTORS

    where = "local processes (default), a Dask cluster, or this process"
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help=f"{purpose}: {where}" if purpose else where,
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="address of a running Dask scheduler (with --executor dask)",
    )
    parser.add_argument(
        "--workers",
        type=at_least(1),
        default=None,
        metavar="N",
        help=f"{workers} (local, Dask LocalCluster); default: all cores",
    )


def positive_number(text: str) -> float:
    """An argparse type: a positive finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def port_number(text: str) -> int:
    """An argparse type: a TCP port, 1..65535."""
    value = at_least(1)(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port in 1..65535, got {value}")
    return value


def free_port(port: int | None, key: str = "--port") -> None:
    """Refuse a web port that something already listens on, before any work starts (the
    viewer binds it only after the run). None (the first free one) is always fine."""
    import socket

    if port is None:
        return
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            raise ConfigError(
                key, f"port {port} on 127.0.0.1 is not available ({exc.strerror or exc})"
            ) from None


def path_argument(text: str) -> Path:
    """An argparse type: a path, not empty (``--out ""`` would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    if "\0" in text:
        raise argparse.ArgumentTypeError("a path cannot hold a NUL character")
    return Path(text)


# -- outputs ----------------------------------------------------------------------------
def _writable_place(path: Path, key: str) -> None:
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(key, f"cannot be created: {ancestor} is not a folder", str(path))
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(key, f"cannot be created: {ancestor} is not writable", str(path))


def output_folder(path: Path, key: str = "--out") -> Path:
    """Check, before anything runs, that the output folder can be written, or fail naming
    ``key``. Nothing is created: a run that fails on bad input leaves no empty folder.

    Raises:
        ConfigError: The path is a file, a symbolic link to nothing, or sits in a place
            that cannot be written.
    """
    path = Path(path)
    through_link(path, key)  # a link is written through; one to nothing is refused now
    if path.exists() and not path.is_dir():
        raise ConfigError(key, "exists and is not a folder", str(path))
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ConfigError(key, "is not writable", str(path))
        if not os.access(path.absolute().parent, os.W_OK | os.X_OK):
            raise ConfigError(key, "cannot be replaced: its parent is not writable", str(path))
        return path
    _writable_place(path, key)
    return path


def output_file(path: Path, key: str) -> Path:
    """Check, before anything runs, that a file can be written at ``path``.

    Raises:
        ConfigError: It is a folder, lies under a file, or in a place that cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(key, "is a folder; give the file to write", str(path))
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(key, "is not writable", str(path))
    _writable_place(path, key)
    return path


def _replaceable(folder: Path, own: Sequence[str]) -> None:
    """Refuse to replace a folder that holds anything arsmc did not write there."""
    foreign = [
        entry.name
        for entry in folder.iterdir()
        if not any(fnmatch.fnmatch(entry.name, pattern) for pattern in own)
    ]
    if foreign:
        shown = ", ".join(sorted(foreign)[:3]) + (", ..." if len(foreign) > 3 else "")
        raise ConfigError(
            "--out",
            f"holds files that arsmc did not write ({shown}); a run replaces its "
            "output folder whole: choose another --out, or empty it",
            str(folder),
        )


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, exchange = -100, 2
    done = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), exchange)
    return done == 0


@contextlib.contextmanager
def staged_output(out: Path, own: Sequence[str] = ("*",)) -> Iterator[Path]:
    """A temporary folder beside ``out``, renamed into place whole when the block succeeds.

    Every output folder is written this way: a run that fails or is interrupted leaves
    the previous ``out`` (or none) as it was and no temporary; a run that succeeds
    replaces ``out`` whole, so nothing of an earlier run (its plots, say) stays beside
    the new result. A folder holding files that do not match ``own`` (what the command
    writes) is refused, so that ``--out ~`` cannot erase a home folder.

    Raises:
        ConfigError: ``out`` is a file, cannot be written, or holds foreign files.
    """
    out = Path(out)
    output_folder(out)
    out = through_link(out)  # --out LINK: the folder it points to is replaced, the link stays
    if out.is_dir():
        _replaceable(out, own)
    parent = out.absolute().parent
    made = _make_parents(parent)
    remove_stale(parent, out.name)  # the stages of runs that were killed
    stage = Path(tempfile.mkdtemp(prefix=temporary_prefix(out.name), suffix=".tmp", dir=parent))
    os.chmod(stage, 0o777 & ~_umask())
    done = False
    try:
        yield stage
        _replace(stage, out)
        done = True
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
        if not done:
            for folder in reversed(made):  # the folders made for it, if still empty
                with contextlib.suppress(OSError):
                    folder.rmdir()


def _make_parents(folder: Path) -> list[Path]:
    """Make ``folder`` and its missing parents; the ones made, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    made = []
    for path in reversed(missing):
        with contextlib.suppress(FileExistsError):
            path.mkdir()
            made.append(path)
    return made


def _replace(new: Path, old: Path) -> None:
    """Put ``new`` where ``old`` is, whole: a swap in one step where the system has it."""
    if old.is_dir() and new.is_dir() and _exchange(new, old):
        shutil.rmtree(new, ignore_errors=True)  # new now holds the old one
        return
    aside = None
    if old.is_dir():
        aside = old.with_name(f"{temporary_prefix(old.name)}old")
        os.replace(old, aside)
    os.replace(new, old)
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def staged_entries(out: Path) -> Iterator[Path]:
    """A temporary folder whose entries, when the block succeeds, each replace the entry
    of the same name in ``out`` whole (a file atomically, a folder as a whole).

    For outputs written into a folder that holds other things too (``arsmc reproduce
    --out docs``): the report and its figures folder are replaced, nothing else is touched.
    """
    out = Path(out)
    output_folder(out)
    made = _make_parents(out.absolute())
    remove_stale(out, "arsmc")
    stage = Path(tempfile.mkdtemp(prefix=temporary_prefix("arsmc"), suffix=".tmp", dir=out))
    done = False
    try:
        yield stage
        for entry in sorted(stage.iterdir()):
            _replace(entry, out / entry.name)
        done = True
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
        if not done:
            for folder in reversed(made):
                with contextlib.suppress(OSError):
                    folder.rmdir()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def progress_bar(label: str, quiet: bool) -> ProgressBar:
    """A progress bar on stderr for runs over about a second; silent if quiet or not a tty."""
    from ..core.progress import ProgressBar, progress_enabled

    return ProgressBar(label, progress_enabled(quiet))


def describe(result: SimulationResult) -> str:
    """One line: robot, controller, estimator, λ_min, integration."""
    info = result.info
    scenario = result.scenario
    parts = [f"robot {scenario['robot']['source']}", f"controller {info['controller']}"]
    if info.get("estimator"):
        parts.append(f"estimator {info['estimator']}")
    if info.get("lambda_min") is not None:
        parts.append(f"lambda_min = {info['lambda_min']:g}")
    sim = scenario["simulator"]  # complete: the defaults are in it
    parts.append(f"{sim['mode']} {sim['integrator']}, dt = {sim['dt']:g} s, {sim['duration']:g} s")
    lines = [", ".join(parts)]
    if info.get("gains"):
        lines.append("gains: " + format_gains(info["gains"]))
    for key in ("step_note", "gain_note"):
        if info.get(key):
            lines.append(info[key])
    lines += [f"reference: {note}" for note in info.get("reference_notes", [])]
    return "\n".join(lines)


def format_gains(gains: dict[str, Any]) -> str:
    """The gains of a run on one line: a scalar where every joint has the same value."""
    parts = []
    for key, value in gains.items():
        values = [float(v) for v in (value if isinstance(value, list) else [value])]
        if len(set(values)) == 1:
            parts.append(f"{key} = {values[0]:.4g}")
        elif key == "gamma":
            parts.append(f"gamma = {len(values)} values in [{min(values):.3g}, {max(values):.3g}]")
        else:
            parts.append(f"{key} = [{', '.join(f'{v:.3g}' for v in values)}]")
    return ", ".join(parts)


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically; NaN and inf become null."""
    return write_text(path, json.dumps(_clean(data), indent=2) + "\n")


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _number(value: Any, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}g}"


def format_metrics(result: SimulationResult) -> str:
    """A short per-joint table of the main metrics."""
    m = result.metrics
    names = result.joint_names
    units = result.joint_units
    header = (
        f"{'joint':<14}{'max|e| tail':>13}{'rms e tail':>12}{'peak |tau|':>12}"
        f"{'limit':>8}{'t over':>9}  units"
    )
    mixed = "m" in units
    lines = [
        f"tail: the last {100 * m.get('tail', 0.5):.0f}% of the run (from t = "
        f"{_number(m.get('tail_start'))} s); errors in rad"
        + (" (m on prismatic joints)" if mixed else "")
        + ", torques in N m"
        + (" (N)" if mixed else "")
        + ", times in s",
        header,
    ]
    for j, name in enumerate(names):
        unit = "m, N" if units[j] == "m" else "rad, N m"
        lines.append(
            f"{name:<14}{_number(m['max_abs_error_tail'][j]):>13}{_number(m['rms_error_tail'][j]):>12}"
            f"{_number(m['peak_torque'][j]):>12}{_number(m['torque_limit'][j]):>8}"
            f"{_number(m['time_over_limit'][j]):>9}  {unit}"
        )
    return "\n".join(lines)
