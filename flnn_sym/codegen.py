"""C code generation: a real-time controller library from the verified CasADi functions.

:func:`generate_library` writes a self-contained C99 library for Theorem 1 and/or Theorem 2:

- ``<prefix>_casadi.c`` / ``.h``: written by CasADi's ``CodeGenerator`` from the same
  ``casadi.Function`` objects that :mod:`flnn_sym.controller` builds and the derivation
  verifies. Per controller: ``<prefix>_<c>_torque`` and ``<prefix>_<c>_adaptation`` (the
  verified functions, generic in the constants ``k``), ``<prefix>_<c>_law`` (both fused,
  common subexpressions shared, the design's structural zeros of ``k`` compiled out),
  ``<prefix>_<c>_leakage`` ((I + hL)⁻¹ of the adaptation step, L from CasADi's AD of the
  adaptation law) and ``<prefix>_<c>_update`` (the step itself);
- ``<prefix>.h`` / ``<prefix>.c``: a small wrapper written by this module, the API a control
  loop calls (``<prefix>_init``, ``<prefix>_torque``, ``<prefix>_step``): a state struct, no
  dynamic allocation, no mutable globals, libm only, the design constants as ``static
  const`` arrays and listed, with the scenario name, in the header comment;
- ``main.c`` with ``<prefix>_plant.c`` / ``.h`` (CasADi: the arm's forward dynamics and the
  trajectory): an example that runs the default scenario's controller at 1 kHz against the
  simulated true arm (RK4) and prints the tracking errors;
- ``test_vectors.c`` and ``test_vectors.csv``: inputs and the Python functions' outputs, and a
  driver that checks the library against them (``make check``);
- ``Makefile``, ``CMakeLists.txt``, ``README.md``, ``scenario.toml`` and ``manifest.json``.

:func:`compile_library` builds it with gcc (``subprocess.run``, never a shell string);
:func:`run_test_vectors` and :func:`fixed_step_difference` check the result against Python;
:func:`bench_c_step` times one controller step in C against the same step through the Python
``casadi.Function`` and through plain NumPy (the ``c_step_thm1`` / ``c_step_thm2`` entries of
``flnn-sym bench``).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from string import Template

import casadi as ca
import numpy as np

from . import __version__
from .controller import (
    DELTA_SIZE,
    ControllerDesign,
    controller_design,
    controller_functions,
    initial_state,
)
from .dynamics import model_functions
from .files import replace_directory, write_json, write_text
from .scenario import PARAM_NAMES, RobotParams, Scenario, ScenarioError, scenario_to_toml
from .trajectory import trajectory_function

__all__ = [
    "CODEGEN_CONTROLLERS",
    "DEFAULT_PREFIX",
    "C_KEYWORDS",
    "STRICT_CFLAGS",
    "SANITIZE_FLAGS",
    "EXAMPLE_RATE",
    "TARGET_STEP_NS",
    "STATUS_CODES",
    "CodegenError",
    "CompileError",
    "KernelFunctions",
    "CompiledLibrary",
    "validate_c_identifier",
    "kernel_functions",
    "generate_library",
    "write_test_vectors",
    "compile_library",
    "run_test_vectors",
    "fixed_step_difference",
    "numpy_step",
    "bench_c_step",
]

CODEGEN_CONTROLLERS = ("thm1", "thm2")
"""Controllers the library can contain: Theorem 1 and Theorem 2."""

DEFAULT_PREFIX = "flnn"
"""Default prefix of every generated C symbol (STYLE 5: ``flnn_<stage>_<quantity>``)."""

C_KEYWORDS = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef
    union unsigned void volatile while _Bool _Complex _Imaginary _Alignas _Alignof _Atomic
    _Generic _Noreturn _Static_assert _Thread_local alignas alignof bool constexpr false
    nullptr static_assert thread_local true typeof typeof_unqual _BitInt _Decimal32 _Decimal64
    _Decimal128
""".split())
"""Keywords of C99, C11, C17 and C23."""

STRICT_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
"""The flags the library, the example and the test driver must compile cleanly with."""

SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                  "-fno-omit-frame-pointer", "-g")
"""AddressSanitizer and UndefinedBehaviorSanitizer; any report aborts the program."""

EXAMPLE_RATE = 1000.0
"""Sample rate of the example's fixed-step loop. [Hz]"""

TARGET_STEP_NS = 150.0
"""Target for one controller step (torque + adaptation) on a 2-core CI machine. [ns]"""

STATUS_CODES = {"OK": 0, "ERR_ARGUMENT": 1, "ERR_NONFINITE_INPUT": 2,
                "ERR_NONFINITE_OUTPUT": 3, "ERR_NO_TORQUE": 4}
"""Status codes of the C API (``<PREFIX>_OK`` … ``<PREFIX>_ERR_NO_TORQUE``)."""

_CONTROLLER_IDS = {"thm1": 1, "thm2": 2}
_MANIFEST = "manifest.json"
_GENERATOR = "flnn-sym codegen"
_TEST_VECTOR_SEED = 20010601
_TEST_VECTOR_COUNT = 48
_MAX_PREFIX = 32
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_SCENARIO_NAME = re.compile(r"[A-Za-z0-9_-]+\Z")


