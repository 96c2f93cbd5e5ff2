"""Scenario files: every number of a run, loaded from TOML into validated frozen dataclasses.

A scenario holds the true arm, the nominal arm of (4), the uncertainty box the designer
knows, the gains, the desired trajectory and disturbance, the FLNN, the constants of
Theorems 1 and 2 and the simulation settings. The package ships the default ``paper``
scenario (the paper's Section 4, docs/paper.md); :func:`load_scenario` reads it when no file
is given and :func:`scenario_to_toml` writes any scenario back as TOML.

Every field is validated on load. A violation raises :class:`ScenarioError`, whose message
is one line naming the field and the rule; the command line turns it into exit code 2.
"""

from __future__ import annotations

import math
import re
import reprlib
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "scenario_from_toml",
    "ScenarioError",
    "RobotParams",
    "Interval",
    "UncertaintyBox",
    "Gains",
    "Trajectory",
    "InitialError",
    "FLNNConfig",
    "Theorem1Config",
    "Theorem2Config",
    "SimulationConfig",
    "VerifyConfig",
    "ActuatorConfig",
    "DeploymentConfig",
    "SilConfig",
    "SIL_INTEGRATORS",
    "SIL_TIMESTEP_RANGE",
    "Scenario",
    "PARAM_NAMES",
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
    "GAIN_CONDITION_MAX",
    "SPD_EIGENVALUE_MIN",
    "LYAPUNOV_CONDITION_MAX",
    "MAX_RUN_BYTES",
    "TRAJECTORY_CHECK_TIMES",
    "gain_condition",
    "run_bytes",
    "lyapunov_gate_residual",
    "check_simulation",
    "load_scenario",
    "parse_scenario",
    "scenario_to_toml",
    "default_scenario_path",
]

PARAM_NAMES = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g")
"""Order of the physical parameters in every parameter vector ``p``."""

Matrix = tuple[tuple[float, ...], ...]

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

GAIN_CONDITION_MAX = 1e3
"""A condition number κ(k_p, k_v) = ‖A‖₂‖P_I‖₂ of the Lyapunov equation (P_I solves
AᵀP + PA = −I) up to which a backward-stable solver is sure to leave a relative residual of
about c·eps·κ <= 4.4e-13 for any Q (c < 2 measured over k_p, k_v ∈ [1e-8, 1e8]), inside the
tolerance 1e-12 of :func:`flnn_sym.design.lyapunov_design.solve_lyapunov`. A sufficient condition,
not a rule of the scenario, which judges the gains by the residual P attains
(:func:`lyapunov_gate_residual`: k_p = 400, k_v = 40 has κ = 2035 and residual 4.3e-14);
:mod:`flnn_sym.tune.search` bounds its gain search by it."""

SPD_EIGENVALUE_MIN = 1.0 / MAX_MAGNITUDE
"""Smallest eigenvalue of F, Q and Γ: their inverses enter the bounds (λ_max(F⁻¹),
λ_max(Γ⁻¹)) and must stay within :data:`MAX_MAGNITUDE` as every other number does; and the
norms of the Lyapunov solve square Q's entries, which underflow to 0 below about 1e-154
(Q = 1e-300·I gave the residual 0/0)."""

LYAPUNOV_CONDITION_MAX = 1e10
"""Largest κ(k_p, k_v)·λ_max(Q)/λ_min(Q) (:func:`gain_condition` times the condition number
of Q). The float solve of AᵀP + PA = −Q leaves a residual ‖AᵀP + PA + Q‖₂ of about
1.5·eps·κ·λ_max(Q) (measured: at most 1.52·eps·κ·λ_max(Q) over 61 gain pairs with κ <= 1e3
and Q of condition 1e4 to 1e12, diagonal per joint, per coordinate and rotated). At the
limit that is below 3.4e-6·λ_min(Q), so −(AᵀP + PA) keeps Q's smallest eigenvalue, on which
every bound rests, to five digits; at 1e12 the residual reached 0.17·λ_min(Q), and
Q = diag(1e12, 1e-12, 1e12, 1e-12) gave a P that is not positive definite."""

MAX_RUN_BYTES = 2**30
"""Most memory [bytes] the stored samples of one run may take: t, the state and the outputs
of the largest closed loop (Theorem 2's) at every output sample, 8 bytes each
(:func:`run_bytes`). A run holds them all at once; t_final = 10 s at dt = 1e-6 s (1e7
samples, 3.8 GiB) was accepted by the sample limit and then ran out of memory."""

TRAJECTORY_CHECK_TIMES = 4097
"""Evenly spaced times of [0, t_final] at which q_d, q̇_d, q̈_d and τ_d are checked to be
finite, real and within :data:`MAX_MAGNITUDE` (t = 0 and t_final among them)."""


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


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True, kw_only=True)
class RobotParams:
    """Physical parameters of the planar two-link arm (q1 measured from the horizontal).

    Parameters
    ----------
    m1, m2 : float
        Link masses. [kg]
    l1, l2 : float
        Link lengths. [m]
    lc1, lc2 : float
        Distance from each joint to its link's centre of mass. [m]
    I1, I2 : float
        Centroidal moments of inertia about the joint axis direction. [kg m^2]
    g : float
        Gravitational acceleration. [m/s^2]

    Notes
    -----
    α₁…α₆ of Section 4 follow from these by :meth:`alpha`; they are never typed in.
    """

    m1: float  # [kg]
    m2: float  # [kg]
    l1: float  # [m]
    l2: float  # [m]
    lc1: float  # [m]
    lc2: float  # [m]
    I1: float  # [kg m^2]
    I2: float  # [kg m^2]
    g: float  # [m/s^2]

    @classmethod
    def reference(cls) -> RobotParams:
        """Return the true arm of the default scenario.

        Returns
        -------
        RobotParams
            Point masses at the link tips, m = (0.8, 2.3) kg, l = 1 m, g = 9.8 m/s².

        Notes
        -----
        The arm of Lewis, Liu and Yesildirek (1995), the paper's reference [4] (docs/paper.md).
        """
        return cls(m1=0.8, m2=2.3, l1=1.0, l2=1.0, lc1=1.0, lc2=1.0, I1=0.0, I2=0.0, g=9.8)

    def vector(self) -> np.ndarray:
        """Return the parameters as a vector in :data:`PARAM_NAMES` order.

        Returns
        -------
        p : (9,) ndarray
            ``[m1, m2, l1, l2, lc1, lc2, I1, I2, g]``.

        Notes
        -----
        This is the ``p`` input of every numeric model function.
        """
        return np.array([getattr(self, name) for name in PARAM_NAMES], dtype=float)

    @classmethod
    def from_vector(cls, p: np.ndarray) -> RobotParams:
        """Build parameters from a vector in :data:`PARAM_NAMES` order.

        Parameters
        ----------
        p : (9,) array_like
            ``[m1, m2, l1, l2, lc1, lc2, I1, I2, g]``.

        Returns
        -------
        RobotParams
            The parameters.

        Notes
        -----
        Inverse of :meth:`vector`.
        """
        values = np.asarray(p, dtype=float).ravel()
        return cls(**{name: float(v) for name, v in zip(PARAM_NAMES, values, strict=True)})

    def alpha(self) -> np.ndarray:
        """Return α₁…α₆ of Section 4.

        Returns
        -------
        alpha : (6,) ndarray
            α₁ = m₁l_c1² + I₁ + m₂(l₁² + l_c2²) + I₂, α₂ = α₃ = m₂l_c2² + I₂,
            α₄ = m₂l₁l_c2, α₅ = m₁l_c1 + m₂l₁, α₆ = m₂l_c2.

        Notes
        -----
        The map of docs/paper.md; :mod:`flnn_sym.model.paper` proves it symbolically.
        """
        a2 = self.m2 * self.lc2**2 + self.I2
        return np.array([
            self.m1 * self.lc1**2 + self.I1 + self.m2 * (self.l1**2 + self.lc2**2) + self.I2,
            a2, a2,
            self.m2 * self.l1 * self.lc2,
            self.m1 * self.lc1 + self.m2 * self.l1,
            self.m2 * self.lc2,
        ])


