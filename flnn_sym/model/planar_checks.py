"""The machine checks of a planar n-link arm (:mod:`flnn_sym.model.planar`), all exact.

Identities in the sines and cosines of angle sums are decided as polynomials with those as
independent symbols, reduced modulo sᵢ² + cᵢ² − 1 where the Pythagorean identity is needed; a
residual found non-zero fails its check.
"""

from __future__ import annotations

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.polyerrors import CoercionFailed
from sympy.polys.rings import PolyRing

from ..derivation.checks import Check, check_identity, prove_zero_exact
from .planar import (
    PlanarDynamics,
    PlanarSymbols,
    _regressor_rows,
    _trig_ring,
    planar_parameters,
    planar_regressor,
)

__all__ = ["planar_euler_lagrange_torque", "check_planar"]


def _euler_lagrange_rows(sym: PlanarSymbols, dyn: PlanarDynamics):
    """(ring, rows) of the Euler–Lagrange torque computed in a :class:`_TrigRing`, or None."""
    ring = _trig_ring(sym, [dyn.kinetic, dyn.potential, *dyn.M, *dyn.C, *dyn.G])
    if ring is None:
        return None
    try:
        lagrangian = ring.element(dyn.kinetic - dyn.potential)
    except (ValueError, TypeError, sp.PolynomialError, CoercionFailed):
        return None
    dq = [ring.element(x) for x in sym.dq]
    ddq = [ring.element(x) for x in sym.ddq]
    rows = []
    for i in range(sym.n):
        p_i = lagrangian.diff(dq[i])
        dp_i = ring.ring(0)
        for j in range(sym.n):
            dp_i += ring.diff_q(p_i, j) * dq[j] + p_i.diff(dq[j]) * ddq[j]
        rows.append(dp_i - ring.diff_q(lagrangian, i))
    return ring, rows


def planar_euler_lagrange_torque(sym: PlanarSymbols, dyn: PlanarDynamics) -> sp.Matrix:
    """The torque d/dt(∂L/∂q̇) − ∂L/∂q of L = T − U of ``dyn``.

    Parameters
    ----------
    sym : PlanarSymbols
        The symbols.
    dyn : PlanarDynamics
        Supplies the energies.

    Returns
    -------
    (n, 1) sympy.Matrix
        The Euler–Lagrange torque, a function of q, q̇, q̈, expanded.

    Notes
    -----
    The total time derivative is taken by the chain rule through q and q̇. Where L is a
    polynomial in q̇, the parameters and sines and cosines of sums of joint angles (always,
    for :func:`build_planar_dynamics`), the derivatives are taken in that polynomial ring,
    d cos(S)/dq_j = −(∂S/∂q_j) sin(S) and d sin(S)/dq_j = (∂S/∂q_j) cos(S) (fast for six
    links); otherwise by SymPy's ``diff``.
    """
    computed = _euler_lagrange_rows(sym, dyn)
    if computed is not None:
        ring, rows = computed
        return sp.Matrix([ring.expr(row) for row in rows])
    lagrangian = dyn.kinetic - dyn.potential
    n = sym.n
    rows = []
    for i in range(n):
        p_i = sp.diff(lagrangian, sym.dq[i])
        dp_i = sp.Add(*(sp.diff(p_i, sym.q[j]) * sym.dq[j] + sp.diff(p_i, sym.dq[j]) * sym.ddq[j]
                        for j in range(n)))
        rows.append(sp.expand(dp_i - sp.diff(lagrangian, sym.q[i])))
    return sp.Matrix(rows)


