"""Proved bounds on the set S of the certificate: ε_N of Theorem 1 and η of Theorem 2.

What is proved. For a scenario, weights W (N × 2) and η = δ₁ + δ₂‖x‖ + δ₃‖x‖² (δ ≥ 0),
:func:`prove_max` returns a float U such that, for every point of the box

    S = T × {|e_i| ≤ x_box_i, |ė_i| ≤ x_box_{i+2}} × (the arm parameters in the
        uncertainty box) × (the disturbance amplitudes d in their range),

‖f(t, x, p, d) − Wᵀφ(t, x)‖ ≤ U (objective ``residual``), or ‖f‖ − η(‖x‖) ≤ U (objective
``eta_excess``, so ‖f‖ ≤ η + max(U, 0) on S), with f of (5) and φ of (6) as docs/paper.md
reads them (:mod:`flnn_sym.proof.model`). The time part T is either t ∈ [0, t_final] (the
claim then holds on that horizon only and says nothing of the limsup) or, when q_d and τ_d
are periodic (detected and verified exactly with SymPy), every pair of phases
(θ_q, θ_τ) ∈ [0, P_q] × [0, P_τ], which covers every t ≥ 0, so the bound holds for all time
and for the limsup claims of Theorems 1 and 2. U is obtained only from enclosures computed
with outward-rounded interval and affine arithmetic (:mod:`flnn_sym.proof.intervals`; the
one assumption beyond IEEE 754 is a bound on the error of libm's sin, cos and exp, 2⁻⁴⁵,
far above the documented ≤ 4 ulp), over a cover of the whole box by sub-boxes; no sample
enters U. The ``lower`` value that comes with it is attained at a point (evaluated in
floating point), so the gap (U − lower)/lower says how tight U is.

Not proved here: that the closed loop stays in S (the certificate's invariance argument),
and anything about a model other than that of docs/paper.md (the agreement of the box model with the
CasADi model of :mod:`flnn_sym.design.controller` is tested at random points, not proved).

Modules: :mod:`~flnn_sym.proof.intervals` (arithmetic), :mod:`~flnn_sym.proof.model` (f, φ
over boxes and at points, the time domain), :mod:`~flnn_sym.proof.bnb` (branch and bound).
"""

from .bnb import (
    METHOD,
    Objective,
    ProvedBound,
    eta_objective,
    prove_max,
    proved_eta,
    residual_objective,
)
from .model import ProofSet, TimeDomain, proof_set, time_domain

__all__ = [
    "METHOD",
    "Objective",
    "ProvedBound",
    "ProofSet",
    "TimeDomain",
    "eta_objective",
    "prove_max",
    "proved_eta",
    "proof_set",
    "residual_objective",
    "time_domain",
]
