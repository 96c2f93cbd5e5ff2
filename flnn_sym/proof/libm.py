"""A check of the one assumption the prover makes beyond IEEE 754: the accuracy of libm.

:mod:`flnn_sym.proof.intervals` encloses ``np.sin``, ``np.cos`` and ``np.exp`` assuming an
absolute error of at most :data:`~flnn_sym.proof.intervals.LIBM_ABS` (sin, cos) and a relative
error of at most :data:`~flnn_sym.proof.intervals.LIBM_REL` (exp, plus one subnormal ulp)
for arguments of modulus below :data:`~flnn_sym.proof.intervals.LIBM_MAX_ARG`. These
functions are not correctly rounded, and NumPy picks its kernel (SIMD or scalar) by the CPU
and the array's layout, so the assumption is a property of the machine. :func:`libm_check`
tests it on this machine against :mod:`mpmath` at 120 bits, on a grid that holds the hard
cases (arguments next to multiples of π/2, where sin and cos lose relative accuracy, large
arguments up to the limit, tiny and subnormal ones, exp near overflow and underflow), through
every code path the prover uses (one contiguous array, a strided view, NumPy scalars). The
prover refuses to prove (and a stored proof is not used) on a machine where it fails.

The check is a test on a grid, not a proof of libm: what it rules out is a libm or a NumPy
kernel that is far off the documented few ulp; the assumed bound is 2⁻⁴⁵, about 128 ulp of 1.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mpmath
import numpy as np

from .intervals import LIBM_ABS, LIBM_MAX_ARG, LIBM_REL

__all__ = ["LibmCheck", "libm_check", "check_functions", "GRID_SEED"]

GRID_SEED = 20011201
"""Seed of the random part of the grid."""

_SUBNORMAL_ULP = 5e-324


@dataclass(frozen=True)
class LibmCheck:
    """The outcome of :func:`libm_check`.

    Parameters
    ----------
    holds : bool
        Every error on the grid is within the assumed bound.
    points : int
        Arguments checked per function and code path.
    worst : dict
        Per function the largest error found, as a fraction of the assumed bound, and where.

    Notes
    -----
    A fraction below 1 everywhere means the assumption held at every point of the grid.
    """

    holds: bool
    points: int
    worst: dict

    def summary(self) -> str:
        """The check in one line.

        Returns
        -------
        str
            Whether it holds and the largest error per function, relative to the bound.

        Notes
        -----
        Written into the methods of the proofs that rely on it.
        """
        parts = ", ".join(f"{name} {w['fraction']:.2g}" for name, w in self.worst.items())
        return (f"libm check against mpmath on {self.points} arguments per function and code "
                f"path: {'holds' if self.holds else 'FAILS'} (largest error / assumed bound: "
                f"{parts})")


def _grid_trig(rng: np.random.Generator) -> np.ndarray:
    k = np.arange(-400, 401, dtype=float)
    near = (k[:, None] * (math.pi / 2) + np.array([0.0, 1e-15, -1e-15, 1e-9, -1e-9,
                                                  1e-4])[None]).ravel()
    big = np.array([LIBM_MAX_ARG, -LIBM_MAX_ARG, 1e5 * math.pi, 355.0, 103993.0, 833719.0])
    tiny = np.logspace(-300, -1, 300)
    return np.concatenate([rng.uniform(-8.0, 8.0, 3000), near, big, tiny, -tiny,
                           rng.uniform(-LIBM_MAX_ARG, LIBM_MAX_ARG, 1000),
                           np.array([0.0, 5e-324, -5e-324])])


def _grid_exp(rng: np.random.Generator) -> np.ndarray:
    return np.concatenate([rng.uniform(-745.0, 709.7, 2000), rng.uniform(-5.0, 5.0, 2000),
                           np.array([0.0, 1e-300, -1e-300, 709.78, -708.4, -744.4, -745.1]),
                           np.logspace(-300, 2.8, 300)])


def _paths(fn, x: np.ndarray) -> list[np.ndarray]:
    """fn through each code path the prover may take: contiguous, strided, scalar."""
    contiguous = fn(np.ascontiguousarray(x))
    wide = np.zeros(2 * x.size)
    wide[::2] = x
    strided = fn(wide[::2])
    scalar = np.array([fn(np.float64(v)) for v in x[:400]])
    return [contiguous, strided, np.concatenate([scalar, contiguous[400:]])]


def check_functions(functions: dict, *, seed: int = GRID_SEED) -> LibmCheck:
    """Check float functions against mpmath on the grid, with the prover's error model.

    Parameters
    ----------
    functions : dict
        ``{"sin": f, "cos": g, "exp": h}``: the float functions to check (NumPy's, or any
        other with the same calling convention, for a test).
    seed : int
        Seed of the random part of the grid.

    Returns
    -------
    LibmCheck
        Whether every error is within the assumed bound, and the worst per function.

    Notes
    -----
    sin and cos: |computed − exact| <= LIBM_ABS; exp: |computed − exact| <= LIBM_REL·exact
    plus one subnormal ulp (the enclosure's outward ``nextafter``).
    """
    rng = np.random.default_rng(seed)
    grids = {"sin": _grid_trig(rng), "cos": None, "exp": _grid_exp(rng)}
    grids["cos"] = grids["sin"]
    exact_fn = {"sin": mpmath.sin, "cos": mpmath.cos, "exp": mpmath.exp}
    worst, holds, points = {}, True, 0
    with mpmath.workprec(120):
        for name, fn in functions.items():
            x = grids[name]
            points = max(points, x.size)
            exact = [exact_fn[name](mpmath.mpf(float(v))) for v in x]
            top = {"fraction": 0.0, "x": None}
            for computed in _paths(fn, x):
                for v, y, e in zip(x, computed, exact, strict=True):
                    y = float(y)
                    if not math.isfinite(y):
                        fraction = math.inf if abs(e) < 1e308 else 0.0
                    else:
                        err = abs(mpmath.mpf(y) - e)
                        bound = (LIBM_ABS if name != "exp" else
                                 LIBM_REL * abs(e) + _SUBNORMAL_ULP)
                        fraction = float(err / bound)
                    if fraction > top["fraction"]:
                        top = {"fraction": fraction, "x": float(v)}
            worst[name] = top
            holds = holds and top["fraction"] <= 1.0
    return LibmCheck(holds=holds, points=points, worst=worst)


@functools.cache
def libm_check() -> LibmCheck:
    """The libm check of this process's ``np.sin``, ``np.cos`` and ``np.exp`` (run once).

    Returns
    -------
    LibmCheck
        See :func:`check_functions`.

    Notes
    -----
    Runs on first use (about a second) and is kept for the process.
    """
    return check_functions({"sin": np.sin, "cos": np.cos, "exp": np.exp})
