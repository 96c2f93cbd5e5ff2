"""Tests of flnn_sym/sil/: the [sil] section, the plant and its check, the C library in the
loop against MuJoCo, the effects, the sweep (in-process, pool, Dask), the files, the command,
the bench entry and the report section.

Runs are short (2 s of simulated time) except one full-horizon check of the agreement with
the library's own sampled loop."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from tolerances import (
    SIL_AGREEMENT_RTOL,
    SIL_FLOAT_E_RTOL,
    SIL_NOISE_STD_RTOL,
    SIL_PLANT_RTOL,
)

from flnn_sym.cli import main
from flnn_sym.codegen import STATUS_TABLE
from flnn_sym.files import json_text
from flnn_sym.scenario import ScenarioError, SilConfig, scenario_from_toml, scenario_to_toml

if importlib.util.find_spec("mujoco") is None:     # the test extra installs it
    if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
        raise RuntimeError("MuJoCo is required under CI=true: pip install '.[test]'")
    pytest.skip("needs MuJoCo: pip install '.[test]'", allow_module_level=True)

from flnn_sym import sil as S

pytestmark = pytest.mark.needs("gcc")

SHORT = 2.0
"""Horizon of the short runs [s]."""


def _with(scenario, **simulation):
    return dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation,
                                                                        **simulation))


@pytest.fixture(scope="module")
def short(paper_scenario):
    """The default scenario over 2 s."""
    return _with(paper_scenario, t_final=SHORT)


@pytest.fixture(scope="module")
def timing(short):
    return S.loop_timing(sil=short.sil, rate_hz=short.deployment.rate_hz, t_final=SHORT)


@pytest.fixture(scope="module")
def libraries(short, tmp_path_factory):
    """The short scenario's library per controller, built and loaded once."""
    out = {}
    for controller in ("thm1", "thm2"):
        built = S.build_controller_library(scenario=short, controller=controller,
                                           directory=tmp_path_factory.mktemp(controller))
        out[controller] = (built, S.ControllerLibrary(built.shared, built.prefix))
    return out


def _plant(scenario, timing, **sil):
    config = dataclasses.replace(scenario.sil, **sil)
    return S.build_plant(S.arm_source(scenario), sil=config, timestep=timing.timestep)


def _run(scenario, timing, libraries, controller="thm2", plant=None, **sil):
    scenario = dataclasses.replace(scenario, sil=dataclasses.replace(scenario.sil, **sil))
    plant = plant or S.build_plant(S.arm_source(scenario), sil=scenario.sil,
                                   timestep=timing.timestep)
    return S.run_loop(scenario=scenario, controller=controller,
                      library=libraries[controller][1], plant=plant, timing=timing)


def _toml(scenario, sil_text: str = "") -> str:
    return scenario_to_toml(scenario) + (f"\n[sil]\n{sil_text}\n" if sil_text else "")


@pytest.fixture
def cli(capsys):
    def run(*args):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err
    return run


# --------------------------------------------------------------------------- [sil] section
@pytest.mark.fast
def test_sil_section_is_off_by_default_and_round_trips(paper_scenario):
    assert paper_scenario.sil == SilConfig()
    assert S.effects_on(paper_scenario.sil) == []
    assert "[sil]" not in scenario_to_toml(paper_scenario)   # other scenarios' text unchanged
    text = _toml(paper_scenario, "damping = [0.5, 0.25]\nfriction = [1.0, 0.0]\n"
                                 "armature = [0.1, 0.2]\nnoise_q = [1e-4, 2e-4]\n"
                                 "noise_dq = [1e-3, 0.0]\nseed = 7\ndelay = 3\n"
                                 "tau_max = [inf, 40.0]\nintegrator = \"implicitfast\"\n"
                                 "timestep = 1e-4")
    scenario = scenario_from_toml(text)
    assert scenario.sil == SilConfig(damping=(0.5, 0.25), friction=(1.0, 0.0),
                                     armature=(0.1, 0.2), noise_q=(1e-4, 2e-4),
                                     noise_dq=(1e-3, 0.0), seed=7, delay=3,
                                     tau_max=(math.inf, 40.0), integrator="implicitfast",
                                     timestep=1e-4)
    assert scenario_from_toml(scenario_to_toml(scenario)) == scenario
    assert S.effects_on(scenario.sil) == ["damping", "friction", "armature", "noise", "delay",
                                          "tau_max"]


