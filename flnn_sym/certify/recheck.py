"""Re-checking a certificate file from scratch: ``flnn-sym check-certificate``.

A stage after :mod:`flnn_sym.verify`: it reads ``certificate.json``
(:mod:`flnn_sym.verify.certificate_file`, read by :mod:`flnn_sym.certify.recheck_file`) and
re-verifies every claim in it without caches and, where it can, by a different code path from
the one that built it:

- the scenario is read back from the file's own ``scenario_toml`` (unless one is given);
- the matrices are decided exactly, c₀ and m re-derived by interval branch and bound, λ, δ
  and the ultimate bounds recomputed in interval arithmetic, the closure decided in exact
  rationals (:mod:`flnn_sym.certify.recheck_items`);
- ε_N (Theorem 1) and η (Theorem 2) are attacked by a search of S for a point above them
  (:mod:`flnn_sym.certify.recheck_search`), then re-proved by branch and bound (ε_N) or
  re-derived (η) (:mod:`flnn_sym.certify.recheck_proofs`).

Each item is ``proved``, ``violated`` (with a counterexample), ``held on samples`` or
``inconclusive`` (:mod:`flnn_sym.verify.verdict`); the file is violated if any item is,
proved if every item is, else held on samples or inconclusive (exit 1, 0, 3:
:mod:`flnn_sym.certify.recheck_results`).
"""

from __future__ import annotations

from ..progress import reports_to_log
from ..scenario import Scenario, scenario_to_toml
from ..verify.certificate_file import FORMAT, scenario_hash
from ..verify.verdict import PROVED
from .recheck_file import (
    CertificateFileError,
    _kind,
    _need,
    _read_certificate,
    _read_set,
    _scenario_of,
)
from .recheck_items import (
    _claim_item,
    _closure_item,
    _derived_items,
    _design_items,
    _inertia,
    _inertia_items,
    _matrix_items,
)
from .recheck_proofs import PROVE_SECONDS, _global_eta
from .recheck_results import CertificateRecheck, RecheckResult
from .recheck_search import SEARCH_POINTS, SEARCH_SCALES, SEARCH_SEED, _search_item, _search_set

__all__ = ["check_certificate"]


@reports_to_log
def check_certificate(document: dict, *, scenario: Scenario | None = None,
                      search_points: int = SEARCH_POINTS,
                      prove_seconds: float = PROVE_SECONDS, log=None) -> RecheckResult:
    """Re-verify a certificate file from scratch.

    Parameters
    ----------
    document : dict
        The parsed ``certificate.json``.
    scenario : Scenario or None
        The scenario; None reads the file's own ``scenario_toml``.
    search_points : int
        Sobol points of S per scale of :data:`flnn_sym.certify.recheck_search.SEARCH_SCALES`
        in the search for a point
        above ε_N or η (rounded to a power of two).
    prove_seconds : float
        Time limit (per worker) of the branch and bound that re-proves each ε_N
        (:func:`flnn_sym.certify.recheck_proofs.prove_eps_N`); 0 attaches no prover.
    log : callable or None
        Receives the announcements and the progress of the long proofs (the branch and
        bounds of ε_N, c₀ and m, η's suprema; :mod:`flnn_sym.progress`); None: the
        enclosing :func:`flnn_sym.progress.reporting`, silent without one.

    Returns
    -------
    RecheckResult
        Every claim of every certificate: proved, violated (with a counterexample), held on
        samples or inconclusive.

    Notes
    -----
    Raises :class:`flnn_sym.certify.recheck_file.CertificateFileError` (one line naming the
    field) for a missing or malformed field. Nothing is read from a cache: c₀ and m are
    re-derived by the interval branch and bound, the matrices decided exactly, λ, δ and the
    bounds recomputed in interval arithmetic.
    """
    if not isinstance(document, dict):
        raise CertificateFileError("", "the file must hold a JSON object")
    if _need(document, "format", "") != FORMAT:
        raise CertificateFileError("format", f"must be {FORMAT!r} (got "
                                             f"{_kind(document.get('format'))})")
    scenario, mismatch = _scenario_of(document, scenario)
    raw = _need(document, "certificates", "")
    if not isinstance(raw, list) or not raw:
        raise CertificateFileError("certificates", "must be a non-empty list")
    if not all(isinstance(r, dict) for r in raw):
        raise CertificateFileError("certificates", "must be a list of objects")
    sets = [_read_set(r, f"certificates[{i}].", scenario) for i, r in enumerate(raw)]
    certs = [_read_certificate(r, i, scenario.flnn.neurons) for i, r in enumerate(raw)]
    log: dict = {"seed": SEARCH_SEED, "scales": list(SEARCH_SCALES)}
    proofs: dict = {}
    inertia: dict = {}
    out = []
    for c, S in zip(certs, sets, strict=True):
        key = (S.lower.tobytes(), S.upper.tobytes())
        if key not in inertia:
            inertia[key] = _inertia(S)
        items = [] if mismatch is None else [mismatch]
        items += [_claim_item(c, S)]
        items += _design_items(c, scenario, S) + _matrix_items(c)
        items += _inertia_items(c, inertia[key], S) + _derived_items(c)
        search = _search_item(c, scenario, _search_set(c, scenario, S), search_points, log,
                              prove_seconds, proofs, S)
        eta_proved = _global_eta(c["raw"]) is not None and search.status == PROVED
        items.append(_closure_item(c, scenario, S, eta_proved=eta_proved))
        items.append(search)
        out.append(CertificateRecheck(theorem=c["theorem"], name=c["name"], items=tuple(items)))
    return RecheckResult(scenario=scenario.name, certificates=tuple(out), search=log,
                         scenario_sha256=scenario_hash(scenario_to_toml(scenario)))
