"""Issue 13: the law kernel's rewrites (shared reciprocals, no norm guards, constant factors
first) compute like hand-written C and give the same numbers and statuses."""

import subprocess

import casadi as ca
import numpy as np
import pytest
from tolerances import CODEGEN_RTOL

from flnn_sym.codegen.casadi_text import internal_kernels, warning_free
from flnn_sym.codegen.kernels import kernel_functions
from flnn_sym.codegen.rewrites import (
    calls_first,
    calls_scheduled_first,
    constant_factors_first,
    distributed_constants,
    shared_reciprocals,
    unguarded_norms,
)
from flnn_sym.design.controller import controller_design, controller_functions


def _divisions(fn: ca.Function, constants: int) -> tuple[int, int]:
    """(divisions or reciprocals by a value that depends on the signals, by a constant)."""
    signal: dict[int, bool] = {}
    by_signal = by_constant = 0
    for k in range(fn.n_instructions()):
        op, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_OUTPUT:
            continue
        if op == ca.OP_INPUT:
            signal[res[0]] = args[0] != constants
        elif op == ca.OP_CONST:
            signal[res[0]] = False
        else:
            if op in (ca.OP_DIV, ca.OP_INV):
                by_signal += signal[args[-1]]
                by_constant += not signal[args[-1]] and any(signal[a] for a in args)
            signal[res[0]] = any(signal[a] for a in args)
    return by_signal, by_constant


@pytest.mark.fast
def test_shared_reciprocals_on_a_small_program():
    x, y, c = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("c")
    d = 1 + ca.exp(y)
    fn = ca.Function("f", [x, y, c], [ca.vertcat(x / d, (x + 2) / d, 1 / d, x / c, c / 3)])
    assert _divisions(fn, 2) == (3, 1)
    lean = shared_reciprocals(fn, 2)
    assert _divisions(lean, 2) == (1, 0)        # 1/d once, then x * (1/c) with 1/c constant
    assert lean.name() == fn.name() and lean.name_in() == fn.name_in()
    rng = np.random.default_rng(13)
    for _ in range(200):
        args = rng.normal(size=3) * np.array([10.0, 3.0, 5.0])
        want, got = np.array(fn(*args)).ravel(), np.array(lean(*args)).ravel()
        assert np.all(np.abs(got - want) <= 4 * np.finfo(float).eps * np.abs(want))


@pytest.mark.fast
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_law_divides_once_per_neuron_and_keeps_its_values(paper_scenario, controller, rng):
    """One reciprocal per sigmoid and one for the robustifying gain, as hand-written C has
    (CasADi's own code divided 26 and 34 times); the values are the verified functions'."""
    design = controller_design(paper_scenario)
    kf = kernel_functions(controller=controller, scenario=paper_scenario, design=design)
    constants = kf.law.n_in() - 1
    by_signal, by_constant = _divisions(kf.law, constants)
    assert by_signal <= paper_scenario.flnn.neurons + 1
    assert by_constant == 0
    fns = controller_functions(controller, paper_scenario.flnn, paper_scenario.trajectory)
    k = design.constants()
    worst = 0.0
    for _ in range(100):
        signals = [rng.normal(size=2) for _ in range(5)]
        W = rng.normal(size=(paper_scenario.flnn.neurons, 2))
        D = np.abs(rng.normal(size=5))
        got = kf.law(*signals, W, D, k)
        want = list(fns.torque(*signals, W, D, k)) + list(fns.adaptation(*signals, W, D, k))
        for g, w in zip(got, want, strict=True):
            g, w = np.array(g).ravel(), np.array(w).ravel()
            scale = np.abs(w).max()
            if scale > 0:
                worst = max(worst, float(np.abs(g - w).max() / scale))
    assert worst <= CODEGEN_RTOL


def _count(fn: ca.Function, op: int) -> int:
    return sum(fn.instruction_id(k) == op for k in range(fn.n_instructions()))


def _run_time(fn: ca.Function, constants: int, op: int | None = None) -> int:
    """Operations (of kind ``op``, or all) that depend on an input other than ``constants``:
    what the C code computes at run time (the compiler folds the rest)."""
    constant: dict[int, bool] = {}
    count = 0
    for k in range(fn.n_instructions()):
        code, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if code == ca.OP_OUTPUT:
            continue
        if code == ca.OP_INPUT:
            constant[res[0]] = args[0] == constants
        elif code == ca.OP_CONST:
            constant[res[0]] = True
        else:
            constant[res[0]] = all(constant[a] for a in args)
            count += not constant[res[0]] and (op is None or code == op)
    return count


