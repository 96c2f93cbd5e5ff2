"""The C sources of the library other than CasADi's: header, API, example, test driver, build.

Each is a template under ``templates/`` (:mod:`flnn_sym.codegen.render`) filled with
values computed here; the per-controller and per-status parts are one line each.
``<prefix>.c`` is ``library.c`` around the package's ``api.c``, which is plain C over
``<prefix>_config.h`` (:mod:`flnn_sym.codegen.config`).
"""

from __future__ import annotations

import numpy as np

from .. import __version__
from ..controller import DELTA_SIZE, ControllerDesign, initial_state
from ..scenario import PARAM_NAMES, Scenario
from .config import design_sha256
from .kernels import KernelFunctions, kernel_sizes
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
from .status import SIGNAL_LIMIT, STATUS_TABLE
from .vectors import vector_csv_columns

__all__ = ["EXAMPLE_RATE", "LIBM_CALLS", "API_TEMPLATE", "header_source", "library_source",
           "example_source", "vectors_driver_source", "build_files"]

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
    lines = []
    for code in STATUS_TABLE:
        head = f"{P}_{code.name} ({code.value})".ljust(len(P) + 24)
        lines.append(f" *   {head} {code.meaning[0]}")
        lines.extend(" *" + " " * 32 + line for line in code.meaning[1:])
    return fill("\n".join(lines), "STATUS_TABLE", p=p, P=P)


def header_source(*, scenario: Scenario, design: ControllerDesign, prefix: str,
                  kernels: dict[str, KernelFunctions], real: str = "double",
                  tau_max: tuple[float, float] | None = None) -> str:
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
    real : str
        ``double`` or ``float``: ``<prefix>_real``.
    tau_max : tuple of float or None
        The torque limits, or None. [N m]

    Returns
    -------
    str
        The header (template ``header.h``).

    Notes
    -----
    The status enum and its documentation come from
    :data:`~flnn_sym.codegen.status.STATUS_TABLE`; the sizes of the state's caches from the
    leakage kernels' sparsity.
    """
    p, P = prefix, prefix.upper()
    controllers = tuple(kernels)
    delta0 = "unused (thm1)"
    if "thm2" in controllers:
        D0 = initial_state(scenario, "thm2")[4 + 2 * scenario.flnn.neurons:]
        delta0 = "[" + ", ".join(number_text(v) for v in D0) + "] (thm2)"
    tau_max_doc = tau_max_macro = ""
    if tau_max is not None:
        limits = ", ".join(number_text(v) for v in tau_max)
        tau_max_macro = (f"\n#define {P}_TAU_MAX_1 {c_real(tau_max[0], real)}   /* torque limits "
                         f"[N m] */\n#define {P}_TAU_MAX_2 {c_real(tau_max[1], real)}")
        tau_max_doc = (f"\n *\n * TORQUE LIMITS (flnn-sym codegen --tau-max): |tau_i| <= "
                       f"[{limits}] N m."
                       f"\n * A torque beyond a limit is clamped to it and, while it is, the "
                       f"adaptation is\n * frozen (anti-windup: the step keeps W_hat and "
                       f"Delta_hat; state->saturated is 1).\n * Saturation is outside the "
                       f"assumptions of Theorems 1 and 2: their guarantees do not\n * cover "
                       f"a saturating loop.")
    libm = ", ".join(f"{f}f" if real == "float" else f for f in LIBM_CALLS)
    return render(
        "header.h", p=p, P=P, version=__version__, scenario=scenario.name, real=real,
        real_bits="32" if real == "float" else "64", design_sha256=design_sha256(design),
        signal_limit=c_real(SIGNAL_LIMIT, real), libm=libm, tau_max_doc=tau_max_doc,
        tau_max_macro=tau_max_macro,
        weights_indent=" " * len(f"{p}_status {p}_set_weights("),
        description=comment_safe(scenario.description),
        controller_lines="\n".join(f" *   {P}_{c.upper()}: {_DESCRIBE[c]}."
                                    for c in controllers),
        first_id=f"{P}_{controllers[0].upper()}", status_lines=_status_lines(P, p),
        constants_lines="\n".join(f" *   {comment_safe(line)}"
                                   for line in _constants_comment(design)),
        delta0=delta0, neurons=str(scenario.flnn.neurons),
        w_size=str(2 * scenario.flnn.neurons), delta_size=str(DELTA_SIZE),
        k_size=str(design.layout.size),
        s_w_size=str(max(kf.leakage.sparsity_out(0).nnz() for kf in kernels.values())),
        s_delta_size=str(max(kf.leakage.sparsity_out(1).nnz() for kf in kernels.values())),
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


def _controller_table(prefix: str, controllers: tuple[str, ...]) -> str:
    """The rows of the example's and the driver's ``controllers[]`` table."""
    return "\n".join(f'    {{"{c}", {prefix.upper()}_{c.upper()}}},' for c in controllers)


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
        names=", ".join(controllers), controller_table=_controller_table(p, controllers))


def vectors_driver_source(*, scenario: Scenario, prefix: str, controllers: tuple[str, ...],
                          default_rtol: float = 1e-12) -> str:
    """The text of ``test_vectors.c``, the driver that checks the library against the CSV.

    Parameters
    ----------
    scenario : Scenario
        The scenario (network size fixes the CSV's columns).
    prefix : str
        The library's prefix.
    controllers : tuple of str
        The library's controllers.
    default_rtol : float
        The relative tolerance without a command-line argument (``make check``, ``ctest``):
        1e-12 in double, the derived bound of
        :func:`flnn_sym.codegen.precision.float_tolerance` in float.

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
    return render(
        "test_vectors.c", p=prefix, P=prefix.upper(), version=__version__,
        scenario=scenario.name, num_values=str(num_values), default_rtol=repr(float(default_rtol)),
        line_max=str(32 * (num_values + 1) + 256), header=c_string_lines(",".join(header)),
        controller_table=_controller_table(prefix, controllers))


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
    values = dict(p=prefix, P=prefix.upper(), version=__version__, scenario=scenario.name,
                  controllers=", ".join(controllers))
    used = {"Makefile": ("p", "version", "scenario"),
            "CMakeLists.txt": ("p", "P", "version", "scenario"),
            "README.md": ("p", "version", "scenario", "controllers")}
    return {name: render(name, **{k: values[k] for k in keys}) for name, keys in used.items()}
