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

from .base import ModelError, RobotModel, model_functions_from

__all__ = [
    "ROBOTS",
    "UrdfChain",
    "robot_path",
    "read_urdf_chain",
    "urdf_model",
    "christoffel",
    "BOUND_RTOL",
    "PINOCCHIO_RTOL",
    "SCALE_RANGE",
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
        functions=model_functions_from(q, dq, p, M, C, G, prefix=prefix),
        check_params=_check_scales)


SCALE_RANGE = (1e-3, 1e3)
"""The range of every scale factor of p: a mass or an inertia scaled by 0 or less is no arm,
and one scaled by more than 1000 is no longer the file's."""


def _check_scales(p) -> None:
    """Every scale factor of p within :data:`SCALE_RANGE`."""
    lo, hi = SCALE_RANGE
    for i, v in enumerate(p):
        if not lo <= v <= hi:
            kind = "mass" if i % 2 == 0 else "inertia"
            raise ModelError(f"scale factor {i} (a {kind} scale of body {i // 2 + 1}) must lie "
                             f"in [{lo:g}, {hi:g}], got {v:g}")


