"""Check 1, ``vdot_fd``: the exact V̇ equals a central finite difference of V(t) (13)."""

from __future__ import annotations

import numpy as np

from ..chain import evaluate_chain
from ..runs import RunData, integrator
from ..sampled import RunContext
from ..titles import TITLES
from ..verdict import INCONCLUSIVE, SAMPLED, VIOLATED, CheckResult
from .base import NumberedCheck, Outcome

__all__ = ["FD_SAFETY", "FD_REFINE", "FD_REFINE_MAX", "CHECK"]

FD_SAFETY = 2.0
"""Factor on the truncation-error estimate of the central difference. For a smooth V,
(V(t+h) − V(t−h))/(2h) − V̇(t) = (h²/6)V‴(ξ); the estimate (h²/6)V‴ ≈ (V̇(t+h) − 2V̇(t) +
V̇(t−h))/6 is the same quantity to leading order, so its maximum over the three neighbouring
samples times 2 covers the variation of V‴ across the stencil (and the kinks of |q| and of
the norms, where V̈ jumps and both sides are O(h·jump))."""

FD_REFINE = 16
"""Where the output grid under-resolves V (a fast transient, e.g. the first milliseconds
while Ŵ and the stiff robust term start up), the finite-difference check at that sample is
redone on a dense-output grid FD_REFINE times finer (and FD_REFINE² finer if needed),
re-integrated from the previous sample with the same integrator: the truncation error
(h²/6)V‴ falls by FD_REFINE², so a consistent trajectory passes and an inconsistent one
(V̇ not the derivative of the integrated V) still fails."""

FD_REFINE_MAX = 50
"""At most this many samples of one run are refined (the worst first); refining stops at the
first sample that fails on the finer grid too, so inconsistent data is rejected quickly."""


def _fd_tolerance(V, Vdot, noise, h, c):
    """Central difference at index c, its tolerance and the exact V̇ there."""
    fd = (V[c + 1] - V[c - 1]) / (2 * h)
    second = [abs(Vdot[j + 1] - 2 * Vdot[j] + Vdot[j - 1]) / 6
              for j in (c - 1, c, c + 1) if 1 <= j <= len(V) - 2]
    tol = (FD_SAFETY * max(second) + (noise[c + 1] + noise[c - 1]) / (2 * h)
           + 1e-13 * (abs(V[c + 1]) + abs(V[c - 1])) / (2 * h))
    return fd, tol, Vdot[c]


def _fd_refined(ctx: RunContext, k: int) -> dict:
    """Redo the finite-difference check at sample k on a finer dense-output grid."""
    sim, run = ctx.scenario.simulation, ctx.run
    info = {}
    for level in (1, 2):
        factor = FD_REFINE**level
        hf = sim.dt / factor
        integ = integrator(ctx.fn, ctx.design.constants(), run.spec.p, run.spec.d, hf,
                           2 * factor, sim.rtol, sim.atol)
        try:
            xf = np.array(integ(x0=run.s[:, k - 1], p=float(run.t[k - 1]))["xf"])
        except RuntimeError:
            return {**info, "passed": False, "level": level, "reason": "CVODES failed"}
        fine = RunData(spec=run.spec, t=run.t[k - 1] + hf * np.arange(2 * factor + 1),
                       s=np.hstack([run.s[:, k - 1:k], xf]))
        values = evaluate_chain(ctx.chain, fine)
        fd, tol, vdot = _fd_tolerance(values["V"], values["Vdot"], values["V_noise"], hf,
                                      factor)
        info = {"passed": bool(abs(fd - vdot) <= tol), "level": level, "h": hf, "fd": fd,
                "Vdot": vdot, "difference": abs(fd - vdot), "tolerance": tol}
        if info["passed"]:
            return info
    return info


