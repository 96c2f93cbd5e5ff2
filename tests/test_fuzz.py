"""Property-based fuzz tests (hypothesis) of scenario loading and of every command's entry point.

Issue 10: 3,000 random one-field mutations of a scenario found finite but extreme numbers
(l1 = 1e308, dt = 1e-320, kp = 1e6, ...) that crashed with a traceback. Here hypothesis
mutates one field of the default scenario at a time (finite extremes, nan and inf, huge
integers, wrong types, missing keys, unknown keys) and checks that

(a) :func:`flnn_sym.scenario.parse_scenario` either returns a scenario whose numbers the
    cheap downstream steps can use (the Lyapunov design to its residual tolerance, the packed
    controller constants, the closed-loop right-hand side at t = 0, all finite), or raises
    :class:`ScenarioError` with a one-line message, and nothing else;
(b) every command, run in-process through :func:`flnn_sym.cli.main` with fuzzed options and
    fuzzed scenario files, answers bad input with exit code 2 and one line on stderr, never a
    traceback. The expensive commands are only given input that must be rejected before any
    heavy work, so each example returns in milliseconds.

Runs are derandomized (hypothesis derives its examples from the test itself), so the suite
is reproducible; pytest's ``filterwarnings = error`` also turns any overflow warning of
NumPy into a failure.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from certificate_helpers import complete_document, read_fields
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flnn_sym import cli
from flnn_sym.certify.recheck_file import CertificateFileError
from flnn_sym.design.controller import controller_design, controller_functions, initial_state
from flnn_sym.design.lyapunov_design import lyapunov_design
from flnn_sym.scenario import (
    LYAP_RTOL,
    MAX_RUN_BYTES,
    ScenarioError,
    default_scenario_path,
    load_scenario,
    parse_scenario,
    run_bytes,
)
from flnn_sym.trajectory import trajectory_function

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

RAW = tomllib.loads(default_scenario_path().read_text(encoding="utf-8"))
"""The default scenario as a parsed TOML document; every mutation starts from a copy."""


def _paths(node, path=()):
    """Every key and list index of the document, tables and leaves alike."""
    items = node.items() if isinstance(node, dict) else enumerate(node) \
        if isinstance(node, list) else ()
    for key, value in items:
        yield (*path, key)
        yield from _paths(value, (*path, key))


PATHS = list(_paths(RAW))
TABLE_KEYS = [p for p in PATHS if not isinstance(p[-1], int)]

EXTREMES = [1e308, -1e308, 1e300, -1e300, 1e-300, 1e-320, 5e-324, -5e-324, 1e12, 1.5e12, 1e6,
            -1e6, 1e-6, 1e-12, 1e-20, 0.0, -0.0, 0, 1, -1, 2**63 - 1, -(2**63), 10**30, 10**400,
            math.nan, math.inf, -math.inf]
"""Finite extremes (overflow, underflow, subnormals, ill-conditioned gains), nan, inf and
integers beyond double precision."""

EXPRESSIONS = ["sqrt(t)", "t^1.5", "log(t + 1e-300)", "1/(t - 1)", "exp(40*t)", "sqrt(1 - t)",
               "tan(t)", "asin(t)", "0", "cos(t)"]
"""Expressions of t finite at t = 0 whose value or derivatives are not, later or at once."""

numbers = st.one_of(st.sampled_from(EXTREMES), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-(2**70), max_value=2**70))
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=12), st.sampled_from(EXPRESSIONS))
values = st.one_of(
    numbers, scalars,
    st.lists(numbers, max_size=10),
    st.lists(st.lists(numbers, min_size=2, max_size=2), max_size=3),
    st.lists(st.lists(numbers, max_size=10), max_size=10),
    st.lists(scalars, max_size=4),
    st.dictionaries(st.text(max_size=6), scalars, max_size=3),
)


def _lookup(document, path):
    node = document
    for key in path:
        node = node[key]
    return node


@st.composite
def mutations(draw):
    """One mutation of the default document: set one field, delete one key or add one key."""
    kind = draw(st.sampled_from(["set", "set", "set", "scale", "delete", "add"]))
    if kind == "delete":
        return ("delete", draw(st.sampled_from(TABLE_KEYS)), None)
    if kind == "add":
        tables = [()] + [p for p in TABLE_KEYS if isinstance(_lookup(RAW, p), dict)]
        return ("add", (*draw(st.sampled_from(tables)), draw(st.text(max_size=8))),
                draw(scalars))
    if kind == "scale":  # a leaf number times an extreme factor, keeping its sign pattern
        leaves = [p for p in PATHS if isinstance(_lookup(RAW, p), (int, float))]
        return ("scale", draw(st.sampled_from(leaves)),
                draw(st.sampled_from([1e300, 1e12, 1e6, 1e-6, 1e-12, 1e-300, -1.0])))
    return ("set", draw(st.sampled_from(PATHS)), draw(values))


def _mutated(mutation) -> dict:
    kind, path, value = mutation
    document = copy.deepcopy(RAW)
    parent = _lookup(document, path[:-1])
    if kind == "delete":
        del parent[path[-1]]
    elif kind == "scale":
        parent[path[-1]] = parent[path[-1]] * value
    else:
        parent[path[-1]] = value
    return document


def _assert_one_line(message: str) -> None:
    assert message and "\n" not in message and "Traceback" not in message, message


def _assert_usable(scenario) -> None:
    """The cheap downstream steps run on the scenario's numbers and give finite values."""
    design = lyapunov_design(scenario)
    assert design.residual <= LYAP_RTOL
    assert np.all(np.isfinite(design.P)) and design.lam_min_P > 0
    assert np.all(np.isfinite(scenario.robot_true.alpha()))
    assert np.all(np.isfinite(scenario.robot_nominal.alpha()))
    constants = controller_design(scenario, c0=1.0, m=1.0)
    k = constants.constants()
    assert np.all(np.isfinite(k))
    fns = controller_functions("thm2", scenario.flnn, scenario.trajectory)
    s0 = initial_state(scenario, "thm2")
    ds = np.asarray(fns.rhs(0.0, s0, scenario.robot_true.vector(), np.ones(2), k)).ravel()
    assert np.all(np.isfinite(s0)) and np.all(np.isfinite(ds))
    sim = scenario.simulation
    assert 1 <= round(sim.t_final / sim.dt) <= 10_000_000
    assert run_bytes(scenario.flnn.neurons, round(sim.t_final / sim.dt) + 1) <= MAX_RUN_BYTES
    times = np.linspace(0.0, sim.t_final, 257)
    for values in trajectory_function(scenario.trajectory).map(times.size)(times[None, :]):
        assert np.all(np.isfinite(np.array(values)))


