"""The model error f of (5) and the features φ of (6) over boxes of S, and at points.

Written from the formulas of SPEC.md (Section 4's M, C, G in α₁…α₆, the map from the
physical parameters to α, eq. (5) and Section 4's network), independently of the CasADi
path of :func:`flnn_sym.certificate.model_error_function`; a test checks that the two agree
at random points. One generic function (:func:`_model`) is evaluated with two arithmetics:
NumPy floats (:func:`evaluate_points`, a lower bound on a maximum) and affine forms
(:func:`evaluate_boxes`, a rigorous enclosure). Forms chosen to avoid cancellation:

- ΔM = M(q; α₀ − α), ΔH = H(q, q̇; α₀ − α) (M and H are linear in α and in gα₅, gα₆), so
  the affine forms of α₀ − α are computed once and exactly cancel their correlated parts;
- det M = (m₁l_c1² + I₁)(m₂l_c2² + I₂) + m₂l₁²I₂ + (m₂l₁l_c2)² sin²q₂, a sum of
  non-negative terms (for the default arm m₂(m₁ + m₂ sin²q₂)); when I₂ = 0 on the whole
  box the common factor m₂l_c2² of det M and adj M is cancelled by hand, so M⁻¹ is
  adj'/D with D = m₁l_c1² + I₁ + m₂l₁² sin²q₂;
- f = adj'·(ΔMζ + ΔH − d∘τ_d) / D: one division per disturbance corner.

The time coordinates: either one t ∈ [0, T] for q_d and τ_d, or two independent phases
θ_q (of q_d, q̇_d, q̈_d) and θ_τ (of τ_d) over one period each (:func:`time_domain`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from ..expressions import T
from ..scenario import PARAM_NAMES, Scenario
from ..trajectory import trajectory_expressions
from .intervals import Affine

__all__ = [
    "TimeDomain",
    "ProofSet",
    "BoxModel",
    "time_domain",
    "proof_set",
    "evaluate_boxes",
    "evaluate_points",
    "period_of",
]


# --------------------------------------------------------------------------- time domain
def period_of(exprs) -> sp.Expr | None:
    """A common period of SymPy expressions of t, checked exactly; None if not periodic.

    Parameters
    ----------
    exprs : iterable of sympy.Expr
        Expressions in :data:`flnn_sym.expressions.T`.

    Returns
    -------
    sympy.Expr or None
        P > 0 with e(t + P) = e(t) for every expression (proved by simplification to 0);
        ``sp.Integer(0)`` when every expression is constant; None otherwise.

    Notes
    -----
    Candidates come from :func:`sympy.periodicity` per expression and are combined by the
    least common multiple of commensurate periods; the result is then verified on every
    expression, so a wrong candidate can only lose periodicity, never claim it.
    """
    exprs = [sp.sympify(e) for e in exprs]
    period = sp.Integer(0)
    for e in exprs:
        if T not in e.free_symbols:
            continue
        p = sp.periodicity(e, T)
        if p is None or p == 0:
            return None
        p = sp.nsimplify(p, rational=True) if p.has(sp.Float) else p
        if period == 0:
            period = p
            continue
        ratio = sp.nsimplify(sp.simplify(period / p))
        if not ratio.is_Rational:
            return None
        period = period * ratio.q           # lcm of P₁ and P₂ with P₁/P₂ = a/b: P₁·b
    if period == 0:
        return period
    for e in exprs:
        if sp.simplify(sp.expand_trig(e.subs(T, T + period) - e)) != 0 and \
                sp.simplify(e.subs(T, T + period) - e) != 0:
            return None
    return period


@dataclass(frozen=True)
class TimeDomain:
    """The time part of S.

    Parameters
    ----------
    kind : str
        ``horizon`` (one t ∈ [0, T]) or ``phases`` (θ_q and θ_τ over one period each).
    names : tuple of str
        Box coordinates: ``("t",)`` or ``("theta_q", "theta_tau")``.
    lower, upper : tuple of float
        Their ranges (the upper ends rounded up).
    periods : tuple
        (period of q_d, period of τ_d) as text (``""`` where not periodic).
    statement : str
        What a bound over this domain proves.

    Notes
    -----
    With phases the box covers every pair (q_d(t), τ_d(t')), hence every t ≥ 0; a bound
    over it holds for all time and so for the limsup of Theorems 1 and 2.
    """

    kind: str
    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    periods: tuple[str, str]
    statement: str

    def as_dict(self) -> dict:
        """Return the domain as a JSON-ready dict.

        Returns
        -------
        dict
            The fields.

        Notes
        -----
        The set S of the proof; the module docstring lists the forms that avoid cancellation.
        """
        return {"kind": self.kind, "names": list(self.names), "lower": list(self.lower),
                "upper": list(self.upper), "periods": list(self.periods),
                "statement": self.statement}


def _float_up(value: sp.Expr) -> float:
    v = float(sp.N(value, 30))
    return math.nextafter(math.nextafter(v, math.inf), math.inf)


def time_domain(scenario: Scenario, kind: str = "auto") -> TimeDomain:
    """The time coordinates of S for ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        Supplies q_d, τ_d and t_final.
    kind : str
        ``horizon``, ``phases`` or ``auto`` (phases when both q_d and τ_d are periodic).

    Returns
    -------
    TimeDomain
        The coordinates and what they prove.

    Raises
    ------
    ValueError
        For ``phases`` when q_d or τ_d is not periodic.

    Notes
    -----
    The set S of the proof; the module docstring lists the forms that avoid cancellation.
    """
    ex = trajectory_expressions(scenario.trajectory)
    pq = period_of(list(ex.q_d))
    pt = period_of(list(ex.tau_d))
    periodic = pq is not None and pt is not None
    if kind == "auto":
        kind = "phases" if periodic else "horizon"
    periods = ("" if pq is None else str(pq), "" if pt is None else str(pt))
    if kind == "phases":
        if not periodic:
            raise ValueError("q_d or tau_d is not periodic: use the horizon [0, T]")
        ends = tuple(_float_up(p) if p != 0 else 1.0 for p in (pq, pt))
        return TimeDomain(kind="phases", names=("theta_q", "theta_tau"), lower=(0.0, 0.0),
                          upper=ends, periods=periods,
                          statement="every phase of q_d (period " + periods[0] + ") with "
                          "every phase of tau_d (period " + periods[1] + "): all t >= 0, "
                          "so the bound holds for the limsup")
    if kind != "horizon":
        raise ValueError(f"unknown time domain {kind!r}")
    T_end = float(scenario.simulation.t_final)
    return TimeDomain(kind="horizon", names=("t",), lower=(0.0,), upper=(T_end,),
                      periods=periods,
                      statement=f"t in [0, {T_end:g}] only; no claim for t > {T_end:g} "
                      "and none for the limsup")


# --------------------------------------------------------------------------- the set S
@dataclass(frozen=True)
class ProofSet:
    """The set S as a box, and the constants f and φ depend on.

    Parameters
    ----------
    names : tuple of str
        Box coordinates: the time coordinates, ``e1, e2, de1, de2``, the varying arm
        parameters.
    lower, upper : (n,) ndarray
        The box.
    time : TimeDomain
        The time part.
    d_corners : (C, 2) ndarray
        Corners of the disturbance range (f is affine in d).
    fixed : dict
        The arm parameters that do not vary (exact floats).
    varying : tuple of str
        The arm parameters that do, in box order.
    p0 : dict
        The nominal arm of (4).
    kp, kv : float
        Gains.
    V : (N, 9) ndarray
        Input weights of the sigmoid layer.
    q_d, dq_d, ddq_d, tau_d : tuple of sympy.Expr
        The trajectory and the disturbance shape.

    Notes
    -----
    Built by :func:`proof_set`; plain data (picklable for worker processes).
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    time: TimeDomain
    d_corners: np.ndarray
    fixed: dict
    varying: tuple[str, ...]
    p0: dict
    kp: float
    kv: float
    V: np.ndarray
    q_d: tuple = field(repr=False)
    dq_d: tuple = field(repr=False)
    ddq_d: tuple = field(repr=False)
    tau_d: tuple = field(repr=False)

    @property
    def n(self) -> int:
        """int : number of box coordinates."""
        return len(self.names)

    def as_dict(self) -> dict:
        """Return the set as a JSON-ready dict.

        Returns
        -------
        dict
            Coordinates, box, time domain and disturbance corners.

        Notes
        -----
        The set S of the proof; the module docstring lists the forms that avoid cancellation.
        """
        return {"names": list(self.names), "lower": self.lower.tolist(),
                "upper": self.upper.tolist(), "time": self.time.as_dict(),
                "d_corners": self.d_corners.tolist(), "fixed": dict(self.fixed)}


def proof_set(scenario: Scenario, *, time: str = "horizon", x_box=None,
              uncertainty=None) -> ProofSet:
    """S of the scenario's ``[verify]`` section as a box.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    time : str
        ``horizon``, ``phases`` or ``auto`` (:func:`time_domain`).
    x_box : (4,) array_like or None
        Override the half-widths of the x-box.
    uncertainty : UncertaintyBox or None
        Override the arm box.

    Returns
    -------
    ProofSet
        The box and the constants.

    Raises
    ------
    ValueError
        For an activation other than the sigmoid (the RBF layer has no box model yet).

    Notes
    -----
    The set S of the proof; the module docstring lists the forms that avoid cancellation.
    """
    if scenario.flnn.activation != "sigmoid":
        raise ValueError("only the sigmoid layer has a box model")
    V = (np.array(scenario.flnn.input_weights, dtype=float) if scenario.flnn.input_weights
         else np.eye(9))
    td = time_domain(scenario, time)
    box = np.array(scenario.verify.x_box if x_box is None else x_box, dtype=float)
    unc = scenario.uncertainty if uncertainty is None else uncertainty
    lo_p, hi_p = unc.lower(), unc.upper()
    varying = tuple(n for n, a, b in zip(PARAM_NAMES, lo_p, hi_p, strict=True) if a < b)
    fixed = {n: float(a) for n, a, b in zip(PARAM_NAMES, lo_p, hi_p, strict=True) if a == b}
    names = td.names + ("e1", "e2", "de1", "de2") + varying
    lower = np.concatenate([td.lower, -box, [lo_p[PARAM_NAMES.index(n)] for n in varying]])
    upper = np.concatenate([td.upper, box, [hi_p[PARAM_NAMES.index(n)] for n in varying]])
    axes = [sorted({iv.lo, iv.hi}) for iv in scenario.verify.disturbance]
    corners = np.array([[a, b] for a in axes[0] for b in axes[1]], dtype=float)
    ex = trajectory_expressions(scenario.trajectory)
    return ProofSet(names=names, lower=lower, upper=upper, time=td, d_corners=corners,
                    fixed=fixed, varying=varying,
                    p0={n: float(v) for n, v in zip(PARAM_NAMES,
                                                    scenario.robot_nominal.vector(),
                                                    strict=True)},
                    kp=float(scenario.gains.kp), kv=float(scenario.gains.kv), V=V,
                    q_d=tuple(ex.q_d), dq_d=tuple(ex.dq_d), ddq_d=tuple(ex.ddq_d),
                    tau_d=tuple(ex.tau_d))


# --------------------------------------------------------------------------- arithmetics
class _Floats:
    """NumPy float arithmetic (point evaluation)."""

    sin, cos, abs, sqrt = staticmethod(np.sin), staticmethod(np.cos), staticmethod(np.abs), \
        staticmethod(np.sqrt)

    def __init__(self, size: int) -> None:
        self.size = size

    def const(self, value) -> np.ndarray:
        return np.full(self.size, float(value))

    @staticmethod
    def lift(value: float) -> float:
        return value

    @staticmethod
    def square(x):
        return x * x

    @staticmethod
    def recip(x):
        return 1.0 / x

    @staticmethod
    def recip_above(x, floor):
        return 1.0 / x

    @staticmethod
    def sigmoid(x):
        return 1.0 / (1.0 + np.exp(-x))


class _Forms:
    """Affine arithmetic (rigorous box evaluation)."""

    def __init__(self, like: Affine) -> None:
        self.like = like

    def const(self, value) -> Affine:
        return Affine.constant(value, self.like)

    def lift(self, value: float) -> Affine:
        return Affine.constant(float(value), self.like)

    @staticmethod
    def sin(x):
        return x.sin()

    @staticmethod
    def cos(x):
        return x.cos()

    @staticmethod
    def abs(x):
        return x.abs()

    @staticmethod
    def sqrt(x):
        return x.sqrt()

    @staticmethod
    def square(x):
        return x.square()

    @staticmethod
    def recip(x):
        return x.reciprocal()

    @staticmethod
    def recip_above(x, floor):
        """1/x where x ≥ floor is known (x = floor + a sum of non-negative terms)."""
        return x.reciprocal(lower=floor.interval().lo)

    @staticmethod
    def sigmoid(x):
        return x.sigmoid()


def _expr(e: sp.Expr, t, ops):
    """Evaluate a SymPy expression of t (numbers, +, ×, integer powers, sin, cos)."""
    if e == T:
        return t
    if e.is_Number or e.is_NumberSymbol:
        return ops.const(e)
    if e.is_Add:
        out = _expr(e.args[0], t, ops)
        for a in e.args[1:]:
            out = out + _expr(a, t, ops)
        return out
    if e.is_Mul:
        out = _expr(e.args[0], t, ops)
        for a in e.args[1:]:
            out = out * _expr(a, t, ops)
        return out
    if e.is_Pow and e.exp.is_Integer:
        n = int(e.exp)
        base = _expr(e.base, t, ops)
        if n == 0:
            return ops.const(1)
        out = _power(base, abs(n), ops)
        return ops.recip(out) if n < 0 else out
    if isinstance(e, sp.sin):
        return ops.sin(_expr(e.args[0], t, ops))
    if isinstance(e, sp.cos):
        return ops.cos(_expr(e.args[0], t, ops))
    raise NotImplementedError(f"no box model for {e} (only +, *, integer powers, sin, cos)")


def _power(base, n: int, ops):
    if n == 1:
        return base
    half = _power(base, n // 2, ops)
    sq = ops.square(half)
    return sq * base if n % 2 else sq


def _alpha(p: dict, ops) -> dict:
    """α of SPEC's map and the gravity products gα₅, gα₆ (α₃ = α₂, α₁ = b₁ + α₂)."""
    m1, m2, l1, lc1, lc2 = p["m1"], p["m2"], p["l1"], p["lc1"], p["lc2"]
    I1, I2, g = p["I1"], p["I2"], p["g"]
    b0 = m1 * ops.square(lc1) + I1                # m₁l_c1² + I₁
    a2 = m2 * ops.square(lc2) + I2                # α₂ = α₃
    b1 = b0 + m2 * ops.square(l1)                 # α₁ − α₂
    a4 = m2 * (l1 * lc2)
    a5 = m1 * lc1 + m2 * l1
    a6 = m2 * lc2
    return {"b0": b0, "a2": a2, "b1": b1, "a4": a4, "ga5": g * a5, "ga6": g * a6}


def _model(ps: ProofSet, coords: list, ops, W: np.ndarray | None):
    """f at every disturbance corner, φ, and Wᵀφ, in the arithmetic ``ops``."""
    k = len(ps.time.names)
    t_q = coords[0]
    t_tau = coords[1] if k == 2 else coords[0]
    e1, e2, de1, de2 = coords[k:k + 4]
    # every fixed parameter enters as an exact constant of the arithmetic, so that products
    # of fixed parameters are rounded rigorously too
    p = {name: ops.lift(v) for name, v in ps.fixed.items()}
    p.update({name: coords[k + 4 + i] for i, name in enumerate(ps.varying)})
    p0 = {name: ops.lift(v) for name, v in ps.p0.items()}
    qd = [_expr(x, t_q, ops) for x in ps.q_d]
    dqd = [_expr(x, t_q, ops) for x in ps.dq_d]
    ddqd = [_expr(x, t_q, ops) for x in ps.ddq_d]
    tau = [_expr(x, t_tau, ops) for x in ps.tau_d]
    q1, q2 = qd[0] + e1, qd[1] + e2
    dq1, dq2 = dqd[0] + de1, dqd[1] + de2
    zeta1 = ddqd[0] - ps.kv * de1 - ps.kp * e1
    zeta2 = ddqd[1] - ps.kv * de2 - ps.kp * e2
    c1, c2, s2 = ops.cos(q1), ops.cos(q2), ops.sin(q2)
    c12 = ops.cos(q1 + q2)
    alpha, alpha0 = _alpha(p, ops), _alpha(p0, ops)
    d = {key: alpha0[key] - alpha[key] for key in ("b1", "a2", "a4", "ga5", "ga6")}
    # ΔM ζ + ΔH with ΔM = M(Δα), ΔH = H(Δα): M = [[b₁ + α₂ + 2α₄c₂, α₂ + α₄c₂], [·, α₂]]
    m12 = d["a2"] + d["a4"] * c2
    m11 = d["b1"] + m12 + d["a4"] * c2
    coriolis = s2 * (dq2 * (2.0 * dq1 + dq2))
    u1 = m11 * zeta1 + m12 * zeta2 - d["a4"] * coriolis + d["ga5"] * c1 + d["ga6"] * c12
    u2 = m12 * zeta1 + d["a2"] * zeta2 + d["a4"] * (s2 * ops.square(dq1)) + d["ga6"] * c12
    # M⁻¹ = adj'/D of the true arm
    s2sq = ops.square(s2)
    if ps.fixed.get("I2") == 0.0:
        # det = m₂l_c2² D, D = b₀ + m₂l₁² s₂²; adj/(m₂l_c2²) = [[1, −(1 + ρc₂)], [·, N₂₂]]
        # with ρ = l₁/l_c2 and N₂₂ = b₀/(m₂l_c2²) + ρ² + 1 + 2ρc₂
        rho = p["l1"] * ops.recip(p["lc2"])
        D = alpha["b0"] + (p["m2"] * ops.square(p["l1"])) * s2sq
        floor = alpha["b0"]                       # D = b₀ + (non-negative)
        a11 = None
        a12 = -1.0 * (1.0 + rho * c2)
        a22 = alpha["b0"] * ops.recip(p["m2"] * ops.square(p["lc2"])) + ops.square(rho) \
            + 1.0 + 2.0 * (rho * c2)
    else:
        D = alpha["b0"] * alpha["a2"] + (p["m2"] * ops.square(p["l1"])) * p["I2"] \
            + ops.square(alpha["a4"]) * s2sq
        floor = alpha["b0"] * alpha["a2"]
        a11 = alpha["a2"]
        a12 = -1.0 * (alpha["a2"] + alpha["a4"] * c2)
        a22 = alpha["b1"] + alpha["a2"] + 2.0 * (alpha["a4"] * c2)
    inv_D = ops.recip_above(D, floor)
    f = []
    for d1, d2 in ps.d_corners:
        w1 = u1 - d1 * tau[0] if d1 != 0.0 else u1
        w2 = u2 - d2 * tau[1] if d2 != 0.0 else u2
        n1 = (w1 if a11 is None else a11 * w1) + a12 * w2
        n2 = a12 * w1 + a22 * w2
        f.append((n1 * inv_D, n2 * inv_D))
    inputs = [ops.const(1.0), e1, e2, de1, de2, zeta1, zeta2, ops.abs(q1), ops.abs(q2)]
    phi = []
    for row in ps.V:
        z = None
        for v, x in zip(row, inputs, strict=True):
            if v == 0.0:
                continue
            term = x if v == 1.0 else float(v) * x
            z = term if z is None else z + term
        phi.append(ops.sigmoid(z if z is not None else ops.const(0.0)))
    fit = None
    if W is not None:
        fit = []
        for j in range(2):
            acc = None
            for i, ph in enumerate(phi):
                term = float(W[i, j]) * ph
                acc = term if acc is None else acc + term
            fit.append(acc)
    return f, phi, fit


@dataclass(frozen=True)
class BoxModel:
    """Affine enclosures of f, φ, Wᵀφ and ‖x‖² over a batch of boxes.

    Parameters
    ----------
    f : list of (Affine, Affine)
        f of (5) at each disturbance corner.
    phi : list of Affine
        φ of (6).
    fit : tuple of Affine or None
        Wᵀφ when W was given.
    x_sq : Affine
        ‖x‖² = ‖e‖² + ‖ė‖².

    Notes
    -----
    Each form encloses the exact value at every point of its box.
    """

    f: list
    phi: list
    fit: tuple | None
    x_sq: Affine


def evaluate_boxes(ps: ProofSet, lo: np.ndarray, hi: np.ndarray,
                   W: np.ndarray | None = None) -> BoxModel:
    """Enclose f, φ, Wᵀφ and ‖x‖² over boxes [lo, hi] (rows) with affine arithmetic.

    Parameters
    ----------
    ps : ProofSet
        The set and constants.
    lo, hi : (B, n) ndarray
        The boxes, in ``ps.names`` coordinates.
    W : (N, 2) ndarray or None
        Weights for Wᵀφ.

    Returns
    -------
    BoxModel
        The enclosures.

    Notes
    -----
    A box is replaced by the (slightly larger) box mid ± rad with rad rounded up, so that
    it is covered exactly by the forms' coordinates.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    mid = 0.5 * lo + 0.5 * hi
    rad = np.maximum(np.nextafter(hi - mid, np.inf), np.nextafter(mid - lo, np.inf))
    rad = np.maximum(rad, 0.0)
    coords = Affine.variables(mid, rad)
    ops = _Forms(coords[0])
    f, phi, fit = _model(ps, coords, ops, W)
    k = len(ps.time.names)
    x_sq = None
    for x in coords[k:k + 4]:
        x_sq = x.square() if x_sq is None else x_sq + x.square()
    return BoxModel(f=f, phi=phi, fit=None if fit is None else tuple(fit), x_sq=x_sq)


def evaluate_points(ps: ProofSet, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f and φ at points of S, in floating point.

    Parameters
    ----------
    ps : ProofSet
        The set and constants.
    X : (K, n) ndarray
        Points in ``ps.names`` coordinates.

    Returns
    -------
    f : (C, 2, K) ndarray
        f of (5) at each disturbance corner.
    phi : (N, K) ndarray
        φ of (6).

    Notes
    -----
    Not rigorous (a lower bound on a maximum needs no rigour: it is attained).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    coords = [X[:, i].copy() for i in range(X.shape[1])]
    f, phi, _ = _model(ps, coords, _Floats(X.shape[0]), None)
    return np.array([[np.broadcast_to(c, X.shape[0]) for c in pair] for pair in f]), \
        np.array([np.broadcast_to(v, X.shape[0]) for v in phi])
