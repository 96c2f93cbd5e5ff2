"""Step-size control around :mod:`.lohner`: the enclosure of a program's solution over [t₀, T].

:func:`enclose_program` advances a :class:`~.lohner.LohnerSet` with Taylor steps, proposes each
step from the decay of the centre's Taylor coefficients, halves a step whose a priori test
fails, and where the right-hand side is not smooth on the step takes first-order steps,
as long as their width growth stays within a budget. It stops, with the time, the component and
the reason, when the step falls below :data:`MIN_STEP`, when a box grows wider than the width
limit, or when a state leaves the allowed region; every step it accepted stays proved.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .lohner import (
    TIME_QUANTUM,
    LohnerSet,
    ProgramStepper,
    StepFailure,
    StepRecord,
    euler_step,
    lohner_step,
)
from .sources import Interval

__all__ = ["MIN_STEP", "IntegrationSettings", "Breakdown", "RawEnclosure", "enclose_program",
           "quantise", "exact_step"]

MIN_STEP = 2.0**-30
"""The shortest step tried; a step that cannot be validated at this length stops the run. [s]"""


def exact_step(t: float, h: float) -> float | None:
    """A step close to h with t + h an exact float sum (so the step ends exactly there).

    Parameters
    ----------
    t : float
        Start (a float, taken as exact). [s]
    h : float
        The step wanted (> 0). [s]

    Returns
    -------
    float or None
        h' with fl(t + h') = t + h' exactly (checked in rational arithmetic), or None.

    Notes
    -----
    h' = fl(fl(t + h) − t): exact whenever t ≤ fl(t + h) ≤ 2t (Sterbenz) or t = 0.
    """
    end = t + h
    for _ in range(3):
        step = end - t
        if step > 0 and Fraction(t) + Fraction(step) == Fraction(t + step):
            return step
        end = t + step
    return None


def quantise(h: float) -> float:
    """h rounded down to a whole number of :data:`~.lohner.TIME_QUANTUM`.

    Parameters
    ----------
    h : float
        A step. [s]

    Returns
    -------
    float
        floor(h / q)·q (exact).

    Notes
    -----
    Keeps every grid time an exact float.
    """
    return math.floor(h / TIME_QUANTUM) * TIME_QUANTUM


@dataclass(frozen=True)
class IntegrationSettings:
    """Settings of :func:`enclose_program`.

    Parameters
    ----------
    order : int
        Taylor order K.
    jacobian_order : int
        J ≤ K: orders of the mean-value form (:class:`~.lohner.ProgramStepper`).
    tolerance : float
        Target width of a step's Taylor remainder (steers h), and of the last Taylor terms
        at the centre (proposes the first h).
    max_step : float
        Longest step. [s]
    width_limit : float
        A box wider than this in any component stops the run.
    euler_growth : float
        Largest relative growth of the box width a first-order step may cause (plus
        ``euler_floor``).
    euler_floor : float
        Absolute part of that budget.
    tail_growth : float
        A Taylor step whose orders J … K − 1 (enclosed over the box) are wider than this
        times the box's width (plus ``tolerance``) is rejected as too long.
    first_order_run : int
        This many first-order steps in a row stop the run (the enclosure crawls along a kink
        of the right-hand side).
    pieces : int
        Sub-intervals per step on which the outputs are enclosed.
    breakpoints : tuple of float
        Times every run must land on exactly (e.g. T/2). [s]

    Notes
    -----
    Defaults suit the closed loops of flnn_sym.
    """

    order: int = 12
    jacobian_order: int = 6
    tolerance: float = 1e-12
    max_step: float = 0.05
    width_limit: float = 1.0
    euler_growth: float = 1e-3
    euler_floor: float = 1e-13
    tail_growth: float = 1e-5
    first_order_run: int = 20000
    pieces: int = 4
    breakpoints: tuple[float, ...] = ()


@dataclass(frozen=True)
class Breakdown:
    """Where and why the enclosure stopped before the end.

    Parameters
    ----------
    t : float
        The last time reached (the enclosure is proved up to here). [s]
    component : int or None
        The state component that failed, when one did.
    reason : str
        Why.

    Notes
    -----
    A result with a breakdown is never called proved past ``t``.
    """

    t: float
    component: int | None
    reason: str


@dataclass
class RawEnclosure:
    """The steps an enclosure accepted, and whether it reached the end.

    Parameters
    ----------
    steps : list of StepRecord
        Accepted steps, in order.
    final : LohnerSet
        The set at the last time reached.
    breakdown : Breakdown or None
        Why it stopped early (None: it reached t_final).
    wall_s : float
        Wall time. [s]
    counters : dict
        Taylor steps, first-order steps, rejected attempts.

    Notes
    -----
    Built by :func:`enclose_program`.
    """

    steps: list[StepRecord]
    final: LohnerSet
    breakdown: Breakdown | None
    wall_s: float
    counters: dict = field(default_factory=dict)


def _width(box: Interval) -> np.ndarray:
    return np.asarray(box.hi, float) - np.asarray(box.lo, float)


def _euler(stepper: ProgramStepper, s: LohnerSet, h: float, settings: IntegrationSettings,
           note: str, limit: float) -> tuple[LohnerSet, StepRecord]:
    """The longest first-order step ≤ h within the width budget."""
    budget = np.max(_width(s.box)) * settings.euler_growth + settings.euler_floor
    last: StepFailure | None = None
    while h >= MIN_STEP:
        try:
            new, rec = euler_step(stepper, s, h, note)
            if np.max(_width(new.box) - _width(s.box)) <= budget:
                return new, rec
            last = StepFailure(f"first-order step widens the box past the budget ({note})")
        except StepFailure as exc:
            last = exc
        h = quantise(min(h / 4.0, limit))
        h = exact_step(s.t, h) or h if h >= MIN_STEP else h
    raise last or StepFailure(note)


def enclose_program(stepper: ProgramStepper, start: LohnerSet, t_final: float,
                    settings: IntegrationSettings, *,
                    check: Callable[[StepRecord], Breakdown | None] | None = None,
                    progress: Callable[[float], None] | None = None) -> RawEnclosure:
    """Enclose every solution from ``start`` up to ``t_final``.

    Parameters
    ----------
    stepper : ProgramStepper
        The evaluator and the Taylor order.
    start : LohnerSet
        The set at t₀.
    t_final : float
        End time (a multiple of the time quantum after t₀). [s]
    settings : IntegrationSettings
        Step control.
    check : callable or None
        Called with each accepted step; a :class:`Breakdown` it returns stops the run (e.g.
        a state past the allowed region).
    progress : callable or None
        Called with the fraction of [t₀, t_final] done.

    Returns
    -------
    RawEnclosure
        The accepted steps, the final set and, when it stopped early, the breakdown.

    Notes
    -----
    Taylor steps first; a step whose a priori test fails is halved; a right-hand side that
    is not smooth on the step (after three halvings) gives first-order steps.
    """
    t0 = start.t
    s = start
    steps: list[StepRecord] = []
    h_prev = settings.max_step
    clock = time.perf_counter()
    marks = sorted(b for b in settings.breakpoints if t0 < b < t_final) + [t_final]
    breakdown = None
    counters = stepper.counters
    in_a_row = 0
    while s.t < t_final:
        limit = next(m for m in marks if m > s.t) - s.t
        center = stepper.center_coefficients(s)
        h = min(h_prev, settings.max_step, limit)
        if center.ok and not steps:
            h = min(h, stepper.propose(center, settings.tolerance))
        h = quantise(h) if h < limit else limit
        if h == limit and Fraction(s.t) + Fraction(h) != Fraction(next(m for m in marks
                                                                       if m > s.t)):
            h = quantise(limit / 2.0)
        h = exact_step(s.t, max(h, MIN_STEP)) or h
        at_x = None
        rec = None
        new = None
        smooth_failures = 0
        failure: StepFailure | None = None
        while h >= MIN_STEP:
            try:
                tail_limit = settings.tail_growth * float(np.max(_width(s.box))) + \
                    settings.tolerance
                new, rec, at_x = lohner_step(stepper, s, h, center, at_x,
                                             tail_limit=tail_limit)
                counters["taylor"] += 1
                break
            except StepFailure as exc:
                failure = exc
                counters["rejected"] += 1
                if exc.instruction is not None:
                    smooth_failures += 1
                    if "start box" in exc.reason or "centre" in exc.reason or \
                            smooth_failures >= 3:
                        break
                h = exact_step(s.t, quantise(h / 2.0)) or quantise(h / 2.0)
        if rec is None:
            if failure is not None and failure.instruction is not None:
                try:
                    new, rec = _euler(stepper, s, max(h, MIN_STEP), settings, failure.reason,
                                      limit)
                    counters["first-order"] += 1
                except StepFailure as exc:
                    failure = exc
            if rec is None:
                reason = failure.reason if failure else "no step could be validated"
                breakdown = Breakdown(t=s.t, component=failure.component if failure else None,
                                      reason=f"step size underflow (below {MIN_STEP:.3g} s): "
                                             f"{reason}")
                break
        width = _width(new.box)
        if not np.all(np.isfinite(width)) or np.max(width) > settings.width_limit:
            bad = int(np.argmax(np.where(np.isfinite(width), width, np.inf)))
            breakdown = Breakdown(t=s.t, component=bad,
                                  reason=f"enclosure width {float(width[bad]):.3g} exceeds the "
                                         f"limit {settings.width_limit:g} at t = {new.t:.6g} s")
            break
        if check is not None:
            verdict = check(rec)
            if verdict is not None:
                breakdown = verdict
                break
        steps.append(rec)
        s = new
        in_a_row = in_a_row + 1 if rec.kind == "first-order" else 0
        if in_a_row >= settings.first_order_run:
            breakdown = Breakdown(t=s.t, component=None,
                                  reason=f"stalled: {in_a_row} first-order steps in a row "
                                         f"(last step {rec.h:.3g} s) because {rec.note}")
            break
        if rec.kind == "taylor":
            target = settings.tolerance + settings.tail_growth * float(np.max(_width(rec.start)))
            ratio = target / max(rec.remainder_width, 1e-300)
            h_prev = rec.h * min(2.0, max(0.25, 0.9 * ratio ** (1.0 / rec.order)))
        else:
            h_prev = max(h_prev / 2.0, 4 * MIN_STEP)
        if progress is not None:
            progress((s.t - t0) / (t_final - t0))
    return RawEnclosure(steps=steps, final=s, breakdown=breakdown,
                        wall_s=time.perf_counter() - clock, counters=dict(counters))
