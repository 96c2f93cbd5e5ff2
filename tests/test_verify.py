"""Tests of flnn_sym/verify/pipeline.py, results.py, output.py and `flnn-sym verify`: the
default verification of both theorems, its outputs, the command. (The checks, faults and
Monte Carlo have their own files, tests/test_verify_*.py.)"""

from __future__ import annotations

import dataclasses
import json

import pytest
from verify_helpers import SAMPLED_CHECKS, checks_by_id, default_report

from flnn_sym import verify as V
from flnn_sym.cli import main
from flnn_sym.scenario import ScenarioError, load_scenario, scenario_to_toml


@pytest.fixture(scope="module")
def report(paper_scenario, paper_bounds):
    """The default verification of both controllers, tightened."""
    return default_report(paper_scenario)


# --------------------------------------------------------------------------- the default
def test_default_verdicts_are_conclusive(report):
    """Theorem 1: proved that no certificate of its form closes; Theorem 2: proved (η holds
    for every x, so no box is needed). Nothing is inconclusive."""
    assert report.exit_code == 4
    assert report.data["exit_code"] == 4 and not report.data["passed"]
    assert not report.data["violated"]
    for controller in ("thm1", "thm2"):
        certs = report.data["controllers"][controller]["certificates"]
        assert set(certs) == ({"paper", "gamma", "spectral", "true arm", "Q+gamma"}
                              if controller == "thm1" else {"paper", "simulated arm", "Q"})
        for label, cert in certs.items():
            checks = checks_by_id(cert)
            for c in checks.values():
                if c["id"] == "assumption.horizon" and controller == "thm1":
                    # ε_N is proved on [0, T]: no limsup is claimed (moot: not certifiable)
                    assert c["status"] == V.INCONCLUSIVE and cert["claim"] != "ultimate bound"
                elif c["check"] <= 5:
                    assert c["status"] in (V.PROVED, V.SAMPLED), (controller, label, c)
            if controller == "thm1":
                assert checks["closure"]["status"] == V.NOT_CERTIFIABLE
                assert "not certifiable (proved)" in checks["closure"]["detail"]
                assert checks["closure"]["worst"]["ratio"] > 1
                scan = cert["constants"]["proof"]["certifiability"]
                assert scan["impossible"] and len(scan["scales"]) >= 4
                assert all(r["closes_impossible"] and r["b"] > 0 for r in scan["scales"])
                assert cert["verdict"] == V.NOT_CERTIFIABLE
                # ε_N is proved on S (branch and bound), and it is no sample maximum
                eps = cert["constants"]["proof"]["eps_N"]
                assert checks["assumption.eps_N"]["status"] == V.PROVED
                assert eps["status"] == V.PROVED and eps["upper"] >= eps["lower"] > 0
                assert cert["constants"]["eps_N"] >= eps["upper"]
                assert cert["constants"]["eps_N"] >= cert["constants"]["fit"]["eps_N"]
            else:
                assert checks["closure"]["status"] == V.PROVED
                assert checks["assumption.eta"]["status"] == V.PROVED
                assert cert["constants"]["proof"]["eta"]["domain"] == "t >= 0"
                assert cert["verdict"] == V.PROVED


def test_sampled_checks_are_never_reported_as_proved(report):
    for controller, entry in report.data["controllers"].items():
        for cert in entry["certificates"].values():
            for c in cert["checks"]:
                proved_eta = (controller == "thm2" and c["id"] in ("assumption.eta",
                                                                   "assumption.in_S")
                              or controller == "thm1" and c["id"] == "assumption.eps_N")
                if c["id"] in SAMPLED_CHECKS and not proved_eta:
                    assert c["status"] != V.PROVED, c
                if proved_eta:     # proved only by a decisive part, never by the samples
                    assert any(p["decisive"] and p["status"] == V.PROVED for p in c["parts"])
            checks = checks_by_id(cert)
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
            assert "margin" in c["worst"] or c["id"] in ("assumption.lam_min_Q",
                                                          "assumption.horizon")
    assert data["tightness_ratio"] == thm1["tightness_ratio"]
    assert thm1["tightness_ratio"] == pytest.approx(thm1["constants"]["x_bound"]
                                                    / thm1["observed_limsup_x"])
    json.dumps(data, allow_nan=False)


