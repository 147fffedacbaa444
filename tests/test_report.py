"""The demo report (issue 30 item 1): verdict first, contents, plots with their tables and
captions, the thesis once per table, doubtful numbers flagged, links to every file, the
scenarios' pictures — and, in headless Chromium, no overflow, every image loaded, every link
resolving.

Built by the real report code (revtool.app.demo.write_report) from a small synthetic demo
result: the summaries of a tiny demo run (tests/golden/demo-summaries.json, trimmed to what the
report reads, plus a doubtful coverage row), the stages of ``plan``, and stand-in files. The
whole demo is run by tests/test_demo.py, whose Chromium test uses :func:`chromium_probe` too.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest

from revtool.app import report as rp
from revtool.app.demo import DemoResult, Sizes, StageResult, doubtful, plan, write_report

SUMMARIES = Path(__file__).parent / "golden" / "demo-summaries.json"
TINY = Sizes(pairs_steps=600, seeds=2, continuous_steps=800, coverage_runs=1, cycle_depth=4, shield_steps=120)
PLOTS = ("plots/khepera/success_rate.png", "plots/khepera/confusion.png", "plots/khepera/roc_pr.png",
         "plots/scitos-box/success_rate.png", "plots/preloaded/success_rate.png", "pairs/fig4.7_single_actions.png",
         "pairs/fig4.8_TT.png", "coverage/metrics.png", "coverage/trajectory-reversibility.png",
         "shield/curves-khepera-triangle-v1.png")
FILES = ("logs/khepera/khepera-triangle-v1-pairs-s1.mcap", "logs/scitos-room-continuous.mcap", "models/khepera.rmodel",
         "models/khepera.json", "models/cycles.rvt", "coverage/logs/reversibility-run0.mcap", "coverage/table.md",
         "plots/khepera/predictions.csv")


def _stand_in_png(path: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    img = np.full((120, 1600, 3), 255, np.uint8)  # wider than any page: must be scaled down, not overflow
    img[20:100, 40:1560] = rng.integers(0, 255, 3, dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    rp.write_png(path, img)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report") / "demo-report"
    for i, rel in enumerate(PLOTS):
        _stand_in_png(out / rel, i)
    for rel in FILES:
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_bytes(b"stand-in\n")
    data = json.loads(SUMMARIES.read_text(encoding="utf-8"))
    result = DemoResult(out, TINY, [StageResult(st, data[st.key]["summary"], data[st.key]["seconds"])
                                    for st in plan(out, TINY, workers=1)])
    write_report(result)
    return out


def test_the_verdict_comes_first(report_dir: Path):
    md = (report_dir / "report.md").read_text(encoding="utf-8")
    heads = re.findall(r"^## (.+)$", md, re.M)
    assert heads[0] == "Summary"
    summary = md.split("## Summary", 1)[1].split("\n## ", 1)[0]
    bullets = [line for line in summary.splitlines() if line.startswith("- **")]
    assert len(bullets) >= 5  # three evaluate runs, pairs, coverage (+ shield)
    assert all("✓" in b or "differs" in b for b in bullets[:5]), bullets
    assert all("trivial reference" in b for b in bullets[:3])  # the assessor against the trivial reference
    assert "balanced accuracy" in bullets[0]
    from revtool.app.demo import recommended_assessor

    rec = recommended_assessor()
    if rec is not None:  # the assessor engineer's RECOMMENDED_PREDICTOR, named in every evaluate verdict
        assert all(f"recommended assessor `{rec}`" in b for b in bullets[:3]), bullets
        assert md.count(f"— recommended ({rec})") == 6  # its rows in both tables of the three runs
    # the contents: a link to every section
    assert all(f"(#{rp.slug(h)})" in md for h in heads)


def test_plots_sit_with_their_tables_with_captions(report_dir: Path):
    md = (report_dir / "report.md").read_text(encoding="utf-8")
    assert "## Plots" not in md
    sections = {s.split("\n", 1)[0]: s for s in md.split("\n## ")[1:]}
    coverage = next(v for k, v in sections.items() if k.startswith("Area coverage"))
    assert "| governor |" in coverage and "coverage/metrics.png" in coverage
    prediction = next(v for k, v in sections.items() if k.startswith("Collision prediction"))
    assert "plots/khepera/success_rate.png" in prediction
    # a caption that says what to look at, in the alt text too — not the file name alone
    alts = re.findall(r"!\[([^\]]*)\]\(([^)]*)\)", md)
    assert len(alts) == len(PLOTS) + 4  # the plots and the four scenarios
    assert all(len(alt) > len(Path(src).name) + 20 for alt, src in alts), alts


def test_the_thesis_is_said_once_per_table_and_doubtful_numbers_are_flagged(report_dir: Path):
    md = (report_dir / "report.md").read_text(encoding="utf-8")
    tables = re.findall(r"((?:^\|.*\|\n)+)", md, re.M)
    for t in tables:
        header = t.splitlines()[0]
        assert "thesis |" not in header or "thesis (by eye)" in header, header  # no "thesis" column repeating a sentence
    assert md.count("70–90 % after ~3900 steps") == 2  # once per table (Khepera, Scitos), not once per row
    row = next(line for line in md.splitlines() if line.startswith("| model-free |"))
    assert "44.0 ± 39.6 ⚠" in row
    assert rp.FLAG in md and "a number to doubt" in md
    assert doubtful({"mean": 44.0, "sd": 39.6}, runs=5) and doubtful({"mean": 80.0, "sd": 0.0}, runs=2)
    assert not doubtful({"mean": 80.0, "sd": 0.5}, runs=5)


def test_every_file_is_linked_and_scenarios_and_foxglove_are_there(report_dir: Path):
    html = (report_dir / "report.html").read_text(encoding="utf-8")
    hrefs = re.findall(r'<a href="([^"]+)"', html)
    files = {unquote(h) for h in hrefs if not h.startswith("#")}
    written = {p.relative_to(report_dir).as_posix() for p in report_dir.rglob("*")
               if p.is_file() and p.name not in ("report.md", "report.html")}
    assert written <= files, written - files
    assert {f"scenarios/{n}.png" for n in ("khepera-triangle-v1", "scitos-box-v1", "scitos-room-v1",
                                          "coverage-room-v1")} <= written
    assert "logs/foxglove-layout.json" in written and "Import from file" in html
    assert "*Commands*" not in html and "<em>" in html


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


PROBE = """<script>
window.addEventListener('load', () => {
  const im = [...document.images];
  const anchors = [...document.querySelectorAll('a[href]')].map(a => a.getAttribute('href'));
  const vw = document.documentElement.clientWidth;
  const wide = [...document.body.querySelectorAll('*')].filter(e => {
    const r = e.getBoundingClientRect();
    return r.width > 0 && r.right > vw + 1 && !e.closest('.wide');
  }).map(e => e.tagName + (e.className ? '.' + e.className : ''));
  const out = {
    images: im.length, loaded: im.filter(i => i.complete && i.naturalWidth > 0).length,
    viewport: vw, scrollWidth: document.documentElement.scrollWidth, wide: wide.slice(0, 10),
    missingAnchors: anchors.filter(h => h.startsWith('#') && !document.getElementById(h.slice(1))),
    files: anchors.filter(h => !h.startsWith('#')),
  };
  const pre = document.createElement('pre'); pre.id = 'probe-result';
  pre.textContent = JSON.stringify(out); document.body.appendChild(pre);
});
</script></body>"""


def chromium_probe(report: Path, tmp_path: Path, width: int = 800) -> dict:
    """Load ``report`` (an HTML file) in headless Chromium at ``width`` px; the probe's findings."""
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium not installed (.ci/run installs it: apt-get install -y chromium)")
    page = report.with_name(".probe-" + report.name)  # beside it: its relative links resolve the same
    page.write_text(report.read_text(encoding="utf-8").replace("</body>", PROBE), encoding="utf-8")
    try:
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
               "--disable-component-update", "--no-first-run", "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
               f"--window-size={width},900", "--run-all-compositor-stages-before-draw", "--virtual-time-budget=10000",
               "--dump-dom", page.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    finally:
        page.unlink()
    m = re.search(r'<pre id="probe-result">(.*?)</pre>', proc.stdout, re.S)
    assert m, proc.stderr[-2000:]
    import html as _html

    return json.loads(_html.unescape(m.group(1)))


def check_in_chromium(report: Path, tmp_path: Path) -> dict:
    """No overflow beyond the page width, every image loads, every link resolves."""
    for width in (800, 1280):
        got = chromium_probe(report, tmp_path, width)
        assert got["images"] > 0 and got["loaded"] == got["images"], got
        assert got["scrollWidth"] <= got["viewport"], got
        assert not got["wide"], got
        assert not got["missingAnchors"], got
        missing = [h for h in got["files"] if not (report.parent / unquote(h)).is_file()]
        assert not missing, missing
    return got


@pytest.mark.slow
def test_the_report_in_chromium(report_dir: Path, tmp_path: Path):
    got = check_in_chromium(report_dir / "report.html", tmp_path)
    assert got["images"] == len(PLOTS) + 4 and len(got["files"]) >= len(FILES)
