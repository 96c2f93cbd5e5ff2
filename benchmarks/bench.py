"""``flnn-sym bench``: speed measured against a baseline run in the same process.

Each entry times one piece of flnn_sym against a straightforward reference and reports the
ratio (how many times faster). ``simulate_thm1`` times the default Theorem 1 simulation
(the compiled closed loop of :mod:`flnn_sym.simulation.csim`, or CVODES where no C compiler works)
against ``scipy.integrate.solve_ivp`` (LSODA, the same tolerances) over a NumPy right-hand
side written directly from the paper's equations, and reports the largest difference of the
two trajectories' tracking errors. ``simulate_compiled_vs_cvodes`` times the compiled path
against the CVODES one in the same process, with their agreement and counters.
``simulate_batch_thm1`` times a batch (two threads) against one-by-one runs. Entries registered by
other stages join the same list: ``c_step_thm1`` and ``c_step_thm2`` (gcc, double) and their
``_float``, ``_clang`` and ``_clang_float`` variants time one step of the generated C library
(:mod:`flnn_sym.codegen`) against the library's job written by hand in C
(:func:`hand_source`; ``hand_ratio``, ``hand_instructions_ratio``), and against the same step
through the Python ``casadi.Function`` and through :func:`numpy_step`, plain NumPy from the
paper's equations; ``m4_step_thm1`` and ``m4_step_thm2`` count the instructions of the float
library's step on a Cortex-M4F (qemu-arm) against the same job written by hand in float and
against the double library's. ``sil_loop`` (with MuJoCo installed) times the
software-in-the-loop loop of :mod:`flnn_sym.sil` over 20 s at 1 kHz against MuJoCo stepping
alone, and reports the overhead of a control period.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from flnn_sym.design.controller import (
    controller_design,
    initial_state,
)
from flnn_sym.expressions import T
from flnn_sym.scenario import Scenario
from flnn_sym.simulation.csim import agreement
from flnn_sym.simulation.simulate import simulate, simulate_batch
from flnn_sym.trajectory import trajectory_expressions

__all__ = ["BENCHES", "TARGET_STEP_NS", "HAND_RATIO_LIMIT", "numpy_thm1_rhs", "numpy_step",
           "hand_source",
           "bench_simulate_thm1", "bench_simulate_compiled_vs_cvodes",
           "bench_simulate_batch", "bench_c_step", "bench_m4_step", "run_benches", "format_table"]
from .c_step import (
    HAND_RATIO_LIMIT,
    TARGET_STEP_NS,
    bench_c_step,
    bench_m4_step,
    hand_source,
    numpy_step,
)
from .timing import median_time


def numpy_thm1_rhs(scenario: Scenario) -> Callable[[float, np.ndarray], np.ndarray]:
    """The Theorem 1 closed loop as a plain NumPy function, written from the equations.

    Parameters
    ----------
    scenario : Scenario
        The scenario (true arm, nominal arm, trajectory, design constants).

    Returns
    -------
    callable
        ``rhs(t, s)`` for ``solve_ivp``; s = (q, q̇, vec Ŵ column-major).

    Notes
    -----
    Independent of the SymPy/CasADi pipeline: M, C, G are Section 4's printed matrices in
    α₁…α₆ (from :meth:`RobotParams.alpha`), the law is (8), (10), (12) typed in NumPy. Only
    the design constants (P, c₀, m) and the trajectory expressions are shared.
    """
    design = controller_design(scenario)
    ex = trajectory_expressions(scenario.trajectory)
    qd_f, dqd_f, ddqd_f, taud_f = (sp.lambdify(T, list(m), modules="numpy")
                                   for m in (ex.q_d, ex.dq_d, ex.ddq_d, ex.tau_d))
    a_true, a_nom = scenario.robot_true.alpha(), scenario.robot_nominal.alpha()
    g_true, g_nom = scenario.robot_true.g, scenario.robot_nominal.g
    n = scenario.flnn.neurons
    kp, kv, P, F = design.kp, design.kv, design.P, design.F
    PB = P[:, 2:]
    c0, m, kappa, nu = design.c0, design.m, design.kappa, design.nu
    V_in = np.array(scenario.flnn.input_weights) if scenario.flnn.input_weights else np.eye(9)

    def model(a, g, q, dq):
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M = np.array([[a[0] + 2 * a[3] * c2, a[2] + a[3] * c2], [a[2] + a[3] * c2, a[1]]])
        C = np.array([[-a[3] * dq[1] * s2, -a[3] * (dq[0] + dq[1]) * s2],
                      [a[3] * dq[0] * s2, 0.0]])
        G = np.array([a[4] * g * np.cos(q[0]) + a[5] * g * np.cos(q[0] + q[1]),
                      a[5] * g * np.cos(q[0] + q[1])])
        return M, C @ dq + G

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        q, dq = s[0:2], s[2:4]
        W_hat = s[4:].reshape((2, n)).T
        q_d, dq_d = np.array(qd_f(t), dtype=float), np.array(dqd_f(t), dtype=float)
        ddq_d, tau_d = np.array(ddqd_f(t), dtype=float), np.array(taud_f(t), dtype=float)
        e, de = q - q_d, dq - dq_d
        x = np.concatenate([e, de])
        zeta = ddq_d - kv * de - kp * e
        M0, H0 = model(a_nom, g_nom, q, dq)
        phi = 1.0 / (1.0 + np.exp(-(V_in @ np.concatenate([[1.0], e, de, zeta, np.abs(q)]))))
        f_hat = W_hat.T @ phi
        BtPx = PB.T @ x
        u_c = -(1 / m) * c0 * (f_hat @ f_hat) / (np.linalg.norm(BtPx) * np.linalg.norm(f_hat)
                                                 + nu) * BtPx
        tau = M0 @ zeta + H0 - f_hat + u_c
        M, H = model(a_true, g_true, q, dq)
        ddq = np.linalg.solve(M, tau - H - tau_d)
        dW = F @ np.outer(phi, BtPx) - kappa * F @ W_hat
        return np.concatenate([dq, ddq, dW.T.ravel()])

    return rhs


def bench_simulate_thm1(*, scenario: Scenario, runs: int = 5) -> dict:
    """Time the default Theorem 1 simulation against solve_ivp (LSODA) over NumPy.

    Parameters
    ----------
    scenario : Scenario
        The scenario (the default one for the reported numbers).
    runs : int
        Runs of each; the median is reported (at least 5 for the target).

    Returns
    -------
    dict
        ``name, value, unit, baseline, baseline_value, ratio, runs, max_error_difference,
        integrator`` (the name of the integrator :func:`flnn_sym.simulation.simulate.simulate`
        used).

    Notes
    -----
    Both integrate the same closed loop with the scenario's rtol and atol and sample it on
    the same grid; ``max_error_difference`` is the largest |e_flnn_sym − e_SciPy| over both
    joints and all samples (it must be below 1e-6).
    """
    simulate(scenario=scenario, controller="thm1")   # warm-up: builds and caches functions
    value, result = median_time(lambda: simulate(scenario=scenario, controller="thm1"), runs)
    rhs = numpy_thm1_rhs(scenario)
    s0 = initial_state(scenario, "thm1")
    sim = scenario.simulation

    def reference():
        return solve_ivp(rhs, (0.0, float(result.t[-1])), s0, method="LSODA",
                         t_eval=result.t, rtol=sim.rtol, atol=sim.atol)

    baseline, ref = median_time(reference, runs)
    if not ref.success:
        raise RuntimeError(f"solve_ivp failed: {ref.message}")
    ex = trajectory_expressions(scenario.trajectory)
    qd = np.array(sp.lambdify(T, list(ex.q_d), modules="numpy")(result.t), dtype=float)
    e_ref = ref.y[0:2] - qd
    diff = float(np.abs(result.outputs["e"] - e_ref).max())
    return {"name": "simulate_thm1", "value": value, "unit": "s",
            "baseline": "scipy solve_ivp LSODA over a NumPy RHS, same tolerances",
            "baseline_value": baseline, "ratio": baseline / value, "runs": runs,
            "max_error_difference": diff, "integrator": result.integrator["name"]}


def bench_simulate_compiled_vs_cvodes(*, scenario: Scenario, runs: int = 5,
                                      controller: str = "thm1") -> dict:
    """Time the compiled simulation against the CVODES one, in the same process.

    Parameters
    ----------
    scenario : Scenario
        The scenario (the default one for the reported numbers).
    runs : int
        Runs of each; the median is reported.
    controller : str
        The controller.

    Returns
    -------
    dict
        ``name, controller, value, unit, baseline, baseline_value, ratio, runs``, the
        agreement of the
        two (:func:`flnn_sym.simulation.csim.agreement`: ``max_e_difference``,
        ``max_state_relative_difference``, ``agrees``) and each integrator's counters
        (``counters``, ``baseline_counters``: steps, right-hand-side calls, Jacobians, …).

    Raises
    ------
    flnn_sym.simulation.csim.CompilerUnavailable
        Without a working C compiler.

    Notes
    -----
    Both are :func:`flnn_sym.simulation.simulate.simulate` (outputs included), warmed up first so
    that
    neither pays for building its integrator or library.
    """
    results, times = {}, {}
    for backend in ("compiled", "cvodes"):
        simulate(scenario=scenario, controller=controller, backend=backend)
        times[backend], results[backend] = median_time(
            lambda b=backend: simulate(scenario=scenario, controller=controller, backend=b),
            runs)
    compiled, cvodes = results["compiled"], results["cvodes"]
    counters = ("steps", "rhs_calls", "jacobians", "lu_factorizations", "error_test_failures",
                "newton_failures", "newton_iterations")
    return {"name": "simulate_compiled_vs_cvodes", "controller": controller,
            "value": times["compiled"], "unit": "s",
            "baseline": "the same simulate() through CasADi's CVODES",
            "baseline_value": times["cvodes"], "ratio": times["cvodes"] / times["compiled"],
            "runs": runs,
            **agreement(compiled.outputs["e"], compiled.s, cvodes.outputs["e"], cvodes.s),
            "counters": {c: compiled.integrator[c] for c in counters},
            "baseline_counters": {c: cvodes.integrator[c] for c in counters}}


def bench_simulate_batch(*, scenario: Scenario, runs: int = 16, repeats: int = 3,
                         threads: int = 2) -> dict:
    """Throughput of a batch (runs per second) against one-by-one simulations.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    runs : int
        Batch size.
    repeats : int
        Repeats; the median is reported.
    threads : int
        Threads of the batch.

    Returns
    -------
    dict
        ``name, value (runs/s), unit, baseline, baseline_value, ratio, runs, threads``.

    Notes
    -----
    The batch draws nothing: every run is the default one, so only speed differs. Both go
    through the default integrator (compiled where a C compiler works): the batch on
    ``threads`` threads and without the per-sample outputs, the baseline one
    :func:`flnn_sym.simulation.simulate.simulate` call after another.
    """
    def column(v):
        return np.tile(np.asarray(v, dtype=float)[:, None], (1, runs))

    args = dict(scenario=scenario, controller="thm1", p=column(scenario.robot_true.vector()),
                d=np.ones((2, runs)), e0=column(scenario.initial.e),
                de0=column(scenario.initial.de), threads=threads)
    simulate_batch(**args)
    batch, _ = median_time(lambda: simulate_batch(**args), repeats)
    single, _ = median_time(lambda: [simulate(scenario=scenario, controller="thm1")
                                      for _ in range(runs)], repeats)
    return {"name": "simulate_batch_thm1", "value": runs / batch, "unit": "runs/s",
            "baseline": "one simulate() call after another", "baseline_value": runs / single,
            "ratio": single / batch, "runs": runs, "threads": threads}


def _codegen_benches() -> dict[str, Callable[..., dict]]:
    """``c_step_<c>[_clang][_float]`` (:func:`bench_c_step`: gcc and clang, double and
    float) and ``m4_step_<c>`` (:func:`bench_m4_step`)."""
    out: dict[str, Callable[..., dict]] = {}
    for c in ("thm1", "thm2"):
        for cc in ("gcc", "clang"):
            for real in ("double", "float"):
                name = (f"c_step_{c}" + ("" if cc == "gcc" else "_clang")
                        + ("" if real == "double" else "_float"))
                out[name] = (lambda *, scenario, c=c, cc=cc, real=real:
                             bench_c_step(scenario=scenario, controller=c, cc=cc, real=real))
    out.update({f"m4_step_{c}": (lambda *, scenario, c=c: bench_m4_step(scenario=scenario,
                                                                        controller=c))
                for c in ("thm1", "thm2")})
    return out


def _registry() -> dict[str, Callable[..., dict]]:
    out = {"simulate_thm1": bench_simulate_thm1,
           "simulate_compiled_vs_cvodes": bench_simulate_compiled_vs_cvodes,
           "simulate_batch_thm1": bench_simulate_batch}
    out.update(_codegen_benches())
    out["eps_proof_stored"] = lambda **kw: bench_eps_proof(**kw)   # defined below
    out["tune_iteration"] = _tune_iteration
    if importlib.util.find_spec("mujoco") is not None:   # the sil extra
        out["sil_loop"] = _sil_loop
    return out


def _tune_iteration(*, scenario: Scenario) -> dict:
    """``tune_iteration``: :func:`flnn_sym.tune.search.bench_iteration` (the scenario's limits need
    not be set: one evaluation measures the runs, it checks no limit)."""
    from flnn_sym.tune.search import bench_iteration

    return bench_iteration(scenario=scenario)


def _sil_loop(*, scenario: Scenario) -> dict:
    """``sil_loop``: :func:`flnn_sym.sil.bench_loop` (20 s at 1 kHz against MuJoCo)."""
    from flnn_sym.sil import bench_loop

    return bench_loop(scenario=scenario)


BENCHES = tuple(_registry())
"""Names of the bench entries, in the order they run."""


def run_benches(*, scenario: Scenario, only: str | None = None,
                log: Callable[[str], None] | None = None) -> list[dict]:
    """Run the bench entries.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    only : str or None
        Run just this entry.
    log : callable or None
        Receives a line as each entry finishes.

    Returns
    -------
    list of dict
        One entry per benchmark.

    Raises
    ------
    KeyError
        For an unknown ``only``.

    Notes
    -----
    Timings are medians in this process; ratios compare with a baseline run in the same
    process, so they are meaningful on any machine.
    """
    registry = _registry()
    names = list(registry) if only is None else [only]
    out = []
    for name in names:
        if name not in registry:
            raise KeyError(name)
        entry = registry[name](scenario=scenario)
        out.append(entry)
        if log is not None:
            log(format_table([entry]).splitlines()[-1])
    return out


def format_table(entries: list[dict]) -> str:
    """Plain-text table of bench entries.

    Parameters
    ----------
    entries : list of dict
        From :func:`run_benches`.

    Returns
    -------
    str
        One line per entry: name, value, baseline value, ratio.

    Notes
    -----
    ``--json`` prints the entries themselves instead.
    """
    lines = [f"{'name':<28} {'value':>14} {'baseline':>14} {'ratio':>9}  baseline"]
    for e in entries:
        lines.append(f"{e['name']:<28} {e['value']:>10.4g} {e['unit']:<3} "
                     f"{e['baseline_value']:>10.4g} {e['unit']:<3} {e['ratio']:>8.1f}x  "
                     f"{e['baseline']}")
    return "\n".join(lines)


def bench_eps_proof(*, scenario: Scenario, runs: int = 3) -> dict:
    """A stored proof of ε_N (read, re-checked, transferred) against proving it again.

    Parameters
    ----------
    scenario : Scenario
        The scenario; its S is shrunk to a tenth of the x-box and t ∈ [0, 1] so that the
        branch and bound takes seconds.
    runs : int
        Repeats of the stored read; the median is reported.

    Returns
    -------
    dict
        ``name, value, unit, baseline, baseline_value, ratio, eps_N, upper``.

    Notes
    -----
    Both are :func:`flnn_sym.proof.store.proved_eps_N` in this process, on an empty cache
    directory: the baseline computes the proof (the verify's target gap, one worker) and
    stores it; the value reads it back for weights moved by 1e-6 (so the transfer is
    exercised).
    """
    from dataclasses import replace

    from flnn_sym.proof import proof_set, store
    from flnn_sym.verify.pipeline import EPS_RTOL

    small = replace(scenario, verify=replace(scenario.verify, x_box=tuple(
        0.1 * v for v in scenario.verify.x_box)), simulation=replace(scenario.simulation,
                                                                      t_final=1.0))
    ps = proof_set(small, time="horizon")
    W = np.linspace(-1.0, 1.0, 2 * scenario.flnn.neurons).reshape(-1, 2)
    previous = os.environ.get("FLNN_SYM_CACHE_DIR")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["FLNN_SYM_CACHE_DIR"] = tmp
        try:
            start = time.perf_counter()
            first = store.proved_eps_N(ps, W, rtol=EPS_RTOL, workers=1)
            baseline = time.perf_counter() - start
            value, proof = median_time(lambda: store.proved_eps_N(ps, W + 1e-6), runs)
        finally:
            if previous is None:
                os.environ.pop("FLNN_SYM_CACHE_DIR", None)
            else:
                os.environ["FLNN_SYM_CACHE_DIR"] = previous
    bound = first.bound
    if first.source != "computed" or proof.source != "cache" or not proof.eps_N > bound.upper:
        raise RuntimeError("the stored proof was not used")
    return {"name": "eps_proof_stored", "value": value, "unit": "s",
            "baseline": "the same branch and bound of eps_N run again (small S)",
            "baseline_value": baseline, "ratio": baseline / value, "runs": runs,
            "eps_N": proof.eps_N, "upper": bound.upper}
