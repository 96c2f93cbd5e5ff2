"""Any serial arm from a URDF file: M, C, G as CasADi SX, exact in per-link scale factors.

:func:`urdf_model` reads a URDF, validates it (one line per rule, :class:`ModelError`) and
builds eq. (1) for the chain of its moving joints. The kinematics come from adam-robotics
(``adam.casadi.KinDynComputations.forward_kinematics_fun``: the SX pose of every link); the
dynamics are assembled here from those frames, so that they are exact functions of the
parameter vector

    p = (s_m,1, s_I,1, s_m,2, s_I,2, …, s_m,n, s_I,n),

one mass scale s_m,k and one rotational-inertia scale s_I,k per moving body k (the child
link of joint k and every link rigidly attached to it): each of its links has mass
s_m,k·m and rotational inertia about its own centre of mass s_I,k·I, the centres of mass
stay where the URDF puts them. p = (1, …, 1) is the URDF itself.

- Jacobians from the frames: joint i's axis in the world is z_i = R_i a_i (R_i the pose
  of its child link, a_i its unit axis), its origin o_i; the centre of mass c of a link of
  body k ≥ i moves with J_v,i = z_i × (c − o_i) (revolute) or z_i (prismatic), and the
  link turns with J_ω,i = z_i (revolute) or 0.
- M = Σ_links s_m m J_vᵀJ_v + s_I J_ωᵀ R I Rᵀ J_ω, its upper triangle built and mirrored
  (so M = Mᵀ structurally); linear in p, and every coefficient ∂M/∂p_j is positive
  semidefinite (a Gram form with m > 0 and I positive definite), so M is monotone in p in
  the Loewner order: over a box of p, λ_min(M) is least at the lower corner and λ_max(M)
  greatest at the upper one.
- M_ij (i ≤ j) is computed in the axes of joint j's child link, from the relative poses
  T_j⁻¹T_ℓ of the links beyond it, which depend on q_(j+1) … q_k only and are taken from
  adam's forward kinematics with q_1 … q_j set to 0: short expressions without the
  cancellations of world-frame products, so their enclosures stay narrow, and M is
  structurally free of q₁.
- G = −Σ_links s_m m J_vᵀ g, the gradient of the potential energy.
- C from the Christoffel symbols of M (:func:`christoffel`, with ∂M/∂q by CasADi's
  ``jacobian``): C_ij = Σ_k ½(∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k, so that
  Ṁ − 2C is skew (:func:`check_coriolis_template`).

Proofs over the configuration: :func:`evaluate_sx_intervals` runs a CasADi SX function's
instruction list in the project's outward-rounded interval or affine arithmetic
(:mod:`flnn_sym.proof.intervals`), and :func:`urdf_inertia_bounds` bounds λ(M) by branch and
bound over the configuration coordinates (:attr:`RobotModel.configuration`) and the
parameter box. Constants in the SX graph are the floats CasADi and adam computed when the
model was built (the parsed URDF numbers, the rotations of its ``rpy``): the bounds are
proved for the functions as built, which are the functions that are evaluated and exported
to C.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np
from sympy.polys.domains import QQ
from sympy.polys.rings import ring

from ..derivation.checks import Check, format_residual
from ..derivation.document import StageResult
from ..derivation.document import Checks, Heading, Paragraph, Table, prose
from ..certify.inertia import Extreme, InertiaBounds
from ..proof.intervals import Affine, Interval, up
from .base import ModelError, RobotModel, model_functions_from

__all__ = [
    "ROBOTS",
    "UrdfChain",
    "robot_path",
    "read_urdf_chain",
    "urdf_model",
    "christoffel",
    "evaluate_sx_intervals",
    "urdf_inertia_bounds",
    "eigen_bounds",
    "check_symmetric",
    "check_linear_in_params",
    "check_mass_properties",
    "check_coriolis_template",
    "check_skew_sampled",
    "check_inertia_bounds",
    "check_against_pinocchio",
    "urdf_checks",
    "urdf_stage",
    "BOUND_RTOL",
    "PINOCCHIO_RTOL",
]

ROBOTS = ("spatial3", "arm7")
"""The URDF arms shipped in ``flnn_sym/data/robots``: a spatial three-joint arm (a yaw joint,
two pitch joints and a fixed tool) and a seven-joint arm (a fixed hand on the last link)."""

BOUND_RTOL = 1e-3
"""Default relative gap (certified − attained)/attained at which the inertia bounds stop."""

PINOCCHIO_RTOL = 1e-10
"""Relative agreement (Frobenius norm) required of M, C, G against Pinocchio."""

_MOVING = ("revolute", "continuous", "prismatic")
_URDF_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


# --------------------------------------------------------------------------- the file
@dataclass(frozen=True)
class UrdfChain:
    """The validated serial chain of a URDF file.

    Parameters
    ----------
    path : str
        The file.
    sha256 : str
        SHA-256 of its bytes.
    robot : str
        The ``<robot name>``.
    joints : tuple of str
        The chain's moving joints, root to tip.
    joint_types : tuple of str
        ``revolute`` (a URDF ``continuous`` joint is revolute) or ``prismatic`` per joint.
    child_links : tuple of str
        The child link of each joint: the link that names moving body k.
    bodies : tuple of tuple of str
        The links of each moving body: the child link of joint k and every link attached to
        it through joints outside the chain (fixed joints, and moving joints that are not
        in ``joints``, which are held at 0), up to the next joint of the chain.
    limits : tuple of (float, float)
        Joint limits from the file ((−inf, inf) where it gives none).
    xml : str
        The file's text with every joint axis normalised to unit length (what adam reads).
    masses : tuple of tuple of (str, float)
        Per body, (link, mass [kg]) of each of its links with an ``<inertial>``.
    com : tuple of tuple of (float, float, float)
        Per body, each such link's centre of mass in the link's axes [m].
    inertia : tuple of tuple of tuple of float
        Per body, each such link's rotational inertia about its centre of mass in the link's
        axes, row-major 3×3 [kg m²].

    Notes
    -----
    Built by :func:`read_urdf_chain`, which raises :class:`ModelError` on a file that is
    not a serial arm.
    """

    path: str
    sha256: str
    robot: str
    joints: tuple[str, ...]
    joint_types: tuple[str, ...]
    child_links: tuple[str, ...]
    bodies: tuple[tuple[str, ...], ...]
    limits: tuple[tuple[float, float], ...]
    xml: str
    masses: tuple[tuple[tuple[str, float], ...], ...] = ()
    com: tuple[tuple[tuple[float, float, float], ...], ...] = ()
    inertia: tuple[tuple[tuple[float, ...], ...], ...] = ()

    @property
    def n(self) -> int:
        """int : The number of joints."""
        return len(self.joints)


def robot_path(name: str) -> Path:
    """The path of a URDF shipped with flnn_sym.

    Parameters
    ----------
    name : str
        One of :data:`ROBOTS`.

    Returns
    -------
    pathlib.Path
        ``flnn_sym/data/robots/<name>.urdf``.

    Notes
    -----
    Raises :class:`ModelError` for an unknown name.
    """
    if name not in ROBOTS:
        raise ModelError(f"robot {name!r}: must be one of {', '.join(ROBOTS)}")
    return Path(str(resources.files("flnn_sym") / "data" / "robots" / f"{name}.urdf"))


def _floats(text: str | None, count: int, field: str, default: str) -> tuple[float, ...]:
    parts = (default if text is None else text).split()
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ModelError(f"{field}: must be {count} finite numbers, got {text!r}")
    return values


def _attr_float(element, key: str, field: str) -> float:
    text = element.get(key)
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ModelError(f"{field}: {key} must be a finite number, got {text!r}") from None
    if not math.isfinite(v):
        raise ModelError(f"{field}: {key} must be a finite number, got {text!r}")
    return v


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, spi, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                               math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * spi * sr - sy * cr, cy * spi * cr + sy * sr],
                     [sy * cp, sy * spi * sr + cy * cr, sy * spi * cr - cy * sr],
                     [-spi, cp * sr, cp * cr]])


def _positive_definite_exact(I: np.ndarray) -> bool:
    """Sylvester's criterion in exact rational arithmetic on the floats of I."""
    F = [[Fraction(float(v)) for v in row] for row in I]
    d1 = F[0][0]
    d2 = F[0][0] * F[1][1] - F[0][1] * F[1][0]
    d3 = (F[0][0] * (F[1][1] * F[2][2] - F[1][2] * F[2][1])
          - F[0][1] * (F[1][0] * F[2][2] - F[1][2] * F[2][0])
          + F[0][2] * (F[1][0] * F[2][1] - F[1][1] * F[2][0]))
    return d1 > 0 and d2 > 0 and d3 > 0


