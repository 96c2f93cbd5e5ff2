"""Progress of the long proofs (flnn_sym/progress.py and its use in the branch and bounds).

Watching a proof must not change it: the branch and bound of ε_N (one worker and two) and
the interval branch and bound of the inertia bounds give bit-identical results with and
without a reporter, and split the same boxes in the same order. The measure (the share of
the box resolved) never falls and is exactly 1 when a search converges; the plain lines
carry an estimate of the time left; a quiet log shows nothing, not even a bar. The branch
and bounds run on the small S of tests/test_proof_store.py (about a second each).
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flnn_sym import progress as P
from flnn_sym.certify.inertia import _box, bound_functions, certify_max
from flnn_sym.proof import proof_set, prove_max, residual_objective, store
from flnn_sym.scenario import load_scenario

W_SMALL = 0.1 * np.array(json.loads((Path(__file__).parent / "data" / "paper_weights.json")
                                    .read_text())["W"])


@pytest.fixture(scope="module")
def small():
    sc = load_scenario()
    return replace(sc, verify=replace(sc.verify, x_box=(0.02, 0.02, 0.05, 0.05)),
                   simulation=replace(sc.simulation, t_final=0.5))


@pytest.fixture(scope="module")
def ps(small):
    return proof_set(small, time="horizon")


class Recorder:
    """A reporter that evaluates the measure at every call (no rate limit)."""

    def __init__(self):
        self.values, self.finals = [], 0

    def __call__(self, measure, final=False):
        self.values.append(measure())
        self.finals += bool(final)


class Clock:
    """A clock a test moves by hand."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def _fields(bound):
    d = bound.as_dict()
    d.pop("seconds")
    return d


def _bits(bound):
    return [float(bound.upper).hex(), float(bound.lower).hex(), float(bound.gap).hex()] + \
        [float(v).hex() for v in np.array([bound.argmax[n] for n in sorted(bound.argmax)
                                           if n != "d"])]


@pytest.mark.fast
def test_the_branch_and_bound_of_eps_reports_against_its_time_limit(ps):
    """The proof of ε_N runs in worker processes and says nothing of itself: the share of its
    time limit shows, the estimate is an upper bound, and the result is that of a plain run."""
    plain = prove_max(ps, residual_objective(W_SMALL), rtol=0.05, workers=1, time_limit=60)
    lines: list[str] = []
    with P.Progress("ε_N branch and bound", log=lines.append, measure="of S resolved",
                    limit=60.0, bar=False, interval=0.05, poll=0.01) as progress:
        with P.against_time_limit(progress, 60.0):
            watched = prove_max(ps, residual_objective(W_SMALL), rtol=0.05, workers=1,
                                time_limit=60)
            time.sleep(0.3)                           # at least a few polls, even when fast
        assert progress.budget is not None and 0.0 < progress.budget < 1.0
        progress.close("done")
    assert _fields(watched) == _fields(plain) and _bits(watched) == _bits(plain)
    assert any("ε_N branch and bound" in line and "left" in line for line in lines), lines


@pytest.mark.fast
def test_the_time_limit_ticker_stops_with_its_body():
    progress = P.Progress("x", log=lambda _line: None, limit=10.0, bar=False, poll=0.01)
    with P.against_time_limit(progress, 10.0):
        time.sleep(0.05)
    budget = progress.budget
    time.sleep(0.05)
    assert budget is not None and progress.budget == budget          # no update after it


@pytest.mark.fast
def test_certify_max_is_identical_with_progress_and_its_measure_is_monotone():
    lo, hi, fixed = _box(load_scenario().uncertainty)
    fn = bound_functions(fixed)["frobenius_sq"]
    plain = certify_max(fn, lo, hi, rtol=1e-5)
    rec = Recorder()
    watched = certify_max(fn, lo, hi, rtol=1e-5, progress=rec)
    assert watched == plain and plain.converged and plain.boxes > 20
    assert [float(v).hex() for v in watched.argmax] == [float(v).hex() for v in plain.argmax]
    fractions = [f for f, _, _ in rec.values]
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False))
    assert fractions[0] < 1.0 and fractions[-1] == 1.0 and rec.finals == 1
    assert rec.values[-1][2] == (f"max frobenius_sq <= {plain.certified:.4g}, attained "
                                 f"{plain.sampled:.4g}")
    cut = certify_max(fn, lo, hi, rtol=1e-12, max_boxes=40, progress=(rec := Recorder()))
    assert not cut.converged and rec.values[-1][0] < 1.0 and rec.values[-1][1] == 1.0


@pytest.mark.fast
def test_plain_lines_every_interval_with_an_estimate_then_a_closing_line():
    clock, lines = Clock(), []
    with P.Progress("ε_N branch and bound", log=lines.append, measure="of S resolved",
                    limit=600.0, bar=False, clock=clock) as progress:
        for second in range(1, 51):                # 1 % of S per second, polled each second
            clock.now += 1.0
            progress(lambda s=second: (s / 100, s / 600))
        progress.close("converged")
    progress_lines, closing = lines[:-1], lines[-1]
    assert len(progress_lines) == 5                # at 10, 20, ..., 50 s, none before 10 s
    assert progress_lines[0].startswith("ε_N branch and bound: 10 % of S resolved, 10 s "
                                        "elapsed, about 1 min 30 s left")
    assert "about 50 s left" in progress_lines[-1] and "(time limit 10 min)" in \
        progress_lines[-1]
    assert closing == "ε_N branch and bound: done in 50 s, 50 % of S resolved; converged"


