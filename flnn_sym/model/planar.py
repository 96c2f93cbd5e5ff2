"""A planar arm of n revolute links (1 ≤ n ≤ 6) from its link parameters.

The arm moves in a vertical plane, gravity g along −y, as the paper's two-link arm
(:mod:`flnn_sym.dynamics`): q₁ is the angle of link 1 from the horizontal, q_i (i ≥ 2) the
angle of link i relative to link i − 1, so that link i points along φ_i = q₁ + … + q_i.
Link i (:class:`PlanarLink`) has mass m_i, length l_i, its centre of mass at l_ci from its
joint on the line to the next joint, and centroidal inertia I_i about the axis normal to the
plane.

:func:`planar_dynamics` derives M(q), C(q, q̇) (Christoffel symbols) and G(q) of eq. (1)
from the Lagrangian with SymPy, every parameter symbolic, once per n. :func:`check_planar`
proves, each by an exact symbolic zero test, that the energies are those of the links, that
M q̈ + C q̇ + G is the Euler–Lagrange torque, M = Mᵀ, Ṁ − 2C skew, H = C q̇ + G, that
M q̈ + H = Y(q, q̇, q̈) θ with the 2n base parameters θ, and that M ≻ 0 for all q; for n = 2
also that the model is the paper's arm of :func:`flnn_sym.dynamics.build_dynamics`.
:func:`planar_model` crosses to numbers once, as a :class:`~flnn_sym.model.base.RobotModel`
with p = (m₁, l₁, l_c1, I₁, …, m_n, l_n, l_cn, I_n, g).
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.polyerrors import CoercionFailed
from sympy.polys.rings import PolyRing

from ..caches import cached
from ..expressions import matrix_to_casadi
from .base import ModelError, ModelFunctions, RobotModel, model_functions_from

__all__ = [
    "MAX_LINKS",
    "MASS_RANGE",
    "LENGTH_RANGE",
    "INERTIA_MAX",
    "JOINT_INERTIA_MIN",
    "GRAVITY_RANGE",
    "PlanarLink",
    "planar_links",
    "PlanarSymbols",
    "PlanarDynamics",
    "planar_symbols",
    "build_planar_dynamics",
    "planar_dynamics",
    "planar_parameters",
    "planar_regressor",
    "planar_param_names",
    "planar_model",
    "PLANAR3",
    "PLANAR3_GRAVITY",
    "planar3_model",

]

MAX_LINKS = 6
"""The most links :func:`planar_dynamics` derives (the symbolic checks of six links take
a few seconds; see docs/robots.md for the measured times)."""

MASS_RANGE = (1e-6, 1e4)
"""[kg] A link's mass m lies in this range: positive, and neither a speck nor a ship."""

LENGTH_RANGE = (1e-4, 100.0)
"""[m] A link's length l (joint to next joint) lies in this range."""

INERTIA_MAX = 1e4
"""[kg m²] A link's centroidal inertia I lies in [0, INERTIA_MAX]."""

JOINT_INERTIA_MIN = 1e-12
"""[kg m²] Each link's inertia about its own joint, m l_c² + I, is at least this: a link
whose mass sits on its joint axis (l_c = 0) must have I > 0. This is the hypothesis of the
proof that M ≻ 0 for all q (:func:`check_planar`, ``planar.M_positive_definite``)."""

GRAVITY_RANGE = (0.0, 100.0)
"""[m/s²] g lies in this range; g = 0 is an arm in a horizontal plane."""

_FIELDS = ("m", "l", "lc", "I")
_UNITS = {"m": "kg", "l": "m", "lc": "m", "I": "kg m^2"}


