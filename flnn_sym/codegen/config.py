"""The generated configuration header ``<prefix>_config.h``: what ``api.c`` is compiled over.

``api.c`` (package data) is plain C, the same for every library; this header gives it the
names (prefix macros), the controllers (an X-macro over the CasADi kernels), the status
texts and the latching codes (from :data:`flnn_sym.codegen.status.STATUS_TABLE`), the design
constants as ``static const`` arrays, the bits of the plausibility limits and the bytes of
the design's SHA-256.
"""

from __future__ import annotations

import hashlib
import struct

import numpy as np

from .. import __version__
from ..design.controller import DELTA_SIZE, ControllerDesign, initial_state
from ..scenario import Scenario
from .limits import PlausibilityLimits
from .literals import c_array, c_real
from .render import render
from .status import STATUS_TABLE

__all__ = ["design_sha256", "initial_weights", "real_bits", "config_header"]


def design_sha256(design: ControllerDesign) -> str:
    """SHA-256 of the design constants ``k``, as ``<PREFIX>_DESIGN_SHA256`` gives it.

    Parameters
    ----------
    design : ControllerDesign
        The constants.

    Returns
    -------
    str
        64 hexadecimal digits.

    Notes
    -----
    Over the bytes of ``k`` (ConstantsLayout order) as little-endian IEEE 754 doubles, so
    the hash names the numbers, not their printing; ``manifest.json`` records it too.
    """
    k = np.ascontiguousarray(design.constants(), dtype="<f8")
    return hashlib.sha256(k.tobytes()).hexdigest()


def initial_weights(scenario: Scenario, controller: str) -> tuple[np.ndarray, np.ndarray]:
    """Ŵ(0) (vec, column-major) and Δ̂(0) of ``controller``, as the library starts them.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str
        ``thm1`` or ``thm2``.

    Returns
    -------
    tuple of ndarray
        (2N,) zeros and (5,) Δ̂(0) (zeros for ``thm1``).

    Raises
    ------
    ValueError
        If Ŵ(0) is not zero (the header documents Ŵ(0) = 0).

    Notes
    -----
    From :func:`flnn_sym.design.controller.initial_state`.
    """
    n = scenario.flnn.neurons
    s0 = initial_state(scenario, controller)
    W0 = s0[4:4 + 2 * n]
    D0 = s0[4 + 2 * n:] if controller == "thm2" else np.zeros(DELTA_SIZE)
    if np.any(W0 != 0):
        raise ValueError("W_hat(0) must be zero")
    return W0, np.where(D0 == 0, 0.0, D0)      # -0 as +0, as the library stores it


def real_bits(value: float, real: str = "double") -> str:
    """The bits of ``value`` rounded to ``real``, as a C integer constant.

    Parameters
    ----------
    value : float
        A finite number.
    real : str
        ``double`` or ``float``.

    Returns
    -------
    str
        ``UINT64_C(0x...)`` or ``UINT32_C(0x...)``.

    Notes
    -----
    The library compares the bits of its inputs with these (``API_Q_MAX_BITS`` …), so the
    checks need no floating-point comparison.
    """
    if real == "float":
        return f"UINT32_C(0x{struct.unpack('<I', struct.pack('<f', value))[0]:08X})"
    return f"UINT64_C(0x{struct.unpack('<Q', struct.pack('<d', value))[0]:016X})"


def _k_groups(design: ControllerDesign) -> list[tuple[str, int]]:
    """The labelled runs of ``k``, one per constant of the layout."""
    groups = []
    for name, (r, c) in design.layout.shapes().items():
        label = name if (r, c) == (1, 1) else f"{name} ({r}x{c}{', column-major' if c > 1 else ''})"
        groups.append((label, r * c))
    return groups


