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
import platform
import re
import shutil
import statistics
import struct
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from . import __version__
from .codegen.build import CompileError, run_command
from .codegen.config import real_bits
from .codegen.kernels import kernel_functions
from .codegen.library import generate_library
from .codegen.limits import PlausibilityLimits, default_limits
from .codegen.literals import c_array, c_real
from .codegen.names import DEFAULT_PREFIX, resolve_controllers
from .codegen.render import render
from .codegen.vectors import TEST_VECTOR_SEED
from .design.controller import (
    DELTA_SIZE,
    ControllerDesign,
    controller_design,
    controller_functions,
    initial_state,
)
from .expressions import T
from .files import write_text
from .scenario import RobotParams, Scenario
from .simulation.csim import agreement
from .simulation.simulate import simulate, simulate_batch
from .trajectory import trajectory_expressions, trajectory_function

__all__ = ["BENCHES", "TARGET_STEP_NS", "HAND_RATIO_LIMIT", "numpy_thm1_rhs", "numpy_step",
           "hand_source",
           "bench_simulate_thm1", "bench_simulate_compiled_vs_cvodes",
           "bench_simulate_batch", "bench_c_step", "bench_m4_step", "run_benches", "format_table"]

TARGET_STEP_NS = 150.0
"""Target for one C controller step (torque + adaptation) on a 2-core CI machine. [ns]"""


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
        times[backend], results[backend] = _median_time(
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
    batch, _ = _median_time(lambda: simulate_batch(**args), repeats)
    single, _ = _median_time(lambda: [simulate(scenario=scenario, controller="thm1")
                                      for _ in range(runs)], repeats)
    return {"name": "simulate_batch_thm1", "value": runs / batch, "unit": "runs/s",
            "baseline": "one simulate() call after another", "baseline_value": runs / single,
            "ratio": single / batch, "runs": runs, "threads": threads}


def numpy_step(*, controller: str, scenario: Scenario, design: ControllerDesign):
    """One controller step written directly in NumPy from the paper's equations.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    scenario : Scenario
        Network (sigmoid with input weights V, or RBF).
    design : ControllerDesign
        The constants.

    Returns
    -------
    callable
        ``step(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, h) -> (tau, u_c, f_hat, W_hat_next,
        Delta_hat_next)``, W_hat (N, 2); the same step as ``<prefix>_torque`` followed by
        ``<prefix>_step``.

    Notes
    -----
    Independent of the SymPy/CasADi pipeline: M₀, H₀ are Section 4's printed matrices in
    α₁…α₆ of the nominal arm (:meth:`RobotParams.alpha`); τ is (8) with u_c of (10) or
    (25), the laws are (12) or (26)–(27), and the step is the semi-implicit Euler of the C
    library with (I + hL)⁻¹ cached per h. It is the speed baseline of :func:`bench_c_step`
    and a cross-check of the generated law.
    """
    controller = resolve_controllers((controller,))[0]
    flnn = scenario.flnn
    nominal = RobotParams.from_vector(design.p0)
    a, g = nominal.alpha(), nominal.g
    kp, kv, P, F, m, nu = design.kp, design.kv, design.P, design.F, design.m, design.nu
    PB_T = P[2:4, :]                       # Bᵀ P, B = [0; I]
    thm2 = controller == "thm2"
    kappa = design.kappa1 if thm2 else design.kappa
    if flnn.activation == "sigmoid":
        V = np.array(flnn.input_weights) if flnn.input_weights else np.eye(9)

        def phi_of(p_in):
            return 1.0 / (1.0 + np.exp(-(V @ p_in)))
    else:
        centers, widths = np.array(flnn.centers), np.array(flnn.widths)

        def phi_of(p_in):
            return np.exp(-((p_in[None, :] - centers) ** 2).sum(axis=1) / (2 * widths ** 2))
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def leakage(h):
        if h not in cache:
            cache[h] = (np.linalg.inv(np.eye(F.shape[0]) + h * kappa * F),
                        np.linalg.inv(np.eye(DELTA_SIZE) + h * design.kappa2 * design.Gamma))
        return cache[h]

    def step(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, h):
        e, de = q - q_d, dq - dq_d
        x = np.concatenate([e, de])
        zeta = ddq_d - kv * de - kp * e
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M0 = np.array([[a[0] + 2 * a[3] * c2, a[2] + a[3] * c2], [a[2] + a[3] * c2, a[1]]])
        C0 = np.array([[-a[3] * dq[1] * s2, -a[3] * (dq[0] + dq[1]) * s2],
                       [a[3] * dq[0] * s2, 0.0]])
        c12 = np.cos(q[0] + q[1])
        G0 = np.array([a[4] * g * np.cos(q[0]) + a[5] * g * c12, a[5] * g * c12])
        phi = phi_of(np.concatenate([[1.0], e, de, zeta, np.abs(q)]))
        f_hat = W_hat.T @ phi
        BtPx = PB_T @ x
        r = np.sqrt(BtPx @ BtPx)
        S_W, S_D = leakage(h)
        dW = F @ np.outer(phi, BtPx) - kappa * (F @ W_hat)
        if thm2:
            xn = np.sqrt(x @ x)
            Psi = np.array([1.0, xn, xn * xn, np.sqrt(phi @ phi), np.sqrt(f_hat @ f_hat)])
            s = Delta_hat @ Psi
            u_c = -(1.0 / m) * s * s / (r * s + nu) * BtPx
            dD = design.Gamma @ (r * Psi) - design.kappa2 * (design.Gamma @ Delta_hat)
            Delta_next = Delta_hat + h * (S_D @ dD)
        else:
            fn = np.sqrt(f_hat @ f_hat)
            u_c = -(1.0 / m) * design.c0 * (f_hat @ f_hat) / (r * fn + nu) * BtPx
            Delta_next = Delta_hat
        tau = M0 @ zeta + C0 @ dq + G0 - f_hat + u_c
        return tau, u_c, f_hat, W_hat + h * (S_W @ dW), Delta_next

    return step


def _machine() -> str:
    """CPU model, logical CPUs and OS, for the record of a timing."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.machine()}"


def _compiler_version(cc: str) -> str:
    """The first line of ``cc --version`` (or ``cc`` itself)."""
    try:
        return run_command([cc, "--version"]).stdout.splitlines()[0]
    except (OSError, CompileError, IndexError):
        return cc


def _callgrind_instructions(program: Path, law: str, counts: tuple[int, int]) -> float | None:
    """Instructions per step of ``law``: two callgrind runs' difference over the steps'."""
    if shutil.which("valgrind") is None:
        return None
    totals = []
    for calls in counts:
        proc = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
                               str(program), str(calls), "1", law], check=False,
                              capture_output=True, text=True, timeout=600)
        match = re.search(r"Collected\s*:\s*(\d+)", proc.stderr)
        if proc.returncode != 0 or match is None:
            return None
        totals.append(int(match.group(1)))
    return (totals[1] - totals[0]) / (counts[1] - counts[0])


HAND_RATIO_LIMIT = 1.0
"""The generated step may cost at most this times the same job written by hand."""

CHECKSUM_RTOL = {"double": 1e-9, "float": 1e-4}
"""How closely the summed torques of the library and the hand code must agree over a run:
double, a few roundings apart; float, two operation orders in single precision (about
2000 steps of u_f = 6e-8 relative differences each, summed)."""


def bench_c_step(*, scenario: Scenario, controller: str, calls: int = 2000,
                 repeats: int = 1001, python_calls: int = 2000, cc: str = "gcc",
                 real: str = "double", instructions: bool = True,
                 design: ControllerDesign | None = None) -> dict:
    """Time one C controller step (torque + adaptation) against hand-written C and Python.

    Parameters
    ----------
    scenario : Scenario
        The scenario (the default one for the reported numbers).
    controller : str
        ``thm1`` or ``thm2``.
    calls : int
        Steps per timed run (a fraction of a millisecond: shorter than a time slice).
    repeats : int
        Pairs of timed runs (library, hand-written code) in one process.
    python_calls : int
        Steps timed through the Python ``casadi.Function`` and through NumPy.
    cc : str
        The C compiler (``gcc``, ``clang``).
    real : str
        ``double`` or ``float``: the library's and the hand code's number type.
    instructions : bool
        Count the instructions per step with valgrind's callgrind.
    design : ControllerDesign or None
        The constants; default the scenario's design.

    Returns
    -------
    dict
        ``name`` (``c_step_<controller>``, then ``_clang`` for clang, ``_float`` for float),
        ``value`` (ns per step, median over the runs), ``unit`` (``ns``), ``baseline`` (the
        Python ``casadi.Function`` step), ``baseline_value`` (ns), ``ratio`` (baseline /
        value: how many times faster C is), ``numpy_value``, ``ratio_numpy``, ``min_value``,
        ``calls``, ``repeats``, ``real``, ``instructions`` (per step, or None),
        ``instructions_method``, ``casadi_operations`` (SX operations of law + update),
        ``target_ns``, ``meets_target``, ``period_fraction_10kHz`` (share of a 100 µs
        period), ``hand_value`` (ns per step of the hand-written code, median),
        ``hand_ratio`` (the median over the pairs of library / hand-written ns: ≤ 1 when the
        generated step is as fast), ``hand_ratio_quartiles`` (the 25th and 75th
        percentiles of those ratios), ``hand_ratio_min_time`` (fastest library run over
        fastest hand-written run), ``hand_instructions``, ``hand_instructions_ratio``,
        ``hand_ratio_limit``, ``meets_hand`` (both ratios within the limit),
        ``checksum_difference`` (relative, of the summed torques of the two), ``compiler``,
        ``cflags``, ``machine``.

    Raises
    ------
    ValueError
        For ``calls`` or ``repeats`` below 1 or an unknown ``real``.
    RuntimeError
        If the two disagree (their summed torques beyond :data:`CHECKSUM_RTOL`) or a call
        returned a nonzero status.

    Notes
    -----
    The harness (template ``bench_pair.c``) links the library of ``controller`` (its ``flnn.c``
    compiled on its own) and the same job written by hand, :func:`hand_source` (``hand.c``,
    compiled on its own too: neither is inlined into the harness or sees its constant h),
    with ``-std=c99 -O2``; both cycle through 256
    seeded input sets near the desired trajectory at h = 10⁻⁴ s (a 10 kHz loop) from the
    initial state. One process runs ``repeats`` pairs of ``calls`` steps, library and hand code
    back to back in alternating order, so a change of the machine's load or clock hits both
    runs of a pair alike, and each run is timed on the thread's CPU clock
    (``CLOCK_THREAD_CPUTIME_ID``), which does not count the time other processes take; the
    ratio is the median of the pairs' ratios, its spread the quartiles. Instructions are the
    difference of two callgrind runs of one law (2000 and 12000 steps) over 10000, repeatable
    on a loaded machine (``perf stat -e instructions`` needs a hardware counter, which a
    virtual machine often lacks). The Python step calls the verified ``torque`` and
    ``adaptation`` functions (NumPy signals, ``k`` converted to a ``DM`` once) and applies
    the same semi-implicit update; the NumPy step is :func:`numpy_step`.
    """
    controller = resolve_controllers((controller,))[0]
    if calls < 1 or repeats < 1:
        raise ValueError(f"calls and repeats must be >= 1 (got {calls}, {repeats})")
    if real not in CHECKSUM_RTOL:
        raise ValueError(f"real must be double or float (got {real!r})")
    design = controller_design(scenario) if design is None else design
    table = _bench_inputs(scenario)
    cflags = ("-std=c99", "-O2")
    runs = _time_c(scenario=scenario, controller=controller, design=design, table=table,
                   cc=cc, cflags=cflags, calls=calls, repeats=repeats,
                   instructions=instructions, real=real)
    (per_step, count, checksum), (hand_step, hand_count, hand_checksum) = (
        runs["library"], runs["hand"])
    if not abs(checksum - hand_checksum) <= CHECKSUM_RTOL[real] * abs(hand_checksum):
        raise RuntimeError(f"{controller}: the library and the hand-written code disagree "
                           f"(checksums {checksum!r}, {hand_checksum!r})")
    value = statistics.median(per_step)
    hand_value = statistics.median(hand_step)
    ratios = np.array(per_step) / np.array(hand_step)
    hand_ratio = float(np.median(ratios))
    instructions_ratio = (count / hand_count if count is not None and hand_count is not None
                          else None)
    python_value, numpy_value = _time_python(scenario=scenario, controller=controller,
                                             design=design, table=table, calls=python_calls)
    kernels = kernel_functions(controller=controller, scenario=scenario, design=design)
    operations = kernels.law.n_instructions() + kernels.update.n_instructions()
    suffix = ("" if cc == "gcc" else f"_{Path(cc).name}") + ("" if real == "double" else "_float")
    return {
        "name": f"c_step_{controller}{suffix}", "value": value, "unit": "ns",
        "baseline": "the same step through the Python casadi.Function calls",
        "baseline_value": python_value, "ratio": python_value / value,
        "numpy_value": numpy_value, "ratio_numpy": numpy_value / value,
        "min_value": min(per_step), "calls": calls, "repeats": repeats, "real": real,
        "instructions": count,
        "instructions_method": ("valgrind callgrind, instructions per step (torque + step)"
                                if count is not None else
                                "not measured (no valgrind): see casadi_operations"),
        "hand_baseline": "the library's job (law, limits, statuses, fault latch) written by "
                         "hand from the paper's equations (hand.c), same harness, compiler "
                         "and flags, runs interleaved in one process",
        "hand_value": hand_value, "hand_ratio": hand_ratio,
        "hand_ratio_quartiles": [float(q) for q in np.percentile(ratios, [25, 75])],
        "hand_ratio_min_time": min(per_step) / min(hand_step),
        "hand_instructions": hand_count, "hand_instructions_ratio": instructions_ratio,
        "hand_ratio_limit": HAND_RATIO_LIMIT,
        "meets_hand": bool(hand_ratio <= HAND_RATIO_LIMIT and instructions_ratio is not None
                           and instructions_ratio <= HAND_RATIO_LIMIT),
        "checksum_difference": abs(checksum - hand_checksum) / abs(hand_checksum),
        "casadi_operations": operations, "target_ns": TARGET_STEP_NS,
        "meets_target": value <= TARGET_STEP_NS,
        "period_fraction_10kHz": value / 1e5, "compiler": _compiler_version(cc),
        "cflags": " ".join(cflags), "machine": _machine(),
    }


_BENCH_H = 1e-4
"""Sample period of the benchmarked steps (a 10 kHz loop). [s]"""


def _bench_inputs(scenario: Scenario, sets: int = 256) -> np.ndarray:
    """(sets, 10) seeded rows q, dq, q_d, dq_d, ddq_d near the desired trajectory."""
    rng = np.random.default_rng(TEST_VECTOR_SEED)
    traj = trajectory_function(scenario.trajectory)
    table = []
    for t in rng.uniform(0.0, scenario.simulation.t_final, sets):
        q_d, dq_d, ddq_d, _ = (np.array(v, dtype=float).ravel() for v in traj(t))
        table.append(np.concatenate([q_d + rng.normal(0, 0.05, 2), dq_d + rng.normal(0, 0.1, 2),
                                     q_d, dq_d, ddq_d]))
    return np.array(table)


def hand_source(*, scenario: Scenario, controller: str, design: ControllerDesign,
                real: str = "double", limits: PlausibilityLimits | None = None) -> str:
    """The library's job for ``controller``, written by hand (template ``hand.c``): the
    speed baseline.

    Parameters
    ----------
    scenario : Scenario
        The scenario (network size, nominal arm).
    controller : str
        ``thm1`` or ``thm2``.
    design : ControllerDesign
        The constants, baked in as numbers.
    real : str
        ``double`` or ``float``.
    limits : PlausibilityLimits or None
        The plausibility limits it checks; default the scenario's
        (:func:`flnn_sym.codegen.limits.default_limits`), as the library's.

    Returns
    -------
    str
        C source of ``hand_init``, ``hand_torque`` and ``hand_step``.

    Raises
    ------
    ValueError
        If F or Γ is not a multiple of the identity or the activation is not the paper's
        sigmoid of p with N = 9 (the hand code is written for those).

    Notes
    -----
    Written from the paper's equations, not from CasADi's code, as tightly as hand code
    gets: the constants as literals with their products folded, only the nonzero entries
    of the rows BᵀP of P, F and Γ as one number each, h(I + hL)⁻¹ as one number per block,
    one division per neuron, the arm's terms factored; and the library's contract (the same
    limits, statuses, fault latch and commit rules, the same checks on the bits), so that
    the two do the same job. It is the baseline the generated step is compared with in
    :func:`bench_c_step` and :func:`bench_m4_step`.
    """
    controller = resolve_controllers((controller,))[0]
    flnn = scenario.flnn
    if flnn.activation != "sigmoid" or flnn.input_weights or flnn.neurons != 9:
        raise ValueError("the hand-written law is for the sigmoid of p with V = I (N = 9)")
    F, Gamma = np.asarray(design.F), np.asarray(design.Gamma)
    f, g = F[0, 0], Gamma[0, 0]
    if not (np.array_equal(F, f * np.eye(F.shape[0]))
            and np.array_equal(Gamma, g * np.eye(DELTA_SIZE))):
        raise ValueError("the hand-written law is for F = f I and Gamma = g I")
    limits = default_limits(scenario) if limits is None else limits
    alpha = RobotParams.from_vector(design.p0).alpha()
    grav = design.p0[-1]
    thm2 = controller == "thm2"
    kappa = design.kappa1 if thm2 else design.kappa

    def lit(v: float) -> str:
        return c_real(float(v), real)

    x = ("e0", "e1", "de0", "de1")
    P = np.asarray(design.P)
    rows = [" + ".join(f"{lit(P[2 + j, k])} * {x[k]}" for k in range(4) if P[2 + j, k] != 0)
            or lit(0.0) for j in range(2)]
    fx = "f" if real == "float" else ""
    phi0 = 1.0 / (1.0 + np.exp(-1.0))
    if thm2:
        robust = f"""    {{
        const hreal xn2 = e0 * e0 + e1 * e1 + de0 * de0 + de1 * de1;
        hreal pn2 = {lit(phi0 * phi0)}, Psi1, Psi3, Psi4, sd, Grn;
        for (i = 1; i < HAND_N; ++i) pn2 += phi[i] * phi[i];
        Psi1 = sqrt{fx}(xn2);
        Psi3 = sqrt{fx}(pn2);
        Psi4 = sqrt{fx}(f0 * f0 + f1 * f1);
        sd = s->D[0] + s->D[1] * Psi1 + s->D[2] * xn2 + s->D[3] * Psi3 + s->D[4] * Psi4;
        gain = {lit(-1.0 / design.m)} * sd * sd / (rn * sd + {lit(design.nu)});
        Grn = {lit(g)} * rn;
        s->dD[0] = Grn - {lit(g * design.kappa2)} * s->D[0];
        s->dD[1] = Grn * Psi1 - {lit(g * design.kappa2)} * s->D[1];
        s->dD[2] = Grn * xn2 - {lit(g * design.kappa2)} * s->D[2];
        s->dD[3] = Grn * Psi3 - {lit(g * design.kappa2)} * s->D[3];
        s->dD[4] = Grn * Psi4 - {lit(g * design.kappa2)} * s->D[4];
    }}"""
    else:
        robust = f"""    {{
        const hreal fn2 = f0 * f0 + f1 * f1;
        gain = {lit(-design.c0 / design.m)} * fn2 / (rn * sqrt{fx}(fn2) + {lit(design.nu)});
    }}"""
    weight_law = f"""    {{
        const hreal Fr0 = {lit(f)} * r0, Fr1 = {lit(f)} * r1;
        for (i = 0; i < HAND_N; ++i) {{
            s->dW[i] = phi[i] * Fr0 - {lit(f * kappa)} * s->W[i];
            s->dW[i + HAND_N] = phi[i] * Fr1 - {lit(f * kappa)} * s->W[i + HAND_N];
        }}
    }}"""
    single = real == "float"
    return render(
        "hand.c", controller=controller, version=__version__, scenario=scenario.name,
        real=real, f=fx,
        bits_type="uint32_t" if single else "uint64_t",
        exp_mask="UINT32_C(0x7F800000)" if single else "UINT64_C(0x7FF0000000000000)",
        mag_mask="UINT32_C(0x7FFFFFFF)" if single else "UINT64_C(0x7FFFFFFFFFFFFFFF)",
        real_bits="32" if single else "64",
        q_max_bits=real_bits(limits.q_max, real), dq_max_bits=real_bits(limits.dq_max, real),
        ddq_max_bits=real_bits(limits.ddq_max, real), h_max_bits=real_bits(limits.h_max, real),
        kp=lit(design.kp), kv=lit(design.kv), phi0=lit(phi0), one=lit(1.0), two=lit(2.0),
        r0=rows[0], r1=rows[1], robust=robust, weight_law=weight_law,
        a1=lit(alpha[0]), a2=lit(alpha[1]), a3=lit(alpha[2]), a4=lit(alpha[3]),
        a5g=lit(alpha[4] * grav), a6g=lit(alpha[5] * grav),
        kappa_f=lit(kappa * f), kappa2_g=lit(design.kappa2 * g), thm2="1" if thm2 else "0")


def _build_pair(*, scenario: Scenario, controller: str, design: ControllerDesign,
                table: np.ndarray, cc: str, cflags: tuple[str, ...], directory: Path,
                real: str = "double") -> Path:
    """Write and compile ``bench_pair.c`` with the ``real`` library and the ``real`` hand
    code; return the program."""
    s0 = initial_state(scenario, controller)
    D0 = s0[4 + 2 * scenario.flnn.neurons:] if controller == "thm2" else np.zeros(DELTA_SIZE)
    lib = directory / f"lib_{real}"
    generate_library(scenario=scenario, out_dir=lib, controllers=(controller,),
                     prefix=DEFAULT_PREFIX, design=design, test_vector_count=1, real=real)
    write_text(lib / "hand.c", hand_source(scenario=scenario, controller=controller,
                                           design=design, real=real))
    write_text(lib / "hand.h", render("hand.h", real=real, version=__version__,
                                      neurons=str(scenario.flnn.neurons)))
    write_text(lib / "bench_pair.c", render(
        "bench_pair.c", p=DEFAULT_PREFIX, sets=str(len(table)), h=c_real(_BENCH_H, real),
        cid=f"{DEFAULT_PREFIX.upper()}_{controller.upper()}",
        lib_inputs=c_array("lib_inputs", table.ravel(), real=real),
        delta0=c_array("hand_delta0", D0)))
    program = directory / f"bench_pair_{real}"
    objects = []
    for source in (f"{DEFAULT_PREFIX}.c", "hand.c", "bench_pair.c"):   # one object each
        objects.append(str(lib / f"{source[:-2]}.o"))
        run_command([cc, *cflags, "-I", str(lib), "-c", "-o", objects[-1], str(lib / source)])
    run_command([cc, "-o", str(program), *objects, "-lm"])
    return program


def _time_c(*, scenario: Scenario, controller: str, design: ControllerDesign,
            table: np.ndarray, cc: str, cflags: tuple[str, ...], calls: int, repeats: int,
            instructions: bool, real: str = "double") -> dict:
    """Build ``bench_pair.c`` with the ``real`` library and hand code; time them in pairs.

    Returns ``{"library": (ns per run, instructions, checksum), "hand": (…)}``; run r of the
    one and run r of the other are pair r of one process.
    """
    with tempfile.TemporaryDirectory() as tmp:
        program = _build_pair(scenario=scenario, controller=controller, design=design,
                              table=table, cc=cc, cflags=cflags, directory=Path(tmp),
                              real=real)
        run_command([str(program), str(min(calls, 10_000)), "2"])            # warm-up
        stdout = run_command([str(program), str(calls), str(repeats)]).stdout
        pairs = [line.split()[1:] for line in stdout.splitlines() if line.startswith("pair ")]
        sums = {name: float(line.split()[1]) for line in stdout.splitlines()
                for name in ("library", "hand") if line.startswith(f"checksum_{name} ")}
        out: dict = {}
        for i, name in enumerate(("library", "hand")):
            count = (_callgrind_instructions(program, name, (2000, 12000)) if instructions
                     else None)
            out[name] = ([float(p[i]) for p in pairs], count, sums[name])
    return out


def _time_python(*, scenario: Scenario, controller: str, design: ControllerDesign,
                 table: np.ndarray, calls: int) -> tuple[float, float]:
    """ns per step through the Python casadi.Functions and through :func:`numpy_step`."""
    h, sets = _BENCH_H, len(table)
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    n = scenario.flnn.neurons
    s0 = initial_state(scenario, controller)
    D0 = s0[4 + 2 * n:] if controller == "thm2" else np.zeros(DELTA_SIZE)
    kappa = design.kappa1 if controller == "thm2" else design.kappa
    S_W = np.linalg.inv(np.eye(n) + h * kappa * design.F)
    S_D = np.linalg.inv(np.eye(DELTA_SIZE) + h * design.kappa2 * design.Gamma) \
        if controller == "thm2" else np.eye(DELTA_SIZE)
    k_dm = ca.DM(design.constants())      # converted once, as a Python control loop would

    def python_run(count: int) -> float:
        W, D = np.zeros((n, 2)), D0
        start = time.perf_counter()
        for i in range(count):
            x = table[i % sets]
            args = (x[0:2], x[2:4], x[4:6], x[6:8], x[8:10], W, D, k_dm)
            fns.torque(*args)
            dW, dD = fns.adaptation(*args)
            W = W + h * (S_W @ dW.full())
            D = D + h * (S_D @ dD.full().ravel())
        return (time.perf_counter() - start) / count * 1e9

    step = numpy_step(controller=controller, scenario=scenario, design=design)

    def numpy_run(count: int) -> float:
        W, D = np.zeros((n, 2)), D0
        start = time.perf_counter()
        for i in range(count):
            x = table[i % sets]
            _, _, _, W, D = step(x[0:2], x[2:4], x[4:6], x[6:8], x[8:10], W, D, h)
        return (time.perf_counter() - start) / count * 1e9

    python_run(50)
    numpy_run(50)
    return (statistics.median(python_run(calls) for _ in range(3)),
            statistics.median(numpy_run(calls) for _ in range(3)))


M4_CC = "arm-none-eabi-gcc"
"""The cross compiler of :func:`bench_m4_step` (Debian's gcc-arm-none-eabi, with newlib)."""

M4_CFLAGS = ("-std=c99", "-Os", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
             "-mfloat-abi=hard")
"""A Cortex-M4F build: single-precision FPU only, so double arithmetic is software."""

M4_SETS = 16
"""Input sets of the Cortex-M4F harness (the first rows of the host bench's table)."""


def _qemu_instructions(program: Path, *arguments: str) -> int:
    """Guest instructions ``program arguments`` executes under qemu-arm, one per log line.

    ``-singlestep`` makes every translation block one instruction and ``-d exec,nochain``
    logs every block as it runs (chained blocks too), so the lines count executed
    instructions, the skipped ones of an IT block included (a Cortex-M4 spends a cycle on
    those too). An empty environment keeps the guest's stack, and so every count, the same
    from run to run."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "exec.log"
        command = [shutil.which("qemu-arm") or "qemu-arm", "-singlestep", "-d", "exec,nochain",
                   "-D", str(log), str(program), *arguments]
        proc = subprocess.run(command, check=False, capture_output=True, text=True,
                              timeout=600, env={})
        if proc.returncode != 0:
            raise RuntimeError(f"{program.name} {' '.join(arguments)} under qemu-arm: exit "
                               f"{proc.returncode}: {proc.stderr.strip()[-300:]}")
        with log.open("rb") as f:
            return sum(chunk.count(b"Trace ") for chunk in iter(lambda: f.read(1 << 20), b""))


def _m4_build(*, scenario: Scenario, controller: str, design: ControllerDesign, real: str,
              table: np.ndarray, directory: Path) -> tuple[Path, int, int]:
    """Cross-build the ``real`` library's harness; return it and the flash of the library
    object and of the whole program (text + data, bytes)."""
    lib = directory / real
    generate_library(scenario=scenario, out_dir=lib, controllers=(controller,),
                     prefix=DEFAULT_PREFIX, design=design, test_vector_count=1, real=real)
    s0 = initial_state(scenario, controller)
    D0 = s0[4 + 2 * scenario.flnn.neurons:] if controller == "thm2" else np.zeros(DELTA_SIZE)
    write_text(lib / "hand.c", hand_source(scenario=scenario, controller=controller,
                                           design=design, real=real))
    write_text(lib / "hand.h", render("hand.h", real=real, version=__version__,
                                      neurons=str(scenario.flnn.neurons)))
    write_text(lib / "bench_m4.c", render(
        "bench_m4.c", p=DEFAULT_PREFIX, sets=str(len(table)), h=c_real(_BENCH_H, real),
        cid=f"{DEFAULT_PREFIX.upper()}_{controller.upper()}",
        inputs=c_array("bench_inputs", table.ravel(), real=real),
        delta0=c_array("hand_delta0", D0)))
    obj, hand, program = lib / f"{DEFAULT_PREFIX}.o", lib / "hand.o", lib / "bench_m4"
    run_command([M4_CC, *M4_CFLAGS, "-c", "-o", str(obj), str(lib / f"{DEFAULT_PREFIX}.c")])
    run_command([M4_CC, *M4_CFLAGS, "-I", str(lib), "-c", "-o", str(hand), str(lib / "hand.c")])
    run_command([M4_CC, *M4_CFLAGS, "-nostartfiles", "--specs=nosys.specs", "-I", str(lib),
                 "-o", str(program), str(lib / "bench_m4.c"), str(obj), str(hand), "-lm"])
    return program, _flash_bytes(obj), _flash_bytes(program)


def _flash_bytes(path: Path) -> int:
    """text + data of an object or program (``arm-none-eabi-size``, Berkeley format)."""
    line = run_command([M4_CC.replace("gcc", "size"), str(path)]).stdout.splitlines()[1]
    text, data = (int(v) for v in line.split()[:2])
    return text + data


def bench_m4_step(*, scenario: Scenario, controller: str, steps: int = 32,
                  design: ControllerDesign | None = None) -> dict:
    """Instructions per controller step on a Cortex-M4F: the float library against the double
    one and against the same job written by hand in float.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str
        ``thm1`` or ``thm2``.
    steps : int
        Steps counted (1 to 99), cycling through :data:`M4_SETS` input sets.
    design : ControllerDesign or None
        The constants; default the scenario's design.

    Returns
    -------
    dict
        ``name`` (``m4_step_<controller>``), ``value`` (guest instructions per step of the
        float library), ``unit`` (``instr``), ``baseline`` (the double library),
        ``baseline_value``, ``ratio`` (baseline / value), ``flash_library_float`` and
        ``_double`` (bytes of the library object), ``flash_program_float`` and ``_double``
        (the whole harness: library, newlib's libm and libc, libgcc, the input table),
        ``hand_value`` (instructions per step of the same job written by hand in float,
        :func:`hand_source`), ``hand_ratio`` (value / hand_value: ≤ 1 when the generated
        step is as lean), ``hand_ratio_limit``, ``meets_hand``, ``calibration``
        (instructions counted for a loop of 2 · 1000 more, which must be 2000),
        ``checksums`` (the bits of each one's summed torques), ``steps``, ``method``,
        ``compiler``, ``cflags``; NaN values and ``unavailable`` without arm-none-eabi-gcc
        or qemu-arm.

    Raises
    ------
    ValueError
        For ``steps`` outside 1 … 99.
    RuntimeError
        If a harness fails under qemu or a step returns a nonzero status, if the float
        library and the hand code disagree (their summed torques beyond
        :data:`CHECKSUM_RTOL`), or if the calibration loop is not counted exactly.

    Notes
    -----
    Each library is built with :data:`M4_CFLAGS` and linked, with the hand-written code
    (``hand.c``, its own object too), into ``bench_m4.c``, a freestanding harness (no C
    start files; Linux's exit and write system calls), and run by qemu-arm's Linux user
    mode, whose default CPU executes the Thumb-2 and FPv4-SP
    instructions a Cortex-M4F has. The count per step is the difference of the runs with
    ``steps`` and with 0 steps over ``steps``; the instruction count is exact and
    repeatable, not a cycle count (a Cortex-M4 runs most instructions in one cycle, a
    load, a division or a branch in more).
    """
    controller = resolve_controllers((controller,))[0]
    if not 1 <= steps <= 99:
        raise ValueError(f"steps must be in 1 ... 99 (got {steps})")
    name = f"m4_step_{controller}"
    base = {"name": name, "unit": "instr", "steps": steps,
            "baseline": "the double library on the same Cortex-M4F (software double)",
            "method": "qemu-arm -singlestep -d exec,nochain: one log line per executed "
                      "guest instruction; (run of N steps - run of 0 steps) / N",
            "compiler": _compiler_version(M4_CC), "cflags": " ".join(M4_CFLAGS)}
    missing = [t for t in (M4_CC, "qemu-arm") if shutil.which(t) is None]
    if missing:
        return {**base, "value": float("nan"), "baseline_value": float("nan"),
                "ratio": float("nan"), "unavailable": f"needs {' and '.join(missing)}"}
    design = controller_design(scenario) if design is None else design
    table = _bench_inputs(scenario)[:M4_SETS]
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for real in ("float", "double"):
            program, flash_lib, flash_program = _m4_build(
                scenario=scenario, controller=controller, design=design, real=real,
                table=table, directory=Path(tmp))
            result = subprocess.run([shutil.which("qemu-arm") or "qemu-arm", str(program),
                                     f"{steps:02d}"], check=False, capture_output=True,
                                    text=True, timeout=600, env={})
            if result.returncode != 0:
                raise RuntimeError(f"{name} ({real}): the harness exited {result.returncode} "
                                   f"under qemu-arm: {result.stdout.strip()}")
            count = (_qemu_instructions(program, f"{steps:02d}")
                     - _qemu_instructions(program, "00")) / steps
            out[real] = (count, flash_lib, flash_program, result.stdout.split()[1])
            if real == "float":
                hand = subprocess.run([shutil.which("qemu-arm") or "qemu-arm", str(program),
                                       f"{steps:02d}", "hand"], check=False,
                                      capture_output=True, text=True, timeout=600, env={})
                if hand.returncode != 0:
                    raise RuntimeError(f"{name}: the hand-written code exited "
                                       f"{hand.returncode} under qemu-arm: {hand.stdout.strip()}")
                hand_count = (_qemu_instructions(program, f"{steps:02d}", "hand")
                              - _qemu_instructions(program, "00", "hand")) / steps
                hand_checksum = hand.stdout.split()[1]
        calibration = (_qemu_instructions(program, "c2000")
                       - _qemu_instructions(program, "c1000"))
    if calibration != 2000:
        raise RuntimeError(f"{name}: qemu-arm counted {calibration} instructions for a loop "
                           "of 2000: the counting method does not hold here")
    sums = [struct.unpack(">f", bytes.fromhex(v))[0] for v in (out["float"][3], hand_checksum)]
    if not abs(sums[0] - sums[1]) <= CHECKSUM_RTOL["float"] * abs(sums[1]):
        raise RuntimeError(f"{name}: the library and the hand-written code disagree "
                           f"(summed torques {sums[0]!r}, {sums[1]!r})")
    return {**base, "value": out["float"][0], "baseline_value": out["double"][0],
            "ratio": out["double"][0] / out["float"][0],
            "hand_value": hand_count, "hand_ratio": out["float"][0] / hand_count,
            "hand_ratio_limit": HAND_RATIO_LIMIT,
            "meets_hand": bool(out["float"][0] / hand_count <= HAND_RATIO_LIMIT),
            "hand_baseline": "the library's job written by hand in float (hand.c), the same "
                             "harness, compiler and flags",
            "flash_library_float": out["float"][1], "flash_library_double": out["double"][1],
            "flash_program_float": out["float"][2], "flash_program_double": out["double"][2],
            "calibration": calibration,
            "checksums": {"float": out["float"][3], "double": out["double"][3],
                          "hand_float": hand_checksum}}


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
    from .tune.search import bench_iteration

    return bench_iteration(scenario=scenario)


def _sil_loop(*, scenario: Scenario) -> dict:
    """``sil_loop``: :func:`flnn_sym.sil.bench_loop` (20 s at 1 kHz against MuJoCo)."""
    from .sil import bench_loop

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

    from .proof import proof_set, store
    from .verify.pipeline import EPS_RTOL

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
            value, proof = _median_time(lambda: store.proved_eps_N(ps, W + 1e-6), runs)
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