def _number(value, field: str) -> str | None:
    """Why ``value`` is not a finite real number (None when it is)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return f"{field} must be a number, got {value!r}"
    if not math.isfinite(float(value)):
        return f"{field} must be finite, got {value}"
    return None


def _link_problem(m, l, lc, I) -> str | None:  # noqa: E741 - the link length is l
    """The first rule a link's parameters break, as ``field ... rule`` (None if none)."""
    values = {"m": m, "l": l, "lc": lc, "I": I}
    for field in _FIELDS:
        problem = _number(values[field], field)
        if problem:
            return problem
    m, l, lc, I = (float(values[f]) for f in _FIELDS)  # noqa: E741
    if not MASS_RANGE[0] <= m <= MASS_RANGE[1]:
        return f"m must lie in [{MASS_RANGE[0]:g}, {MASS_RANGE[1]:g}] kg, got {m:g}"
    if not LENGTH_RANGE[0] <= l <= LENGTH_RANGE[1]:
        return f"l must lie in [{LENGTH_RANGE[0]:g}, {LENGTH_RANGE[1]:g}] m, got {l:g}"
    if not 0.0 <= lc <= l:
        return f"lc must lie in [0, l] = [0, {l:g}] m (centre of mass on the link), got {lc:g}"
    if not 0.0 <= I <= INERTIA_MAX:
        return f"I must lie in [0, {INERTIA_MAX:g}] kg m^2, got {I:g}"
    if m * lc * lc + I < JOINT_INERTIA_MIN:
        return (f"I must be > 0 when lc = {lc:g}: m lc^2 + I = {m * lc * lc + I:.3g} kg m^2 "
                f"must be at least {JOINT_INERTIA_MIN:g} (else M can be singular)")
    return None


@dataclass(frozen=True)
class PlanarLink:
    """One link of a planar arm, joint to next joint.

    Parameters
    ----------
    m : float
        [kg] Mass, in :data:`MASS_RANGE`.
    l : float
        [m] Length from its joint to the next joint, in :data:`LENGTH_RANGE`.
    lc : float
        [m] Distance of the centre of mass from its joint, on the line to the next joint:
        0 ≤ l_c ≤ l.
    I : float
        [kg m²] Centroidal moment of inertia about the axis normal to the plane, in
        [0, :data:`INERTIA_MAX`].

    Raises
    ------
    ModelError
        When a field is not a finite number or breaks its rule, or when m l_c² + I is below
        :data:`JOINT_INERTIA_MIN` (a massless point on the joint axis).

    Notes
    -----
    The rule 0 ≤ l_c ≤ l keeps the centre of mass on the link (a counterweight behind the
    joint is outside this model); m l_c² + I > 0 is the hypothesis under which M ≻ 0 is
    proved for every q. :func:`planar_links` builds links from plain mappings and names the
    link in its messages.
    """

    m: float  # [kg]
    l: float  # noqa: E741 - [m] the length, as in the paper
    lc: float  # [m]
    I: float  # noqa: E741 - [kg m^2]

    def __post_init__(self) -> None:
        problem = _link_problem(self.m, self.l, self.lc, self.I)
        if problem:
            raise ModelError(f"planar link: {problem}")

    def values(self) -> tuple[float, float, float, float]:
        """Return (m, l, l_c, I) as floats.

        Returns
        -------
        tuple of float
            The four parameters in the order of p.

        Notes
        -----
        The order of :func:`planar_param_names` within one link.
        """
        return (float(self.m), float(self.l), float(self.lc), float(self.I))


def planar_links(rows: Sequence) -> tuple[PlanarLink, ...]:
    """Validate the links of a planar arm, naming the link that breaks a rule.

    Parameters
    ----------
    rows : sequence of PlanarLink or mapping
        Root to tip; a mapping has exactly the keys ``m``, ``l``, ``lc``, ``I`` (a TOML
        table ``[[robot.links]]``, say).

    Returns
    -------
    tuple of PlanarLink
        The links.

    Raises
    ------
    ModelError
        One line: ``link 2: lc must lie in [0, l] = [0, 0.8] m ...``, or the count is not
        1 to :data:`MAX_LINKS`.

    Notes
    -----
    Links are numbered from 1 at the base, as q₁ … q_n.
    """
    if isinstance(rows, (str, bytes, Mapping)) or not isinstance(rows, Sequence):
        raise ModelError(f"links must be a list of 1 to {MAX_LINKS} links, got "
                         f"{type(rows).__name__}")
    if not 1 <= len(rows) <= MAX_LINKS:
        raise ModelError(f"links must have 1 to {MAX_LINKS} entries, got {len(rows)}")
    out = []
    for i, row in enumerate(rows, start=1):
        if isinstance(row, PlanarLink):
            out.append(row)
            continue
        if not isinstance(row, Mapping):
            raise ModelError(f"link {i}: must be a table with keys m, l, lc, I, got "
                             f"{type(row).__name__}")
        missing = [f for f in _FIELDS if f not in row]
        unknown = sorted(str(k) for k in row if k not in _FIELDS)
        if missing:
            raise ModelError(f"link {i}: {missing[0]} is missing (a link has m, l, lc, I)")
        if unknown:
            raise ModelError(f"link {i}: unknown field {unknown[0]!r} (a link has m, l, lc, I)")
        problem = _link_problem(*(row[f] for f in _FIELDS))
        if problem:
            raise ModelError(f"link {i}: {problem}")
        out.append(PlanarLink(*(row[f] for f in _FIELDS)))
    return tuple(out)


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= n <= MAX_LINKS:
        raise ModelError(f"planar arm: the number of links must be an integer from 1 to "
                         f"{MAX_LINKS}, got {n!r}")
    return int(n)


