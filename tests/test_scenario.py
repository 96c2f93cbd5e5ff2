"""Tests of flnn_sym/scenario/: the default scenario, the TOML round trip, every rule."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from tolerances import SPEC_VALUE_RTOL

from flnn_sym.expressions import T, parse_time_expression
from flnn_sym.scenario import (
    PARAM_NAMES,
    RobotParams,
    ScenarioError,
    load_scenario,
    parse_scenario,
    scenario_to_toml,
)

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib


# --------------------------------------------------------------------------- helpers
def _canonical_text() -> str:
    """The default scenario as TOML, in the canonical form scenario_to_toml writes."""
    return scenario_to_toml(load_scenario())


def edit(text: str, section: str, key: str, value: str | None) -> str:
    """Set ``key = value`` in ``[section]`` ('' is the top level); None deletes the key.

    A key that is not there is inserted right after the section header (or at the top).
    """
    lines = text.splitlines()
    if section:
        start = lines.index(f"[{section}]") + 1
    else:
        start = 0
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("[")), len(lines))
    for i in range(start, end):
        if lines[i].split("=")[0].strip() == key:
            if value is None:
                del lines[i]
            else:
                lines[i] = f"{key} = {value}"
            break
    else:
        assert value is not None, f"{section}.{key} is not in the canonical scenario"
        lines.insert(start, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def delete_section(text: str, section: str) -> str:
    """Remove ``[section]`` and its keys."""
    lines = text.splitlines()
    start = lines.index(f"[{section}]")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("[")),
               len(lines))
    return "\n".join(lines[:start] + lines[end:]) + "\n"


def load_text(tmp_path, text: str):
    """Write ``text`` to a file and load it as a scenario."""
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def assert_rejected(tmp_path, text: str, field: str, rule: str) -> ScenarioError:
    """Loading ``text`` raises ScenarioError naming ``field`` and containing ``rule``."""
    with pytest.raises(ScenarioError) as info:
        load_text(tmp_path, text)
    err = info.value
    message = str(err)
    assert err.field == field, message
    assert f"'{field}'" in message, message
    assert rule in message, message
    assert "\n" not in message, "the message must be one line"
    return err


# --------------------------------------------------------------------------- the default
def test_default_scenario_matches_spec(paper_scenario):
    """SPEC.md, Section 4: the values the paper gives and the ones chosen there."""
    s = paper_scenario
    assert s.name == "paper"
    assert s.robot_true == RobotParams(m1=0.8, m2=2.3, l1=1.0, l2=1.0, lc1=1.0, lc2=1.0,
                                       I1=0.0, I2=0.0, g=9.8)
    assert s.robot_nominal == dataclasses.replace(s.robot_true, m1=0.4, m2=1.15)
    assert (s.uncertainty.m1.lo, s.uncertainty.m1.hi) == (0.4, 1.2)
    assert (s.uncertainty.m2.lo, s.uncertainty.m2.hi) == (1.15, 3.45)
    for name in PARAM_NAMES:
        if name not in ("m1", "m2"):  # lengths, inertias and g are exact
            interval = getattr(s.uncertainty, name)
            assert interval.lo == interval.hi == getattr(s.robot_true, name)
    assert (s.gains.kp, s.gains.kv) == (4.0, 16.0)
    assert s.initial.e + s.initial.de == (0.3, -0.2, 0.1, 0.2)
    assert s.flnn.neurons == 9 and s.flnn.activation == "sigmoid"
    np.testing.assert_array_equal(s.matrix("theorem1.F"), 20.0 * np.eye(9))
    np.testing.assert_array_equal(s.matrix("theorem1.Q"), 10.0 * np.eye(4))
    np.testing.assert_array_equal(s.matrix("theorem2.Gamma"), 5.0 * np.eye(5))
    assert (s.theorem1.kappa, s.theorem1.nu) == (0.1, 0.05)
    assert (s.theorem2.kappa1, s.theorem2.kappa2) == (0.1, 0.1)
    assert s.theorem2.Delta0 == (0.0,) * 5
    assert s.simulation.t_final == 20.0


def test_default_trajectory_gives_spec_initial_state(paper_scenario):
    """SPEC: q(0) = q_d(0) + e(0) = [1.3, -0.2], q̇(0) = q̇_d(0) + ė(0) = [0.1, -0.8]."""
    s = paper_scenario
    q_d = [parse_time_expression(text) for text in s.trajectory.q_d]
    q0 = [float(expr.subs(T, 0)) + e for expr, e in zip(q_d, s.initial.e, strict=True)]
    dq0 = [float(sp.diff(expr, T).subs(T, 0)) + de
           for expr, de in zip(q_d, s.initial.de, strict=True)]
    np.testing.assert_allclose(q0, [1.3, -0.2], rtol=SPEC_VALUE_RTOL)
    np.testing.assert_allclose(dq0, [0.1, -0.8], rtol=SPEC_VALUE_RTOL)
    tau_d = [parse_time_expression(text) for text in s.trajectory.tau_d]
    assert sp.simplify(tau_d[0] - sp.sin(sp.pi * T) ** 2) == 0
    assert sp.simplify(tau_d[1] - 2 * sp.cos(sp.pi * T / 2)) == 0


def test_alpha_from_masses(paper_scenario):
    """SPEC: α = [5.4, 2.3, 2.3, 2.3, 3.1, 2.3] for the true arm, and α₀ = ½α."""
    alpha = paper_scenario.robot_true.alpha()
    np.testing.assert_allclose(alpha, [5.4, 2.3, 2.3, 2.3, 3.1, 2.3], rtol=SPEC_VALUE_RTOL)
    np.testing.assert_allclose(paper_scenario.robot_nominal.alpha(), 0.5 * alpha,
                               rtol=SPEC_VALUE_RTOL)


def test_alpha_of_distributed_masses():
    """The α map of SPEC for an arm with l_ci < l_i and I_i > 0, term by term."""
    p = RobotParams(m1=2.0, m2=3.0, l1=0.5, l2=0.7, lc1=0.25, lc2=0.3, I1=0.1, I2=0.2, g=9.8)
    a2 = 3.0 * 0.3**2 + 0.2
    expected = [2.0 * 0.25**2 + 0.1 + 3.0 * (0.5**2 + 0.3**2) + 0.2, a2, a2,
                3.0 * 0.5 * 0.3, 2.0 * 0.25 + 3.0 * 0.5, 3.0 * 0.3]
    np.testing.assert_allclose(p.alpha(), expected, rtol=SPEC_VALUE_RTOL)


def test_parameter_vector_round_trip(paper_scenario):
    p = paper_scenario.robot_true
    assert RobotParams.from_vector(p.vector()) == p
    assert list(p.vector()) == [getattr(p, n) for n in PARAM_NAMES]


def test_scenario_is_frozen(paper_scenario):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper_scenario.gains.kp = 1.0  # type: ignore[misc]


def test_round_trip_default(paper_scenario, tmp_path):
    text = scenario_to_toml(paper_scenario)
    assert parse_scenario(tomllib.loads(text)) == paper_scenario
    path = tmp_path / "copy.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path) == paper_scenario
    assert scenario_to_toml(load_scenario(path)) == text


def test_round_trip_full_matrices_rbf_and_awkward_strings(paper_scenario):
    """A full (non-diagonal) Q, an RBF network, and a description that needs escaping."""
    rbf = dataclasses.replace(
        paper_scenario.flnn, activation="rbf", neurons=2, input_weights=(),
        centers=(tuple(0.1 * i for i in range(9)), tuple(-0.2 * i for i in range(9))),
        widths=(0.5, 1.5))
    Q = ((10.0, 1.0, 0.0, 0.0), (1.0, 10.0, 0.5, 0.0), (0.0, 0.5, 10.0, 0.0),
         (0.0, 0.0, 0.0, 10.0))
    scenario = dataclasses.replace(
        paper_scenario, description='quote " backslash \\ newline \n tab \t bell \x07 del \x7f',
        flnn=rbf, theorem1=dataclasses.replace(paper_scenario.theorem1, Q=Q,
                                               F=((20.0, 0.0), (0.0, 20.0))))
    assert parse_scenario(tomllib.loads(scenario_to_toml(scenario))) == scenario


# --------------------------------------------------------------------------- every rule
BAD_VALUES = [
    # unknown keys (typos), at the top level and in nested tables
    ("", "nmae", '"paper"', "nmae", "is not a known key"),
    ("robot.true", "mass1", "0.8", "robot.true.mass1", "is not a known key"),
    ("robot.uncertainty", "m3", "[1.0, 2.0]", "robot.uncertainty.m3", "is not a known key"),
    ("theorem1", "kapa", "0.1", "theorem1.kapa", "is not a known key"),
    ("flnn", "neuron", "9", "flnn.neuron", "is not a known key"),
    ("simulation", "t_fnal", "20.0", "simulation.t_fnal", "is not a known key"),
    # masses, lengths and g positive
    ("robot.true", "m1", "-0.8", "robot.true.m1", "must be positive"),
    ("robot.true", "m2", "0.0", "robot.true.m2", "must be positive"),
    ("robot.nominal", "l1", "-1.0", "robot.nominal.l1", "must be positive"),
    ("robot.true", "l2", "0.0", "robot.true.l2", "must be positive"),
    ("robot.true", "g", "-9.8", "robot.true.g", "must be positive"),
    ("robot.uncertainty", "m1", "[0.0, 1.2]", "robot.uncertainty.m1", "must be positive"),
    # the centre of mass lies within its link
    ("robot.true", "lc1", "1.5", "robot.true.lc1", "must lie within its link"),
    ("robot.nominal", "lc2", "1.01", "robot.nominal.lc2", "must lie within its link"),
    ("robot.true", "lc1", "-0.1", "robot.true.lc1", "must be >= 0"),
    ("robot.uncertainty", "l2", "[0.95, 1.0]", "robot.uncertainty.lc2",
     "must lie within its link for every arm"),
    # inertias >= 0
    ("robot.true", "I1", "-0.01", "robot.true.I1", "must be >= 0"),
    ("robot.nominal", "I2", "-1.0", "robot.nominal.I2", "must be >= 0"),
    ("robot.uncertainty", "I1", "[-0.1, 0.0]", "robot.uncertainty.I1", "must be >= 0"),
    # uncertainty intervals: lo <= hi, contain the nominal and the true value
    ("robot.uncertainty", "m1", "[1.2, 0.4]", "robot.uncertainty.m1", "must have lo <= hi"),
    ("robot.uncertainty", "m1", "[0.5, 1.2]", "robot.uncertainty.m1",
     "must contain the nominal value 0.4"),
    ("robot.uncertainty", "m2", "[1.15, 2.0]", "robot.uncertainty.m2",
     "must contain the true value 2.3"),
    ("robot.uncertainty", "g", "[9.0, 9.5]", "robot.uncertainty.g",
     "must contain the nominal value 9.8"),
    ("robot.uncertainty", "m1", "[0.4]", "robot.uncertainty.m1", "must be a list of 2 numbers"),
    # non-finite numbers (TOML nan and inf)
    ("robot.true", "m1", "nan", "robot.true.m1", "must be finite"),
    ("robot.nominal", "lc1", "inf", "robot.nominal.lc1", "must be finite"),
    ("gains", "kp", "inf", "gains.kp", "must be finite"),
    ("theorem1", "nu", "-inf", "theorem1.nu", "must be finite"),
    ("robot.uncertainty", "m2", "[1.15, inf]", "robot.uncertainty.m2[1]", "must be finite"),
    ("theorem1", "Q", "[10.0, nan, 10.0, 10.0]", "theorem1.Q[1]", "must be finite"),
    ("initial", "e", "[-inf, 0.0]", "initial.e[0]", "must be finite"),
    ("simulation", "t_final", "nan", "simulation.t_final", "must be finite"),
    ("theorem2", "Delta0", "[0.0, 0.0, nan, 0.0, 0.0]", "theorem2.Delta0[2]", "must be finite"),
    # F, Q, Gamma symmetric positive definite, of the right size
    ("theorem1", "F", "[20.0, 20.0, 0.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]", "theorem1.F",
     "must be positive definite"),
    ("theorem1", "Q", "[[10.0, 1.0, 0.0, 0.0], [0.0, 10.0, 0.0, 0.0], [0.0, 0.0, 10.0, 0.0], "
     "[0.0, 0.0, 0.0, 10.0]]", "theorem1.Q", "must be symmetric"),
    ("theorem1", "Q", "[[1.0, 2.0, 0.0, 0.0], [2.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], "
     "[0.0, 0.0, 0.0, 1.0]]", "theorem1.Q", "must be positive definite"),
    ("theorem1", "Q", "[10.0, 10.0, -10.0, 10.0]", "theorem1.Q", "must be positive definite"),
    ("theorem2", "Gamma", "[5.0, 5.0, 5.0, 5.0]", "theorem2.Gamma", "must be a list of 5"),
    ("theorem2", "Gamma", "[[5.0, 0.0], [0.0, 5.0]]", "theorem2.Gamma", "must be 5x5"),
    ("theorem2", "Gamma", "-5.0", "theorem2.Gamma", "must be positive definite"),
    ("theorem1", "F", '"big"', "theorem1.F", "must be a number, a diagonal of 9 numbers"),
    # gains kp, kv > 0; kappa, nu, kappa1, kappa2 > 0
    ("gains", "kp", "0.0", "gains.kp", "must be positive"),
    ("gains", "kv", "-16.0", "gains.kv", "must be positive"),
    ("theorem1", "kappa", "0.0", "theorem1.kappa", "must be positive"),
    ("theorem1", "nu", "-0.05", "theorem1.nu", "must be positive"),
    ("theorem2", "kappa1", "0.0", "theorem2.kappa1", "must be positive"),
    ("theorem2", "kappa2", "-0.1", "theorem2.kappa2", "must be positive"),
    ("theorem2", "Delta0", "[0.0, -1.0, 0.0, 0.0, 0.0]", "theorem2.Delta0[1]", "must be >= 0"),
    # expressions of t in the trajectory
    ("trajectory", "q_d", "[\"cos(t)\", \"__import__('os').system('x')\"]", "trajectory.q_d[1]",
     "is not a valid expression of t"),
    ("trajectory", "tau_d", '["t.__class__", "0"]', "trajectory.tau_d[0]",
     "is not a valid expression of t"),
    ("trajectory", "q_d", '["cos(x)", "0"]', "trajectory.q_d[0]", "unknown name 'x'"),
    ("trajectory", "q_d", '["cos(t)"]', "trajectory.q_d",
     "must be a list of 2 expression strings, one per joint"),
    ("trajectory", "tau_d", "[1.0, 2.0]", "trajectory.tau_d",
     "must be a list of 2 expression strings, one per joint"),
    # the network
    ("flnn", "activation", '"rbf"', "flnn.centers", "is required for activation = 'rbf'"),
    ("flnn", "activation", '"relu"', "flnn.activation", "must be 'sigmoid' or 'rbf'"),
    ("flnn", "neurons", "0", "flnn.neurons", "must be an integer in [1, 200]"),
    ("flnn", "neurons", "9.0", "flnn.neurons", "must be an integer"),
    ("flnn", "neurons", "5", "flnn.input_weights", "is required when neurons != 9"),
    # types, names and simulation settings
    ("robot.true", "m1", '"heavy"', "robot.true.m1", "must be a number"),
    ("robot.true", "m1", "true", "robot.true.m1", "must be a number"),
    ("", "name", '"two words"', "name", "must be a non-empty word"),
    ("", "description", "3", "description", "must be a string"),
    ("simulation", "dt", "0.03", "simulation.dt", "must divide t_final"),
    ("simulation", "dt", "30.0", "simulation.dt", "must not exceed t_final"),
    ("simulation", "rtol", "1.0", "simulation.rtol", "must lie in [1e-14, 0.001] (got 1)"),
    ("simulation", "rtol", "0.01", "simulation.rtol", "must lie in [1e-14, 0.001] (got 0.01)"),
    ("simulation", "rtol", "1e-15", "simulation.rtol", "must lie in [1e-14, 0.001]"),
    ("simulation", "atol", "1.0", "simulation.atol", "must lie in [1e-20, 0.0001] (got 1)"),
    ("simulation", "atol", "0.001", "simulation.atol", "must lie in [1e-20, 0.0001]"),
    ("simulation", "t_final", "5.004", "simulation.dt", "must divide t_final into a whole "
     "number (at most 1e7) of samples (got t_final = 5.004 s, dt = 0.01 s: 500.4 samples)"),
    # missing required keys
    ("robot.true", "m1", None, "robot.true.m1", "is required"),
    ("gains", "kv", None, "gains.kv", "is required"),
    ("", "name", None, "name", "is required"),
    ("theorem1", "Q", None, "theorem1.Q", "is required"),
    ("robot.uncertainty", "I2", None, "robot.uncertainty.I2", "is required"),
]


# Extreme finite values (issue 10): found by setting every numeric field of the default
# scenario to ±1e308, 1e300, 1e-300, 1e-320, 5e-324, 1e12, 1e6, 1e-12, 0, 2**63, 10**400, nan
# and inf, then loading it and running the cheap downstream steps (lyapunov_design,
# controller_design, a three-sample simulate, the numeric checks of the error system). Each
# crashed with a traceback (OverflowError, "Lyapunov residual ... exceeds 1e-12") before.
EXTREME_VALUES = [
    ("robot.true", "l1", "1e308", "robot.true.l1", "must lie within +-1e+12"),
    ("robot.true", "l1", "1e300", "robot.true.l1", "must lie within +-1e+12"),
    ("robot.nominal", "l1", "1e11", "robot.nominal.l1", "must lie in [1e-06, 1e+06] SI units"),
    ("robot.true", "m1", "1e-7", "robot.true.m1", "must lie in [1e-06, 1e+06] SI units"),
    ("robot.true", "I2", "2e6", "robot.true.I2", "must lie in 0 or (0, 1e+06] SI units"),
    ("robot.uncertainty", "m1", "[0.4, 1e7]", "robot.uncertainty.m1",
     "must lie in [1e-06, 1e+06] SI units"),
    ("simulation", "t_final", "1e308", "simulation.t_final", "must lie within +-1e+12"),
    ("simulation", "t_final", "1e7", "simulation.t_final", "must be at most 1e+06 s"),
    ("simulation", "dt", "1e-320", "simulation.dt", "must be at least 1e-06 s"),
    ("simulation", "dt", "5e-324", "simulation.dt", "must be at least 1e-06 s"),
    ("simulation", "dt", "1e-6", "simulation.dt", "must divide t_final into a whole number "
     "(at most 1e7)"),
    ("simulation", "atol", "1e-300", "simulation.atol", "must lie in [1e-20, 0.0001]"),
    ("simulation", "x_max", "1e-12", "simulation.x_max", "must exceed ||x(0)|| = 0.424264"),
    ("gains", "kp", "1e6", "gains", "must let AᵀP + PA = −Q (Q of theorem1) be solved to a "
     "relative residual ||AᵀP + PA + Q|| / ||Q|| <= 1e-12 (got 5.05e-11 for kp = 1e+06"),
    ("gains", "kv", "1e6", "gains", "(got 5.38e-06 for kp = 4, kv = 1e+06, evaluated exactly)"),
    ("gains", "kp", "1e-12", "gains", "(got 0.0247 for kp = 1e-12, kv = 16"),
    # the residual of P in floating point is 2.5e-16 here: only the exact one sees 1.25e-9
    ("gains", "kv", "1e-8", "gains", "(got 1.25e-09 for kp = 4, kv = 1e-08, evaluated exactly)"),
    ("gains", "kp", "1e300", "gains.kp", "must lie within +-1e+12"),
    ("theorem1", "Q", "[1e308, 10.0, 10.0, 10.0]", "theorem1.Q[0]", "must lie within +-1e+12"),
    ("theorem1", "kappa", "9223372036854775807", "theorem1.kappa", "must lie within +-1e+12"),
    ("theorem1", "F", "-1e300", "theorem1.F", "must lie within +-1e+12"),
    # a box reaching a singular arm (lc1 = I1 = I2 = 0): the inertia bounds divided by zero
    ("robot.uncertainty", "lc1", "[0.0, 1.0]", "robot.uncertainty",
     "must have a positive definite inertia matrix for every arm of the box"),
    ("robot.uncertainty", "lc2", "[5e-324, 1.0]", "robot.uncertainty",
     "must have a positive definite inertia matrix for every arm of the box"),
]


@pytest.mark.parametrize(("section", "key", "value", "field", "rule"), EXTREME_VALUES,
                         ids=[f"{f}={v}" for _, _, v, f, _ in EXTREME_VALUES])
def test_extreme_finite_value_is_rejected(tmp_path, section, key, value, field, rule):
    assert_rejected(tmp_path, edit(_canonical_text(), section, key, value), field, rule)


@pytest.mark.fast
def test_a_huge_integer_is_rejected_without_overflow():
    raw = tomllib.loads(_canonical_text())
    raw["gains"]["kp"] = 10**400  # tomllib reads integers of any length
    with pytest.raises(ScenarioError) as info:
        parse_scenario(raw)
    assert info.value.field == "gains.kp"
    assert "must lie within +-1e+12 (got an integer of 401 digits)" in str(info.value)


@pytest.mark.fast
def test_gain_condition_is_the_lyapunov_closed_form():
    """κ = ‖A‖₂‖P_I‖₂ from the closed form equals the norms of a numeric A and P."""
    from flnn_sym.design.lyapunov_design import solve_lyapunov
    from flnn_sym.scenario import Gains, gain_condition, state_matrices

    for kp, kv in ((4.0, 16.0), (100.0, 20.0), (0.5, 0.3)):
        A, _ = state_matrices(Gains(kp=kp, kv=kv))
        P = solve_lyapunov(A, np.eye(4))
        assert gain_condition(kp, kv) == pytest.approx(
            np.linalg.norm(A, 2) * np.linalg.norm(P, 2), rel=1e-9)
    assert gain_condition(1e300, 1e300) == float("inf")


@pytest.mark.fast
def test_gain_condition_limit_keeps_the_residual_inside_the_tolerance():
    """The derivation of GAIN_CONDITION_MAX: c·eps·κ_max within LYAP_RTOL with c = 2."""
    from flnn_sym.scenario import GAIN_CONDITION_MAX, LYAP_RTOL

    assert 2 * np.finfo(float).eps * GAIN_CONDITION_MAX <= LYAP_RTOL / 2


def test_gains_at_the_condition_limit_solve_to_the_tolerance():
    """Gains just inside the limit, over five decades, pass solve_lyapunov's residual check."""
    from flnn_sym.design.lyapunov_design import solve_lyapunov
    from flnn_sym.scenario import GAIN_CONDITION_MAX, Gains, gain_condition, state_matrices

    accepted = 0
    for kp in np.logspace(-3, 3, 13):
        for kv in np.logspace(-3, 3, 13):
            if gain_condition(kp, kv) <= GAIN_CONDITION_MAX:
                A, _ = state_matrices(Gains(kp=kp, kv=kv))
                for Q in (np.eye(4), np.diag([1e3, 1.0, 1e-3, 10.0])):
                    solve_lyapunov(A, Q)  # raises when the residual exceeds 1e-12
                accepted += 1
    assert accepted >= 20