class CodegenError(ValueError):
    """A name or an option cannot become C. ``str(err)`` is one line naming it and the rule.

    Parameters
    ----------
    field : str
        What was given, e.g. ``prefix``.
    rule : str
        The rule it breaks.

    Notes
    -----
    The command line turns it into ``UsageError`` (exit code 2) naming the option.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"{field} {rule}")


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


# --------------------------------------------------------------------------- names
def validate_c_identifier(name: object, *, field: str = "prefix") -> str:
    """Check that ``name`` may start every generated C symbol.

    Parameters
    ----------
    name : object
        The candidate, e.g. the ``--prefix`` or a controller name.
    field : str
        What it is, for the message.

    Returns
    -------
    str
        ``name``, unchanged.

    Raises
    ------
    CodegenError
        When it is not a valid, unreserved C identifier.

    Notes
    -----
    Rules: ASCII letters, digits and ``_``, not starting with a digit; not a keyword of C99
    to C23 (:data:`C_KEYWORDS`); not starting or ending with ``_`` and without ``__``
    (a leading underscore is reserved to the implementation, ``__`` to C++, and a trailing
    one would make ``__`` in the generated names); not starting with ``casadi`` (the
    namespace of CasADi's own generated symbols); at most 32 characters.
    """
    if not isinstance(name, str) or not name:
        raise CodegenError(field, f"must be a non-empty C identifier (got {name!r})")
    if not _IDENTIFIER.match(name):
        raise CodegenError(field, f"must be a C identifier: ASCII letters, digits and '_', "
                                  f"not starting with a digit (got {name!r})")
    if name in C_KEYWORDS:
        raise CodegenError(field, f"must not be a C keyword (got {name!r})")
    if name.startswith("_") or name.endswith("_") or "__" in name:
        raise CodegenError(field, f"must not start or end with '_' or contain '__', which "
                                  f"are reserved in C and C++ (got {name!r})")
    if name.lower().startswith("casadi"):
        raise CodegenError(field, f"must not start with 'casadi', the namespace of CasADi's "
                                  f"generated symbols (got {name!r})")
    if len(name) > _MAX_PREFIX:
        raise CodegenError(field, f"must have at most {_MAX_PREFIX} characters "
                                  f"(got {len(name)})")
    return name


def _check_scenario_name(scenario: Scenario) -> None:
    if not _SCENARIO_NAME.match(scenario.name):
        raise ScenarioError("name", f"must be a word of letters, digits, - and _ to appear in "
                                    f"generated C (got {scenario.name!r})")


def _controllers(controllers: tuple[str, ...] | list[str] | str) -> tuple[str, ...]:
    if isinstance(controllers, str):
        controllers = CODEGEN_CONTROLLERS if controllers == "all" else (controllers,)
    out = tuple(dict.fromkeys(controllers))
    if not out or any(c not in CODEGEN_CONTROLLERS for c in out):
        raise CodegenError("controller", f"must be one of {', '.join(CODEGEN_CONTROLLERS)} "
                                         f"or all (got {controllers!r})")
    for c in out:
        validate_c_identifier(c, field="controller")
    return tuple(c for c in CODEGEN_CONTROLLERS if c in out)


# --------------------------------------------------------------------------- kernels
@dataclass(frozen=True)
class KernelFunctions:
    """The CasADi functions of one controller that go into the C library.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    torque, adaptation : casadi.Function
        The verified functions of :func:`flnn_sym.controller.controller_functions`, renamed
        ``<prefix>_<controller>_torque`` / ``_adaptation``; generic in ``k``.
    law : casadi.Function
        ``(q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat, k) -> (tau, u_c, f_hat, dW_hat,
        dDelta_hat)``: both, fused, with the design's structural zeros of ``k`` compiled out.
    leakage : casadi.Function
        ``(h, k) -> (S_W, S_Delta)``: S = (I + h L)⁻¹ per block, L = −∂(derivative)/∂(state)
        of the adaptation law (its diagonal blocks).
    update : casadi.Function
        ``(h, W_hat, Delta_hat, dW_hat, dDelta_hat, S_W, S_Delta) -> (W_hat_next,
        Delta_hat_next)``: the semi-implicit Euler step.

    Notes
    -----
    All five are SX functions; :meth:`all` lists them in code generation order.
    """

    controller: str
    torque: ca.Function
    adaptation: ca.Function
    law: ca.Function
    leakage: ca.Function
    update: ca.Function

    def all(self) -> tuple[ca.Function, ...]:
        """Return the five functions in code generation order.

        Returns
        -------
        tuple of casadi.Function
            torque, adaptation, law, leakage, update.

        Notes
        -----
        The wrapper calls law, leakage and update.
        """
        return (self.torque, self.adaptation, self.law, self.leakage, self.update)


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """The same SX expression graph under another name."""
    inputs = fn.sx_in()
    return ca.Function(name, inputs, fn.call(inputs), fn.name_in(), fn.name_out())


def kernel_functions(*, controller: str, scenario: Scenario, design: ControllerDesign,
                     prefix: str = DEFAULT_PREFIX) -> KernelFunctions:
    """Build the functions of ``controller`` that the C library contains.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    scenario : Scenario
        Network and trajectory (fix the function structure).
    design : ControllerDesign
        The constants; only their zero pattern shapes ``law`` and ``leakage``.
    prefix : str
        C prefix (:func:`validate_c_identifier`).

    Returns
    -------
    KernelFunctions
        torque, adaptation, law, leakage, update.

    Raises
    ------
    ValueError
        If the adaptation law were not affine in Ŵ, Δ̂ with a constant leakage (it is, for
        (12), (26) and (27); the check guards against a changed law).

    Notes
    -----
    ``law`` evaluates the verified ``torque`` and ``adaptation`` on the same symbols with
    every entry of ``k`` that is exactly zero in ``design`` replaced by a structural zero
    (F, P and Γ are mostly zero in the default design), then shares common subexpressions
    (``casadi.cse``): the nonzero constants are still read from ``k``. The leakage
    L = blockdiag(−∂Ŵ̇/∂Ŵ, −∂Δ̂̇/∂Δ̂) = blockdiag(I₂ ⊗ κF, κ₂Γ) comes from CasADi's AD of the
    same adaptation function.
    """
    validate_c_identifier(prefix)
    controller = _controllers((controller,))[0]
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    torque = _renamed(fns.torque, f"{prefix}_{controller}_torque")
    adaptation = _renamed(fns.adaptation, f"{prefix}_{controller}_adaptation")
    inputs = fns.torque.sx_in()
    names_in = fns.torque.name_in()
    k = inputs[-1]
    k_values = design.constants()
    k_pattern = ca.vertcat(*[k[i] if k_values[i] != 0 else ca.SX(0)
                             for i in range(k_values.size)])
    args = list(inputs[:-1]) + [k_pattern]
    outs = ca.cse(list(fns.torque.call(args)) + list(fns.adaptation.call(args)))
    law = ca.Function(f"{prefix}_{controller}_law", inputs, outs, names_in,
                      list(fns.torque.name_out()) + list(fns.adaptation.name_out()))

    dW, dDelta = outs[3], outs[4]
    W_hat, Delta_hat = inputs[5], inputs[6]
    J_W = ca.jacobian(ca.vec(dW), ca.vec(W_hat))
    J_Delta = ca.jacobian(dDelta, Delta_hat)
    signals = ca.vertcat(*[ca.vec(x) for x in inputs[:-1]])
    if ca.depends_on(J_W, signals) or ca.depends_on(J_Delta, signals):
        raise ValueError(f"{controller}: the adaptation leakage depends on the signals; the "
                         "semi-implicit step needs a law affine in W_hat and Delta_hat")
    h = ca.SX.sym("h")
    S_W = ca.solve(ca.SX.eye(J_W.shape[0]) - h * J_W, ca.SX.eye(J_W.shape[0]))
    S_Delta = ca.solve(ca.SX.eye(DELTA_SIZE) - h * J_Delta, ca.SX.eye(DELTA_SIZE))
    leakage = ca.Function(f"{prefix}_{controller}_leakage", [h, k], [S_W, S_Delta],
                          ["h", "k"], ["S_W", "S_Delta"])

    n = scenario.flnn.neurons
    W_u, D_u = ca.SX.sym("W_hat", n, 2), ca.SX.sym("Delta_hat", DELTA_SIZE)
    dW_u, dD_u = ca.SX.sym("dW_hat", n, 2), ca.SX.sym("dDelta_hat", DELTA_SIZE)
    S_W_u = ca.SX.sym("S_W", S_W.sparsity())
    S_D_u = ca.SX.sym("S_Delta", S_Delta.sparsity())
    W_next = W_u + h * ca.reshape(ca.mtimes(S_W_u, ca.vec(dW_u)), n, 2)
    D_next = D_u + h * ca.mtimes(S_D_u, dD_u)
    update = ca.Function(f"{prefix}_{controller}_update",
                         [h, W_u, D_u, dW_u, dD_u, S_W_u, S_D_u], [W_next, D_next],
                         ["h", "W_hat", "Delta_hat", "dW_hat", "dDelta_hat", "S_W", "S_Delta"],
                         ["W_hat_next", "Delta_hat_next"])
    return KernelFunctions(controller=controller, torque=torque, adaptation=adaptation,
                           law=law, leakage=leakage, update=update)


# --------------------------------------------------------------------------- numbers in C
def _c_double(value: float) -> str:
    """A C double literal that reads back to exactly ``value``."""
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"cannot bake a non-finite constant into C: {value}")
    text = repr(value)
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def _fmt(value: float) -> str:
    return repr(float(value))


def _matrix_text(mat: np.ndarray) -> str:
    mat = np.asarray(mat, dtype=float)
    if mat.ndim == 1:
        return "[" + ", ".join(_fmt(v) for v in mat) + "]"
    if np.array_equal(mat, np.diag(np.diag(mat))):
        diag = np.diag(mat)
        if np.all(diag == diag[0]):
            return f"{_fmt(diag[0])} * I{mat.shape[0]}"
        return "diag(" + ", ".join(_fmt(v) for v in diag) + ")"
    return "[" + "; ".join(", ".join(_fmt(v) for v in row) for row in mat) + "]"


def _comment_safe(text: str) -> str:
    text = "".join(c if 32 <= ord(c) < 127 else "?" for c in text)
    return text.replace("*/", "* /")


def _constants_comment(design: ControllerDesign) -> list[str]:
    """Lines naming every constant, its value, its place in k and its role, for the header."""
    layout, values = design.layout, design.layout.unpack(design.constants())
    notes = {"kp": "k_p of (4)", "kv": "k_v of (4)", "P": "A'P + PA = -Q, (12)",
             "c0": "certified >= ||I - M^-1||_F, (11)",
             "m": "certified <= lambda_min(M^-1), (11)",
             "F": "adaptation gain of (12), (26)", "kappa": "kappa of (12)",
             "nu": "nu of (10), (25)",
             "p0": "nominal arm of (4): " + ", ".join(PARAM_NAMES),
             "kappa1": "kappa_1 of (26)", "kappa2": "kappa_2 of (27)", "Gamma": "Gamma of (27)"}
    lines, start = [], 0
    for name, (r, c) in layout.shapes().items():
        v = values[name]
        where = f"k[{start}]" if r * c == 1 else f"k[{start}..{start + r * c - 1}]"
        lines.append(f"{name}: {notes[name]}; {where}")
        if (r, c) == (1, 1):
            lines[-1] = f"{name} = {_fmt(v)}    ({notes[name]}; {where})"
        elif c == 1 or np.array_equal(v, np.diag(np.diag(v))):
            lines.append(f"    = {_matrix_text(v)}")
        else:
            lines.extend(f"    [{', '.join(_fmt(x) for x in row)}]" for row in v)
        start += r * c
    return lines


def _c_array(name: str, values: np.ndarray, *, groups: list[tuple[str, int]] | None = None,
             indent: str = "    ") -> str:
    values = np.asarray(values, dtype=float).ravel()
    if groups is None:
        groups = [("", values.size)]
    body, start = [], 0
    for label, count in groups:
        chunk = [_c_double(v) for v in values[start:start + count]]
        rows = [", ".join(chunk[i:i + 6]) for i in range(0, len(chunk), 6)]
        if label:
            body.append(f"{indent}/* {label} */")
        body.extend(f"{indent}{row}," for row in rows)
        start += count
    return f"static const double {name}[{values.size}] = {{\n" + "\n".join(body) + "\n};"


def _sizes_from_header(header: str, name: str) -> dict[str, int]:
    out = {}
    for key in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"):
        match = re.search(rf"#define {re.escape(name)}_{key} (\d+)", header)
        if match is None:
            raise RuntimeError(f"generated header has no {name}_{key}")
        out[key] = int(match.group(1))
    return out


# --------------------------------------------------------------------------- C templates
_HEADER = Template(r"""/* ${p}.h -- the robust FLNN computed-torque controller of Bai, Fang and
 * Ge (2001) for a real-time control loop.
 *
 * Generated by flnn-sym ${version} (`flnn-sym codegen`) from scenario "${scenario}":
 *   ${description}
 * Do not edit; regenerate instead. The numerical kernels in ${p}_casadi.c are written by
 * CasADi's CodeGenerator from the casadi.Functions that flnn-sym derives and verifies.
 *
 * CONTROLLERS
${controller_lines}
 *
 * USE (one state per controller instance; any number of instances per process)
 *
 *     ${p}_state ctl;
 *     ${p}_init(&ctl, ${first_id});
 *     every sample period h, at time t:
 *         status = ${p}_torque(&ctl, t, q, dq, q_d, dq_d, ddq_d, tau);
 *         send tau to the drives (tau is zero when status != ${P}_OK);
 *         ${p}_step(&ctl, h);               (advances W_hat, Delta_hat to t + h)
 *
 * SIGNALS AND UNITS (SI): q, dq: measured joint angles [rad] and velocities [rad/s] (q1 from
 * the horizontal); q_d, dq_d, ddq_d: desired angles, velocities, accelerations; tau: joint
 * torques [N m]; t, h: time and sample period [s]. Every vector has 2 entries (joint 1, 2).
 * t is recorded in the state (state->t) and not used by the law, which is time invariant.
 *
 * STATUS (every function returns one)
 *   ${P}_OK (0)                  success.
 *   ${P}_ERR_ARGUMENT (1)        a NULL pointer, an unknown controller, or h not finite and
 *                                > 0. Nothing changes (tau_out, if not NULL, is zero).
 *   ${P}_ERR_NONFINITE_INPUT (2) t, q, dq, q_d, dq_d or ddq_d holds a NaN or an infinity:
 *                                tau_out = 0 and the adaptation is frozen (the next
 *                                ${p}_step returns ${P}_ERR_NO_TORQUE and changes nothing).
 *   ${P}_ERR_NONFINITE_OUTPUT (3) from ${p}_torque: finite inputs gave a non-finite torque
 *                                (overflow): tau_out = 0, adaptation frozen as above;
 *                                from ${p}_step: W_hat or Delta_hat would become
 *                                non-finite (e.g. a non-finite derivative): not committed.
 *   ${P}_ERR_NO_TORQUE (4)       ${p}_step without a successful ${p}_torque since the last
 *                                step: nothing changes.
 * A zero torque is not a safe state for every arm (a loaded arm falls under gravity): the
 * caller's safety layer (brakes, a fallback controller) must act on any nonzero status.
 * Do not compile with -ffast-math: the non-finite checks need IEEE arithmetic (an #error
 * says so).
 *
 * ADAPTATION STEP (${p}_step): semi-implicit (linearly implicit) Euler,
 *     z+ = z + h (I + h L)^-1 dz,    z = (vec W_hat, Delta_hat),
 * dz the adaptation law ((12), or (26) and (27)) evaluated by the last ${p}_torque at the
 * sampled signals, and L = blockdiag(kappa F (x) I2, kappa2 Gamma) the sigma-modification
 * leakage (kappa1 for Theorem 2), obtained by CasADi's AD as minus the diagonal blocks of
 * the law's Jacobian. It is the leakage taken implicitly and the excitation explicitly:
 * (I + h kappa F) W_hat+ = W_hat + h F phi x'PB. Why this scheme:
 *   1. The leakage is what keeps W_hat (and Delta_hat) bounded in Theorems 1 and 2. Taken
 *      implicitly it contracts for every h > 0 (eigenvalues 1/(1 + h kappa lambda_i(F)) in
 *      (0, 1)); explicit Euler and RK2 grow without bound once h > 2/(kappa lambda_max(F)),
 *      so a high learning gain or a slow loop could destabilise them.
 *   2. With a diagonal Gamma, Delta_hat stays >= 0 for every h (it estimates bounds).
 *   3. The signals and the torque are held over the period (zero-order hold), so the
 *      sampled loop is first order in h whatever the integrator: RK2 would evaluate the law
 *      twice per period for no gain in accuracy.
 *   4. (I + h L)^-1 is computed once per distinct h and cached in the state: a fixed-rate
 *      loop pays a multiply per weight.
 *
 * REAL-TIME PROPERTIES: no dynamic allocation, no recursion, no mutable global or static
 * data (every call works on its state and its stack only; different states may be used
 * from different threads), fixed operation count (no data-dependent loops), libm only
 * (exp, sin, cos, sqrt, fabs). C99.
 *
 * DESIGN CONSTANTS (static const in ${p}.c; k is the packed vector, column-major)
${constants_lines}
 *   W_hat(0) = 0;  Delta_hat(0) = ${delta0}
 *   The kernels read only the entries of k that are nonzero above (the zeros are compiled
 *   out): to change the design, regenerate rather than edit k.
 */
#ifndef ${P}_H
#define ${P}_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define ${P}_SCENARIO "${scenario}"
#define ${P}_NEURONS ${neurons}
#define ${P}_W_HAT_SIZE ${w_size}      /* N x 2, column-major: W_hat[i + N * j] */
#define ${P}_DELTA_HAT_SIZE ${delta_size}
#define ${P}_K_SIZE ${k_size}
#define ${P}_S_W_SIZE ${s_w_size}      /* nonzeros of (I + h L_W)^-1 */
#define ${P}_S_DELTA_SIZE ${s_delta_size}  /* nonzeros of (I + h L_Delta)^-1 */

typedef enum ${p}_controller {
${controller_enum}
} ${p}_controller;

typedef enum ${p}_status {
    ${P}_OK = 0,
    ${P}_ERR_ARGUMENT = 1,
    ${P}_ERR_NONFINITE_INPUT = 2,
    ${P}_ERR_NONFINITE_OUTPUT = 3,
    ${P}_ERR_NO_TORQUE = 4
} ${p}_status;

typedef struct ${p}_state {
    ${p}_controller controller;               /* set by ${p}_init */
    const double *k;                          /* the ${P}_K_SIZE design constants */
    double W_hat[${P}_W_HAT_SIZE];           /* FLNN output weights, eq. (6) */
    double Delta_hat[${P}_DELTA_HAT_SIZE];   /* Theorem 2 bound estimates (zero for thm1) */
    double t;                                 /* time of the last successful torque [s] */
    double tau[2];                            /* last torque, eq. (8) [N m] */
    double u_c[2];                            /* its robustifying term, (10) or (25) */
    double f_hat[2];                          /* its FLNN compensation W_hat' phi */
    double dW_hat[${P}_W_HAT_SIZE];          /* adaptation derivative at the last torque */
    double dDelta_hat[${P}_DELTA_HAT_SIZE];
    int derivative_valid;                     /* 1 after a successful torque, 0 after a step */
    double h;                                 /* period S_W, S_Delta belong to (0: none) */
    double S_W[${P}_S_W_SIZE];
    double S_Delta[${P}_S_DELTA_SIZE];
} ${p}_state;

/* Set W_hat(0), Delta_hat(0) and the constants of `controller`. */
int ${p}_init(${p}_state *state, ${p}_controller controller);

/* The torque tau_out of eq. (8) at the sampled signals, with the current W_hat, Delta_hat;
 * also stores u_c, f_hat and the adaptation derivative for the next ${p}_step. */
int ${p}_torque(${p}_state *state, double t, const double q[2], const double dq[2],
${torque_indent}const double q_d[2], const double dq_d[2], const double ddq_d[2],
${torque_indent}double tau_out[2]);

/* Advance W_hat, Delta_hat over one sample period h > 0 (semi-implicit Euler, see above). */
int ${p}_step(${p}_state *state, double h);

/* A constant string naming a status code. */
const char *${p}_status_string(int status);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* ${P}_H */
""")

_SOURCE = Template(r"""/* ${p}.c -- the API of ${p}.h over the CasADi-generated kernels of
 * ${p}_casadi.c.
 * Generated by flnn-sym ${version} from scenario "${scenario}"; do not edit.
 * Build this file only: it compiles ${p}_casadi.c into the same object.
 */
#include "${p}.h"

#include <math.h>

#if defined(__FAST_MATH__)
#error "${p}.c needs IEEE arithmetic for its non-finite checks: do not use -ffast-math"
#endif

/* CasADi's calling convention passes iw, w and mem, which these SX kernels leave unused:
 * -Wunused-parameter is the one warning switched off, for the generated file only. */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#include "${p}_casadi.h"
#include "${p}_casadi.c"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

/* Design constants of scenario "${scenario}" (ConstantsLayout order; see ${p}.h). */
${k_array}

${delta0_arrays}

/* 1 when every x[i] is finite. x - x is exactly 0 for a finite x and NaN for a NaN or an
 * infinity (IEEE 754), so the sum is 0 exactly when all are finite; branch-free, so the
 * cost does not depend on the data. */
static int ${p}_all_finite(const double *x, int n)
{
    double zero = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        zero += x[i] - x[i];
    }
    return zero == 0.0;
}

