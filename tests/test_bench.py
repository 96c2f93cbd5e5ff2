"""Tests of benchmarks/bench.py: the reference agrees, the schema holds (no timing asserted)."""

import json
import struct

import numpy as np
import pytest
from tolerances import (
    BENCH_TRAJECTORY_ATOL,
    CSIM_E_ATOL,
    CSIM_STATE_RTOL,
    M4_FLOAT_ADVANTAGE,
    M4_STEP_INSTRUCTION_BUDGET,
    NUMERIC_RTOL,
    STEP_INSTRUCTION_BUDGET,
)

from benchmarks.bench import (
    BENCHES,
    bench_c_step,
    bench_m4_step,
    bench_simulate_compiled_vs_cvodes,
    bench_simulate_thm1,
    format_table,
    numpy_step,
)
from flnn_sym.cli import main
from flnn_sym.codegen.vectors import _semi_implicit_step
from flnn_sym.design.controller import controller_design, controller_functions

ENTRY_KEYS = {"name", "value", "unit", "baseline", "baseline_value", "ratio"}


@pytest.fixture(scope="module")
def design(paper_scenario, paper_bounds):
    return controller_design(paper_scenario, c0=paper_bounds.c0, m=paper_bounds.m)


def _rel_error(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.abs(b).max()
    err = np.abs(a - b).max()
    return float(err / scale) if scale > 0 else float(err)


def test_simulate_thm1_matches_the_scipy_reference(paper_scenario, paper_bounds):
    entry = bench_simulate_thm1(scenario=paper_scenario, runs=1)
    assert ENTRY_KEYS <= set(entry) and entry["name"] == "simulate_thm1"
    assert entry["max_error_difference"] < BENCH_TRAJECTORY_ATOL
    assert entry["ratio"] == entry["baseline_value"] / entry["value"]
    assert entry["integrator"] == "csim"
    assert "simulate_thm1" in format_table([entry])


@pytest.mark.needs("gcc")
def test_compiled_vs_cvodes_entry(paper_scenario, paper_bounds):
    """The compiled and the CVODES simulation in one process: they agree, both counted."""
    entry = bench_simulate_compiled_vs_cvodes(scenario=paper_scenario, runs=1)
    assert ENTRY_KEYS <= set(entry) and entry["name"] == "simulate_compiled_vs_cvodes"
    assert entry["ratio"] == entry["baseline_value"] / entry["value"]
    assert entry["max_e_difference"] <= CSIM_E_ATOL
    assert entry["max_state_relative_difference"] <= CSIM_STATE_RTOL and entry["agrees"]
    for counters in (entry["counters"], entry["baseline_counters"]):
        assert counters["steps"] > 100 and counters["rhs_calls"] >= counters["steps"]
    assert "simulate_compiled_vs_cvodes" in format_table([entry])


@pytest.mark.fast
def test_bench_registry_starts_with_simulate_thm1():
    assert BENCHES[0] == "simulate_thm1"
    assert BENCHES[1] == "simulate_compiled_vs_cvodes"
    assert "simulate_batch_thm1" in BENCHES
    assert {f"c_step_{c}{cc}{real}" for c in ("thm1", "thm2") for cc in ("", "_clang")
            for real in ("", "_float")} | {"m4_step_thm1", "m4_step_thm2"} <= set(BENCHES)


def test_numpy_step_is_the_same_law(paper_scenario, design, rng):
    """The bench's NumPy baseline computes what the CasADi functions compute."""
    for controller in ("thm1", "thm2"):
        step = numpy_step(controller=controller, scenario=paper_scenario, design=design)
        fns = controller_functions(controller, paper_scenario.flnn, paper_scenario.trajectory)
        k = design.constants()
        for _ in range(100):
            signals = [rng.uniform(-2, 2, 2) for _ in range(5)]
            W, D, h = rng.normal(size=(9, 2)), rng.uniform(0, 2, 5), 1e-3
            tau, u_c, f_hat, W_next, D_next = step(*signals, W, D, h)
            tau_ref, u_ref, f_ref = (np.array(v).ravel() for v in fns.torque(*signals, W, D, k))
            dW, dD = (np.array(v) for v in fns.adaptation(*signals, W, D, k))
            W_ref, D_ref = _semi_implicit_step(controller, design, h, W, D, dW, dD.ravel())
            for got, want in ((tau, tau_ref), (u_c, u_ref), (f_hat, f_ref), (W_next, W_ref),
                              (D_next, D_ref)):
                assert _rel_error(got, want) <= NUMERIC_RTOL


@pytest.mark.needs("gcc", "valgrind")
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_c_step_entry(paper_scenario, design, controller):
    entry = bench_c_step(scenario=paper_scenario, controller=controller, calls=2000,
                         repeats=5, python_calls=50, design=design)
    assert {"name", "value", "unit", "baseline", "baseline_value", "ratio", "ratio_numpy",
            "numpy_value", "instructions"} <= set(entry)
    assert entry["name"] == f"c_step_{controller}" and entry["unit"] == "ns"
    assert entry["ratio"] == entry["baseline_value"] / entry["value"]
    assert entry["ratio"] > 0 and entry["ratio_numpy"] > 0   # speed lives in flnn-sym bench
    assert entry["instructions"] is not None
    assert entry["instructions"] <= STEP_INSTRUCTION_BUDGET
    # Issue 13: C against C, the hand-written law in the same run and harness; the two agree
    assert {"hand_value", "hand_ratio", "hand_instructions", "hand_instructions_ratio",
            "checksum_difference", "hand_ratio_quartiles", "meets_hand"} <= set(entry)
    assert entry["checksum_difference"] <= 1e-9
    assert entry["hand_instructions"] is not None and entry["hand_instructions"] > 500
    assert entry["hand_instructions_ratio"] == entry["instructions"] / entry["hand_instructions"]
    # the ns ratio is the median of 5 interleaved pairs' ratios, inside its quartiles
    low, high = entry["hand_ratio_quartiles"]
    assert 0 < low <= entry["hand_ratio"] <= high
    assert entry["meets_hand"] == (entry["hand_ratio"] <= entry["hand_ratio_limit"]
                                   and entry["hand_instructions_ratio"] <= 1.0)
    assert entry["real"] == "double"
    print(json.dumps(entry))


@pytest.mark.needs("clang")
def test_c_step_entry_clang_float(paper_scenario, design):
    """The float library against the float hand-written code, compiled by clang."""
    entry = bench_c_step(scenario=paper_scenario, controller="thm1", calls=500, repeats=3,
                         python_calls=20, design=design, cc="clang", real="float",
                         instructions=False)
    assert entry["name"] == "c_step_thm1_clang_float" and entry["real"] == "float"
    assert entry["checksum_difference"] <= 1e-4 and entry["instructions"] is None
    assert entry["hand_value"] > 0 and entry["meets_hand"] is False   # not counted: not met
    assert "clang" in entry["compiler"]


@pytest.mark.needs("arm-none-eabi-gcc", "qemu-arm")
def test_m4_step_entry_float_far_below_double(paper_scenario, design):
    """Issue 13: on a Cortex-M4F the float step is a small fraction of the double one."""
    entry = bench_m4_step(scenario=paper_scenario, controller="thm1", steps=8, design=design)
    assert ENTRY_KEYS <= set(entry) and entry["unit"] == "instr"
    assert "unavailable" not in entry
    assert entry["calibration"] == 2000            # one log line per guest instruction
    assert 0 < entry["value"] <= M4_STEP_INSTRUCTION_BUDGET
    assert entry["baseline_value"] >= M4_FLOAT_ADVANTAGE * entry["value"]
    assert entry["ratio"] == entry["baseline_value"] / entry["value"]
    assert 0 < entry["flash_library_float"] < entry["flash_library_double"]
    # the same job written by hand in float, counted the same way; the two agree
    assert 0 < entry["hand_value"] <= M4_STEP_INSTRUCTION_BUDGET
    assert entry["hand_ratio"] == entry["value"] / entry["hand_value"]
    assert entry["meets_hand"] == (entry["hand_ratio"] <= entry["hand_ratio_limit"])
    assert entry["flash_library_float"] < entry["flash_program_float"]
    # every step returned OK (the harness exits 1 otherwise and the bench raises) and the
    # summed torques (their bits, float and double) are numbers
    totals = {real: struct.unpack(">f" if "float" in real else ">d",
                                  bytes.fromhex(bits))[0]
              for real, bits in entry["checksums"].items()}
    assert all(np.isfinite(v) for v in totals.values())
    print(json.dumps(entry))


@pytest.mark.fast
def test_m4_step_rejects_bad_steps(paper_scenario):
    with pytest.raises(ValueError, match="steps must be in 1"):
        bench_m4_step(scenario=paper_scenario, controller="thm1", steps=0)


@pytest.mark.fast
def test_c_step_rejects_bad_calls(paper_scenario):
    with pytest.raises(ValueError, match="calls and repeats must be >= 1"):
        bench_c_step(scenario=paper_scenario, controller="thm1", calls=0)


@pytest.mark.fast
def test_cli_only_rejects_unknown_names(capsys):
    assert main(["bench", "--only", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flnn-sym: error: option '--only'")
    assert len(err.strip().splitlines()) == 1


def test_cli_json_schema(capsys):
    assert main(["bench", "--json", "--only", "simulate_batch_thm1"]) == 0
    entries = json.loads(capsys.readouterr().out)
    assert isinstance(entries, list) and len(entries) == 1
    assert ENTRY_KEYS <= set(entries[0]) and entries[0]["unit"] == "runs/s"


def test_eps_proof_entry_reuses_the_stored_proof(paper_scenario):
    from benchmarks.bench import bench_eps_proof

    entry = bench_eps_proof(scenario=paper_scenario, runs=1)
    assert entry["name"] == "eps_proof_stored" and "eps_proof_stored" in BENCHES
    # the stored read transfers the proof (a larger bound), and costs less than the proof
    assert entry["eps_N"] > entry["upper"] > 0
    assert entry["value"] < entry["baseline_value"]


def test_tune_iteration_entry_times_both_backends(paper_scenario, monkeypatch):
    """One design evaluation through the compiled batch and through CVODES: the same peak
    torques, and the baseline really ran CVODES (a batch that records its backend)."""
    import dataclasses

    import flnn_sym.tune.evaluation as evaluation_module
    from flnn_sym.tune.search import bench_iteration

    short = dataclasses.replace(paper_scenario, simulation=dataclasses.replace(
        paper_scenario.simulation, t_final=2.0))
    seen = []
    original = evaluation_module.simulate_batch

    def recording(**kwargs):
        seen.append(kwargs.get("backend", "auto"))
        return original(**kwargs)

    monkeypatch.setattr(evaluation_module, "simulate_batch", recording)
    entry = bench_iteration(scenario=short, monte_carlo=1, repeats=1)
    assert entry["name"] == "tune_iteration" and "tune_iteration" in BENCHES
    assert ENTRY_KEYS <= set(entry) and entry["batch_runs"] == 2
    assert entry["same_peaks"] is True
    assert {"auto", "cvodes"} <= set(seen)
    assert entry["ratio"] == pytest.approx(entry["baseline_value"] / entry["value"])


@pytest.mark.fast
def test_bench_outside_a_source_checkout_says_where_the_benchmarks_are(monkeypatch, capsys):
    """An installed package run away from its checkout has no benchmarks/: one line, exit 2."""
    import flnn_sym.benchmarks as located

    assert located.benchmarks_root() is not None          # this test runs in the checkout
    monkeypatch.setattr(located, "benchmarks_root", lambda: None)
    assert main(["bench"]) == 2
    err = capsys.readouterr().err
    assert "benchmarks/bench.py" in err and err.count("\n") == 1
