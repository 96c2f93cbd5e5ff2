"""Safe expressions of time, and the one crossing from SymPy to CasADi.

A scenario gives the desired trajectory q_d(t) and the disturbance τ_d(t) as text. That
text is parsed here with :mod:`ast` into a whitelisted tree (numbers, the names ``t`` and
``pi``/``e``, the operators ``+ - * / ** ^`` and a fixed list of functions) and built
directly into a SymPy expression. It is never handed to ``eval``, ``exec`` or
``sympify``.

:func:`to_casadi` turns a SymPy expression into a CasADi SX expression by walking its tree;
every symbolic stage uses it to cross from SymPy to CasADi once (STYLE 4).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping

import casadi as ca
import sympy as sp

__all__ = [
    "matrix_to_casadi",
    "ExpressionError",
    "ALLOWED_FUNCTIONS",
    "parse_time_expression",
    "to_casadi",
    "T",
]

T = sp.Symbol("t", real=True)
"""The time symbol of every parsed expression."""

ALLOWED_FUNCTIONS = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan,
    "asin": sp.asin, "acos": sp.acos, "atan": sp.atan,
    "sinh": sp.sinh, "cosh": sp.cosh, "tanh": sp.tanh,
    "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt,
}
_CONSTANTS = {"pi": sp.pi, "e": sp.E}
_MAX_LENGTH = 400
_MAX_NODES = 200
_MAX_NUMERATOR_BITS = 1023
"""|numerator| < 2**1023 keeps every number (and its float) inside double precision."""
_MAX_DENOMINATOR_BITS = 1100
"""Denominators may be larger: 1/q only underflows towards 0, it never overflows."""


class ExpressionError(ValueError):
    """Raised for text that is not a whitelisted expression of t.

    Notes
    -----
    A scenario turns it into a :class:`flnn_sym.scenario.ScenarioError` that names the
    field.
    """


def _build(node: ast.AST, count: list[int]) -> sp.Expr:
    expr = _build_node(node, count)
    # Bound every number SymPy creates, so that nested powers such as ((9**10)**10)**10...
    # cannot build integers of millions of digits, and no number overflows a double.
    for atom in expr.atoms(sp.Rational):
        if (abs(atom.p).bit_length() > _MAX_NUMERATOR_BITS
                or atom.q.bit_length() > _MAX_DENOMINATOR_BITS):
            raise ExpressionError("numbers must lie within the range of double precision")
    if not expr.free_symbols:
        value = complex(expr.evalf())
        if not (math.isfinite(value.real) and math.isfinite(value.imag)) or value.imag != 0:
            raise ExpressionError(f"the constant {expr} is not a finite real number")
    return expr


def _build_node(node: ast.AST, count: list[int]) -> sp.Expr:
    count[0] += 1
    if count[0] > _MAX_NODES:
        raise ExpressionError(f"more than {_MAX_NODES} terms")
    if isinstance(node, ast.Expression):
        return _build(node.body, count)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"only numbers are allowed as constants, got {node.value!r}")
        if isinstance(node.value, float) and not math.isfinite(node.value):
            raise ExpressionError("numbers must be finite")
        return sp.Rational(node.value) if isinstance(node.value, int) else \
            sp.nsimplify(node.value, rational=True)
    if isinstance(node, ast.Name):
        if node.id == "t":
            return T
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        raise ExpressionError(f"unknown name {node.id!r} (allowed: t, pi, e and functions "
                              f"{', '.join(sorted(ALLOWED_FUNCTIONS))})")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        operand = _build(node.operand, count)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp):
        left, right = _build(node.left, count), _build(node.right, count)
        if isinstance(node.op, ast.Add):
            return left + right
        if isinstance(node.op, ast.Sub):
            return left - right
        if isinstance(node.op, ast.Mult):
            return left * right
        if isinstance(node.op, ast.Div):
            if right == 0:
                raise ExpressionError("division by zero")
            return left / right
        if isinstance(node.op, ast.Pow):
            if right.free_symbols:
                raise ExpressionError("exponents must be constants")
            if abs(float(right)) > 10:
                raise ExpressionError("exponents must lie in [-10, 10]")
            power = left ** right
            if any(abs(float(p.exp)) > 10 for p in power.atoms(sp.Pow) if p.exp.is_number):
                raise ExpressionError("exponents must lie in [-10, 10] (after combining "
                                      "powers of powers)")
            return power
        raise ExpressionError(f"operator {type(node.op).__name__} is not allowed")
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in ALLOWED_FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.dump(node.func)[:40]
            raise ExpressionError(f"function {name!r} is not allowed (allowed: "
                                  f"{', '.join(sorted(ALLOWED_FUNCTIONS))})")
        if node.keywords or len(node.args) != 1:
            raise ExpressionError(f"{node.func.id}() takes exactly one positional argument")
        return ALLOWED_FUNCTIONS[node.func.id](_build(node.args[0], count))
    raise ExpressionError(f"{type(node).__name__} is not allowed in an expression")


def parse_time_expression(text: str) -> sp.Expr:
    """Parse a whitelisted expression of time into SymPy.

    Parameters
    ----------
    text : str
        For example ``"sin(pi*t)^2"`` or ``"2*cos(0.5*pi*t)"``. ``^`` means power.

    Returns
    -------
    sympy.Expr
        An expression whose only free symbol is :data:`T` (or none).

    Raises
    ------
    ExpressionError
        For anything outside the whitelist: attribute access, subscripts, lambdas,
        comprehensions, strings, unknown names or functions, keyword arguments, oversized
        input, or a result that is not finite at t = 0.

    Notes
    -----
    ``^`` is read as ``**``, with its precedence and right associativity: ``2*t^2`` is 2t²
    and ``2^3^2`` is 2⁹. The text is parsed by :func:`ast.parse` (which builds a syntax
    tree and runs nothing); the tree is then walked node by node, and only whitelisted
    nodes are turned into SymPy. Every number is kept inside double precision and every
    constant must be real and finite.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expected a string, got {type(text).__name__}")
    if len(text) > _MAX_LENGTH:
        raise ExpressionError(f"longer than {_MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        # ``^`` is power with the precedence of ``**`` (so 2*t^2 is 2t², not (2t)²); the
        # text has no strings (they are rejected), so a textual replacement is exact.
        tree = ast.parse(text.strip().replace("^", "**"), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"syntax error at column {exc.offset}") from None
    expr = _build(tree, [0])
    value = complex(expr.subs(T, 0).evalf())
    if not (math.isfinite(value.real) and abs(value.imag) < 1e-300 + 0.0):
        raise ExpressionError("expression is not finite and real at t = 0")
    return expr


_CASADI_FUNCS = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.asin: ca.asin, sp.acos: ca.acos,
    sp.atan: ca.atan, sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh, sp.exp: ca.exp,
    sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
}