@dataclass(frozen=True, kw_only=True)
class Interval:
    """A closed interval [lo, hi].

    Parameters
    ----------
    lo, hi : float
        End points, lo <= hi.

    Notes
    -----
    A point (lo = hi) means the parameter is known exactly; :mod:`flnn_sym.certify.inertia`
    then substitutes it instead of splitting it.
    """

    lo: float
    hi: float

    def contains(self, value: float) -> bool:
        """Return True when ``lo <= value <= hi``.

        Parameters
        ----------
        value : float
            The value.

        Returns
        -------
        bool
            Membership.

        Notes
        -----
        Closed at both ends.
        """
        return self.lo <= value <= self.hi


@dataclass(frozen=True, kw_only=True)
class UncertaintyBox:
    """The set of arms the designer allows: one interval per physical parameter.

    Parameters
    ----------
    m1, m2, l1, l2, lc1, lc2, I1, I2, g : Interval
        Same units as :class:`RobotParams`.

    Notes
    -----
    c₀ and m of (11) are bounds over this box and all q₂ ∈ [−π, π].
    """

    m1: Interval  # [kg]
    m2: Interval  # [kg]
    l1: Interval  # [m]
    l2: Interval  # [m]
    lc1: Interval  # [m]
    lc2: Interval  # [m]
    I1: Interval  # [kg m^2]
    I2: Interval  # [kg m^2]
    g: Interval  # [m/s^2]

    def lower(self) -> np.ndarray:
        """Return the lower ends in :data:`PARAM_NAMES` order.

        Returns
        -------
        (9,) ndarray
            Lower ends.

        Notes
        -----
        With :meth:`upper` this is the box as two vectors.
        """
        return np.array([getattr(self, n).lo for n in PARAM_NAMES])

    def upper(self) -> np.ndarray:
        """Return the upper ends in :data:`PARAM_NAMES` order.

        Returns
        -------
        (9,) ndarray
            Upper ends.

        Notes
        -----
        With :meth:`lower` this is the box as two vectors.
        """
        return np.array([getattr(self, n).hi for n in PARAM_NAMES])

    def contains(self, params: RobotParams) -> bool:
        """Return True when every parameter of ``params`` lies in its interval.

        Parameters
        ----------
        params : RobotParams
            An arm.

        Returns
        -------
        bool
            Membership.

        Notes
        -----
        Used to check that the true arm is one the bounds cover.
        """
        return all(getattr(self, n).contains(getattr(params, n)) for n in PARAM_NAMES)


@dataclass(frozen=True, kw_only=True)
class Gains:
    """Computed-torque gains of (2)–(5): ë + k_v ė + k_p e = 0.

    Parameters
    ----------
    kp : float
        Position gain. [1/s^2]
    kv : float
        Velocity gain. [1/s]

    Notes
    -----
    Both must be positive, so that ë + k_v ė + k_p e = 0 is exponentially stable.
    """

    kp: float  # [1/s^2]
    kv: float  # [1/s]


@dataclass(frozen=True, kw_only=True)
class Trajectory:
    """Desired joint trajectory and external disturbance, as expressions of t.

    Parameters
    ----------
    q_d : tuple of str
        q_d(t), one expression per joint. [rad]
    tau_d : tuple of str
        τ_d(t), one expression per joint. [N m]

    Notes
    -----
    Parsed by :func:`flnn_sym.expressions.parse_time_expression`; q̇_d and q̈_d are derived
    by differentiation, never given.
    """

    q_d: tuple[str, str]
    tau_d: tuple[str, str]


@dataclass(frozen=True, kw_only=True)
class InitialError:
    """Initial tracking error x(0) = [e(0); ė(0)].

    Parameters
    ----------
    e : tuple of float
        e(0) = q(0) − q_d(0). [rad]
    de : tuple of float
        ė(0). [rad/s]

    Notes
    -----
    q(0) = q_d(0) + e(0) and q̇(0) = q̇_d(0) + ė(0).
    """

    e: tuple[float, float]  # [rad]
    de: tuple[float, float]  # [rad/s]


@dataclass(frozen=True, kw_only=True)
class FLNNConfig:
    """The functional-link network of (6).

    Parameters
    ----------
    neurons : int
        N, the number of hidden neurons.
    activation : str
        ``sigmoid``: φᵢ = 1/(1 + exp(−(V p)ᵢ)); ``rbf``: φᵢ = exp(−‖p − cᵢ‖²/(2 wᵢ²)).
    input_weights : tuple of tuple of float
        V (N × 9) for ``sigmoid``; empty means the identity, the paper's choice (needs N = 9).
    centers : tuple of tuple of float
        cᵢ (N × 9) for ``rbf``.
    widths : tuple of float
        wᵢ > 0 (N) for ``rbf``.

    Notes
    -----
    The input p = [1, eᵀ, ėᵀ, ζᵀ, |q₁|, |q₂|]ᵀ ∈ R⁹ is the paper's.
    """

    neurons: int
    activation: str
    input_weights: Matrix = ()
    centers: Matrix = ()
    widths: tuple[float, ...] = ()


@dataclass(frozen=True, kw_only=True)
class Theorem1Config:
    """Design constants of Theorem 1: (10)–(12).

    Parameters
    ----------
    F : tuple of tuple of float
        Adaptation gain of (12), N × N, symmetric positive definite.
    kappa : float
        σ-modification gain κ > 0 of (12).
    nu : float
        ν > 0 of (10).
    Q : tuple of tuple of float
        4 × 4 symmetric positive definite, AᵀP + PA = −Q.

    Notes
    -----
    Matrices are stored as tuples of tuples so that the dataclass stays frozen and
    hashable; :meth:`Scenario.matrix` returns them as arrays.
    """

    F: Matrix
    kappa: float
    nu: float
    Q: Matrix


@dataclass(frozen=True, kw_only=True)
class Theorem2Config:
    """Design constants of Theorem 2: (25)–(27).

    Parameters
    ----------
    kappa1 : float
        κ₁ > 0 of (26).
    kappa2 : float
        κ₂ > 0 of (27).
    Gamma : tuple of tuple of float
        Γ, 5 × 5 symmetric positive definite, of (27).
    Delta0 : tuple of float
        Δ̂(0) ∈ R⁵, each entry >= 0.

    Notes
    -----
    F, ν and Q are shared with Theorem 1.
    """

    kappa1: float
    kappa2: float
    Gamma: Matrix
    Delta0: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class SimulationConfig:
    """Integration settings.

    Parameters
    ----------
    t_final : float
        Horizon. [s]
    dt : float
        Output sample period. [s]
    rtol, atol : float
        Integrator tolerances.
    x_max : float
        A run whose ‖x‖ exceeds this is stopped as divergent.

    Notes
    -----
    ``dt`` must divide ``t_final`` into a whole number of samples.
    """

    t_final: float  # [s]
    dt: float  # [s]
    rtol: float
    atol: float
    x_max: float


@dataclass(frozen=True, kw_only=True)
class VerifyConfig:
    """The set S of the verification certificate and the Monte Carlo ranges.

    Parameters
    ----------
    x_box : tuple of float
        Half-widths of the box |x_i| <= x_box_i on x = [e; ė] that S covers.
        [rad, rad, rad/s, rad/s]
    disturbance : tuple of Interval
        Range of the amplitude d_i of τ_d (τ_d = d ∘ τ_d(t)), one interval per joint; S
        covers it and the Monte Carlo draws from it. [-]
    initial_e : tuple of Interval
        Monte Carlo range of each component of e(0). [rad]
    initial_de : tuple of Interval
        Monte Carlo range of each component of ė(0). [rad/s]
    samples : int
        Scrambled Sobol points of S (a power of two).
    seed : int
        Seed of the Sobol scrambling.

    Notes
    -----
    S = [0, t_final] × {|x_i| <= x_box_i} × uncertainty box × disturbance range; ``flnn-sym
    verify`` establishes ε_N >= ‖f − Wᵀφ‖ (Theorem 1) and ‖f‖ <= η (23) (Theorem 2) on it.
    """

    x_box: tuple[float, float, float, float]  # [rad, rad, rad/s, rad/s]
    disturbance: tuple[Interval, Interval]  # [-]
    initial_e: tuple[Interval, Interval]  # [rad]
    initial_de: tuple[Interval, Interval]  # [rad/s]
    samples: int
    seed: int


