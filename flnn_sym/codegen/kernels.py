"""The CasADi side of the library: the kernel functions and CasADi's ``CodeGenerator``.

:func:`kernel_functions` builds, per controller, the five ``casadi.Function`` objects that go
into ``<prefix>_casadi.c`` (STYLE 6: one ``CodeGenerator``, ``.add`` each, ``.generate``);
:func:`generate_casadi` writes them, and :func:`kernel_sizes` reads back the work sizes the
wrapper's stack frames need.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ..design.controller import DELTA_SIZE, ControllerDesign, controller_functions
from ..scenario import Scenario
from .names import DEFAULT_PREFIX, resolve_controllers, validate_c_identifier

__all__ = ["KernelFunctions", "renamed", "shared_reciprocals", "unguarded_norms",
           "constant_factors_first", "distributed_constants",
           "constants_moved_to_shared_factors", "calls_first",
           "calls_scheduled_first", "kernel_functions", "warning_free", "generate_casadi",
           "kernel_sizes"]


@dataclass(frozen=True)
class KernelFunctions:
    """The CasADi functions of one controller that go into the C library.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    torque, adaptation : casadi.Function
        The verified functions of :func:`flnn_sym.design.controller.controller_functions`, renamed
        ``<prefix>_<controller>_torque`` / ``_adaptation``; generic in ``k``.
    law : casadi.Function
        ``(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, k) -> (tau, u_c, f_hat, dW_hat,
        dDelta_hat)``: both, fused, with the design's structural zeros of ``k`` compiled out.
    leakage : casadi.Function
        ``(h, k) -> (S_W, S_Delta)``: S = h (I + h L)⁻¹ per block, L =
        −∂(derivative)/∂(state) of the adaptation law (its diagonal blocks), as the vector
        of S's distinct entries (one each for a diagonal F and Γ with equal entries); the
        factor h is taken once per period, not once per weight and step.
    update : casadi.Function
        ``(h, W_hat, Delta_hat, dW_hat, dDelta_hat, S_W, S_Delta) -> (W_hat_next,
        Delta_hat_next)``: the semi-implicit Euler step z + S ż over those distinct
        entries (``h`` is unused: S holds it).
    adapts_delta : bool
        False when the law's Δ̂ derivative is exactly zero (Theorem 1): the step then keeps
        Δ̂ (``Delta_hat_next`` is ``Delta_hat``) and the library skips it.
    uniform_step : bool
        True when h (I + h L)⁻¹ is one number times the identity per block (a diagonal F and
        Γ with equal entries): the step is then z + s ż, a loop the library writes itself
        (the same operations as ``update``), which compilers vectorize.

    Notes
    -----
    All five are SX functions; :meth:`all` lists them in code generation order.
    """

    controller: str
    torque: ca.Function
    adaptation: ca.Function
    law: ca.Function
    leakage: ca.Function
    update: ca.Function
    adapts_delta: bool = True
    uniform_step: bool = False

    def all(self) -> tuple[ca.Function, ...]:
        """Return the five functions in code generation order.

        Returns
        -------
        tuple of casadi.Function
            torque, adaptation, law, leakage, update.

        Notes
        -----
        The wrapper calls law, leakage and update.
        """
        return (self.torque, self.adaptation, self.law, self.leakage, self.update)


def renamed(fn: ca.Function, name: str) -> ca.Function:
    """The same SX expression graph under another name.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.
    name : str
        The new name (the C symbol CasADi will write).

    Returns
    -------
    casadi.Function
        Same inputs, outputs and their names.

    Notes
    -----
    The graph is shared, not rebuilt: the operation count is the original's.
    """
    inputs = fn.sx_in()
    return ca.Function(name, inputs, fn.call(inputs), fn.name_in(), fn.name_out())


def shared_reciprocals(fn: ca.Function, constants: int) -> ca.Function:
    """The same SX program with x / y written x · (1 / y) where 1 / y is computed once.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.
    constants : int
        The index of its input of constants (``k``: known when the C is compiled).

    Returns
    -------
    casadi.Function
        Same inputs, outputs and names; every other instruction as in ``fn``, in its order.

    Notes
    -----
    CasADi simplifies x · (1 / y) to x / y as it builds an expression, so the law's
    sigmoid φᵢ = 1 / (1 + e^(−pᵢ)) becomes a division in each of f̂ = Ŵᵀφ (two), ‖φ‖,
    and the weight law (two): 34 divisions per Theorem 2 step where hand-written C has one
    per neuron, and the robustifying term divides by the constant m at run time. A division
    costs one instruction but several times a multiplication's latency and throughput.
    This replays ``fn``'s instructions (``instruction_id`` …) with CasADi's simplification
    off, computing 1 / y once for each denominator y of two or more divisions (or of a
    division and a reciprocal), and for each y computed from ``k`` alone (the C compiler
    folds 1 / y into a number), and multiplying by it; the value of
    x · (1 / y) differs from x / y by at most one more rounding (relative 2u), which the
    double test vectors' tolerance and the float one derived from this very program
    (:mod:`flnn_sym.codegen.precision`) cover. The zeros, ones and common subexpressions
    were removed before (they stay removed: nothing is re-simplified).
    """
    count = fn.n_instructions()
    producer: dict[int, int] = {}           # work register -> instruction that wrote it
    uses: Counter[int] = Counter()          # instruction -> divisions and inverses by it
    for k in range(count):
        op, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_DIV:
            uses[producer[args[1]]] += 1
        elif op == ca.OP_INV:
            uses[producer[args[0]]] += 1
        if op != ca.OP_OUTPUT:
            producer[res[0]] = k
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    origin: dict[int, int] = {}
    constant: dict[int, bool] = {}          # work register -> computed from k alone
    inverse: dict[int, ca.SX] = {}
    simplify = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        for k in range(count):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            if op == ca.OP_INPUT:
                value, is_constant = inputs[args[0]].nz[args[1]], args[0] == constants
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = work[args[0]]
                continue
            elif op == ca.OP_CONST:
                value, is_constant = ca.SX(fn.instruction_constant(k)), True
            else:
                is_constant = all(constant[a] for a in args)
                divisor = args[-1]
                if op in (ca.OP_DIV, ca.OP_INV) and not is_constant and (
                        uses[origin[divisor]] >= 2 or constant[divisor]):
                    y = origin[divisor]
                    if y not in inverse:
                        inverse[y] = ca.SX.unary(ca.OP_INV, work[divisor])
                    value = (inverse[y] if op == ca.OP_INV
                             else ca.SX.binary(ca.OP_MUL, work[args[0]], inverse[y]))
                elif len(args) == 1:
                    value = ca.SX.unary(op, work[args[0]])
                else:
                    value = ca.SX.binary(op, work[args[0]], work[args[1]])
            work[res[0]], origin[res[0]], constant[res[0]] = value, k, is_constant
        return ca.Function(fn.name(), inputs, outputs, fn.name_in(), fn.name_out())
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(simplify)


@contextmanager
def _no_simplification() -> Iterator[None]:
    """CasADi's simplification on the fly off (a replay keeps every instruction)."""
    simplify = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        yield
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(simplify)


