"""Check 5, ``assumption.*``: ‖ε‖ <= ε_N (or ‖f‖ <= η, Δ̂ᵀΨ >= 0), λ_min(Q) > γ, c₀ and m
valid for the true M, and the run inside S."""

from __future__ import annotations

import math
from dataclasses import replace
from fractions import Fraction

import numpy as np

from ...certify.inertia import inertia_bounds
from ...certify.samples import model_error_function
from ...design.theorem import Theorem
from ...proof import exact
from ...scenario import PARAM_NAMES
from ..lemmas import lemma_results
from ..sampled import RunContext, inequality, sample_text
from ..scope import ULTIMATE, claim_of, time_text
from ..titles import TITLES
from ..verdict import INCONCLUSIVE, PROVED, SAMPLED, VIOLATED, CheckResult, Part, combine
from .base import NumberedCheck, Outcome

__all__ = ["CHECK"]


# --------------------------------------------------------------------------- static parts
def _static_on_S(certificate, scenario, design, samples) -> CheckResult:
    """ε_N (η for Theorem 2) against the largest residual on the samples of S."""
    thm2 = certificate.theorem == Theorem.THM2
    if thm2:
        norm_f = np.sqrt(np.sum(samples.f**2, axis=1))           # (C, K)
        r = np.sqrt(np.sum(samples.x**2, axis=0))
        eta = certificate.eta[0] + certificate.eta[1] * r + certificate.eta[2] * r**2
        excess = norm_f - eta[None]
        proof = global_eta(certificate)
        if proof is not None and proof["arms"] == "true":
            # η is claimed for the true arm only: the samples of other arms are not its S
            true_arm = np.asarray(scenario.robot_true.vector(), dtype=float)
            other = ~np.all(samples.p == true_arm[:, None], axis=0)
            excess[:, other] = -np.inf
        c, kk = np.unravel_index(int(np.argmax(excess)), excess.shape)
        cid, claim = "assumption.eta", "η"
        bound_value, attained = float(eta[kk]), float(norm_f[c, kk])
    else:
        res = samples.residuals(certificate.W)
        c, kk = np.unravel_index(int(np.argmax(res)), res.shape)
        cid, claim = "assumption.eps_N", "ε_N"
        bound_value, attained = certificate.eps_N, float(res[c, kk])
    where = samples.describe(c, kk, attained)
    total = int(np.sum(np.isfinite(excess))) if thm2 else samples.counts()["total"]
    if attained <= bound_value:
        return CheckResult(
            cid, SAMPLED, f"on S: {claim} = {bound_value:.8g} >= the maximum "
                          f"{attained:.8g} over {total} samples",
            worst={"margin": bound_value - attained, "lhs": attained, "rhs": bound_value,
                   "where": where},
            samples=total, parts=(Part(f"{claim} on the samples of S", SAMPLED, False),))
    fn = model_error_function(scenario.flnn, scenario.trajectory)
    f_again, phi_again = fn(where["t"], samples.x[:, kk], samples.p[:, kk],
                            samples.d_corners[c], design.constants())
    f_again, phi_again = np.array(f_again).ravel(), np.array(phi_again).ravel()
    again = (float(np.linalg.norm(f_again - certificate.W.T @ phi_again)) if not thm2
             else float(np.linalg.norm(f_again)))
    return CheckResult(
        cid, VIOLATED,
        f"on S: the residual {attained:.8g} exceeds {claim} = {bound_value:.8g} at t = "
        f"{where['t']:.4f} s, e = {np.round(where['e'], 6).tolist()}, "
        f"ė = {np.round(where['de'], 6).tolist()}, d = {where['d']}",
        worst={"margin": bound_value - attained, "lhs": attained, "rhs": bound_value,
               "where": where, "re_evaluated": {"lhs": again, "rhs": bound_value}},
        samples=total, parts=(Part(f"{claim} on the samples of S", VIOLATED, False),))


