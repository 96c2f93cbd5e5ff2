"""Scenarios of arms other than the paper's: the [robot] section of a planar or URDF arm, its
validation, the packaged planar3 and spatial3, and the stages that run them."""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from flnn_sym.certify.inertia import inertia_bounds
from flnn_sym.cli import main
from flnn_sym.design.inertia_estimate import estimated_inertia_constants
from flnn_sym.model.base import ModelError
from flnn_sym.model.paper import paper_model
from flnn_sym.model.sources import robot_model, source_model
from flnn_sym.scenario import (
    PACKAGED,
    ScenarioError,
    load_scenario,
    packaged_scenario_path,
    scenario_from_toml,
    scenario_to_toml,
)
from flnn_sym.simulation.simulate import simulate

DATA = Path(packaged_scenario_path("planar3")).parent


def _edited(name: str, old: str, new: str, tmp_path: Path, count: int = 1) -> Path:
    text = packaged_scenario_path(name).read_text()
    assert old in text, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new, count))
    if name == "spatial3":
        (tmp_path / "robots").mkdir(exist_ok=True)
        shutil.copy(DATA / "robots" / "spatial3.urdf", tmp_path / "robots")
    return path


@pytest.mark.fast
@pytest.mark.parametrize("name", PACKAGED)
def test_packaged_scenarios_load_and_write_back(name):
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario_from_toml(scenario_to_toml(scenario)) == scenario
    model = robot_model(scenario)
    assert model.n == scenario.joints == len(scenario.trajectory.q_d)
    assert len(scenario.param_names()) == len(model.param_names)
    lo, hi = scenario.box()
    for p in (scenario.true_params(), scenario.nominal_params()):
        assert np.all(lo <= p) and np.all(p <= hi)


@pytest.mark.fast
def test_planar3_and_spatial3_are_three_joint_arms_of_their_sources():
    planar, spatial = load_scenario("planar3"), load_scenario("spatial3")
    assert (planar.robot.kind, planar.robot.links, planar.joints) == ("planar", 3, 3)
    assert planar.param_names()[:4] == ("m1", "l1", "lc1", "I1")
    assert spatial.robot.kind == "urdf" and spatial.joints == 3
    assert Path(spatial.robot.urdf).name == "spatial3.urdf"
    assert spatial.true_params().tolist() == [1.0] * 6          # the file itself
    assert spatial.nominal_params()[0] == 0.8


@pytest.mark.fast
@pytest.mark.parametrize(("name", "old", "new", "field"), [
    ("planar3", "links = 3", "links = 7", "robot.links"),
    ("planar3", "lc3 = 0.5\nI3 = 0.0\ng = 9.8\n\n# The nominal",
     "I3 = 0.0\ng = 9.8\n\n# The nominal", "robot.true"),
    ("planar3", "lc2 = 1.0\nI2 = 0.0\nm3 = 0.5", "lc2 = 1.5\nI2 = 0.0\nm3 = 0.5", "robot.true"),
    ("planar3", "lc3 = [0.5, 0.5]", "lc3 = [0.5, 0.6]", "robot.uncertainty"),
    ("planar3", "m3 = [0.25, 0.75]", "m3 = [0.3, 0.75]", "robot.uncertainty.m3"),
    ("planar3", 'q_d = ["cos(t)", "-sin(t)", "0.5*sin(2*t)"]', 'q_d = ["cos(t)", "-sin(t)"]',
     "trajectory.q_d"),
    ("planar3", "Q = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]", "Q = [10.0, 10.0, 10.0, 10.0]",
     "theorem1.Q"),
    ("planar3", "e = [0.3, -0.2, 0.1]", "e = [0.3, -0.2]", "initial.e"),
    ("planar3", "x_box = [0.5, 0.5, 0.5, 1.5, 1.5, 1.5]", "x_box = [0.5, 0.5, 1.5, 1.5]",
     "verify.x_box"),
    ("planar3", "neurons = 13", "neurons = 9", "flnn.input_weights"),
    ("planar3", "source = \"planar\"", "source = \"scara\"", "robot.source"),
    ("spatial3", 'urdf = "robots/spatial3.urdf"', 'urdf = "robots/none.urdf"', "robot"),
    ("spatial3", 'urdf = "robots/spatial3.urdf"',
     'urdf = "robots/spatial3.urdf"\njoints = ["no_such_joint"]', "robot"),
    ("spatial3", "m_scale_turret = [0.7, 1.3]", "m_scale_turret = [0.9, 1.3]",
     "robot.uncertainty.m_scale_turret"),
    ("spatial3", "m_scale_turret = [0.7, 1.3]", "m_scale_turret = [-0.1, 1.3]",
     "robot.uncertainty"),
    ("spatial3", "seed = 0", "seed = 0\n\n[sil]\nnoise_q = 0.001", "sil"),
])
def test_a_bad_robot_scenario_names_its_field(tmp_path, name, old, new, field):
    with pytest.raises(ScenarioError) as info:
        load_scenario(_edited(name, old, new, tmp_path))
    assert re.search(rf"field '{re.escape(field)}", str(info.value)), str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.fast
