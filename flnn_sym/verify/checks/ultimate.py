"""Check 4, ``ultimate_bound``: ‖x(t)‖ inside the envelope √(2V̄(t)/λ_min(P)) of (20) and the
ultimate bound at the end, with the observed and predicted entry times."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..sampled import ROUNDING_RTOL, RunContext, inequality
from ..titles import TITLES
from ..verdict import INCONCLUSIVE, VIOLATED
from .base import NumberedCheck, Outcome

__all__ = ["LATE_FRACTION", "ENTRY_SLACK", "envelope", "CHECK"]

LATE_FRACTION = 0.5
"""The observed limsup ‖x‖ is the maximum over t >= LATE_FRACTION · t_final (as ``late`` in
:func:`flnn_sym.simulation.output.summarize`)."""

ENTRY_SLACK = 0.01
"""The predicted entry time is when the bound (20) guarantees ‖x‖ <= (1 + ENTRY_SLACK)·b; it
reaches b itself only as t → ∞ when V(0) > δ/λ."""


def envelope(ctx: RunContext) -> np.ndarray:
    """√(2V̄(t)/λ_min(P)) with V̄ the bound (20).

    Parameters
    ----------
    ctx : RunContext
        The run and its certificate.

    Returns
    -------
    (T,) ndarray
        The envelope of ‖x(t)‖.

    Notes
    -----
    From (14) and (20): λ_min(P)‖x‖²/2 <= V <= V̄.
    """
    return np.sqrt(2 * np.maximum(ctx.bound20, 0) / ctx.certificate.lam_min_P)


def _entry_times(ctx: RunContext, x_norm: np.ndarray, b: float) -> tuple[float, float]:
    """When ‖x‖ last entered b (observed) and when (20) puts it within (1 + slack)·b."""
    t = ctx.run.t
    outside = np.flatnonzero(x_norm > b)
    entry_observed = 0.0 if outside.size == 0 else (
        float(t[outside[-1] + 1]) if outside[-1] + 1 < t.size else math.inf)
    V0, ratio = ctx.V0, ctx.ratio
    target = (1 + ENTRY_SLACK) ** 2 * ratio
    entry_predicted = 0.0 if V0 <= target else \
        math.log((V0 - ratio) / (target - ratio)) / ctx.certificate.lam
    return entry_observed, entry_predicted


def run(ctx: RunContext) -> Outcome:
    """Check 4 along one run.

    Parameters
    ----------
    ctx : RunContext
        The run and its chain.

    Returns
    -------
    Outcome
        ``ultimate_bound`` (inconclusive if the run ends outside b); numbers ``x_bound``,
        ``limsup_x`` (max ‖x‖ over t >= LATE_FRACTION · t_final, ∞ for a run cut short),
        ``entry_observed``, ``entry_predicted``.
    """
    noise, x_norm = ctx.values["V_noise"], ctx.values["x_norm"]
    lam_min_P = ctx.certificate.lam_min_P
    env_values = envelope(ctx)
    env = inequality(ctx, "ultimate_bound", x_norm, env_values, x_norm + env_values, "x_norm",
                     lambda a, j: env_values[j], "‖x(t)‖ <= √(2V̄(t)/λ_min(P)) at the samples",
                     tol=ROUNDING_RTOL * (x_norm + env_values) + np.sqrt(2 * noise / lam_min_P))
    b = ctx.certificate.x_bound
    entry_observed, entry_predicted = _entry_times(ctx, x_norm, b)
    ends_inside = bool(x_norm[-1] <= b)
    status = env.status
    if status != VIOLATED and not ends_inside:
        status = INCONCLUSIVE
    detail = (f"{env.detail}; ‖x(T)‖ = {x_norm[-1]:.4g} {'<=' if ends_inside else '>'} "
              f"b = {b:.6g}; entered b at t = {entry_observed:.4g} s, the bound predicts "
              f"‖x‖ <= {1 + ENTRY_SLACK:g}·b from t = {entry_predicted:.4g} s")
    result = replace(env, status=status, detail=detail,
                     worst={**env.worst, "x_bound": b, "entry_observed": entry_observed,
                            "entry_predicted": entry_predicted, "ends_inside": ends_inside})
    late = ctx.run.t >= LATE_FRACTION * ctx.scenario.simulation.t_final
    limsup = float(np.max(x_norm[late])) if late.any() and not ctx.run.failure else math.inf
    return Outcome({"ultimate_bound": result},
                   {"x_bound": b, "limsup_x": limsup, "entry_observed": entry_observed,
                    "entry_predicted": entry_predicted})


CHECK = NumberedCheck(number=4, titles=TITLES[4],
    run=run)
"""Check 4."""
