"""The install's warm-up (arsmc/cli/warmup.py, run by setup.py): its runs, one process
each, and what a bad run number says."""

from __future__ import annotations

import ast
from pathlib import Path

from arsmc.cli import warmup

SETUP = Path(__file__).resolve().parents[2] / "setup.py"


def test_setup_starts_one_process_per_warm_up_run():
    tree = ast.parse(SETUP.read_text())
    counts = [
        node.value.value
        for node in tree.body
        if isinstance(node, ast.Assign)
        and any(getattr(t, "id", "") == "_WARMUP_RUNS" for t in node.targets)
    ]
    assert counts == [len(warmup.RUNS)]


def test_a_run_number_out_of_range_is_one_line_and_status_2(capsys):
    assert warmup.main(["7"]) == 2
    assert warmup.main(["x"]) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [
        f"arsmc warmup: runs are numbered 0 to {len(warmup.RUNS) - 1}, got {n}" for n in ("7", "x")
    ]
