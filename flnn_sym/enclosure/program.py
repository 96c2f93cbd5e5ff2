"""A CasADi SX function as a straight-line program for the interval Taylor evaluator.

:func:`program_of` reads the instruction list of a ``casadi.Function (t, x) -> (f, g)``
(``n_instructions``, ``instruction_id``, ``instruction_input``, ``instruction_output``,
``instruction_constant``) into single-assignment arrays: one value per instruction, its
operation (:data:`OPCODES`), its operands, its constant, which state component an input reads,
and whether it depends on the state (else its gradient is zero and is not carried). The
evaluator in ``taylor.c`` runs these arrays; nothing is transcribed by hand, so the enclosed
right-hand side is the CasADi graph itself, constants included (the float constants CasADi
holds, e.g. the float of π, are the ODE that is enclosed, as they are the ODE the simulation
integrates).

:func:`loop_program` builds that function for a closed loop: f is
``ClosedLoop.rhs(t, s, p, d, k)`` with the true arm p, the amplitudes d and the design k built
in (CasADi folds them), g = (e, ė) from ``ClosedLoop.outputs``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .sources import ClosedLoop

__all__ = ["OPCODES", "Program", "UnsupportedOperation", "program_of", "loop_program"]

OPCODES = {"const": 0, "t": 1, "x": 2, "add": 3, "sub": 4, "mul": 5, "div": 6, "neg": 7,
           "twice": 8, "sq": 9, "inv": 10, "exp": 11, "sin": 12, "cos": 13, "sqrt": 14,
           "fabs": 15, "lt": 16, "le": 17, "not": 18, "if_else_zero": 19}
"""The evaluator's operations (the ``ENC_*`` codes of ``taylor.c``)."""

_CASADI = {"OP_ADD": "add", "OP_SUB": "sub", "OP_MUL": "mul", "OP_DIV": "div", "OP_NEG": "neg",
           "OP_TWICE": "twice", "OP_SQ": "sq", "OP_INV": "inv", "OP_EXP": "exp",
           "OP_SIN": "sin", "OP_COS": "cos", "OP_SQRT": "sqrt", "OP_FABS": "fabs",
           "OP_LT": "lt", "OP_LE": "le", "OP_NOT": "not", "OP_IF_ELSE_ZERO": "if_else_zero"}
_UNARY = {"neg", "twice", "sq", "inv", "exp", "sin", "cos", "sqrt", "fabs", "not"}


class UnsupportedOperation(ValueError):
    """The function uses an operation the interval Taylor evaluator does not implement.

    Parameters
    ----------
    operation : str
        CasADi's name of it (``OP_...``).

    Notes
    -----
    Raised by :func:`program_of`; the message names the operation.
    """

    def __init__(self, operation: str) -> None:
        self.operation = operation
        super().__init__(f"right-hand side: operation {operation} has no interval Taylor "
                         f"rule (supported: {', '.join(sorted(_CASADI))})")


@dataclass(frozen=True)
class Program:
    """A straight-line program ``(t, x) -> (f, g)`` in single-assignment form.

    Parameters
    ----------
    op, a1, a2 : (m,) int32 ndarray
        Operation and operand instructions (−1: none) of each instruction.
    const : (m,) float ndarray
        The constant of a ``const`` instruction.
    xin : (m,) int32 ndarray
        The state component an ``x`` instruction reads.
    dep : (m,) uint8 ndarray
        1 where the value depends on the state.
    out : (n + ny,) int32 ndarray
        The instruction of each component of f, then of g.
    n, ny : int
        Lengths of x (and f) and of g.
    names : tuple of str
        The operation of each instruction (for messages).

    Notes
    -----
    Built by :func:`program_of`; run by :class:`flnn_sym.enclosure.native.TaylorEvaluator`.
    """

    op: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    const: np.ndarray
    xin: np.ndarray
    dep: np.ndarray
    out: np.ndarray
    n: int
    ny: int
    names: tuple[str, ...]

    @property
    def size(self) -> int:
        """int : Number of instructions."""
        return int(self.op.size)


