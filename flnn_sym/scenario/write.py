"""Writing a scenario back: :func:`scenario_to_toml`, TOML that reads back to an equal scenario.

Deterministic (the same scenario gives the same bytes: stored runs key on it), diagonal
matrices written as diagonals, the optional ``[sil]`` section only when it is set.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from .schema import Matrix, ParamRange, Scenario, SilConfig

__all__ = ["scenario_to_toml"]

_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def _toml_string(text: str) -> str:
    """A TOML basic string: quote, backslash and every control character escaped."""
    return '"' + "".join(
        _TOML_ESCAPES.get(ch) or (f"\\u{ord(ch):04X}" if ord(ch) < 0x20 or ord(ch) == 0x7F
                                  else ch)
        for ch in text) + '"'


def _fmt(value: object) -> str:
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, ParamRange):
        return f"[{_fmt(value.lo)}, {_fmt(value.hi)}]"
    if isinstance(value, tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _fmt_matrix(mat: Matrix) -> str:
    arr = np.array(mat)
    if np.array_equal(arr, np.diag(np.diag(arr))):
        return _fmt(tuple(float(v) for v in np.diag(arr))) + "   # diagonal"
    return _fmt(mat)


def scenario_to_toml(scenario: Scenario) -> str:
    """Write a scenario as TOML that :func:`load_scenario` reads back to an equal scenario.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    str
        TOML text, deterministic, diagonal matrices written as diagonals.

    Notes
    -----
    ``flnn-sym scenario show`` prints this so a user can copy and edit it.
    """
    lines = [f"name = {_fmt(scenario.name)}", f"description = {_fmt(scenario.description)}"]

    def section(title: str, obj: object, matrices: tuple[str, ...] = ()) -> None:
        lines.append("")
        lines.append(f"[{title}]")
        for f in fields(obj):
            value = getattr(obj, f.name)
            if value == () and f.default == ():
                continue
            text = _fmt_matrix(value) if f.name in matrices else _fmt(value)
            lines.append(f"{f.name} = {text}")

    if scenario.is_paper_arm:
        section("robot.true", scenario.robot_true)
        section("robot.nominal", scenario.robot_nominal)
        section("robot.uncertainty", scenario.uncertainty)
    else:
        _robot_lines(lines, scenario.robot)
    section("gains", scenario.gains)
    section("trajectory", scenario.trajectory)
    section("initial", scenario.initial)
    section("flnn", scenario.flnn)
    section("theorem1", scenario.theorem1, ("F", "Q"))
    section("theorem2", scenario.theorem2, ("Gamma",))
    section("simulation", scenario.simulation)
    section("verify", scenario.verify)
    section("actuators", scenario.actuators)
    section("deployment", scenario.deployment)
    if scenario.sil != SilConfig():     # written when set, so other scenarios' text stays
        section("sil", scenario.sil)
    return "\n".join(lines) + "\n"


def _robot_lines(lines: list[str], robot) -> None:
    """The ``[robot]`` tables of a planar or URDF arm (:class:`RobotSource`)."""
    lines += ["", "[robot]", f"source = {_fmt(robot.kind)}"]
    if robot.kind == "planar":
        lines.append(f"links = {robot.links}")
    else:
        lines.append(f"urdf = {_fmt(robot.urdf)}")
        if robot.joints:
            lines.append(f"joints = {_fmt(robot.joints)}")
        lines.append(f"gravity = {_fmt(robot.gravity)}")
    for title, values in (("true", robot.true), ("nominal", robot.nominal)):
        lines += ["", f"[robot.{title}]"]
        lines += [f"{name} = {_fmt(v)}" for name, v in zip(robot.names, values, strict=True)]
    lines += ["", "[robot.uncertainty]"]
    lines += [f"{name} = {_fmt((lo, hi))}"
              for name, lo, hi in zip(robot.names, robot.lower, robot.upper, strict=True)]
