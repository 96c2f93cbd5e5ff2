"""Closed-loop simulation of the true arm under each controller: Section 4 of the paper.

:func:`simulate` integrates the closed-loop right-hand side of
:func:`flnn_sym.design.controller.controller_functions` on the scenario's sampling grid, by default
with :mod:`flnn_sym.simulation.csim` (CasADi's C of the loop over the package's own variable-order
BDF,
one C call per run, outputs and divergence test included) and, where no C compiler works
or with ``backend="cvodes"``, with CasADi's CVODES (BDF, Newton with the exact AD Jacobian,
dense output). A compiled run that gives up (too many steps, a step or Newton failure, a
non-finite state) is integrated again with CVODES, and the reason is recorded
(``integrator["fallback"]``, ``summary.json``, ``comparison.md``): no run fails on the
compiled integrator that CVODES can integrate. A divergent run (non-finite state, or ‖x‖
above the scenario's ``x_max``) stops with a message naming the controller, the time and the
state: the compiled run stops at the first bad sample; on CVODES the whole horizon is one
call and a failed run is re-integrated sample by sample to find the last good one. The run
settings obey the scenario's rules (:func:`flnn_sym.scenario.check_simulation`): a run ends
exactly at t_final, at tolerances that give a meaningful result. :func:`simulate_batch`
runs many initial errors, arms and disturbance amplitudes at once (the compiled runs on threads, or
CasADi ``map`` of the integrator). The CVODES integrator is the one of
:func:`flnn_sym.simulation.closed_loop.closed_loop_integrator`, shared with :mod:`flnn_sym.verify`,
which keeps CVODES as its reference.

:func:`write_simulation` writes ``<controller>/trajectory.csv`` and ``summary.json``;
:func:`write_comparison` writes the figures (the paper's Fig. 2 and Fig. 3, and all
controllers overlaid) and ``comparison.md``.
"""

from __future__ import annotations

import dataclasses
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from ..caches import cached, readonly
from ..design.controller import (
    CONTROLLERS,
    ControllerDesign,
    controller_design,
    controller_functions,
    initial_state,
)
from ..model.base import RobotModel
from ..model.sources import robot_model
from ..scenario import (
    Scenario,
    ScenarioError,
    SimulationConfig,
    check_simulation,
)
from .closed_loop import ClosedLoop, closed_loop_integrator
from .csim import METHOD, CompiledLoop, CompiledRun, CompilerUnavailable, Status, compiled_loop

__all__ = [
    "BACKENDS",
    "SimulationError",
    "SimulationResult",
    "simulate",
    "simulate_batch",
    "ridge_ideal_weights",
    "CONTROLLERS",
]

Backend = Literal["auto", "compiled", "cvodes"]
BACKENDS = ("auto", "compiled", "cvodes")
"""Integrators of :func:`simulate` and :func:`simulate_batch`: ``compiled`` is
:mod:`flnn_sym.simulation.csim` (the loop's C over the package's BDF), ``cvodes`` CasADi's CVODES,
and
``auto`` the compiled one when a C compiler works, else CVODES (the reason recorded as
``integrator["fallback"]``); with ``auto`` a compiled run that gives up is integrated again
with CVODES (recorded the same way)."""


class SimulationError(RuntimeError):
    """A run diverged or the integrator failed. The message names controller, time, state.

    Parameters
    ----------
    controller : str
        The controller.
    t : float
        Time of the last good sample (or of the bad one). [s]
    state : ndarray
        x = [e; ė] there.
    reason : str
        What happened.
    note : str
        Anything else, appended after the state (e.g. that the compiled integrator had given
        up first).

    Notes
    -----
    Raised by :func:`simulate`; the command line prints it and goes on with the
    other controllers.
    """

    def __init__(self, controller: str, t: float, state: np.ndarray, reason: str,
                 note: str = "") -> None:
        self.controller, self.t, self.state, self.reason = controller, t, state, reason
        self.note = note
        values = ", ".join(f"{v:.4g}" for v in np.asarray(state, dtype=float).ravel())
        super().__init__(f"controller '{controller}' {reason} at t = {t:.4f} s "
                         f"(x = [e; de] = [{values}])" + (f"; {note}" if note else ""))