def config_header(*, scenario: Scenario, design: ControllerDesign, prefix: str,
                  controllers: tuple[str, ...], limits: PlausibilityLimits,
                  real: str = "double", tau_max: tuple[float, float] | None = None,
                  adapts_delta: dict[str, bool] | None = None,
                  uniform_step: dict[str, bool] | None = None) -> str:
    """The text of ``<prefix>_config.h``.

    Parameters
    ----------
    scenario : Scenario
        The scenario (name, initial weights).
    design : ControllerDesign
        The constants baked in.
    prefix : str
        The library's prefix.
    controllers : tuple of str
        The controllers, in library order.
    limits : PlausibilityLimits
        The plausibility limits (their bits: ``API_Q_MAX_BITS`` …).
    real : str
        ``double`` or ``float``: the type of the arrays.
    tau_max : tuple of float or None
        Torque limits (defines ``API_TAU_MAX``), or None for none. [N m]
    adapts_delta : dict or None
        Controller → whether its step changes Δ̂ (``<prefix>_<c>_ADAPTS_DELTA``); default
        all.
    uniform_step : dict or None
        Controller → whether its step is z + s ż with one s per block
        (``<prefix>_<c>_UNIFORM_STEP``, :attr:`KernelFunctions.uniform_step`); default none.

    Returns
    -------
    str
        The header (template ``config.h``).

    Notes
    -----
    One line per controller in ``API_CONTROLLERS``, per status code in
    ``API_STATUS_TEXTS`` and per latching code in ``API_LATCHING``; the arrays are exact
    (:func:`flnn_sym.codegen.literals.c_array`).
    """
    p, P = prefix, prefix.upper()
    entries = [f"X({P}_{c.upper()}, {p}_{c})" for c in controllers]
    statuses = [f'X({P}_{code.name}, "{code.text}")' for code in STATUS_TABLE]
    arrays = []
    for c in controllers:
        W0, D0 = initial_weights(scenario, c)
        adapts = True if adapts_delta is None else adapts_delta[c]
        arrays.append(f"/* {c} steps Delta_hat: {'yes' if adapts else 'no (its law is zero)'} */")
        arrays.append(f"#define {p}_{c}_ADAPTS_DELTA {'1u' if adapts else '0u'}")
        uniform = False if uniform_step is None else uniform_step[c]
        step = "z + s dz, one s per block" if uniform else "its update kernel"
        arrays.append(f"/* {c}'s step: {step} */")
        arrays.append(f"#define {p}_{c}_UNIFORM_STEP {'1u' if uniform else '0u'}")
        arrays.append(f"/* W_hat(0), Delta_hat(0) of {c} */")
        arrays.append(c_array(f"{p}_{c}_W_hat0", W0, real=real))
        arrays.append(c_array(f"{p}_{c}_Delta_hat0", D0, real=real))
    tau_max_config = ""
    if tau_max is not None:
        torques = ", ".join(c_real(v, real) for v in tau_max)
        tau_max_config = (f"/* Torque limits [N m] (flnn-sym codegen --tau-max): the torque is "
                          f"clamped, the\n * adaptation frozen while it is. */\n"
                          f"#define API_TAU_MAX {{{torques}}}\n")
    latching = [f"X({P}_{code.name})" for code in STATUS_TABLE if code.latches]
    digest = bytes.fromhex(design_sha256(design))
    design_bytes = ", ".join(f"0x{b:02X}u" for b in digest)
    return render(
        "config.h", p=p, P=P, version=__version__, scenario=scenario.name,
        k_size=str(design.layout.size), tau_max_config=tau_max_config,
        q_max_bits=real_bits(limits.q_max, real), dq_max_bits=real_bits(limits.dq_max, real),
        ddq_max_bits=real_bits(limits.ddq_max, real), h_max_bits=real_bits(limits.h_max, real),
        design_bytes=design_bytes,
        controller_entries=" \\\n".join(f"    {e}" for e in entries),
        status_entries=" \\\n".join(f"    {s}" for s in statuses),
        latching_entries=" \\\n".join(f"    {e}" for e in latching),
        k_array=c_array(f"{p}_k", design.constants(), groups=_k_groups(design), real=real),
        initial_arrays="\n".join(arrays))