def _inertial(link, name: str):
    """(mass, com xyz, 3×3 inertia about the com in link axes) or None without <inertial>."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise ModelError(f"link {name}: <inertial> must have a <mass>")
    mass = _attr_float(mass_el, "value", f"link {name} mass")
    el = inertial.find("inertia")
    if el is None:
        raise ModelError(f"link {name}: <inertial> must have an <inertia>")
    v = {k: _attr_float(el, k, f"link {name} inertia")
         for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    if mass == 0 and not any(v.values()):
        return None                    # a massless frame (mass 0 and a zero inertia)
    if not mass > 0:
        raise ModelError(f"link {name}: mass must be positive (or 0 with a zero inertia, a "
                         f"massless frame), got {mass:g}")
    origin = inertial.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3,
                  f"link {name} inertial origin xyz", "0 0 0")
    rpy = _floats(None if origin is None else origin.get("rpy"), 3,
                  f"link {name} inertial origin rpy", "0 0 0")
    I = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                  [v["ixz"], v["iyz"], v["izz"]]])
    if not _positive_definite_exact(I):
        raise ModelError(f"link {name}: inertia must be positive definite (its leading "
                         f"minors must be > 0), got eigenvalues "
                         f"{', '.join(f'{e:.3g}' for e in np.linalg.eigvalsh(I))}")
    lam = np.linalg.eigvalsh(I)
    if lam[0] + lam[1] < lam[2] * (1 - 1e-12):
        raise ModelError(f"link {name}: inertia must satisfy the triangle inequality "
                         f"I1 + I2 >= I3 of its principal moments, got "
                         f"{lam[0]:.3g} + {lam[1]:.3g} < {lam[2]:.3g}")
    if any(rpy):
        R = _rpy_matrix(rpy)
        I = R @ I @ R.T
        I = 0.5 * (I + I.T)
    return mass, xyz, I


def read_urdf_chain(path, joints=None) -> UrdfChain:
    """Read and validate the serial chain of a URDF file.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.
    joints : sequence of str or None
        The chain's moving joints, root to tip; None: every moving joint of the file, which
        must then lie on one path from the root.

    Returns
    -------
    UrdfChain
        The chain, its moving bodies and the file's text for adam.

    Raises
    ------
    ModelError
        A file that does not exist or does not parse; a joint name not in it; joints that
        are not a serial chain (a link with two parent joints, a branch, joints out of
        order); a floating or planar joint; only fixed joints; a moving link without mass,
        a non-positive mass, an inertia that is not positive definite or violates the
        triangle inequality.

    Notes
    -----
    A ``continuous`` joint is a revolute joint without limits. Links without
    ``<inertial>``, or with mass 0 and a zero inertia, are massless frames; every moving
    body must have mass.
    """
    file = Path(path)
    if not file.is_file():
        raise ModelError(f"urdf {file}: file does not exist")
    data = file.read_bytes()
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise ModelError(f"urdf {file}: does not parse as XML ({exc})") from None
    if root.tag != "robot":
        raise ModelError(f"urdf {file}: the root element must be <robot>, got <{root.tag}>")
    links = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise ModelError(f"urdf {file}: every <link> must have a name")
        if name in links:
            raise ModelError(f"link {name}: is declared twice")
        links[name] = link
    joint_el, parent_of, child_joint = {}, {}, {}
    for j in root.findall("joint"):
        name, jtype = j.get("name"), j.get("type")
        if not name:
            raise ModelError(f"urdf {file}: every <joint> must have a name")
        if name in joint_el:
            raise ModelError(f"joint {name}: is declared twice")
        if jtype not in _URDF_TYPES:
            raise ModelError(f"joint {name}: type must be one of {', '.join(_URDF_TYPES)}, "
                             f"got {jtype!r}")
        if jtype in ("floating", "planar"):
            raise ModelError(f"joint {name}: type {jtype} is not allowed: a serial arm has a "
                             "fixed base and one coordinate per joint")
        parent = j.find("parent")
        child = j.find("child")
        p_name = None if parent is None else parent.get("link")
        c_name = None if child is None else child.get("link")
        for role, link_name in (("parent", p_name), ("child", c_name)):
            if link_name not in links:
                raise ModelError(f"joint {name}: {role} link {link_name!r} is not a link of "
                                 f"{file.name}")
        if c_name in parent_of:
            raise ModelError(f"link {c_name}: is the child of joints {parent_of[c_name][0]} "
                             f"and {name} (a closed chain); a serial arm is a tree of links")
        parent_of[c_name] = (name, p_name)
        child_joint.setdefault(p_name, []).append(name)
        joint_el[name] = j
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise ModelError(f"urdf {file}: the links must form one tree with one root, got "
                         f"{len(roots)} roots" + (f" ({', '.join(roots[:4])})" if roots else
                                                  " (a closed chain)"))
    root_link = roots[0]
    # depth and path to the root of every link (a cycle leaves links unreached)
    ancestors: dict[str, tuple[str, ...]] = {root_link: ()}
    stack = [root_link]
    while stack:
        link = stack.pop()
        for jn in child_joint.get(link, []):
            c = joint_el[jn].find("child").get("link")
            ancestors[c] = (*ancestors[link], jn)
            stack.append(c)
    if len(ancestors) != len(links):
        lost = sorted(set(links) - set(ancestors))
        raise ModelError(f"link {lost[0]}: is on a closed chain (not reachable from the root "
                         f"{root_link}); a serial arm is a tree of links")
    jtype = {n: j.get("type") for n, j in joint_el.items()}
    child_of = {n: j.find("child").get("link") for n, j in joint_el.items()}
    parent_link = {n: j.find("parent").get("link") for n, j in joint_el.items()}
    moving = [n for n in joint_el if jtype[n] in _MOVING]
    if not moving:
        raise ModelError(f"urdf {file}: has only fixed joints; a serial arm needs at least one "
                         "revolute, continuous or prismatic joint")
    path_of = {n: ancestors[child_of[n]] for n in joint_el}   # joints from the root, n last

    if joints is None:
        chain = sorted(moving, key=lambda n: len(path_of[n]))
        for a, b in itertools.pairwise(chain):
            if a not in path_of[b]:
                split = _branch_link(path_of[a], path_of[b], parent_link, root_link)
                raise ModelError(f"joints: the moving joints of {file.name} branch at link "
                                 f"{split} ({a} and {b} are on different branches); name one "
                                 "chain's joints in joints")
    else:
        if isinstance(joints, str) or not all(isinstance(j, str) for j in joints):
            raise ModelError("joints: must be a list of joint names")
        chain = list(joints)
        if not chain:
            raise ModelError("joints: must name at least one joint")
        for name in chain:
            if name not in joint_el:
                raise ModelError(f"joints: {name!r} is not a joint of {file.name}")
            if jtype[name] not in _MOVING:
                raise ModelError(f"joints: {name!r} is a {jtype[name]} joint; name only "
                                 "revolute, continuous or prismatic joints")
        if len(set(chain)) != len(chain):
            raise ModelError("joints: names a joint twice")
        for a, b in itertools.pairwise(chain):
            if a in path_of[b]:
                continue
            if b in path_of[a]:
                raise ModelError(f"joints: {a} comes after {b} on the chain; list the joints "
                                 "root to tip")
            split = _branch_link(path_of[a], path_of[b], parent_link, root_link)
            raise ModelError(f"joints: {a} and {b} are on different branches (they part at "
                             f"link {split}); the joints must be one serial chain")
    # moving bodies: each link belongs to the body of the last chain joint on its root path
    in_chain = {name: k for k, name in enumerate(chain)}
    bodies: list[list[str]] = [[] for _ in chain]
    for link, path_to in ancestors.items():
        ks = [in_chain[j] for j in path_to if j in in_chain]
        if ks:
            bodies[ks[-1]].append(link)
    masses, coms, inertias = [], [], []
    for k, name in enumerate(chain):
        child = child_of[name]
        body = [child] + sorted(link for link in bodies[k] if link != child)
        bodies[k] = body
        data_k = [(link, _inertial(links[link], link)) for link in body]
        data_k = [(link, d) for link, d in data_k if d is not None]
        if not data_k:
            raise ModelError(f"link {child}: has no <inertial>; every link that moves (here "
                             f"with joint {name}) needs a positive mass")
        masses.append(tuple((link, d[0]) for link, d in data_k))
        coms.append(tuple(d[1] for _, d in data_k))
        inertias.append(tuple(tuple(d[2].reshape(-1)) for _, d in data_k))
    # unit axes for adam (which assumes them); limits
    limits = []
    for name in chain:
        j = joint_el[name]
        axis_el = j.find("axis")
        axis = np.array(_floats(None if axis_el is None else axis_el.get("xyz"), 3,
                                f"joint {name} axis", "1 0 0"))
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            raise ModelError(f"joint {name}: axis must be a non-zero vector, got {axis.tolist()}")
        if axis_el is None:
            axis_el = ET.SubElement(j, "axis")
        axis_el.set("xyz", " ".join(repr(float(v)) for v in axis / norm))
        lim = j.find("limit")
        lo, hi = -math.inf, math.inf
        if lim is not None and jtype[name] != "continuous":
            lo = _attr_float(lim, "lower", f"joint {name} limit") if lim.get("lower") else 0.0
            hi = _attr_float(lim, "upper", f"joint {name} limit") if lim.get("upper") else 0.0
            if lo > hi:
                raise ModelError(f"joint {name}: limit lower must be <= upper, got {lo:g} > "
                                 f"{hi:g}")
        limits.append((lo, hi))
    for s in root.findall("sensor"):       # adam's parser ignores sensors; drop them first
        root.remove(s)
    return UrdfChain(
        path=str(file), sha256=hashlib.sha256(data).hexdigest(),
        robot=root.get("name") or file.stem, joints=tuple(chain),
        joint_types=tuple("prismatic" if jtype[n] == "prismatic" else "revolute"
                          for n in chain),
        child_links=tuple(child_of[n] for n in chain),
        bodies=tuple(tuple(b) for b in bodies), limits=tuple(limits),
        xml=ET.tostring(root, encoding="unicode"), masses=tuple(masses), com=tuple(coms),
        inertia=tuple(inertias))


def _branch_link(path_a, path_b, parent_link, root_link) -> str:
    """The link where two root paths of joints part: the parent of their first difference."""
    for x, y in zip(path_a, path_b, strict=False):
        if x != y:
            return parent_link[x]
    return root_link if not path_a else parent_link[path_a[-1]]


# --------------------------------------------------------------------------- the model
def christoffel(D, dq, n: int, half):
    """The Coriolis matrix from the Christoffel symbols of the first kind.

    Parameters
    ----------
    D : callable
        ``D(i, j, k)`` = ∂M_ij/∂q_k (symmetric in i, j).
    dq : sequence
        q̇₁ … q̇_n.
    n : int
        Number of joints.
    half : scalar
        The number ½ in the arithmetic of ``D`` (0.5 for SX, QQ(1, 2) in a polynomial ring).

    Returns
    -------
    list of list
        C_ij = Σ_k ½(∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k.

    Notes
    -----
    The same function builds the model's C (in SX) and the template whose skew and
    Coriolis-vector identities :func:`check_coriolis_template` proves (in exact polynomial
    arithmetic).
    """
    return [[sum(((D(i, j, k) + D(i, k, j) - D(j, k, i)) * dq[k] for k in range(n)),
                 0 * half) * half for j in range(n)] for i in range(n)]


def _frames(chain: UrdfChain):
    """Forward kinematics ``q -> 4×4 pose`` of every link that moves, from adam."""
    from adam.casadi import KinDynComputations

    kd = KinDynComputations(chain.xml, list(chain.joints))
    eye = ca.SX.eye(4)
    out = {}
    for body in chain.bodies:
        for link in body:
            fk = kd.forward_kinematics_fun(link)
            out[link] = lambda q, fk=fk: fk(eye, q)
    return out


def _axes(chain: UrdfChain) -> list[np.ndarray]:
    root = ET.fromstring(chain.xml)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    return [np.array([float(v) for v in by_name[n].find("axis").get("xyz").split()])
            for n in chain.joints]


def _com_jacobians(chain: UrdfChain, frames, q):
    """Per moving link with mass: (body k, mass, J_v columns of its centre of mass, world)."""
    n = chain.n
    axes = _axes(chain)
    poses = {link: fk(q) for link, fk in frames.items()}
    z, o = [], []
    for i in range(n):
        H = poses[chain.child_links[i]]
        z.append(H[:3, :3] @ ca.DM(axes[i]))
        o.append(H[:3, 3])
    revolute = [t == "revolute" for t in chain.joint_types]
    out = []
    for k in range(n):
        for (link, mass), com in zip(chain.masses[k], chain.com[k], strict=True):
            H = poses[link]
            c = H[:3, 3] + H[:3, :3] @ ca.DM(com)
            out.append((k, mass, [ca.cross(z[i], c - o[i]) if revolute[i] else z[i]
                                  for i in range(k + 1)]))
    return out


def _inertia_upper(chain: UrdfChain, frames, q, p):
    """The upper triangle of M, each M_ij (i ≤ j) in the axes of joint j's child link.

    Inner products do not depend on the frame they are computed in. In frame j, the pose
    of a link ℓ beyond j is ^jT_ℓ = T_j⁻¹T_ℓ, which depends on q_(j+1) … q_k only, and so
    equals its value with q_1 … q_j set to 0 (where T_j is a constant); joint i < j is
    placed by (^iT_j)⁻¹, likewise from q_(i+1) … q_j. The expressions are then short and
    free of the cancellations of world-frame products (RᵀR = I), which keeps their interval
    enclosures narrow. In particular M depends on q₁ not at all.
    """
    n = chain.n
    axes = [ca.DM(a) for a in _axes(chain)]
    revolute = [t == "revolute" for t in chain.joint_types]

    def zeroed(upto):
        return ca.vertcat(ca.SX.zeros(upto + 1), q[upto + 1:]) if upto + 1 < n else \
            ca.SX.zeros(n)

    def relative(frame_link, target, upto):
        qz = zeroed(upto)
        A, B = frames[frame_link](qz), frames[target](qz)
        R = A[:3, :3].T
        return R @ B[:3, :3], R @ (B[:3, 3] - A[:3, 3])

    upper = [[ca.SX(0) for _ in range(n)] for _ in range(n)]
    for j in range(n):
        # joints i ≤ j in frame j: axis z_i and origin o_i
        z, o = {j: axes[j]}, {j: ca.SX.zeros(3)}
        for i in range(j):
            R_ij, p_ij = relative(chain.child_links[i], chain.child_links[j], i)   # ^iT_j
            z[i] = R_ij.T @ axes[i]
            o[i] = -(R_ij.T @ p_ij)
        for k in range(j, n):
            s_m, s_I = p[2 * k], p[2 * k + 1]
            for (link, mass), com, inertia in zip(chain.masses[k], chain.com[k],
                                                  chain.inertia[k], strict=True):
                R, pos = relative(chain.child_links[j], link, j)                # ^jT_ℓ
                c = pos + R @ ca.DM(com)
                I = ca.DM(np.reshape(inertia, (3, 3)))
                w_j = R.T @ z[j] if revolute[j] else None
                Jv_j = ca.cross(z[j], c - o[j]) if revolute[j] else z[j]
                for i in range(j + 1):
                    Jv_i = ca.cross(z[i], c - o[i]) if revolute[i] else z[i]
                    term = s_m * (mass * ca.dot(Jv_i, Jv_j))
                    if revolute[i] and revolute[j]:
                        w_i = R.T @ z[i]
                        term = term + s_I * ca.dot(w_i, I @ w_j)
                    upper[i][j] = upper[i][j] + term
    return upper


def _dynamics(chain: UrdfChain, frames, q, p, gravity):
    """M (mirrored upper triangle), G and C in SX."""
    n = chain.n
    g = ca.DM(gravity)
    G = [ca.SX(0) for _ in range(n)]
    for k, mass, Jv in _com_jacobians(chain, frames, q):
        for i in range(k + 1):
            G[i] = G[i] - p[2 * k] * mass * ca.dot(Jv[i], g)
    upper = _inertia_upper(chain, frames, q, p)
    M = ca.SX(n, n)
    for i in range(n):
        for j in range(i, n):
            M[i, j] = upper[i][j]
            M[j, i] = upper[i][j]
    # ∂M/∂q from the upper triangle only, mirrored: D(i, j, k) is one node for (i, j), (j, i)
    tri = [(i, j) for i in range(n) for j in range(i, n)]
    dM = ca.jacobian(ca.vertcat(*[upper[i][j] for i, j in tri]), q)
    index = {pair: r for r, pair in enumerate(tri)}

    def D(i, j, k):
        return dM[index[(min(i, j), max(i, j))], k]

    dq = ca.SX.sym("dq", n)
    rows = christoffel(D, [dq[k] for k in range(n)], n, 0.5)
    C = ca.vertcat(*[ca.horzcat(*row) for row in rows])
    return M, C, ca.vertcat(*G), dq


def _adam_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("adam-robotics")
    except PackageNotFoundError:  # pragma: no cover - adam imported from a source tree
        return "unknown"


def urdf_model(path, *, joints=None, gravity=(0.0, 0.0, -9.81), name=None) -> RobotModel:
    """A serial arm from a URDF file.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file (:func:`robot_path` gives the shipped ones).
    joints : sequence of str or None
        The chain's moving joints, root to tip; None: every moving joint of the file (they
        must lie on one chain). Moving joints not named are held at 0.
    gravity : sequence of 3 float
        Gravitational acceleration in the root link's axes [m/s²].
    name : str or None
        The model's name; None: the URDF's robot name.

    Returns
    -------
    RobotModel
        Parameters ``m_scale_<link>, I_scale_<link>`` per moving body (defaults 1),
        ``configuration`` the joints M depends on (found structurally with
        ``casadi.depends_on``), ``source`` the file, its SHA-256 and adam's version.

    Raises
    ------
    ModelError
        See :func:`read_urdf_chain`; also a gravity that is not three finite numbers, and a
        file whose numbers are so large that M or G overflows at q = 0 or 0.7·1.

    Notes
    -----
    The module docstring gives the construction; M, C, G are exact (linear) functions of p.
    """
    try:
        gvec = tuple(float(v) for v in gravity)
    except (TypeError, ValueError):
        raise ModelError(f"gravity: must be three finite numbers, got {gravity!r}") from None
    if len(gvec) != 3 or not all(math.isfinite(v) for v in gvec):
        raise ModelError(f"gravity: must be three finite numbers, got {gravity!r}")
    chain = read_urdf_chain(path, joints)
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise ModelError(f"name: must be a non-empty string, got {name!r}")
    label = name if name is not None else chain.robot
    n = chain.n
    q = ca.SX.sym("q", n)
    p = ca.SX.sym("p", 2 * n)
    M, C, G, dq = _dynamics(chain, _frames(chain), q, p, gvec)
    # common subexpressions merged (about half the instructions of M and C for 7 joints)
    M, C, G = ca.cse(M), ca.cse(C), ca.cse(G)
    configuration = tuple(i for i in range(n) if ca.depends_on(M, q[i]))
    probe = ca.Function("probe", [q, p], [M, G])
    for q0 in (np.zeros(n), np.full(n, 0.7)):
        if not all(np.all(np.isfinite(np.asarray(v))) for v in probe(q0, np.ones(2 * n))):
            raise ModelError(f"urdf {Path(chain.path).name}: M or G is not finite at q = "
                             f"{q0[0]:g}·1; the masses, inertias, lengths and gravity must be "
                             "of physical size")
    prefix = "flnn_" + re.sub(r"\W", "_", label)
    param_names = tuple(f"{kind}_scale_{link}" for link in chain.child_links
                        for kind in ("m", "I"))
    return RobotModel(
        name=label,
        source=(f"URDF {Path(chain.path).name} (sha256 {chain.sha256}); M, C, G assembled "
                f"from the link frames of adam-robotics {_adam_version()} "
                "(adam.casadi.KinDynComputations), C from the Christoffel symbols of M"),
        joints=chain.joints, joint_types=chain.joint_types, param_names=param_names,
        default_params=tuple(1.0 for _ in param_names), configuration=configuration,
        functions=model_functions_from(q, dq, p, M, C, G, prefix=prefix))


# --------------------------------------------------------------------------- SX in intervals
_UNARY = {ca.OP_NEG: "neg", ca.OP_SQ: "square", ca.OP_TWICE: "twice", ca.OP_INV: "inv",
          ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_SQRT: "sqrt", ca.OP_FABS: "abs",
          ca.OP_EXP: "exp", ca.OP_ASSIGN: "assign"}
_BINARY = {ca.OP_ADD: "add", ca.OP_SUB: "sub", ca.OP_MUL: "mul", ca.OP_DIV: "div"}
_OP_NAMES = {getattr(ca, k): k[3:].lower() for k in dir(ca) if k.startswith("OP_")}


class _IntervalOps:
    def __init__(self, lower, upper):
        self.lower, self.upper = lower, upper

    def input(self, col):
        return Interval(self.lower[:, col].copy(), self.upper[:, col].copy())

    def const(self, v):
        return Interval.point(np.full(self.lower.shape[0], float(v)))

    @staticmethod
    def apply(name, x):
        if name == "neg":
            return -x
        if name == "square":
            return x.square()
        if name == "twice":
            return x + x
        if name == "inv":
            return x.reciprocal()
        if name == "assign":
            return x
        return getattr(x, name)()

    @staticmethod
    def binary(name, x, y):
        if name == "mul" and x is y:
            return x.square()
        return {"add": x.__add__, "sub": x.__sub__, "mul": x.__mul__,
                "div": x.__truediv__}[name](y)

    @staticmethod
    def interval(x):
        return x

    @staticmethod
    def extreme(largest, x, y):
        pick = np.maximum if largest else np.minimum
        return Interval(pick(x.lo, y.lo), pick(x.hi, y.hi))


class _AffineOps(_IntervalOps):
    def __init__(self, lower, upper):
        super().__init__(lower, upper)
        self.varying = np.flatnonzero(np.any(upper > lower, axis=0))
        mid = 0.5 * lower[:, self.varying] + 0.5 * upper[:, self.varying]
        rad = np.maximum(up(upper[:, self.varying] - mid), up(mid - lower[:, self.varying]))
        forms = Affine.variables(mid, rad)
        self.forms = dict(zip(self.varying.tolist(), forms, strict=True))
        B = lower.shape[0]
        self.zero = Affine(np.zeros(B), np.zeros((B, len(self.varying))), np.zeros(B))

    def input(self, col):
        if col in self.forms:
            return self.forms[col]
        return Affine(self.lower[:, col].copy(), self.zero.a, self.zero.e)

    def const(self, v):
        return Affine.constant(float(v), self.zero)

    @staticmethod
    def apply(name, x):
        if name == "exp":
            return Affine.from_interval(x.interval().exp(), x.n)
        if name == "twice":
            return x.scale(2.0)
        if name == "inv":
            return x.reciprocal()
        return _IntervalOps.apply(name, x)

    @staticmethod
    def interval(x):
        return x.interval()

    @staticmethod
    def extreme(largest, x, y):
        return Affine.from_interval(_IntervalOps.extreme(largest, x.interval(), y.interval()),
                                    x.n)


def _run_sx(function: ca.Function, ops):
    """Run an SX function's instruction list in ``ops``; one value per output nonzero."""
    if not function.is_a("SXFunction"):
        raise ValueError(f"function {function.name()}: must be an SX function")
    offsets = np.cumsum([0] + [function.nnz_in(i) for i in range(function.n_in())])
    work = [None] * function.sz_w()
    outputs = [[None] * function.nnz_out(i) for i in range(function.n_out())]
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        if op == ca.OP_INPUT:
            i_in, nz = function.instruction_input(k)
            work[function.instruction_output(k)[0]] = ops.input(int(offsets[i_in] + nz))
        elif op == ca.OP_OUTPUT:
            i_out, nz = function.instruction_output(k)
            outputs[i_out][nz] = work[function.instruction_input(k)[0]]
        elif op == ca.OP_CONST:
            work[function.instruction_output(k)[0]] = ops.const(function.instruction_constant(k))
        elif op in _BINARY:
            a, b = function.instruction_input(k)
            work[function.instruction_output(k)[0]] = ops.binary(_BINARY[op], work[a], work[b])
        elif op in (ca.OP_FMIN, ca.OP_FMAX):
            a, b = function.instruction_input(k)
            work[function.instruction_output(k)[0]] = ops.extreme(op == ca.OP_FMAX, work[a],
                                                                  work[b])
        elif op in _UNARY:
            a = function.instruction_input(k)[0]
            work[function.instruction_output(k)[0]] = ops.apply(_UNARY[op], work[a])
        else:
            raise ValueError(f"function {function.name()}: operation "
                             f"{_OP_NAMES.get(op, op)} has no interval enclosure here")
    return outputs


