"""The exit code of ``flnn-sym report``: a complete report with an inconclusive verification
exits 0 (the verdict is written and printed), 3 under ``--strict``, 1 when something failed."""

import pytest

from flnn_sym import cli
from flnn_sym import report as report_module


def _stub(monkeypatch, verdict: str, code: int) -> None:
    monkeypatch.setattr(report_module, "_codegen_stage",
                        lambda scenario, work, timing: ([], {"test_vectors_max_rel_error": 0.0},
                                                        {}))
    monkeypatch.setattr(report_module, "_verify_stage",
                        lambda scenario, work, build: ([], {"verdict": verdict,
                                                            "exit_code": code, "data": {}}))


@pytest.fixture(scope="module")
def monkeymodule():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


@pytest.mark.parametrize("verdict, code, strict, expected", [
    ("inconclusive", 3, False, 0),
    ("inconclusive", 3, True, 3),
    ("proved", 0, False, 0),
    ("proved", 0, True, 0),
    ("violated", 1, False, 1),
    ("violated", 1, True, 1),
])
def test_exit_code(monkeypatch, tmp_path, capsys, verdict, code, strict, expected):
    _stub(monkeypatch, verdict, code)
    argv = ["report", "--out", str(tmp_path / "r")] + (["--strict"] if strict else [])
    assert cli.main(argv) == expected
    out = capsys.readouterr().out
    assert f"verification: {verdict}" in out.splitlines()[-1]
    assert (tmp_path / "r" / "report.md").is_file()
