"""Tests of flnn_sym/cli.py: help texts, scenario show, and bad input (exit 2, one line).

The command line runs in-process through :func:`flnn_sym.cli.main`; one smoke test per command
runs it in a fresh interpreter, as a user's shell does."""

from __future__ import annotations

import argparse
import subprocess
import sys
from importlib.metadata import entry_points

import pytest

from flnn_sym.cli import build_parser, main
from flnn_sym.scenario import load_scenario


def flnn_sym(*args: str) -> subprocess.CompletedProcess:
    """Run the command line in a fresh interpreter."""
    return subprocess.run([sys.executable, "-m", "flnn_sym.cli", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.fixture
def cli(capsys):
    """Run the command line in-process; returns a CompletedProcess like :func:`flnn_sym`."""
    def run(*args: str) -> subprocess.CompletedProcess:
        code = main(list(args))
        out = capsys.readouterr()
        return subprocess.CompletedProcess(list(args), code, out.out, out.err)
    return run


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(command path, parser) for the top level and every sub-command, recursively."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, (*path, name))


def _options(parser: argparse.ArgumentParser) -> list[str]:
    """Every option string and sub-command name the help must show."""
    shown = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            shown += list(action.choices)
        else:
            shown += list(action.option_strings)
    return shown


COMMANDS = [path for path, _ in _commands(build_parser())]


@pytest.mark.fast
def test_the_required_commands_exist():
    assert {(), ("derive",), ("scenario",), ("scenario", "show")} <= set(COMMANDS)


@pytest.mark.fast
@pytest.mark.parametrize("path", COMMANDS, ids=[" ".join(p) or "flnn-sym" for p in COMMANDS])
def test_help(path, cli):
    parser = dict(_commands(build_parser()))[path]
    result = cli(*path, "--help")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert result.stdout.startswith("usage: flnn-sym")
    options = _options(parser)
    assert "--help" in options
    for option in options:
        assert option in result.stdout, f"{option} missing from the help of {path}"


@pytest.mark.fast
def test_derive_help_lists_its_options(cli):
    """The brief's list, independent of the parser introspection above."""
    result = cli("derive", "--help")
    for option in ("--scenario", "--out", "--help"):
        assert option in result.stdout


@pytest.mark.fast
def test_console_script_is_declared():
    scripts = {ep.name: ep.value for ep in entry_points(group="console_scripts")}
    assert scripts.get("flnn-sym") == "flnn_sym.cli:run"


@pytest.mark.fast
def test_scenario_show_reloads_to_the_same_scenario(tmp_path, cli):
    result = cli("scenario", "show")
    assert result.returncode == 0, result.stderr
    path = tmp_path / "shown.toml"
    path.write_text(result.stdout, encoding="utf-8")
    assert load_scenario(path) == load_scenario()


@pytest.mark.fast
def test_scenario_show_of_a_file_reloads_to_it(tmp_path, cli):
    """Shown, saved, and shown again: the same text (a fixed point)."""
    first = cli("scenario", "show").stdout
    path = tmp_path / "copy.toml"
    path.write_text(first, encoding="utf-8")
    assert cli("scenario", "show", "--scenario", str(path)).stdout == first


def assert_one_line_error(result: subprocess.CompletedProcess, *fragments: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("flnn-sym: error:")
    assert "Traceback" not in result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.mark.fast
def test_derive_out_is_a_regular_file(tmp_path, cli):
    target = tmp_path / "a-file"
    target.write_text("keep me", encoding="utf-8")
    assert_one_line_error(cli("derive", "--out", str(target)), "--out", "is a file")
    assert target.read_text(encoding="utf-8") == "keep me"


@pytest.mark.fast
def test_derive_out_below_a_regular_file(tmp_path, cli):
    """--out FILE/sub cannot be created either; found before any work is done."""
    target = tmp_path / "a-file"
    target.write_text("keep me", encoding="utf-8")
    assert_one_line_error(cli("derive", "--out", str(target / "sub" / "dir")), "--out",
                          "is a file")


@pytest.mark.fast
def test_unknown_command(cli):
    assert_one_line_error(cli("derivee"), "invalid choice")


@pytest.mark.fast
def test_unknown_option(cli):
    assert_one_line_error(cli("derive", "--outt", "x"), "unrecognized arguments")


@pytest.mark.fast
def test_unknown_scenario_action(cli):
    assert_one_line_error(cli("scenario", "shw"), "invalid choice")


@pytest.mark.fast
def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flnn-sym: error:") and "a command is required" in err
    assert len(err.strip().splitlines()) == 1
    assert main(["scenario"]) == 2
    assert "flnn-sym scenario: a command is required" in capsys.readouterr().err


@pytest.mark.fast
def test_main_in_process_reports_a_bad_scenario(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("name = 'x'\n", encoding="utf-8")
    assert main(["scenario", "show", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flnn-sym: error: scenario field 'description' is required")
    assert len(err.splitlines()) == 1


SMOKE = {
    "flnn-sym": (["--help"], 0, "usage: flnn-sym"),
    "scenario show": (["scenario", "show"], 0, "name = "),
    "scenario list": (["scenario", "list"], 0, "planar3 "),
    "enclose": (["enclose", "--order", "x", "--out", "{tmp}/enc"], 2, "--order"),
    "derive": (["derive", "--out", "{tmp}/derive"], 0, "derive: "),
    "simulate": (["simulate", "--controller", "ct", "--out", "{tmp}/sim"], 0, "simulate: wrote"),
    "bench": (["bench", "--only", "no-such-bench"], 2, "--only"),
    "codegen": (["codegen", "--prefix", "int", "--out", "{tmp}/c"], 2, "prefix"),
    "verify": (["verify", "--monte-carlo", "-1", "--out", "{tmp}/v"], 2, "--monte-carlo"),
    "report": (["report", "--scenario", "{tmp}/missing.toml"], 2, "missing.toml"),
    "check-certificate": (["check-certificate", "{tmp}/missing.json"], 2, "missing.json"),
    "tune": (["tune", "--budget", "0", "--out", "{tmp}/t"], 2, "--budget"),
    "sil": (["sil", "--rate-hz", "0", "--out", "{tmp}/s"], 2, "--rate-hz"),
}
"""One run per command in a fresh interpreter, as a shell runs it: a real run where it is
cheap, otherwise a bad input that must be refused before any work (exit 2, one line)."""


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_smoke_in_a_fresh_interpreter(name, tmp_path):
    argv, code, fragment = SMOKE[name]
    result = flnn_sym(*[a.format(tmp=tmp_path) for a in argv])
    assert result.returncode == code, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    if code == 0:
        assert fragment in result.stdout
    else:
        assert_one_line_error(result, fragment)


@pytest.mark.fast
def test_every_command_has_a_smoke_test():
    names = {" ".join(path) for path in COMMANDS if path} | {"flnn-sym"}
    leaves = {n for n in names if not any(m.startswith(n + " ") for m in names)}
    assert leaves <= set(SMOKE), leaves - set(SMOKE)


@pytest.mark.fast
def test_version_is_the_package_version(cli):
    """``--version`` prints the version pyproject.toml declares (the one pip installs)."""
    from pathlib import Path

    try:
        import tomllib
    except ModuleNotFoundError:     # Python 3.10
        import tomli as tomllib

    declared = tomllib.loads((Path(__file__).resolve().parent.parent / "pyproject.toml")
                             .read_text(encoding="utf-8"))["project"]["version"]
    result = cli("--version")
    assert result.returncode == 0 and result.stderr == ""
    assert result.stdout.strip() == f"flnn-sym {declared}"


@pytest.mark.fast
@pytest.mark.parametrize("path", COMMANDS, ids=[" ".join(p) or "flnn-sym" for p in COMMANDS])
def test_help_is_plain_text(path, cli):
    """The help texts come from docstrings written for Sphinx; none of their markup shows."""
    text = cli(*path, "--help").stdout
    for mark in ("`", ":func:", ":mod:", ":class:", ":data:"):
        assert mark not in text, f"{mark!r} in the help of {' '.join(path) or 'flnn-sym'}"


@pytest.mark.fast
def test_plain_text_removes_the_markup_and_keeps_the_names():
    from flnn_sym.cli import plain_text

    assert plain_text("``derive`` writes :func:`flnn_sym.derivation.derive.derive`'s output") == \
        "derive writes flnn_sym.derivation.derive.derive's output"
    assert plain_text(":mod:`~flnn_sym.simulation.csim`, :data:`LIMIT`, `x`") == \
        "flnn_sym.simulation.csim, LIMIT, x"
    assert plain_text("a ``b\nc`` d") == "a b\nc d"
    assert plain_text("no markup: 2 * 3") == "no markup: 2 * 3"


@pytest.mark.fast
def test_top_level_help_lists_every_command_and_the_exit_codes(cli):
    text = cli("--help").stdout
    description = text.split("positional arguments:")[0]
    for path in COMMANDS:
        if len(path) == 1 and path[0] != "scenario":
            assert path[0] in description, f"the description does not name {path[0]}"
    for code in range(5):
        assert f"\n  {code}  " in text.split("exit codes:")[1], code


# --------------------------------------------------------------------------- --scheduler
@pytest.fixture
def no_work(monkeypatch):
    """verify's work replaced by a failure: a refused option must stop before any of it."""
    import flnn_sym.cli as cli_module
    import flnn_sym.verify as verify_module

    def never(*args, **kwargs):
        raise AssertionError("work started before --scheduler was checked")
    monkeypatch.setattr(cli_module, "load_scenario", never)
    monkeypatch.setattr(verify_module, "verify", never)


@pytest.mark.fast
@pytest.mark.parametrize("address, rule", [
    ("notanaddress", "must be host:port or protocol://host:port"),
    ("inproc://x", "must be reachable from another process"),
    ("", "leave --scheduler out to run locally"),
    ("tcp://127.0.0.1:{closed}", "must name a running Dask scheduler"),
])
def test_a_bad_scheduler_is_refused_before_any_work(address, rule, cli, tmp_path, no_work):
    import socket

    with socket.create_server(("127.0.0.1", 0)) as server:   # a port just closed, no fixed one
        address = address.format(closed=server.getsockname()[1])
    result = cli("verify", "--monte-carlo", "4", "--scheduler", address, "--out",
                 str(tmp_path / "v"))
    assert_one_line_error(result, "'--scheduler'", rule)
    assert not (tmp_path / "v").exists()


@pytest.mark.fast
def test_a_scheduler_that_stops_answering_is_still_an_option_error(cli, tmp_path,
                                                                   monkeypatch):
    """The check passes, then the cluster goes away before the runs: exit 2, one line."""
    import flnn_sym.verify as verify_module
    import flnn_sym.verify.montecarlo as montecarlo

    monkeypatch.setattr(montecarlo, "check_scheduler", lambda address, **kw: address)

    def gone(**kwargs):
        raise OSError("Timed out trying to connect to tcp://10.0.0.5:8786 after 15 s")
    monkeypatch.setattr(verify_module, "verify", gone)
    result = cli("verify", "--monte-carlo", "4", "--scheduler", "tcp://10.0.0.5:8786",
                 "--out", str(tmp_path / "v"))
    assert_one_line_error(result, "'--scheduler'", "reachable Dask scheduler")