static void ${p}_fill(double *x, int n, double value)
{
    int i;
    for (i = 0; i < n; ++i) {
        x[i] = value;
    }
}

static void ${p}_copy(double *dst, const double *src, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        dst[i] = src[i];
    }
}

/* Each kernel is inlined into its one caller (GCC and Clang: flatten), where the compiler
 * can see that CasADi's argument pointers are never NULL and drop its checks. */
#if defined(__GNUC__)
#define ${P}_FLATTEN __attribute__((flatten))
#else
#define ${P}_FLATTEN
#endif

${kernels}

int ${p}_init(${p}_state *state, ${p}_controller controller)
{
    if (state == NULL) {
        return ${P}_ERR_ARGUMENT;
    }
    switch (controller) {
${init_cases}
    default:
        return ${P}_ERR_ARGUMENT;
    }
    state->k = ${p}_k;
    state->t = 0.0;
    ${p}_fill(state->tau, 2, 0.0);
    ${p}_fill(state->u_c, 2, 0.0);
    ${p}_fill(state->f_hat, 2, 0.0);
    ${p}_fill(state->dW_hat, ${P}_W_HAT_SIZE, 0.0);
    ${p}_fill(state->dDelta_hat, ${P}_DELTA_HAT_SIZE, 0.0);
    state->derivative_valid = 0;
    state->h = 0.0;
    ${p}_fill(state->S_W, ${P}_S_W_SIZE, 0.0);
    ${p}_fill(state->S_Delta, ${P}_S_DELTA_SIZE, 0.0);
    return ${P}_OK;
}

static void ${p}_clear_outputs(${p}_state *state)
{
    ${p}_fill(state->tau, 2, 0.0);
    ${p}_fill(state->u_c, 2, 0.0);
    ${p}_fill(state->f_hat, 2, 0.0);
    ${p}_fill(state->dW_hat, ${P}_W_HAT_SIZE, 0.0);
    ${p}_fill(state->dDelta_hat, ${P}_DELTA_HAT_SIZE, 0.0);
    state->derivative_valid = 0;
}

int ${p}_torque(${p}_state *state, double t, const double q[2], const double dq[2],
${torque_indent}const double q_d[2], const double dq_d[2], const double ddq_d[2],
${torque_indent}double tau_out[2])
{
    int rc = -1;
    if (tau_out == NULL) {
        return ${P}_ERR_ARGUMENT;
    }
    tau_out[0] = 0.0;
    tau_out[1] = 0.0;
    if (state == NULL || q == NULL || dq == NULL || q_d == NULL || dq_d == NULL
        || ddq_d == NULL) {
        return ${P}_ERR_ARGUMENT;
    }
    switch (state->controller) {
${known_cases}
        break;
    default:
        return ${P}_ERR_ARGUMENT;
    }
    state->derivative_valid = 0;
    if (!((isfinite(t) != 0) & ${p}_all_finite(q, 2) & ${p}_all_finite(dq, 2)
          & ${p}_all_finite(q_d, 2) & ${p}_all_finite(dq_d, 2)
          & ${p}_all_finite(ddq_d, 2))) {
        ${p}_clear_outputs(state);
        return ${P}_ERR_NONFINITE_INPUT;
    }
    switch (state->controller) {
${law_cases}
    default:
        return ${P}_ERR_ARGUMENT;
    }
    /* A non-finite derivative with a finite torque is caught by the step, which then
     * returns ${P}_ERR_NONFINITE_OUTPUT and commits nothing. */
    if (rc != 0 || !(${p}_all_finite(state->tau, 2) & ${p}_all_finite(state->u_c, 2)
                     & ${p}_all_finite(state->f_hat, 2))) {
        ${p}_clear_outputs(state);
        return ${P}_ERR_NONFINITE_OUTPUT;
    }
    state->t = t;
    state->derivative_valid = 1;
    tau_out[0] = state->tau[0];
    tau_out[1] = state->tau[1];
    return ${P}_OK;
}

int ${p}_step(${p}_state *state, double h)
{
    double W_next[${P}_W_HAT_SIZE], Delta_next[${P}_DELTA_HAT_SIZE];
    int rc = -1;
    if (state == NULL || !isfinite(h) || !(h > 0.0)) {
        return ${P}_ERR_ARGUMENT;
    }
    switch (state->controller) {
${known_cases}
        break;
    default:
        return ${P}_ERR_ARGUMENT;
    }
    if (!state->derivative_valid) {
        return ${P}_ERR_NO_TORQUE;
    }
    state->derivative_valid = 0;
    if (h != state->h) {           /* (I + h L)^-1 for a new period */
        state->h = 0.0;
        switch (state->controller) {
${leakage_cases}
        default:
            return ${P}_ERR_ARGUMENT;
        }
        if (rc != 0 || !(${p}_all_finite(state->S_W, ${P}_S_W_SIZE)
                         & ${p}_all_finite(state->S_Delta, ${P}_S_DELTA_SIZE))) {
            return ${P}_ERR_NONFINITE_OUTPUT;
        }
        state->h = h;
    }
    switch (state->controller) {
${update_cases}
    default:
        return ${P}_ERR_ARGUMENT;
    }
    if (rc != 0 || !(${p}_all_finite(W_next, ${P}_W_HAT_SIZE)
                     & ${p}_all_finite(Delta_next, ${P}_DELTA_HAT_SIZE))) {
        return ${P}_ERR_NONFINITE_OUTPUT;
    }
    ${p}_copy(state->W_hat, W_next, ${P}_W_HAT_SIZE);
    ${p}_copy(state->Delta_hat, Delta_next, ${P}_DELTA_HAT_SIZE);
    return ${P}_OK;
}

