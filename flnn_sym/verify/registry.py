"""The ordered registry of the numbered checks, and the two walks over it.

:func:`static_checks` collects every check's parts on the certificate alone;
:func:`run_checks` runs every check along one run. Adding a check is one module under
:mod:`flnn_sym.verify.checks` and one line in :data:`REGISTRY`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca

from ..certify.samples import SampleSet
from ..design.controller import ControllerDesign
from ..scenario import Scenario
from ..simulation.closed_loop import ClosedLoop
from .checks import assumptions, chain_links, closure, comparison, fd, ultimate
from .checks.base import NumberedCheck
from .runs import RunData
from .sampled import RunContext
from .verdict import CheckResult

__all__ = ["REGISTRY", "RunNumbers", "check_titles", "static_checks",
           "run_checks"]

REGISTRY: tuple[NumberedCheck, ...] = (
    fd.CHECK,
    chain_links.CHECK,
    comparison.CHECK,
    ultimate.CHECK,
    assumptions.CHECK,
    closure.CHECK,
)
"""The checks, in order: 1 V̇ by finite differences, 2 the chain, 3 (20), 4 the ultimate
bound, 5 the assumptions, 6 closure."""


def check_titles(registry: tuple[NumberedCheck, ...] = REGISTRY) -> dict[str, tuple[int, str, str]]:
    """Check id → (number, statement, equation), in report order.

    Parameters
    ----------
    registry : tuple of NumberedCheck
        The checks.

    Returns
    -------
    dict of str to (int, str, str)
        One entry per id a check can report.

    Notes
    -----
    :data:`CHECK_TITLES` is this of :data:`REGISTRY`.
    """
    return {cid: (check.number, statement, equation)
            for check in registry for cid, statement, equation in check.titles}




@dataclass(frozen=True)
class RunNumbers:
    """What one run measured, besides the verdicts.

    Parameters
    ----------
    V0 : float
        V(0).
    delta_over_lam : float
        δ/λ.
    x_bound : float
        The certificate's ultimate bound b.
    limsup_x : float
        Observed max ‖x‖ over t >= t_final/2 (∞ for a run cut short).
    tightness_ratio : float or None
        b / limsup_x.
    entry_observed, entry_predicted : float
        When ‖x‖ last entered b, and when (20) guarantees (1 + slack)·b. [s]
    closure : dict
        ``inside, ratio, level`` of check 6.
    series : dict or None
        Time series for the figures (``t, V, bound20, x_norm, envelope, x_bound, ratio``).

    Notes
    -----
    Produced by :func:`run_checks` from the checks' :class:`Outcome` numbers.
    """

    V0: float
    delta_over_lam: float
    x_bound: float
    limsup_x: float
    tightness_ratio: float | None
    entry_observed: float
    entry_predicted: float
    closure: dict = field(default_factory=dict)
    series: dict | None = None

    def as_dict(self) -> dict:
        """Return the numbers (without the series) as a dict.

        Returns
        -------
        dict
            Every field but ``series``.

        Notes
        -----
        The series stay out of the Monte Carlo records.
        """
        return {"V0": self.V0, "delta_over_lam": self.delta_over_lam, "x_bound": self.x_bound,
                "limsup_x": self.limsup_x, "tightness_ratio": self.tightness_ratio,
                "entry_observed": self.entry_observed, "entry_predicted": self.entry_predicted,
                "closure": self.closure}


def static_checks(certificate, *, scenario: Scenario, design: ControllerDesign,
                  samples: SampleSet,
                  registry: tuple[NumberedCheck, ...] = REGISTRY) -> dict[str, CheckResult]:
    """The checks of a certificate that do not depend on a trajectory.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    scenario : Scenario
        Supplies the x-box and the uncertainty box.
    design : ControllerDesign
        The controller (its gains, c₀, m).
    samples : SampleSet
        The samples of S on which ε_N (η) was established.
    registry : tuple of NumberedCheck
        The checks (default :data:`REGISTRY`).

    Returns
    -------
    dict of str to CheckResult
        ``chain.eq15`` (AᵀP + PA = −Q for the controller's P), ``chain.16_17`` (Q − λ_min(Q)I
        ≻ 0, exact), ``chain.17_19`` (the eigenvalue conditions behind λ, exact),
        ``assumption.eps_N`` or ``assumption.eta`` on S, ``assumption.lam_min_Q``,
        ``assumption.c0`` and ``assumption.m`` (interval certificates), each a part that
        :func:`run_checks` merges with the samples along a run.

    Notes
    -----
    Each check of the registry contributes its own static parts.
    """
    out: dict[str, CheckResult] = {}
    for check in registry:
        out.update(check.static(certificate, scenario=scenario, design=design, samples=samples))
    return out


def run_checks(certificate, *, run: RunData, chain: ca.Function, scenario: Scenario,
               static: dict[str, CheckResult], neurons: int, controller: str,
               series: bool = False, fn: ClosedLoop | None = None,
               design: ControllerDesign | None = None,
               registry: tuple[NumberedCheck, ...] = REGISTRY,
               ) -> tuple[list[CheckResult], RunNumbers]:
    """Every check of one run against one certificate, merged with the static parts.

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
        :func:`static_checks` of the certificate.
    neurons : int
        N.
    controller : str
        ``thm1`` or ``thm2``.
    series : bool
        Also return the time series for the figures.
    fn : ClosedLoop or None
        The closed loop that produced ``run``; with ``design``, lets check 1 refine the grid
        where the 10 ms samples under-resolve V (:data:`flnn_sym.verify.FD_REFINE`).
    design : ControllerDesign or None
        Its constants.
    registry : tuple of NumberedCheck
        The checks to run, in order (default :data:`REGISTRY`).

    Returns
    -------
    checks : list of CheckResult
        In the order of the registry's titles.
    numbers : RunNumbers
        V(0), δ/λ, the observed limsup, the tightness ratio, the entry times, the closure,
        and the series if asked.

    Notes
    -----
    The checks share one :class:`~flnn_sym.verify.RunContext` (the chain is evaluated
    once). Check 1's tolerance is described in :func:`flnn_sym.verify.checks.fd.run`.
    """
    ctx = RunContext(certificate=certificate, run=run, chain=chain, scenario=scenario,
                     static=static, neurons=neurons, controller=controller, fn=fn,
                     design=design)
    checks: dict[str, CheckResult] = {}
    measured: dict = {}
    for check in registry:
        outcome = check.run(ctx)
        checks.update(outcome.checks)
        measured.update(outcome.numbers)
    b, limsup = measured["x_bound"], measured["limsup_x"]
    numbers = RunNumbers(
        V0=ctx.V0, delta_over_lam=ctx.ratio, x_bound=b, limsup_x=limsup,
        tightness_ratio=b / limsup if limsup > 0 and math.isfinite(limsup) else None,
        entry_observed=measured["entry_observed"], entry_predicted=measured["entry_predicted"],
        closure=measured["closure"],
        series={"t": run.t, "V": ctx.values["V"], "bound20": ctx.bound20,
                "x_norm": ctx.values["x_norm"], "envelope": ultimate.envelope(ctx),
                "x_bound": b, "ratio": ctx.ratio} if series else None)
    order = [cid for cid in check_titles(registry) if cid in checks]
    return [checks[cid] for cid in order], numbers