# --------------------------------------------------------------------------- symbols
@dataclass(frozen=True)
class PlanarSymbols:
    """SymPy symbols of the planar n-link arm.

    Parameters
    ----------
    n : int
        Number of links.
    q, dq, ddq : (n, 1) sympy.Matrix
        Joint angles ``q1 … qn``, velocities ``dq1 …`` and accelerations ``ddq1 …``.
    m, l, lc, I : tuple of sympy.Symbol
        Per-link masses, lengths, centre-of-mass distances and centroidal inertias
        (``m1``, ``l1``, ``lc1``, ``I1``, …).
    g : sympy.Symbol
        Gravity.
    theta : (2n, 1) sympy.Matrix
        The base parameters as free symbols: J̄₁, s̄₁, …, J̄_n, s̄_n
        (:func:`planar_parameters`).

    Notes
    -----
    Names and assumptions are those of :func:`flnn_sym.dynamics.robot_symbols` (real joint
    symbols; positive masses, lengths and g; non-negative l_c and I), so for n = 2 the two
    models share their symbols.
    """

    n: int
    q: sp.Matrix
    dq: sp.Matrix
    ddq: sp.Matrix
    m: tuple[sp.Symbol, ...]
    l: tuple[sp.Symbol, ...]  # noqa: E741
    lc: tuple[sp.Symbol, ...]
    I: tuple[sp.Symbol, ...]  # noqa: E741
    g: sp.Symbol
    theta: sp.Matrix

    @property
    def params(self) -> tuple[sp.Symbol, ...]:
        """tuple of sympy.Symbol : p's symbols, (m₁, l₁, l_c1, I₁, …, g)."""
        per_link = (s for i in range(self.n)
                    for s in (self.m[i], self.l[i], self.lc[i], self.I[i]))
        return (*per_link, self.g)

    @property
    def phi(self) -> tuple[sp.Expr, ...]:
        """tuple of sympy.Expr : absolute link angles φ_i = q₁ + … + q_i."""
        return tuple(sp.Add(*self.q[: i + 1]) for i in range(self.n))


def planar_symbols(n: int) -> PlanarSymbols:
    """Create the symbols of the planar n-link arm.

    Parameters
    ----------
    n : int
        Number of links, 1 to :data:`MAX_LINKS`.

    Returns
    -------
    PlanarSymbols
        Fresh containers of the (interned) symbols.

    Raises
    ------
    ModelError
        When n is not an integer from 1 to :data:`MAX_LINKS`.

    Notes
    -----
    A pure factory: every call returns equal symbols.
    """
    n = _check_n(n)
    idx = range(1, n + 1)
    return PlanarSymbols(
        n=n,
        q=sp.ImmutableMatrix([sp.Symbol(f"q{i}", real=True) for i in idx]),
        dq=sp.ImmutableMatrix([sp.Symbol(f"dq{i}", real=True) for i in idx]),
        ddq=sp.ImmutableMatrix([sp.Symbol(f"ddq{i}", real=True) for i in idx]),
        m=tuple(sp.Symbol(f"m{i}", positive=True) for i in idx),
        l=tuple(sp.Symbol(f"l{i}", positive=True) for i in idx),
        lc=tuple(sp.Symbol(f"lc{i}", nonnegative=True) for i in idx),
        I=tuple(sp.Symbol(f"I{i}", nonnegative=True) for i in idx),
        g=sp.Symbol("g", positive=True),
        theta=sp.ImmutableMatrix([sp.Symbol(f"{name}bar_{i}", real=True)
                                  for i in idx for name in ("J", "s")]),
    )


