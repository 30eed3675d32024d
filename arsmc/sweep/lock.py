"""One session at a time in a sweep folder.

Two sessions writing one folder would both run every pending run and number their
chunks alike. ``DIR/.lock`` is created exclusively (``O_CREAT | O_EXCL``) for the
length of a session and holds who took it. A lock left by a session that died on
this machine (its process is gone) is taken over; one held by a live process, or
taken on another host (which this machine cannot check), is an error that says who
holds it and how to clear it.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

from ..errors import SweepError

__all__ = ["session_lock"]

_NAME = ".lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _holder(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


@contextlib.contextmanager
def session_lock(folder: str | Path) -> Iterator[Path]:
    """Hold ``folder/.lock`` for the block; removed when the block ends, however it ends.

    Raises:
        SweepError: Another live session holds the folder, or a session on another
            host does (or did: remove the file if that session is gone).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / _NAME
    me = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _holder(path)
            pid, host = holder.get("pid"), holder.get("host")
            since = holder.get("since")
            when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(since)) if since else "?"
            if host == me["host"] and isinstance(pid, int) and not _alive(pid):
                warnings.warn(
                    f"{folder}: taking over the lock of session pid {pid} (since {when}), "
                    "which is no longer running",
                    stacklevel=3,
                )
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                continue
            raise SweepError(
                f"another sweep session holds this folder (pid {pid} on {host}, since "
                f"{when}); wait for it to end, or remove {path} if it is gone",
                str(folder),
            ) from None
        with os.fdopen(fd, "w") as handle:
            json.dump(me, handle)
        break
    else:  # pragma: no cover - a third session took the stale lock between our tries
        raise SweepError(f"could not take {path}: another session took it first", str(folder))
    try:
        yield path
    finally:
        if _holder(path).get("pid") == me["pid"]:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
