"""The status codes of the C API: one table, from which the C constants and texts are generated.

:data:`STATUS_TABLE` is the one source: ``<prefix>.h`` gets the constants and the
documentation of each code from it, ``<prefix>_config.h`` the text ``<prefix>_status_string``
returns and the set of codes that latch a fault, and :mod:`flnn_sym.codegen.vectors` the
statuses it expects.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["StatusCode", "STATUS_TABLE", "STATUS_CODES", "LATCHING_STATUSES"]


@dataclass(frozen=True)
class StatusCode:
    """One status code of the C API.

    Parameters
    ----------
    name : str
        The name after the prefix: ``<PREFIX>_<name>``.
    value : int
        Its value.
    text : str
        What ``<prefix>_status_string`` returns for it (no ``"`` or ``\\``).
    meaning : tuple of str
        Its documentation in ``<prefix>.h``, one comment line each; ``${p}``, ``${P}`` stand
        for the prefix (filled by :func:`flnn_sym.codegen.render.fill`).
    latches : bool
        Whether ``<prefix>_torque`` or ``<prefix>_step`` returning it latches a fault: every
        later call returns ``<PREFIX>_ERR_FAULT_LATCHED`` until ``<prefix>_reset``.

    Notes
    -----
    :meth:`as_dict` is the JSON form.
    """

    name: str
    value: int
    text: str
    meaning: tuple[str, ...]
    latches: bool = False

    def as_dict(self) -> dict:
        """Return the code as a JSON-ready dict.

        Returns
        -------
        dict
            ``name``, ``value``, ``text``, ``meaning`` (a list), ``latches``.

        Notes
        -----
        Field names as in the dataclass.
        """
        out = asdict(self)
        out["meaning"] = list(self.meaning)
        return out


STATUS_TABLE = (
    StatusCode("OK", 0, "ok", ("success.",)),
    StatusCode("ERR_ARGUMENT", 1,
               "bad argument (NULL pointer, unknown controller or buffer too small)",
               ("a NULL pointer, an unknown controller (or a state that",
                "${p}_init did not set up) or a buffer smaller than",
                "${P}_IMAGE_SIZE. Nothing changes (tau_out, if not NULL,",
                "is zero).")),
    StatusCode("ERR_NONFINITE_INPUT", 2, "non-finite input: torque zero, fault latched",
               ("q, dq, q_d, dq_d or ddq_d holds a NaN or an infinity (from",
                "${p}_set_weights: W_hat or Delta_hat does; nothing changes",
                "and nothing latches)."),
               latches=True),
    StatusCode("ERR_NONFINITE_OUTPUT", 3, "non-finite result: nothing committed, fault latched",
               ("from ${p}_torque: finite inputs gave a non-finite tau, u_c",
                "or f_hat (overflow); from ${p}_step: W_hat or Delta_hat",
                "would become non-finite (or Delta_hat negative). Nothing",
                "is committed."),
               latches=True),
    StatusCode("ERR_NO_TORQUE", 4, "step without a successful torque since the last step",
               ("${p}_step without a successful ${p}_torque since the last",
                "step, ${p}_set_weights, ${p}_reset or ${p}_restore:",
                "nothing changes, nothing latches.")),
    StatusCode("ERR_INPUT_RANGE", 5, "angle or acceleration beyond its limit: fault latched",
               ("|q_i| or |q_d_i| > ${P}_Q_MAX, or |ddq_d_i| > ${P}_DDQ_MAX",
                "(finite, but no sensor or trajectory of this arm gives it)."),
               latches=True),
    StatusCode("ERR_SPEED_RANGE", 6, "joint speed beyond its limit: fault latched",
               ("|dq_i| or |dq_d_i| > ${P}_DQ_MAX.",),
               latches=True),
    StatusCode("ERR_PERIOD", 7, "sample period not in (0, h_max]: fault latched",
               ("h of ${p}_step is not a number in (0, ${P}_H_MAX]",
                "(zero, negative, NaN, infinite or a missed deadline).",
                "Nothing is stepped."),
               latches=True),
    StatusCode("ERR_TIME", 8, "time not finite or decreasing: fault latched",
               ("t of ${p}_torque is a NaN or an infinity, or smaller than",
                "the t of the last successful ${p}_torque (state->t).",
                "Equal times are accepted."),
               latches=True),
    StatusCode("ERR_FAULT_LATCHED", 9, "a fault is latched: call reset",
               ("an earlier call latched a fault (state->fault holds its",
                "status): ${p}_torque gives tau_out = 0 and ${p}_step does",
                "nothing until ${p}_reset (or ${p}_init).")),
    StatusCode("ERR_WEIGHT_RANGE", 10,
               "weights out of range (Delta_hat negative, or not zero for thm1)",
               ("from ${p}_set_weights: a Delta_hat_i < 0 (Theorem 2: the",
                "estimates of bounds are >= 0, assumption A2) or, for",
                "Theorem 1, a Delta_hat_i != 0. Nothing changes.")),
    StatusCode("ERR_IMAGE", 11, "not a valid state image (magic, size, CRC or content)",
               ("from ${p}_restore: the bytes are not an image ${p}_save",
                "wrote (wrong magic, CRC-32 mismatch: corrupted, or invalid",
                "content). Nothing changes.")),
    StatusCode("ERR_IMAGE_FOREIGN", 12,
               "state image of another library (version, design, real type)",
               ("from ${p}_restore: a valid image, written by a library of",
                "another version, design (SHA-256) or real type. Nothing",
                "changes.")),
    StatusCode("ERR_BUILD", 13,
               "library compiled with flags that change IEEE arithmetic",
               ("from ${p}_init: the library's self-test found arithmetic",
                "that is not IEEE 754 as written (-ffast-math and its parts",
                "-fassociative-math, -freciprocal-math, -fno-signed-zeros):",
                "rebuild without them. The state stays unusable.")),
)
"""Every status code of the C API, in value order."""

STATUS_CODES = {code.name: code.value for code in STATUS_TABLE}
"""Name → value of :data:`STATUS_TABLE` (``<PREFIX>_OK`` … ``<PREFIX>_ERR_BUILD``)."""

LATCHING_STATUSES = tuple(code.name for code in STATUS_TABLE if code.latches)
"""The codes that latch a fault when ``<prefix>_torque`` or ``<prefix>_step`` returns them."""
