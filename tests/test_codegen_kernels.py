"""Issue 13: the law kernel's rewrite (shared reciprocals) divides like hand-written C and
computes the same numbers."""

import casadi as ca
import numpy as np
import pytest
from tolerances import CODEGEN_RTOL

from flnn_sym.codegen.kernels import kernel_functions, shared_reciprocals
from flnn_sym.controller import controller_design, controller_functions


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