def _edge_inputs(scenario, rng) -> list[list[np.ndarray]]:
    """Law inputs (without k) at the norms' zeros and beyond: e = ė = 0 (‖x‖ = ‖BᵀPx‖ = 0),
    x so small that its squares underflow to 0, Ŵ = 0 (f̂ = 0), Δ̂ = 0, and Ŵ, Δ̂ so large
    that ‖f̂‖² or f̂ itself, or Δ̂ᵀΨ, overflow; each alone and together with the others."""
    n = scenario.flnn.neurons
    cases = []
    for _ in range(4):
        q_d, dq_d, ddq_d = (rng.normal(size=2) for _ in range(3))
        for x_scale in (0.0, 1e-170, 1.0):
            q = q_d + x_scale * rng.normal(size=2)
            dq = dq_d + x_scale * rng.normal(size=2)
            for W_scale in (0.0, 1.0, 1e200, 1e308):
                for D_scale in (0.0, 1.0, 1e300):
                    W = W_scale * np.sign(rng.normal(size=(n, 2))) * rng.uniform(0.5, 1, (n, 2))
                    D = D_scale * rng.uniform(0.5, 1.0, 5)
                    cases.append([q, dq, q_d, dq_d, ddq_d, W, D])
    return cases


@pytest.mark.fast
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_unguarded_norms_change_no_value_and_no_status(paper_scenario, controller, rng):
    """The guards ``0 < ‖v‖² ? … : 0`` go, and at every input the API lets through (finite
    signals and weights) the torque is the same number, bit for bit up to the sign of a zero,
    and not finite exactly when the guarded one is not (the API's status); with a finite
    torque the derivatives are the same numbers too (the step commits them)."""
    design = controller_design(paper_scenario)
    fns = controller_functions(controller, paper_scenario.flnn, paper_scenario.trajectory)
    k = design.constants()
    guarded = [fns.torque, fns.adaptation]
    plain = [unguarded_norms(fn) for fn in guarded]
    assert sum(_count(fn, ca.OP_IF_ELSE_ZERO) for fn in guarded) > 0
    assert sum(_count(fn, ca.OP_IF_ELSE_ZERO) for fn in plain) == 0
    nonfinite = 0
    for args in _edge_inputs(paper_scenario, rng):
        want = [np.array(v) for fn in guarded for v in fn(*args, k)]
        got = [np.array(v) for fn in plain for v in fn(*args, k)]
        finite = bool(np.all(np.isfinite(want[0])))
        assert finite == bool(np.all(np.isfinite(got[0])))
        nonfinite += not finite
        if finite:
            for g, w in zip(got, want, strict=True):
                np.testing.assert_array_equal(g, w)
    assert 0 < nonfinite < len(_edge_inputs(paper_scenario, rng))


@pytest.mark.fast
def test_unguarded_norms_keep_a_guard_that_is_not_of_a_norm():
    """Only ``0 < s`` with s a sum of squares goes: ``0 < x ? √x : 0`` and ``1 < ‖v‖²`` stay."""
    x, v = ca.SX.sym("x"), ca.SX.sym("v", 2)
    s = ca.sumsqr(v)
    fn = ca.Function("f", [x, v], [ca.vertcat(ca.if_else(x > 0, ca.sqrt(x), 0),
                                              ca.if_else(s > 1, ca.sqrt(s), 0),
                                              ca.if_else(s > 0, ca.sqrt(s), 0))])
    lean = unguarded_norms(fn)
    assert _count(fn, ca.OP_IF_ELSE_ZERO) == 3 and _count(lean, ca.OP_IF_ELSE_ZERO) == 2
    for args in ([-1.0, [0.0, 0.0]], [4.0, [0.5, 0.0]], [0.0, [3.0, -4.0]]):
        np.testing.assert_array_equal(np.array(lean(*args)), np.array(fn(*args)))