def unguarded_norms(fn: ca.Function) -> ca.Function:
    """The same SX program without the guards ``0 < s ? y : 0`` of the norms (s ≥ 0 a sum of
    squares): y itself.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.

    Returns
    -------
    casadi.Function
        Same inputs, outputs and names; every other instruction as in ``fn``, in its order.

    Notes
    -----
    :func:`flnn_sym.design.flnn.norm` is ``if_else(‖v‖² > 0, √‖v‖², 0)`` so that CasADi's
    derivative of ‖v‖ at v = 0 is 0, not NaN (CVODES's Newton iteration needs it); the C
    kernels take no derivative. CasADi moves the guard out of the products that contain
    the norm (``x · (c ? √s : 0)`` becomes ``c ? x √s : 0``): the law of Theorem 2 has 16
    such selections and 4 comparisons, hand-written C none. This drops every
    ``if_else_zero(0 < s, y)`` whose s is built from squares, additions and non-negative
    constants only; s is then +0, positive, +∞ or NaN (never −0: x · x is +0 or positive, and
    +0 + +0 = +0). The guard selects 0 only when s = +0 (a NaN input is refused before the
    kernel runs, and the law's s is a NaN only through one). There √s = +0, so y, a product
    of √s or s with other factors, is ±0 when those factors are finite — the value 0, and in
    the law a zero only ever added to a finite number, squared, or multiplied — and a NaN
    when one is ±∞, which happens in the law only where the torque is already not finite
    (‖f̂‖ = ∞), so the status of the call is the same. ``tests/test_codegen_kernels.py``
    compares the two programs bit for bit on inputs with exact zeros (e = ė = 0, Ŵ = 0,
    Δ̂ = 0) and overflowing weights, ``tests/test_codegen.py`` the C library's values and
    statuses on such inputs with the guarded Python functions'.
    """
    count = fn.n_instructions()
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    squares: dict[int, bool] = {}         # register -> a sum of squares (and constants >= 0)
    zero: dict[int, bool] = {}            # register -> the constant +0
    guard: dict[int, bool] = {}           # register -> 0 < (a sum of squares)
    with _no_simplification():
        for k in range(count):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            is_square = is_zero = is_guard = False
            if op == ca.OP_INPUT:
                value = inputs[args[0]].nz[args[1]]
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = work[args[0]]
                continue
            elif op == ca.OP_CONST:
                c = fn.instruction_constant(k)
                value = ca.SX(c)
                is_square = math.copysign(1.0, c) > 0 and not math.isnan(c)
                is_zero = is_square and c == 0
            elif op == ca.OP_IF_ELSE_ZERO and guard[args[0]]:
                value = work[args[1]]
                is_square = squares[args[1]]
            else:
                if op == ca.OP_SQ:
                    is_square = True
                elif op == ca.OP_ADD:
                    is_square = squares[args[0]] and squares[args[1]]
                elif op == ca.OP_LT:
                    is_guard = zero[args[0]] and squares[args[1]]
                value = (ca.SX.unary(op, work[args[0]]) if len(args) == 1
                         else ca.SX.binary(op, work[args[0]], work[args[1]]))
            work[res[0]], squares[res[0]], zero[res[0]], guard[res[0]] = (
                value, is_square, is_zero, is_guard)
        return ca.Function(fn.name(), inputs, outputs, fn.name_in(), fn.name_out())


