"""Arms at the ends of the allowed range (masses of 1e-6 kg and 1e6 kg): the scenario accepts
them, so the inertia bounds must work on them (an equal pair of point masses made SymPy write
λ_max(M) with |1 + cos q₂|, which the interval evaluation could not evaluate)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flnn_sym.certify.inertia import BOUND_RTOL, inertia_bounds
from flnn_sym.scenario import PARAM_NAMES, ROBOT_RANGE, ParamRange, UncertaintyBox


def _point_box(m1: float, m2: float) -> UncertaintyBox:
    values = {"m1": m1, "m2": m2, "l1": 1.0, "l2": 1.0, "lc1": 1.0, "lc2": 1.0, "I1": 0.0,
              "I2": 0.0, "g": 9.8}
    return UncertaintyBox(**{n: ParamRange(lo=values[n], hi=values[n]) for n in PARAM_NAMES})


def _inertia(m1: float, m2: float, c: float) -> np.ndarray:
    """M(q₂) of point masses at the tips of unit links, cos q₂ = c."""
    a, b, d = m1 + m2 * (2 + 2 * c), m2 * (1 + c), m2
    return np.array([[a, b], [b, d]])


@pytest.mark.fast
@pytest.mark.parametrize("m", [ROBOT_RANGE[0], 1.0, ROBOT_RANGE[1]])
def test_equal_point_masses_at_the_ends_of_the_range_get_sound_bounds(m, monkeypatch):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    bounds = inertia_bounds.__wrapped__(_point_box(m, m))
    grid = np.linspace(-1.0, 1.0, 4001)
    lam_max = max(np.linalg.eigvalsh(_inertia(m, m, c))[-1] for c in grid)
    frob = max(np.linalg.norm(np.eye(2) - np.linalg.inv(_inertia(m, m, c))) for c in grid)
    assert lam_max == pytest.approx(m * (3 + 2 * math.sqrt(2)), rel=1e-12)   # at c = 1
    # certified: m at or below 1/max λ_max(M), c0 at or above max ‖I − M⁻¹‖_F, both tight
    assert 1 / bounds.m >= lam_max * (1 - 1e-12)
    assert 1 / bounds.m <= lam_max * (1 + 2 * BOUND_RTOL)
    assert bounds.c0 >= frob * (1 - 1e-12)
    assert bounds.c0 <= frob * (1 + 2 * BOUND_RTOL)


@pytest.mark.fast
def test_unequal_point_masses_still_get_sound_bounds(monkeypatch):
    """The same evaluation without the perfect square (no |·| in the expression)."""
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    bounds = inertia_bounds.__wrapped__(_point_box(0.8, 2.3))
    grid = np.linspace(-1.0, 1.0, 4001)
    lam_max = max(np.linalg.eigvalsh(_inertia(0.8, 2.3, c))[-1] for c in grid)
    assert lam_max * (1 - 1e-12) <= 1 / bounds.m <= lam_max * (1 + 2 * BOUND_RTOL)
