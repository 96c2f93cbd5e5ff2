"""Display forms of the constants of the bounds: ‖W‖, λ_min(P), λ_max(F⁻¹).

The Lyapunov stage computes with plain positive symbols (``lambda_maxP``, ``W_norm``); for
the documents :func:`display` swaps them for :class:`Norm`, :class:`EigMin` and
:class:`EigMax`, which SymPy's LaTeX printer and the report's MathML printer both know.
"""

from __future__ import annotations

import html
import re

import sympy as sp

__all__ = ["Norm", "EigMin", "EigMax", "display", "latex_to_mathml"]


class Norm(sp.Function):
    """‖a‖ for display: LaTeX ``\\lVert a \\rVert``, MathML with ‖ fences.

    Parameters
    ----------
    a : sympy.Basic
        What the norm is of.

    Notes
    -----
    For printing only: it has no numeric meaning in SymPy.
    """

    nargs = 1
    is_positive = True

    def _latex(self, printer, exp=None):
        tex = rf"\lVert {printer._print(self.args[0])} \rVert"
        return tex if exp is None else rf"{tex}^{{{exp}}}"


class EigMin(sp.Function):
    """λ_min(A) for display.

    Parameters
    ----------
    a : sympy.Basic
        The matrix.

    Notes
    -----
    For printing only.
    """

    nargs = 1
    is_positive = True

    def _latex(self, printer, exp=None):
        tex = rf"\lambda_{{\min}}\left({printer._print(self.args[0])}\right)"
        return tex if exp is None else rf"{tex}^{{{exp}}}"


class EigMax(EigMin):
    """λ_max(A) for display.

    Parameters
    ----------
    a : sympy.Basic
        The matrix.

    Notes
    -----
    For printing only.
    """

    def _latex(self, printer, exp=None):
        tex = rf"\lambda_{{\max}}\left({printer._print(self.args[0])}\right)"
        return tex if exp is None else rf"{tex}^{{{exp}}}"


def display(constants: dict) -> dict:
    """Replace the plain symbols of the bound formulas by their display forms.

    Parameters
    ----------
    constants : dict
        From :func:`flnn_sym.derivation.lyapunov.theorem1_constants` or ``theorem2_constants``; must
        hold ``symbols`` (name → Symbol).

    Returns
    -------
    dict
        The same keys, every SymPy value rewritten (``symbols`` unchanged).

    Notes
    -----
    For printing only; evaluate the original expressions.
    """
    c = constants["symbols"]
    P, Q = sp.symbols("P Q")
    F, G = sp.MatrixSymbol("F", 1, 1).inv(), sp.MatrixSymbol("Gamma", 1, 1).inv()
    shown = {c["lambda_minQ"]: EigMin(Q), c["lambda_maxP"]: EigMax(P),
             c["lambda_minP"]: EigMin(P), c["lambda_maxFinv"]: EigMax(F),
             c["lambda_minFinv"]: EigMin(F), c["lambda_maxGammainv"]: EigMax(G),
             c["lambda_minGammainv"]: EigMin(G), c["W_norm"]: Norm(sp.Symbol("W")),
             c["Delta_norm"]: Norm(sp.Symbol("Delta")), c["PB"]: Norm(sp.Symbol("PB")),
             c["kappa_1"]: sp.Symbol("kappa_1"), c["kappa_2"]: sp.Symbol("kappa_2")}
    return {k: (v.xreplace(shown) if isinstance(v, sp.Basic) else v)
            for k, v in constants.items()}


# --------------------------------------------------------------------------- LaTeX → MathML
_GREEK = ("alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi pi rho "
          "sigma tau upsilon phi chi psi omega").split()
_MI = dict(zip(_GREEK, "αβγδεζηθικλμνξπρστυφχψω", strict=True))
_MI.update({"varepsilon": "\u03b5", "varphi": "\u03c6",
            "vartheta": "\u03d1", "ell": "\u2113", "infty": "\u221e", "top": "\u22a4",
            "imath": "\u0131"})