def evaluate_sx_intervals(function: ca.Function, boxes, *, arithmetic: str = "affine"):
    """Enclose the outputs of a CasADi SX function over many boxes of its inputs.

    Parameters
    ----------
    function : casadi.Function
        An SX function (``is_a("SXFunction")``) of + − × ÷, neg, sq, twice, 1/x, sin, cos,
        sqrt, fabs, exp, fmin and fmax (CasADi writes integer powers with sq and ×).
    boxes : (lower, upper)
        Two (B, N) arrays: per box, bounds of every input nonzero, inputs in order
        (N = Σ ``function.nnz_in(i)``); a coordinate with lower = upper is that float.
    arithmetic : str
        ``affine`` (reduced affine forms whose shared symbols are the varying coordinates:
        enclosures of first order in the width) or ``interval`` (the natural interval
        extension).

    Returns
    -------
    list of Interval
        One per output; ``lo`` and ``hi`` of shape (B, rows, columns), structural zeros
        exactly 0.

    Raises
    ------
    ValueError
        For a function that is not SX, boxes of the wrong shape or lower > upper, or an
        operation without an enclosure here.

    Notes
    -----
    The instruction list (``instruction_id``, ``instruction_input``,
    ``instruction_output``, ``instruction_constant``) is executed once for all boxes with
    :class:`flnn_sym.proof.intervals.Interval` or :class:`~flnn_sym.proof.intervals.Affine`
    operands; every operation there encloses the exact result, so each output interval
    contains the function's exact value (real arithmetic on the SX constants) at every
    point of its box.
    """
    lower, upper = (np.atleast_2d(np.asarray(b, dtype=float)) for b in boxes)
    N = sum(function.nnz_in(i) for i in range(function.n_in()))
    if lower.shape != upper.shape or lower.shape[1] != N:
        raise ValueError(f"boxes: lower and upper must be (B, {N}) arrays")
    if np.any(~(lower <= upper)):
        raise ValueError("boxes: lower must be <= upper (and not NaN)")
    if arithmetic not in ("affine", "interval"):
        raise ValueError(f"arithmetic: must be affine or interval, got {arithmetic!r}")
    ops = (_AffineOps if arithmetic == "affine" else _IntervalOps)(lower, upper)
    B = lower.shape[0]
    out = []
    for i_out, values in enumerate(_run_sx(function, ops)):
        sp_out = function.sparsity_out(i_out)
        lo = np.zeros((B, sp_out.size1(), sp_out.size2()))
        hi = np.zeros_like(lo)
        rows, cols = sp_out.get_triplet()
        for v, r, c in zip(values, rows, cols, strict=True):
            iv = ops.interval(v)
            lo[:, r, c], hi[:, r, c] = iv.lo, iv.hi
        out.append(Interval(lo, hi))
    return out


