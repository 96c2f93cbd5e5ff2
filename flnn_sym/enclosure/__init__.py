"""Validated integration of the closed loop: proved enclosures of the run itself.

:func:`enclose_run` encloses the solution of a scenario's closed loop (the simulation's own
CasADi right-hand side) by an interval Taylor method with Lohner's QR wrapping control
(:mod:`.lohner`, :mod:`.integrate`), the Taylor coefficients coming from interval Taylor-mode
differentiation of the CasADi instruction list in C (:mod:`.program`, :mod:`.native`). The
result gives proved [lo, hi] of max |e_i| and max ‖x‖ over [T/2, T], or where and why the
enclosure stopped; :func:`certificate_of` and :func:`check_certificate` make it re-checkable
without the simulation. The ``enclose`` command is :mod:`.command` (``add_arguments``, ``run``).
Every import of the rest of flnn_sym goes through :mod:`.sources`. The names below are
imported on first access (PEP 562), so that the command line's parser
(:mod:`.arguments`) does not load the integrator.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {"CheckResult": "certificate", "certificate_of": "certificate",
            "check_certificate": "certificate", "EnclosureInputError": "run",
            "EnclosureResult": "run", "enclose_run": "run"}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Import the module that defines ``name`` on first access (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'flnn_sym.enclosure' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, with the lazy re-exports."""
    return sorted(set(globals()) | set(__all__))
