"""Progress of the long computations: a bar on a terminal, a plain line in logs, or nothing.

A branch and bound of ε_N runs for minutes, the interval branch and bounds of η's suprema
for about as long, and a user watching ``flnn-sym verify`` must see that it works and when it
will end. Every such computation reports through one :class:`Progress`:

- on a terminal (stderr is a TTY) a tqdm bar on stderr: the fraction done and an estimate
  of the time left;
- otherwise (CI, a log file, a pipe) a plain line through the caller's ``log`` at most every
  :data:`PLAIN_INTERVAL` seconds, with the percentage done, the time elapsed and the
  estimate;
- nothing when the caller's log is quiet (:func:`is_quiet`: ``None`` without a
  :func:`reporting` context, or :func:`quiet_log`), as in the tests and ``report --quiet``.

A bar shows once a computation has run :data:`SHOW_AFTER` seconds, the first plain line
after :data:`PLAIN_INTERVAL` seconds (a shorter computation adds nothing to a log), and a
computation that showed something ends with one line saying how long it took. The computation passes
its *measure* of progress, a fraction in [0, 1] that only grows (for a branch and bound the
share of the box's volume already resolved), and optionally the share of its budget spent
(its time limit or its box budget); the estimate is the smaller of the two extrapolations:
the fraction's recent rate (:data:`RATE_WINDOW`) and the budget's average rate. Reporting
only reads the computation's state: its results do not depend on whether anybody watches.

Functions deep in the package (the inertia bounds, η's suprema) take no log argument; they
report to the log set by :func:`reporting`, which ``verify`` and the commands set for the
duration of their work.
"""

from __future__ import annotations

import contextvars
import functools
import inspect
import math
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["Progress", "quiet_log", "is_quiet", "reporting", "reports_to_log", "current_log",
           "announce", "format_seconds", "SHOW_AFTER", "PLAIN_INTERVAL", "POLL",
           "RATE_WINDOW", "against_time_limit"]

SHOW_AFTER = 3.0
"""Seconds a computation runs before its bar shows."""

PLAIN_INTERVAL = 10.0
"""Seconds before the first plain progress line, and least seconds between two."""

POLL = 0.25
"""Least seconds between two evaluations of a computation's measure (it may cost a pass
over the branch and bound's queue)."""

RATE_WINDOW = 30.0
"""The estimate extrapolates the fraction's rate over the last max(RATE_WINDOW, half the
elapsed time) seconds: a branch and bound slows down as it goes, and the recent rate says
more about the rest than the average does."""


def quiet_log(line: str) -> None:
    """A log that discards every line, and silences progress reporting.

    Parameters
    ----------
    line : str
        Ignored.

    Returns
    -------
    None
        Nothing is written.

    Notes
    -----
    :func:`is_quiet` recognises it: a :class:`Progress` on it shows no bar either.
    """


def is_quiet(log) -> bool:
    """Whether progress sent to ``log`` must not show at all.

    Parameters
    ----------
    log : callable or None
        A log as the commands pass it (``print``, a report's stream, :func:`quiet_log`).

    Returns
    -------
    bool
        True for None and :func:`quiet_log`, and for a callable with a true ``quiet``
        attribute.

    Notes
    -----
    Any other callable counts as a live log: plain progress lines go to it, and the bar (on
    a terminal) to stderr.
    """
    return log is None or log is quiet_log or bool(getattr(log, "quiet", False))


_LOG: contextvars.ContextVar = contextvars.ContextVar("flnn_sym_progress_log", default=None)


@contextmanager
def reporting(log) -> Iterator[None]:
    """Send the progress of the computations run inside the block to ``log``.

    Parameters
    ----------
    log : callable or None
        The log (None or :func:`quiet_log`: silent).

    Yields
    ------
    None
        While the block runs, :func:`current_log` is ``log``.

    Notes
    -----
    Nested blocks restore the outer log when they end. A worker process does not inherit
    it: a computation split over processes reports through its parent.
    """
    token = _LOG.set(log)
    try:
        yield
    finally:
        _LOG.reset(token)


def reports_to_log(func):
    """Decorator: run ``func`` inside :func:`reporting` of its own ``log`` argument.

    Parameters
    ----------
    func : callable
        A function with a ``log`` parameter (``verify``, ``tune``, ``check_certificate``).

    Returns
    -------
    callable
        The same function (signature and docstring kept) whose long computations, however
        deep, report to the ``log`` it was called with.

    Notes
    -----
    A ``log`` of None leaves the enclosing :func:`reporting` in force.
    """
    signature = inspect.signature(func)
    default = signature.parameters["log"].default

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        log = signature.bind_partial(*args, **kwargs).arguments.get("log", default)
        if log is None or log is inspect.Parameter.empty:
            return func(*args, **kwargs)
        with reporting(log):
            return func(*args, **kwargs)
    return wrapper


