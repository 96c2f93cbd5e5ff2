"""The exit code of ``flnn-sym report``: a complete report with an inconclusive verification
exits 0 (the verdict is written and printed), 3 under ``--strict``, 1 when something failed."""

import pytest

from flnn_sym import cli
from flnn_sym.report import build as report_module


def _stub(monkeypatch, verdict: str, code: int, failed: int = 0) -> None:
    """Replace the four stages by a report with the given verdict (the stages have their own
    tests); build_report's own work (exit code, atomic replacement, summary) runs for real."""
    def build(scenario, build, work, progress, measure_timing, verification):
        (build / "report.md").write_text(f"verdict {verdict}\n")
        return {"derivation": {"checks": 3, "failed": failed},
                "verification": {"verdict": verdict, "exit_code": code}}
    monkeypatch.setattr(report_module, "_build", build)


@pytest.mark.fast
@pytest.mark.parametrize("verdict, code, strict, expected", [
    ("inconclusive", 3, False, 0),
    ("inconclusive", 3, True, 3),
    ("proved", 0, False, 0),
    ("proved", 0, True, 0),
    ("violated", 1, False, 1),
    ("violated", 1, True, 1),
    ("nothing is violated, and it is proved that no certificate closes", 4, True, 0),
])
def test_exit_code(monkeypatch, tmp_path, capsys, verdict, code, strict, expected):
    _stub(monkeypatch, verdict, code)
    argv = ["report", "--out", str(tmp_path / "r")] + (["--strict"] if strict else [])
    assert cli.main(argv) == expected
    out = capsys.readouterr().out
    assert f"verification: {verdict}" in out.splitlines()[-1]
    assert (tmp_path / "r" / "report.md").read_text() == f"verdict {verdict}\n"


@pytest.mark.fast
@pytest.mark.parametrize("strict", [False, True])
def test_a_failed_derivation_check_exits_1(monkeypatch, tmp_path, capsys, strict):
    _stub(monkeypatch, "inconclusive", 3, failed=1)
    argv = ["report", "--out", str(tmp_path / "r")] + (["--strict"] if strict else [])
    assert cli.main(argv) == 1
    assert "1 failed" in capsys.readouterr().out