def _refine(ctx: RunContext, diff: np.ndarray, tol: np.ndarray) -> list[dict]:
    """Refine the worst failing samples in place (diff, tol); the records of each."""
    refined = []
    if ctx.fn is None or ctx.design is None:
        return refined
    candidates = np.flatnonzero(diff > tol)
    candidates = candidates[np.argsort(-(diff[candidates] / tol[candidates]))]
    for i in candidates[:FD_REFINE_MAX]:
        info = _fd_refined(ctx, k=int(i) + 1)
        refined.append({"t": float(ctx.run.t[i + 1]), **info})
        if not info["passed"]:  # not under-resolution: the data are inconsistent
            break
        diff[i], tol[i] = info["difference"], info["tolerance"]
    return refined


def run(ctx: RunContext) -> Outcome:
    """Check 1 along one run.

    Parameters
    ----------
    ctx : RunContext
        The run and its chain.

    Returns
    -------
    Outcome
        ``vdot_fd``.

    Notes
    -----
    The finite-difference tolerance at sample k is FD_SAFETY · max over k−1, k, k+1 of
    |V̇_{k+1} − 2V̇_k + V̇_{k−1}|/6 (the (h²/6)V‴ truncation estimate) plus the integration
    error of the two samples of V (Σ|∂V/∂s_i|(rtol|s_i| + atol), from the dense output that
    CVODES keeps to rtol), divided by 2h.
    """
    values = ctx.values
    h = ctx.scenario.simulation.dt
    V, Vdot, noise = values["V"], values["Vdot"], values["V_noise"]
    if V.size < 5:
        return Outcome({"vdot_fd": CheckResult("vdot_fd", INCONCLUSIVE,
                                               "fewer than 5 samples: no central difference")})
    fd = (V[2:] - V[:-2]) / (2 * h)
    second = np.abs(Vdot[2:] - 2 * Vdot[1:-1] + Vdot[:-2]) / 6
    trunc = np.maximum.reduce([np.r_[second[0], second[:-1]], second,
                               np.r_[second[1:], second[-1]]])
    rounding = 1e-13 * (np.abs(V[2:]) + np.abs(V[:-2])) / (2 * h)
    tol = FD_SAFETY * trunc + (noise[2:] + noise[:-2]) / (2 * h) + rounding
    diff = np.abs(fd - Vdot[1:-1])
    refined = _refine(ctx, diff, tol)
    margin = tol - diff
    rel = margin / np.maximum(tol, np.finfo(float).tiny)
    i = int(np.argmin(rel))
    k = i + 1
    worst = {"margin": float(margin[i]), "relative_margin": float(rel[i]),
             "lhs": float(diff[i]), "rhs": float(tol[i]), "fd": float(fd[i]),
             "Vdot": float(Vdot[k]), **ctx.state(k)}
    ok = bool(np.all(margin >= 0))
    if refined:
        worst["refined"] = refined
    if not ok:
        before, here, after = ctx.at(k - 1), ctx.at(k), ctx.at(k + 1)
        worst["re_evaluated"] = {"fd": (after["V"] - before["V"]) / (2 * h),
                                 "Vdot": here["Vdot"]}
        detail = (f"at t = {worst['t']:.4f} s the central difference of V is "
                  f"{worst['fd']:.8g} but the exact V̇ is {worst['Vdot']:.8g} (|difference| "
                  f"{worst['lhs']:.3g} > tolerance {worst['rhs']:.3g})")
    else:
        detail = (f"|FD − V̇| within the truncation-error tolerance at all {fd.size} interior "
                  f"samples; largest use of the tolerance {1 - worst['relative_margin']:.3g}"
                  f" at t = {worst['t']:.3f} s")
        if refined:
            detail += (f" ({len(refined)} under-resolved sample(s) checked on a finer grid "
                       f"of {min(r['h'] for r in refined) * 1e3:.3g} ms)")
    return Outcome({"vdot_fd": CheckResult("vdot_fd", SAMPLED if ok else VIOLATED, detail,
                                           worst, samples=int(fd.size))})


CHECK = NumberedCheck(number=1,
                      titles=TITLES[1],
                      run=run)
"""Check 1."""