def constant_factors_first(fn: ca.Function, constants: int) -> ca.Function:
    """The same SX program with each product's constant factors multiplied first.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.
    constants : int
        The index of its input of constants (``k``: known when the C is compiled).

    Returns
    -------
    casadi.Function
        Same inputs, outputs and names.

    Notes
    -----
    CasADi multiplies in the order of the symbolic expression, so the arm's Coriolis term
    a₄ s₂ q̇₁ q̇₂ with a₄ = m₂ l₁ l_c2 becomes ``((((q̇₂ l₁) l_c2) m₂) s₂) q̇₁``: five
    multiplications at run time, where the C compiler, which may not reassociate IEEE
    arithmetic, could fold the three constants into one number if they came first. A chain
    of multiplications whose inner results are used once (nowhere else in the program) is
    written (c₁ c₂ …)(x₁ x₂ …): the constants' product, which the compiler folds, times the
    signals' product in their order. Never more multiplications at run time than before;
    the value differs from the original order by the rounding of the regrouped products
    (a few units of the last place, relative), which the double test vectors' tolerance
    and the float one derived from this very program (:mod:`flnn_sym.codegen.precision`)
    cover.
    """
    count = fn.n_instructions()
    producer: dict[int, int] = {}
    uses: Counter[int] = Counter()          # instruction -> reads of its result
    for k in range(count):
        op, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op not in (ca.OP_INPUT, ca.OP_CONST):
            for a in args:
                uses[producer[a]] += 1
        if op != ca.OP_OUTPUT:
            producer[res[0]] = k
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    work: dict[int, ca.SX | None] = {}
    parts: dict[int, tuple] = {}            # register -> (constant factor, signal factor)
    origin: dict[int, int] = {}
    constant: dict[int, bool] = {}

    def times(a, b):                        # a · b; None and the number 1 are 1 (exact)
        if a is None or (a.is_constant() and a.is_one()):
            return b
        if b is None or (b.is_constant() and b.is_one()):
            return a
        return ca.SX.binary(ca.OP_MUL, a, b)

    def value_of(r: int) -> ca.SX:
        if work[r] is None:
            work[r] = times(*parts[r])
        return work[r]

    def factors(r: int) -> tuple:
        if work[r] is None and uses[origin[r]] == 1:
            return parts[r]
        return (value_of(r), None) if constant[r] else (None, value_of(r))

    with _no_simplification():
        for k in range(count):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            split = None
            if op == ca.OP_INPUT:
                value, is_constant = inputs[args[0]].nz[args[1]], args[0] == constants
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = value_of(args[0])
                continue
            elif op == ca.OP_CONST:
                value, is_constant = ca.SX(fn.instruction_constant(k)), True
            else:
                is_constant = all(constant[a] for a in args)
                if op == ca.OP_MUL and not is_constant:
                    (ca_, va), (cb, vb) = factors(args[0]), factors(args[1])
                    value, split = None, (times(ca_, cb), times(va, vb))
                elif len(args) == 1:
                    value = ca.SX.unary(op, value_of(args[0]))
                else:
                    value = ca.SX.binary(op, value_of(args[0]), value_of(args[1]))
            work[res[0]], origin[res[0]], constant[res[0]] = value, k, is_constant
            if split is not None:
                parts[res[0]] = split
        return ca.Function(fn.name(), inputs, outputs, fn.name_in(), fn.name_out())


def distributed_constants(fn: ca.Function, constants: int) -> ca.Function:
    """The same SX program with constant factors distributed over sums where that saves
    run-time operations: c (a + b x) with a, b, c constant becomes (c a) + (c b) x.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.
    constants : int
        The index of its input of constants (``k``: known when the C is compiled).

    Returns
    -------
    casadi.Function
        Same inputs, outputs and names.

    Notes
    -----
    The arm's model is written in the masses and lengths, so CasADi's M₁₁ is
    m₂ (l_c2² + l₁² + 2 l₁ l_c2 c₂) + …: a product, a sum and a product at run time where
    hand-written C has α₁ + 2α₄ c₂; the gravity torque g (m₂ (l_c2 c₁₂ + l₁ c₁) + m₁ l_c1 c₁)
    costs seven operations, α₅ g c₁ + α₆ g c₁₂ three. Every value computed by +, −,
    negation and multiplication by a constant from results used once is kept as a linear
    combination c₀ + Σ cᵢ xᵢ of the other values xᵢ with constant coefficients (a value
    that appears twice, as c₁ does, gets the sum of its coefficients); where writing it
    out costs fewer run-time operations than the original expression it replaces it (the
    coefficients are products and sums of constants, which the C compiler folds). The
    value differs by the regrouped roundings, relative to the terms' magnitudes (a few
    units of the last place), covered by the test vectors' tolerance and, for float, by
    the bound derived from this very program (:mod:`flnn_sym.codegen.precision`).
    """
    count = fn.n_instructions()
    producer: dict[int, int] = {}
    uses: Counter[int] = Counter()
    for k in range(count):
        op, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op not in (ca.OP_INPUT, ca.OP_CONST):
            for a in args:
                uses[producer[a]] += 1
        if op != ca.OP_OUTPUT:
            producer[res[0]] = k
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    # per register: the value as written, its run-time cost, constant or not, and its
    # linear form (c0, {key: (coefficient, sign, value, cost)}, run-time cost written out)
    work: dict[int, ca.SX] = {}
    cost: dict[int, int] = {}
    constant: dict[int, bool] = {}
    origin: dict[int, int] = {}
    linear: dict[int, tuple | None] = {}

    def times(a, b):
        if a is None:
            return b
        return ca.SX.binary(ca.OP_MUL, a, b) if b is not None else a

    def form_of(r: int) -> tuple:
        """The linear form of register r as a summand of its reader."""
        if constant[r]:
            return (work[r], {})
        if uses[origin[r]] == 1 and linear[r] is not None:
            return linear[r][:2]
        own = cost[r] if uses[origin[r]] == 1 else 0
        return (None, {origin[r]: (None, 1, work[r], own)})

    def scaled(form: tuple, c, sign: int) -> tuple:
        c0, terms = form
        c0 = None if c0 is None else (times(c, c0) if sign > 0
                                      else ca.SX.unary(ca.OP_NEG, times(c, c0)))
        return (c0, {key: (times(c, coef), s * sign, x, own)
                     for key, (coef, s, x, own) in terms.items()})

    def merged(a: tuple, b: tuple) -> tuple:
        c0 = a[0] if b[0] is None else b[0] if a[0] is None else ca.SX.binary(
            ca.OP_ADD, a[0], b[0])
        terms = dict(a[1])
        for key, (coef, s, x, own) in b[1].items():
            if key in terms:
                coef_a, s_a = terms[key][:2]
                one = ca.SX(1)
                ca_, cb = (one if coef_a is None else coef_a), (one if coef is None else coef)
                total = ca.SX.binary(ca.OP_ADD if s == s_a else ca.OP_SUB, ca_, cb)
                terms[key] = (total, s_a, x, own)
            else:
                terms[key] = (coef, s, x, own)
        return (c0, terms)

    def written(form: tuple) -> tuple[ca.SX, int]:
        """The form written out, and its run-time cost."""
        c0, terms = form
        value, ops = c0, 0
        for coef, s, x, own in terms.values():
            term = times(coef, x)
            ops += own + (coef is not None)
            if value is None:
                value = term if s > 0 else ca.SX.unary(ca.OP_NEG, term)
                ops += s < 0
            else:
                value = ca.SX.binary(ca.OP_ADD if s > 0 else ca.OP_SUB, value, term)
                ops += 1
        return value, ops

    with _no_simplification():
        for k in range(count):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            form = None
            if op == ca.OP_INPUT:
                value, is_constant = inputs[args[0]].nz[args[1]], args[0] == constants
                ops = 0
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = work[args[0]]
                continue
            elif op == ca.OP_CONST:
                value, is_constant, ops = ca.SX(fn.instruction_constant(k)), True, 0
            else:
                is_constant = all(constant[a] for a in args)
                value = (ca.SX.unary(op, work[args[0]]) if len(args) == 1
                         else ca.SX.binary(op, work[args[0]], work[args[1]]))
                ops = 0 if is_constant else 1 + sum(
                    cost[a] for a in set(args) if uses[origin[a]] == 1)
                if not is_constant:
                    if op == ca.OP_NEG:
                        form = scaled(form_of(args[0]), None, -1)
                    elif op in (ca.OP_ADD, ca.OP_SUB):
                        form = merged(form_of(args[0]),
                                      scaled(form_of(args[1]), None,
                                             1 if op == ca.OP_ADD else -1))
                    elif op == ca.OP_MUL and (constant[args[0]] or constant[args[1]]):
                        c, x = (args[0], args[1]) if constant[args[0]] else (args[1], args[0])
                        form = scaled(form_of(x), work[c], 1)
                if form is not None:
                    candidate, candidate_ops = written(form)
                    if candidate_ops < ops:
                        value, ops = candidate, candidate_ops
            work[res[0]], cost[res[0]], constant[res[0]] = value, ops, is_constant
            origin[res[0]], linear[res[0]] = k, form
        return ca.Function(fn.name(), inputs, outputs, fn.name_in(), fn.name_out())