def test_the_typed_report_agrees_with_its_json(report):
    """The typed results are the source; verify.json is their as_dict()."""
    assert report.data == report.as_dict()
    thm1 = report.controller(V.Theorem.THM1)
    assert thm1.theorem is V.Theorem.THM1 and report.controller("thm2").theorem == "thm2"
    paper = thm1.certificate("paper")
    assert paper.verdict == report.data["controllers"]["thm1"]["certificates"]["paper"][
        "verdict"]
    assert [c.id for c in paper.checks] == [c["id"] for c in report.data["controllers"][
        "thm1"]["certificates"]["paper"]["checks"]]
    assert report.verdict == report.data["verdict"]
    lines = report.summary_lines()
    assert lines[-1] == f"verify: {report.data['verdict']} (exit 4)"
    assert lines[0].startswith("verify: thm1 [paper] (every arm of the uncertainty box): not "
                               "certifiable; no limsup is proved")
    assert "  NOT CERTIFIABLE closure (check 6): not certifiable (proved)" in "\n".join(lines)
    assert any(line.startswith("verify: thm2 [paper] (every arm of the uncertainty box): "
                               "proved; limsup ||x|| <= ") for line in lines)


def test_tightening_lowers_the_guaranteed_bound(report):
    rows = {r["certificate"]: r for r in report.data["controllers"]["thm1"]["tightness"]}
    assert rows["paper"]["gamma"] == 1.0
    assert rows["gamma"]["x_bound"] < rows["paper"]["x_bound"]
    assert rows["Q+gamma"]["x_bound"] < rows["gamma"]["x_bound"]
    # the sharper analysis of the same controller: the spectral ‖PB‖₂ in the ε-step
    assert rows["spectral"]["x_bound"] < rows["gamma"]["x_bound"]
    consts = {k: report.data["controllers"]["thm1"]["certificates"][k]["constants"]
              for k in ("paper", "spectral")}
    assert consts["spectral"]["PB_norm"] < consts["paper"]["PB_norm"]
    assert consts["spectral"]["eps_N"] == consts["paper"]["eps_N"]
    rows2 = {r["certificate"]: r for r in report.data["controllers"]["thm2"]["tightness"]}
    assert rows2["Q"]["x_bound"] < rows2["paper"]["x_bound"]
    for r in [*rows.values(), *rows2.values()]:
        assert r["tightness_ratio"] > 1          # the bound is sound and loose on this run


def test_shipped_proofs_cover_the_default_certificates(report):
    """Freshness of flnn_sym/proof/proved/: every ε_N of the default verification comes
    from a shipped proof (when this fails, S, the fit or the prover changed: run
    ``python tools/ship.py eps`` and commit the new entries)."""
    from flnn_sym.proof.store import SHIPPED

    shipped = [json.loads(p.read_text()) for p in sorted(SHIPPED.glob("eps-*.json"))]
    assert shipped
    for cv in report.controller(V.Theorem.THM1).certificates:
        proof = cv.certificate.proof["eps_N"]
        assert any(e["key"] == proof["key"] and e["W"] == proof["W_proved"] for e in shipped), \
            (cv.label, "stale shipped proofs: run python tools/ship.py eps")


def test_theorem1_fits_on_states_no_run_contributed(report):
    """The checks of ε along the runs use states held out from the fit of W."""
    counts = report.controller(V.Theorem.THM1).sample_counts
    assert counts.get("run", 0) == 0 and counts["total"] > 0
    assert report.controller(V.Theorem.THM2).sample_counts.get("run", 0) > 0


