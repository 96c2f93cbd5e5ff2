"""Check 6, ``closure``: {V <= max(V(0), δ/λ)} projected on x lies inside S's box (exact)."""

from __future__ import annotations

import numpy as np

from ...certificate import closure_extent, exact_level
from ...controller import unpack_state
from ...theorem import Theorem
from ..sampled import RunContext
from ..verdict import INCONCLUSIVE, PROVED, CheckResult, Part
from .base import Check, Outcome

__all__ = ["CHECK"]

_AXES = ("e₁", "e₂", "ė₁", "ė₂")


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


CHECK = Check(number=6, titles=(
    ("closure", "{V <= max(V(0), δ/λ)} projected on x lies inside S", "(20)"),), run=run)
"""Check 6."""