def current_log():
    """The log set by the innermost :func:`reporting` block, or None.

    Returns
    -------
    callable or None
        Where a computation that was given no log reports.

    Notes
    -----
    None outside any block: a library call is silent unless its caller asks.
    """
    return _LOG.get()


def announce(line: str, log=None) -> None:
    """Say up front what a long computation is about to do (one line, unless quiet).

    Parameters
    ----------
    line : str
        The line.
    log : callable or None
        Where it goes; None uses :func:`current_log`.

    Returns
    -------
    None
        The line is written unless the log is quiet (:func:`is_quiet`).

    Notes
    -----
    Written whether or not a bar follows: the bar goes away when the computation ends, the
    line stays in the scrollback and the log.
    """
    log = current_log() if log is None else log
    if not is_quiet(log):
        _say(log, line)


def format_seconds(seconds: float) -> str:
    """A duration for people: ``45 s``, ``3 min 20 s``, ``10 min``, ``1 h 05 min``.

    Parameters
    ----------
    seconds : float
        The duration (negative counts as 0).

    Returns
    -------
    str
        Whole seconds below a minute, minutes and seconds below an hour, else hours and
        minutes (a zero second or minute part left out); ``?`` when not finite.

    Notes
    -----
    Rounded to the nearest second (minute above an hour).
    """
    if not math.isfinite(seconds):
        return "?"
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min" + (f" {s % 60:02d} s" if s % 60 else "")
    m = int(round(seconds / 60))
    return f"{m // 60} h" + (f" {m % 60:02d} min" if m % 60 else "")