_UPPER_GREEK = {"Gamma": "\u0393", "Delta": "\u0394", "Theta": "\u0398", "Lambda": "\u039b",
                "Xi": "\u039e", "Pi": "\u03a0", "Sigma": "\u03a3", "Upsilon": "\u03a5",
                "Phi": "\u03a6", "Psi": "\u03a8", "Omega": "\u03a9"}
_MO = {"le": "\u2264", "leq": "\u2264", "ge": "\u2265", "geq": "\u2265", "ne": "\u2260",
       "neq": "\u2260", "approx": "\u2248", "sim": "\u223c", "equiv": "\u2261", "pm": "\u00b1",
       "mp": "\u2213", "times": "\u00d7", "cdot": "\u22c5", "otimes": "\u2297", "in": "\u2208",
       "notin": "\u2209", "subset": "\u2282", "subseteq": "\u2286", "succ": "\u227b",
       "succeq": "\u2ab0", "prec": "\u227a", "preceq": "\u2aaf", "to": "\u2192",
       "rightarrow": "\u2192", "Rightarrow": "\u21d2", "Longrightarrow": "\u27f9",
       "Leftrightarrow": "\u21d4", "iff": "\u27fa", "mapsto": "\u21a6", "sum": "\u2211",
       "prod": "\u220f", "int": "\u222b", "partial": "\u2202", "nabla": "\u2207",
       "lVert": "\u2016", "rVert": "\u2016", "Vert": "\u2016", "|": "\u2016", "lvert": "|",
       "rvert": "|", "langle": "\u27e8", "rangle": "\u27e9", "ldots": "\u2026",
       "dots": "\u2026", "cdots": "\u22ef", "setminus": "\u2216", "forall": "\u2200",
       "exists": "\u2203", "circ": "\u2218", "ll": "\u226a", "gg": "\u226b", "{": "{",
       "}": "}", "cup": "\u222a", "cap": "\u2229", "wedge": "\u2227", "vee": "\u2228"}
_FUNCTIONS = {name: name for name in
              "min max det sin cos tan exp log ln sup inf lim arg dim ker deg".split()}
_FUNCTIONS.update({"limsup": "lim\u2006sup", "liminf": "lim\u2006inf"})
_SPACES = {",": "0.1667em", ":": "0.2222em", ";": "0.2778em", " ": "0.3333em",
           "quad": "1em", "qquad": "2em"}
_ACCENT_MARKS = {"dot": "\u02d9", "ddot": "\u00a8", "hat": "^", "widehat": "^", "tilde": "~",
                 "widetilde": "~", "bar": "\u00af", "overline": "\u00af", "vec": "\u2192"}
_SIZES = {"big", "Big", "bigg", "Bigg", "bigl", "bigr", "Bigl", "Bigr", "biggl", "biggr",
          "left", "right"}
_DOUBLE_STRUCK = {"R": "\u211d", "N": "\u2115", "Z": "\u2124", "Q": "\u211a", "C": "\u2102"}
_FENCES = {"bmatrix": ("[", "]"), "pmatrix": ("(", ")"), "vmatrix": ("|", "|"),
           "matrix": ("", "")}
_TOKEN = re.compile(r"\\([A-Za-z]+|.)|([0-9])|([A-Za-z])|(\s+)|(.)", re.DOTALL)


def _tokens(latex: str) -> list[tuple[str, str]]:
    out = []
    for match in _TOKEN.finditer(latex):
        command, digit, letter, space, other = match.groups()
        if command is not None:
            out.append(("cmd", command))
        elif digit is not None:
            out.append(("digit", digit))
        elif letter is not None:
            out.append(("letter", letter))
        elif space is None:
            out.append(("char", other))
    return out


def _element(tag: str, text: str, **attrs: str) -> str:
    attributes = "".join(f' {k}="{v}"' for k, v in attrs.items())
    return f"<{tag}{attributes}>{html.escape(text, quote=False)}</{tag}>"