@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop run, sampled on the output grid.

    Parameters
    ----------
    controller : str
        Which controller.
    t : (T,) ndarray
        Sample times. [s]
    s : (n, T) ndarray
        Augmented states (q, q̇, vec Ŵ, Δ̂).
    outputs : dict of str to ndarray
        ``e, de, tau, u_c, f_hat, f, tau_d`` (2, T) and ``phi`` (N, T).
    design : ControllerDesign
        The constants used.
    p : (9,) ndarray
        The true arm.
    d : (2,) ndarray
        Disturbance amplitudes.
    integrator : dict
        ``name`` (``csim`` or ``cvodes``), ``method``, ``rtol``, ``atol``, the counters
        (``steps``, ``rhs_calls``, ``jacobians``, ``lu_factorizations``,
        ``error_test_failures``, ``newton_failures``, ``newton_iterations``); when
        ``backend="auto"`` fell back to CVODES, ``fallback`` (why: no compiler, or where and
        why the compiled run gave up); when the disk cache of the compiled libraries could
        not be used or held an unloadable library, ``cache`` (what was done instead).
    wall_s : float
        Wall time of the integration. [s]
    extras : dict
        Anything else worth recording (e.g. the ideal weights used for V).

    Notes
    -----
    Produced by :func:`simulate`; :func:`summarize` and :func:`write_simulation` turn it
    into ``summary.json`` and ``trajectory.csv``.
    """

    controller: str
    t: np.ndarray
    s: np.ndarray
    outputs: dict
    design: ControllerDesign
    p: np.ndarray
    d: np.ndarray
    integrator: dict
    wall_s: float
    extras: dict = field(default_factory=dict)

    @property
    def x(self) -> np.ndarray:
        """(4, T) ndarray : x = [e; ė]."""
        return np.vstack([self.outputs["e"], self.outputs["de"]])


def _integrator(controller: str, flnn, trajectory, dt: float, samples: int, rtol: float,
                atol: float, k: tuple[float, ...], pd: tuple[float, ...] = (),
                error_on_fail: bool = True, robot=None) -> ca.Function:
    """CVODES over ``samples`` output steps of ``dt`` from a start time t0.

    The one builder, :func:`flnn_sym.simulation.closed_loop.closed_loop_integrator` (cached there):
    with
    ``pd`` = (p, d) the arm and disturbance are built in and the only parameter is t0;
    without, the parameter vector is [t0, p, d]. ``robot``: the arm (None: the paper's).
    """
    return closed_loop_integrator(ClosedLoop(controller, flnn, trajectory, robot=robot), dt=dt,
                                  samples=samples, rtol=rtol, atol=atol, k=k, pd=pd,
                                  error_on_fail=error_on_fail)


@cached(maxsize=64)
def _mapped_outputs(fn_outputs: ca.Function, n: int, constants: tuple[float, ...]) -> ca.Function:
    """``fn_outputs`` mapped over n samples, with (p, d, k) built in (folded)."""
    t = ca.SX.sym("t", 1, n)
    s = ca.SX.sym("s", fn_outputs.size1_in(1), n)
    values = ca.DM(list(constants))
    n_p, n_d = fn_outputs.size1_in(2), fn_outputs.size1_in(3)
    outs = fn_outputs.map(n)(t, s, values[0:n_p], values[n_p:n_p + n_d], values[n_p + n_d:])
    return ca.Function(f"{fn_outputs.name()}_map", [t, s], outs, ["t", "s"],
                       fn_outputs.name_out())


def _key(values: np.ndarray) -> tuple[float, ...]:
    """Numbers as a hashable cache key (exact: the floats themselves)."""
    return tuple(float(v) for v in np.asarray(values, dtype=float).ravel())


def _evaluate_outputs(fn, t, s, p, d, k) -> dict:
    constants = _key(np.concatenate([p, d, k]))
    mapped = _mapped_outputs(fn.outputs, len(t), constants)
    values = mapped(t.reshape(1, -1), s)
    names = fn.outputs.name_out()
    return {n: np.array(v) for n, v in zip(names, values, strict=True)}


def _raise_divergence(controller, fn, scenario, grid, s, outputs, bad, failed, rtol, atol,
                      p, d, k) -> None:
    """Locate the first bad sample of a failed run and raise :class:`SimulationError`.

    When the one-call run gave states, the first sample past ``x_max`` is reported. When
    CVODES failed (or a state is non-finite), the run is re-integrated one output sample at a
    time from the start, so that the last good time and state are known exactly.
    """
    sim = scenario.simulation
    if not failed:
        j = int(np.argmax(bad))
        if np.all(np.isfinite(s[:, j])):
            x_bad = np.concatenate([outputs["e"][:, j], outputs["de"][:, j]])
            raise SimulationError(controller, float(grid[j]), x_bad,
                                  f"diverged: ||x|| exceeded x_max = {sim.x_max:g}")
    integ = _integrator(controller, scenario.flnn, scenario.trajectory, sim.dt, 1, rtol, atol,
                        _key(k), _key(np.concatenate([p, d])), robot=_robot(scenario))
    current = s[:, 0]
    for i in range(len(grid) - 1):
        try:
            nxt = np.array(integ(x0=current, p=grid[i])["xf"]).ravel()
            reason = "diverged: the state became non-finite"
        except RuntimeError:
            nxt, reason = np.full(current.size, np.nan), "failed to integrate (CVODES gave up)"
        if np.all(np.isfinite(nxt)):
            out = _evaluate_outputs(fn, grid[i + 1:i + 2], nxt.reshape(-1, 1), p, d, k)
            x_next = np.concatenate([out["e"][:, 0], out["de"][:, 0]])
            if np.linalg.norm(x_next) <= sim.x_max:
                current = nxt
                continue
            raise SimulationError(controller, float(grid[i + 1]), x_next,
                                  f"diverged: ||x|| exceeded x_max = {sim.x_max:g}")
        last = _evaluate_outputs(fn, grid[i:i + 1], current.reshape(-1, 1), p, d, k)
        x_last = np.concatenate([last["e"][:, 0], last["de"][:, 0]])
        raise SimulationError(controller, float(grid[i]), x_last,
                              f"{reason} after the last good sample")
    raise SimulationError(controller, float(grid[-1]), s[:4, -1],
                          "failed to integrate the full horizon in one call (CVODES gave up), "
                          "though every sample integrates one at a time")


_CVODES_COUNTERS = {"steps": "nsteps", "rhs_calls": "nfevals", "jacobians": "n_call_jacF",
                    "lu_factorizations": "nlinsetups", "error_test_failures": "netfails",
                    "newton_failures": "nncfails", "newton_iterations": "nniters"}
"""The counters of ``SimulationResult.integrator`` and CVODES's names of them."""

_GAVE_UP = {Status.TOO_MANY_STEPS: "too many steps", Status.STEP_TOO_SMALL: "step size too small",
            Status.NEWTON_FAILURE: "Newton iteration failed",
            Status.MODEL_ERROR: "the generated functions failed"}


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")


def _compiled_loop(controller: str, scenario: Scenario,
                   backend: Backend) -> tuple[CompiledLoop | None, str | None]:
    """The compiled loop the backend asks for (None: CVODES) and why ``auto`` fell back."""
    _check_backend(backend)
    if backend == "cvodes":
        return None, None
    try:
        return compiled_loop(ClosedLoop(controller, scenario.flnn, scenario.trajectory,
                                        robot=_robot(scenario))), None
    except CompilerUnavailable as exc:
        if backend == "compiled":
            raise
        return None, f"compiled backend unavailable ({exc.reason.splitlines()[0]}): CVODES"


def _gave_up(grid: np.ndarray, run: CompiledRun) -> str:
    """Where and why a compiled run gave up, for ``integrator["fallback"]`` and messages."""
    last = max(run.samples - 1, 0)
    why = ("the state became non-finite" if run.status == Status.NON_FINITE else
           _GAVE_UP.get(run.status, run.status.name))
    return (f"the compiled BDF gave up after the sample at t = {float(grid[last]):.4f} s "
            f"({why}; {run.counters['steps']} steps)")


def _falls_back(run: CompiledRun) -> bool:
    """Whether a compiled run that did not finish is integrated again with CVODES: every
    failure of the integrator (not a run past x_max, nor rejected inputs)."""
    return run.status not in (Status.OK, Status.STOPPED, Status.BAD_INPUT) and run.samples > 0


def _raise_compiled_failure(controller: str, grid: np.ndarray, run: CompiledRun,
                            compiled: CompiledLoop, x_max: float) -> None:
    """Raise :class:`SimulationError` for a compiled run that stopped before the end: the
    sample past ``x_max``, or the last good sample before the integrator failed."""
    if run.status == Status.BAD_INPUT or run.samples == 0:
        raise ValueError(f"controller '{controller}': the compiled integrator rejected its "
                         "inputs (tolerances, grid or initial state)")
    last = run.samples - 1
    outputs = compiled.split_outputs(run.outputs)
    x = np.concatenate([outputs["e"][:, last], outputs["de"][:, last]])
    if run.status == Status.STOPPED:
        raise SimulationError(controller, float(grid[last]), x,
                              f"diverged: ||x|| exceeded x_max = {x_max:g}")
    reason = ("diverged: the state became non-finite" if run.status == Status.NON_FINITE else
              "failed to integrate (the compiled BDF gave up: "
              f"{_GAVE_UP.get(run.status, run.status.name)})")
    raise SimulationError(controller, float(grid[last]), x, f"{reason} after the last good sample")


def _simulate_cvodes(controller, fn, scenario, grid, s0, p, d, k, rtol, atol):
    """The CVODES path of :func:`simulate`: states, outputs and the counters."""
    sim = scenario.simulation
    n_steps = grid.size - 1
    integ = _integrator(controller, scenario.flnn, scenario.trajectory, sim.dt, n_steps, rtol,
                        atol, _key(k), _key(np.concatenate([p, d])), robot=_robot(scenario))
    try:
        xf = np.array(integ(x0=s0, p=0.0)["xf"])
        failed = False
    except RuntimeError:
        xf, failed = np.full((s0.size, n_steps), np.nan), True
    s = np.hstack([s0.reshape(-1, 1), xf])
    outputs = _evaluate_outputs(fn, grid, np.nan_to_num(s), p, d, k)
    finite = np.all(np.isfinite(s), axis=0)
    x_norm = np.linalg.norm(np.vstack([outputs["e"], outputs["de"]]), axis=0)
    bad = ~finite | ~(x_norm <= sim.x_max)
    if failed or bad.any():
        _raise_divergence(controller, fn, scenario, grid, s, outputs, bad, failed, rtol, atol,
                          p, d, k)
    stats = integ.stats()
    return s, outputs, {name: int(stats[key]) for name, key in _CVODES_COUNTERS.items()}


def _robot(scenario: Scenario) -> RobotModel | None:
    """The arm of the closed loop: None for the paper's (the loops' default), else its model."""
    return None if scenario.is_paper_arm else robot_model(scenario)


@cached(maxsize=32)
def _default_design(scenario: Scenario) -> tuple[ControllerDesign, np.ndarray]:
    """The scenario's design and its packed constants (read-only), for runs given none."""
    design = controller_design(scenario)
    return design, readonly(design.constants())


@cached(maxsize=64)
def _default_initial_state(scenario: Scenario, controller: str) -> np.ndarray:
    """The scenario's s(0) for ``controller`` (read-only)."""
    return readonly(initial_state(scenario, controller))


@cached(maxsize=32)
def _grid(n_steps: int, dt: float, end: float | None = None) -> np.ndarray:
    """The output grid 0, dt, …, n_steps·dt (read-only), shared by every run on it; with
    ``end`` (= n_steps·dt up to rounding: t_final) the last sample is ``end`` itself."""
    return readonly(np.linspace(0.0, n_steps * dt if end is None else end, n_steps + 1))


def _settings(sim: SimulationConfig, *, grid: bool = True,
              **overrides: float | None) -> SimulationConfig:
    """The run's settings: the scenario's with the given overrides (None: not given), checked
    by the scenario's rules (``grid``: the horizon and grid too); an override that breaks one
    raises ValueError naming it."""
    given = {}
    for name, value in overrides.items():
        if value is None:
            continue
        try:
            given[name] = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number (got {value!r})") from None
    settings = dataclasses.replace(sim, **given)
    try:
        check_simulation(settings, names={name: name for name in given}, grid=grid)
    except ScenarioError as exc:
        if exc.field in given:
            raise ValueError(f"{exc.field} {exc.rule}") from None
        raise
    return settings


def simulate(
    *, scenario: Scenario, controller: str, design: ControllerDesign | None = None,
    p: np.ndarray | None = None, d: np.ndarray | None = None, e0: np.ndarray | None = None,
    de0: np.ndarray | None = None, rtol: float | None = None, atol: float | None = None,
    t_final: float | None = None, backend: Backend = "auto",
) -> SimulationResult:
    """Simulate the true arm under ``controller``.

    Parameters
    ----------
    scenario : Scenario
        Trajectory, disturbance, initial error, horizon and tolerances.
    controller : str
        One of :data:`flnn_sym.design.controller.CONTROLLERS`.
    design : ControllerDesign or None
        Design constants; default :func:`flnn_sym.design.controller.controller_design`.
    p : (9,) ndarray or None
        True arm; default the scenario's.
    d : (2,) ndarray or None
        Disturbance amplitudes; default ones (the scenario's τ_d).
    e0, de0 : (2,) ndarray or None
        Initial error; default the scenario's.
    rtol, atol : float or None
        Integrator tolerances; default the scenario's.
    t_final : float or None
        Horizon, a whole number of the scenario's dt; default the scenario's.
    backend : {"auto", "compiled", "cvodes"}
        The integrator (:data:`BACKENDS`); ``auto`` is the compiled one when a C compiler
        works, else CVODES, and CVODES again for a compiled run that gives up.

    Returns
    -------
    SimulationResult
        States and outputs on the grid 0, dt, …, t_final; ``integrator`` names the
        integrator and holds its counters (steps, right-hand-side calls, Jacobians, LU
        factorisations, error-test and Newton failures, Newton iterations) and, when
        ``auto`` fell back to CVODES, the reason (``fallback``); ``cache`` when the disk cache
        of the compiled libraries could not be used as it is.

    Raises
    ------
    SimulationError
        When the state becomes non-finite, ‖x‖ exceeds ``simulation.x_max``, or the
        integrator fails (with ``auto``: CVODES too, after the compiled one gave up).
    ValueError
        When ``rtol``, ``atol`` or ``t_final`` breaks the scenario's rules
        (:func:`flnn_sym.scenario.check_simulation`: the message names the argument and the
        rule), e.g. a t_final that is not a whole number of samples (a run ends exactly at
        t_final) or tolerances that cannot give a meaningful result.
    flnn_sym.simulation.csim.CompilerUnavailable
        With ``backend="compiled"`` and no working C compiler.

    Notes
    -----
    Both integrators are BDF because the robustifying term makes the loop stiff: near
    x = 0 its gain is about c₀‖Ŵᵀφ‖²/(mν). The compiled one (:mod:`flnn_sym.simulation.csim`) agrees
    with CVODES to the tolerance stated there.
    """
    _check_backend(backend)
    sim = scenario.simulation
    settings = _settings(sim, rtol=rtol, atol=atol, t_final=t_final)
    rtol, atol = settings.rtol, settings.atol
    design, k = _default_design(scenario) if design is None else (design, design.constants())
    p = scenario.true_params() if p is None else np.asarray(p, dtype=float)
    d = np.ones(scenario.joints) if d is None else np.asarray(d, dtype=float)
    grid = _grid(int(round(settings.t_final / sim.dt)), sim.dt, settings.t_final)
    s0 = _default_initial_state(scenario, controller) if e0 is None and de0 is None else \
        initial_state(scenario, controller, e0=e0, de0=de0)
    start = time.perf_counter()
    compiled, fallback = _compiled_loop(controller, scenario, backend)
    notes = {} if compiled is None or compiled.cache_note is None else \
        {"cache": compiled.cache_note}
    gave_up = None
    if compiled is not None:
        run = compiled.run(grid=grid, s0=s0, p=p, d=d, k=k, rtol=rtol, atol=atol,
                           x_max=sim.x_max)
        if run.status != Status.OK and not (backend == "auto" and _falls_back(run)):
            _raise_compiled_failure(controller, grid, run, compiled, sim.x_max)
        if run.status == Status.OK:
            s, outputs = run.states, compiled.split_outputs(run.outputs)
            counters = {name: run.counters[name] for name in _CVODES_COUNTERS}
            integrator = {"name": "csim", "method": METHOD}
        else:
            gave_up = _gave_up(grid, run)
            fallback, compiled = f"{gave_up}: CVODES", None
    if compiled is None:
        fn = controller_functions(controller, scenario.flnn, scenario.trajectory,
                              _robot(scenario))
        try:
            s, outputs, counters = _simulate_cvodes(controller, fn, scenario, grid, s0, p, d,
                                                    k, rtol, atol)
        except SimulationError as exc:
            if gave_up is None:
                raise
            raise SimulationError(exc.controller, exc.t, exc.state, exc.reason,
                                  f"{gave_up} first") from exc
        integrator = {"name": "cvodes", "method": "BDF"}
    integrator.update(rtol=rtol, atol=atol, **counters)
    if fallback is not None:
        integrator["fallback"] = fallback
    integrator.update(notes)
    wall = time.perf_counter() - start
    return SimulationResult(controller=controller, t=grid, s=s, outputs=outputs, design=design,
                            p=p, d=d, integrator=integrator, wall_s=wall)


def _batch_compiled(compiled: CompiledLoop, grid: np.ndarray, x0: np.ndarray, p: np.ndarray,
                    d: np.ndarray, k: np.ndarray, rtol: float, atol: float,
                    threads: int) -> tuple[np.ndarray, list[int], list[CompiledRun]]:
    """The compiled runs of a batch on ``threads`` threads (ctypes releases the GIL); also
    the runs that gave up (:func:`_falls_back`) and their results."""
    runs = x0.shape[1]
    out = np.empty((runs, x0.shape[0], grid.size))
    results: list[CompiledRun | None] = [None] * runs

    def one(r: int) -> None:
        results[r] = compiled.run(grid=grid, s0=x0[:, r], p=p[:, r], d=d[:, r], k=k,
                                  rtol=rtol, atol=atol, outputs=False)
        out[r] = results[r].states

    if threads <= 1 or runs <= 1:
        for r in range(runs):
            one(r)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(one, range(runs)))
    failed = [r for r in range(runs) if _falls_back(results[r])]
    return out, failed, [results[r] for r in failed]


