"""Exact rational matrix arithmetic: the one home of every exact decision the proofs rest on.

Every float is taken as the binary rational it is, so a decision made here has no rounding
error at all. The matrices are SymPy ``DomainMatrix`` objects over the rational field ``QQ``
(flint's or gmpy's rationals where installed); this module adds the few decisions the
certificate needs on top of them:

- :func:`is_positive_definite`: Sylvester's criterion (every leading principal minor > 0) of
  a symmetric rational matrix;
- :func:`eigenvalue_bounds` and :func:`inverse_eigenvalue_bounds`: floats ``lo``, ``hi``
  with ``M − lo·I ≻ 0`` and ``hi·I − M ≻ 0`` (resp. for M⁻¹, without inverting), each
  decided by :func:`is_positive_definite`;
- :func:`frobenius_upper`: a float r with r² ≥ ‖M‖_F², decided exactly;
- :func:`solve`, :func:`quadratic_form`, :func:`trace_form_inverse`: M⁻¹R, xᵀMx and
  tr(Wᵀ F⁻¹ W) as exact rationals.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from fractions import Fraction

import numpy as np
import sympy as sp
from sympy import QQ
from sympy.polys.matrices import DomainMatrix

__all__ = [
    "as_fraction",
    "eigenvalue_bounds",
    "frobenius_upper",
    "inverse_eigenvalue_bounds",
    "is_positive_definite",
    "is_symmetric",
    "lower_eigenvalue_bound",
    "lyapunov_rhs",
    "quadratic_form",
    "rational",
    "rational_matrix",
    "shifted",
    "spectral_upper",
    "solve",
    "trace_form_inverse",
]

_WIDEN_STEPS = 60
"""Widenings (×4 each, from 1e-12 relative) before an eigenvalue bound is given up on."""


def rational(value) -> object:
    """The exact rational of a number.

    Parameters
    ----------
    value : float, int, Fraction, sympy.Rational or QQ element
        A float is taken as the binary rational it is (no decimal rounding).

    Returns
    -------
    QQ element
        The same number in SymPy's rational field.

    Notes
    -----
    Non-finite floats have no rational and raise ``ValueError``.
    """
    if isinstance(value, sp.Rational):
        return QQ(int(value.p), int(value.q))
    if isinstance(value, sp.Basic):
        raise TypeError(f"not a rational number: {value!r}")
    if isinstance(value, (float, np.floating)) and not math.isfinite(float(value)):
        raise ValueError(f"a non-finite number has no rational: {value!r}")
    if isinstance(value, (int, np.integer)):
        return QQ(int(value))
    if isinstance(value, (float, np.floating)):
        value = Fraction(float(value))
    if isinstance(value, Fraction):
        return QQ(value.numerator, value.denominator)
    return QQ.convert(value)


def as_fraction(value) -> Fraction:
    """A QQ element (or any number :func:`rational` takes) as a ``fractions.Fraction``.

    Parameters
    ----------
    value : QQ element, float, int, Fraction or sympy.Rational
        The number.

    Returns
    -------
    Fraction
        The same number, exactly.

    Notes
    -----
    For exact comparisons with Python's ``fractions``.
    """
    q = rational(value)
    return Fraction(int(QQ.numer(q)), int(QQ.denom(q)))


def rational_matrix(matrix) -> DomainMatrix:
    """A matrix as an exact ``DomainMatrix`` over QQ.

    Parameters
    ----------
    matrix : ndarray, sympy.Matrix, DomainMatrix or nested sequence of numbers
        A vector is taken as a column.

    Returns
    -------
    DomainMatrix
        Over QQ, entry by entry exact (:func:`rational`).

    Notes
    -----
    The entries are converted one by one with :func:`rational`.
    """
    if isinstance(matrix, DomainMatrix):
        return matrix.convert_to(QQ)
    if isinstance(matrix, sp.MatrixBase):
        rows = matrix.tolist()
    elif isinstance(matrix, np.ndarray):
        array = matrix.reshape(-1, 1) if matrix.ndim == 1 else matrix
        rows = array.tolist()
    else:
        rows = [list(row) if isinstance(row, Iterable) else [row] for row in matrix]
    if not rows or not rows[0]:
        raise ValueError("an empty matrix")
    entries = [[rational(v) for v in row] for row in rows]
    return DomainMatrix(entries, (len(entries), len(entries[0])), QQ)


def is_symmetric(matrix) -> bool:
    """Whether a matrix is exactly symmetric.

    Parameters
    ----------
    matrix : ndarray, sympy.Matrix, DomainMatrix or nested sequence
        The matrix.

    Returns
    -------
    bool
        Square and equal to its transpose, exactly.

    Notes
    -----
    Positive definiteness is only defined here for symmetric matrices.
    """
    M = rational_matrix(matrix)
    return M.is_square and M == M.transpose()


def is_positive_definite(matrix) -> bool:
    """Decide exactly whether a symmetric matrix is positive definite.

    Parameters
    ----------
    matrix : ndarray, sympy.Matrix, DomainMatrix or nested sequence
        Floats are taken as the exact binary rationals they are.

    Returns
    -------
    bool
        True when the matrix is symmetric and every leading principal minor is > 0
        (Sylvester's criterion); False otherwise (also for a non-symmetric matrix).

    Notes
    -----
    Exact: no tolerance, so a matrix one ulp from singular is decided correctly.
    """
    M = rational_matrix(matrix)
    if not (M.is_square and M == M.transpose()):
        return False
    n = M.shape[0]
    return all(M.extract(list(range(k)), list(range(k))).det() > 0 for k in range(1, n + 1))


def shifted(matrix, *, scale=1, shift=0) -> DomainMatrix:
    """``scale · M + shift · I``, exactly.

    Parameters
    ----------
    matrix : ndarray, sympy.Matrix, DomainMatrix or nested sequence
        Square.
    scale, shift : number
        Any number :func:`rational` takes.

    Returns
    -------
    DomainMatrix
        Over QQ.

    Notes
    -----
    The shifted matrices of the eigenvalue tests (M − λI ≻ 0).
    """
    M = rational_matrix(matrix)
    n = M.shape[0]
    eye = DomainMatrix.eye(n, QQ)
    return M * rational(scale) + eye * rational(shift)


def eigenvalue_bounds(matrix) -> tuple[float, float]:
    """Floats ``lo ≤ λ_min`` and ``hi ≥ λ_max`` of a symmetric matrix, proved exactly.

    Parameters
    ----------
    matrix : (n, n) ndarray
        Symmetric (exactly, as floats).

    Returns
    -------
    lo, hi : float
        ``M − lo·I ≻ 0`` and ``hi·I − M ≻ 0``, both decided by :func:`is_positive_definite`.

    Notes
    -----
    Starts from LAPACK's eigenvalues moved outward by 1e-12 relative and widens (×4) until
    the exact test passes; the certificate's λ_min(Q), λ_min(P), λ_max(P) come from here.
    """
    M = rational_matrix(np.asarray(matrix, dtype=float))
    eig = np.linalg.eigvalsh(np.asarray(matrix, dtype=float))
    size = max(1.0, float(np.abs(eig).max()))
    lo = _widen(lambda v: is_positive_definite(shifted(M, scale=1, shift=-Fraction(v))),
                float(eig[0]), -1e-12 * size, "λ_min")
    hi = _widen(lambda v: is_positive_definite(shifted(M, scale=-1, shift=Fraction(v))),
                float(eig[-1]), 1e-12 * size, "λ_max")
    return lo, hi


def _widen(holds, start: float, step: float, what: str) -> float:
    """The first ``start + step·4^k`` (k = 0, 1, ...) for which ``holds`` is true."""
    for _ in range(_WIDEN_STEPS):
        if holds(start + step):
            return start + step
        step *= 4
    # LAPACK is never this far off
    raise ArithmeticError(f"could not certify {what}")  # pragma: no cover


def inverse_eigenvalue_bounds(matrix) -> tuple[float, float]:
    """``lo ≤ λ_min(M⁻¹)`` and ``hi ≥ λ_max(M⁻¹)`` of an SPD matrix, proved without inverting.

    Parameters
    ----------
    matrix : (n, n) ndarray
        Symmetric positive definite.

    Returns
    -------
    lo, hi : float
        ``hi·M − I ≻ 0`` (⟺ ``hi·I − M⁻¹ ≻ 0``) and ``I − lo·M ≻ 0`` (⟺ ``M⁻¹ − lo·I ≻ 0``).

    Notes
    -----
    Used for λ_min(F⁻¹), λ_max(F⁻¹) and those of Γ⁻¹.
    """
    lo_m, hi_m = eigenvalue_bounds(matrix)
    M = rational_matrix(np.asarray(matrix, dtype=float))
    hi = math.nextafter(1.0 / lo_m, math.inf)
    while not is_positive_definite(shifted(M, scale=Fraction(hi), shift=-1)):
        hi = math.nextafter(hi * (1 + 1e-15), math.inf)
    lo = math.nextafter(1.0 / hi_m, 0.0)
    while not is_positive_definite(shifted(M, scale=-Fraction(lo), shift=1)):
        lo = math.nextafter(lo * (1 - 1e-15), 0.0)
    return lo, hi


def frobenius_upper(matrix) -> float:
    """A float r with r² ≥ ‖M‖_F², decided exactly.

    Parameters
    ----------
    matrix : ndarray
        Any shape.

    Returns
    -------
    float
        The smallest float at or above √‖M‖_F² that passes the exact test.

    Notes
    -----
    Used for ‖PB‖_F in the certificate's δ.
    """
    exact = sum((Fraction(float(v)) ** 2 for v in np.asarray(matrix, dtype=float).ravel()),
                Fraction(0))
    r = math.sqrt(float(exact))
    while Fraction(r) ** 2 < exact:
        r = math.nextafter(r, math.inf)
    return r


def spectral_upper(matrix) -> float:
    """A float r with r² I − MᵀM ≻ 0, so r > ‖M‖₂, decided exactly.

    Parameters
    ----------
    matrix : (m, n) ndarray
        Any matrix (floats taken as the exact binary rationals they are).

    Returns
    -------
    float
        LAPACK's largest singular value moved up until the exact test passes.

    Notes
    -----
    Used for the spectral ‖PB‖₂ of the sharper ε-step: xᵀPBε <= ‖x‖‖PB‖₂‖ε‖, a factor up
    to √(rank) below the Frobenius norm.
    """
    M = rational_matrix(np.asarray(matrix, dtype=float))
    gram = M.transpose() * M
    sigma = float(np.linalg.norm(np.asarray(matrix, dtype=float), 2))
    size = max(1.0, sigma)
    return _widen(lambda v: is_positive_definite(shifted(gram, scale=-1,
                                                         shift=Fraction(v) ** 2)),
                  sigma, 1e-12 * size, "‖M‖₂")


def solve(matrix, rhs) -> DomainMatrix:
    """``M⁻¹ R``, exactly.

    Parameters
    ----------
    matrix : (n, n) matrix
        Nonsingular.
    rhs : (n, k) matrix or (n,) vector
        The right-hand side.

    Returns
    -------
    DomainMatrix
        (n, k) over QQ.

    Notes
    -----
    LU over QQ: no pivot is ever rounded.
    """
    return rational_matrix(matrix).lu_solve(rational_matrix(rhs))


def quadratic_form(x, matrix) -> Fraction:
    """``xᵀ M x``, exactly.

    Parameters
    ----------
    x : (n,) vector
        The point.
    matrix : (n, n) matrix
        The form.

    Returns
    -------
    Fraction
        The exact value.

    Notes
    -----
    V(0) of (13) and (28) is built from it.
    """
    xs = rational_matrix(np.asarray(x, dtype=float).reshape(-1, 1))
    value = (xs.transpose() * rational_matrix(matrix) * xs).to_list()[0][0]
    return as_fraction(value)


def trace_form_inverse(W, F) -> Fraction:
    """``tr(Wᵀ F⁻¹ W)``, exactly (the weight term of V in (13) and (28)).

    Parameters
    ----------
    W : (n, k) matrix
        The weights (a vector is a column).
    F : (n, n) matrix
        Nonsingular.

    Returns
    -------
    Fraction
        The exact value.

    Notes
    -----
    Solves F Y = W exactly, then sums W ∘ Y.
    """
    Wq = rational_matrix(W)
    Y = rational_matrix(F).lu_solve(Wq)
    total = QQ(0)
    for a, b in zip(Wq.to_list_flat(), Y.to_list_flat(), strict=True):
        total += a * b
    return as_fraction(total)


def lyapunov_rhs(A, P) -> DomainMatrix:
    """``−(AᵀP + PA)`` exactly: the Q that a (floating-point) P really solves AᵀP + PA = −Q for.

    Parameters
    ----------
    A : (n, n) matrix
        The state matrix.
    P : (n, n) matrix
        The controller's P, as the floats it is stored in.

    Returns
    -------
    DomainMatrix
        Over QQ.

    Notes
    -----
    V = ½xᵀPx with the stored P has V̇ = −½xᵀ(this)x + …, so a proof of (17) must bound this
    matrix, not the Q that P was computed from (they differ by the solver's round-off).
    """
    A_q, P_q = rational_matrix(A), rational_matrix(P)
    return -(A_q.transpose() * P_q + P_q * A_q)


def lower_eigenvalue_bound(matrix, start: float) -> float:
    """The first of start, start − s, start − 4s, … (s = 1e-12·max(1, |start|)) that is a
    proved lower bound of λ_min.

    Parameters
    ----------
    matrix : DomainMatrix or matrix
        Symmetric.
    start : float
        A candidate (e.g. LAPACK's eigenvalue moved outward).

    Returns
    -------
    float
        lo with ``M − lo·I ≻ 0``, decided by :func:`is_positive_definite`.

    Notes
    -----
    Raises ``ArithmeticError`` when sixty widenings do not reach a bound.
    """
    M = rational_matrix(matrix)
    return _widen(lambda v: is_positive_definite(shifted(M, shift=-Fraction(v))), start,
                  -1e-12 * max(1.0, abs(start)), "λ_min") if not \
        is_positive_definite(shifted(M, shift=-Fraction(start))) else start
