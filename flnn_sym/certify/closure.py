"""The closure of a certificate, decided exactly: does {V <= max(V(0), δ/λ)} stay in S?

:func:`exact_level` computes V(0) and δ/λ in rational arithmetic and :func:`closure_extent`
decides whether the projection on x of the sublevel set lies inside the x-box of S
(:mod:`flnn_sym.proof.exact`).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..proof import exact

__all__ = [
    "closure_extent",
    "exact_level",
]


def closure_extent(*, P: np.ndarray, level: Fraction, x_box: np.ndarray) -> dict:
    """Whether the projection on x of {V <= level} lies inside the x-box, decided exactly.

    Parameters
    ----------
    P : (4, 4) ndarray
        The P of V = ½xᵀPx + (terms >= 0 in the weights).
    level : Fraction
        The level max(V(0), δ/λ), exact.
    x_box : (4,) ndarray
        Half-widths of the x-box of S.

    Returns
    -------
    dict
        ``inside`` (bool), ``extent`` (4 floats: √(2·level·(P⁻¹)_ii), the largest |x_i| on
        the region), ``x_box``, ``worst_axis`` and its ``ratio`` extent/x_box.

    Notes
    -----
    The weight terms of V are >= 0 and vanish at W̃ = 0 (Δ̃ = 0), so the projection is the
    ellipsoid xᵀPx <= 2·level, whose extent along axis i is √(2·level·(P⁻¹)_ii); the test
    2·level·(P⁻¹)_ii <= x_box_i² is done in exact rational arithmetic.
    """
    P_inv = exact.solve(P, np.eye(4)).to_list()
    squared = [2 * level * exact.as_fraction(P_inv[i][i]) for i in range(4)]
    inside = all(sq <= Fraction(float(b)) ** 2 for sq, b in zip(squared, x_box, strict=True))
    extent = [math.sqrt(float(sq)) for sq in squared]
    ratios = [e / float(b) for e, b in zip(extent, x_box, strict=True)]
    worst = int(np.argmax(ratios))
    return {"inside": bool(inside), "extent": extent,
            "x_box": [float(v) for v in x_box], "worst_axis": worst,
            "ratio": ratios[worst]}


def exact_level(*, x0: np.ndarray, P: np.ndarray, W_tilde0: np.ndarray, F: np.ndarray,
                Delta_tilde0: np.ndarray | None = None, Gamma: np.ndarray | None = None,
                delta: float, lam: float) -> tuple[Fraction, Fraction]:
    """V(0) and δ/λ in exact rational arithmetic.

    Parameters
    ----------
    x0 : (4,) ndarray
        x(0).
    P : (4, 4) ndarray
        P.
    W_tilde0 : (N, 2) ndarray
        W − Ŵ(0).
    F : (N, N) ndarray
        F.
    Delta_tilde0 : (5,) ndarray or None
        Δ − Δ̂(0) (Theorem 2).
    Gamma : (5, 5) ndarray or None
        Γ (Theorem 2).
    delta, lam : float
        δ and λ of the certificate.

    Returns
    -------
    V0, ratio : Fraction
        V(0) of (13)/(28) and δ/λ.

    Notes
    -----
    Feeds :func:`closure_extent`.
    """
    V0 = exact.quadratic_form(x0, P) / 2
    V0 += exact.trace_form_inverse(W_tilde0, F) / 2
    if Delta_tilde0 is not None:
        V0 += exact.trace_form_inverse(np.asarray(Delta_tilde0).reshape(-1, 1), Gamma) / 2
    return V0, Fraction(float(delta)) / Fraction(float(lam))