# --------------------------------------------------------------------------- derivation
@dataclass(frozen=True)
class PlanarDynamics:
    """Symbolic model of eq. (1) of a planar n-link arm.

    Parameters
    ----------
    centres : tuple of (2, 1) sympy.Matrix
        Centre-of-mass positions r_i(q) in the plane (x right, y up).
    kinetic : sympy.Expr
        Kinetic energy T(q, q̇), in closed form.
    potential : sympy.Expr
        Potential energy U(q).
    M : (n, n) sympy.Matrix
        Inertia matrix ∂²T/∂q̇² (read off the quadratic form T).
    C : (n, n) sympy.Matrix
        Coriolis/centripetal matrix (Christoffel symbols of M).
    G : (n, 1) sympy.Matrix
        Gravity torques ∂U/∂q.
    H : (n, 1) sympy.Matrix
        C q̇ + G.

    Notes
    -----
    Matrices are ``sympy.ImmutableMatrix`` (the derivation is cached and shared).
    Built in one step by :func:`build_planar_dynamics`; :func:`check_planar` proves its
    identities, and is shown by the test suite to fail on deliberately wrong fields.
    """

    centres: tuple[sp.Matrix, ...]
    kinetic: sp.Expr
    potential: sp.Expr
    M: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    H: sp.Matrix


def _centre_offsets(sym: PlanarSymbols, i: int) -> list[sp.Expr]:
    """a_ij: link i's centre of mass is Σ_j a_ij (cos φ_j, sin φ_j) (0-based i, j ≤ i)."""
    return [*sym.l[:i], sym.lc[i]]


def _hessian_of_quadratic(form: sp.Expr, x: sp.Matrix) -> sp.Matrix:
    """∂²f/∂x² of an expanded quadratic form f in x, read off its terms: a term c x_k² gives
    2c at (k, k), a term c x_k x_j gives c at (k, j) and (j, k); by differentiation where f
    has a term of another degree in x."""
    n = len(x)
    index = {xi: k for k, xi in enumerate(x)}
    out = [[[] for _ in range(n)] for _ in range(n)]
    for term in sp.Add.make_args(form):
        coefficient, monomial = term.as_independent(*x, as_Add=False)
        powers = monomial.as_powers_dict()
        if any(v not in index or not (e.is_Integer and e > 0) for v, e in powers.items()) \
                or sum(powers.values()) != 2:
            return sp.hessian(form, list(x)).applyfunc(sp.expand)
        pair = [index[v] for v, e in powers.items() for _ in range(int(e))]
        k, j = pair
        if k == j:
            out[k][k].append(2 * coefficient)
        else:
            out[k][j].append(coefficient)
            out[j][k].append(coefficient)
    return sp.Matrix(n, n, lambda k, j: sp.expand(sp.Add(*out[k][j])))


def _christoffel(M: sp.Matrix, q: sp.Matrix, dq: sp.Matrix) -> sp.Matrix:
    n = M.shape[0]
    dM = [M.diff(q[i]) for i in range(n)]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.expand(sp.Rational(1, 2) * sum(
                (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i] for i in range(n)))
    return C


