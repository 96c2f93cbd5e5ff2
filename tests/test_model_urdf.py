"""URDF arms (flnn_sym.model.urdf): agreement with Pinocchio, the parameter scales, bad files,
the checks of the derivation document and the interval evaluation of SX functions."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from flnn_sym.certify.inertia import Extreme, InertiaBounds
from flnn_sym.certify.urdf_inertia import eigen_bounds, urdf_inertia_bounds
from flnn_sym.derivation.urdf_document import urdf_stage
from flnn_sym.model.base import ModelError, RobotModel, model_functions_from
from flnn_sym.model.urdf import christoffel, read_urdf_chain, robot_path, urdf_model
from flnn_sym.model.urdf_checks import (
    check_against_pinocchio,
    check_coriolis_template,
    check_inertia_bounds,
    check_linear_in_params,
    check_mass_properties,
    check_skew_sampled,
    check_symmetric,
)
from flnn_sym.proof.sx_intervals import evaluate_sx_intervals


@pytest.fixture(scope="module")
def spatial3():
    return urdf_model(robot_path("spatial3"))


@pytest.fixture(scope="module")
def arm7():
    return urdf_model(robot_path("arm7"))


def _pinocchio_mcg(path, q, dq, gravity=(0.0, 0.0, -9.81)):
    model = pin.buildModelFromUrdf(str(path))
    model.gravity.linear = np.asarray(gravity)
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, dq)
    G = pin.computeGeneralizedGravity(model, data, q)
    return M, C, G


def _ours(model, q, dq, p=None):
    p = model.default_params if p is None else p
    f = model.functions
    return (np.asarray(f.M(q, p)), np.asarray(f.C(q, dq, p)),
            np.asarray(f.G(q, p)).reshape(-1))


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


# --------------------------------------------------------------------------- Pinocchio
@pytest.mark.fast
def test_spatial3_agrees_with_pinocchio(spatial3):
    check = check_against_pinocchio(spatial3, robot_path("spatial3"))
    assert check.passed, check.detail
    assert spatial3.n == 3 and spatial3.configuration == (1, 2)
    assert spatial3.joint_types == ("revolute",) * 3


def test_arm7_agrees_with_pinocchio(arm7):
    check = check_against_pinocchio(arm7, robot_path("arm7"), samples=4)
    assert check.passed, check.detail
    assert arm7.configuration == (1, 2, 3, 4, 5, 6)       # M never depends on q1


def test_pinocchio_check_catches_a_different_arm(spatial3, tmp_path):
    text = robot_path("spatial3").read_text().replace('<mass value="2.3"/>',
                                                     '<mass value="2.4"/>')
    other = tmp_path / "other.urdf"
    other.write_text(text)
    check = check_against_pinocchio(spatial3, other, samples=2)
    assert not check.passed


def _scaled_urdf(tmp_path, links, *, mass=1.0, inertia=1.0):
    """The spatial arm with the masses (inertias) of ``links`` multiplied."""
    root = ET.parse(robot_path("spatial3")).getroot()
    for link in root.findall("link"):
        if link.get("name") in links:
            m = link.find("inertial/mass")
            m.set("value", repr(float(m.get("value")) * mass))
            el = link.find("inertial/inertia")
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                el.set(key, repr(float(el.get(key)) * inertia))
    path = tmp_path / "scaled.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


@pytest.mark.fast
def test_mass_scale_is_pinocchio_with_that_mass_doubled(spatial3, tmp_path):
    # body 2 (upper_arm): its mass doubled in the file
    path = _scaled_urdf(tmp_path, {"upper_arm"}, mass=2.0)
    p = np.ones(6)
    p[2] = 2.0
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, dq = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        ours, theirs = _ours(spatial3, q, dq, p), _pinocchio_mcg(path, q, dq)
        for a, b in zip(ours, theirs, strict=True):
            assert _rel(a, b) < 1e-10
    # and the default parameters do not match the doubled arm
    assert _rel(_ours(spatial3, q, dq)[0], _pinocchio_mcg(path, q, dq)[0]) > 1e-3


@pytest.mark.fast
def test_inertia_scale_and_fixed_links_scale_with_their_body(spatial3, tmp_path):
    # body 3 is forearm + the tool fixed to it: s_m,3 and s_I,3 act on both links
    path = _scaled_urdf(tmp_path, {"forearm", "tool"}, mass=1.5, inertia=3.0)
    p = np.ones(6)
    p[4], p[5] = 1.5, 3.0
    rng = np.random.default_rng(4)
    q, dq = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
    for a, b in zip(_ours(spatial3, q, dq, p), _pinocchio_mcg(path, q, dq), strict=True):
        assert _rel(a, b) < 1e-10


@pytest.mark.fast
def test_M_is_linear_in_p(spatial3):
    rng = np.random.default_rng(5)
    q = rng.uniform(-3, 3, 3)
    p1, p2 = rng.uniform(0.5, 2, 6), rng.uniform(0.5, 2, 6)
    M = spatial3.functions.M
    lhs = np.asarray(M(q, 0.3 * p1 + 1.7 * p2))
    rhs = 0.3 * np.asarray(M(q, p1)) + 1.7 * np.asarray(M(q, p2))
    assert np.allclose(lhs, rhs, rtol=1e-13, atol=1e-15)


def test_inverse_times_M_is_identity(arm7):
    rng = np.random.default_rng(6)
    for _ in range(3):
        q, p = rng.uniform(-3, 3, 7), rng.uniform(0.7, 1.3, 14)
        M = np.asarray(arm7.functions.M(q, p))
        M_inv = np.asarray(arm7.functions.M_inv(q, p))
        assert np.linalg.norm(M_inv @ M - np.eye(7)) < 1e-8 * np.linalg.cond(M)
        ddq = np.asarray(arm7.functions.forward(q, q, np.ones(7), np.zeros(7), p)).ravel()
        M_, C, G = _ours(arm7, q, q, p)
        assert np.allclose(M_ @ ddq + C @ q + G, np.ones(7), atol=1e-8)


@pytest.mark.skipif(importlib.util.find_spec("example_robot_data") is None,
                    reason="example-robot-data is not installed")
@pytest.mark.parametrize("name, joints", [
    ("panda", [f"panda_joint{i}" for i in range(1, 8)]),      # the fingers are held at 0
    ("ur5", None),
])
def test_example_robot_data_arms(name, joints):  # pragma: no cover - optional package
    from example_robot_data import load_full

    path = load_full(name)[2]
    model = urdf_model(path, joints=joints)
    assert model.n == (7 if name == "panda" else 6)
    check = check_against_pinocchio(model, path, samples=3)
    assert check.passed, check.detail


# --------------------------------------------------------------------------- bad files
_LINK = ('<link name="{name}"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/>'
         '<mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.01" iyz="0" '
         'izz="0.01"/></inertial></link>')
_JOINT = ('<joint name="{name}" type="{type}"><parent link="{parent}"/><child link="{child}"/>'
          '<origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 1 0"/>'
          '<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>')


def _urdf(tmp_path, links, joints, name="arm.urdf"):
    body = "".join(_LINK.format(name=n, mass=m, ixx=i) for n, m, i in links)
    body += "".join(_JOINT.format(name=n, type=t, parent=p, child=c) for n, t, p, c in joints)
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?><robot name="test">{body}</robot>')
    return path


_CHAIN_LINKS = [("base", 1.0, 0.01), ("a", 1.0, 0.01), ("b", 1.0, 0.01)]
_CHAIN_JOINTS = [("j1", "revolute", "base", "a"), ("j2", "revolute", "a", "b")]


def _raises(match, path, **kw):
    with pytest.raises(ModelError, match=match) as info:
        urdf_model(path, **kw)
    assert "\n" not in str(info.value)


@pytest.mark.fast
def test_missing_and_unparsable_files(tmp_path):
    _raises(r"urdf .*nothing.urdf: file does not exist", tmp_path / "nothing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'></robot>")
    _raises(r"urdf .*bad.urdf: does not parse as XML", bad)
    other = tmp_path / "other.urdf"
    other.write_text("<sdf/>")
    _raises(r"root element must be <robot>", other)


@pytest.mark.fast
def test_unknown_joint_name(tmp_path):
    path = _urdf(tmp_path, _CHAIN_LINKS, _CHAIN_JOINTS)
    _raises(r"joints: 'j3' is not a joint of arm.urdf", path, joints=["j1", "j3"])


@pytest.mark.fast
def test_closed_chain(tmp_path):
    path = _urdf(tmp_path, _CHAIN_LINKS,
                 [*_CHAIN_JOINTS, ("j3", "revolute", "base", "b")])
    _raises(r"link b: is the child of joints j2 and j3 \(a closed chain\)", path)


@pytest.mark.fast
def test_branch_and_order(tmp_path):
    links = [*_CHAIN_LINKS, ("c", 1.0, 0.01)]
    path = _urdf(tmp_path, links, [*_CHAIN_JOINTS, ("j3", "revolute", "a", "c")])
    _raises(r"joints: the moving joints of arm.urdf branch at link a", path)
    _raises(r"joints: j2 and j3 are on different branches \(they part at link a\)", path,
            joints=["j1", "j2", "j3"])
    model = urdf_model(path, joints=["j1", "j3"])        # one chain of the tree
    assert model.joints == ("j1", "j3")
    _raises(r"joints: j2 comes after j1 on the chain; list the joints root to tip", path,
            joints=["j2", "j1"])


@pytest.mark.fast
@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_moving_base(tmp_path, kind):
    links = [("world", 1.0, 0.01), *_CHAIN_LINKS]
    path = _urdf(tmp_path, links, [("base_joint", kind, "world", "base"), *_CHAIN_JOINTS])
    _raises(rf"joint base_joint: type {kind} is not allowed", path)


@pytest.mark.fast
def test_continuous_is_revolute(tmp_path):
    revolute = urdf_model(_urdf(tmp_path, _CHAIN_LINKS, _CHAIN_JOINTS, "r.urdf"))
    path = _urdf(tmp_path, _CHAIN_LINKS,
                 [("j1", "continuous", "base", "a"), _CHAIN_JOINTS[1]], "c.urdf")
    continuous = urdf_model(path)
    assert continuous.joint_types == ("revolute", "revolute")
    q, p = np.array([0.3, -1.1]), np.ones(4)
    assert np.array_equal(np.asarray(continuous.functions.G(q, p)),
                          np.asarray(revolute.functions.G(q, p)))
    assert check_against_pinocchio(continuous, path, samples=2).passed   # Pinocchio's (cos, sin)


@pytest.mark.fast
def test_prismatic_joint_agrees_with_pinocchio(tmp_path):
    links = [*_CHAIN_LINKS, ("c", 0.7, 0.01)]
    path = _urdf(tmp_path, links, [*_CHAIN_JOINTS, ("j3", "prismatic", "b", "c")])
    # sliding along the revolute axes (y) leaves M unchanged: q3 is not a coordinate of M
    assert urdf_model(path).configuration == (1,)
    root = ET.parse(path).getroot()
    root.find("joint[@name='j3']/axis").set("xyz", "1 0 0")
    path.write_text(ET.tostring(root, encoding="unicode"))
    model = urdf_model(path)
    assert model.joint_types == ("revolute", "revolute", "prismatic")
    assert model.configuration == (1, 2)
    check = check_against_pinocchio(model, path, samples=4)
    assert check.passed, check.detail
    with pytest.raises(ModelError, match="q range of joint j3: must be finite"):
        urdf_inertia_bounds(model)
    b = urdf_inertia_bounds(model, q_lower=[0, -3.2, -0.2], q_upper=[0, 3.2, 0.3], rtol=1e-2)
    assert 0 < -b.lam_min_M.certified <= -b.lam_min_M.sampled


@pytest.mark.fast
def test_masses_and_inertias(tmp_path):
    for mass, rule in ((0.0, "mass must be positive"), (-1.0, "mass must be positive")):
        # mass 0 with the non-zero inertia of _LINK: refused
        path = _urdf(tmp_path, [_CHAIN_LINKS[0], ("a", mass, 0.01), _CHAIN_LINKS[2]],
                     _CHAIN_JOINTS)
        _raises(rf"link a: {rule}", path)
    path = _urdf(tmp_path, [_CHAIN_LINKS[0], ("a", 1.0, -0.01), _CHAIN_LINKS[2]], _CHAIN_JOINTS)
    _raises(r"link a: inertia must be positive definite", path)
    path = _urdf(tmp_path, [_CHAIN_LINKS[0], ("a", 1.0, 0.05), _CHAIN_LINKS[2]], _CHAIN_JOINTS)
    _raises(r"link a: inertia must satisfy the triangle inequality", path)
    path = _urdf(tmp_path, [_CHAIN_LINKS[0], ("a", 1e308, 0.01), ("b", 1e308, 0.01)],
                 _CHAIN_JOINTS)
    _raises(r"urdf arm.urdf: M or G is not finite at q = 0.7·1", path, gravity=(0, 0, -100))
    root = ET.parse(_urdf(tmp_path, _CHAIN_LINKS, _CHAIN_JOINTS)).getroot()
    link = root.find("link[@name='b']")
    link.remove(link.find("inertial"))
    massless = tmp_path / "massless.urdf"
    massless.write_text(ET.tostring(root, encoding="unicode"))
    _raises(r"link b: has no <inertial>; every link that moves", massless)
    # mass 0 with a zero inertia is a massless frame; with an inertia it is refused
    joints = [*_CHAIN_JOINTS, ("tcp_joint", "fixed", "b", "tcp")]
    root = ET.parse(_urdf(tmp_path, [*_CHAIN_LINKS, ("tcp", 0.0, 0.01)], joints)).getroot()
    for el in root.findall("link[@name='tcp']/inertial/inertia"):
        for key in ("iyy", "izz", "ixx"):
            el.set(key, "0")
    frame = tmp_path / "frame.urdf"
    frame.write_text(ET.tostring(root, encoding="unicode"))
    assert urdf_model(frame).joints == ("j1", "j2")
    _raises(r"link tcp: mass must be positive \(or 0 with a zero inertia",
            _urdf(tmp_path, [*_CHAIN_LINKS, ("tcp", 0.0, 0.01)], joints, "frame2.urdf"))


@pytest.mark.fast
def test_fixed_joints_only_and_other_fields(tmp_path):
    path = _urdf(tmp_path, _CHAIN_LINKS, [("j1", "fixed", "base", "a"),
                                          ("j2", "fixed", "a", "b")])
    _raises(r"urdf .*arm.urdf: has only fixed joints", path)
    path = _urdf(tmp_path, _CHAIN_LINKS, [("j1", "fixed", "base", "a"), _CHAIN_JOINTS[1]],
                 "mixed.urdf")
    _raises(r"joints: 'j1' is a fixed joint", path, joints=["j1", "j2"])
    _raises(r"gravity: must be three finite numbers", path, gravity=(0, 0, math.inf))
    _raises(r"gravity: must be three finite numbers", path, gravity=(0, 9.81))
    fixed_first = urdf_model(path)                       # base + a are the fixed base
    assert fixed_first.joints == ("j2",) and fixed_first.configuration == ()


# --------------------------------------------------------------------------- checks
@pytest.mark.fast
def test_symmetry_check(spatial3):
    q, p = ca.SX.sym("q", 3), ca.SX.sym("p", 6)
    M = spatial3.functions.M(q, p)
    assert check_symmetric(M).passed
    wrong = ca.SX(M)
    wrong[0, 1] = wrong[0, 1] + q[2]
    assert not check_symmetric(wrong).passed


def _model_from(M, C, G, q, dq, p, n):
    return RobotModel(name="wrong", source="test", joints=tuple(f"j{i}" for i in range(n)),
                      joint_types=("revolute",) * n,
                      param_names=tuple(f"p{i}" for i in range(p.numel())),
                      default_params=(1.0,) * p.numel(), configuration=(1,),
                      functions=model_functions_from(q, dq, p, M, C, G, prefix="wrong"))


@pytest.mark.fast
def test_linearity_and_skew_checks_catch_wrong_models(spatial3):
    assert check_linear_in_params(spatial3).passed
    assert check_skew_sampled(spatial3).passed
    q, dq, p = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), ca.SX.sym("p", 2)
    M = ca.vertcat(ca.horzcat(p[0] ** 2 + ca.cos(q[1]), 0.1), ca.horzcat(0.1, p[1]))
    G = ca.vertcat(p[0], p[1])
    assert not check_linear_in_params(_model_from(M, ca.SX.zeros(2, 2), G, q, dq, p, 2)).passed
    M = ca.vertcat(ca.horzcat(p[0] * (2 + ca.cos(q[1])), 0.1 * p[0]),
                   ca.horzcat(0.1 * p[0], p[1]))
    wrong_C = _model_from(M, ca.SX.zeros(2, 2), G, q, dq, p, 2)    # C = 0, but Ṁ ≠ 0
    assert check_linear_in_params(wrong_C).passed
    assert not check_skew_sampled(wrong_C).passed


@pytest.mark.fast
def test_coriolis_template_check():
    skew, vector = check_coriolis_template(3)
    assert skew.passed and vector.passed and skew.method == "symbolic"

    def no_half(D, dq, n, half):
        return christoffel(D, dq, n, 1)

    def swapped(D, dq, n, half):
        return [[sum(((D(i, j, k) - D(i, k, j) + D(j, k, i)) * dq[k] for k in range(n)), 0)
                 * half for j in range(n)] for i in range(n)]

    assert not any(c.passed for c in check_coriolis_template(2, no_half))
    skew, vector = check_coriolis_template(2, swapped)   # C + Cᵀ = Ṁ still, C q̇ wrong
    assert skew.passed and not vector.passed

    def half_mdot(D, dq, n, half):       # skew, but C q̇ is not the Coriolis vector
        return [[sum((D(i, j, k) * dq[k] for k in range(n)), 0) * half for j in range(n)]
                for i in range(n)]

    skew, vector = check_coriolis_template(2, half_mdot)
    assert skew.passed and not vector.passed


@pytest.mark.fast
def test_mass_property_check():
    chain = read_urdf_chain(robot_path("spatial3"))
    assert check_mass_properties(chain).passed
    bad = dataclasses.replace(chain, masses=((("turret", -1.0),), *chain.masses[1:]))
    assert not check_mass_properties(bad).passed


# --------------------------------------------------------------------------- intervals
@pytest.mark.fast
@pytest.mark.parametrize("arithmetic", ["affine", "interval"])
def test_sx_intervals_enclose_the_function(arithmetic):
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    out = ca.vertcat(ca.sin(x) * ca.cos(y) / (2 + y * y), ca.sqrt(1 + x * x) - 2 * x,
                     ca.fabs(x - y) + ca.exp(0.3 * y), 1 / (3 + x), x**3 - y**4 + x**-2,
                     ca.fmin(x, y) * ca.fmax(x, 2 * y))
    f = ca.Function("f", [x, y], [out, ca.SX(2, 1)])          # structural zeros
    rng = np.random.default_rng(7)
    centre = rng.uniform(0.5, 2, (50, 2)) * rng.choice([-1, 1], (50, 2))   # x away from 0
    lo, hi = centre - 0.3, centre + 0.3
    iv, zero = evaluate_sx_intervals(f, (lo, hi), arithmetic=arithmetic)
    assert np.all(zero.lo == 0) and np.all(zero.hi == 0)
    for _ in range(8):
        points = lo + rng.uniform(0, 1, lo.shape) * (hi - lo)
        values = np.asarray(f.map(50)(points[:, 0], points[:, 1])[0]).T
        assert np.all(iv.lo[:, :, 0] <= values) and np.all(values <= iv.hi[:, :, 0])
    with pytest.raises(ValueError, match="operation atan2 has no interval enclosure"):
        evaluate_sx_intervals(ca.Function("g", [x, y], [ca.atan2(x, y)]), ([[0, 1]], [[1, 2]]))
    with pytest.raises(ValueError, match="operation "):        # a non-integer power
        evaluate_sx_intervals(ca.Function("h", [x, y], [x**0.3, x**y]), ([[1, 1]], [[2, 2]]))
    with pytest.raises(ValueError, match="boxes: lower must be <= upper"):
        evaluate_sx_intervals(f, ([[1.0, 0.0]], [[0.0, 1.0]]))


@pytest.mark.fast
def test_eigen_bounds_catch_an_indefinite_matrix():
    x = ca.SX.sym("x", 1)
    M = ca.Function("M", [x], [ca.vertcat(ca.horzcat(1 + 0.2 * ca.cos(x), 0.9),
                                          ca.horzcat(0.9, 0.5))])
    lam_min, lam_max = eigen_bounds(M, [-math.pi], [math.pi], rtol=1e-3)
    # λ_min = (a + d)/2 − √(((a − d)/2)² + b²) with a = 1 + 0.2 cos x: least at x = ±π
    a, d, b = 0.8, 0.5, 0.9
    exact = (a + d) / 2 - math.hypot((a - d) / 2, b)
    assert exact < 0 and -lam_min.certified <= exact <= -lam_min.sampled
    assert -lam_min.sampled - (-lam_min.certified) <= 1e-3 * abs(exact)
    assert lam_max.certified >= (1.2 + 0.5) / 2 + math.hypot(0.35, 0.9)


@pytest.fixture(scope="module")
def bounds3(spatial3):
    lower, upper = np.full(6, 0.8), np.full(6, 1.25)    # every (s_m, s_I) in [0.8, 1.25]
    return lower, upper, urdf_inertia_bounds(spatial3, lower, upper, rtol=1e-2)


def test_spatial3_inertia_bounds(spatial3, bounds3):
    lower, upper, b = bounds3
    assert b.lam_min_M.converged and b.lam_max_M.converged
    lam_lo, lam_hi = -b.lam_min_M.certified, b.lam_max_M.certified
    assert 0 < lam_lo <= -b.lam_min_M.sampled and b.lam_max_M.sampled <= lam_hi
    assert -b.lam_min_M.sampled - lam_lo <= 1e-2 * -b.lam_min_M.sampled   # rtol of the attained
    rng = np.random.default_rng(8)
    for _ in range(200):
        q = np.concatenate([[0.0], rng.uniform(-math.pi, math.pi, 2)])
        lam = np.linalg.eigvalsh(np.asarray(spatial3.functions.M(q, rng.uniform(lower, upper))))
        assert lam_lo <= lam[0] and lam[-1] <= lam_hi
    assert b.m <= 1 / lam_hi and b.c0 >= b.c0_sampled
    checks = check_inertia_bounds(b, spatial3, lower, upper)
    assert all(c.passed for c in checks), [c.detail for c in checks]
    assert [c.method for c in checks] == ["interval", "interval", "sampled"]


def test_inertia_bound_checks_catch_wrong_bounds(spatial3, bounds3):
    lower, upper, b = bounds3
    narrow = dataclasses.replace(b, lam_max_M=dataclasses.replace(
        b.lam_max_M, certified=0.5 * b.lam_max_M.sampled))
    assert not check_inertia_bounds(narrow, spatial3, lower, upper)[2].passed
    negative = dataclasses.replace(b, lam_min_M=Extreme(certified=0.1, sampled=-0.01,
                                                        argmax=(0.0, 0.0), boxes=1,
                                                        converged=True))
    pd, bound, _ = check_inertia_bounds(negative, spatial3, lower, upper)
    assert not pd.passed and not bound.passed
    assert isinstance(b, InertiaBounds)
    with pytest.raises(ModelError, match="parameter box"):
        urdf_inertia_bounds(spatial3, np.zeros(6), np.ones(6))


def test_urdf_stage_all_checks_pass():
    stage = urdf_stage(robot_path("spatial3"), rtol=1e-2, samples=4)
    assert stage.passed, [c.detail for c in stage.checks if not c.passed]
    methods = {c.id: c.method for c in stage.checks}
    assert methods["urdf.coriolis.skew"] == "symbolic"
    assert methods["urdf.skew_sampled"] == methods["urdf.pinocchio"] == "sampled"
    assert methods["urdf.inertia.positive_definite"] == "interval"
    assert "| elbow | revolute | forearm, tool | 1.6 |" in stage.markdown
    assert len(stage.checks) == 10                     # urdf_checks' list, Pinocchio last
    assert stage.checks[-1].id == "urdf.pinocchio"