@pytest.mark.fast
def test_constant_factors_first_on_a_small_program(rng):
    """((x c₁) c₂) y and c₁ (c₂ + x) … : the constants' product first, never more run-time
    multiplications, and a product used twice is kept whole."""
    x, y, c = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("c", 2)
    shared = x * c[0]
    fn = ca.Function("f", [x, y, c], [ca.vertcat(((x * c[0]) * c[1]) * y * 3,
                                                  shared * y + shared, c[0] * c[1])])
    lean = constant_factors_first(fn, 2)

    assert _run_time(fn, 2, ca.OP_MUL) == 6 and _run_time(lean, 2, ca.OP_MUL) == 4
    for _ in range(200):
        args = [rng.normal(), rng.normal(), rng.normal(size=2)]
        want, got = np.array(fn(*args)).ravel(), np.array(lean(*args)).ravel()
        assert np.all(np.abs(got - want) <= 4 * np.finfo(float).eps * np.abs(want))


@pytest.mark.fast
def test_distributed_constants_on_a_small_program(rng):
    """c (a + b x) → (c a) + (c b) x and c (x + y) kept (distributing would cost more); a
    value that appears twice gets one coefficient: b x + c (x + d) → (b + c) x + c d."""
    x, y, c = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("c", 4)
    sx = ca.sin(x)
    fn = ca.Function("f", [x, y, c], [ca.vertcat(c[2] * (c[0] + c[1] * sx),
                                                  c[2] * (x + y),
                                                  c[1] * sx + c[2] * (sx + c[3]) - y)])
    lean = distributed_constants(fn, 2)
    assert _run_time(fn, 2) == 11 and _run_time(lean, 2) == 8
    for _ in range(200):
        args = [rng.normal(), rng.normal(), rng.normal(size=4)]
        want, got = np.array(fn(*args)).ravel(), np.array(lean(*args)).ravel()
        scale = np.abs(args[2]).max() * (1 + abs(args[0]) + abs(args[1]))
        assert np.all(np.abs(got - want) <= 8 * np.finfo(float).eps * scale)


@pytest.mark.fast
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_law_computes_no_more_at_run_time_than_its_parts(paper_scenario, controller):
    """Each rewrite of the law removes run-time operations and adds none: the torque's
    rigid-body terms cost what the α form of hand-written C costs (M₁₁ = α₁ + 2α₄c₂)."""
    design = controller_design(paper_scenario)
    kf = kernel_functions(controller=controller, scenario=paper_scenario, design=design)
    constants = kf.law.n_in() - 1
    fns = controller_functions(controller, paper_scenario.flnn, paper_scenario.trajectory)
    verified = _run_time(fns.torque, constants) + _run_time(fns.adaptation, constants)
    assert _run_time(kf.law, constants, ca.OP_IF_ELSE_ZERO) == 0
    assert _run_time(kf.law, constants) < verified