class Progress:
    """The progress of one long computation, shown as a bar, as plain lines or not at all.

    Parameters
    ----------
    description : str
        What runs, e.g. ``ε_N branch and bound``; starts every line.
    log : callable or None
        Where plain lines and the closing line go; None uses :func:`current_log`. Quiet
        (:func:`is_quiet`): nothing shows.
    measure : str
        What the fraction counts, e.g. ``of S resolved`` (after the percentage).
    limit : float or None
        The computation's time limit in seconds, named in the lines; it caps the estimate
        until the computation reports a budget share (:meth:`estimate`).
    bar : bool or None
        Force the bar on or off; None: a bar exactly when stderr is a terminal.
    clock : callable
        Seconds (monotonic); a test passes its own.
    show_after, interval, poll : float
        :data:`SHOW_AFTER` (the bar), :data:`PLAIN_INTERVAL` (plain lines), :data:`POLL`.

    Notes
    -----
    Use as a context manager (the bar is removed even when the computation raises), call
    the object itself from the computation's loop (:meth:`__call__`, cheap: it evaluates
    the measure at most every ``poll`` seconds) and :meth:`close` with how it ended.
    """

    def __init__(self, description: str, *, log=None, measure: str = "done",
                 limit: float | None = None, bar: bool | None = None,
                 clock: Callable[[], float] = time.monotonic, show_after: float = SHOW_AFTER,
                 interval: float = PLAIN_INTERVAL, poll: float = POLL) -> None:
        self.description = description
        self.log = current_log() if log is None else log
        self.quiet = is_quiet(self.log)
        self.measure = measure
        self.limit = limit
        self.clock = clock
        self.show_after, self.interval, self.poll = show_after, interval, poll
        self.use_bar = (not self.quiet) and (_stderr_is_terminal() if bar is None else bar)
        self.start = clock()
        self.fraction = 0.0
        self.budget: float | None = None
        self._budget_first: tuple[float, float] | None = None
        self.note = ""
        self.shown = False
        self.closed = False
        self._bar = None
        self._next_poll = self.start
        self._next_line = self.start + interval
        self._samples: deque = deque([(self.start, 0.0)])

    # ------------------------------------------------------------------ reporting
    def __call__(self, measure: Callable[[], tuple[float, float | None]],
                 final: bool = False) -> None:
        """Report from the computation's loop: evaluate ``measure`` when a poll is due.

        Parameters
        ----------
        measure : callable
            Returns ``(fraction, budget)`` or ``(fraction, budget, note)``: the fraction
            done in [0, 1], the share of the budget spent in [0, 1] (or None) and a short
            text on the state (a branch and bound's bound and gap).
        final : bool
            The computation has ended: evaluate now, whether a poll is due or not.

        Returns
        -------
        None
            Updates the bar or writes a line when one is due.

        Notes
        -----
        Costs one clock reading when no poll is due; quiet, it costs nothing more.
        """
        if self.quiet:
            return
        now = self.clock()
        if now < self._next_poll and not final:
            return
        self._next_poll = now + self.poll
        self.update(*measure(), now=now)

    def update(self, fraction: float, budget: float | None = None, note: str | None = None,
               *, now: float | None = None) -> None:
        """Set the fraction done (and the budget spent) now.

        Parameters
        ----------
        fraction : float
            Fraction done, in [0, 1]; a value below an earlier one is kept at the earlier.
        budget : float or None
            Share of the budget (time limit, box budget) spent, in [0, 1].
        note : str or None
            The state in a few words, appended to the line (None keeps the last one).
        now : float or None
            The clock's reading (None: read it).

        Returns
        -------
        None
            The bar is redrawn, or a plain line written when :data:`PLAIN_INTERVAL` has
            passed since the last.

        Notes
        -----
        No bar shows during the first ``show_after`` seconds, no plain line during the first
        ``interval`` seconds.
        """
        if self.quiet or self.closed:
            return
        now = self.clock() if now is None else now
        self.fraction = max(self.fraction, min(max(float(fraction), 0.0), 1.0))
        if budget is not None:
            self.budget = min(max(float(budget), 0.0), 1.0)
            if self.budget > 0 and self._budget_first is None:
                self._budget_first = (now, self.budget)
        if note is not None:
            self.note = note
        self._samples.append((now, self.fraction))
        while len(self._samples) > 2 and self._samples[1][0] <= now - self._window(now):
            self._samples.popleft()
        if self.use_bar:
            if now - self.start >= self.show_after:
                self._draw(now)
        elif now >= self._next_line:
            self._next_line = now + self.interval
            self.shown = True
            _say(self.log, self.line(now))

    def _window(self, now: float) -> float:
        return max(RATE_WINDOW, 0.5 * (now - self.start))

    def estimate(self, now: float | None = None) -> float | None:
        """Seconds left: the smaller extrapolation of the fraction and of the budget.

        Parameters
        ----------
        now : float or None
            The clock's reading (None: read it).

        Returns
        -------
        float or None
            (1 − fraction)/rate with the fraction's rate over the last
            max(:data:`RATE_WINDOW`, elapsed/2) seconds, capped by (1 − b)/rate for the
            budget share b and its rate since it was first reported (before any budget is
            spent, by the time limit less the time elapsed); None while nothing has moved
            and there is no limit.

        Notes
        -----
        The cap is what the budget allows: a branch and bound stops at its time limit
        (or box budget) whatever its fraction. The budget share is the computation's own
        (a worker's clock starts after its set-up), so it is preferred to ``limit``.
        """
        now = self.clock() if now is None else now
        elapsed = now - self.start
        if self.fraction >= 1.0:
            return 0.0
        guesses = []
        t0, f0 = self._samples[0]
        if self.fraction > f0 and now > t0:
            guesses.append((1.0 - self.fraction) * (now - t0) / (self.fraction - f0))
        if self._budget_first is not None and self.budget > 0:
            t1, b1 = self._budget_first
            if self.budget > b1 and now > t1:     # the budget's own rate since it started
                guesses.append((1.0 - self.budget) * (now - t1) / (self.budget - b1))
            else:
                guesses.append(elapsed * (1.0 - self.budget) / self.budget)
        elif self.limit:
            guesses.append(max(self.limit - elapsed, 0.0))
        return min(guesses) if guesses else None

    def _left_text(self, now: float) -> str:
        left = self.estimate(now)
        return "estimating the time left" if left is None else \
            f"about {format_seconds(left)} left"

    def line(self, now: float | None = None) -> str:
        """The plain progress line.

        Parameters
        ----------
        now : float or None
            The clock's reading (None: read it).

        Returns
        -------
        str
            ``<description>: 42 % <measure>, 1 min 10 s elapsed, about 2 min 05 s left``
            (and the time limit when there is one, and the note).

        Notes
        -----
        The percentage is rounded down, so 100 % means done.
        """
        now = self.clock() if now is None else now
        limit = f" (time limit {format_seconds(self.limit)})" if self.limit else ""
        return (f"{self.description}: {_percent(self.fraction)} {self.measure}, "
                f"{format_seconds(now - self.start)} elapsed, {self._left_text(now)}{limit}"
                + (f"; {self.note}" if self.note else ""))

    def _draw(self, now: float) -> None:
        if self._bar is None:
            from tqdm import tqdm

            class Bar(tqdm):
                monitor_interval = 0     # no monitor thread (worker processes fork later)

            self._bar = Bar(total=1.0, desc=self.description, file=sys.stderr, leave=False,
                            dynamic_ncols=True, mininterval=0.0)
            self.shown = True
        self._bar.n = self.fraction
        # short, so that a terminal of 100 columns shows it whole (tqdm cuts what is longer)
        note = f"; {self.note}" if self.note else ""
        left = self.estimate(now)
        text = (f"{_percent(self.fraction)}, {format_seconds(now - self.start)}, "
                + ("estimating" if left is None else f"~{format_seconds(left)} left") + note)
        self._bar.bar_format = "{desc}: {bar:20} " + text.replace("{", "{{").replace("}", "}}")
        self._bar.refresh()

    # ------------------------------------------------------------------ parts and end
    def part(self, index: int, count: int) -> Callable:
        """A reporter for the ``index``-th of ``count`` equal parts of the computation.

        Parameters
        ----------
        index : int
            Which part (0-based).
        count : int
            How many parts.

        Returns
        -------
        callable
            Takes a measure as :meth:`__call__` does, for the part alone; reports
            (index + fraction)/count.

        Notes
        -----
        For a computation made of several branch and bounds in a row (the inertia bounds,
        η's suprema): one bar for all of them.
        """
        def report(measure, final: bool = False):
            def whole():
                fraction, budget, *note = measure()
                return ((index + fraction) / count,
                        None if budget is None else (index + budget) / count, *note)
            self(whole, final=final)
        return report

    def close(self, outcome: str = "") -> None:
        """End the computation: remove the bar and, when anything showed, write one line.

        Parameters
        ----------
        outcome : str
            How it ended, appended to the closing line (e.g. ``converged``).

        Returns
        -------
        None
            The closing line goes to the log: ``<description>: done in 3 min 10 s, ...``.

        Notes
        -----
        A computation that showed nothing closes silently. Closing twice does nothing.
        """
        if self.closed:
            return
        self.closed = True
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self.shown and not self.quiet:
            elapsed = format_seconds(self.clock() - self.start)
            _say(self.log, f"{self.description}: done in {elapsed}, "
                           f"{_percent(self.fraction)} {self.measure}"
                 + (f"; {outcome}" if outcome else ""))

    def __enter__(self) -> Progress:
        """Start reporting.

        Returns
        -------
        Progress
            This object.

        Notes
        -----
        Nothing shows before ``show_after`` (bar) or ``interval`` (plain) seconds.
        """
        return self

    def __exit__(self, kind, value, traceback) -> None:
        """Remove the bar; write the closing line only when the computation did not raise.

        Parameters
        ----------
        kind, value, traceback : object
            The exception, if any.

        Returns
        -------
        None
            Exceptions propagate.

        Notes
        -----
        A :meth:`close` called earlier, with an outcome, wins.
        """
        if kind is not None:
            self.shown = False
        self.close()


