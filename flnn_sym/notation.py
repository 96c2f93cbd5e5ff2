"""Display forms of the constants of the bounds: ‖W‖, λ_min(P), λ_max(F⁻¹).

The Lyapunov stage computes with plain positive symbols (``lambda_maxP``, ``W_norm``); for
the documents :func:`display` swaps them for :class:`Norm`, :class:`EigMin` and
:class:`EigMax`, which SymPy's LaTeX printer and the report's MathML printer both know.
"""

from __future__ import annotations

import sympy as sp

__all__ = ["Norm", "EigMin", "EigMax", "display"]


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
        From :func:`flnn_sym.lyapunov.theorem1_constants` or ``theorem2_constants``; must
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
