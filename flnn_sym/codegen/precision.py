"""A derived tolerance for the single-precision library: first-order rounding-error bounds.

The float library evaluates the same straight-line programs as the double one (CasADi's SX
instructions, in CasADi's order). :func:`rounding_bound` replays such a program in double
precision and carries, next to every value, a bound on its error when each operation is
rounded to a unit roundoff ``u`` (running error analysis, Higham, *Accuracy and Stability of
Numerical Algorithms*, 2nd ed., §3.3): for z = x ∘ y with errors e_x, e_y,

    e_z = |∂z/∂x| e_x + |∂z/∂y| e_y + u_op |z|,

u_op = u for +, −, ×, ÷, √ (IEEE 754 correctly rounded) and ``LIBM_ULPS`` · u for exp, sin,
cos (glibc's and newlib's float versions are within 1 ulp; 2 is taken). Constants are
rounded once (u |c|). The bound is first order: terms O(u²) and a comparison that flips
(a branch of ``if_else_zero``) are outside it, which :data:`SECOND_ORDER_FACTOR` covers for
the first and the test vectors' margin to the switching surfaces for the second.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from ..design.controller import ControllerDesign
from ..scenario import Scenario

__all__ = ["FLOAT_UNIT_ROUNDOFF", "LIBM_ULPS", "SECOND_ORDER_FACTOR", "rounding_bound",
           "float_tolerance"]

FLOAT_UNIT_ROUNDOFF = 2.0 ** -24
"""Unit roundoff of IEEE 754 single precision (round to nearest)."""

LIBM_ULPS = 2.0
"""Error of libm's expf, sinf, cosf, sqrtf in units of u (they are within 1 ulp = 2u)."""

SECOND_ORDER_FACTOR = 2.0
"""Factor on the first-order bound for the neglected O(u²) terms."""


def _unary(op: int, a: np.ndarray, ea: np.ndarray, u: float) -> tuple[np.ndarray, np.ndarray]:
    ul = LIBM_ULPS * u
    if op == ca.OP_NEG:
        return -a, ea
    if op == ca.OP_ASSIGN:
        return a, ea
    if op == ca.OP_TWICE:
        return 2 * a, 2 * ea
    if op == ca.OP_FABS:
        return np.abs(a), ea
    if op == ca.OP_SQ:
        z = a * a
        return z, 2 * np.abs(a) * ea + u * np.abs(z)
    if op == ca.OP_INV:
        z = 1 / a
        return z, ea * z * z + u * np.abs(z)
    if op == ca.OP_SQRT:
        z = np.sqrt(a)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(z > 0, ea / (2 * z), np.sqrt(ea))
        return z, d + ul * z
    if op == ca.OP_EXP:
        z = np.exp(a)
        return z, z * ea + ul * z
    if op == ca.OP_SIN:
        z = np.sin(a)
        return z, np.abs(np.cos(a)) * ea + ul * np.abs(z) + ul * u
    if op == ca.OP_COS:
        z = np.cos(a)
        return z, np.abs(np.sin(a)) * ea + ul * np.abs(z) + ul * u
    raise NotImplementedError(f"no rounding rule for {op}")


def _binary(op: int, a, ea, b, eb, u: float) -> tuple[np.ndarray, np.ndarray]:
    if op == ca.OP_ADD:
        z = a + b
        return z, ea + eb + u * np.abs(z)
    if op == ca.OP_SUB:
        z = a - b
        return z, ea + eb + u * np.abs(z)
    if op == ca.OP_MUL:
        z = a * b
        return z, np.abs(b) * ea + np.abs(a) * eb + u * np.abs(z)
    if op == ca.OP_DIV:
        z = a / b
        return z, (ea + np.abs(z) * eb) / np.abs(b) + u * np.abs(z)
    if op in (ca.OP_LT, ca.OP_LE):
        return (a < b if op == ca.OP_LT else a <= b).astype(float), np.zeros_like(a)
    if op == ca.OP_IF_ELSE_ZERO:
        return np.where(a != 0, b, 0.0), np.where(a != 0, eb, 0.0)
    if op in (ca.OP_FMIN, ca.OP_FMAX):
        return (np.minimum(a, b) if op == ca.OP_FMIN else np.maximum(a, b)), np.maximum(ea, eb)
    raise NotImplementedError(f"no rounding rule for {op}")


