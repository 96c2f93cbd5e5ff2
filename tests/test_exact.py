"""Tests of flnn_sym/proof/exact.py: exact rational decisions on DomainMatrix over QQ."""

from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from tolerances import EIGEN_BOUND_RTOL

from flnn_sym.proof import exact

pytestmark = pytest.mark.fast


def test_floats_are_taken_as_their_binary_rationals():
    assert exact.as_fraction(0.1) == Fraction(0.1) != Fraction(1, 10)
    assert exact.as_fraction(sp.Rational(3, 7)) == Fraction(3, 7)
    with pytest.raises(ValueError):
        exact.rational(float("nan"))


def test_positive_definite_decides_exactly():
    assert exact.is_positive_definite(np.diag([1.0, 2.0, 3.0]))
    assert not exact.is_positive_definite(np.diag([1.0, 0.0, 3.0]))
    # a positive definite matrix one ulp away from singular is still decided correctly
    assert exact.is_positive_definite(np.array([[1.0, 1.0], [1.0, 1.0 + 2.0**-52]]))
    assert not exact.is_positive_definite(np.array([[1.0, 1.0], [1.0, 1.0]]))
    assert not exact.is_positive_definite(np.array([[2.0, 1.0], [0.0, 2.0]]))  # not symmetric
    assert not exact.is_positive_definite(np.diag([2.0, 3.0]) - 2.0 * np.eye(2))
    # a negative trailing minor with positive diagonal
    assert not exact.is_positive_definite([[1, 2, 0], [2, 1, 0], [0, 0, 1]])
    assert exact.is_positive_definite(sp.Matrix([[2, 1], [1, 2]]))
    assert exact.is_positive_definite([[Fraction(1, 3), 0], [0, Fraction(1, 10**40)]])


def test_eigenvalue_bounds_enclose_and_are_tight(rng):
    A = rng.standard_normal((4, 4))
    M = A @ A.T + np.eye(4)
    lo, hi = exact.eigenvalue_bounds(M)
    eig = np.linalg.eigvalsh(M)
    assert lo < eig[0] and hi > eig[-1]
    assert eig[0] - lo <= EIGEN_BOUND_RTOL * eig[-1]
    assert hi - eig[-1] <= EIGEN_BOUND_RTOL * eig[-1]
    assert exact.is_positive_definite(exact.shifted(M, shift=-Fraction(lo)))
    assert exact.is_positive_definite(exact.shifted(M, scale=-1, shift=Fraction(hi)))


def test_inverse_eigenvalue_bounds(rng):
    A = rng.standard_normal((5, 5))
    M = A @ A.T + 0.5 * np.eye(5)
    lo, hi = exact.inverse_eigenvalue_bounds(M)
    eig = np.linalg.eigvalsh(np.linalg.inv(M))
    assert lo <= eig[0] and hi >= eig[-1]
    assert eig[0] - lo <= EIGEN_BOUND_RTOL * eig[-1]
    assert hi - eig[-1] <= EIGEN_BOUND_RTOL * eig[-1]


def test_frobenius_upper_is_the_smallest_float_above():
    M = np.array([[1.0, 2.0], [0.1, 3.0]])
    r = exact.frobenius_upper(M)
    exact_sq = sum(Fraction(v) ** 2 for v in M.ravel())
    assert Fraction(r) ** 2 >= exact_sq
    assert Fraction(np.nextafter(r, 0.0)) ** 2 < exact_sq


def test_solve_quadratic_and_trace_forms_are_exact(rng):
    F = np.diag([2.0, 4.0, 8.0])
    W = np.array([[1.0, 0.5], [0.25, 3.0], [0.1, 1.0]])
    expected = sum(Fraction(W[i, j]) ** 2 / Fraction(F[i, i]) for i in range(3)
                   for j in range(2))
    assert exact.trace_form_inverse(W, F) == expected
    P = np.array([[2.0, 0.5], [0.5, 1.0]])
    x = np.array([0.3, -0.1])
    assert exact.quadratic_form(x, P) == sum(Fraction(x[i]) * Fraction(P[i, j]) * Fraction(x[j])
                                             for i in range(2) for j in range(2))
    identity = exact.rational_matrix(np.eye(2))
    assert exact.rational_matrix(P) * exact.solve(P, np.eye(2)) == identity


@pytest.mark.fast
def test_spectral_upper_is_proved_and_tight():
    rng = np.random.default_rng(7)
    M = rng.standard_normal((4, 2))
    r = exact.spectral_upper(M)
    sigma = np.linalg.svd(M, compute_uv=False)[0]
    assert sigma <= r <= sigma * (1 + 1e-9)
    gram = exact.rational_matrix(M).transpose() * exact.rational_matrix(M)
    assert exact.is_positive_definite(exact.shifted(gram, scale=-1, shift=Fraction(r) ** 2))
    below = sigma * (1 - 1e-9)
    assert not exact.is_positive_definite(exact.shifted(gram, scale=-1,
                                                        shift=Fraction(below) ** 2))
    assert r < exact.frobenius_upper(M)
