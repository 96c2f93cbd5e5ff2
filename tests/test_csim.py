"""Tests of flnn_sym/csim: the compiled closed loop against CVODES, the fallback without a
compiler, divergence, batches, the disk cache and the C itself."""

import dataclasses
import hashlib
import os
import re
import shutil
import subprocess
import time
from importlib import resources

import numpy as np
import pytest
from tolerances import CSIM_E_ATOL, CSIM_STATE_RTOL

from flnn_sym.simulation.closed_loop import ClosedLoop
from flnn_sym.simulation.csim import (
    COUNTER_NAMES,
    STRICT_CFLAGS,
    CompilerUnavailable,
    Status,
    compiled_loop,
    write_sources,
)
from flnn_sym.simulation.csim import build as csim_build
from flnn_sym.simulation.csim import library as csim_library
from flnn_sym.simulation.output import run_simulations, summarize, write_comparison
from flnn_sym.simulation.simulate import SimulationError, simulate, simulate_batch

COUNTERS = ("steps", "rhs_calls", "jacobians", "lu_factorizations", "error_test_failures",
            "newton_failures", "newton_iterations")


def _differences(run, reference):
    """max |Δe| and max_i,t |Δs_i| / max_t |s_i| of two runs on one grid."""
    e = np.abs(run.outputs["e"] - reference.outputs["e"]).max()
    scale = np.abs(reference.s).max(axis=1, keepdims=True)
    return e, (np.abs(run.s - reference.s) / scale).max()


@pytest.fixture(scope="module")
def pairs(paper_scenario, paper_bounds):
    """Theorems 1 and 2 on the default scenario: compiled and CVODES."""
    return {c: (simulate(scenario=paper_scenario, controller=c, backend="compiled"),
                simulate(scenario=paper_scenario, controller=c, backend="cvodes"))
            for c in ("thm1", "thm2")}


@pytest.mark.needs("gcc")
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_compiled_agrees_with_cvodes(pairs, controller):
    compiled, cvodes = pairs[controller]
    e, s = _differences(compiled, cvodes)
    assert e <= CSIM_E_ATOL and s <= CSIM_STATE_RTOL, (e, s)
    for name, run in (("csim", compiled), ("cvodes", cvodes)):
        assert run.integrator["name"] == name and "fallback" not in run.integrator
        assert all(run.integrator[c] >= 0 for c in COUNTERS)
        assert run.integrator["steps"] > 100 and run.integrator["rhs_calls"] > 100
    # every output (τ, u_c, f̂, f, φ, τ_d) on the grid, not only e
    for name in cvodes.outputs:
        scale = max(1.0, float(np.abs(cvodes.outputs[name]).max()))
        assert np.abs(compiled.outputs[name] - cvodes.outputs[name]).max() <= \
            CSIM_STATE_RTOL * 1e2 * scale, name


@pytest.mark.needs("gcc")
def test_a_wrong_arm_fails_the_comparison(pairs, paper_scenario):
    """The comparison can fail: the compiled loop with m₂ 0.1 % off is outside both bounds."""
    _, cvodes = pairs["thm1"]
    p = paper_scenario.robot_true.vector()
    p[1] *= 1.001
    wrong = simulate(scenario=paper_scenario, controller="thm1", p=p, backend="compiled")
    e, s = _differences(wrong, cvodes)
    assert e > CSIM_E_ATOL and s > CSIM_STATE_RTOL, (e, s)


@pytest.mark.needs("gcc")
def test_auto_is_compiled(pairs, paper_scenario):
    again = simulate(scenario=paper_scenario, controller="thm1")
    assert again.integrator["name"] == "csim"
    assert np.array_equal(again.s, pairs["thm1"][0].s)


