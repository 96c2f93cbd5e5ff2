"""Tests of flnn_sym/report/build.py and flnn_sym/derivation/document.py: determinism, freshness,
atomicity,
the HTML checked by a real HTML and XML parser (no browser), and rendered in a real browser."""

import base64
import binascii
import dataclasses
import json
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import pytest
import sympy as sp
from verify_helpers import default_report

from flnn_sym.derivation.checks import Check
from flnn_sym.derivation.document import (
    Checks,
    Figure,
    Heading,
    Math,
    Paragraph,
    Table,
    mathml,
    prose,
    to_html,
    to_markdown,
)
from flnn_sym.report import build as report_module
from flnn_sym.report.build import build_report

REPO = Path(__file__).resolve().parent.parent
COMMITTED = REPO / "reports" / "paper"
DERIVATIONS = REPO / "derivations"
DETERMINISTIC = ("report.md", "report.html", "results.json")
"""Every file of the report except timing.json (wall times) must be byte-identical."""


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "timing.json"}


@pytest.fixture(scope="module")
def fresh_report(paper_scenario, paper_bounds, tmp_path_factory):
    """The report built anew, on the default verification the suite shares (verify is
    deterministic, so sharing its result changes no byte)."""
    out = tmp_path_factory.mktemp("report") / "paper"
    result = build_report(scenario=paper_scenario, out_dir=out, quiet=True,
                          measure_timing=False, verification=default_report(paper_scenario))
    return out, result


def test_report_refuses_a_verification_that_is_not_the_default(paper_scenario, tmp_path):
    other = dataclasses.replace(default_report(paper_scenario), monte_carlo_runs=3)
    with pytest.raises(ValueError, match="verification"):
        build_report(scenario=paper_scenario, out_dir=tmp_path / "paper", quiet=True,
                     measure_timing=False, verification=other)
    assert not (tmp_path / "paper").exists()


def test_report_contents(fresh_report):
    out, result = fresh_report
    assert result.exit_code in (0, 3) and result.results["derivation"]["failed"] == 0
    md = (out / "report.md").read_text()
    for section in ("Summary", "1. Scenario", "2. Errata", "3. Derivation", "4. Reproduction",
                    "5. Comparison", "9. Generated C", "10. Certified design"):
        assert f"## {section}" in md, section
    for figure in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (out / figure).is_file(), figure
    results = json.loads((out / "results.json").read_text())
    assert results["scenario"] == "paper" and "wall_s" not in json.dumps(results)


ROUND_OFF = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?e-\d+)")


def round_off_digits(text: str) -> list[str]:
    """The numbers below 1e-12 in ``text`` that are written with their digits, not as a bound
    (``< 1e-13``): round-off, whose digits change from one machine to the next."""
    return [m.group(1) for m in ROUND_OFF.finditer(text)
            if float(m.group(1)) < 1e-12
            and not text[max(0, m.start() - 5):m.start()].endswith(("< ", "&lt; "))]


@pytest.mark.fast
def test_round_off_check_catches_digits():
    assert round_off_digits("largest relative residual 4.4e-15; gap 3e-17") == ["4.4e-15", "3e-17"]
    assert round_off_digits("residual < 1e-13 (tolerance 1e-12), rtol 1e-08") == []
    assert round_off_digits("<td>&lt; 1e-13</td>") == []


def test_report_prints_no_round_off_digits(fresh_report):
    """Round-off is written as a bound, so the committed report reproduces on any machine."""
    out, _ = fresh_report
    for name in ("report.md", "report.html"):
        found = round_off_digits((out / name).read_text(encoding="utf-8"))
        assert not found, f"{name} prints round-off digits: {found[:5]}"


