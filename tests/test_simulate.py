"""Tests of flnn_sym/simulation/simulate.py and ``flnn-sym simulate``: reproduction, schema,
divergence."""

import csv
import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from tolerances import CONVERGENCE_RTOL, REPRODUCTION_FACTOR, SIM_ATOL

from flnn_sym.scenario import ScenarioError, SimulationConfig, Trajectory, scenario_to_toml
from flnn_sym.simulation.closed_loop import ClosedLoop, closed_loop_integrator
from flnn_sym.simulation.output import CSV_COLUMNS, convergence_study, run_simulations, summarize
from flnn_sym.simulation.simulate import SimulationError, simulate, simulate_batch

SUMMARY_KEYS = {"controller", "t_final", "c0", "m", "e_final", "de_final", "max_abs_e_late",
                "rms_e_late", "W_final_norm", "tau_max_abs", "tau_rms", "integrator", "wall_s"}


@pytest.fixture(scope="module")
def runs(paper_scenario, paper_bounds):
    return {c: simulate(scenario=paper_scenario, controller=c)
            for c in ("ct", "nn", "thm1", "thm2")}


def test_simulate_uses_the_one_closed_loop_integrator(paper_scenario, runs):
    """simulate builds its CVODES integrator through flnn_sym.simulation.closed_loop, cached by
    value."""
    first = simulate(scenario=paper_scenario, controller="thm1", backend="cvodes")
    before = closed_loop_integrator.cache_info()
    again = simulate(scenario=paper_scenario, controller="thm1", backend="cvodes")
    after = closed_loop_integrator.cache_info()
    assert after.misses == before.misses and after.hits > before.hits
    assert np.array_equal(again.s, first.s)
    loop = ClosedLoop("thm1", paper_scenario.flnn, paper_scenario.trajectory)
    assert loop == ClosedLoop("thm1", paper_scenario.flnn, paper_scenario.trajectory)
    assert loop.functions.rhs.name() == "flnn_thm1_rhs"


def test_reproduces_the_papers_claim(runs):
    """Theorems 1 and 2 drive the errors to a small neighbourhood; plain CT does not."""
    late = {c: summarize(r)["max_abs_e_late"] for c, r in runs.items()}
    for good in ("thm1", "thm2"):
        assert late[good] * REPRODUCTION_FACTOR < late["ct"], late
    assert late["thm1"] < late["nn"], late


def test_initial_condition_and_grid(runs, paper_scenario):
    r = runs["thm1"]
    assert r.t.size == 2001 and r.t[0] == 0.0 and r.t[-1] == pytest.approx(20.0)
    np.testing.assert_allclose(np.diff(r.t), 0.01, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.x[:, 0], [0.3, -0.2, 0.1, 0.2], rtol=0, atol=SIM_ATOL)


def test_converged_under_halved_tolerances(runs, paper_scenario):
    for name in ("thm1", "thm2"):
        study = convergence_study(runs[name], scenario=paper_scenario)
        assert study["relative_change"] < CONVERGENCE_RTOL, study
        assert study["converged"] is True


def test_batch_matches_single_runs(runs, paper_scenario, rng):
    scale = rng.uniform(0.9, 1.1, (9, 3))
    p = paper_scenario.robot_true.vector()[:, None] * scale
    p[2:6] = 1.0  # lengths exact, as in the uncertainty box
    p[8] = 9.8
    d = rng.uniform(0.5, 1.5, (2, 3))
    e0 = rng.uniform(-0.3, 0.3, (2, 3))
    de0 = rng.uniform(-0.3, 0.3, (2, 3))
    batch = simulate_batch(scenario=paper_scenario, controller="thm1", p=p, d=d, e0=e0, de0=de0)
    for r in range(3):
        single = simulate(scenario=paper_scenario, controller="thm1", p=p[:, r], d=d[:, r],
                          e0=e0[:, r], de0=de0[:, r])
        np.testing.assert_allclose(batch[r], single.s, rtol=0, atol=SIM_ATOL)


def test_output_schema_and_determinism(tmp_path, paper_scenario, paper_bounds):
    out1, out2 = tmp_path / "a", tmp_path / "b"
    run_simulations(scenario=paper_scenario, controllers=("ct", "thm1"), out_dir=out1,
                    log=lambda _: None)
    run_simulations(scenario=paper_scenario, controllers=("ct", "thm1"), out_dir=out2,
                    log=lambda _: None)
    for name in ("ct", "thm1"):
        with open(out1 / name / "trajectory.csv") as handle:
            rows = list(csv.reader(handle))
        assert tuple(rows[0]) == CSV_COLUMNS
        assert len(rows) == 1 + 2001
        v_column = [row[CSV_COLUMNS.index("V")] for row in rows[1:]]
        assert all(v == "" for v in v_column) if name == "ct" else all(v for v in v_column)
        summary = json.loads((out1 / name / "summary.json").read_text())
        assert SUMMARY_KEYS <= set(summary)
        assert len(summary["e_final"]) == len(summary["tau_max_abs"]) == 2
        assert summary["integrator"]["name"] == "csim"      # the compiled default
        assert (out1 / name / "trajectory.csv").read_bytes() == \
            (out2 / name / "trajectory.csv").read_bytes()
        s1 = json.loads((out1 / name / "summary.json").read_text())
        s2 = json.loads((out2 / name / "summary.json").read_text())
        s1.pop("wall_s"), s2.pop("wall_s")
        assert s1 == s2
    for fig in ("fig2_position_errors_thm1.png", "fig3_velocity_errors_thm1.png",
                "errors_all.png"):
        data = (out1 / "figures" / fig).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert data == (out2 / "figures" / fig).read_bytes()
    table = (out1 / "comparison.md").read_text()
    assert "| ct:" in table and "| thm1:" in table