# --------------------------------------------------------------------------- eigenvalue bounds
def _verified_pd(A: np.ndarray, shift: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
    """True where A − shift·I − diag(diagonal) (exact floats) is positive definite.

    Interval Cholesky: the exact pivots of the matrix lie in the outward-rounded intervals,
    so positive lower ends prove every pivot positive.
    """
    K, n, _ = A.shape
    L = [[None] * n for _ in range(n)]
    ok = np.ones(K, dtype=bool)
    for j in range(n):
        d = Interval.point(A[:, j, j]) - (Interval.point(shift) + Interval.point(diagonal[:, j]))
        for k in range(j):
            d = d - L[j][k].square()
        ok &= d.lo > 0
        d = Interval(np.where(ok, d.lo, 1.0), np.where(ok, d.hi, 1.0))
        L[j][j] = d.sqrt()
        for i in range(j + 1, n):
            v = Interval.point(A[:, i, j])
            for k in range(j):
                v = v - L[i][k] * L[j][k]
            L[i][j] = v / L[j][j]
    return ok


def _lambda_min_lower(A: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
    """Rigorous lower bounds on λ_min(A − diag(diagonal)), A symmetric floats (K, n, n)."""
    n = A.shape[1]
    approx = A - diagonal[:, :, None] * np.eye(n)
    lam = np.linalg.eigvalsh(approx)[:, 0]
    scale = np.max(np.abs(approx), axis=(1, 2)) * n
    out = np.full(lam.shape, -np.inf)
    todo = np.ones(lam.shape, dtype=bool)
    for tau in (2.0**-40, 2.0**-30, 2.0**-20):
        shift = lam - tau * scale - 1e-300
        ok = todo & _verified_pd(A, shift, diagonal)
        out = np.where(ok, shift, out)
        todo &= ~ok
        if not todo.any():
            break
    return out


@dataclass(frozen=True)
class _Bounds:
    lam_min: np.ndarray      # rigorous lower bound of λ_min over each box
    lam_max: np.ndarray      # rigorous upper bound of λ_max over each box
    split: np.ndarray        # per box, the coordinate (index into the box) to bisect


def _box_eigen_bounds(M: ca.Function, lower: np.ndarray, upper: np.ndarray,
                      max_vertices: int = 256) -> _Bounds:
    """Rigorous λ_min lower and λ_max upper bounds of M over each box (rows of lower/upper).

    M(x) = M₀ + Σ_k ε_k A_k + E with |E| ≤ e (affine forms); λ_min is concave and λ_max
    convex in ε, so their extremes over ε ∈ [−1, 1]^d sit at vertices; each vertex matrix
    is formed in floats (its rounding bounded entrywise by P together with E). With
    Δ = diag(Σ_j P_ij t_j/t_i) for a positive t, −Δ ⪯ M(x) − V(ε) ⪯ Δ, so
    λ_min(M(x)) ≥ min_v λ_min(V_v − Δ) and λ_max(M(x)) ≤ max_v λ_max(V_v + Δ), each
    verified by interval Cholesky; t = 1 and t along M₀'s extreme eigenvector (loss about
    vᵀPv) are both tried (each sharper than Weyl's ‖P‖∞).
    Beyond ``max_vertices`` vertices, M₀ alone with Σ|A_k| moved into E.
    """
    ops = _AffineOps(lower, upper)
    forms = _run_sx(M, ops)[0]
    sp_out = M.sparsity_out(0)
    n = sp_out.size1()
    B, d = lower.shape[0], len(ops.varying)
    c = np.zeros((B, n, n))
    a = np.zeros((B, d, n, n))
    e = np.zeros((B, n, n))
    rows, cols = sp_out.get_triplet()
    sensitivity = np.zeros((B, d))
    for f, r, col in zip(forms, rows, cols, strict=True):
        c[:, r, col] = f.c
        a[:, :, r, col] = f.a
        e[:, r, col] = f.e
        sensitivity += np.abs(f.a) + f.weights()
    # bisect where the forms vary most: |a_k| plus the share of the error radius that the
    # arithmetic attributes to coordinate k (a heuristic; no bound uses it)
    split = ops.varying[np.argmax(sensitivity, axis=1)] if d else np.zeros(B, dtype=int)
    absolute = up(np.abs(c) + np.sum(np.abs(a), axis=1))
    if 2**d > max_vertices:
        e = up(e + np.sum(np.abs(a), axis=1))
        a = np.zeros((B, 0, n, n))
        d = 0
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=d))).reshape(-1, d)
    V = c[:, None] + np.einsum("vd,bdij->bvij", signs, a)
    rounding = up(2.0**-50 * (d + 1) * absolute)
    P = up(e + rounding)                           # |M(x) − V(ε)| ≤ P entrywise
    # for symmetric E with |E| ≤ P and any t > 0: xᵀEx ≥ −Σ_ij P_ij|x_i||x_j| ≥
    # −Σ_i x_i² Σ_j P_ij t_j/t_i (by 2|x_i||x_j| ≤ x_i² t_j/t_i + x_j² t_i/t_j), so
    # −Δ(t) ⪯ M(x) − V(ε) ⪯ Δ(t) with Δ(t) = diag(Σ_j P_ij t_j/t_i). Two t, the better
    # bound kept: t = 1 (row sums) and the modulus of M₀'s extreme eigenvector v (floored at
    # 0.1 of its largest entry), for which vᵀΔ(t)v ≈ vᵀPv, the least first-order loss.
    _, vectors = np.linalg.eigh(np.where(np.isfinite(c), c, 0.0))
    flat = V.reshape(-1, n, n)
    bound = {"min": np.full(B, -np.inf), "max": np.full(B, np.inf)}
    for (end, column), floor in itertools.product((("min", 0), ("max", -1)), (1.0, 0.1)):
        t = np.abs(vectors[:, :, column])
        t = np.maximum(t, floor * np.max(t, axis=1, keepdims=True))
        ratio = up(t[:, None, :] / np.nextafter(t[:, :, None], 0.0))        # ≥ t_j / t_i
        shift = up(np.sum(up(P * ratio), axis=2))
        bad = ~np.all(np.isfinite(shift), axis=1)
        per_vertex = np.repeat(np.where(bad[:, None], 0.0, shift), V.shape[1], axis=0)
        if end == "min":
            v = np.min(_lambda_min_lower(flat, per_vertex).reshape(B, -1), axis=1)
            bound[end] = np.maximum(bound[end], np.where(bad, -np.inf, v))
        else:
            v = np.max(-_lambda_min_lower(-flat, per_vertex).reshape(B, -1), axis=1)
            bound[end] = np.minimum(bound[end], np.where(bad, np.inf, v))
    return _Bounds(bound["min"], bound["max"], split)


