"""The C controller step of ``flnn-sym bench``: the generated library against hand-written C,
the Python function and NumPy, on gcc and clang, double and float, and on a Cortex-M4F."""

from __future__ import annotations

import os
import platform
import re
import shutil
import statistics
import struct
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from flnn_sym import __version__
from flnn_sym.codegen.build import CompileError, run_command
from flnn_sym.codegen.config import real_bits
from flnn_sym.codegen.kernels import kernel_functions
from flnn_sym.codegen.library import generate_library
from flnn_sym.codegen.limits import PlausibilityLimits, default_limits
from flnn_sym.codegen.literals import c_array, c_real
from flnn_sym.codegen.names import DEFAULT_PREFIX, resolve_controllers
from flnn_sym.codegen.render import render
from flnn_sym.codegen.vectors import TEST_VECTOR_SEED
from flnn_sym.design.controller import (
    DELTA_SIZE,
    ControllerDesign,
    controller_design,
    controller_functions,
    initial_state,
)
from flnn_sym.files import write_text
from flnn_sym.scenario import RobotParams, Scenario
from flnn_sym.trajectory import trajectory_function

__all__ = ["TARGET_STEP_NS", "HAND_RATIO_LIMIT", "CHECKSUM_RTOL", "numpy_step", "hand_source",
           "bench_c_step", "bench_m4_step"]

TARGET_STEP_NS = 150.0
"""Target for one C controller step (torque + adaptation) on a 2-core CI machine. [ns]"""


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
