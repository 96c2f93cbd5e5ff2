"""Proved enclosure of one closed-loop run of a scenario: the library entry point.

:func:`enclose_run` encloses the solution s(t) = (q, q̇, vec Ŵ, Δ̂) of the closed loop that
:func:`flnn_sym.simulation.simulate.simulate` integrates (the same CasADi right-hand side, the
scenario's
true arm, q_d, τ_d, design and initial state) over [0, T], and derives from it proved
intervals [lo, hi] of max |e_i| and max ‖x‖ over [T/2, T] (hi from the enclosures of every
step, lo from the enclosures at the step times: the true maximum lies between). The result
carries a certificate (:mod:`.certificate`) that :func:`~.certificate.check_certificate`
re-verifies without the simulation.

**Why this route.** The right-hand side is read from the CasADi instruction list of the
simulation's own function, so nothing is transcribed; its Taylor coefficients come from
Taylor-mode automatic differentiation of that list (recurrences per operation) rather than
from symbolic Lie derivatives, whose expressions grow exponentially with the order; the
recurrences run in a small C interpreter with outward rounding (``taylor.c``), because a
Python loop over the instructions is about a thousand times slower. Codac was not used: it
would need the right-hand side re-written in its own expression language, which is exactly
the transcription avoided here.

**What is proved, and what not.** Every interval is an outward-rounded enclosure for the
ODE the CasADi graph defines (its float constants included), given the libm check of
:mod:`.native` (an enclosure is ``proved`` only when it holds). A run that cannot be
continued stops with a :class:`~.integrate.Breakdown` (time, component, reason) and is not
proved past that time; nothing is claimed for [T/2, T] then.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .integrate import Breakdown, IntegrationSettings, RawEnclosure, enclose_program
from .lohner import LohnerSet, ProgramStepper, StepRecord
from .native import TaylorEvaluator, libm_holds, libm_summary
from .program import loop_program
from .sources import (
    CONTROLLERS,
    ClosedLoop,
    ControllerDesign,
    Interval,
    Progress,
    Scenario,
    common_period,
    controller_design,
    initial_state,
    scenario_to_toml,
    trajectory_expressions,
)

__all__ = ["EnclosureInputError", "EnclosureResult", "enclose_run", "bounds_over",
           "limsup_status", "MAX_T_FINAL"]

MAX_T_FINAL = 1.0e4
"""Longest horizon accepted. [s]"""

_NORM_REL = 2.0**-45
"""Relative allowance for the float ‖·‖ of four moduli (four squares, three sums, one √:
at most 8 roundings of 2⁻⁵³ each, far below 2⁻⁴⁵)."""


class EnclosureInputError(ValueError):
    """Bad input to :func:`enclose_run` or the command: names the field and the rule.

    Parameters
    ----------
    field : str
        The argument.
    rule : str
        What it must satisfy.

    Notes
    -----
    The message is one line: ``<field> <rule>``.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field, self.rule = field, rule
        super().__init__(f"{field} {rule}")


def _number(value, name: str, *, lo: float, hi: float, lo_open: bool = True) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise EnclosureInputError(name, f"must be a number (got {value!r})") from None
    if not math.isfinite(x) or x > hi or x < lo or (lo_open and x == lo):
        bracket = "(" if lo_open else "["
        raise EnclosureInputError(name, f"must be a finite number in {bracket}{lo:g}, {hi:g}] "
                                        f"(got {value!r})")
    return x


