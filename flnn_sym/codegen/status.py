"""The status codes of the C API: one table, from which the C enum and texts are generated.

:data:`STATUS_TABLE` is the one source: ``<prefix>.h`` gets the enum and the documentation
of each code from it, ``<prefix>_config.h`` the text ``<prefix>_status_string`` returns, and
:mod:`flnn_sym.codegen.vectors` the statuses it expects.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["SIGNAL_LIMIT", "StatusCode", "STATUS_TABLE", "STATUS_CODES"]

SIGNAL_LIMIT = 1.0e4
"""Largest |q|, |dq|, |q_d|, |dq_d|, |ddq_d| the library accepts (``<PREFIX>_SIGNAL_LIMIT``).

In SI units (rad, rad/s, rad/s²) no arm reaches it; beyond it the torque of (8) grows
without meaning (q1 = 1e300 gave τ = 2e301 N m) and libm's argument reduction slows down."""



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

    Notes
    -----
    :meth:`as_dict` is the JSON form.
    """

    name: str
    value: int
    text: str
    meaning: tuple[str, ...]

    def as_dict(self) -> dict:
        """Return the code as a JSON-ready dict.

        Returns
        -------
        dict
            ``name``, ``value``, ``text``, ``meaning`` (a list).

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
               "bad argument (NULL pointer, unknown controller, or h not a finite number > 0)",
               ("a NULL pointer, an unknown controller, or an h that is not a",
                "finite number > 0. Nothing changes (tau_out, if not NULL, is",
                "zero).")),
    StatusCode("ERR_NONFINITE_INPUT", 2, "non-finite input: torque zero, adaptation frozen",
               ("t, q, dq, q_d, dq_d or ddq_d holds a NaN or an infinity:",
                "tau_out = 0 and the adaptation is frozen (the next",
                "${p}_step returns ${P}_ERR_NO_TORQUE and changes nothing).")),
    StatusCode("ERR_NONFINITE_OUTPUT", 3, "non-finite result: torque zero, nothing committed",
               ("from ${p}_torque: finite inputs gave a non-finite torque",
                "(overflow): tau_out = 0, adaptation frozen as above;",
                "from ${p}_step: W_hat or Delta_hat would become",
                "non-finite (e.g. a non-finite derivative): not committed.")),
    StatusCode("ERR_NO_TORQUE", 4, "step without a successful torque since the last step",
               ("${p}_step without a successful ${p}_torque since the last",
                "step: nothing changes.")),
    StatusCode("ERR_INPUT_RANGE", 5, "input out of range: torque zero, adaptation frozen",
               ("q, dq, q_d, dq_d or ddq_d is finite but beyond",
                "${P}_SIGNAL_LIMIT in magnitude (no arm turns, moves or",
                "accelerates that far in SI units; such a value is a fault):",
                "tau_out = 0 and the adaptation is frozen as above.")),
)
"""Every status code of the C API, in value order."""

STATUS_CODES = {code.name: code.value for code in STATUS_TABLE}
"""Name → value of :data:`STATUS_TABLE` (``<PREFIX>_OK`` … ``<PREFIX>_ERR_INPUT_RANGE``)."""
