"""The derivation document of the Lyapunov analysis: ``derivations/lyapunov.md``.

Theorems 1 and 2 step by step, and their checks, from :mod:`flnn_sym.derivation.lyapunov`;
this module only writes them up.
"""

from __future__ import annotations

from ..design.lyapunov_design import lyapunov_design
from ..scenario import Scenario
from .document import Bullets, Checks, Heading, Math, Paragraph, StageResult, prose
from .lyapunov import (
    check_assumptions,
    check_theorem1,
    check_theorem2,
    theorem1_constants,
    theorem2_constants,
)
from .notation import display

__all__ = ["lyapunov_stage"]


def lyapunov_stage(scenario: Scenario) -> StageResult:
    """``derivations/lyapunov.md``: Theorems 1 and 2, step by step, and their checks.

    Parameters
    ----------
    scenario : Scenario
        Supplies the numbers of the assumption checks and of P.

    Returns
    -------
    StageResult
        The document blocks (each step with the checks that prove it) and the checks.

    Notes
    -----
    The numbers W, ε_N (and η's δᵢ) of the certificate come from ``flnn-sym verify``; this
    stage derives the formulas they go into.
    """
    checks = check_theorem1() + check_theorem2() + check_assumptions(scenario)
    lyap = lyapunov_design(scenario)
    t1, t2 = display(theorem1_constants()), display(theorem2_constants())
    known = {c.id: c for c in checks}

    def text(source: str) -> tuple:
        return prose(source, known)

    blocks = (
        Heading(1, "Lyapunov analysis — Theorems 1 and 2, eqs. (13)–(31)", "lyapunov"),
        Paragraph(text(r"""
            Identities are proved exactly (the difference of the two sides is zero in the field
            of rational functions of the symbols); inequalities are proved by a certificate: the
            slack, times a non-negative multiplier where one is needed, equals an expression
            that is non-negative by construction (a sum of squares or a product of non-negative
            factors). The facts a step uses (placeholders) are listed with each check.
            Identities that hold for every dimension are proved with the paper's dimensions
            ($x \in \mathbb{R}^4$, $N = 9$, two outputs) and a diagonal $F$ (the paper's is
            $20 I_9$), and again with $N = 2$ and a general symmetric $F$. Each step below names
            the checks that prove it, with their status.""")),
        Heading(2, "Theorem 1", "lyapunov-theorem-1"),
        Heading(3, "(13) and (15)", "lyapunov-eq15"),
        Math(r"""V = \tfrac12 x^\top P x
                 + \tfrac12 \operatorname{tr}(\tilde W^\top F^{-1} \tilde W),
                 \qquad \tilde W = W - \hat W,\ \dot{\tilde W} = -\dot{\hat W}""",
             display=True, tag="13"),
        Paragraph(text(r"""
            is differentiated along (9) with the weight law (12),
            $\dot{\hat W} = F\phi x^\top P B - \kappa F \hat W$, and equals (15) with
            $Q := -(A^\top P + P A)$:""")),
        Math(r"""\dot V = -\tfrac12 x^\top Q x + x^\top P B(\tilde W^\top\phi + \varepsilon)
                 + x^\top P B (I - M^{-1})\hat W^\top \phi + x^\top P B M^{-1} u_c
                 + \operatorname{tr}(\tilde W^\top F^{-1} \dot{\tilde W}).""",
             display=True, tag="15"),
        Paragraph(text(r"""
            Checks `lyapunov.eq15` ($N = 9$, $F$ diagonal) and `lyapunov.eq15_general_F`
            ($N = 2$, $F$ general symmetric): $\dot V$ by differentiation equals (15).""")),
        Paragraph(text(r"""
            Erratum: the OCR prints the last term as
            $\operatorname{tr}(\hat W F^{-1} \hat W^\top)$.""")),
        Heading(3, "From (15) to (16)", "lyapunov-eq16"),
        Bullets((
            text(r"""
                The weight law cancels the unknown term: $x^\top PB\tilde W^\top\phi +
                \operatorname{tr}(\tilde W^\top F^{-1}\dot{\tilde W}) =
                \kappa\operatorname{tr}(\tilde W^\top\hat W)$ (`lyapunov.weight_law`,
                `lyapunov.weight_law_general_F`)."""),
            text(r"""
                $x^\top P B\varepsilon \le \lVert B^\top P x\rVert\,\lVert\varepsilon\rVert \le
                \lVert PB\rVert_F \lVert x\rVert \varepsilon_N$ (Cauchy–Schwarz,
                `lyapunov.cauchy_schwarz`; $\lVert Rv\rVert \le \lVert R\rVert_F\lVert v\rVert$,
                `lyapunov.frobenius_2x4`; $\lVert\varepsilon\rVert \le \varepsilon_N$ on
                $S$)."""),
            text(r"""
                With $y = B^\top P x$ and $a = \lVert y\rVert\,\lVert\hat W^\top\phi\rVert \ge 0$:
                $x^\top PB(I - M^{-1})\hat W^\top\phi \le c_0 a$ (by (11),
                $c_0 \ge \lVert I - M^{-1}\rVert_F$, `lyapunov.frobenius_2x2`),
                $x^\top P B M^{-1} u_c \le -c_0 a^2/(a + \nu)$ (since
                $y^\top M^{-1} y \ge m\lVert y\rVert^2$ for $m \le \lambda_{\min}(M^{-1})$,
                `lyapunov.minv_quadratic`, `lyapunov.robust_term_Minv`), and
                $c_0 a - c_0 a^2/(a+\nu) = c_0 a\nu/(a+\nu) \le c_0\nu$
                (`lyapunov.robust_term`)."""),
        ), ordered=True),
        Paragraph(text("This gives (16):")),
        Math(r"""\dot V \le -\tfrac12 x^\top Q x + \kappa\operatorname{tr}(\tilde W^\top\hat W)
                 + \lVert x\rVert\lVert PB\rVert\varepsilon_N + \nu c_0.""",
             display=True, tag="16"),
        Heading(3, "From (16) to (19), with a free Young weight γ", "lyapunov-eq19"),
        Paragraph(text(r"""
            With $\operatorname{tr}(\tilde W^\top \hat W) = \tfrac12(\lVert W\rVert^2 -
            \lVert\tilde W\rVert^2 - \lVert\hat W\rVert^2)$ (`lyapunov.trace_identity`),
            $x^\top Q x \ge \lambda_{\min}(Q)\lVert x\rVert^2$ and
            $\lVert x\rVert\lVert PB\rVert\varepsilon_N \le \tfrac\gamma2\lVert x\rVert^2 +
            \lVert PB\rVert^2\varepsilon_N^2/(2\gamma)$ for any $\gamma > 0$ (the paper takes
            $\gamma = 1$; `lyapunov.young`):""")),
        Math(r"""\dot V \le -\tfrac12(\lambda_{\min}(Q) - \gamma)\lVert x\rVert^2
                 - \tfrac\kappa2\lVert\tilde W\rVert^2 + \delta(\gamma)
                 \le -\lambda(\gamma) V + \delta(\gamma)""", display=True, tag="19"),
        Paragraph(text(r"""
            (the first inequality is (17), `lyapunov.eq16_to_eq17`; the second
            `lyapunov.eq17_to_eq19`) using (14),
            $V \le \tfrac12\lambda_{\max}(P)\lVert x\rVert^2 +
            \tfrac12\lambda_{\max}(F^{-1})\lVert\tilde W\rVert^2$, with""")),
        Math((r"\lambda(\gamma) = ", t1["lam"], r", \qquad \delta(\gamma) = ", t1["delta"], "."),
             display=True, tag="18"),
        Paragraph(text(r"""
            The comparison lemma turns (19) into (20), $V(t) \le \delta/\lambda + (V(0) -
            \delta/\lambda) e^{-\lambda t}$ (`lyapunov.eq20`), and (14) gives the ultimate
            bounds (`lyapunov.ultimate_bounds`)""")),
        Math((r"\limsup \lVert x\rVert \le ", t1["x_bound"], r", \qquad"
              "\n" r"\limsup\lVert\tilde W\rVert \le ", t1["W_tilde_bound"], "."),
             display=True),
        Paragraph(text(r"""
            **Assumption.** The bound needs $\lambda(\gamma) > 0$, i.e.
            $\lambda_{\min}(Q) > \gamma$; the paper's $\gamma = 1$ is its condition
            $\lambda_{\min}(Q) > 1$ (`lyapunov.theorem1_applies`). For this scenario
            """ rf"""$\lambda_\min(Q) = {lyap.lam_min_Q:.6g}$,
            $\lambda_\min(P) = {lyap.lam_min_P:.6g}$, $\lambda_\max(P) = {lyap.lam_max_P:.6g}$,
            $\lVert PB\rVert_F = {lyap.PB_norm:.6g}$ """ r"""(`derivations/error_system.md`).
            The ideal weights $W$ and $\varepsilon_N$ are not given by the paper; `flnn-sym
            verify` computes them (the $W$ that minimises $\delta$ on a sampled set $S$) and
            evaluates λ, δ and the bounds.""")),
        Heading(2, "Theorem 2 (the paper stops at \"proceed as in Theorem 1\")",
                "lyapunov-theorem-2"),
        Math(r"""V_2 = V + \tfrac12\tilde\Delta^\top\Gamma^{-1}\tilde\Delta,
                 \qquad \tilde\Delta = \Delta - \hat\Delta,
                 \qquad \Delta = [\delta_1, \delta_2, \delta_3, \lVert W\rVert, c_0]^\top,
                 \qquad \Psi = [1, \lVert x\rVert, \lVert x\rVert^2, \lVert\phi\rVert,
                 \lVert\hat W^\top\phi\rVert]^\top.""", display=True, tag="28"),
        Paragraph(text(r"""
            By differentiation along (9) with (26) and (27), $\dot V_2$ equals (15) with
            $\kappa_1$ plus $\tilde\Delta^\top\Gamma^{-1}\dot{\tilde\Delta}$
            (`lyapunov.thm2_vdot`). Assumptions, stated precisely:""")),
        Bullets((
            text(r"""
                **A1** (23) holds on the region the trajectory visits: $\lVert f(x)\rVert \le
                \eta = \delta_1 + \delta_2\lVert x\rVert + \delta_3\lVert x\rVert^2$; with
                $\varepsilon = f - W^\top\phi$ this gives (24),
                $\lVert\varepsilon\rVert \le \eta + \lVert W\rVert_F\lVert\phi\rVert$ (the
                operator norm is at most the Frobenius norm), and (30),
                $\lVert\varepsilon + (I - M^{-1})\hat W^\top\phi\rVert \le \Delta^\top\Psi$
                (`lyapunov.thm2_triangle`, `lyapunov.thm2_eq30`)."""),
            text(r"""
                **A2** $\hat\Delta^\top\Psi \ge 0$ along the solution. It holds when Γ is
                diagonal with positive entries and $\hat\Delta(0) \ge 0$: each component obeys
                $\dot{\hat\Delta}_i = \gamma_i\lVert x^\top PB\rVert\Psi_i -
                \kappa_2\gamma_i\hat\Delta_i$ with $\Psi_i \ge 0$, so
                $e^{\gamma_i\kappa_2 t}\hat\Delta_i$ is non-decreasing and $\hat\Delta \ge 0$
                (`lyapunov.thm2_invariance`). With a non-diagonal Γ the components mix and
                $\hat\Delta$ can turn negative: the proof does not cover it (the check
                `lyapunov.theorem2_assumptions` fails for such a scenario)."""),
            text(r"""
                **A3** $m \le \lambda_{\min}(M^{-1})$ as in Theorem 1; $c_0$ is now estimated,
                not used."""),
        )),
        Paragraph(text(r"""
            With (26) and (27) the laws cancel $x^\top PB\tilde W^\top\phi$ and
            $\lVert x^\top PB\rVert\tilde\Delta^\top\Psi$ (`lyapunov.thm2_delta_law`); the
            robust term (25) gives $a - a^2/(a+\nu) \le \nu$ with
            $a = \lVert B^\top P x\rVert\hat\Delta^\top\Psi \ge 0$ (`lyapunov.thm2_robust_term`);
            and with $\tilde\Delta^\top\hat\Delta = \tfrac12(\lVert\Delta\rVert^2 -
            \lVert\tilde\Delta\rVert^2 - \lVert\hat\Delta\rVert^2)$
            (`lyapunov.thm2_delta_identity`):""")),
        Math(r"""\dot V_2 \le -\tfrac12\lambda_{\min}(Q)\lVert x\rVert^2
                 - \tfrac{\kappa_1}2\lVert\tilde W\rVert^2
                 - \tfrac{\kappa_2}2\lVert\tilde\Delta\rVert^2 + \delta_2
                 \le -\lambda_2 V_2 + \delta_2,""", display=True, tag="29–31"),
        Paragraph(text("""
            (the first inequality `lyapunov.thm2_chain`, the second `lyapunov.thm2_eq19`)
            with""")),
        Math((r"\lambda_2 = ", t2["lam"], r", \qquad \delta_2 = ", t2["delta"], "."),
             display=True),
        Paragraph(text("""
            There is no "− 1" (no Young step on ε: the adaptive term absorbs it) and no ε_N.
            The ultimate bounds:""")),
        Math((r"\limsup\lVert x\rVert \le ", t2["x_bound"], r",\quad"
              "\n" r"\limsup\lVert\tilde W\rVert \le ", t2["W_tilde_bound"], r",\quad"
              "\n" r"\limsup\lVert\tilde\Delta\rVert \le ", t2["Delta_tilde_bound"], "."),
             display=True),
        Paragraph(text("""
            Unlike Theorem 1, the constants δᵢ of A1 must hold wherever the trajectory goes;
            the verification fits them on its sampled set and checks closure
            (`lyapunov.theorem2_assumptions` checks Γ and Δ̂(0) of this scenario).""")),
        Heading(2, "Checks", "lyapunov-checks"),
        Checks(tuple(checks)),
    )
    return StageResult(name="lyapunov", blocks=blocks, checks=tuple(checks))
