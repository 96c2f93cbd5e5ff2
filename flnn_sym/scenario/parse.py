"""Reading a scenario: TOML text or a file, parsed and validated into a :class:`Scenario`.

:func:`load_scenario` reads a file (the packaged default ``paper`` scenario when none is
given), :func:`scenario_from_toml` a TOML text, and :func:`parse_scenario` validates a parsed
document, section by section (:mod:`flnn_sym.scenario.sections`), then the run settings
(:mod:`flnn_sym.scenario.run`) and last the Lyapunov rule
(:func:`flnn_sym.scenario.lyapunov_rule.check_lyapunov`). The nesting of the TOML is measured
before it is parsed (the standard library's parser recurses once per level).
"""

from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from .fields import _positive, _short, _spd_matrix, _table, _vector
from .limits import MAX_FILE_BYTES, MAX_NESTING, ScenarioError
from .lyapunov_rule import check_lyapunov
from .robots import robot_source
from .run import _run_memory, _trajectory_values, check_simulation
from .schema import (
    Gains,
    InitialError,
    RobotSource,
    Scenario,
    SimulationConfig,
    Theorem1Config,
    Theorem2Config,
    Trajectory,
)
from .sections import (
    _actuators,
    _deployment,
    _expressions,
    _flnn,
    _robot,
    _sil,
    _uncertainty,
    _verify,
)

__all__ = ["PACKAGED", "parse_scenario", "scenario_from_toml", "load_scenario",
           "default_scenario_path", "packaged_scenario_path"]