def test_a_urdf_changed_after_loading_is_refused(tmp_path):
    path = _edited("spatial3", "seed = 0", "seed = 0", tmp_path)
    scenario = load_scenario(path)
    urdf = Path(scenario.robot.urdf)
    urdf.write_text(urdf.read_text().replace("<robot", "<!-- edited -->\n<robot", 1))
    source_model.cache_clear()
    with pytest.raises(ModelError, match="changed since the scenario was loaded"):
        robot_model(scenario)


@pytest.mark.fast
def test_the_sampled_inertia_constants_are_close_to_the_proved_ones():
    """On the paper's arm, where c₀ and m are proved, the estimate lies within its margin
    and a bit: c₀ above the proved bound's attained value, m below λ_min(M⁻¹)."""
    scenario = load_scenario()
    c0, m = estimated_inertia_constants(paper_model(), *scenario.box())
    proved = inertia_bounds(scenario.uncertainty)
    assert proved.c0 * 0.98 <= c0 <= proved.c0 * 1.1
    assert proved.m * 0.9 <= m <= proved.m * 1.02


def test_a_planar3_run_is_the_same_compiled_and_by_cvodes():
    scenario = load_scenario("planar3")
    short = dataclasses.replace(scenario, simulation=dataclasses.replace(
        scenario.simulation, t_final=2.0))
    compiled = simulate(scenario=short, controller="thm2", backend="compiled")
    reference = simulate(scenario=short, controller="thm2", backend="cvodes")
    assert compiled.integrator["name"] == "csim" and reference.integrator["name"] == "cvodes"
    assert compiled.outputs["e"].shape == (3, 201)
    assert np.max(np.abs(compiled.outputs["e"] - reference.outputs["e"])) < 1e-6
    # the true arm is not the nominal one: a run with the nominal arm as plant differs
    other = simulate(scenario=short, controller="thm2", backend="cvodes",
                     p=short.nominal_params())
    assert np.max(np.abs(other.outputs["e"] - reference.outputs["e"])) > 1e-3


def test_the_commands_run_or_refuse_other_arms(tmp_path, capsys):
    assert main(["scenario", "list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in PACKAGED)
    assert main(["derive", "--scenario", "planar3", "--out", str(tmp_path / "d")]) == 0
    assert "planar.M_positive_definite" in (tmp_path / "d" / "checks.json").read_text()
    for command in (["verify", "--out", str(tmp_path / "v")], ["codegen", "--out",
                    str(tmp_path / "c")], ["tune", "--out", str(tmp_path / "t")]):
        capsys.readouterr()
        assert main([*command, "--scenario", "spatial3"]) == 2
        err = capsys.readouterr().err
        assert "--scenario" in err and "paper's two-link arm" in err and "\n" == err[-1]
        assert not (tmp_path / command[2].split("/")[-1]).exists()


def test_scenario_show_robot_prints_a_scenario_that_loads(tmp_path, capsys):
    urdf = DATA / "robots" / "arm7.urdf"
    assert main(["scenario", "show", "--robot", str(urdf)]) == 0
    text = capsys.readouterr().out
    scenario = scenario_from_toml(text)
    assert scenario.joints == 7 and scenario.flnn.neurons == 29
    assert main(["scenario", "show", "--robot", str(tmp_path / "none.urdf")]) == 2
    assert "--robot" in capsys.readouterr().err