def test_without_a_compiler_simulate_falls_back_to_cvodes(pairs, paper_scenario, monkeypatch,
                                                          tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(CompilerUnavailable, match="no C compiler"):
        compiled_loop(ClosedLoop("thm1", paper_scenario.flnn, paper_scenario.trajectory))
    result = simulate(scenario=paper_scenario, controller="thm1")
    assert result.integrator["name"] == "cvodes"
    assert "no-such-cc" in result.integrator["fallback"]
    assert np.array_equal(result.s, pairs["thm1"][1].s)
    with pytest.raises(CompilerUnavailable):
        simulate(scenario=paper_scenario, controller="thm1", backend="compiled")


@pytest.mark.fast
def test_unknown_backend_is_rejected(paper_scenario):
    with pytest.raises(ValueError, match="backend must be one of"):
        simulate(scenario=paper_scenario, controller="ct", backend="lsoda")
    with pytest.raises(ValueError, match="backend must be one of"):
        simulate_batch(scenario=paper_scenario, controller="ct", p=np.zeros((9, 1)),
                       d=np.ones((2, 1)), e0=np.zeros((2, 1)), de0=np.zeros((2, 1)),
                       backend="LSODA")


@pytest.mark.needs("gcc")
def test_divergence_raises_on_the_compiled_path(pairs, paper_scenario):
    """Theorem 1's ‖x‖ peaks near 0.97 at t ≈ 0.02 s: with x_max = 0.5 the run stops there,
    with the same message and sample as on CVODES."""
    scenario = dataclasses.replace(paper_scenario, simulation=dataclasses.replace(
        paper_scenario.simulation, x_max=0.5))
    errors = {}
    for backend in ("compiled", "cvodes"):
        with pytest.raises(SimulationError) as info:
            simulate(scenario=scenario, controller="thm1", backend=backend)
        errors[backend] = info.value
    err = errors["compiled"]
    assert err.controller == "thm1" and 0 < err.t < 0.02
    assert np.linalg.norm(err.state) > 0.5
    assert "controller 'thm1' diverged: ||x|| exceeded x_max = 0.5 at t = " in str(err)
    assert err.t == errors["cvodes"].t and err.reason == errors["cvodes"].reason


@pytest.mark.needs("gcc")
def test_batch_equals_single_compiled_runs(pairs, paper_scenario, rng):
    scenario = dataclasses.replace(paper_scenario, simulation=dataclasses.replace(
        paper_scenario.simulation, t_final=2.0))
    p = paper_scenario.robot_true.vector()[:, None] * rng.uniform(0.9, 1.1, (9, 3))
    p[2:6], p[8] = 1.0, 9.8
    d, e0, de0 = rng.uniform(0.5, 1.5, (2, 3)), rng.uniform(-0.3, 0.3, (2, 3)), \
        rng.uniform(-0.3, 0.3, (2, 3))
    batch = simulate_batch(scenario=scenario, controller="thm1", p=p, d=d, e0=e0, de0=de0)
    serial = simulate_batch(scenario=scenario, controller="thm1", p=p, d=d, e0=e0, de0=de0,
                            threads=1)
    assert batch.shape == (3, 22, 201) and np.array_equal(batch, serial)
    for r in range(3):
        single = simulate(scenario=scenario, controller="thm1", p=p[:, r], d=d[:, r],
                          e0=e0[:, r], de0=de0[:, r])
        assert single.integrator["name"] == "csim"
        assert np.array_equal(batch[r], single.s)
    assert not np.array_equal(batch[0], batch[1])


@pytest.mark.needs("gcc")
def test_disk_cache_is_reused_and_a_corrupted_library_is_rebuilt(pairs, paper_scenario,
                                                                  monkeypatch):
    loop = ClosedLoop("thm1", paper_scenario.flnn, paper_scenario.trajectory)
    first = compiled_loop(loop)
    assert first.path.is_file() and first.path.parent == csim_build.cache_root()
    csim_library._compiled.cache_clear()            # a new process: memory empty, disk kept

    def no_compiling(*args, **kwargs):
        raise AssertionError("compiled although the library is in the disk cache")

    with monkeypatch.context() as patch:
        patch.setattr(csim_build, "_compile", no_compiling)
        again = compiled_loop(loop)
    assert again.compiled is False and again.key == first.key and again.path == first.path
    # corrupt the cached file (replaced, as a crash of another writer could leave it); the
    # rebuild is faked by writing the good bytes (what compiling again would give)
    good = first.path.read_bytes()
    garbage = first.path.with_name("garbage.so")
    garbage.write_bytes(b"\x7fELF half a library")
    os.replace(garbage, first.path)
    assert not csim_build._verified(first.path)
    csim_library._compiled.cache_clear()
    calls = []

    def rebuild(command, directory, output):
        calls.append(output)
        output.write_bytes(good)

    monkeypatch.setattr(csim_build, "_compile", rebuild)
    rebuilt = compiled_loop(loop)
    assert rebuilt.compiled is True and len(calls) == 1 and calls[0] != first.path
    assert first.path.read_bytes() == good and csim_build._verified(first.path)
    # a library without its digest (the writer stopped between the two renames) is not used
    stamp = first.path.with_name(first.path.name + ".sha256")
    digest = stamp.read_text()
    stamp.unlink()
    assert not csim_build._verified(first.path)
    stamp.write_text(digest)


@pytest.mark.fast
def test_status_and_counters_are_those_of_bdf_h():
    header = resources.files("flnn_sym.simulation.csim").joinpath("bdf.h").read_text()

    def enum(name):
        body = re.search(r"enum " + name + r" \{(.*?)\};", header, re.S).group(1)
        return {k: int(v) for k, v in re.findall(r"FLNN_CSIM_([A-Z_]+) = (\d+)", body)}

    assert enum("flnn_csim_status") == {s.name: s.value for s in Status}
    counters = enum("flnn_csim_counter")
    assert counters.pop("COUNTERS") == len(COUNTER_NAMES) == len(counters)
    assert list(counters.values()) == list(range(len(COUNTER_NAMES)))


def _compile_strict(compiler, directory, names):
    for name in names:
        proc = subprocess.run([compiler, *STRICT_CFLAGS, "-Wpedantic", "-I", str(directory),
                               "-c", "-o", os.devnull, str(directory / name)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


def _integrator_strict(compiler, tmp_path):
    """bdf.c alone (it needs nothing generated), and -ffast-math refused."""
    source = resources.files("flnn_sym.simulation.csim")
    for name in ("bdf.c", "bdf.h"):
        (tmp_path / name).write_text(source.joinpath(name).read_text())
    _compile_strict(compiler, tmp_path, ("bdf.c",))
    proc = subprocess.run([compiler, *STRICT_CFLAGS, "-ffast-math", "-c", "-o", os.devnull,
                           str(tmp_path / "bdf.c")], capture_output=True, text=True)
    assert proc.returncode != 0 and "IEEE" in proc.stderr


@pytest.mark.fast
@pytest.mark.needs("gcc")
def test_integrator_compiles_with_werror_gcc(tmp_path):
    _integrator_strict(shutil.which("gcc"), tmp_path)


@pytest.mark.fast
@pytest.mark.needs("clang")
def test_integrator_compiles_with_werror_clang(tmp_path):
    _integrator_strict(shutil.which("clang"), tmp_path)


@pytest.mark.needs("gcc", "clang")
def test_loop_driver_compiles_with_werror(tmp_path, paper_scenario):
    """loop.c over the generated headers of a loop, under both compilers."""
    write_sources(ClosedLoop("ct", paper_scenario.flnn, paper_scenario.trajectory), tmp_path)
    for compiler in ("gcc", "clang"):
        _compile_strict(shutil.which(compiler), tmp_path, ("bdf.c", "loop.c"))


@pytest.mark.needs("gcc")
def test_cache_off_builds_in_a_temporary_directory(monkeypatch, paper_scenario, pairs):
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", "off")
    assert csim_build.cache_root() is None
    monkeypatch.setattr(csim_build, "_compile", lambda *args: (_ for _ in ()).throw(
        CompilerUnavailable("no compiling in this test")))
    with pytest.raises(CompilerUnavailable, match="no compiling"):
        compiled_loop(ClosedLoop("thm1", paper_scenario.flnn, paper_scenario.trajectory))
    run = simulate(scenario=paper_scenario, controller="thm1")
    assert run.integrator["name"] == "cvodes" and "no compiling" in run.integrator["fallback"]


def test_too_many_steps_is_a_status(pairs, paper_scenario):
    """The step limit ends a run with its status and the samples written so far."""
    compiled = compiled_loop(ClosedLoop("thm1", paper_scenario.flnn,
                                        paper_scenario.trajectory))
    reference = pairs["thm1"][0]
    run = compiled.run(grid=reference.t, s0=reference.s[:, 0], p=reference.p, d=reference.d,
                       k=reference.design.constants(), rtol=1e-8, atol=1e-10, max_steps=50)
    assert run.status == Status.TOO_MANY_STEPS and run.counters["steps"] == 50
    assert 0 < run.samples < reference.t.size and 0 < run.t_reached < 1.0
    assert np.array_equal(run.states[:, :run.samples], reference.s[:, :run.samples])
    assert np.all(np.isnan(run.states[:, run.samples:]))


def _with(scenario, *, nu=None, **simulation):
    """The scenario with Theorem 1's ν and simulation settings replaced."""
    if nu is not None:
        scenario = dataclasses.replace(scenario, theorem1=dataclasses.replace(
            scenario.theorem1, nu=nu))
    return dataclasses.replace(scenario, simulation=dataclasses.replace(
        scenario.simulation, **simulation))


@pytest.mark.needs("gcc")
@pytest.mark.parametrize(("controller", "nu", "rtol"), [("thm1", 1e-8, None),
                                                        ("thm2", 1e-7, None),
                                                        ("thm1", 1e-6, 1e-6)])
def test_small_nu_runs_on_the_compiled_bdf(paper_scenario, pairs, controller, nu, rtol):
    """A small ν makes u_c a saturation thinner than the error tolerance: the compiled BDF
    integrates these runs itself (no fallback), and, at the default tolerance, within the
    stated agreement with CVODES."""
    scenario = _with(paper_scenario, nu=nu, **({"rtol": rtol} if rtol else {}))
    compiled = simulate(scenario=scenario, controller=controller)
    assert compiled.integrator["name"] == "csim" and "fallback" not in compiled.integrator
    assert compiled.integrator["newton_failures"] > 0      # the hard part was met
    if rtol is None:
        cvodes = simulate(scenario=scenario, controller=controller, backend="cvodes")
        e, s = _differences(compiled, cvodes)
        assert e <= CSIM_E_ATOL and s <= CSIM_STATE_RTOL, (e, s)


def _giving_up(monkeypatch, max_steps=50):
    """Make every compiled run give up after ``max_steps`` steps (a deliberate failure)."""
    run = csim_library.CompiledLoop.run

    def limited(self, **kwargs):
        return run(self, **{**kwargs, "max_steps": max_steps})

    monkeypatch.setattr(csim_library.CompiledLoop, "run", limited)


@pytest.mark.needs("gcc")
def test_a_compiled_run_that_gives_up_falls_back_to_cvodes(pairs, paper_scenario, monkeypatch,
                                                           tmp_path):
    _, cvodes = pairs["thm1"]
    _giving_up(monkeypatch)
    result = simulate(scenario=paper_scenario, controller="thm1")
    assert result.integrator["name"] == "cvodes"
    assert result.integrator["fallback"].startswith("the compiled BDF gave up after the sample")
    assert "(too many steps; 50 steps): CVODES" in result.integrator["fallback"]
    assert np.array_equal(result.s, cvodes.s)
    assert summarize(result)["integrator"]["fallback"] == result.integrator["fallback"]
    write_comparison({"thm1": result}, {"thm1": summarize(result)}, out_dir=tmp_path,
                     scenario=paper_scenario)
    text = (tmp_path / "comparison.md").read_text()
    assert "- thm1: integrated with CVODES instead of the compiled BDF: the compiled BDF gave " \
           "up after the sample at t = " in text
    with pytest.raises(SimulationError, match="too many steps"):
        simulate(scenario=paper_scenario, controller="thm1", backend="compiled")
    # a batch falls back run by run, and says which
    scenario = _with(paper_scenario, t_final=1.0)
    p, d = paper_scenario.robot_true.vector()[:, None], np.ones((2, 1))
    e0, de0 = np.array([[0.3], [-0.2]]), np.array([[0.1], [0.2]])
    fallbacks = []
    batch = simulate_batch(scenario=scenario, controller="thm1", p=p, d=d, e0=e0, de0=de0,
                           fallbacks=fallbacks)
    reference = simulate_batch(scenario=scenario, controller="thm1", p=p, d=d, e0=e0,
                               de0=de0, backend="cvodes")
    assert np.array_equal(batch, reference)
    assert [r for r, _ in fallbacks] == [0] and "too many steps" in fallbacks[0][1]


def _good_bytes(pairs, paper_scenario):
    """The bytes of thm1's compiled library (built by the ``pairs`` fixture), to fake a
    compilation with."""
    return compiled_loop(ClosedLoop("thm1", paper_scenario.flnn,
                                    paper_scenario.trajectory)).path.read_bytes()


@pytest.mark.needs("gcc")
@pytest.mark.parametrize("fault", ["file", "unwritable"])
def test_an_unusable_cache_compiles_into_a_temporary_directory(pairs, paper_scenario,
                                                               monkeypatch, tmp_path, fault):
    good = _good_bytes(pairs, paper_scenario)
    monkeypatch.setattr(csim_build, "_compile",
                        lambda command, directory, output: output.write_bytes(good))
    if fault == "file":          # the cache path runs through a regular file
        (tmp_path / "cache").write_text("not a directory")
        monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path / "cache"))
        reason = "Not a directory"
    else:                        # no permission (root ignores file modes: the call fails)
        monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path / "cache"))

        mkstemp = csim_build.tempfile.mkstemp

        def refused(*args, **kwargs):
            if str(kwargs.get("dir", "")).startswith(str(tmp_path / "cache")):
                raise PermissionError(13, "Permission denied")
            return mkstemp(*args, **kwargs)

        monkeypatch.setattr(csim_build.tempfile, "mkstemp", refused)
        reason = "Permission denied"
    result = simulate(scenario=paper_scenario, controller="thm1")
    assert result.integrator["name"] == "csim" and np.array_equal(result.s, pairs["thm1"][0].s)
    note = result.integrator["cache"]
    assert note == (f"the cache {tmp_path / 'cache' / 'csim'} is not usable ({reason}): "
                    "compiled into a temporary directory")
    assert not compiled_loop(ClosedLoop("thm1", paper_scenario.flnn,
                                        paper_scenario.trajectory)).path.exists()
    if fault == "file":          # what flnn-sym simulate prints and writes
        lines = []
        scenario = _with(paper_scenario, t_final=0.5)
        _, summaries, failures = run_simulations(scenario=scenario, controllers=("thm1",),
                                                 out_dir=tmp_path / "out", log=lines.append)
        assert not failures and f"simulate: thm1: {note}" in lines
        assert summaries["thm1"]["integrator"]["cache"] == note
        assert f"- Compiled libraries: {note}." in (tmp_path / "out" / "comparison.md") \
            .read_text()


