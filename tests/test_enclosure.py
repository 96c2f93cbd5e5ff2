"""The validated integration of flnn_sym.enclosure: enclosures hold the true solutions."""

from __future__ import annotations

import argparse
import base64
import copy
import json

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from flnn_sym.design.controller import controller_design, initial_state
from flnn_sym.enclosure.arguments import add_arguments
from flnn_sym.enclosure.certificate import certificate_of, check_certificate
from flnn_sym.enclosure.command import run
from flnn_sym.enclosure.integrate import IntegrationSettings, enclose_program
from flnn_sym.enclosure.lohner import LohnerSet, ProgramStepper
from flnn_sym.enclosure.native import TaylorEvaluator
from flnn_sym.enclosure.program import UnsupportedOperation, program_of
from flnn_sym.enclosure.run import EnclosureInputError, enclose_run
from flnn_sym.proof.intervals import Interval
from flnn_sym.scenario import load_scenario

pytestmark = pytest.mark.needs("gcc")

T_LOOP = 0.004
"""Horizon of the closed-loop enclosure the tests share (its start holds the first-order
steps of Ŵ(0) = 0 and the Taylor steps after them). [s]"""


def _stepper(fn: ca.Function, order: int = 10) -> ProgramStepper:
    return ProgramStepper(TaylorEvaluator(program_of(fn)), order=order, jacobian_order=order)


def _linear():
    a = np.array([[-0.5, 2.0], [-2.0, -0.5]])
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 2)
    return a, ca.Function("lin", [t, x], [ca.mtimes(ca.DM(a), x), x[0] * 1.0])


@pytest.mark.fast
def test_linear_ode_enclosure_holds_the_exact_solution():
    a, fn = _linear()
    box = Interval(np.array([0.99, -0.01]), np.array([1.01, 0.01]))
    raw = enclose_program(_stepper(fn), LohnerSet.from_box(0.0, box), 3.0,
                          IntegrationSettings(order=10, max_step=0.1))
    assert raw.breakdown is None and raw.final.t == 3.0
    corners = [np.array([u, v]) for u in (0.99, 1.01) for v in (-0.01, 0.01)] + \
        [np.array([1.0, 0.0])]
    for rec in raw.steps:
        end = rec.t + rec.h
        for x0 in corners:
            exact = scipy.linalg.expm(a * end) @ x0
            assert np.all(rec.end.lo <= exact) and np.all(exact <= rec.end.hi), end
    # the set itself shrinks like exp(-0.5 t): Lohner's coordinates avoid the wrapping effect
    width = np.max(raw.final.box.hi - raw.final.box.lo)
    assert width < 0.02 * np.exp(-0.5 * 3.0) * 1.5 + 1e-9


@pytest.mark.fast
def test_unstable_ode_stops_with_the_time_and_the_component():
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 1)
    fn = ca.Function("grow", [t, x], [50.0 * x, x])
    box = Interval(np.array([1.0 - 1e-6]), np.array([1.0 + 1e-6]))
    raw = enclose_program(_stepper(fn), LohnerSet.from_box(0.0, box), 1.0,
                          IntegrationSettings(order=10, width_limit=1.0))
    assert raw.breakdown is not None
    assert raw.breakdown.component == 0 and "exceeds the limit" in raw.breakdown.reason
    # the width 2e-6 exp(50 t) reaches 1 at t = ln(5e5)/50 = 0.262 s
    assert 0.2 < raw.breakdown.t < 0.27
    assert raw.final.t <= raw.breakdown.t + 1e-12


@pytest.mark.fast
def test_finite_time_blow_up_is_never_proved():
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 1)
    fn = ca.Function("riccati", [t, x], [x * x, x])    # x = 1/(1 - t): infinite at t = 1
    raw = enclose_program(_stepper(fn, 8), LohnerSet.from_box(0.0, Interval.point([1.0])), 2.0,
                          IntegrationSettings(order=8, width_limit=1e3, max_step=0.1))
    assert raw.breakdown is not None and raw.breakdown.t < 1.0
    for rec in raw.steps:
        end = rec.t + rec.h
        assert end < 1.0 and rec.end.lo[0] <= 1.0 / (1.0 - end) <= rec.end.hi[0]