class _LatexParser:
    """Recursive descent over the LaTeX subset of the derivation documents."""

    def __init__(self, latex: str) -> None:
        self.latex = latex
        self.tokens = _tokens(latex)
        self.pos = 0

    def error(self, message: str) -> ValueError:
        return ValueError(f"LaTeX {self.latex!r}: {message}")

    def peek(self) -> tuple[str, str] | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self) -> tuple[str, str]:
        token = self.peek()
        if token is None:
            raise self.error("unexpected end")
        self.pos += 1
        return token

    def expect(self, kind: str, value: str) -> None:
        token = self.take()
        if token != (kind, value):
            raise self.error(f"expected {value!r}, got {token[1]!r}")

    def sequence(self, stop: tuple = (("char", "}"),)) -> str:
        """Items up to (not including) a stop token or the end, as one <mrow>."""
        items = []
        while (token := self.peek()) is not None and token not in stop:
            if token in (("char", "}"), ("char", "&"), ("cmd", "\\"), ("cmd", "end")):
                break
            if token == ("cmd", "rm"):
                self.take()
                letters = ""
                while (nxt := self.peek()) is not None and nxt[0] == "letter":
                    letters += self.take()[1]
                items.append(_element("mi", letters) if letters else "")
                continue
            items.append(self.scripted())
        return "<mrow>" + "".join(items) + "</mrow>"

    def scripted(self) -> str:
        base = self.atom()
        sub = sup = None
        while (token := self.peek()) in (("char", "_"), ("char", "^")):
            self.take()
            if token[1] == "_":
                if sub is not None:
                    raise self.error("double subscript")
                sub = self.argument()
            else:
                if sup is not None:
                    raise self.error("double superscript")
                sup = self.argument()
        if sub is not None and sup is not None:
            return f"<msubsup>{base}{sub}{sup}</msubsup>"
        if sub is not None:
            return f"<msub>{base}{sub}</msub>"
        if sup is not None:
            return f"<msup>{base}{sup}</msup>"
        return base

    def argument(self) -> str:
        """One token or one braced group (the argument of a command or a script)."""
        token = self.peek()
        if token == ("char", "{"):
            self.take()
            inner = self.sequence()
            self.expect("char", "}")
            return inner
        if token is not None and token[0] == "digit":
            return _element("mn", self.take()[1])
        return self.atom()

    def group_text(self) -> str:
        """The plain text of a braced group (``\\operatorname{tr}``, ``\\text{...}``)."""
        token = self.take()
        if token[0] in ("letter", "digit", "char") and token[1] != "{":
            return token[1]
        if token != ("char", "{"):
            raise self.error(f"expected a group, got {token[1]!r}")
        text = ""
        while (token := self.take()) != ("char", "}"):
            text += token[1] if token[0] != "cmd" else "\\" + token[1]
        return text

    def atom(self) -> str:
        kind, value = self.take()
        if kind == "letter":
            return _element("mi", value)
        if kind == "digit":
            number = value
            while (token := self.peek()) is not None and (
                    token[0] == "digit" or (token == ("char", ".") and
                                            self.pos + 1 < len(self.tokens) and
                                            self.tokens[self.pos + 1][0] == "digit")):
                number += self.take()[1]
            return _element("mn", number)
        if kind == "char":
            if value == "{":
                inner = self.sequence()
                self.expect("char", "}")
                return inner
            if value in "}^_&":
                raise self.error(f"unexpected {value!r}")
            text = {"-": "\u2212", "'": "\u2032", "*": "\u2217"}.get(value, value)
            if value in "()[]|":
                # as in LaTeX, a bare delimiter keeps its size; \left, \big... stretch
                return _element("mo", text, stretchy="false")
            return _element("mo", text)
        return self.command(value)

    def command(self, name: str) -> str:
        if name in _MI:
            return _element("mi", _MI[name])
        if name in _UPPER_GREEK:
            return _element("mi", _UPPER_GREEK[name], mathvariant="normal")
        if name in ("lVert", "rVert", "Vert", "|", "lvert", "rvert", "langle", "rangle"):
            return _element("mo", _MO[name], stretchy="false")
        if name in _MO:
            return _element("mo", _MO[name])
        if name in _FUNCTIONS:
            return _element("mi", _FUNCTIONS[name])
        if name in _SPACES:
            return f'<mspace width="{_SPACES[name]}"/>'
        if name == "!":
            return ""
        if name in _SIZES:
            token = self.take()
            if token == ("char", "."):
                return ""
            value = _MO.get(token[1], token[1]) if token[0] == "cmd" else token[1]
            if token[0] == "cmd" and token[1] not in _MO:
                raise self.error(f"unsupported delimiter \\{token[1]}")
            return _element("mo", value)
        if name in _ACCENT_MARKS:
            inner = self.argument()
            return (f'<mover accent="true">{inner}'
                    f"{_element('mo', _ACCENT_MARKS[name])}</mover>")
        if name in ("frac", "tfrac", "dfrac"):
            numerator, denominator = self.argument(), self.argument()
            return f"<mfrac>{numerator}{denominator}</mfrac>"
        if name == "sqrt":
            if self.peek() == ("char", "["):
                self.take()
                index = self.sequence(stop=(("char", "]"),))
                self.expect("char", "]")
                return f"<mroot>{self.argument()}{index}</mroot>"
            return f"<msqrt>{self.argument()}</msqrt>"
        if name in ("operatorname", "mathrm"):
            return _element("mi", self.group_text())
        if name == "text":
            return _element("mtext", self.group_text())
        if name == "mathbb":
            letter = self.group_text()
            if letter not in _DOUBLE_STRUCK:
                raise self.error(f"unsupported \\mathbb{{{letter}}}")
            return _element("mi", _DOUBLE_STRUCK[letter])
        if name == "begin":
            return self.environment(self.group_text())
        raise self.error(f"unsupported command \\{name}")

    def environment(self, name: str) -> str:
        if name not in _FENCES:
            raise self.error(f"unsupported environment {name}")
        rows, cells = [], []
        while True:
            cells.append(f"<mtd>{self.sequence()}</mtd>")
            token = self.take()
            if token == ("char", "&"):
                continue
            rows.append("<mtr>" + "".join(cells) + "</mtr>")
            cells = []
            if token == ("cmd", "\\"):
                continue
            if token == ("cmd", "end"):
                if self.group_text() != name:
                    raise self.error(f"\\begin{{{name}}} closed by another environment")
                break
            raise self.error(f"unexpected {token[1]!r} in {name}")
        left, right = _FENCES[name]
        opening = _element("mo", left) if left else ""
        closing = _element("mo", right) if right else ""
        return f"<mrow>{opening}<mtable>{''.join(rows)}</mtable>{closing}</mrow>"