@dataclass(frozen=True, kw_only=True)
class ActuatorConfig:
    """The arm's actuator limits (what ``flnn-sym tune`` designs for).

    Parameters
    ----------
    tau_max : tuple of float
        Largest |τ_i| each joint's drive can give, per joint; ``inf`` means no limit (the
        default when a scenario has no ``[actuators]`` section). [N m]

    Notes
    -----
    A design constraint only: ``simulate`` and ``verify`` never clamp the torque (the
    theorems assume none), and ``codegen`` clamps only with its own ``--tau-max``.
    """

    tau_max: tuple[float, float] = (math.inf, math.inf)  # [N m]


@dataclass(frozen=True, kw_only=True)
class DeploymentConfig:
    """How the controller will run on the robot.

    Parameters
    ----------
    rate_hz : float
        Sample rate of the real-time loop (default 1000). [Hz]

    Notes
    -----
    ``flnn-sym tune`` requires the generated C library's sampled loop at this rate to stay
    close to the continuous loop and within ``actuators.tau_max``.
    """

    rate_hz: float = 1000.0  # [Hz]


# --------------------------------------------------------------------------- [sil]
SIL_INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
"""MuJoCo's integrators, by their MJCF names, that ``[sil] integrator`` may name."""

SIL_TIMESTEP_RANGE = (1e-6, 1e-2)
"""Range of ``[sil] timestep``, the largest physics step of ``flnn-sym sil`` [s]: from a
thousand times finer than a 1 kHz loop to 10 ms (the step used divides the sample period)."""


@dataclass(frozen=True, kw_only=True)
class SilConfig:
    """The physics simulation of ``flnn-sym sil`` and the unmodelled effects it adds.

    Parameters
    ----------
    damping : tuple of float
        Viscous joint damping b_i >= 0 (a torque −b_i q̇_i), per joint. [N m s/rad]
    friction : tuple of float
        Coulomb (dry) joint friction f_i >= 0 (MuJoCo's ``frictionloss``), per joint. [N m]
    armature : tuple of float
        Rotor inertia a_i >= 0 reflected to the joint (added to M_ii), per joint. [kg m^2]
    noise_q : tuple of float
        Standard deviation of white Gaussian noise on each measured angle. [rad]
    noise_dq : tuple of float
        Standard deviation of white Gaussian noise on each measured velocity. [rad/s]
    seed : int
        Seed of the noise (``numpy.random.default_rng(seed)``).
    delay : int
        Measurement delay in samples: the controller at t_i sees (q, q̇) of t_{i−k} (of t_0
        for i < k). [samples]
    tau_max : tuple of float
        Saturation of each drive, |τ_i| <= tau_max_i at the arm; ``inf``: none. [N m]
    integrator : str
        MuJoCo's integrator (:data:`SIL_INTEGRATORS`), default ``RK4``.
    timestep : float
        Largest physics step (default 2.5e-4 s); MuJoCo steps at 1/(rate·n), n the least
        whole number of steps per sample period that keeps the step within it. [s]

    Notes
    -----
    Every effect is off by default (zeros, no delay, no saturation): then the simulated arm
    is the scenario's true arm, which ``flnn-sym sil`` checks against the derived model.
    """

    damping: tuple[float, float] = (0.0, 0.0)  # [N m s/rad]
    friction: tuple[float, float] = (0.0, 0.0)  # [N m]
    armature: tuple[float, float] = (0.0, 0.0)  # [kg m^2]
    noise_q: tuple[float, float] = (0.0, 0.0)  # [rad]
    noise_dq: tuple[float, float] = (0.0, 0.0)  # [rad/s]
    seed: int = 0
    delay: int = 0  # [samples]
    tau_max: tuple[float, float] = (math.inf, math.inf)  # [N m]
    integrator: str = "RK4"
    timestep: float = 2.5e-4  # [s]


def _sil_pair(raw: dict, key: str, field: str, *, infinite: bool = False) -> tuple[float, float]:
    """Two numbers >= 0, one per joint (``inf`` allowed where ``infinite``)."""
    value = raw[key]
    name = f"{field}.{key}"
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(name, f"must be a list of 2 numbers, one per joint (got "
                                  f"{_short(value)})")
    out = []
    for i, v in enumerate(value):
        if infinite and isinstance(v, float) and v == math.inf:
            out.append(math.inf)
            continue
        number = _number(v, f"{name}[{i}]")
        if infinite and number <= 0:
            raise ScenarioError(f"{name}[{i}]", f"must be positive, in N m, or inf for no "
                                                f"limit (got {number})")
        if number < 0:
            raise ScenarioError(f"{name}[{i}]", f"must be >= 0 (got {number})")
        out.append(number)
    return out[0], out[1]


def _sil_count(raw: dict, key: str, field: str, limit: int) -> int:
    value = raw[key]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= limit:
        shown = value if not isinstance(value, int) or abs(value) < 10**30 else "a huge integer"
        raise ScenarioError(f"{field}.{key}", f"must be an integer in [0, {limit}] (got "
                                              f"{shown!r})")
    return value


def _sil(raw: object, field: str, t_final: float, rate_hz: float) -> SilConfig:
    """The optional ``[sil]`` section; the delay must be shorter than the run."""
    keys = tuple(f.name for f in fields(SilConfig))
    raw = _table(raw, field, keys, ())
    values: dict = {}
    for key in ("damping", "friction", "armature", "noise_q", "noise_dq"):
        if key in raw:
            values[key] = _sil_pair(raw, key, field)
    if "tau_max" in raw:
        values["tau_max"] = _sil_pair(raw, "tau_max", field, infinite=True)
    if "seed" in raw:
        values["seed"] = _sil_count(raw, "seed", field, 2**64 - 1)
    steps = int(math.floor(t_final * rate_hz + 0.5))
    if "delay" in raw:
        values["delay"] = _sil_count(raw, "delay", field, MAX_SAMPLES)
        if values["delay"] >= steps:
            raise ScenarioError(f"{field}.delay", f"must be shorter than the run, fewer than "
                                                  f"its {steps} samples (t_final = "
                                                  f"{t_final:g} s at {rate_hz:g} Hz; got "
                                                  f"{values['delay']})")
    if "integrator" in raw:
        if raw["integrator"] not in SIL_INTEGRATORS:
            raise ScenarioError(f"{field}.integrator", f"must be one of "
                                                       f"{', '.join(SIL_INTEGRATORS)} (got "
                                                       f"{_short(raw['integrator'])})")
        values["integrator"] = raw["integrator"]
    if "timestep" in raw:
        step = _positive(raw["timestep"], f"{field}.timestep")
        lo, hi = SIL_TIMESTEP_RANGE
        if not lo <= step <= hi:
            raise ScenarioError(f"{field}.timestep", f"must lie in [{lo:g}, {hi:g}] s (got "
                                                     f"{step:g})")
        values["timestep"] = step
    return SilConfig(**values)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything one run of flnn_sym needs.

    Parameters
    ----------
    name : str
        Short name; the report goes to ``reports/<name>/``.
    description : str
        One line.
    robot_true, robot_nominal : RobotParams
        The plant and the nominal model of (4).
    uncertainty : UncertaintyBox
        The box the designer knows.
    gains : Gains
        k_p, k_v.
    trajectory : Trajectory
        q_d(t), τ_d(t).
    initial : InitialError
        x(0).
    flnn : FLNNConfig
        The network.
    theorem1 : Theorem1Config
        Constants of Theorem 1.
    theorem2 : Theorem2Config
        Constants of Theorem 2.
    simulation : SimulationConfig
        Integration settings.
    verify : VerifyConfig
        The certificate's set S and the Monte Carlo ranges.
    actuators : ActuatorConfig
        Torque limits (optional section; default: none).
    deployment : DeploymentConfig
        The controller's sample rate (optional section; default 1000 Hz).
    sil : SilConfig
        The physics simulation of ``flnn-sym sil`` (optional section; default: every
        unmodelled effect off).

    Notes
    -----
    Built only by :func:`parse_scenario` (and so :func:`load_scenario`), which
    validates every field; :func:`scenario_to_toml` writes it back.
    """

    name: str
    description: str
    robot_true: RobotParams
    robot_nominal: RobotParams
    uncertainty: UncertaintyBox
    gains: Gains
    trajectory: Trajectory
    initial: InitialError
    flnn: FLNNConfig
    theorem1: Theorem1Config
    theorem2: Theorem2Config
    simulation: SimulationConfig
    verify: VerifyConfig
    actuators: ActuatorConfig = ActuatorConfig()
    deployment: DeploymentConfig = DeploymentConfig()
    sil: SilConfig = SilConfig()

    def matrix(self, path: str) -> np.ndarray:
        """Return a matrix field as an ndarray.

        Parameters
        ----------
        path : str
            ``theorem1.F``, ``theorem1.Q`` or ``theorem2.Gamma``.

        Returns
        -------
        ndarray
            The matrix.

        Notes
        -----
        Fields are stored as tuples so that the dataclass stays hashable and frozen.
        """
        section, key = path.split(".")
        return np.array(getattr(getattr(self, section), key), dtype=float)


# --------------------------------------------------------------------------- validation
def _number(value: object, field: str, limit: float = MAX_MAGNITUDE) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(field, f"must be a number (got {_short(value)})")
    try:
        value = float(value)
    except OverflowError:
        raise ScenarioError(field, f"must lie within +-{limit:g} (got an integer of "
                                   f"{_digits(value)} digits)") from None
    if not math.isfinite(value):
        raise ScenarioError(field, f"must be finite (got {value})")
    if abs(value) > limit:
        raise ScenarioError(field, f"must lie within +-{limit:g} (got {value:g}); larger "
                                   f"numbers overflow the products of the bounds")
    return value


def _digits(n: int) -> int:
    """Decimal digits of an integer, without converting it to text (Python refuses integers
    of more than 4300 digits)."""
    n = abs(n)
    if n < 10**18:
        return len(str(n))
    digits = int(n.bit_length() * math.log10(2))    # 10**digits <= n < 10**(digits + 1)
    return digits + 1 if n >= 10**digits else digits


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 40, 40


def _short(value: object) -> str:
    """repr of a value, cut to one short line for a message (at most 3 levels of nesting,
    so that a deeply nested value cannot exhaust the stack; huge integers by their size)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**40:
        return f"an integer of {_digits(value)} digits"
    text = _REPR.repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _positive(value: object, field: str, limit: float = MAX_MAGNITUDE) -> float:
    v = _number(value, field, limit)
    if v <= 0:
        raise ScenarioError(field, f"must be positive (got {v})")
    return v


