"""The error policy of docs/errors.md, command by command, on the bad inputs of issue 11.

Every case runs ``arsmc`` in this process and asserts the policy: exit status 2, one
line on stderr of the form ``arsmc CMD: error: FILE: KEY: reason`` naming the file and
the key, never the catch-all "internal error" (which would mean a check is missing),
and nothing written beside the inputs.
"""

from __future__ import annotations

import json
import os
import warnings

import pytest

from arsmc.cli import main
from arsmc.core.errors import ConfigError, located, origin, read_text

SHORT = ["--set", "simulator.duration=0.02", "--no-plots", "--quiet"]
STUDY = (
    '[study]\nname = "s"\n[scenario.simulator]\nduration = 0.02\n'
    '[[axis]]\nvary = "q0"\njoint = "shoulder"\nvalues = [0.0, 0.5]\n'
)


# name -> (input files, arguments, text the one error line must contain)
CASES: dict[str, tuple[dict[str, bytes | str], list[str], str]] = {
    "scenario not UTF-8": (
        {"bad.toml": b'[robot]\nsource = "\xff\xfe"\n'},
        ["simulate", "bad.toml", *SHORT],
        "bad.toml: scenario: is not UTF-8 text (byte 0xff on line 2)",
    ),
    "scenario is a folder": (
        {"folder.toml/x": ""},
        ["simulate", "folder.toml", *SHORT],
        "folder.toml: scenario: is a folder",
    ),
    "study not UTF-8": (
        {"bad.toml": b'[study]\nname = "\xff"\n'},
        ["sweep", "bad.toml", "--quiet"],
        "bad.toml: study: is not UTF-8 text",
    ),
    "waypoints CSV not UTF-8": (
        {
            "wp.csv": b"t,q1,q2\n0,0,0\n1,\xff,0\n",
            "wp.toml": '[reference]\nkind = "waypoints"\nfile = "wp.csv"\n',
        },
        ["simulate", "wp.toml", *SHORT],
        "wp.csv: reference.file: is not UTF-8 text (byte 0xff on line 3)",
    ),
    "NaN in a waypoints CSV": (
        {
            "wp.csv": "t,q1,q2\n0,0,0\n1,nan,0\n",
            "wp.toml": '[reference]\nkind = "waypoints"\nfile = "wp.csv"\n',
        },
        ["simulate", "wp.toml", *SHORT],
        "wp.csv: reference.file: line 3: values must be finite",
    ),
    "strings in plant.q0": (
        {"s.toml": '[plant]\nq0 = ["a", "b"]\n'},
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.q0: expected numbers, got str 'a' in ['a', 'b']",
    ),
    "numeric strings in plant.q0": (
        {"s.toml": '[plant]\nq0 = ["1", "2"]\n'},
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.q0: expected numbers, got str '1' in ['1', '2']",
    ),
    "booleans in a vector": (
        {},
        ["simulate", "--set", "plant.q0=[true, false]", *SHORT],
        "--set: plant.q0: expected numbers, got a boolean in [True, False]",
    ),
    "ragged plant.q0": (
        {"s.toml": "[plant]\nq0 = [[1, 2], 3]\n"},
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.q0: rows of different lengths",
    ),
    "nested too deep": (
        {},
        ["simulate", "--set", "controller.Kp=[[1, 2], [3, 4]]", *SHORT],
        "--set: controller.Kp: expected 2 values (one per joint), got 4",
    ),
    "omega list with the paper's reference": (
        {"s.toml": '[reference]\nkind = "paper"\nomega = [1.0, 2.0]\n'},
        ["simulate", "s.toml", *SHORT],
        "s.toml: reference.omega: ",  # one ω for the paper's reference: the wording is core's
    ),
    "metrics.tail above 1": (
        {"s.toml": "[metrics]\ntail = 1.5\n"},
        ["simulate", "s.toml", *SHORT],
        "s.toml: metrics.tail: must be at most 1, got 1.5",
    ),
    "metrics.tail zero": (
        {},
        ["simulate", "--set", "metrics.tail=0", *SHORT],
        "--set: metrics.tail: values must be positive, got [0.0]",
    ),
    "metrics.tail negative": (
        {},
        ["simulate", "--set", "metrics.tail=-0.5", *SHORT],
        "--set: metrics.tail: values must be positive, got [-0.5]",
    ),
    "duration not a multiple of dt": (
        {"s.toml": "[simulator]\nduration = 1.0005\n"},
        ["simulate", "s.toml", "--no-plots", "--quiet"],
        "s.toml: simulator.duration: must be a whole number of steps dt = 0.001 s",
    ),
    "duration of 1e12 s": (
        {},
        ["simulate", "--set", "simulator.duration=1e12", "--quiet"],
        "--set: simulator.duration: 1e+12 s at dt = 0.001 s records",
    ),
    "negative Coulomb friction": (
        {"s.toml": "[plant]\ncoulomb = [-50.0, 30.0]\n"},
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.coulomb: values must be non-negative, got [-50.0, 30.0]",
    ),
    "disturbance module:function": (
        {"s.toml": '[plant]\ndisturbance = "function"\ndisturbance_function = "math:cos"\n'},
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.disturbance_function: math:cos(t) must return 2 torques",
    ),
    "disturbance file with a syntax error": (
        {
            "d.py": "def f(t:\n",
            "s.toml": '[plant]\ndisturbance = "function"\ndisturbance_function = "d.py:f"\n',
        },
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.disturbance_function: d.py, line 1: syntax error",
    ),
    "disturbance function that raises": (
        {
            "d.py": "def f(t):\n    raise RuntimeError('boom')\n",
            "s.toml": '[plant]\ndisturbance = "function"\ndisturbance_function = "d.py:f"\n',
        },
        ["simulate", "s.toml", *SHORT],
        "s.toml: plant.disturbance_function: d.py:f(t) raised at t = 0 s on line 2: "
        "RuntimeError: boom",
    ),
    "disturbance module that raises on import": (
        {
            "d.py": "raise ValueError('no')\n",
            "s.toml": '[plant]\ndisturbance = "function"\ndisturbance_function = "d.py:f"\n',
        },
        ["simulate", "s.toml", *SHORT],
        "plant.disturbance_function: importing 'd.py' raised ValueError: no",
    ),
    "truncated result": (
        {"r.npz": b"PK\x03\x04\x14\x00\x00\x00"},
        ["show", "r.npz", "--no-plots"],
        "r.npz: result: is not an arsmc result",
    ),
    "text file as a result": (
        {"r.npz": "hello\n"},
        ["show", "r.npz", "--no-plots"],
        "r.npz: result: is not an arsmc result (not an .npz archive",
    ),
    "truncated result for view": (
        {"r.npz": b"PK\x03\x04garbage"},
        ["view", "r.npz", "--no-serve"],
        "r.npz: result: is not an arsmc result",
    ),
    "--html at a folder": (
        {"page/x": ""},
        ["simulate", *SHORT, "--html", "page"],
        "page: --html: is a folder",
    ),
    "--html under a file": (
        {"afile": ""},
        ["simulate", *SHORT, "--html", "afile/x.html"],
        "afile/x.html: --html: cannot be created",
    ),
    "--out empty": ({}, ["simulate", *SHORT, "--out", ""], "--out: expected a path"),
    "--port out of range": ({}, ["view", "r.npz", "--port", "70000"], "--port: expected a port"),
    "--fps zero": ({}, ["view", "r.npz", "--fps", "0"], "--fps: must be positive"),
    "unknown option": ({}, ["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    "sweep seed -1": (
        {"st.toml": STUDY},
        ["sweep", "st.toml", "--set", "study.seed=-1", "--quiet"],
        "--set: study.seed: must be zero or positive",
    ),
    "sweep --batch -3": ({"st.toml": STUDY}, ["sweep", "st.toml", "--batch", "-3"], "--batch"),
    "sweep --batch 0": ({"st.toml": STUDY}, ["sweep", "st.toml", "--batch", "0"], "--batch"),
    "sweep --limit -1": ({"st.toml": STUDY}, ["sweep", "st.toml", "--limit", "-1"], "--limit"),
    "sweep --workers 0": ({"st.toml": STUDY}, ["sweep", "st.toml", "--workers", "0"], "--workers"),
    "sweep scheduler address": (
        {"st.toml": STUDY},
        ["sweep", "st.toml", "--executor", "dask", "--scheduler", "not an address"],
        "--scheduler: 'not an address' is not a scheduler address",
    ),
    "sweep sample count that exhausts memory": (
        {
            "st.toml": '[study]\nsamples = 10000000000\n[[axis]]\nvary = "disturbance_scale"\n'
            'distribution = "uniform"\nlow = 0\nhigh = 1\n'
        },
        ["sweep", "st.toml", "--quiet"],
        "st.toml: study.samples: the study has 10,000,000,000 runs",
    ),
    "sweep grid too large": (
        {"st.toml": '[[axis]]\nvary = "q0"\njoint = 1\nstart = 0\nstop = 1\nnum = 100000000000\n'},
        ["sweep", "st.toml", "--quiet"],
        "st.toml: axis.1.num: at most 1,000,000",
    ),
    "study name with ../": (
        {"st.toml": STUDY.replace('name = "s"', 'name = "../escape"')},
        ["sweep", "st.toml", "--quiet"],
        "st.toml: study.name: must be a plain folder name",
    ),
    "study.json that is not an object": (
        {"st.toml": STUDY, "sw/study.json": "[1, 2]\n"},
        ["sweep", "st.toml", "--out", "sw", "--quiet"],
        "sw: study.json holds a JSON list",
    ),
    # relative paths and robot names: the key and the file they were given in
    "robot file missing, from a scenario": (
        {"s.toml": '[robot]\nsource = "nothere.urdf"\n'},
        ["simulate", "s.toml", *SHORT],
        "s.toml: robot.source: ",  # then the file, joined to the scenario's folder
    ),
    "robot file that is a folder": (
        {"arm.urdf/x": ""},
        ["simulate", "--set", "robot.source='arm.urdf'", *SHORT],
        "/arm.urdf: is a folder, not a URDF file",  # joined to the current folder
    ),
    "unknown robot name": (
        {},
        ["simulate", "--set", "robot.source='nobot'", *SHORT],
        "--set: robot.source: unknown robot 'nobot'",
    ),
    "joint to lock that the arm lacks": (
        {"s.toml": '[robot]\nlock_joints = ["knee"]\n'},
        ["simulate", "s.toml", *SHORT],
        "s.toml: robot.lock_joints: no joint 'knee' in ",
    ),
    "robots --only an unknown arm": (
        {},
        ["robots", "--table", "robots.md", "--only", "panda,nobot"],
        "--only: unknown robot 'nobot'; expected names of arsmc robots: kelly_2dof, panda, ur3,",
    ),
    "robots --only no arm": (
        {},
        ["robots", "--table", "robots.md", "--only", " , "],
        "--only: expected comma-separated arm names, got ' , '",
    ),
    "robots --only without --table": (
        {},
        ["robots", "--only", "panda"],
        "--only: picks the arms of --table's runs: give --table FILE too",
    ),
    "gains of an unknown robot": (
        {},
        ["gains", "nobot", "--no-run"],
        "arsmc gains: error: robot: unknown robot 'nobot': not a file, and not one of ",
    ),
    "gains of a missing URDF": (
        {},
        ["gains", "arms/nothere.urdf", "--no-run"],
        "arsmc gains: error: robot: arms/nothere.urdf: no such file",
    ),
    "gains with an unknown robot given by --set": (
        {},
        ["gains", "panda", "--set", "robot.source=nobot", "--no-run"],
        "arsmc gains: error: --set: robot.source: unknown robot 'nobot'",
    ),
    "range error in a study's base file": (
        {
            "base.toml": "[simulator]\nduration = -1.0\n",
            "st.toml": STUDY.replace("[scenario.simulator]\nduration = 0.02\n", "").replace(
                'name = "s"', 'name = "s"\nbase = "base.toml"'
            ),
        },
        ["sweep", "st.toml", "--quiet"],
        "base.toml: simulator.duration: must be positive",
    ),
    "range error in a study's own scenario table": (
        {"st.toml": STUDY.replace("duration = 0.02", "duration = -1.0")},
        ["sweep", "st.toml", "--quiet"],
        "st.toml: scenario.simulator.duration: must be positive",
    ),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_every_bad_input_is_one_line_exit_2_naming_file_and_key(
    tmp_path, monkeypatch, capsys, case
):
    files, arguments, expected = CASES[case]
    for name, content in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        data = content.encode() if isinstance(content, str) else content
        path.write_bytes(data)
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    monkeypatch.chdir(tmp_path)
    assert main(arguments) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    command = arguments[0]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"arsmc {command}: error: "), lines
    assert "internal error" not in lines[0] and "Traceback" not in captured.err
    assert expected in lines[0], lines[0]
    after = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert after == before  # validated before any work: nothing written, no temporaries


def test_debug_shows_the_traceback_and_a_bug_is_still_one_line(tmp_path, capsys, monkeypatch):
    from arsmc.cli import simulate as command

    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(command, "run", broken)  # register() reads it when main() parses
    assert main(["simulate"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "arsmc simulate: error: internal error, ZeroDivisionError: a bug (a bug in arsmc; "
        "--debug shows where, please report it)"
    ]
    assert main(["simulate", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "ZeroDivisionError: a bug" in err
    monkeypatch.setenv("ARSMC_DEBUG", "1")
    assert main(["simulate"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_origin_names_the_override_or_the_file():
    assert origin("plant.q0", "s.toml", ["plant.q0=[1, 2]"]) == "--set"
    assert origin("plant.payload.mass", "s.toml", ["plant.payload=1"]) == "--set"
    assert origin("plant.q0", "s.toml", ["plant.dq0=[1, 2]"]) == "s.toml"
    with pytest.raises(ConfigError) as caught, located("s.toml"):
        raise ConfigError("plant.q0", "bad")
    assert str(caught.value) == "s.toml: plant.q0: bad"


def test_read_text_names_the_file_and_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"nothing.toml: scenario: no such file"):
        read_text(tmp_path / "nothing.toml", "scenario")
    if os.geteuid() != 0:  # root reads anything
        locked = tmp_path / "locked.toml"
        locked.write_text("")
        locked.chmod(0)
        with pytest.raises(ConfigError, match="cannot be read"):
            read_text(locked, "scenario")


def test_an_unreadable_file_is_one_line(tmp_path, capsys, monkeypatch):
    """Permission denied (as root, simulated: root reads every file)."""
    import builtins

    real = builtins.open
    target = str(tmp_path / "s.toml")
    (tmp_path / "s.toml").write_text("")

    def refusing(file, *args, **kwargs):
        if str(file) == target:
            raise PermissionError(13, "Permission denied", target)
        return real(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", refusing)
    assert main(["simulate", target, *SHORT]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"arsmc simulate: error: {target}: scenario: cannot be read (Permission denied)"]


def test_warnings_are_one_line_quiet_silences_them_and_the_run_keeps_them(
    tmp_path, capsys, monkeypatch
):
    """A warning raised during a run: one 'arsmc: warning:' line, none with --quiet, and
    saved in metrics.json either way."""
    import arsmc.run.simulation as simulation

    real = simulation.build

    def build(*args, **kwargs):
        warnings.warn("something to know\nabout this run", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(simulation, "build", build)
    out = tmp_path / "run"
    base = ["simulate", "--set", "simulator.duration=0.02", "--no-plots", "--out", str(out)]
    assert main(base) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["arsmc: warning: something to know; about this run"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["warnings"] == ["something to know about this run"]
    assert main([*base, "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert json.loads((out / "metrics.json").read_text())["warnings"] == metrics["warnings"]


def test_a_librarys_log_warning_is_a_warning_of_the_run(tmp_path, capsys, monkeypatch):
    """A dependency that logs (yourdfpy, distributed...) speaks as arsmc does: one line
    'arsmc: warning: LOGGER: message', silenced by --quiet, saved in metrics.json."""
    import logging

    import arsmc.run.simulation as simulation

    real = simulation.build

    def build(*args, **kwargs):
        logging.getLogger("somelib.part").warning("could not %s", "cope")
        logging.getLogger("somelib.part").info("not shown")
        return real(*args, **kwargs)

    monkeypatch.setattr(simulation, "build", build)
    out = tmp_path / "run"
    base = ["simulate", "--set", "simulator.duration=0.02", "--no-plots", "--out", str(out)]
    assert main(base) == 0
    assert capsys.readouterr().err.strip().splitlines() == [
        "arsmc: warning: somelib.part: could not cope"
    ]
    assert json.loads((out / "metrics.json").read_text())["warnings"] == [
        "somelib.part: could not cope"
    ]
    assert main([*base, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_a_second_run_replaces_the_output_folder_whole(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", "--set", "simulator.duration=0.05", "--out", str(out), "--quiet"]
    assert main(args) == 0
    assert any(p.suffix == ".png" for p in out.iterdir())
    assert main([*args, "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "result.npz"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary left


def test_a_folder_with_foreign_files_is_not_replaced(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    assert main(["simulate", *SHORT, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{out}: --out: holds files that arsmc did not write (thesis.tex)" in err
    assert (out / "thesis.tex").read_text() == "years of work"


def test_a_failed_run_leaves_the_previous_output_as_it_was(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    args = ["simulate", "--set", "simulator.duration=0.02", "--out", str(out), "--quiet"]
    assert main([*args, "--no-plots"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import arsmc.cli.simulate as command

    def failing(*a, **k):
        raise OSError(28, "No space left on device", "metrics.json")

    monkeypatch.setattr(command, "write_json", failing)
    assert main(args) == 2
    assert "metrics.json: No space left on device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_run_of_very_many_steps_is_announced_and_one_too_big_refused():
    """dt = 1e-9 over 20 s: 2e10 steps, a warning with an estimate (before it starts);
    a record that cannot fit in memory: refused before it is allocated."""
    from arsmc.sim.settings import SimulatorSettings
    from arsmc.sim.validation import check_run

    with pytest.warns(UserWarning, match=r"simulator.dt: 2e\+10 integration steps .* h at"):
        check_run(SimulatorSettings(dt=1e-9, duration=20.0), nv=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_run(SimulatorSettings(dt=1e-3, duration=20.0), nv=7, batch=64)  # silent
    with pytest.raises(ConfigError, match="more than this machine's memory"):
        check_run(SimulatorSettings(dt=1e-3, duration=1e9), nv=2)


def test_a_sweep_keeps_each_runs_warnings_and_prints_each_once(tmp_path, monkeypatch):
    """Warnings of a batch go into every row's 'warnings' cell (runs.csv), and the sweep
    raises each once with the number of runs it concerns; nothing is swallowed."""
    import arsmc.study.sweep.task as task
    from arsmc.study.sweep import parse_study, read_table, run_sweep

    real = task.build

    def build(*args, **kwargs):
        warnings.warn("the model is odd", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    study = parse_study(
        {
            "study": {"name": "w", "batch": 2},
            "scenario": {"simulator": {"duration": 0.02}},
            "axis": [{"vary": "q0", "joint": "shoulder", "values": [0.0, 0.1, 0.2]}],
        }
    )
    monkeypatch.setattr(task, "build", build)
    with pytest.warns(UserWarning, match=r"^3 of 3 runs: the model is odd$"):
        run_sweep(study, tmp_path / "sweep", executor="inline", plots=False)
    rows = read_table(tmp_path / "sweep" / "runs.csv")
    assert [row["warnings"] for row in rows] == ["the model is odd"] * 3


def test_a_taken_port_for_the_viewer_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    """simulate --view serves after the run: a port in use fails at once, nothing written."""
    import socket

    monkeypatch.chdir(tmp_path)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        arguments = ["simulate", *SHORT, "--out", "o", "--view", "--port", str(port)]
        assert main(arguments) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"arsmc simulate: error: --port: port {port} on 127.0.0.1 is not")
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_place_for_html_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    """simulate --html into a folder that cannot be written fails at once (as root every
    folder is writable: the check's answer is what the test sets)."""
    import arsmc.cli.common as common

    (tmp_path / "ro").mkdir()
    readonly = str(tmp_path / "ro")
    real = os.access
    monkeypatch.setattr(
        common.os, "access", lambda p, mode: False if str(p) == readonly else real(p, mode)
    )
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", *SHORT, "--out", "o", "--html", "ro/page.html"]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line == (
        f"arsmc simulate: error: ro/page.html: --html: cannot be created: {readonly} is not "
        "writable"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro"]  # no run, no output folder


def test_a_fifo_or_a_device_as_input_is_refused_before_it_is_read(tmp_path, capsys):
    """A FIFO would block the read forever and /dev/zero never end: both are refused as
    not regular files, at once, in one line naming the file and the key."""
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)  # nothing ever writes to it: opening it to read would block
    for path in (fifo, "/dev/zero"):
        with pytest.raises(ConfigError, match="is not a regular file"):
            read_text(path, "scenario")
        assert main(["simulate", str(path), "--no-plots", "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(path) in err and "not a regular file" in err


def test_an_input_larger_than_the_limit_is_refused_with_the_limit(tmp_path):
    from arsmc.core.errors import TEXT_INPUT_LIMIT

    big = tmp_path / "big.toml"
    with big.open("wb") as handle:  # sparse: no disk is spent on it
        handle.truncate(TEXT_INPUT_LIMIT + 1)
    with pytest.raises(ConfigError, match=f"larger than the {TEXT_INPUT_LIMIT // 2**20} MiB"):
        read_text(big, "scenario")
    exact = tmp_path / "exact.toml"
    exact.write_bytes(b"# " + b"x" * 100 + b"\n")
    assert read_text(exact, "scenario").startswith("# x")


def test_a_bad_mplbackend_is_one_line_before_the_run_and_no_plots_needs_none(tmp_path):
    """matplotlib refuses an MPLBACKEND it does not know when it is imported; a fresh
    process, since this one may have imported it already."""
    import subprocess
    import sys

    env = {**os.environ, "MPLBACKEND": "nosuchbackend"}
    args = ["simulate", "--quiet", "--set", "simulator.duration=0.01"]
    code = "import sys; from arsmc.cli import main; sys.exit(main(sys.argv[1:]))"
    bad = subprocess.run(
        [sys.executable, "-c", code, *args, "--out", str(tmp_path / "a")],
        env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "arsmc simulate: error: MPLBACKEND='nosuchbackend' is not a matplotlib backend: "
        "unset it (arsmc draws on Agg), or give --no-plots"
    ]
    assert not (tmp_path / "a").exists()  # refused before any work
    fine = subprocess.run(
        [sys.executable, "-c", code, *args, "--no-plots", "--out", str(tmp_path / "b")],
        env=env, capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert fine.returncode == 0, fine.stderr


def test_a_huge_value_is_not_echoed_whole(tmp_path, capsys):
    """A 2 MB string where a number belongs (a thousand times what a line may quote;
    Python's TOML reader takes about 0.4 s a megabyte of it): the error line quotes its
    start and says how much it left out."""
    scenario = tmp_path / "huge.toml"
    scenario.write_text(f'[simulator]\ndt = "{"x" * 2_000_000}"\n')
    assert main(["simulate", str(scenario), "--no-plots", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert len(err) < 2_200
    assert "simulator.dt" in err and "more characters)" in err