def _static_lam_min_Q(certificate) -> CheckResult:
    """λ_min(Q) > γ (γ = 0 for Theorem 2), exact."""
    gamma = 0.0 if certificate.theorem == Theorem.THM2 else certificate.gamma
    ok = exact.is_positive_definite(exact.shifted(certificate.Q, shift=-Fraction(gamma)))
    return CheckResult(
        "assumption.lam_min_Q", PROVED if ok else VIOLATED,
        f"Q − {gamma:g}·I ≻ 0 (exact): λ_min(Q) >= {certificate.lam_min_Q:.12g} > "
        f"γ = {gamma:g}" if ok else f"λ_min(Q) <= γ = {gamma:g}: the theorem does not apply",
        parts=(Part("Q − γI ≻ 0, exact", PROVED if ok else VIOLATED, True),))


def global_eta(certificate) -> dict | None:
    """The proof of η for every x that a Theorem 2 certificate carries, if it covers the
    certificate's own η (a changed η is not covered by the proof of another)."""
    proof = getattr(certificate, "proof", {}).get("eta")
    if certificate.theorem != Theorem.THM2 or not proof or not proof.get("global"):
        return None
    if np.any(np.asarray(certificate.eta, dtype=float) < np.asarray(proof["eta"], dtype=float)):
        return None
    return proof


def proved_eps(certificate) -> dict | None:
    """The proof of ε_N on S that a Theorem 1 certificate carries, if it covers the
    certificate's own W and ε_N (a changed W or a lowered ε_N is not covered)."""
    from ...proof.store import _transfer

    proof = getattr(certificate, "proof", {}).get("eps_N")
    if certificate.theorem != Theorem.THM1 or not proof or proof.get("status") != PROVED:
        return None
    W_c = np.asarray(proof["W_proved"], dtype=float)
    transfer = _transfer(np.asarray(certificate.W, dtype=float), W_c)
    if not math.isfinite(transfer) or certificate.eps_N < proof["upper"] + transfer:
        return None
    return proof


def _with_eps_proof(result: CheckResult, proof: dict) -> CheckResult:
    """Add the decisive part "ε_N proved on S" to the sampled check of ε_N on S."""
    part = Part(f"ε_N proved on S ({proof['time']['statement']}; branch and bound, "
                f"flnn_sym.proof)", PROVED, True)
    parts = result.parts + (part,)
    return replace(result, status=combine(parts),
                   detail=f"proved on S by branch and bound (<= {proof['upper']:.8g}, "
                          f"attained {proof['lower']:.8g}); " + result.detail, parts=parts)


def _with_eta_proof(result: CheckResult, proof: dict) -> CheckResult:
    """Add the decisive part "η proved for every x" to the sampled check of η on S."""
    part = Part(f"η proved for every x, {proof['domain']}, arms: {proof['arms']} "
                f"(flnn_sym.certify.eta_bound: structural bound, interval branch and bound)",
                PROVED, True)
    parts = result.parts + (part,)
    return replace(result, status=combine(parts),
                   detail=f"proved for every x ({proof['domain']}, {proof['arms']} arm"
                          f"{'s of the box' if proof['arms'] == 'box' else ''}); "
                          + result.detail, parts=parts)


def _static_horizon(certificate) -> CheckResult:
    """Every constant the ultimate bound rests on holds for every t >= 0 (its scope's time
    domain); else what is proved is the comparison bound (20) on [0, T] alone."""
    scope = getattr(certificate, "scope", None)
    if not scope:
        return CheckResult("assumption.horizon", INCONCLUSIVE,
                           "the certificate states no time domain: no limsup is claimed",
                           parts=(Part("time domain stated", INCONCLUSIVE, False),))
    what = "η" if certificate.theorem == Theorem.THM2 else "ε_N"
    if claim_of(scope) == ULTIMATE:
        return CheckResult("assumption.horizon", PROVED,
                           f"{what} is proved for every t >= 0 (q_d and τ_d on a "
                           f"symbolically checked period), so (20) holds for all t >= 0 and "
                           f"the limsup bounds follow",
                           parts=(Part(f"{what} for every t >= 0", PROVED, True),))
    T = scope["time"].get("t_final")
    return CheckResult(
        "assumption.horizon", INCONCLUSIVE,
        f"{what} holds for {time_text(scope)}: what is proved is the comparison bound (20), "
        f"V(t) <= V(0)e^(−λt) + (δ/λ)(1 − e^(−λt)), for t in [0, {T:g}]; no limsup or "
        f"ultimate bound is claimed",
        parts=(Part(f"{what} for t in [0, T] only", INCONCLUSIVE, False),))