def build_planar_dynamics(sym: PlanarSymbols) -> PlanarDynamics:
    """Derive M, C, G of the planar arm from its Lagrangian.

    Parameters
    ----------
    sym : PlanarSymbols
        The symbols (their n is the number of links).

    Returns
    -------
    PlanarDynamics
        M = ∂²T/∂q̇², C from the Christoffel symbols of M, G = ∂U/∂q, each entry expanded.

    Notes
    -----
    Link i's centre of mass is r_i = Σ_{j<i} l_j u(φ_j) + l_ci u(φ_i), u(φ) = (cos φ,
    sin φ), and it turns at ω_i = φ̇_i. Its speed is |ṙ_i|² = Σ_{a,b ≤ i} a_ia a_ib φ̇_a φ̇_b
    cos(φ_a − φ_b) (a_ij = l_j for j < i, a_ii = l_ci), which is how T is written:
    T = ½ Σ_i (m_i |ṙ_i|² + I_i φ̇_i²), U = g Σ_i m_i y_i. ``planar.energies`` proves this T
    equal to ½ Σ m_i ṙ_iᵀṙ_i + ½ Σ I_i ω_i² of the Cartesian r_i. With q₁ from the
    horizontal and q_i relative, n = 2 is the paper's arm (``planar.paper_arm``).
    """
    n = sym.n
    phi = sym.phi
    dphi = [sp.Add(*sym.dq[: i + 1]) for i in range(n)]
    centres = []
    kinetic = sp.S.Zero
    potential = sp.S.Zero
    for i in range(n):
        a = _centre_offsets(sym, i)
        centres.append(sp.Matrix([sp.Add(*(a[j] * sp.cos(phi[j]) for j in range(i + 1))),
                                  sp.Add(*(a[j] * sp.sin(phi[j]) for j in range(i + 1)))]))
        speed2 = sp.Add(*(a[j] ** 2 * dphi[j] ** 2 for j in range(i + 1)))
        speed2 += sp.Add(*(2 * a[j] * a[k] * dphi[j] * dphi[k] * sp.cos(phi[j] - phi[k])
                           for j in range(i + 1) for k in range(j)))
        kinetic += sp.Rational(1, 2) * (sym.m[i] * speed2 + sym.I[i] * dphi[i] ** 2)
        potential += sym.g * sym.m[i] * centres[i][1]
    kinetic = sp.expand(kinetic)
    potential = sp.expand(potential)
    M = _hessian_of_quadratic(kinetic, sym.dq)
    C = _christoffel(M, sym.q, sym.dq)
    G = sp.Matrix([sp.expand(sp.diff(potential, qi)) for qi in sym.q])
    H = (C * sym.dq + G).applyfunc(sp.expand)
    frozen = sp.ImmutableMatrix
    return PlanarDynamics(centres=tuple(frozen(r) for r in centres), kinetic=kinetic,
                          potential=potential, M=frozen(M), C=frozen(C), G=frozen(G),
                          H=frozen(H))


@cached(maxsize=None)
def planar_dynamics(n: int) -> tuple[PlanarSymbols, PlanarDynamics]:
    """The symbols and derived model of the planar n-link arm, derived once per n.

    Parameters
    ----------
    n : int
        Number of links, 1 to :data:`MAX_LINKS`.

    Returns
    -------
    (PlanarSymbols, PlanarDynamics)
        From :func:`planar_symbols` and :func:`build_planar_dynamics`.

    Raises
    ------
    ModelError
        When n is not an integer from 1 to :data:`MAX_LINKS`.

    Notes
    -----
    Cached (the derivation is pure and its result immutable): later calls with the same n
    return the same objects.
    """
    sym = planar_symbols(n)
    return sym, build_planar_dynamics(sym)


# --------------------------------------------------------------------------- parameters
def planar_parameters(sym: PlanarSymbols) -> dict[sp.Symbol, sp.Expr]:
    """The base parameters θ of the planar arm in terms of the link parameters.

    Parameters
    ----------
    sym : PlanarSymbols
        The symbols.

    Returns
    -------
    dict
        ``{J̄_i: I_i + m_i l_ci² + l_i² μ_i, s̄_i: m_i l_ci + l_i μ_i}``, μ_i = Σ_{j>i} m_j.

    Notes
    -----
    J̄_i is the inertia about joint i of link i with the masses of links i+1 … n lumped at
    joint i+1; s̄_i its first moment about joint i along the link. The lengths l_i are
    geometry, not parameters: they stay in the regressor. For n = 2, the paper's α are
    α₁ = J̄₁ + J̄₂, α₂ = α₃ = J̄₂, α₄ = l₁s̄₂, α₅ = s̄₁, α₆ = s̄₂.
    """
    out = {}
    for i in range(sym.n):
        mu = sp.Add(*sym.m[i + 1:])
        out[sym.theta[2 * i]] = sym.I[i] + sym.m[i] * sym.lc[i] ** 2 + sym.l[i] ** 2 * mu
        out[sym.theta[2 * i + 1]] = sym.m[i] * sym.lc[i] + sym.l[i] * mu
    return out


