"""Tests of flnn_sym/certify/inertia.py: certified m and c₀ of eq. (11) over the uncertainty box."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from tolerances import (
    ARGMAX_ATOL,
    CERTIFIED_GAP_RTOL,
    GRID_GAP_RTOL,
    KNOWN_MAX_RTOL,
    NUMERIC_RTOL,
    SAMPLE_ROUNDING_ULPS,
    WRONG_BOUND_FACTOR,
)

from flnn_sym.certify.inertia import (
    BoundFunction,
    bound_functions,
    certify_max,
    check_inertia_bounds,
    inertia_bounds,
)
from flnn_sym.model.paper import model_functions
from flnn_sym.scenario import PARAM_NAMES, ParamRange

ALL_CHECKS = {"inertia.M_positive_definite", "inertia.lam_max_enclosure",
              "inertia.c0_enclosure", "inertia.m_sampled", "inertia.c0_sampled",
              "inertia.true_arm_in_box"}


def failed_ids(checks) -> set[str]:
    return {c.id for c in checks if not c.passed}


# --------------------------------------------------------------------------- the default box
@pytest.mark.slow
def test_certified_bounds_enclose_attained_values(paper_bounds):
    b = paper_bounds
    for ext in (b.lam_max_M, b.lam_min_M, b.frobenius_sq):
        assert ext.converged
        assert ext.certified >= ext.sampled
        assert ext.gap <= CERTIFIED_GAP_RTOL * max(1.0, abs(ext.sampled))
    assert b.m <= b.m_sampled and b.c0 >= b.c0_sampled
    assert b.m_sampled - b.m <= CERTIFIED_GAP_RTOL * b.m_sampled
    assert b.c0 - b.c0_sampled <= CERTIFIED_GAP_RTOL * b.c0_sampled
    # m and c₀ are rounded the safe way from the certified extremes (exactly, no rounding).
    assert Fraction(b.m) * Fraction(b.lam_max_M.certified) <= 1
    assert Fraction(b.c0) ** 2 >= Fraction(b.frobenius_sq.certified)
    assert -b.lam_min_M.certified > 0  # M is positive definite on the whole box


@pytest.mark.slow
def test_default_box_against_closed_form(paper_bounds):
    """Point masses, l₁ = l₂ = 1: at q₂ = 0, M = [[m₁ + 4m₂, 2m₂], [2m₂, m₂]] and
    M⁻¹ = [[1/m₁, −2/m₁], [−2/m₁, 1/m₂ + 4/m₁]]. A value at one point of the box is a lower
    bound on the maximum, so the certified extremes must be at least these."""
    m1, m2 = 1.2, 3.45  # heaviest arm, q₂ = 0: the largest λ_max(M)
    a, b, d = m1 + 4 * m2, 2 * m2, m2
    lam_max = (a + d) / 2 + math.sqrt(((a - d) / 2) ** 2 + b**2)
    assert paper_bounds.lam_max_M.certified >= lam_max * (1 - NUMERIC_RTOL)
    m1, m2 = 0.4, 1.15  # lightest arm, q₂ = 0: det M = m₁m₂ is smallest
    frob_sq = (1 - 1 / m1) ** 2 + 2 * (2 / m1) ** 2 + (1 - 1 / m2 - 4 / m1) ** 2
    assert paper_bounds.frobenius_sq.certified >= frob_sq * (1 - NUMERIC_RTOL)
    assert paper_bounds.c0 >= math.sqrt(frob_sq) * (1 - NUMERIC_RTOL)


def _dense_grid(box, n_q2=181, n_mass=15):
    """(q2, arms) over q₂ ∈ [−π, π] (0 and ±π included) × an m₁ × m₂ grid with the corners."""
    q2 = np.linspace(-np.pi, np.pi, n_q2)
    assert 0.0 in q2
    m1 = np.linspace(box.m1.lo, box.m1.hi, n_mass)
    m2 = np.linspace(box.m2.lo, box.m2.hi, n_mass)
    Q2, M1, M2 = (a.ravel() for a in np.meshgrid(q2, m1, m2, indexing="ij"))
    arms = np.tile(box.lower(), (len(Q2), 1))
    arms[:, PARAM_NAMES.index("m1")] = M1
    arms[:, PARAM_NAMES.index("m2")] = M2
    return Q2, arms


def _batch(fn, q2, arms):
    mapped = fn.map(len(q2))
    q = np.vstack([np.zeros_like(q2), q2])
    return np.array(mapped(q, arms.T)).reshape(2, len(q2), 2).transpose(1, 0, 2)


@pytest.mark.slow
def test_dense_sampling_never_breaks_the_bounds(paper_scenario, paper_bounds):
    box = paper_scenario.uncertainty
    varying = [n for n in PARAM_NAMES if getattr(box, n).lo < getattr(box, n).hi]
    assert varying == ["m1", "m2"]  # the grid below covers the whole default box
    q2, arms = _dense_grid(box)
    fns = model_functions()
    m_inv = _batch(fns.M_inv, q2, arms)
    M = _batch(fns.M, q2, arms)
    eig_m_inv = np.linalg.eigvalsh(m_inv)
    eig_M = np.linalg.eigvalsh(M)
    frob = np.linalg.norm(np.eye(2) - m_inv, axis=(1, 2))
    b = paper_bounds
    rounding = SAMPLE_ROUNDING_ULPS * np.finfo(float).eps * eig_M[:, 1] / eig_M[:, 0]
    assert np.all(eig_m_inv[:, 0] >= b.m * (1 - rounding))
    assert np.all(frob <= b.c0 * (1 + rounding))
    assert np.all(eig_M[:, 1] <= b.lam_max_M.certified * (1 + rounding))
    assert np.all(eig_M[:, 0] >= -b.lam_min_M.certified * (1 - rounding))
    # ... and the bounds are tight: the grid comes close to every certified extreme.
    assert eig_m_inv[:, 0].min() - b.m <= GRID_GAP_RTOL * b.m
    assert b.c0 - frob.max() <= GRID_GAP_RTOL * b.c0
    assert b.lam_max_M.certified - eig_M[:, 1].max() <= GRID_GAP_RTOL * b.lam_max_M.certified
    assert eig_M[:, 0].min() + b.lam_min_M.certified <= GRID_GAP_RTOL * eig_M[:, 0].min()


def test_bound_functions_match_eigenvalues(rng):
    """The closed forms of λ_max, λ_min and ‖I − M⁻¹‖_F² against numpy on the CasADi M."""
    fns = bound_functions(())
    variables = fns["lam_max"].variables
    assert len(variables) == 1 + len(PARAM_NAMES)
    evaluate = {k: sp.lambdify(variables, f.expr, "math") for k, f in fns.items()}
    model = model_functions()
    for _ in range(200):
        q2 = rng.uniform(-np.pi, np.pi)
        m = rng.uniform(0.1, 4.0, 2)
        length = rng.uniform(0.3, 2.0, 2)
        p = np.concatenate([m, length, length * rng.uniform(0.1, 1.0, 2),
                            rng.uniform(0.0, 0.5, 2), [9.8]])
        M = model.M([0.0, q2], p).full()
        eig = np.linalg.eigvalsh(M)
        frob_sq = np.linalg.norm(np.eye(2) - np.linalg.inv(M)) ** 2
        x = (math.cos(q2), *p)
        np.testing.assert_allclose(evaluate["lam_max"](*x), eig[1], rtol=NUMERIC_RTOL)
        np.testing.assert_allclose(-evaluate["neg_lam_min"](*x), eig[0], rtol=NUMERIC_RTOL)
        np.testing.assert_allclose(evaluate["frobenius_sq"](*x), frob_sq, rtol=NUMERIC_RTOL)


@pytest.mark.slow
def test_all_checks_pass_on_the_default(paper_scenario, paper_bounds):
    checks = check_inertia_bounds(paper_bounds, paper_scenario.uncertainty,
                                  true_arm=paper_scenario.robot_true)
    assert {c.id for c in checks} == ALL_CHECKS
    assert failed_ids(checks) == set(), [c.detail for c in checks if not c.passed]


@pytest.mark.slow
def test_true_arm_check_only_when_asked(paper_scenario, paper_bounds):
    checks = check_inertia_bounds(paper_bounds, paper_scenario.uncertainty)
    assert {c.id for c in checks} == ALL_CHECKS - {"inertia.true_arm_in_box"}


# --------------------------------------------------------------------------- wrong bounds
def _wrong_bounds(b):
    """label -> (wrong bounds, the check ids that must fail)."""
    def extreme(name, **changes):
        return dataclasses.replace(b, **{name: dataclasses.replace(getattr(b, name),
                                                                   **changes)})
    return {
        "c0_1pct_too_small": (dataclasses.replace(b, c0=b.c0 * (1 - WRONG_BOUND_FACTOR)),
                              {"inertia.c0_enclosure", "inertia.c0_sampled"}),
        "m_1pct_too_large": (dataclasses.replace(b, m=b.m * (1 + WRONG_BOUND_FACTOR)),
                             {"inertia.lam_max_enclosure", "inertia.m_sampled"}),
        # The attained value is not a certified bound: no sample can show it, the
        # enclosure must.
        "c0_is_the_attained_value": (dataclasses.replace(b, c0=b.c0_sampled),
                                     {"inertia.c0_enclosure"}),
        "m_is_the_attained_value": (dataclasses.replace(b, m=b.m_sampled),
                                    {"inertia.lam_max_enclosure"}),
        "frobenius_not_converged": (extreme("frobenius_sq", converged=False),
                                    {"inertia.c0_enclosure"}),
        "lam_max_not_converged": (extreme("lam_max_M", converged=False),
                                  {"inertia.lam_max_enclosure"}),
        "lam_min_not_converged": (extreme("lam_min_M", converged=False),
                                  {"inertia.M_positive_definite"}),
        "enclosure_below_attained": (extreme("lam_max_M",
                                             certified=b.lam_max_M.sampled * 0.99),
                                     {"inertia.lam_max_enclosure"}),
        "M_not_positive_definite": (extreme("lam_min_M", certified=0.01),
                                    {"inertia.M_positive_definite"}),
    }


WRONG_LABELS = ["c0_1pct_too_small", "m_1pct_too_large", "c0_is_the_attained_value",
                "m_is_the_attained_value", "frobenius_not_converged", "lam_max_not_converged",
                "lam_min_not_converged", "enclosure_below_attained", "M_not_positive_definite"]


@pytest.mark.slow
@pytest.mark.parametrize("label", WRONG_LABELS)
def test_check_fails_on_wrong_bounds(paper_scenario, paper_bounds, label):
    wrong, expected = _wrong_bounds(paper_bounds)[label]
    checks = check_inertia_bounds(wrong, paper_scenario.uncertainty,
                                  true_arm=paper_scenario.robot_true)
    assert failed_ids(checks) == expected


@pytest.mark.slow
def test_wrong_bound_cases_are_all_listed(paper_bounds):
    assert sorted(_wrong_bounds(paper_bounds)) == sorted(WRONG_LABELS)


@pytest.mark.slow
def test_check_fails_for_a_true_arm_outside_the_box(paper_scenario, paper_bounds):
    outside = dataclasses.replace(paper_scenario.robot_true, m2=3.5)  # box: m2 ≤ 3.45
    checks = check_inertia_bounds(paper_bounds, paper_scenario.uncertainty, true_arm=outside)
    assert failed_ids(checks) == {"inertia.true_arm_in_box"}


@pytest.mark.slow
def test_check_fails_for_bounds_of_a_smaller_box(paper_scenario, paper_bounds):
    """Bounds certified for a sub-box do not cover the whole box: the samples show it."""
    box = paper_scenario.uncertainty
    small = dataclasses.replace(box, m1=ParamRange(lo=0.8, hi=0.8), m2=ParamRange(lo=2.3, hi=2.3))
    checks = check_inertia_bounds(inertia_bounds(small), box)
    assert {"inertia.m_sampled", "inertia.c0_sampled"} <= failed_ids(checks)


# --------------------------------------------------------------------------- other boxes
def test_distributed_arm_box(paper_scenario):
    """A box in which an inertia and a mass vary, with lc < l and I > 0 (substituted exactly)."""
    point = lambda v: ParamRange(lo=v, hi=v)  # noqa: E731
    box = dataclasses.replace(paper_scenario.uncertainty, m1=ParamRange(lo=0.5, hi=1.0),
                              m2=point(1.5), l1=point(0.8), lc1=point(0.5), lc2=point(0.6),
                              I1=point(0.02), I2=ParamRange(lo=0.01, hi=0.05))
    bounds = inertia_bounds(box)
    assert failed_ids(check_inertia_bounds(bounds, box, samples=5000)) == set()
    for ext in (bounds.lam_max_M, bounds.lam_min_M, bounds.frobenius_sq):
        assert ext.converged and 0 <= ext.gap <= CERTIFIED_GAP_RTOL * max(1.0, abs(ext.sampled))


# --------------------------------------------------------------------------- certify_max
def _bound_function(expr, variables):
    return BoundFunction(name="test", expr=expr, gradient=tuple(sp.diff(expr, v)
                                                                for v in variables),
                         variables=tuple(variables))


def test_certify_max_interior_maximum():
    """max of c − c² − (x − 1/3)² on [−1, 1] × [0, 2] is 1/4 at (1/2, 1/3). The natural
    interval extension of c − c² on [−1, 1] is [−2, 1]: the bound must come from splitting."""
    c, x = sp.symbols("c x", real=True)
    fn = _bound_function(c - c**2 - (x - sp.Rational(1, 3)) ** 2, (c, x))
    ext = certify_max(fn, np.array([-1.0, 0.0]), np.array([1.0, 2.0]))
    assert ext.converged and ext.boxes > 1
    assert ext.certified >= 0.25  # the true maximum, exactly representable
    assert ext.certified - 0.25 <= KNOWN_MAX_RTOL
    assert ext.sampled <= 0.25
    np.testing.assert_allclose(ext.argmax, [0.5, 1 / 3], atol=ARGMAX_ATOL)


def test_certify_max_on_the_boundary():
    """c·x + √(x + 1) on [−1, 1] × [0, 2] is increasing in c and x: 2 + √3 at (1, 2)."""
    c, x = sp.symbols("c x", real=True)
    fn = _bound_function(c * x + sp.sqrt(x + 1), (c, x))
    ext = certify_max(fn, np.array([-1.0, 0.0]), np.array([1.0, 2.0]))
    true_max = 2 + math.sqrt(3)
    assert ext.converged
    assert ext.certified >= true_max * (1 - 2**-52)  # √3 itself is rounded once
    assert ext.certified - true_max <= KNOWN_MAX_RTOL * true_max
    assert ext.argmax == (1.0, 2.0)


def test_certify_max_budget_exhausted_is_still_sound():
    """With too few boxes the result says so, and the bound is still above the maximum."""
    c, x = sp.symbols("c x", real=True)
    fn = _bound_function(c - c**2 - (x - sp.Rational(1, 3)) ** 2, (c, x))
    ext = certify_max(fn, np.array([-1.0, 0.0]), np.array([1.0, 2.0]), max_boxes=5)
    assert not ext.converged
    assert ext.certified >= 0.25 and ext.gap > 0


def test_certify_max_of_a_rational_function():
    """1/(1 + c²) on [−1, 2]: maximum 1 at c = 0, where the gradient changes sign."""
    c = sp.Symbol("c", real=True)
    fn = _bound_function(1 / (1 + c**2), (c,))
    ext = certify_max(fn, np.array([-1.0]), np.array([2.0]))
    assert ext.converged and ext.certified >= 1.0
    assert ext.certified - 1.0 <= KNOWN_MAX_RTOL


def test_cache_round_trip_and_corrupt_file(paper_scenario, paper_bounds, tmp_path, monkeypatch):
    """The disk cache returns exactly the computed bounds and ignores a corrupt file."""
    from flnn_sym.certify import inertia

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    path = inertia._cache_file(paper_scenario.uncertainty, inertia.BOUND_RTOL)
    inertia._write_cache(path, paper_bounds)
    assert inertia._read_cache(path) == paper_bounds
    path.write_text("{not json")
    assert inertia._read_cache(path) is None
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    assert inertia._cache_file(paper_scenario.uncertainty, inertia.BOUND_RTOL) is None


def _unsealed(path):
    """The bounds a cache file holds, read past its seal (what an unsealed reader would take)."""
    import json

    from flnn_sym.certify import inertia

    data = json.loads(path.read_text())
    return inertia._assemble(*[inertia.Extreme(
        certified=float(d["certified"]), sampled=float(d["sampled"]),
        argmax=tuple(float(v) for v in d["argmax"]), boxes=int(d["boxes"]),
        converged=bool(d["converged"])) for d in (data["lam_max_M"], data["lam_min_M"],
                                                 data["frobenius_sq"])])


def test_a_plausibly_lowered_certified_value_is_refused_by_the_seal(paper_scenario,
                                                                    paper_bounds, tmp_path,
                                                                    monkeypatch):
    """c0's certified value lowered into [attained, certified]: every consistency test of the
    recheck passes, so only the seal stops it."""
    from flnn_sym.certify import inertia

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    box = paper_scenario.uncertainty
    path = inertia._cache_file(box, inertia.BOUND_RTOL)
    inertia._write_cache(path, paper_bounds)
    frob = paper_bounds.frobenius_sq
    _tampered(path, frobenius_sq={"certified": 0.5 * (frob.certified + frob.sampled)})
    assert inertia._recheck(_unsealed(path), box, inertia.BOUND_RTOL)   # plausible
    assert inertia._read_cache(path) is None
    assert inertia.inertia_bounds.__wrapped__(box).c0 == paper_bounds.c0


def _tampered(path, **changes):
    """Rewrite the cache file at ``path`` with ``changes`` per extreme: {name: {key: value}}."""
    import json

    data = json.loads(path.read_text())
    for name, fields in changes.items():
        data[name].update(fields)
    path.write_text(json.dumps(data))


TAMPERINGS = {
    # c0 = sqrt(certified): a certified value below the attained one
    "c0 below the attained value": {"frobenius_sq": {"certified": 100.0}},
    # attained and certified lowered together: the argmax no longer reproduces
    "c0 and its attained value": {"frobenius_sq": {"certified": 100.0, "sampled": 100.0}},
    # m = 1/certified: a larger m from a smaller lambda_max
    "m from a smaller lambda_max": {"lam_max_M": {"certified": 10.0, "sampled": 10.0}},
    "argmax outside the box": {"lam_min_M": {"argmax": [2.0, 0.5, 2.0]}},
    "a gap wider than the tolerance": {"frobenius_sq": {"certified": 1e6}},
}


@pytest.mark.parametrize("label", TAMPERINGS)
def test_a_tampered_cache_is_detected_and_recomputed(label, paper_scenario, paper_bounds,
                                                     tmp_path, monkeypatch):
    """A cached certificate is data, not proof: an edited file gives the true bounds."""
    from flnn_sym.certify import inertia

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    box = paper_scenario.uncertainty
    path = inertia._cache_file(box, inertia.BOUND_RTOL)
    inertia._write_cache(path, paper_bounds)
    _tampered(path, **TAMPERINGS[label])
    assert inertia._read_cache(path) is None                  # the seal no longer holds
    tampered = _unsealed(path)
    assert tampered != paper_bounds
    assert not inertia._recheck(tampered, box, inertia.BOUND_RTOL)   # nor would the recheck
    bounds = inertia.inertia_bounds.__wrapped__(box)  # past the in-memory cache
    assert bounds.c0 == paper_bounds.c0 and bounds.m == paper_bounds.m
    assert inertia._read_cache(path) == paper_bounds  # the file is rewritten


def test_an_intact_cache_passes_the_recheck_and_is_used(paper_scenario, paper_bounds, tmp_path,
                                                        monkeypatch):
    from flnn_sym.certify import inertia

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    box = paper_scenario.uncertainty
    path = inertia._cache_file(box, inertia.BOUND_RTOL)
    inertia._write_cache(path, paper_bounds)
    assert inertia._recheck(inertia._read_cache(path), box, inertia.BOUND_RTOL)
    monkeypatch.setattr(inertia, "certify_max", lambda *a, **k: pytest.fail("recomputed"))
    assert inertia.inertia_bounds.__wrapped__(box) == paper_bounds


def test_a_self_consistent_certificate_of_a_lower_point_is_detected(paper_scenario, paper_bounds,
                                                                   tmp_path, monkeypatch):
    """argmax, sampled and certified all moved to the box's centre: a corner exceeds them."""
    from flnn_sym.certify import inertia

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    box = paper_scenario.uncertainty
    lo, hi, fixed = inertia._box(box)
    centre = 0.5 * (lo + hi)
    value = inertia._point_value(inertia.bound_functions(fixed)["frobenius_sq"], centre)
    assert value < paper_bounds.frobenius_sq.sampled
    path = inertia._cache_file(box, inertia.BOUND_RTOL)
    inertia._write_cache(path, paper_bounds)
    _tampered(path, frobenius_sq={"argmax": centre.tolist(), "sampled": value,
                                  "certified": value})
    assert inertia._read_cache(path) is None
    assert not inertia._recheck(_unsealed(path), box, inertia.BOUND_RTOL)
    assert inertia.inertia_bounds.__wrapped__(box).c0 == paper_bounds.c0


def test_a_box_too_wide_to_certify_is_a_scenario_error(paper_scenario, tmp_path, monkeypatch):
    """m2 in [1.15, 1000]: the enclosure of λ_max(M) reaches 0, the bounds stay infinite."""
    import functools

    from flnn_sym.certify import inertia
    from flnn_sym.scenario import ScenarioError

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(inertia, "certify_max",
                        functools.partial(inertia.certify_max, max_boxes=40))  # for time
    box = dataclasses.replace(paper_scenario.uncertainty, m2=ParamRange(lo=1.15, hi=1000.0))
    with pytest.raises(ScenarioError) as info:
        inertia.inertia_bounds.__wrapped__(box)
    assert info.value.field == "robot.uncertainty"
    assert "is still infinite (c0, m unusable); narrow it" in str(info.value)
    assert not list(tmp_path.iterdir())  # nothing cached