def constants_moved_to_shared_factors(fn: ca.Function, constants: int) -> ca.Function:
    """The same SX program with each product (c x) y written x (c y) where that needs fewer
    run-time multiplications: c a constant, x and y signals.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.
    constants : int
        The index of its input of constants (``k``: known when the C is compiled).

    Returns
    -------
    casadi.Function
        Same inputs, outputs and names.

    Notes
    -----
    The weight law (12), (26) is F φ rᵀ − κF Ŵ, and CasADi builds F φ first: with F = f I
    the N products f φᵢ, then the 2N products (f φᵢ) r_j, where hand-written C forms f r_j
    (two products) and then φᵢ (f r_j). For every constant c, the products (c x) y whose
    factor c x is used nowhere else are gathered; when they have fewer distinct y than
    distinct x, each is written x (c y), c y computed once per y (7 fewer multiplications
    per step for N = 9). The value differs from the original grouping by one rounding
    (relative 2u), which the double test vectors' tolerance and the float bound derived
    from this very program (:mod:`flnn_sym.codegen.precision`) cover.
    """
    count = fn.n_instructions()
    producer: dict[int, int] = {}           # work register -> instruction that wrote it last
    operands: dict[int, list[int]] = {}     # instruction -> the instructions it reads
    readers: dict[int, list[int]] = {}
    is_constant: dict[int, bool] = {}
    for k in range(count):
        op, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op not in (ca.OP_INPUT, ca.OP_CONST):
            operands[k] = [producer[a] for a in args]
            for a in operands[k]:
                readers.setdefault(a, []).append(k)
        if op == ca.OP_INPUT:
            is_constant[k] = args[0] == constants
        elif op == ca.OP_CONST:
            is_constant[k] = True
        elif op != ca.OP_OUTPUT:
            is_constant[k] = all(is_constant[a] for a in operands[k])
        if op != ca.OP_OUTPUT:
            producer[res[0]] = k

    def scaled(k: int) -> tuple[int, int] | None:
        """(constant, signal) of a product c x, as instructions, or None."""
        if fn.instruction_id(k) != ca.OP_MUL or is_constant[k]:
            return None
        a, b = operands[k]
        if is_constant[a] != is_constant[b]:
            return (a, b) if is_constant[a] else (b, a)
        return None

    groups: dict[int, list[tuple[int, int, int]]] = {}    # c -> [(product, x, y)]
    whole: dict[int, bool] = {}                         # c -> every c x only in such products
    for k in range(count):
        sx = scaled(k)
        if sx is None:
            continue
        c, x = sx
        users = readers.get(k, [])
        candidates = []
        for m in users:
            if fn.instruction_id(m) != ca.OP_MUL:
                break
            a, b = operands[m]
            y = b if a == k else a
            if y == k or is_constant[y]:
                break
            candidates.append((m, x, y))
        else:
            if candidates:
                groups.setdefault(c, []).extend(candidates)
                continue
        whole[c] = False
    rewrite: dict[int, tuple[int, int, int]] = {}         # product -> (c, x, y)
    for c, items in groups.items():
        if whole.get(c, True) and len({y for _, _, y in items}) < len({x for _, x, _ in items}):
            rewrite.update({m: (c, x, y) for m, x, y in items})
    if not rewrite:
        return fn
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    value: dict[int, ca.SX] = {}                        # instruction -> its value
    shared: dict[tuple[int, int], ca.SX] = {}           # (c, y) -> c y
    work: dict[int, ca.SX] = {}
    with _no_simplification():
        for k in range(count):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            if op == ca.OP_INPUT:
                v = inputs[args[0]].nz[args[1]]
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = work[args[0]]
                continue
            elif op == ca.OP_CONST:
                v = ca.SX(fn.instruction_constant(k))
            elif k in rewrite:
                c, x, y = rewrite[k]
                if (c, y) not in shared:
                    shared[(c, y)] = ca.SX.binary(ca.OP_MUL, value[c], value[y])
                v = ca.SX.binary(ca.OP_MUL, value[x], shared[(c, y)])
            else:
                v = (ca.SX.unary(op, work[args[0]]) if len(args) == 1
                     else ca.SX.binary(op, work[args[0]], work[args[1]]))
            work[res[0]], value[k] = v, v
        return ca.Function(fn.name(), inputs, outputs, fn.name_in(), fn.name_out())


