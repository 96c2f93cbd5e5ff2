"""The CasADi side of the library: the kernel functions and CasADi's ``CodeGenerator``.

:func:`kernel_functions` builds, per controller, the five ``casadi.Function`` objects that go
into ``<prefix>_casadi.c`` (STYLE 6: one ``CodeGenerator``, ``.add`` each, ``.generate``);
:func:`generate_casadi` writes them, and :func:`kernel_sizes` reads back the work sizes the
wrapper's stack frames need.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ..controller import DELTA_SIZE, ControllerDesign, controller_functions
from ..scenario import Scenario
from .names import DEFAULT_PREFIX, resolve_controllers, validate_c_identifier

__all__ = ["KernelFunctions", "renamed", "kernel_functions", "generate_casadi",
           "kernel_sizes"]


@dataclass(frozen=True)
class KernelFunctions:
    """The CasADi functions of one controller that go into the C library.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    torque, adaptation : casadi.Function
        The verified functions of :func:`flnn_sym.controller.controller_functions`, renamed
        ``<prefix>_<controller>_torque`` / ``_adaptation``; generic in ``k``.
    law : casadi.Function
        ``(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, k) -> (tau, u_c, f_hat, dW_hat,
        dDelta_hat)``: both, fused, with the design's structural zeros of ``k`` compiled out.
    leakage : casadi.Function
        ``(h, k) -> (S_W, S_Delta)``: S = (I + h L)⁻¹ per block, L = −∂(derivative)/∂(state)
        of the adaptation law (its diagonal blocks).
    update : casadi.Function
        ``(h, W_hat, Delta_hat, dW_hat, dDelta_hat, S_W, S_Delta) -> (W_hat_next,
        Delta_hat_next)``: the semi-implicit Euler step.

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
    (F, P and Γ are mostly zero in the default design), then shares common subexpressions
    (``casadi.cse``): the nonzero constants are still read from ``k``. The leakage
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
    k_pattern = ca.vertcat(*[k[i] if k_values[i] != 0 else ca.SX(0)
                             for i in range(k_values.size)])
    args = list(inputs[:-1]) + [k_pattern]
    outs = ca.cse(list(fns.torque.call(args)) + list(fns.adaptation.call(args)))
    law = ca.Function(f"{prefix}_{controller}_law", inputs, outs, names_in,
                      list(fns.torque.name_out()) + list(fns.adaptation.name_out()))

    dW, dDelta = outs[3], outs[4]
    W_hat, Delta_hat = inputs[5], inputs[6]
    J_W = ca.jacobian(ca.vec(dW), ca.vec(W_hat))
    J_Delta = ca.jacobian(dDelta, Delta_hat)
    signals = ca.vertcat(*[ca.vec(x) for x in inputs[:-1]])
    if ca.depends_on(J_W, signals) or ca.depends_on(J_Delta, signals):
        raise ValueError(f"{controller}: the adaptation leakage depends on the signals; the "
                         "semi-implicit step needs a law affine in W_hat and Delta_hat")
    h = ca.SX.sym("h")
    S_W = ca.solve(ca.SX.eye(J_W.shape[0]) - h * J_W, ca.SX.eye(J_W.shape[0]))
    S_Delta = ca.solve(ca.SX.eye(DELTA_SIZE) - h * J_Delta, ca.SX.eye(DELTA_SIZE))
    leakage = ca.Function(f"{prefix}_{controller}_leakage", [h, k], [S_W, S_Delta],
                          ["h", "k"], ["S_W", "S_Delta"])

    n = scenario.flnn.neurons
    W_u, D_u = ca.SX.sym("W_hat", n, 2), ca.SX.sym("Delta_hat", DELTA_SIZE)
    dW_u, dD_u = ca.SX.sym("dW_hat", n, 2), ca.SX.sym("dDelta_hat", DELTA_SIZE)
    S_W_u = ca.SX.sym("S_W", S_W.sparsity())
    S_D_u = ca.SX.sym("S_Delta", S_Delta.sparsity())
    W_next = W_u + h * ca.reshape(ca.mtimes(S_W_u, ca.vec(dW_u)), n, 2)
    D_next = D_u + h * ca.mtimes(S_D_u, dD_u)
    update = ca.Function(f"{prefix}_{controller}_update",
                         [h, W_u, D_u, dW_u, dD_u, S_W_u, S_D_u], [W_next, D_next],
                         ["h", "W_hat", "Delta_hat", "dW_hat", "dDelta_hat", "S_W", "S_Delta"],
                         ["W_hat_next", "Delta_hat_next"])
    return KernelFunctions(controller=controller, torque=torque, adaptation=adaptation,
                           law=law, leakage=leakage, update=update)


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
    ``{"with_header": True, "prefix": internal_prefix}``; CasADi writes the files itself.
    """
    gen = ca.CodeGenerator(name, {"with_header": True, "prefix": internal_prefix})
    for fn in functions:
        gen.add(fn)
    gen.generate(str(directory) + os.sep)
    stem = name[:-2]
    return ((directory / f"{stem}.c").read_text(encoding="utf-8"),
            (directory / f"{stem}.h").read_text(encoding="utf-8"))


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