def parse_scenario(raw: dict, base: Path | None = None) -> Scenario:
    """Validate a scenario given as a parsed TOML document.

    Parameters
    ----------
    raw : dict
        The document, as :func:`tomllib.loads` returns it.
    base : pathlib.Path or None
        The directory of the scenario file: a relative ``[robot] urdf`` path is taken from
        there (None: from the current directory).

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        On the first field that breaks a rule.

    Notes
    -----
    Rules: no unknown keys; masses, lengths, g positive; each l_ci within its link; inertias
    >= 0; each uncertainty interval has lo <= hi and contains the nominal and the true value;
    every number finite; F, Q, Γ symmetric positive definite; k_p, k_v, κ, κ₁, κ₂, ν > 0;
    expressions of t from the whitelist only; the [verify] box contains x(0) and the Monte
    Carlo ranges, its disturbance range contains 1, its sample count is a power of two;
    the optional ``[actuators] tau_max`` is two positive limits (``inf``: none) and the
    optional ``[deployment] rate_hz`` lies in :data:`RATE_RANGE`; the optional ``[sil]``
    effects are >= 0, its delay shorter than the run, its timestep in
    :data:`SIL_TIMESTEP_RANGE`.
    Extreme finite values are rejected too, so that every accepted number is usable
    downstream: every number within ±:data:`MAX_MAGNITUDE`; the arms within
    :data:`ROBOT_RANGE`; the ``[simulation]`` rules of :func:`check_simulation` (t_final <=
    :data:`MAX_T_FINAL`, dt >= :data:`MIN_DT` dividing t_final into at most
    :data:`MAX_SAMPLES` samples, rtol in :data:`RTOL_RANGE`, atol in [:data:`MIN_ATOL`,
    :data:`MAX_ATOL`]); x_max above ‖x(0)‖; P of AᵀP + PA = −Q solved for the gains and
    ``theorem1.Q`` to a relative residual <= :data:`LYAP_RTOL`, evaluated exactly
    (:func:`check_lyapunov`); every eigenvalue of F, Q and Γ >=
    :data:`SPD_EIGENVALUE_MIN`; κ(k_p, k_v)·λ_max(Q)/λ_min(Q) <=
    :data:`LYAPUNOV_CONDITION_MAX`; q_d, q̇_d, q̈_d and τ_d finite, real and within
    ±:data:`MAX_MAGNITUDE` at :data:`TRAJECTORY_CHECK_TIMES` evenly spaced times of
    [0, t_final] (sampled, not proved between them); the stored samples of a run
    (:func:`run_bytes`) within :data:`MAX_RUN_BYTES`; arrays and tables nested at most
    :data:`MAX_NESTING` deep.
    """
    depth, where = _nesting_path(raw)
    if depth > MAX_NESTING:
        field = ".".join(where.split(".")[:2]).split("[")[0] or "toml"
        raise ScenarioError(field, f"must nest arrays and tables at most {MAX_NESTING} deep "
                                   f"(got more than {MAX_NESTING} levels)")
    top = ("name", "description", "robot", "gains", "trajectory", "initial", "flnn",
           "theorem1", "theorem2", "simulation", "verify", "actuators", "deployment", "sil")
    raw = _table(raw, "", top, top[:-3])
    name = raw["name"]
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ScenarioError("name", f"must be a non-empty word of letters, digits, - and _ "
                                    f"(got {_short(name)})")
    if not isinstance(raw["description"], str):
        raise ScenarioError("description", "must be a string")
    robot_raw = raw["robot"]
    if isinstance(robot_raw, dict) and robot_raw.get("source", "paper") != "paper":
        source = robot_source(robot_raw, "robot", base)
        true = nominal = box = None
    else:
        robot = _table(robot_raw, "robot", ("source", "true", "nominal", "uncertainty"),
                       ("true", "nominal", "uncertainty"))
        true = _robot(robot["true"], "robot.true")
        nominal = _robot(robot["nominal"], "robot.nominal")
        box = _uncertainty(robot["uncertainty"], "robot.uncertainty", nominal, true)
        source = RobotSource()
    joints = source.joint_count

    g = _table(raw["gains"], "gains", ("kp", "kv"), ("kp", "kv"))
    gains = Gains(kp=_positive(g["kp"], "gains.kp"), kv=_positive(g["kv"], "gains.kv"))

    tr = _table(raw["trajectory"], "trajectory", ("q_d", "tau_d"), ("q_d", "tau_d"))
    trajectory = Trajectory(q_d=_expressions(tr["q_d"], "trajectory.q_d", joints),
                            tau_d=_expressions(tr["tau_d"], "trajectory.tau_d", joints))

    ini = _table(raw["initial"], "initial", ("e", "de"), ("e", "de"))
    initial = InitialError(e=_vector(ini["e"], "initial.e", joints),
                           de=_vector(ini["de"], "initial.de", joints))

    flnn = _flnn(raw["flnn"], "flnn", 1 + 4 * joints)
    n = flnn.neurons

    t1 = _table(raw["theorem1"], "theorem1", ("F", "kappa", "nu", "Q"), ("F", "kappa", "nu", "Q"))
    theorem1 = Theorem1Config(F=_spd_matrix(t1["F"], "theorem1.F", n),
                              kappa=_positive(t1["kappa"], "theorem1.kappa"),
                              nu=_positive(t1["nu"], "theorem1.nu"),
                              Q=_spd_matrix(t1["Q"], "theorem1.Q", 2 * joints))

    keys2 = ("kappa1", "kappa2", "Gamma", "Delta0")
    t2 = _table(raw["theorem2"], "theorem2", keys2, keys2)
    delta0 = _vector(t2["Delta0"], "theorem2.Delta0", 5)
    for i, v in enumerate(delta0):
        if v < 0:
            raise ScenarioError(f"theorem2.Delta0[{i}]", f"must be >= 0 (got {v}); Δ̂ estimates "
                                                          f"non-negative bounds")
    theorem2 = Theorem2Config(kappa1=_positive(t2["kappa1"], "theorem2.kappa1"),
                              kappa2=_positive(t2["kappa2"], "theorem2.kappa2"),
                              Gamma=_spd_matrix(t2["Gamma"], "theorem2.Gamma", 5),
                              Delta0=delta0)

    keys_sim = ("t_final", "dt", "rtol", "atol", "x_max")
    s = _table(raw["simulation"], "simulation", keys_sim, keys_sim)
    sim = SimulationConfig(t_final=_positive(s["t_final"], "simulation.t_final"),
                           dt=_positive(s["dt"], "simulation.dt"),
                           rtol=_positive(s["rtol"], "simulation.rtol"),
                           atol=_positive(s["atol"], "simulation.atol"),
                           x_max=_positive(s["x_max"], "simulation.x_max", math.inf))
    check_simulation(sim)
    x0_norm = math.hypot(*initial.e, *initial.de)
    if not sim.x_max > x0_norm:
        raise ScenarioError("simulation.x_max", f"must exceed ||x(0)|| = {x0_norm:g} (got "
                                                f"{sim.x_max:g}), or every run is divergent "
                                                f"at t = 0")

    _run_memory(sim, flnn.neurons, joints)
    _trajectory_values(trajectory, sim.t_final)

    verify = _verify(raw["verify"], "verify", initial)
    actuators = _actuators(raw.get("actuators", {}), "actuators", joints)
    deployment = _deployment(raw.get("deployment", {}), "deployment", sim.t_final)
    if "sil" in raw and not source.kind == "paper":
        raise ScenarioError("sil", "serves the paper's arm only (its MuJoCo plant is the "
                                   "two-link arm); remove [sil] for this robot")
    sil = _sil(raw.get("sil", {}), "sil", sim.t_final, deployment.rate_hz)

    check_lyapunov(gains, theorem1.Q)   # last: it solves P (and imports SciPy)

    return Scenario(name=name, description=raw["description"], robot_true=true,
                    robot_nominal=nominal, uncertainty=box, gains=gains, trajectory=trajectory,
                    initial=initial, flnn=flnn, theorem1=theorem1, theorem2=theorem2,
                    simulation=sim, verify=verify, actuators=actuators,
                    deployment=deployment, sil=sil, robot=source)


PACKAGED = ("paper", "planar3", "spatial3")
"""The scenarios shipped with the package, by name (``--scenario NAME``)."""


