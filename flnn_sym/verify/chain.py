"""The symbolic chain V̇ = (15) <= (16) <= (17) <= −λV + δ (19) as one named CasADi function.

:func:`chain_function` builds, for a closed loop and a certificate, every quantity the checks
compare at one state; :func:`evaluate_chain` maps it over a run's samples.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..caches import cached
from ..design.controller import ControllerDesign, unpack_state
from ..design.theorem import Theorem
from ..model.paper import model_functions
from ..scenario import PARAM_NAMES
from ..simulation.closed_loop import ClosedLoop
from .cache import Keyed, digest
from .runs import RunData

__all__ = ["OUTPUTS", "GLOBAL_ERROR_FACTOR", "chain_function", "evaluate_chain"]

GLOBAL_ERROR_FACTOR = 10.0
"""Factor from CVODES's local error control (rtol·|s_i| + atol per state) to the global error
of the dense output, in the V error estimate Σ|∂V/∂s_i|(rtol|s_i| + atol). A tolerance study
on the default scenario (rtol 1e-8 against 1e-11) measured at most 2.0 (thm1) and 3.9
(thm2); 10 covers that with room, and the estimate is a small part of every tolerance."""

OUTPUTS = ("V", "Vdot", "V_noise", "term_Q", "term_f", "term_I", "term_uc", "term_W",
           "term_Delta", "e15", "e16", "e17", "e19", "scale15", "scale16", "scale17",
           "scale19", "x_norm", "eps_norm", "f_norm", "eta", "psi", "lam_min_M_inv",
           "frob_I_M_inv", "W_tilde_norm", "Delta_tilde_norm",
           *(f"step{i}_{side}" for i in range(4) for side in ("lhs", "rhs", "scale")))
"""The outputs of :func:`chain_function`, in order."""


def _cert_key(certificate) -> str:
    extra = ([certificate.gamma, certificate.eps_N, certificate.kappa]
             if certificate.theorem == Theorem.THM1 else
             [*certificate.eta, *certificate.Delta, certificate.kappa1, certificate.kappa2,
              *np.ravel(certificate.Gamma)])
    return digest(certificate.theorem, certificate.label, certificate.P, certificate.Q,
                  certificate.F, certificate.W,
                  [certificate.lam, certificate.delta, certificate.lam_min_Q,
                   certificate.PB_norm, certificate.c0, certificate.nu, *extra])


def chain_function(fn: ClosedLoop, certificate, design: ControllerDesign, *,
                   rtol: float, atol: float) -> ca.Function:
    """Every quantity of the checks at one state, as a named CasADi function.

    Parameters
    ----------
    fn : ClosedLoop
        The closed loop whose right-hand side gives V̇.
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    design : ControllerDesign
        The controller's constants ``k``.
    rtol, atol : float
        Integrator tolerances (for the V error estimate ``V_noise``).

    Returns
    -------
    casadi.Function
        ``flnn_verify_chain_<thm>(t, s, p, d)`` with the outputs named in :data:`OUTPUTS`:
        V of (13)/(28); V̇ = ∂V/∂t + ∂V/∂s · rhs (exact, by AD); the terms of (15) and
        e15 = (15), e16 = (16), e17 = (17), e19 = −λV + δ; their magnitude scales; ‖x‖,
        ‖ε‖ = ‖f − Wᵀφ‖, ‖f‖, η(‖x‖), Δ̂ᵀΨ, λ_min(M⁻¹), ‖I − M⁻¹‖_F, ‖W̃‖, ‖Δ̃‖.

    Notes
    -----
    Theorem 1: (15) = −½xᵀQx + xᵀPB(W̃ᵀφ + ε) + xᵀPB(I − M⁻¹)Ŵᵀφ + xᵀPBM⁻¹u_c +
    tr(W̃ᵀF⁻¹W̃̇), (16) = −½xᵀQx + κtr(W̃ᵀŴ) + ‖x‖‖PB‖ε_N + νc₀,
    (17) = −½(λ_min(Q) − γ)‖x‖² − ½κ‖W̃‖² + δ. Theorem 2 (V of (28), W of the certificate):
    (15) gains −Δ̃ᵀΓ⁻¹Δ̂̇, (16) = −½xᵀQx + κ₁tr(W̃ᵀŴ) + κ₂Δ̃ᵀΔ̂ + ν and
    (17) = −½λ_min(Q)‖x‖² − ½κ₁‖W̃‖² − ½κ₂‖Δ̃‖² + δ₂. W̃̇ = −Ŵ̇ and Δ̂̇ come from ``fn.rhs``,
    u_c, f̂, f, φ from ``fn.outputs``, so a broken closed loop shows up in the chain. Cached
    by value (the loop, a digest of the certificate's numbers, k, the tolerances).
    """
    k = tuple(float(v) for v in design.constants())
    return _chain(fn, Keyed((_cert_key(certificate),), certificate), k, rtol, atol)


@cached(maxsize=64)
def _chain(fn: ClosedLoop, keyed: Keyed, k: tuple, rtol: float, atol: float) -> ca.Function:
    certificate = keyed.value
    t, s = ca.SX.sym("t"), ca.SX.sym("s", fn.state_size)
    p, d = ca.SX.sym("p", len(PARAM_NAMES)), ca.SX.sym("d", 2)
    q = _quantities(fn, certificate, ca.DM(np.array(k)), t, s, p, d)
    if certificate.theorem == Theorem.THM2:
        e15_extra, e16_terms, e17_terms, steps = _thm2_terms(certificate, q)
    else:
        e15_extra, e16_terms, e17_terms, steps = _thm1_terms(certificate, q)
    V = q["V"]
    ts = ca.vertcat(t, s)
    Vdot = ca.jtimes(V, ts, ca.vertcat(1, q["ds"]))
    grad = ca.gradient(V, s)
    V_noise = GLOBAL_ERROR_FACTOR * ca.dot(ca.fabs(grad), rtol * ca.fabs(s) + atol)
    e15_terms = [q["term_Q"], q["term_f"], q["term_I"], q["term_uc"], q["term_W"], e15_extra]
    e19_terms = [-certificate.lam * V, ca.SX(certificate.delta)]
    e15, e16, e17, e19 = (_total(g) for g in (e15_terms, e16_terms, e17_terms, e19_terms))
    M_inv = q["M_inv"]
    a, c, bb = M_inv[0, 0], M_inv[1, 1], M_inv[0, 1]
    lam_min_M_inv = 0.5 * (a + c) - ca.sqrt(0.25 * (a - c) ** 2 + bb**2)
    values = {
        "V": V, "Vdot": Vdot, "V_noise": V_noise, "term_Q": q["term_Q"],
        "term_f": q["term_f"], "term_I": q["term_I"], "term_uc": q["term_uc"],
        "term_W": q["term_W"], "term_Delta": e15_extra,
        "e15": e15, "e16": e16, "e17": e17, "e19": e19,
        "scale15": ca.fabs(Vdot) + _magnitude(e15_terms),
        "scale16": _magnitude(e15_terms, e16_terms),
        "scale17": _magnitude(e16_terms, e17_terms),
        "scale19": _magnitude(e17_terms, e19_terms),
        "x_norm": q["x_norm"], "eps_norm": ca.norm_2(q["eps"]), "f_norm": ca.norm_2(q["f"]),
        "eta": q["eta"], "psi": q["psi"], "lam_min_M_inv": lam_min_M_inv,
        "frob_I_M_inv": ca.norm_fro(ca.DM.eye(2) - M_inv),
        "W_tilde_norm": ca.norm_fro(q["W_tilde"]),
        "Delta_tilde_norm": q["Delta_tilde_norm"],
    }
    for i, (lhs_terms, rhs_terms) in enumerate(steps):
        values[f"step{i}_lhs"] = _total(lhs_terms)
        values[f"step{i}_rhs"] = _total(rhs_terms)
        values[f"step{i}_scale"] = _magnitude(lhs_terms, rhs_terms)
    return ca.Function(f"flnn_verify_chain_{certificate.theorem}", [t, s, p, d],
                       [values[name] for name in OUTPUTS], ["t", "s", "p", "d"], list(OUTPUTS))


def _total(terms):
    return sum(terms[1:], terms[0])


def _magnitude(*groups):
    return sum((ca.fabs(term) for group in groups for term in group), ca.SX(0))


def _quantities(fn: ClosedLoop, certificate, k, t, s, p, d) -> dict:
    """V of (13), x, W̃, ε, M⁻¹ and the terms of (15) shared by both theorems."""
    n = fn.neurons
    names = fn.outputs.name_out()
    out = dict(zip(names, fn.outputs(t, s, p, d, k), strict=True))
    ds = fn.rhs(t, s, p, d, k)
    W_hat = ca.reshape(s[4:4 + 2 * n], n, 2)
    dW_hat = ca.reshape(ds[4:4 + 2 * n], n, 2)
    x = ca.vertcat(out["e"], out["de"])
    P = ca.DM(certificate.P)
    Q = ca.DM(certificate.Q)
    F_inv = ca.DM(np.linalg.inv(certificate.F))
    W = ca.DM(certificate.W)
    b = (P @ x)[2:4]                                   # Bᵀ P x
    W_tilde = W - W_hat
    phi, f, f_hat, u_c = out["phi"], out["f"], out["f_hat"], out["u_c"]
    eps = f - W.T @ phi
    M_inv = model_functions().M_inv(s[0:2], p)
    eye = ca.DM.eye(2)
    return {
        "s": s, "ds": ds, "n": n, "W_hat": W_hat, "W_tilde": W_tilde, "b": b, "phi": phi,
        "f": f, "f_hat": f_hat, "eps": eps, "M_inv": M_inv,
        "V": 0.5 * ca.dot(x, P @ x) + 0.5 * ca.trace(W_tilde.T @ F_inv @ W_tilde),
        "x_norm": ca.norm_2(x),
        "term_Q": -0.5 * ca.dot(x, Q @ x),
        "term_f": ca.dot(b, W_tilde.T @ phi + eps),
        "term_I": ca.dot(b, (eye - M_inv) @ f_hat),
        "term_uc": ca.dot(b, M_inv @ u_c),
        "term_W": ca.trace(W_tilde.T @ F_inv @ (-dW_hat)),
        "eta": ca.SX(0), "psi": ca.SX(0), "Delta_tilde_norm": ca.SX(0),
    }


def _thm1_terms(certificate, q: dict):
    """Theorem 1: the extra term of (15) (none), (16), (17) and the lemma steps."""
    W_tilde, b, x_norm = q["W_tilde"], q["b"], q["x_norm"]
    trace_term = certificate.kappa * ca.trace(W_tilde.T @ q["W_hat"])
    e16_terms = [q["term_Q"], trace_term, x_norm * certificate.PB_norm * certificate.eps_N,
                 ca.SX(certificate.nu * certificate.c0)]
    e17_terms = [-0.5 * (certificate.lam_min_Q - certificate.gamma) * x_norm**2,
                 -0.5 * certificate.kappa * ca.sumsqr(W_tilde), ca.SX(certificate.delta)]
    steps = [([ca.dot(b, W_tilde.T @ q["phi"]), q["term_W"]], [trace_term]),
             ([ca.dot(b, q["eps"])], [e16_terms[2]]),
             ([q["term_I"], q["term_uc"]], [e16_terms[3]]),
             ([ca.SX(0)], [ca.SX(0)])]
    return ca.SX(0), e16_terms, e17_terms, steps


def _thm2_terms(certificate, q: dict):
    """Theorem 2: V of (28) and −Δ̃ᵀΓ⁻¹Δ̂̇ of (15), (16), (17), the lemma steps (updates q)."""
    s, ds, n = q["s"], q["ds"], q["n"]
    W_tilde, b, x_norm = q["W_tilde"], q["b"], q["x_norm"]
    Gamma_inv = ca.DM(np.linalg.inv(certificate.Gamma))
    Delta = ca.DM(certificate.Delta)
    Delta_hat = s[4 + 2 * n:]
    dDelta_hat = ds[4 + 2 * n:]
    Delta_tilde = Delta - Delta_hat
    q["V"] = q["V"] + 0.5 * ca.dot(Delta_tilde, Gamma_inv @ Delta_tilde)
    term_Delta = -ca.dot(Delta_tilde, Gamma_inv @ dDelta_hat)
    eta_c = certificate.eta
    q["eta"] = eta_c[0] + eta_c[1] * x_norm + eta_c[2] * x_norm**2
    Psi = ca.vertcat(1, x_norm, x_norm**2, ca.norm_2(q["phi"]), ca.norm_2(q["f_hat"]))
    psi = q["psi"] = ca.dot(Delta_hat, Psi)
    q["Delta_tilde_norm"] = ca.norm_2(Delta_tilde)
    trace_term = certificate.kappa1 * ca.trace(W_tilde.T @ q["W_hat"])
    delta_term = certificate.kappa2 * ca.dot(Delta_tilde, Delta_hat)
    e16_terms = [q["term_Q"], trace_term, delta_term, ca.SX(certificate.nu)]
    b_norm = ca.norm_2(b)
    steps = [([ca.dot(b, W_tilde.T @ q["phi"]), q["term_W"]], [trace_term]),
             ([term_Delta], [-b_norm * ca.dot(Delta_tilde, Psi), delta_term]),
             ([ca.dot(b, q["eps"]), q["term_I"]], [b_norm * ca.dot(Delta, Psi)]),
             ([b_norm * psi, q["term_uc"]], [ca.SX(certificate.nu)])]
    e17_terms = [-0.5 * certificate.lam_min_Q * x_norm**2,
                 -0.5 * certificate.kappa1 * ca.sumsqr(W_tilde),
                 -0.5 * certificate.kappa2 * ca.sumsqr(Delta_tilde),
                 ca.SX(certificate.delta)]
    return term_Delta, e16_terms, e17_terms, steps


def evaluate_chain(chain: ca.Function, run: RunData) -> dict:
    """The chain at every sample of ``run``.

    Parameters
    ----------
    chain : casadi.Function
        From :func:`chain_function`.
    run : RunData
        The trajectory.

    Returns
    -------
    dict of str to (T,) ndarray
        One array per name of :data:`OUTPUTS`.

    Notes
    -----
    One CasADi ``map`` over the samples (p, d repeated), so the loop is in C.
    """
    n = run.t.size
    mapped = chain.map("flnn_verify_chain_map", "serial", n, [2, 3], [])
    values = mapped(run.t.reshape(1, -1), run.s, run.spec.p, run.spec.d)
    return {name: np.array(v).ravel() for name, v in zip(OUTPUTS, values, strict=True)}


def chain_at(chain: ca.Function, run: RunData, i: int) -> dict:
    """The chain at sample i alone (a counterexample re-evaluated)."""
    values = chain(run.t[i], run.s[:, i], run.spec.p, run.spec.d)
    return {name: float(v) for name, v in zip(OUTPUTS, values, strict=True)}


def state_at(run: RunData, x: np.ndarray, i: int, neurons: int, controller: str) -> dict:
    """Time, x, ‖Ŵ‖ (and Δ̂) at sample i, for a check's worst sample."""
    parts = unpack_state(run.s[:, i], controller, neurons)
    out = {"t": float(run.t[i]), "x": [float(v) for v in x[:, i]],
           "W_hat_norm": float(np.linalg.norm(parts["W_hat"]))}
    if "Delta_hat" in parts:
        out["Delta_hat"] = [float(v) for v in parts["Delta_hat"]]
    return out
