"""The README and docs/ stand on their own: every file they cite is in the repository, they cite no
notes kept outside it, the dependency table lists what pyproject.toml installs, and the licence is
the one pyproject.toml declares."""

from __future__ import annotations

import re
import tomllib
import typing
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
TOP_DIRS = ("vessel/", "swarm/", "formation_config/", "sim_harness/", "tests/", "bench/", "docs/",
            "scripts/")
_DIRS = "|".join(map(re.escape, TOP_DIRS))
REPO_PATH = re.compile(rf"(?<![\w/.-])((?:{_DIRS})[\w./-]*\w)")  # a path such as vessel/model/params.py


def _requirement_name(requirement: str) -> str:
    """The distribution name of a requirement such as "eclipse-zenoh>=1.10,<1.11"."""
    return re.split(r"[\s<>=!~;\[(]", requirement, maxsplit=1)[0].lower()


def _tables(text: str) -> list[list[list[str]]]:
    """The markdown tables of a page, each a list of rows of cells (header first, rule dropped)."""
    tables: list[list[list[str]]] = []
    lines = text.splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("|"):
            block = []
            while k < len(lines) and lines[k].startswith("|"):
                block.append(lines[k])
                k += 1
            rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in block]
            assert len(rows) >= 2 and all(re.fullmatch(r":?-{3,}:?", c) for c in rows[1]), block[:2]
            assert all(len(row) == len(rows[0]) for row in rows), block  # no row with a stray '|'
            tables.append([rows[0], *rows[2:]])
        k += 1
    return tables


def test_the_dependency_table_lists_every_dependency_of_pyproject():
    page = (ROOT / "docs" / "dependencies.md").read_text()
    tables = _tables(page)
    assert tables, "docs/dependencies.md has no table"
    listed = {}
    for table in tables:
        assert table[0] == ["package", "why"]
        for row in table[1:]:
            assert row[-1], f"{row[0]}: no reason given"
            listed[row[0].lower()] = row[-1]
    runtime = {_requirement_name(r) for r in PYPROJECT["project"]["dependencies"]}
    extras = {_requirement_name(r) for reqs in PYPROJECT["project"]["optional-dependencies"].values()
              for r in reqs}
    assert {"mcap", "mypy", "eclipse-zenoh", "pytest"} <= runtime | extras  # the parsing found them
    assert sorted((runtime | extras) - set(listed)) == []  # every dependency has a line


@pytest.mark.parametrize("page", DOCS, ids=lambda p: p.name)
def test_docs_cite_no_notes_kept_outside_the_repository(page):
    text = page.read_text()
    for phrase in ("ERRATA", "DESIGN.md", "ZENOH_NOTES", "STYLE.md", "shared/", "design notes",
                   "Zenoh notes", "errata"):
        assert phrase.lower() not in text.lower(), f"{page.name} cites {phrase!r}"


def test_every_file_the_docs_cite_is_in_the_repository():
    count = 0
    for page in DOCS:
        text = page.read_text()
        cited = re.findall(r"\]\(([^)#\s]+)\)", text)  # markdown links
        cited += REPO_PATH.findall(text)
        for target in cited:
            if target.startswith(("http://", "https://")):
                continue
            count += 1
            assert (page.parent / target).exists() or (ROOT / target).exists(), (
                f"{page.name} cites {target}, which is not in the repository")
    assert count > 50  # the pattern does find the paths the docs name


def test_the_table_of_messages_is_the_one_their_declarations_give():
    """docs/swarm.md's table of the wire's messages is `message_table` of the messages' layouts, as
    it stands; on a change of a layout, paste the table this test prints into the page."""
    from swarm.wire import codec
    from swarm.wire.layout import message_table
    from swarm.wire.messages import LAYOUTS

    page = (ROOT / "docs" / "swarm.md").read_text()
    table = message_table(LAYOUTS, codec.VERSION)
    assert table in page, f"docs/swarm.md's table of messages is not the declared one:\n{table}"
    assert {layout.cls for layout in LAYOUTS} == set(typing.get_args(codec.Message))  # every message in it


def test_licence_file_matches_pyproject():
    assert PYPROJECT["project"]["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n\nCopyright (c) 2026 the usv-swarm authors\n")
    assert "Permission is hereby granted, free of charge" in text and 'THE SOFTWARE IS PROVIDED "AS IS"' in text


def test_readme_says_how_to_run_swarm_after_make():
    text = (ROOT / "README.md").read_text()
    assert ". .venv/bin/activate" in text and ".venv/bin/swarm" in text
    scripts = PYPROJECT["project"]["scripts"]
    assert scripts["swarm"] == "swarm.cli:run"  # the command the README names is the one installed