def test_gains_are_judged_by_the_residual_p_attains(tmp_path):
    """k_p = 400, k_v = 40 is ill-conditioned (κ = 2035 > GAIN_CONDITION_MAX) but P solves to
    a residual far inside the tolerance: accepted, and the design attains it too."""
    from flnn_sym.design.lyapunov_design import lyapunov_design
    from flnn_sym.scenario import GAIN_CONDITION_MAX, LYAP_RTOL, gain_condition

    text = edit(edit(_canonical_text(), "gains", "kp", "400.0"), "gains", "kv", "40.0")
    scenario = load_text(tmp_path, text)
    assert gain_condition(400.0, 40.0) > GAIN_CONDITION_MAX
    design = lyapunov_design(scenario)
    assert design.residual <= LYAP_RTOL / 10
    assert np.all(np.linalg.eigvalsh(design.P) > 0)


@pytest.mark.fast
def test_lyapunov_residual_is_exact():
    """The exact residual sees what floating point hides, and a P off by 1e-9 fails it."""
    from flnn_sym.design.lyapunov_design import solve_lyapunov
    from flnn_sym.scenario import LYAP_RTOL, Gains, lyapunov_residual, state_matrices

    A, _ = state_matrices(Gains(kp=4.0, kv=1e-8))
    Q = 10.0 * np.eye(4)
    with pytest.raises(ValueError, match="Lyapunov residual 1.25e-09 exceeds 1e-12"):
        solve_lyapunov(A, Q)
    A, _ = state_matrices(Gains(kp=4.0, kv=16.0))
    P = solve_lyapunov(A, Q)
    assert lyapunov_residual(A, P, Q) <= LYAP_RTOL
    assert lyapunov_residual(A, P * (1 + 1e-9), Q) > 1e-10
    assert lyapunov_residual(A, np.zeros((4, 4)), Q) == 1.0    # exactly ||Q|| / ||Q||
    assert lyapunov_residual(A, P, np.zeros((4, 4))) == float("inf")