@pytest.mark.needs("gcc")
def test_a_stamped_but_unloadable_library_is_evicted_and_rebuilt(pairs, paper_scenario,
                                                                 monkeypatch, tmp_path):
    """An intact-looking library (its digest matches) that dlopen refuses is not kept: the
    run compiles it again and replaces it, so later runs do not fall back to CVODES. (A
    cache of its own: a process never loads a second file under a path it has loaded.)"""
    loop = ClosedLoop("thm1", paper_scenario.flnn, paper_scenario.trajectory)
    good = _good_bytes(pairs, paper_scenario)
    key = compiled_loop(loop).key
    monkeypatch.setenv("FLNN_SYM_CACHE_DIR", str(tmp_path))
    path = tmp_path / "csim" / f"{key}.so"
    path.parent.mkdir()
    bad = b"\x7fELF not a library, stamped as if it were one"
    path.write_bytes(bad)
    path.with_name(path.name + ".sha256").write_text(hashlib.sha256(bad).hexdigest() + "\n")
    assert csim_build._verified(path)
    monkeypatch.setattr(csim_build, "_compile",
                        lambda command, directory, output: output.write_bytes(good))
    rebuilt = compiled_loop(loop)
    assert rebuilt.compiled is True and rebuilt.path == path
    assert rebuilt.cache_note.startswith(f"the cached library could not be loaded (cannot "
                                         f"load {path}")
    assert rebuilt.cache_note.endswith("evicted and built again")
    assert path.read_bytes() == good and csim_build._verified(path)
    run = simulate(scenario=paper_scenario, controller="thm1")
    assert run.integrator["name"] == "csim" and "evicted" in run.integrator["cache"]
    assert np.array_equal(run.s, pairs["thm1"][0].s)
    csim_library._compiled.cache_clear()           # a later process finds a good library
    again = compiled_loop(loop)
    assert again.compiled is False and again.cache_note is None


