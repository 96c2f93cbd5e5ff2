"""c₀ and m of eq. (11) for an arm without proved inertia bounds, estimated on samples.

The robustifying terms (10) and (25) need m ≤ λ_min(M⁻¹) and c₀ ≥ ‖I − M⁻¹‖_F over every
configuration and every arm of the uncertainty box. The paper's arm has them proved
(:mod:`flnn_sym.certify.inertia`); for a planar or URDF arm the controller takes them from
this estimate: the extremes of the eigenvalues of M at seeded random configurations (every
coordinate M depends on, over [−π, π]) and arms (the box's corners and random points of it),
widened by :data:`MARGIN`. It is an estimate, not a bound: nothing is proved from it, and
``flnn-sym verify`` does not serve these arms.
"""

from __future__ import annotations

import numpy as np

from ..model.base import RobotModel

__all__ = ["MARGIN", "SAMPLES", "estimated_inertia_constants"]

MARGIN = 0.05
"""Relative widening of the sampled extremes: m × (1 − MARGIN), c₀ × (1 + MARGIN)."""

SAMPLES = 4096
"""Sampled (configuration, arm) pairs."""


def estimated_inertia_constants(model: RobotModel, lower, upper, *,
                                seed: int = 0) -> tuple[float, float]:
    """c₀ and m of (11) estimated on samples of the configurations and the box.

    Parameters
    ----------
    model : RobotModel
        The arm.
    lower, upper : array_like
        The uncertainty box of p.
    seed : int
        Seed of the samples.

    Returns
    -------
    (float, float)
        (c₀, m): the largest sampled ‖I − M⁻¹‖_F widened by :data:`MARGIN`, and the smallest
        sampled λ_min(M⁻¹) = 1/λ_max(M) narrowed by it.

    Notes
    -----
    Deterministic for a given seed. The first samples are the box's two end corners at
    q = 0, then random configurations with random arms of the box.
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    rng = np.random.default_rng(seed)
    q = np.zeros((SAMPLES, model.n))
    idx = list(model.configuration)
    q[2:, idx] = rng.uniform(-np.pi, np.pi, (SAMPLES - 2, len(idx)))
    p = lower + (upper - lower) * rng.uniform(0, 1, (SAMPLES, lower.size))
    p[0], p[1] = lower, upper
    M = np.asarray(model.functions.M.map(SAMPLES)(q.T, p.T), dtype=float)
    n = model.n
    lam = np.linalg.eigvalsh(M.reshape(n, SAMPLES, n).transpose(1, 0, 2))
    lam_max = lam.max(axis=1)
    c0 = float(np.sqrt(((1.0 - 1.0 / lam) ** 2).sum(axis=1)).max())
    m = float((1.0 / lam_max).min())
    return c0 * (1.0 + MARGIN), m * (1.0 - MARGIN)
