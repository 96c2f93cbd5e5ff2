"""The CasADi side of the library: the kernel functions and CasADi's ``CodeGenerator``.

:func:`kernel_functions` builds, per controller, the five ``casadi.Function`` objects that go
into ``<prefix>_casadi.c`` (STYLE 6: one ``CodeGenerator``, ``.add`` each, ``.generate``);
:func:`generate_casadi` writes them, and :func:`kernel_sizes` reads back the work sizes the
wrapper's stack frames need.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..design.controller import DELTA_SIZE, ControllerDesign, controller_functions
from ..scenario import Scenario
from .names import DEFAULT_PREFIX, resolve_controllers, validate_c_identifier
from .rewrites import (
    _distinct,
    calls_first,
    constant_factors_first,
    constants_moved_to_shared_factors,
    distributed_constants,
    renamed,
    shared_reciprocals,
    unguarded_norms,
)

__all__ = ["KernelFunctions", "kernel_functions"]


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