@pytest.mark.fast
def test_kink_takes_first_order_steps_and_stays_enclosed():
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 1)
    fn = ca.Function("kink", [t, x], [ca.cos(t) - ca.fabs(x), x])   # x crosses 0 at a kink
    x0 = -0.3
    raw = enclose_program(_stepper(fn, 8), LohnerSet.from_box(0.0, Interval.point([x0])), 2.0,
                          IntegrationSettings(order=8, max_step=0.05))
    assert raw.breakdown is None
    assert any(r.kind == "first-order" for r in raw.steps)
    ends = [r.t + r.h for r in raw.steps]
    ref = solve_ivp(lambda tt, y: np.cos(tt) - np.abs(y), (0.0, 2.0), [x0], t_eval=ends,
                    rtol=1e-12, atol=1e-14, method="DOP853")
    for rec, value in zip(raw.steps, ref.y[0], strict=True):
        assert rec.end.lo[0] - 1e-10 <= value <= rec.end.hi[0] + 1e-10


@pytest.mark.fast
def test_unsupported_operation_is_named():
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 1)
    with pytest.raises(UnsupportedOperation, match="OP_ATAN"):
        program_of(ca.Function("f", [t, x], [ca.atan(x), x]))


@pytest.fixture(scope="module")
def paper():
    return load_scenario()


@pytest.fixture(scope="module")
def loop_result(paper):
    return enclose_run(paper, "thm2", t_final=T_LOOP, threads=2)


@pytest.fixture(scope="module")
def loop_certificate(loop_result):
    return json.loads(json.dumps(certificate_of(loop_result)))


@pytest.mark.slow
def test_closed_loop_enclosure_holds_an_independent_solution(paper, loop_result):
    assert loop_result.proved and loop_result.breakdown is None
    loop = loop_result.loop
    k = controller_design(paper).constants()
    p, d = paper.robot_true.vector(), np.ones(2)
    rhs = loop.rhs

    def f(t, s):
        return np.array(rhs(t, s, p, d, k)).ravel()

    ends = np.array([r.t + r.h for r in loop_result.steps])
    ref = solve_ivp(f, (0.0, T_LOOP), initial_state(paper, "thm2"), t_eval=ends,
                    method="DOP853", rtol=1e-12, atol=1e-14)
    assert ref.success
    for j, rec in enumerate(loop_result.steps):
        s = ref.y[:, j]
        slack = 1e-11 * (1 + np.abs(s))           # the reference's own error
        assert np.all(rec.end.lo - slack <= s) and np.all(s <= rec.end.hi + slack), rec.t
    # the bounds over [T/2, T] hold the reference's values on the step ends there
    late = ends >= T_LOOP / 2
    e = ref.y[0:2, late] - np.vstack([np.cos(ends[late]), -np.sin(ends[late])])
    for i in range(2):
        lo, hi = loop_result.max_abs_e[i]
        assert np.max(np.abs(e[i])) <= hi and lo <= hi
    assert loop_result.max_norm_x[0] <= loop_result.max_norm_x[1]


@pytest.mark.slow
def test_certificate_re_checks(loop_certificate):
    verdict = check_certificate(loop_certificate)
    assert verdict.ok, verdict.reason
    assert verdict.max_norm_x is not None


def _tamper_box(cert: dict, field: str, step: int, side: int, value_from: int) -> dict:
    bad = copy.deepcopy(cert)
    n, count = bad["state_size"], bad["steps"]["count"]
    arr = np.frombuffer(base64.b64decode(bad["steps"][field]), dtype="<f8").copy()
    arr = arr.reshape(count, 2, n)
    arr[step, side, 0] = arr[step, value_from, 0]     # shrink component 0 to one end
    bad["steps"][field] = base64.b64encode(arr.tobytes()).decode()
    return bad


@pytest.mark.slow
def test_tampered_end_box_is_refuted(loop_certificate):
    verdict = check_certificate(_tamper_box(loop_certificate, "end", 2, 1, 0))
    assert not verdict.ok and verdict.step == 2 and "does not hold" in verdict.reason


