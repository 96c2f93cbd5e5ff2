"""Tests of flnn_sym/derivation/checks.py: the provers every derivation stage rests on, each shown
to
reject a wrong identity, a wrong certificate and a non-manifest sign."""

from __future__ import annotations

import dataclasses

import pytest
import sympy as sp

from flnn_sym.derivation import checks

pytestmark = pytest.mark.fast


def test_prove_zero_exact_decides_roots_and_rejects_wrong_identities():
    a, b = sp.symbols("a b", positive=True)
    assert checks.prove_zero_exact(sp.sqrt(a) * sp.sqrt(a) - a)
    assert checks.prove_zero_exact((a + b) ** 2 - a**2 - 2 * a * b - b**2)
    assert not checks.prove_zero_exact((a + b) ** 2 - a**2 - b**2)
    assert not checks.prove_zero_exact(sp.sqrt(a**2 + b**2) - a - b)


def test_check_inequality_accepts_a_true_claim_and_rejects_false_ones():
    x, y = sp.symbols("x y", real=True)
    young = checks.Inequality(id="t.young", equation="(0)", lhs=x * y, rhs=(x**2 + y**2) / 2,
                          certificate=(x - y) ** 2 / 2, statement="xy <= (x² + y²)/2")
    assert checks.check_inequality(young).passed
    wrong_certificate = dataclasses.replace(young, certificate=(x + y) ** 2 / 2)
    assert not checks.check_inequality(wrong_certificate).passed
    not_nonnegative = dataclasses.replace(young, lhs=-x * y,
                                          certificate=-(x + y) ** 2 / 2 + x**2 + y**2)
    assert not checks.check_inequality(not_nonnegative).passed


def test_manifest_sign_is_sound():
    x = sp.Symbol("x", real=True)
    p = sp.Symbol("p", positive=True)
    assert checks.is_manifestly_nonnegative(x**2 + p)
    assert checks.is_manifestly_positive(x**2 + p)
    assert not checks.is_manifestly_nonnegative(x)
    assert not checks.is_manifestly_nonnegative(x**2 - p)
    assert not checks.is_manifestly_positive(x**2)


def test_check_identity_proves_trigonometric_and_rational_identities():
    q1, q2 = sp.symbols("q1 q2", real=True)
    ok = checks.check_identity(id="t.trig", equation="(1)", lhs=sp.cos(q1 + q2),
                               rhs=sp.cos(q1) * sp.cos(q2) - sp.sin(q1) * sp.sin(q2),
                               statement="addition theorem")
    assert ok.passed and ok.kind == "identity" and ok.method == "symbolic"
    wrong = checks.check_identity(id="t.trig", equation="(1)", lhs=sp.cos(q1 + q2),
                                  rhs=sp.cos(q1) * sp.cos(q2) + sp.sin(q1) * sp.sin(q2),
                                  statement="wrong sign")
    assert not wrong.passed and "does not simplify" in wrong.detail
    shapes = checks.check_identity(id="t.shape", equation="(1)", lhs=sp.zeros(2, 1),
                                   rhs=sp.zeros(1, 2), statement="shapes")
    assert not shapes.passed and "shapes differ" in shapes.detail


def test_format_residual_rounds_up_to_a_power_of_ten():
    assert checks.format_residual(0.0) == "0"
    assert checks.format_residual(3e-16) == "< 1e-13"      # round-off: the one fixed bound
    assert checks.format_residual(2e-11) == "< 1e-10"
    assert checks.format_residual(0.0123) == "0.0123"