# --------------------------------------------------------------------------- (a) loading
@settings(max_examples=250, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutation=mutations())
def test_a_mutated_scenario_is_usable_or_rejected_in_one_line(mutation):
    try:
        scenario = parse_scenario(_mutated(mutation))
    except ScenarioError as exc:
        _assert_one_line(str(exc))
        assert exc.field and str(exc).startswith(f"scenario field '{exc.field}'")
        return
    _assert_usable(scenario)


# --------------------------------------------------------------------------- TOML files
def _toml(value) -> str:
    """``value`` as a TOML literal: inline tables, arrays, JSON-style strings."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {_toml(v)}"
                               for k, v in value.items()) + "}"
    raise TypeError(type(value).__name__)


def _write(document: dict, path) -> None:
    path.write_text("".join(f"{json.dumps(k, ensure_ascii=False)} = {_toml(v)}\n"
                            for k, v in document.items()), encoding="utf-8")


def _rejected(document: dict) -> bool:
    try:
        parse_scenario(document)
    except ScenarioError:
        return True
    return False


@pytest.mark.fast
def test_the_toml_writer_round_trips_the_default(tmp_path):
    path = tmp_path / "default.toml"
    _write(RAW, path)
    assert load_scenario(path) == load_scenario()


# --------------------------------------------------------------------------- (b) commands
COMMANDS = {
    "derive": ["derive", "--out=OUT"],
    "simulate": ["simulate", "--out=OUT"],
    "bench": ["bench"],
    "codegen": ["codegen", "--out=OUT"],
    "verify": ["verify", "--out=OUT"],
    "report": ["report", "--out=OUT", "--quiet"],
    "sil": ["sil", "--out=OUT"],
    "scenario show": ["scenario", "show"],
}
"""Each command with the options it needs; OUT is replaced by a directory under tmp_path."""


def _run(argv, capsys) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _assert_bad_input(code: int, err: str) -> None:
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("flnn-sym: error: "), err
    assert "Traceback" not in err


@pytest.fixture
def workdir(tmp_path_factory, monkeypatch):
    """A fresh working directory (fuzzed relative paths land here)."""
    path = tmp_path_factory.mktemp("fuzz")
    monkeypatch.chdir(path)
    return path


def _argv(command: str, out) -> list[str]:
    return [a.replace("OUT", str(out)) for a in COMMANDS[command]]


@pytest.mark.fast
@settings(max_examples=120, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(command=st.sampled_from(sorted(COMMANDS)), mutation=mutations())
def test_every_command_rejects_a_fuzzed_scenario_file_in_one_line(command, mutation, workdir,
                                                                 capsys):
    document = _mutated(mutation)
    path = workdir / "fuzzed.toml"
    _write(document, path)
    if not _rejected(document):
        # an accepted scenario runs only where that is cheap: `scenario show` round-trips it
        code, out, err = _run(["scenario", "show", f"--scenario={path}"], capsys)
        assert code == 0, err
        assert tomllib.loads(out) and err == ""
        return
    code, _, err = _run([*_argv(command, workdir / "out"), f"--scenario={path}"], capsys)
    _assert_bad_input(code, err)
    assert not (workdir / "out").exists()


BAD_SCENARIO = {**RAW, "gains": {"kp": -4.0, "kv": 16.0}}
"""A scenario every command must reject (k_p < 0) after it has checked its options."""

option_values = st.one_of(
    st.integers(min_value=-(2**80), max_value=2**80).map(str),
    st.sampled_from(["", "\0", "-1", "0", "1e3", "nan", "--help=x", "/", ".", "..", "a" * 300,
                     "ct", "thm1", "thm2", "all", "both", "flnn", "int", "weight_sign"]),
    st.text(max_size=12),
)
OPTIONS = {
    "derive": ["--out"],
    "simulate": ["--out", "--controller"],
    "bench": ["--only"],
    "codegen": ["--out", "--controller", "--prefix"],
    "verify": ["--out", "--controller", "--monte-carlo", "--seed", "--workers", "--fault"],
    "report": ["--out"],
    "sil": ["--out", "--controller", "--rate-hz", "--sweep", "--grid", "--workers", "--real",
            "--tau-max"],
    "scenario show": [],
}


@pytest.mark.fast
@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(command=st.sampled_from(sorted(OPTIONS)), data=st.data())
def test_every_command_rejects_fuzzed_options_in_one_line(command, data, workdir, capsys):
    """Fuzzed option values, with a scenario that is rejected if the options pass."""
    path = workdir / "bad.toml"
    if not path.exists():
        _write(BAD_SCENARIO, path)
    argv = [a for a in _argv(command, workdir / "out") if not a.startswith("--out")]
    chosen = data.draw(st.lists(st.sampled_from(OPTIONS[command]), unique=True, max_size=3)) \
        if OPTIONS[command] else []
    for option in chosen:
        argv.append(f"{option}={data.draw(option_values)}")
    if "--out" in OPTIONS[command] and "--out" not in chosen and command != "report":
        argv.append(f"--out={workdir / 'out'}")
    code, _, err = _run([*argv, f"--scenario={path}"], capsys)
    _assert_bad_input(code, err)


@pytest.mark.fast
@pytest.mark.parametrize("argv", [
    ["verify", "--monte-carlo=-1"], ["verify", f"--monte-carlo={10**7}"],
    ["verify", f"--seed={2**64}"], ["verify", f"--workers={10**9}"],
    ["verify", "--workers=0"], ["verify", f"--seed={10**400}"],
    ["derive", "--out=\0"], ["simulate", "--out="],
])
def test_out_of_range_options_name_the_option(argv, workdir, capsys):
    if argv[0] in ("verify", "simulate") and not any(a.startswith("--out") for a in argv):
        argv = [*argv, f"--out={workdir / 'out'}"]
    code, _, err = _run([*argv, "--scenario=missing.toml"], capsys)
    _assert_bad_input(code, err)
    option = argv[1].split("=")[0]
    assert f"'{option}'" in err or "flnn-sym verify: argument" in err, err


def _with(path: tuple, value) -> dict:
    document = copy.deepcopy(RAW)
    _lookup(document, path[:-1])[path[-1]] = value
    return document


CRASHED_DOWNSTREAM = {
    "Q = 1e-300": _with(("theorem1", "Q"), 1e-300),
    "Q = 1e-320": _with(("theorem1", "Q"), 1e-320),
    "Q = diag(1e12, 1e-12, 1e12, 1e-12)": _with(("theorem1", "Q"), [1e12, 1e-12, 1e12, 1e-12]),
    "q_d = sqrt(t)": _with(("trajectory", "q_d"), ["sqrt(t)", "0"]),
    "t_final = 10, dt = 1e-6": {**RAW, "simulation": {**RAW["simulation"], "t_final": 10.0,
                                                      "dt": 1e-6}},
}
"""Scenarios the rules accepted that then crashed in simulate, codegen or verify (the
Lyapunov solve, the derivative of q_d at 0, 3.8 GiB of samples)."""


@pytest.mark.fast
@pytest.mark.parametrize("command", ["simulate", "codegen", "verify", "report"])
@pytest.mark.parametrize("label", sorted(CRASHED_DOWNSTREAM))
def test_every_command_rejects_what_crashed_downstream(command, label, workdir, capsys):
    path = workdir / "crashed.toml"
    _write(CRASHED_DOWNSTREAM[label], path)
    code, _, err = _run([*_argv(command, workdir / "out"), f"--scenario={path}"], capsys)
    _assert_bad_input(code, err)
    assert not (workdir / "out").exists()


@pytest.mark.fast
@pytest.mark.parametrize("text", ["x = " + "[" * 5000 + "]" * 5000,
                                  "x = " + "{a = " * 3000 + "1" + "}" * 3000])
def test_every_command_rejects_deeply_nested_toml(text, workdir, capsys):
    path = workdir / "deep.toml"
    path.write_text(text + "\n", encoding="utf-8")
    for command in sorted(COMMANDS):
        code, _, err = _run([*_argv(command, workdir / "out"), f"--scenario={path}"], capsys)
        _assert_bad_input(code, err)
        assert "--scenario" in err and "32 deep" in err


# --------------------------------------------------------------------------- certificate files
CERTIFICATE = complete_document(load_scenario())
"""A complete, well-typed certificate file; every mutation starts from a copy."""

CERT_PATHS = [p for p in _paths(CERTIFICATE) if p[0] != "scenario_toml"] + [("scenario_toml",)]


@st.composite
def certificate_mutations(draw):
    """One mutation of the file: set one field (tables, lists, leaves alike) or delete one."""
    path = draw(st.sampled_from(CERT_PATHS))
    if draw(st.booleans()) and not isinstance(path[-1], int):
        return ("delete", path, None)
    return ("set", path, draw(st.one_of(values, st.none(), st.integers(
        min_value=10**300, max_value=10**420))))


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutation=certificate_mutations())
def test_a_mutated_certificate_file_is_read_or_malformed_in_one_line(mutation):
    """Reading either accepts the file or raises CertificateFileError, one line naming a
    field; nothing else (a TypeError, an OverflowError) escapes to the command line."""
    kind, path, value = mutation
    document = copy.deepcopy(CERTIFICATE)
    parent = _lookup(document, path[:-1])
    if kind == "delete":
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    try:
        read_fields(document)
    except CertificateFileError as exc:
        _assert_one_line(str(exc))
        return
