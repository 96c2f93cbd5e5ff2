"""Tests of flnn_sym/expressions.py: the whitelisting parser and the SymPy → CasADi crossing."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from tolerances import NUMERIC_ATOL, NUMERIC_RTOL

from flnn_sym.expressions import ExpressionError, T, parse_time_expression, to_casadi

t = T
VALID = [
    ("sin(pi*t)^2", sp.sin(sp.pi * t) ** 2),
    ("sin(pi*t)**2", sp.sin(sp.pi * t) ** 2),
    ("2*cos(0.5*pi*t)", 2 * sp.cos(sp.pi * t / 2)),
    ("cos(t)", sp.cos(t)),
    ("-sin(t)", -sp.sin(t)),
    ("+t", t),
    ("1", sp.Integer(1)),
    ("0.25", sp.Rational(1, 4)),
    ("1e-3*t", t / 1000),
    ("t^2 - 3*t + 1/2", t**2 - 3 * t + sp.Rational(1, 2)),
    ("2^3", sp.Integer(8)),
    ("t^-1 * 0 + exp(-t)", sp.exp(-t)),
    ("sqrt(1 + t^2)", sp.sqrt(1 + t**2)),
    ("log(2 + t)", sp.log(2 + t)),
    ("e^2*t", sp.exp(2) * t),
    ("tanh(t) + atan(t) + sinh(t) + cosh(t) + tan(t)",
     sp.tanh(t) + sp.atan(t) + sp.sinh(t) + sp.cosh(t) + sp.tan(t)),
    ("asin(t/2) + acos(t/2)", sp.asin(t / 2) + sp.acos(t / 2)),
    ("(t)", t),
    ("  t  ", t),
    ("t**10", t**10),
]


@pytest.mark.parametrize(("text", "expected"), VALID, ids=[v[0] for v in VALID])
def test_valid_expressions(text, expected):
    expr = parse_time_expression(text)
    assert sp.simplify(expr - expected) == 0
    assert expr.free_symbols <= {T}


def test_caret_is_power_not_xor():
    """In Python 2 ^ 3 is 1 (xor); in a scenario it is 8."""
    assert parse_time_expression("2^3") == 8
    assert parse_time_expression("t^2") == t**2


def test_floats_become_exact_rationals():
    assert parse_time_expression("0.5") == sp.Rational(1, 2)
    assert parse_time_expression("0.1") == sp.Rational(1, 10)


REJECTED = [
    # code injection
    "__import__('os').system('x')",
    "__import__",
    "eval('1')",
    "exec('x = 1')",
    "open('/etc/passwd')",
    "t.__class__",
    "t.__class__.__bases__[0].__subclasses__()",
    "sin.__globals__",
    "pi.evalf()",
    "(lambda: 1)()",
    "lambda t: t",
    "[t for t in (1, 2)]",
    "(t for t in (1,))",
    "{t: 1 for t in (1,)}",
    "[t][0]",
    "t[0]",
    "'t'",
    '"abc"',
    "b'x'",
    "f'{t}'",
    "sin(x=t)",
    "sin(t, t)",
    "sin(*[t])",
    "sin()",
    # unknown names and functions
    "x",
    "T",
    "time",
    "print(t)",
    "Abs(t)",
    "sympify('t')",
    # not an arithmetic expression
    "t if t else 1",
    "t < 1",
    "t and 1",
    "not t",
    "~t",
    "t // 2",
    "t % 2",
    "t @ t",
    "(t, t)",
    "t; t",
    "t = 1",
    "t := 1",
    "True",
    "None",
    "...",
    "1j",
    "",
    "   ",
    # huge exponents, huge numbers, non-constant exponents
    "t**1000000",
    "t^1000000",
    "2**t",
    "t**(-11)",
    "((t**10)**10)**10",
    "((((((((9**10)**10)**10)**10)**10)**10)**10)**10)",
    "((((((((9*t)**10)**10)**10)**10)**10)**10)**10)",
    "1" + "0" * 350,
    "t*1e300*1e300",
    "1e999",
    # not finite or not real
    "1/t",
    "log(t)",
    "sqrt(t - 1)",
    "1/(1 - 1)",
    "acos(2)*t",
    "t**sqrt(-1)",
    "exp(1000)",
    # over-long input and deep nesting
    "t+" * 200 + "t",
    "(" * 300 + "t" + ")" * 300,
    "-" * 250 + "t",
    "+".join(["t"] * 150),
    "sin(" * 100 + "t" + ")" * 100,
    # bytes that are not source
    "t\x00",
    "t\nimport os",
]


@pytest.mark.parametrize("text", REJECTED, ids=[repr(r[:30]) for r in REJECTED])
def test_rejected(text):
    with pytest.raises(ExpressionError):
        parse_time_expression(text)


def test_non_string_rejected():
    with pytest.raises(ExpressionError, match="expected a string"):
        parse_time_expression(3.0)  # type: ignore[arg-type]


def test_injection_runs_nothing(tmp_path, monkeypatch):
    """The rejected texts above are rejected before anything runs: no file appears."""
    marker = tmp_path / "ran"
    monkeypatch.chdir(tmp_path)
    for text in (f"open('{marker}', 'w')", f"__import__('pathlib').Path('{marker}').touch()"):
        with pytest.raises(ExpressionError):
            parse_time_expression(text)
    assert not marker.exists()


def test_messages_are_one_line_and_specific():
    cases = {"x": "unknown name 'x'", "print(t)": "function 'print' is not allowed",
             "t**1000000": "exponents must lie in [-10, 10]",
             "t+" * 200 + "t": "longer than 400 characters", "-" * 250 + "t": "more than 200"}
    for text, fragment in cases.items():
        with pytest.raises(ExpressionError) as info:
            parse_time_expression(text)
        assert fragment in str(info.value) and "\n" not in str(info.value)


# --------------------------------------------------------------------------- to_casadi
_UNARY = [sp.sin, sp.cos, sp.tanh, sp.atan, sp.exp, lambda x: sp.sqrt(1 + x**2),
          lambda x: sp.log(2 + x**2), lambda x: sp.Abs(x), lambda x: sp.sinh(x / 3),
          lambda x: sp.cosh(x / 3), lambda x: sp.asin(sp.tanh(x)), lambda x: sp.tan(x / 4)]


def _random_expression(rng: np.random.Generator, symbols: list[sp.Symbol], depth: int):
    """A random expression that is finite for arguments of moderate size."""
    if depth == 0 or rng.random() < 0.2:
        if rng.random() < 0.6:
            return symbols[rng.integers(len(symbols))]
        return sp.Rational(int(rng.integers(-9, 10)), int(rng.integers(1, 5)))
    kind = rng.integers(6)
    a = _random_expression(rng, symbols, depth - 1)
    if kind == 0:
        return _UNARY[rng.integers(len(_UNARY))](a)
    b = _random_expression(rng, symbols, depth - 1)
    if kind == 1:
        return a + b
    if kind == 2:
        return a - b
    if kind == 3:
        return a * b
    if kind == 4:
        return a / (2 + sp.sin(b))
    return a ** int(rng.integers(-2, 4)) if a != 0 else b


def test_to_casadi_agrees_with_sympy(rng):
    x, y, z = sp.symbols("x y z", real=True)
    cx, cy, cz = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("z")
    mapping = {x: cx, y: cy, z: cz}
    compared = 0
    for _ in range(60):
        expr = _random_expression(rng, [x, y, z], depth=4)
        fn = ca.Function("f", [cx, cy, cz], [to_casadi(expr, mapping)])
        for point in rng.uniform(0.3, 1.5, (5, 3)):
            exact = complex(expr.subs(dict(zip((x, y, z), point, strict=True))).evalf(30))
            if not np.isfinite(exact.real) or exact.imag != 0:
                continue  # a random 1/0 or 0**-1; the CasADi value is then inf or nan too
            value = float(fn(*point))
            np.testing.assert_allclose(value, exact.real, rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL,
                                       err_msg=str(expr))
            compared += 1
    assert compared > 200


def test_to_casadi_on_parsed_scenario_expressions(paper_scenario, rng):
    ct = ca.SX.sym("t")
    for text in paper_scenario.trajectory.q_d + paper_scenario.trajectory.tau_d:
        expr = parse_time_expression(text)
        fn = ca.Function("f", [ct], [to_casadi(expr, {T: ct})])
        for value in rng.uniform(-10, 10, 20):
            np.testing.assert_allclose(float(fn(value)), float(expr.subs(T, value)),
                                       rtol=NUMERIC_RTOL, atol=NUMERIC_ATOL)


@pytest.mark.parametrize("power", [2, 3, 5, 10, -3])
def test_to_casadi_integer_powers_generate_no_pow_call(power):
    """Docstring of to_casadi: integer powers become multiplications in generated C."""
    x = sp.Symbol("x", real=True)
    cx = ca.SX.sym("x")
    fn = ca.Function("f", [cx], [to_casadi(x**power, {x: cx})])
    generator = ca.CodeGenerator("f.c")
    generator.add(fn)
    assert "pow(" not in generator.dump()
    np.testing.assert_allclose(float(fn(1.7)), 1.7**power, rtol=NUMERIC_RTOL)


def test_to_casadi_rejects_unknown_symbols_and_nodes():
    x, y = sp.symbols("x y", real=True)
    with pytest.raises(ValueError, match="no CasADi counterpart"):
        to_casadi(x + y, {x: ca.SX.sym("x")})
    with pytest.raises(ValueError, match="cannot translate"):
        to_casadi(sp.gamma(x), {x: ca.SX.sym("x")})


@pytest.mark.parametrize(("text", "expected"), [
    ("2*t^2", 2 * t**2),
    ("t^2/2", t**2 / 2),
    ("-t^2", -(t**2)),
    ("2^3^2", sp.Integer(512)),
    ("2*cos(t)^2 + 1", 2 * sp.cos(t) ** 2 + 1),
    ("t^2 - 3*t + 1/2", t**2 - 3 * t + sp.Rational(1, 2)),
])
def test_caret_has_the_precedence_of_power(text, expected):
    """Python's ^ binds more loosely than * and +; read as xor's precedence, 2*t^2 would be
    (2t)² and t^2 - 3*t would be t^(2 - 3t)."""
    assert sp.expand(parse_time_expression(text) - expected) == 0
    assert parse_time_expression(text) == parse_time_expression(text.replace("^", "**"))
