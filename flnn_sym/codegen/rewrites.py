"""Rewrites of CasADi SX graphs before code generation: shared reciprocals, guarded and
unguarded norms, constants folded and distributed, libm calls scheduled first.

Each rewrite returns a new ``casadi.Function`` that evaluates to the same values (tested);
:func:`flnn_sym.codegen.kernels.kernel_functions` applies them in order.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

import casadi as ca

__all__ = ["renamed", "shared_reciprocals", "unguarded_norms", "constant_factors_first",
           "distributed_constants", "constants_moved_to_shared_factors", "calls_first",
           "calls_scheduled_first"]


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
