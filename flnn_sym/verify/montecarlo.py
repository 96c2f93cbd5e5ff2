"""Monte Carlo: the runs drawn from the scenario's ranges, and where they run (in-process, a
local process pool or a Dask cluster), with a progress bar."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from dataclasses import dataclass

import numpy as np

from ..design.controller import ControllerDesign
from ..scenario import Scenario
from ..simulation.closed_loop import ClosedLoop
from .chain import chain_function
from .registry import run_checks
from .runs import RunSpec, closed_loop, integrate, x_of
from .verdict import INCONCLUSIVE, NOT_CERTIFIABLE, PROVED, SAMPLED, VIOLATED, jsonable

__all__ = ["draw_runs", "MonteCarloContext", "MonteCarloSummary", "Runner", "simulate_task",
           "check_task", "SchedulerError", "SCHEDULER_TIMEOUT", "check_scheduler"]

SCHEDULER_TIMEOUT = 5.0
"""Seconds :func:`check_scheduler` waits for a Dask scheduler to answer."""


class SchedulerError(ValueError):
    """An address that names no reachable Dask scheduler (``str``: one line, the rule).

    Parameters
    ----------
    rule : str
        What is wrong with the address.

    Notes
    -----
    ``flnn-sym verify --scheduler`` prints it as an error about ``--scheduler`` and exits 2.
    """

    def __init__(self, rule: str) -> None:
        self.field = "--scheduler"
        self.rule = rule
        super().__init__(f"scheduler address {rule}")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    text = text if len(text) <= 120 else text[:117] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def check_scheduler(address: str, *, timeout: float = SCHEDULER_TIMEOUT,
                    in_process: bool = True) -> str:
    """Check that ``address`` names a Dask scheduler that answers, before any work is done.

    Parameters
    ----------
    address : str
        ``protocol://host:port`` (``tcp``, ``tls``, ``ws``, ``wss``, ``ucx``; ``inproc`` for
        a scheduler in this process) or ``host:port`` (tcp).
    timeout : float
        Seconds to wait for the scheduler's handshake.
    in_process : bool
        Whether an ``inproc://`` address may be given (False for the command line: a new
        process holds no scheduler).

    Returns
    -------
    str
        The address, as given.

    Raises
    ------
    SchedulerError
        For an empty or malformed address, an unknown protocol, a host that does not
        resolve, or no Dask handshake within ``timeout`` (nothing listens, or something that
        is not a Dask scheduler does).

    Notes
    -----
    The address is parsed by Dask's own :func:`distributed.comm.parse_address`; the probe is
    one :func:`distributed.comm.connect` (with the handshake Dask performs), in a thread of
    its own so that it also works where an event loop is already running (a notebook).
    """
    if not isinstance(address, str) or not address.strip():
        raise SchedulerError(f"must name a Dask scheduler, e.g. tcp://10.0.0.5:8786 (got "
                             f"{address!r}; leave --scheduler out to run locally)")
    if any(c.isspace() or not c.isprintable() for c in address) or len(address) > 1000:
        raise SchedulerError(f"must be one word of printable characters (got {address[:60]!r})")
    from distributed.comm import registry
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, location = parse_address(address, strict=False)
    if scheme not in registry.backends:
        raise SchedulerError(f"must use a protocol of Dask ({', '.join(registry.backends)}), "
                             f"not {scheme!r} (got {address!r})")
    if scheme == "inproc":
        if not in_process:
            raise SchedulerError(f"must be reachable from another process: inproc:// names a "
                                 f"scheduler inside one Python process (got {address!r})")
    else:
        try:
            host, port = parse_host_port(location)
        except (ValueError, TypeError):
            raise SchedulerError(f"must be host:port or protocol://host:port, e.g. "
                                 f"tcp://10.0.0.5:8786 (got {address!r})") from None
        if not host or not 0 < int(port) < 65536:
            raise SchedulerError(f"must name a host and a port in [1, 65535] (got "
                                 f"{address!r})")
        import socket

        try:
            socket.getaddrinfo(host, int(port), type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            raise SchedulerError(f"must name a host that resolves ({host!r}: "
                                 f"{_one_line(exc)})") from None
        if scheme in ("tcp", "tls", "ws", "wss"):   # a refused port fails at once, not at the
            try:                                    # end of Dask's retries
                socket.create_connection((host, int(port)), timeout=timeout).close()
            except OSError as exc:
                raise SchedulerError(f"must name a running Dask scheduler: cannot connect "
                                     f"to {host}:{port} ({_one_line(exc)})") from None
    try:
        _probe(address, timeout)
    except Exception as exc:   # any failure of the handshake: no scheduler answered
        raise SchedulerError(f"must name a running Dask scheduler: no Dask handshake with "
                             f"{address} within {timeout:g} s ({_one_line(exc)})") from None
    return address


def _probe(address: str, timeout: float) -> None:
    """One Dask connection and handshake to ``address``, closed again."""
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    async def handshake() -> None:
        comm = await connect(address, timeout=timeout,
                             **Security().get_connection_args("client"))
        await comm.close()

    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as thread:
        thread.submit(asyncio.run, asyncio.wait_for(handshake(), timeout)).result()


def draw_runs(scenario: Scenario, n: int, seed: int) -> list[RunSpec]:
    """Draw Monte Carlo runs from the scenario's ranges.

    Parameters
    ----------
    scenario : Scenario
        ``[verify]`` ranges and the uncertainty box.
    n : int
        Number of runs.
    seed : int
        Root seed.

    Returns
    -------
    list of RunSpec
        Run i uses ``numpy.random.default_rng(SeedSequence(seed).spawn(n)[i])``: e(0), ė(0),
        the varying arm parameters and d, each uniform in its range.

    Notes
    -----
    One child seed per run, so a run's draws do not depend on how the runs are scheduled.
    """
    cfg = scenario.verify
    lo, hi = scenario.uncertainty.lower(), scenario.uncertainty.upper()
    specs = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
        rng = np.random.default_rng(child)
        e0 = np.array([rng.uniform(iv.lo, iv.hi) for iv in cfg.initial_e])
        de0 = np.array([rng.uniform(iv.lo, iv.hi) for iv in cfg.initial_de])
        p = lo + (hi - lo) * rng.random(lo.size)
        d = np.array([rng.uniform(iv.lo, iv.hi) for iv in cfg.disturbance])
        specs.append(RunSpec(index=i, e0=e0, de0=de0, p=p, d=d))
    return specs


@dataclass(frozen=True)
class MonteCarloContext:
    """What a Monte Carlo worker needs (plain, picklable data).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str
        ``thm1`` or ``thm2``.
    design : ControllerDesign
        The controller's constants.
    flip_weight_sign : bool
        The fault ``weight_sign``.
    certificates : tuple
        The certificates to check (phase 2).
    statics : tuple of dict
        Their static checks.

    Notes
    -----
    Scattered once to every worker (Dask) or pickled per task (pool).
    """

    scenario: Scenario
    controller: str
    design: ControllerDesign
    flip_weight_sign: bool
    certificates: tuple = ()
    statics: tuple = ()

    @property
    def loop(self) -> ClosedLoop:
        """ClosedLoop : The closed loop of the runs."""
        return closed_loop(self.controller, self.scenario.flnn, self.scenario.trajectory,
                           flip_weight_sign=self.flip_weight_sign)


def simulate_task(spec: RunSpec, context: MonteCarloContext) -> tuple:
    """Monte Carlo phase 1: integrate one run, return its x(t) (joined into S).

    Parameters
    ----------
    spec : RunSpec
        The run.
    context : MonteCarloContext
        The closed loop and design.

    Returns
    -------
    tuple
        ``(index, t, x, failure)``.

    Notes
    -----
    Only x(t) is returned: it is joined into S before the certificate is built.
    """
    run = integrate(fn=context.loop, scenario=context.scenario, design=context.design,
                    spec=spec)
    x = x_of(context.scenario, run.t, run.s)
    return spec.index, run.t, x, run.failure


def check_task(spec: RunSpec, context: MonteCarloContext) -> dict:
    """Monte Carlo phase 2: integrate one run again (deterministic) and run every check.

    Parameters
    ----------
    spec : RunSpec
        The run.
    context : MonteCarloContext
        The closed loop, design, certificates and their static checks.

    Returns
    -------
    dict
        The JSON-ready record of the run (crosses the process boundary): ``spec, failure,
        certificates`` (label → ``checks`` (id → status, margins, t, detail) and the run's
        numbers).

    Notes
    -----
    Re-integrating is deterministic, so phase 2 needs no states from phase 1.
    """
    fn = context.loop
    run = integrate(fn=fn, scenario=context.scenario, design=context.design, spec=spec)
    sim = context.scenario.simulation
    out = {"spec": spec.as_dict(), "failure": run.failure, "certificates": {}}
    for certificate, static in zip(context.certificates, context.statics, strict=True):
        chain = chain_function(fn, certificate, context.design, rtol=sim.rtol, atol=sim.atol)
        checks, numbers = run_checks(certificate, run=run, chain=chain,
                                     scenario=context.scenario, static=static,
                                     neurons=fn.neurons, controller=context.controller,
                                     fn=fn, design=context.design)
        out["certificates"][certificate.label] = {
            "checks": {c.id: {"status": c.status,
                              "margin": c.worst.get("margin"),
                              "relative_margin": c.worst.get("relative_margin"),
                              "t": c.worst.get("t"), "detail": c.detail} for c in checks},
            **numbers.as_dict()}
    return jsonable(out)


@dataclass(frozen=True)
class MonteCarloSummary:
    """The checked Monte Carlo runs of one controller.

    Parameters
    ----------
    records : tuple of dict
        :func:`check_task` of each run, in run order.
    labels : tuple of str
        The certificates checked.

    Notes
    -----
    The records are JSON-ready dicts because they cross process boundaries.
    """

    records: tuple
    labels: tuple

    def statuses(self) -> list[str]:
        """Every verdict of every run and certificate.

        Returns
        -------
        list of str
            The statuses.

        Notes
        -----
        They enter the exit code of the report.
        """
        return [c["status"] for record in self.records for label in self.labels
                for c in record["certificates"][label]["checks"].values()]

    def as_dict(self) -> dict:
        """Return the summary as a JSON-ready dict.

        Returns
        -------
        dict
            ``runs, failed_runs`` and per certificate ``violations, inconclusive`` (id →
            count), ``checks`` (per-verdict counts, the worst relative margin and its run) and
            ``tightness_ratio`` (min, p05, median, p95, max).

        Notes
        -----
        The ``monte_carlo`` entry of ``verify.json``.
        """
        out = {"runs": len(self.records),
               "failed_runs": [r["spec"]["index"] for r in self.records if r["failure"]]}
        for label in self.labels:
            out[label] = self._certificate(label)
        return out

    def _certificate(self, label: str) -> dict:
        per_check: dict = {}
        ratios = []
        for r in self.records:
            cert = r["certificates"][label]
            if cert.get("tightness_ratio") is not None:
                ratios.append(cert["tightness_ratio"])
            for cid, c in cert["checks"].items():
                entry = per_check.setdefault(cid, {VIOLATED: 0, INCONCLUSIVE: 0,
                                                   NOT_CERTIFIABLE: 0, SAMPLED: 0, PROVED: 0,
                                                   "worst_relative_margin": None,
                                                   "worst_run": None, "worst_margin": None})
                entry[c["status"]] += 1
                rel = c["relative_margin"]
                if rel is not None and (entry["worst_relative_margin"] is None
                                        or rel < entry["worst_relative_margin"]):
                    entry["worst_relative_margin"] = rel
                    entry["worst_margin"] = c["margin"]
                    entry["worst_run"] = r["spec"]["index"]
        q = np.quantile(ratios, [0.0, 0.05, 0.5, 0.95, 1.0]).tolist() if ratios else []
        return {"violations": {cid: e["violated"] for cid, e in per_check.items()},
                "inconclusive": {cid: e["inconclusive"] for cid, e in per_check.items()},
                "not_certifiable": {cid: e[NOT_CERTIFIABLE] for cid, e in per_check.items()},
                "checks": per_check,
                "tightness_ratio": dict(zip(("min", "p05", "median", "p95", "max"), q,
                                            strict=True)) if q else {}}

    def summary_lines(self, controller: str) -> list[str]:
        """One line per certificate: runs, violations, median tightness ratio.

        Parameters
        ----------
        controller : str
            The controller's name, for the prefix.

        Returns
        -------
        list of str
            ``verify: <controller> [<label>] Monte Carlo: …``.

        Notes
        -----
        Read from :meth:`as_dict`, as ``verify.json`` has it.
        """
        mc = jsonable(self.as_dict())
        lines = []
        for label in self.labels:
            violated = {k: v for k, v in mc[label]["violations"].items() if v}
            lines.append(f"verify: {controller} [{label}] Monte Carlo: {mc['runs']} runs, "
                         f"violations {violated or 'none'}, tightness ratio median "
                         f"{mc[label]['tightness_ratio'].get('median', float('nan')):.3g}")
        return lines


class _RunCount:
    """The Monte Carlo's progress (:class:`flnn_sym.progress.Progress`): runs done of all."""

    def __init__(self, total: int, description: str) -> None:
        from ..progress import Progress

        self.total, self.done = max(total, 1), 0
        self.progress = Progress(f"Monte Carlo, {description}", measure=f"of {total} runs")

    def update(self) -> None:
        self.done += 1
        self.progress.update(self.done / self.total)

    def close(self) -> None:
        self.progress.close()


