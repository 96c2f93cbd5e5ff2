"""Tests of flnn_sym/report.py and flnn_sym/document.py: determinism, freshness, atomicity,
and the HTML rendered in a real browser."""

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import sympy as sp

from flnn_sym import report as report_module
from flnn_sym.document import Figure, Heading, Math, Paragraph, Table, mathml, to_html, to_markdown
from flnn_sym.report import build_report

REPO = Path(__file__).resolve().parent.parent
COMMITTED = REPO / "reports" / "paper"
DETERMINISTIC = ("report.md", "report.html", "results.json")
"""Every file of the report except timing.json (wall times) must be byte-identical."""


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


@pytest.fixture(scope="module")
def fresh_report(paper_scenario, paper_bounds, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "paper"
    result = build_report(scenario=paper_scenario, out_dir=out, quiet=True,
                          measure_timing=False)
    return out, result


def test_report_contents(fresh_report):
    out, result = fresh_report
    assert result.exit_code in (0, 3) and result.results["derivation"]["failed"] == 0
    md = (out / "report.md").read_text()
    for section in ("1. Scenario", "2. Errata", "3. Derivation", "4. Reproduction",
                    "5. Comparison", "9. Generated C"):
        assert f"## {section}" in md, section
    for figure in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (out / figure).is_file(), figure
    results = json.loads((out / "results.json").read_text())
    assert results["scenario"] == "paper" and "wall_s" not in json.dumps(results)


def test_report_is_deterministic(fresh_report, paper_scenario, tmp_path):
    out, _ = fresh_report
    again = tmp_path / "again"
    build_report(scenario=paper_scenario, out_dir=again, quiet=True, measure_timing=False)
    first, second = _files(out), _files(again)
    assert first.keys() == second.keys()
    for name in first:
        assert first[name] == second[name], f"{name} differs between two runs"


def test_committed_report_is_fresh(fresh_report):
    out, _ = fresh_report
    assert COMMITTED.is_dir(), "reports/paper/ is missing: run `flnn-sym report`"
    committed, fresh = _files(COMMITTED), _files(out)
    assert committed.keys() == fresh.keys(), "reports/paper/ is stale: run `flnn-sym report`"
    stale = [name for name in fresh if committed[name] != fresh[name]]
    assert not stale, f"reports/paper/ is stale ({stale}): run `flnn-sym report`"


def test_interrupted_run_keeps_the_previous_report(paper_scenario, tmp_path, monkeypatch):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "report.md").write_text("the previous report")

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report_module, "run_simulations", broken)
    with pytest.raises(KeyboardInterrupt):
        build_report(scenario=paper_scenario, out_dir=out, quiet=True, measure_timing=False)
    assert (out / "report.md").read_text() == "the previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper"]


def test_progress_and_quiet(paper_scenario, tmp_path, monkeypatch):
    lines = []
    monkeypatch.setattr(report_module, "_codegen_stage",
                        lambda scenario, work, timing: ([], {"test_vectors_max_rel_error": 0.0},
                                                        {}))
    monkeypatch.setattr(report_module, "_verify_stage",
                        lambda scenario, work, build: ([], {"verdict": "not run here",
                                                            "exit_code": 0, "data": {}}))
    build_report(scenario=paper_scenario, out_dir=tmp_path / "a", stream=lines.append,
                 measure_timing=False)
    assert any(line.startswith("[1/4] derive") for line in lines)
    assert any(line.startswith("[4/4] codegen") for line in lines)
    assert lines[-1].startswith("report: wrote")
    quiet = []
    build_report(scenario=paper_scenario, out_dir=tmp_path / "b", stream=quiet.append,
                 quiet=True, measure_timing=False)
    assert quiet == []


def test_cli_bad_input(tmp_path):
    (tmp_path / "file").write_text("x")
    for args in (["report", "--out", str(tmp_path / "file")],
                 ["report", "--scenario", str(tmp_path / "missing.toml")]):
        proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", *args],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith("flnn-sym: error:")
        assert len(proc.stderr.strip().splitlines()) == 1


def test_document_renders_math_both_ways(tmp_path):
    x, V = sp.symbols("x Vdot")
    png = tmp_path / "f.png"
    shutil.copy(COMMITTED / "figures" / "errors_all.png" if COMMITTED.is_dir()
                else Path(__file__), png)
    blocks = [Heading(2, "A | B", "a"), Paragraph(("see ", Math(sp.Le(V, -x**2)), " here")),
              Table(("h|1", "h2"), (("a|b", Math(sp.sqrt(x))),)), Figure("f.png", "cap")]
    md = to_markdown(blocks)
    assert r"$\dot{V} \leq - x^{2}$" in md and "| h\\|1 | h2 |" in md and "a\\|b" in md
    html = to_html(blocks, title="t", base_dir=tmp_path)
    assert html.count("<math") == 2 and "<mover accent=\"true\"><mi>V</mi>" in html
    assert "data:image/png;base64," in html
    assert not re.search(r"(src|href)=\"(https?:)?//", html), "no external resource"
    assert mathml(x, display=True).startswith('<math xmlns="http://www.w3.org/1998/Math/MathML"'
                                              ' display="block">')


@pytest.mark.needs("chromium")
def test_html_renders_math_and_figures_in_chromium(fresh_report, tmp_path):
    """Headless Chromium loads report.html (no network); every <math> gets a size and every
    figure decodes (the page's own load-time check), and a screenshot is written."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    out, _ = fresh_report
    page = (out / "report.html").as_uri()
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tempfile.mkdtemp(dir=tmp_path)}",
             "--virtual-time-budget=10000"]
    dom = subprocess.run([chromium, *flags, "--dump-dom", page], capture_output=True,
                         text=True, timeout=180).stdout
    body = re.search(r"<body([^>]*)>", dom)
    assert body, "Chromium returned no page"
    maths = re.search(r'data-math-rendered="(\d+)/(\d+)"', body.group(1))
    images = re.search(r'data-images-rendered="(\d+)/(\d+)"', body.group(1))
    assert maths and images, body.group(1)
    assert int(maths.group(2)) > 0 and maths.group(1) == maths.group(2)
    assert int(images.group(2)) >= 3 and images.group(1) == images.group(2)
    shot = tmp_path / "report.png"
    subprocess.run([chromium, *flags, "--window-size=1200,3000", f"--screenshot={shot}", page],
                   capture_output=True, timeout=180)
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 50_000