@pytest.mark.fast
def test_stale_build_leftovers_are_removed(tmp_path, monkeypatch):
    monkeypatch.setattr(csim_build.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    dead = subprocess.Popen(["true"])
    dead.wait()
    host = csim_build.owner_tag().partition("@")[2]
    key = "ab" * 32
    root = tmp_path / "csim"
    root.mkdir()
    names = {
        "dead_partial": root / f".{key}.{dead.pid}@{host}.x1y2.so.tmp",
        "live_partial": root / f".{key}.{os.getpid()}@{host}.x1y2.so.tmp",
        "other_host": root / f".{key}.{dead.pid}@elsewhere.x1y2.so.tmp",
        "fresh_untagged": root / f".{key}.k9j8.so.tmp",
        "old_untagged": root / f".{key}.k9j7.so.tmp",
        "old_digest": root / f".{key}.so.sha256.abcd.tmp",
        "library": root / f"{key}.so",
        "dead_scratch": tmp_path / "tmp" / f"flnn_csim_{dead.pid}@{host}_q1w2e3",
        "live_scratch": tmp_path / "tmp" / f"flnn_csim_{os.getpid()}@{host}_q1w2e3",
        "other_program": tmp_path / "tmp" / f"other_{dead.pid}@{host}_q1w2e3",
    }
    for name, path in names.items():
        if "scratch" in name or name == "other_program":
            path.mkdir()
            (path / "loop.c").write_text("int x;")
        else:
            path.write_text("x")
    old = time.time() - 2 * csim_build.STALE_SECONDS
    for name in ("old_untagged", "old_digest"):
        os.utime(names[name], (old, old))
    removed = csim_build.remove_stale_builds(root)
    gone = {name for name, path in names.items() if not path.exists()}
    assert gone == {"dead_partial", "old_untagged", "old_digest", "dead_scratch"}
    assert sorted(removed) == sorted(names[name] for name in gone)
    # past the age limit everything of the build goes, whatever its owner; the library stays
    later = time.time() + 2 * csim_build.STALE_SECONDS
    csim_build.remove_stale_builds(root, now=later)
    assert {name for name, path in names.items() if path.exists()} == {"library",
                                                                        "other_program"}
