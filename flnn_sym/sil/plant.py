"""The arm in MuJoCo: a model source, the unmodelled effects added to it, and its check.

A plant is built in two steps. An :class:`ArmSource` is the bare arm, its kinematics and
inertia, as MuJoCo reads it: today an MJCF written from the scenario's parameters
(:func:`two_link_mjcf`, the paper's planar two-link arm); a URDF of an arm is the same kind
of object (``kind="urdf"``: MuJoCo's parser reads URDF as well), so a URDF arm slots in at
:func:`arm_source` once a scenario can name one. :func:`build_plant` then edits the model
through MuJoCo's ``MjSpec``, the same way for either source: the physics options
(integrator, step, gravity, no contacts), per joint the ``[sil]`` damping,
``frictionloss`` (Coulomb friction) and armature, and one motor per joint, saturated at
``[sil] tau_max``. :func:`check_plant` compares MuJoCo's M(q), C(q, q̇)q̇ + G(q) and G(q)
with the derived model's at seeded random states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from typing import Literal

import numpy as np

from .. import __version__
from ..codegen.render import fill
from ..scenario import RobotParams, Scenario, SilConfig
from .config import SilError, require_mujoco

__all__ = ["INERTIA_FLOOR_RELATIVE", "INERTIA_FLOOR_MINIMUM", "PLANT_RTOL", "ArmSource",
           "Plant", "PlantCheck", "link_inertias", "two_link_mjcf", "arm_source",
           "build_plant", "check_plant"]

INERTIA_FLOOR_RELATIVE = 1e-13
"""Smallest principal moment of a link in MuJoCo, relative to m_i·l_i² (the link's point
mass about its joint). MuJoCo refuses a moving body with a moment below 1e-15 kg m²
(mjMINVAL), and the paper's arm has point masses (I_i = 0); a moment of 1e-13·m_i·l_i²
changes M by at most that relative amount, far below :data:`PLANT_RTOL`."""

INERTIA_FLOOR_MINIMUM = 1e-14
"""Absolute floor of the moments [kg m²]: ten times MuJoCo's smallest (mjMINVAL = 1e-15)."""

PLANT_RTOL = 1e-9
"""Largest relative difference ‖·_MuJoCo − ·_derived‖_∞ / ‖·_derived‖_∞ of M, C q̇ + G and G
accepted by :func:`check_plant`: both are double-precision evaluations of one rigid-body
model (measured ~1e-13 on the paper's arm, the inertia floor included)."""


@dataclass(frozen=True)
class ArmSource:
    """The bare arm as MuJoCo reads it, before :func:`build_plant` adds the effects.

    Parameters
    ----------
    kind : {"mjcf", "urdf"}
        The format of ``text``.
    text : str
        The model (MuJoCo's parser reads both formats from text).
    joints : tuple of str
        The names of the controlled joints, in the controller's order (joint 1, joint 2).
    gravity : tuple of float
        Gravity in the model's world frame. [m/s^2]
    origin : str
        Where the model comes from, for the summary.

    Notes
    -----
    A URDF source needs only its text and joint names: the options, the drives and the
    effects are added by :func:`build_plant`.
    """

    kind: Literal["mjcf", "urdf"]
    text: str
    joints: tuple[str, ...]
    gravity: tuple[float, float, float]
    origin: str


def link_inertias(params: RobotParams) -> tuple[tuple[float, float, float], ...]:
    """Principal moments (x along the link, y, z the joint axis) of each link for MuJoCo.

    Parameters
    ----------
    params : RobotParams
        The arm.

    Returns
    -------
    tuple of (3,) tuple of float
        Per link (I_x, I_y, I_z). [kg m^2]

    Notes
    -----
    I_z = max(I_i, floor) with floor = max(:data:`INERTIA_FLOOR_RELATIVE`·m_i·l_i²,
    :data:`INERTIA_FLOOR_MINIMUM`), so I_z = I_i exactly for every link with a moment above
    the floor; I_x = floor and I_y = I_z, a thin rod along x. MuJoCo requires the triangle
    inequality I_x + I_y >= I_z of a rigid body, which two small moments beside a large
    I_z would break. Neither I_x nor I_y enters planar motion about z.
    """
    out = []
    for m, l, inertia in ((params.m1, params.l1, params.I1), (params.m2, params.l2, params.I2)):
        floor = max(INERTIA_FLOOR_RELATIVE * m * l * l, INERTIA_FLOOR_MINIMUM)
        about_z = max(inertia, floor)
        out.append((floor, about_z, about_z))
    return tuple(out)


