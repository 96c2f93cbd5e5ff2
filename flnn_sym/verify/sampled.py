"""A sampled inequality lhs <= rhs along a run, the context every check of a run reads."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..derivation.checks import format_margin
from ..design.controller import ControllerDesign
from ..design.theorem import Theorem
from ..scenario import Scenario
from ..simulation.closed_loop import ClosedLoop
from .chain import chain_at, evaluate_chain, state_at
from .runs import RunData, x_of
from .verdict import PROVED, SAMPLED, VIOLATED, CheckResult, Part, combine

__all__ = ["ROUNDING_RTOL", "RunContext", "inequality", "sample_text"]

ROUNDING_RTOL = 1e-9
"""Floating-point slack of a link that holds exactly in real arithmetic: violated only when
rhs − lhs < −ROUNDING_RTOL · (sum of the magnitudes of every term of both sides). Double
rounding of a few hundred operations is ~1e-13 relative; 1e-9 leaves room for the
cancellation in V̇ and is still far below any modelling fault (those are O(1) relative)."""


@dataclass(frozen=True)
class RunContext:
    """What the checks of one run against one certificate read.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    run : RunData
        The trajectory.
    chain : casadi.Function
        :func:`flnn_sym.verify.chain_function` of the closed loop that produced ``run``.
    scenario : Scenario
        S, the horizon, the tolerances.
    static : dict of str to CheckResult
        :func:`flnn_sym.verify.static_checks` of the certificate.
    neurons : int
        N.
    controller : str
        ``thm1`` or ``thm2``.
    fn : ClosedLoop or None
        The closed loop that produced ``run`` (lets check 1 refine the grid).
    design : ControllerDesign or None
        Its constants.

    Notes
    -----
    ``values`` (the chain at every sample), ``x`` and ``bound20`` are computed once, on first
    use, and shared by the checks.
    """

    certificate: object
    run: RunData
    chain: ca.Function
    scenario: Scenario
    static: dict
    neurons: int
    controller: str
    fn: ClosedLoop | None = None
    design: ControllerDesign | None = None

    @property
    def theorem(self) -> Theorem:
        """Theorem : The certificate's theorem."""
        return Theorem(self.certificate.theorem)

    @functools.cached_property
    def values(self) -> dict:
        """dict of str to (T,) ndarray : The chain at every sample."""
        return evaluate_chain(self.chain, self.run)

    @functools.cached_property
    def x(self) -> np.ndarray:
        """(4, T) ndarray : x = [e; ė] along the run."""
        return x_of(self.scenario, self.run.t, self.run.s)

    @property
    def ratio(self) -> float:
        """float : δ/λ."""
        return self.certificate.delta / self.certificate.lam

    @property
    def V0(self) -> float:
        """float : V(0)."""
        return float(self.values["V"][0])

    @functools.cached_property
    def bound20(self) -> np.ndarray:
        """(T,) ndarray : δ/λ + (V(0) − δ/λ)e^{−λt} of (20)."""
        ratio, lam = self.ratio, self.certificate.lam
        return ratio + (self.V0 - ratio) * np.exp(-lam * self.run.t)

    def state(self, i: int) -> dict:
        """Time, x, ‖Ŵ‖ (and Δ̂) at sample i.

        Parameters
        ----------
        i : int
            Sample index.

        Returns
        -------
        dict
            ``t, x, W_hat_norm`` (and ``Delta_hat``).

        Notes
        -----
        Recorded with each worst sample.
        """
        return state_at(self.run, self.x, i, self.neurons, self.controller)

    def at(self, i: int) -> dict:
        """The chain at sample i alone.

        Parameters
        ----------
        i : int
            Sample index.

        Returns
        -------
        dict of str to float
            One value per chain output.

        Notes
        -----
        Used to re-evaluate a counterexample at that point alone.
        """
        return chain_at(self.chain, self.run, i)


def sample_text(samples: int, worst: dict) -> str:
    """One line on a check that held at every sample.

    Parameters
    ----------
    samples : int
        Samples checked.
    worst : dict
        The worst sample (``relative_margin``, ``t``).

    Returns
    -------
    str
        ``held at all … samples, smallest relative margin … at t = … s``.

    Notes
    -----
    Appended to the detail of a proved check.
    """
    return (f"held at all {samples} samples, smallest relative margin "
            f"{format_margin(worst['relative_margin'])} at t = {worst['t']:.3f} s")


def inequality(ctx: RunContext, check_id: str, lhs: np.ndarray, rhs: np.ndarray,
               scale: np.ndarray, lhs_key, rhs_key, what: str, *,
               tol: np.ndarray | None = None, decisive: Part | None = None,
               skip_first: bool = False) -> CheckResult:
    """A sampled lhs <= rhs (with rounding slack), optionally combined with a proof part.

    Parameters
    ----------
    ctx : RunContext
        The run and its chain.
    check_id : str
        The check.
    lhs, rhs, scale : (T,) ndarray
        Both sides and the magnitude of their terms.
    lhs_key, rhs_key : str or callable
        The chain output of each side, or ``(values at one sample, index) -> side``: a
        violation is re-evaluated with them at the counterexample alone.
    what : str
        What the samples establish.
    tol : (T,) ndarray or None
        Allowed violation (default ``ROUNDING_RTOL · scale``).
    decisive : Part or None
        A proof part to combine with the samples.
    skip_first : bool
        Search the worst sample from t > 0 (where the check is an equality at t = 0).

    Returns
    -------
    CheckResult
        The worst sample is the one of smallest relative margin (rhs − lhs)/scale.

    Notes
    -----
    A violation is re-evaluated at the counterexample alone (``re_evaluated``);
    a sampled part never makes the check proved, only ``decisive`` can.
    """
    slack = ROUNDING_RTOL * scale if tol is None else tol
    margin = rhs - lhs
    rel = margin / np.maximum(scale, np.finfo(float).tiny)
    start = 1 if skip_first and rel.size > 1 else 0
    i = start + int(np.argmin(rel[start:]))
    ok = bool(np.all(margin >= -slack))
    worst = {"margin": float(margin[i]), "relative_margin": float(rel[i]),
             "lhs": float(lhs[i]), "rhs": float(rhs[i]), **ctx.state(i)}
    status = SAMPLED if ok else VIOLATED
    if not ok:
        j = int(np.argmin(margin + slack))
        again = ctx.at(j)

        def side(key):
            return float(key(again, j)) if callable(key) else again[key]

        worst = {"margin": float(margin[j]), "relative_margin": float(rel[j]),
                 "lhs": float(lhs[j]), "rhs": float(rhs[j]), **ctx.state(j),
                 "re_evaluated": {"lhs": side(lhs_key), "rhs": side(rhs_key)}}
    parts = [Part(what, status, False)]
    if decisive is not None:
        parts.append(Part(*decisive))
    combined = combine(parts)
    if combined == VIOLATED and status == VIOLATED:
        detail = (f"{what}: violated at t = {worst['t']:.4f} s: lhs = {worst['lhs']:.6g} > "
                  f"rhs = {worst['rhs']:.6g}")
    elif combined == VIOLATED:
        detail = f"{decisive[0]}: violated"
    else:
        detail = (f"{what}: at all {lhs.size} samples, smallest relative margin "
                  f"{format_margin(worst['relative_margin'])} at t = {worst['t']:.3f} s")
        if combined == PROVED:
            detail = f"{decisive[0]}: proved; also {sample_text(lhs.size, worst)}"
    return CheckResult(id=check_id, status=combined, detail=detail, worst=worst,
                       samples=int(lhs.size), parts=tuple(parts))
