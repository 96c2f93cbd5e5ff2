"""The outcome of ``flnn-sym check-certificate``: an item, a certificate, a whole file.

Each re-checked claim is an item with one verdict of :mod:`flnn_sym.verify.verdict`:
``proved``, ``violated`` (with a counterexample), ``held on samples`` (no counterexample among
the points searched, not proved between them) or ``inconclusive``. A certificate, and the
file, is violated if any item is, proved if every item is, else the worst of its items;
``flnn-sym check-certificate`` exits 0, 1 or 3 (:data:`EXIT_CODES`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..verify.verdict import INCONCLUSIVE, PROVED, SAMPLED, VIOLATED, worst_status

__all__ = [
    "EXIT_CODES",
    "RecheckItem",
    "CertificateRecheck",
    "RecheckResult",
    "overall_status",
    "point_text",
]

EXIT_CODES = {PROVED: 0, VIOLATED: 1, SAMPLED: 3, INCONCLUSIVE: 3}
"""``flnn-sym check-certificate`` exits with these (2: a missing or malformed file): 0 only
when every claim is proved."""


@dataclass(frozen=True)
class RecheckItem:
    """One re-checked claim.

    Parameters
    ----------
    id : str
        The claim, e.g. ``lam_min_Q`` or ``eps_N``.
    status : str
        ``proved``, ``violated``, ``held on samples`` or ``inconclusive``
        (:mod:`flnn_sym.verify.verdict`).
    detail : str
        Why, in one line.
    counterexample : dict or None
        For a refutation: the point (or vector) that breaks the claim.

    Notes
    -----
    Built by :func:`flnn_sym.certify.recheck.check_certificate`.
    """

    id: str
    status: str
    detail: str
    counterexample: dict | None = None

    def as_dict(self) -> dict:
        """Return the item as a JSON-ready dict.

        Returns
        -------
        dict
            ``id, status, detail`` and ``counterexample`` when there is one.

        Notes
        -----
        The counterexample's numbers are floats.
        """
        out = {"id": self.id, "status": self.status, "detail": self.detail}
        if self.counterexample is not None:
            out["counterexample"] = self.counterexample
        return out



def overall_status(statuses) -> str:
    """The verdict of several re-checked items (or certificates).

    Parameters
    ----------
    statuses : iterable of str
        Verdicts of :mod:`flnn_sym.verify.verdict`.

    Returns
    -------
    str
        ``violated`` if any is; ``proved`` if every one is (and there is one); else the worst
        of them (:func:`flnn_sym.verify.verdict.worst_status`), ``inconclusive`` for none.

    Notes
    -----
    A file with nothing proved is never proved.
    """
    statuses = list(statuses)
    if VIOLATED in statuses:
        return VIOLATED
    if statuses and all(s == PROVED for s in statuses):
        return PROVED
    return worst_status(statuses) if statuses else INCONCLUSIVE


@dataclass(frozen=True)
class CertificateRecheck:
    """The re-check of one certificate of the file.

    Parameters
    ----------
    theorem : str
        ``thm1`` or ``thm2``.
    name : str
        The certificate's name (``paper``, ``gamma``, ...).
    items : tuple of RecheckItem
        Every claim re-checked.

    Notes
    -----
    Its status is :func:`overall_status` of its items.
    """

    theorem: str
    name: str
    items: tuple[RecheckItem, ...]

    @property
    def status(self) -> str:
        """str : The certificate's outcome."""
        return overall_status(i.status for i in self.items)

    def item(self, id: str) -> RecheckItem:
        """The item ``id``.

        Parameters
        ----------
        id : str
            E.g. ``eps_N``.

        Returns
        -------
        RecheckItem
            The item.

        Notes
        -----
        Raises StopIteration for an unknown id.
        """
        return next(i for i in self.items if i.id == id)

    def as_dict(self) -> dict:
        """Return the re-check as a JSON-ready dict.

        Returns
        -------
        dict
            ``theorem, name, status, items``.

        Notes
        -----
        One entry of :meth:`RecheckResult.as_dict`'s ``certificates``.
        """
        return {"theorem": self.theorem, "name": self.name, "status": self.status,
                "items": [i.as_dict() for i in self.items]}


