"""The numbered checks of :mod:`flnn_sym.verify` by number: what each can report, as data.

One table, imported by the checks (:mod:`flnn_sym.verify.checks`), the registry and the
verdicts alike, so that a verdict can name its check without importing the checks.
"""

__all__ = ["TITLES", "CHECK_TITLES"]

TITLES: dict[int, tuple[tuple[str, str, str], ...]] = {
    1: (
        ('vdot_fd', 'exact V̇ = finite difference of V(t)', '(13)'),
    ),
    2: (
        ('chain.eq15', 'V̇ = (15)', '(15)'),
        ('chain.15_16', '(15) <= (16)', '(16)'),
        ('chain.16_17', '(16) <= (17)', '(17)'),
        ('chain.17_19', '(17) <= −λV + δ', '(19)'),
    ),
    3: (
        ('comparison_20', 'V(t) <= δ/λ + (V(0) − δ/λ)e^{−λt}', '(20)'),
    ),
    4: (
        ('ultimate_bound', '‖x(t)‖ inside the envelope of (20) and the ultimate bound', '(20)'),
    ),
    5: (
        ('assumption.eps_N', '‖ε‖ = ‖f − Wᵀφ‖ <= ε_N', '(9)'),
        ('assumption.eta', '‖f‖ <= η = δ₁ + δ₂‖x‖ + δ₃‖x‖²', '(23)'),
        ('assumption.Delta_hat_Psi', 'Δ̂ᵀΨ >= 0', '(25)'),
        ('assumption.horizon', 'the constants hold for every t >= 0 (needed for the limsup)',
         '(20)'),
        ('assumption.lam_min_Q', 'λ_min(Q) > γ (γ = 1: λ_min(Q) > 1)', '(18)'),
        ('assumption.c0', 'c₀ >= ‖I − M⁻¹‖_F for the true M', '(11)'),
        ('assumption.m', 'm <= λ_min(M⁻¹) for the true M', '(11)'),
        ('assumption.in_S', 'the run stays in S (x-box, arm box, disturbance range)', '(9)'),
    ),
    6: (
        ('closure', '{V <= max(V(0), δ/λ)} projected on x lies inside S', '(20)'),
    ),
}
"""Check number → every (id, statement, equation) it can report, in report order."""

CHECK_TITLES: dict[str, tuple[int, str, str]] = {
    cid: (number, statement, equation)
    for number, titles in TITLES.items() for cid, statement, equation in titles}
"""Check id → (the number of its check, statement, equation)."""
