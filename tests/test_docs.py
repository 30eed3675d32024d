"""The documentation cannot drift from the code: each page is checked against it."""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path

import pytest
from png_files import assert_figure

from arsmc.cli import COMMANDS, build_parser
from arsmc.control import CONTROLLERS
from arsmc.core.config import key_rows
from arsmc.run.scenario import section_class
from arsmc.study.reproduction import CLAIMS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _cells(line: str) -> list[str]:
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


# -- scenario.md --------------------------------------------------------------------------
def _scenario_tables() -> dict[str, list[list[str]]]:
    """Rows of docs/scenario.md's key tables, by section (``controller:LAW`` per law)."""
    tables: dict[str, list[list[str]]] = {}
    where = None
    for line in (DOCS / "scenario.md").read_text().splitlines():
        section = re.match(r"^### \[(\w+)\]", line)
        law = re.match(r'^#### `name = "([\w-]+)"`', line)
        if section:
            where = section[1]
        elif law:
            where = f"controller:{law[1]}"
        elif where and re.match(r"\| `\w+\.\w+` \|", line):
            tables.setdefault(where, []).append(_cells(line))
        if (section or law) and where not in tables:
            tables[where] = []
    return tables


def test_scenario_md_tables_are_the_sections_dataclasses_and_defaults(robots):
    paper_arm, other = robots.get("kelly_2dof"), robots.get("panda")
    tables = _scenario_tables()
    expected = {
        section: section_class(section)
        for section in (
            "robot",
            "plant",
            "reference",
            "simulator",
            "sensors",
            "actuators",
            "metrics",
        )
    }
    expected.update({f"controller:{name}": law.Config for name, law in CONTROLLERS.items()})
    assert set(tables) == {*expected, "controller"}
    assert tables["controller"] == []  # the laws' tables follow it
    for where, cls in expected.items():
        rows = key_rows(cls, (paper_arm, other))
        assert tables[where] == [_cells("| " + " | ".join(r) + " |") for r in rows], where


# -- cli.md -------------------------------------------------------------------------------
def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _options(parser: argparse.ArgumentParser) -> set[str]:
    names = set()
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue  # an option's earlier name, accepted but not listed
        long = [o for o in action.option_strings if o.startswith("--")]
        names.add(long[0] if long else action.dest)
    return names