def _template(name: str) -> str:
    return resources.files("flnn_sym.sil").joinpath("templates", name).read_text(
        encoding="utf-8")


def _xml_number(value: float) -> str:
    """A float as MJCF text that reads back to the same double."""
    return repr(float(value))


def two_link_mjcf(params: RobotParams, *, scenario: str) -> str:
    """The MJCF of the planar two-link arm with the parameters ``params``.

    Parameters
    ----------
    params : RobotParams
        The arm (the scenario's true arm for a run).
    scenario : str
        The scenario's name, for the model's name and comment.

    Returns
    -------
    str
        The MJCF (``flnn_sym/sil/templates/two_link.xml`` filled in).

    Notes
    -----
    Hinges about z, gravity −g along y, q₁ from the +x axis: the conventions of
    :func:`flnn_sym.model.paper.build_dynamics`. Numbers are written with ``repr`` so that
    MuJoCo reads the scenario's doubles exactly; the moments are :func:`link_inertias`.
    """
    inertia = link_inertias(params)
    moments = ", ".join(f"({', '.join(f'{v:.6g}' for v in link)}) kg m^2" for link in inertia)
    return fill(_template("two_link.xml"), "two_link.xml", scenario=scenario,
                version=__version__, moments_note=moments, model=f"{scenario}_arm",
                minus_g=_xml_number(-params.g), m1=_xml_number(params.m1),
                m2=_xml_number(params.m2), l1=_xml_number(params.l1),
                l2=_xml_number(params.l2), lc1=_xml_number(params.lc1),
                lc2=_xml_number(params.lc2),
                inertia1=" ".join(_xml_number(v) for v in inertia[0]),
                inertia2=" ".join(_xml_number(v) for v in inertia[1]),
                radius=_xml_number(0.02 * max(params.l1, params.l2)))


def arm_source(scenario: Scenario) -> ArmSource:
    """The source of the scenario's arm.

    Parameters
    ----------
    scenario : Scenario
        The scenario; its true arm is simulated.

    Returns
    -------
    ArmSource
        The MJCF of :func:`two_link_mjcf` for the parametrised arm.

    Notes
    -----
    The one place that knows where an arm's model comes from: an arm given by a URDF file
    returns ``ArmSource(kind="urdf", text=<the file>, joints=<its joint names>, ...)``
    here, and everything after it (effects, drives, the check, the loop) is the same.
    """
    params = scenario.robot_true
    return ArmSource(kind="mjcf", text=two_link_mjcf(params, scenario=scenario.name),
                     joints=("joint1", "joint2"), gravity=(0.0, -params.g, 0.0),
                     origin="MJCF generated from the scenario's true arm "
                            "(flnn_sym.sil.plant.two_link_mjcf)")


@dataclass(frozen=True)
class Plant:
    """A compiled MuJoCo model of the arm with its effects and drives.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled model.
    xml : str
        The complete model as MJCF (``MjSpec.to_xml``), what ``plant.xml`` holds.
    source : ArmSource
        What it was built from.
    sil : SilConfig
        The effects it carries.
    qpos, dof : (n,) ndarray of int
        Addresses of the controlled joints in ``qpos`` and in the velocity vector.
    actuators : (n,) ndarray of int
        Their motors.

    Notes
    -----
    Built by :func:`build_plant`; ``mujoco.MjData(plant.model)`` is a fresh state.
    """

    model: object
    xml: str
    source: ArmSource
    sil: SilConfig
    qpos: np.ndarray
    dof: np.ndarray
    actuators: np.ndarray

    @property
    def timestep(self) -> float:
        """float : MuJoCo's step. [s]"""
        return float(self.model.opt.timestep)

    @property
    def integrator(self) -> str:
        """str : MuJoCo's integrator, by its MJCF name."""
        mujoco = require_mujoco()
        names = {int(mujoco.mjtIntegrator.mjINT_EULER): "Euler",
                 int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
                 int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
                 int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}
        return names.get(int(self.model.opt.integrator), str(int(self.model.opt.integrator)))