def _progress(total: int, description: str) -> _RunCount:
    return _RunCount(total, description)


def _index(value) -> int:
    return value[0] if isinstance(value, tuple) else value["spec"]["index"]


class Runner:
    """Where Monte Carlo runs go: in-process, a local process pool, or a Dask cluster.

    Parameters
    ----------
    workers : int
        Local worker processes (1: in-process).
    scheduler : str or None
        Address of a Dask scheduler (then the runs go there).

    Notes
    -----
    One pool (or client) serves every phase of a :func:`flnn_sym.verify.verify` call, so the
    workers pay their start-up (importing CasADi, building the closed loop) once. The pool
    uses the ``spawn`` start method: a script that calls ``verify`` with workers > 1 needs the
    usual ``if __name__ == "__main__":`` guard.
    """

    def __init__(self, *, workers: int, scheduler: str | None) -> None:
        if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
            raise SchedulerError(f"must name a Dask scheduler (got {scheduler!r}; None runs "
                                 f"locally)")
        self.workers, self.scheduler = workers, scheduler
        self.pool = self.client = None

    def __enter__(self) -> Runner:
        if self.scheduler is not None:
            from distributed import Client

            self.client = Client(self.scheduler, set_as_default=False, timeout="15s")
        elif self.workers > 1:
            self.pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"))
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)

    def map(self, task, specs: list[RunSpec], context: MonteCarloContext,
            description: str) -> list:
        """Run ``task(spec, context)`` for every spec.

        Parameters
        ----------
        task : callable
            :func:`simulate_task` or :func:`check_task`.
        specs : list of RunSpec
            The runs.
        context : MonteCarloContext
            Shared by every task.
        description : str
            The progress bar's label.

        Returns
        -------
        list
            The results, in the order of ``specs``.

        Notes
        -----
        Results are keyed by run index, so completion order does not matter.
        """
        results = {}
        bar = _progress(len(specs), description)
        try:
            if self.client is not None:
                from distributed import as_completed

                with self.client.as_current():
                    ctx = self.client.scatter(context, broadcast=True)
                    futures = self.client.map(task, specs, context=ctx, pure=False)
                    for future in as_completed(futures):
                        value = future.result()
                        results[_index(value)] = value
                        bar.update()
                completed = ()
            elif self.pool is not None:
                futures = [self.pool.submit(task, spec, context) for spec in specs]
                completed = (f.result() for f in concurrent.futures.as_completed(futures))
            else:
                completed = (task(spec, context) for spec in specs)
            for value in completed:
                results[_index(value)] = value
                bar.update()
        finally:
            bar.close()
        return [results[spec.index] for spec in specs]