_LIBM_OPERATIONS = frozenset({ca.OP_EXP, ca.OP_SIN, ca.OP_COS, ca.OP_SQRT, ca.OP_TAN,
                              ca.OP_LOG, ca.OP_POW, ca.OP_ATAN, ca.OP_ATAN2, ca.OP_TANH})
"""SX operations that become a libm call in C (``fabs`` and ``sqrt`` are single instructions
on most targets; ``sqrt`` still calls libm on the error path of a negative argument)."""


def calls_first(fn: ca.Function) -> ca.Function:
    """The same SX program with the operands of each + and × swapped so that the one whose
    value needs more libm calls comes first.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.

    Returns
    -------
    casadi.Function
        Same inputs, outputs, names and operations; bit for bit the same values (x + y and
        x · y are y + x and y · x in IEEE 754 arithmetic).

    Notes
    -----
    CasADi orders a function's instructions depth first from its outputs, first operand
    first, and the C compiler keeps that order. A libm call (exp, cos, …) may change every
    floating-point register, so each value computed before a call and used after it is
    stored to the stack and loaded again; in τ = (M(q) z + H) − f̂ + u_c the arm's terms
    came first and stayed live across the eight exp calls of f̂. Evaluating the operand
    with more calls first leaves fewer values waiting across them (Theorem 2's
    ``flnn_torque`` compiled by gcc 12 -O2: 284 ``movsd`` against 312, and 16 fewer
    instructions per step under callgrind).
    """
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    calls: dict[int, frozenset] = {}        # register -> the libm calls its value needs
    with _no_simplification():
        for k in range(fn.n_instructions()):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            if op == ca.OP_INPUT:
                value, needs = inputs[args[0]].nz[args[1]], frozenset()
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = work[args[0]]
                continue
            elif op == ca.OP_CONST:
                value, needs = ca.SX(fn.instruction_constant(k)), frozenset()
            else:
                needs = frozenset().union(*(calls[a] for a in args))
                if op in _LIBM_OPERATIONS:
                    needs |= {k}
                order = list(args)
                if op in (ca.OP_ADD, ca.OP_MUL) and len(calls[order[1]]) > len(calls[order[0]]):
                    order.reverse()
                value = (ca.SX.unary(op, work[order[0]]) if len(order) == 1
                         else ca.SX.binary(op, work[order[0]], work[order[1]]))
            work[res[0]], calls[res[0]] = value, needs
        return ca.Function(fn.name(), inputs, outputs, fn.name_in(), fn.name_out())


def calls_scheduled_first(fn: ca.Function) -> ca.Function:
    """``fn`` with one more output, first: the values of its libm calls, in program order.

    Parameters
    ----------
    fn : casadi.Function
        An SX function.

    Returns
    -------
    casadi.Function
        Outputs ``(calls, *fn's outputs)``; the same instructions.

    Notes
    -----
    CasADi orders a function's instructions depth first from its outputs, so with the calls
    as the first output every libm call (exp, sin, cos, sqrt) and the few operations its
    argument needs come first, and the arithmetic that uses their results after them: no
    value of that arithmetic is live across a call, and a call may change every
    floating-point register (all of them are caller-saved on x86-64 and ARM), so nothing
    is stored to the stack and loaded again around the calls. :func:`internal_kernels`
    drops the extra output's stores from the C (it is never written). Theorem 2's
    ``flnn_torque`` compiled by gcc 12 -O2: 664 instructions per call against 723, and the
    time per step 11 % less.
    """
    inputs = fn.sx_in()
    outputs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    calls = []
    with _no_simplification():
        for k in range(fn.n_instructions()):
            op, args, res = (fn.instruction_id(k), fn.instruction_input(k),
                             fn.instruction_output(k))
            if op == ca.OP_INPUT:
                value = inputs[args[0]].nz[args[1]]
            elif op == ca.OP_OUTPUT:
                outputs[res[0]].nz[res[1]] = work[args[0]]
                continue
            elif op == ca.OP_CONST:
                value = ca.SX(fn.instruction_constant(k))
            else:
                value = (ca.SX.unary(op, work[args[0]]) if len(args) == 1
                         else ca.SX.binary(op, work[args[0]], work[args[1]]))
                if op in _LIBM_OPERATIONS:
                    calls.append(value)
            work[res[0]] = value
        return ca.Function(fn.name(), inputs, [ca.vertcat(*calls)] + outputs,
                           fn.name_in(), ["calls"] + fn.name_out())


def _distinct(S: ca.SX) -> tuple[list[ca.SX], list[int]]:
    """The distinct expressions among the nonzeros of ``S``, and each nonzero's index."""
    values: list[ca.SX] = []
    index = []
    for i in range(S.nnz()):
        e = S.nz[i]
        for j, v in enumerate(values):
            if ca.is_equal(e, v, 64):
                index.append(j)
                break
        else:
            index.append(len(values))
            values.append(e)
    return values, index


