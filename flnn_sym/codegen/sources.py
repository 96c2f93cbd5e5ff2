"""The C sources of the library other than CasADi's: header, API, example, test driver, build.

Each is a template under ``templates/`` (:mod:`flnn_sym.codegen.render`) filled with
values computed here; the per-controller and per-status parts are one line each.
``<prefix>.c`` is ``library.c`` around the package's ``api.c``, which is plain C over
``<prefix>_config.h`` (:mod:`flnn_sym.codegen.config`).
"""

from __future__ import annotations

import re

import numpy as np

from .. import __version__
from ..design.controller import DELTA_SIZE, ControllerDesign, initial_state
from ..scenario import PARAM_NAMES, Scenario
from .casadi_text import kernel_sizes
from .config import design_sha256
from .kernels import KernelFunctions
from .limits import PlausibilityLimits
from .literals import (
    c_array,
    c_double,
    c_real,
    c_string_lines,
    comment_safe,
    matrix_text,
    number_text,
)
from .names import CONTROLLER_IDS
from .render import fill, render, template_text
from .stack import image_size, stack_bounds, state_reals
from .status import STATUS_TABLE
from .vectors import VECTOR_GROUPS, vector_csv_columns

__all__ = ["EXAMPLE_RATE", "LIBM_CALLS", "API_TEMPLATE", "version_parts", "header_source",
           "library_source", "example_source", "vectors_driver_source", "build_files"]

EXAMPLE_RATE = 1000.0
"""Sample rate of the example's fixed-step loop. [Hz]"""

LIBM_CALLS = ("exp", "sin", "cos", "sqrt", "fabs")
"""The libm functions the kernels call (``f`` versions in single precision)."""

API_TEMPLATE = "api.c"
"""The template of the API: plain C over ``<prefix>_config.h``, copied into ``<prefix>.c``."""

_DESCRIBE = {
    "thm1": "Theorem 1: tau = M0 zeta + H0 - W_hat' phi + u_c (8), u_c of (10), weight law (12)",
    "thm2": "Theorem 2: tau of (8) with u_c of (25), weight law (26), bound law (27)",
}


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
            lines[-1] = f"{name} = {number_text(v)}    ({notes[name]}; {where})"
        elif c == 1 or np.array_equal(v, np.diag(np.diag(v))):
            lines.append(f"    = {matrix_text(v)}")
        else:
            lines.extend(f"    [{', '.join(number_text(x) for x in row)}]" for row in v)
        start += r * c
    return lines


def _status_lines(P: str, p: str) -> str:
    """The STATUS section of the header comment, from the status table."""
    heads = [f"{P}_{code.name} ({code.value})" for code in STATUS_TABLE]
    width = max(len(h) for h in heads) + 1
    lines = []
    for head, code in zip(heads, STATUS_TABLE, strict=True):
        if 5 + width + max(len(m) for m in code.meaning) <= 100:
            lines.append(f" *   {head.ljust(width)}{code.meaning[0]}")
            lines.extend(" *" + " " * (3 + width) + line for line in code.meaning[1:])
        else:
            lines.append(f" *   {head} ")
            lines.extend(" *" + " " * 8 + line for line in code.meaning)
    return fill("\n".join(lines), "STATUS_TABLE", p=p, P=P)


def version_parts(version: str = __version__) -> tuple[int, int, int]:
    """MAJOR, MINOR, PATCH of a version string ``X.Y.Z`` (trailing text ignored).

    Parameters
    ----------
    version : str
        E.g. ``0.1.0``.

    Returns
    -------
    tuple of int
        The three numbers (each below 1000).

    Raises
    ------
    RuntimeError
        If the version does not start with three numbers below 1000 (a packaging fault:
        ``<PREFIX>_VERSION_NUMBER`` is MAJOR * 1000000 + MINOR * 1000 + PATCH).

    Notes
    -----
    ``0.1.0`` gives (0, 1, 0) and ``<PREFIX>_VERSION_NUMBER`` 1000.
    """
    match = re.match(r"(\d+)\.(\d+)\.(\d+)", version)
    parts = tuple(int(g) for g in match.groups()) if match else ()
    if len(parts) != 3 or any(v >= 1000 for v in parts):
        raise RuntimeError(f"flnn_sym version {version!r} is not MAJOR.MINOR.PATCH with "
                           "numbers below 1000")
    return parts                                    # type: ignore[return-value]


