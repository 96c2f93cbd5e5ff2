"""Tests of flnn_sym/bench.py: the reference agrees, the schema holds (no timing asserted)."""

import json
import subprocess
import sys

from tolerances import BENCH_TRAJECTORY_ATOL

from flnn_sym.bench import BENCHES, bench_simulate_thm1, format_table

ENTRY_KEYS = {"name", "value", "unit", "baseline", "baseline_value", "ratio"}


def test_simulate_thm1_matches_the_scipy_reference(paper_scenario, paper_bounds):
    entry = bench_simulate_thm1(scenario=paper_scenario, runs=1)
    assert ENTRY_KEYS <= set(entry) and entry["name"] == "simulate_thm1"
    assert entry["max_error_difference"] < BENCH_TRAJECTORY_ATOL
    assert entry["ratio"] == entry["baseline_value"] / entry["value"]
    assert "simulate_thm1" in format_table([entry])


def test_bench_registry_starts_with_simulate_thm1():
    assert BENCHES[0] == "simulate_thm1"
    assert "simulate_batch_thm1" in BENCHES


def test_cli_only_rejects_unknown_names():
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "bench", "--only", "nope"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith("flnn-sym: error: option '--only'")
    assert len(proc.stderr.strip().splitlines()) == 1


def test_cli_json_schema():
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "bench", "--json", "--only",
                           "simulate_batch_thm1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    entries = json.loads(proc.stdout)
    assert isinstance(entries, list) and len(entries) == 1
    assert ENTRY_KEYS <= set(entries[0]) and entries[0]["unit"] == "runs/s"
