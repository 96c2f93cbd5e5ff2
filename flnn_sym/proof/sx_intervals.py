"""Outward-rounded evaluation of a CasADi SX function over many boxes at once.

The instruction list of the function is replayed in the vectorised
:class:`~flnn_sym.proof.intervals.Interval`
or :class:`~flnn_sym.proof.intervals.Affine` arithmetic of :mod:`flnn_sym.proof.intervals`,
one array entry per box. :mod:`flnn_sym.proof.tape` replays the same kind of program in
mpmath's scalar intervals, for a few evaluations at high precision.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .intervals import Affine, Interval, up

__all__ = ["evaluate_sx_intervals"]


# --------------------------------------------------------------------------- SX in intervals
_UNARY = {ca.OP_NEG: "neg", ca.OP_SQ: "square", ca.OP_TWICE: "twice", ca.OP_INV: "inv",
          ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_SQRT: "sqrt", ca.OP_FABS: "abs",
          ca.OP_EXP: "exp", ca.OP_ASSIGN: "assign"}


_BINARY = {ca.OP_ADD: "add", ca.OP_SUB: "sub", ca.OP_MUL: "mul", ca.OP_DIV: "div"}


_OP_NAMES = {getattr(ca, k): k[3:].lower() for k in dir(ca) if k.startswith("OP_")}


class _IntervalOps:
    def __init__(self, lower, upper):
        self.lower, self.upper = lower, upper

    def input(self, col):
        return Interval(self.lower[:, col].copy(), self.upper[:, col].copy())

    def const(self, v):
        return Interval.point(np.full(self.lower.shape[0], float(v)))

    @staticmethod
    def apply(name, x):
        if name == "neg":
            return -x
        if name == "square":
            return x.square()
        if name == "twice":
            return x + x
        if name == "inv":
            return x.reciprocal()
        if name == "assign":
            return x
        return getattr(x, name)()

    @staticmethod
    def binary(name, x, y):
        if name == "mul" and x is y:
            return x.square()
        return {"add": x.__add__, "sub": x.__sub__, "mul": x.__mul__,
                "div": x.__truediv__}[name](y)

    @staticmethod
    def interval(x):
        return x

    @staticmethod
    def extreme(largest, x, y):
        pick = np.maximum if largest else np.minimum
        return Interval(pick(x.lo, y.lo), pick(x.hi, y.hi))


class _AffineOps(_IntervalOps):
    def __init__(self, lower, upper):
        super().__init__(lower, upper)
        self.varying = np.flatnonzero(np.any(upper > lower, axis=0))
        mid = 0.5 * lower[:, self.varying] + 0.5 * upper[:, self.varying]
        rad = np.maximum(up(upper[:, self.varying] - mid), up(mid - lower[:, self.varying]))
        forms = Affine.variables(mid, rad)
        self.forms = dict(zip(self.varying.tolist(), forms, strict=True))
        B = lower.shape[0]
        self.zero = Affine(np.zeros(B), np.zeros((B, len(self.varying))), np.zeros(B))

    def input(self, col):
        if col in self.forms:
            return self.forms[col]
        return Affine(self.lower[:, col].copy(), self.zero.a, self.zero.e)

    def const(self, v):
        return Affine.constant(float(v), self.zero)

    @staticmethod
    def apply(name, x):
        if name == "exp":
            return Affine.from_interval(x.interval().exp(), x.n)
        if name == "twice":
            return x.scale(2.0)
        if name == "inv":
            return x.reciprocal()
        return _IntervalOps.apply(name, x)

    @staticmethod
    def interval(x):
        return x.interval()

    @staticmethod
    def extreme(largest, x, y):
        return Affine.from_interval(_IntervalOps.extreme(largest, x.interval(), y.interval()),
                                    x.n)


def _run_sx(function: ca.Function, ops):
    """Run an SX function's instruction list in ``ops``; one value per output nonzero."""
    if not function.is_a("SXFunction"):
        raise ValueError(f"function {function.name()}: must be an SX function")
    offsets = np.cumsum([0] + [function.nnz_in(i) for i in range(function.n_in())])
    work = [None] * function.sz_w()
    outputs = [[None] * function.nnz_out(i) for i in range(function.n_out())]
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        if op == ca.OP_INPUT:
            i_in, nz = function.instruction_input(k)
            work[function.instruction_output(k)[0]] = ops.input(int(offsets[i_in] + nz))
        elif op == ca.OP_OUTPUT:
            i_out, nz = function.instruction_output(k)
            outputs[i_out][nz] = work[function.instruction_input(k)[0]]
        elif op == ca.OP_CONST:
            work[function.instruction_output(k)[0]] = ops.const(function.instruction_constant(k))
        elif op in _BINARY:
            a, b = function.instruction_input(k)
            work[function.instruction_output(k)[0]] = ops.binary(_BINARY[op], work[a], work[b])
        elif op in (ca.OP_FMIN, ca.OP_FMAX):
            a, b = function.instruction_input(k)
            work[function.instruction_output(k)[0]] = ops.extreme(op == ca.OP_FMAX, work[a],
                                                                  work[b])
        elif op in _UNARY:
            a = function.instruction_input(k)[0]
            work[function.instruction_output(k)[0]] = ops.apply(_UNARY[op], work[a])
        else:
            raise ValueError(f"function {function.name()}: operation "
                             f"{_OP_NAMES.get(op, op)} has no interval enclosure here")
    return outputs


