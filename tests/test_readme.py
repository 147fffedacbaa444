"""The README and the docs cannot go stale: their runnable blocks are run, their links resolve,
every command is documented, and the benchmarks page is what its script writes.

A fenced ``bash`` block directly after a ``<!-- runnable -->`` marker, in the README or in a
page under ``docs/``, is executed in a fresh temporary folder (with this interpreter's
``revtool`` first on PATH and ``REVTOOL_REPO`` pointing at the checkout); every line must
exit 0. The README is the short entry point (at most 300 lines); each command has its page
``docs/<command>.md``, linked from the README's table of commands.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REAL

from revtool.cli import COMMANDS as CLI_COMMANDS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
DOCS = sorted((ROOT / "docs").rglob("*.md"))
PAGES = [ROOT / "README.md", *DOCS]
COMMANDS = list(CLI_COMMANDS)  # read from the CLI's registry, so a new command is checked too
FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", flags=re.S | re.M)


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def runnable_blocks() -> list[tuple[str, str]]:
    """(page, block) for every runnable block of the README and the docs, each block once."""
    seen: dict[str, str] = {}
    for page in PAGES:
        for block in re.findall(r"<!-- runnable -->\s*```bash\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S):
            seen.setdefault(block, _rel(page))
    return [(page, block) for block, page in seen.items()]


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: link text kept, lower case, punctuation dropped, spaces to '-'."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip())
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file (duplicates numbered as GitHub does)."""
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for heading in re.findall(r"^#{1,6} +(.+?) *#*$", text, flags=re.M):
        base = slug(heading)
        name, n = base, 0
        while name in found:
            n += 1
            name = f"{base}-{n}"
        found.add(name)
    return found


def links(path: Path) -> list[str]:
    """The link and image targets of a Markdown file, outside code blocks and code spans."""
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.findall(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", text)


def test_readme_opens_with_the_two_command_lines():
    blocks = re.findall(r"```bash\n(.*?)```", README, flags=re.S)
    assert "revtool demo" in blocks[0]
    assert "pytest" in blocks[1]
    assert blocks[1].strip() == re.search(r"<!-- test-command -->\s*```bash\n(.*?)```", README, re.S).group(1).strip()


def test_readme_is_short():
    assert len(README.splitlines()) <= 300, "the README is the entry point; the long form goes into docs/"


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_and_a_docs_page(cli, command):
    """``--help`` with examples; a row of the README's command table linking docs/<command>.md,
    whose heading names the command."""
    code, out, _ = cli(command, "--help")
    assert code == 0
    assert "Example" in out or "example" in out
    page = f"docs/{command}.md"
    assert re.search(rf"^\| `revtool {re.escape(command)}` \|.*\]\({re.escape(page)}\)", README, flags=re.M), command
    text = (ROOT / page).read_text(encoding="utf-8")
    assert re.search(rf"^#+ .*`revtool {re.escape(command)}`", text, flags=re.M), page


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page: Path):
    """Every relative link (and image) of the README and the docs names a tracked file, and its
    #anchor a heading of that file (GitHub's anchors)."""
    broken = []
    for target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        dest = (page.parent / file).resolve() if file else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{target}: no heading with anchor #{anchor}")
    assert not broken, f"{_rel(page)}: " + "; ".join(broken)


def test_benchmarks_page_is_generated():
    """docs/benchmarks.md is what benchmarks/make_benchmarks_page.py writes from benchmarks/results/."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "make_benchmarks_page.py"), "--check"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr


def test_the_repository_stands_alone():
    """No file of the project points at a specification outside the repository: the design is
    docs/design.md; of the folder beside the checkout only the real sample bags are used."""
    files = subprocess.run(["git", "ls-files", "revtool", "sim_logger", "docs", "README.md", "benchmarks", "tests", "datasets"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    outside = re.compile(r"\bSP" + r"EC\b|SP" + r"EC\.md|shared" + r"/(?!data/real)")
    found = []
    for name in files:
        path = ROOT / name
        if not path.is_file() or path.suffix not in (".py", ".md", ".toml", ".txt", ".msg", ".json", ".cfg", ".c", ".yaml"):
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if outside.search(line):
                found.append(f"{name}:{i}: {line.strip()[:100]}")
    assert not found, "\n".join(found)


@pytest.mark.slow
@pytest.mark.parametrize(("page", "block"), runnable_blocks(), ids=lambda v: v if v.endswith(".md") else v.strip().splitlines()[0][:60])
def test_runnable_block(page: str, block: str, tmp_path: Path):
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["REVTOOL_REPO"] = str(ROOT)
    if "$REVTOOL_REAL_DATA" in block and not REAL.is_dir():
        pytest.skip(f"real bags not found at {REAL}")  # as the real_data fixture does
    env["REVTOOL_REAL_DATA"] = str(REAL)
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f"{page}:\n{block}\n--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}"
