"""Check 6, ``closure``: {V <= max(V(0), δ/λ)} projected on x lies inside S's box (exact)."""

from __future__ import annotations

import numpy as np

from ...certify.closure import closure_extent, exact_level
from ...design.controller import unpack_state
from ...design.theorem import Theorem
from ..sampled import RunContext
from ..titles import TITLES
from ..verdict import INCONCLUSIVE, NOT_CERTIFIABLE, PROVED, CheckResult, Part
from .assumptions import global_eta
from .base import NumberedCheck, Outcome

__all__ = ["CHECK"]

_AXES = ("e₁", "e₂", "ė₁", "ė₂")


def _not_certifiable(certificate) -> bool:
    """Whether the certificate carries a proof that no certificate of its form closes."""
    scan = getattr(certificate, "proof", {}).get("certifiability")
    return bool(scan and scan["impossible"])


def run(ctx: RunContext) -> Outcome:
    """Check 6 for one run's initial state.

    Parameters
    ----------
    ctx : RunContext
        The run and its certificate.

    Returns
    -------
    Outcome
        ``closure`` (proved inside the box, else inconclusive with the axis that leaves it);
        number ``closure`` (``inside, ratio, level``).
    """
    certificate, run, x = ctx.certificate, ctx.run, ctx.x
    W_tilde0 = certificate.W - unpack_state(run.s[:, 0], ctx.controller, ctx.neurons)["W_hat"]
    level_parts = {"x0": x[:, 0], "P": certificate.P, "W_tilde0": W_tilde0,
                   "F": certificate.F, "delta": certificate.delta, "lam": certificate.lam}
    if ctx.theorem == Theorem.THM2:
        level_parts["Delta_tilde0"] = certificate.Delta - run.s[-len(certificate.Delta):, 0]
        level_parts["Gamma"] = certificate.Gamma
    V0_exact, ratio_exact = exact_level(**level_parts)
    level = max(V0_exact, ratio_exact)
    if global_eta(certificate) is not None:
        closure = CheckResult("closure", PROVED,
                              f"η holds for every x (proved), so the certificate needs no box "
                              f"of S: the region V <= {float(level):.6g} lies in S",
                              parts=(Part("η proved on all of R⁴", PROVED, True),))
        return Outcome({"closure": closure}, {"closure": {"inside": True, "ratio": 0.0,
                                                          "level": float(level)}})
    ext = closure_extent(P=certificate.P, level=level,
                         x_box=np.array(ctx.scenario.verify.x_box))
    axis = ext["worst_axis"]
    worst = {"margin": 1 - ext["ratio"], **ext, "level": float(level)}
    if ext["inside"]:
        closure = CheckResult("closure", PROVED,
                              f"the region V <= {float(level):.6g} reaches at most "
                              f"{ext['ratio']:.3g} of the x-box (exact arithmetic)",
                              worst=worst,
                              parts=(Part("ellipsoid in box, exact", PROVED, True),))
    elif _not_certifiable(certificate):
        scan = certificate.proof["certifiability"]
        row = next(r for r in scan["scales"] if r["scale"] == 1.0) \
            if any(r["scale"] == 1.0 for r in scan["scales"]) else scan["scales"][0]
        scales = ", ".join(f"{r['scale']:g}" for r in scan["scales"])
        ratios = ", ".join(f"{r['ratio']:.3g}" for r in scan["scales"])
        closure = CheckResult(
            "closure", NOT_CERTIFIABLE,
            f"not certifiable (proved): for every W, ε_N and γ the region of the bound reaches "
            f"at least {row['ratio']:.3g} times the box along {_AXES[row['worst_axis']]} (LP "
            f"lower bound of the residual {row['b']:.4g} on S, re-evaluated in interval "
            f"arithmetic), and closure is impossible at every box scale tried "
            f"({scales} × x_box: ratio {ratios}); this certificate's "
            f"own region reaches {ext['ratio']:.3g} times the box",
            worst=worst, parts=(Part("no certificate of the form closes, proved",
                                     NOT_CERTIFIABLE, True),))
    else:
        closure = CheckResult(
            "closure", INCONCLUSIVE,
            f"not self-consistent: the bound promises only V <= max(V(0), δ/λ) = "
            f"{float(level):.6g}, a region reaching |{_AXES[axis]}| = {ext['extent'][axis]:.4g}"
            f", {ext['ratio']:.3g} times the box |{_AXES[axis]}| <= {ext['x_box'][axis]:g} on "
            f"which ε_N was established (exact arithmetic)",
            worst=worst, parts=(Part("ellipsoid in box, exact", INCONCLUSIVE, False),))
    return Outcome({"closure": closure},
                   {"closure": {"inside": ext["inside"], "ratio": ext["ratio"],
                                "level": float(level)}})


CHECK = NumberedCheck(number=6, titles=TITLES[6], run=run)
"""Check 6."""
