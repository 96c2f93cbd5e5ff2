"""Machine checks: the record every stage produces, and the provers behind it.

Every identity and inequality that flnn_sym states is produced as a :class:`Check`, so that
``flnn-sym derive`` can list them in ``checks.json`` and fail when one does not hold.
``kind`` is ``identity``, ``inequality`` or ``bound``; ``method`` is ``symbolic``,
``interval`` or ``sampled``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.rings import PolyRing

__all__ = [
    "Check",
    "KINDS",
    "METHODS",
    "prove_zero",
    "prove_zero_exact",
    "is_manifestly_nonnegative",
    "is_manifestly_positive",
    "Inequality",
    "check_inequality",
    "check_identity",
    "ROUNDING_LEVEL",
    "format_residual",
    "format_margin",
    "check_sampled_zero",
]

KINDS = ("identity", "inequality", "bound")
METHODS = ("symbolic", "interval", "sampled")


@dataclass(frozen=True)
class Check:
    """One machine-checked statement.

    Parameters
    ----------
    id : str
        Stable identifier, ``<stage>.<name>``.
    equation : str
        The paper's equation number(s) the statement belongs to, e.g. ``"(5)"``.
    kind : str
        ``identity``, ``inequality`` or ``bound``.
    method : str
        ``symbolic`` (simplified to exactly zero), ``interval`` (rigorous interval
        arithmetic) or ``sampled`` (evaluated at seeded random points).
    passed : bool
        Whether the statement holds.
    detail : str
        One line a reader can check: the residual, the bound and its tightness, the sample size.

    Notes
    -----
    A sampled check is never reported as proven: its ``method`` says ``sampled``.
    """

    id: str
    equation: str
    kind: str
    method: str
    passed: bool
    detail: str

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"check {self.id}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.method not in METHODS:
            raise ValueError(
                f"check {self.id}: method must be one of {METHODS}, got {self.method!r}"
            )

    def as_dict(self) -> dict:
        """Return the check as the JSON object of ``checks.json``.

        Returns
        -------
        dict
            Keys ``id, equation, kind, method, passed, detail``.

        Notes
        -----
        Key order is fixed so that ``checks.json`` is byte-for-byte deterministic.
        """
        return {
            "id": self.id,
            "equation": self.equation,
            "kind": self.kind,
            "method": self.method,
            "passed": bool(self.passed),
            "detail": self.detail,
        }


def prove_zero(expr: sp.Expr | sp.MatrixBase) -> bool:
    """Decide whether ``expr`` simplifies to exactly zero.

    Parameters
    ----------
    expr : sympy expression or Matrix
        The difference of the two sides of an identity.

    Returns
    -------
    bool
        True only when every entry simplifies to the integer 0.

    Notes
    -----
    Entries are first expanded (with trigonometric expansion, so that ``cos(q1 + q2)`` and
    ``cos q1 cos q2 - sin q1 sin q2`` meet) and only the entries that survive are passed to
    ``sympy.simplify``. A False answer means "not proven", never "proven false"; the numeric
    tests in the test suite show that wrong inputs do give False.
    """
    entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    for entry in entries:
        entry = sp.sympify(entry)
        if entry == 0:
            continue
        reduced = sp.expand(sp.expand_trig(sp.expand(entry)))
        if reduced == 0:
            continue
        if sp.simplify(reduced) != 0:
            return False
    return True


# --------------------------------------------------------------------------- exact zero test
def _atomize(expr: sp.Expr, atoms: dict) -> sp.Expr:
    """Replace every non-rational sub-expression (a root, a function) by a fresh symbol."""
    if expr.is_Atom:
        return expr
    if (expr.is_Pow and not expr.exp.is_Integer) or isinstance(expr, sp.Function):
        if expr not in atoms:
            atoms[expr] = sp.Dummy(f"atom{len(atoms)}")
        return atoms[expr]
    return expr.func(*[_atomize(a, atoms) for a in expr.args])


def _zero_in_field(expr: sp.Expr) -> bool:
    atoms: dict = {}
    numerator = sp.numer(sp.together(_atomize(expr, atoms)))
    generators = sorted(numerator.free_symbols, key=sp.default_sort_key)
    if not generators:
        return numerator == 0
    try:
        return PolyRing(generators, QQ).from_expr(numerator) == 0
    except (ValueError, TypeError, NotImplementedError, sp.PolynomialError,
            sp.polys.polyerrors.CoercionFailed):
        return False


def prove_zero_exact(expr: sp.Expr | sp.MatrixBase) -> bool:
    """Decide whether ``expr`` is identically zero, exactly.

    Parameters
    ----------
    expr : sympy expression or Matrix
        The difference of the two sides of an identity; rational numbers only (no floats).

    Returns
    -------
    bool
        True only when every entry is proved to be zero.

    Notes
    -----
    Three attempts, cheapest first. (i) Every root and function application is replaced by a
    fresh symbol, the entry is put over one denominator and its numerator is converted into
    the polynomial ring Q[generators], where zero is decided exactly; sound because an
    identity that holds for independent symbols holds for every value of them.
    (ii) ``together``, then the numerator is expanded (this sees √a·√a = a).
    (iii) :func:`prove_zero`. A False answer means "not proved", never "proved false"; the
    test suite shows that wrong inputs give False.
    """
    entries = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    for entry in entries:
        entry = sp.sympify(entry)
        if entry == 0 or _zero_in_field(entry):
            continue
        if sp.expand(sp.numer(sp.together(entry))) == 0:
            continue
        if not prove_zero(entry):
            return False
    return True


def _sign(expr: sp.Expr, strict: bool) -> bool:
    """Structural sign test: True when ``expr`` is built so that it is >= 0 (> 0 if strict)."""
    if expr.is_Number:
        return bool(expr > 0) if strict else bool(expr >= 0)
    if expr.is_Symbol:
        return bool(expr.is_positive) if strict else bool(expr.is_nonnegative)
    if expr.is_Add:
        if not all(_sign(a, False) for a in expr.args):
            return False
        return any(_sign(a, True) for a in expr.args) if strict else True
    if expr.is_Mul:
        return all(_sign(a, strict) for a in expr.args)
    if expr.is_Pow:
        base, exponent = expr.args
        if exponent.is_Integer and int(exponent) % 2 == 0 and int(exponent) > 0 \
                and base.is_extended_real:
            return _sign(base, True) if strict else True
        if exponent.is_Rational and exponent > 0:
            return _sign(base, strict)
        if exponent.is_Rational and exponent < 0:
            return _sign(base, True)
        return False
    if isinstance(expr, sp.exp):
        return bool(expr.args[0].is_extended_real)
    if isinstance(expr, sp.Abs):
        return not strict
    return False


def is_manifestly_nonnegative(expr: sp.Expr) -> bool:
    """Whether ``expr`` is non-negative by its construction alone.

    Parameters
    ----------
    expr : sympy expression
        Built from real symbols.

    Returns
    -------
    bool
        True when ``expr`` is a sum of products of non-negative factors: numbers >= 0,
        symbols declared non-negative or positive, even powers of real expressions, positive
        rational powers (roots included) of non-negative expressions, negative powers of
        positive expressions, ``exp`` and ``Abs``.

    Notes
    -----
    A purely syntactic test, so it is sound but incomplete: False means "not recognised".
    It is what makes an SOS or product certificate a proof.
    """
    return _sign(sp.sympify(expr), False)


def is_manifestly_positive(expr: sp.Expr) -> bool:
    """Whether ``expr`` is strictly positive by its construction alone.

    Parameters
    ----------
    expr : sympy expression
        Built from real symbols.

    Returns
    -------
    bool
        True for positive numbers and symbols, products of positive factors, sums of
        non-negative terms of which one is positive, and powers of positive bases.

    Notes
    -----
    The strict companion of :func:`is_manifestly_nonnegative`; an even power of a real
    expression counts as positive only when its base does.
    """
    return _sign(sp.sympify(expr), True)


@dataclass(frozen=True)
class Inequality:
    """A claimed inequality lhs <= rhs (lhs < rhs if strict) with its certificate.

    Parameters
    ----------
    id : str
        Check identifier.
    equation : str
        Paper equation number(s).
    lhs, rhs : sympy expression
        The two sides.
    certificate : sympy expression
        A manifestly non-negative (positive if strict) expression with
        ``multiplier · (rhs − lhs) = certificate`` once the placeholders are replaced.
    statement : str
        Human-readable statement.
    multiplier : sympy expression
        Manifestly non-negative; 1 unless the certificate needs one (Cauchy–Schwarz).
    hypotheses : tuple of (sympy.Symbol, sympy expression, str)
        Placeholders: a symbol declared non-negative (or positive) that stands for the
        expression, and the reason that expression has that sign.
    degenerate : str
        Why rhs − lhs >= 0 also where the multiplier vanishes (empty when it cannot).
    strict : bool
        Prove a strict inequality.

    Notes
    -----
    Where the multiplier is positive, ``multiplier · slack = certificate >= 0`` gives
    slack >= 0; where it vanishes, ``degenerate`` says why the slack is still >= 0.
    """

    id: str
    equation: str
    lhs: sp.Expr
    rhs: sp.Expr
    certificate: sp.Expr
    statement: str
    multiplier: sp.Expr = sp.S.One
    hypotheses: tuple[tuple[sp.Symbol, sp.Expr, str], ...] = field(default_factory=tuple)
    degenerate: str = ""
    strict: bool = False


def check_inequality(claim: Inequality) -> Check:
    """Prove an :class:`Inequality` from its certificate.

    Parameters
    ----------
    claim : Inequality
        The claim and its certificate.

    Returns
    -------
    Check
        ``kind="inequality"``, ``method="symbolic"``; passes when the certificate is
        manifestly non-negative (positive if strict), the multiplier is manifestly
        non-negative (positive if there is no ``degenerate`` reason), and
        ``multiplier · (rhs − lhs) − certificate`` is exactly zero after the placeholders are
        replaced by what they stand for.

    Notes
    -----
    The placeholders carry the hypotheses of the step (for example c₀ − ‖I − M⁻¹‖_F >= 0,
    eq. (11)); they are listed in the detail. The identity is decided by
    :func:`prove_zero_exact`.
    """
    sign = is_manifestly_positive if claim.strict else is_manifestly_nonnegative
    certificate_ok = sign(claim.certificate)
    if claim.multiplier == 1:
        multiplier_ok = True
    elif claim.degenerate:
        multiplier_ok = is_manifestly_nonnegative(claim.multiplier)
    else:
        multiplier_ok = is_manifestly_positive(claim.multiplier)
    substitution = {symbol: expr for symbol, expr, _ in claim.hypotheses}
    residual = (claim.multiplier * (claim.rhs - claim.lhs)).xreplace(substitution) \
        - claim.certificate.xreplace(substitution)
    identity_ok = prove_zero_exact(residual)
    ok = certificate_ok and multiplier_ok and identity_ok
    hyp = "; ".join(reason for _, _, reason in claim.hypotheses)
    form = "slack" if claim.multiplier == 1 else "multiplier · slack"
    if ok:
        detail = (f"{claim.statement}: {form} = certificate, manifestly "
                  f"{'positive' if claim.strict else 'non-negative'}")
    else:
        reasons = []
        if not identity_ok:
            reasons.append(f"{form} − certificate does not simplify to 0")
        if not certificate_ok:
            reasons.append("certificate not manifestly "
                           f"{'positive' if claim.strict else 'non-negative'}")
        if not multiplier_ok:
            reasons.append("multiplier not manifestly non-negative")
        detail = f"{claim.statement}: " + ", ".join(reasons)
    if hyp:
        detail += f" (hypotheses: {hyp})"
    if claim.degenerate and ok:
        detail += f"; where the multiplier is 0: {claim.degenerate}"
    return Check(claim.id, claim.equation, "inequality", "symbolic", ok, detail)


ROUNDING_LEVEL = 1e-13
"""Residuals below this are floating-point round-off (a few hundred ulps of O(1) terms) and
are printed as the bound ``< 1e-13``, never as digits: their digits change with the machine,
the BLAS and the compiler (4.4e-15 on one x86-64 machine, 5e-15 on another), and the printed
bound does not. It sits ten times or more above every round-off residual the documents
quote, so round-off differences between machines cannot move a value across it."""


def format_residual(value: float) -> str:
    """Format a small non-negative residual as a bound that reproduces on every machine.

    Parameters
    ----------
    value : float
        A residual or relative error.

    Returns
    -------
    str
        ``"0"``; ``"< 1e-13"`` below :data:`ROUNDING_LEVEL`; from there to 1e-3 the next
        power of ten above it (``"< 1e-9"``); the value itself (3 digits) from 1e-3 up and
        for a negative value (which is no residual, and is shown as it is).

    Notes
    -----
    The generated documents are byte-identical across platforms only if no digit of
    round-off reaches them: a round-off residual is written as ``< 1e-13``, one that is
    larger (a truncation error, a tolerance-limited solve) rounded up to a power of ten.
    """
    if value == 0:
        return "0"
    if not math.isfinite(value):
        return str(value)
    if value >= 1e-3 or value < 0:
        return f"{value:.3g}"
    if value < ROUNDING_LEVEL:
        return f"< {ROUNDING_LEVEL:.0e}"
    return f"< 1e{math.floor(math.log10(value)) + 1}"


def format_margin(value: float) -> str:
    """Format a relative margin (rhs − lhs)/scale of a sampled inequality.

    Parameters
    ----------
    value : float
        The margin; positive where the inequality holds with room to spare.

    Returns
    -------
    str
        ``"0"`` for an exact 0, ``"0 (to round-off, |margin| < 1e-13)"`` below
        :data:`ROUNDING_LEVEL` in magnitude (an inequality that holds with equality, up to
        round-off), else 3 significant digits.

    Notes
    -----
    As :func:`format_residual`: round-off digits never reach a document.
    """
    if value == 0:
        return "0"
    if math.isfinite(value) and abs(value) < ROUNDING_LEVEL:
        return f"0 (to round-off, |margin| < {ROUNDING_LEVEL:.0e})"
    return f"{value:.3g}"


def check_identity(
    *, id: str, equation: str, lhs: sp.Expr | sp.MatrixBase, rhs: sp.Expr | sp.MatrixBase,
    statement: str,
) -> Check:
    """Prove ``lhs == rhs`` symbolically and return the check record.

    Parameters
    ----------
    id : str
        Check identifier.
    equation : str
        Paper equation number(s).
    lhs, rhs : sympy expression or Matrix
        The two sides; shapes must agree.
    statement : str
        Human-readable statement, used as the start of ``detail``.

    Returns
    -------
    Check
        ``kind="identity"``, ``method="symbolic"``.

    Notes
    -----
    The residual ``lhs - rhs`` is handed to :func:`prove_zero_exact`, which decides it
    exactly in a field of rational functions where it can (fast on the large multilinear
    identities of the Lyapunov derivative) and falls back to :func:`prove_zero`'s
    trigonometric simplification (the dynamics).
    """
    if isinstance(lhs, sp.MatrixBase) or isinstance(rhs, sp.MatrixBase):
        left, right = sp.Matrix(lhs), sp.Matrix(rhs)
        if left.shape != right.shape:
            return Check(id, equation, "identity", "symbolic", False,
                         f"{statement}: shapes differ {left.shape} vs {right.shape}")
        residual = left - right
    else:
        residual = sp.sympify(lhs) - sp.sympify(rhs)
    ok = prove_zero_exact(residual)
    detail = f"{statement}: residual simplifies to 0" if ok else \
        f"{statement}: residual does not simplify to 0"
    return Check(id, equation, "identity", "symbolic", ok, detail)


def check_sampled_zero(
    *, id: str, equation: str, residual: np.ndarray, scale: np.ndarray, rtol: float,
    statement: str,
) -> Check:
    """Record a numerically sampled identity (used only where a symbolic proof is out of reach).

    Parameters
    ----------
    id : str
        Check identifier.
    equation : str
        Paper equation number(s).
    residual : ndarray
        Residual values at the sample points, any shape.
    scale : ndarray
        Magnitudes the residual is relative to, broadcastable to ``residual``.
    rtol : float
        Relative tolerance: passes when ``|residual| <= rtol * max(1, |scale|)`` everywhere.
    statement : str
        Human-readable statement.

    Returns
    -------
    Check
        ``kind="identity"``, ``method="sampled"``.

    Notes
    -----
    The detail states the number of samples and the worst relative residual.
    """
    residual = np.asarray(residual, dtype=float)
    denom = np.maximum(1.0, np.abs(np.asarray(scale, dtype=float)))
    rel = np.abs(residual) / denom
    worst = float(np.max(rel)) if rel.size else 0.0
    ok = bool(np.all(np.isfinite(rel)) and worst <= rtol)
    n = residual.shape[0] if residual.ndim else 1
    return Check(id, equation, "identity", "sampled", ok,
                 f"{statement}: worst relative residual {format_residual(worst)} over {n} "
                 f"seeded samples (tolerance {rtol:.0e})")
