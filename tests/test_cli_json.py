"""``--json``: nothing but one JSON document on stdout, for every command of the typer app
(issue 19). The human lines a command prints without ``--quiet`` go to stderr; each command
runs here without ``--quiet`` on tiny inputs, so a stray line on stdout fails it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer

from revtool.cli import app

# One small invocation per command ({d}: the test's folder, holding k.mcap and k.rmodel).
INVOCATIONS: dict[str, list[str]] = {
    "collect": ["--scenario", "khepera-triangle-v1", "--steps", "20", "--seed", "2", "-o", "{d}/c.mcap"],
    "inspect": ["{d}/k.mcap"],
    "learn": ["{d}/k.mcap", "-o", "{d}/l.rmodel"],
    "identify-pairs": ["{d}/k.mcap", "-o", "{d}/pairs"],
    "evaluate": ["{d}/k.mcap"],
    "export": ["{d}/k.rmodel", "--format", "json", "-o", "{d}/k.json"],
    "cycles": ["--max-depth", "2", "-o", "{d}/c.rvt"],
    "coverage": ["-g", "no-safety", "--runs", "1", "-o", "{d}/cov"],
    "shield": ["-s", "khepera-triangle-v1", "-a", "random", "-c", "none", "--seeds", "1", "--steps", "120", "-o", "{d}/sh"],
}
ELSEWHERE = {"demo": "tests/test_demo.py::test_demo_json_is_all_of_stdout (on the demo the module has run)"}


def app_commands() -> list[str]:
    """The command names as the typer app resolves them (not a list kept in this test)."""
    group = typer.main.get_command(app)
    assert isinstance(group, typer.core.TyperGroup)
    return list(group.commands)


def test_every_command_of_the_app_is_checked():
    assert sorted(app_commands()) == sorted([*INVOCATIONS, *ELSEWHERE])


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    from conftest import run_cli

    d = tmp_path_factory.mktemp("json")
    code, _, err = run_cli("collect", "--scenario", "khepera-triangle-v1", "--steps", "200", "--seed", "1", "-o", str(d / "k.mcap"), "-q")
    assert code == 0, err
    code, _, err = run_cli("learn", str(d / "k.mcap"), "-o", str(d / "k.rmodel"), "-q")
    assert code == 0, err
    return d


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(INVOCATIONS))
def test_json_is_all_of_stdout(command, folder, cli, monkeypatch):
    monkeypatch.chdir(folder)
    args = [a.format(d=folder) for a in INVOCATIONS[command]]
    code, out, err = cli(command, *args, "--json")
    assert code == 0, err
    assert out.startswith("{") and out.endswith("}\n")
    assert isinstance(json.loads(out), dict)  # json.loads refuses anything after the document