# --------------------------------------------------------------------------- checks
def _torus_zero(expr, sym: PlanarSymbols) -> bool | None:
    """Exact zero test of a trigonometric polynomial in q through the link angles.

    q_i = φ_i − φ_{i−1} (a bijective linear change of variables), every sine and cosine of
    a sum expanded, sin φ_i, cos φ_i replaced by symbols s_i, c_i; the polynomial (rational
    coefficients) is then reduced modulo s_i² + c_i² − 1 (s_i² → 1 − c_i², a Gröbner basis,
    so the remainder is unique) and must vanish. None: ``expr`` is no such polynomial."""
    phi = sp.symbols(f"phi1:{sym.n + 1}", real=True)
    back = {sym.q[0]: phi[0]}
    back.update({sym.q[i]: phi[i] - phi[i - 1] for i in range(1, sym.n)})
    out = sp.expand(sp.expand_trig(sp.sympify(expr).xreplace(back)))
    if out == 0:
        return True
    sines = [sp.Dummy(f"s{i}") for i in range(sym.n)]
    cosines = [sp.Dummy(f"c{i}") for i in range(sym.n)]
    atoms = {sp.sin(phi[i]): sines[i] for i in range(sym.n)}
    atoms.update({sp.cos(phi[i]): cosines[i] for i in range(sym.n)})
    out = out.xreplace(atoms)
    if out.atoms(sp.Function) or any(not e.is_Integer or e < 0 for e in
                                     (p.exp for p in out.atoms(sp.Pow))):
        return None
    generators = sorted(out.free_symbols, key=sp.default_sort_key)
    ring = PolyRing(generators, QQ)
    try:
        poly = ring.from_expr(out)
    except (ValueError, TypeError, sp.PolynomialError, CoercionFailed):
        return None
    for s_i, c_i in zip(sines, cosines, strict=True):
        if s_i not in out.free_symbols:
            continue
        k = generators.index(s_i)
        c_r = ring.gens[generators.index(c_i)] if c_i in generators else ring(0)
        reduced = ring(0)
        for monomial, coefficient in poly.terms():
            e = monomial[k]
            rest = list(monomial)
            rest[k] = e % 2
            reduced += ring({tuple(rest): coefficient}) * (1 - c_r**2) ** (e // 2)
        poly = reduced
    return poly == 0


def _polynomial_zero(expr) -> bool | None:
    """Exact zero test of a polynomial in symbols and function applications (each sine or
    cosine of an angle sum an independent symbol, as in :func:`flnn_sym.checks.prove_zero_exact`
    but without putting a polynomial over a common denominator). None: not a polynomial."""
    expr = sp.expand(sp.sympify(expr))
    if expr == 0:
        return True
    atoms = {f: sp.Dummy(f"f{k}") for k, f in enumerate(sorted(expr.atoms(sp.Function),
                                                                key=sp.default_sort_key))}
    out = expr.xreplace(atoms)
    if out.atoms(sp.Function) or any(not p.exp.is_Integer or p.exp < 0
                                     for p in out.atoms(sp.Pow)):
        return None
    generators = sorted(out.free_symbols, key=sp.default_sort_key)
    try:
        return PolyRing(generators, QQ).from_expr(out) == 0
    except (ValueError, TypeError, sp.PolynomialError, CoercionFailed):
        return None


def _exact_identity(*, id: str, lhs: sp.Matrix, rhs: sp.Matrix, statement: str,
                    sym: PlanarSymbols, torus: bool = False) -> Check:
    """:func:`flnn_sym.checks.check_identity`, with the residuals of the dynamics decided in
    the polynomial ring first (sines and cosines of angle sums as independent symbols), and,
    with ``torus``, where that finds a non-zero polynomial, on the torus (:func:`_torus_zero`:
    for a second derivation whose closed forms may differ by s² + c² = 1)."""
    left, right = sp.Matrix(lhs), sp.Matrix(rhs)
    if left.shape != right.shape:
        return check_identity(id=id, equation="(1)", lhs=left, rhs=right, statement=statement)
    rest = []
    for entry in left - right:
        decided = _polynomial_zero(entry)
        if decided is False and torus:
            decided = bool(_torus_zero(entry, sym))
        if decided is False:
            return Check(id, "(1)", "identity", "symbolic", False,
                         f"{statement}: residual does not simplify to 0")
        if decided is None:
            rest.append(entry)
    return check_identity(id=id, equation="(1)", lhs=sp.Matrix(rest or [0]),
                          rhs=sp.zeros(len(rest or [0]), 1), statement=statement)


def _prove_trig_zero(residual: sp.Matrix, sym: PlanarSymbols) -> bool:
    """Exact zero test of every entry (:func:`_torus_zero`, then
    :func:`flnn_sym.checks.prove_zero_exact` for what is not a trigonometric polynomial)."""
    for entry in residual:
        decided = True if entry == 0 else _torus_zero(entry, sym)
        if decided is None:
            decided = prove_zero_exact(entry)
        if not decided:
            return False
    return True


def _trig_identity(*, id: str, lhs: sp.Matrix, rhs: sp.Matrix, statement: str,
                   sym: PlanarSymbols) -> Check:
    ok = lhs.shape == rhs.shape and _prove_trig_zero(sp.Matrix(lhs) - sp.Matrix(rhs), sym)
    detail = f"{statement}: residual simplifies to 0" if ok else \
        f"{statement}: residual does not simplify to 0"
    return Check(id, "(1)", "identity", "symbolic", ok, detail)


def _cartesian_energies(sym: PlanarSymbols, dyn: PlanarDynamics) -> tuple[sp.Expr, sp.Expr]:
    """T = ½ Σ m_i ṙ_iᵀṙ_i + ½ Σ I_i ω_i² and U = g Σ m_i y_i from the positions alone."""
    kinetic = sp.S.Zero
    potential = sp.S.Zero
    for i, r in enumerate(dyn.centres):
        v = r.jacobian(sym.q) * sym.dq
        omega = sp.Add(*sym.dq[: i + 1])
        kinetic += sp.Rational(1, 2) * (sym.m[i] * (v.T * v)[0] + sym.I[i] * omega**2)
        potential += sym.g * sym.m[i] * r[1]
    return kinetic, potential


def _positive_definite(sym: PlanarSymbols, dyn: PlanarDynamics) -> Check:
    """M ≻ 0 for all q: M is a Gram matrix whose first non-zero column of q̇ meets a link."""
    n = sym.n
    statement = "M(q) ≻ 0 for all q when every link has m_i l_ci² + I_i > 0"
    if len(dyn.centres) != n or any(r.shape != (2, 1) for r in dyn.centres):
        return Check("planar.M_positive_definite", "(1)", "inequality", "symbolic", False,
                     f"{statement}: the model has no (2, 1) centre of mass per link")
    jacobians = [r.jacobian(sym.q) for r in dyn.centres]
    rows = [sp.Matrix([[1 if j <= i else 0 for j in range(n)]]) for i in range(n)]
    gram = sp.zeros(n, n)
    for i in range(n):
        gram += sym.m[i] * jacobians[i].T * jacobians[i] + sym.I[i] * rows[i].T * rows[i]
    reasons = []
    if not _prove_trig_zero(dyn.M - gram, sym):
        reasons.append("M − Σ (m_i J_iᵀJ_i + I_i w_iᵀw_i) does not simplify to 0")
    distal = [jacobians[i][:, j] for i in range(n) for j in range(i + 1, n)]
    if any(not _prove_trig_zero(column, sym) for column in distal):
        reasons.append("a joint moves the centre of mass of a link before it")
    own = [(jacobians[i][:, i].T * jacobians[i][:, i])[0] - sym.lc[i] ** 2 for i in range(n)]
    if not _prove_trig_zero(sp.Matrix(own), sym):
        reasons.append("joint i does not move link i's centre of mass at speed l_ci q̇_i")
    if reasons:
        return Check("planar.M_positive_definite", "(1)", "inequality", "symbolic", False,
                     f"{statement}: " + "; ".join(reasons))
    return Check(
        "planar.M_positive_definite", "(1)", "inequality", "symbolic", True,
        f"{statement}: M = Σ (m_i J_iᵀJ_i + I_i w_iᵀw_i) exactly (J_i = ∂r_i/∂q, w_i = "
        "∂ω_i/∂q̇), J_i's columns past i are 0 and |J_i e_i| = l_ci; so for q̇ ≠ 0 with "
        "first non-zero entry q̇_k, q̇ᵀMq̇ ≥ (m_k l_ck² + I_k) q̇_k² > 0")


def check_planar(sym: PlanarSymbols, dyn: PlanarDynamics) -> list[Check]:
    """Prove the identities of a planar arm's model, and M ≻ 0.

    Parameters
    ----------
    sym : PlanarSymbols
        The symbols.
    dyn : PlanarDynamics
        The model under test (normally :func:`planar_dynamics`).

    Returns
    -------
    list of Check
        ``planar.energies`` (T, U of the Cartesian centres of mass), ``planar.euler_lagrange``,
        ``planar.M_symmetric``, ``planar.skew_symmetry``, ``planar.H_definition``,
        ``planar.regressor``, ``planar.M_positive_definite``, and for n = 2
        ``planar.paper_arm`` (equal to :func:`flnn_sym.dynamics.build_dynamics`).

    Notes
    -----
    Each identity is decided exactly: in the field of rational functions with sin and cos
    of each angle sum as independent symbols (:func:`flnn_sym.checks.check_identity`), or,
    where s² + c² = 1 is needed (the Cartesian energies, the Gram form of M), in the link
    angles φ_i = q₁ + … + q_i with every sine and cosine of a difference expanded, where
    the two sides are polynomials in sin φ_i, cos φ_i that must agree term by term.
    ``planar.M_positive_definite`` proves M = Σ_i (m_i J_iᵀJ_i + I_i w_iᵀw_i), that column
    j > i of J_i is zero and that |J_i e_i|² = l_ci² (each symbolically); then for q̇ ≠ 0
    with first non-zero entry q̇_k, links before k stand still and link k turns about its
    fixed joint, so q̇ᵀMq̇ ≥ (m_k l_ck² + I_k) q̇_k² > 0 — positive for every q under the
    link rule m l_c² + I > 0 (:data:`JOINT_INERTIA_MIN`). Each check is shown by the test
    suite to fail on a deliberately wrong model.
    """
    n = sym.n
    kinetic, potential = _cartesian_energies(sym, dyn)
    checks = [
        _trig_identity(id="planar.energies", lhs=sp.Matrix([dyn.kinetic, dyn.potential]),
                       rhs=sp.Matrix([kinetic, potential]), sym=sym,
                       statement="T = ½ Σ m_i ṙ_iᵀṙ_i + ½ Σ I_i ω_i², U = g Σ m_i y_i "
                                 "of the centres of mass r_i(q)"),
        _euler_lagrange_check(sym, dyn),
        _exact_identity(id="planar.M_symmetric", lhs=dyn.M, rhs=dyn.M.T, sym=sym,
                        statement="M = Mᵀ"),
    ]
    M_dot = sp.zeros(n, n)
    for i in range(n):
        M_dot += dyn.M.diff(sym.q[i]) * sym.dq[i]
    skew = M_dot - 2 * dyn.C
    checks.append(_exact_identity(
        id="planar.skew_symmetry", lhs=skew + skew.T, rhs=sp.zeros(n, n), sym=sym,
        statement="Ṁ − 2C is skew-symmetric: (Ṁ − 2C) + (Ṁ − 2C)ᵀ = 0"))
    checks.append(_exact_identity(id="planar.H_definition", lhs=dyn.H, sym=sym,
                                  rhs=dyn.C * sym.dq + dyn.G, statement="H = C q̇ + G"))
    checks.append(_regressor_check(sym, dyn))
    checks.append(_positive_definite(sym, dyn))
    if n == 2:
        checks.append(_paper_arm_check(sym, dyn))
    return checks


def _euler_lagrange_check(sym: PlanarSymbols, dyn: PlanarDynamics) -> Check:
    statement = "M q̈ + C q̇ + G = d/dt ∂L/∂q̇ − ∂L/∂q"
    lhs = dyn.M * sym.ddq + dyn.C * sym.dq + dyn.G
    computed = _euler_lagrange_rows(sym, dyn)
    if computed is not None:
        ring, rows = computed
        try:
            ok = all(ring.element(left) == right for left, right in zip(lhs, rows, strict=True))
        except (ValueError, TypeError, sp.PolynomialError, CoercionFailed):
            ok = None
        if ok is not None:
            detail = f"{statement}: residual simplifies to 0" if ok else \
                f"{statement}: residual does not simplify to 0"
            return Check("planar.euler_lagrange", "(1)", "identity", "symbolic", ok, detail)
    return _exact_identity(id="planar.euler_lagrange", lhs=lhs, sym=sym, statement=statement,
                           rhs=planar_euler_lagrange_torque(sym, dyn))


def _regressor_check(sym: PlanarSymbols, dyn: PlanarDynamics) -> Check:
    inertial = set(sym.m) | set(sym.lc) | set(sym.I)
    statement = "M q̈ + H = Y(q, q̇, q̈) θ, θ = (J̄₁, s̄₁, …, J̄_n, s̄_n), Y free of m, l_c, I"
    computed = _regressor_rows(sym, dyn)
    if computed is not None:
        ring, torque, rows, inverse = computed
        label = {x: str(x) for x in inertial}
        label.update({w: f"1/{m}" for w, m in zip(inverse, sym.m, strict=True)})
        used = {ring.ring.symbols[k] for row in rows for y in row for monomial in y.monoms()
                for k, e in enumerate(monomial) if e}
        stray = sorted(label[x] for x in used if x in label)
        if not stray:
            theta = [ring.element(v) for v in planar_parameters(sym).values()]
            ok = all(t == sum((y * v for y, v in zip(row, theta, strict=True)), ring.ring(0))
                     for t, row in zip(torque, rows, strict=True))
            detail = f"{statement}: residual simplifies to 0" if ok else \
                f"{statement}: residual does not simplify to 0"
            return Check("planar.regressor", "(1)", "identity", "symbolic", ok, detail)
    else:
        Y = planar_regressor(sym, dyn)
        stray = sorted(str(s) for s in Y.free_symbols & inertial)
        if not stray:
            return _exact_identity(id="planar.regressor", lhs=dyn.M * sym.ddq + dyn.H,
                                   rhs=Y * sym.theta.xreplace(planar_parameters(sym)),
                                   sym=sym, statement=statement)
    return Check("planar.regressor", "(1)", "identity", "symbolic", False,
                 f"{statement}: Y depends on {', '.join(stray)} (not linear in θ)")


def _paper_arm_check(sym: PlanarSymbols, dyn: PlanarDynamics) -> Check:
    from .paper import derived_model  # the paper's arm, for n = 2 only

    _, paper = derived_model()
    return _exact_identity(
        id="planar.paper_arm",
        lhs=sp.Matrix([dyn.M, dyn.C, dyn.G.T]), rhs=sp.Matrix([paper.M, paper.C, paper.G.T]),
        sym=sym, torus=True,
        statement="n = 2: M, C, G equal those of the paper's arm (flnn_sym.dynamics)")
