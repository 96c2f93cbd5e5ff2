"""The limits of a scenario's numbers and the error that names a broken rule.

Every number a scenario accepts must be usable downstream: these constants bound the
magnitudes, the arms, the horizon, the grid, the tolerances, the sample rate, the memory of a
run and the nesting of the file, each with the reason it has. A field that breaks a rule raises
:class:`ScenarioError`, one line naming the field and the rule.
"""

from __future__ import annotations

__all__ = [
    "ScenarioError",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "MAX_MAGNITUDE",
    "ROBOT_RANGE",
    "MAX_T_FINAL",
    "MIN_DT",
    "MAX_SAMPLES",
    "MIN_ATOL",
    "MAX_ATOL",
    "RTOL_RANGE",
    "RATE_RANGE",
    "SPD_EIGENVALUE_MIN",
    "MAX_RUN_BYTES",
    "TRAJECTORY_CHECK_TIMES",
    "SIL_INTEGRATORS",
    "SIL_TIMESTEP_RANGE",
]

MAX_FILE_BYTES = 1_000_000
"""Largest scenario file read (the default is 4 kB); a device such as /dev/zero never ends."""

MAX_NESTING = 32
"""Deepest nesting of arrays and tables in a scenario (the default nests 4 deep). TOML's
parser recurses once per level: 5,000 nested arrays exhausted Python's stack."""

MAX_MAGNITUDE = 1e12
"""Largest magnitude of any number of a scenario (``simulation.x_max`` excepted). The bounds
of Theorems 1 and 2 multiply and square up to four scenario numbers (‖PB‖²c₀²/m², say);
within ±1e12 those stay far inside double precision (1.8e308)."""

ROBOT_RANGE = (1e-6, 1e6)
"""Range of the masses, lengths and g of an arm, and bound of its inertias and centres of
mass [SI units]. No physical arm lies outside; there M(q) (products such as m₂l₁l_c2), M(q)⁻¹
and the inertia bounds of (11) (their squares and inverses) approach the limits of double
precision (l₁ = 1e300 overflowed l₁²)."""

MAX_T_FINAL = 1e6
"""Longest horizon [s]: the time t of a sample keeps a resolution of eps·t ≤ 2.2e-10 s."""

MIN_DT = 1e-6
"""Shortest output period [s]: a thousand times finer than a 1 kHz real-time loop."""

MAX_SAMPLES = 10_000_000
"""Most output samples of a run, t_final / dt."""

MIN_ATOL = 1e-20
"""Smallest integrator absolute tolerance. CVODES cannot control the error of components
that start at 0 (Ŵ(0) = 0, Δ̂(0) = 0) much below this, and states of order one are only
resolved to eps ≈ 2.2e-16 anyway."""

MAX_ATOL = 1e-4
"""Largest integrator absolute tolerance. The states are of order 0.1 to 1 (rad, rad/s, the
weights): at atol 1e-3 (rtol 1e-8) Theorem 1's e on the default scenario is 2e-3 to 6e-3 rad
off a run at rtol 1e-11 (13 % to 40 % of its late error of 0.015 rad), at 1e-4 4e-4 to 7e-4
rad (measured with both integrators)."""

RTOL_RANGE = (1e-14, 1e-3)
"""Range of the integrators' relative tolerance. Above 1e-3 a run is not a measurement: at
rtol 1e-2 (atol 1e-10) Theorem 1's e on the default scenario is 2e-3 to 4e-3 rad off a run at
1e-11 (4e-4 to 7e-4 at 1e-3), at 0.1 and 1 CVODES returns states 0.1 and 3.8 off. Below 1e-14
(45 rounding units) the error test asks for more than double precision resolves: the runs
get no more accurate (9e-12 rad from 1e-12 down) and CVODES gives up at 1e-16."""

RATE_RANGE = (1.0, 1e7)
"""Range of the controller's sample rate ``deployment.rate_hz`` [Hz]: the generated example
loop accepts these rates (at most :data:`MAX_SAMPLES` steps over the horizon, checked too)."""

SPD_EIGENVALUE_MIN = 1.0 / MAX_MAGNITUDE
"""Smallest eigenvalue of F, Q and Γ: their inverses enter the bounds (λ_max(F⁻¹),
λ_max(Γ⁻¹)) and must stay within :data:`MAX_MAGNITUDE` as every other number does; and the
norms of the Lyapunov solve square Q's entries, which underflow to 0 below about 1e-154
(Q = 1e-300·I gave the residual 0/0)."""

MAX_RUN_BYTES = 2**30
"""Most memory [bytes] the stored samples of one run may take: t, the state and the outputs
of the largest closed loop (Theorem 2's) at every output sample, 8 bytes each
(:func:`flnn_sym.scenario.run.run_bytes`). A run holds them all at once; t_final = 10 s
at dt = 1e-6 s (1e7 samples, 3.8 GiB) was accepted by the sample limit and then ran out of
memory."""

TRAJECTORY_CHECK_TIMES = 4097
"""Evenly spaced times of [0, t_final] at which q_d, q̇_d, q̈_d and τ_d are checked to be
finite, real and within :data:`MAX_MAGNITUDE` (t = 0 and t_final among them)."""

SIL_INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
"""MuJoCo's integrators, by their MJCF names, that ``[sil] integrator`` may name."""

SIL_TIMESTEP_RANGE = (1e-6, 1e-2)
"""Range of ``[sil] timestep``, the largest physics step of ``flnn-sym sil`` [s]: from a
thousand times finer than a 1 kHz loop to 10 ms (the step used divides the sample period)."""


class ScenarioError(ValueError):
    """A scenario field breaks a rule. ``str(err)`` is one line naming the field and the rule.

    Parameters
    ----------
    field : str
        Dotted path of the field, e.g. ``robot.true.m1``.
    rule : str
        The rule it breaks, e.g. ``must be positive (got -1.0)``.

    Notes
    -----
    The command line prints it as ``flnn-sym: error: <message>`` and exits with code 2.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"scenario field '{field}' {rule}")
