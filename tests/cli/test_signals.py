"""SIGINT, SIGTERM and SIGKILL against running commands: nothing outlives them.

Each test starts ``arsmc`` as a child process, waits until it is really working (the
viewer serving, the sweep's workers running), sends the signal and then checks the
process table: every process the command had started (the meshcat bridge; the
sweep's workers, forkserver and resource tracker) is gone, the web port is free again,
the sweep's lock is released and its folder can be resumed.

"Gone" is waited for, up to a time that only a hang exceeds: issue 11's 2 s is how fast
they go on an idle machine, not something a loaded one can promise.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from arsmc.study.sweep import parse_study, read_table, run_sweep
from arsmc.study.sweep.study import tomllib

CHILDREN_GONE_WITHIN = 120.0  # seconds: a hang, not a speed (2 s idle, as issue 11 asks)

ARSMC = [sys.executable, "-c", "from arsmc.cli import console; console()"]  # as the script


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _port_free(port: int) -> bool:
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _alive(processes: list[psutil.Process]) -> list[str]:
    alive = []
    for process in processes:
        try:
            if process.is_running() and process.status() != psutil.STATUS_ZOMBIE:
                alive.append(" ".join(process.cmdline())[:120])
        except psutil.NoSuchProcess:
            pass
    return alive


def _wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def _finish(process: subprocess.Popen, timeout: float) -> tuple[int, str]:
    """The process's exit status and stderr once it has exited (its pipes drained as it
    runs); one still running after ``timeout`` fails the test with the stack of each of
    its threads, which the CLI prints on SIGUSR1, then is killed."""
    try:
        _, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGUSR1)
        time.sleep(2.0)
        process.kill()
        _, err = process.communicate()
        raise AssertionError(
            f"still running {timeout:g} s after its signal; its stacks:\n{err}"
        ) from None
    return process.returncode, err


def _gone_within(processes: list[psutil.Process], seconds: float) -> list[str]:
    deadline = time.monotonic() + seconds
    while _alive(processes) and time.monotonic() < deadline:
        time.sleep(0.05)
    return _alive(processes)


@pytest.fixture(scope="module")
def saved_result(tmp_path_factory) -> Path:
    from arsmc import simulate

    path = tmp_path_factory.mktemp("view") / "result.npz"
    simulate(overrides=["simulator.duration=0.05"]).save(path)
    return path


def test_signals_stop_view_its_bridge_and_free_the_port(saved_result):
    """SIGINT and SIGTERM (two viewers at once): the bridge gone, the port free. SIGUSR1
    just before prints the viewer's stacks and stops nothing."""
    viewers = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        port = _free_port()
        process = subprocess.Popen(
            [*ARSMC, "view", str(saved_result), "--port", str(port)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        viewers[signum] = (process, port)
    try:
        children = {}
        for signum, (process, port) in viewers.items():
            for line in process.stdout:  # wait until the viewer serves
                if line.startswith("open "):
                    break
            children[signum] = _descendants(process.pid)
            assert children[signum] and not _port_free(port)
        for signum, (process, _) in viewers.items():
            process.send_signal(signal.SIGUSR1)  # its stacks on stderr, and it goes on serving
            process.send_signal(signum)
        sent = time.monotonic()
        for signum, (process, port) in viewers.items():
            left = CHILDREN_GONE_WITHIN - (time.monotonic() - sent)
            assert _gone_within(children[signum], max(left, 0.0)) == []
            status, err = _finish(process, CHILDREN_GONE_WITHIN)
            assert status == 0  # the viewer serves until stopped: that is normal
            assert _port_free(port)
            assert "Traceback" not in err
            assert "(most recent call first)" in err  # the stacks SIGUSR1 asked for
    finally:
        for process, _ in viewers.values():
            if process.poll() is None:
                process.kill()


SLOW = "import time\n\ndef torque(t):\n    time.sleep(0.0003)\n    return [0.0, 0.0]\n"
"""A disturbance that takes its time: a run lasts seconds however fast the engine is."""

STUDY = """
[study]
name = "slow"
batch = 1
[scenario.plant]
disturbance = "function"
disturbance_function = "SLOW:torque"
[scenario.simulator]
duration = 1.0
[[axis]]
vary = "q0"
joint = "shoulder"
values = [0.0, 0.1, 0.2, 0.3]
"""


def test_signals_stop_sweeps_their_workers_and_helpers(tmp_path):
    """Three sweeps at once (their start-up is the slow part): SIGINT, SIGTERM and SIGKILL.

    SIGINT and SIGTERM: exit 130 / 143 with one line, every child (workers, forkserver,
    resource tracker) gone after the signal, the lock released, no temporaries.
    SIGKILL cannot be handled: the workers notice that the sweep is gone and exit, the
    forkserver and the resource tracker follow; the next session takes over the lock
    and stores every run exactly once.
    """
    (tmp_path / "slow.py").write_text(SLOW)
    text = STUDY.replace("SLOW", str(tmp_path / "slow.py"))
    study = tmp_path / "slow.toml"
    study.write_text(text)
    signals = {"int": signal.SIGINT, "term": signal.SIGTERM, "kill": signal.SIGKILL}
    started = {}
    for name in signals:
        out = tmp_path / name
        workers = "2" if name == "term" else "1"
        command = [*ARSMC, "sweep", str(study), "--out", str(out), "--workers", workers]
        process = subprocess.Popen(
            [*command, "--no-plots"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        started[name] = (process, out, 3 + int(workers) - 1)
    try:
        for process, out, count in started.values():  # working: workers, forkserver, tracker
            _wait_for(
                lambda p=process, o=out, n=count: (
                    (o / ".lock").exists() and len(_descendants(p.pid)) >= n
                ),
                120,
                "the sweep's lock and workers",
            )
        time.sleep(0.3)
        children = {name: _descendants(p.pid) for name, (p, _, _) in started.items()}
        for name, (process, _, _) in started.items():
            process.send_signal(signals[name])
        sent = time.monotonic()
        for name in started:
            left = CHILDREN_GONE_WITHIN - (time.monotonic() - sent)
            assert _gone_within(children[name], max(left, 0.0)) == [], name
        for name, (process, out, _) in started.items():
            status, stderr = _finish(process, CHILDREN_GONE_WITHIN)
            assert "Traceback" not in stderr, stderr
            if name == "kill":
                assert status == -signal.SIGKILL
                assert (out / ".lock").exists()  # left by the killed session
                continue
            assert status == 128 + signals[name], stderr
            assert stderr.strip().splitlines()[-1] == (
                f"arsmc sweep: interrupted ({signals[name].name})"
            )
            assert not (out / ".lock").exists()
            assert not list((out / "chunks").glob(".*"))  # no temporaries left behind
    finally:
        for process, _, _ in started.values():
            if process.poll() is None:
                process.kill()
    resumed = parse_study(tomllib.loads(text), name="slow")  # the same hash: resumed
    with pytest.warns(UserWarning, match="no longer running"):
        report = run_sweep(resumed, tmp_path / "kill", executor="inline", plots=False)
    rows = read_table(tmp_path / "kill" / "runs.csv")
    assert [row["run"] for row in rows] == [0, 1, 2, 3]
    assert report.ran + report.skipped == 4


def test_an_empty_lock_file_is_taken_over(tmp_path):
    from arsmc.study.sweep.lock import session_lock

    (tmp_path / ".lock").write_text("")
    with session_lock(tmp_path) as path:
        assert str(os.getpid()) in path.read_text()
    assert not (tmp_path / ".lock").exists()


def test_a_held_lock_is_refused_with_its_holder(tmp_path):
    from arsmc.core.errors import SweepError
    from arsmc.study.sweep.lock import session_lock

    code = (
        "import sys, time; from arsmc.study.sweep.lock import session_lock\n"
        f"with session_lock({str(tmp_path)!r}):\n"
        "    print('held', flush=True); time.sleep(30)\n"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(SweepError, match=f"pid {holder.pid} on "), session_lock(tmp_path):
            pass
    finally:
        holder.kill()
        holder.wait()
    with session_lock(tmp_path):  # flock released by the system when the holder died
        pass


BLOCKING = '''import os
import time
from pathlib import Path

HERE = Path(__file__).parent


def torque(t):
    """At t > 0 (in a worker's run, not when the study is checked), say so and wait."""
    if t > 0:
        marker = HERE / f"running-{os.getpid()}"
        if not marker.exists():
            marker.write_text("")
        deadline = time.monotonic() + 120
        while not (HERE / "release").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
    return [0.0, 0.0]
'''
"""A disturbance whose run waits until released: the sweep is mid-run when signalled,
however fast the engine is, and a worker cannot finish on its own before the signal."""


def test_sigterm_stops_a_sweep_on_a_local_dask_cluster(tmp_path):
    """SIGTERM to a sweep on a LocalCluster (a worker process, busy in a run it cannot
    leave): one line, exit 143, the worker and every other child (resource tracker)
    gone, the lock released; the sweep resumes and stores every run once."""
    pytest.importorskip("dask.distributed")
    signum = signal.SIGTERM
    (tmp_path / "block.py").write_text(BLOCKING)
    text = STUDY.replace("SLOW", str(tmp_path / "block.py")).replace(
        "duration = 1.0", "duration = 0.05"
    )
    study = tmp_path / "block.toml"
    study.write_text(text)
    out = tmp_path / "out"
    command = [*ARSMC, "sweep", str(study), "--out", str(out), "--executor", "dask"]
    process = subprocess.Popen(
        [*command, "--workers", "1", "--no-plots"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:

        def running() -> bool:  # a run started in the worker process
            pids = {int(p.name.split("-")[1]) for p in tmp_path.glob("running-*")}
            return bool(pids - {process.pid}) or process.poll() is not None

        _wait_for(running, 120, "a run in the Dask worker")
        assert process.poll() is None, process.stderr.read()
        children = _descendants(process.pid)
        assert len(children) >= 2  # the worker and the resource tracker
        assert (out / ".lock").exists()
        process.send_signal(signum)
        assert _gone_within(children, CHILDREN_GONE_WITHIN) == []
        status, stderr = _finish(process, CHILDREN_GONE_WITHIN)
        assert status == 128 + signum, stderr
        assert stderr.strip().splitlines() == [f"arsmc sweep: interrupted ({signum.name})"]
        assert not (out / ".lock").exists()
    finally:
        (tmp_path / "release").write_text("")
        if process.poll() is None:
            process.kill()
    resumed = parse_study(tomllib.loads(text), name="slow")
    report = run_sweep(resumed, out, executor="inline", plots=False)
    rows = read_table(out / "runs.csv")
    assert [row["run"] for row in rows] == [0, 1, 2, 3]
    assert report.ran + report.skipped == 4


def test_a_closed_pipe_on_stdout_ends_the_command_silently():
    """`arsmc robots | head -1`: the reader has gone; no error line, no Python message,
    the status of a command that SIGPIPE ended (141)."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone before anything is printed
    try:
        done = subprocess.run(
            [*ARSMC, "robots"], stdout=write, stderr=subprocess.PIPE, text=True, timeout=120
        )
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (128 + signal.SIGPIPE, "")
