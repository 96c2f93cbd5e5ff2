"""A small document model rendered twice: Markdown with LaTeX, and self-contained HTML with MathML.

The report is built as a list of blocks (:class:`Heading`, :class:`Paragraph`,
:class:`Table`, :class:`Bullets`, :class:`Figure`, :class:`Code`) whose text may hold
:class:`Math` items, each a SymPy expression. :func:`to_markdown` prints the math with
SymPy's LaTeX printer; :func:`to_html` prints it with SymPy's MathML presentation printer
(extended for accents such as V̇, Ŵ, W̃), so the HTML renders its math with no network and no
JavaScript library. Figures are embedded in the HTML as data URIs.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.mathml import MathMLPresentationPrinter

from .notation import EigMax, EigMin, Norm  # noqa: F401 - printed by _Printer

__all__ = [
    "Math",
    "Heading",
    "Paragraph",
    "Bullets",
    "Table",
    "Figure",
    "Code",
    "Block",
    "to_markdown",
    "to_html",
    "mathml",
]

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


def mathml(expr: sp.Basic, *, display: bool = False) -> str:
    """MathML of a SymPy expression, wrapped in a ``<math>`` element.

    Parameters
    ----------
    expr : sympy.Basic
        The expression (relations such as ``sp.Le`` print as ≤).
    display : bool
        Block (True) or inline (False).

    Returns
    -------
    str
        ``<math xmlns=... display=...>...</math>``.

    Notes
    -----
    Uses SymPy's presentation printer with accents added (:class:`_Printer`).
    """
    printer = _Printer({"order": "none"})
    body = printer.doprint(expr)
    mode = "block" if display else "inline"
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML" display="{mode}">{body}</math>'


@dataclass(frozen=True)
class Math:
    """A formula in running text or on its own line.

    Parameters
    ----------
    expr : sympy.Basic
        The formula.
    display : bool
        On its own line.

    Notes
    -----
    Printed by SymPy: LaTeX in Markdown, MathML in HTML.
    """

    expr: sp.Basic
    display: bool = False


Inline = tuple  # tuple of str | Math


@dataclass(frozen=True)
class Heading:
    """A section heading.

    Parameters
    ----------
    level : int
        1 to 4.
    text : str
        The title.
    anchor : str
        HTML id.

    Notes
    -----
    ``anchor`` becomes the HTML ``id``.
    """

    level: int
    text: str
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
    """A bulleted list.

    Parameters
    ----------
    items : tuple of tuple of (str or Math)
        One inline sequence per item.

    Notes
    -----
    Rendered as ``- `` lines and as ``<ul>``.
    """

    items: tuple[Inline, ...]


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


Block = Heading | Paragraph | Bullets | Table | Figure | Code


def _as_parts(cell) -> tuple:
    if isinstance(cell, (str, Math)):
        return (cell,)
    return tuple(cell)


def _md_inline(parts) -> str:
    out = []
    for part in _as_parts(parts):
        if isinstance(part, Math):
            latex = sp.latex(part.expr)
            out.append(f"\n\n$$ {latex} $$\n\n" if part.display else f"${latex}$")
        else:
            out.append(part)
    return "".join(out)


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
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Paragraph):
            out.append(_md_inline(b.parts).strip())
        elif isinstance(b, Bullets):
            out.append("\n".join("- " + _md_inline(item).strip() for item in b.items))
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


def _html_inline(parts) -> str:
    out = []
    for part in _as_parts(parts):
        if isinstance(part, Math):
            out.append(mathml(part.expr, display=part.display))
        else:
            text = html.escape(part)
            # **bold** and `code`, the two inline marks the report uses
            pieces = text.split("**")
            text = "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(pieces))
            pieces = text.split("`")
            text = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(pieces))
            out.append(text)
    return "".join(out)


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
math[display="block"] { margin: 0.6rem 0; }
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
            out.append(f"<h{b.level}{anchor}>{html.escape(b.text)}</h{b.level}>")
        elif isinstance(b, Paragraph):
            out.append(f"<p>{_html_inline(b.parts)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_html_inline(i)}</li>" for i in b.items)
                       + "</ul>")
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
