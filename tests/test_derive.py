"""Tests of flnn_sym/derive.py: the committed derivations/ is current, output is deterministic,
and ``flnn-sym derive`` exits 1 when a check fails."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flnn_sym import cli
from flnn_sym import derive as derive_module
from flnn_sym.checks import Check, StageResult
from flnn_sym.derive import derive, write_derivation

DERIVATIONS = Path(__file__).resolve().parent.parent / "derivations"
STALE = "derivations/ is stale: run `flnn-sym derive` and commit the result"


@pytest.fixture(scope="module")
def paper_derivation(paper_scenario):
    return derive(paper_scenario)


def _generated_files(derivation) -> dict[str, bytes]:
    files = {name: text.encode("utf-8") for name, text in derivation.documents.items()}
    files["checks.json"] = derivation.checks_json().encode("utf-8")
    return files


@pytest.mark.slow
def test_committed_derivations_are_current(paper_derivation):
    generated = _generated_files(paper_derivation)
    for name, data in generated.items():
        path = DERIVATIONS / name
        assert path.is_file(), f"{path} is missing; {STALE}"
        assert path.read_bytes() == data, f"{path} differs; {STALE}"
    leftovers = sorted(p.name for p in DERIVATIONS.iterdir()
                       if p.suffix in (".md", ".json") and p.name not in generated)
    assert not leftovers, f"files no stage writes: {leftovers}; remove them ({STALE})"


@pytest.mark.slow
def test_every_check_passes_on_the_paper_scenario(paper_derivation):
    failed = [f"{c.id}: {c.detail}" for c in paper_derivation.checks if not c.passed]
    assert not failed, "\n".join(failed)
    ids = [c.id for c in paper_derivation.checks]
    assert len(ids) == len(set(ids))
    assert {"dynamics.printed_G", "inertia.c0_enclosure"} <= set(ids)


@pytest.mark.slow
def test_checks_json_lists_every_check(paper_derivation):
    document = json.loads(paper_derivation.checks_json())
    assert [c["id"] for c in document["checks"]] == [c.id for c in paper_derivation.checks]
    for entry in document["checks"]:
        assert list(entry) == ["id", "equation", "kind", "method", "passed", "detail"]


@pytest.mark.slow
def test_output_is_deterministic(paper_scenario, paper_derivation, tmp_path):
    """Same bytes from a second run in this process and from a fresh interpreter with another
    hash seed (set and dict order of SymPy objects depends on it)."""
    assert _generated_files(derive(paper_scenario)) == _generated_files(paper_derivation)
    env = dict(os.environ, PYTHONHASHSEED="12345")
    result = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "derive", "--out",
                             str(tmp_path)], capture_output=True, text=True, env=env,
                            timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    for name, data in _generated_files(paper_derivation).items():
        assert (tmp_path / name).read_bytes() == data, f"{name} differs between runs"


def test_write_derivation_writes_every_file(tmp_path):
    derivation = derive_module.Derivation(documents={"a.md": "# a\n", "b.md": "# b\n"},
                                          checks=())
    written = write_derivation(derivation, out_dir=tmp_path / "new")
    assert [p.name for p in written] == ["a.md", "b.md", "checks.json"]
    assert (tmp_path / "new" / "b.md").read_text(encoding="utf-8") == "# b\n"
    assert json.loads((tmp_path / "new" / "checks.json").read_text()) == {"checks": []}


# --------------------------------------------------------------------------- exit codes
def _fake_stages(monkeypatch, failing: str | None):
    """Replace every stage with a fast one that reports one check; ``failing`` fails."""
    for name in list(derive_module.STAGES):
        def fake(scenario, name=name):
            check = Check(f"{name}.fake", "(0)", "identity", "symbolic", name != failing,
                          "a stand-in check")
            return StageResult(name=name, markdown=f"# {name}\n", checks=(check,))
        monkeypatch.setitem(derive_module.STAGES, name, fake)


def test_derive_exits_1_when_a_check_fails(monkeypatch, tmp_path, capsys):
    _fake_stages(monkeypatch, failing="dynamics")
    assert cli.main(["derive", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "FAILED dynamics.fake" in out and "1 failed" in out
    document = json.loads((tmp_path / "checks.json").read_text(encoding="utf-8"))
    passed = {c["id"]: c["passed"] for c in document["checks"]}
    assert passed["dynamics.fake"] is False


def test_derive_exits_0_when_every_check_passes(monkeypatch, tmp_path, capsys):
    _fake_stages(monkeypatch, failing=None)
    assert cli.main(["derive", "--out", str(tmp_path)]) == 0
    assert "0 failed" in capsys.readouterr().out


def test_duplicate_check_ids_are_an_error(monkeypatch, paper_scenario):
    _fake_stages(monkeypatch, failing=None)
    duplicate = Check("dynamics.fake", "(0)", "identity", "symbolic", True, "again")
    monkeypatch.setitem(derive_module.STAGES, "inertia",
                        lambda scenario: StageResult("inertia", "# i\n", (duplicate,)))
    with pytest.raises(RuntimeError, match="duplicate check ids"):
        derive(paper_scenario)
