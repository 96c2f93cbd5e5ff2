"""The machine checks of a URDF arm (:mod:`flnn_sym.model.urdf`): symmetry, linearity in p, mass
properties, the skew property, the inertia bounds and a cross-check against Pinocchio.

Each check says by its method whether it is proved (symbolic, interval) or rests on samples.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from sympy.polys.domains import QQ
from sympy.polys.rings import ring

from ..certify.inertia import InertiaBounds
from ..certify.urdf_inertia import _configuration_box, urdf_inertia_bounds
from ..derivation.checks import Check, format_residual
from .base import RobotModel
from .urdf import (
    BOUND_RTOL,
    PINOCCHIO_RTOL,
    UrdfChain,
    _positive_definite_exact,
    christoffel,
    read_urdf_chain,
    urdf_model,
)

__all__ = ["check_symmetric", "check_linear_in_params", "check_mass_properties",
           "check_coriolis_template", "check_skew_sampled", "check_inertia_bounds",
           "check_against_pinocchio", "urdf_checks"]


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