@pytest.mark.fast
def test_the_estimate_follows_the_recent_rate_and_the_budget_caps_it():
    clock = Clock()
    progress = P.Progress("x", log=lambda _line: None, bar=False, clock=clock)
    for second in range(1, 121):       # fast at first (1 %/s), then 0.1 %/s after 60 s
        clock.now += 1.0
        fraction = second / 100 if second <= 60 else 0.6 + (second - 60) / 1000
        progress.update(fraction, 0.0)
    left = progress.estimate()
    assert 0.34 / 0.001 * 0.9 <= left <= 0.34 / 0.001 * 1.1    # the recent rate, not the mean
    progress.update(progress.fraction, 0.8)                     # 80 % of the budget spent
    assert progress.estimate() == pytest.approx(120 * 0.2 / 0.8)
    progress.update(0.3)                                         # a lower fraction is kept up
    assert progress.fraction == pytest.approx(0.66)
    limited = P.Progress("x", log=lambda _line: None, bar=False, clock=clock, limit=60.0)
    clock.now += 10.0
    limited.update(0.001)            # barely moved, no budget reported yet: the time limit
    assert limited.estimate() == pytest.approx(50.0)
    # a worker whose 60 s clock starts 5 s after the bar: the budget's own rate counts
    late = P.Progress("x", log=lambda _line: None, bar=False, clock=clock, limit=60.0)
    start = clock.now
    for second in range(1, 16):
        clock.now = start + second
        late.update(0.0, None if second <= 5 else (second - 5) / 60)
    assert late.estimate() == pytest.approx(50.0)


@pytest.mark.fast
def test_a_quiet_log_shows_nothing_not_even_a_bar(monkeypatch):
    monkeypatch.setattr(P, "_stderr_is_terminal", lambda: True)
    clock, lines = Clock(), []
    assert P.current_log() is None and P.is_quiet(None) and P.is_quiet(P.quiet_log)
    for log in (None, P.quiet_log):
        with P.Progress("x", log=log, clock=clock, poll=0.0) as progress:
            clock.now += 100.0
            progress(lambda: (0.5, None))
            assert progress.quiet and not progress.use_bar and progress._bar is None
    with P.reporting(lines.append):
        assert P.Progress("x").use_bar              # a live log on a terminal: a bar
        with P.reporting(P.quiet_log):
            P.announce("not shown")
            assert P.Progress("x").quiet
        P.announce("shown")
    assert lines == ["shown"] and P.current_log() is None


@pytest.mark.fast
def test_the_bar_shows_after_a_few_seconds_and_is_removed(monkeypatch, capsys):
    clock, lines = Clock(), []
    with P.Progress("inertia bounds", log=lines.append, bar=True, clock=clock,
                    poll=0.0) as progress:
        clock.now += 1.0
        progress(lambda: (0.2, None))
        assert progress._bar is None                # not within SHOW_AFTER
        clock.now += P.SHOW_AFTER
        progress(lambda: (0.4, None))
        assert progress._bar is not None and progress._bar.n == 0.4
        assert str(progress._bar).endswith("40 %, 4 s, ~6 s left")   # with the estimate
    assert progress._bar is None
    assert lines == [lines[0]] and lines[0].startswith("inertia bounds: done in 4 s")
    assert "40 %, 4 s, ~6 s left" in capsys.readouterr().err   # the bar went to stderr


@pytest.mark.fast
def test_a_new_proof_is_announced_once_with_its_store_limit_and_workers(ps, tmp_path,
                                                                        monkeypatch):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(store, "SHIPPED", tmp_path / "none")
    lines = []
    first = store.proved_eps_N(ps, W_SMALL, workers=1, time_limit=60, log=lines.append)
    assert first.source == "computed"
    (line,) = [x for x in lines if x.startswith("ε_N: ")]
    for part in ("no stored proof", "branch and bound", "at most 1 min per worker",
                 "1 worker", "runs once", f"sealed, in {tmp_path / 'proofs'}",
                 "default scenario's proofs ship"):
        assert part in line, part
    again = []
    assert store.proved_eps_N(ps, W_SMALL, workers=1, log=again.append).source == "cache"
    assert again == []                            # a stored proof is not announced
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    assert "not stored (FLNN_SYM_CACHE_DIR=off)" in store.store_text("This proof")


@pytest.mark.fast
def test_the_suprema_over_every_arm_are_announced_and_report_progress(monkeypatch):
    from flnn_sym.certify import eta_bound
    from flnn_sym.certify.inertia import Extreme

    calls = []

    def fast(fn, lower, upper, *, rtol, max_boxes, progress=None):
        calls.append(progress)
        progress(lambda: (1.0, 0.5), final=True)
        return Extreme(certified=4.0, sampled=3.9, argmax=tuple(lower), boxes=1,
                       converged=True)
    monkeypatch.setattr(eta_bound, "certify_max", fast)
    sc = load_scenario()
    nominal = np.asarray(sc.robot_nominal.vector(), dtype=float)
    lines = []
    with P.reporting(lines.append):
        sups = eta_bound.arm_sups(nominal, sc.uncertainty.lower(), sc.uncertainty.upper(),
                                  rtol=1e-2, max_boxes=123)
        true_arm = np.asarray(sc.robot_true.vector(), dtype=float)
        eta_bound.arm_sups(nominal, true_arm, true_arm, rtol=1e-2, max_boxes=123)
    assert sups["A"] == (2.0, pytest.approx(3.9 ** 0.5), True) and len(calls) == 10
    assert len(lines) == 1 and lines[0].startswith("η: proving its suprema over (q2, arm) "
                                                   "from scratch for every arm of the "
                                                   "uncertainty box")
    assert "at most 123 boxes each" in lines[0]
