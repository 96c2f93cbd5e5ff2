"""The theorem a certificate or a verification is about: a typed choice, not a bare string.

Stage before :mod:`flnn_sym.certify.certificates` and :mod:`flnn_sym.verify`, which both use it.
:class:`Theorem` is str-valued (``"thm1"``, ``"thm2"``), so JSON files, command-line options
and the controller names of :data:`flnn_sym.design.controller.CONTROLLERS` keep their strings.
"""

from __future__ import annotations

import enum

__all__ = ["Theorem", "THEOREMS"]


class Theorem(str, enum.Enum):
    """Theorem 1 (the FLNN controller with ε_N) or Theorem 2 (the Δ̂-adaptive controller).

    Parameters
    ----------
    value : str
        ``"thm1"`` or ``"thm2"``; also the name of the theorem's controller.
    names, module, qualname, type, start, boundary : optional
        The functional API of :class:`enum.Enum` (not used here).

    Notes
    -----
    A member equals, hashes and formats as its string (``f"{Theorem.THM1}"`` is ``thm1`` on
    every Python version), so it can key the same dicts and caches as the string.
    """

    THM1 = "thm1"
    THM2 = "thm2"

    __str__ = str.__str__
    __format__ = str.__format__

    @property
    def title(self) -> str:
        """str : ``Theorem 1`` or ``Theorem 2``."""
        return "Theorem 1" if self is Theorem.THM1 else "Theorem 2"


THEOREMS = (Theorem.THM1, Theorem.THM2)
"""Both theorems, in order."""