def _integer(value, name: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise EnclosureInputError(name, f"must be an integer in [{lo}, {hi}] (got {value!r})")
    if not lo <= int(value) <= hi:
        raise EnclosureInputError(name, f"must be an integer in [{lo}, {hi}] (got {value!r})")
    return int(value)


@dataclass
class EnclosureResult:
    """A proved enclosure of one run, or how far it got and why it stopped.

    Parameters
    ----------
    scenario : str
        The scenario's name.
    controller : str
        The controller.
    t_final : float
        The horizon asked for. [s]
    proved : bool
        The enclosure reached t_final and the libm check holds.
    breakdown : Breakdown or None
        Where and why it stopped (None: it reached t_final).
    max_abs_e : list of (float, float)
        [lo, hi] of max over [T/2, T] of |e₁| and |e₂| (None when not proved).
    max_norm_x : (float, float) or None
        [lo, hi] of max over [T/2, T] of ‖x‖ = ‖(e, ė)‖.
    width : dict
        ``t`` (step ends) and ``max`` (largest box width there) along the run.
    steps : list of StepRecord
        The accepted steps.
    counters : dict
        Taylor steps, first-order steps, rejected attempts.
    wall_s : float
        Wall time. [s]
    libm : str
        The libm check in one line.
    limsup : dict
        Whether the limsup bound was attempted and why not (:func:`limsup_status`).
    settings : IntegrationSettings
        The step control used.
    inputs : dict
        p, d, k, s₀ and the order: what the certificate needs.
    loop : ClosedLoop
        The closed loop.
    extras : dict
        Anything else recorded.

    Notes
    -----
    :meth:`summary` is the JSON-friendly digest; :func:`flnn_sym.enclosure.certificate.
    certificate_of` the re-checkable certificate.
    """

    scenario: str
    controller: str
    t_final: float
    proved: bool
    breakdown: Breakdown | None
    max_abs_e: list | None
    max_norm_x: tuple[float, float] | None
    width: dict
    steps: list[StepRecord]
    counters: dict
    wall_s: float
    libm: str
    limsup: dict
    settings: IntegrationSettings
    inputs: dict
    loop: ClosedLoop
    extras: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The result without the steps, as JSON-ready values.

        Returns
        -------
        dict
            Verdict, bounds, widths (largest, final), counters, timing, breakdown.

        Notes
        -----
        ``verdict`` is ``proved`` or ``not proved``, never anything in between.
        """
        widths = np.asarray(self.width["max"], float)
        return {
            "scenario": self.scenario, "controller": self.controller, "t_final": self.t_final,
            "verdict": "proved" if self.proved else "not proved",
            "breakdown": None if self.breakdown is None else {
                "t": self.breakdown.t, "component": self.breakdown.component,
                "component_name": component_name(self.breakdown.component, self.loop),
                "reason": self.breakdown.reason},
            "max_abs_e_over_second_half": self.max_abs_e,
            "max_norm_x_over_second_half": None if self.max_norm_x is None else
            list(self.max_norm_x),
            "width_max": float(widths.max()) if widths.size else 0.0,
            "width_final": float(widths[-1]) if widths.size else 0.0,
            "steps": len(self.steps), "counters": dict(self.counters),
            "wall_s": self.wall_s, "libm": self.libm, "limsup": self.limsup,
            "order": self.settings.order, "jacobian_order": self.settings.jacobian_order,
            "tolerance": self.settings.tolerance,
        }


def component_name(index: int | None, loop: ClosedLoop) -> str | None:
    """The name of a state component: q1, dq2, W_hat[i,j] or Delta_hat[i].

    Parameters
    ----------
    index : int or None
        Index into s.
    loop : ClosedLoop
        Fixes N.

    Returns
    -------
    str or None
        The name (None for None).

    Notes
    -----
    vec Ŵ is column-major, as in :mod:`flnn_sym.design.controller`.
    """
    if index is None:
        return None
    names = ["q1", "q2", "dq1", "dq2"]
    if index < 4:
        return names[index]
    n = loop.neurons
    if index < 4 + 2 * n:
        j = index - 4
        return f"W_hat[{j % n},{j // n}]"
    return f"Delta_hat[{index - 4 - 2 * n}]"


def _mig(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))


def _mag(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.maximum(np.abs(lo), np.abs(hi))


def bounds_over(steps: list[StepRecord], t_from: float,
                final_outputs: Interval | None = None) -> tuple[list, tuple[float, float]]:
    """Proved [lo, hi] of max |e_i| and max ‖x‖ over the steps from ``t_from`` on.

    Parameters
    ----------
    steps : list of StepRecord
        Accepted steps covering [t_from, T] (the outputs g = (e₁, e₂, ė₁, ė₂)).
    t_from : float
        Start of the window (a step time). [s]
    final_outputs : Interval or None
        g at T, for one more lower bound.

    Returns
    -------
    (list of (float, float), (float, float))
        Per |e_i| and for ‖x‖.

    Notes
    -----
    hi: the largest modulus of the output ranges on every sub-interval of every step (‖x‖
    from the componentwise moduli, widened by 2⁻⁴⁵ relative for its float evaluation); lo: the
    largest smallest modulus of the enclosures at the step times (narrowed likewise). The
    true maximum lies between.
    """
    window = [r for r in steps if r.t >= t_from]
    if not window:
        raise ValueError("no step in the window")
    mag = np.max([_mag(r.outputs.lo, r.outputs.hi).max(axis=0) for r in window], axis=0)
    starts = [_mig(r.outputs_start.lo, r.outputs_start.hi) for r in window]
    if final_outputs is not None:
        starts.append(_mig(final_outputs.lo, final_outputs.hi))
    mig = np.max(starts, axis=0)
    norm_hi = max(float(np.max(np.sqrt((_mag(r.outputs.lo, r.outputs.hi) ** 2).sum(axis=1))))
                  for r in window)
    norm_hi = math.nextafter(norm_hi * (1 + _NORM_REL), math.inf)
    norm_lo = max(float(np.sqrt((m ** 2).sum())) for m in starts)
    norm_lo = max(math.nextafter(norm_lo * (1 - _NORM_REL), -math.inf), 0.0)
    per = [(max(math.nextafter(float(mig[i]), -math.inf), 0.0),
            math.nextafter(float(mag[i]), math.inf)) for i in range(2)]
    return per, (norm_lo, norm_hi)


def limsup_status(scenario: Scenario) -> dict:
    """Whether a limsup bound by a period map applies to the scenario.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    dict
        ``attempted`` (bool), ``period`` (float or None) and ``reason``.

    Notes
    -----
    The period map needs q_d and τ_d with a common period
    (:func:`flnn_sym.certify.eta_bound.common_period`, checked symbolically). The contraction proof
    of the period map is not implemented, so no limsup is claimed either way.
    """
    ex = trajectory_expressions(scenario.trajectory)
    period = common_period(list(ex.q_d) + list(ex.tau_d))
    if period is None:
        return {"attempted": False, "period": None,
                "reason": "q_d and tau_d have no common period (checked symbolically): there "
                          "is no period map, so no limsup is proved"}
    return {"attempted": False, "period": float(period),
            "reason": "the proof of an invariant, contracting set of the period map is not "
                      "implemented: no limsup is proved"}


def _check_inputs(scenario, controller, t_final, order, tolerance, width_limit, threads,
                  max_step) -> tuple[float, int, float, float, int, float]:
    if not isinstance(scenario, Scenario):
        raise EnclosureInputError("scenario", "must be a Scenario (flnn_sym.scenario)")
    if controller not in CONTROLLERS:
        raise EnclosureInputError("controller", f"must be one of {', '.join(CONTROLLERS)} "
                                                f"(got {controller!r})")
    t_final = scenario.simulation.t_final if t_final is None else \
        _number(t_final, "t_final", lo=0.0, hi=MAX_T_FINAL)
    if t_final < 1e-6:
        raise EnclosureInputError("t_final", f"must be at least 1e-06 s (got {t_final!r})")
    order = _integer(order, "order", 2, 30)
    tolerance = _number(tolerance, "tolerance", lo=0.0, hi=1e-3)
    width_limit = _number(width_limit, "width_limit", lo=0.0, hi=1e6)
    threads = _integer(threads, "threads", 1, 64)
    max_step = _number(max_step, "max_step", lo=0.0, hi=10.0)
    return t_final, order, tolerance, width_limit, threads, max_step


def enclose_run(scenario: Scenario, controller: str = "thm2", *, t_final: float | None = None,
                design: ControllerDesign | None = None, order: int = 12,
                jacobian_order: int = 6, tolerance: float = 1e-12, width_limit: float = 1.0,
                threads: int = 2, max_step: float = 0.05, log=None) -> EnclosureResult:
    """Prove an enclosure of the scenario's closed-loop run over [0, t_final].

    Parameters
    ----------
    scenario : Scenario
        The scenario (true arm, trajectory, disturbance, initial error).
    controller : str
        One of :data:`flnn_sym.design.controller.CONTROLLERS`.
    t_final : float or None
        Horizon T (≥ 1e-6 s); default the scenario's. [s]
    design : ControllerDesign or None
        Design constants; default :func:`flnn_sym.design.controller.controller_design`.
    order : int
        Taylor order K (2 … 30).
    jacobian_order : int
        J (1 … 30, at most K): the Taylor orders below J enter the mean-value form with the
        interval Jacobian; the others are enclosed over the box.
    tolerance : float
        Target width of each step's Taylor remainder (steers the step), in (0, 1e-3].
    width_limit : float
        A box wider than this stops the run (a blow-up is reported, not proved).
    threads : int
        Threads for the interval Jacobians.
    max_step : float
        Longest step. [s]
    log : callable or None
        Progress lines (:class:`flnn_sym.progress.Progress`).

    Returns
    -------
    EnclosureResult
        The verdict, the bounds over [T/2, T] when proved, the widths, the steps.

    Raises
    ------
    EnclosureInputError
        When an argument breaks its rule (one line naming it).
    flnn_sym.simulation.csim.CompilerUnavailable
        When no C compiler works.

    Notes
    -----
    The run lands exactly on T/2 (a step boundary), so the window [T/2, T] is covered by
    whole steps. A lower bound of ‖x‖ above the scenario's ``x_max`` stops the run: the
    divergence itself is then proved, and reported as the breakdown.
    """
    t_final, order, tolerance, width_limit, threads, max_step = _check_inputs(
        scenario, controller, t_final, order, tolerance, width_limit, threads, max_step)
    jacobian_order = _integer(jacobian_order, "jacobian_order", 1, 30)
    design = controller_design(scenario) if design is None else design
    k = design.constants()
    p = scenario.robot_true.vector()
    d = np.ones(2)
    loop = ClosedLoop(controller, scenario.flnn, scenario.trajectory)
    s0 = initial_state(scenario, controller)
    program = loop_program(loop, p, d, k)
    evaluator = TaylorEvaluator(program, threads=threads)
    half = t_final / 2.0
    settings = IntegrationSettings(order=order, jacobian_order=min(jacobian_order, order),
                                   tolerance=tolerance, max_step=max_step,
                                   width_limit=width_limit, breakpoints=(half,))
    stepper = ProgramStepper(evaluator, order=order, pieces=settings.pieces,
                             jacobian_order=settings.jacobian_order)
    start = LohnerSet.from_box(0.0, Interval.point(s0))
    x_max = scenario.simulation.x_max

    def diverged(rec: StepRecord) -> Breakdown | None:
        lo = _mig(rec.outputs_start.lo, rec.outputs_start.hi)
        if float(np.sqrt((lo ** 2).sum())) * (1 - _NORM_REL) > x_max:
            return Breakdown(t=rec.t, component=None,
                             reason=f"proved divergence: ||x|| > x_max = {x_max:g}")
        return None

    clock = time.perf_counter()
    with Progress(f"enclosure of the {controller} run", log=log, measure="of [0, T]") as bar:
        state = {"fraction": 0.0}

        def progress(fraction: float) -> None:
            state["fraction"] = fraction
            bar(lambda: (state["fraction"], None))

        try:
            raw = enclose_program(stepper, start, t_final, settings, check=diverged,
                                  progress=progress)
        finally:
            evaluator.close()
        bar.close("done" if raw.breakdown is None else f"stopped at t = {raw.breakdown.t:.6g} s")
    return _result(scenario, controller, t_final, half, raw, settings, loop, evaluator,
                   {"p": p, "d": d, "k": k, "s0": s0}, time.perf_counter() - clock)


def _result(scenario, controller, t_final, half, raw: RawEnclosure, settings, loop, evaluator,
            inputs, wall) -> EnclosureResult:
    libm_ok = libm_holds()
    reached = raw.breakdown is None
    proved = reached and libm_ok
    per, norm = (None, None)
    if reached:
        final_g = evaluator.coefficients(0, (raw.final.t, raw.final.t), raw.final.box.lo,
                                         raw.final.box.hi).g[0]
        per, norm = bounds_over(raw.steps, half, Interval(final_g[:, 0], final_g[:, 1]))
        per = [list(v) for v in per]
    widths = {"t": [r.t + r.h for r in raw.steps],
              "max": [float(np.max(r.end.hi - r.end.lo)) for r in raw.steps]}
    breakdown = raw.breakdown
    if reached and not libm_ok:
        breakdown = Breakdown(t=t_final, component=None,
                              reason="the libm accuracy check failed on this machine")
    return EnclosureResult(
        scenario=scenario.name, controller=controller, t_final=t_final, proved=proved,
        breakdown=breakdown, max_abs_e=per if proved else None,
        max_norm_x=tuple(norm) if proved else None, width=widths, steps=raw.steps,
        counters=raw.counters, wall_s=wall, libm=libm_summary(),
        limsup=limsup_status(scenario), settings=settings,
        inputs={**inputs, "order": settings.order}, loop=loop,
        extras={"final_box": raw.final.box, "half": half,
                "scenario_toml": scenario_to_toml(scenario)})