def _cli_sections() -> dict[str, str]:
    text = (DOCS / "cli.md").read_text()
    parts = re.split(r"^## arsmc (\S+)\s*$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def test_cli_md_has_a_section_per_command():
    assert set(_cli_sections()) == set(_subcommands()) == set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_cli_md_lists_exactly_the_options(command):
    section = _cli_sections()[command]
    documented = set(re.findall(r"^\| `([\w-]+)` \|", section, flags=re.M))
    assert documented == _options(_subcommands()[command]), command
    if not documented:
        assert "No options." in section


# -- method.md ----------------------------------------------------------------------------
def _resolve(dotted: str):
    parts = dotted.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:split]))
        except ModuleNotFoundError:
            continue
        for name in parts[split:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(dotted)


def test_method_md_cites_only_what_exists():
    text = (DOCS / "method.md").read_text()
    names = set(re.findall(r"`(arsmc(?:\.\w+)+)`", text))
    assert len(names) > 25
    for dotted in names:
        assert _resolve(dotted) is not None, dotted
    for path in set(re.findall(r"`((?:arsmc|robots)/[\w/]+\.\w+)`", text)):
        assert (ROOT / path).exists(), path


def test_method_md_covers_the_modules_of_the_law():
    text = (DOCS / "method.md").read_text()
    for module in (
        "control/arsmc_law.py",
        "control/sliding.py",
        "control/observer.py",
        "sim/plant.py",
        "sim/lockstep.py",
        "model/parameters.py",
        "signals/paper.py",
    ):
        assert f"`arsmc/{module}`" in text, module
    cited = {int(n) for n in re.findall(r"§(\d+)", " ".join(_decision_citations(text)))}
    assert set(range(1, 14)) <= cited


def _decision_citations(text: str) -> list[str]:
    """Each "docs/decisions.md §N[, §M...]" citation of a text, as the run of sections."""
    return re.findall(r"decisions(?:\.md)? (§\d+(?:(?:, | and |-)§\d+)*)", text)


# -- decisions.md -------------------------------------------------------------------------
def _decision_sections() -> dict[int, str]:
    text = (DOCS / "decisions.md").read_text()
    parts = re.split(r"^## §(\d+) ", text, flags=re.M)
    return {int(n): body for n, body in zip(parts[1::2], parts[2::2], strict=True)}


def test_decisions_md_has_thirteen_sections_each_with_paper_decision_and_numbers():
    sections = _decision_sections()
    assert len(sections) >= 13  # §1-§13 as in the paper's notes, then the project's own
    assert list(sections) == list(range(1, len(sections) + 1))
    for n, body in sections.items():
        for part in ("**The paper.**", "**Decided.**", "**In numbers.**"):
            assert part in body, f"§{n} lacks {part}"
        numbers = body.split("**In numbers.**")[1]
        assert re.search(r"\d", numbers), f"§{n} gives no number"


def _repository_text_files() -> list[Path]:
    skip = {
        ".git",
        ".venv",
        "__pycache__",
        ".ruff_cache",
        ".mypy_cache",
        ".pytest_cache",
        ".hypothesis",
    }
    files = []
    for path in ROOT.rglob("*"):
        parts = set(path.relative_to(ROOT).parts)
        if parts & skip or any(p.endswith(".egg-info") or p == "build" for p in parts):
            continue
        if path.is_file() and path.suffix in {".py", ".md", ".toml", ".txt", ".cfg", ".sh", ""}:
            files.append(path)
    return files


def test_every_decision_citation_names_an_existing_section():
    sections = _decision_sections()
    for path in _repository_text_files():
        text = path.read_text(errors="replace")
        for run in _decision_citations(text):
            for n in re.findall(r"§(\d+)", run):
                assert int(n) in sections, f"{path.relative_to(ROOT)} cites decisions §{n}"


def test_the_repository_cites_nothing_outside_itself():
    """No reference to the paper's notes or to a path outside the repository."""
    pattern = re.compile(
        "NO" + "TES|" + re.escape("../" + "shared") + "|" + re.escape("/" + "work/")
    )
    offenders = []
    for path in _repository_text_files():
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


# -- quickstart.md, README ----------------------------------------------------------------
def _first_bash_block(path: Path) -> str:
    return re.search(r"```bash\n(.*?)```", path.read_text(), flags=re.S)[1]


def test_quickstart_starts_with_the_readmes_two_commands():
    readme = _first_bash_block(ROOT / "README.md")
    assert len(readme.strip().splitlines()) == 2
    assert _first_bash_block(DOCS / "quickstart.md") == readme


def test_quickstart_commands_exist():
    text = (DOCS / "quickstart.md").read_text()
    for command in set(re.findall(r"^arsmc (\w+)", text, flags=re.M)):
        assert command in COMMANDS
    for scenario in re.findall(r"scenarios/([\w.]+\.toml)", text):
        assert (ROOT / "scenarios" / scenario).is_file()


# -- reproduction.md ----------------------------------------------------------------------
def test_committed_reproduction_is_a_full_generated_report():
    text = (DOCS / "reproduction.md").read_text()
    assert "<!-- Generated by `arsmc reproduce`" in text
    assert "**Quick run**" not in text
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| # | claim | paper |"))
    rows = [_cells(line) for line in lines[start + 2 :] if line.startswith("| ")]
    assert len(rows[: len(CLAIMS)]) == len(CLAIMS)
    total = 0
    for image in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
        path = DOCS / image
        assert_figure(path)
        total += path.stat().st_size
    assert 0 < total < 2_000_000  # small enough to commit


def test_ci_runs_the_static_checks_before_the_tests():
    """The cheap checks first, then mypy beside the README's own test command."""
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    steps = [line for line in lines if line.split(" ")[0] in ("ruff", "mypy", "pytest")]
    block = re.search(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert block is not None
    test_line = block.group(1).splitlines()[1].split("#")[0]
    readme_tests = test_line.split("&&")[1].strip()
    assert readme_tests.startswith("pytest")
    assert steps[:2] == ["ruff check .", "ruff format --check ."]
    # mypy starts in the background just before the tests, and its status is checked
    assert [s.split(">")[0].strip() for s in steps[2:]] == ["mypy arsmc", readme_tests]
    assert steps[2].endswith("&") and 'wait "$mypy_job"' in " ".join(lines)