def _nonnegative(value: object, field: str) -> float:
    v = _number(value, field)
    if v < 0:
        raise ScenarioError(field, f"must be >= 0 (got {v})")
    return v


def _in_robot_range(v: float, field: str, positive: bool) -> float:
    lo, hi = ROBOT_RANGE
    if v > hi or (positive and v < lo):
        span = f"[{lo:g}, {hi:g}]" if positive else f"0 or (0, {hi:g}]"
        raise ScenarioError(field, f"must lie in {span} SI units (got {v:g}): no physical "
                                   f"arm lies outside, and there M(q), its inverse and the "
                                   f"bounds of (11) approach the limits of double precision")
    return v


def _vector(value: object, field: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != length:
        raise ScenarioError(field, f"must be a list of {length} numbers (got {_short(value)})")
    return tuple(_number(v, f"{field}[{i}]") for i, v in enumerate(value))


def gain_condition(kp: float, kv: float) -> float:
    """Condition number κ = ‖A‖₂‖P_I‖₂ of the Lyapunov equation of the gains.

    Parameters
    ----------
    kp, kv : float
        Positive gains of (4).

    Returns
    -------
    float
        κ; inf when a product overflows.

    Notes
    -----
    A = [[0, I], [−k_p I, −k_v I]] is A₂ ⊗ I with A₂ = [[0, 1], [−k_p, −k_v]], so the
    solution of AᵀP + PA = −I is P₂ ⊗ I with the closed form p₁₂ = 1/(2k_p),
    p₂₂ = (k_p + 1)/(2k_p k_v), p₁₁ = (k_v² + k_p² + k_p)/(2k_p k_v) (this is
    :func:`flnn_sym.design.error_system.lyapunov_closed_form` at q = 1); the 2-norms of A and P are
    those of A₂ and P₂. :mod:`flnn_sym.tune.search` bounds its gain search by
    :data:`GAIN_CONDITION_MAX`.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        p12 = 1.0 / (2.0 * kp)
        p22 = (kp + 1.0) / (2.0 * kp * kv)
        p11 = (kv * kv + kp * kp + kp) / (2.0 * kp * kv)
        P2 = np.array([[p11, p12], [p12, p22]])
        A2 = np.array([[0.0, 1.0], [-kp, -kv]])
        if not (np.all(np.isfinite(P2)) and np.all(np.isfinite(A2))):
            return math.inf
        value = float(np.linalg.norm(A2, 2) * np.linalg.norm(P2, 2))
    return value if math.isfinite(value) else math.inf


def run_bytes(neurons: int, samples: int) -> int:
    """Memory the stored samples of one run of the largest closed loop take.

    Parameters
    ----------
    neurons : int
        N, the FLNN's neurons.
    samples : int
        Output samples of the run (t_final / dt + 1).

    Returns
    -------
    int
        8 bytes times ``samples`` times (1 + state + outputs): t; Theorem 2's state
        (q, q̇, vec Ŵ, Δ̂: 4 + 2N + 5 numbers); its outputs (e, ė, τ, u_c, f̂, f, τ_d: 2
        each, and φ: N).

    Notes
    -----
    :data:`MAX_RUN_BYTES` bounds it; the sizes are those of
    :func:`flnn_sym.design.controller.state_size` and of the closed loop's ``outputs``.
    """
    state = 4 + 2 * neurons + 5
    outputs = 7 * 2 + neurons
    return 8 * samples * (1 + state + outputs)


def _run_memory(sim: SimulationConfig, neurons: int) -> None:
    samples = int(round(sim.t_final / sim.dt)) + 1
    need = run_bytes(neurons, samples)
    if need > MAX_RUN_BYTES:
        raise ScenarioError("simulation.dt", f"must keep the stored samples of a run within "
                                             f"{MAX_RUN_BYTES / 2**30:g} GiB (got {samples} "
                                             f"samples of {need // samples} bytes with "
                                             f"N = {neurons}: {need / 2**30:.3g} GiB); "
                                             f"use a larger dt or a shorter t_final")


_TRAJECTORY_NAMES = (("q_d", "q_d"), ("dq_d", "q_d"), ("ddq_d", "q_d"), ("tau_d", "tau_d"))


def _trajectory_values(trajectory: Trajectory, t_final: float) -> None:
    """q_d, q̇_d, q̈_d and τ_d finite, real and within MAX_MAGNITUDE on a grid of [0, T]."""
    from .trajectory import trajectory_function  # CasADi and SymPy: imported when used

    fn = trajectory_function(trajectory)
    times = np.linspace(0.0, t_final, TRAJECTORY_CHECK_TIMES)
    outputs = fn.map(times.size)(times.reshape(1, -1))
    for (name, key), values in zip(_TRAJECTORY_NAMES, outputs, strict=True):
        values = np.array(values, dtype=float)
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(values) <= MAX_MAGNITUDE)
        if bad.any():
            joint, k = (int(i) for i in np.argwhere(bad)[0])
            raise ScenarioError(f"trajectory.{key}[{joint}]",
                                f"must keep {name} finite, real and within "
                                f"+-{MAX_MAGNITUDE:g} on [0, t_final] (checked at "
                                f"{TRAJECTORY_CHECK_TIMES} evenly spaced times): {name} = "
                                f"{values[joint, k]:g} at t = {times[k]:g}")


def lyapunov_gate_residual(gains: Gains, Q: Matrix) -> float:
    """The relative residual of P solved from AᵀP + PA = −Q for the gains, exactly evaluated.

    Parameters
    ----------
    gains : Gains
        k_p, k_v > 0 (A of (9) is then Hurwitz).
    Q : tuple of tuple of float
        4 × 4 symmetric positive definite (``theorem1.Q``).

    Returns
    -------
    float
        ‖AᵀP + PA + Q‖_F / ‖Q‖_F of the computed P, in rational arithmetic and rounded up
        (:func:`flnn_sym.design.lyapunov_design.lyapunov_residual`); inf when P is not finite.

    Notes
    -----
    P comes from SciPy's Bartels–Stewart solver (``solve_continuous_lyapunov``), which is
    what python-control's ``lyap`` runs where Slycot is not installed, so this is the
    residual of the P the design uses (:func:`flnn_sym.design.lyapunov_design.solve_lyapunov`;
    where Slycot is installed, the design checks its own P the same way). The solver
    matters: for k_p = 1e-12, k_v = 16 (Q = 10 I) Bartels–Stewart leaves 2.5e-2 where LU on
    the Kronecker form leaves 1e-13, so no other solver may stand in for the design's. SciPy,
    not python-control: reading a scenario must not pay seconds for importing the latter.
    """
    import scipy.linalg

    from .design.lyapunov_design import lyapunov_residual, state_matrices

    A, _ = state_matrices(gains)
    Q_array = np.array(Q, dtype=float)
    try:
        with np.errstate(all="ignore"):
            P = np.asarray(scipy.linalg.solve_continuous_lyapunov(A.T, -Q_array), dtype=float)
    except (ValueError, np.linalg.LinAlgError):
        return math.inf
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        return math.inf
    return lyapunov_residual(A, P, Q_array)


def check_simulation(sim: SimulationConfig, *, names: dict[str, str] | None = None,
                     grid: bool = True) -> None:
    """The rules of a scenario's ``[simulation]`` horizon, grid and tolerances.

    Parameters
    ----------
    sim : SimulationConfig
        The settings (``x_max`` is not checked here: its rule needs x(0)).
    names : dict of str to str or None
        How to name each field in the error (default ``simulation.<key>``); e.g. the
        argument name where :func:`flnn_sym.simulation.simulate.simulate` was given the value.
    grid : bool
        Check the horizon and the grid too (False: the tolerances only).

    Returns
    -------
    None
        The settings obey every rule.

    Raises
    ------
    ScenarioError
        Naming the field and the rule: t_final positive, finite and at most
        :data:`MAX_T_FINAL`; dt at least :data:`MIN_DT` and at most t_final, dividing it into
        a whole number (at most :data:`MAX_SAMPLES`) of samples, so that a run ends exactly
        at t_final; rtol in :data:`RTOL_RANGE`; atol in [:data:`MIN_ATOL`,
        :data:`MAX_ATOL`].

    Notes
    -----
    One rule set for the scenario file and for the overrides of ``simulate``, so a run
    never rounds t_final to its grid and never integrates at tolerances that cannot give a
    meaningful result.
    """
    def name(key: str) -> str:
        return (names or {}).get(key, f"simulation.{key}")

    t_final, dt, rtol, atol = (float(getattr(sim, key)) for key in ("t_final", "dt", "rtol",
                                                                     "atol"))
    if grid:
        _check_grid(t_final, dt, name)
    lo, hi = RTOL_RANGE
    if not lo <= rtol <= hi:
        raise ScenarioError(name("rtol"), f"must lie in [{lo:g}, {hi:g}] (got {rtol:g}): looser "
                                          f"is no measurement, tighter than double precision "
                                          f"resolves")
    if not MIN_ATOL <= atol <= MAX_ATOL:
        raise ScenarioError(name("atol"), f"must lie in [{MIN_ATOL:g}, {MAX_ATOL:g}] (got "
                                          f"{atol:g}): the states are of order 0.1 to 1, and "
                                          f"CVODES cannot control the error of states that "
                                          f"start at 0 below {MIN_ATOL:g}")


def _check_grid(t_final: float, dt: float, name) -> None:
    """The horizon and grid rules of :func:`check_simulation` (``name`` names a field)."""
    if not t_final > 0:
        raise ScenarioError(name("t_final"), f"must be positive (got {t_final:g})")
    if not t_final <= MAX_T_FINAL:
        raise ScenarioError(name("t_final"), f"must be at most {MAX_T_FINAL:g} s (got "
                                             f"{t_final:g}); t must keep a resolution of "
                                             f"eps*t <= 2.2e-10 s")
    if not dt >= MIN_DT or not math.isfinite(dt):
        raise ScenarioError(name("dt"), f"must be at least {MIN_DT:g} s (got {dt:g}), a "
                                        f"thousand times finer than a 1 kHz loop")
    overridden = name("t_final") != "simulation.t_final"      # given apart from the scenario
    if dt > t_final and overridden:
        raise ScenarioError(name("t_final"), f"must be at least dt = {dt:g} s (got "
                                             f"{t_final:g}); a run ends exactly at t_final")
    if dt > t_final:
        raise ScenarioError(name("dt"), f"must not exceed t_final = {t_final:g} s (got "
                                        f"{dt:g}); a run ends exactly at t_final")
    steps = t_final / dt
    if not steps <= MAX_SAMPLES or abs(steps - round(steps)) > 1e-9 * steps:
        got = f"(got t_final = {t_final:g} s, dt = {dt:g} s: {steps:.6g} samples)"
        if overridden:
            raise ScenarioError(name("t_final"), f"must be a whole number (at most 1e7) of "
                                                 f"samples of dt {got}; a run ends exactly "
                                                 f"at t_final")
        raise ScenarioError(name("dt"), f"must divide t_final into a whole number (at most "
                                        f"1e7) of samples {got}; a run ends exactly at "
                                        f"t_final")


def _table(raw: dict, field: str, allowed: tuple[str, ...], required: tuple[str, ...]) -> dict:
    if not isinstance(raw, dict):
        raise ScenarioError(field, "must be a table")
    for key in raw:
        if key not in allowed:
            name = key if key and all(c.isalnum() or c in "-_" for c in key) else \
                _short(key)  # quoted, so that an empty or multi-line key stays visible
            raise ScenarioError(f"{field}.{name}" if field else name,
                                f"is not a known key (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in raw:
            raise ScenarioError(f"{field}.{key}" if field else key, "is required")
    return raw


def _spd_matrix(value: object, field: str, size: int) -> Matrix:
    """Scalar s (s·I), a diagonal of ``size`` numbers, or a full symmetric matrix; SPD."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        mat = _number(value, field) * np.eye(size)
    elif isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        if len(value) != size or any(len(r) != size for r in value):
            raise ScenarioError(field, f"must be {size}x{size} when given in full")
        mat = np.array([[_number(v, f"{field}[{i}][{j}]") for j, v in enumerate(r)]
                        for i, r in enumerate(value)])
        if not np.allclose(mat, mat.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(mat).max())):
            raise ScenarioError(field, "must be symmetric")
        mat = 0.5 * (mat + mat.T)
    elif isinstance(value, list):
        mat = np.diag(_vector(value, field, size))
    else:
        raise ScenarioError(field, f"must be a number, a diagonal of {size} numbers or a "
                                   f"{size}x{size} matrix")
    eigmin = float(np.linalg.eigvalsh(mat).min())
    if eigmin <= 0:
        raise ScenarioError(field, f"must be positive definite (smallest eigenvalue {eigmin:.6g})")
    if eigmin < SPD_EIGENVALUE_MIN:
        raise ScenarioError(field, f"must have every eigenvalue >= {SPD_EIGENVALUE_MIN:g} "
                                   f"(smallest {eigmin:.6g}): its inverse would exceed "
                                   f"{MAX_MAGNITUDE:g}, and the squares of its entries "
                                   f"underflow in the norms of the design")
    return tuple(tuple(float(v) for v in row) for row in mat)