const char *${p}_status_string(int status)
{
    switch (status) {
    case ${P}_OK:
        return "ok";
    case ${P}_ERR_ARGUMENT:
        return "bad argument (NULL pointer, unknown controller, or h not finite and > 0)";
    case ${P}_ERR_NONFINITE_INPUT:
        return "non-finite input: torque zero, adaptation frozen";
    case ${P}_ERR_NONFINITE_OUTPUT:
        return "non-finite result: torque zero, nothing committed";
    case ${P}_ERR_NO_TORQUE:
        return "step without a successful torque since the last step";
    default:
        return "unknown status";
    }
}
""")

_KERNEL_CALL = Template(r"""${signature}
{
    const casadi_real *arg[${name}_SZ_ARG];
    casadi_real *res[${name}_SZ_RES];
    casadi_int iw[${name}_SZ_IW + 1];
    casadi_real w[${name}_SZ_W + 1];
${assign}
    return ${name}(arg, res, iw, w, 0);
}
""")


def _kernel_call(name: str, P: str, inputs: list[str], outputs: list[str]) -> str:
    params = [f"const double *{var}" for var in inputs] + [f"double *{var}" for var in outputs]
    head = f"{P}_FLATTEN static int {name}_call("
    lines, line = [], head
    for i, param in enumerate(params):
        piece = param + ("," if i < len(params) - 1 else ")")
        if len(line) + len(piece) + 1 > 96 and line != head:
            lines.append(line.rstrip())
            line = " " * len(head)
        line += piece + " "
    lines.append(line.rstrip())
    assign = [f"    arg[{i}] = {var};" for i, var in enumerate(inputs)]
    assign += [f"    res[{i}] = {var};" for i, var in enumerate(outputs)]
    return _KERNEL_CALL.substitute(name=name, signature="\n".join(lines),
                                   assign="\n".join(assign))


# --------------------------------------------------------------------------- example
_MAIN = Template(r"""/* main.c -- example: the controller of scenario "${scenario}" in a
 * fixed-step loop.
 * Generated by flnn-sym ${version}; do not edit.
 *
 * The true arm of the scenario,
 *     ${true_arm},
 * is simulated with RK4 at the controller's rate (${rate} Hz by default) for ${t_final} s,
 * disturbed by
 *     tau_d(t) = [${tau_d}];
 * the controller holds its torque over each period (zero-order hold) and steps its
 * adaptation once per period.
 * The arm's forward dynamics and the trajectory q_d(t) = [${q_d}] come from
 * ${p}_plant.c (CasADi-generated, example only: the library never needs them).
 *
 *     ./example                          every controller of the library, at ${rate} Hz
 *     ./example CONTROLLER [FILE [RATE]]  one controller; FILE ("-": none) gets the
 *                                         trajectory as CSV (t, e1, e2, de1, de2, tau1,
 *                                         tau2, W_hat_norm, Delta_hat_norm) at every
 *                                         sample; RATE is the loop rate in Hz
 * Exit status 0 when every status was ${P}_OK and the errors are finite.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "${p}.h"

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#include "${p}_plant.h"
#include "${p}_plant.c"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#define EXAMPLE_T_FINAL ${t_final_c}
#define EXAMPLE_RATE ${rate_c}

/* True arm (${param_names});
 * disturbance amplitudes d (tau_d = d .* tau_d(t)). */
${p_array}
${d_array}
/* q(0) = q_d(0) + e(0), dq(0) = dq_d(0) + de(0). */
${y0_array}

static void trajectory(double t, double q_d[2], double dq_d[2], double ddq_d[2],
                       double tau_d[2])
{
    const casadi_real *arg[${traj}_SZ_ARG];
    casadi_real *res[${traj}_SZ_RES];
    casadi_int iw[${traj}_SZ_IW + 1];
    casadi_real w[${traj}_SZ_W + 1];
    arg[0] = &t;
    res[0] = q_d;
    res[1] = dq_d;
    res[2] = ddq_d;
    res[3] = tau_d;
    ${traj}(arg, res, iw, w, 0);
}

/* dy/dt of the true arm, y = (q, dq), under the held torque tau. */
static void plant(double t, const double y[4], const double tau[2], double dy[4])
{
    double q_d[2], dq_d[2], ddq_d[2], tau_d[2], ddq[2];
    const casadi_real *arg[${fwd}_SZ_ARG];
    casadi_real *res[${fwd}_SZ_RES];
    casadi_int iw[${fwd}_SZ_IW + 1];
    casadi_real w[${fwd}_SZ_W + 1];
    trajectory(t, q_d, dq_d, ddq_d, tau_d);
    tau_d[0] *= example_d[0];
    tau_d[1] *= example_d[1];
    arg[0] = y;
    arg[1] = y + 2;
    arg[2] = tau;
    arg[3] = tau_d;
    arg[4] = example_p;
    res[0] = ddq;
    ${fwd}(arg, res, iw, w, 0);
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = ddq[0];
    dy[3] = ddq[1];
}

static void rk4(double t, double h, double y[4], const double tau[2])
{
    double k1[4], k2[4], k3[4], k4[4], tmp[4];
    int i;
    plant(t, y, tau, k1);
    for (i = 0; i < 4; ++i) tmp[i] = y[i] + 0.5 * h * k1[i];
    plant(t + 0.5 * h, tmp, tau, k2);
    for (i = 0; i < 4; ++i) tmp[i] = y[i] + 0.5 * h * k2[i];
    plant(t + 0.5 * h, tmp, tau, k3);
    for (i = 0; i < 4; ++i) tmp[i] = y[i] + h * k3[i];
    plant(t + h, tmp, tau, k4);
    for (i = 0; i < 4; ++i) y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

static double norm(const double *x, int n)
{
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += x[i] * x[i];
    return sqrt(s);
}

static int run(${p}_controller controller, const char *name, FILE *csv, double rate)
{
    ${p}_state ctl;
    double y[4], q_d[2], dq_d[2], ddq_d[2], tau_d[2], tau[2] = {0.0, 0.0};
    double e[2] = {0.0, 0.0}, de[2] = {0.0, 0.0}, max_tail = 0.0, t = 0.0, h = 1.0 / rate;
    long i, steps = (long)floor(EXAMPLE_T_FINAL * rate + 0.5);
    int status, failures = 0;
    if (${p}_init(&ctl, controller) != ${P}_OK) {
        fprintf(stderr, "example: cannot initialise %s\n", name);
        return 1;
    }
    for (i = 0; i < 4; ++i) y[i] = example_y0[i];
    for (i = 0; i <= steps; ++i) {
        t = (double)i * h;
        trajectory(t, q_d, dq_d, ddq_d, tau_d);
        e[0] = y[0] - q_d[0];
        e[1] = y[1] - q_d[1];
        de[0] = y[2] - dq_d[0];
        de[1] = y[3] - dq_d[1];
        if (4 * i >= 3 * steps) {
            double ne = fabs(e[0]) > fabs(e[1]) ? fabs(e[0]) : fabs(e[1]);
            if (!(ne <= max_tail)) max_tail = ne;
        }
        if (i < steps) {
            status = ${p}_torque(&ctl, t, y, y + 2, q_d, dq_d, ddq_d, tau);
            if (status != ${P}_OK) {
                ++failures;
                fprintf(stderr, "example: %s torque at t = %g: %s\n", name, t,
                        ${p}_status_string(status));
            }
        }
        if (csv != NULL) {
            fprintf(csv, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, e[0],
                    e[1], de[0], de[1], tau[0], tau[1], norm(ctl.W_hat, ${P}_W_HAT_SIZE),
                    norm(ctl.Delta_hat, ${P}_DELTA_HAT_SIZE));
        }
        if (i == steps) break;
        rk4(t, h, y, tau);
        status = ${p}_step(&ctl, h);
        if (status != ${P}_OK) {
            ++failures;
            fprintf(stderr, "example: %s step at t = %g: %s\n", name, t,
                    ${p}_status_string(status));
        }
    }
    printf("%s: %ld steps of h = %g s to t = %g s; final e = [%.6e, %.6e] rad, "
           "de = [%.6e, %.6e] rad/s; max |e| over the last quarter = %.6e rad; "
           "|W_hat| = %.6g; %d faults\n", name, steps, h, t, e[0], e[1],
           de[0], de[1], max_tail, norm(ctl.W_hat, ${P}_W_HAT_SIZE), failures);
    return failures == 0 && isfinite(max_tail) ? 0 : 1;
}

int main(int argc, char **argv)
{
    FILE *csv = NULL;
    double rate = EXAMPLE_RATE;
    int rc = 0;
    if (argc > 4) {
        fprintf(stderr, "usage: %s [CONTROLLER [FILE [RATE]]]  (controllers: ${names})\n",
                argv[0]);
        return 2;
    }
    if (argc == 4) {
        char *end;
        rate = strtod(argv[3], &end);
        if (*end != '\0' || !(rate >= 1.0 && rate <= 1e7)) {
            fprintf(stderr, "example: RATE must be a number of Hz in [1, 1e7]\n");
            return 2;
        }
    }
    if (argc == 1) {
${run_all}
        return rc;
    }
    if (argc >= 3 && strcmp(argv[2], "-") != 0) {
        csv = fopen(argv[2], "w");
        if (csv == NULL) {
            fprintf(stderr, "example: cannot write %s\n", argv[2]);
            return 2;
        }
        fprintf(csv, "t,e1,e2,de1,de2,tau1,tau2,W_hat_norm,Delta_hat_norm\n");
    }
${run_one}
    else {
        fprintf(stderr, "example: unknown controller '%s' (controllers: ${names})\n", argv[1]);
        rc = 2;
    }
    if (csv != NULL && fclose(csv) != 0) {
        fprintf(stderr, "example: cannot write %s\n", argv[2]);
        rc = 2;
    }
    return rc;
}
""")


# --------------------------------------------------------------------------- test driver
_TEST_DRIVER = Template(r"""/* test_vectors.c -- checks the library against the Python
 * casadi.Functions.
 * Generated by flnn-sym ${version} from scenario "${scenario}"; do not edit.
 *
 *     ./test_vectors [FILE [RTOL]]     (default test_vectors.csv, 1e-12)
 *
 * FILE rows: a controller, its inputs and the outputs that the Python functions gave for
 * them (see the header line). Each row runs ${p}_init, sets W_hat and Delta_hat, calls
 * ${p}_torque and ${p}_step, and compares status, tau, u_c, f_hat, the adaptation
 * derivative and the stepped weights: error = max|C - Python| / max|Python| per quantity
 * (absolute when Python's is zero). A second state works in between, to show that two
 * controllers in one process do not interfere. Also checks the API's documented answers to
 * bad arguments. Prints the largest error of each quantity; exit status 1 on any failure.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "${p}.h"

#define NW ${P}_W_HAT_SIZE
#define ND ${P}_DELTA_HAT_SIZE
#define NUM_VALUES ${num_values}
#define LINE_MAX_CHARS ${line_max}

static const char header[] =
${header};

enum { G_TAU, G_U_C, G_F_HAT, G_DW, G_DDELTA, G_W_NEXT, G_DELTA_NEXT, G_COUNT };
static const char *const group_names[G_COUNT] = {
    "tau", "u_c", "f_hat", "dW_hat", "dDelta_hat", "W_hat_next", "Delta_hat_next"
};

static double rel_error(const double *a, const double *b, int n)
{
    double num = 0.0, den = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        /* equal values, or NaN where Python has NaN, agree */
        double d = (a[i] == b[i] || (isnan(a[i]) && isnan(b[i]))) ? 0.0 : fabs(a[i] - b[i]);
        if (!(d <= num)) num = d;
        if (isfinite(b[i]) && fabs(b[i]) > den) den = fabs(b[i]);
    }
    return den > 0.0 ? num / den : num;
}

static int check(int ok, const char *what, int *failures)
{
    if (!ok) {
        fprintf(stderr, "api: FAILED %s\n", what);
        ++*failures;
    }
    return ok;
}