@pytest.mark.fast
@pytest.mark.parametrize("text, field", [
    ("damping = [-0.1, 0.0]", "sil.damping[0]"),
    ("friction = [0.0, -1e-9]", "sil.friction[1]"),
    ("armature = [1e300, 0.0]", "sil.armature[0]"),
    ("noise_q = [0.1]", "sil.noise_q"),
    ("noise_dq = [nan, 0.0]", "sil.noise_dq[0]"),
    ("viscosity = 1.0", "sil.viscosity"),
    ("delay = 20000", "sil.delay"),
    ("delay = -1", "sil.delay"),
    ("delay = 1.5", "sil.delay"),
    ("seed = true", "sil.seed"),
    ("tau_max = [0.0, 10.0]", "sil.tau_max[0]"),
    ("integrator = \"rk4\"", "sil.integrator"),
    ("timestep = 0.1", "sil.timestep"),
    ("timestep = 0.0", "sil.timestep"),
])
def test_sil_section_rejects_bad_fields(paper_scenario, text, field):
    with pytest.raises(ScenarioError) as info:
        scenario_from_toml(_toml(paper_scenario, text))
    assert info.value.field == field and "\n" not in str(info.value)


@pytest.mark.fast
def test_loop_timing(paper_scenario):
    timing = S.loop_timing(sil=paper_scenario.sil, rate_hz=1000.0, t_final=20.0)
    assert (timing.samples, timing.substeps) == (20000, 4)
    assert timing.timestep == pytest.approx(2.5e-4, rel=1e-15)
    odd = S.loop_timing(sil=SilConfig(timestep=3e-4), rate_hz=1000.0, t_final=1.0)
    assert odd.substeps == 4 and odd.timestep <= 3e-4   # the step divides the period
    with pytest.raises(S.SilError, match="shorter than the run"):
        S.loop_timing(sil=SilConfig(delay=100), rate_hz=100.0, t_final=1.0)
    with pytest.raises(S.SilError, match="rate_hz"):
        S.loop_timing(sil=SilConfig(), rate_hz=math.nan, t_final=1.0)


# --------------------------------------------------------------------------- bad input
@pytest.mark.fast
def test_bad_input_is_one_line_and_exit_2(cli, paper_scenario, tmp_path):
    scenario = tmp_path / "s.toml"
    cases = [
        (_toml(paper_scenario, "damping = [-1.0, 0.0]"), (), "sil.damping[0]"),
        (_toml(paper_scenario, "stiction = 1.0"), (), "sil.stiction"),
        (_toml(paper_scenario, "delay = 20000"), (), "sil.delay"),
        # valid at the scenario's 1 kHz, longer than the run at 100 Hz
        (_toml(paper_scenario, "delay = 5000"), ("--rate-hz", "100"), "sil.delay"),
        (_toml(paper_scenario), ("--rate-hz", "0"), "--rate-hz"),
        (_toml(paper_scenario), ("--grid", "0,1"), "--grid"),
        (_toml(paper_scenario), ("--sweep", "delay", "--grid", "0,-1"), "--grid"),
        (_toml(paper_scenario), ("--sweep", "delay", "--grid", "0,1.5"), "--grid"),
        (_toml(paper_scenario), ("--sweep", "noise", "--grid", "a,b"), "--grid"),
        (_toml(paper_scenario), ("--sweep", "delay", "--workers", "0"), "--workers"),
        (_toml(paper_scenario), ("--sweep", "delay", "--grid", "20000"), "sil.delay"),
        (_toml(paper_scenario), ("--tau-max", "5,-1"), "--tau-max"),
    ]
    for text, options, field in cases:
        scenario.write_text(text)
        out = tmp_path / "out"
        code, stdout, stderr = cli("sil", "--scenario", scenario, "--out", out, *options)
        assert code == 2, (options, stderr)
        assert stderr.count("\n") == 1 and field in stderr and "Traceback" not in stderr
        assert not out.exists()                  # nothing written