def eigen_bounds(M: ca.Function, lower, upper, *, rtol: float = BOUND_RTOL,
                 max_boxes: int = 20_000, batch: int = 256) -> tuple[Extreme, Extreme]:
    """Prove min λ_min(M) and max λ_max(M) over a box by branch and bound.

    Parameters
    ----------
    M : casadi.Function
        An SX function ``M(x) -> (n, n)`` symmetric (of one input vector x).
    lower, upper : (d,) array_like
        The box of x.
    rtol : float
        Stop when (certified − attained) ≤ rtol·|attained|.
    max_boxes : int
        Budget of boxes per extreme; the bounds are sound whatever it is.
    batch : int
        Boxes split per round (evaluated together).

    Returns
    -------
    (Extreme, Extreme)
        max −λ_min(M) (so ``-certified`` is a proved lower bound on λ_min) and
        max λ_max(M), each with the attained value and its point.

    Notes
    -----
    On each box the entries of M are affine forms (:func:`evaluate_sx_intervals`' affine
    arithmetic); λ_min is concave and λ_max convex in the forms' shared symbols, so their
    extremes over the box of symbols are at its vertices: the vertex matrices' eigenvalues
    are verified by interval Cholesky and the forms' error radii enter by Weyl's inequality.
    The enclosure is of second order in the box width, so the gap closes quickly. Best
    first: the boxes with the weakest bounds are bisected along their widest coordinate
    (relative to the root box); boxes already within the gap are set aside with their
    bound, which stays part of the certified value.
    """
    lower = np.asarray(lower, dtype=float).reshape(-1)
    upper = np.asarray(upper, dtype=float).reshape(-1)
    return (_certify(M, lower, upper, "min", rtol, max_boxes, batch),
            _certify(M, lower, upper, "max", rtol, max_boxes, batch))


def _point_eigs(M: ca.Function, X: np.ndarray) -> np.ndarray:
    n = M.size1_out(0)
    flat = np.asarray(M.map(X.shape[0])(X.T))          # (n, B·n): the B matrices side by side
    mats = flat.reshape(n, X.shape[0], n).transpose(1, 0, 2)
    return np.linalg.eigvalsh(0.5 * (mats + np.transpose(mats, (0, 2, 1))))