def evaluate_sx_intervals(function: ca.Function, boxes, *, arithmetic: str = "affine"):
    """Enclose the outputs of a CasADi SX function over many boxes of its inputs.

    Parameters
    ----------
    function : casadi.Function
        An SX function (``is_a("SXFunction")``) of + − × ÷, neg, sq, twice, 1/x, sin, cos,
        sqrt, fabs, exp, fmin and fmax (CasADi writes integer powers with sq and ×).
    boxes : (lower, upper)
        Two (B, N) arrays: per box, bounds of every input nonzero, inputs in order
        (N = Σ ``function.nnz_in(i)``); a coordinate with lower = upper is that float.
    arithmetic : str
        ``affine`` (reduced affine forms whose shared symbols are the varying coordinates:
        enclosures of first order in the width) or ``interval`` (the natural interval
        extension).

    Returns
    -------
    list of Interval
        One per output; ``lo`` and ``hi`` of shape (B, rows, columns), structural zeros
        exactly 0.

    Raises
    ------
    ValueError
        For a function that is not SX, boxes of the wrong shape or lower > upper, or an
        operation without an enclosure here.

    Notes
    -----
    The instruction list (``instruction_id``, ``instruction_input``,
    ``instruction_output``, ``instruction_constant``) is executed once for all boxes with
    :class:`flnn_sym.proof.intervals.Interval` or :class:`~flnn_sym.proof.intervals.Affine`
    operands; every operation there encloses the exact result, so each output interval
    contains the function's exact value (real arithmetic on the SX constants) at every
    point of its box.
    """
    lower, upper = (np.atleast_2d(np.asarray(b, dtype=float)) for b in boxes)
    N = sum(function.nnz_in(i) for i in range(function.n_in()))
    if lower.shape != upper.shape or lower.shape[1] != N:
        raise ValueError(f"boxes: lower and upper must be (B, {N}) arrays")
    if np.any(~(lower <= upper)):
        raise ValueError("boxes: lower must be <= upper (and not NaN)")
    if arithmetic not in ("affine", "interval"):
        raise ValueError(f"arithmetic: must be affine or interval, got {arithmetic!r}")
    ops = (_AffineOps if arithmetic == "affine" else _IntervalOps)(lower, upper)
    B = lower.shape[0]
    out = []
    for i_out, values in enumerate(_run_sx(function, ops)):
        sp_out = function.sparsity_out(i_out)
        lo = np.zeros((B, sp_out.size1(), sp_out.size2()))
        hi = np.zeros_like(lo)
        rows, cols = sp_out.get_triplet()
        for v, r, c in zip(values, rows, cols, strict=True):
            iv = ops.interval(v)
            lo[:, r, c], hi[:, r, c] = iv.lo, iv.hi
        out.append(Interval(lo, hi))
    return out