def static(certificate, *, scenario, design, samples) -> dict[str, CheckResult]:
    """The parts of check 5 on the certificate and S.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    scenario : Scenario
        The uncertainty box, the network and the trajectory.
    design : ControllerDesign
        The controller's constants (to re-evaluate a counterexample).
    samples : SampleSet
        The samples of S on which ε_N (η) was established.

    Returns
    -------
    dict of str to CheckResult
        ``assumption.eps_N`` or ``assumption.eta`` on S, ``assumption.horizon`` (the time
        domain of the scope), ``assumption.lam_min_Q`` (exact),
        ``assumption.c0`` and ``assumption.m`` (interval certificates over the box).
    """
    out = {}
    on_S = _static_on_S(certificate, scenario, design, samples)
    proof = global_eta(certificate)
    if proof is not None and on_S.status != VIOLATED:
        on_S = _with_eta_proof(on_S, proof)
    eps_proof = proved_eps(certificate)
    if eps_proof is not None and on_S.status != VIOLATED:
        on_S = _with_eps_proof(on_S, eps_proof)
    out[on_S.id] = on_S
    out["assumption.horizon"] = _static_horizon(certificate)
    out["assumption.lam_min_Q"] = _static_lam_min_Q(certificate)
    bounds = inertia_bounds(scenario.uncertainty)
    for cid, ok, text in (
            ("assumption.c0", certificate.c0 >= bounds.c0 and bounds.frobenius_sq.converged,
             f"c₀ = {certificate.c0:.12g} >= the certified max ‖I − M⁻¹‖_F = {bounds.c0:.12g}"
             f" over the uncertainty box and all q₂ (interval arithmetic)"),
            ("assumption.m", certificate.m <= bounds.m and bounds.lam_max_M.converged,
             f"m = {certificate.m:.12g} <= the certified min λ_min(M⁻¹) = {bounds.m:.12g} "
             f"over the uncertainty box and all q₂ (interval arithmetic)")):
        out[cid] = CheckResult(
            cid, PROVED if ok else SAMPLED,
            text if ok else f"NOT covered by the interval certificate: {text.split(' over')[0]} "
                            f"is false; checked at the samples only",
            parts=(Part("interval certificate over the box (for arms in the box)",
                        PROVED if ok else INCONCLUSIVE, ok),))
    return out


# --------------------------------------------------------------------------- along a run
def _merge(static: CheckResult, along: CheckResult) -> CheckResult:
    """An assumption's static part (on S) merged with its samples along the run."""
    status = combine(static.parts + along.parts)
    worst = along.worst if along.status == VIOLATED or static.status != VIOLATED else \
        static.worst
    detail = static.detail + "; " + along.detail
    if along.status == VIOLATED:
        detail = along.detail + "; " + static.detail
    return CheckResult(static.id, status, detail, worst, along.samples + static.samples,
                       static.parts + along.parts)