def _lyapunov_condition(Q: Matrix, gains: Gains) -> None:
    """Reject a Q whose Lyapunov solve with these gains cannot resolve λ_min(Q)."""
    eig = np.linalg.eigvalsh(np.array(Q, dtype=float))
    kappa = gain_condition(gains.kp, gains.kv)
    product = kappa * float(eig[-1] / eig[0])
    if not product <= LYAPUNOV_CONDITION_MAX:
        raise ScenarioError("theorem1.Q", f"must keep the Lyapunov solve meaningful: "
                                          f"||A|| ||P_I|| * lambda_max(Q)/lambda_min(Q) <= "
                                          f"{LYAPUNOV_CONDITION_MAX:g} (got {kappa:.3g} * "
                                          f"{eig[-1] / eig[0]:.3g} = {product:.3g}); else "
                                          f"the rounding residual of AᵀP + PA = −Q swamps "
                                          f"lambda_min(Q) = {eig[0]:.3g}")


def _robot(raw: object, field: str) -> RobotParams:
    raw = _table(raw, field, PARAM_NAMES, PARAM_NAMES)
    values = {}
    for name in ("m1", "m2", "l1", "l2", "g"):
        values[name] = _in_robot_range(_positive(raw[name], f"{field}.{name}"),
                                       f"{field}.{name}", True)
    for name in ("I1", "I2"):
        values[name] = _in_robot_range(_nonnegative(raw[name], f"{field}.{name}"),
                                       f"{field}.{name}", False)
    for name, link in (("lc1", "l1"), ("lc2", "l2")):
        v = _in_robot_range(_nonnegative(raw[name], f"{field}.{name}"), f"{field}.{name}",
                            False)
        if v > values[link]:
            raise ScenarioError(f"{field}.{name}", f"must lie within its link, 0 <= {name} <= "
                                                  f"{link} = {values[link]} (got {v})")
        values[name] = v
    arm = RobotParams(**values)
    a2 = arm.m2 * arm.lc2**2 + arm.I2
    det_min = a2 * (arm.m1 * arm.lc1**2 + arm.I1) + arm.m2 * arm.l1**2 * arm.I2
    if not (a2 > 0 and det_min > 0):
        raise ScenarioError(field, "must have a positive definite inertia matrix for every q2: "
                                   "m2*lc2^2 + I2 > 0 and (m2*lc2^2 + I2)(m1*lc1^2 + I1) + "
                                   "m2*l1^2*I2 > 0 (det M at q2 = 0)")
    return arm


