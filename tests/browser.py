"""Drive a headless Chromium for the viewer tests: screenshots and the loaded DOM.

Only local pages are opened (``file://`` or a server on the loopback interface). Each
call starts a fresh browser with its own throw-away profile, and the whole process
group is killed if it overruns its timeout. WebGL runs in software (SwiftShader).
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
from PIL import Image

__all__ = ["chromium", "dump_dom", "screenshot"]

_NAMES = ("chromium", "chromium-browser")
_LOCAL_HOSTS = {"127.0.0.1", "localhost", "::1"}
_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--force-device-scale-factor=1",
    # WebGL in software; acceptable because only local, trusted pages are opened.
    "--enable-unsafe-swiftshader",
)


def chromium() -> str | None:
    """Path of the Chromium executable, or None if it is not installed."""
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(
    url: str, width: int = 800, height: int = 600, budget_ms: int = 8000, timeout: float = 60.0
) -> np.ndarray:
    """RGB screenshot (height, width, 3) of ``url`` after ``budget_ms`` of virtual time."""
    with tempfile.TemporaryDirectory(prefix="arsmc-chromium-") as folder:
        target = Path(folder) / "shot.png"
        _run(
            url,
            folder,
            [f"--screenshot={target}", f"--window-size={width},{height}"],
            budget_ms,
            timeout,
        )
        if not target.is_file():
            raise RuntimeError(f"chromium wrote no screenshot of {url}")
        with Image.open(io.BytesIO(target.read_bytes())) as image:
            return np.asarray(image.convert("RGB"))


def dump_dom(url: str, budget_ms: int = 8000, timeout: float = 60.0) -> str:
    """The serialised DOM of ``url`` after ``budget_ms`` of virtual time."""
    with tempfile.TemporaryDirectory(prefix="arsmc-chromium-") as folder:
        return _run(url, folder, ["--dump-dom"], budget_ms, timeout)


def _run(url: str, folder: str, extra: list[str], budget_ms: int, timeout: float) -> str:
    _check_local(url)
    executable = chromium()
    if executable is None:
        raise RuntimeError("chromium is not installed")
    profile = Path(folder) / "profile"
    command = [
        executable,
        *_FLAGS,
        f"--user-data-dir={profile}",
        f"--virtual-time-budget={budget_ms}",
        *extra,
        url,
    ]
    process = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group, killed whole on a timeout
    )
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise RuntimeError(f"chromium did not finish {url} within {timeout:g} s") from None
    if process.returncode != 0:
        tail = err.decode("utf-8", "replace").strip().splitlines()[-3:]
        raise RuntimeError(f"chromium failed on {url} (status {process.returncode}): {tail}")
    return out.decode("utf-8", "replace")


def _check_local(url: str) -> None:
    parsed = urlparse(url)
    if parsed.scheme == "file" or (parsed.scheme == "http" and parsed.hostname in _LOCAL_HOSTS):
        return
    raise ValueError(f"only file:// and loopback http:// pages are opened, not {url}")