def planar_regressor(sym: PlanarSymbols, dyn: PlanarDynamics) -> sp.Matrix:
    """The regressor Y(q, q̇, q̈) with M q̈ + H = Y θ, derived by differentiation.

    Parameters
    ----------
    sym : PlanarSymbols
        The symbols.
    dyn : PlanarDynamics
        The model (normally :func:`build_planar_dynamics`).

    Returns
    -------
    (n, 2n) sympy.Matrix
        Y = ∂τ_θ/∂θ, where τ_θ is M q̈ + H with the link parameters eliminated in favour of
        θ: I_i = J̄_i − m_i l_ci² − l_i² μ_i, then l_ci = (s̄_i − l_i μ_i)/m_i.

    Notes
    -----
    For a model linear in θ, τ_θ is free of m, l_c and I, and M q̈ + H = Y θ holds
    exactly; ``planar.regressor`` proves both. For a model that is not, Y keeps inertial
    parameters and the check fails. Where M q̈ + H is a polynomial in q̇, q̈, the parameters
    and sines and cosines of angle sums (always, for :func:`build_planar_dynamics`), the
    eliminations are done in that polynomial ring with 1/m_i a generator (fast for six
    links); otherwise by SymPy's ``xreplace`` and ``expand``.
    """
    computed = _regressor_rows(sym, dyn)
    if computed is not None:
        ring, _, rows, inverse = computed
        back = {w: 1 / m for w, m in zip(inverse, sym.m, strict=True)}
        return sp.Matrix([[ring.expr(y).xreplace(back) for y in row] for row in rows])
    torque = dyn.M * sym.ddq + dyn.H
    inertias = {}
    offsets = {}
    for i in range(sym.n):
        mu = sp.Add(*sym.m[i + 1:])
        J, s = sym.theta[2 * i], sym.theta[2 * i + 1]
        inertias[sym.I[i]] = J - sym.m[i] * sym.lc[i] ** 2 - sym.l[i] ** 2 * mu
        offsets[sym.lc[i]] = (s - sym.l[i] * mu) / sym.m[i]
    torque = torque.xreplace(inertias).applyfunc(sp.expand)
    torque = torque.xreplace(offsets).applyfunc(sp.expand)
    return torque.jacobian(list(sym.theta)).applyfunc(sp.expand)


def _regressor_rows(sym: PlanarSymbols, dyn: PlanarDynamics):
    """(ring, torque, Y, w) in a :class:`_TrigRing` with w_i = 1/m_i as generators, or None.

    The eliminations of :func:`planar_regressor` are compositions in the ring, and
    m_i w_i = 1 is applied monomial by monomial (Laurent polynomials in m_i); what is left
    of m, l_c, I and w in τ_θ shows up in Y."""
    n = sym.n
    inverse = [sp.Dummy(f"w{i}") for i in range(n)]
    torque_exprs = list(dyn.M * sym.ddq + dyn.H)
    ring = _trig_ring(sym, torque_exprs, extra=(*sym.theta, *sym.m, *sym.l, *sym.lc, *sym.I,
                                                *inverse))
    if ring is None:
        return None
    try:
        torque = [ring.element(e) for e in torque_exprs]
    except (ValueError, TypeError, sp.PolynomialError, CoercionFailed):
        return None
    gen = ring.element
    inertias, offsets = [], []
    for i in range(n):
        mu = sum((gen(m) for m in sym.m[i + 1:]), ring.ring(0))
        J, s = gen(sym.theta[2 * i]), gen(sym.theta[2 * i + 1])
        inertias.append((gen(sym.I[i]), J - gen(sym.m[i]) * gen(sym.lc[i]) ** 2
                         - gen(sym.l[i]) ** 2 * mu))
        offsets.append((gen(sym.lc[i]), (s - gen(sym.l[i]) * mu) * gen(inverse[i])))
    generators = list(ring.ring.symbols)
    pairs = [(generators.index(m), generators.index(w)) for m, w in zip(sym.m, inverse,
                                                                          strict=True)]
    theta_gens = [gen(t) for t in sym.theta]
    rows = []
    for t in torque:
        t = t.compose(inertias).compose(offsets)
        reduced = {}
        for monomial, coefficient in t.terms():
            exponents = list(monomial)
            for a, b in pairs:
                k = min(exponents[a], exponents[b])
                exponents[a] -= k
                exponents[b] -= k
            key = tuple(exponents)
            reduced[key] = reduced.get(key, 0) + coefficient
        t = ring.ring({k: v for k, v in reduced.items() if v != 0})
        rows.append([t.diff(x) for x in theta_gens])
    return ring, torque, rows, inverse