def rounding_bound(fn: ca.Function, inputs: Sequence[np.ndarray],
                   errors: Sequence[np.ndarray] | None = None, *,
                   u: float = FLOAT_UNIT_ROUNDOFF) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Values and first-order rounding-error bounds of an SX function, for many points.

    Parameters
    ----------
    fn : casadi.Function
        An SX function (straight-line program).
    inputs : sequence of ndarray
        Per input, its nonzeros × points: shape ``(nnz_in(i), m)``.
    errors : sequence of ndarray or None
        Bounds on the inputs' absolute errors, same shapes; default zero (exact inputs).
    u : float
        Unit roundoff of the arithmetic; default single precision.

    Returns
    -------
    tuple of list of ndarray
        The outputs' nonzeros ``(nnz_out(j), m)`` (evaluated in double) and the bounds on
        their absolute errors in the arithmetic of ``u``, times
        :data:`SECOND_ORDER_FACTOR`.

    Raises
    ------
    NotImplementedError
        For an operation without a rounding rule (never a silent bound).

    Notes
    -----
    The instructions are CasADi's (``instruction_id``, ``instruction_input``,
    ``instruction_output``, ``instruction_constant``), the same program the generated C
    evaluates, so the bound is of that code, not of another formula for the same law.
    """
    if not fn.is_a("SXFunction"):
        raise ValueError(f"{fn.name()}: an SX function is needed")
    values_in = [np.atleast_2d(np.asarray(x, dtype=float)) for x in inputs]
    m = values_in[0].shape[1]
    if errors is None:
        errors = [np.zeros_like(x) for x in values_in]
    errors_in = [np.atleast_2d(np.asarray(e, dtype=float)) for e in errors]
    work: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    out_v = [np.zeros((fn.nnz_out(j), m)) for j in range(fn.n_out())]
    out_e = [np.zeros((fn.nnz_out(j), m)) for j in range(fn.n_out())]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for k in range(fn.n_instructions()):
            op = fn.instruction_id(k)
            args, res = fn.instruction_input(k), fn.instruction_output(k)
            if op == ca.OP_INPUT:
                work[res[0]] = (values_in[args[0]][args[1]], errors_in[args[0]][args[1]])
            elif op == ca.OP_OUTPUT:
                out_v[res[0]][res[1]], out_e[res[0]][res[1]] = work[args[0]]
            elif op == ca.OP_CONST:
                c = fn.instruction_constant(k)
                exact = float(np.float32(c)) == c
                work[res[0]] = (np.full(m, c), np.full(m, 0.0 if exact else u * abs(c)))
            elif len(args) == 1:
                work[res[0]] = _unary(op, *work[args[0]], u)
            else:
                work[res[0]] = _binary(op, *work[args[0]], *work[args[1]], u)
    return out_v, [SECOND_ORDER_FACTOR * e for e in out_e]


def float_tolerance(*, csv: str | Path, scenario: Scenario, design: ControllerDesign) -> dict:
    """The relative tolerance the float library must meet on a file of test vectors.

    Parameters
    ----------
    csv : str or Path
        Test vectors written with ``real="float"`` (inputs exactly representable in float).
    scenario : Scenario
        The scenario of the library.
    design : ControllerDesign
        Its constants (rounded to float in the library: an input error of the kernels).

    Returns
    -------
    dict
        ``rtol`` (the largest bound over rows and quantities, measured as the C driver
        measures: max |error| over a quantity's entries over max |reference|), ``by_group``
        (quantity → its largest bound) and ``rows`` (rows with an OK status, bounded).

    Notes
    -----
    Per row: :func:`rounding_bound` of the law at the row's inputs; of the leakage at h;
    of the update with the law's and the leakage's bounds as input errors — the chain the
    library runs.
    """
    from .kernels import kernel_functions
    from .vectors import vector_csv_columns

    n = scenario.flnn.neurons
    nw = 2 * n
    cols = vector_csv_columns(n)
    with open(csv, encoding="utf-8") as handle:
        lines = handle.read().splitlines()[1:]
    rows = [line.split(",") for line in lines if line]
    k = design.constants()
    k_err = np.abs(k - k.astype(np.float32).astype(float))
    groups = ("tau", "u_c", "f_hat", "dW_hat", "dDelta_hat", "W_hat_next", "Delta_hat_next")
    worst = dict.fromkeys(groups, 0.0)
    count = 0
    for controller in sorted({r[0] for r in rows}):
        data = np.array([[float(v) for v in r[1:]] for r in rows if r[0] == controller]).T
        col = {name: i for i, name in enumerate(cols[1:])}
        ok = (data[col["status"]] == 0) & (data[col["step_status"]] == 0)
        data = data[:, ok]
        m = data.shape[1]
        if m == 0:
            continue
        count += m

        def take(name: str, size: int, data=data, col=col) -> np.ndarray:
            start = col[f"{name}1"] if size > 1 or f"{name}1" in col else col[name]
            return data[start:start + size]

        kf = kernel_functions(controller=controller, scenario=scenario, design=design)
        signals = [take(s, 2) for s in ("q", "dq", "q_d", "dq_d", "ddq_d")]
        W, D = take("W_hat", nw), take("Delta_hat", 5)
        kk = np.repeat(k[:, None], m, axis=1)
        ke = np.repeat(k_err[:, None], m, axis=1)
        zero = [np.zeros_like(x) for x in signals + [W, D]]
        law_v, law_e = rounding_bound(kf.law, signals + [W, D, kk], zero + [ke])
        h = data[col["h"]][None, :]
        leak_v, leak_e = rounding_bound(kf.leakage, [h, kk], [np.zeros_like(h), ke])
        upd_v, upd_e = rounding_bound(
            kf.update, [h, W, D, law_v[3], law_v[4], leak_v[0], leak_v[1]],
            [np.zeros_like(h), np.zeros_like(W), np.zeros_like(D), law_e[3], law_e[4],
             leak_e[0], leak_e[1]])
        bounds = law_e + upd_e
        refs = law_v + upd_v
        for g, e, v in zip(groups, bounds, refs, strict=True):
            if v.shape[0] == 0:          # structurally zero (Theorem 1's dDelta_hat)
                continue
            den = np.abs(v).max(axis=0)
            rel = np.where(den > 0, e.max(axis=0) / np.where(den > 0, den, 1), e.max(axis=0))
            worst[g] = max(worst[g], float(rel.max()))
    return {"rtol": max(worst.values()), "by_group": worst, "rows": count}