def header_source(*, scenario: Scenario, design: ControllerDesign, prefix: str,
                  kernels: dict[str, KernelFunctions], limits: PlausibilityLimits,
                  real: str = "double", tau_max: tuple[float, float] | None = None,
                  kernel_text: str = "") -> str:
    """The text of ``<prefix>.h``, the API a control loop includes.

    Parameters
    ----------
    scenario : Scenario
        The scenario (name, description, initial bounds).
    design : ControllerDesign
        The constants, listed in the header comment.
    prefix : str
        The library's prefix.
    kernels : dict
        Controller → :class:`~flnn_sym.codegen.kernels.KernelFunctions`, in library order.
    limits : PlausibilityLimits
        The plausibility limits (``<PREFIX>_Q_MAX`` …).
    real : str
        ``double`` or ``float``: ``<prefix>_real``.
    tau_max : tuple of float or None
        The torque limits, or None. [N m]
    kernel_text : str
        The text of ``<prefix>_kernels.h`` (its locals size the stack bounds).

    Returns
    -------
    str
        The header (template ``header.h``).

    Notes
    -----
    The status constants and their documentation come from
    :data:`~flnn_sym.codegen.status.STATUS_TABLE`; the sizes of the state's caches from the
    leakage kernels' outputs; the stack bounds from :func:`flnn_sym.codegen.stack.stack_bounds`.
    """
    p, P = prefix, prefix.upper()
    controllers = tuple(kernels)
    n = scenario.flnn.neurons
    delta0 = "unused (thm1)"
    if "thm2" in controllers:
        D0 = initial_state(scenario, "thm2")[4 + 2 * n:]
        delta0 = "[" + ", ".join(number_text(v) for v in D0) + "] (thm2)"
    tau_max_doc = tau_max_macro = ""
    if tau_max is not None:
        shown = ", ".join(number_text(v) for v in tau_max)
        tau_max_macro = (f"\n#define {P}_TAU_MAX_1 {c_real(tau_max[0], real)}   /* torque limits "
                         f"[N m] */\n#define {P}_TAU_MAX_2 {c_real(tau_max[1], real)}")
        tau_max_doc = (f"\n *\n * TORQUE LIMITS (flnn-sym codegen --tau-max): |tau_i| <= "
                       f"[{shown}] N m."
                       f"\n * A torque beyond a limit is clamped to it and, while it is, the "
                       f"adaptation is\n * frozen (anti-windup: the step keeps W_hat and "
                       f"Delta_hat; state->saturated is 1).\n * Saturation is outside the "
                       f"assumptions of Theorems 1 and 2: their guarantees do not\n * cover "
                       f"a saturating loop.")
    libm = ", ".join(f"{f}f" if real == "float" else f for f in LIBM_CALLS)
    major, minor, patch = version_parts()
    s_w = max(kf.leakage.sparsity_out(0).nnz() for kf in kernels.values())
    s_delta = max(kf.leakage.sparsity_out(1).nnz() for kf in kernels.values())
    stack = stack_bounds(kernel_text=kernel_text, real=real, neurons=n, s_w_size=s_w,
                         s_delta_size=s_delta)
    latching = [f"{P}_{code.name}" for code in STATUS_TABLE if code.latches]
    latching_lines = "\n".join(" *     " + ", ".join(latching[i:i + 3]) + ","
                               for i in range(0, len(latching), 3)).rstrip(",") + ":"
    return render(
        "header.h", p=p, P=P, version=__version__, scenario=scenario.name, real=real,
        version_major=str(major), version_minor=str(minor), version_patch=str(patch),
        version_number=str(major * 1_000_000 + minor * 1000 + patch),
        real_bits="32" if real == "float" else "64", design_sha256=design_sha256(design),
        libm=libm, tau_max_doc=tau_max_doc, tau_max_macro=tau_max_macro,
        q_max=number_text(limits.q_max), dq_max=number_text(limits.dq_max),
        ddq_max=number_text(limits.ddq_max), h_max=number_text(limits.h_max),
        q_max_c=c_real(limits.q_max, real), dq_max_c=c_real(limits.dq_max, real),
        ddq_max_c=c_real(limits.ddq_max, real), h_max_c=c_real(limits.h_max, real),
        latching_lines=latching_lines,
        weights_indent=" " * len(f"{p}_status {p}_set_weights("),
        description=comment_safe(scenario.description),
        controller_lines="\n".join(f" *   {P}_{c.upper()}: {_DESCRIBE[c]}."
                                    for c in controllers),
        first_id=f"{P}_{controllers[0].upper()}", status_lines=_status_lines(P, p),
        constants_lines="\n".join(f" *   {comment_safe(line)}"
                                   for line in _constants_comment(design)),
        delta0=delta0, neurons=str(n), w_size=str(2 * n), delta_size=str(DELTA_SIZE),
        k_size=str(design.layout.size), s_w_size=str(s_w), s_delta_size=str(s_delta),
        image_size=str(image_size(neurons=n, real=real)),
        state_reals=state_reals(neurons=n, s_w_size=s_w, s_delta_size=s_delta),
        stack_torque=str(stack["torque"]), stack_step=str(stack["step"]),
        stack_save=str(stack["save"]), stack_restore=str(stack["restore"]),
        stack_init=str(stack["init"]), stack_max=str(max(stack.values())),
        controller_enum=",\n".join(f"    {P}_{c.upper()} = {CONTROLLER_IDS[c]}"
                                    for c in controllers),
        status_enum=",\n".join(f"    {P}_{code.name} = {code.value}" for code in STATUS_TABLE),
        torque_indent=" " * len(f"{p}_status {p}_torque("))