def packaged_scenario_path(name: str) -> Path:
    """The file of a packaged scenario.

    Parameters
    ----------
    name : str
        One of :data:`PACKAGED`.

    Returns
    -------
    pathlib.Path
        Inside the installed package.

    Raises
    ------
    ScenarioError
        When ``name`` is not a packaged scenario.

    Notes
    -----
    ``paper`` is the default scenario (:func:`default_scenario_path`).
    """
    if name not in PACKAGED:
        raise ScenarioError("--scenario", f"must be a scenario file or one of "
                                          f"{', '.join(PACKAGED)} (got {_short(name)})")
    return Path(str(resources.files("flnn_sym") / "data" / f"{name}.toml"))


def default_scenario_path() -> Path:
    """Return the path of the packaged default scenario ``paper.toml``.

    Returns
    -------
    pathlib.Path
        Inside the installed package.

    Notes
    -----
    The paper's Section 4 scenario (docs/paper.md).
    """
    return Path(str(resources.files("flnn_sym") / "data" / "paper.toml"))


_TOML_TOKENS = re.compile("|".join((
    r'"""(?:[^\\]|\\.)*?"""',          # multi-line basic string
    r"'''.*?'''",                     # multi-line literal string
    r'"(?:[^"\\\n]|\\.)*"',           # basic string
    r"'[^'\n]*'",                     # literal string
    r"#[^\n]*",                        # comment
    r"[\[\]{}]",                       # a bracket
)), re.DOTALL)
"""Strings (basic, literal, multi-line), comments and brackets of a TOML text."""


def _toml_nesting(text: str) -> int:
    """Deepest nesting of arrays and inline tables in TOML text (brackets inside strings and
    comments skipped), without parsing it."""
    depth = deepest = 0
    for match in _TOML_TOKENS.finditer(text):
        token = match.group()
        if token in ("[", "{"):
            depth += 1
            deepest = max(deepest, depth)
        elif token in ("]", "}"):
            depth = max(depth - 1, 0)
    return deepest


def _nesting_path(document: object) -> tuple[int, str]:
    """Depth of a parsed document and the path to its deepest node (iteratively: a document
    of dotted keys 5,000 deep is parsed without recursion, and must be measured so too)."""
    deepest, where = 0, ""
    stack = [(document, 0, "")]
    while stack:
        node, depth, path = stack.pop()
        if isinstance(node, dict):
            items = node.items()
        elif isinstance(node, list):
            items = enumerate(node)
        else:
            continue
        depth += 1
        if depth > deepest:
            deepest, where = depth, path
        if deepest > MAX_NESTING:
            break
        for key, value in items:
            step = f"[{key}]" if isinstance(key, int) else (f".{key}" if path else str(key))
            stack.append((value, depth, path + step))
    return deepest, where


def _parse_toml(text: str, field: str, where: str) -> dict:
    """tomllib.loads, with nesting bounded first; errors as ScenarioError(field)."""
    depth = _toml_nesting(text)
    if depth > MAX_NESTING:
        raise ScenarioError(field, f"must nest arrays and inline tables at most {MAX_NESTING} "
                                   f"deep ({where}nested {depth} deep)")
    try:
        return tomllib.loads(text)
    except (ValueError, RecursionError) as exc:   # TOMLDecodeError, and int() over 4300 digits
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError(field, f"must be valid TOML ({where}{detail})") from None


def scenario_from_toml(text: str) -> Scenario:
    """Parse and validate a scenario from TOML text (a stored or embedded scenario).

    Parameters
    ----------
    text : str
        A scenario document, e.g. :func:`scenario_to_toml`'s output.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        For a field that breaks a rule; field ``toml`` when ``text`` is not TOML or nests
        arrays and tables deeper than :data:`MAX_NESTING`.

    Notes
    -----
    :func:`load_scenario` is the entry point for files (it names the file in its errors);
    this one serves callers that carry the TOML inside their own documents.
    """
    if not isinstance(text, str):
        raise ScenarioError("toml", f"must be a string (got {type(text).__name__})")
    return parse_scenario(_parse_toml(text, "toml", ""))


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path or None
        A TOML file; None loads the packaged default ``paper`` scenario.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        For a missing or unreadable file, one over :data:`MAX_FILE_BYTES`, invalid TOML,
        TOML nested deeper than :data:`MAX_NESTING`, or a field that breaks a rule.

    Notes
    -----
    TOML is read with the standard library's :mod:`tomllib`, after the nesting of its
    arrays and inline tables is measured (tomllib recurses once per level).
    """
    if path is not None and (not str(path) or "\0" in str(path)):
        raise ScenarioError("--scenario", "must name a file (got an empty name or a NUL byte)")
    file = default_scenario_path() if path is None else Path(path)
    if path is not None and str(path) in PACKAGED and not file.exists():
        file = packaged_scenario_path(str(path))
    try:
        with file.open("rb") as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("--scenario", f"must name a readable UTF-8 file ({file}: "
                                          f"{type(exc).__name__})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError("--scenario", f"must be at most {MAX_FILE_BYTES} bytes ({file})")
    return parse_scenario(_parse_toml(text, "--scenario", f"{file}: "), base=file.parent)