# --------------------------------------------------------------------------- numeric model
def planar_param_names(n: int) -> tuple[str, ...]:
    """Names of the entries of p for n links.

    Parameters
    ----------
    n : int
        Number of links.

    Returns
    -------
    tuple of str
        ``("m1", "l1", "lc1", "I1", …, "mn", "ln", "lcn", "In", "g")``: 4n + 1 names.

    Raises
    ------
    ModelError
        When n is not an integer from 1 to :data:`MAX_LINKS`.

    Notes
    -----
    The order of :attr:`PlanarSymbols.params`.
    """
    return tuple(str(s) for s in planar_symbols(n).params)



@cached(maxsize=None)
def _functions(n: int, prefix: str) -> ModelFunctions:
    sym, dyn = planar_dynamics(n)
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    p = ca.SX.sym("p", 4 * n + 1)
    symbols = {sym.q[i]: q[i] for i in range(n)}
    symbols.update({sym.dq[i]: dq[i] for i in range(n)})
    symbols.update({s: p[i] for i, s in enumerate(sym.params)})
    M = matrix_to_casadi(dyn.M, symbols)
    C = matrix_to_casadi(dyn.C, symbols)
    G = matrix_to_casadi(dyn.G, symbols)
    return model_functions_from(q, dq, p, M, C, G, prefix=prefix)


_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")


def _gravity(g) -> float:
    problem = _number(g, "g")
    if problem:
        raise ModelError(f"planar arm: {problem}")
    if not GRAVITY_RANGE[0] <= float(g) <= GRAVITY_RANGE[1]:
        raise ModelError(f"planar arm: g must lie in [{GRAVITY_RANGE[0]:g}, "
                         f"{GRAVITY_RANGE[1]:g}] m/s^2, got {float(g):g}")
    return float(g)


def planar_model(links: Sequence, *, g: float = 9.81, name: str | None = None) -> RobotModel:
    """The planar arm of the given links as a :class:`~flnn_sym.model.base.RobotModel`.

    Parameters
    ----------
    links : sequence of PlanarLink or mapping
        1 to :data:`MAX_LINKS` links, root to tip (see :func:`planar_links`).
    g : float
        [m/s²] Gravity along −y, in :data:`GRAVITY_RANGE`.
    name : str or None
        Short name (letters, digits, ``_``; starting with a letter); ``planar<n>`` when None.
        The CasADi functions are named ``flnn_<name>_M`` etc.

    Returns
    -------
    RobotModel
        Revolute joints ``joint1 … jointn``; p = (m₁, l₁, l_c1, I₁, …, m_n, l_n, l_cn, I_n,
        g) with the given values as ``default_params``; ``configuration`` = (1, …, n − 1)
        (M depends on q₂ … q_n only).

    Raises
    ------
    ModelError
        One line naming the link and field, g or the name that breaks its rule.

    Notes
    -----
    The symbolic model is derived once per n (:func:`planar_dynamics`) and the CasADi
    functions built once per n and name; only ``default_params`` depends on the numbers.
    Run :func:`check_planar` (or :func:`planar_stage`) for the proofs.
    """
    links = planar_links(links)
    g = _gravity(g)
    n = len(links)
    if name is None:
        name = f"planar{n}"
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ModelError(f"planar arm: name must be a letter followed by up to 39 letters, "
                         f"digits or _, got {name!r}")
    values = tuple(v for link in links for v in link.values()) + (g,)
    return RobotModel(
        name=name,
        source=(f"planar {n}-link arm from link parameters: SymPy Lagrangian, Christoffel C, "
                "flnn_sym.model.planar"),
        joints=tuple(f"joint{i}" for i in range(1, n + 1)),
        joint_types=("revolute",) * n,
        param_names=planar_param_names(n),
        default_params=values,
        configuration=tuple(range(1, n)),
        functions=_functions(n, f"flnn_{name}"),
        check_params=_check_planar_params,
    )