def library_source(*, scenario: Scenario, prefix: str) -> str:
    """The text of ``<prefix>.c``: the configuration include, then the package's ``api.c``.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its name, for the comment).
    prefix : str
        The library's prefix.

    Returns
    -------
    str
        The source (template ``library.c``).

    Notes
    -----
    ``api.c`` is inserted unchanged: the only prefix-dependent line is the include.
    """
    return render("library.c", p=prefix, version=__version__, scenario=scenario.name,
                  api=template_text(API_TEMPLATE).rstrip("\n"))


def example_source(*, scenario: Scenario, prefix: str, controllers: tuple[str, ...],
                   plant_header: str) -> str:
    """The text of ``main.c``: the controller against the simulated true arm.

    Parameters
    ----------
    scenario : Scenario
        True arm, trajectory, disturbance, horizon and initial errors.
    prefix : str
        The library's prefix.
    controllers : tuple of str
        The library's controllers.
    plant_header : str
        Text of ``<prefix>_plant.h`` (CasADi: forward dynamics and trajectory).

    Returns
    -------
    str
        The example (template ``main.c``).

    Notes
    -----
    RK4 at the loop rate (:data:`EXAMPLE_RATE` by default), zero-order hold of the torque.
    """
    p = prefix
    traj, fwd = f"{p}_trajectory", f"{p}_dynamics_forward"
    for name in (traj, fwd):
        kernel_sizes(plant_header, name)
    s0 = initial_state(scenario, controllers[0])
    arm = scenario.robot_true
    true_arm = ", ".join(f"{name} = {number_text(getattr(arm, name))}" for name in PARAM_NAMES)
    return render(
        "main.c", p=p, P=p.upper(), version=__version__, scenario=scenario.name,
        true_arm=comment_safe(true_arm), rate=f"{EXAMPLE_RATE:g}",
        t_final=f"{scenario.simulation.t_final:g}",
        t_final_c=c_double(scenario.simulation.t_final), rate_c=c_double(EXAMPLE_RATE),
        tau_d=comment_safe(", ".join(scenario.trajectory.tau_d)),
        q_d=comment_safe(", ".join(scenario.trajectory.q_d)), param_names=", ".join(PARAM_NAMES),
        p_array=c_array("example_p", arm.vector()), d_array=c_array("example_d", np.ones(2)),
        y0_array=c_array("example_y0", s0[:4]), traj=traj, fwd=fwd,
        names=", ".join(controllers),
        controller_names="\n".join(f'    "{c}",' for c in controllers),
        controller_ids="\n".join(f"    {p.upper()}_{c.upper()}," for c in controllers))