def _thm2_assumptions(ctx: RunContext) -> dict[str, CheckResult]:
    values, certificate = ctx.values, ctx.certificate
    out = {"assumption.eta": _merge(ctx.static["assumption.eta"], inequality(
        ctx, "assumption.eta", values["f_norm"], values["eta"], values["f_norm"] + values["eta"],
        "f_norm", "eta", "‖f(t)‖ <= η(‖x(t)‖) along the run"))}
    diag = np.allclose(certificate.Gamma, np.diag(np.diag(certificate.Gamma)), 0, 0)
    nonneg = bool(np.all(np.asarray(ctx.scenario.theorem2.Delta0) >= 0))
    lemma = lemma_results(Theorem.THM2)["lyapunov.thm2_invariance"]
    proof = (Part("Γ diagonal and Δ̂(0) >= 0: each Δ̂ᵢ̇ >= −Γᵢᵢκ₂Δ̂ᵢ keeps Δ̂ >= 0, and Ψ >= 0 "
                  "(lemma lyapunov.thm2_invariance, symbolic)",
                  PROVED if lemma.passed else VIOLATED, True) if diag and nonneg else
             Part("Γ not diagonal or Δ̂(0) has a negative entry: no proof", INCONCLUSIVE, False))
    out["assumption.Delta_hat_Psi"] = inequality(
        ctx, "assumption.Delta_hat_Psi", -values["psi"], np.zeros_like(values["psi"]),
        np.abs(values["psi"]) + 1e-300, lambda a, j: -a["psi"], lambda a, j: 0.0,
        "Δ̂ᵀΨ >= 0 along the run", decisive=proof)
    return out


def _thm1_assumptions(ctx: RunContext) -> dict[str, CheckResult]:
    values, eps_N = ctx.values, ctx.certificate.eps_N
    return {"assumption.eps_N": _merge(ctx.static["assumption.eps_N"], inequality(
        ctx, "assumption.eps_N", values["eps_norm"], np.full_like(values["eps_norm"], eps_N),
        values["eps_norm"] + eps_N, "eps_norm", lambda a, j: eps_N,
        "‖ε(t)‖ <= ε_N along the run"))}


def _inertia(ctx: RunContext) -> dict[str, CheckResult]:
    """c₀ and m along the run, merged with the interval certificates (for arms in the box)."""
    values, certificate, scenario, run = ctx.values, ctx.certificate, ctx.scenario, ctx.run
    V = values["V"]
    out = {}
    for cid, lhs, rhs, what in (
            ("assumption.c0", values["frob_I_M_inv"], np.full_like(V, certificate.c0),
             "‖I − M⁻¹(q(t))‖_F <= c₀ along the run"),
            ("assumption.m", np.full_like(V, certificate.m), values["lam_min_M_inv"],
             "m <= λ_min(M⁻¹(q(t))) along the run")):
        st = ctx.static[cid]
        arm_in_box = bool(np.all(run.spec.p >= scenario.uncertainty.lower())
                          and np.all(run.spec.p <= scenario.uncertainty.upper()))
        decisive = Part(st.parts[0].what, st.parts[0].status if arm_in_box else INCONCLUSIVE,
                        st.parts[0].decisive and arm_in_box)
        sides = (("frob_I_M_inv", lambda a, j: certificate.c0) if cid.endswith("c0") else
                 (lambda a, j: certificate.m, "lam_min_M_inv"))
        res = inequality(ctx, cid, lhs, rhs, np.abs(lhs) + np.abs(rhs), *sides, what,
                         decisive=decisive)
        if res.status == PROVED:
            res = replace(res, detail=f"{st.detail}; {sample_text(res.samples, res.worst)}")
        out[cid] = res
    return out


def _in_S_global(ctx: RunContext, proof: dict) -> CheckResult:
    """The run in S when η holds for every x: only the arm and d matter (exact)."""
    run, scenario = ctx.run, ctx.scenario
    p, d = run.spec.p, run.spec.d
    if proof["arms"] == "true":
        arm_ok = bool(np.array_equal(p, np.asarray(scenario.robot_true.vector(), dtype=float)))
        arm_text = "the true arm"
    else:
        arm_ok = bool(np.all(p >= scenario.uncertainty.lower())
                      and np.all(p <= scenario.uncertainty.upper()))
        arm_text = "an arm of the uncertainty box"
    d_ok = all(scenario.verify.disturbance[i].contains(float(d[i])) for i in range(2))
    if arm_ok and d_ok:
        return CheckResult("assumption.in_S", PROVED,
                           f"η holds for every x, so S has no x-box; the run's arm is "
                           f"{arm_text} and d is in the disturbance range (exact)",
                           parts=(Part("arm and d in their sets, exact", PROVED, True),))
    problems = ([] if arm_ok else [f"the run's arm is not {arm_text}"]) + \
        ([] if d_ok else [f"the disturbance amplitude d = {[float(v) for v in d]} lies outside "
                          f"the range {[[iv.lo, iv.hi] for iv in scenario.verify.disturbance]}"])
    return CheckResult("assumption.in_S", VIOLATED,
                       "the run is outside S, where η was proved: " + "; ".join(problems),
                       samples=int(run.t.size),
                       parts=(Part("arm and d in their sets, exact", VIOLATED, True),))


