"""Tests of flnn_sym/tune/ and ``flnn-sym tune``: the files it writes, the independent
verification and re-check of the tuned design, infeasible limits, bad input.

The runs use a 2 s horizon of the default scenario and a budget of a few evaluations, so
that the whole module stays within seconds; the default run is measured in the README.
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from tolerances import EIGEN_BOUND_RTOL

from flnn_sym.cli import main
from flnn_sym.scenario import (
    ActuatorConfig,
    Gains,
    ScenarioError,
    load_scenario,
    scenario_from_toml,
    scenario_to_toml,
)
from flnn_sym.tune.designs import design_from_parameters
from flnn_sym.tune.evaluation import _Evaluator
from flnn_sym.tune.parameters import GAIN_RANGES, _paper_values
from flnn_sym.tune.result import write_tune
from flnn_sym.tune.search import tune

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SHORT_T_FINAL = 2.0
"""Horizon of the test scenarios [s]: the initial transient, where the torque peaks."""


@pytest.fixture(scope="module")
def short_scenario(paper_scenario):
    """The default scenario over 2 s (its limits: tau_max = 105 N m, 1 kHz)."""
    return dataclasses.replace(paper_scenario, simulation=dataclasses.replace(
        paper_scenario.simulation, t_final=SHORT_T_FINAL))


def _write(tmp_path, scenario, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(scenario_to_toml(scenario), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def tuned_run(short_scenario, tmp_path_factory):
    """One small-budget tune of Theorem 2, written to a directory."""
    out = tmp_path_factory.mktemp("tune")
    result = tune(scenario=short_scenario, budget=4, monte_carlo=1, levels=(1.0,),
                  rate_factors=(1.0,), front_designs=0, log=lambda line: None)
    write_tune(result, out_dir=out)
    return out, result


def test_tune_writes_files_within_limits(tuned_run, short_scenario):
    out, result = tuned_run
    for name in ("tuned.toml", "certificate.json", "tune.json", "tune.md",
                 "figures/pareto.png"):
        assert (out / name).is_file(), name
    tuned = load_scenario(out / "tuned.toml")
    assert tuned.name == f"{short_scenario.name}_tuned_thm2"
    data = json.loads((out / "tune.json").read_text(encoding="utf-8"))
    chosen = next(r for r in data["rows"] if r["design"] == data["summary"]["tuned"])
    limits = short_scenario.actuators.tau_max
    # the tuned design keeps the torque within tau_max, continuous and sampled at rate_hz
    assert all(p <= t for p, t in zip(chosen["peak_tau_continuous"], limits, strict=True))
    assert all(p <= t for p, t in zip(chosen["peak_tau_sampled"], limits, strict=True))
    assert chosen["sampled_deviation"] <= data["summary"]["sampled_e_tol"]
    # the table's bound (the search's floating-point objective) is the one the certificate of
    # the tuned scenario proves, whose eigenvalue bounds are moved outward
    proved = data["summary"]["certificate"]["x_bound"]
    assert proved >= chosen["guaranteed_x_bound"]
    assert chosen["guaranteed_x_bound"] == pytest.approx(proved, rel=EIGEN_BOUND_RTOL)
    assert "| design |" in (out / "tune.md").read_text(encoding="utf-8")


def test_tuned_scenario_verifies_and_certificate_rechecks(tuned_run):
    """verify reaches the verdict independently from the file, and check-certificate
    accepts the certificate tune wrote."""
    from flnn_sym.certify.recheck import check_certificate
    from flnn_sym.verify import verify

    out, result = tuned_run
    report = verify(scenario=load_scenario(out / "tuned.toml"), controllers=("thm2",),
                    tighten=False, workers=1, log=lambda line: None)
    assert report.exit_code == 0
    assert result.summary["verify"]["exit_code"] == report.exit_code
    document = json.loads((out / "certificate.json").read_text(encoding="utf-8"))
    assert check_certificate(document).exit_code == 0


def test_design_over_tau_max_is_rejected(short_scenario):
    """A design whose peak torque exceeds tau_max is not feasible (the paper design's Monte
    Carlo peak against a limit just below it)."""
    evaluator = _Evaluator(scenario=short_scenario, theorem="thm2", monte_carlo=1, seed=0)
    design, _ = design_from_parameters(short_scenario, _paper_values(short_scenario, "thm2"))
    runs = evaluator.runs(design)
    assert runs["ok"]
    peak = float(max(runs["peak_all"]))
    low = dataclasses.replace(short_scenario, actuators=ActuatorConfig(
        tau_max=(0.99 * peak, 0.99 * peak)))
    strict = _Evaluator(scenario=low, theorem="thm2", monte_carlo=1, seed=0)
    assert strict.utilisation(runs["peak_all"]) > 1.0
    assert evaluator.utilisation(runs["peak_all"]) <= 1.0


def test_infeasible_tau_max_exits_1_naming_the_limit(short_scenario, tmp_path, capsys):
    low = dataclasses.replace(short_scenario, actuators=ActuatorConfig(tau_max=(10.0, 200.0)))
    path = _write(tmp_path, low)
    code = main(["tune", "--scenario", str(path), "--budget", "3", "--monte-carlo", "0",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1
    assert "actuators.tau_max[0]" in err and "infeasible" in err
    assert not (tmp_path / "out" / "tuned.toml").exists()


@pytest.mark.fast
@pytest.mark.parametrize(("args", "option"), [
    (["--budget", "0"], "--budget"),
    (["--monte-carlo", "-1"], "--monte-carlo"),
    (["--seed", "-5"], "--seed"),
    (["--controller", "thm3"], "--controller"),
    (["--budget", "many"], "--budget"),
    # the gains are searched for Theorem 2 only
    (["--search-gains", "--controller", "thm1"], "--search-gains"),
    (["--gain-pairs", "6"], "--gain-pairs"),
    (["--search-gains", "--gain-pairs", "3"], "--gain-pairs"),
    (["--search-gains", "--gain-pairs", "few"], "--gain-pairs"),
])
def test_bad_cli_input_exits_2(args, option, tmp_path, capsys):
    assert main(["tune", *args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err


@pytest.mark.fast
def test_tune_without_tau_max_exits_2(paper_scenario, tmp_path, capsys):
    unlimited = dataclasses.replace(paper_scenario, actuators=ActuatorConfig())
    assert math.isinf(unlimited.actuators.tau_max[0])
    path = _write(tmp_path, unlimited)
    assert tomllib.loads(path.read_text(encoding="utf-8"))["actuators"]["tau_max"][0] == \
        math.inf
    assert main(["tune", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "tau_max" in capsys.readouterr().err


@pytest.fixture(scope="module")
def gains_run(short_scenario, tmp_path_factory):
    """One small-budget tune of Theorem 2 with the gains searched, written to a directory;
    not verified (the default run is). Four gain pairs (the fewest COBYLA allows) of four
    evaluations each, and a budget of 9 evaluations that ends the search after the second
    pair: η is proved twice (3–4 s each), nothing else is slow."""
    out = tmp_path_factory.mktemp("tune_gains")
    result = tune(scenario=short_scenario, budget=9, monte_carlo=1, levels=(1.0,),
                  rate_factors=(1.0,), front_designs=0, search_gains=True, gain_pairs=4,
                  verify_tuned=False, log=lambda line: None)
    write_tune(result, out_dir=out)
    return out, result


def test_gain_search_writes_the_tuned_gains(gains_run, short_scenario):
    """tuned.toml re-parses with gains other than the paper's, inside the searched range,
    and they are the gains of the design the table reports."""
    out, result = gains_run
    tuned = load_scenario(out / "tuned.toml")
    gains = (tuned.gains.kp, tuned.gains.kv)
    assert gains != (short_scenario.gains.kp, short_scenario.gains.kv)
    assert gains != (4.0, 16.0)
    for name, value in zip(("kp", "kv"), gains, strict=True):
        low, high = GAIN_RANGES[name]
        assert low <= value <= high
    data = json.loads((out / "tune.json").read_text(encoding="utf-8"))
    chosen = next(r for r in data["rows"] if r["design"] == data["summary"]["tuned"])
    assert (chosen["parameters"]["kp"], chosen["parameters"]["kv"]) == gains
    assert data["summary"]["gains"] == {"kp": gains[0], "kv": gains[1]}
    limits = short_scenario.actuators.tau_max
    assert all(p <= t for p, t in zip(chosen["peak_tau_sampled"], limits, strict=True))
    assert all(p <= t for p, t in zip(chosen["peak_tau_continuous"], limits, strict=True))
    # more than one gain pair was proved, and η's δ₂ differs between them
    proofs = data["summary"]["eta_proofs"]
    assert len({(e["kp"], e["kv"]) for e in proofs}) >= 2
    assert len({e["eta"][1] for e in proofs}) >= 2


def test_gain_search_bound_recomputed_from_the_file(gains_run, short_scenario):
    """The proved bound of the tuned gains, recomputed from tuned.toml alone (η proved again
    at its gains, P from its Q and gains), is the one tune reports, and it is not the bound
    the paper's gains give the same design."""
    from flnn_sym.certify.certificates import theorem2_certificate
    from flnn_sym.certify.eta_bound import prove_eta
    from flnn_sym.design.controller import controller_design

    out, result = gains_run
    tuned = load_scenario(out / "tuned.toml")
    eta = prove_eta(tuned, arms="box")
    cert = theorem2_certificate(design=controller_design(tuned),
                                Q=tuned.matrix("theorem1.Q"), fit=eta, label="recomputed")
    assert cert.x_bound == result.summary["certificate"]["x_bound"]
    assert list(eta.eta) == result.summary["eta"]
    chosen = next(r for r in result.rows if r["design"] == result.summary["tuned"])
    assert chosen["guaranteed_x_bound"] == pytest.approx(cert.x_bound, rel=EIGEN_BOUND_RTOL)
    # the same design at the paper's gains: another P and another η, another bound
    at_paper = dataclasses.replace(tuned, gains=short_scenario.gains)
    paper_cert = theorem2_certificate(design=controller_design(at_paper),
                                      Q=at_paper.matrix("theorem1.Q"),
                                      fit=prove_eta(at_paper, arms="box"), label="paper")
    assert paper_cert.x_bound != pytest.approx(cert.x_bound, rel=EIGEN_BOUND_RTOL)