@dataclass(frozen=True)
class RecheckResult:
    """The re-check of a whole certificate file.

    Parameters
    ----------
    scenario : str
        The scenario's name.
    certificates : tuple of CertificateRecheck
        One per certificate of the file.
    search : dict
        What the search for counterexamples covered (points, local maximisations, seed).
    scenario_sha256 : str
        The content hash of the scenario the file was checked against (pin it).

    Notes
    -----
    Returned by :func:`flnn_sym.certify.recheck.check_certificate`; ``exit_code`` is what the
    CLI exits with.
    """

    scenario: str
    certificates: tuple[CertificateRecheck, ...]
    search: dict = field(default_factory=dict)
    scenario_sha256: str = ""

    @property
    def status(self) -> str:
        """str : :func:`overall_status` of the certificates."""
        return overall_status(c.status for c in self.certificates)

    @property
    def exit_code(self) -> int:
        """int : 0 proved, 1 violated, 3 held on samples or inconclusive."""
        return EXIT_CODES[self.status]

    def certificate(self, theorem: str, name: str) -> CertificateRecheck:
        """The re-check of one certificate.

        Parameters
        ----------
        theorem : str
            ``thm1`` or ``thm2``.
        name : str
            Its name.

        Returns
        -------
        CertificateRecheck
            The first match.

        Notes
        -----
        Raises StopIteration when there is none.
        """
        return next(c for c in self.certificates if c.theorem == theorem and c.name == name)

    def as_dict(self) -> dict:
        """Return the result as a JSON-ready dict.

        Returns
        -------
        dict
            ``scenario, scenario_sha256, status, exit_code, search, certificates``.

        Notes
        -----
        ``flnn-sym check-certificate --json`` could print it; the CLI prints the summary.
        """
        return {"scenario": self.scenario, "scenario_sha256": self.scenario_sha256,
                "status": self.status,
                "exit_code": self.exit_code, "search": self.search,
                "certificates": [c.as_dict() for c in self.certificates]}

    def summary_lines(self) -> list[str]:
        """What ``flnn-sym check-certificate`` prints.

        Returns
        -------
        list of str
            The scenario's content hash, then per certificate a status line and one line per
            item that is not proved; the last line is ``check-certificate: <status> (exit <code>)``.

        Notes
        -----
        A violated item's line carries its counterexample.
        """
        lines = [f"check-certificate: scenario {self.scenario!r}, content sha256 "
                 f"{self.scenario_sha256}"]
        for c in self.certificates:
            lines.append(f"check-certificate: {c.theorem} [{c.name}]: {c.status}")
            for i in c.items:
                if i.status == PROVED:
                    continue
                line = f"  {i.status.upper()} {i.id}: {i.detail}"
                if i.counterexample is not None:
                    line += f"; counterexample {point_text(i.counterexample)}"
                lines.append(line)
        return lines + [f"check-certificate: {self.status} (exit {self.exit_code})"]


def point_text(point: dict) -> str:
    """A point of S (or a counterexample) as one line of text.

    Parameters
    ----------
    point : dict
        Floats, lists of floats and dicts by name.

    Returns
    -------
    str
        ``name = value`` pairs, six significant digits.

    Notes
    -----
    Entries of other types are left out.
    """
    parts = []
    for key, value in point.items():
        if isinstance(value, float):
            parts.append(f"{key} = {value:.6g}")
        elif isinstance(value, list) and all(isinstance(v, float) for v in value):
            parts.append(f"{key} = ({', '.join(f'{v:.6g}' for v in value)})")
        elif isinstance(value, dict):
            parts.append(f"{key} = {value}")
    return ", ".join(parts)