@pytest.mark.parametrize(("section", "key", "value", "field", "rule"), BAD_VALUES,
                         ids=[f"{f}:{r}" for _, _, _, f, r in BAD_VALUES])
def test_rule(tmp_path, section, key, value, field, rule):
    assert_rejected(tmp_path, edit(_canonical_text(), section, key, value), field, rule)


def test_edit_helper_changes_only_what_it_is_told(tmp_path, paper_scenario):
    """The helper itself: an edit that keeps a valid value loads the changed scenario."""
    text = edit(_canonical_text(), "gains", "kp", "5.0")
    assert load_text(tmp_path, text) == dataclasses.replace(
        paper_scenario, gains=dataclasses.replace(paper_scenario.gains, kp=5.0))


def test_rbf_with_centers_and_widths_loads(tmp_path):
    """The rbf branch accepts a complete network, so the 'rbf without centers' case above
    fails for the missing key and not for the activation."""
    text = edit(_canonical_text(), "flnn", "activation", '"rbf"')
    text = edit(text, "flnn", "neurons", "2")
    text = edit(text, "flnn", "centers", "[" + ", ".join(["[" + ", ".join(["0.0"] * 9) + "]"] * 2)
                + "]")
    text = edit(text, "flnn", "widths", "[1.0, 2.0]")
    text = edit(text, "theorem1", "F", "[20.0, 20.0]")
    scenario = load_text(tmp_path, text)
    assert scenario.flnn.activation == "rbf" and scenario.flnn.widths == (1.0, 2.0)
    assert_rejected(tmp_path, edit(text, "flnn", "centers", None), "flnn.centers",
                    "is required for activation = 'rbf'")
    assert_rejected(tmp_path, edit(text, "flnn", "widths", "[1.0, 0.0]"), "flnn.widths[1]",
                    "must be positive")