@pytest.mark.slow
def test_stage_documents_print_no_round_off_digits(paper_scenario, paper_bounds):
    """The inertia bounds and the numeric checks of P and of the model, whose residuals are
    round-off, print them as bounds (the gap column, the P checks, the sampled model)."""
    from flnn_sym.derivation.error_system_document import error_system_stage
    from flnn_sym.derivation.model_document import inertia_stage

    for stage in (inertia_stage(paper_scenario), error_system_stage(paper_scenario)):
        text = to_markdown(list(stage.blocks))
        digits = round_off_digits(text)
        assert not digits, f"{stage.name}: round-off printed with its digits: {digits}"
        assert "< 1e-13" in text, stage.name


def _summary(md: str) -> str:
    start = md.index("## Summary")
    return md[start:md.index("\n## ", start + 1)]


def test_report_opens_with_a_summary_of_its_results(fresh_report, paper_scenario):
    """The first section is the summary; its numbers are those of results.json (4 significant
    digits), its verdicts those of the verification, in words; no exit code, no SPEC.md."""
    out, result = fresh_report
    md = (out / "report.md").read_text(encoding="utf-8")
    assert re.findall(r"^## (.+)$", md, flags=re.MULTILINE)[0] == "Summary"
    summary = _summary(md)
    results = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert f"{results['derivation']['checks']} machine checks" in summary
    controllers = results["verification"]["data"]["controllers"]
    assert set(controllers) == {"thm1", "thm2"}
    for controller, entry in controllers.items():
        paper = entry["certificates"]["paper"]
        name = {"thm1": "Theorem 1", "thm2": "Theorem 2"}[controller]
        row = next(line for line in summary.splitlines()
                   if line.startswith(f"| {name} | the paper's"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        # a limsup only where the certificate claims one (Theorem 1's ε_N holds on [0, T])
        expected = (f"{paper['constants']['x_bound']:.4g}" if paper["claim"] == "ultimate bound"
                    else "none: (20) on [0, T] only")
        assert cells[2] == expected
        assert cells[3] == f"{paper['observed_limsup_x']:.4g}"
        assert cells[5] == paper["verdict"]
        assert f"**{name}: {paper['verdict']}.**" in summary
    assert "**Theorem 1: not certifiable.** No guarantee for this design" in summary
    tuned = results["certified_design"]["recheck"]["x_bound"]
    assert f"| certified design (section 10) | {tuned:.4g} |" in summary
    assert "exit code" not in md and "(exit 4)" not in md
    assert "SPEC" not in md.replace(paper_scenario.description, "")
    assert result.verdict == "Theorem 1 not certifiable, Theorem 2 proved"


def test_summary_follows_the_data(fresh_report, paper_scenario):
    """The summary is built from the results: a violated check or a failed derivation
    check changes its words and rows."""
    from flnn_sym.derivation.document import to_markdown

    _, result = fresh_report
    results = json.loads(json.dumps(result.results))
    thm2 = results["verification"]["data"]["controllers"]["thm2"]["certificates"]["paper"]
    thm2["verdict"], thm2["constants"]["x_bound"] = "violated", 1234.5678
    results["verification"]["exit_code"] = 1
    results["derivation"]["failed"] = 2
    text = to_markdown(report_module._summary_blocks(results, paper_scenario))
    assert "2 derivation check(s) fail and a verification check is violated" in text
    assert ("| Theorem 2 | the paper's design and certificate (every arm of the box) | 1235 |"
            in text)
    assert "**Theorem 2: violated.** A check fails" in text


def test_committed_report_is_fresh(fresh_report):
    """Same input, same bytes: a fresh build equals the committed one, which an earlier
    process built (this is also the report's determinism test)."""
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
                        lambda scenario, work, build, report: (
                            [], {"verdict": "not run here", "exit_code": 0, "data": {}}))
    monkeypatch.setattr("flnn_sym.sil.sil_section", lambda scenario, build: ([], {}))
    build_report(scenario=paper_scenario, out_dir=tmp_path / "a", stream=lines.append,
                 measure_timing=False)
    assert any(line.startswith("[1/5] derive") for line in lines)
    assert any(line.startswith("[4/5] codegen") for line in lines)
    assert any(line.startswith("[5/5] certified design") for line in lines)
    assert lines[-1].startswith("report: wrote")
    for line in lines:   # results to 4 significant digits, never a float's 17
        for number in re.findall(r"(?<![\w.])\d+\.\d+(?:e[-+]?\d+)?", line):
            digits = number.split("e")[0].replace(".", "").lstrip("0")
            assert len(digits) <= 4, f"{number} in {line!r}"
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


# --------------------------------------------------------------------------- HTML without a browser
MATHML = "http://www.w3.org/1998/Math/MathML"
MATHML_PRESENTATION = frozenset(
    "math mrow mi mn mo ms mtext mspace msub msup msubsup mfrac msqrt mroot mover munder "
    "munderover mtable mtr mtd mstyle mpadded mphantom menclose merror semantics annotation "
    "mmultiscripts mprescripts none".split())
"""MathML Core presentation elements (mfenced is not among them: no browser draws it)."""
VOID = frozenset("area base br col embed hr img input link meta source track wbr".split())
BLOCK = frozenset("address blockquote div dl figure footer form h1 h2 h3 h4 h5 h6 header hr "
                  "ol p pre section table ul".split())
THEOREM_CHAIN = ("lyapunov.eq15", "lyapunov.weight_law", "lyapunov.cauchy_schwarz",
                 "lyapunov.frobenius_2x2", "lyapunov.minv_quadratic", "lyapunov.robust_term",
                 "lyapunov.trace_identity", "lyapunov.young", "lyapunov.eq16_to_eq17",
                 "lyapunov.eq17_to_eq19", "lyapunov.eq20", "lyapunov.ultimate_bounds",
                 "lyapunov.thm2_vdot", "lyapunov.thm2_eq30", "lyapunov.thm2_invariance",
                 "lyapunov.thm2_delta_law", "lyapunov.thm2_robust_term",
                 "lyapunov.thm2_chain", "lyapunov.thm2_eq19")
"""The Lyapunov chain of the paper's Theorems 1 and 2, step by step, in the order it is argued."""


class _Structure(HTMLParser):
    """Collects what the checks below need while parsing with the standard library."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.problems, self.ids, self.links = [], [], [], []
        self.images, self.math_starts, self.rows = [], 0, {}
        self.tag_counts: dict[str, int] = {}

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        self.tag_counts[tag] = self.tag_counts.get(tag, 0) + 1
        if tag in BLOCK and "p" in self.stack:
            self.problems.append(f"<{tag}> inside <p> (a browser closes the paragraph)")
        if "id" in attributes:
            self.ids.append(attributes["id"])
        for name in ("src", "href", "data", "poster", "action"):
            value = (attributes.get(name) or "").strip().lower()
            if value.startswith(("http:", "https:", "//", "ftp:")):
                self.problems.append(f"external resource <{tag} {name}={value!r}>")
        if tag == "link":
            self.problems.append(f"<link> element: {attributes}")
        if tag == "img":
            self.images.append(attributes.get("src", ""))
        if tag == "a" and (attributes.get("href") or "").startswith("#"):
            self.links.append(attributes["href"][1:])
        if tag == "tr" and "id" in attributes:
            self.rows[attributes["id"]] = attributes.get("class", "")
        if tag == "math":
            self.math_starts += 1
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.tag_counts[tag] = self.tag_counts.get(tag, 0) + 1

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.problems.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            if tag in self.stack:
                del self.stack[len(self.stack) - 1 - self.stack[::-1].index(tag):]
            return
        self.stack.pop()


def html_problems(text: str) -> tuple[list[str], _Structure]:
    """Everything wrong with a self-contained HTML page with MathML, found by parsers alone:
    the HTML structure (html.parser), each <math> element as XML in the MathML namespace with
    presentation elements only (ElementTree), images as data URIs that decode, no external
    resource, unique ids and links that land."""
    parser = _Structure()
    parser.feed(text)
    parser.close()
    problems = list(parser.problems)
    if parser.stack:
        problems.append(f"unclosed elements at the end: {parser.stack}")
    for tag in ("html", "head", "body", "title"):
        if parser.tag_counts.get(tag) != 1:
            problems.append(f"{parser.tag_counts.get(tag, 0)} <{tag}> elements")
    if re.search(r"@import|url\(\s*['\"]?(https?:)?//", text):
        problems.append("the style sheet loads something")
    maths = re.findall(r"<math\b.*?</math>", text, flags=re.DOTALL)
    if len(maths) != parser.math_starts:
        problems.append(f"{parser.math_starts} <math> start tags but {len(maths)} elements")
    for k, source in enumerate(maths):
        try:
            root = ET.fromstring(source)
        except ET.ParseError as error:
            problems.append(f"<math> #{k} is not well-formed XML ({error}): {source[:120]}")
            continue
        for element in root.iter():
            namespace, _, name = element.tag.rpartition("}")
            if namespace != "{" + MATHML:
                problems.append(f"<math> #{k}: <{element.tag}> is not in the MathML namespace")
            elif name not in MATHML_PRESENTATION:
                problems.append(f"<math> #{k}: <{name}> is not a MathML presentation element")
        if root.get("display") not in ("block", "inline"):
            problems.append(f"<math> #{k}: display={root.get('display')!r}")
    for k, src in enumerate(parser.images):
        match = re.fullmatch(r"data:image/png;base64,([A-Za-z0-9+/=]+)", src)
        if not match:
            problems.append(f"image #{k} is not a PNG data URI: {src[:60]!r}")
            continue
        try:
            data = base64.b64decode(match.group(1), validate=True)
        except binascii.Error as error:
            problems.append(f"image #{k} does not decode: {error}")
            continue
        if not data.startswith(b"\x89PNG\r\n\x1a\n"):
            problems.append(f"image #{k} is not a PNG")
    duplicates = sorted({i for i in parser.ids if parser.ids.count(i) > 1})
    if duplicates:
        problems.append(f"duplicate ids: {duplicates}")
    missing = sorted(set(parser.links) - set(parser.ids))
    if missing:
        problems.append(f"links to missing anchors: {missing}")
    return problems, parser


def _sample_page(tmp_path: Path) -> str:
    png = tmp_path / "f.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 16)
    check = Check("demo.step", "(1)", "identity", "symbolic", True, "holds")
    blocks = [Heading(1, "Demo", "demo"),
              Paragraph(prose(r"Step $\dot V \le -x^2$ by `demo.step`.", {check.id: check})),
              Math((r"V = ", sp.Symbol("x") ** 2 / 2), display=True, tag="13"),
              Figure("f.png", "a figure"), Checks((check,))]
    return to_html(blocks, title="demo", base_dir=tmp_path)


@pytest.mark.fast
def test_html_check_accepts_a_good_page(tmp_path):
    problems, parser = html_problems(_sample_page(tmp_path))
    assert problems == []
    assert parser.math_starts == 2 and parser.rows == {"check-demo.step": "check passed"}


BREAKAGES = {
    "not XML": ("<mi>x</mi>", "<mi>x</mo>"),
    "HTML entity name": ("<mo>\u2264</mo>", "<mo>&le;</mo>"),
    "no namespace": (' xmlns="http://www.w3.org/1998/Math/MathML" display="block"',
                     ' display="block"'),
    "not presentation MathML": ("<mi>x</mi>", "<mfenced><mi>x</mi></mfenced>"),
    "HTML inside math": ("<mi>x</mi>", "<span>x</span>"),
    "external image": ('src="data:image/png;base64,', 'src="https://example.org/f.png#'),
    "image that does not decode": ("data:image/png;base64,", "data:image/png;base64,@@"),
    "external style sheet": ("</head>", '<link rel="stylesheet" href="s.css"></head>'),
    "unclosed element": ("</figcaption>", ""),
    "block inside a paragraph": ("</p>", "<div>x</div></p>"),
    "link to nowhere": ('href="#check-demo.step"', 'href="#check-demo.other"'),
    "duplicate id": ('<h1 id="demo">', '<h1 id="check-demo.step">'),
}


@pytest.mark.fast
@pytest.mark.parametrize("breakage", sorted(BREAKAGES))
def test_html_check_rejects_a_broken_page(tmp_path, breakage):
    page = _sample_page(tmp_path)
    old, new = BREAKAGES[breakage]
    assert old in page, breakage
    problems, _ = html_problems(page.replace(old, new, 1))
    assert problems, f"the check accepted a page with: {breakage}"


def _checks_json() -> dict[str, bool]:
    return {c["id"]: c["passed"] for c in
            json.loads((DERIVATIONS / "checks.json").read_text(encoding="utf-8"))["checks"]}


@pytest.mark.fast
def test_committed_derivation_html_is_valid_and_carries_every_check():
    """Each derivations/*.html parses, its MathML is well-formed presentation MathML, and
    together they list every check of checks.json with its status."""
    rows: dict[str, str] = {}
    for page in sorted(DERIVATIONS.glob("*.html")):
        problems, parser = html_problems(page.read_text(encoding="utf-8"))
        assert problems == [], f"{page.name}: {problems}"
        assert parser.math_starts >= 20, page.name
        assert (DERIVATIONS / page.name.replace(".html", ".md")).is_file()
        rows.update(parser.rows)
    statuses = {f"check-{i}": "check passed" if ok else "check failed"
                for i, ok in _checks_json().items()}
    assert rows == statuses


def _section(text: str, anchor: str) -> str:
    start = text.index(f'<h2 id="{anchor}">')
    end = text.find("<h2", start + 1)
    return text[start:end if end > 0 else len(text)]


def test_report_html_is_valid_and_carries_the_derivation(fresh_report):
    """report.html parses without a browser, and its section 3 is the derivation itself:
    the dynamics, the error system and the Lyapunov chain step by step, each step linked to
    its check with its status, in MathML."""
    out, _ = fresh_report
    text = (out / "report.html").read_text(encoding="utf-8")
    problems, parser = html_problems(text)
    assert problems == []
    assert len(parser.images) >= 3
    section = _section(text, "derivation")
    _, inner = html_problems(f"<html><head><title>s</title></head><body>{section}</body></html>")
    assert inner.math_starts >= 150, "the derivation is missing its formulas"
    for anchor in ("derivation-dynamics", "derivation-inertia", "derivation-error-system",
                   "derivation-lyapunov", "derivation-lyapunov-theorem-2"):
        assert f'id="{anchor}"' in section, anchor
    for tag in ("(1)", "(3)", "(5)", "(9)", "(13)", "(15)", "(16)", "(18)", "(19)", "(28)"):
        assert f'<span class="eqno">{tag}</span>' in section, tag
    statuses = {f"check-{i}": "check passed" if ok else "check failed"
                for i, ok in _checks_json().items()}
    assert inner.rows == statuses, "every check, with its status, in the derivation section"
    # the chain, step by step: each step names its check (linked, with its status), in order
    refs = re.findall(r'<a class="check (passed|failed)" href="#check-([^"]+)">', section)
    order = [i for _, i in refs]
    positions = [order.index(step) for step in THEOREM_CHAIN]
    assert positions == sorted(positions), "the chain's steps are out of order"
    for status, cid in refs:
        assert status == ("passed" if _checks_json()[cid] else "failed"), cid
    md = (out / "report.md").read_text(encoding="utf-8")
    for step in THEOREM_CHAIN:
        assert f"`{step}` (passed)" in md, step
