"""Building and running a generated library: gcc, the test driver, the fixed-step example.

:func:`compile_library` compiles with ``subprocess.run`` (never a shell string);
:func:`run_test_vectors` and :func:`fixed_step_difference` check the result against Python.
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..design.controller import (
    ControllerDesign,
    controller_design,
    controller_functions,
    initial_state,
)
from ..scenario import Scenario
from .library import manifest_prefix
from .names import CodegenError, resolve_controllers
from .sources import EXAMPLE_RATE

__all__ = ["GCC_WARNINGS", "CLANG_WARNINGS", "STRICT_CFLAGS", "SANITIZE_FLAGS", "CompileError",
           "CompiledLibrary", "run_command", "compile_library", "run_test_vectors",
           "fixed_step_difference"]

GCC_WARNINGS = ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow",
                "-Wdouble-promotion", "-Wcast-qual", "-Wcast-align", "-Wstrict-prototypes",
                "-Wmissing-prototypes", "-Wmissing-declarations", "-Wundef", "-Wfloat-equal",
                "-Wswitch-default", "-Wformat=2", "-Wnull-dereference", "-Wduplicated-cond",
                "-Wduplicated-branches", "-Wlogical-op", "-Wjump-misses-init",
                "-Wredundant-decls", "-Wbad-function-cast", "-Wold-style-definition", "-Wvla",
                "-Wwrite-strings", "-Werror")
"""The documented warning set for gcc: every shipped C file (the library, CasADi's
``<prefix>_casadi.c`` and ``<prefix>_plant.c``, the example, the test driver) compiles
without a warning under it, in double and float, for x86-64 and for ARMv7-M."""

CLANG_WARNINGS = ("-Weverything", "-Werror")
"""The documented warning set for clang: every warning clang has, none excepted."""

STRICT_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion",
                 "-Wshadow", "-Wdouble-promotion", "-Werror")
"""The flags the tests build the library, the example and the test driver with (gcc and
clang); the full warning sets are :data:`GCC_WARNINGS` and :data:`CLANG_WARNINGS`."""

SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                  "-fno-omit-frame-pointer", "-g")
"""AddressSanitizer and UndefinedBehaviorSanitizer; any report aborts the program."""


class CompileError(RuntimeError):
    """The C compiler (or a generated program) failed; the message holds its output.

    Parameters
    ----------
    command : list of str
        The command that failed.
    output : str
        Its standard error and output.

    Notes
    -----
    Raised instead of ``subprocess.CalledProcessError`` so that the compiler's messages
    reach the user (and pytest's report).
    """

    def __init__(self, command: list[str], output: str) -> None:
        self.command = command
        self.output = output
        super().__init__(f"command failed: {' '.join(command)}\n{output}")


@dataclass(frozen=True)
class CompiledLibrary:
    """The programs :func:`compile_library` built.

    Parameters
    ----------
    build_dir : Path
        Where they are.
    prefix : str
        The library's prefix.
    example : Path
        ``main.c``: the fixed-step example.
    test_vectors : Path
        ``test_vectors.c``: the check against ``test_vectors.csv``.
    shared : Path or None
        ``lib<prefix>.so`` (the API, and CasADi's ``<prefix>_casadi.c`` with its exported
        kernels for ``casadi.external``), when asked for.

    Notes
    -----
    The object ``<prefix>.o`` is in ``build_dir`` too.
    """

    build_dir: Path
    prefix: str
    example: Path
    test_vectors: Path
    shared: Path | None


def run_command(command: list[str], *, cwd: Path | None = None, env: dict | None = None,
                timeout: float = 600.0) -> subprocess.CompletedProcess:
    """Run ``command`` (no shell), capturing its output; a failure raises :class:`CompileError`.

    Parameters
    ----------
    command : list of str
        Program and arguments.
    cwd : Path or None
        Working directory.
    env : dict or None
        Environment.
    timeout : float
        Seconds before it is killed. [s]

    Returns
    -------
    subprocess.CompletedProcess
        With ``stdout`` and ``stderr`` as text.

    Raises
    ------
    CompileError
        On a nonzero exit status, with the program's output.

    Notes
    -----
    ``subprocess.run([...], check=True)`` (STYLE 6), never a shell string.
    """
    try:
        return subprocess.run(command, check=True, capture_output=True, text=True, cwd=cwd,
                              env=env, timeout=timeout)
    except subprocess.CalledProcessError as exc:
        raise CompileError(command, (exc.stderr or "") + (exc.stdout or "")) from exc


def compile_library(*, library_dir: str | Path, build_dir: str | Path | None = None,
                    cc: str = "gcc", cflags: tuple[str, ...] = STRICT_CFLAGS,
                    ldflags: tuple[str, ...] = (), shared: bool = False) -> CompiledLibrary:
    """Compile a generated library, its example and its test driver with ``cc``.

    Parameters
    ----------
    library_dir : str or Path
        An output of :func:`generate_library`.
    build_dir : str or Path or None
        Where the programs go; default ``library_dir/build``.
    cc : str
        The C compiler.
    cflags : tuple of str
        Compiler flags; default :data:`STRICT_CFLAGS` (warnings are errors).
    ldflags : tuple of str
        Extra link flags (e.g. the sanitizers).
    shared : bool
        Also build ``lib<prefix>.so`` with ``-fPIC`` from ``<prefix>.c`` and CasADi's
        ``<prefix>_casadi.c`` (whose kernels ``casadi.external`` loads).

    Returns
    -------
    CompiledLibrary
        The programs.

    Raises
    ------
    CompileError
        With the compiler's output.

    Notes
    -----
    ``subprocess.run([...], check=True)``, one compiler call per program, no shell; the
    ``Makefile`` does the same with ``make``.
    """
    src = Path(library_dir).resolve()
    prefix = manifest_prefix(src)
    if prefix is None:
        raise CodegenError("library_dir", f"{src} is not a flnn-sym codegen output")
    build = Path(build_dir) if build_dir is not None else src / "build"
    build.mkdir(parents=True, exist_ok=True)
    build = build.resolve()
    obj = build / f"{prefix}.o"
    run_command([cc, *cflags, "-I", str(src), "-c", str(src / f"{prefix}.c"), "-o", str(obj)])
    programs = {}
    for name, source in (("example", "main.c"), ("test_vectors", "test_vectors.c")):
        programs[name] = build / name
        run_command([cc, *cflags, *ldflags, "-I", str(src), "-o", str(programs[name]),
                     str(src / source), str(obj), "-lm"])
    lib = None
    if shared:
        lib = build / f"lib{prefix}.so"
        casadi_obj = build / f"{prefix}_casadi.o"
        run_command([cc, *cflags, "-fPIC", "-I", str(src), "-c",
                     str(src / f"{prefix}_casadi.c"), "-o", str(casadi_obj)])
        run_command([cc, *cflags, *ldflags, "-fPIC", "-shared", "-I", str(src), "-o", str(lib),
                     str(src / f"{prefix}.c"), str(casadi_obj), "-lm"])
    return CompiledLibrary(build_dir=build, prefix=prefix, example=programs["example"],
                           test_vectors=programs["test_vectors"], shared=lib)


def run_test_vectors(*, executable: str | Path, csv: str | Path, rtol: float | None = None,
                     env: dict | None = None) -> dict:
    """Run the generated test driver on a CSV of test vectors.

    Parameters
    ----------
    executable : str or Path
        The compiled ``test_vectors``.
    csv : str or Path
        Rows from :func:`write_test_vectors`.
    rtol : float or None
        One relative tolerance for every quantity; None: the driver's own, per quantity
        (1e-12 each in double, the derived bounds in float).
    env : dict or None
        Environment (e.g. sanitizer options).

    Returns
    -------
    dict
        ``returncode``, ``rows``, ``max_rel_error`` (quantity → largest relative error),
        ``rtol`` (quantity → the tolerance the driver applied), ``api_failures``,
        ``status_failures``, ``value_failures``, ``stdout``, ``stderr``.

    Notes
    -----
    Does not raise on a failed check: the caller asserts on the numbers.
    """
    command = [str(executable), str(csv)] + ([] if rtol is None else [repr(float(rtol))])
    proc = subprocess.run(command, check=False, capture_output=True, text=True, env=env,
                          timeout=600)
    out = {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr,
           "max_rel_error": {}, "rtol": {}}
    for line in proc.stdout.splitlines():
        parts = line.split()
        if parts[:1] == ["max_rel_error"] and len(parts) == 4:
            out["max_rel_error"][parts[1]] = float(parts[2])
            out["rtol"][parts[1]] = float(parts[3])
        elif line.startswith("rows:"):
            out["rows"] = int(parts[1])
        elif line.startswith("api contract:"):
            out["api_failures"] = int(parts[2])
        elif line.startswith("status failures:"):
            out["status_failures"] = int(parts[2])
        elif line.startswith("value failures:"):
            out["value_failures"] = int(parts[2])
    return out


def fixed_step_difference(*, scenario: Scenario, controller: str, example: str | Path,
                          design: ControllerDesign | None = None,
                          rate: float = EXAMPLE_RATE) -> dict:
    """Compare the C example's 1 kHz loop with the continuous closed loop (CVODES).

    Parameters
    ----------
    scenario : Scenario
        The scenario the library was generated from.
    controller : str
        ``thm1`` or ``thm2``.
    example : str or Path
        The compiled example.
    design : ControllerDesign or None
        The constants; default the scenario's design.
    rate : float
        Loop rate passed to the example. [Hz]

    Returns
    -------
    dict
        ``samples``, ``h``, ``max_abs_e_difference``, ``max_abs_de_difference`` (largest
        |C − continuous| over both joints and every sample), ``max_abs_e_continuous``,
        ``final_e_c``, ``final_e_continuous``, ``tail_max_e_c``, ``tail_max_e_continuous``
        (max |e| over the last quarter of the horizon).

    Notes
    -----
    The reference integrates ``controller_functions(...).rhs(t, s, p, d, k)`` (controller
    acting continuously) with CVODES at the scenario's rtol and atol, with p the true arm,
    d = 1 and s(0) from :func:`flnn_sym.design.controller.initial_state`, and samples it at the
    example's instants. The difference is the sampled controller's zero-order hold and the
    semi-implicit step (both O(h)) and, where the sampled loop is too slow for the
    robustifying term's gain (Theorem 1 at 1 kHz), its chattering; the RK4 plant error is
    O(h⁴).
    """
    controller = resolve_controllers((controller,))[0]
    design = controller_design(scenario) if design is None else design
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "trajectory.csv"
        run_command([str(example), controller, str(csv), repr(float(rate))])
        data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    times = data[:, 0]
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    s = ca.SX.sym("s", fns.state_size)
    t = ca.SX.sym("t")
    p, d, k = scenario.robot_true.vector(), np.ones(2), design.constants()
    sim = scenario.simulation
    dae = {"x": s, "t": t, "ode": fns.rhs(t, s, ca.DM(p), ca.DM(d), ca.DM(k))}
    opts = {"abstol": sim.atol, "reltol": sim.rtol, "max_num_steps": 1_000_000}
    integ = ca.integrator(f"flnn_{controller}_reference", "cvodes", dae, 0.0,
                          times[1:].tolist(), opts)
    s0 = initial_state(scenario, controller)
    states = np.hstack([s0[:, None], np.array(integ(x0=s0)["xf"])])
    outputs = fns.outputs.map(times.size)(times[None, :], states, p, d, k)
    e_ref, de_ref = np.array(outputs[0]), np.array(outputs[1])
    e_c, de_c = data[:, 1:3].T, data[:, 3:5].T
    tail = times >= 0.75 * times[-1]
    return {
        "samples": int(times.size), "h": float(times[1] - times[0]),
        "max_abs_e_difference": float(np.abs(e_c - e_ref).max()),
        "max_abs_de_difference": float(np.abs(de_c - de_ref).max()),
        "max_abs_e_continuous": float(np.abs(e_ref).max()),
        "final_e_c": e_c[:, -1].tolist(), "final_e_continuous": e_ref[:, -1].tolist(),
        "tail_max_e_c": float(np.abs(e_c[:, tail]).max()),
        "tail_max_e_continuous": float(np.abs(e_ref[:, tail]).max()),
    }
