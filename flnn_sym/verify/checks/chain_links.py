"""Check 2, ``chain.*``: V̇ = (15) <= (16) <= (17) <= −λV + δ (19), link by link.

Each link is sampled along the run; where a link is state-independent algebra it also has an
exact proof (rational arithmetic, :mod:`flnn_sym.proof.exact`) on the certificate alone, with the
symbolic lemmas behind it.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

import numpy as np

from ...derivation.checks import format_residual
from ...design.theorem import Theorem
from ...proof import exact
from ...scenario import state_matrices
from ..lemmas import LEMMAS, with_lemmas
from ..sampled import (
    ROUNDING_RTOL,
    RunContext,
    inequality,
    sample_text,
)
from ..titles import TITLES
from ..verdict import PROVED, SAMPLED, VIOLATED, CheckResult, Part, combine
from .base import NumberedCheck, Outcome

__all__ = ["STEPS", "LYAP_CONSISTENCY_RTOL", "CHECK"]

LYAP_CONSISTENCY_RTOL = 1e-10
"""‖AᵀP + PA + Q‖_F/‖Q‖_F above which the certificate's Q is not the one the controller's P
was solved for (flnn_sym.scenario.LYAP_RTOL accepts 1e-12 for a solved P)."""

STEPS = {
    Theorem.THM1: (
        ("weight law (12) cancels xᵀPBW̃ᵀφ: xᵀPBW̃ᵀφ + tr(W̃ᵀF⁻¹W̃̇) = κ tr(W̃ᵀŴ)", "eq"),
        ("approximation error: xᵀPBε <= ‖x‖‖PB‖ε_N", "le"),
        ("robust term (10): xᵀPB(I − M⁻¹)Ŵᵀφ + xᵀPBM⁻¹u_c <= νc₀", "le")),
    Theorem.THM2: (
        ("weight law (26) cancels xᵀPBW̃ᵀφ: xᵀPBW̃ᵀφ + tr(W̃ᵀF⁻¹W̃̇) = κ₁tr(W̃ᵀŴ)", "eq"),
        ("Δ̂ law (27): −Δ̃ᵀΓ⁻¹Δ̂̇ = −‖BᵀPx‖Δ̃ᵀΨ + κ₂Δ̃ᵀΔ̂", "eq"),
        ("bound (23): xᵀPB(ε + (I − M⁻¹)Ŵᵀφ) <= ‖BᵀPx‖ΔᵀΨ", "le"),
        ("robust term (25): ‖BᵀPx‖Δ̂ᵀΨ + xᵀPBM⁻¹u_c <= ν", "le")),
}
"""The lemma steps from (15) to (16), checked one by one inside ``chain.15_16``: an ``eq``
step is an identity (up to rounding), an ``le`` step an inequality."""


# --------------------------------------------------------------------------- static parts
def _box_corner_point(direction: np.ndarray, box: np.ndarray) -> np.ndarray:
    """The multiple of ``direction`` that touches the x-box (a counterexample inside S)."""
    direction = direction / np.linalg.norm(direction)
    return direction * float(np.min(box / np.maximum(np.abs(direction), 1e-300)))


def _static_eq15(certificate, A: np.ndarray, box: np.ndarray) -> CheckResult:
    """AᵀP + PA = −Q for the controller's P (else a counterexample x on the box)."""
    P, Q = certificate.P, certificate.Q
    R = A.T @ P + P @ A + Q
    rel = float(np.linalg.norm(R) / np.linalg.norm(Q))
    if rel <= LYAP_CONSISTENCY_RTOL:
        return CheckResult("chain.eq15", SAMPLED,
                           f"‖AᵀP + PA + Q‖/‖Q‖ {format_residual(rel)}",
                           parts=(Part("AᵀP + PA = −Q", SAMPLED, False),))
    w, v = np.linalg.eigh(0.5 * (R + R.T))
    j = int(np.argmax(np.abs(w)))
    xc = _box_corner_point(v[:, j], box)
    lhs = 0.5 * float(xc @ (A.T @ P + P @ A) @ xc)      # the true −½xᵀQ_P x term
    rhs = -0.5 * float(xc @ Q @ xc)
    return CheckResult(
        "chain.eq15", VIOLATED,
        f"the controller's P does not solve AᵀP + PA = −Q of the bound "
        f"(‖AᵀP + PA + Q‖/‖Q‖ = {rel:.3g}); at x = {np.round(xc, 6).tolist()}: "
        f"½xᵀ(AᵀP + PA)x = {lhs:.6g} but −½xᵀQx = {rhs:.6g}",
        worst={"margin": -abs(lhs - rhs), "relative_margin": -rel,
               "x": [float(v) for v in xc], "lhs": lhs, "rhs": rhs,
               "re_evaluated": {"lhs": lhs, "rhs": rhs}},
        parts=(Part("AᵀP + PA = −Q", VIOLATED, True),))