def _with_simulation(scenario, **changes):
    return dataclasses.replace(scenario,
                               simulation=dataclasses.replace(scenario.simulation, **changes))


def test_divergence_names_controller_time_and_state(paper_scenario, paper_bounds):
    """ct's error grows past 1 rad; with x_max = 1 its run stops with a clear message."""
    scenario = _with_simulation(paper_scenario, x_max=1.0)
    with pytest.raises(SimulationError) as info:
        simulate(scenario=scenario, controller="ct")
    err = info.value
    assert err.controller == "ct" and 0 < err.t < 20
    assert np.linalg.norm(err.state) > 1.0
    assert "controller 'ct'" in str(err) and "x_max" in str(err) and "t = " in str(err)
    simulate(scenario=scenario, controller="thm1")  # the sound controller stays inside


def test_non_finite_state_is_reported(paper_scenario, paper_bounds):
    """A disturbance that blows up within the horizon: the run stops, it does not hang."""
    scenario = dataclasses.replace(
        _with_simulation(paper_scenario, x_max=1e300, t_final=2.0),
        trajectory=Trajectory(q_d=("cos(t)", "-sin(t)"), tau_d=("exp(exp(5*t))", "0")))
    with pytest.raises(SimulationError) as info:
        simulate(scenario=scenario, controller="ct")
    assert info.value.controller == "ct" and 0 < info.value.t < 2.0
    assert "non-finite" in str(info.value) or "gave up" in str(info.value)
    assert "after the last good sample" in str(info.value)


def test_cli_keeps_other_runs_when_one_diverges(tmp_path, paper_scenario):
    scenario = _with_simulation(paper_scenario, x_max=1.0)
    path = tmp_path / "diverge.toml"
    path.write_text(scenario_to_toml(scenario))
    out = tmp_path / "out"
    (out / "nn").mkdir(parents=True)
    (out / "nn" / "keep.txt").write_text("from an earlier run")
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "simulate", "--scenario",
                           str(path), "--controller", "all", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr
    assert "controller 'ct'" in proc.stdout and "Traceback" not in proc.stderr
    assert not (out / "ct").exists()
    assert (out / "thm1" / "summary.json").exists()
    assert (out / "nn" / "keep.txt").read_text() == "from an earlier run"


def test_cli_bad_input(tmp_path):
    for args in (["simulate", "--controller", "pid", "--out", str(tmp_path)],
                 ["simulate"],
                 ["simulate", "--out", str(tmp_path / "f.txt")]):
        if args[-1].endswith("f.txt"):
            (tmp_path / "f.txt").write_text("x")
        proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", *args],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1
        assert proc.stderr.startswith("flnn-sym: error:") and "Traceback" not in proc.stderr


def test_simulation_config_fields_are_used(paper_scenario, paper_bounds):
    """A shorter horizon and a coarser grid give the matching output grid."""
    scenario = _with_simulation(paper_scenario, t_final=1.0, dt=0.05)
    assert isinstance(scenario.simulation, SimulationConfig)
    r = simulate(scenario=scenario, controller="nn")
    assert r.t.size == 21 and r.t[-1] == pytest.approx(1.0)


@pytest.mark.parametrize(("overrides", "message"), [
    ({"t_final": 5.004}, "t_final must be a whole number (at most 1e7) of samples of dt (got "
                         "t_final = 5.004 s, dt = 0.01 s: 500.4 samples)"),
    ({"t_final": 0.003}, "t_final must be at least dt = 0.01 s (got 0.003)"),
    ({"t_final": float("nan")}, "t_final must be positive (got nan)"),
    ({"rtol": 1.0, "atol": 1.0}, "rtol must lie in [1e-14, 0.001] (got 1)"),
    ({"atol": 1.0}, "atol must lie in [1e-20, 0.0001] (got 1)"),
    ({"rtol": 1e-16}, "rtol must lie in [1e-14, 0.001] (got 1e-16)"),
    ({"rtol": "tight"}, "rtol must be a number (got 'tight')"),
])
def test_run_settings_that_cannot_give_a_meaningful_run_are_rejected(paper_scenario,
                                                                      overrides, message):
    """Nothing is integrated: CVODES would accept rtol = atol = 1 (and return states 3.8
    off), and t_final used to be rounded to the grid."""
    for backend in ("cvodes", "auto"):
        with pytest.raises(ValueError) as info:
            simulate(scenario=paper_scenario, controller="ct", backend=backend, **overrides)
        assert str(info.value).startswith(message), str(info.value)


def test_a_run_ends_exactly_at_t_final(paper_scenario, paper_bounds):
    r = simulate(scenario=paper_scenario, controller="nn", t_final=0.3)
    assert r.t[-1] == 0.3 and r.t.size == 31
    # a scenario built around the parser is checked too (the batch: its tolerances)
    with pytest.raises(ScenarioError, match="'simulation.dt' must divide t_final"):
        simulate(scenario=_with_simulation(paper_scenario, t_final=5.004), controller="nn")
    with pytest.raises(ScenarioError, match="'simulation.rtol' must lie in"):
        simulate_batch(scenario=_with_simulation(paper_scenario, rtol=0.5), controller="nn",
                       p=np.zeros((9, 1)), d=np.ones((2, 1)), e0=np.zeros((2, 1)),
                       de0=np.zeros((2, 1)))

