"""Verdicts: the statuses, the record of one check, how parts combine, the exit code.

The words are the one vocabulary of every verdict of flnn_sym: ``flnn-sym verify``'s checks
and ``flnn-sym check-certificate``'s re-checked claims
(:mod:`flnn_sym.certify.recheck_results`) both use them, each with one meaning:
``proved`` (holds on the whole stated set, by exact or outward-rounded arithmetic or a sound
branch and bound), ``held on samples`` (held at every sample, not proved between them),
``violated`` (shown false by a counterexample), ``inconclusive`` (neither shown true nor
false) and ``not certifiable`` (proved that no certificate of the theorem's form closes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .titles import CHECK_TITLES

__all__ = [
    "PROVED",
    "SAMPLED",
    "VIOLATED",
    "INCONCLUSIVE",
    "NOT_CERTIFIABLE",
    "STATUSES",
    "Part",
    "CheckResult",
    "combine",
    "worst_status",
    "exit_code",
    "jsonable",
]

PROVED = "proved"
SAMPLED = "held on samples"
VIOLATED = "violated"
INCONCLUSIVE = "inconclusive"
NOT_CERTIFIABLE = "not certifiable"
"""Proved that no certificate of the theorem's form closes (at every box scale tried): a
conclusive verdict, unlike ``inconclusive``."""
STATUSES = (PROVED, SAMPLED, NOT_CERTIFIABLE, INCONCLUSIVE, VIOLATED)
"""Verdicts, from best to worst; a combined verdict is the worst of its parts."""


class Part(NamedTuple):
    """One part of a check: a proof (decisive) or a set of samples.

    Parameters
    ----------
    what : str
        What the part establishes.
    status : str
        One of :data:`STATUSES`.
    decisive : bool
        The part covers every state (a proof), not only samples.

    Notes
    -----
    A tuple, so :func:`combine` takes plain ``(what, status, decisive)`` too.
    """

    what: str
    status: str
    decisive: bool

    def as_dict(self) -> dict:
        """Return the part as a JSON-ready dict.

        Returns
        -------
        dict
            ``what, status, decisive``.

        Notes
        -----
        One entry of a check's ``parts`` in ``verify.json``.
        """
        return {"what": self.what, "status": self.status, "decisive": self.decisive}


@dataclass(frozen=True)
class CheckResult:
    """The verdict of one check (over one run, or over the certificate alone).

    Parameters
    ----------
    id : str
        Key of :data:`flnn_sym.verify.CHECK_TITLES`.
    status : str
        One of :data:`STATUSES`.
    detail : str
        One line: what was checked and how it came out.
    worst : dict
        The worst sample: ``margin`` (rhs − lhs, or tolerance − |difference|),
        ``relative_margin``, ``t``, ``x``, ``lhs``, ``rhs`` and, for a violation,
        ``re_evaluated`` (both sides recomputed at that point alone).
    samples : int
        Samples checked (0 for a proof).
    parts : tuple of Part
        The parts it combines.

    Notes
    -----
    :func:`combine` gives the status of several parts; a sampled part is never a proof.
    """

    id: str
    status: str
    detail: str
    worst: dict = field(default_factory=dict)
    samples: int = 0
    parts: tuple[Part, ...] = ()

    @property
    def check(self) -> int:
        """int : The number of the check (1–6) in :data:`flnn_sym.verify.CHECK_TITLES`."""
        return CHECK_TITLES[self.id][0]

    def as_dict(self) -> dict:
        """Return the check as a JSON-ready dict.

        Returns
        -------
        dict
            ``id, check (1–6), statement, equation, status, detail, samples, worst, parts``.

        Notes
        -----
        ``worst.margin`` is the check's worst margin.
        """
        number, statement, equation = CHECK_TITLES[self.id]
        return {"id": self.id, "check": number, "statement": statement,
                "equation": equation, "status": self.status, "detail": self.detail,
                "samples": self.samples, "worst": jsonable(self.worst),
                "parts": [p.as_dict() for p in self.parts]}


def jsonable(obj):
    """``obj`` with numpy values as Python ones and non-finite floats as None.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, tuples, arrays and numbers.

    Returns
    -------
    object
        The same structure, JSON-ready (a str enum stays a str).

    Notes
    -----
    Applied once, at the JSON boundary (:meth:`VerifyReport.as_dict`).
    """
    if isinstance(obj, dict):
        return {(str(k) if isinstance(k, str) else k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, str):
        return str(obj)
    return obj


def combine(parts) -> str:
    """Combine the verdicts of the parts of one check.

    Parameters
    ----------
    parts : iterable of Part or (what, status, decisive)
        A decisive part covers every state (a proof); the others are samples.

    Returns
    -------
    str
        ``violated`` if any part is; else ``proved`` if a decisive part is proved; else
        ``inconclusive`` if any part is; else ``held on samples``.

    Notes
    -----
    A sampled part never turns into a proof: only a decisive part can.
    """
    parts = list(parts)
    statuses = [p[1] for p in parts]
    if VIOLATED in statuses:
        return VIOLATED
    if any(p[1] == PROVED and p[2] for p in parts):
        return PROVED
    if INCONCLUSIVE in statuses:
        return INCONCLUSIVE
    return SAMPLED


def worst_status(statuses) -> str:
    """The worst of several verdicts.

    Parameters
    ----------
    statuses : iterable of str
        Verdicts.

    Returns
    -------
    str
        The last of them in the order of :data:`STATUSES`; ``proved`` for none.

    Notes
    -----
    The verdict of a certificate is the worst of its checks.
    """
    rank = {s: i for i, s in enumerate(STATUSES)}
    statuses = list(statuses)
    return max(statuses, key=lambda s: rank[s]) if statuses else PROVED


def exit_code(statuses) -> int:
    """The exit code of a set of verdicts.

    Parameters
    ----------
    statuses : iterable of str
        Verdicts.

    Returns
    -------
    int
        1 if any is ``violated``, 3 if none is but one is ``inconclusive``, 4 if neither but
        one is ``not certifiable``, else 0.

    Notes
    -----
    Exit 2 (bad input, a theorem that does not apply) is raised before any check runs.
    """
    statuses = list(statuses)
    if VIOLATED in statuses:
        return 1
    if INCONCLUSIVE in statuses:
        return 3
    if NOT_CERTIFIABLE in statuses:
        return 4
    return 0