@pytest.mark.fast
def test_missing_mujoco_is_one_line_and_exit_2(tmp_path):
    code = ("import sys; sys.modules['mujoco'] = None\n"      # import mujoco -> ImportError
            "from flnn_sym.cli import main\n"
            f"sys.exit(main(['sil', '--out', {str(tmp_path / 'out')!r}]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "pip install" in proc.stderr
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- the plant
@pytest.mark.fast
def test_link_inertias_are_exact_and_physical(paper_scenario):
    arm = dataclasses.replace(paper_scenario.robot_true, I1=0.05, I2=0.0)
    (x1, y1, z1), (x2, y2, z2) = S.link_inertias(arm)
    assert z1 == 0.05 and y1 == z1                       # the moment about the joint axis
    assert 0 < z2 <= 1e-13 * arm.m2 * arm.l2**2 + 1e-14   # a point mass: the floor only
    for a, b, c in ((x1, y1, z1), (x2, y2, z2)):          # a rigid body's triangle inequality
        assert a + b >= c and b + c >= a and a + c >= b and min(a, b, c) > 0


def test_plant_agrees_with_the_derived_model(short, timing):
    check = S.check_plant(_plant(short, timing), short.robot_true, states=64)
    assert check.passed and check.states == 64
    for value in (check.M_rel, check.bias_rel, check.G_rel):
        assert value <= SIL_PLANT_RTOL
    # armature and damping enter as modelled: M + diag(a), passive torque -b dq
    effects = dict(damping=(0.7, 0.3), friction=(1.5, 0.5), armature=(0.2, 0.1),
                   tau_max=(30.0, math.inf))
    plant = _plant(short, timing, **effects)
    check = S.check_plant(plant, short.robot_true, states=16)
    assert check.passed and check.passive_rel <= SIL_PLANT_RTOL
    model = plant.model
    assert list(model.dof_frictionloss[plant.dof]) == [1.5, 0.5]
    assert list(model.dof_armature[plant.dof]) == [0.2, 0.1]
    assert list(model.actuator_forcerange[plant.actuators[0]]) == [-30.0, 30.0]
    assert not model.actuator_forcelimited[plant.actuators[1]]


@pytest.mark.parametrize("wrong", ["mass", "centre_of_mass", "gravity", "axis", "armature",
                                   "damping"])
def test_plant_check_catches_a_wrong_model(short, timing, wrong):
    source = S.arm_source(short)
    sil = short.sil
    arm = short.robot_true
    if wrong == "mass":
        source = dataclasses.replace(source, text=S.two_link_mjcf(
            dataclasses.replace(arm, m2=arm.m2 * 1.001), scenario="wrong"))
    elif wrong == "centre_of_mass":
        source = dataclasses.replace(source, text=S.two_link_mjcf(
            dataclasses.replace(arm, lc1=0.99 * arm.lc1), scenario="wrong"))
    elif wrong == "gravity":
        source = dataclasses.replace(source, gravity=(0.0, arm.g, 0.0))
    elif wrong == "axis":
        source = dataclasses.replace(source, text=source.text.replace(
            'name="joint2" type="hinge" axis="0 0 1"', 'name="joint2" type="hinge" axis="0 1 0"'))
    plant = S.build_plant(source, sil=sil, timestep=timing.timestep)
    if wrong == "armature":     # the model has one, the check is told of none
        plant = dataclasses.replace(_plant(short, timing, armature=(0.01, 0.0)), sil=sil)
    elif wrong == "damping":
        plant = dataclasses.replace(_plant(short, timing, damping=(0.01, 0.0)), sil=sil)
    check = S.check_plant(plant, arm, states=16)
    assert not check.passed


def test_a_urdf_source_slots_in(short, timing):
    """The same plant builder and check over a URDF of a planar arm (MuJoCo reads URDF)."""
    arm = dataclasses.replace(short.robot_true, m1=1.2, m2=0.9, l1=0.8, l2=0.6, lc1=0.4,
                              lc2=0.3, I1=0.064, I2=0.027, g=9.81)

    def link(name, lc, m, inertia):
        return (f'<link name="{name}"><inertial><origin xyz="{lc} 0 0"/><mass value="{m}"/>'
                f'<inertia ixx="1e-9" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" '
                f'iyz="0"/></inertial></link>')

    urdf = ('<robot name="planar"><link name="base"/>' + link("l1", arm.lc1, arm.m1, arm.I1)
            + link("l2", arm.lc2, arm.m2, arm.I2)
            + '<joint name="shoulder" type="continuous"><parent link="base"/>'
              '<child link="l1"/><axis xyz="0 0 1"/></joint>'
              '<joint name="elbow" type="continuous"><parent link="l1"/><child link="l2"/>'
              f'<origin xyz="{arm.l1} 0 0"/><axis xyz="0 0 1"/></joint></robot>')
    source = S.ArmSource(kind="urdf", text=urdf, joints=("shoulder", "elbow"),
                         gravity=(0.0, -arm.g, 0.0), origin="a URDF")
    plant = S.build_plant(source, sil=SilConfig(damping=(0.1, 0.2)), timestep=timing.timestep)
    assert S.check_plant(plant, arm, states=16).passed
    assert not S.check_plant(plant, dataclasses.replace(arm, lc2=0.31), states=16).passed
    with pytest.raises(S.SilError, match="no joint 'wrist'"):
        S.build_plant(dataclasses.replace(source, joints=("shoulder", "wrist")),
                      sil=SilConfig(), timestep=timing.timestep)


# --------------------------------------------------------------------------- the loop
@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_loop_agrees_with_the_own_sampled_loop(short, timing, libraries, controller):
    built, _ = libraries[controller]
    reference = S.own_sampled_loop(built, rate_hz=timing.rate_hz)
    run = _run(short, timing, libraries, controller)
    assert run.diverged is None and run.t.size == timing.samples + 1
    assert set(run.statuses()["torque"]) == {"OK"} and set(run.statuses()["step"]) == {"OK"}
    cmp = S.compare_runs(run, reference)
    assert cmp["late_max_rel"] <= SIL_AGREEMENT_RTOL and cmp["rms_rel"] <= SIL_AGREEMENT_RTOL
    assert cmp["agrees"]
    # the comparison catches an arm 5 % heavier than the controller's own loop simulates
    heavy = dataclasses.replace(S.arm_source(short), text=S.two_link_mjcf(
        dataclasses.replace(short.robot_true, m2=1.05 * short.robot_true.m2), scenario="x"))
    plant = S.build_plant(heavy, sil=short.sil, timestep=timing.timestep)
    assert not S.compare_runs(_run(short, timing, libraries, controller, plant=plant),
                              reference)["agrees"]


@pytest.mark.slow
def test_sil_over_the_full_horizon_agrees_with_the_own_sampled_loop(paper_scenario):
    """The one 20 s run: the whole command's result at the scenario's 1 kHz."""
    result = S.sil(scenario=paper_scenario, controller="thm2")
    cmp = result.comparison
    assert cmp["samples"] == 20001
    assert cmp["late_max_rel"] <= SIL_AGREEMENT_RTOL and cmp["rms_rel"] <= SIL_AGREEMENT_RTOL
    assert result.plant_check.passed and result.exit_code == 0
    summary = result.summary()
    assert summary["statuses"]["torque"] == {"OK": 20000}
    assert summary["integrator"] == "RK4" and summary["substeps"] == 4
    # the continuous loop is close too (the zero-order hold at 1 kHz, not a different plant)
    continuous = summary["continuous"]["late_max_abs_e"]
    assert abs(summary["late_max_abs_e"] - continuous) <= 0.05 * continuous


def test_effects_enter_as_stated(short, timing, libraries):
    tau_max = (15.0, 10.0)
    run = _run(short, timing, libraries, tau_max=tau_max)
    limit = np.array(tau_max)[:, None]
    assert np.array_equal(run.tau_applied, np.clip(run.tau_command, -limit, limit))
    over = (np.abs(run.tau_command) > limit).any(axis=0)
    assert over.any() and run.summary(tau_max)["saturated_fraction"] == over.mean()

    k = 3
    run = _run(short, timing, libraries, delay=k)
    assert np.array_equal(run.q_measured[:, k:], run.q[:, :-1 - k])
    assert np.array_equal(run.dq_measured[:, :k], np.repeat(run.dq[:, :1], k, axis=1))

    sigma = (1e-3, 2e-3)
    run = _run(short, timing, libraries, noise_q=sigma, noise_dq=(0.0, 0.0), seed=5)
    noise = run.q_measured - run.q[:, :-1]
    for j in range(2):
        assert abs(noise[j].std() / sigma[j] - 1) <= SIL_NOISE_STD_RTOL
        assert abs(noise[j].mean()) <= 5 * sigma[j] / math.sqrt(noise.shape[1])
    assert np.array_equal(run.dq_measured, run.dq[:, :-1])
    again = _run(short, timing, libraries, noise_q=sigma, noise_dq=(0.0, 0.0), seed=5)
    other = _run(short, timing, libraries, noise_q=sigma, noise_dq=(0.0, 0.0), seed=6)
    assert np.array_equal(again.e, run.e) and not np.array_equal(other.e, run.e)


def test_faults_and_divergence_are_reported(short, timing, libraries):
    # angles beyond the library's signal limit: the first torque call is refused and the
    # fault latches, so every later one is refused too
    run = _run(short, timing, libraries, noise_q=(1e6, 1e6))
    texts = {code.name: code.text for code in STATUS_TABLE}
    statuses = run.statuses()
    assert statuses["torque"] == {"ERR_INPUT_RANGE": 1,
                                  "ERR_FAULT_LATCHED": timing.samples - 1}
    for name in statuses["step"]:
        assert statuses["texts"][name] == texts[name]               # the C's own texts
    assert np.all(run.tau_command == 0.0)
    summary = run.summary(short.sil.tau_max)
    assert summary["faults"] == timing.samples and summary["first_fault"]["t"] == 0.0
    # five samples of delay destabilise the Theorem 2 loop at 1 kHz: stopped, reported
    run = _run(short, timing, libraries, delay=5)
    assert run.diverged is not None and "x_max" in run.diverged
    summary = run.summary(short.sil.tau_max)
    assert summary["late_max_abs_e"] is None and summary["samples"] < timing.samples
    json_text(summary)                               # finite numbers only: valid JSON
    # an extreme (finite) damping makes the explicit integrator blow up at once: caught
    run = _run(short, timing, libraries, damping=(1e12, 1e12))
    assert "non-finite" in run.diverged and run.engine_warnings
    summary = run.summary(short.sil.tau_max)
    assert summary["samples"] == 0 and summary["peak_tau_applied"] is None
    assert np.all(np.isfinite(run.e)) and json_text(summary)
    with pytest.raises(S.SilError, match="built for thm2"):
        S.sil(scenario=short, controller="thm1", library=libraries["thm2"][0])


@pytest.mark.slow
def test_float_library_runs_and_agrees(short):
    result = S.sil(scenario=short, controller="thm2", real="float", continuous=False)
    assert result.library["real"] == "float" and result.run.summary((math.inf,) * 2)[
        "faults"] == 0
    cmp = result.comparison
    assert cmp["late_max_rel"] <= SIL_FLOAT_E_RTOL and cmp["rms_rel"] <= SIL_FLOAT_E_RTOL


# --------------------------------------------------------------------------- command, files
def test_command_writes_the_run(cli, short, tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(_toml(short))
    out = tmp_path / "out"
    code, stdout, stderr = cli("sil", "--scenario", scenario, "--controller", "thm1",
                               "--out", out)
    assert code == 0, stderr
    assert "plant check" in stdout and "agrees with the library's own sampled loop" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["generator"] == "flnn-sym sil" and summary["controller"] == "thm1"
    for key in ("late_max_abs_e", "rms_e_late", "peak_tau_applied", "saturated_fraction",
                "statuses", "plant_check", "own_sampled_loop", "continuous"):
        assert key in summary
    assert summary["statuses"]["torque"] == {"OK": 2000}
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",") == list(S.CSV_COLUMNS) and len(lines) == 2002
    row = lines[1].split(",")
    assert float(row[5]) == pytest.approx(short.initial.e[0], abs=1e-12)   # e1(0)
    assert lines[-1].split(",")[S.CSV_COLUMNS.index("tau1_command")] == ""
    for name in ("errors.png", "torques.png", "difference.png"):
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<mujoco" in (out / "plant.xml").read_text()
    assert 'diaginertia' in (out / "arm.xml").read_text()


def test_command_sweep_writes_the_table(cli, short, tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(_toml(_with(short, t_final=1.0)))
    out = tmp_path / "sweep"
    code, stdout, stderr = cli("sil", "--scenario", scenario, "--sweep", "friction",
                               "--grid", "0,3", "--workers", "1", "--out", out)
    assert code == 0, stderr
    data = json.loads((out / "sweep.json").read_text())
    assert [row["value"] for row in data["rows"]] == [0.0, 3.0]
    late = [row["late_max_abs_e"] for row in data["rows"]]
    assert late[0] != late[1]                         # 3 N m of dry friction shows
    assert (out / "sweep.md").read_text().count("\n| ") == 3        # header and two rows
    assert len((out / "sweep.csv").read_text().splitlines()) == 3
    assert (out / "figures" / "sweep_friction.png").exists()


@pytest.mark.slow
def test_sweep_is_the_same_in_process_on_a_pool_and_on_dask(short):
    from distributed import LocalCluster

    scenario = _with(short, t_final=1.0)
    kw = dict(scenario=scenario, effect="delay", grid=(0, 2, 6))
    serial = S.sweep(**kw, workers=1)
    pool = S.sweep(**kw, workers=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster:
        dask = S.sweep(**kw, scheduler=cluster.scheduler_address)
    assert serial.as_dict() == pool.as_dict() == dask.as_dict()
    rows = serial.rows
    assert rows[0]["diverged"] is None and rows[-1]["diverged"] is not None


# --------------------------------------------------------------------------- bench, report
def test_bench_entry_schema(short):
    entry = S.bench_loop(scenario=short, runs=1, t_final=0.5)
    assert {"name", "value", "unit", "baseline", "baseline_value", "ratio"} <= set(entry)
    assert entry["name"] == "sil_loop" and entry["periods"] == 500
    assert entry["ratio"] == entry["baseline_value"] / entry["value"]
    assert entry["overhead_per_period_us"] == pytest.approx(
        1e6 * (entry["value"] - entry["baseline_value"]) / 500)
    assert isinstance(entry["meets_target"], bool) and entry["diverged"] is None


@pytest.mark.slow
def test_report_section(short, tmp_path, monkeypatch):
    from flnn_sym.derivation.document import Heading, Paragraph
    from flnn_sym.sil import section

    blocks, results = S.sil_section(_with(short, t_final=1.0), build=tmp_path)
    assert isinstance(blocks[0], Heading) and S.section.SECTION_TITLE in blocks[0].text
    assert results["run"] and (tmp_path / "figures" / "sil_errors_thm2.png").exists()
    for controller in ("thm1", "thm2"):
        assert results[controller]["own_sampled_loop"]["agrees"]
        assert results[controller]["plant_check"]["passed"]
    assert [row["effect"] for row in results["effects"]] == [e for e, _ in
                                                             section.REPORT_EFFECTS]
    json_text(results)

    def missing():
        raise S.SilUnavailable("ModuleNotFoundError: No module named 'mujoco'")

    monkeypatch.setattr(section, "require_mujoco", missing)
    blocks, results = S.sil_section(short, build=tmp_path)
    assert not results["run"] and isinstance(blocks[1], Paragraph)
    assert "pip install" in blocks[1].parts[0]
