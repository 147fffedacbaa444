"""`revtool demo`: the whole job on tiny sizes, the report renders, its plots are real."""

from __future__ import annotations

import contextlib
import io
import json
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from revtool.app.demo import Sizes, plan, run_demo, write_report
from revtool.core.jsonable import to_jsonable

TINY = Sizes(pairs_steps=600, seeds=2, continuous_steps=800, coverage_runs=1, cycle_depth=4, shield_steps=120)


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):  # the stages' library calls print nothing (--json is all of stdout)
        result = run_demo(out, plan(out, TINY, workers=1), TINY)
        write_report(result)
    assert printed.getvalue() == ""
    return out, result


@pytest.fixture(scope="module")
def demo_dir(demo_run) -> Path:
    return demo_run[0]


def _comparable(summary, root: Path):
    """A summary as JSON values, with paths as the report shows them (relative), without timings,
    file sizes (a model file stores its source logs' paths as given: absolute in the demo) and
    evaluate's tile warning (computed in cli/evaluate.py; the demo's report does not show it)."""
    if isinstance(summary, dict):
        skip = ("seconds", "wall_s", "timings_s", "bytes", "warnings")
        return {k: _comparable(v, root) for k, v in summary.items() if k not in skip}
    if isinstance(summary, list):
        return [_comparable(v, root) for v in summary]
    if isinstance(summary, str):
        return summary.replace(str(root) + "/", "").replace(str(root), ".")
    return summary


REPLAYED = ("collect-khepera", "collect-room", "identify-pairs", "learn", "export", "evaluate-khepera",
            "evaluate-preloaded")


@pytest.mark.slow
def test_the_listed_commands_reproduce_the_numbers(demo_run, cli, tmp_path, monkeypatch):
    """The demo runs library calls and lists commands: run those, compare the --json summaries."""
    out, result = demo_run
    monkeypatch.chdir(tmp_path)
    replayed = []
    for r in result.results:
        if r.stage.key not in REPLAYED:
            continue
        words = shlex.split(r.stage.display(out))
        assert words[0] == "revtool"
        code, stdout, err = cli(*words[1:], "--json", "--quiet")
        assert code == 0, (r.stage.key, err)
        got = _comparable(json.loads(stdout), tmp_path)
        assert got == _comparable(to_jsonable(r.summary), out), r.stage.key
        replayed.append(r.stage.key)
    assert tuple(replayed) == REPLAYED


@pytest.mark.slow
def test_demo_json_is_all_of_stdout(demo_run, cli, tmp_path, monkeypatch):
    """`revtool demo --json` (without --quiet) on the result the fixture computed: only JSON on stdout."""
    _, result = demo_run
    monkeypatch.setattr("revtool.cli.demo.run_demo", lambda *args, **kwargs: result)
    monkeypatch.setattr("revtool.cli.demo.write_report", lambda r: None)
    code, stdout, err = cli("demo", "-o", str(tmp_path / "report"), "--json")
    assert code == 0, err
    assert stdout.startswith("{") and stdout.endswith("}\n")
    assert [s["key"] for s in json.loads(stdout)["stages"]] == [r.stage.key for r in result.results]
    assert "report:" in err  # the human line went to stderr


def _nontrivial_png(path: Path) -> bool:
    import matplotlib.image as mpimg

    img = mpimg.imread(path)[..., :3]
    not_white = (img < 0.95).any(axis=-1).mean()
    return bool(img.std() > 0.05 and not_white > 0.01)


@pytest.mark.slow
def test_plots_are_not_blank(demo_dir: Path):
    pngs = sorted(demo_dir.rglob("*.png"))
    assert len(pngs) >= 8
    blank = [p.name for p in pngs if not _nontrivial_png(p)]
    assert not blank


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.slow
def test_html_report_renders_every_image_in_chromium(demo_dir: Path, tmp_path: Path):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium not installed (.ci/run installs it)")
    html = (demo_dir / "report.html").read_text()
    n_images = html.count("<img ")
    assert n_images == len(list(demo_dir.rglob("*.png")))
    probe = html.replace(
        "</body>",
        "<script>window.addEventListener('load',()=>{const im=[...document.images];"
        "document.body.setAttribute('data-loaded',im.filter(i=>i.complete&&i.naturalWidth>0).length+'/'+im.length);});"
        "</script></body>",
    )
    page = tmp_path / "probe.html"
    page.write_text(probe)
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom", page.as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert f'data-loaded="{n_images}/{n_images}"' in proc.stdout, proc.stderr[-2000:]
    # the real demo's report: no overflow at 800 and 1280 px, every image loads, every link resolves
    from test_report import check_in_chromium

    check_in_chromium(demo_dir / "report.html", tmp_path)


@pytest.mark.slow
def test_the_demo_writes_scenario_pictures_and_the_foxglove_layout(demo_dir: Path):
    from sim_logger.foxglove import layout_bytes

    assert (demo_dir / "logs" / "foxglove-layout.json").read_bytes() == layout_bytes()
    pictures = sorted(p.name for p in (demo_dir / "scenarios").glob("*.png"))
    assert pictures == ["coverage-room-v1.png", "khepera-triangle-v1.png", "scitos-box-v1.png", "scitos-room-v1.png"]
    assert all(_nontrivial_png(demo_dir / "scenarios" / p) for p in pictures)
    md = (demo_dir / "report.md").read_text()
    assert md.index("## Summary") < md.index("## What ran") and "## Plots" not in md


def test_demo_refuses_non_empty_folder(cli, tmp_path: Path):
    (tmp_path / "keep.txt").write_text("mine")
    code, _, err = cli("demo", "-o", str(tmp_path))
    assert code == 1
    assert err.startswith("error: ") and "--force" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "keep.txt").read_text() == "mine"


@pytest.mark.slow
def test_report_html_is_self_contained(demo_dir: Path):
    html = (demo_dir / "report.html").read_text()
    assert 'src="data:image/png;base64,' in html
    assert "src=\"http" not in html and "src=\"file" not in html


@pytest.mark.slow
def test_report_gives_the_safety_metrics_beside_the_trivial_reference(demo_dir: Path):
    md = (demo_dir / "report.md").read_text()
    assert "recall at 10 % false alarms" in md and "balanced accuracy" in md
    trivial = [line for line in md.splitlines() if "always 'no collision'" in line and "| no |" in line]
    assert trivial and all("| 0.50 |" in line for line in trivial)  # its balanced accuracy, beside every method
