"""The derivation document of the robot model: ``derivations/dynamics.md``.

:func:`dynamics_stage` shows M, C, G of eq. (1) derived from the Lagrangian and proved against
Section 4 (:mod:`flnn_sym.model.paper`); :func:`inertia_stage` the certified m and c₀ of eq.
(11) (:mod:`flnn_sym.certify.inertia`). The physics lives in those modules; this one only
writes it up.
"""

from __future__ import annotations

from ..certify.inertia import BOUND_RTOL, _relative_gap, check_inertia_bounds, inertia_bounds
from ..model.paper import (
    alpha_map,
    check_dynamics,
    derived_model,
    printed_model,
    regressor,
)
from ..scenario import PARAM_NAMES, Scenario
from .document import Bullets, Checks, Heading, Math, Paragraph, StageResult, Table, prose

__all__ = ["dynamics_stage", "inertia_stage"]


def dynamics_stage(scenario: object = None) -> StageResult:
    """The symbolic part of ``derivations/dynamics.md`` and its checks.

    Parameters
    ----------
    scenario : Scenario or None
        Unused: the derivation is for general parameters. Accepted so that every stage has
        the same signature.

    Returns
    -------
    StageResult
        Document blocks of the energies, M, C, G, the printed model, the α map, the
        regressor, and the identity checks.

    Notes
    -----
    Equation numbers are the paper's.
    """
    sym, dyn = derived_model()
    printed = printed_model(sym)
    checks = check_dynamics(sym, dyn, printed)
    known = {c.id: c for c in checks}
    Y = regressor(sym, printed)
    blocks = (
        Heading(1, "Dynamics of the planar two-link arm — eq. (1) and Section 4", "dynamics"),
        Paragraph(("Every identity below is proved by SymPy\n(the difference of the two sides "
                   "simplifies to exactly 0); the table at the end lists the checks.",)),
        Heading(2, "Plant, eq. (1)", "dynamics-plant"),
        Math(r"M(q)\ddot q + H(q,\dot q) + \tau_d = \tau, \qquad H = C(q,\dot q)\dot q + G(q).",
             display=True, tag="1"),
        Heading(2, "Lagrangian", "dynamics-lagrangian"),
        Paragraph(prose(r"""
            Link $i$ has mass $m_i$, length $l_i$, centre of mass at $l_{ci}$ from its joint and
            centroidal inertia $I_i$; $q_1$ is measured from the horizontal and gravity acts
            along $-y$.""")),
        Math((r"T = ", dyn.kinetic), display=True),
        Math((r"U = ", dyn.potential), display=True),
        Heading(2, prose(r"Inertia matrix $M = \partial^2 T/\partial\dot q^2$"),
                "dynamics-inertia-matrix"),
        Math((r"M(q) = ", dyn.M), display=True),
        Heading(2, "Coriolis matrix from the Christoffel symbols", "dynamics-coriolis"),
        Math((r"""C_{kj} = \tfrac12 \sum_i \Big(\frac{\partial M_{kj}}{\partial q_i}
+ \frac{\partial M_{ki}}{\partial q_j} - \frac{\partial M_{ij}}{\partial q_k}\Big)\dot q_i,
\qquad C = """, dyn.C), display=True),
        Heading(2, prose(r"Gravity $G = \partial U/\partial q$"), "dynamics-gravity"),
        Math((r"G(q) = ", dyn.G), display=True),
        Heading(2, "The printed Section-4 model", "dynamics-printed"),
        Math((r"M = ", printed.M, r",\quad C = ", printed.C, r",\quad G = ", printed.G),
             display=True),
        Paragraph(prose(r"""
            Erratum: the OCR prints $\cos(\dot q_1 + \dot q_2)$ in $G$; gravity depends
            on the angles, so it is $\cos(q_1 + q_2)$. The check `dynamics.printed_G` proves this
            reading; it fails on the OCR reading (see the test suite).""", known)),
        Paragraph(("The α map (the physical parameters of each link to the α of Section 4):",)),
        Bullets(tuple((Math((k, " = ", v)),) for k, v in alpha_map(sym).items())),
        Heading(2, "Linearity in the parameters", "dynamics-regressor"),
        Paragraph(prose(r"The regressor is derived as "
                        r"$Y = \partial (M\ddot q + H)/\partial\alpha$:")),
        Math((r"Y(q,\dot q,\ddot q) = ", Y), display=True),
        Heading(2, "Checks", "dynamics-checks"),
        Checks(tuple(checks)),
    )
    return StageResult(name="dynamics", blocks=blocks, checks=tuple(checks))