def _say(log, line: str) -> None:
    """Write a line to the log and flush stdout, so that a log file or a CI log shows it at
    once (``print`` to a pipe is block-buffered)."""
    log(line)
    try:
        sys.stdout.flush()
    except (AttributeError, OSError, ValueError):
        pass


def _percent(fraction: float) -> str:
    """The fraction as a percentage rounded down (to 0.1 below 10 %; 100 % only when done)."""
    if fraction >= 1.0:
        return "100 %"
    percent = 100.0 * fraction
    if percent < 10.0:
        return f"{math.floor(10.0 * percent + 1e-9) / 10.0:.1f} %"
    return f"{min(math.floor(percent + 1e-9), 99):d} %"


def _stderr_is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


@contextmanager
def against_time_limit(progress: Progress, limit: float, note: str = "") -> Iterator[None]:
    """Report a computation that says nothing of itself by the share of its time limit spent.

    Parameters
    ----------
    progress : Progress
        The bar or plain lines to update.
    limit : float
        The computation's time limit [s]: it ends by then, so the time left is at most
        ``limit`` minus the time elapsed.
    note : str
        Appended to each line.

    Yields
    ------
    None
        While the body runs, a daemon thread updates ``progress`` every poll with the share
        of the time limit spent (the fraction done stays unknown, 0).

    Notes
    -----
    For the branch and bound of ε_N, whose search runs in worker processes: the estimate is
    then an upper bound (the search stops earlier when it reaches its gap).
    """
    import threading

    stop = threading.Event()
    start = time.perf_counter()

    def tick() -> None:
        while not stop.wait(progress.poll):
            spent = (time.perf_counter() - start) / limit if limit > 0 else 0.0
            progress.update(0.0, min(spent, 1.0), note or None)

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