def vectors_driver_source(*, scenario: Scenario, prefix: str, controllers: tuple[str, ...],
                          group_rtol: dict[str, float], limits: PlausibilityLimits,
                          real: str = "double") -> str:
    """The text of ``test_vectors.c``, the driver that checks the library against the CSV.

    Parameters
    ----------
    scenario : Scenario
        The scenario (network size fixes the CSV's columns).
    prefix : str
        The library's prefix.
    controllers : tuple of str
        The library's controllers.
    group_rtol : dict
        Quantity (:data:`~flnn_sym.codegen.vectors.VECTOR_GROUPS`) → its relative tolerance
        without a command-line argument (``make check``, ``ctest``): 1e-12 each in double,
        the derived bounds of :func:`flnn_sym.codegen.precision.float_tolerance` in float.
    limits : PlausibilityLimits
        The plausibility limits (the API checks feed values just beyond them).
    real : str
        ``double`` or ``float``.

    Returns
    -------
    str
        The driver (template ``test_vectors.c``).

    Notes
    -----
    The CSV header it expects is :func:`~flnn_sym.codegen.vectors.vector_csv_columns`.
    """
    header = vector_csv_columns(scenario.flnn.neurons)
    num_values = len(header) - 1
    rtol = ", ".join(repr(float(group_rtol[g])) for g in VECTOR_GROUPS)
    return render(
        "test_vectors.c", p=prefix, P=prefix.upper(), version=__version__,
        scenario=scenario.name, num_values=str(num_values), group_rtol=rtol,
        rtol_text=", ".join(f"{g} {group_rtol[g]:.3g}" for g in VECTOR_GROUPS),
        line_max=str(32 * (num_values + 1) + 256), header=c_string_lines(",".join(header)),
        controller_names="\n".join(f'    "{c}",' for c in controllers),
        controller_ids="\n".join(f"    {prefix.upper()}_{c.upper()}," for c in controllers),
        controller_adapts="\n".join(f"    {1 if c == 'thm2' else 0}," for c in controllers),
        group_names=", ".join(f'"{g}"' for g in VECTOR_GROUPS))


def build_files(*, scenario: Scenario, prefix: str,
                controllers: tuple[str, ...]) -> dict[str, str]:
    """The texts of ``Makefile``, ``CMakeLists.txt`` and the library's ``README.md``.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its name, for the comments).
    prefix : str
        The library's prefix.
    controllers : tuple of str
        The library's controllers.

    Returns
    -------
    dict
        File name → text.

    Notes
    -----
    The templates write a literal ``$`` as ``$$`` (``$$(CC)``, ``$${CMAKE_...}``).
    """
    major, minor, patch = version_parts()
    values = dict(p=prefix, P=prefix.upper(), version=f"{major}.{minor}.{patch}",
                  scenario=scenario.name, controllers=", ".join(controllers),
                  version_major_minor=f"{major}.{minor}")
    used = {"Makefile": ("p", "version", "scenario"),
            "CMakeLists.txt": ("p", "P", "version", "scenario", "version_major_minor"),
            "README.md": ("p", "version", "scenario", "controllers")}
    return {name: render(name, **{k: values[k] for k in keys}) for name, keys in used.items()}
