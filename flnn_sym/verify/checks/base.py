"""The record of one numbered check: its ids, titles, static part and run part."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from ..sampled import RunContext
from ..verdict import CheckResult

__all__ = ["NumberedCheck", "Outcome"]


@dataclass(frozen=True)
class Outcome:
    """What one check found along one run.

    Parameters
    ----------
    checks : dict of str to CheckResult
        The verdicts, by id.
    numbers : dict
        Numbers the check measured for the report (e.g. the entry times of check 4).

    Notes
    -----
    The numbers end up in :class:`flnn_sym.verify.RunNumbers`.
    """

    checks: dict
    numbers: dict = field(default_factory=dict)


def _no_static(certificate, *, scenario, design, samples) -> dict:
    """No static parts: the default ``static`` of a :class:`NumberedCheck`.

    Parameters
    ----------
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    scenario : Scenario
        The scenario.
    design : ControllerDesign
        The controller.
    samples : SampleSet
        The samples of S.

    Returns
    -------
    dict
        Empty.

    Notes
    -----
    A check that only looks at runs needs no static part.
    """
    return {}


@dataclass(frozen=True)
class NumberedCheck:
    """One numbered check.

    Parameters
    ----------
    number : int
        Its number (1–6).
    titles : tuple of (id, statement, equation)
        Every id it can report, in report order, with the statement and the paper's
        equation.
    run : callable
        ``run(ctx: RunContext) -> Outcome``: the check along one run.
    static : callable
        ``static(certificate, *, scenario, design, samples) -> dict of str to CheckResult``:
        the parts that do not depend on a run (proofs on the certificate alone, S).

    Notes
    -----
    :func:`flnn_sym.verify.run_checks` and :func:`flnn_sym.verify.static_checks` walk
    :data:`flnn_sym.verify.registry.REGISTRY`.
    """

    number: int
    titles: tuple[tuple[str, str, str], ...]
    run: Callable[[RunContext], Outcome]
    static: Callable[..., dict[str, CheckResult]] = _no_static
