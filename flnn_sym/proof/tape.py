"""Outward-rounded interval evaluation of a CasADi SX function, instruction by instruction.

A ``casadi.Function`` built from SX expressions is a straight-line program: CasADi exposes its
instructions (``n_instructions``, ``instruction_id``, ``instruction_input``,
``instruction_output``, ``instruction_constant``). :func:`interval_function` replays that
program in :mod:`mpmath`'s interval arithmetic (``mpmath.iv``, outward rounding at the working
precision), so the result encloses the exact value of the very expression the rest of
flnn_sym evaluates in floating point — at a point (a degenerate interval) or over a box.

Constants: an SX constant is the float CasADi stored, which may be the rounding of an exact
number (π in ``sin(π t)``). Every constant that is not an integer is therefore widened to
the interval between its two neighbouring floats, which contains every real number the float
is a correct rounding of; integers are exact.

Only the operations that smooth scalar models need are supported; an unsupported operation
raises ``NotImplementedError`` naming it, never a silent wrong enclosure.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import mpmath

__all__ = ["IntervalFunction", "interval_function", "widen"]

_iv = mpmath.iv


def widen(value: float):
    """The interval of a stored float constant: exact for integers, else its two neighbours.

    Parameters
    ----------
    value : float
        A constant of the tape.

    Returns
    -------
    mpmath.iv.mpf
        ``[value, value]`` for an integer, ``[nextafter(value, −∞), nextafter(value, +∞)]``
        otherwise.

    Notes
    -----
    A stored integer is exact; any other float may be the rounding of a real number.
    """
    if not math.isfinite(value):
        raise ValueError(f"a non-finite constant {value!r} in the tape")
    if value == int(value):
        return _iv.mpf(value)
    return _iv.mpf([math.nextafter(value, -math.inf), math.nextafter(value, math.inf)])


def _pow(a, b):
    if b.a == b.b and b.a == int(b.a):
        return a ** int(b.a)
    if a.a <= 0:
        raise NotImplementedError("a real power of an interval that reaches 0 or below")
    return _iv.exp(b * _iv.log(a))


def _if_else_zero(c, x):
    if c.a > 0 or c.b < 0:
        return x
    if c.a == 0 and c.b == 0:
        return _iv.mpf(0)
    return _iv.mpf([min(0, x.a), max(0, x.b)])


_UNARY: dict[int, Callable] = {
    ca.OP_NEG: lambda a: -a,
    ca.OP_SQ: lambda a: a ** 2,
    ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a,
    ca.OP_SQRT: lambda a: _iv.sqrt(a),
    ca.OP_SIN: lambda a: _iv.sin(a),
    ca.OP_COS: lambda a: _iv.cos(a),
    ca.OP_TAN: lambda a: _iv.tan(a),
    ca.OP_EXP: lambda a: _iv.exp(a),
    ca.OP_LOG: lambda a: _iv.log(a),
    ca.OP_FABS: lambda a: abs(a),
    ca.OP_ASSIGN: lambda a: a,
}
"""Unary operations: mpmath's interval functions, each outward-rounded."""

_BINARY: dict[int, Callable] = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
    ca.OP_POW: _pow,
    ca.OP_CONSTPOW: _pow,
    ca.OP_FMIN: lambda a, b: _iv.mpf([min(a.a, b.a), min(a.b, b.b)]),
    ca.OP_FMAX: lambda a, b: _iv.mpf([max(a.a, b.a), max(a.b, b.b)]),
    ca.OP_IF_ELSE_ZERO: _if_else_zero,
}
"""Binary operations."""

_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


