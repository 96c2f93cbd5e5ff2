"""Tests of flnn_sym/derivation/document.py and of the LaTeX subset of
flnn_sym/derivation/notation.py: formulas
in LaTeX, SymPy or both, equation tags, check references and tables, lists, prose."""

import xml.etree.ElementTree as ET

import pytest
import sympy as sp

from flnn_sym.derivation.checks import Check
from flnn_sym.derivation.document import (
    Bullets,
    CheckRef,
    Checks,
    Heading,
    Math,
    Paragraph,
    StageResult,
    mathml,
    prose,
    to_html,
    to_markdown,
)
from flnn_sym.derivation.notation import latex_to_mathml

pytestmark = pytest.mark.fast

NS = "{http://www.w3.org/1998/Math/MathML}"
PASSED = Check("demo.passes", "(1)", "identity", "symbolic", True, "a | b holds")
FAILED = Check("demo.fails", "(2)", "bound", "sampled", False, "does not hold")


def _xml(body: str) -> ET.Element:
    return ET.fromstring(f'<math xmlns="http://www.w3.org/1998/Math/MathML">{body}</math>')


def _tags(element: ET.Element) -> list[str]:
    return [e.tag.removeprefix(NS) for e in element.iter()]


# --------------------------------------------------------------------------- LaTeX subset
@pytest.mark.parametrize(("latex", "expected"), [
    (r"\frac{a}{b}", ["math", "mrow", "mfrac", "mrow", "mi", "mrow", "mi"]),
    (r"\tfrac12", ["math", "mrow", "mfrac", "mn", "mn"]),
    (r"\sqrt{x}", ["math", "mrow", "msqrt", "mrow", "mi"]),
    (r"\dot q_i", ["math", "mrow", "msub", "mover", "mi", "mo", "mi"]),
    (r"x^\top", ["math", "mrow", "msup", "mi", "mi"]),
    (r"a_1^2", ["math", "mrow", "msubsup", "mi", "mn", "mn"]),
    (r"\begin{bmatrix}0&1\\2&3\end{bmatrix}",
     ["math", "mrow", "mrow", "mo", "mtable", "mtr", "mtd", "mrow", "mn", "mtd", "mrow", "mn",
      "mtr", "mtd", "mrow", "mn", "mtd", "mrow", "mn", "mo"]),
])
def test_latex_structures(latex, expected):
    assert _tags(_xml(latex_to_mathml(latex))) == expected


def test_latex_symbols_and_numbers():
    root = _xml(latex_to_mathml(r"\lambda_{\min}(P) \le 12.5\,\lVert x\rVert - \mathbb R"))
    texts = [e.text for e in root.iter() if e.text]
    assert texts == ["λ", "min", "(", "P", ")", "≤", "12.5", "‖", "x", "‖", "−", "ℝ"]
    ocr = _xml(latex_to_mathml(r"f_{\rm OCR}"))
    assert [e.text for e in ocr.iter() if e.text] == ["f", "OCR"]
    assert _xml(latex_to_mathml(r"\operatorname{tr}(A)")).find(f".//{NS}mi").text == "tr"


@pytest.mark.parametrize("latex", [r"\notacommand x", r"\frac{a}{b", r"a}", r"x^1^2",
                                   r"\begin{cases}a\end{cases}",
                                   r"\begin{bmatrix}a\end{pmatrix}", r"\mathbb{X}"])
def test_latex_outside_the_subset_is_an_error(latex):
    with pytest.raises(ValueError, match="LaTeX"):
        latex_to_mathml(latex)


# --------------------------------------------------------------------------- formulas
def test_mathml_is_xml_without_entity_names():
    x, y = sp.symbols("x y")
    text = mathml(x * y + sp.I)  # SymPy's printer writes &InvisibleTimes; and &ImaginaryI;
    assert "&InvisibleTimes;" not in text and "&ImaginaryI;" not in text
    root = ET.fromstring(text)
    assert root.tag == f"{NS}math" and "\u2062" in "".join(root.itertext())


def test_mixed_formula_is_one_math_element():
    k = sp.Symbol("k_p")
    formula = Math((r"A = ", sp.Matrix([[0, 1], [-k, 0]]), r",\quad \dot x = Ax"),
                   display=True, tag="9")
    md = to_markdown([formula])
    assert md.startswith(r"$$A = \left[\begin{matrix}0 & 1\\- k_{p} & 0\end{matrix}\right]")
    assert md.rstrip().endswith(r",\quad \dot x = Ax \tag{9}$$")
    html = to_html([formula], title="t", base_dir=".")
    assert html.count("<math") == 1 and '<span class="eqno">(9)</span>' in html
    assert '<div class="equation">' in html


