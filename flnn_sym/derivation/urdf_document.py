"""The derivation document of a URDF arm (:mod:`flnn_sym.model.urdf`): where the model came from,
its bodies and parameters, the inertia bounds and every check.
"""

from __future__ import annotations

from ..model.urdf import BOUND_RTOL
from ..model.urdf_checks import _checks_and_bounds
from .document import Checks, Heading, Paragraph, StageResult, Table, prose

__all__ = ["urdf_stage"]


def urdf_stage(path, *, joints=None, gravity=(0.0, 0.0, -9.81), lower=None, upper=None,
               q_lower=None, q_upper=None, rtol: float = BOUND_RTOL, max_boxes: int = 20_000,
               samples: int = 8, seed: int = 0) -> StageResult:
    """The derivation document of a URDF arm: its bodies, its inertia bounds, its checks.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.
    joints : sequence of str or None
        As :func:`urdf_model`.
    gravity : sequence of 3 float
        As :func:`urdf_model`.
    lower, upper : sequence of float or None
        The parameter box (None: the URDF's own values).
    q_lower, q_upper : sequence of float or None
        Joint ranges of the inertia bounds (None: all angles).
    rtol : float
        Relative gap of the inertia bounds.
    max_boxes : int
        Box budget of each extreme.
    samples : int
        Random states of the sampled checks.
    seed : int
        Seed of the samples.

    Returns
    -------
    StageResult
        ``name="urdf"``: a table of the moving bodies and their parameters, the table of the
        inertia bounds and the checks of :func:`urdf_checks`.

    Notes
    -----
    Pure: it reads the file and writes nothing.
    """
    checks, chain, model, b = _checks_and_bounds(path, joints, gravity, lower, upper, q_lower,
                                                 q_upper, rtol, max_boxes, samples, seed)
    p_lo = model.params(model.default_params if lower is None else lower)
    p_hi = model.params(model.default_params if upper is None else upper)
    bodies = tuple(
        (name, kind, ", ".join(link for link, _ in chain.masses[k]),
         f"{sum(m for _, m in chain.masses[k]):.6g}",
         f"[{p_lo[2 * k]:g}, {p_hi[2 * k]:g}]", f"[{p_lo[2 * k + 1]:g}, {p_hi[2 * k + 1]:g}]")
        for k, (name, kind) in enumerate(zip(model.joints, model.joint_types, strict=True)))
    conf = ", ".join(f"q{i + 1}" for i in model.configuration) or "no coordinate"
    lam_lo, lam_hi = -b.lam_min_M.certified, b.lam_max_M.certified
    blocks = (
        Heading(2, f"The arm {model.name} from its URDF", "urdf"),
        Paragraph(prose(f"{model.source}. Each moving body k has a mass scale $s_{{m,k}}$ and "
                        "an inertia scale $s_{I,k}$: its links' masses and rotational "
                        "inertias about their centres of mass are multiplied by them, the "
                        "centres of mass stay; $M$, $C$, $G$ are linear in "
                        "$p = (s_{m,1}, s_{I,1}, \\dots)$. $C$ comes from the Christoffel "
                        f"symbols of $M$. $M$ depends on {conf}.")),
        Table(("joint", "type", "links", "mass [kg]", "s_m", "s_I"), bodies),
        Table(("quantity", "proved", "attained", "boxes"), (
            ("min lambda_min(M)", f"{lam_lo:.9g} (lower bound)",
             f"{-b.lam_min_M.sampled:.9g}", f"{b.lam_min_M.boxes}"),
            ("max lambda_max(M)", f"{lam_hi:.9g} (upper bound)", f"{b.lam_max_M.sampled:.9g}",
             f"{b.lam_max_M.boxes}"),
            ("m = 1/max lambda_max(M)", f"{b.m:.9g} (lower bound)", f"{b.m_sampled:.9g}", ""),
            ("c0 >= max ||I - M^-1||_F", f"{b.c0:.9g} (upper bound)",
             f"{b.c0_sampled:.9g}", ""))),
        Heading(3, "Checks", "urdf-checks"),
        Checks(tuple(checks)),
    )
    return StageResult(name="urdf", blocks=blocks, checks=tuple(checks))
