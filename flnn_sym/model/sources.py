"""The robot model of a scenario: its ``[robot]`` source made a :class:`RobotModel`.

:func:`robot_model` is the one place that maps a scenario's robot source
(:class:`flnn_sym.scenario.RobotSource`) to its model: the paper's arm
(:mod:`flnn_sym.model.paper`), a planar arm (:mod:`flnn_sym.model.planar`) or a URDF file
(:mod:`flnn_sym.model.urdf`). Every stage that runs an arm other than the paper's asks here.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from ..caches import cached
from ..scenario import RobotSource, Scenario
from .base import ModelError, RobotModel
from .paper import paper_model
from .planar import PlanarLink, planar_model
from .urdf import urdf_model

__all__ = ["robot_model", "source_model", "planar_links_of"]


def robot_model(scenario: Scenario) -> RobotModel:
    """The model of the scenario's arm.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    RobotModel
        Cached per robot source.

    Raises
    ------
    ModelError
        When a URDF file changed since the scenario was loaded (its SHA-256 differs).

    Notes
    -----
    :func:`source_model` of ``scenario.robot``.
    """
    return source_model(scenario.robot)


def planar_links_of(source: RobotSource) -> list[PlanarLink]:
    """The links of a planar source's true arm.

    Parameters
    ----------
    source : RobotSource
        A ``planar`` source; its p is (m, l, lc, I) per link, then g.

    Returns
    -------
    list of PlanarLink
        Root to tip.

    Notes
    -----
    The one reading of a planar p as links (the model and its derivation document).
    """
    p = source.true
    return [PlanarLink(m=p[4 * i], l=p[4 * i + 1], lc=p[4 * i + 2], I=p[4 * i + 3])
            for i in range(source.links)]


@cached(maxsize=16)
def source_model(source: RobotSource) -> RobotModel:
    """The model of a robot source.

    Parameters
    ----------
    source : RobotSource
        ``paper``, ``planar`` or ``urdf``.

    Returns
    -------
    RobotModel
        For ``planar`` the default parameters are the source's true arm; for ``urdf`` the
        file's own values.

    Raises
    ------
    ModelError
        When a URDF file's bytes no longer have the digest the source recorded.

    Notes
    -----
    Cached by the source's value, so every stage of one run shares the CasADi functions.
    """
    if source.kind == "paper":
        return paper_model()
    if source.kind == "planar":
        return planar_model(planar_links_of(source), g=source.true[-1])
    path = Path(source.urdf)
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise ModelError(f"robot.urdf: cannot read {path} ({type(exc).__name__})") from None
    if digest != source.urdf_sha256:
        raise ModelError(f"robot.urdf: {path} changed since the scenario was loaded (its "
                         f"SHA-256 is {digest[:12]}…, the scenario's {source.urdf_sha256[:12]}…)")
    return urdf_model(path, joints=list(source.joints) or None, gravity=source.gravity)
