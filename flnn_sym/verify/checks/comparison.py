"""Check 3, ``comparison_20``: V(t) <= δ/λ + (V(0) − δ/λ)e^{−λt} (20)."""

from __future__ import annotations

import math

import numpy as np

from ..sampled import ROUNDING_RTOL, RunContext, inequality
from ..titles import TITLES
from .base import NumberedCheck, Outcome

__all__ = ["CHECK"]


def run(ctx: RunContext) -> Outcome:
    """Check 3 along one run.

    Parameters
    ----------
    ctx : RunContext
        The run and its chain.

    Returns
    -------
    Outcome
        ``comparison_20`` (an equality at t = 0, so the worst sample is searched from t > 0).
    """
    V, noise = ctx.values["V"], ctx.values["V_noise"]
    lam, ratio, V0, bound20, t = ctx.certificate.lam, ctx.ratio, ctx.V0, ctx.bound20, ctx.run.t
    return Outcome({"comparison_20": inequality(
        ctx, "comparison_20", V, bound20, np.abs(V) + np.abs(bound20), "V",
        lambda a, j: ratio + (a["V"] * 0 + V0 - ratio) * math.exp(-lam * t[j]),
        "V(t) <= (20) at the samples (equal at t = 0)",
        tol=ROUNDING_RTOL * (np.abs(V) + np.abs(bound20)) + noise, skip_first=True)})


CHECK = NumberedCheck(number=3, titles=TITLES[3], run=run)
"""Check 3."""