def test_full_symmetric_positive_definite_matrix_is_accepted(tmp_path):
    text = edit(_canonical_text(), "theorem1", "Q", "[[10.0, 1.0, 0.0, 0.0], [1.0, 10.0, 0.0, "
                "0.0], [0.0, 0.0, 10.0, 0.0], [0.0, 0.0, 0.0, 10.0]]")
    Q = load_text(tmp_path, text).matrix("theorem1.Q")
    assert Q[0, 1] == Q[1, 0] == 1.0
    scalar = edit(_canonical_text(), "theorem2", "Gamma", "5.0")
    np.testing.assert_array_equal(load_text(tmp_path, scalar).matrix("theorem2.Gamma"),
                                  5.0 * np.eye(5))


def test_unknown_table(tmp_path):
    assert_rejected(tmp_path, _canonical_text() + "\n[robot.ture]\nm1 = 0.8\n", "robot.ture",
                    "is not a known key")


@pytest.mark.parametrize("section", ["simulation", "gains", "robot.nominal"])
def test_missing_table(tmp_path, section):
    assert_rejected(tmp_path, delete_section(_canonical_text(), section), section, "is required")


def test_invalid_toml(tmp_path):
    assert_rejected(tmp_path, "name = \n", "--scenario", "must be valid TOML")


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "no-such-file.toml")
    assert info.value.field == "--scenario"
    assert "must name a readable UTF-8 file" in str(info.value)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(ScenarioError, match="must name a readable UTF-8 file"):
        load_scenario(tmp_path)


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(_canonical_text().replace("paper", "p\xe4per").encode("latin-1"))
    with pytest.raises(ScenarioError, match="must name a readable UTF-8 file"):
        load_scenario(path)