def kernel_functions(*, controller: str, scenario: Scenario, design: ControllerDesign,
                     prefix: str = DEFAULT_PREFIX) -> KernelFunctions:
    """Build the functions of ``controller`` that the C library contains.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    scenario : Scenario
        Network and trajectory (fix the function structure).
    design : ControllerDesign
        The constants; only their zero pattern shapes ``law`` and ``leakage``.
    prefix : str
        C prefix (:func:`validate_c_identifier`).

    Returns
    -------
    KernelFunctions
        torque, adaptation, law, leakage, update.

    Raises
    ------
    ValueError
        If the adaptation law were not affine in Ŵ, Δ̂ with a constant leakage (it is, for
        (12), (26) and (27); the check guards against a changed law).

    Notes
    -----
    ``law`` evaluates the verified ``torque`` and ``adaptation`` on the same symbols with
    every entry of ``k`` that is exactly zero in ``design`` replaced by a structural zero
    (F, P and Γ are mostly zero in the default design) and the entries of equal value by
    one symbol (F = 20 I reads one number, so its products fold), then shares common
    subexpressions
    (``casadi.cse``), drops the guards of the norms at 0 (:func:`unguarded_norms`: the same
    numbers and statuses), divides by each shared denominator once
    (:func:`shared_reciprocals`), multiplies constant factors first
    (:func:`constant_factors_first`), distributes constants over sums where that saves
    operations (:func:`distributed_constants`) and puts the operands that need libm calls
    first (:func:`calls_first`): the nonzero constants are still read from ``k``. The leakage
    L = blockdiag(−∂Ŵ̇/∂Ŵ, −∂Δ̂̇/∂Δ̂) = blockdiag(I₂ ⊗ κF, κ₂Γ) comes from CasADi's AD of the
    same adaptation function.
    """
    validate_c_identifier(prefix)
    controller = resolve_controllers((controller,))[0]
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    torque = renamed(fns.torque, f"{prefix}_{controller}_torque")
    adaptation = renamed(fns.adaptation, f"{prefix}_{controller}_adaptation")
    inputs = fns.torque.sx_in()
    names_in = fns.torque.name_in()
    k = inputs[-1]
    k_values = design.constants()
    first: dict[float, int] = {}        # equal nonzero constants share one symbol
    k_pattern = ca.vertcat(*[k[first.setdefault(float(v), i)] if v != 0 else ca.SX(0)
                             for i, v in enumerate(k_values)])
    args = list(inputs[:-1]) + [k_pattern]
    outs = ca.cse(list(fns.torque.call(args)) + list(fns.adaptation.call(args)))
    # A law that leaves Delta_hat alone (Theorem 1: its derivative is exactly zero) has that
    # output structurally zero, and its step is the identity: the library spends nothing on
    # Delta_hat (its state stays at the zeros init writes).
    adapts_delta = not all(ca.is_equal(outs[4][i], 0) for i in range(DELTA_SIZE))
    if not adapts_delta:
        outs[4] = ca.SX(DELTA_SIZE, 1)
    law = ca.Function(f"{prefix}_{controller}_law", inputs, outs, names_in,
                      list(fns.torque.name_out()) + list(fns.adaptation.name_out()))
    constants = len(inputs) - 1
    law = calls_first(constants_moved_to_shared_factors(distributed_constants(
        constant_factors_first(shared_reciprocals(unguarded_norms(law), constants), constants),
        constants), constants))

    dW, dDelta = outs[3], outs[4]
    W_hat, Delta_hat = inputs[5], inputs[6]
    J_W = ca.jacobian(ca.vec(dW), ca.vec(W_hat))
    J_Delta = ca.jacobian(dDelta, Delta_hat)
    signals = ca.vertcat(*[ca.vec(x) for x in inputs[:-1]])
    if ca.depends_on(J_W, signals) or ca.depends_on(J_Delta, signals):
        raise ValueError(f"{controller}: the adaptation leakage depends on the signals; the "
                         "semi-implicit step needs a law affine in W_hat and Delta_hat")
    h = ca.SX.sym("h")
    S_W = ca.cse(h * ca.solve(ca.SX.eye(J_W.shape[0]) - h * J_W, ca.SX.eye(J_W.shape[0])))
    S_Delta = ca.cse(h * ca.solve(ca.SX.eye(DELTA_SIZE) - h * J_Delta, ca.SX.eye(DELTA_SIZE)))
    (W_values, W_index), (D_values, D_index) = _distinct(S_W), _distinct(S_Delta)
    leakage = ca.Function(f"{prefix}_{controller}_leakage", [h, k],
                          [ca.vertcat(*W_values), ca.vertcat(*D_values)],
                          ["h", "k"], ["S_W", "S_Delta"])

    n = scenario.flnn.neurons
    W_u, D_u = ca.SX.sym("W_hat", n, 2), ca.SX.sym("Delta_hat", DELTA_SIZE)
    dW_u, dD_u = ca.SX.sym("dW_hat", n, 2), ca.SX.sym("dDelta_hat", DELTA_SIZE)
    S_W_u = ca.SX.sym("S_W", len(W_values))
    S_D_u = ca.SX.sym("S_Delta", len(D_values))
    S_W_full = ca.SX(S_W.sparsity(), ca.vertcat(*[S_W_u[i] for i in W_index]))
    S_D_full = ca.SX(S_Delta.sparsity(), ca.vertcat(*[S_D_u[i] for i in D_index]))
    W_next = W_u + ca.reshape(ca.mtimes(S_W_full, ca.vec(dW_u)), n, 2)
    D_next = D_u + ca.mtimes(S_D_full, dD_u) if adapts_delta else D_u
    update = ca.Function(f"{prefix}_{controller}_update",
                         [h, W_u, D_u, dW_u, dD_u, S_W_u, S_D_u], [W_next, D_next],
                         ["h", "W_hat", "Delta_hat", "dW_hat", "dDelta_hat", "S_W", "S_Delta"],
                         ["W_hat_next", "Delta_hat_next"])
    uniform = all(S.sparsity().is_diag() and len(values) == 1
                  for S, values in ((S_W, W_values), (S_Delta, D_values)))
    return KernelFunctions(controller=controller, torque=torque, adaptation=adaptation,
                           law=law, leakage=leakage, update=update, adapts_delta=adapts_delta,
                           uniform_step=uniform)


