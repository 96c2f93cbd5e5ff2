"""The ``[robot]`` section of an arm other than the paper's: a planar arm or a URDF file.

``source = "planar"`` with ``links = n`` names a planar arm of n links
(:mod:`flnn_sym.model.planar`, p = (m, l, lc, I) per link, then g); ``source = "urdf"`` with
``urdf = "FILE"`` (relative to the scenario file) a serial arm from a URDF file
(:mod:`flnn_sym.model.urdf`, p = a mass and an inertia scale factor per moving body), with an
optional ``joints`` list and ``gravity``. The tables ``true``, ``nominal`` and
``uncertainty`` give p by the model's parameter names: every name for a planar arm; for a
URDF arm each is optional (the file itself, scale 1, by default; the box then spans the
nominal and true values). Every arm of the box must be one the model accepts (positive
masses, centres of mass on their links, ...), decided by the model's own rules on the
corners where they are tightest.

The model builders are imported when an arm of theirs is first parsed (SymPy, CasADi and
adam-robotics take seconds to import), so ``import flnn_sym.scenario`` stays light.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from .fields import _number, _short, _table, _vector
from .limits import ScenarioError
from .schema import RobotSource

__all__ = ["ROBOT_SOURCES", "robot_source", "urdf_scenario_text"]

ROBOT_SOURCES = ("paper", "planar", "urdf")
"""The values of ``[robot] source``."""



def _model(kind: str, raw: dict, field: str, base: Path | None):
    """The RobotModel, with its source fields, of a non-paper ``[robot]`` table."""
    from ..model.base import ModelError

    try:
        if kind == "planar":
            from ..model.planar import MAX_LINKS, PlanarLink, planar_model

            links = raw.get("links")
            if isinstance(links, bool) or not isinstance(links, int) \
                    or not 1 <= links <= MAX_LINKS:
                raise ScenarioError(f"{field}.links", f"must be an integer in [1, {MAX_LINKS}] "
                                                      f"(got {_short(links)})")
            # the shape only: p comes from the tables and is checked by the model's rules
            model = planar_model([PlanarLink(m=1.0, l=1.0, lc=0.5, I=0.1)] * links)
            return model, {"links": links}
        from ..model.urdf import urdf_model

        name = raw.get("urdf")
        if not isinstance(name, str) or not name:
            raise ScenarioError(f"{field}.urdf", f"must name a URDF file (got {_short(name)})")
        path = Path(name)
        if not path.is_absolute() and base is not None:
            path = base / path
        path = path.resolve()
        joints = raw.get("joints", [])
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise ScenarioError(f"{field}.joints", "must be a list of joint names")
        gravity = _vector(raw.get("gravity", [0.0, 0.0, -9.81]), f"{field}.gravity", 3)
        model = urdf_model(path, joints=joints or None, gravity=gravity)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        return model, {"urdf": str(path), "urdf_sha256": digest, "joints": tuple(joints),
                       "gravity": tuple(gravity)}
    except ModelError as exc:
        raise ScenarioError(field, str(exc)) from None


def _params(raw: object, field: str, names: tuple[str, ...], default) -> tuple[float, ...]:
    if raw is None:
        if default is None:
            raise ScenarioError(field, f"must give every parameter: {', '.join(names)}")
        return tuple(default)
    raw = _table(raw, field, names, () if default is not None else names)
    base = dict(zip(names, default, strict=True)) if default is not None else {}
    return tuple(_number(raw[n], f"{field}.{n}") if n in raw else float(base[n]) for n in names)


def robot_source(raw: dict, field: str, base: Path | None) -> RobotSource:
    """Parse the ``[robot]`` table of a planar or URDF arm.

    Parameters
    ----------
    raw : dict
        The table (``source`` among its keys).
    field : str
        ``robot``.
    base : pathlib.Path or None
        The directory of the scenario file, for a relative ``urdf`` path.

    Returns
    -------
    RobotSource
        The source, the parameter names and the true, nominal and box values.

    Raises
    ------
    ScenarioError
        On the first field that breaks a rule, including the model's own rules on each of
        the true arm, the nominal arm and the box's corners.

    Notes
    -----
    The paper's arm (``source = "paper"`` or no ``source``) is parsed by the named tables of
    :mod:`flnn_sym.scenario.sections` instead.
    """
    kind = raw.get("source")
    if kind not in ROBOT_SOURCES[1:]:
        raise ScenarioError(f"{field}.source", f"must be one of {', '.join(ROBOT_SOURCES)} "
                                               f"(got {_short(kind)})")
    keys = {"planar": ("source", "links", "true", "nominal", "uncertainty"),
            "urdf": ("source", "urdf", "joints", "gravity", "true", "nominal", "uncertainty")}
    raw = _table(raw, field, keys[kind], ("source", "links") if kind == "planar"
                 else ("source", "urdf"))
    model, extra = _model(kind, raw, field, base)
    names = model.param_names
    default = None if kind == "planar" else model.default_params
    true = _params(raw.get("true"), f"{field}.true", names, default)
    nominal = _params(raw.get("nominal"), f"{field}.nominal", names, default)
    for label, p in (("true", true), ("nominal", nominal)):
        _model_rules(model, p, f"{field}.{label}")
    lower, upper = _box(raw.get("uncertainty"), f"{field}.uncertainty", names, nominal, true,
                        required=kind == "planar")
    for corner in _critical_corners(lower, upper):
        _model_rules(model, corner, f"{field}.uncertainty")
    return RobotSource(kind=kind, joint_count=model.n, names=names, true=true, nominal=nominal,
                       lower=lower, upper=upper, **extra)


def _critical_corners(lower, upper):
    """The corners of the box on which the sources' rules are decided.

    The rules of both sources bound one parameter (a positive mass, a range) or compare a
    parameter with one other one (a centre of mass within its link, lc <= l): each holds on
    the whole box when it holds at the lower corner, the upper corner and the lower corner
    with any one parameter raised to its upper end.
    """
    yield tuple(lower)
    yield tuple(upper)
    for i, hi in enumerate(upper):
        corner = list(lower)
        corner[i] = hi
        yield tuple(corner)


def _model_rules(model, p, field: str) -> None:
    from ..model.base import ModelError

    try:
        model.params(p)
    except ModelError as exc:
        raise ScenarioError(field, str(exc).removeprefix(f"robot {model.name}: ")) from None


def _box(raw: object, field: str, names, nominal, true, *, required: bool):
    if raw is None:
        if required:
            raise ScenarioError(field, f"must give a [lo, hi] range for every parameter: "
                                       f"{', '.join(names)}")
        return (tuple(min(a, b) for a, b in zip(nominal, true, strict=True)),
                tuple(max(a, b) for a, b in zip(nominal, true, strict=True)))
    raw = _table(raw, field, names, names if required else ())
    lower, upper = [], []
    for name, a, b in zip(names, nominal, true, strict=True):
        f = f"{field}.{name}"
        lo, hi = _vector(raw[name], f, 2) if name in raw else (min(a, b), max(a, b))
        if lo > hi:
            raise ScenarioError(f, f"must have lo <= hi (got [{lo}, {hi}])")
        for label, v in (("nominal", a), ("true", b)):
            if not lo <= v <= hi:
                raise ScenarioError(f, f"must contain the {label} value {v} (got [{lo}, {hi}])")
        lower.append(lo)
        upper.append(hi)
    return tuple(lower), tuple(upper)


def urdf_scenario_text(urdf: str, *, joints: list[str] | None = None) -> str:
    """A complete scenario for a URDF arm, as TOML to edit.

    Parameters
    ----------
    urdf : str
        The URDF file.
    joints : list of str or None
        The chain's joints (None: every moving joint).

    Returns
    -------
    str
        TOML with the file as the true arm, a nominal model with every mass 20 % low, a box
        of ±30 % on every scale factor, gains, a reference and a disturbance per joint, the
        paper's network (N = 1 + 4n) and the constants of both theorems.

    Raises
    ------
    ScenarioError
        Field ``--robot`` when the file is not an arm :func:`flnn_sym.model.urdf.urdf_model`
        accepts.

    Notes
    -----
    ``flnn-sym scenario show --robot FILE`` prints it; the text is parsed before it is
    returned, so it always loads.
    """
    from ..model.base import ModelError
    from ..model.urdf import urdf_model

    path = Path(urdf).resolve()
    try:
        model = urdf_model(path, joints=joints)
    except ModelError as exc:
        raise ScenarioError("--robot", str(exc)) from None
    n = model.n
    N = 1 + 4 * n

    def vec(values) -> str:
        return "[" + ", ".join(values) + "]"

    nominal = [f"{name} = 0.8" for name in model.param_names if name.startswith("m_")]
    box = [f"{name} = [0.7, 1.3]" for name in model.param_names]
    q_d = [f'"0.3*sin({0.5 + 0.25 * j:g}*t)"' for j in range(n)]
    tau_d = [f'"0.1*sin({1 + j}*t)"' for j in range(n)]
    lines = [
        f"name = {_toml_name(model.name)}",
        f'description = "The URDF arm {path.name}, the paper\'s controllers"',
        "", "[robot]", 'source = "urdf"', f'urdf = "{_escape(str(path))}"',
        *([f"joints = {vec(chr(34) + j + chr(34) for j in joints)}"] if joints else []),
        "", "[robot.nominal]", *nominal, "", "[robot.uncertainty]", *box,
        "", "[gains]", "kp = 25.0", "kv = 10.0",
        "", "[trajectory]", f"q_d = {vec(q_d)}", f"tau_d = {vec(tau_d)}",
        "", "[initial]", f"e = {vec(['0.1'] + ['0.0'] * (n - 1))}", f"de = {vec(['0.0'] * n)}",
        "", "[flnn]", f"neurons = {N}", 'activation = "sigmoid"',
        "", "[theorem1]", f"F = {vec(['20.0'] * N)}", "kappa = 0.1", "nu = 0.05",
        f"Q = {vec(['10.0'] * (2 * n))}",
        "", "[theorem2]", "kappa1 = 0.1", "kappa2 = 0.1", f"Gamma = {vec(['5.0'] * 5)}",
        f"Delta0 = {vec(['0.0'] * 5)}",
        "", "[simulation]", "t_final = 10.0", "dt = 0.01", "rtol = 1e-8", "atol = 1e-10",
        "x_max = 100.0",
        "", "[verify]", f"x_box = {vec(['0.5'] * n + ['1.5'] * n)}",
        f"disturbance = {vec(['[0.0, 1.0]'] * n)}", f"initial_e = {vec(['[-0.2, 0.2]'] * n)}",
        f"initial_de = {vec(['[-0.2, 0.2]'] * n)}", "samples = 32768", "seed = 0", ""]
    return "\n".join(lines)


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _toml_name(name: str) -> str:
    word = "".join(c if c.isalnum() or c in "-_" else "_" for c in name) or "urdf_arm"
    return f'"{word}"'