def _certify(M, lower, upper, sense, rtol, max_boxes, batch) -> Extreme:
    sign = -1.0 if sense == "min" else 1.0

    def bound(lo, hi):
        b = _box_eigen_bounds(M, lo, hi)
        return (-b.lam_min if sense == "min" else b.lam_max), b.split

    def value(X):
        eig = _point_eigs(M, X)
        return sign * (eig[:, 0] if sense == "min" else eig[:, -1])

    lo, hi = lower[None].copy(), upper[None].copy()
    U, S = bound(lo, hi)
    centre = 0.5 * (lo + hi)
    start = np.vstack([centre, lo, hi])
    v = value(start)
    best, best_x = float(np.max(v)), start[int(np.argmax(v))].copy()
    set_aside = -np.inf
    boxes = 1
    while True:
        threshold = best + rtol * max(abs(best), 1e-300)
        top = max(float(np.max(U)) if U.size else -np.inf, set_aside)
        done = top <= threshold
        if done or boxes >= max_boxes or U.size == 0:
            return Extreme(certified=top, sampled=best, argmax=tuple(float(x) for x in best_x),
                           boxes=boxes, converged=bool(done))
        keep = U > threshold
        if not keep.all():
            set_aside = max(set_aside, float(np.max(U[~keep])))
            lo, hi, U, S = lo[keep], hi[keep], U[keep], S[keep]
        take = np.argsort(-U)[:min(batch, (max_boxes - boxes + 1) // 2, U.size)]
        rest = np.setdiff1d(np.arange(U.size), take)
        plo, phi = lo[take], hi[take]
        k = S[take]
        mid = 0.5 * (plo[np.arange(len(k)), k] + phi[np.arange(len(k)), k])
        left_hi, right_lo = phi.copy(), plo.copy()
        left_hi[np.arange(len(k)), k] = mid
        right_lo[np.arange(len(k)), k] = mid
        clo, chi = np.vstack([plo, right_lo]), np.vstack([left_hi, phi])
        cU, cS = bound(clo, chi)
        boxes += clo.shape[0]
        centres = 0.5 * (clo + chi)
        v = value(centres)
        if float(np.max(v)) > best:
            best, best_x = float(np.max(v)), centres[int(np.argmax(v))].copy()
        lo, hi = np.vstack([lo[rest], clo]), np.vstack([hi[rest], chi])
        U, S = np.concatenate([U[rest], cU]), np.concatenate([S[rest], cS])


def _configuration_function(model: RobotModel, p: np.ndarray) -> ca.Function:
    """M as a function of the configuration coordinates alone, at the parameter values p."""
    x = ca.SX.sym("x", len(model.configuration))
    q = ca.SX.zeros(model.n)
    for k, i in enumerate(model.configuration):
        q[i] = x[k]
    M = model.functions.M(q, ca.DM(p))
    return ca.Function(f"{model.functions.M.name()}_conf", [x], [M])


def _configuration_box(model: RobotModel, q_lower, q_upper):
    conf = list(model.configuration)
    lo = np.array([-math.pi if model.joint_types[i] == "revolute" else -math.inf
                   for i in conf])
    hi = -lo
    if q_lower is not None:
        lo = np.asarray(q_lower, dtype=float).reshape(-1)[conf]
    if q_upper is not None:
        hi = np.asarray(q_upper, dtype=float).reshape(-1)[conf]
    for k, i in enumerate(conf):
        if not (math.isfinite(lo[k]) and math.isfinite(hi[k]) and lo[k] <= hi[k]):
            raise ModelError(f"q range of joint {model.joints[i]}: must be finite with lower "
                             f"<= upper (a prismatic joint needs its limits), got "
                             f"[{lo[k]:g}, {hi[k]:g}]")
    return lo, hi


def urdf_inertia_bounds(model: RobotModel, lower=None, upper=None, *, q_lower=None,
                        q_upper=None, rtol: float = BOUND_RTOL,
                        max_boxes: int = 20_000) -> InertiaBounds:
    """Proved bounds on λ(M), m and c₀ of eq. (11) over the configuration and a box of p.

    Parameters
    ----------
    model : RobotModel
        A model from :func:`urdf_model`.
    lower, upper : sequence of float or None
        The parameter box (each scale factor > 0); None: the default parameters.
    q_lower, q_upper : sequence of float or None
        Ranges of all n joint coordinates (only the configuration ones are used); None:
        [−π, π] for a revolute joint (all angles: M is 2π-periodic); a prismatic joint
        needs its range.
    rtol : float
        Relative gap of the branch and bound.
    max_boxes : int
        Box budget of each extreme.

    Returns
    -------
    InertiaBounds
        ``lam_min_M`` (max −λ_min), ``lam_max_M``, m = 1/max λ_max(M) (rounded down) and
        c₀ = √n · max(|1 − 1/λ_lo|, |1 − 1/λ_hi|) (rounded up) ≥ ‖I − M⁻¹‖_F, with
        ``frobenius_sq`` holding c₀² and the largest ‖I − M⁻¹‖_F² at the attained points.

    Raises
    ------
    ModelError
        A box that is not positive, finite and ordered; a q range that is not finite.

    Notes
    -----
    M = Σ_j p_j M_j(q) with every M_j ⪰ 0 (module docstring), so over the box of p the
    smallest λ_min is at the lower corner and the largest λ_max at the upper corner; the
    branch and bound (:func:`eigen_bounds`) then runs over the configuration coordinates
    only. ‖I − M⁻¹‖_F² = Σ(1 − 1/λ_i)² ≤ n·max over [λ_lo, λ_hi] of (1 − 1/λ)², at an end.
    """
    p_lo = model.params(model.default_params if lower is None else lower)
    p_hi = model.params(model.default_params if upper is None else upper)
    if np.any(p_lo <= 0) or np.any(p_hi < p_lo):
        raise ModelError("parameter box: scale factors must satisfy 0 < lower <= upper")
    q_lo, q_hi = _configuration_box(model, q_lower, q_upper)
    if not model.configuration:         # M constant: one box of no coordinates
        q_lo, q_hi = np.zeros(0), np.zeros(0)
    lam_min = _certify(_configuration_function(model, p_lo), q_lo, q_hi, "min", rtol,
                       max_boxes, 256)
    lam_max = _certify(_configuration_function(model, p_hi), q_lo, q_hi, "max", rtol,
                       max_boxes, 256)
    lo_cert, hi_cert = -lam_min.certified, lam_max.certified
    n = model.n
    if lo_cert > 0 and math.isfinite(hi_cert):
        worst = max(abs(1 - 1 / lo_cert), abs(1 - 1 / hi_cert))
        c0 = math.nextafter(math.nextafter(math.sqrt(n), math.inf) * math.nextafter(
            worst * (1 + 2**-50), math.inf), math.inf)
        m = math.nextafter(1.0 / hi_cert, 0.0)
    else:
        c0, m = math.inf, 0.0
    samples = [np.asarray(lam_min.argmax), np.asarray(lam_max.argmax)]
    frob = 0.0
    for x, p in itertools.product(samples, (p_lo, p_hi)):
        Mx = np.asarray(_configuration_function(model, p)(x))
        frob = max(frob, float(np.sum((np.eye(n) - np.linalg.inv(Mx)) ** 2)))
    frobenius = Extreme(certified=c0 * c0, sampled=frob, argmax=lam_min.argmax,
                        boxes=lam_min.boxes + lam_max.boxes,
                        converged=lam_min.converged and lam_max.converged)
    return InertiaBounds(lam_max_M=lam_max, lam_min_M=lam_min, frobenius_sq=frobenius,
                         m=m, c0=c0, m_sampled=1.0 / lam_max.sampled,
                         c0_sampled=math.sqrt(frob))


# --------------------------------------------------------------------------- checks
def check_symmetric(M: ca.SX, *, id: str = "urdf.M_symmetric") -> Check:
    """M = Mᵀ, structurally: each (j, i) entry is the same SX node as (i, j).

    Parameters
    ----------
    M : casadi.SX
        (n, n) inertia matrix.
    id : str
        Check identifier.

    Returns
    -------
    Check
        ``identity``, ``symbolic``; the first asymmetric pair in the detail if it fails.

    Notes
    -----
    Identical nodes are equal for every value of q and p, so this is an exact proof;
    entries that are equal but built apart would fail it (not recognised, never wrong).
    """
    n = M.size1()
    for i in range(n):
        for j in range(i + 1, n):
            if not ca.is_equal(M[i, j], M[j, i], 0):
                return Check(id, "(1)", "identity", "symbolic", False,
                             f"M[{i + 1},{j + 1}] and M[{j + 1},{i + 1}] are different "
                             "expressions")
    return Check(id, "(1)", "identity", "symbolic", True,
                 f"M = M^T: each of the {n * (n - 1) // 2} entries below the diagonal is the "
                 "same expression as its mirror (M is assembled from its upper triangle)")


def check_linear_in_params(model: RobotModel, *, id: str = "urdf.linear_in_p") -> Check:
    """M, C and G are linear (homogeneous) in p, structurally.

    Parameters
    ----------
    model : RobotModel
        The model.
    id : str
        Check identifier.

    Returns
    -------
    Check
        ``identity``, ``symbolic``: ∂(M, C, G)/∂p does not depend on p (``depends_on``)
        and M, C, G vanish at p = 0.

    Notes
    -----
    An expression whose Jacobian in p is free of p is affine in p; with its value at p = 0
    identically 0 it is linear. Both facts are read off the SX graph, for every q, q̇.
    """
    f = model.functions
    n, npar = model.n, len(model.param_names)
    q, dq, p = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("p", npar)
    parts = {"M": f.M(q, p), "C": f.C(q, dq, p), "G": f.G(q, p)}
    for name, expr in parts.items():
        J = ca.jacobian(ca.vec(expr), p)
        at_zero = ca.substitute(ca.vec(expr), p, ca.SX.zeros(npar))
        if ca.depends_on(J, p) or not ca.simplify(at_zero).is_zero():
            return Check(id, "(1)", "identity", "symbolic", False,
                         f"{name} is not linear in p (its Jacobian in p depends on p, or it "
                         "does not vanish at p = 0)")
    return Check(id, "(1)", "identity", "symbolic", True,
                 f"M, C and G are linear in the {npar} scale factors: their Jacobians in p "
                 "are free of p and they vanish at p = 0 (structural)")


def check_mass_properties(chain: UrdfChain, *, id: str = "urdf.mass_properties") -> Check:
    """Every moving link's mass is positive and its inertia positive definite, exactly.

    Parameters
    ----------
    chain : UrdfChain
        The chain from :func:`read_urdf_chain`.
    id : str
        Check identifier.

    Returns
    -------
    Check
        ``inequality``, ``symbolic``: m > 0 and the leading minors of each inertia > 0 in
        exact rational arithmetic on its floats.

    Notes
    -----
    These are the premises of M_j ⪰ 0 for every coefficient of p, on which the monotonicity
    of M in p (and so the inertia bounds over a parameter box) rests.
    """
    count, bad = 0, []
    for masses, inertias in zip(chain.masses, chain.inertia, strict=True):
        for (link, mass), inertia in zip(masses, inertias, strict=True):
            count += 1
            if not (mass > 0 and _positive_definite_exact(np.reshape(inertia, (3, 3)))):
                bad.append(link)
    ok = not bad
    detail = (f"{count} moving links: every mass > 0 and every inertia positive definite "
              "(Sylvester, exact rationals), so each dM/dp_j is a positive semidefinite Gram "
              "form" if ok else f"link {bad[0]}: mass or inertia not positive")
    return Check(id, "(1)", "inequality", "symbolic", ok, detail)


def check_coriolis_template(n: int, template=christoffel, *,
                            id: str = "urdf.coriolis") -> tuple[Check, Check]:
    """Ṁ − 2C is skew and C q̇ is the Coriolis vector, for the template that builds C.

    Parameters
    ----------
    n : int
        Number of joints.
    template : callable
        ``template(D, dq, n, half)`` as :func:`christoffel` (called with polynomials).
    id : str
        Prefix of the two check identifiers (``.skew``, ``.vector``).

    Returns
    -------
    (Check, Check)
        ``identity``, ``symbolic``: with ∂M_ij/∂q_k = d_ijk independent symbols symmetric
        in (i, j), N = Ṁ − 2C with Ṁ_ij = Σ_k d_ijk q̇_k satisfies N + Nᵀ = 0, and
        (C q̇)_i = Σ_jk d_ijk q̇_j q̇_k − ½ Σ_jk d_jki q̇_j q̇_k (the Coriolis and centripetal
        terms of Lagrange's equations), both decided exactly in the polynomial ring
        Q[d, q̇] (SymPy's ``sympy.polys.rings``, where a polynomial is 0 only if every
        coefficient is).

    Notes
    -----
    An identity for independent symbols holds for every M, so it holds for the model's,
    whose ∂M/∂q is symmetric in (i, j) structurally and whose C is this template applied
    to it (:func:`_dynamics`).
    """
    keys = [(i, j, k) for i in range(n) for j in range(i, n) for k in range(n)]
    names = [f"d_{i + 1}_{j + 1}_{k + 1}" for i, j, k in keys] + [f"dq{k + 1}" for k in range(n)]
    R, *gens = ring(",".join(names), QQ)          # exact polynomials over the rationals
    d = dict(zip(keys, gens[:len(keys)], strict=True))
    dq = gens[len(keys):]

    def D(i, j, k):
        return d[(min(i, j), max(i, j), k)]

    half = R(QQ(1, 2))
    C = template(D, dq, n, half)
    N = [[sum((D(i, j, k) * dq[k] for k in range(n)), R(0)) - 2 * C[i][j] for j in range(n)]
         for i in range(n)]
    skew = all(N[i][j] + N[j][i] == 0 for i in range(n) for j in range(n))
    lagrange = [sum((D(i, j, k) * dq[j] * dq[k] for j in range(n) for k in range(n)), R(0))
                - half * sum((D(j, k, i) * dq[j] * dq[k] for j in range(n) for k in range(n)),
                             R(0)) for i in range(n)]
    vector = all(sum((C[i][j] * dq[j] for j in range(n)), R(0)) - lagrange[i] == 0
                 for i in range(n))
    return (
        Check(f"{id}.skew", "(1)", "identity", "symbolic", skew,
              "Mdot - 2C is skew-symmetric: (Mdot - 2C) + (Mdot - 2C)^T is the zero polynomial "
              f"for the Christoffel template with independent dM_ij/dq_k (n = {n})"
              if skew else "(Mdot - 2C) + (Mdot - 2C)^T is not the zero polynomial"),
        Check(f"{id}.vector", "(1)", "identity", "symbolic", vector,
              "C dq = Mdot dq - 1/2 d(dq^T M dq)/dq (Lagrange's equations), an identity of "
              f"polynomials for the Christoffel template (n = {n})"
              if vector else "C dq differs from Mdot dq - 1/2 d(dq^T M dq)/dq"),
    )


def _random_states(model: RobotModel, samples: int, seed: int):
    rng = np.random.default_rng(seed)
    n = model.n
    q = rng.uniform(-math.pi, math.pi, (samples, n))
    dq = rng.uniform(-2.0, 2.0, (samples, n))
    return q, dq


def check_skew_sampled(model: RobotModel, *, samples: int = 16, seed: int = 0,
                       id: str = "urdf.skew_sampled") -> Check:
    """xᵀ(Ṁ − 2C)x = 0 at random states, with Ṁ by forward differentiation of M.

    Parameters
    ----------
    model : RobotModel
        The model.
    samples : int
        Random (q, q̇, x) triples, at the default parameters.
    seed : int
        Seed of the sample.
    id : str
        Check identifier.

    Returns
    -------
    Check
        ``identity``, ``sampled``: the largest |xᵀ(Ṁ − 2C)x| / (‖Ṁ‖ + 2‖C‖) ≤ 1e-12.

    Notes
    -----
    Ṁ = Σ_k ∂M/∂q_k q̇_k is computed here by CasADi's ``jtimes`` from the M function, apart
    from the construction of C; a sampled check, reported as such.
    """
    n = model.n
    q, dq, p = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("p", len(model.param_names))
    Mdot = ca.reshape(ca.jtimes(ca.vec(model.functions.M(q, p)), q, dq), n, n)
    f = ca.Function("skew", [q, dq, p], [Mdot, model.functions.C(q, dq, p)])
    Q, DQ = _random_states(model, samples, seed)
    X = np.random.default_rng(seed + 1).normal(size=(samples, n))
    worst = 0.0
    for qi, dqi, x in zip(Q, DQ, X, strict=True):
        Md, C = (np.asarray(v) for v in f(qi, dqi, model.default_params))
        scale = np.linalg.norm(Md) + 2 * np.linalg.norm(C)
        worst = max(worst, abs(float(x @ (Md - 2 * C) @ x)) / (scale * (x @ x)))
    ok = bool(worst <= 1e-12)
    return Check(id, "(1)", "identity", "sampled", ok,
                 f"x^T (Mdot - 2C) x = 0 at {samples} random states, Mdot by forward "
                 f"differentiation of M: largest relative |x^T (Mdot - 2C) x| "
                 f"{format_residual(worst)}")


def check_inertia_bounds(bounds: InertiaBounds, model: RobotModel, lower=None, upper=None, *,
                         q_lower=None, q_upper=None, samples: int = 64, seed: int = 0,
                         id: str = "urdf.inertia") -> tuple[Check, Check, Check]:
    """The proved inertia bounds as checks, and a sampled test that they hold.

    Parameters
    ----------
    bounds : InertiaBounds
        From :func:`urdf_inertia_bounds`.
    model : RobotModel
        The model they are for.
    lower, upper : sequence of float or None
        The parameter box they were proved over.
    q_lower, q_upper : sequence of float or None
        The joint ranges they were proved over.
    samples : int
        Random points of the configuration box × the parameter box.
    seed : int
        Seed of the sample.
    id : str
        Prefix of the identifiers (``.positive_definite``, ``.bounds``, ``.sampled``).

    Returns
    -------
    (Check, Check, Check)
        Positive definiteness (``inequality``, ``interval``: the proved lower bound of
        λ_min(M) is > 0), the bounds λ_lo ≤ λ(M) ≤ λ_hi with m and c₀ (``bound``,
        ``interval``) and every sampled eigenvalue inside them (``bound``, ``sampled``).

    Notes
    -----
    The first two rest on the branch and bound alone; the third catches a bound that is
    wrong at some point.
    """
    lam_lo, lam_hi = -bounds.lam_min_M.certified, bounds.lam_max_M.certified
    p_lo = model.params(model.default_params if lower is None else lower)
    p_hi = model.params(model.default_params if upper is None else upper)
    q_lo, q_hi = _configuration_box(model, q_lower, q_upper)
    rng = np.random.default_rng(seed)
    worst_lo, worst_hi = math.inf, -math.inf
    for _ in range(samples):
        q = np.zeros(model.n)
        q[list(model.configuration)] = rng.uniform(q_lo, q_hi)
        p = rng.uniform(p_lo, p_hi)
        lam = np.linalg.eigvalsh(np.asarray(model.functions.M(q, p)))
        worst_lo, worst_hi = min(worst_lo, lam[0]), max(worst_hi, lam[-1])
    conf = ", ".join(f"q{i + 1}" for i in model.configuration) or "no coordinate"
    where = (f"over {conf} and the box of the {len(model.param_names)} scale factors "
             f"({bounds.lam_min_M.boxes} + {bounds.lam_max_M.boxes} boxes)")
    pd = bool(lam_lo > 0)
    converged = bounds.lam_min_M.converged and bounds.lam_max_M.converged
    return (
        Check(f"{id}.positive_definite", "(1)", "inequality", "interval", pd,
              f"M is positive definite {where}: lambda_min(M) >= {lam_lo:.6g} "
              f"(attained {-bounds.lam_min_M.sampled:.6g})" if pd else
              f"lambda_min(M) is not proved positive {where}: lower bound {lam_lo:.6g}"),
        Check(f"{id}.bounds", "(11)", "bound", "interval", bool(pd and math.isfinite(lam_hi)),
              f"{lam_lo:.6g} <= lambda(M) <= {lam_hi:.6g} {where}; attained "
              f"{-bounds.lam_min_M.sampled:.6g} and {bounds.lam_max_M.sampled:.6g}"
              f"{'' if converged else ' (budget reached before the gap)'}; m = {bounds.m:.6g}, "
              f"c0 = {bounds.c0:.6g}"),
        Check(f"{id}.sampled", "(11)", "bound", "sampled",
              bool(lam_lo <= worst_lo and worst_hi <= lam_hi),
              f"at {samples} random points of the configuration and parameter box the "
              f"eigenvalues of M lie in [{worst_lo:.6g}, {worst_hi:.6g}], inside "
              f"[{lam_lo:.6g}, {lam_hi:.6g}]" if lam_lo <= worst_lo and worst_hi <= lam_hi else
              f"a sampled eigenvalue of M ({worst_lo:.6g} or {worst_hi:.6g}) lies outside "
              f"[{lam_lo:.6g}, {lam_hi:.6g}]"),
    )


def _pinocchio_model(model: RobotModel, path, gravity):
    """Pinocchio's model of the file, reduced to the chain (other joints locked at 0)."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(path))
    locked = [full.getJointId(name) for name in full.names[1:] if name not in model.joints]
    reduced = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    reduced.gravity.linear = np.asarray(gravity, dtype=float)
    return reduced


def check_against_pinocchio(model: RobotModel, path, *, gravity=(0.0, 0.0, -9.81),
                            samples: int = 8, seed: int = 0, rtol: float = PINOCCHIO_RTOL,
                            id: str = "urdf.pinocchio") -> Check:
    """M, C, G against Pinocchio (``crba``, ``computeCoriolisMatrix``,
    ``computeGeneralizedGravity``) at random states.

    Parameters
    ----------
    model : RobotModel
        A model from :func:`urdf_model` of ``path`` with this gravity.
    path : str or pathlib.Path
        The URDF file, read again by Pinocchio (``buildModelFromUrdf``; joints not in the
        model are locked at 0 by ``buildReducedModel``).
    gravity : sequence of 3 float
        The model's gravity.
    samples : int
        Random states (q uniform in [−π, π], q̇ in [−2, 2]) at the default parameters.
    seed : int
        Seed of the sample.
    rtol : float
        Largest relative difference ‖X − X_pin‖_F / ‖X_pin‖_F allowed (X = M, C, G).
    id : str
        Check identifier.

    Returns
    -------
    Check
        ``identity``, ``sampled``.

    Notes
    -----
    Pinocchio is an independent implementation (spatial-vector algorithms); agreement of C
    itself, not only of C q̇, holds because both are the Christoffel-consistent Coriolis
    matrix. Raises ImportError when Pinocchio is not installed.
    """
    import pinocchio as pin

    pm = _pinocchio_model(model, path, gravity)
    data = pm.createData()
    order = [pm.getJointId(name) for name in model.joints]
    Q, DQ = _random_states(model, samples, seed)
    worst = {"M": 0.0, "C": 0.0, "G": 0.0}
    f = model.functions
    for q, dq in zip(Q, DQ, strict=True):
        qp, vp = pin.neutral(pm), np.zeros(pm.nv)
        for k, jid in enumerate(order):
            jm = pm.joints[jid]
            if jm.nq == 2:          # a continuous joint: (cos q, sin q)
                qp[jm.idx_q:jm.idx_q + 2] = (math.cos(q[k]), math.sin(q[k]))
            else:
                qp[jm.idx_q] = q[k]
            vp[jm.idx_v] = dq[k]
        perm = [pm.joints[jid].idx_v for jid in order]
        Mp = pin.crba(pm, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        Cp = pin.computeCoriolisMatrix(pm, data, qp, vp)
        Gp = pin.computeGeneralizedGravity(pm, data, qp)
        ours = {"M": np.asarray(f.M(q, model.default_params)),
                "C": np.asarray(f.C(q, dq, model.default_params)),
                "G": np.asarray(f.G(q, model.default_params)).reshape(-1)}
        theirs = {"M": Mp[np.ix_(perm, perm)], "C": Cp[np.ix_(perm, perm)], "G": Gp[perm]}
        for key in worst:
            ref = np.linalg.norm(theirs[key])
            worst[key] = max(worst[key], np.linalg.norm(ours[key] - theirs[key])
                             / max(ref, 1e-300))
    ok = bool(all(v <= rtol for v in worst.values()))
    return Check(id, "(1)", "identity", "sampled", ok,
                 f"M, C, G agree with Pinocchio {pin.__version__} at {samples} random states: "
                 "largest relative differences "
                 + ", ".join(f"{k} {format_residual(v)}" for k, v in worst.items())
                 + f" (required <= {rtol:.0e})")


def urdf_checks(path, *, joints=None, gravity=(0.0, 0.0, -9.81), lower=None, upper=None,
                q_lower=None, q_upper=None, rtol: float = BOUND_RTOL, max_boxes: int = 20_000,
                samples: int = 8, seed: int = 0) -> tuple[Check, ...]:
    """Every check of a URDF arm, for the derivation document.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.
    joints : sequence of str or None
        As :func:`urdf_model`.
    gravity : sequence of 3 float
        As :func:`urdf_model`.
    lower, upper : sequence of float or None
        The parameter box of the inertia bounds (None: the URDF's own values).
    q_lower, q_upper : sequence of float or None
        Joint ranges of the inertia bounds (None: all angles).
    rtol : float
        Relative gap of the inertia bounds.
    max_boxes : int
        Box budget of each extreme.
    samples : int
        Random states of the sampled checks.
    seed : int
        Seed of the samples.

    Returns
    -------
    tuple of Check
        Symmetry, linearity in p, mass properties, the two Coriolis identities (symbolic),
        the sampled skew test, positive definiteness and the inertia bounds (interval) with
        their sampled test, and agreement with Pinocchio (sampled; left out when Pinocchio is
        not installed).

    Notes
    -----
    Builds the model with :func:`urdf_model`.
    """
    return _checks_and_bounds(path, joints, gravity, lower, upper, q_lower, q_upper, rtol,
                              max_boxes, samples, seed)[0]


def _checks_and_bounds(path, joints, gravity, lower, upper, q_lower, q_upper, rtol, max_boxes,
                       samples, seed):
    chain = read_urdf_chain(path, joints)
    model = urdf_model(path, joints=joints, gravity=gravity)
    q = ca.SX.sym("q", model.n)
    M = model.functions.M(q, ca.SX.sym("p", len(model.param_names)))
    out = [check_symmetric(M), check_linear_in_params(model), check_mass_properties(chain),
           *check_coriolis_template(model.n), check_skew_sampled(model, samples=samples,
                                                                 seed=seed)]
    bounds = urdf_inertia_bounds(model, lower, upper, q_lower=q_lower, q_upper=q_upper,
                                 rtol=rtol, max_boxes=max_boxes)
    out += check_inertia_bounds(bounds, model, lower, upper, q_lower=q_lower,
                                q_upper=q_upper, seed=seed)
    try:
        out.append(check_against_pinocchio(model, path, gravity=gravity, samples=samples,
                                           seed=seed))
    except ImportError:
        pass
    return tuple(out), chain, model, bounds


def urdf_stage(path, *, joints=None, gravity=(0.0, 0.0, -9.81), lower=None, upper=None,
               q_lower=None, q_upper=None, rtol: float = BOUND_RTOL, max_boxes: int = 20_000,
               samples: int = 8, seed: int = 0) -> StageResult:
    """The derivation document of a URDF arm: its bodies, its inertia bounds, its checks.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.
    joints : sequence of str or None
        As :func:`urdf_model`.
    gravity : sequence of 3 float
        As :func:`urdf_model`.
    lower, upper : sequence of float or None
        The parameter box (None: the URDF's own values).
    q_lower, q_upper : sequence of float or None
        Joint ranges of the inertia bounds (None: all angles).
    rtol : float
        Relative gap of the inertia bounds.
    max_boxes : int
        Box budget of each extreme.
    samples : int
        Random states of the sampled checks.
    seed : int
        Seed of the samples.

    Returns
    -------
    StageResult
        ``name="urdf"``: a table of the moving bodies and their parameters, the table of the
        inertia bounds and the checks of :func:`urdf_checks`.

    Notes
    -----
    Pure: it reads the file and writes nothing.
    """
    checks, chain, model, b = _checks_and_bounds(path, joints, gravity, lower, upper, q_lower,
                                                 q_upper, rtol, max_boxes, samples, seed)
    p_lo = model.params(model.default_params if lower is None else lower)
    p_hi = model.params(model.default_params if upper is None else upper)
    bodies = tuple(
        (name, kind, ", ".join(link for link, _ in chain.masses[k]),
         f"{sum(m for _, m in chain.masses[k]):.6g}",
         f"[{p_lo[2 * k]:g}, {p_hi[2 * k]:g}]", f"[{p_lo[2 * k + 1]:g}, {p_hi[2 * k + 1]:g}]")
        for k, (name, kind) in enumerate(zip(model.joints, model.joint_types, strict=True)))
    conf = ", ".join(f"q{i + 1}" for i in model.configuration) or "no coordinate"
    lam_lo, lam_hi = -b.lam_min_M.certified, b.lam_max_M.certified
    blocks = (
        Heading(2, f"The arm {model.name} from its URDF", "urdf"),
        Paragraph(prose(f"{model.source}. Each moving body k has a mass scale $s_{{m,k}}$ and "
                        "an inertia scale $s_{I,k}$: its links' masses and rotational "
                        "inertias about their centres of mass are multiplied by them, the "
                        "centres of mass stay; $M$, $C$, $G$ are linear in "
                        "$p = (s_{m,1}, s_{I,1}, \\dots)$. $C$ comes from the Christoffel "
                        f"symbols of $M$. $M$ depends on {conf}.")),
        Table(("joint", "type", "links", "mass [kg]", "s_m", "s_I"), bodies),
        Table(("quantity", "proved", "attained", "boxes"), (
            ("min lambda_min(M)", f"{lam_lo:.9g} (lower bound)",
             f"{-b.lam_min_M.sampled:.9g}", f"{b.lam_min_M.boxes}"),
            ("max lambda_max(M)", f"{lam_hi:.9g} (upper bound)", f"{b.lam_max_M.sampled:.9g}",
             f"{b.lam_max_M.boxes}"),
            ("m = 1/max lambda_max(M)", f"{b.m:.9g} (lower bound)", f"{b.m_sampled:.9g}", ""),
            ("c0 >= max ||I - M^-1||_F", f"{b.c0:.9g} (upper bound)",
             f"{b.c0_sampled:.9g}", ""))),
        Heading(3, "Checks", "urdf-checks"),
        Checks(tuple(checks)),
    )
    return StageResult(name="urdf", blocks=blocks, checks=tuple(checks))
