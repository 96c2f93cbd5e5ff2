"""``flnn-sym derive``: run every derivation stage and write ``derivations/``.

Each stage module offers ``stage(scenario) -> StageResult``; this module lists them, joins
their Markdown into the documents of :data:`DOCUMENTS` and their checks into
``checks.json``. The same scenario gives the same bytes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import dynamics, error_system, inertia, lyapunov
from .checks import Check, StageResult
from .files import json_text, write_text
from .scenario import Scenario

__all__ = ["DOCUMENTS", "STAGES", "Derivation", "derive", "write_derivation"]

STAGES: dict[str, Callable[[Scenario], StageResult]] = {
    "dynamics": dynamics.stage,
    "inertia": inertia.stage,
    "error_system": error_system.stage,
    "lyapunov": lyapunov.stage,
}
"""Stage name → stage function, in pipeline order."""

DOCUMENTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("dynamics.md", ("dynamics", "inertia")),
    ("error_system.md", ("error_system",)),
    ("lyapunov.md", ("lyapunov",)),
)
"""Document file name → the stages whose Markdown it joins, in order."""


@dataclass(frozen=True)
class Derivation:
    """The result of :func:`derive`.

    Parameters
    ----------
    documents : dict of str to str
        File name → Markdown.
    checks : tuple of Check
        Every check of every stage, in pipeline order.

    Notes
    -----
    :func:`write_derivation` writes it; the same scenario gives the same bytes.
    """

    documents: dict[str, str]
    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        """bool : True when every check passed."""
        return all(c.passed for c in self.checks)

    def checks_json(self) -> str:
        """Return the text of ``checks.json``.

        Returns
        -------
        str
            ``{"checks": [{"id", "equation", "kind", "method", "passed", "detail"}, ...]}``.

        Notes
        -----
        Deterministic: key and check order are fixed.
        """
        return json_text({"checks": [c.as_dict() for c in self.checks]})


def derive(scenario: Scenario) -> Derivation:
    """Run every stage of :data:`STAGES` on ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The scenario; stages that depend on it use its numbers (bounds, P, ...).

    Returns
    -------
    Derivation
        Documents and checks.

    Notes
    -----
    Writes nothing; see :func:`write_derivation`.
    """
    results = {name: fn(scenario) for name, fn in STAGES.items()}
    documents = {}
    for file_name, names in DOCUMENTS:
        documents[file_name] = "\n\n".join(results[n].markdown.rstrip() for n in names) + "\n"
    checks = tuple(c for r in results.values() for c in r.checks)
    ids = [c.id for c in checks]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise RuntimeError(f"duplicate check ids: {duplicates}")
    return Derivation(documents=documents, checks=checks)


def write_derivation(derivation: Derivation, *, out_dir: str | Path) -> list[Path]:
    """Write the documents and ``checks.json`` into ``out_dir``, each file atomically.

    Parameters
    ----------
    derivation : Derivation
        From :func:`derive`.
    out_dir : str or Path
        Target directory, created if missing.

    Returns
    -------
    list of Path
        The files written.

    Notes
    -----
    Files are written in a fixed order; each one is replaced atomically.
    """
    out = Path(out_dir)
    written = [write_text(out / name, text) for name, text in derivation.documents.items()]
    written.append(write_text(out / "checks.json", derivation.checks_json()))
    return written
