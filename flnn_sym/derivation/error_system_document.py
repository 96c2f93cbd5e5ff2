"""The derivation document of the error system: ``derivations/error_system.md``.

Eqs. (2)–(5), (8)–(9), A, B and P, and their checks, from :mod:`flnn_sym.design.error_system`;
this module only writes them up.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..design.error_system import (
    _exact,
    check_computed_torque,
    check_error_system,
    check_error_system_model,
    check_hurwitz,
    check_lyapunov_closed_form,
    check_lyapunov_solution,
    check_model_error_erratum,
    check_state_space,
    closed_form_invariants,
    error_symbols,
    exact_lyapunov_solution,
    lyapunov_closed_form,
    model_error,
    model_error_ocr,
    symbolic_state_matrices,
)
from ..design.lyapunov_design import lyapunov_design
from ..scenario import LYAP_RTOL, Scenario, state_matrices
from .checks import Check, format_residual
from .document import Checks, Heading, Math, Paragraph, StageResult, Table, prose

__all__ = ["error_system_stage"]


# --------------------------------------------------------------------------- stage
def _num(value: float, digits: int = 10) -> str:
    return f"{value:.{digits}g}"


def _latex_numeric_matrix(P: np.ndarray, digits: int = 10) -> str:
    rows = [" & ".join(_num(v, digits) for v in row) for row in P]
    return "\\begin{bmatrix}" + " \\\\ ".join(rows) + "\\end{bmatrix}"


def error_system_stage(scenario: Scenario) -> StageResult:
    """``derivations/error_system.md``: eqs. (2)–(5), (8)–(9), A, B and P, and their checks.

    Parameters
    ----------
    scenario : Scenario
        Supplies k_p, k_v, Q and the true and nominal arms.

    Returns
    -------
    StageResult
        Document blocks and the checks, in document order.

    Notes
    -----
    Symbolic identities for generic M, H; the scenario enters only the numeric part (P, the
    eigenvalues, the model-based sampled checks).
    """
    s = error_symbols(scenario.flnn.neurons)
    kp_s, kv_s = s.kp, s.kv
    A_sym, B_sym = symbolic_state_matrices(kp_s, kv_s)
    f = model_error(s)
    checks: list[Check] = [
        check_computed_torque(s),
        check_error_system(s, f),
        check_model_error_erratum(s, f, model_error_ocr(s)),
        check_state_space(s, A_sym, B_sym, f),
    ]
    q_s = sp.Symbol("q", positive=True)
    P_closed = lyapunov_closed_form(kp_s, kv_s, q_s)
    checks += check_lyapunov_closed_form(A_sym, P_closed, q_s)
    invariants = closed_form_invariants(P_closed)

    design = lyapunov_design(scenario)
    kp, kv = scenario.gains.kp, scenario.gains.kv
    A_num, B_num = state_matrices(scenario.gains)
    A_sub = A_sym.subs({kp_s: _exact(kp), kv_s: _exact(kv)})
    same_A = bool(np.array_equal(np.array(A_sub.tolist(), dtype=float), A_num) and
                  np.array_equal(np.array(B_sym.tolist(), dtype=float), B_num))
    checks.append(Check("error_system.state_matrices_numeric", "(9)", "identity", "symbolic",
                        same_A, "the numeric A, B of state_matrices equal the symbolic ones at "
                                "the scenario's gains, entry by entry" if same_A else
                        "the numeric A, B differ from the symbolic ones"))
    checks += check_hurwitz(A_sym, (kp_s, kv_s), design, kp, kv)
    checks += check_lyapunov_solution(design.A, design.Q, design.P)
    P_exact = exact_lyapunov_solution(design.A, design.Q)
    eig_exact = sorted(float(r.evalf(30))
                       for r in sp.Poly(P_exact.charpoly().as_expr()).real_roots())
    PB_exact = float(sp.sqrt(sum(v**2 for v in P_exact * sp.Matrix(B_num.astype(int))))
                     .evalf(30))
    q_scalar = float(design.Q[0, 0])
    is_scalar_Q = bool(np.array_equal(design.Q, q_scalar * np.eye(4)))
    if is_scalar_Q:
        values = {kp_s: _exact(kp), kv_s: _exact(kv), q_s: _exact(q_scalar)}
        closed_numbers = {k: float(v.subs(values).evalf(30)) for k, v in invariants.items()}
        rel = max(abs(closed_numbers["lam_min_P"] - design.lam_min_P) / design.lam_min_P,
                  abs(closed_numbers["lam_max_P"] - design.lam_max_P) / design.lam_max_P,
                  abs(closed_numbers["PB_norm"] - design.PB_norm) / design.PB_norm)
        checks.append(Check("error_system.invariants_closed_form_numeric", "(10)", "identity",
                            "sampled", rel <= LYAP_RTOL,
                            f"λ_min(P), λ_max(P), ‖PB‖_F of the design agree with the closed "
                            f"forms: worst relative error {format_residual(rel)} (tolerance "
                            f"{LYAP_RTOL:.0e})"))
    checks += check_error_system_model(p_true=scenario.robot_true.vector(),
                                       p_nominal=scenario.robot_nominal.vector(), kp=kp, kv=kv,
                                       A=A_num, B=B_num, neurons=scenario.flnn.neurons)

    P2 = P_closed[::2, ::2]
    roots = [(-_exact(kv) + sign * sp.sqrt(_exact(kv)**2 - 4 * _exact(kp))) / 2
             for sign in (1, -1)]
    if all(v.is_Rational for v in P_exact) and max(sp.denom(v) for v in P_exact) < 10**6:
        P_shown = P_exact
    else:
        P_shown = _latex_numeric_matrix(np.array(P_exact.evalf(30).tolist(), dtype=float))
    Q_text = (f"{q_scalar:g}\\,I_4" if is_scalar_Q else _latex_numeric_matrix(design.Q))
    P_float = np.array(P_exact.evalf(30).tolist(), dtype=float)
    known = {c.id: c for c in checks}
    N = scenario.flnn.neurons

    def text(source: str) -> tuple:
        return prose(source, known)

    eig_parts: tuple = ()
    for k, r in enumerate(roots):
        eig_parts += ((", " if k else ""), Math((sp.nsimplify(r), rf" \approx {float(r):.10g}")))
    blocks = (
        Heading(1, prose(r"The error system — eqs. (2)–(5), (8)–(9) and the Lyapunov matrix $P$"),
                "error-system"),
        Paragraph(text("""
            Every identity below is proved by SymPy: the difference of the two sides is exactly
            zero in the field of rational functions of the symbols. The table at the end lists
            every check.""")),
        Paragraph(text(r"""
            Throughout, $e = q - q_d$, $x = [e^\top\ \dot e^\top]^\top \in \mathbb R^4$ and""")),
        Math(r"\zeta = \ddot q_d - k_v\dot e - k_p e .", display=True),
        Paragraph(text(r"""
            $M$, $M_0$ are generic symmetric invertible $2\times2$ matrices and $H$, $H_0$,
            $\tau_d$ generic vectors — the values of $M(q)$, $M_0(q)$, $H(q,\dot q)$,
            $H_0(q,\dot q)$, $\tau_d(t)$ at the current instant. The identities are algebraic in
            these values, so proving them for generic entries proves them for every arm and
            every state; $M^{-1} = \operatorname{adj}M/\det M$ is used in closed form.
            $\ddot e$ is always computed from the plant (1),
            $\ddot q = M^{-1}(\tau - H - \tau_d)$, never assumed.""")),
        Heading(2, "Perfect model, eqs. (2)–(3)", "error-system-perfect"),
        Math(r"\tau = M\zeta + H + \tau_d \;\Longrightarrow\; \ddot e + k_v\dot e + k_p e = 0.",
             display=True, tag="3"),
        Paragraph(text("Check `error_system.eq3`.")),
        Heading(2, "Nominal model, eqs. (4)–(5)", "error-system-nominal"),
        Math(r"""\tau = M_0\zeta + H_0 \;\Longrightarrow\; \ddot e + k_v\dot e + k_p e = f(x),\qquad
                 f(x) = M^{-1}\big[\Delta M\,\zeta + \Delta H - \tau_d\big],""",
             display=True, tag="5"),
        Paragraph(text(r"""
            with $\Delta M = M_0 - M$, $\Delta H = H_0 - H$ (check `error_system.eq5`). Indeed
            $\ddot q = M^{-1}(M_0\zeta + H_0 - H - \tau_d)
            = \zeta + M^{-1}(\Delta M\zeta + \Delta H - \tau_d)$.""")),
        Paragraph(text(r"""
            **Erratum.** The OCR prints
            $f(x) = M^{-1}[\Delta M\ddot q_d - k_v\dot e - k_p e] + \Delta H - \tau_d$: the
            bracket closes before $\Delta H - \tau_d$ (and $\Delta M$ multiplies only
            $\ddot q_d$). With the bracket closed early,""")),
        Math(r"f - f_{\rm OCR} = (M^{-1} - I)(\Delta H - \tau_d),", display=True),
        Paragraph(text(r"""
            which is not zero unless $M = I$ (check `error_system.f_ocr_erratum`); the test
            suite shows that `error_system.eq5` fails for the OCR reading. So (5) is the
            reading.""")),
        Paragraph(text(r"""
            Note that $f$ depends on time through $q_d,\dot q_d,\ddot q_d$ and $\tau_d(t)$, not
            on $x$ alone; the paper's $f(x)$ is shorthand.""")),
        Heading(2, "The FLNN law and the state-space form, eqs. (6)–(9)", "error-system-flnn"),
        Paragraph(text(r"""
            With $\hat f = \hat W^\top\phi$, $\hat W\in\mathbb R^{N\times 2}$
            """ rf"""($N = {N}$), the law (8) $\tau = M_0\zeta + H_0 - \hat W^\top\phi + u_c$
            gives, from (1),""")),
        Math(r"""\ddot q = M^{-1}\big[M_0\zeta + H_0 - \hat W^\top\phi + u_c - H - \tau_d\big]
                 = \zeta + f - M^{-1}\hat W^\top\phi + M^{-1}u_c ,""", display=True),
        Paragraph(text(r"""
            so $\ddot e = -k_p e - k_v\dot e + f - M^{-1}\hat W^\top\phi + M^{-1}u_c$. For any
            constant $W\in\mathbb R^{N\times2}$ **define** the reconstruction error of (7) by
            $\varepsilon := f - W^\top\phi$ and let $\tilde W = W - \hat W$. Then, exactly,""")),
        Math((r"""\dot x = Ax + B(\tilde W^\top\phi + \varepsilon) + B(I - M^{-1})\hat W^\top\phi
                  + BM^{-1}u_c, \qquad A = """, A_sym, r",\quad B = ", B_sym, " ."),
             display=True, tag="9"),
        Paragraph(text(rf"""
            Check `error_system.eq9` (symbolic, $N = {N}$, for generic $W$, $\hat W$, $\phi$,
            $u_c$); it fails for a wrong $B$ (test suite). The $f$ that makes (9) exact is the
            $f$ of (5); (9) needs no reinterpretation. Only the meaning of $\varepsilon$ is a
            definition: (9) holds for every $W$, and the theorems' hypotheses
            ($\lVert\varepsilon\rVert\le\varepsilon_N$ on a compact set) are what singles out an
            "ideal" $W$.""")),
        Paragraph(text("""
            Numerically, on the derived two-link model with the scenario's true and nominal
            arms, (5) and (9) hold at 1000 seeded random states (checks
            `error_system.eq5_model_sampled`, `error_system.eq9_model_sampled`: $\\ddot q$ from
            the CasADi forward dynamics).""")),
        Heading(2, prose("$A$ is Hurwitz"), "error-system-hurwitz"),
        Math(r"\det(sI - A) = (s^2 + k_v s + k_p)^2,", display=True),
        Paragraph(text(rf"""
            so $A$ is Hurwitz exactly when $k_p, k_v > 0$ (Routh–Hurwitz). For $k_p = {kp:g}$,
            $k_v = {kv:g}$ the eigenvalues (each double) are """) + eig_parts + (".",)),
        Heading(2, prose(r"The Lyapunov matrix, $A^\top P + PA = -Q$"), "error-system-lyapunov"),
        Paragraph(text(r"""
            **Closed form for $Q = q\,I_4$.** Since $A = A_2\otimes I_2$ with
            $A_2 = \begin{bmatrix}0&1\\-k_p&-k_v\end{bmatrix}$, $P = P_2\otimes I_2$ where""")),
        Math((r"P_2 = ", P2, " ."), display=True),
        Paragraph(text(r"""
            Check `error_system.P_closed_form` proves $A^\top P + PA = -qI$; its leading
            principal minors are $p_{11}, p_{11}^2, p_{11}\det P_2, (\det P_2)^2$ with""")),
        Math((r"\det P_2 = ", sp.factor(P2.det()), " > 0,"), display=True),
        Paragraph(text(r"""
            so $P \succ 0$ for all $k_p, k_v, q > 0$
            (`error_system.P_closed_form_positive_definite`). Its eigenvalues are those of $P_2$,
            each twice, and $PB = [p_{12}I;\ p_{22}I]$:""")),
        Math(r"""\lambda_{\min,\max}(P) = \tfrac12\Big(p_{11} + p_{22} \mp
                 \sqrt{(p_{11} - p_{22})^2 + 4p_{12}^2}\Big),
                 \qquad \lVert PB\rVert_F = \sqrt{2\,(p_{12}^2 + p_{22}^2)} .""", display=True),
        Paragraph(text(rf"""
            **The scenario** (`{scenario.name}`): $k_p = {kp:g}$, $k_v = {kv:g}$, $Q = {Q_text}$.
            $P$ is computed with python-control's `lyap` and checked against SciPy's
            `solve_continuous_lyapunov`, against the exact rational solution of the vectorised
            """ r"""equation $(I\otimes A^\top + A^\top\otimes I)\operatorname{vec}P =
            -\operatorname{vec}Q$ and, when $Q = qI$, against the closed form (relative error
            """ rf"""at most {LYAP_RTOL:.0e} each). The exact solution:""")),
        Math((r"P = ", P_shown), display=True),
        Table(("quantity", "value"), (
            (Math(r"\lambda_{\min}(P)"), _num(eig_exact[0], 12)),
            (Math(r"\lambda_{\max}(P)"), _num(eig_exact[-1], 12)),
            (Math(r"\lambda_{\min}(Q)"), _num(design.lam_min_Q, 12)),
            (Math(r"\lVert PB\rVert_F"), _num(PB_exact, 12)),
            ((Math(r"\lVert PB\rVert_2"), " (spectral, for comparison)"),
             _num(float(np.linalg.norm(P_float @ B_num, 2)), 12)),
            (("eigenvalues of ", Math("A")),
             ", ".join(_num(float(sp.re(r)), 10) for r in roots) + " (each double)"))),
        Paragraph(text(r"""
            (The values are from the exact $P$; the paper's matrix norm is Frobenius, so the
            bounds use $\lVert PB\rVert_F$, although
            $\lVert B^\top P x\rVert \le \lVert PB\rVert_2\lVert x\rVert$ would also do.)""")),
        Heading(2, "Checks", "error-system-checks"),
        Checks(tuple(checks)),
    )
    return StageResult(name="error_system", blocks=blocks, checks=tuple(checks))
