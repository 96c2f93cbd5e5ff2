"""Validated integration of the closed loop: proved enclosures of the run itself.

:func:`enclose_run` encloses the solution of a scenario's closed loop (the simulation's own
CasADi right-hand side) by an interval Taylor method with Lohner's QR wrapping control
(:mod:`.lohner`, :mod:`.integrate`), the Taylor coefficients coming from interval Taylor-mode
differentiation of the CasADi instruction list in C (:mod:`.program`, :mod:`.native`). The
result gives proved [lo, hi] of max |e_i| and max ‖x‖ over [T/2, T], or where and why the
enclosure stopped; :func:`certificate_of` and :func:`check_certificate` make it re-checkable
without the simulation. The ``enclose`` command is :mod:`.command` (``add_arguments``, ``run``).
Every import of the rest of flnn_sym goes through :mod:`.sources`.
"""

from .certificate import CheckResult, certificate_of, check_certificate
from .run import EnclosureInputError, EnclosureResult, enclose_run

__all__ = ["CheckResult", "EnclosureInputError", "EnclosureResult", "certificate_of",
           "check_certificate", "enclose_run"]
