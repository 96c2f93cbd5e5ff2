"""Machine checks: the record every stage produces, and the provers behind it.

Every identity and inequality that flnn_sym states is produced as a :class:`Check`, so that
``flnn-sym derive`` can list them in ``checks.json`` and fail when one does not hold. The
vocabulary follows the issue tracker's schema: ``kind`` is ``identity``, ``inequality`` or
``bound``; ``method`` is ``symbolic``, ``interval`` or ``sampled``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp

__all__ = [
    "Check",
    "StageResult",
    "KINDS",
    "METHODS",
    "prove_zero",
    "check_identity",
    "check_sampled_zero",
    "check_table",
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


@dataclass(frozen=True)
class StageResult:
    """What one derivation stage hands to ``flnn-sym derive``.

    Parameters
    ----------
    name : str
        Stage name.
    blocks : tuple of Block
        The derivation document, as blocks of :mod:`flnn_sym.document` (rendered to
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
        from .document import to_markdown  # the document model imports Check from here

        return to_markdown(list(self.blocks))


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
    The residual ``lhs - rhs`` is handed to :func:`prove_zero`.
    """
    if isinstance(lhs, sp.MatrixBase) or isinstance(rhs, sp.MatrixBase):
        if sp.Matrix(lhs).shape != sp.Matrix(rhs).shape:
            return Check(id, equation, "identity", "symbolic", False,
                         f"{statement}: shapes differ {sp.Matrix(lhs).shape} vs "
                         f"{sp.Matrix(rhs).shape}")
        residual = sp.Matrix(lhs) - sp.Matrix(rhs)
    else:
        residual = lhs - rhs
    ok = prove_zero(residual)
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
                 f"{statement}: worst relative residual {worst:.3e} over {n} seeded samples "
                 f"(tolerance {rtol:.0e})")


def check_table(checks: list[Check] | tuple[Check, ...]) -> str:
    """Format checks as the Markdown table every derivation document ends with.

    Parameters
    ----------
    checks : sequence of Check
        The checks, in document order.

    Returns
    -------
    str
        A Markdown table: id, equation, kind, method, result and detail.

    Notes
    -----
    A failed check is shown in bold so that a stale or broken derivation stands out.
    """
    rows = ["| check | eq. | kind | method | result |", "|---|---|---|---|---|"]
    for c in checks:
        detail = c.detail.replace("|", "\\|")
        rows.append(f"| `{c.id}` | {c.equation} | {c.kind} | {c.method} | "
                    f"{'passed' if c.passed else '**FAILED**'}: {detail} |")
    return "\n".join(rows)
