"""The search for the worst case of a fit on S, and the fit that joins what it finds.

Sampling alone can miss a sharp maximum of the residual between samples. :func:`search_worst`
maximises the residual of a fit (‖f − Wᵀφ‖ of Theorem 1, ‖f‖ − η(‖x‖) of Theorem 2) locally
with IPOPT, started from the worst samples of each nested box; :func:`fit_with_search`
alternates a fit (:mod:`flnn_sym.certify.fits`) with the search until it breaks no bound, and
:func:`cover_samples` raises a fit's bound to hold at every known sample. The result is still
established on samples of S only.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np

from ..caches import cached
from ..design.controller import ControllerDesign
from ..progress import Progress
from ..scenario import PARAM_NAMES, Scenario
from .fits import FIT_TOL, GAP_RTOL, WeightFit
from .samples import NESTED_SCALES, SampleSet, join_runs, model_error_function

__all__ = [
    "SEARCH_STARTS",
    "SEARCH_ROUNDS",
    "search_worst",
    "fit_with_search",
    "cover_samples",
]

SEARCH_STARTS = 8
"""Local maximisations of the residual per round and per nested box of :func:`search_worst`,
started from the worst samples inside that box (so that a sharp maximum near x = 0 is
searched even when the worst samples overall lie near the corners of a large box)."""

SEARCH_ROUNDS = 12
"""Rounds of search-and-refit before a fit is accepted as is (each round adds the local
maxima that break the current bound and refits)."""


def _leading(values: np.ndarray, m: int) -> np.ndarray:
    """``np.argsort(-values)[:m]`` for a 1-D array: the same indices in the same order.

    Selected in linear time and then sorted when the ``m`` largest values are distinct and
    the m-th is not tied with a value outside them (the order is then the values' own);
    otherwise the full sort decides, as before.
    """
    n = values.size
    if m >= n:
        return np.argsort(-values)
    if m <= 0:
        return np.zeros(0, dtype=np.intp)
    neg = -values
    part = np.argpartition(neg, m - 1)[:m]
    order = part[np.argsort(neg[part])]
    head = neg[order]
    if np.count_nonzero(neg <= head[-1]) != m or not np.all(head[1:] > head[:-1]):
        return np.argsort(neg)[:m]
    return order




@cached(maxsize=16)
def _search_solver(flnn, trajectory, kind: str, t_final: float, varying: tuple,
                   constants: tuple) -> tuple[ca.Function, int]:
    """IPOPT maximising the residual over (t, x, varying arm parameters) at fixed d."""
    fn = model_error_function(flnn, trajectory)
    n = flnn.neurons
    z = ca.SX.sym("z", 1 + 4 + len(varying))
    arm = ca.SX.sym("arm", len(PARAM_NAMES))         # base arm; the varying entries replaced
    d = ca.SX.sym("d", 2)
    p = ca.vertcat(*[z[5 + varying.index(i)] if i in varying else arm[i]
                     for i in range(len(PARAM_NAMES))])
    f, phi = fn(z[0], z[1:5], p, d, ca.DM(list(constants)))
    if kind == "weights":
        W = ca.SX.sym("W", n, 2)
        objective = -ca.sumsqr(f - W.T @ phi)
        par = ca.vertcat(ca.vec(W), arm, d)
    else:
        eta = ca.SX.sym("eta", 3)
        r = ca.sqrt(ca.sumsqr(z[1:5]) + 1e-12)
        objective = -(ca.sqrt(ca.sumsqr(f) + 1e-12) - (eta[0] + eta[1] * r + eta[2] * r**2))
        par = ca.vertcat(eta, arm, d)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": 200, "ipopt.tol": 1e-10}
    solver = ca.nlpsol(f"flnn_verify_search_{kind}", "ipopt",
                       {"x": z, "f": objective, "p": par}, opts)
    return solver, len(varying)


def search_worst(samples: SampleSet, scenario: Scenario, design: ControllerDesign, *,
                 W: np.ndarray | None = None, eta: np.ndarray | None = None,
                 starts: int = SEARCH_STARTS,
                 progress=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local maxima of the fit's residual on S, started from the worst samples.

    Parameters
    ----------
    samples : SampleSet
        Samples of S (the starts are their worst points).
    scenario : Scenario
        S's boxes and horizon.
    design : ControllerDesign
        The nominal arm and gains in f and φ.
    W : (N, 2) ndarray or None
        Maximise ‖f − Wᵀφ‖ (Theorem 1) ...
    eta : (3,) ndarray or None
        ... or ‖f‖ − η(‖x‖) (Theorem 2).
    starts : int
        Local maximisations per nested box of :data:`flnn_sym.certify.samples.NESTED_SCALES`.
    progress : callable or None
        Receives the share of the local maximisations done
        (:class:`flnn_sym.progress.Progress` or a part of one).

    Returns
    -------
    t : (M,) ndarray
        Times of the local maxima. [s]
    x : (4, M) ndarray
        States.
    p : (9, M) ndarray
        Arms.

    Notes
    -----
    IPOPT over t ∈ [0, t_final], x in the x-box, the varying arm parameters in the box,
    started from the worst samples inside each nested box, at the disturbance corner of each
    start (the maximum over the range sits at a corner: the
    residual is convex in d). Sampling alone can miss a sharp maximum between samples; the
    search finds the nearby local maxima, which are then joined into S.
    """
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    varying = tuple(int(i) for i in np.flatnonzero(lo < hi))
    solver, nv = _search_solver(scenario.flnn, scenario.trajectory,
                                "weights" if W is not None else "eta",
                                float(samples.t_final), varying,
                                tuple(float(v) for v in design.constants()))
    if W is not None:
        value = samples.residuals(W)
    else:
        r = np.sqrt(np.sum(samples.x**2, axis=0))
        value = (np.sqrt(np.sum(samples.f**2, axis=1))
                 - (eta[0] + eta[1] * r + eta[2] * r**2)[None])
    box = samples.x_box
    depth = np.max(np.abs(samples.x) / box[:, None], axis=0)      # smallest nested box
    seen, picks = set(), []
    for scale in NESTED_SCALES:
        inside = np.flatnonzero(depth <= scale)
        if inside.size == 0:
            continue
        # at most C entries per point: the starts are among the first C(|seen| + starts)
        order = _leading(value[:, inside].ravel(), value.shape[0] * (len(seen) + starts))
        taken = 0
        for flat in order:
            c, j = np.unravel_index(int(flat), (value.shape[0], inside.size))
            k = int(inside[j])
            if k not in seen:
                seen.add(k)
                picks.append((c, k))
                taken += 1
            if taken >= starts:
                break
    lbx = np.concatenate([[0.0], -box, lo[list(varying)]])
    ubx = np.concatenate([[samples.t_final], box, hi[list(varying)]])
    t_out, x_out, p_out = [], [], []
    for c, k in picks:
        if progress is not None:
            progress(lambda: (len(t_out) / len(picks), None))
        z0 = np.concatenate([[samples.t[k]], samples.x[:, k], samples.p[list(varying), k]])
        head = W.ravel(order="F") if W is not None else np.asarray(eta, dtype=float)
        par = np.concatenate([head, samples.p[:, k], samples.d_corners[c]])
        sol = solver(x0=z0, lbx=lbx, ubx=ubx, p=par)
        z = np.clip(np.array(sol["x"]).ravel(), lbx, ubx)
        arm = samples.p[:, k].copy()
        arm[list(varying)] = z[5:5 + nv]
        t_out.append(z[0])
        x_out.append(z[1:5])
        p_out.append(arm)
    return np.array(t_out), np.array(x_out).T, np.array(p_out).T


def fit_with_search(samples: SampleSet, scenario: Scenario, design: ControllerDesign, fit,
                    *, rounds: int = SEARCH_ROUNDS):
    """Alternate a fit with :func:`search_worst` until the search breaks no bound.

    Parameters
    ----------
    samples : SampleSet
        Samples of S.
    scenario : Scenario
        S.
    design : ControllerDesign
        f and φ.
    fit : callable
        ``fit(samples, previous) -> WeightFit or EtaFit``; ``previous`` is the last fit (or
        None), for a warm start.
    rounds : int
        At most this many refits.

    Returns
    -------
    fit : WeightFit or EtaFit
        The last fit (on every sample, searched points included).
    samples : SampleSet
        ``samples`` with the searched points joined (source ``search``).
    log : dict
        ``rounds``, ``points_added``, ``settled`` (the last search found no point above the
        bound), ``largest_found`` (the largest residual the last search reached) against
        ``bound_before`` (ε_N, or 0 for η − ‖f‖, of the fit it searched), and
        ``bound_after`` (ε_N, or δ₁, of the returned fit).

    Notes
    -----
    The result is still established on samples only, but the samples now include the local
    maxima of the residual near the worst samples, so a bound that the plain samples
    underestimate between their points is caught and raised. When the last round still finds
    a larger residual, W (the shape of η) is kept and ε_N (δ₁) raised to cover it, instead of
    another refit: the returned bound holds at every known point.

    Its progress (the first fit, then each round's search and refit, out of at most
    ``rounds`` rounds) goes to :func:`flnn_sym.progress.current_log`.
    """
    progress = Progress("fit on the samples of S, with a local search for larger residuals",
                        measure=f"done (at most {rounds} rounds of search and refit)")
    stages = 1 + 2 * rounds
    added, result = 0, fit(samples, None)
    progress.update(1 / stages)
    found, bound, settled = 0.0, 0.0, False
    for round_ in range(1, rounds + 1):
        is_weights = isinstance(result, WeightFit)
        t, x, p = search_worst(samples, scenario, design,
                               W=result.W if is_weights else None,
                               eta=None if is_weights else result.eta,
                               progress=progress.part(2 * round_ - 1, stages))
        progress.update(2 * round_ / stages)
        extra = join_runs(samples, scenario, design,
                          tuple((t[i:i + 1], x[:, i:i + 1], p[:, i]) for i in range(t.size)),
                          source="search")
        new = slice(samples.size, extra.size)
        if is_weights:
            found = float(extra.residuals(result.W)[:, new].max())
            bound = result.eps_N
        else:
            r = np.sqrt(np.sum(extra.x[:, new] ** 2, axis=0))
            eta = result.eta
            found = float((np.sqrt(np.sum(extra.f[:, :, new] ** 2, axis=1))
                           - (eta[0] + eta[1] * r + eta[2] * r**2)[None]).max())
            bound = 0.0
        samples = extra
        added += t.size
        if found <= bound + FIT_TOL * max(1.0, abs(bound)):
            settled = True
            result = cover_samples(result, samples)   # exact at the last points too
            break
        if round_ < rounds:
            result = fit(samples, result)  # optimal again on the enlarged set
            progress.update((2 * round_ + 1) / stages)
        else:
            # the last search still broke the bound: keep W (η's shape) and raise ε_N (δ₁)
            # to cover every sample, so that no known point of S breaks the bound
            result = cover_samples(result, samples)
    progress.update(1.0)
    progress.close(f"{round_} round{'s' if round_ > 1 else ''}")
    log = {"rounds": round_, "points_added": added, "settled": settled,
           "largest_found": found, "bound_before": bound,
           "bound_after": result.eps_N if isinstance(result, WeightFit) else
           float(result.eta[0])}
    return result, samples, log


def cover_samples(result, samples: SampleSet):
    """The same fit with its bound raised, if needed, to hold at every sample.

    Parameters
    ----------
    result : WeightFit or EtaFit
        A fit made on (a subset of) ``samples``.
    samples : SampleSet
        All samples.

    Returns
    -------
    WeightFit or EtaFit
        W unchanged and ε_N = max ‖f − Wᵀφ‖ over ``samples`` (Theorem 1), or δ₂, δ₃ unchanged
        and δ₁ raised by the largest excess ‖f‖ − η (Theorem 2); the duality gap against the
        fit's dual bound is recomputed.

    Notes
    -----
    Used when points join S after a fit (searched maxima, a later run): the bound then holds
    at every known sample, and the gap says how far from optimal the kept W is.
    """
    if isinstance(result, WeightFit):
        residual = samples.residuals(result.W)
        c, k = np.unravel_index(int(np.argmax(residual)), residual.shape)
        eps_N = float(residual[c, k])
        objective = 0.5 * result.kappa * float(np.sum(result.W**2)) + 0.5 * result.rho * eps_N**2
        gap = (objective - result.dual) / objective if objective > 0 else 0.0
        return replace(result, eps_N=eps_N, argmax=samples.describe(c, k, eps_N),
                       objective=objective, gap=float(gap),
                       optimal=bool(result.status == "Solve_Succeeded" and gap <= GAP_RTOL))
    norm_f = np.sqrt(np.sum(samples.f**2, axis=1))
    r = np.sqrt(np.sum(samples.x**2, axis=0))
    eta = result.eta.copy()
    excess = float((norm_f - (eta[0] + eta[1] * r + eta[2] * r**2)[None]).max())
    if excess > 0:
        eta[0] = math.nextafter(eta[0] + excess, math.inf)
    slack = (eta[0] + eta[1] * r + eta[2] * r**2)[None] - norm_f
    c, k = np.unravel_index(int(np.argmin(slack)), slack.shape)
    objective = 0.5 * float(eta @ eta)
    gap = (objective - result.dual) / objective if objective > 0 else 0.0
    return replace(result, eta=eta, tightest=samples.describe(c, k, float(slack[c, k])),
                   worst_excess=-float(slack[c, k]), objective=objective, gap=float(gap),
                   optimal=bool(result.status == "Solve_Succeeded" and gap <= GAP_RTOL))

