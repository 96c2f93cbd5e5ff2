"""A small document model rendered twice: Markdown with LaTeX, and self-contained HTML with MathML.

The report and the derivation documents are built as lists of blocks (:class:`Heading`,
:class:`Paragraph`, :class:`Math`, :class:`Table`, :class:`Checks`, :class:`Bullets`,
:class:`Figure`, :class:`Code`) whose text may hold :class:`Math` items and
:class:`CheckRef` references. A formula is a SymPy expression, a LaTeX string, or a sequence
of both. :func:`to_markdown` prints the math as LaTeX (SymPy's LaTeX printer for
expressions); :func:`to_html` prints it as presentation MathML (SymPy's MathML printer,
extended for accents such as V̇, Ŵ, W̃, and :func:`flnn_sym.derivation.notation.latex_to_mathml`
for the
hand-written LaTeX), so the HTML renders its math with no network and no JavaScript library.
Figures are embedded in the HTML as data URIs.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp
from sympy.printing.mathml import MathMLPresentationPrinter

from .checks import Check
from .notation import EigMax, EigMin, Norm, latex_to_mathml  # noqa: F401 - printed by _Printer

__all__ = [
    "StageResult",
    "Math",
    "CheckRef",
    "Heading",
    "Paragraph",
    "Bullets",
    "Table",
    "Checks",
    "Figure",
    "Code",
    "Block",
    "prose",
    "to_markdown",
    "to_html",
    "mathml",
]

MATHML_NAMESPACE = "http://www.w3.org/1998/Math/MathML"

_ACCENTS = {"dot": "\u02d9", "hat": "^", "tilde": "~", "bar": "\u00af"}


class _Printer(MathMLPresentationPrinter):
    """MathML presentation printer that also knows the accent suffixes of SymPy's LaTeX
    printer (``Vdot`` → V̇, ``What`` → Ŵ, ``Wtilde`` → W̃) and subscripted function names."""

    def _print_Symbol(self, sym, style="plain"):  # noqa: D401 - printer API
        name = sym.name
        base, _, sub = name.partition("_")
        for suffix, mark in _ACCENTS.items():
            if base.endswith(suffix) and len(base) > len(suffix):
                inner = self.dom.createElement("mover")
                inner.setAttribute("accent", "true")
                core = self._print(sp.Symbol(base[: -len(suffix)]))
                mo = self.dom.createElement("mo")
                mo.appendChild(self.dom.createTextNode(mark))
                inner.appendChild(core)
                inner.appendChild(mo)
                if not sub:
                    return inner
                msub = self.dom.createElement("msub")
                msub.appendChild(inner)
                msub.appendChild(self._print(sp.Symbol(sub)))
                return msub
        return super()._print_Symbol(sym, style)

    def _fenced(self, left: str, inner, right: str):
        mrow = self.dom.createElement("mrow")
        for part in (left, inner, right):
            if isinstance(part, str):
                mo = self.dom.createElement("mo")
                mo.appendChild(self.dom.createTextNode(part))
                mrow.appendChild(mo)
            else:
                mrow.appendChild(part)
        return mrow

    def _print_Norm(self, expr):
        return self._fenced("\u2016", self._print(expr.args[0]), "\u2016")

    def _print_EigMin(self, expr):
        mrow = self.dom.createElement("mrow")
        mrow.appendChild(self._print(sp.Symbol("lambda_min")))
        mrow.appendChild(self._fenced("(", self._print(expr.args[0]), ")"))
        return mrow

    def _print_EigMax(self, expr):
        mrow = self.dom.createElement("mrow")
        mrow.appendChild(self._print(sp.Symbol("lambda_max")))
        mrow.appendChild(self._fenced("(", self._print(expr.args[0]), ")"))
        return mrow

    def _print_Function(self, expr):
        name = expr.func.__name__
        if "_" not in name:
            return super()._print_Function(expr)
        mrow = self.dom.createElement("mrow")
        mrow.appendChild(self._print(sp.Symbol(name)))
        fence = self.dom.createElement("mrow")
        for text, args in (("(", None), (None, expr.args), (")", None)):
            if args is None:
                mo = self.dom.createElement("mo")
                mo.appendChild(self.dom.createTextNode(text))
                fence.appendChild(mo)
            else:
                for i, arg in enumerate(args):
                    if i:
                        comma = self.dom.createElement("mo")
                        comma.appendChild(self.dom.createTextNode(","))
                        fence.appendChild(comma)
                    fence.appendChild(self._print(arg))
        mrow.appendChild(fence)
        return mrow


_XML_ENTITIES = {"amp", "lt", "gt", "quot", "apos"}


def _xml_characters(text: str) -> str:
    """Replace HTML named entities (``&InvisibleTimes;``) by their characters: XML knows
    only five names, and a ``<math>`` element must parse as XML."""
    return re.sub(r"&([A-Za-z][A-Za-z0-9]*);",
                  lambda m: m.group(0) if m.group(1) in _XML_ENTITIES
                  else html.unescape(m.group(0)), text)


def _dedent(text: str) -> str:
    """Drop the indentation of every line but the first (source code indents its strings)."""
    return re.sub(r"\n[ \t]+", "\n", text)


def _latex(expr) -> str:
    if isinstance(expr, str):
        return _dedent(expr)
    if isinstance(expr, tuple):
        return "".join(_latex(part) for part in expr)
    return sp.latex(expr)


def _mathml_body(expr) -> str:
    if isinstance(expr, str):
        return latex_to_mathml(expr)
    if isinstance(expr, tuple):
        return "<mrow>" + "".join(_mathml_body(part) for part in expr) + "</mrow>"
    return _xml_characters(_Printer({"order": "none"}).doprint(expr))


def mathml(expr, *, display: bool = False) -> str:
    """MathML of a formula, wrapped in a ``<math>`` element.

    Parameters
    ----------
    expr : sympy.Basic or str or tuple
        A SymPy expression (relations such as ``sp.Le`` print as ≤), a LaTeX string of the
        subset :func:`flnn_sym.derivation.notation.latex_to_mathml` reads, or a tuple of both,
        printed
        in order as one formula.
    display : bool
        Block (True) or inline (False).

    Returns
    -------
    str
        ``<math xmlns=... display=...>...</math>``, well-formed XML (characters, not HTML
        entity names).

    Notes
    -----
    SymPy expressions use SymPy's presentation printer with accents added
    (:class:`_Printer`).
    """
    mode = "block" if display else "inline"
    return f'<math xmlns="{MATHML_NAMESPACE}" display="{mode}">{_mathml_body(expr)}</math>'


@dataclass(frozen=True)
class Math:
    """A formula in running text, on its own line, or as a block of its own.

    Parameters
    ----------
    expr : sympy.Basic or str or tuple
        The formula: a SymPy expression, LaTeX, or a tuple of both (see :func:`mathml`).
    display : bool
        On its own line (always, as a block).
    tag : str
        Equation number, e.g. ``"9"``: ``\\tag{9}`` in Markdown, ``(9)`` at the right margin
        in HTML.

    Notes
    -----
    LaTeX in Markdown, MathML in HTML.
    """

    expr: sp.Basic | str | tuple
    display: bool = False
    tag: str = ""


@dataclass(frozen=True)
class CheckRef:
    """A reference in the text to a machine check, with its status.

    Parameters
    ----------
    id : str
        The check id.
    passed : bool
        Its result.

    Notes
    -----
    Markdown: ```id` (passed)``; HTML: a link to the check's row of the :class:`Checks`
    table, with the status.
    """

    id: str
    passed: bool

    @classmethod
    def of(cls, check: Check) -> CheckRef:
        """Return the reference to ``check``.

        Parameters
        ----------
        check : Check
            The check.

        Returns
        -------
        CheckRef
            Its id and status.

        Notes
        -----
        The status is the check's at the time the document is built.
        """
        return cls(check.id, check.passed)

    @property
    def status(self) -> str:
        """str : ``passed`` or ``FAILED``."""
        return "passed" if self.passed else "FAILED"


Inline = tuple  # tuple of str | Math | CheckRef


_CHECK_ID = re.compile(r"[a-z][a-z0-9_]*\.[A-Za-z0-9_]+")


def prose(text: str, checks: dict[str, Check] | None = None) -> tuple:
    """Split running text with ``$...$`` inline LaTeX into text and :class:`Math` parts.

    Parameters
    ----------
    text : str
        Text; every ``$...$`` pair is a formula in the LaTeX subset of
        :func:`flnn_sym.derivation.notation.latex_to_mathml`. Leading and trailing line breaks are
        dropped and each line's indentation removed, so an indented triple-quoted string
        gives the same text as an unindented one.
    checks : dict of str to Check, optional
        Known checks by id: a backticked ```id``` of one of them becomes a
        :class:`CheckRef` (id and status); a backticked check-like id
        (``stage.name``) that is not among them is an error.

    Returns
    -------
    tuple of (str or Math or CheckRef)
        The parts in order, ready for :class:`Paragraph`, :class:`Bullets` or a table cell.

    Raises
    ------
    ValueError
        On an unpaired ``$`` or a reference to an unknown check.

    Notes
    -----
    A formula's LaTeX is parsed only when the HTML is rendered; ``to_html`` fails on LaTeX
    outside the subset.
    """
    text = _dedent(text).strip("\n")
    pieces = text.split("$")
    if len(pieces) % 2 == 0:
        raise ValueError(f"unpaired $ in {text!r}")
    out: list = []
    for i, piece in enumerate(pieces):
        if i % 2:
            out.append(Math(piece))
            continue
        if checks is None:
            out.append(piece)
            continue
        for k, chunk in enumerate(piece.split("`")):
            if k % 2 == 0:
                out.append(chunk)
            elif chunk in checks:
                out.append(CheckRef.of(checks[chunk]))
            elif _CHECK_ID.fullmatch(chunk):
                raise ValueError(f"the text refers to the unknown check `{chunk}`")
            else:
                out.append(f"`{chunk}`")
    merged: list = []
    for part in out:
        if isinstance(part, str) and merged and isinstance(merged[-1], str):
            merged[-1] += part
        elif part != "":
            merged.append(part)
    return tuple(merged)


@dataclass(frozen=True)
class Heading:
    """A section heading.

    Parameters
    ----------
    level : int
        1 to 6.
    text : str or tuple of (str or Math)
        The title.
    anchor : str
        HTML id.

    Notes
    -----
    ``anchor`` becomes the HTML ``id``.
    """

    level: int
    text: str | Inline
    anchor: str = ""


@dataclass(frozen=True)
class Paragraph:
    """Running text with inline or display math.

    Parameters
    ----------
    parts : tuple of (str or Math)
        The text, in order.

    Notes
    -----
    ``**bold**`` and ```code``` marks in the strings are rendered in HTML too.
    """

    parts: Inline


@dataclass(frozen=True)
class Bullets:
    """A bulleted or numbered list.

    Parameters
    ----------
    items : tuple of tuple of (str or Math or CheckRef)
        One inline sequence per item.
    ordered : bool
        Numbered (``1.`` lines, ``<ol>``) instead of bulleted (``- `` lines, ``<ul>``).

    Notes
    -----
    Continuation lines of an item are indented in Markdown.
    """

    items: tuple[Inline, ...]
    ordered: bool = False


@dataclass(frozen=True)
class Table:
    """A table.

    Parameters
    ----------
    header : tuple of str
        Column titles.
    rows : tuple of tuple of cell
        Each cell a str, a Math, or a tuple of them.

    Notes
    -----
    ``|`` in Markdown cells is escaped.
    """

    header: tuple[str, ...]
    rows: tuple[tuple, ...]


@dataclass(frozen=True)
class Checks:
    """The table of machine checks a derivation document ends with.

    Parameters
    ----------
    checks : tuple of Check
        The checks, in document order.

    Notes
    -----
    Columns: check, eq., kind, method, result (status and detail); a failed check is in
    bold. In HTML each row has the id ``check-<id>`` that :class:`CheckRef` links to.
    """

    checks: tuple[Check, ...]


@dataclass(frozen=True)
class Figure:
    """An image with a caption.

    Parameters
    ----------
    path : str
        Path of the PNG relative to the report directory.
    caption : str
        Caption.

    Notes
    -----
    Embedded in the HTML as a data URI, linked from the Markdown.
    """

    path: str
    caption: str


@dataclass(frozen=True)
class Code:
    """A code block.

    Parameters
    ----------
    text : str
        The code.
    language : str
        For Markdown highlighting.

    Notes
    -----
    Escaped in HTML; fenced in Markdown.
    """

    text: str
    language: str = ""


Block = Heading | Paragraph | Math | Bullets | Table | Checks | Figure | Code


def _as_parts(cell) -> tuple:
    if isinstance(cell, (str, Math, CheckRef)):
        return (cell,)
    return tuple(cell)


def _md_math(math: Math) -> str:
    tag = f" \\tag{{{math.tag}}}" if math.tag else ""
    return f"$${_latex(math.expr)}{tag}$$"


def _md_inline(parts) -> str:
    out = []
    for part in _as_parts(parts):
        if isinstance(part, Math):
            latex = _latex(part.expr)
            if part.display:
                tag = f" \\tag{{{part.tag}}}" if part.tag else ""
                out.append(f"\n\n$$ {latex}{tag} $$\n\n")
            else:
                out.append(f"${latex}$")
        elif isinstance(part, CheckRef):
            out.append(f"`{part.id}` ({part.status if part.passed else '**FAILED**'})")
        else:
            out.append(part)
    return "".join(out)


def _md_checks(checks: tuple[Check, ...]) -> str:
    rows = ["| check | eq. | kind | method | result |", "|---|---|---|---|---|"]
    for c in checks:
        detail = c.detail.replace("|", "\\|")
        rows.append(f"| `{c.id}` | {c.equation} | {c.kind} | {c.method} | "
                    f"{'passed' if c.passed else '**FAILED**'}: {detail} |")
    return "\n".join(rows)


def to_markdown(blocks: list[Block]) -> str:
    """Render blocks as Markdown with LaTeX math.

    Parameters
    ----------
    blocks : list of Block
        The document.

    Returns
    -------
    str
        Markdown; ``$...$`` inline and ``$$...$$`` display math.

    Notes
    -----
    Table cells have ``|`` escaped.
    """
    out = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + _md_inline(b.text))
        elif isinstance(b, Paragraph):
            out.append(_md_inline(b.parts).strip())
        elif isinstance(b, Math):
            out.append(_md_math(b))
        elif isinstance(b, Checks):
            out.append(_md_checks(b.checks))
        elif isinstance(b, Bullets):
            lines = []
            for i, item in enumerate(b.items, start=1):
                mark = f"{i}. " if b.ordered else "- "
                text = _md_inline(item).strip().replace("\n", "\n" + " " * len(mark))
                lines.append(mark + text)
            out.append("\n".join(lines))
        elif isinstance(b, Table):
            lines = ["| " + " | ".join(h.replace("|", "\\|") for h in b.header) + " |",
                     "|" + "---|" * len(b.header)]
            for row in b.rows:
                cells = [_md_inline(c).replace("|", "\\|").replace("\n", " ").strip()
                         for c in row]
                lines.append("| " + " | ".join(cells) + " |")
            out.append("\n".join(lines))
        elif isinstance(b, Figure):
            out.append(f"![{b.caption}]({b.path})\n\n*{b.caption}*")
        elif isinstance(b, Code):
            out.append(f"```{b.language}\n{b.text.rstrip()}\n```")
        else:
            raise TypeError(f"unknown block {type(b).__name__}")
    return "\n\n".join(out) + "\n"


def _html_math(math: Math, element: str) -> str:
    formula = mathml(math.expr, display=math.display)
    if not math.tag:
        return formula
    return (f'<{element} class="equation">{formula}'
            f'<span class="eqno">({html.escape(math.tag)})</span></{element}>')


def _html_check_ref(ref: CheckRef) -> str:
    return (f'<a class="check {ref.status.lower()}" href="#check-{html.escape(ref.id)}">'
            f'<code>{html.escape(ref.id)}</code></a> (<span class="status '
            f'{ref.status.lower()}">{ref.status}</span>)')


def _html_inline(parts) -> str:
    out = []
    bold = False  # **bold** may span formulas: the state carries across the parts
    for part in _as_parts(parts):
        if isinstance(part, Math):
            out.append(_html_math(part, "span"))
        elif isinstance(part, CheckRef):
            out.append(_html_check_ref(part))
        else:
            # **bold** and `code`, the two inline marks the documents use
            pieces = part.split("**")
            for i, piece in enumerate(pieces):
                if i:
                    out.append("</strong>" if bold else "<strong>")
                    bold = not bold
                code = html.escape(piece).split("`")
                out.append("".join(f"<code>{p}</code>" if k % 2 else p
                                   for k, p in enumerate(code)))
    if bold:
        out.append("</strong>")
    return "".join(out)


def _html_checks(checks: tuple[Check, ...]) -> str:
    head = "".join(f"<th>{h}</th>" for h in ("check", "eq.", "kind", "method", "result"))
    rows = []
    for c in checks:
        status = "passed" if c.passed else "<strong>FAILED</strong>"
        rows.append(f'<tr id="check-{html.escape(c.id)}" class="check '
                    f'{"passed" if c.passed else "failed"}"><td><code>{html.escape(c.id)}'
                    f"</code></td><td>{html.escape(c.equation)}</td><td>{c.kind}</td>"
                    f"<td>{c.method}</td><td>{status}: {html.escape(c.detail)}</td></tr>")
    return (f'<table class="checks"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}'
            "</tbody></table>")


_STYLE = """
body { font-family: 'DejaVu Sans', Arial, sans-serif; max-width: 60rem; margin: 2rem auto;
       padding: 0 1rem; line-height: 1.45; color: #222; }
table { border-collapse: collapse; margin: 1rem 0; font-size: 0.92rem; }
th, td { border: 1px solid #bbb; padding: 0.25rem 0.5rem; vertical-align: top; }
th { background: #eee; }
figure { margin: 1rem 0; } figure img { max-width: 100%; }
figcaption { font-style: italic; font-size: 0.9rem; }
pre { background: #f5f5f5; padding: 0.6rem; overflow-x: auto; }
code { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.9em; }
math { font-family: 'Latin Modern Math', 'STIX Two Math', 'DejaVu Math TeX Gyre', math; }
math[display="block"] { margin: 0.6rem 0; }
.equation { display: flex; align-items: center; justify-content: space-between; gap: 1rem;
            overflow-x: auto; }
.equation math { flex: 1; }
.eqno { white-space: nowrap; }
.status.failed, tr.failed { color: #b00; font-weight: bold; }
a.check { text-decoration: none; }
"""

_SELF_CHECK = """
window.addEventListener('load', function () {
  var maths = document.querySelectorAll('math'), imgs = document.querySelectorAll('img');
  var mathOk = 0, imgOk = 0;
  maths.forEach(function (m) { var r = m.getBoundingClientRect();
    if (r.width > 0 && r.height > 0) { mathOk++; } });
  imgs.forEach(function (i) { if (i.complete && i.naturalWidth > 0) { imgOk++; } });
  document.body.setAttribute('data-math-rendered', mathOk + '/' + maths.length);
  document.body.setAttribute('data-images-rendered', imgOk + '/' + imgs.length);
});
"""


def to_html(blocks: list[Block], *, title: str, base_dir: Path) -> str:
    """Render blocks as one self-contained HTML page with MathML math.

    Parameters
    ----------
    blocks : list of Block
        The document.
    title : str
        Page title.
    base_dir : Path
        Directory that figure paths are relative to; figures are embedded as data URIs.

    Returns
    -------
    str
        HTML5; no external resource of any kind.

    Notes
    -----
    A short inline script records, after load, how many ``<math>`` elements have a non-zero
    size and how many images decoded, as ``data-`` attributes of ``<body>``; the browser
    test reads them. The page renders the same without it.
    """
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           f"<title>{html.escape(title)}</title>", f"<style>{_STYLE}</style>",
           f"<script>{_SELF_CHECK}</script>", "</head>", "<body>"]
    for b in blocks:
        if isinstance(b, Heading):
            anchor = f' id="{html.escape(b.anchor)}"' if b.anchor else ""
            out.append(f"<h{b.level}{anchor}>{_html_inline(b.text)}</h{b.level}>")
        elif isinstance(b, Paragraph):
            out.append(f"<p>{_html_inline(b.parts)}</p>")
        elif isinstance(b, Math):
            formula = _html_math(Math(b.expr, display=True, tag=b.tag), "div")
            out.append(formula if b.tag else f'<div class="equation">{formula}</div>')
        elif isinstance(b, Checks):
            out.append(_html_checks(b.checks))
        elif isinstance(b, Bullets):
            tag = "ol" if b.ordered else "ul"
            out.append(f"<{tag}>" + "".join(f"<li>{_html_inline(i)}</li>" for i in b.items)
                       + f"</{tag}>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{html.escape(h)}</th>" for h in b.header)
            rows = "".join("<tr>" + "".join(f"<td>{_html_inline(c)}</td>" for c in row)
                           + "</tr>" for row in b.rows)
            out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif isinstance(b, Figure):
            data = base64.b64encode((Path(base_dir) / b.path).read_bytes()).decode("ascii")
            out.append(f'<figure><img alt="{html.escape(b.caption)}" '
                       f'src="data:image/png;base64,{data}"><figcaption>'
                       f"{html.escape(b.caption)}</figcaption></figure>")
        elif isinstance(b, Code):
            out.append(f"<pre><code>{html.escape(b.text.rstrip())}</code></pre>")
        else:
            raise TypeError(f"unknown block {type(b).__name__}")
    out.extend(["</body>", "</html>"])
    return "\n".join(out) + "\n"


@dataclass(frozen=True)
class StageResult:
    """What one derivation stage hands to ``flnn-sym derive``.

    Parameters
    ----------
    name : str
        Stage name.
    blocks : tuple of Block
        The derivation document, as blocks of :mod:`flnn_sym.derivation.document` (rendered to
        Markdown and to HTML by ``flnn-sym derive``, and carried into the report).
    checks : tuple of Check
        The checks the stage performed, in document order.

    Notes
    -----
    Stages are pure: they return blocks and checks and write nothing themselves.
    """

    name: str
    blocks: tuple = ()
    checks: tuple[Check, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """bool : True when every check of the stage passed."""
        return all(c.passed for c in self.checks)

    @property
    def markdown(self) -> str:
        """str : The document as Markdown with LaTeX math."""
        return to_markdown(list(self.blocks))
