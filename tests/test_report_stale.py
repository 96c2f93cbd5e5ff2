"""Temporary report directories left by killed runs (flnn_sym.report.stale.remove_stale_builds):
the next report removes those whose owner process is gone, or that nothing has changed for
STALE_SECONDS, and never one that a live run on this host is writing."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import pytest

from flnn_sym import cli
from flnn_sym.report import build as report_module
from flnn_sym.report import stale
from flnn_sym.report.stale import STALE_SECONDS, remove_stale_builds


def _dead_pid() -> int:
    """The number of a process that has exited."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


@pytest.fixture
def live_pid():
    """The number of a running process (not this one)."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    yield child.pid
    child.kill()
    child.wait()


def _make(parent, name: str, age: float = 0.0):
    path = parent / name
    (path / "figures").mkdir(parents=True)
    (path / "figures" / "x.png").write_bytes(b"png")
    (path / "report.md").write_text("partial\n")
    if age:
        stamp = time.time() - age
        for p in (path / "figures" / "x.png", path / "figures", path / "report.md", path):
            os.utime(p, (stamp, stamp), follow_symlinks=False)
    return path


@pytest.mark.fast
def test_only_stale_directories_of_the_report_are_removed(tmp_path, live_pid):
    host = stale._host()
    old = STALE_SECONDS + 3600
    dead = _dead_pid()
    cases = {   # name -> (age, removed?)
        f".paper.build.{host}-{dead}.abcd1234": (0.0, True),       # owner gone
        f"flnn_sym_report_{host}-{dead}.abcd1234": (0.0, True),    # its scratch space
        f".paper.build.{host}-{os.getpid()}.abcd1234": (old, False),   # this process's own
        f".paper.build.{host}-{live_pid}.abcd1234": (0.0, False),  # a live run writing
        f".paper.build.{host}-{live_pid}.efgh5678": (old, True),   # the number reused
        f".paper.build.otherhost-{dead}.abcd1234": (0.0, False),   # cannot be checked: young
        f".paper.build.otherhost-{dead}.efgh5678": (old, True),    # ... and old
        ".paper.build.abcd1234": (0.0, False),                     # an older name: young
        ".paper.build.efgh5678": (old, True),                      # ... and old
        ".paper.old.abcd1234": (old, False),                       # not a build directory
        "paper": (old, False),                                     # a report
        ".paper.build.notrandom-suffix": (old, False),
    }
    for name, (age, _) in cases.items():
        _make(tmp_path, name, age)
    target = _make(tmp_path, "elsewhere", old)
    (tmp_path / f".x.build.{host}-{dead}.link0000").symlink_to(target)
    removed = remove_stale_builds(tmp_path)
    assert sorted(p.name for p in removed) == sorted(n for n, (_, r) in cases.items() if r)
    for name, (_, gone) in cases.items():
        assert (tmp_path / name).exists() != gone, name
    assert (tmp_path / f".x.build.{host}-{dead}.link0000").is_symlink()
    assert (target / "report.md").read_text() == "partial\n"


@pytest.mark.fast
def test_a_recent_file_deep_inside_keeps_an_old_directory(tmp_path):
    path = _make(tmp_path, ".paper.build.abcd1234", STALE_SECONDS + 3600)
    (path / "figures" / "new.png").write_bytes(b"still writing")
    assert remove_stale_builds(tmp_path) == [] and path.is_dir()
    assert remove_stale_builds(tmp_path, now=time.time() + STALE_SECONDS + 60) == [path]


@pytest.mark.fast
def test_a_report_removes_what_killed_runs_left_and_keeps_a_live_run(tmp_path, monkeypatch,
                                                                    capsys, live_pid):
    """build_report (its stages replaced, its own work real) cleans both places it uses."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    reports = tmp_path / "reports"
    reports.mkdir()
    host, dead = stale._host(), _dead_pid()
    killed = [_make(reports, f".r.build.{host}-{dead}.abcd1234"),
              _make(scratch, f"flnn_sym_report_{host}-{dead}.abcd1234")]
    live = [_make(reports, f".r.build.{host}-{live_pid}.abcd1234"),
            _make(scratch, f"flnn_sym_report_{host}-{live_pid}.abcd1234")]
    seen = {}

    def build(scenario, build, work, progress, measure_timing, verification):
        seen["build"], seen["work"] = build.name, work.name
        (build / "report.md").write_text("complete\n")
        return {"derivation": {"checks": 1, "failed": 0},
                "verification": {"verdict": "proved", "exit_code": 0}}
    monkeypatch.setattr(report_module, "_build", build)
    assert cli.main(["report", "--out", str(reports / "r")]) == 0
    assert not any(p.exists() for p in killed) and all(p.is_dir() for p in live)
    assert (reports / "r" / "report.md").read_text() == "complete\n"
    assert "removed 2 temporary directories of interrupted runs" in capsys.readouterr().out
    owner = f"{host}-{os.getpid()}."
    assert seen["build"].startswith(f".r.build.{owner}")
    assert seen["work"].startswith(f"flnn_sym_report_{owner}")
    left = {p.name for p in reports.iterdir()} | {p.name for p in scratch.iterdir()}
    assert left == {"r"} | {p.name for p in live}       # the run's own ones are gone too