static int api_contract(${p}_controller controller)
{
    ${p}_state s;
    double z[2] = {0.0, 0.0}, tau[2] = {1.0, 1.0}, W0[NW];
    int failures = 0, i;
    check(${p}_init(NULL, controller) == ${P}_ERR_ARGUMENT, "init(NULL)", &failures);
    check(${p}_init(&s, (${p}_controller)0) == ${P}_ERR_ARGUMENT, "init(0)", &failures);
    check(${p}_init(&s, (${p}_controller)99) == ${P}_ERR_ARGUMENT, "init(99)", &failures);
    check(${p}_init(&s, controller) == ${P}_OK, "init", &failures);
    check(${p}_step(&s, 1e-3) == ${P}_ERR_NO_TORQUE, "step before torque", &failures);
    check(${p}_torque(&s, 0.0, NULL, z, z, z, z, tau) == ${P}_ERR_ARGUMENT
          && tau[0] == 0.0 && tau[1] == 0.0, "torque(q = NULL) zeroes tau", &failures);
    check(${p}_torque(NULL, 0.0, z, z, z, z, z, tau) == ${P}_ERR_ARGUMENT, "torque(NULL)",
          &failures);
    check(${p}_torque(&s, 0.0, z, z, z, z, z, NULL) == ${P}_ERR_ARGUMENT,
          "torque(tau_out = NULL)", &failures);
    check(${p}_torque(&s, 0.0, z, z, z, z, z, tau) == ${P}_OK, "torque", &failures);
    check(${p}_step(&s, 0.0) == ${P}_ERR_ARGUMENT, "step(h = 0)", &failures);
    check(${p}_step(&s, -1e-3) == ${P}_ERR_ARGUMENT, "step(h < 0)", &failures);
    check(${p}_step(&s, NAN) == ${P}_ERR_ARGUMENT, "step(h = NaN)", &failures);
    check(${p}_step(&s, INFINITY) == ${P}_ERR_ARGUMENT, "step(h = inf)", &failures);
    check(${p}_step(NULL, 1e-3) == ${P}_ERR_ARGUMENT, "step(NULL)", &failures);
    check(${p}_step(&s, 1e-3) == ${P}_OK, "step", &failures);
    check(${p}_step(&s, 1e-3) == ${P}_ERR_NO_TORQUE, "second step", &failures);
    for (i = 0; i < NW; ++i) W0[i] = s.W_hat[i];
    tau[0] = tau[1] = 1.0;
    check(${p}_torque(&s, NAN, z, z, z, z, z, tau) == ${P}_ERR_NONFINITE_INPUT
          && tau[0] == 0.0 && tau[1] == 0.0, "torque(t = NaN) zeroes tau", &failures);
    check(${p}_step(&s, 1e-3) == ${P}_ERR_NO_TORQUE, "step after a non-finite input",
          &failures);
    for (i = 0; i < NW; ++i) {
        check(s.W_hat[i] == W0[i], "W_hat frozen after a non-finite input", &failures);
    }
    check(${p}_torque(&s, 0.0, z, z, z, z, z, tau) == ${P}_OK, "torque again", &failures);
    s.dW_hat[0] = INFINITY;   /* a non-finite derivative: the step refuses it */
    check(${p}_step(&s, 1e-3) == ${P}_ERR_NONFINITE_OUTPUT, "step(dW_hat = inf)", &failures);
    for (i = 0; i < NW; ++i) {
        check(s.W_hat[i] == W0[i], "W_hat kept after a refused step", &failures);
    }
    for (i = 0; i <= 5; ++i) {
        check(${p}_status_string(i) != NULL, "status_string", &failures);
    }
    return failures;
}

static int parse_controller(const char *name, ${p}_controller *out)
{
${parse_cases}
    return 0;
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "test_vectors.csv";
    double rtol = argc > 2 ? strtod(argv[2], NULL) : 1e-12;
    double worst[G_COUNT] = {0.0};
    char line[LINE_MAX_CHARS];
    double v[NUM_VALUES];
    ${p}_state s, other;
    FILE *file;
    int rows = 0, failures = 0, api_failures = 0, status_failures = 0, g;
    if (argc > 3) {
        fprintf(stderr, "usage: %s [FILE [RTOL]]\n", argv[0]);
        return 2;
    }
${api_calls}
    printf("api contract: %d failures\n", api_failures);
    file = fopen(path, "r");
    if (file == NULL) {
        fprintf(stderr, "test_vectors: cannot read %s\n", path);
        return 2;
    }
    if (fgets(line, sizeof line, file) == NULL || strncmp(line, header, strlen(header)) != 0) {
        fprintf(stderr, "test_vectors: %s does not start with the expected header\n", path);
        fclose(file);
        return 2;
    }
    ${p}_init(&other, ${first_id});
    while (fgets(line, sizeof line, file) != NULL) {
        ${p}_controller controller;
        char *cursor = strchr(line, ',');
        double *in, *expect, got[G_COUNT][NW > 5 ? NW : 5], tau[2], tau_other[2];
        int i, status, step_status, expect_status, expect_step;
        if (line[0] == '\n' || line[0] == '\0') continue;
        if (cursor == NULL) {
            fprintf(stderr, "test_vectors: row %d has no fields\n", rows + 1);
            return 2;
        }
        *cursor = '\0';
        if (!parse_controller(line, &controller)) {
            fprintf(stderr, "test_vectors: row %d: unknown controller '%s'\n", rows + 1, line);
            return 2;
        }
        for (i = 0; i < NUM_VALUES; ++i) {
            char *end;
            v[i] = strtod(cursor + 1, &end);
            if (end == cursor + 1 || (*end != ',' && *end != '\n' && *end != '\0'
                                      && *end != '\r')) {
                fprintf(stderr, "test_vectors: row %d: bad value %d\n", rows + 1, i);
                return 2;
            }
            cursor = end;
        }
        ++rows;
        expect_status = (int)v[0];
        expect_step = (int)v[1];
        in = v + 2;              /* h, t, q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat */
        expect = in + 12 + NW + ND;
        ${p}_init(&s, controller);
        for (i = 0; i < NW; ++i) s.W_hat[i] = in[12 + i];
        for (i = 0; i < ND; ++i) s.Delta_hat[i] = in[12 + NW + i];
        status = ${p}_torque(&s, in[1], in + 2, in + 4, in + 6, in + 8, in + 10, tau);
        /* a second controller works in between */
        ${p}_torque(&other, in[1], in + 4, in + 2, in + 8, in + 6, in + 10, tau_other);
        ${p}_step(&other, 1e-3);
        for (i = 0; i < 2; ++i) {
            got[G_TAU][i] = tau[i];
            got[G_U_C][i] = s.u_c[i];
            got[G_F_HAT][i] = s.f_hat[i];
        }
        for (i = 0; i < NW; ++i) got[G_DW][i] = s.dW_hat[i];
        for (i = 0; i < ND; ++i) got[G_DDELTA][i] = s.dDelta_hat[i];
        step_status = ${p}_step(&s, in[0]);
        for (i = 0; i < NW; ++i) got[G_W_NEXT][i] = s.W_hat[i];
        for (i = 0; i < ND; ++i) got[G_DELTA_NEXT][i] = s.Delta_hat[i];
        if (status != expect_status || step_status != expect_step) {
            fprintf(stderr, "test_vectors: row %d: status %d/%d, expected %d/%d\n", rows,
                    status, step_status, expect_status, expect_step);
            ++status_failures;
        }
        {
            static const int sizes[G_COUNT] = {2, 2, 2, NW, ND, NW, ND};
            int offset = 0;
            for (g = 0; g < G_COUNT; ++g) {
                double err = rel_error(got[g], expect + offset, sizes[g]);
                if (!(err <= worst[g])) worst[g] = err;
                if (!(err <= rtol)) {
                    fprintf(stderr, "test_vectors: row %d: %s differs by %.3g\n", rows,
                            group_names[g], err);
                    ++failures;
                }
                offset += sizes[g];
            }
        }
    }
    fclose(file);
    printf("rows: %d\n", rows);
    for (g = 0; g < G_COUNT; ++g) printf("max_rel_error %s %.17g\n", group_names[g], worst[g]);
    printf("status failures: %d\nvalue failures: %d\n", status_failures, failures);
    return rows > 0 && failures == 0 && status_failures == 0 && api_failures == 0 ? 0 : 1;
}
""")


_MAKEFILE = """\
# Makefile -- generated by flnn-sym @version@ from scenario "@scenario@"; do not edit.
#
#   make          lib@p@.a, example and test_vectors
#   make check    runs the test vectors, then the example
#   make clean
#
# CC, CFLAGS and LDFLAGS can be overridden as usual, e.g.
#   make CFLAGS="-std=c99 -O2 -Wall -Wextra -Wpedantic -Werror"
# Compile @p@.c only: it includes @p@_casadi.c. Link with -lm. Never use -ffast-math.

CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic
AR ?= ar
LDLIBS = -lm

LIB = lib@p@.a
OBJ = @p@.o

all: $(LIB) example test_vectors

$(OBJ): @p@.c @p@.h @p@_casadi.c @p@_casadi.h
\t$(CC) $(CFLAGS) -c @p@.c -o $@

$(LIB): $(OBJ)
\t$(AR) rcs $@ $(OBJ)

example: main.c @p@_plant.c @p@_plant.h @p@.h $(LIB)
\t$(CC) $(CFLAGS) $(LDFLAGS) -o $@ main.c $(LIB) $(LDLIBS)

test_vectors: test_vectors.c @p@.h $(LIB)
\t$(CC) $(CFLAGS) $(LDFLAGS) -o $@ test_vectors.c $(LIB) $(LDLIBS)

check: example test_vectors
\t./test_vectors test_vectors.csv
\t./example

clean:
\trm -f $(OBJ) $(LIB) example test_vectors