def test_indented_latex_is_dedented_in_markdown():
    formula = Math("a\n        + b", display=True)
    assert to_markdown([formula]) == "$$a\n+ b$$\n"


# --------------------------------------------------------------------------- prose and checks
def test_prose_splits_math_and_references_checks():
    parts = prose("""
        Check `demo.passes` and `demo.fails` prove $x^2 \\ge 0$;
        see `flnn-sym derive`.""", {c.id: c for c in (PASSED, FAILED)})
    assert parts == ("Check ", CheckRef("demo.passes", True), " and ",
                     CheckRef("demo.fails", False), " prove ", Math(r"x^2 \ge 0"),
                     ";\nsee `flnn-sym derive`.")
    md = to_markdown([Paragraph(parts)])
    assert "`demo.passes` (passed) and `demo.fails` (**FAILED**)" in md
    html = to_html([Paragraph(parts)], title="t", base_dir=".")
    assert '<a class="check passed" href="#check-demo.passes">' in html
    assert '<span class="status failed">FAILED</span>' in html


def test_prose_rejects_unpaired_dollars_and_unknown_checks():
    with pytest.raises(ValueError, match="unpaired"):
        prose("a $x")
    with pytest.raises(ValueError, match="unknown check `demo.missing`"):
        prose("see `demo.missing`", {"demo.passes": PASSED})


def test_checks_table_in_both_renderings():
    md = to_markdown([Checks((PASSED, FAILED))])
    assert md.splitlines() == [
        "| check | eq. | kind | method | result |", "|---|---|---|---|---|",
        "| `demo.passes` | (1) | identity | symbolic | passed: a \\| b holds |",
        "| `demo.fails` | (2) | bound | sampled | **FAILED**: does not hold |"]
    html = to_html([Checks((PASSED, FAILED))], title="t", base_dir=".")
    assert '<tr id="check-demo.passes" class="check passed">' in html
    assert '<tr id="check-demo.fails" class="check failed">' in html
    assert "<strong>FAILED</strong>: does not hold" in html


def test_ordered_list_heading_math_and_bold_across_formulas():
    blocks = [Heading(2, prose(r"Gravity $G = \partial U/\partial q$"), "g"),
              Bullets((("first\nline",), ("second",)), ordered=True),
              Paragraph(prose(r"**Closed form for $Q = qI$.** Since"))]
    md = to_markdown(blocks)
    assert r"## Gravity $G = \partial U/\partial q$" in md
    assert "1. first\n   line\n2. second" in md
    html = to_html(blocks, title="t", base_dir=".")
    assert '<h2 id="g">Gravity <math' in html and "<ol><li>first\nline</li>" in html
    start = html.index("<strong>")
    assert html.index("</strong>") > html.index("</math>", start) and \
        html.count("<strong>") == html.count("</strong>") == 1


def test_stage_result_renders_its_blocks():
    result = StageResult(name="demo", blocks=(Heading(1, "Demo"), Checks((PASSED,))),
                         checks=(PASSED,))
    assert result.markdown == to_markdown(list(result.blocks))
    assert result.markdown.startswith("# Demo\n\n| check |") and result.passed


# --------------------------------------------------------------------------- round-off in documents
@pytest.mark.parametrize(("one_machine", "another"), [(4.4e-15, 5e-15), (1.14e-14, 8.7e-15),
                                                      (1.3e-15, 2.2e-16), (5.96e-15, 0.9e-15)])
def test_round_off_residuals_print_the_same_on_every_machine(one_machine, another):
    """Round-off differs between machines in its digits (4.4e-15 against 5e-15 was seen on two
    x86-64 machines); the printed text is a bound and does not."""
    from flnn_sym.derivation.checks import format_margin, format_residual

    assert format_residual(one_machine) == format_residual(another) == "< 1e-13"
    assert format_margin(one_machine) == format_margin(-another) \
        == "0 (to round-off, |margin| < 1e-13)"


def test_residuals_above_round_off_keep_their_size():
    from flnn_sym.derivation.checks import format_margin, format_residual

    assert format_residual(0.0) == "0" and format_margin(0.0) == "0"
    assert format_residual(3e-9) == "< 1e-8"          # a truncation error: its decade
    assert format_residual(0.0234) == "0.0234" and format_margin(0.0179) == "0.0179"
    assert format_residual(-2e-15) == "-2e-15"        # no residual: shown as it is
    assert format_margin(-0.25) == "-0.25"