def to_casadi(expr: sp.Expr, symbols: Mapping[sp.Symbol, ca.SX]) -> ca.SX:
    """Translate a SymPy expression into CasADi SX by walking its tree.

    Parameters
    ----------
    expr : sympy.Expr
        A scalar expression built from numbers, the symbols in ``symbols``, ``+ * **`` and
        the functions sin, cos, tan, their inverses, sinh, cosh, tanh, exp, log, Abs, sign.
    symbols : mapping of sympy.Symbol to casadi.SX
        Where each free symbol goes.

    Returns
    -------
    casadi.SX
        A 1×1 SX expression.

    Raises
    ------
    ValueError
        For a symbol missing from ``symbols`` or a node it does not know.

    Notes
    -----
    Integer powers become ``casadi.constpow`` so that CasADi's code generator emits
    multiplications rather than ``pow`` calls; ``sqrt`` arrives from SymPy as a power 1/2.
    """
    if expr.is_Symbol:
        if expr not in symbols:
            raise ValueError(f"symbol {expr} has no CasADi counterpart")
        return symbols[expr]
    if expr.is_Number or expr in (sp.pi, sp.E):
        return ca.SX(float(expr))
    if expr.is_Add:
        out = ca.SX(0)
        for arg in expr.args:
            out = out + to_casadi(arg, symbols)
        return out
    if expr.is_Mul:
        out = ca.SX(1)
        for arg in expr.args:
            out = out * to_casadi(arg, symbols)
        return out
    if expr.is_Pow:
        base, exponent = expr.args
        b = to_casadi(base, symbols)
        if exponent == sp.Rational(1, 2):
            return ca.sqrt(b)
        if exponent == -1:
            return 1 / b
        if exponent.is_Integer:
            value = int(exponent)
            return ca.constpow(b, value) if value > 0 else 1 / ca.constpow(b, -value)
        return b ** to_casadi(exponent, symbols)
    if isinstance(expr, sp.Function) and expr.func in _CASADI_FUNCS:
        (arg,) = expr.args
        return _CASADI_FUNCS[expr.func](to_casadi(arg, symbols))
    raise ValueError(f"cannot translate {type(expr).__name__} ({expr}) to CasADi")


def matrix_to_casadi(mat: sp.MatrixBase, symbols: Mapping[sp.Symbol, ca.SX]) -> ca.SX:
    """Translate a SymPy matrix into a CasADi SX matrix, entry by entry (:func:`to_casadi`).

    Parameters
    ----------
    mat : sympy.Matrix
        The matrix.
    symbols : mapping of sympy.Symbol to casadi.SX
        Where each free symbol goes.

    Returns
    -------
    casadi.SX
        Of the same shape.

    Notes
    -----
    The robot sources derived in SymPy (:mod:`flnn_sym.model.paper`,
    :mod:`flnn_sym.model.planar`) cross to CasADi through it.
    """
    rows, cols = mat.shape
    out = ca.SX(rows, cols)
    for i in range(rows):
        for j in range(cols):
            out[i, j] = to_casadi(sp.sympify(mat[i, j]), symbols)
    return out
