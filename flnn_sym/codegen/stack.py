"""Sizes the header states: the state's numbers, the save image and the stack per call.

:func:`stack_bounds` bounds the stack one API call uses from the code alone (no compiler
needed at generation): each function's frame is bounded by the bytes of everything it could
keep there (its parameters, every local of the kernels and arrays it calls, spilled) plus
a fixed allowance per frame for the return address, saved registers and alignment, and a
call's bound is the deepest chain of such frames. ``tests/test_codegen.py`` measures the
real use with ``-fstack-usage`` (gcc and clang, x86-64 and ARMv7-M, -O0, -O2, -Os) and
checks that every measured chain stays below the bound.
"""

from __future__ import annotations

import re

from ..design.controller import DELTA_SIZE

__all__ = ["FRAME_ALLOWANCE", "POINTER_BYTES", "state_reals", "image_size", "kernel_locals",
           "stack_bounds"]

FRAME_ALLOWANCE = 96
"""Bytes allowed per frame besides its variables: return address, frame pointer, the
callee-saved registers a frame may push (x86-64: 6 × 8; ARMv7-M: r4–r11 and lr, 36, and
s16–s31, 64, with an FPU) rounded up, and alignment to 16 bytes."""

POINTER_BYTES = 8
"""The largest pointer and size_t of the targets (x86-64)."""


def state_reals(*, neurons: int, s_w_size: int, s_delta_size: int) -> str:
    """The number of reals in ``<prefix>_state``, as the header's no-padding check reads it.

    Parameters
    ----------
    neurons : int
        N.
    s_w_size, s_delta_size : int
        Distinct entries of the leakage caches.

    Returns
    -------
    str
        The count, as decimal text.

    Notes
    -----
    W_hat, Delta_hat, t, tau, u_c, f_hat, dW_hat, dDelta_hat, h, S_W, S_Delta.
    """
    nw = 2 * neurons
    return str(nw + DELTA_SIZE + 1 + 6 + nw + DELTA_SIZE + 1 + s_w_size + s_delta_size)


def image_size(*, neurons: int, real: str) -> int:
    """Bytes of a ``<prefix>_save`` image.

    Parameters
    ----------
    neurons : int
        N.
    real : str
        ``double`` or ``float``.

    Returns
    -------
    int
        56 header bytes, W_hat, Delta_hat and t, and the 4 bytes of the CRC-32.

    Notes
    -----
    The layout is api.c's (``API_IMAGE_CRC``); api.c checks the two agree.
    """
    return 56 + (2 * neurons + DELTA_SIZE + 1) * (4 if real == "float" else 8) + 4


def kernel_locals(kernel_text: str) -> dict[str, tuple[int, int]]:
    """Per kernel function of ``<prefix>_kernels.h``: its real locals and its parameters.

    Parameters
    ----------
    kernel_text : str
        The text of ``<prefix>_kernels.h``.

    Returns
    -------
    dict
        Function name → (reals declared in its body, pointer parameters).

    Notes
    -----
    CasADi declares its work registers ``a00, a01, …`` on lines of their own.
    """
    out = {}
    for match in re.finditer(r"^static void (\w+)\((.*?)\)\n\{\n(.*?)^\}", kernel_text,
                             re.M | re.S):
        params = match.group(2).count("*restrict")
        locals_ = sum(len(line.split(",")) for line in match.group(3).splitlines()
                      if re.match(r"\s+(double|float) a\w+", line))
        out[match.group(1)] = (locals_, params)
    return out


def stack_bounds(*, kernel_text: str, real: str, neurons: int, s_w_size: int,
                 s_delta_size: int) -> dict[str, int]:
    """Bytes of stack each API call uses at most (the library's frames; libm's on top).

    Parameters
    ----------
    kernel_text : str
        The text of ``<prefix>_kernels.h``.
    real : str
        ``double`` or ``float``.
    neurons : int
        N.
    s_w_size, s_delta_size : int
        Distinct entries of the leakage caches.

    Returns
    -------
    dict
        ``torque``, ``step``, ``save``, ``restore``, ``init`` → bytes.

    Notes
    -----
    A frame's bound is :data:`FRAME_ALLOWANCE` plus its parameters (:data:`POINTER_BYTES`
    each), its reals and a fixed number of scalar locals; a kernel's reals are its CasADi
    registers. ``torque`` = its frame and the deeper of the law kernel and the refusal path;
    ``step`` = its frame (with W_hat and Delta_hat of the next step) and the deepest of the
    update kernel, the leakage kernel and the preparation path; ``restore`` = its frame
    (with the decoded numbers) and ``init``; ``save`` its frame and the CRC's; ``init`` the
    largest of the small calls (init, set_weights, reset, status_string …).
    """
    rb = 4 if real == "float" else 8
    frame = FRAME_ALLOWANCE
    nw = 2 * neurons

    def frame_of(*, reals: int = 0, pointers: int = 0, scalars: int = 8) -> int:
        return frame + rb * reals + POINTER_BYTES * (pointers + scalars)

    kernels = kernel_locals(kernel_text)

    def deepest(suffix: str) -> int:
        found = [frame_of(reals=r, pointers=p) for name, (r, p) in kernels.items()
                 if name.endswith(suffix)]
        return max(found, default=frame)

    small = frame_of(reals=4, pointers=4)               # fill, copy, bits, checks …
    init = frame_of(reals=2, pointers=2) + small
    refuse = frame_of(reals=2, pointers=8) + frame_of(pointers=2) + small
    torque = frame_of(reals=2, pointers=8) + max(deepest("_law"), refuse, small)
    prepare = frame_of(reals=1, pointers=1) + max(deepest("_leakage"), small)
    step = frame_of(reals=nw + DELTA_SIZE + 1, pointers=1) + max(deepest("_update"), prepare,
                                                                  small)
    save = frame_of(pointers=3) + small
    restore = frame_of(reals=nw + DELTA_SIZE + 1, pointers=3) + max(init, small)
    return {"torque": torque, "step": step, "save": save, "restore": restore, "init": init}