@pytest.mark.slow
def test_tampered_apriori_box_is_refuted(loop_certificate):
    verdict = check_certificate(_tamper_box(loop_certificate, "apriori", 1, 1, 0))
    assert not verdict.ok and verdict.step == 1 and "refuted" in verdict.reason


@pytest.mark.slow
def test_certificate_for_another_arm_is_refuted(loop_certificate):
    bad = copy.deepcopy(loop_certificate)
    bad["p"][0] = (float.fromhex(bad["p"][0]) * 1.01).hex()
    verdict = check_certificate(bad)
    assert not verdict.ok and "digest" in verdict.reason


@pytest.mark.slow
def test_tightened_claim_is_refuted(loop_certificate):
    bad = copy.deepcopy(loop_certificate)
    lo, hi = (float.fromhex(v) for v in bad["claims"]["max_norm_x"])
    bad["claims"]["max_norm_x"][1] = (lo + 0.5 * (hi - lo)).hex()
    verdict = check_certificate(bad)
    assert not verdict.ok and "max||x||" in verdict.reason


@pytest.mark.slow
def test_malformed_certificate_is_refuted_not_raised(loop_certificate):
    bad = copy.deepcopy(loop_certificate)
    bad["steps"]["end"] = "not base64!"
    assert not check_certificate(bad).ok
    assert not check_certificate({"format": "something else"}).ok


@pytest.mark.fast
def test_width_limit_gives_an_honest_breakdown(paper):
    result = enclose_run(paper, "thm2", t_final=0.01, width_limit=1e-13)
    assert not result.proved and result.max_norm_x is None
    summary = result.summary()
    assert summary["verdict"] == "not proved"
    assert summary["breakdown"]["component_name"] is not None
    assert "exceeds the limit" in summary["breakdown"]["reason"]
    assert 0.0 <= summary["breakdown"]["t"] < 0.01


@pytest.mark.fast
@pytest.mark.parametrize(("kwargs", "field"), [
    ({"controller": "pid"}, "controller"),
    ({"t_final": -1.0}, "t_final"),
    ({"t_final": float("nan")}, "t_final"),
    ({"t_final": 1e308}, "t_final"),
    ({"order": 1}, "order"),
    ({"order": 2.5}, "order"),
    ({"tolerance": 0.0}, "tolerance"),
    ({"width_limit": float("inf")}, "width_limit"),
    ({"threads": 0}, "threads"),
    ({"jacobian_order": 0}, "jacobian_order"),
])
def test_bad_input_names_the_field(paper, kwargs, field):
    controller = kwargs.pop("controller", "thm2")
    with pytest.raises(EnclosureInputError) as info:
        enclose_run(paper, controller, **kwargs)
    assert info.value.field == field and "\n" not in str(info.value)


@pytest.mark.fast
@pytest.mark.parametrize("argv", [["--t-final", "abc"], ["--order", "x"],
                                  ["--tolerance", "1e300"], ["--controller", "pid"],
                                  ["--scenario", "/nonexistent.toml"]])
def test_command_bad_input_exits_2_with_one_line(argv, capsys, tmp_path):
    args = add_arguments(argparse.ArgumentParser()).parse_args(argv + ["--out", str(tmp_path)])
    assert run(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("flnn-sym: error: ") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_command_writes_and_checks_a_certificate(tmp_path, capsys):
    out = tmp_path / "enc"
    args = add_arguments(argparse.ArgumentParser()).parse_args(
        ["--t-final", "0.004", "--out", str(out), "--quiet"])
    assert run(args) == 0
    assert {p.name for p in out.iterdir()} == {"summary.json", "certificate.json",
                                              "enclosure.png"}
    assert json.loads((out / "summary.json").read_text())["verdict"] == "proved"
    check = add_arguments(argparse.ArgumentParser()).parse_args(
        ["--check", str(out / "certificate.json")])
    assert run(check) == 0
    assert "certificate holds" in capsys.readouterr().out