_FUNCTION = re.compile(r"^((?:static |CASADI_SYMBOL_EXPORT )[^;{}]*?\b(\w+)\(([^()]*)\)\s*)"
                       r"\{\n(.*?)^\}", re.M | re.S)
_DECLARATION = re.compile(r"\s+(?:const\s+)?(?:casadi_real|casadi_int|int|double|float)\b"
                          r"[^=();]*;$")


def _void_unused(match: re.Match) -> str:
    """One function of CasADi's file, with ``(void)p;`` for each parameter it does not use."""
    head, _, params, body = match.groups()
    names = [re.findall(r"\w+", p)[-1] for p in params.split(",")
             if p.strip() and p.strip() != "void"]
    unused = [n for n in names if not re.search(rf"\b{n}\b", body)]
    lines = body.split("\n")
    k = 0
    while k < len(lines) and _DECLARATION.match(lines[k]):
        k += 1
    lines[k:k] = [f"  (void){n};" for n in unused]
    return head + "{\n" + "\n".join(lines) + "}"


def warning_free(text: str, header: str, header_name: str) -> str:
    """CasADi's generated C with the edits that make it compile without warnings.

    Parameters
    ----------
    text : str
        A file CasADi's ``CodeGenerator`` wrote.
    header : str
        The header it wrote with it (its prototypes).
    header_name : str
        That header's file name, which the file then includes.

    Returns
    -------
    str
        The same functions and statements, with ``(void)p;`` for each parameter a function
        does not use, ``(a?b:0)`` written ``(!(a>=0&&a<=0)?b:0)`` (the same value: true
        for a nonzero a and for a NaN, as C's conversion to bool; no implicit conversion
        and no ``==`` on floats), the helpers ``casadi_sq`` and ``casadi_fabs`` static,
        its header included and a prototype for each exported function the header lacks.

    Notes
    -----
    What ``gcc -Wall -Wextra`` (unused parameters) and ``clang -Weverything``
    (``-Wfloat-conversion``, ``-Wmissing-prototypes``) find in CasADi's output; the
    arithmetic is CasADi's, untouched.
    """
    text = _FUNCTION.sub(_void_unused, text)
    text = re.sub(r"\((a\d+)\?", r"(!(\1>=0&&\1<=0)?", text)
    text = re.sub(r"^casadi_real (casadi_sq|casadi_fabs)\(", r"static casadi_real \1(", text,
                  flags=re.M)
    for helper in ("casadi_sq", "casadi_fabs"):          # a static helper must be used
        if not re.search(rf"\b{helper}\(a", text):
            text = re.sub(rf"^static casadi_real {helper}\(.*?^\}}\n", "", text,
                          flags=re.M | re.S)
            text = re.sub(rf"^#define {helper} .*\n", "", text, flags=re.M)
    exported = re.findall(r"^CASADI_SYMBOL_EXPORT ([^{;]*?\b(\w+)\([^{;]*?\))\s*\{", text,
                          flags=re.M)
    missing = [f"CASADI_SYMBOL_EXPORT {sig};" for sig, name in exported
               if not re.search(rf"\b{name}\(", header)]
    marker = "/* Symbol visibility in DLLs */"
    at = text.index(marker)
    end = text.index("#endif\n\n", at) + len("#endif\n\n")
    return (text[:end] + f'#include "{header_name}"\n\n'
            + "/* Prototypes of the exported functions its header does not declare */\n"
            + "\n".join(missing) + "\n\n" + text[end:])


def _guarded(header: str, guard: str) -> str:
    """CasADi's header inside an include guard (it has none)."""
    return f"#ifndef {guard}\n#define {guard}\n\n{header.rstrip()}\n\n#endif /* {guard} */\n"


def generate_casadi(functions: list[ca.Function], *, name: str, internal_prefix: str,
                    directory: Path) -> tuple[str, str]:
    """Write ``functions`` with one CasADi ``CodeGenerator`` (``name`` and its header).

    Parameters
    ----------
    functions : list of casadi.Function
        In the order they are added.
    name : str
        The C file name, e.g. ``flnn_casadi.c``.
    internal_prefix : str
        Prefix of CasADi's internal symbols (``casadi_f0`` …), so that two libraries link.
    directory : Path
        Where the files go.

    Returns
    -------
    tuple of str
        The text of the ``.c`` and of the ``.h`` file.

    Notes
    -----
    ``{"with_header": True, "prefix": internal_prefix}``; CasADi writes the files, then the
    ``.c`` is rewritten by :func:`warning_free` and the header gets an include guard (the
    returned texts are CasADi's own).
    """
    gen = ca.CodeGenerator(name, {"with_header": True, "prefix": internal_prefix})
    for fn in functions:
        gen.add(fn)
    gen.generate(str(directory) + os.sep)
    stem = name[:-2]
    source = (directory / f"{stem}.c").read_text(encoding="utf-8")
    header = (directory / f"{stem}.h").read_text(encoding="utf-8")
    (directory / f"{stem}.c").write_text(warning_free(source, header, f"{stem}.h"),
                                         encoding="utf-8")
    (directory / f"{stem}.h").write_text(_guarded(header, f"{stem.upper()}_H"),
                                         encoding="utf-8")
    return source, header


def kernel_sizes(header: str, name: str) -> dict[str, int]:
    """The work sizes ``<name>_SZ_ARG`` … ``_SZ_W`` that CasADi's header defines.

    Parameters
    ----------
    header : str
        Text of a CasADi-generated header.
    name : str
        A function in it.

    Returns
    -------
    dict
        ``SZ_ARG``, ``SZ_RES``, ``SZ_IW``, ``SZ_W`` → int.

    Raises
    ------
    RuntimeError
        If one is missing (the C that uses the function would not compile).

    Notes
    -----
    The wrapper's stack frames use these macros; checking them here fails early.
    """
    out = {}
    for key in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"):
        match = re.search(rf"#define {re.escape(name)}_{key} (\d+)", header)
        if match is None:
            raise RuntimeError(f"generated header has no {name}_{key}")
        out[key] = int(match.group(1))
    return out