def _uncertainty(raw: object, field: str, nominal: RobotParams,
                 true: RobotParams) -> UncertaintyBox:
    raw = _table(raw, field, PARAM_NAMES, PARAM_NAMES)
    boxes = {}
    for name in PARAM_NAMES:
        f = f"{field}.{name}"
        lo, hi = _vector(raw[name], f, 2)
        if lo > hi:
            raise ScenarioError(f, f"must have lo <= hi (got [{lo}, {hi}])")
        if name in ("m1", "m2", "l1", "l2", "g") and lo <= 0:
            raise ScenarioError(f, f"must be positive (got lo = {lo})")
        if lo < 0:
            raise ScenarioError(f, f"must be >= 0 (got lo = {lo})")
        positive = name in ("m1", "m2", "l1", "l2", "g")
        _in_robot_range(lo, f, positive)
        _in_robot_range(hi, f, positive)
        interval = Interval(lo=lo, hi=hi)
        for label, arm in (("nominal", nominal), ("true", true)):
            if not interval.contains(getattr(arm, name)):
                raise ScenarioError(f, f"must contain the {label} value {getattr(arm, name)} "
                                       f"(got [{lo}, {hi}])")
        boxes[name] = interval
    for name, link in (("lc1", "l1"), ("lc2", "l2")):
        if boxes[name].hi > boxes[link].lo:
            raise ScenarioError(f"{field}.{name}", f"must lie within its link for every arm of "
                                                  f"the box ({name}.hi <= {link}.lo)")
    # det M(q) = a2(m1 lc1^2 + I1) + m2 l1^2 I2 + (m2 l1 lc2 sin q2)^2 with a2 = m2 lc2^2 + I2:
    # smallest at q2 = 0 and non-decreasing in every (non-negative) parameter, so the lower
    # corner of the box is its worst arm.
    low = {name: boxes[name].lo for name in PARAM_NAMES}
    a2 = low["m2"] * low["lc2"] ** 2 + low["I2"]
    det_min = (a2 * (low["m1"] * low["lc1"] ** 2 + low["I1"])
               + low["m2"] * low["l1"] ** 2 * low["I2"])
    if not (a2 > 0 and det_min > 0):
        raise ScenarioError(field, "must have a positive definite inertia matrix for every arm "
                                   "of the box: (m2*lc2^2 + I2)(m1*lc1^2 + I1) + m2*l1^2*I2 > 0 "
                                   "at the lower ends (det M at q2 = 0, its smallest value)")
    return UncertaintyBox(**boxes)


def _expressions(raw: object, field: str) -> tuple[str, str]:
    from .expressions import ExpressionError, parse_time_expression  # SymPy: imported when used

    if not isinstance(raw, list) or len(raw) != 2 or not all(isinstance(s, str) for s in raw):
        raise ScenarioError(field, "must be a list of two expression strings")
    for i, text in enumerate(raw):
        try:
            parse_time_expression(text)
        except ExpressionError as exc:
            raise ScenarioError(f"{field}[{i}]", f"is not a valid expression of t: {exc}") \
                from None
    return (raw[0], raw[1])


def _flnn(raw: object, field: str) -> FLNNConfig:
    raw = _table(raw, field, ("neurons", "activation", "input_weights", "centers", "widths"),
                 ("neurons", "activation"))
    n = raw["neurons"]
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 200:
        raise ScenarioError(f"{field}.neurons", f"must be an integer in [1, 200] "
                                                f"(got {_short(n)})")
    activation = raw["activation"]
    if activation not in ("sigmoid", "rbf"):
        raise ScenarioError(f"{field}.activation", f"must be 'sigmoid' or 'rbf' "
                                                   f"(got {_short(activation)})")

    def matrix(key: str, rows: int, cols: int) -> Matrix:
        value = raw[key]
        if not isinstance(value, list) or len(value) != rows:
            raise ScenarioError(f"{field}.{key}", f"must be a list of {rows} rows of {cols}")
        return tuple(_vector(r, f"{field}.{key}[{i}]", cols) for i, r in enumerate(value))

    if activation == "sigmoid":
        for key in ("centers", "widths"):
            if key in raw:
                raise ScenarioError(f"{field}.{key}", "is only for activation = 'rbf'")
        weights = matrix("input_weights", n, 9) if "input_weights" in raw else ()
        if not weights and n != 9:
            raise ScenarioError(f"{field}.input_weights", "is required when neurons != 9 "
                                                          "(the identity needs N = 9)")
        return FLNNConfig(neurons=n, activation=activation, input_weights=weights)
    if "input_weights" in raw:
        raise ScenarioError(f"{field}.input_weights", "is only for activation = 'sigmoid'")
    for key in ("centers", "widths"):
        if key not in raw:
            raise ScenarioError(f"{field}.{key}", "is required for activation = 'rbf'")
    centers = matrix("centers", n, 9)
    widths = _vector(raw["widths"], f"{field}.widths", n)
    for i, w in enumerate(widths):
        if w <= 0:
            raise ScenarioError(f"{field}.widths[{i}]", f"must be positive (got {w})")
    return FLNNConfig(neurons=n, activation=activation, centers=centers, widths=widths)


def _intervals(value: object, field: str) -> tuple[Interval, Interval]:
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(field, f"must be a list of two [lo, hi] intervals "
                                   f"(got {_short(value)})")
    out = []
    for i, item in enumerate(value):
        lo, hi = _vector(item, f"{field}[{i}]", 2)
        if lo > hi:
            raise ScenarioError(f"{field}[{i}]", f"must have lo <= hi (got [{lo}, {hi}])")
        out.append(Interval(lo=lo, hi=hi))
    return (out[0], out[1])


def _verify(raw: object, field: str, initial: InitialError) -> VerifyConfig:
    keys = ("x_box", "disturbance", "initial_e", "initial_de", "samples", "seed")
    raw = _table(raw, field, keys, keys)
    x_box = _vector(raw["x_box"], f"{field}.x_box", 4)
    for i, v in enumerate(x_box):
        if v <= 0:
            raise ScenarioError(f"{field}.x_box[{i}]", f"must be positive (got {v})")
    x0 = (*initial.e, *initial.de)
    for i, (v, half) in enumerate(zip(x0, x_box, strict=True)):
        if abs(v) > half:
            raise ScenarioError(f"{field}.x_box[{i}]", f"must contain the initial error "
                                                       f"x(0)[{i}] = {v} (got {half})")
    disturbance = _intervals(raw["disturbance"], f"{field}.disturbance")
    for i, iv in enumerate(disturbance):
        if not iv.contains(1.0):
            raise ScenarioError(f"{field}.disturbance[{i}]", f"must contain 1.0, the "
                                                             f"scenario's own τ_d (got "
                                                             f"[{iv.lo}, {iv.hi}])")
    draws = {}
    for key, offset in (("initial_e", 0), ("initial_de", 2)):
        draws[key] = _intervals(raw[key], f"{field}.{key}")
        for i, iv in enumerate(draws[key]):
            half = x_box[offset + i]
            if iv.lo < -half or iv.hi > half:
                raise ScenarioError(f"{field}.{key}[{i}]", f"must lie inside x_box "
                                                           f"[-{half}, {half}] (got "
                                                           f"[{iv.lo}, {iv.hi}])")
    samples = raw["samples"]
    if (isinstance(samples, bool) or not isinstance(samples, int) or samples < 64
            or samples > 2**21 or samples & (samples - 1)):
        raise ScenarioError(f"{field}.samples", f"must be a power of two in [64, 2097152] "
                                                f"(Sobol balance; got {_short(samples)})")
    seed = raw["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{field}.seed", f"must be an integer >= 0 (got {_short(seed)})")
    return VerifyConfig(x_box=x_box, disturbance=disturbance, initial_e=draws["initial_e"],
                        initial_de=draws["initial_de"], samples=samples, seed=seed)