# --------------------------------------------------------------------------- via the CLI
CLI_CASES = [
    ("negative mass", lambda t: edit(t, "robot.true", "m1", "-0.8"), "robot.true.m1"),
    ("typo", lambda t: edit(t, "gains", "kpp", "4.0"), "gains.kpp"),
    ("invalid TOML", lambda t: t + "[[[\n", "--scenario"),
    ("injection", lambda t: edit(t, "trajectory", "q_d",
                                 "[\"__import__('os').system('x')\", \"0\"]"),
     "trajectory.q_d[0]"),
]


@pytest.mark.parametrize(("label", "make", "field"), CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_bad_scenario(tmp_path, label, make, field):
    path = tmp_path / "bad.toml"
    path.write_text(make(_canonical_text()), encoding="utf-8")
    result = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "scenario", "show",
                             "--scenario", str(path)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("flnn-sym: error:"), result.stderr
    assert f"'{field}'" in lines[0]
    assert "Traceback" not in result.stderr
    assert result.stdout == ""


def test_cli_missing_scenario_file(tmp_path):
    result = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "scenario", "show",
                             "--scenario", str(tmp_path / "missing.toml")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith("flnn-sym: error:") and "Traceback" not in result.stderr


@pytest.mark.parametrize("changes", [{"lc2": 0.0, "I2": 0.0}, {"lc1": 0.0, "I1": 0.0}])
def test_singular_inertia_matrix_is_rejected(changes, tmp_path):
    """An arm whose M(q) is singular for some q2 (det at q2 = 0 vanishes) is bad input."""
    import tomllib

    from flnn_sym.scenario import ScenarioError, default_scenario_path, parse_scenario

    raw = tomllib.loads(default_scenario_path().read_text())
    raw["robot"]["true"].update(changes)
    for key, value in changes.items():
        raw["robot"]["uncertainty"][key] = [value, max(value, 1.0) if key.startswith("l")
                                            else value]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(raw)
    assert info.value.field == "robot.true"
    assert "positive definite inertia matrix" in str(info.value)


@pytest.mark.fast
@pytest.mark.parametrize(("key", "field"), [("", "''"), ("a\nb", "'a\\nb'"), ("x y", "'x y'")])
def test_an_odd_unknown_key_is_named_on_one_line(key, field):
    raw = tomllib.loads(_canonical_text())
    raw["gains"][key] = 1.0
    with pytest.raises(ScenarioError) as info:
        parse_scenario(raw)
    assert info.value.field == f"gains.{field}"
    assert "is not a known key" in str(info.value) and "\n" not in str(info.value)


HEAVY_LIBRARIES = ("casadi", "control", "sympy", "scipy", "matplotlib", "dask")
"""Imported where they are used, never by ``import flnn_sym.cli`` (issue 10: ``flnn-sym
--help`` took 3.9 s, 3.0 s of it importing python-control)."""


@pytest.mark.fast
def test_the_command_line_imports_no_heavy_library():
    code = ("import sys, flnn_sym, flnn_sym.cli, flnn_sym.scenario; "
            f"print(' '.join(m for m in {HEAVY_LIBRARIES!r} if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, check=True)
    assert result.stdout.strip() == "", f"imported at start-up: {result.stdout}"
    result = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "--help"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and "derive" in result.stdout


@pytest.mark.fast
def test_lazy_reexports_resolve_to_the_stage_objects():
    import flnn_sym
    from flnn_sym import caches, scenario
    from flnn_sym.certify import inertia
    from flnn_sym.design import controller

    assert flnn_sym.load_scenario is scenario.load_scenario
    assert flnn_sym.inertia_bounds is inertia.inertia_bounds
    assert flnn_sym.controller_design is controller.controller_design
    assert flnn_sym.clear_caches is caches.clear_caches
    assert set(flnn_sym.__all__) <= set(dir(flnn_sym))
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        flnn_sym.not_a_name  # noqa: B018


# --------------------------------------------------------------------------- actuators, deployment
def test_limits_default_when_sections_absent():
    """Without [actuators] and [deployment] there is no torque limit and the rate is 1 kHz."""
    text = delete_section(delete_section(_canonical_text(), "actuators"), "deployment")
    scenario = parse_scenario(tomllib.loads(text))
    assert scenario.actuators.tau_max == (float("inf"), float("inf"))
    assert scenario.deployment.rate_hz == 1000.0
    # an unlimited joint round-trips as TOML's inf
    assert parse_scenario(tomllib.loads(scenario_to_toml(scenario))) == scenario


def test_limits_shown_and_round_tripped(paper_scenario):
    text = scenario_to_toml(paper_scenario)
    assert "[actuators]" in text and "[deployment]" in text
    mixed = dataclasses.replace(paper_scenario, actuators=dataclasses.replace(
        paper_scenario.actuators, tau_max=(80.0, float("inf"))),
        deployment=dataclasses.replace(paper_scenario.deployment, rate_hz=4000.0))
    assert parse_scenario(tomllib.loads(scenario_to_toml(mixed))) == mixed


@pytest.mark.fast
@pytest.mark.parametrize(("section", "key", "value", "field"), [
    ("actuators", "tau_max", "[-1.0, 50.0]", "actuators.tau_max[0]"),
    ("actuators", "tau_max", "[50.0, 0.0]", "actuators.tau_max[1]"),
    ("actuators", "tau_max", "[50.0]", "actuators.tau_max"),
    ("actuators", "tau_max", "50.0", "actuators.tau_max"),
    ("actuators", "tau_max", '["a", 1.0]', "actuators.tau_max[0]"),
    ("actuators", "tau_max", "[nan, 1.0]", "actuators.tau_max[0]"),
    ("actuators", "tau_max", "[-inf, 1.0]", "actuators.tau_max[0]"),
    ("actuators", "peak", "1.0", "actuators.peak"),
    ("deployment", "rate_hz", "0.0", "deployment.rate_hz"),
    ("deployment", "rate_hz", "1e8", "deployment.rate_hz"),
    ("deployment", "rate_hz", "true", "deployment.rate_hz"),
    ("deployment", "rate_hz", "600000.0", "deployment.rate_hz"),   # 1.2e7 steps in 20 s
])
def test_limits_rejected(section, key, value, field):
    """A bad limit is one ScenarioError naming the field (the CLI's exit 2)."""
    text = edit(_canonical_text(), section, key, value)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(tomllib.loads(text))
    assert info.value.field == field
    assert "\n" not in str(info.value)


@pytest.mark.fast
def test_limits_bad_value_exits_2(tmp_path, capsys):
    from flnn_sym.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(edit(_canonical_text(), "actuators", "tau_max", "[0.0, 5.0]"),
                    encoding="utf-8")
    assert main(["scenario", "show", "--scenario", str(path)]) == 2
    assert "actuators.tau_max[0]" in capsys.readouterr().err


# --------------------------------------------------------------------------- past the rules
# Each was accepted by the rules above and then crashed downstream with a traceback: the
# Lyapunov solve (simulate, codegen, verify), the memory of a run, TOML's recursive parser.
ACCEPTED_THEN_CRASHED = [
    ("theorem1", "Q", "1e-300", "theorem1.Q", "must have every eigenvalue >= 1e-12"),
    ("theorem1", "Q", "1e-320", "theorem1.Q", "must have every eigenvalue >= 1e-12"),
    ("theorem1", "Q", "[1e12, 1e-12, 1e12, 1e-12]", "theorem1.Q",
     "must keep the Lyapunov solve meaningful"),
    ("theorem1", "Q", "[1e12, 1e-12, 1.0, 1.0]", "theorem1.Q",
     "lambda_max(Q)/lambda_min(Q) <= 1e+10"),
    ("theorem1", "F", "1e-300", "theorem1.F", "must have every eigenvalue >= 1e-12"),
    ("theorem2", "Gamma", "[5.0, 5.0, 1e-13, 5.0, 5.0]", "theorem2.Gamma",
     "must have every eigenvalue >= 1e-12"),
    ("trajectory", "q_d", '["sqrt(t)", "0"]', "trajectory.q_d[0]", "dq_d = inf at t = 0"),
    ("trajectory", "q_d", '["0", "t^1.5"]', "trajectory.q_d[1]", "ddq_d = inf at t = 0"),
    ("trajectory", "q_d", '["sqrt(1 - t)", "0"]', "trajectory.q_d[0]", "q_d = nan at t = "),
    ("trajectory", "q_d", '["exp(2*t)", "0"]', "trajectory.q_d[0]", "within +-1e+12"),
    ("trajectory", "tau_d", '["0", "1/(t - 20)"]', "trajectory.tau_d[1]", "at t = 20"),
]


def _t10_dt(dt: str) -> str:
    return edit(edit(_canonical_text(), "simulation", "t_final", "10.0"), "simulation", "dt",
                dt)


@pytest.mark.fast
@pytest.mark.parametrize(("section", "key", "value", "field", "rule"), ACCEPTED_THEN_CRASHED,
                         ids=[f"{c[3]}={c[2]}" for c in ACCEPTED_THEN_CRASHED])
def test_a_value_that_crashed_downstream_is_rejected_by_a_named_rule(tmp_path, section, key, value,
                                                            field, rule):
    assert_rejected(tmp_path, edit(_canonical_text(), section, key, value), field, rule)


@pytest.mark.fast
def test_the_memory_of_a_run_is_bounded_before_it_is_allocated(tmp_path):
    """t_final = 10 s at dt = 1e-6 s passed the sample limit (1e7) and then allocated
    3.8 GiB; 2e6 samples (816 MB) are still accepted."""
    from flnn_sym.scenario import MAX_RUN_BYTES, run_bytes

    err = assert_rejected(tmp_path, _t10_dt("1e-6"), "simulation.dt",
                          "must keep the stored samples of a run within 1 GiB")
    assert "10000001 samples of 408 bytes" in str(err)
    assert run_bytes(9, 10_000_001) > MAX_RUN_BYTES >= run_bytes(9, 2_000_001)
    assert load_text(tmp_path, edit(_canonical_text(), "simulation", "dt", "1e-5"))


@pytest.mark.fast
def test_run_bytes_counts_the_state_and_outputs_of_the_largest_closed_loop(paper_scenario):
    """The bound's sizes are those of the real closed loop (state and every output)."""
    from flnn_sym.design.controller import CONTROLLERS, controller_functions, state_size
    from flnn_sym.scenario import run_bytes

    for n in (1, 9, 200):
        flnn = dataclasses.replace(paper_scenario.flnn, neurons=n,
                                   input_weights=tuple((0.1,) * 9 for _ in range(n)))
        largest = 0
        for controller in CONTROLLERS:
            fns = controller_functions(controller, flnn, paper_scenario.trajectory)
            outputs = sum(fns.outputs.numel_out(i) for i in range(fns.outputs.n_out()))
            largest = max(largest, 1 + state_size(controller, n) + outputs)
        assert run_bytes(n, 1000) == 8 * 1000 * largest


def test_the_lyapunov_condition_limit_keeps_the_residual_below_lambda_min_Q():
    """The derivation of LYAPUNOV_CONDITION_MAX: at κ·cond(Q) = 1e10 the float solve's
    residual stays below 3.4e-6·λ_min(Q) (Q diagonal per joint, the worst shape measured),
    and −(AᵀP + PA) is positive definite; at 1e24 (Q = diag(1e12, 1e-12, 1e12, 1e-12)) P is not."""
    import control

    from flnn_sym.scenario import LYAPUNOV_CONDITION_MAX, Gains, gain_condition, state_matrices

    for kp, kv in ((4.0, 16.0), (0.01, 0.1), (400.0, 80.0), (1.0, 0.01)):
        kappa = gain_condition(kp, kv)
        cond = LYAPUNOV_CONDITION_MAX / kappa
        A, _ = state_matrices(Gains(kp=kp, kv=kv))
        for Q in (np.diag([cond, 1.0, cond, 1.0]), np.diag([1.0, cond, 1.0, cond]),
                  np.diag([cond, cond, 1.0, 1.0])):
            P = np.asarray(control.lyap(A.T, Q))
            P = 0.5 * (P + P.T)
            residual = np.linalg.norm(A.T @ P + P @ A + Q, 2)
            assert residual <= 3.4e-6 * 1.0, (kp, kv, residual)
            assert np.linalg.eigvalsh(-(A.T @ P + P @ A)).min() > 0
    A, _ = state_matrices(Gains(kp=4.0, kv=16.0))
    P = np.asarray(control.lyap(A.T, np.diag([1e12, 1e-12, 1e12, 1e-12])))
    assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() <= 0


@pytest.mark.fast
@pytest.mark.parametrize(("label", "text"), [
    ("5000 nested arrays", "x = " + "[" * 5000 + "]" * 5000 + "\n"),
    ("3000 nested inline tables", "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n"),
    ("33 nested arrays", "x = " + "[" * 33 + "]" * 33 + "\n"),
])
def test_deeply_nested_toml_is_rejected_before_it_is_parsed(tmp_path, label, text):
    err = assert_rejected(tmp_path, text + _canonical_text(), "--scenario",
                          "must nest arrays and inline tables at most 32 deep")
    assert "bad.toml" in str(err)


@pytest.mark.fast
def test_nesting_is_measured_outside_strings_and_comments(tmp_path):
    """Brackets in strings and comments do not count: 40 of them still load."""
    brackets = "[" * 40
    text = edit(_canonical_text(), "", "description",
                f'"{brackets}"   # {brackets}')
    assert load_text(tmp_path, text).description == brackets


@pytest.mark.fast
def test_deeply_nested_dotted_keys_are_rejected_without_recursion(tmp_path):
    """Dotted keys nest tables without TOML recursion; the document is measured
    iteratively, and the message quotes no more than three levels of the value."""
    text = edit(_canonical_text(), "gains", "kp." + ".".join(["a"] * 5000), "1")
    text = text.replace("\nkp = 4.0\n", "\n")
    assert_rejected(tmp_path, text, "gains.kp", "must nest arrays and tables at most 32 deep")


@pytest.mark.fast
def test_an_integer_beyond_python_s_conversion_limit_is_invalid_toml(tmp_path):
    """tomllib raises a plain ValueError for an integer of more than 4300 digits."""
    assert_rejected(tmp_path, edit(_canonical_text(), "gains", "kp", "9" * 5000), "--scenario",
                    "must be valid TOML")
    raw = tomllib.loads(_canonical_text())
    raw["verify"]["samples"] = 10**5000
    with pytest.raises(ScenarioError) as info:
        parse_scenario(raw)
    assert "an integer of 5001 digits" in str(info.value)


@pytest.mark.fast
def test_scenario_from_toml_names_bad_toml_as_field_toml():
    from flnn_sym.scenario import scenario_from_toml

    for text in ("name = [", "x = " + "[" * 100 + "]" * 100):
        with pytest.raises(ScenarioError) as info:
            scenario_from_toml(text)
        assert info.value.field == "toml" and "\n" not in str(info.value)


# --------------------------------------------------------------------------- imports
def _import_graph(package_dir):
    """Module → the package modules it imports when it runs: every ``import`` and ``from``
    (inside functions too, ``if TYPE_CHECKING:`` blocks aside), and the parent packages an
    import of a submodule runs first."""
    import ast
    from pathlib import Path

    root = Path(package_dir).parent
    modules = {}
    for path in Path(package_dir).rglob("*.py"):
        parts = list(path.relative_to(root).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        typing_only = {id(node) for block in ast.walk(tree) if isinstance(block, ast.If)
                       and "TYPE_CHECKING" in ast.unparse(block.test)
                       for node in ast.walk(block)}
        base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(tree):
            if id(node) in typing_only or not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                stem = node.module or ""
                if node.level:
                    stem = ".".join(base[:len(base) - node.level + 1] + [stem]).strip(".")
                targets = [stem] + [f"{stem}.{alias.name}" for alias in node.names]
            for target in targets:
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                while target and target != name and not name.startswith(target + "."):
                    graph[name].add(target)
                    target = target.rpartition(".")[0]
    return graph


def _cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while not component or w != v:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
            if len(component) > 1:
                found.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@pytest.mark.fast
def test_the_scenario_is_in_no_import_cycle():
    """No module of flnn_sym.scenario lies on an import cycle (the design and the trajectory
    import the scenario, never the other way round), and the finder sees a planted cycle."""
    from pathlib import Path

    import flnn_sym

    graph = _import_graph(Path(flnn_sym.__file__).parent)
    assert {"flnn_sym.scenario.parse", "flnn_sym.design.lyapunov_design"} <= set(graph)
    assert "flnn_sym.scenario" in graph["flnn_sym.design.lyapunov_design"]
    on_cycles = [c for c in _cycles(graph) if any(m.startswith("flnn_sym.scenario") or m in (
        "flnn_sym.trajectory", "flnn_sym.design.lyapunov_design") for m in c)]
    assert not on_cycles, on_cycles
    graph["flnn_sym.scenario.run"].add("flnn_sym.design.lyapunov_design")   # the old edge
    assert any("flnn_sym.scenario" in c for c in _cycles(graph))