def _static_16_17(certificate, A: np.ndarray, box: np.ndarray) -> CheckResult:
    """Q_P − λ_min(Q)I ≻ 0 for Q_P = −(AᵀP + PA) of the stored P, exact (else a
    counterexample along Q's bottom eigenvector)."""
    Q, lam_min_Q = certificate.Q, certificate.lam_min_Q
    Q_P = exact.lyapunov_rhs(A, certificate.P)
    if exact.is_positive_definite(exact.shifted(Q_P, shift=-Fraction(lam_min_Q))):
        return CheckResult("chain.16_17", PROVED,
                           f"Q_P − {lam_min_Q:.12g}·I ≻ 0 for Q_P = −(AᵀP + PA) of the "
                           f"controller's own P (exact rational arithmetic)",
                           parts=(Part("Q ⪰ λ_min(Q) I, exact", PROVED, True),))
    w, v = np.linalg.eigh(Q)
    xc = _box_corner_point(v[:, 0], box)
    lhs, rhs = -0.5 * float(xc @ Q @ xc), -0.5 * lam_min_Q * float(xc @ xc)
    return CheckResult(
        "chain.16_17", VIOLATED,
        f"λ_min(Q) = {lam_min_Q:.12g} exceeds the smallest eigenvalue of Q: at "
        f"x = {np.round(xc, 6).tolist()}, −½xᵀQx = {lhs:.6g} > −½λ_min(Q)‖x‖² = {rhs:.6g}",
        worst={"margin": rhs - lhs, "x": [float(v) for v in xc], "lhs": lhs, "rhs": rhs,
               "re_evaluated": {"lhs": lhs, "rhs": rhs}},
        parts=(Part("Q ⪰ λ_min(Q) I, exact", VIOLATED, True),))


def _conditions_17_19(certificate, thm2: bool, x_coef: float) -> list:
    """The eigenvalue conditions behind λ, as exact rational matrices."""
    lam, P = certificate.lam, certificate.P
    conditions = [("(λ_min(Q) − γ)I − λP ≻ 0" if not thm2 else "λ_min(Q)I − λP ≻ 0",
                   exact.shifted(P, scale=-Fraction(lam), shift=Fraction(x_coef)), "x")]
    kappa = certificate.kappa1 if thm2 else certificate.kappa
    conditions.append(("κF − λI ≻ 0 (κI ⪰ λF⁻¹)",
                       exact.shifted(certificate.F, scale=Fraction(kappa),
                                     shift=-Fraction(lam)), "W"))
    if thm2:
        conditions.append(("κ₂Γ − λI ≻ 0 (κ₂I ⪰ λΓ⁻¹)",
                           exact.shifted(certificate.Gamma, scale=Fraction(certificate.kappa2),
                                         shift=-Fraction(lam)), "Delta"))
    return conditions


