"""Automatic verification of the λ, δ ultimate bounds against simulated trajectories.

Stage after :mod:`flnn_sym.certify.certificates`. For a controller (Theorem 1 or 2, a
:class:`~flnn_sym.design.theorem.Theorem`) it simulates the default run (and, with Monte Carlo, runs
drawn from the scenario's ranges), builds the certificate on S joined with the visited
states, and checks, at every output sample:

1. ``vdot_fd``: the exact V̇ (∇V · the closed-loop right-hand side) equals a central finite
   difference of V(t), within a tolerance derived from the difference's truncation error;
2. ``chain.eq15``, ``chain.15_16``, ``chain.16_17``, ``chain.17_19``: V̇ = (15) <= (16) <=
   (17) <= −λV + δ (19), each link separately (with an exact algebraic proof where the link
   is state-independent algebra);
3. ``comparison_20``: V(t) <= δ/λ + (V(0) − δ/λ)e^{−λt} (20);
4. ``ultimate_bound``: ‖x(t)‖ within the envelope √(2V̄(t)/λ_min(P)) and inside the
   ultimate bound at the end, with the observed and predicted entry times;
5. ``assumption.*``: ‖ε‖ <= ε_N (or ‖f‖ <= η, Δ̂ᵀΨ >= 0), λ_min(Q) > γ, c₀ and m valid
   for the true M, and the run inside S;
6. ``closure``: {V <= max(V(0), δ/λ)} projected on x lies inside S's box (exact arithmetic).

Every verdict is ``proved`` (exact or interval arithmetic), ``held on samples``,
``violated`` (with the counterexample, re-evaluated there) or ``inconclusive`` (with the
reason). :func:`verify` runs everything and returns a typed :class:`VerifyReport`;
:func:`write_verify` writes ``verify.json``, ``verify.md`` and the figures. :data:`FAULTS`
are deliberately broken designs that the checks must reject.

Modules, by concept:

- :mod:`.verdict` — statuses, :class:`CheckResult`, :func:`combine`, :func:`exit_code`;
- :mod:`.runs` — :class:`RunSpec`, :class:`RunData`, the closed loop, :func:`integrate`
  (the integrator is the one of :mod:`flnn_sym.simulation.closed_loop`, shared with simulate);
- :mod:`.chain` — the symbolic chain as one ``casadi.Function``; :mod:`.cache` — caches
  keyed by values;
- :mod:`.sampled`, :mod:`.lemmas` — a sampled inequality, the run context, the lemmas;
- :mod:`.checks` — one module per numbered check; :mod:`.registry` — their order,
  :func:`static_checks` and :func:`run_checks`;
- :mod:`.faults`, :mod:`.montecarlo`, :mod:`.parallel` (the second process of a
  verification), :mod:`.pipeline` (:func:`verify`), :mod:`.results`
  (the typed results), :mod:`.output` (:func:`write_verify`), :mod:`.certificate_file`
  (``certificate.json``, re-checked by :mod:`flnn_sym.certify.recheck`).
"""

from ..design.theorem import Theorem
from .certificate_file import certificate_document, write_certificate
from .chain import GLOBAL_ERROR_FACTOR, chain_function
from .checks.base import NumberedCheck, Outcome
from .checks.chain_links import LYAP_CONSISTENCY_RTOL, STEPS
from .checks.fd import FD_REFINE, FD_REFINE_MAX, FD_SAFETY
from .checks.ultimate import ENTRY_SLACK, LATE_FRACTION
from .faults import EXPECTED, FAULTS
from .montecarlo import MonteCarloSummary, draw_runs
from .output import write_verify
from .pipeline import base_samples, verify
from .registry import REGISTRY, RunNumbers, run_checks, static_checks
from .results import CertificateVerification, ControllerVerification, VerifyReport
from .runs import RunData, RunSpec, closed_loop, default_spec, integrate
from .sampled import ROUNDING_RTOL, RunContext
from .titles import CHECK_TITLES
from .verdict import (
    INCONCLUSIVE,
    NOT_CERTIFIABLE,
    PROVED,
    SAMPLED,
    STATUSES,
    VIOLATED,
    CheckResult,
    Part,
    combine,
    exit_code,
)

__all__ = [
    "PROVED",
    "SAMPLED",
    "VIOLATED",
    "INCONCLUSIVE",
    "NOT_CERTIFIABLE",
    "STATUSES",
    "CHECK_TITLES",
    "REGISTRY",
    "STEPS",
    "FAULTS",
    "EXPECTED",
    "ROUNDING_RTOL",
    "FD_SAFETY",
    "FD_REFINE",
    "FD_REFINE_MAX",
    "GLOBAL_ERROR_FACTOR",
    "LYAP_CONSISTENCY_RTOL",
    "LATE_FRACTION",
    "ENTRY_SLACK",
    "Theorem",
    "Part",
    "CheckResult",
    "NumberedCheck",
    "Outcome",
    "RunContext",
    "RunNumbers",
    "RunData",
    "RunSpec",
    "CertificateVerification",
    "ControllerVerification",
    "MonteCarloSummary",
    "VerifyReport",
    "closed_loop",
    "integrate",
    "default_spec",
    "base_samples",
    "chain_function",
    "static_checks",
    "run_checks",
    "combine",
    "draw_runs",
    "verify",
    "write_verify",
    "certificate_document",
    "write_certificate",
    "exit_code",
    "clear_caches",
]


def clear_caches() -> None:
    """Empty every cache of flnn_sym (the verification's included).

    Returns
    -------
    None
        The next call builds afresh.

    Notes
    -----
    The one cache policy (:mod:`flnn_sym.caches`): every cache is a registered
    ``functools.lru_cache`` keyed by values (no identity-keyed dicts), and this is
    :func:`flnn_sym.caches.clear_caches`.
    """
    from ..caches import clear_caches as clear_every_cache

    clear_every_cache()