REAL_TYPES = ("double", "float")
"""The floating-point types the library can be written in (``flnn-sym codegen --real``)."""

_LIBM_CALL = re.compile(r"\b(sin|cos|tan|exp|log|sqrt|fabs|tanh|atan|atan2|pow|floor|ceil|"
                        r"fmin|fmax|sinh|cosh|asin|acos|erf)\(")
_REAL_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_WRAPPER = re.compile(r"^CASADI_SYMBOL_EXPORT int (\w+)\(const casadi_real\*\* arg, "
                      r"casadi_real\*\* res, casadi_int\* iw, casadi_real\* w, int mem\)\{\n"
                      r"  return (casadi_f\d+)\(arg, res, iw, w, mem\);\n\}", re.M)
_BODY = re.compile(r"^static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?)^\}\n", re.M | re.S)


def _kernel_body(name: str, body: str, n_in: int, n_out: int, real: str,
                 skip: int = 0) -> str:
    """One CasADi function body as a static function over restrict pointers (without its
    first ``skip`` outputs: their stores are dropped)."""
    lines = body.rstrip("\n").split("\n")
    if not lines or lines[-1].strip() != "return 0;":
        raise RuntimeError(f"{name}: CasADi's body does not end with 'return 0;'")
    text = "\n".join(line for line in lines[:-1]
                     if not any(line.strip().startswith(f"if (res[{j}]!=0) res[{j}][")
                                for j in range(skip)))
    if skip:
        text = re.sub(r"res\[(\d+)\]", lambda m: f"res[{int(m.group(1)) - skip}]", text)
        n_out -= skip
    text = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"in\1[\2]", text)
    text = re.sub(r"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=", r"out\1[\2]=", text)
    text = re.sub(r"\((a\d+)\?", r"(!(\1>=0&&\1<=0)?", text)          # no float-to-bool conversion
    text = text.replace("casadi_real", real).replace("casadi_fabs(", "fabs(")
    if real == "float":
        text = _LIBM_CALL.sub(lambda m: f"{m.group(1)}f(", text)
        text = _REAL_LITERAL.sub(lambda m: f"{m.group(1)}f", text)
    leftover = re.search(r"\b(arg|res|iw|w|mem)\b|\bcasadi_(?!sq\()\w*", text)
    if leftover is not None:
        raise RuntimeError(f"{name}: CasADi's code uses {leftover.group(0)!r}, which the "
                           "internal kernels do not support")
    params = [f"const {real} *restrict in{i}" for i in range(n_in)]
    params += [f"{real} *restrict out{i}" for i in range(n_out)]
    unused = [f"    (void)in{i};" for i in range(n_in) if f"in{i}[" not in text]
    unused += [f"    (void)out{i};" for i in range(n_out) if f"out{i}[" not in text]
    lines = text.split("\n")
    k = 0                                  # the (void) casts after the declarations
    while k < len(lines) and re.match(rf"\s+{real} a\w+", lines[k]):
        k += 1
    head = f"static void {name}(" + ",\n        ".join(params) + ")\n{\n"
    return head + "\n".join(lines[:k] + unused + lines[k:]) + "\n}\n"


def internal_kernels(functions: list[ca.Function], *, real: str = "double") -> str:
    """CasADi's code of ``functions`` as static C functions for the library's one compile unit.

    Parameters
    ----------
    functions : list of casadi.Function
        The kernels the API calls.
    real : str
        ``double`` or ``float`` (:data:`REAL_TYPES`): the type of every number; with
        ``float`` the literals get an ``f`` suffix and libm's calls their float versions.

    Returns
    -------
    str
        A helper ``casadi_sq`` and ``static void <name>(const real *restrict in0, …,
        real *restrict out0, …)`` per function, in order.

    Raises
    ------
    RuntimeError
        If CasADi's code has a shape this rewriting does not know (work arrays, other
        helpers): generation stops rather than write different arithmetic.

    Notes
    -----
    One CasADi ``CodeGenerator`` (in a temporary directory) writes the functions, each with
    its libm calls scheduled first (:func:`calls_scheduled_first`; the extra output's
    stores are dropped). The statements are CasADi's, in CasADi's order; only the access to
    the arguments changes (``arg[i]? arg[i][j] : 0`` becomes ``in<i>[j]``,
    ``if (res[i]!=0) res[i][j]=`` becomes ``out<i>[j]=``) and ``(a?b:0)`` tests
    ``!(a>=0&&a<=0)`` (the same value, no implicit float-to-bool conversion). Static, so no
    kernel is visible outside the library's object and two libraries never collide;
    restrict and the fixed arguments let the compiler inline them into the API.
    """
    if real not in REAL_TYPES:
        raise ValueError(f"real must be one of {', '.join(REAL_TYPES)} (got {real!r})")
    scheduled = [calls_scheduled_first(fn) for fn in functions]
    gen = ca.CodeGenerator("kernels.c", {"prefix": "internal_"})
    for fn in scheduled:
        gen.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + os.sep)
        c_text = (Path(tmp) / "kernels.c").read_text(encoding="utf-8")
    wrappers = dict(_WRAPPER.findall(c_text))
    bodies = dict(_BODY.findall(c_text))
    parts = [f"static {real} casadi_sq({real} x)\n{{\n    return x * x;\n}}\n"]
    for fn in scheduled:
        inner = wrappers.get(fn.name())
        if inner is None or inner not in bodies:
            raise RuntimeError(f"{fn.name()} is not in CasADi's generated code")
        parts.append(f"/* {fn.name()}: CasADi's {inner}, libm calls first */\n"
                     + _kernel_body(fn.name(), bodies[inner], fn.n_in(), fn.n_out(), real,
                                    skip=1))
    return "\n".join(parts)