def _actuators(raw: object, field: str) -> ActuatorConfig:
    raw = _table(raw, field, ("tau_max",), ())
    if "tau_max" not in raw:
        return ActuatorConfig()
    value = raw["tau_max"]
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"{field}.tau_max", f"must be a list of 2 numbers, one per joint "
                                                f"(got {_short(value)})")
    limits = []
    for i, v in enumerate(value):
        name = f"{field}.tau_max[{i}]"
        if isinstance(v, float) and v == math.inf:
            limits.append(math.inf)             # no limit on this joint
            continue
        limit = _number(v, name)
        if limit <= 0:
            raise ScenarioError(name, f"must be positive, in N m, or inf for no limit "
                                      f"(got {limit})")
        limits.append(limit)
    return ActuatorConfig(tau_max=(limits[0], limits[1]))


def _deployment(raw: object, field: str, t_final: float) -> DeploymentConfig:
    raw = _table(raw, field, ("rate_hz",), ())
    if "rate_hz" not in raw:
        return DeploymentConfig()
    rate = _number(raw["rate_hz"], f"{field}.rate_hz")
    lo, hi = RATE_RANGE
    if not lo <= rate <= hi:
        raise ScenarioError(f"{field}.rate_hz", f"must lie in [{lo:g}, {hi:g}] Hz (got "
                                                f"{rate:g})")
    if rate * t_final > MAX_SAMPLES:
        raise ScenarioError(f"{field}.rate_hz", f"must give at most {MAX_SAMPLES:g} steps over "
                                                f"t_final = {t_final:g} s (got {rate:g} Hz)")
    return DeploymentConfig(rate_hz=rate)


def parse_scenario(raw: dict) -> Scenario:
    """Validate a scenario given as a parsed TOML document.

    Parameters
    ----------
    raw : dict
        The document, as :func:`tomllib.loads` returns it.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        On the first field that breaks a rule.

    Notes
    -----
    Rules: no unknown keys; masses, lengths, g positive; each l_ci within its link; inertias
    >= 0; each uncertainty interval has lo <= hi and contains the nominal and the true value;
    every number finite; F, Q, Γ symmetric positive definite; k_p, k_v, κ, κ₁, κ₂, ν > 0;
    expressions of t from the whitelist only; the [verify] box contains x(0) and the Monte
    Carlo ranges, its disturbance range contains 1, its sample count is a power of two;
    the optional ``[actuators] tau_max`` is two positive limits (``inf``: none) and the
    optional ``[deployment] rate_hz`` lies in :data:`RATE_RANGE`; the optional ``[sil]``
    effects are >= 0, its delay shorter than the run, its timestep in
    :data:`SIL_TIMESTEP_RANGE`.
    Extreme finite values are rejected too, so that every accepted number is usable
    downstream: every number within ±:data:`MAX_MAGNITUDE`; the arms within
    :data:`ROBOT_RANGE`; the ``[simulation]`` rules of :func:`check_simulation` (t_final <=
    :data:`MAX_T_FINAL`, dt >= :data:`MIN_DT` dividing t_final into at most
    :data:`MAX_SAMPLES` samples, rtol in :data:`RTOL_RANGE`, atol in [:data:`MIN_ATOL`,
    :data:`MAX_ATOL`]); x_max above ‖x(0)‖; P of AᵀP + PA = −Q solved for the gains and
    ``theorem1.Q`` to a relative residual <= ``lyapunov_design.LYAP_RTOL``, evaluated exactly
    (:func:`lyapunov_gate_residual`); every eigenvalue of F, Q and Γ >=
    :data:`SPD_EIGENVALUE_MIN`; κ(k_p, k_v)·λ_max(Q)/λ_min(Q) <=
    :data:`LYAPUNOV_CONDITION_MAX`; q_d, q̇_d, q̈_d and τ_d finite, real and within
    ±:data:`MAX_MAGNITUDE` at :data:`TRAJECTORY_CHECK_TIMES` evenly spaced times of
    [0, t_final] (sampled, not proved between them); the stored samples of a run
    (:func:`run_bytes`) within :data:`MAX_RUN_BYTES`; arrays and tables nested at most
    :data:`MAX_NESTING` deep.
    """
    depth, where = _nesting_path(raw)
    if depth > MAX_NESTING:
        field = ".".join(where.split(".")[:2]).split("[")[0] or "toml"
        raise ScenarioError(field, f"must nest arrays and tables at most {MAX_NESTING} deep "
                                   f"(got more than {MAX_NESTING} levels)")
    top = ("name", "description", "robot", "gains", "trajectory", "initial", "flnn",
           "theorem1", "theorem2", "simulation", "verify", "actuators", "deployment", "sil")
    raw = _table(raw, "", top, top[:-3])
    name = raw["name"]
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ScenarioError("name", f"must be a non-empty word of letters, digits, - and _ "
                                    f"(got {_short(name)})")
    if not isinstance(raw["description"], str):
        raise ScenarioError("description", "must be a string")
    robot = _table(raw["robot"], "robot", ("true", "nominal", "uncertainty"),
                   ("true", "nominal", "uncertainty"))
    true = _robot(robot["true"], "robot.true")
    nominal = _robot(robot["nominal"], "robot.nominal")
    box = _uncertainty(robot["uncertainty"], "robot.uncertainty", nominal, true)

    g = _table(raw["gains"], "gains", ("kp", "kv"), ("kp", "kv"))
    gains = Gains(kp=_positive(g["kp"], "gains.kp"), kv=_positive(g["kv"], "gains.kv"))

    tr = _table(raw["trajectory"], "trajectory", ("q_d", "tau_d"), ("q_d", "tau_d"))
    trajectory = Trajectory(q_d=_expressions(tr["q_d"], "trajectory.q_d"),
                            tau_d=_expressions(tr["tau_d"], "trajectory.tau_d"))

    ini = _table(raw["initial"], "initial", ("e", "de"), ("e", "de"))
    initial = InitialError(e=_vector(ini["e"], "initial.e", 2),
                           de=_vector(ini["de"], "initial.de", 2))

    flnn = _flnn(raw["flnn"], "flnn")
    n = flnn.neurons

    t1 = _table(raw["theorem1"], "theorem1", ("F", "kappa", "nu", "Q"), ("F", "kappa", "nu", "Q"))
    theorem1 = Theorem1Config(F=_spd_matrix(t1["F"], "theorem1.F", n),
                              kappa=_positive(t1["kappa"], "theorem1.kappa"),
                              nu=_positive(t1["nu"], "theorem1.nu"),
                              Q=_spd_matrix(t1["Q"], "theorem1.Q", 4))

    keys2 = ("kappa1", "kappa2", "Gamma", "Delta0")
    t2 = _table(raw["theorem2"], "theorem2", keys2, keys2)
    delta0 = _vector(t2["Delta0"], "theorem2.Delta0", 5)
    for i, v in enumerate(delta0):
        if v < 0:
            raise ScenarioError(f"theorem2.Delta0[{i}]", f"must be >= 0 (got {v}); Δ̂ estimates "
                                                          f"non-negative bounds")
    theorem2 = Theorem2Config(kappa1=_positive(t2["kappa1"], "theorem2.kappa1"),
                              kappa2=_positive(t2["kappa2"], "theorem2.kappa2"),
                              Gamma=_spd_matrix(t2["Gamma"], "theorem2.Gamma", 5),
                              Delta0=delta0)

    keys_sim = ("t_final", "dt", "rtol", "atol", "x_max")
    s = _table(raw["simulation"], "simulation", keys_sim, keys_sim)
    sim = SimulationConfig(t_final=_positive(s["t_final"], "simulation.t_final"),
                           dt=_positive(s["dt"], "simulation.dt"),
                           rtol=_positive(s["rtol"], "simulation.rtol"),
                           atol=_positive(s["atol"], "simulation.atol"),
                           x_max=_positive(s["x_max"], "simulation.x_max", math.inf))
    check_simulation(sim)
    x0_norm = math.hypot(*initial.e, *initial.de)
    if not sim.x_max > x0_norm:
        raise ScenarioError("simulation.x_max", f"must exceed ||x(0)|| = {x0_norm:g} (got "
                                                f"{sim.x_max:g}), or every run is divergent "
                                                f"at t = 0")

    _run_memory(sim, flnn.neurons)
    _trajectory_values(trajectory, sim.t_final)

    verify = _verify(raw["verify"], "verify", initial)
    actuators = _actuators(raw.get("actuators", {}), "actuators")
    deployment = _deployment(raw.get("deployment", {}), "deployment", sim.t_final)
    sil = _sil(raw.get("sil", {}), "sil", sim.t_final, deployment.rate_hz)

    # last, since it solves P (and imports SciPy): every other rule is cheaper
    from .design.lyapunov_design import LYAP_RTOL

    residual = lyapunov_gate_residual(gains, theorem1.Q)
    if not residual <= LYAP_RTOL:
        raise ScenarioError("gains", f"must let AᵀP + PA = −Q (Q of theorem1) be solved to a "
                                     f"relative residual ||AᵀP + PA + Q|| / ||Q|| <= "
                                     f"{LYAP_RTOL:.0e} (got {residual:.3g} for kp = "
                                     f"{gains.kp:g}, kv = {gains.kv:g}, evaluated exactly)")
    _lyapunov_condition(theorem1.Q, gains)

    return Scenario(name=name, description=raw["description"], robot_true=true,
                    robot_nominal=nominal, uncertainty=box, gains=gains, trajectory=trajectory,
                    initial=initial, flnn=flnn, theorem1=theorem1, theorem2=theorem2,
                    simulation=sim, verify=verify, actuators=actuators,
                    deployment=deployment, sil=sil)


