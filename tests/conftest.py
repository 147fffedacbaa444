"""Shared fixtures: the real bags beside the project, the CLI runner."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REAL = Path(os.environ.get("REVTOOL_REAL_DATA", ROOT.parent / "shared" / "data" / "real"))


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The folder of real robot bags (../shared/data/real, see its SOURCES.md)."""
    if not REAL.is_dir():
        pytest.skip(f"real bags not found at {REAL}")
    return REAL


def run_cli(*args: str) -> tuple[int, str, str]:
    """Run ``revtool ARGS`` in-process, returning (exit code, stdout, stderr)."""
    import contextlib
    import io

    from revtool.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def cli():
    return run_cli