@pytest.mark.fast
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_calls_first_reorders_only(paper_scenario, controller, rng):
    """The verified torque with libm calls first: the same operations, bit for bit the same
    values; in (x y + 2) + eˣ the exponential is computed before the product."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    small = calls_first(ca.Function("f", [x, y], [(x * y + 2) + ca.exp(x)]))
    order = [small.instruction_id(k) for k in range(small.n_instructions())]
    assert order.index(ca.OP_EXP) < order.index(ca.OP_MUL)
    design = controller_design(paper_scenario)
    fns = controller_functions(controller, paper_scenario.flnn, paper_scenario.trajectory)
    lean = calls_first(fns.torque)
    constants = fns.torque.n_in() - 1
    assert _run_time(lean, constants) == _run_time(fns.torque, constants)
    k = design.constants()
    for _ in range(50):
        args = [rng.normal(size=2) for _ in range(5)]
        args += [rng.normal(size=(paper_scenario.flnn.neurons, 2)), rng.uniform(0, 3, 5)]
        for g, w in zip(lean(*args, k), fns.torque(*args, k), strict=True):
            np.testing.assert_array_equal(np.array(g), np.array(w))


@pytest.mark.fast
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_calls_scheduled_first_computes_the_same(paper_scenario, controller, rng):
    """The law with its libm calls as an extra first output: in CasADi's order every call
    comes before the arithmetic that uses the calls' results, and the law's own outputs are
    bit for bit the same."""
    design = controller_design(paper_scenario)
    kf = kernel_functions(controller=controller, scenario=paper_scenario, design=design)
    scheduled = calls_scheduled_first(kf.law)
    assert scheduled.n_out() == kf.law.n_out() + 1 and scheduled.name() == kf.law.name()
    order = [scheduled.instruction_id(k) for k in range(scheduled.n_instructions())]
    calls = [k for k, op in enumerate(order) if op in (ca.OP_EXP, ca.OP_SIN, ca.OP_COS)]
    assert len(calls) == 12                              # 8 sigmoids, sin q2, cos of 3 angles
    first_output = min(k for k, op in enumerate(order)
                       if op == ca.OP_OUTPUT and scheduled.instruction_output(k)[0] >= 1)
    assert max(calls) < first_output                     # no output before the last call
    k = design.constants()
    for _ in range(20):
        args = [rng.normal(size=2) for _ in range(5)]
        args += [rng.normal(size=(paper_scenario.flnn.neurons, 2)), rng.uniform(0, 3, 5)]
        got, want = scheduled(*args, k)[1:], kf.law(*args, k)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(np.array(g), np.array(w))
    text = internal_kernels([kf.law], real="double")
    body = text[text.index(f"static void {kf.law.name()}("):]
    assert "libm calls first" in text and "out5[" not in body     # the extra output is gone
    statements = body.splitlines()
    last_call = max(i for i, line in enumerate(statements)
                    if "exp(" in line or "cos(" in line or "sin(" in line)
    first_store = min(i for i, line in enumerate(statements) if "out0[" in line)
    assert last_call < first_store


@pytest.mark.fast
def test_warning_free_edits_casadis_c_only_where_it_warns(tmp_path):
    """Unused parameters get (void), (a?b:0) an explicit test, the helpers become static
    (an unused one goes), every exported function gets a prototype; nothing else changes."""
    from flnn_sym.codegen.casadi_text import generate_casadi

    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("demo_f", [x, y], [ca.if_else(x > 0, x * x, 0) + y])
    source, header = generate_casadi([f], name="demo.c", internal_prefix="demo_",
                                     directory=tmp_path)
    written = (tmp_path / "demo.c").read_text()
    assert written == warning_free(source, header, "demo.h")
    assert '#include "demo.h"' in written and "(void)iw;" in written and "(void)mem;" in written
    assert "?" in source and "!(a" in written                # (a?b:0) made explicit
    assert "casadi_real casadi_sq(" in source and "static casadi_real casadi_sq(" in written
    assert "casadi_fabs(" not in written                    # unused: removed, not kept static
    assert (tmp_path / "demo.h").read_text().startswith("#ifndef DEMO_H")
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wmissing-prototypes", "-Werror",
                    "-I", str(tmp_path), "-c", str(tmp_path / "demo.c"), "-o",
                    str(tmp_path / "demo.o")], check=True)
    # CasADi's own file warns (the edits are needed)
    (tmp_path / "raw.c").write_text(source)
    proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-c",
                           str(tmp_path / "raw.c"), "-o", str(tmp_path / "raw.o")],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "unused parameter" in proc.stderr


@pytest.mark.fast
def test_equal_constants_and_a_uniform_leakage(paper_scenario):
    """F = 20 I and Gamma = 5 I: the leakage is one number per block and the step a loop;
    with one F entry changed it is two numbers and the update kernel."""
    import dataclasses

    design = controller_design(paper_scenario)
    kf = kernel_functions(controller="thm2", scenario=paper_scenario, design=design)
    assert kf.uniform_step
    assert kf.leakage.sparsity_out(0).nnz() == 1 and kf.leakage.sparsity_out(1).nnz() == 1
    F = np.array(design.F)
    F[3, 3] = 7.0
    other = kernel_functions(controller="thm2", scenario=paper_scenario,
                             design=dataclasses.replace(design, F=F))
    assert not other.uniform_step and other.leakage.sparsity_out(0).nnz() == 2
    for h in (1e-3, 0.5):
        S_W = np.array(other.leakage(h, other_k := dataclasses.replace(design, F=F)
                                     .constants())[0]).ravel()
        assert sorted(S_W) == sorted({h / (1 + h * design.kappa1 * f) for f in (20.0, 7.0)})
        assert other_k.size == design.constants().size