def default_scenario_path() -> Path:
    """Return the path of the packaged default scenario ``paper.toml``.

    Returns
    -------
    pathlib.Path
        Inside the installed package.

    Notes
    -----
    The paper's Section 4 scenario (docs/paper.md).
    """
    return Path(str(resources.files("flnn_sym") / "data" / "paper.toml"))


_TOML_TOKENS = re.compile("|".join((
    r'"""(?:[^\\]|\\.)*?"""',          # multi-line basic string
    r"'''.*?'''",                     # multi-line literal string
    r'"(?:[^"\\\n]|\\.)*"',           # basic string
    r"'[^'\n]*'",                     # literal string
    r"#[^\n]*",                        # comment
    r"[\[\]{}]",                       # a bracket
)), re.DOTALL)
"""Strings (basic, literal, multi-line), comments and brackets of a TOML text."""


def _toml_nesting(text: str) -> int:
    """Deepest nesting of arrays and inline tables in TOML text (brackets inside strings and
    comments skipped), without parsing it."""
    depth = deepest = 0
    for match in _TOML_TOKENS.finditer(text):
        token = match.group()
        if token in ("[", "{"):
            depth += 1
            deepest = max(deepest, depth)
        elif token in ("]", "}"):
            depth = max(depth - 1, 0)
    return deepest


def _nesting_path(document: object) -> tuple[int, str]:
    """Depth of a parsed document and the path to its deepest node (iteratively: a document
    of dotted keys 5,000 deep is parsed without recursion, and must be measured so too)."""
    deepest, where = 0, ""
    stack = [(document, 0, "")]
    while stack:
        node, depth, path = stack.pop()
        if isinstance(node, dict):
            items = node.items()
        elif isinstance(node, list):
            items = enumerate(node)
        else:
            continue
        depth += 1
        if depth > deepest:
            deepest, where = depth, path
        if deepest > MAX_NESTING:
            break
        for key, value in items:
            step = f"[{key}]" if isinstance(key, int) else (f".{key}" if path else str(key))
            stack.append((value, depth, path + step))
    return deepest, where


def _parse_toml(text: str, field: str, where: str) -> dict:
    """tomllib.loads, with nesting bounded first; errors as ScenarioError(field)."""
    depth = _toml_nesting(text)
    if depth > MAX_NESTING:
        raise ScenarioError(field, f"must nest arrays and inline tables at most {MAX_NESTING} "
                                   f"deep ({where}nested {depth} deep)")
    try:
        return tomllib.loads(text)
    except (ValueError, RecursionError) as exc:   # TOMLDecodeError, and int() over 4300 digits
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError(field, f"must be valid TOML ({where}{detail})") from None


def scenario_from_toml(text: str) -> Scenario:
    """Parse and validate a scenario from TOML text (a stored or embedded scenario).

    Parameters
    ----------
    text : str
        A scenario document, e.g. :func:`scenario_to_toml`'s output.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        For a field that breaks a rule; field ``toml`` when ``text`` is not TOML or nests
        arrays and tables deeper than :data:`MAX_NESTING`.

    Notes
    -----
    :func:`load_scenario` is the entry point for files (it names the file in its errors);
    this one serves callers that carry the TOML inside their own documents.
    """
    if not isinstance(text, str):
        raise ScenarioError("toml", f"must be a string (got {type(text).__name__})")
    return parse_scenario(_parse_toml(text, "toml", ""))


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path or None
        A TOML file; None loads the packaged default ``paper`` scenario.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        For a missing or unreadable file, one over :data:`MAX_FILE_BYTES`, invalid TOML,
        TOML nested deeper than :data:`MAX_NESTING`, or a field that breaks a rule.

    Notes
    -----
    TOML is read with the standard library's :mod:`tomllib`, after the nesting of its
    arrays and inline tables is measured (tomllib recurses once per level).
    """
    if path is not None and (not str(path) or "\0" in str(path)):
        raise ScenarioError("--scenario", "must name a file (got an empty name or a NUL byte)")
    file = default_scenario_path() if path is None else Path(path)
    try:
        with file.open("rb") as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("--scenario", f"must name a readable UTF-8 file ({file}: "
                                          f"{type(exc).__name__})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError("--scenario", f"must be at most {MAX_FILE_BYTES} bytes ({file})")
    return parse_scenario(_parse_toml(text, "--scenario", f"{file}: "))


# --------------------------------------------------------------------------- writing
_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def _toml_string(text: str) -> str:
    """A TOML basic string: quote, backslash and every control character escaped."""
    return '"' + "".join(
        _TOML_ESCAPES.get(ch) or (f"\\u{ord(ch):04X}" if ord(ch) < 0x20 or ord(ch) == 0x7F
                                  else ch)
        for ch in text) + '"'


def _fmt(value: object) -> str:
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, Interval):
        return f"[{_fmt(value.lo)}, {_fmt(value.hi)}]"
    if isinstance(value, tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _fmt_matrix(mat: Matrix) -> str:
    arr = np.array(mat)
    if np.array_equal(arr, np.diag(np.diag(arr))):
        return _fmt(tuple(float(v) for v in np.diag(arr))) + "   # diagonal"
    return _fmt(mat)


def scenario_to_toml(scenario: Scenario) -> str:
    """Write a scenario as TOML that :func:`load_scenario` reads back to an equal scenario.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    str
        TOML text, deterministic, diagonal matrices written as diagonals.

    Notes
    -----
    ``flnn-sym scenario show`` prints this so a user can copy and edit it.
    """
    lines = [f"name = {_fmt(scenario.name)}", f"description = {_fmt(scenario.description)}"]

    def section(title: str, obj: object, matrices: tuple[str, ...] = ()) -> None:
        lines.append("")
        lines.append(f"[{title}]")
        for f in fields(obj):
            value = getattr(obj, f.name)
            if value == () and f.default == ():
                continue
            text = _fmt_matrix(value) if f.name in matrices else _fmt(value)
            lines.append(f"{f.name} = {text}")

    section("robot.true", scenario.robot_true)
    section("robot.nominal", scenario.robot_nominal)
    section("robot.uncertainty", scenario.uncertainty)
    section("gains", scenario.gains)
    section("trajectory", scenario.trajectory)
    section("initial", scenario.initial)
    section("flnn", scenario.flnn)
    section("theorem1", scenario.theorem1, ("F", "Q"))
    section("theorem2", scenario.theorem2, ("Gamma",))
    section("simulation", scenario.simulation)
    section("verify", scenario.verify)
    section("actuators", scenario.actuators)
    section("deployment", scenario.deployment)
    if scenario.sil != SilConfig():     # written when set, so other scenarios' text stays
        section("sil", scenario.sil)
    return "\n".join(lines) + "\n"