def _check_planar_params(p) -> None:
    """The link rules of :func:`planar_links` and the gravity rule on a parameter vector."""
    n = (len(p) - 1) // 4
    planar_links([dict(zip(_FIELDS, (float(v) for v in p[4 * i:4 * i + 4]), strict=True))
                  for i in range(n)])
    _gravity(float(p[-1]))


PLANAR3 = (
    PlanarLink(m=0.8, l=1.0, lc=1.0, I=0.0),
    PlanarLink(m=2.3, l=1.0, lc=1.0, I=0.0),
    PlanarLink(m=0.5, l=0.5, lc=0.5, I=0.0),
)
"""A three-link arm in the spirit of the paper's: its true arm (1 m links, point masses of
0.8 and 2.3 kg at the tips) with a 0.5 m wrist link carrying 0.5 kg at its tip."""

PLANAR3_GRAVITY = 9.8
"""[m/s²] The gravity of :data:`PLANAR3`, the paper's value."""


def planar3_model() -> RobotModel:
    """The packaged three-link example :data:`PLANAR3` as a robot model.

    Returns
    -------
    RobotModel
        ``planar_model(PLANAR3, g=PLANAR3_GRAVITY, name="planar3")``.

    Notes
    -----
    The robot of the ``planar3`` scenario.
    """
    return planar_model(PLANAR3, g=PLANAR3_GRAVITY, name="planar3")


@dataclass(frozen=True)
class _TrigRing:
    """Polynomials over Q in q̇, q̈, the parameters and the sine and cosine of each angle sum
    (as independent generators), with the derivative along q_j by the chain rule."""

    ring: PolyRing
    atoms: dict  # sin or cos of an angle sum -> its generator's symbol
    pairs: tuple  # (cos generator, sin generator, coefficients of q in the angle)

    def element(self, expr):
        return self.ring.from_expr(sp.sympify(expr).xreplace(self.atoms))

    def expr(self, element) -> sp.Expr:
        back = {v: k for k, v in self.atoms.items()}
        return sp.expand(element.as_expr().xreplace(back))

    def diff_q(self, element, j: int):
        out = self.ring(0)
        for c, s, coefficients in self.pairs:
            if coefficients[j]:
                out += coefficients[j] * (c * element.diff(s) - s * element.diff(c))
        return out


def _trig_ring(sym: PlanarSymbols, exprs, extra=()) -> _TrigRing | None:
    """The :class:`_TrigRing` of ``exprs`` (and the symbols ``extra``), or None when they are
    not such polynomials."""
    arguments = set()
    for e in exprs:
        for f in sp.sympify(e).atoms(sp.Function):
            arg = f.args[0]
            if not isinstance(f, (sp.sin, sp.cos)) or not arg.free_symbols <= set(sym.q):
                return None
            arguments.add(arg)
    atoms, pairs = {}, []
    for k, arg in enumerate(sorted(arguments, key=sp.default_sort_key)):
        cos, sin = sp.cos(arg), sp.sin(arg)
        coefficients = [arg.diff(qi) for qi in sym.q]
        if not (isinstance(cos, sp.cos) and isinstance(sin, sp.sin)) \
                or any(not c.is_Integer for c in coefficients) \
                or arg.xreplace(dict.fromkeys(sym.q, 0)) != 0:
            return None
        atoms[cos], atoms[sin] = sp.Dummy(f"c{k}"), sp.Dummy(f"s{k}")
        pairs.append((atoms[cos], atoms[sin], tuple(int(c) for c in coefficients)))
    free = set().union(*(sp.sympify(e).free_symbols for e in exprs)) - set(sym.q)
    free |= set(sym.dq) | set(sym.ddq) | set(extra)
    generators = sorted(free, key=sp.default_sort_key) + list(atoms.values())
    try:
        ring = PolyRing(generators, QQ)
    except (ValueError, TypeError):
        return None
    index = {g: ring.gens[i] for i, g in enumerate(generators)}
    pairs = tuple((index[c], index[s], co) for c, s, co in pairs)
    return _TrigRing(ring=ring, atoms=atoms, pairs=pairs)
