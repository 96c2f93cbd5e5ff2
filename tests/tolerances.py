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

PLANAR_PINOCCHIO_RTOL = 1e-12
"""The planar n-link arm's M, C q̇ and G against Pinocchio's chain at random states (relative
part): two evaluations of the same mechanics in double precision, O(10) entries, differ by
rounding (~1e-15); a centre of mass 1 % off gives ~1e-2."""

PLANAR_PINOCCHIO_ATOL = 1e-12
"""The same comparison's absolute part, for entries that vanish (C q̇ at rest, G upright)."""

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

CODEGEN_RTOL = 1e-12
"""Issue 6: the compiled C (wrapper and CasADi kernels) agrees with the Python
casadi.Functions to 1e-12 relative (max error over a quantity / its max magnitude); the same
operations in the same order differ by libm rounding only (measured: 0 to 3e-16)."""

FIXED_STEP_THM1_1KHZ_ATOL = 1e-2
"""Issue 6: |e_C − e_continuous| over 20 s for Theorem 1 at 1 kHz. Measured 3.9e-3 rad: at
1 kHz the robustifying term (10), gain c0/m ≈ 223, chatters in bursts under the sampling
(torque jumps of ~140 N m between samples); a bound of 1e-2 rad still catches a wrong law."""

FIXED_STEP_ATOL = 5e-4
"""Issue 6: |e_C − e_continuous| over 20 s where the sampled loop is in its O(h) regime:
Theorem 2 at 1 kHz (measured 3.4e-4 rad) and Theorem 1 at 4 kHz (measured 4.9e-5 rad)."""

STEP_INSTRUCTION_BUDGET = 2600
"""Issue 6: instructions per C controller step (callgrind; deterministic, unlike time).
Measured 1.76k (thm1) and 1.94k (thm2), ~105 and ~125 ns on the reference machine; 2600 is
~150 ns there, the target."""

# --------------------------------------------------------------------------- verify (issue 7)
DUALITY_GAP_RTOL = 1e-6
"""Issue 7: a fit of the certificate is optimal when (primal − Lagrangian dual)/primal is at
most 1e-6 (certificate.GAP_RTOL); IPOPT at tol 1e-12 reaches ~1e-14 on the default S."""

CLOSED_FORM_FIT_RTOL = 1e-6
"""Issue 7: the weight and η fits on two- and hundred-point problems with a known optimum;
IPOPT (tol 1e-12) is an interior-point method and stops ~1e-8 from a kink, so 1e-6."""

EIGEN_BOUND_RTOL = 1e-9
"""Issue 7: the exactly certified eigenvalue bounds are LAPACK's moved outward by 1e-12
relative (widened ×4 until the exact test passes); more than 1e-9 would mean a loose bound."""

INTEGRATE_MATCH_RTOL = 1e-12
"""Issue 7: verify.integrate and simulate.simulate build the same CVODES integrator with the
same options on the same right-hand side, so their states agree to rounding (measured 0)."""

M4_FLOAT_ADVANTAGE = 10.0
"""Issue 13: on a Cortex-M4F (single-precision FPU only) the float library's step must cost at
most 1/10 of the double library's, whose doubles are software (the issue measured ≈ 53,000
against ≈ 1,000 instructions). A float library that slipped into double arithmetic (an
unsuffixed literal, a libm call without its f) costs about as much as the double one."""

M4_STEP_INSTRUCTION_BUDGET = 5250
"""Issue 13: 4 kHz on a 168 MHz Cortex-M4F is 42,000 cycles a period; the float step may take
an eighth of it (≈ 1 instruction a cycle on that core)."""

CSIM_E_ATOL = 1e-6
"""The compiled closed loop (flnn_sym/csim) against CVODES, default scenario, rtol 1e-8: max
|e| difference over 20 s. Two BDF codes differ by their global errors (measured 3e-8 rad
for Theorem 1, 6e-9 for Theorem 2; CVODES itself is 2e-7 in the state from a run at rtol
1e-11), not by rounding; an arm 0.1 % off moves e by 4e-5 rad. The stated tolerance of
flnn_sym.simulation.csim."""

CSIM_STATE_RTOL = 1e-5
"""The same comparison on every state: max |Δs_i| / max_t |s_i| (measured 2.9e-7 for Theorem
1, 1.8e-7 for Theorem 2; an arm 0.1 % off gives 2e-3)."""

# --------------------------------------------------------------------------- sil
SIL_PLANT_RTOL = 1e-9
"""MuJoCo's M, C q̇ + G and G of the arm against the derived model at random states, relative
(the required agreement; measured 1.3e-13 for M, the inertia floor of the point masses
included, and 4e-15 for the rest). A 1 % error of one centre of mass gives ~1e-2."""

SIL_AGREEMENT_RTOL = 0.01
"""Late max |e| and late RMS of e of the C library against MuJoCo (every effect off) and of
the library's own sampled loop at the same rate (the required 1 %; measured 8e-8 (thm2) and
3.5e-5 (thm1) over 20 s with RK4 at 0.25 ms; an arm with m2 5 % off gives 4.7 % and 5.8 %)."""

SIL_NOISE_STD_RTOL = 0.1
"""The sample standard deviation of the measurement noise against [sil] noise_q over 2000
samples: its relative standard error is 1/sqrt(2·2000) ≈ 1.6 %, so 10 % is six of them."""

SIL_FLOAT_E_RTOL = 0.02
"""The float library against MuJoCo and the double library's own sampled loop: late max |e|
and RMS within 2 % (single-precision rounding of the torque, amplified by the robustifying
term; measured 0.3 % over 2 s for both controllers)."""

STIFF_REFERENCE_RTOL = 1e-9
"""The references of the stiff test problems (tests/test_bdf_stiff.py): SciPy's LSODA and
CasADi's CVODES, both at rtol 1e-12, must agree to this, relative to each state's largest
magnitude (measured 5e-12 Robertson, 6e-11 van der Pol, 2e-11 HIRES), so that the reference
error stays a twentieth or less of the smallest error measured (2.3e-8, Robertson at rtol
1e-8)."""

STIFF_GLOBAL_FACTOR = 200.0
"""The BDF of flnn_sym/csim on the stiff test problems: the largest error over the samples,
relative to each state's largest magnitude, at most this times rtol. The step control
bounds the local error per step; the global error is a modest multiple of it, larger where
the solution amplifies errors (the relaxation jumps of van der Pol). Measured at rtol 1e-4,
1e-6, 1e-8: at most 2.3 (Robertson), 56 (van der Pol), 33 (HIRES); a rate constant 1 % off
gives 1.6e-3 at rtol 1e-8, i.e. 1.6e5."""

STIFF_SHRINK_FACTOR = 10.0
"""A hundredfold tighter tolerance must shrink that error at least this many times (a code
whose error follows its tolerance shrinks it about a hundredfold; measured 28 to 104)."""
