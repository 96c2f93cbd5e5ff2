"""Tests of flnn_sym/verify.py and `flnn-sym verify`: the checks of (13)–(20) along simulated
runs, the broken designs they must reject, the Monte Carlo (local pool and Dask), the CLI."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from tolerances import INTEGRATE_MATCH_RTOL

from flnn_sym import verify as V
from flnn_sym.certificate import (
    fit_eta,
    fit_ideal_weights,
    theorem1_certificate,
    theorem1_numbers,
    theorem2_certificate,
)
from flnn_sym.controller import controller_design
from flnn_sym.scenario import ScenarioError, load_scenario, scenario_to_toml
from flnn_sym.simulate import simulate

SAMPLED_CHECKS = ("vdot_fd", "chain.eq15", "chain.15_16", "comparison_20", "ultimate_bound",
                  "assumption.eps_N", "assumption.eta", "assumption.in_S")
"""Checks that rest on samples: they may hold on samples, never be reported proved."""


def _checks(cert_json: dict) -> dict:
    return {c["id"]: c for c in cert_json["checks"]}


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def report(paper_scenario, paper_bounds):
    """The default verification of both controllers, tightened (about 10 s)."""
    return V.verify(scenario=paper_scenario, log=lambda *_: None)


@pytest.fixture(scope="module")
def base(paper_scenario, paper_bounds):
    """Pieces for the low-level tests: design, runs, paper certificates, chains."""
    sc = paper_scenario
    design = controller_design(sc)
    out = {"design": design, "samples": V._base_samples(sc, design)}
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    Q = sc.matrix("theorem1.Q")
    out["cert"] = {
        "thm1": theorem1_certificate(design=design, Q=Q, gamma=1.0, label="paper",
                                     fit=fit_ideal_weights(out["samples"], kappa=design.kappa,
                                                           rho=PB2)),
        "thm2": theorem2_certificate(design=design, Q=Q, fit=fit_eta(out["samples"]),
                                     label="paper")}
    for controller in ("thm1", "thm2"):
        fn = V.closed_loop(controller, sc.flnn, sc.trajectory)
        out[controller] = {"fn": fn, "run": V.integrate(fn=fn, scenario=sc, design=design,
                                                        spec=V._default_spec(sc))}
    return out


def _run_checks(sc, base, controller, certificate=None, run=None, fn=None, design=None):
    certificate = base["cert"][controller] if certificate is None else certificate
    fn = base[controller]["fn"] if fn is None else fn
    design = base["design"] if design is None else design
    run = base[controller]["run"] if run is None else run
    static = V.static_checks(certificate, scenario=sc, design=design, samples=base["samples"])
    chain = V.chain_function(fn, certificate, design, rtol=sc.simulation.rtol,
                             atol=sc.simulation.atol)
    checks, numbers = V.run_checks(certificate, run=run, chain=chain, scenario=sc,
                                   static=static, neurons=fn.neurons, controller=controller,
                                   fn=fn, design=design)
    return {c.id: c for c in checks}, numbers


# --------------------------------------------------------------------------- the default
def test_default_checks_1_to_5_hold_and_closure_is_reported(report):
    assert report.exit_code == 3
    assert report.data["exit_code"] == 3 and not report.data["passed"]
    assert not report.data["violated"]
    for controller in ("thm1", "thm2"):
        certs = report.data["controllers"][controller]["certificates"]
        assert set(certs) == ({"paper", "gamma", "Q+gamma"} if controller == "thm1"
                              else {"paper", "Q"})
        for label, cert in certs.items():
            checks = _checks(cert)
            for c in checks.values():
                if c["check"] <= 5:
                    assert c["status"] in (V.PROVED, V.SAMPLED), (controller, label, c)
            assert checks["closure"]["status"] == V.INCONCLUSIVE
            assert "not self-consistent" in checks["closure"]["detail"]
            assert checks["closure"]["worst"]["ratio"] > 1
            assert cert["verdict"] == V.INCONCLUSIVE


def test_sampled_checks_are_never_reported_as_proved(report):
    for entry in report.data["controllers"].values():
        for cert in entry["certificates"].values():
            for c in cert["checks"]:
                if c["id"] in SAMPLED_CHECKS:
                    assert c["status"] != V.PROVED, c
            checks = _checks(cert)
            # the state-independent algebra and the interval certificates are proofs
            for cid in ("chain.16_17", "chain.17_19", "assumption.c0", "assumption.m",
                        "assumption.lam_min_Q"):
                assert checks[cid]["status"] == V.PROVED, checks[cid]


def test_verify_json_has_the_constants_checks_and_tightness(report):
    data = report.data
    thm1 = data["controllers"]["thm1"]["certificates"]["paper"]
    for key in ("lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm", "c0", "m", "kappa",
                "lam_max_F_inv", "lam", "delta", "x_bound", "W_tilde_bound", "W_norm",
                "eps_N"):
        assert isinstance(thm1["constants"][key], float), key
    thm2 = data["controllers"]["thm2"]["certificates"]["paper"]["constants"]
    assert thm2["lam"] == pytest.approx(min(thm2["lam_min_Q"] / thm2["lam_max_P"],
                                            thm2["kappa1"] / thm2["lam_max_F_inv"],
                                            thm2["kappa2"] / thm2["lam_max_Gamma_inv"]))
    assert thm1["constants"]["fit"]["optimal"]
    assert thm1["constants"]["fit"]["argmax"]["source"] in ("sobol", "corner", "run", "search")
    assert thm1["constants"]["fit"]["search"]["points_added"] > 0
    for cert in data["controllers"]["thm1"]["certificates"].values():
        for c in cert["checks"]:
            assert "margin" in c["worst"] or c["id"] == "assumption.lam_min_Q"
    assert data["tightness_ratio"] == thm1["tightness_ratio"]
    assert thm1["tightness_ratio"] == pytest.approx(thm1["constants"]["x_bound"]
                                                    / thm1["observed_limsup_x"])
    json.dumps(data, allow_nan=False)


def test_tightening_lowers_the_guaranteed_bound(report):
    rows = {r["certificate"]: r for r in report.data["controllers"]["thm1"]["tightness"]}
    assert rows["paper"]["gamma"] == 1.0
    assert rows["gamma"]["x_bound"] < rows["paper"]["x_bound"]
    assert rows["Q+gamma"]["x_bound"] < rows["gamma"]["x_bound"]
    rows2 = {r["certificate"]: r for r in report.data["controllers"]["thm2"]["tightness"]}
    assert rows2["Q"]["x_bound"] < rows2["paper"]["x_bound"]
    for r in [*rows.values(), *rows2.values()]:
        assert r["tightness_ratio"] > 1          # the bound is sound and loose on this run


def test_outputs_are_deterministic(report, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    V.write_verify(report, out_dir=a)
    again = dataclasses.replace(report, data={**report.data, "wall_times_s": {"total": -1.0}})
    V.write_verify(again, out_dir=b)
    for name in ("verify.md", "figures/V_bound_thm1.png", "figures/x_bound_thm2.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ja, jb = (json.loads((d / "verify.json").read_text()) for d in (a, b))
    ja.pop("wall_times_s"), jb.pop("wall_times_s")
    assert ja == jb


def test_integrate_reproduces_simulate(paper_scenario, base):
    run = base["thm1"]["run"]
    ref = simulate(scenario=paper_scenario, controller="thm1", design=base["design"])
    assert np.allclose(run.s, ref.s, rtol=INTEGRATE_MATCH_RTOL, atol=0)


# --------------------------------------------------------------------------- broken designs
BROKEN = [("thm1", fault, V._EXPECTED[fault]) for fault in V.FAULTS] + [
    ("thm2", "weight_sign", "chain.15_16"), ("thm2", "P_other_Q", "chain.eq15"),
    ("thm2", "m_nominal", "assumption.m"), ("thm2", "eps_underestimated", "assumption.eta"),
    ("thm2", "disturbance", "assumption.in_S")]


@pytest.mark.parametrize("controller, fault, expected", BROKEN)
def test_broken_design_is_rejected_naming_the_check(paper_scenario, paper_bounds, controller,
                                                    fault, expected):
    rep = V.verify(scenario=paper_scenario, controllers=(controller,), tighten=False,
                   fault=fault, log=lambda *_: None)
    assert rep.exit_code == 1
    checks = _checks(rep.data["controllers"][controller]["certificates"]["paper"])
    assert checks[expected]["status"] == V.VIOLATED, checks[expected]
    worst = checks[expected]["worst"]
    if "re_evaluated" in worst and worst["re_evaluated"].get("rhs") is not None:
        # the counterexample, re-evaluated at that point alone, still breaks the inequality
        again = worst["re_evaluated"]
        assert again["lhs"] == pytest.approx(worst["lhs"], rel=1e-9)
        assert again["rhs"] == pytest.approx(worst["rhs"], rel=1e-9)


def test_weight_sign_fault_names_the_cancellation_step(paper_scenario, base):
    sc = paper_scenario
    fn = V.closed_loop("thm1", sc.flnn, sc.trajectory, flip_weight_sign=True)
    run = V.integrate(fn=fn, scenario=sc, design=base["design"], spec=V._default_spec(sc))
    checks, _ = _run_checks(sc, base, "thm1", run=run, fn=fn)
    c = checks["chain.15_16"]
    assert c.status == V.VIOLATED
    assert "weight law (12) cancels" in c.detail and "t = " in c.detail and "x = " in c.detail
    # the flipped loop is still consistent data: V̇ is the derivative of its own V
    assert checks["vdot_fd"].status == V.SAMPLED
    assert checks["chain.eq15"].status == V.SAMPLED


def test_conservative_changes_are_not_faults(paper_scenario, base):
    """A larger ε_N, a smaller m, a larger c₀ or a smaller disturbance only loosen the bound."""
    sc = paper_scenario
    cert = base["cert"]["thm1"]
    looser = dataclasses.replace(cert, eps_N=2 * cert.eps_N)
    numbers = theorem1_numbers(**{k: getattr(cert, k) for k in (
        "lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm", "c0", "kappa", "nu",
        "lam_max_F_inv", "lam_min_F_inv")}, W_norm=cert.W_norm, eps_N=looser.eps_N)
    looser = dataclasses.replace(looser, delta=numbers["delta"], x_bound=numbers["x_bound"])
    checks, _ = _run_checks(sc, base, "thm1", certificate=looser)
    assert all(c.status != V.VIOLATED for c in checks.values())
    design = controller_design(sc, m=base["design"].m / 2, c0=2 * base["design"].c0)
    fn = base["thm1"]["fn"]
    run = V.integrate(fn=fn, scenario=sc, design=design, spec=V._default_spec(sc))
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    cert2 = theorem1_certificate(design=design, Q=sc.matrix("theorem1.Q"), gamma=1.0,
                                 label="paper", fit=fit_ideal_weights(
                                     base["samples"], kappa=design.kappa, rho=PB2))
    checks, _ = _run_checks(sc, base, "thm1", certificate=cert2, run=run, design=design)
    assert all(c.status != V.VIOLATED for c in checks.values())
    spec = dataclasses.replace(V._default_spec(sc), d=np.array([0.5, 0.25]))
    run = V.integrate(fn=fn, scenario=sc, design=base["design"], spec=spec)
    checks, _ = _run_checks(sc, base, "thm1", run=run)
    assert all(c.status != V.VIOLATED for c in checks.values())


# --------------------------------------------------------------------------- each check
def test_check1_catches_a_Vdot_from_another_closed_loop(paper_scenario, base):
    """V̇ from the flipped weight law along a run of the sound loop is not dV/dt."""
    sc = paper_scenario
    wrong = V.closed_loop("thm1", sc.flnn, sc.trajectory, flip_weight_sign=True)
    checks, _ = _run_checks(sc, base, "thm1", fn=wrong)
    assert checks["vdot_fd"].status == V.VIOLATED
    assert "re_evaluated" in checks["vdot_fd"].worst


def test_check1_refines_an_under_resolved_transient(paper_scenario, base):
    """Monte Carlo run 69 (seed 0) starts with a transient faster than the 10 ms grid."""
    sc = paper_scenario
    spec = V.draw_runs(sc, 70, 0)[69]
    fn = base["thm1"]["fn"]
    run = V.integrate(fn=fn, scenario=sc, design=base["design"], spec=spec)
    cert = base["cert"]["thm1"]
    static = V.static_checks(cert, scenario=sc, design=base["design"],
                             samples=base["samples"])
    chain = V.chain_function(fn, cert, base["design"], rtol=sc.simulation.rtol,
                             atol=sc.simulation.atol)
    coarse, _ = V.run_checks(cert, run=run, chain=chain, scenario=sc, static=static,
                             neurons=9, controller="thm1")
    assert {c.id: c for c in coarse}["vdot_fd"].status == V.VIOLATED
    fine, _ = _run_checks(sc, base, "thm1", run=run)
    assert fine["vdot_fd"].status == V.SAMPLED
    assert fine["vdot_fd"].worst["refined"][0]["h"] == sc.simulation.dt / V.FD_REFINE


def _shifted(cert, **changes):
    return dataclasses.replace(cert, **changes)


@pytest.mark.parametrize("controller, changes, cid", [
    ("thm1", {"lam_min_Q": 10.5}, "chain.16_17"),            # λ_min(Q) claimed too large
    ("thm2", {"lam_min_Q": 10.5}, "chain.16_17"),
    ("thm2", {"lam": 0.6}, "chain.17_19"),                   # λ₂ claimed too large
    ("thm1", {"delta": 1e-3, "lam": 5.0}, "comparison_20"),   # (20) far too tight
    ("thm1", {"lam_min_P": 1e6}, "ultimate_bound"),           # envelope far too tight
    ("thm2", {"lam_min_P": 1e6}, "ultimate_bound"),
    ("thm1", {"c0": 1.0}, "assumption.c0"),                   # c₀ below ‖I − M⁻¹‖_F
    ("thm1", {"m": 1.0}, "assumption.m"),                     # m above λ_min(M⁻¹)
])
def test_each_check_catches_a_wrong_claim(paper_scenario, base, controller, changes, cid):
    cert = _shifted(base["cert"][controller], **changes)
    checks, _ = _run_checks(paper_scenario, base, controller, certificate=cert)
    assert checks[cid].status == V.VIOLATED, checks[cid]


def test_eps_N_below_the_run_is_caught_along_the_run(paper_scenario, base):
    checks, _ = _run_checks(paper_scenario, base, "thm1")
    along = checks["assumption.eps_N"].worst["lhs"]
    cert = _shifted(base["cert"]["thm1"], eps_N=0.9 * along)
    checks, _ = _run_checks(paper_scenario, base, "thm1", certificate=cert)
    assert checks["assumption.eps_N"].status == V.VIOLATED
    assert "along the run: violated" in checks["assumption.eps_N"].detail


def test_negative_Delta_hat_Psi_is_caught(paper_scenario, base):
    run = base["thm2"]["run"]
    s = run.s.copy()
    s[-5:, 100:] *= -1                          # a doctored trajectory with Δ̂ < 0
    doctored = dataclasses.replace(run, s=s)
    checks, _ = _run_checks(paper_scenario, base, "thm2", run=doctored)
    assert checks["assumption.Delta_hat_Psi"].status == V.VIOLATED


def test_a_run_leaving_the_x_box_is_caught(paper_scenario, base):
    spec = dataclasses.replace(V._default_spec(paper_scenario), e0=np.array([0.49, 0.0]),
                               de0=np.array([1.49, 1.49]))
    run = V.integrate(fn=base["thm1"]["fn"], scenario=paper_scenario, design=base["design"],
                      spec=spec)
    checks, _ = _run_checks(paper_scenario, base, "thm1", run=run)
    assert checks["assumption.in_S"].status == V.VIOLATED
    assert "leaves the x-box" in checks["assumption.in_S"].detail


def test_closure_can_be_proved(paper_scenario, base):
    """With W = 0, a tiny δ and a small x(0) the promised region is a small ellipsoid."""
    cert = _shifted(base["cert"]["thm1"], W=np.zeros((9, 2)), delta=1e-6)
    spec = dataclasses.replace(V._default_spec(paper_scenario), e0=np.array([0.01, 0.0]),
                               de0=np.zeros(2))
    run = V.integrate(fn=base["thm1"]["fn"], scenario=paper_scenario, design=base["design"],
                      spec=spec)
    checks, numbers = _run_checks(paper_scenario, base, "thm1", certificate=cert, run=run)
    assert checks["closure"].status == V.PROVED
    assert numbers["closure"]["inside"]


def test_lam_min_Q_at_most_one_is_exit_2(paper_scenario, tmp_path):
    text = scenario_to_toml(paper_scenario).replace(
        "Q = [10.0, 10.0, 10.0, 10.0]   # diagonal", "Q = [0.5, 0.5, 0.5, 0.5]")
    path = tmp_path / "weak_q.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        V.verify(scenario=load_scenario(path), controllers=("thm1",), tighten=False,
                 log=lambda *_: None)
    assert info.value.field == "theorem1.Q" and "λ_min(Q) > 1" in str(info.value)
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "verify", "--scenario",
                           str(path), "--controller", "thm1", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Theorem 1 to apply" in proc.stderr


# --------------------------------------------------------------------------- Monte Carlo
def test_draws_are_per_run_and_in_range(paper_scenario):
    a = V.draw_runs(paper_scenario, 8, 5)
    b = V.draw_runs(paper_scenario, 3, 5)
    for x, y in zip(a, b, strict=False):       # run i does not depend on the number of runs
        assert np.array_equal(x.e0, y.e0) and np.array_equal(x.p, y.p)
    cfg = paper_scenario.verify
    for spec in a:
        assert all(iv.contains(v) for iv, v in zip(cfg.initial_e, spec.e0, strict=True))
        assert all(iv.contains(v) for iv, v in zip(cfg.disturbance, spec.d, strict=True))
        assert paper_scenario.uncertainty.contains(
            type(paper_scenario.robot_true).from_vector(spec.p))


@pytest.fixture(scope="module")
def small_scenario(paper_scenario):
    """The default scenario with 4096 Sobol points per scale of S (the Monte Carlo tests)."""
    return dataclasses.replace(paper_scenario, verify=dataclasses.replace(
        paper_scenario.verify, samples=4096))


@pytest.fixture(scope="module")
def monte_carlo_serial(small_scenario, paper_bounds):
    return V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8, seed=3,
                    workers=1, tighten=False, log=lambda *_: None)


def _without_wall(data: dict) -> dict:
    return {k: v for k, v in data.items() if k != "wall_times_s"}


def test_monte_carlo_has_no_violation(monte_carlo_serial):
    mc = monte_carlo_serial.data["controllers"]["thm1"]["monte_carlo"]
    assert mc["runs"] == 8 and mc["failed_runs"] == []
    paper = mc["paper"]
    assert all(n == 0 for n in paper["violations"].values()), paper["violations"]
    assert paper["inconclusive"]["closure"] == 8
    assert 1 < paper["tightness_ratio"]["min"] <= paper["tightness_ratio"]["max"]
    assert monte_carlo_serial.data["controllers"]["thm1"]["sample_set"]["run"] == 9 * 2001


@pytest.mark.slow
def test_monte_carlo_same_results_on_a_pool_and_on_dask(small_scenario, monte_carlo_serial):
    from distributed import LocalCluster

    pool = V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8, seed=3,
                    workers=2, tighten=False, log=lambda *_: None)
    assert _without_wall(pool.data) == _without_wall(monte_carlo_serial.data)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = V.verify(scenario=small_scenario, controllers=("thm1",), monte_carlo=8,
                        seed=3, scheduler=cluster.scheduler_address, tighten=False,
                        log=lambda *_: None)
    assert _without_wall(dask.data) == _without_wall(monte_carlo_serial.data)


# --------------------------------------------------------------------------- scenario rules
@pytest.mark.parametrize("key, value, field, rule", [
    ("x_box", "[0.5, -0.5, 1.5, 1.5]", "verify.x_box[1]", "must be positive"),
    ("x_box", "[0.1, 0.5, 1.5, 1.5]", "verify.x_box[0]", "must contain the initial error"),
    ("disturbance", "[[0.0, 0.5], [0.0, 1.0]]", "verify.disturbance[0]", "must contain 1.0"),
    ("disturbance", "[[1.0, 0.0], [0.0, 1.0]]", "verify.disturbance[0]", "lo <= hi"),
    ("initial_e", "[[-0.6, 0.3], [-0.3, 0.3]]", "verify.initial_e[0]", "inside x_box"),
    ("samples", "1000", "verify.samples", "power of two"),
    ("seed", "-1", "verify.seed", "must be an integer >= 0"),
    ("nsamples", "1", "verify.nsamples", "is not a known key"),
])
def test_verify_section_rules(paper_scenario, tmp_path, key, value, field, rule):
    lines = scenario_to_toml(paper_scenario).splitlines()
    start = lines.index("[verify]")
    for i in range(start + 1, len(lines)):
        if lines[i].split("=")[0].strip() == key:
            lines[i] = f"{key} = {value}"
            break
    else:
        lines.insert(start + 1, f"{key} = {value}")
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == field and rule in str(info.value)


# --------------------------------------------------------------------------- the command
def test_cli_help():
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "verify", "--help"],
                          capture_output=True, text=True, check=True)
    for option in ("--scenario", "--controller", "--monte-carlo", "--seed", "--scheduler",
                   "--out"):
        assert option in proc.stdout


@pytest.mark.parametrize("args, option", [
    (["--monte-carlo", "-1"], "--monte-carlo"), (["--fault", "nope"], "--fault"),
    (["--workers", "0"], "--workers"), (["--controller", "thm3"], "verify")])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, args, option):
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "verify", "--out",
                           str(tmp_path), *args], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and option in proc.stderr


@pytest.mark.slow
def test_cli_default_and_a_fault(tmp_path, small_scenario):
    """The command end to end (on the default scenario with a smaller S, for time)."""
    scenario = tmp_path / "small.toml"
    scenario.write_text(scenario_to_toml(small_scenario), encoding="utf-8")
    out = tmp_path / "v"
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "verify", "--scenario",
                           str(scenario), "--no-tighten", "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 3, proc.stderr
    assert "inconclusive" in proc.stdout and "closure" in proc.stdout
    data = json.loads((out / "verify.json").read_text())
    assert data["passed"] is False and data["exit_code"] == 3 and data["tightness_ratio"] > 1
    for name in ("verify.md", "figures/V_bound_thm1.png", "figures/x_bound_thm1.png",
                 "figures/V_bound_thm2.png", "figures/x_bound_thm2.png"):
        assert (out / name).is_file()
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "verify", "--scenario",
                           str(scenario), "--controller", "thm1", "--no-tighten", "--fault",
                           "m_nominal", "--out", str(tmp_path / "f")],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert "VIOLATED assumption.m" in proc.stdout


def test_a_failing_symbolic_lemma_breaks_the_proof(paper_scenario, base, monkeypatch):
    """The links proved by flnn_sym.lyapunov's lemmas fail when a lemma does (here a lemma
    checked with the dropped '− 1', which lyapunov reports as failing)."""
    from flnn_sym import lyapunov

    broken = {c.id: c for c in lyapunov.check_theorem1(drop_minus_one=True)}
    assert not broken["lyapunov.eq17_to_eq19"].passed
    monkeypatch.setattr(V, "_lemma_results", lambda theorem: broken)
    static = V.static_checks(base["cert"]["thm1"], scenario=paper_scenario,
                             design=base["design"], samples=base["samples"])
    assert static["chain.17_19"].status == V.VIOLATED
    assert "lyapunov.eq17_to_eq19" in static["chain.17_19"].detail
    assert static["chain.16_17"].status == V.PROVED
