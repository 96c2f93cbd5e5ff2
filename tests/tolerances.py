"""Every tolerance of the test suite, each with the reason for its value (STYLE 8).

Tests import these names; no test writes a bare tolerance inline. Add new constants here.
"""

SYMBOLIC_EXACT = 0
"""A symbolic residual must simplify to exactly zero: a proof has no tolerance."""

NUMERIC_RTOL = 1e-10
"""Two double-precision evaluations of one closed form (CasADi vs SymPy) differ by rounding
only (~1e-15 relative); 1e-10 leaves room for cancellation and still catches any wrong term."""

NUMERIC_ATOL = 1e-12
"""Absolute floor for entries that are exactly zero in one evaluation (e.g. C[1, 1] = 0)."""

PINOCCHIO_RTOL = 1e-10
"""Issue 2: the derived M, H, G agree with Pinocchio to 1e-10 (relative part)."""

PINOCCHIO_ATOL = 1e-10
"""Issue 2: the derived M, H, G agree with Pinocchio to 1e-10 (absolute part, for near-zero
torques)."""

SPEC_VALUE_RTOL = 1e-12
"""Values printed in SPEC.md to one decimal (α = [5.4, 2.3, ...]) are exact decimals; the
float arithmetic that produces them from the masses is off by a few ulps only."""

CERTIFIED_GAP_RTOL = 1e-9
"""The branch and bound stops when certified − attained <= 1e-9 · max(1, |attained|)
(inertia.BOUND_RTOL); a larger gap means the certified bound is not tight."""

GRID_GAP_RTOL = 1e-6
"""A dense (q₂, m₁, m₂) grid that contains q₂ = 0, ±π and the corners of the mass box comes
within this of the certified extreme of the default arm; looser means a loose bound."""

WRONG_BOUND_FACTOR = 0.01
"""A bound that is wrong by 1 % (c₀ 1 % too small, m 1 % too large) must be caught."""

KNOWN_MAX_RTOL = 1e-9
"""certify_max on a hand-built function must come within its own stop tolerance (BOUND_RTOL)
of the known maximum."""

SIM_ATOL = 1e-6
"""Two CVODES integrations of the same closed loop at rtol 1e-8, atol 1e-10 (one call per run
vs the batch map) agree to ~2e-7 in the state; 1e-6 is the integrator's accuracy, not noise."""

CONVERGENCE_RTOL = 0.01
"""Issue 4: halving both tolerances must change max |e| over t >= T/2 by less than 1 %."""

REPRODUCTION_FACTOR = 10.0
"""The paper's claim, made quantitative: Theorems 1 and 2 keep the late error at least an
order of magnitude below plain computed torque with the halved nominal masses."""

ARGMAX_ATOL = 1e-3
"""Near a smooth interior maximum f(x*) − f(x) ≈ ½|f''||x − x*|², so a value gap of 1e-9
puts the sampled point within ~1e-4 of x*; 1e-3 leaves margin."""

BENCH_TRAJECTORY_ATOL = 1e-6
"""Issue 4: the CVODES and the SciPy LSODA trajectories' tracking errors must agree to 1e-6
(both at rtol 1e-8, atol 1e-10; measured ~1e-8)."""

SAMPLE_ROUNDING_ULPS = 64
"""A sample of M⁻¹ (adjugate over determinant, then eigvalsh) is off by a few eps · cond(M)
relative; a rigorous bound that is tight to the last bits may be crossed by that much only."""