.PHONY: all check clean
"""

_CMAKE = """\
# CMakeLists.txt -- generated by flnn-sym @version@ from scenario "@scenario@"; do not edit.
#   cmake -S . -B build && cmake --build build && (cd build && ctest)
cmake_minimum_required(VERSION 3.10)
project(@p@ LANGUAGES C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

# The library: @p@.c only (it includes @p@_casadi.c). libm is its one dependency.
add_library(@p@ STATIC @p@.c)
target_include_directories(@p@ PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_library(@P@_LIBM m)
if(@P@_LIBM)
  target_link_libraries(@p@ PUBLIC ${@P@_LIBM})
endif()
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(@p@ PRIVATE -Wall -Wextra -Wpedantic)
endif()

add_executable(@p@_example main.c)
target_link_libraries(@p@_example PRIVATE @p@)
set_target_properties(@p@_example PROPERTIES OUTPUT_NAME example)

add_executable(@p@_test_vectors test_vectors.c)
target_link_libraries(@p@_test_vectors PRIVATE @p@)
set_target_properties(@p@_test_vectors PROPERTIES OUTPUT_NAME test_vectors)

enable_testing()
add_test(NAME @p@_test_vectors
         COMMAND @p@_test_vectors ${CMAKE_CURRENT_SOURCE_DIR}/test_vectors.csv)
add_test(NAME @p@_example COMMAND @p@_example)
"""

_README = """\
# @p@: the FLNN computed-torque controller in C

Generated by flnn-sym @version@ (`flnn-sym codegen`) from scenario "@scenario@", controllers
@controllers@. Do not edit; regenerate.

    make && ./example          # or: cmake -S . -B build && cmake --build build
    make check                 # the test vectors (the Python functions' outputs) and the example

The API is documented in `@p@.h`: `@p@_init`, `@p@_torque`, `@p@_step`,
`@p@_status_string`. Build `@p@.c` (it includes the CasADi-generated `@p@_casadi.c`) and link
with `-lm`. `main.c` and `@p@_plant.c` are the example only (a simulated arm);
`test_vectors.c` checks the library against `test_vectors.csv`; `scenario.toml` is the
scenario the constants come from; `manifest.json` lists every file with its SHA-256.
"""


def _fill(text: str, **values: str) -> str:
    for key, value in values.items():
        text = text.replace(f"@{key}@", value)
    if re.search(r"@[A-Za-z_]+@", text):
        raise RuntimeError("unfilled placeholder in a generated file")
    return text


def _vector_columns(name: str, size: int) -> list[str]:
    return [f"{name}{i + 1}" for i in range(size)]


def _test_vector_header(neurons: int) -> list[str]:
    nw = 2 * neurons
    cols = ["controller", "status", "step_status", "h", "t"]
    for name in ("q", "dq", "q_d", "dq_d", "ddq_d"):
        cols += _vector_columns(name, 2)
    cols += _vector_columns("W_hat", nw) + _vector_columns("Delta_hat", DELTA_SIZE)
    for name in ("tau", "u_c", "f_hat"):
        cols += _vector_columns(name, 2)
    cols += _vector_columns("dW_hat", nw) + _vector_columns("dDelta_hat", DELTA_SIZE)
    cols += _vector_columns("W_hat_next", nw) + _vector_columns("Delta_hat_next", DELTA_SIZE)
    return cols


def _reference_row(controller: str, scenario: Scenario, design: ControllerDesign, *,
                   h: float, t: float, q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat) -> list:
    """Inputs and the Python functions' outputs, as the C driver expects them."""
    n = scenario.flnn.neurons
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    k = design.constants()
    W_hat = np.asarray(W_hat, dtype=float).reshape((n, 2), order="F")
    Delta_hat = np.asarray(Delta_hat, dtype=float).ravel()
    signals = [np.asarray(v, dtype=float).ravel() for v in (q, dq, q_d, dq_d, ddq_d)]
    zeros = [np.zeros(2)] * 3 + [np.zeros(2 * n), np.zeros(DELTA_SIZE)]
    W_next, Delta_next = W_hat.ravel(order="F"), Delta_hat
    with np.errstate(all="ignore"):
        if not (np.isfinite(t) and all(np.all(np.isfinite(v)) for v in signals)):
            status, step_status, outputs = STATUS_CODES["ERR_NONFINITE_INPUT"], \
                STATUS_CODES["ERR_NO_TORQUE"], zeros
        else:
            tau, u_c, f_hat = (np.array(v, dtype=float).ravel()
                               for v in fns.torque(*signals, W_hat, Delta_hat, k))
            dW, dD = fns.adaptation(*signals, W_hat, Delta_hat, k)
            dW, dD = np.array(dW, dtype=float), np.array(dD, dtype=float).ravel()
            outputs = [tau, u_c, f_hat, dW.ravel(order="F"), dD]
            if not all(np.all(np.isfinite(v)) for v in outputs[:3]):
                status, step_status, outputs = STATUS_CODES["ERR_NONFINITE_OUTPUT"], \
                    STATUS_CODES["ERR_NO_TORQUE"], zeros
            else:   # a non-finite derivative with a finite torque is the step's to refuse
                status = STATUS_CODES["OK"]
                W_new, D_new = _semi_implicit_step(controller, design, h, W_hat, Delta_hat,
                                                   dW, dD)
                if np.all(np.isfinite(W_new)) and np.all(np.isfinite(D_new)):
                    step_status = STATUS_CODES["OK"]
                    W_next, Delta_next = W_new.ravel(order="F"), D_new
                else:
                    step_status = STATUS_CODES["ERR_NONFINITE_OUTPUT"]
    values = [status, step_status, h, t, *signals, W_hat.ravel(order="F"), Delta_hat,
              *outputs, W_next, Delta_next]
    flat = []
    for v in values:
        flat.extend(np.atleast_1d(np.asarray(v, dtype=float)).tolist())
    return [controller] + flat


def _semi_implicit_step(controller: str, design: ControllerDesign, h: float,
                        W_hat: np.ndarray, Delta_hat: np.ndarray, dW: np.ndarray,
                        dD: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z+ = z + h (I + hL)⁻¹ ż with L = κF (κ₁F) and κ₂Γ, by NumPy's solve."""
    n = design.F.shape[0]
    kappa = design.kappa1 if controller == "thm2" else design.kappa
    W_next = W_hat + h * np.linalg.solve(np.eye(n) + h * kappa * design.F, dW)
    if controller == "thm2":
        L_D = design.kappa2 * design.Gamma
        Delta_next = Delta_hat + h * np.linalg.solve(np.eye(DELTA_SIZE) + h * L_D, dD)
    else:
        Delta_next = Delta_hat + h * dD
    return W_next, Delta_next


def _random_case(rng: np.random.Generator, controller: str, scenario: Scenario) -> dict:
    n = scenario.flnn.neurons
    traj = trajectory_function(scenario.trajectory)
    if rng.random() < 0.5:   # near the desired trajectory, as in closed loop
        t = float(rng.uniform(0.0, scenario.simulation.t_final))
        q_d, dq_d, ddq_d, _ = (np.array(v, dtype=float).ravel() for v in traj(t))
        q = q_d + rng.normal(0.0, 0.2, 2)
        dq = dq_d + rng.normal(0.0, 0.5, 2)
    else:                    # anywhere in a wide box
        t = float(rng.uniform(0.0, 100.0))
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)
        q_d, dq_d, ddq_d = (rng.uniform(-3.0, 3.0, 2) for _ in range(3))
    W_hat = rng.normal(0.0, 1.0, 2 * n) * rng.uniform(0.0, 3.0)
    Delta_hat = rng.uniform(0.0, 3.0, DELTA_SIZE) if controller == "thm2" \
        else np.zeros(DELTA_SIZE)
    h = float(rng.choice([1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0]))
    return dict(h=h, t=t, q=q, dq=dq, q_d=q_d, dq_d=dq_d, ddq_d=ddq_d, W_hat=W_hat,
                Delta_hat=Delta_hat)


def _nonfinite_cases(base: dict) -> list[dict]:
    cases = []
    for key, index, value in (("q", 0, np.nan), ("ddq_d", 1, np.inf), ("dq", 1, -np.inf),
                              ("q_d", 0, 1e308), ("W_hat", None, 1e200)):
        case = {k: (np.array(v, dtype=float) if isinstance(v, np.ndarray) else v)
                for k, v in base.items()}
        if index is None:
            case[key] = np.full_like(case[key], value)
        else:
            case[key][index] = value
        cases.append(case)
    cases.append(dict(base, t=-np.inf))
    return cases


def write_test_vectors(*, path: str | Path, scenario: Scenario, design: ControllerDesign,
                       controllers: tuple[str, ...] = CODEGEN_CONTROLLERS,
                       count: int = _TEST_VECTOR_COUNT, seed: int = _TEST_VECTOR_SEED,
                       nonfinite: bool = True) -> Path:
    """Write the CSV of inputs and Python outputs that ``test_vectors.c`` checks.

    Parameters
    ----------
    path : str or Path
        Target file (written atomically).
    scenario : Scenario
        The scenario (network, trajectory).
    design : ControllerDesign
        The constants baked into the library.
    controllers : tuple of str
        Controllers of the library.
    count : int
        Random rows per controller (seeded, ``np.random.default_rng(seed)``).
    seed : int
        Seed.
    nonfinite : bool
        Also add the rows with NaN, infinite and overflowing inputs (6 per controller).

    Returns
    -------
    Path
        The file.

    Notes
    -----
    Half the random rows lie near the desired trajectory (the closed-loop regime), half in
    a wide box; h ranges over 1e-4 … 10 s, so the step is checked far beyond the default
    rate. Expected outputs come from the verified ``torque`` and ``adaptation`` functions
    and the step from NumPy's ``solve`` of (I + hL) z+ = (I + hL) z + h ż, independently
    of the generated leakage. Values use ``repr`` (exact round trip; ``nan``, ``inf``).
    """
    controllers = _controllers(controllers)
    rng = np.random.default_rng(seed)
    lines = [",".join(_test_vector_header(scenario.flnn.neurons))]
    for controller in controllers:
        cases = [_random_case(rng, controller, scenario) for _ in range(count)]
        if nonfinite:
            cases += _nonfinite_cases(_random_case(rng, controller, scenario))
        for case in cases:
            row = _reference_row(controller, scenario, design, **case)
            lines.append(",".join([row[0]] + [repr(float(v)) for v in row[1:]]))
    return write_text(path, "\n".join(lines) + "\n")


# --------------------------------------------------------------------------- generation
def _manifest_prefix(out: Path) -> str | None:
    try:
        manifest = json.loads((out / _MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(manifest, dict) or manifest.get("generator") != _GENERATOR:
        return None
    return str(manifest.get("prefix"))


def _check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise CodegenError("out", f"must name a directory, and {out} is a file")
    if out.is_dir() and any(out.iterdir()) and _manifest_prefix(out) is None:
        raise CodegenError("out", f"{out} exists, is not empty and is not a flnn-sym codegen "
                                  f"output (no {_MANIFEST}); choose a new or empty directory")


def _header_comment_lines(lines: list[str]) -> str:
    return "\n".join(f" *   {_comment_safe(line)}" for line in lines)


def _wrapper_sources(*, scenario: Scenario, design: ControllerDesign, prefix: str,
                     kernels: dict[str, KernelFunctions], casadi_header: str) -> dict[str, str]:
    p, P = prefix, prefix.upper()
    n = scenario.flnn.neurons
    controllers = tuple(kernels)
    first_id = f"{P}_{controllers[0].upper()}"
    s_w = max(kf.leakage.sparsity_out(0).nnz() for kf in kernels.values())
    s_d = max(kf.leakage.sparsity_out(1).nnz() for kf in kernels.values())
    describe = {
        "thm1": "Theorem 1: tau = M0 zeta + H0 - W_hat' phi + u_c (8), u_c of (10), "
                "weight law (12)",
        "thm2": "Theorem 2: tau of (8) with u_c of (25), weight law (26), bound law (27)",
    }
    controller_lines = "\n".join(f" *   {P}_{c.upper()}: {describe[c]}." for c in controllers)
    controller_enum = ",\n".join(f"    {P}_{c.upper()} = {_CONTROLLER_IDS[c]}"
                                 for c in controllers)
    torque_indent = " " * len(f"int {p}_torque(")
    layout = design.layout
    k_groups = []
    for name, (r, c) in layout.shapes().items():
        label = name if (r, c) == (1, 1) else f"{name} ({r}x{c}{', column-major' if c > 1 else ''})"
        k_groups.append((label, r * c))
    k_array = _c_array(f"{p}_k", design.constants(), groups=k_groups)
    arrays, delta0_text = [], ""
    for c in controllers:
        s0 = initial_state(scenario, c)
        W0 = s0[4:4 + 2 * n]
        D0 = s0[4 + 2 * n:] if c == "thm2" else np.zeros(DELTA_SIZE)
        arrays.append(f"/* W_hat(0), Delta_hat(0) of {c} */")
        arrays.append(_c_array(f"{p}_{c}_W_hat0", W0))
        arrays.append(_c_array(f"{p}_{c}_Delta_hat0", D0))
        if c == "thm2":
            delta0_text = "[" + ", ".join(_fmt(v) for v in D0) + "] (thm2)"
        if np.any(W0 != 0):
            raise ValueError("W_hat(0) must be zero")   # the header says so
    if not delta0_text:
        delta0_text = "unused (thm1)"

    kernels_c, init_cases, known, law, leak, update = [], [], [], [], [], []
    for c, kf in kernels.items():
        cid = f"{P}_{c.upper()}"
        names = {key: getattr(kf, key).name() for key in ("law", "leakage", "update")}
        for key in names.values():
            _sizes_from_header(casadi_header, key)       # present, or fail early
        kernels_c.append(_kernel_call(
            names["law"], P, ["q", "dq", "q_d", "dq_d", "ddq_d", "W_hat", "Delta_hat", "k"],
            ["tau", "u_c", "f_hat", "dW_hat", "dDelta_hat"]))
        kernels_c.append(_kernel_call(names["leakage"], P, ["h", "k"], ["S_W", "S_Delta"]))
        kernels_c.append(_kernel_call(
            names["update"], P,
            ["h", "W_hat", "Delta_hat", "dW_hat", "dDelta_hat", "S_W", "S_Delta"],
            ["W_next", "Delta_next"]))
        init_cases.append(
            f"    case {cid}:\n        state->controller = controller;\n"
            f"        {p}_copy(state->W_hat, {p}_{c}_W_hat0, {P}_W_HAT_SIZE);\n"
            f"        {p}_copy(state->Delta_hat, {p}_{c}_Delta_hat0, {P}_DELTA_HAT_SIZE);\n"
            f"        break;")
        known.append(f"    case {cid}:")
        indent = " " * len(f"        rc = {names['law']}_call(")
        law.append(f"    case {cid}:\n        rc = {names['law']}_call(q, dq, q_d, dq_d, ddq_d, "
                   f"state->W_hat, state->Delta_hat,\n{indent}state->k, state->tau, "
                   f"state->u_c, state->f_hat, state->dW_hat,\n{indent}state->dDelta_hat);"
                   f"\n        break;")
        leak.append(f"        case {cid}:\n            rc = {names['leakage']}_call(&h, "
                    f"state->k, state->S_W, state->S_Delta);\n            break;")
        indent = " " * len(f"        rc = {names['update']}_call(")
        update.append(f"    case {cid}:\n        rc = {names['update']}_call(&h, state->W_hat, "
                      f"state->Delta_hat, state->dW_hat,\n{indent}state->dDelta_hat, "
                      f"state->S_W, state->S_Delta, W_next,\n{indent}Delta_next);"
                      f"\n        break;")

    common = dict(p=p, P=P, version=__version__, scenario=scenario.name,
                  torque_indent=torque_indent)
    header = _HEADER.substitute(
        common, description=_comment_safe(scenario.description),
        controller_lines=controller_lines, first_id=first_id,
        constants_lines=_header_comment_lines(_constants_comment(design)),
        delta0=delta0_text, neurons=str(n), w_size=str(2 * n), delta_size=str(DELTA_SIZE),
        k_size=str(layout.size), s_w_size=str(s_w), s_delta_size=str(s_d),
        controller_enum=controller_enum)
    source = _SOURCE.substitute(
        common, k_array=k_array, delta0_arrays="\n".join(arrays),
        kernels="\n".join(kernels_c), init_cases="\n".join(init_cases),
        known_cases="\n".join(known), law_cases="\n".join(law),
        leakage_cases="\n".join(leak), update_cases="\n".join(update))
    return {f"{p}.h": header, f"{p}.c": source}


def _example_source(*, scenario: Scenario, prefix: str, controllers: tuple[str, ...],
                    plant_header: str) -> str:
    p, P = prefix, prefix.upper()
    traj, fwd = f"{p}_trajectory", f"{p}_dynamics_forward"
    for name in (traj, fwd):
        _sizes_from_header(plant_header, name)
    s0 = initial_state(scenario, controllers[0])
    arm = scenario.robot_true
    true_arm = ", ".join(f"{name} = {_fmt(getattr(arm, name))}" for name in PARAM_NAMES)
    run_all = "\n".join(f"        rc |= run({P}_{c.upper()}, \"{c}\", NULL, rate);"
                        for c in controllers)
    run_one = "\n    else ".join(
        f"if (strcmp(argv[1], \"{c}\") == 0) {{\n        rc = run({P}_{c.upper()}, \"{c}\", "
        f"csv, rate);\n    }}" for c in controllers)
    return _MAIN.substitute(
        p=p, P=P, version=__version__, scenario=scenario.name, true_arm=_comment_safe(true_arm),
        rate=f"{EXAMPLE_RATE:g}", t_final=f"{scenario.simulation.t_final:g}",
        t_final_c=_c_double(scenario.simulation.t_final), rate_c=_c_double(EXAMPLE_RATE),
        tau_d=_comment_safe(", ".join(scenario.trajectory.tau_d)),
        q_d=_comment_safe(", ".join(scenario.trajectory.q_d)), param_names=", ".join(PARAM_NAMES),
        p_array=_c_array("example_p", arm.vector()),
        d_array=_c_array("example_d", np.ones(2)),
        y0_array=_c_array("example_y0", s0[:4]), traj=traj, fwd=fwd,
        names=", ".join(controllers), run_all=run_all, run_one="    " + run_one)


def _c_string_lines(text: str, width: int = 80) -> str:
    """``text`` as adjacent C string literals of at most ``width`` characters (no escapes)."""
    if any(c in text for c in '"\\\n'):
        raise ValueError("text needs no escapes here")
    return "\n".join(f'    "{text[i:i + width]}"' for i in range(0, len(text), width))


def _test_driver_source(*, scenario: Scenario, prefix: str,
                        controllers: tuple[str, ...]) -> str:
    p, P = prefix, prefix.upper()
    header = _test_vector_header(scenario.flnn.neurons)
    num_values = len(header) - 1
    parse_cases = "\n".join(
        f"    if (strcmp(name, \"{c}\") == 0) {{\n        *out = {P}_{c.upper()};\n"
        f"        return 1;\n    }}" for c in controllers)
    api_calls = "\n".join(f"    api_failures += api_contract({P}_{c.upper()});"
                          for c in controllers)
    return _TEST_DRIVER.substitute(
        p=p, P=P, version=__version__, scenario=scenario.name, num_values=str(num_values),
        line_max=str(32 * (num_values + 1) + 256), header=_c_string_lines(",".join(header)),
        parse_cases=parse_cases, api_calls=api_calls,
        first_id=f"{P}_{controllers[0].upper()}")


def _generate_casadi(functions: list[ca.Function], *, name: str, internal_prefix: str,
                     directory: Path) -> tuple[str, str]:
    gen = ca.CodeGenerator(name, {"with_header": True, "prefix": internal_prefix})
    for fn in functions:
        gen.add(fn)
    gen.generate(str(directory) + os.sep)
    stem = name[:-2]
    return ((directory / f"{stem}.c").read_text(encoding="utf-8"),
            (directory / f"{stem}.h").read_text(encoding="utf-8"))


def generate_library(*, scenario: Scenario, out_dir: str | Path,
                     controllers: tuple[str, ...] | str = CODEGEN_CONTROLLERS,
                     prefix: str = DEFAULT_PREFIX, design: ControllerDesign | None = None,
                     test_vector_count: int = _TEST_VECTOR_COUNT) -> list[Path]:
    """Write the C library of ``controllers`` to ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose design is baked in (its name must be a word of letters, digits,
        ``-`` and ``_``: it appears in C comments and strings).
    out_dir : str or Path
        Output directory. Replaced as a whole, atomically; it must be new, empty or an
        earlier output of this function (it has ``manifest.json``).
    controllers : tuple of str or str
        ``thm1``, ``thm2`` or both (``"all"``).
    prefix : str
        Prefix of every C symbol and file (:func:`validate_c_identifier`).
    design : ControllerDesign or None
        The constants; default :func:`flnn_sym.controller.controller_design` (certified
        c₀ and m).
    test_vector_count : int
        Random rows per controller in ``test_vectors.csv``.

    Returns
    -------
    list of Path
        The files written, in ``out_dir``.

    Raises
    ------
    CodegenError
        A bad prefix, controller or output directory.
    ScenarioError
        A scenario name that cannot appear in C.

    Notes
    -----
    Everything is written into a temporary sibling directory first and moved into place
    with :func:`flnn_sym.files.replace_directory`, so a failed run leaves an earlier
    library intact. The output is deterministic (no time stamps): regenerating the same
    scenario gives the same bytes.
    """
    validate_c_identifier(prefix)
    controllers = _controllers(controllers)
    _check_scenario_name(scenario)
    out = Path(out_dir)
    _check_out_dir(out)
    design = controller_design(scenario) if design is None else design
    out.parent.mkdir(parents=True, exist_ok=True)
    build = Path(tempfile.mkdtemp(prefix=f".{out.name}.build.", dir=out.parent))
    try:
        kernels = {c: kernel_functions(controller=c, scenario=scenario, design=design,
                                       prefix=prefix) for c in controllers}
        functions = [fn for kf in kernels.values() for fn in kf.all()]
        _, casadi_header = _generate_casadi(functions, name=f"{prefix}_casadi.c",
                                            internal_prefix=f"{prefix}_casadi_",
                                            directory=build)
        model = model_functions()
        traj = trajectory_function(scenario.trajectory)
        plant = [_renamed(model.forward, f"{prefix}_dynamics_forward"),
                 _renamed(traj, f"{prefix}_trajectory")]
        _, plant_header = _generate_casadi(plant, name=f"{prefix}_plant.c",
                                           internal_prefix=f"{prefix}_plant_casadi_",
                                           directory=build)
        texts = _wrapper_sources(scenario=scenario, design=design, prefix=prefix,
                                 kernels=kernels, casadi_header=casadi_header)
        texts["main.c"] = _example_source(scenario=scenario, prefix=prefix,
                                          controllers=controllers, plant_header=plant_header)
        texts["test_vectors.c"] = _test_driver_source(scenario=scenario, prefix=prefix,
                                                      controllers=controllers)
        fill = dict(p=prefix, P=prefix.upper(), version=__version__, scenario=scenario.name,
                    controllers=", ".join(controllers))
        texts["Makefile"] = _fill(_MAKEFILE, **fill)
        texts["CMakeLists.txt"] = _fill(_CMAKE, **fill)
        texts["README.md"] = _fill(_README, **fill)
        texts["scenario.toml"] = scenario_to_toml(scenario)
        for name, text in texts.items():
            write_text(build / name, text)
        write_test_vectors(path=build / "test_vectors.csv", scenario=scenario, design=design,
                           controllers=controllers, count=test_vector_count)
        files = sorted(f.name for f in build.iterdir() if f.is_file())
        digests = {name: hashlib.sha256((build / name).read_bytes()).hexdigest()
                   for name in files}
        write_json(build / _MANIFEST, {
            "generator": _GENERATOR, "version": __version__, "scenario": scenario.name,
            "prefix": prefix, "controllers": list(controllers),
            "library": [f"{prefix}.c", f"{prefix}.h", f"{prefix}_casadi.c",
                        f"{prefix}_casadi.h"],
            "files": digests})
        replace_directory(out, build)
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    return [out / name for name in sorted(files + [_MANIFEST])]


# --------------------------------------------------------------------------- compile, run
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
        ``lib<prefix>.so`` (for ``casadi.external`` and ctypes), when asked for.

    Notes
    -----
    The object ``<prefix>.o`` is in ``build_dir`` too.
    """

    build_dir: Path
    prefix: str
    example: Path
    test_vectors: Path
    shared: Path | None


def _run(command: list[str], *, cwd: Path | None = None, env: dict | None = None,
         timeout: float = 600.0) -> subprocess.CompletedProcess:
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
        Also build ``lib<prefix>.so`` with ``-fPIC``.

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
    prefix = _manifest_prefix(src)
    if prefix is None:
        raise CodegenError("library_dir", f"{src} is not a flnn-sym codegen output")
    build = Path(build_dir) if build_dir is not None else src / "build"
    build.mkdir(parents=True, exist_ok=True)
    build = build.resolve()
    obj = build / f"{prefix}.o"
    _run([cc, *cflags, "-I", str(src), "-c", str(src / f"{prefix}.c"), "-o", str(obj)])
    programs = {}
    for name, source in (("example", "main.c"), ("test_vectors", "test_vectors.c")):
        programs[name] = build / name
        _run([cc, *cflags, *ldflags, "-I", str(src), "-o", str(programs[name]),
              str(src / source), str(obj), "-lm"])
    lib = None
    if shared:
        lib = build / f"lib{prefix}.so"
        _run([cc, *cflags, *ldflags, "-fPIC", "-shared", "-I", str(src), "-o", str(lib),
              str(src / f"{prefix}.c"), "-lm"])
    return CompiledLibrary(build_dir=build, prefix=prefix, example=programs["example"],
                           test_vectors=programs["test_vectors"], shared=lib)


def run_test_vectors(*, executable: str | Path, csv: str | Path, rtol: float = 1e-12,
                     env: dict | None = None) -> dict:
    """Run the generated test driver on a CSV of test vectors.

    Parameters
    ----------
    executable : str or Path
        The compiled ``test_vectors``.
    csv : str or Path
        Rows from :func:`write_test_vectors`.
    rtol : float
        Relative tolerance the driver applies.
    env : dict or None
        Environment (e.g. sanitizer options).

    Returns
    -------
    dict
        ``returncode``, ``rows``, ``max_rel_error`` (quantity → largest relative error),
        ``api_failures``, ``status_failures``, ``value_failures``, ``stdout``, ``stderr``.

    Notes
    -----
    Does not raise on a failed check: the caller asserts on the numbers.
    """
    proc = subprocess.run([str(executable), str(csv), repr(float(rtol))], check=False,
                          capture_output=True, text=True, env=env, timeout=600)
    out = {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr,
           "max_rel_error": {}}
    for line in proc.stdout.splitlines():
        parts = line.split()
        if parts[:1] == ["max_rel_error"] and len(parts) == 3:
            out["max_rel_error"][parts[1]] = float(parts[2])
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
    d = 1 and s(0) from :func:`flnn_sym.controller.initial_state`, and samples it at the
    example's instants. The difference is the sampled controller's zero-order hold and the
    semi-implicit step (both O(h)) and, where the sampled loop is too slow for the
    robustifying term's gain (Theorem 1 at 1 kHz), its chattering; the RK4 plant error is
    O(h⁴).
    """
    controller = _controllers((controller,))[0]
    design = controller_design(scenario) if design is None else design
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "trajectory.csv"
        _run([str(example), controller, str(csv), repr(float(rate))])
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


# --------------------------------------------------------------------------- NumPy law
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
    controller = _controllers((controller,))[0]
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


# --------------------------------------------------------------------------- bench
_BENCH = Template(r"""/* bench.c -- times ${p}_torque + ${p}_step (one controller step). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "${p}.h"

#define SETS ${sets}
#define H ${h}
${inputs}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    long calls, i;
    int repeats, r, status = 0;
    double tau[2], checksum = 0.0;
    ${p}_state s;
    if (argc != 3) {
        fprintf(stderr, "usage: %s CALLS REPEATS\n", argv[0]);
        return 2;
    }
    calls = atol(argv[1]);
    repeats = atoi(argv[2]);
    for (r = 0; r < repeats; ++r) {
        double start, stop;
        ${p}_init(&s, ${cid});
        start = now_ns();
        for (i = 0; i < calls; ++i) {
            const double *x = bench_inputs + 10 * (i % SETS);
            status |= ${p}_torque(&s, (double)i * H, x, x + 2, x + 4, x + 6, x + 8, tau);
            status |= ${p}_step(&s, H);
            checksum += tau[0] + tau[1];
        }
        stop = now_ns();
        printf("ns_per_step %.6f\n", (stop - start) / (double)calls);
    }
    printf("checksum %.17g\nstatus %d\n", checksum, status);
    return status == 0 ? 0 : 1;
}
""")


def _machine() -> str:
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
    try:
        return _run([cc, "--version"]).stdout.splitlines()[0]
    except (OSError, CompileError, IndexError):
        return cc


def _callgrind_instructions(program: Path, counts: tuple[int, int]) -> float | None:
    """Instructions per step: difference of two callgrind runs over the call difference."""
    if shutil.which("valgrind") is None:
        return None
    totals = []
    for calls in counts:
        proc = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
                               str(program), str(calls), "1"], check=False,
                              capture_output=True, text=True, timeout=600)
        match = re.search(r"Collected\s*:\s*(\d+)", proc.stderr)
        if proc.returncode != 0 or match is None:
            return None
        totals.append(int(match.group(1)))
    return (totals[1] - totals[0]) / (counts[1] - counts[0])


def bench_c_step(*, scenario: Scenario, controller: str, calls: int = 1_000_000,
                 repeats: int = 5, python_calls: int = 2000, cc: str = "gcc",
                 instructions: bool = True, design: ControllerDesign | None = None) -> dict:
    """Time one C controller step (torque + adaptation) against Python and NumPy.

    Parameters
    ----------
    scenario : Scenario
        The scenario (the default one for the reported numbers).
    controller : str
        ``thm1`` or ``thm2``.
    calls : int
        Steps per timed C run (at least 10⁶ for the reported number).
    repeats : int
        Timed C runs; the median is reported.
    python_calls : int
        Steps timed through the Python ``casadi.Function`` and through NumPy.
    cc : str
        The C compiler.
    instructions : bool
        Count the instructions per step with valgrind's callgrind.
    design : ControllerDesign or None
        The constants; default the scenario's design.

    Returns
    -------
    dict
        ``name`` (``c_step_<controller>``), ``value`` (ns per step, median), ``unit``
        (``ns``), ``baseline`` (the Python ``casadi.Function`` step), ``baseline_value``
        (ns), ``ratio`` (baseline / value: how many times faster C is), ``numpy_value``,
        ``ratio_numpy``, ``min_value``, ``calls``, ``repeats``, ``instructions`` (per step,
        or None), ``instructions_method``, ``casadi_operations`` (SX operations of law +
        update), ``target_ns``, ``meets_target``, ``period_fraction_10kHz`` (share of a
        100 µs period), ``compiler``, ``cflags``, ``machine``.

    Notes
    -----
    The harness is generated into a temporary directory with the library of ``controller``
    and compiled with ``-std=c99 -O2``; it cycles through 256 seeded input sets near the
    desired trajectory at h = 10⁻⁴ s (a 10 kHz loop). The Python step calls the verified
    ``torque`` and ``adaptation`` functions (NumPy signals, ``k`` converted to a ``DM`` once)
    and applies the same semi-implicit update; the NumPy step is :func:`numpy_step`.
    Instructions are the difference of two callgrind runs (2000 and 12000 steps) over
    10000; without valgrind only ``casadi_operations`` is given.
    """
    controller = _controllers((controller,))[0]
    design = controller_design(scenario) if design is None else design
    h, sets = 1e-4, 256
    rng = np.random.default_rng(_TEST_VECTOR_SEED)
    traj = trajectory_function(scenario.trajectory)
    table = []
    for t in rng.uniform(0.0, scenario.simulation.t_final, sets):
        q_d, dq_d, ddq_d, _ = (np.array(v, dtype=float).ravel() for v in traj(t))
        table.append(np.concatenate([q_d + rng.normal(0, 0.05, 2), dq_d + rng.normal(0, 0.1, 2),
                                     q_d, dq_d, ddq_d]))
    table = np.array(table)
    cflags = ("-std=c99", "-O2")
    with tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / "lib"
        generate_library(scenario=scenario, out_dir=lib, controllers=(controller,),
                         prefix=DEFAULT_PREFIX, design=design, test_vector_count=1)
        kernels = kernel_functions(controller=controller, scenario=scenario, design=design)
        write_text(lib / "bench.c", _BENCH.substitute(
            p=DEFAULT_PREFIX, sets=str(sets), h=_c_double(h),
            cid=f"{DEFAULT_PREFIX.upper()}_{controller.upper()}",
            inputs=_c_array("bench_inputs", table.ravel())))
        program = Path(tmp) / "bench"
        _run([cc, *cflags, "-I", str(lib), "-o", str(program), str(lib / "bench.c"),
              str(lib / f"{DEFAULT_PREFIX}.c"), "-lm"])
        _run([str(program), str(min(calls, 10_000)), "1"])           # warm-up
        proc = _run([str(program), str(calls), str(repeats)])
        per_step = [float(line.split()[1]) for line in proc.stdout.splitlines()
                    if line.startswith("ns_per_step")]
        count = _callgrind_instructions(program, (2000, 12000)) if instructions else None

    value = statistics.median(per_step)
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    k = design.constants()
    n = scenario.flnn.neurons
    s0 = initial_state(scenario, controller)
    kappa = design.kappa1 if controller == "thm2" else design.kappa
    S_W = np.linalg.inv(np.eye(n) + h * kappa * design.F)
    S_D = np.linalg.inv(np.eye(DELTA_SIZE) + h * design.kappa2 * design.Gamma) \
        if controller == "thm2" else np.eye(DELTA_SIZE)

    k_dm = ca.DM(k)      # converted once, as a Python control loop would

    def python_run(count: int) -> float:
        W, D = np.zeros((n, 2)), (s0[4 + 2 * n:] if controller == "thm2"
                                   else np.zeros(DELTA_SIZE))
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
        W = np.zeros((n, 2))
        D = s0[4 + 2 * n:] if controller == "thm2" else np.zeros(DELTA_SIZE)
        start = time.perf_counter()
        for i in range(count):
            x = table[i % sets]
            _, _, _, W, D = step(x[0:2], x[2:4], x[4:6], x[6:8], x[8:10], W, D, h)
        return (time.perf_counter() - start) / count * 1e9

    python_run(50)
    numpy_run(50)
    python_value = statistics.median(python_run(python_calls) for _ in range(3))
    numpy_value = statistics.median(numpy_run(python_calls) for _ in range(3))
    operations = kernels.law.n_instructions() + kernels.update.n_instructions()
    return {
        "name": f"c_step_{controller}", "value": value, "unit": "ns",
        "baseline": "the same step through the Python casadi.Function calls",
        "baseline_value": python_value, "ratio": python_value / value,
        "numpy_value": numpy_value, "ratio_numpy": numpy_value / value,
        "min_value": min(per_step), "calls": calls, "repeats": repeats,
        "instructions": count,
        "instructions_method": ("valgrind callgrind, instructions per step (torque + step)"
                                if count is not None else
                                "not measured (no valgrind): see casadi_operations"),
        "casadi_operations": operations, "target_ns": TARGET_STEP_NS,
        "meets_target": value <= TARGET_STEP_NS,
        "period_fraction_10kHz": value / 1e5, "compiler": _compiler_version(cc),
        "cflags": " ".join(cflags), "machine": _machine(),
    }