def simulate_batch(
    *, scenario: Scenario, controller: str, p: np.ndarray, d: np.ndarray, e0: np.ndarray,
    de0: np.ndarray, design: ControllerDesign | None = None, threads: int = 2,
    backend: Backend = "auto", fallbacks: list | None = None,
) -> np.ndarray:
    """Simulate many runs at once, on ``threads`` threads.

    Parameters
    ----------
    scenario : Scenario
        Trajectory, horizon, tolerances.
    controller : str
        One of :data:`flnn_sym.design.controller.CONTROLLERS`.
    p : (9, R) ndarray
        True arm per run.
    d : (2, R) ndarray
        Disturbance amplitudes per run.
    e0, de0 : (2, R) ndarray
        Initial errors per run.
    design : ControllerDesign or None
        Design constants; default the scenario's.
    threads : int
        Worker threads.
    backend : {"auto", "compiled", "cvodes"}
        As for :func:`simulate`.
    fallbacks : list or None
        When given, receives ``(run, reason)`` for each compiled run that gave up and was
        integrated again with CVODES (``auto`` only).

    Returns
    -------
    (R, n, T) ndarray
        States on the output grid (T = t_final/dt + 1), one block per run; a run that failed
        has NaN from the failure on.

    Raises
    ------
    flnn_sym.scenario.ScenarioError
        When the scenario's tolerances break its rules (a scenario built with
        ``dataclasses.replace`` is not checked otherwise).
    RuntimeError
        When the CVODES batch (``backend="cvodes"``, or no compiler) gives up on a run.

    Notes
    -----
    The arm, disturbance and design are run-time inputs of one compiled library (or of
    one CVODES integrator, mapped with CasADi threads), so a batch builds nothing per run;
    there is no divergence check inside (the caller checks the states). With ``auto``, a
    compiled run that gives up is integrated again with CVODES; where CVODES gives up too,
    the compiled run's states (NaN from its failure on) are kept. The grid has
    round(t_final/dt) steps of dt, as the sampled loop of :mod:`flnn_sym.tune.evaluation` counts its
    steps (which may take a dt that does not divide t_final).
    """
    _check_backend(backend)
    sim = _settings(scenario.simulation, grid=False)
    design = _default_design(scenario)[0] if design is None else design
    n_steps = int(round(sim.t_final / sim.dt))
    runs = p.shape[1]
    p, d = np.asarray(p, dtype=float), np.asarray(d, dtype=float)
    x0 = np.column_stack([initial_state(scenario, controller, e0=e0[:, r], de0=de0[:, r])
                          for r in range(runs)])
    fn = controller_functions(controller, scenario.flnn, scenario.trajectory,
                              _robot(scenario))
    compiled, _ = _compiled_loop(controller, scenario, backend)
    if compiled is not None:
        grid = _grid(n_steps, sim.dt)
        out, failed, results = _batch_compiled(compiled, grid, x0, p, d, design.constants(),
                                               sim.rtol, sim.atol, threads)
        if failed and backend == "auto":
            integ = _integrator(controller, scenario.flnn, scenario.trajectory, sim.dt,
                                n_steps, sim.rtol, sim.atol, _key(design.constants()), (),
                                False, robot=_robot(scenario))
            for r, result in zip(failed, results, strict=True):
                try:
                    xf = np.array(integ(x0=x0[:, r], p=np.concatenate([[0.0], p[:, r],
                                                                        d[:, r]]))["xf"])
                except RuntimeError:
                    continue
                out[r] = np.hstack([x0[:, r:r + 1], xf])
                if fallbacks is not None:
                    fallbacks.append((r, f"{_gave_up(grid, result)}: CVODES"))
        return out
    integ = _integrator(controller, scenario.flnn, scenario.trajectory, sim.dt, n_steps,
                        sim.rtol, sim.atol, _key(design.constants()), (), False,
                        robot=_robot(scenario))
    mapped = integ.map(runs, "thread", threads)
    res = mapped(x0=x0, p=np.vstack([np.zeros((1, runs)), p, d]))
    xf = np.array(res["xf"]).reshape(fn.state_size, runs, n_steps).transpose(1, 0, 2)
    return np.concatenate([x0.T[:, :, None], xf], axis=2)


def ridge_ideal_weights(phi: np.ndarray, f: np.ndarray, kappa: float) -> np.ndarray:
    """A stand-in for the unknown ideal weights W: ridge least squares of f on φ.

    Parameters
    ----------
    phi : (N, T) ndarray
        Hidden-layer outputs along a trajectory.
    f : (2, T) ndarray
        The model error f(x) of (5) along it.
    kappa : float
        Ridge weight (κ of (12), scaled by T).

    Returns
    -------
    (N, 2) ndarray
        argmin_W Σ_k ‖f_k − Wᵀφ_k‖² + κ T ‖W‖_F².

    Notes
    -----
    Used only to plot V(t) of (13) in ``trajectory.csv``; the verification (``flnn-sym
    verify``) computes the certificate's own W that minimises δ of (18).
    """
    T = phi.shape[1]
    G = phi @ phi.T + kappa * T * np.eye(phi.shape[0])
    return np.linalg.solve(G, phi @ f.T)