@dataclass(frozen=True)
class IntervalFunction:
    """A CasADi SX function replayed in interval arithmetic.

    Parameters
    ----------
    name : str
        The CasADi function's name.
    program : tuple of (int, tuple of int, tuple of int, float)
        The instructions: operation, inputs, outputs, constant.
    input_sizes : tuple of int
        Sizes of the inputs (dense column vectors).
    output_rows : tuple of tuple of int
        For each output (a column vector), the row of each structural nonzero; the other rows
        are exactly zero.
    output_sizes : tuple of int
        Sizes of the outputs.

    Notes
    -----
    Call it with one sequence of intervals (or floats, taken exactly) per input; it returns
    one list of ``mpmath.iv.mpf`` per output.
    """

    name: str
    program: tuple[tuple[int, tuple[int, ...], tuple[int, ...], float], ...]
    input_sizes: tuple[int, ...]
    output_rows: tuple[tuple[int, ...], ...]
    output_sizes: tuple[int, ...]

    def __call__(self, *inputs: Sequence) -> list[list]:
        """Evaluate the enclosure.

        Parameters
        ----------
        *inputs : sequence of (float or mpmath.iv.mpf)
            One sequence per input of the function, of its size.

        Returns
        -------
        list of list of mpmath.iv.mpf
            One list per output, each entry an interval that contains the exact value.
        """
        if len(inputs) != len(self.input_sizes):
            raise ValueError(f"{self.name}: {len(self.input_sizes)} inputs, got {len(inputs)}")
        values = []
        for i, (given, size) in enumerate(zip(inputs, self.input_sizes, strict=True)):
            given = list(given)
            if len(given) != size:
                raise ValueError(f"{self.name}: input {i} has {size} entries, got {len(given)}")
            values.append([v if isinstance(v, _iv.mpf) else _iv.mpf(float(v)) for v in given])
        work: dict[int, object] = {}
        outputs = [[_iv.mpf(0)] * size for size in self.output_sizes]
        for op, args, res, constant in self.program:
            if op == ca.OP_INPUT:
                work[res[0]] = values[args[0]][args[1]]
            elif op == ca.OP_OUTPUT:
                outputs[res[0]][self.output_rows[res[0]][res[1]]] = work[args[0]]
            elif op == ca.OP_CONST:
                work[res[0]] = widen(constant)
            elif op in _UNARY:
                work[res[0]] = _UNARY[op](work[args[0]])
            else:
                work[res[0]] = _BINARY[op](work[args[0]], work[args[1]])
        return outputs


def interval_function(fn: ca.Function) -> IntervalFunction:
    """The interval replay of an SX function.

    Parameters
    ----------
    fn : casadi.Function
        An SXFunction with dense column-vector inputs and outputs.

    Returns
    -------
    IntervalFunction
        The replayable program.

    Notes
    -----
    Raises ``NotImplementedError`` naming the first operation that has no interval rule, and
    ``ValueError`` for an MX function or a non-vector input.
    """
    if not fn.is_a("SXFunction"):
        raise ValueError(f"{fn.name()}: an SX function is needed, got {fn.class_name()}")
    for i in range(fn.n_in()):
        if fn.size2_in(i) != 1 or fn.nnz_in(i) != fn.size1_in(i):
            raise ValueError(f"{fn.name()}: input {i} must be a dense column vector")
    for i in range(fn.n_out()):
        if fn.size2_out(i) != 1:
            raise ValueError(f"{fn.name()}: output {i} must be a column vector")
    program = []
    known = set(_UNARY) | set(_BINARY) | {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op not in known:
            raise NotImplementedError(f"{fn.name()}: no interval rule for "
                                      f"{_NAMES.get(op, op)}")
        program.append((op, tuple(fn.instruction_input(k)), tuple(fn.instruction_output(k)),
                        float(fn.instruction_constant(k))))
    return IntervalFunction(name=fn.name(), program=tuple(program),
                            input_sizes=tuple(fn.nnz_in(i) for i in range(fn.n_in())),
                            output_rows=tuple(tuple(fn.sparsity_out(i).row())
                                              for i in range(fn.n_out())),
                            output_sizes=tuple(fn.size1_out(i) for i in range(fn.n_out())))