@pytest.mark.fast
@pytest.mark.parametrize(("gains", "field"), [
    ({"kv": 0.0}, "gains.kv"),
    ({"kv": -16.0}, "gains.kv"),
    ({"kp": math.nan}, "gains.kp"),
    ({"kp": math.inf}, "gains.kp"),
    # positive, but P of AᵀP + PA = −Q (Q = 10 I) leaves the exact residual 1.25e-9
    ({"kp": 4.0, "kv": 1e-8}, "gains"),
    # the gains are fine, but κ·cond(Q) exceeds LYAPUNOV_CONDITION_MAX
    ({"joint_weight": 1e9}, "theorem1.Q"),
])
def test_wrong_gain_is_rejected_naming_the_field(paper_scenario, gains, field):
    values = _paper_values(paper_scenario, "thm2") | gains
    with pytest.raises(ScenarioError) as caught:
        design_from_parameters(paper_scenario, values)
    assert caught.value.field == field
    assert f"'{field}'" in str(caught.value)


@pytest.mark.fast
def test_gain_search_is_for_theorem_2_only(paper_scenario):
    with pytest.raises(ValueError, match="Theorem 2 only"):
        tune(scenario=paper_scenario, theorem="thm1", search_gains=True)
    with pytest.raises(ValueError, match="gain_pairs"):
        tune(scenario=paper_scenario, search_gains=True, gain_pairs=3)