def program_of(fn: ca.Function) -> Program:
    """The single-assignment program of an SX function ``(t, x) -> (f, g)``.

    Parameters
    ----------
    fn : casadi.Function
        An SX function of a scalar t and a vector x with two dense outputs: f (same length as
        x) and g.

    Returns
    -------
    Program
        The program.

    Raises
    ------
    UnsupportedOperation
        When ``fn`` uses an operation without an interval Taylor rule.
    ValueError
        When the shapes are not those above.

    Notes
    -----
    CasADi reuses its work registers; each register is mapped to the instruction that last
    wrote it, so every value of the program is written once.
    """
    if fn.n_in() != 2 or fn.n_out() != 2 or fn.nnz_in(0) != 1:
        raise ValueError("right-hand side must be a function (t, x) -> (f, g) of a scalar t")
    n, ny = fn.nnz_in(1), fn.nnz_out(1)
    if fn.nnz_out(0) != n or fn.size1_out(0) * fn.size2_out(0) != n or \
            fn.size1_out(1) * fn.size2_out(1) != ny:
        raise ValueError("right-hand side: f must be dense and as long as x, g dense")
    names = {getattr(ca, name): name for name in dir(ca) if name.startswith("OP_")}
    op, a1, a2, const, xin, dep, labels = [], [], [], [], [], [], []
    register: dict[int, int] = {}
    out = np.full(n + ny, -1, dtype=np.int32)

    def emit(code: str, first: int = -1, second: int = -1, value: float = 0.0,
             component: int = 0, depends: int = 0) -> int:
        op.append(OPCODES[code])
        a1.append(first)
        a2.append(second)
        const.append(value)
        xin.append(component)
        dep.append(depends)
        labels.append(code)
        return len(op) - 1

    for i in range(fn.n_instructions()):
        name = names.get(fn.instruction_id(i), str(fn.instruction_id(i)))
        inputs, outputs = fn.instruction_input(i), fn.instruction_output(i)
        if name == "OP_INPUT":
            which, nz = inputs
            register[outputs[0]] = emit("t") if which == 0 else \
                emit("x", component=nz, depends=1)
        elif name == "OP_OUTPUT":
            which, nz = outputs
            out[nz if which == 0 else n + nz] = register[inputs[0]]
        elif name == "OP_CONST":
            register[outputs[0]] = emit("const", value=float(fn.instruction_constant(i)))
        elif name in _CASADI:
            code = _CASADI[name]
            args = [register[r] for r in inputs]
            if code in _UNARY:
                args = args[:1]
            first = args[0]
            second = args[1] if len(args) > 1 else -1
            depends = int(any(dep[a] for a in args))
            if code in ("lt", "le", "not"):
                depends = 0                  # piecewise constant: zero gradient
            register[outputs[0]] = emit(code, first, second, depends=depends)
        else:
            raise UnsupportedOperation(name)
    if np.any(out < 0):
        raise ValueError("right-hand side: an output component is not written (not dense)")
    return Program(op=np.array(op, dtype=np.int32), a1=np.array(a1, dtype=np.int32),
                   a2=np.array(a2, dtype=np.int32), const=np.array(const, dtype=float),
                   xin=np.array(xin, dtype=np.int32), dep=np.array(dep, dtype=np.uint8),
                   out=out, n=n, ny=ny, names=tuple(labels))


def loop_program(loop: ClosedLoop, p: np.ndarray, d: np.ndarray, k: np.ndarray) -> Program:
    """The program of a closed loop with the arm, amplitudes and design built in.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop (its ``rhs`` and ``outputs`` are the simulation's).
    p : (9,) ndarray
        The true arm.
    d : (2,) ndarray
        Disturbance amplitudes.
    k : ndarray
        Packed design constants.

    Returns
    -------
    Program
        f = ``loop.rhs(t, s, p, d, k)``, g = (e, ė) of ``loop.outputs``.

    Notes
    -----
    The function is expanded to SX with p, d, k as constants, so CasADi folds what they fix.
    """
    t = ca.SX.sym("t")
    s = ca.SX.sym("s", loop.state_size)
    args = (t, s, ca.DM(np.asarray(p, float)), ca.DM(np.asarray(d, float)),
            ca.DM(np.asarray(k, float)))
    ds = loop.rhs(*args)
    outs = loop.outputs(*args)
    g = ca.vertcat(outs[0], outs[1])
    fn = ca.Function("flnn_enclosure_loop", [t, s], [ca.densify(ds), ca.densify(g)])
    return program_of(fn)