def inertia_stage(scenario: Scenario) -> StageResult:
    """The bound table of ``derivations/dynamics.md``: λ(M), m and c₀ of eq. (11).

    Parameters
    ----------
    scenario : Scenario
        Supplies the uncertainty box and the true arm.

    Returns
    -------
    StageResult
        Document blocks (the table of certified and sampled values) and the checks.

    Notes
    -----
    Method ``interval`` for the certified values, ``sampled`` for the cross-check through
    the CasADi model.
    """
    b = inertia_bounds(scenario.uncertainty)
    checks = check_inertia_bounds(b, scenario.uncertainty, true_arm=scenario.robot_true)
    box = scenario.uncertainty
    varying = [n for n in PARAM_NAMES if getattr(box, n).lo < getattr(box, n).hi]
    box_parts: tuple = ()
    for k, n in enumerate(varying):
        box_parts += ((", " if k else ""),
                      Math(rf"{n} \in [{getattr(box, n).lo:g}, {getattr(box, n).hi:g}]"))
    blocks = (
        Heading(2, "Inertia bounds over the uncertainty box, eq. (11)", "inertia"),
        Paragraph((f"Scenario `{scenario.name}`. Box: ", *(box_parts or ("no parameter varies",)),
                   *prose(rf""", and $q_2 \in [-\pi, \pi]$ (that is
            $\cos q_2 \in [-1, 1]$, exactly). Certified values come from branch and bound with
            outward-rounded interval arithmetic (mpmath `iv`), stopped when the certified bound
            is within {BOUND_RTOL:.0e} (relative) of the attained value; the attained value is
            the best point found."""))),
        Table(("quantity", "certified", "attained", "relative gap", "boxes"), (
            (Math(r"\max \lambda_{\max}(M)"), f"{b.lam_max_M.certified:.12g}",
             f"{b.lam_max_M.sampled:.12g}", _relative_gap(b.lam_max_M.gap, b.lam_max_M.certified),
             f"{b.lam_max_M.boxes}"),
            (Math(r"\min \lambda_{\min}(M)"), f"{-b.lam_min_M.certified:.12g}",
             f"{-b.lam_min_M.sampled:.12g}", _relative_gap(b.lam_min_M.gap, b.lam_min_M.certified),
             f"{b.lam_min_M.boxes}"),
            (Math(r"m = \min \lambda_{\min}(M^{-1}) = 1/\max\lambda_{\max}(M)"),
             f"{b.m:.12g} (lower bound)", f"{b.m_sampled:.12g}",
             _relative_gap(b.m_sampled - b.m, b.m), ""),
            (Math(r"c_0 = \max \lVert I - M^{-1}\rVert_F"), f"{b.c0:.12g} (upper bound)",
             f"{b.c0_sampled:.12g}", _relative_gap(b.c0 - b.c0_sampled, b.c0),
             f"{b.frobenius_sq.boxes}"))),
        Paragraph(prose(rf"The controller of Theorem 1 uses $m = {b.m:.12g}$ and "
                        rf"$c_0 = {b.c0:.12g}$.")),
        Heading(3, "Checks", "inertia-checks"),
        Checks(tuple(checks)),
    )
    return StageResult(name="inertia", blocks=blocks, checks=tuple(checks))