@pytest.mark.fast
@pytest.mark.parametrize(("kp", "kv", "accepted"), [
    (400.0, 40.0, True),     # κ = 2035 > GAIN_CONDITION_MAX, residual 4.3e-14
    (400.0, 2.0, True),      # κ = 4.0e4, residual 2.7e-14
    (4.0, 1e-8, False),      # exact residual 1.25e-9 > LYAP_RTOL
])
def test_tune_judges_the_gains_by_the_scenarios_rule(paper_scenario, kp, kv, accepted):
    """A design's gains pass exactly when the scenario with them loads: the search and the
    scenario apply one Lyapunov rule, so ill-conditioned gains whose P the scenario accepts
    are searched too, and every design the search keeps loads as tuned.toml."""
    as_scenario = dataclasses.replace(paper_scenario, gains=Gains(kp=kp, kv=kv))
    try:
        scenario_from_toml(scenario_to_toml(as_scenario))
        loads = True
    except ScenarioError as exc:
        assert exc.field == "gains"
        loads = False
    values = _paper_values(paper_scenario, "thm2") | {"kp": kp, "kv": kv}
    try:
        design, _ = design_from_parameters(paper_scenario, values)
        designed = True
    except ScenarioError as exc:
        assert exc.field == "gains"
        designed = False
    assert loads == designed == accepted
    if designed:
        assert (design.kp, design.kv) == (kp, kv)