def _static_17_19(certificate, box: np.ndarray) -> CheckResult:
    """(17) → (19) for every state: the eigenvalue conditions of λ, exact."""
    thm2 = certificate.theorem == Theorem.THM2
    lam = certificate.lam
    x_coef = certificate.lam_min_Q if thm2 else certificate.lam_min_Q - certificate.gamma
    conditions = _conditions_17_19(certificate, thm2, x_coef)
    failed = [c for c in conditions if not exact.is_positive_definite(c[1])]
    if not failed:
        return CheckResult(
            "chain.17_19", PROVED,
            "; ".join(c[0] for c in conditions)
            + f" for λ = {lam:.12g} (exact rational arithmetic)",
            parts=(Part("eigenvalue conditions of λ, exact", PROVED, True),))
    name, _, kind = failed[0]
    if kind == "x":
        w, v = np.linalg.eigh(certificate.P)
        xc = _box_corner_point(v[:, -1], box)
        lhs = -0.5 * x_coef * float(xc @ xc) + certificate.delta
        rhs = -lam * 0.5 * float(xc @ certificate.P @ xc) + certificate.delta
        where = f"x = {np.round(xc, 6).tolist()}, W̃ = 0" + (", Δ̃ = 0" if thm2 else "")
    else:
        lhs = rhs = 0.0
        xc = np.zeros(4)
        where = "x = 0 and W̃ (Δ̃) along the top eigenvector of F⁻¹ (Γ⁻¹)"
    return CheckResult(
        "chain.17_19", VIOLATED,
        f"{name} fails for λ = {lam:.12g}: at {where}, (17) = {lhs:.6g} > "
        f"−λV + δ = {rhs:.6g}",
        worst={"margin": rhs - lhs, "x": [float(v) for v in xc], "lhs": lhs, "rhs": rhs,
               "re_evaluated": {"lhs": lhs, "rhs": rhs}},
        parts=(Part(name, VIOLATED, True),))


def static(certificate, *, scenario, design, samples) -> dict[str, CheckResult]:
    """The parts of check 2 on the certificate alone.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    scenario : Scenario
        Supplies the x-box (where counterexamples are placed).
    design : ControllerDesign
        The controller (its gains).
    samples : SampleSet
        Unused by this check.

    Returns
    -------
    dict of str to CheckResult
        ``chain.eq15`` (AᵀP + PA = −Q for the controller's P), ``chain.16_17`` (Q −
        λ_min(Q)I ≻ 0, exact), ``chain.17_19`` (the eigenvalue conditions behind λ, exact),
        the last two with their symbolic lemmas.

    Notes
    -----
    (17) → (19) holds for every state iff (λ_min(Q) − γ)I − λP ⪰ 0 and κI − λF⁻¹ ⪰ 0 (Theorem
    2: λ_min(Q)I − λP, κ₁I − λF⁻¹, κ₂I − λΓ⁻¹); κI − λF⁻¹ ≻ 0 is tested as κF − λI ≻ 0. A
    failing condition gives a counterexample state on the boundary of the x-box (W̃ = 0),
    where both sides are re-evaluated.
    """
    box = np.array(scenario.verify.x_box)
    A, _ = state_matrices(replace(scenario.gains, kp=design.kp, kv=design.kv))
    out = {"chain.eq15": _static_eq15(certificate, A, box),
           "chain.16_17": _static_16_17(certificate, A, box),
           "chain.17_19": _static_17_19(certificate, box)}
    for cid in ("chain.16_17", "chain.17_19"):
        out[cid] = with_lemmas(out[cid], LEMMAS[certificate.theorem][cid])
    return out


# --------------------------------------------------------------------------- along a run
def _eq15(ctx: RunContext) -> CheckResult:
    values = ctx.values
    diff = values["Vdot"] - values["e15"]
    allowed = ROUNDING_RTOL * values["scale15"]
    st = ctx.static["chain.eq15"]
    eq = inequality(ctx, "chain.eq15", np.abs(diff), allowed, allowed,
                    lambda a, j: abs(a["Vdot"] - a["e15"]),
                    lambda a, j: ROUNDING_RTOL * a["scale15"],
                    "|V̇ − (15)| <= rounding slack at the samples", tol=np.zeros_like(diff),
                    decisive=Part(st.parts[0].what, st.status, st.parts[0].decisive))
    if st.status == VIOLATED and eq.status == VIOLATED and "violated at t" not in eq.detail:
        eq = replace(eq, detail=st.detail)
    elif st.status == VIOLATED:
        eq = replace(eq, detail=eq.detail + "; " + st.detail)
    if eq.status != VIOLATED:
        residual = float(np.max(np.abs(diff) / np.maximum(values["scale15"], 1e-300)))
        eq = replace(eq, detail=f"|V̇ − (15)| <= {ROUNDING_RTOL:g} × the magnitude of its terms "
                                f"at all {diff.size} samples (largest relative residual "
                                f"{format_residual(residual)}); {st.detail}")
    return eq