def _in_S(ctx: RunContext) -> CheckResult:
    """The run in S: arm in the box, d in its range (exact), x(t) in the x-box (samples)."""
    proof = global_eta(ctx.certificate)
    if proof is not None:
        return _in_S_global(ctx, proof)
    run, x, scenario = ctx.run, ctx.x, ctx.scenario
    cfg = scenario.verify
    box = np.array(cfg.x_box)
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    p, d = run.spec.p, run.spec.d
    problems = []
    bad_arm = [PARAM_NAMES[i] for i in range(len(p)) if not lo[i] <= p[i] <= hi[i]]
    if bad_arm:
        problems.append(f"the arm's {', '.join(bad_arm)} lie outside the uncertainty box")
    bad_d = [i for i in range(2) if not cfg.disturbance[i].contains(float(d[i]))]
    if bad_d:
        problems.append(
            f"the disturbance amplitude d = {[float(v) for v in d]} lies outside the range "
            f"{[[iv.lo, iv.hi] for iv in cfg.disturbance]} the certificate covers")
    ratio = np.max(np.abs(x) / box[:, None], axis=0)
    i = int(np.argmax(ratio))
    if ratio[i] > 1:
        problems.append(f"x(t) leaves the x-box at t = {run.t[np.argmax(ratio > 1)]:.4f} s "
                        f"(up to {ratio[i]:.3g} times its half-width)")
    worst = {"margin": float(1 - ratio[i]), "relative_margin": float(1 - ratio[i]),
             "t": float(run.t[i]), "x": [float(v) for v in x[:, i]],
             "lhs": float(ratio[i]), "rhs": 1.0}
    if problems:
        return CheckResult("assumption.in_S", VIOLATED,
                           "the run is outside S, where ε_N (η) was established: "
                           + "; ".join(problems), worst, samples=int(run.t.size),
                           parts=(Part("run in S", VIOLATED, False),))
    return CheckResult("assumption.in_S", SAMPLED,
                       f"arm in the uncertainty box and d in the disturbance range (exact); "
                       f"x(t) in the x-box at all {run.t.size} samples (largest "
                       f"{ratio[i]:.3g} of the half-width)", worst,
                       samples=int(run.t.size),
                       parts=(Part("arm and d in their sets, exact", PROVED, False),
                              Part("x(t) in the x-box at the samples", SAMPLED, False)))


def run(ctx: RunContext) -> Outcome:
    """Check 5 along one run, merged with its static parts.

    Parameters
    ----------
    ctx : RunContext
        The run, its chain and the static parts.

    Returns
    -------
    Outcome
        ``assumption.eps_N`` (Theorem 1) or ``assumption.eta`` and
        ``assumption.Delta_hat_Psi`` (Theorem 2), ``assumption.horizon``,
        ``assumption.lam_min_Q``,
        ``assumption.c0``, ``assumption.m``, ``assumption.in_S``.
    """
    checks = _thm2_assumptions(ctx) if ctx.theorem == Theorem.THM2 else _thm1_assumptions(ctx)
    checks["assumption.horizon"] = ctx.static["assumption.horizon"]
    checks["assumption.lam_min_Q"] = ctx.static["assumption.lam_min_Q"]
    checks.update(_inertia(ctx))
    checks["assumption.in_S"] = _in_S(ctx)
    return Outcome(checks)


CHECK = NumberedCheck(number=5, titles=TITLES[5], run=run, static=static)
"""Check 5."""