def _integrator_value(mujoco, name: str) -> int:
    return int({"Euler": mujoco.mjtIntegrator.mjINT_EULER,
                "RK4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}[name])


def _set_coefficient(joint, name: str, value: float) -> None:
    """Set a joint's linear coefficient: a number, or the first of MuJoCo 4's polynomial."""
    current = getattr(joint, name)
    if np.ndim(current) == 0:
        setattr(joint, name, float(value))
    else:
        coefficients = np.zeros(np.shape(current))
        coefficients[0] = value
        setattr(joint, name, coefficients)


def build_plant(source: ArmSource, *, sil: SilConfig, timestep: float) -> Plant:
    """Compile ``source`` with the ``[sil]`` effects, MuJoCo's options and one motor per joint.

    Parameters
    ----------
    source : ArmSource
        The bare arm.
    sil : SilConfig
        Damping, friction, armature, drive saturation and the integrator.
    timestep : float
        MuJoCo's step (from :func:`~flnn_sym.sil.config.loop_timing`). [s]

    Returns
    -------
    Plant
        The compiled model.

    Raises
    ------
    SilError
        When MuJoCo rejects the model or a joint is missing (the message is MuJoCo's).
    SilUnavailable
        Without MuJoCo.

    Notes
    -----
    Per joint i: ``damping`` b_i (passive torque −b_i q̇_i), ``frictionloss`` f_i (MuJoCo's
    dry friction, a constraint of the solver: |torque| <= f_i opposing motion, softened by
    its default solref/solimp), ``armature`` a_i (added to M_ii). Motor i applies ``ctrl_i``
    with gear 1; a finite tau_max_i limits the force to [−tau_max_i, tau_max_i]
    (``forcerange``). Contacts are off (nothing to collide) and so is MuJoCo's automatic
    reset of a state whose acceleration is not finite (a diverging run stays diverged, so
    the loop sees it); the external torque −τ_d enters as ``qfrc_applied``.
    """
    mujoco = require_mujoco()
    try:
        spec = mujoco.MjSpec.from_string(source.text)
    except ValueError as exc:
        raise SilError("plant", f"MuJoCo cannot read the {source.kind} model: "
                                f"{' '.join(str(exc).split())}") from None
    spec.option.timestep = float(timestep)
    spec.option.integrator = _integrator_value(mujoco, sil.integrator)
    spec.option.gravity = list(source.gravity)
    # no contacts (nothing to collide), and no silent reset of a diverging state
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    for i, name in enumerate(source.joints):
        joint = spec.joint(name)
        if joint is None:
            raise SilError("plant", f"the {source.kind} model has no joint '{name}'")
        _set_coefficient(joint, "damping", sil.damping[i])
        joint.frictionloss = float(sil.friction[i])
        joint.armature = float(sil.armature[i])
        motor = spec.add_actuator(name=f"motor_{name}", target=name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.set_to_motor()
        motor.gear[:] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        if math.isfinite(sil.tau_max[i]):
            motor.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.forcerange[:] = [-sil.tau_max[i], sil.tau_max[i]]
    try:
        model = spec.compile()
    except ValueError as exc:
        raise SilError("plant", f"MuJoCo rejects the model: {' '.join(str(exc).split())}") \
            from None
    joints = [model.joint(name) for name in source.joints]
    return Plant(model=model, xml=spec.to_xml(), source=source, sil=sil,
                 qpos=np.array([int(j.qposadr[0]) for j in joints]),
                 dof=np.array([int(j.dofadr[0]) for j in joints]),
                 actuators=np.array([model.actuator(f"motor_{n}").id for n in source.joints]))


@dataclass(frozen=True)
class PlantCheck:
    """MuJoCo's model of the arm against the derived one at random states.

    Parameters
    ----------
    states : int
        How many (q, q̇) were compared.
    seed : int
        Their seed.
    M_rel, bias_rel, G_rel : float
        Largest relative difference of M, C q̇ + G and G over the states.
    passive_rel : float
        Of the passive torque against −b q̇ (relative to ‖b q̇‖, 0 without damping).
    rtol : float
        The tolerance, :data:`PLANT_RTOL`.

    Notes
    -----
    ``passed`` when every difference is within ``rtol``.
    """

    states: int
    seed: int
    M_rel: float
    bias_rel: float
    G_rel: float
    passive_rel: float
    rtol: float

    @property
    def passed(self) -> bool:
        """bool : every difference within ``rtol`` (a NaN fails)."""
        return all(v <= self.rtol for v in (self.M_rel, self.bias_rel, self.G_rel,
                                            self.passive_rel))

    def as_dict(self) -> dict:
        """Return the check as a JSON-ready dict.

        Returns
        -------
        dict
            The fields and ``passed``.

        Notes
        -----
        For ``summary.json``.
        """
        return {"states": self.states, "seed": self.seed, "M_rel": self.M_rel,
                "bias_rel": self.bias_rel, "G_rel": self.G_rel,
                "passive_rel": self.passive_rel, "rtol": self.rtol, "passed": self.passed}


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    scale = float(np.abs(b).max())
    diff = float(np.abs(a - b).max())
    return diff / scale if scale > 0 else diff


def check_plant(plant: Plant, params: RobotParams, *, states: int = 64,
                seed: int = 0) -> PlantCheck:
    """Compare MuJoCo's M, C q̇ + G and G with the derived model's at random states.

    Parameters
    ----------
    plant : Plant
        The compiled arm.
    params : RobotParams
        The arm it should be (the scenario's true arm).
    states : int
        Number of seeded states, q uniform in [−π, π]², q̇ in [−5, 5]² rad/s.
    seed : int
        Their seed.

    Returns
    -------
    PlantCheck
        The largest relative differences.

    Notes
    -----
    MuJoCo's side: ``mj_fullM`` (the joint-space inertia, with the armature on the diagonal),
    ``mj_rne`` without accelerations (C q̇ + G, and G at q̇ = 0) and ``qfrc_passive``; the
    derived side: :func:`flnn_sym.model.paper.model_functions` at ``params``, M plus
    diag(armature). A wrong mass, length, sign or axis of the MJCF fails it.
    """
    mujoco = require_mujoco()
    from ..model.paper import model_functions

    fns = model_functions()
    p = params.vector()
    model = plant.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    armature = np.diag(plant.sil.armature)
    damping = np.array(plant.sil.damping)
    full = np.zeros((model.nv, model.nv))
    rne = np.zeros(model.nv)
    found: dict[str, list[float]] = {"M": [], "bias": [], "G": [], "passive": []}
    for _ in range(states):
        q = rng.uniform(-math.pi, math.pi, 2)
        dq = rng.uniform(-5.0, 5.0, 2)
        data.qpos[plant.qpos] = q
        data.qvel[plant.dof] = dq
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full)
        mujoco.mj_rne(model, data, 0, rne)
        bias = rne[plant.dof].copy()
        passive = data.qfrc_passive[plant.dof].copy()
        M = np.array(fns.M(q, p)) + armature
        H = np.array(fns.H(q, dq, p)).ravel()
        G = np.array(fns.G(q, p)).ravel()
        values = {"M": _relative(full[np.ix_(plant.dof, plant.dof)], M),
                  "bias": _relative(bias, H)}
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        mujoco.mj_rne(model, data, 0, rne)
        values["G"] = _relative(rne[plant.dof], G)
        values["passive"] = _relative(passive, -damping * dq) if damping.any() else \
            float(np.abs(passive).max())
        for key, value in values.items():
            found[key].append(value)
    worst = {key: float(np.max(v)) for key, v in found.items()}     # a NaN stays a NaN
    return PlantCheck(states=states, seed=seed, M_rel=worst["M"], bias_rel=worst["bias"],
                      G_rel=worst["G"], passive_rel=worst["passive"], rtol=PLANT_RTOL)