def _step(ctx: RunContext, i: int, name: str, kind: str) -> CheckResult:
    """One lemma step of (15) → (16) along the run."""
    values, run, x = ctx.values, ctx.run, ctx.x
    lhs, rhs, scale = (values[f"step{i}_{k}"] for k in ("lhs", "rhs", "scale"))
    if kind == "le":
        res = inequality(ctx, "chain.15_16", lhs, rhs, scale, f"step{i}_lhs", f"step{i}_rhs",
                         name)
        if res.status == VIOLATED:
            res = replace(res, detail=f"step '{name}' fails: " + res.detail.split(": ", 1)[1])
        return res
    allowed = ROUNDING_RTOL * scale
    res = inequality(ctx, "chain.15_16", np.abs(lhs - rhs), allowed, allowed,
                     lambda a, j: abs(a[f"step{i}_lhs"] - a[f"step{i}_rhs"]),
                     lambda a, j: ROUNDING_RTOL * a[f"step{i}_scale"], name,
                     tol=np.zeros_like(lhs))
    if res.status == VIOLATED:
        j = int(round((res.worst["t"] - run.t[0]) / (run.t[1] - run.t[0])))
        res = replace(res, worst={**res.worst, "left_side": float(lhs[j]),
                                  "right_side": float(rhs[j])},
                      detail=f"step '{name}' fails at t = {run.t[j]:.4f} s, "
                             f"x = {np.round(x[:, j], 6).tolist()}: left side "
                             f"{lhs[j]:.6g}, right side {rhs[j]:.6g}")
    return res


def _link_with_steps(ctx: RunContext) -> CheckResult:
    """(15) <= (16) as a whole and step by step (:data:`STEPS`); the first failing step is named."""
    values = ctx.values
    whole = inequality(ctx, "chain.15_16", values["e15"], values["e16"], values["scale16"],
                       "e15", "e16", "(15) <= (16) at the samples")
    parts = list(whole.parts)
    failed = None
    steps = STEPS[ctx.theorem]
    for i, (name, kind) in enumerate(steps):
        res = _step(ctx, i, name, kind)
        parts.append(Part(name, res.status, False))
        if res.status == VIOLATED and failed is None:
            failed = res
    status = combine(parts)
    parts = tuple(parts)
    if whole.status == VIOLATED:
        detail = whole.detail + ("; " + failed.detail if failed is not None else "")
        return replace(whole, status=status, detail=detail, parts=parts)
    if failed is not None:
        return replace(failed, status=status, parts=parts,
                       worst={**failed.worst, "whole_link": whole.worst})
    return replace(whole, status=status, parts=parts,
                   detail=whole.detail + f"; each of its {len(steps)} steps too")


def _proved_link(ctx: RunContext, cid: str, lhs_key: str, rhs_key: str,
                 scale_key: str) -> CheckResult:
    """(16) <= (17) or (17) <= (19): the samples merged with the exact proof."""
    values = ctx.values
    st = ctx.static[cid]
    res = inequality(ctx, cid, values[lhs_key], values[rhs_key], values[scale_key], lhs_key,
                     rhs_key, f"({lhs_key[1:]}) <= ({rhs_key[1:]}) at the samples",
                     decisive=Part(st.parts[0].what, st.status, st.parts[0].decisive))
    if st.status == VIOLATED:
        res = replace(res, detail=st.detail, worst={**res.worst, "universal": st.worst})
    elif st.status == PROVED:
        res = replace(res, detail=f"{st.detail}; {sample_text(res.samples, res.worst)}")
    return res


def run(ctx: RunContext) -> Outcome:
    """Check 2 along one run, merged with its static parts.

    Parameters
    ----------
    ctx : RunContext
        The run, its chain and the static parts.

    Returns
    -------
    Outcome
        ``chain.eq15``, ``chain.15_16`` (with its steps), ``chain.16_17``, ``chain.17_19``.
    """
    return Outcome({
        "chain.eq15": _eq15(ctx),
        "chain.15_16": _link_with_steps(ctx),
        "chain.16_17": _proved_link(ctx, "chain.16_17", "e16", "e17", "scale17"),
        "chain.17_19": _proved_link(ctx, "chain.17_19", "e17", "e19", "scale19"),
    })


CHECK = NumberedCheck(number=2, titles=TITLES[2], run=run, static=static)
"""Check 2."""
