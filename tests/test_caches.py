"""The disk cache (flnn_sym.caches.disk_cache_dir): a location that cannot be used never
stops a command; the command runs without the disk cache and says so once on stderr."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from flnn_sym import caches


@pytest.fixture
def fresh(monkeypatch):
    """No directory probed or reported yet in this process."""
    monkeypatch.setattr(caches, "_USABLE", set())
    monkeypatch.setattr(caches, "_UNUSABLE", set())
    monkeypatch.setattr(caches, "_NOTICED", set())


@pytest.mark.fast
@pytest.mark.parametrize("layout", ["root is a file", "parent is a file", "kind is a file"])
def test_an_unusable_location_is_no_cache_and_is_reported_once(layout, tmp_path, monkeypatch,
                                                               capsys, fresh):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a directory\n")
    root = {"root is a file": blocker, "parent is a file": blocker / "cache",
            "kind is a file": tmp_path / "root"}[layout]
    if layout == "kind is a file":
        root.mkdir()
        for kind in ("proofs", "tune"):
            (root / kind).write_text("in the way\n")
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(root))
    for _ in range(3):
        assert caches.disk_cache_dir("proofs") is None
        assert caches.disk_cache_dir("tune") is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flnn-sym: note: the disk cache "), err
    assert "is a file, not a directory" in err and "running without it" in err
    assert blocker.read_text() == "not a directory\n"      # nothing written over it


@pytest.mark.fast
def test_a_usable_location_is_created_and_left_clean(tmp_path, monkeypatch, capsys, fresh):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path / "new" / "cache"))
    path = caches.disk_cache_dir("proofs")
    assert path == tmp_path / "new" / "cache" / "proofs" and path.is_dir()
    assert list(path.iterdir()) == []                      # the probe file is gone
    assert caches.disk_cache_dir("") == tmp_path / "new" / "cache"
    assert capsys.readouterr().err == ""


@pytest.mark.fast
@pytest.mark.parametrize("value", ["off", " OFF ", "Off"])
def test_off_is_no_cache_and_no_notice(value, monkeypatch, capsys, fresh):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", value)
    assert caches.disk_cache_dir("tune") is None
    assert capsys.readouterr().err == ""


@pytest.mark.fast
def test_an_empty_variable_means_the_default_location(tmp_path, monkeypatch, fresh):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert caches.disk_cache_dir("tune") == tmp_path / ".cache" / "flnn_sym" / "tune"


@pytest.mark.fast
def test_a_write_that_fails_later_turns_the_cache_off_once(tmp_path, monkeypatch, capsys, fresh):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    path = caches.disk_cache_dir("tune")
    assert path is not None
    caches.disk_cache_failed(path, OSError(28, "No space left on device"))
    caches.disk_cache_failed(path, OSError(28, "No space left on device"))
    assert caches.disk_cache_dir("tune") is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err


@pytest.mark.fast
def test_the_proof_store_and_the_inertia_cache_run_without_the_disk(tmp_path, monkeypatch,
                                                                   capsys, fresh):
    """The stores skip an unusable cache: nothing is read or written, nothing raises."""
    from flnn_sym.certify import inertia
    from flnn_sym.proof import store
    from flnn_sym.scenario import load_scenario

    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(blocker))
    box = load_scenario().uncertainty
    assert inertia._cache_file(box, inertia.BOUND_RTOL) is None
    assert all(source == "shipped" for source, _ in store._entries("0" * 64))
    store._write({"format": "x"}, "0" * 64, np.zeros((9, 2)))
    assert blocker.read_text() == ""
    assert capsys.readouterr().err.count("flnn-sym: note:") == 1


@pytest.mark.fast
def test_a_tune_run_whose_cache_write_fails_is_still_returned(tmp_path, monkeypatch, capsys,
                                                             fresh):
    """The tune store wrote its new entry without a guard: a full or read-only disk raised
    after the minutes of the search. Now the run is returned and the cache turned off."""
    from flnn_sym import files
    from flnn_sym.scenario import load_scenario, scenario_to_toml
    from flnn_sym.tune import store as tune_store

    scenario = load_scenario()
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(tune_store, "stored_tune", lambda *a, **k: None)
    monkeypatch.setattr(tune_store, "_entry", lambda sc, options, log: {
        "key": "k", "tune": {}, "tuned_toml": scenario_to_toml(sc)})
    monkeypatch.setattr(tune_store, "recheck", lambda data, tuned: {"x_bound": 1.0})

    def full(path, text):
        raise OSError(28, "No space left on device", str(path))
    monkeypatch.setattr(files, "write_text", full)
    stored = tune_store.cached_tune(scenario, {"theorem": "thm2"}, log=lambda *_: None)
    assert stored.tuned == scenario and stored.source == "computed"
    assert caches.disk_cache_dir("tune") is None
    assert capsys.readouterr().err.count("flnn-sym: note: the disk cache") == 1
    with pytest.raises(OSError):             # an explicit directory is output: it must fail
        tune_store.cached_tune(scenario, {"theorem": "thm2"}, log=lambda *_: None,
                               directory=tmp_path / "shipped")


def test_a_command_runs_with_a_cache_path_that_is_a_file(tmp_path):
    """codegen (the inertia bounds of the scenario, the disk cache of them) exits 0 with the
    cache location a regular file, and says so once."""
    blocker = tmp_path / "cache"
    blocker.write_text("")
    env = {**os.environ, "FLNN_SYM_CACHE_DIR": str(blocker)}
    result = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "codegen", "--controller",
                             "thm1", "--out", str(tmp_path / "c")], capture_output=True,
                            text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr
    notes = [line for line in result.stderr.splitlines() if line.startswith("flnn-sym: note:")]
    assert len(notes) == 1 and str(blocker) in notes[0], result.stderr
    assert "Traceback" not in result.stderr and blocker.read_text() == ""
    assert (tmp_path / "c" / "flnn.h").is_file()


@pytest.mark.fast
@pytest.mark.parametrize("content", ["[" * 100_000 + "]" * 100_000, '{"lam_max_M": ' + "9" * 5000
                                     + "}", "\0\0\0", ""])
def test_a_corrupted_inertia_cache_file_is_recomputed(content, tmp_path, monkeypatch, fresh):
    """A cache file nested 10⁵ deep made json recurse out of the stack; it is no entry."""
    from flnn_sym.certify import inertia
    from flnn_sym.scenario import PARAM_NAMES, ParamRange, UncertaintyBox

    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    values = dict(zip(PARAM_NAMES, (0.8, 2.3, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 9.8), strict=True))
    box = UncertaintyBox(**{n: ParamRange(lo=v, hi=v) for n, v in values.items()})
    path = inertia._cache_file(box, inertia.BOUND_RTOL)
    path.write_text(content)
    bounds = inertia.inertia_bounds.__wrapped__(box)
    assert bounds.m > 0 and inertia._read_cache(path) == bounds    # rewritten, readable
