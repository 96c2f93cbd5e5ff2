"""The validators of single scenario fields: numbers, vectors, tables, SPD matrices.

Each takes a value of the parsed TOML and the dotted name of its field and returns the
value checked, or raises :class:`~flnn_sym.scenario.limits.ScenarioError` naming the field and
the rule (one line, whatever the value: huge integers and deep nesting are shown by their
size). Helpers of the section parsers of :mod:`flnn_sym.scenario.sections`, not an API.
"""

from __future__ import annotations

import math
import reprlib

import numpy as np

from .limits import MAX_MAGNITUDE, ROBOT_RANGE, SPD_EIGENVALUE_MIN, ScenarioError
from .schema import Matrix

__all__: list[str] = []

def _number(value: object, field: str, limit: float = MAX_MAGNITUDE) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(field, f"must be a number (got {_short(value)})")
    try:
        value = float(value)
    except OverflowError:
        raise ScenarioError(field, f"must lie within +-{limit:g} (got an integer of "
                                   f"{_digits(value)} digits)") from None
    if not math.isfinite(value):
        raise ScenarioError(field, f"must be finite (got {value})")
    if abs(value) > limit:
        raise ScenarioError(field, f"must lie within +-{limit:g} (got {value:g}); larger "
                                   f"numbers overflow the products of the bounds")
    return value


def _digits(n: int) -> int:
    """Decimal digits of an integer, without converting it to text (Python refuses integers
    of more than 4300 digits)."""
    n = abs(n)
    if n < 10**18:
        return len(str(n))
    digits = int(n.bit_length() * math.log10(2))    # 10**digits <= n < 10**(digits + 1)
    return digits + 1 if n >= 10**digits else digits


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 40, 40


def _short(value: object) -> str:
    """repr of a value, cut to one short line for a message (at most 3 levels of nesting,
    so that a deeply nested value cannot exhaust the stack; huge integers by their size)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**40:
        return f"an integer of {_digits(value)} digits"
    text = _REPR.repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _positive(value: object, field: str, limit: float = MAX_MAGNITUDE) -> float:
    v = _number(value, field, limit)
    if v <= 0:
        raise ScenarioError(field, f"must be positive (got {v})")
    return v


def _nonnegative(value: object, field: str) -> float:
    v = _number(value, field)
    if v < 0:
        raise ScenarioError(field, f"must be >= 0 (got {v})")
    return v


def _in_robot_range(v: float, field: str, positive: bool) -> float:
    lo, hi = ROBOT_RANGE
    if v > hi or (positive and v < lo):
        span = f"[{lo:g}, {hi:g}]" if positive else f"0 or (0, {hi:g}]"
        raise ScenarioError(field, f"must lie in {span} SI units (got {v:g}): no physical "
                                   f"arm lies outside, and there M(q), its inverse and the "
                                   f"bounds of (11) approach the limits of double precision")
    return v


def _vector(value: object, field: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != length:
        raise ScenarioError(field, f"must be a list of {length} numbers (got {_short(value)})")
    return tuple(_number(v, f"{field}[{i}]") for i, v in enumerate(value))


def _table(raw: dict, field: str, allowed: tuple[str, ...], required: tuple[str, ...]) -> dict:
    if not isinstance(raw, dict):
        raise ScenarioError(field, "must be a table")
    for key in raw:
        if key not in allowed:
            name = key if key and all(c.isalnum() or c in "-_" for c in key) else \
                _short(key)  # quoted, so that an empty or multi-line key stays visible
            raise ScenarioError(f"{field}.{name}" if field else name,
                                f"is not a known key (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in raw:
            raise ScenarioError(f"{field}.{key}" if field else key, "is required")
    return raw


def _spd_matrix(value: object, field: str, size: int) -> Matrix:
    """Scalar s (s·I), a diagonal of ``size`` numbers, or a full symmetric matrix; SPD."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        mat = _number(value, field) * np.eye(size)
    elif isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        if len(value) != size or any(len(r) != size for r in value):
            raise ScenarioError(field, f"must be {size}x{size} when given in full")
        mat = np.array([[_number(v, f"{field}[{i}][{j}]") for j, v in enumerate(r)]
                        for i, r in enumerate(value)])
        if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(mat).max())):
            raise ScenarioError(field, "must be symmetric")
        mat = 0.5 * (mat + mat.T)
    elif isinstance(value, list):
        mat = np.diag(_vector(value, field, size))
    else:
        raise ScenarioError(field, f"must be a number, a diagonal of {size} numbers or a "
                                   f"{size}x{size} matrix")
    eigmin = float(np.linalg.eigvalsh(mat).min())
    if eigmin <= 0:
        raise ScenarioError(field, f"must be positive definite (smallest eigenvalue {eigmin:.6g})")
    if eigmin < SPD_EIGENVALUE_MIN:
        raise ScenarioError(field, f"must have every eigenvalue >= {SPD_EIGENVALUE_MIN:g} "
                                   f"(smallest {eigmin:.6g}): its inverse would exceed "
                                   f"{MAX_MAGNITUDE:g}, and the squares of its entries "
                                   f"underflow in the norms of the design")
    return tuple(tuple(float(v) for v in row) for row in mat)


