"""The derivation document of a planar n-link arm (:mod:`flnn_sym.model.planar`).

:func:`planar_stage` shows the links, the Lagrangian, M, C, G (in full for n ≤ 3), the
regressor, the positive-definiteness argument and the checks; the physics lives in
:mod:`flnn_sym.model.planar`, this module only writes it up.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from ..model.planar import (
    JOINT_INERTIA_MIN,
    _gravity,
    planar_dynamics,
    planar_links,
    planar_parameters,
    planar_regressor,
)
from ..model.planar_checks import check_planar
from .document import Bullets, Checks, Heading, Math, Paragraph, StageResult, Table, prose

__all__ = ["planar_stage"]


# --------------------------------------------------------------------------- document
def _format(value: float) -> str:
    return f"{value:.6g}"


def _collected(mat: sp.Matrix) -> sp.Matrix:
    """``mat`` with each entry's terms grouped by its sines and cosines, for printing."""
    return mat.applyfunc(lambda e: sp.collect(e, sorted(e.atoms(sp.sin, sp.cos),
                                                        key=sp.default_sort_key)))


def planar_stage(links: Sequence, *, g: float = 9.81) -> StageResult:
    """The derivation document of a planar arm and its checks.

    Parameters
    ----------
    links : sequence of PlanarLink or mapping
        The links (see :func:`planar_links`).
    g : float
        [m/s²] Gravity, in :data:`GRAVITY_RANGE`.

    Returns
    -------
    StageResult
        Named ``planar<n>``: the link table, the centres of mass, T and U, M, C, G (in full
        for n ≤ 3), the base parameters θ, the regressor (n ≤ 2), and the checks of
        :func:`check_planar`.

    Raises
    ------
    ModelError
        For links or g that break their rules.

    Notes
    -----
    The symbolic derivation is for general parameters; the numbers only fill the table.
    """
    links = planar_links(links)
    g = _gravity(g)
    n = len(links)
    sym, dyn = planar_dynamics(n)
    checks = check_planar(sym, dyn)
    known = {c.id: c for c in checks}
    name = f"planar{n}"
    rows = tuple((str(i), *(_format(v) for v in link.values()),
                  _format(link.m * link.lc**2 + link.I))
                 for i, link in enumerate(links, start=1))
    blocks: list = [
        Heading(1, f"Dynamics of the planar {n}-link arm — eq. (1)", name),
        Paragraph(("Every identity below is proved by SymPy\n(the difference of the two sides "
                   "is decided to be exactly 0); the table at the end lists the checks.",)),
        Heading(2, "Links", f"{name}-links"),
        Paragraph(prose(rf"""
            Revolute joints in a vertical plane, gravity $g = {_format(g)}$ m/s² along $-y$;
            $q_1$ is measured from the horizontal, $q_i$ relative to link $i-1$. Link $i$
            has mass $m_i$, length $l_i$, centre of mass at $l_{{ci}}$ from its joint on
            the line to the next joint and centroidal inertia $I_i$.""")),
        Table(("link", "m [kg]", "l [m]", "lc [m]", "I [kg m²]", "m lc² + I [kg m²]"), rows),
        Heading(2, "Lagrangian", f"{name}-lagrangian"),
        Paragraph(prose(r"""
            With the link angles $\varphi_i = q_1 + \dots + q_i$ and
            $u(\varphi) = (\cos\varphi, \sin\varphi)$, link $i$'s centre of mass is at
            $r_i = \sum_{j<i} l_j u(\varphi_j) + l_{ci} u(\varphi_i)$ and turns at
            $\omega_i = \dot\varphi_i$;
            $T = \tfrac12\sum_i (m_i \dot r_i^T \dot r_i + I_i\omega_i^2)$,
            $U = g\sum_i m_i y_i$.""", known)),
    ]
    if n <= 3:
        blocks += [
            Math((r"T = \tfrac12 \dot q^T M(q) \dot q, \qquad U = ", dyn.potential),
                 display=True),
            Heading(2, prose(r"Inertia matrix $M = \partial^2 T/\partial\dot q^2$"),
                    f"{name}-inertia-matrix"),
            Math((r"M(q) = ", _collected(dyn.M)), display=True),
            Heading(2, "Coriolis matrix from the Christoffel symbols", f"{name}-coriolis"),
            Math((r"""C_{kj} = \tfrac12 \sum_i \Big(\frac{\partial M_{kj}}{\partial q_i}
+ \frac{\partial M_{ki}}{\partial q_j} - \frac{\partial M_{ij}}{\partial q_k}\Big)\dot q_i,
\qquad C = """, _collected(dyn.C)), display=True),
            Heading(2, prose(r"Gravity $G = \partial U/\partial q$"), f"{name}-gravity"),
            Math((r"G(q) = ", _collected(dyn.G)), display=True),
        ]
    else:
        blocks += [
            Paragraph(prose(rf"""
                For {n} links the closed forms of $T$, $U$, $M$, $C$ and $G$ run to
                {sum(len(sp.Add.make_args(e)) for e in dyn.M)} terms in $M$ alone and are
                not printed: they are `planar_dynamics({n})` of `flnn_sym.model.planar`, and
                the model's CasADi functions and generated C evaluate them.""")),
        ]
    blocks += [
        Heading(2, "Linearity in the parameters", f"{name}-regressor"),
        Paragraph(prose(r"""
            With $\mu_i = \sum_{j>i} m_j$, the dynamics are linear in the $2n$ base
            parameters below (the lengths are geometry and stay in the regressor), and the
            regressor is derived as $Y = \partial (M\ddot q + H)/\partial\theta$ after
            $I_i$ and $l_{ci}$ are eliminated in favour of $\theta$.""")),
        Bullets(tuple((Math((k, " = ", v)),) for k, v in planar_parameters(sym).items())),
    ]
    if n <= 2:
        blocks.append(Math((r"Y(q,\dot q,\ddot q) = ", planar_regressor(sym, dyn)),
                           display=True))
    blocks += [
        Heading(2, "Positive definiteness", f"{name}-positive-definite"),
        Paragraph(prose(r"""
            $M = \sum_i (m_i J_i^T J_i + I_i w_i^T w_i)$ with $J_i = \partial r_i/\partial q$
            and $w_i = \partial\omega_i/\partial\dot q$, so $M \succeq 0$. Joints after $i$
            do not move link $i$, and joint $i$ moves its centre of mass at speed
            $l_{ci}|\dot q_i|$; so for $\dot q \ne 0$ whose first non-zero entry is
            $\dot q_k$, $\dot q^T M \dot q \ge (m_k l_{ck}^2 + I_k)\dot q_k^2 > 0$, for every
            $q$, because each link has $m_i l_{ci}^2 + I_i > 0$
            (`planar.M_positive_definite`; the last column of the link table, at least
            """ + f"{JOINT_INERTIA_MIN:g}" + r""" kg m² by the link rule).""", known)),
    ]
    if n == 2:
        blocks.append(Paragraph(prose(
            "For two links this is the paper's arm (`planar.paper_arm`).", known)))
    blocks += [Heading(2, "Checks", f"{name}-checks"), Checks(tuple(checks))]
    return StageResult(name=name, blocks=tuple(blocks), checks=tuple(checks))
