"""The documentation covers every command, option and setting the code has."""

from __future__ import annotations

import argparse
from pathlib import Path

from rowpilot.cli import build_parser
from rowpilot.field.textdir import _SETTING_TYPES

REPO = Path(__file__).resolve().parents[1]


def _commands(parser: argparse.ArgumentParser, prefix: str = "rowpilot"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, f"{prefix} {name}")
            return
    options = [
        opt
        for a in parser._actions
        for opt in a.option_strings
        if opt.startswith("--") and opt not in ("--help", "--surveys")
    ]
    yield prefix, options


def test_every_command_and_option_is_in_the_readme():
    readme = (REPO / "README.md").read_text()
    commands = list(_commands(build_parser()))
    assert len(commands) >= 8
    for command, options in commands:
        assert f"`{command}" in readme, f"README lacks the command {command!r}"
        line = next(ln for ln in readme.splitlines() if ln.startswith(f"| `{command}"))
        for opt in options:
            if opt == "--version":
                continue
            assert opt in line, f"README's line for {command!r} lacks {opt}"
    assert "--surveys DIR" in readme


def test_every_field_setting_is_documented():
    doc = (REPO / "docs" / "field-files.md").read_text()
    for key in _SETTING_TYPES:
        assert f"`{key}`" in doc, key


def test_readme_starts_with_the_two_setup_commands():
    lines = (REPO / "README.md").read_text().splitlines()
    block = lines[lines.index("```sh") + 1 : lines.index("```")]
    assert [ln.split("#")[0].strip() for ln in block] == ["make run", "make test"]
    ci = (REPO / ".ci" / "run").read_text()
    assert "make test" in ci