def test_outputs_are_deterministic(report, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    V.write_verify(report, out_dir=a)
    again = dataclasses.replace(report, wall_times={"total": -1.0})
    V.write_verify(again, out_dir=b)
    for name in ("verify.md", "figures/V_bound_thm1.png", "figures/x_bound_thm2.png"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    ja, jb = (json.loads((d / "verify.json").read_text()) for d in (a, b))
    assert jb["wall_times_s"] == {"total": -1.0}
    ja.pop("wall_times_s"), jb.pop("wall_times_s")
    assert ja == jb


def test_lam_min_Q_at_most_one_is_exit_2(paper_scenario, tmp_path, capsys):
    text = scenario_to_toml(paper_scenario).replace(
        "Q = [10.0, 10.0, 10.0, 10.0]   # diagonal", "Q = [0.5, 0.5, 0.5, 0.5]")
    path = tmp_path / "weak_q.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        V.verify(scenario=load_scenario(path), controllers=("thm1",), tighten=False,
                 log=lambda *_: None)
    assert info.value.field == "theorem1.Q" and "λ_min(Q) > 1" in str(info.value)
    code = main(["verify", "--scenario", str(path), "--controller", "thm1", "--out",
                 str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Theorem 1 to apply" in err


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
@pytest.mark.fast
def test_cli_help(capsys):
    assert main(["verify", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--scenario", "--controller", "--monte-carlo", "--seed", "--scheduler",
                   "--out"):
        assert option in out


@pytest.mark.fast
@pytest.mark.parametrize("args, option", [
    (["--monte-carlo", "-1"], "--monte-carlo"), (["--fault", "nope"], "--fault"),
    (["--workers", "0"], "--workers"), (["--controller", "thm3"], "verify")])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, args, option):
    code = main(["verify", "--out", str(tmp_path), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and option in err


@pytest.fixture(scope="module")
def small_scenario_file(paper_scenario, tmp_path_factory):
    """The default scenario with 4096 Sobol points per scale of S, as a file (for time)."""
    small = dataclasses.replace(paper_scenario, verify=dataclasses.replace(
        paper_scenario.verify, samples=4096))
    path = tmp_path_factory.mktemp("small") / "small.toml"
    path.write_text(scenario_to_toml(small), encoding="utf-8")
    return path


@pytest.mark.slow
def test_cli_end_to_end(tmp_path, small_scenario_file, capsys):
    """The command end to end, in-process (tests/test_cli.py runs it in a fresh interpreter)."""
    out = tmp_path / "v"
    code = main(["verify", "--scenario", str(small_scenario_file), "--no-tighten", "--out",
                 str(out)])
    stdout = capsys.readouterr().out
    assert code == 4
    assert "not certifiable" in stdout and "closure" in stdout
    assert stdout.splitlines()[-1].startswith(
        "verify: nothing is violated, but for a design the theorem guarantees nothing: it is "
        "proved that no certificate of its form keeps the bound's region inside the set S "
        "where its constants hold (not certifiable) (exit 4); wrote ")
    data = json.loads((out / "verify.json").read_text())
    assert data["passed"] is False and data["exit_code"] == 4 and data["tightness_ratio"] > 1
    for name in ("verify.md", "certificate.json", "figures/V_bound_thm1.png",
                 "figures/x_bound_thm1.png", "figures/V_bound_thm2.png",
                 "figures/x_bound_thm2.png"):
        assert (out / name).is_file()


@pytest.mark.slow
def test_cli_names_the_violated_check(tmp_path, small_scenario_file, capsys):
    code = main(["verify", "--scenario", str(small_scenario_file), "--controller", "thm2",
                 "--no-tighten", "--fault", "m_nominal", "--out", str(tmp_path / "f")])
    assert code == 1
    assert "VIOLATED assumption.m" in capsys.readouterr().out
