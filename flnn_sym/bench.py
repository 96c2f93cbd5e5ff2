"""``flnn-sym bench``: speed measured against a baseline run in the same process.

Each entry times one piece of flnn_sym against a straightforward reference and reports the
ratio (how many times faster). ``simulate_thm1`` times the default Theorem 1 simulation
(CVODES over the generated right-hand side) against ``scipy.integrate.solve_ivp`` (LSODA,
the same tolerances) over a NumPy right-hand side written directly from the paper's
equations, and reports the largest difference of the two trajectories' tracking errors.
``simulate_batch_thm1`` times the batch map against one-by-one runs. Entries registered by
other stages (the C controller step of :mod:`flnn_sym.codegen`) join the same list.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .controller import controller_design, initial_state
from .expressions import T
from .scenario import Scenario
from .simulate import simulate, simulate_batch
from .trajectory import trajectory_expressions

__all__ = ["BENCHES", "numpy_thm1_rhs", "bench_simulate_thm1", "bench_simulate_batch",
           "run_benches", "format_table"]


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


def _median_time(fn: Callable[[], object], runs: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(runs):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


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
        ``name, value, unit, baseline, baseline_value, ratio, runs, max_error_difference``.

    Notes
    -----
    Both integrate the same closed loop with the scenario's rtol and atol and sample it on
    the same grid; ``max_error_difference`` is the largest |e_CasADi − e_SciPy| over both
    joints and all samples (it must be below 1e-6).
    """
    simulate(scenario=scenario, controller="thm1")   # warm-up: builds and caches functions
    value, result = _median_time(lambda: simulate(scenario=scenario, controller="thm1"), runs)
    rhs = numpy_thm1_rhs(scenario)
    s0 = initial_state(scenario, "thm1")
    sim = scenario.simulation

    def reference():
        return solve_ivp(rhs, (0.0, float(result.t[-1])), s0, method="LSODA",
                         t_eval=result.t, rtol=sim.rtol, atol=sim.atol)

    baseline, ref = _median_time(reference, runs)
    if not ref.success:
        raise RuntimeError(f"solve_ivp failed: {ref.message}")
    ex = trajectory_expressions(scenario.trajectory)
    qd = np.array(sp.lambdify(T, list(ex.q_d), modules="numpy")(result.t), dtype=float)
    e_ref = ref.y[0:2] - qd
    diff = float(np.abs(result.outputs["e"] - e_ref).max())
    return {"name": "simulate_thm1", "value": value, "unit": "s",
            "baseline": "scipy solve_ivp LSODA over a NumPy RHS, same tolerances",
            "baseline_value": baseline, "ratio": baseline / value, "runs": runs,
            "max_error_difference": diff}


def bench_simulate_batch(*, scenario: Scenario, runs: int = 16, repeats: int = 3) -> dict:
    """Throughput of the batch map (runs per second) against one-by-one simulations.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    runs : int
        Batch size.
    repeats : int
        Repeats; the median is reported.

    Returns
    -------
    dict
        ``name, value (runs/s), unit, baseline, baseline_value, ratio``.

    Notes
    -----
    The batch draws nothing: every run is the default one, so only speed differs.
    """
    def column(v):
        return np.tile(np.asarray(v, dtype=float)[:, None], (1, runs))

    args = dict(scenario=scenario, controller="thm1", p=column(scenario.robot_true.vector()),
                d=np.ones((2, runs)), e0=column(scenario.initial.e),
                de0=column(scenario.initial.de))
    simulate_batch(**args)
    batch, _ = _median_time(lambda: simulate_batch(**args), repeats)
    single, _ = _median_time(lambda: [simulate(scenario=scenario, controller="thm1")
                                      for _ in range(runs)], repeats)
    return {"name": "simulate_batch_thm1", "value": runs / batch, "unit": "runs/s",
            "baseline": "one simulate() call after another", "baseline_value": runs / single,
            "ratio": single / batch, "runs": runs}


def _codegen_benches() -> dict[str, Callable[..., dict]]:
    try:
        from . import codegen
    except ImportError:
        return {}
    bench = getattr(codegen, "bench_c_step", None)
    if bench is None:
        return {}
    return {f"c_step_{c}": (lambda *, scenario, c=c: bench(scenario=scenario, controller=c))
            for c in ("thm1", "thm2")}


def _registry() -> dict[str, Callable[..., dict]]:
    out = {"simulate_thm1": bench_simulate_thm1, "simulate_batch_thm1": bench_simulate_batch}
    out.update(_codegen_benches())
    return out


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
    lines = [f"{'name':<22} {'value':>14} {'baseline':>14} {'ratio':>9}  baseline"]
    for e in entries:
        lines.append(f"{e['name']:<22} {e['value']:>10.4g} {e['unit']:<3} "
                     f"{e['baseline_value']:>10.4g} {e['unit']:<3} {e['ratio']:>8.1f}x  "
                     f"{e['baseline']}")
    return "\n".join(lines)
