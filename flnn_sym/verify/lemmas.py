"""The symbolic lemmas of :mod:`flnn_sym.derivation.lyapunov` behind each state-independent link."""

from __future__ import annotations

from dataclasses import replace

from ..caches import cached
from ..design.theorem import Theorem
from .verdict import PROVED, VIOLATED, CheckResult, Part

__all__ = ["LEMMAS", "lemma_results", "with_lemmas"]

LEMMAS = {
    Theorem.THM1: {"chain.16_17": ("lyapunov.trace_identity", "lyapunov.young",
                                   "lyapunov.eq16_to_eq17"),
                   "chain.17_19": ("lyapunov.eq17_to_eq19",),
                   "assumption.Delta_hat_Psi": ()},
    Theorem.THM2: {"chain.16_17": ("lyapunov.trace_identity", "lyapunov.thm2_delta_identity",
                                   "lyapunov.thm2_chain"),
                   "chain.17_19": ("lyapunov.thm2_eq19",),
                   "assumption.Delta_hat_Psi": ("lyapunov.thm2_invariance",)},
}
"""The symbolic lemmas of :mod:`flnn_sym.derivation.lyapunov` behind each state-independent link; a
link is proved when its lemmas are and its numeric conditions hold exactly."""


@cached(maxsize=2)
def lemma_results(theorem: Theorem) -> dict:
    """The lemma checks of ``theorem`` by id (cached).

    Parameters
    ----------
    theorem : Theorem
        Which theorem's lemmas.

    Returns
    -------
    dict of str to Check
        :func:`flnn_sym.derivation.lyapunov.check_theorem1` or ``check_theorem2`` (Theorem 2 with
        Theorem 1's trace identity, which it reuses).
    """
    from ..derivation.lyapunov import check_theorem1, check_theorem2

    checks = check_theorem1() if theorem == Theorem.THM1 else check_theorem2()
    if theorem == Theorem.THM2:
        checks = [*checks, *(c for c in check_theorem1() if c.id == "lyapunov.trace_identity")]
    return {c.id: c for c in checks}


def with_lemmas(result: CheckResult, ids: tuple, theorem: Theorem | None = None) -> CheckResult:
    """Add the symbolic lemmas behind a link to its (exact, numeric) proof part.

    Parameters
    ----------
    result : CheckResult
        The link's proof part.
    ids : tuple of str
        The lemmas (:data:`LEMMAS`).
    theorem : Theorem or None
        Whose lemmas (default: Theorem 2 if any id is a ``lyapunov.thm2`` lemma).

    Returns
    -------
    CheckResult
        Violated, naming the lemmas, when one does not hold.

    Notes
    -----
    The lemma part is decisive: a failing lemma makes the link violated.
    """
    if not ids:
        return result
    theorem = theorem or (Theorem.THM2 if any(i.startswith("lyapunov.thm2") for i in ids)
                          else Theorem.THM1)
    lemmas = lemma_results(theorem)
    failed = [i for i in ids if i not in lemmas or not lemmas[i].passed]
    part = Part("lemmas " + ", ".join(ids) + " (symbolic, flnn_sym.derivation.lyapunov)",
                VIOLATED if failed else PROVED, True)
    if failed:
        return replace(result, status=VIOLATED, parts=result.parts + (part,),
                       detail=f"the symbolic lemma(s) {', '.join(failed)} do not hold; "
                              + result.detail)
    return replace(result, parts=result.parts + (part,),
                   detail=result.detail + f"; lemmas {', '.join(ids)} proved symbolically")