def latex_to_mathml(latex: str) -> str:
    """Presentation MathML of a formula in the LaTeX subset the derivation documents use.

    Parameters
    ----------
    latex : str
        The formula, without ``$`` delimiters: letters, digits, operators, ``^`` and ``_``,
        braces, Greek letters, ``\\frac``/``\\tfrac``, ``\\sqrt``, the accents ``\\dot``,
        ``\\ddot``, ``\\hat``, ``\\tilde``, ``\\bar``, ``\\lVert``/``\\rVert``,
        ``\\operatorname``, ``\\mathbb``, ``\\rm``, sizes and spacing, and the ``bmatrix``,
        ``pmatrix`` and ``matrix`` environments.

    Returns
    -------
    str
        One ``<mrow>`` element (no ``<math>`` wrapper), well-formed XML.

    Raises
    ------
    ValueError
        On any command or construct outside the subset, so that a typo in the prose fails
        the build instead of printing garbage.

    Notes
    -----
    Formulas that are SymPy expressions are printed by SymPy's MathML printer instead
    (:func:`flnn_sym.derivation.document.mathml`); this covers the hand-written prose.
    """
    parser = _LatexParser(latex)
    out = parser.sequence(stop=())
    if parser.peek() is not None:
        raise parser.error(f"unexpected {parser.peek()[1]!r}")
    return out
