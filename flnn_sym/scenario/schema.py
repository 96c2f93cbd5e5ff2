"""The scenario's frozen dataclasses: one per TOML section, and :class:`Scenario` of them all.

Built only by :func:`flnn_sym.scenario.parse.parse_scenario`, which validates every field;
frozen and hashable, so that the stages cache their work per scenario value. A
:class:`ParamRange` is the range [lo, hi] of one scenario quantity (a parameter of the
uncertainty box, a disturbance amplitude, a Monte Carlo range); interval arithmetic is
:class:`flnn_sym.proof.intervals.Interval`, a different thing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PARAM_NAMES",
    "Matrix",
    "RobotParams",
    "RobotSource",
    "ParamRange",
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
    "Scenario",
]

PARAM_NAMES = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g")
"""Order of the physical parameters in every parameter vector ``p``."""

Matrix = tuple[tuple[float, ...], ...]
"""A matrix field: a tuple of rows, so that the dataclasses stay frozen and hashable."""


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
class ParamRange:
    """The closed range [lo, hi] of one scenario quantity.

    Parameters
    ----------
    lo, hi : float
        End points, lo <= hi.

    Notes
    -----
    The range of a parameter in the uncertainty box, of a disturbance amplitude or of a Monte
    Carlo draw; plain floats, no outward rounding (that is
    :class:`flnn_sym.proof.intervals.Interval`). A point (lo = hi) means the parameter is
    known exactly; :mod:`flnn_sym.certify.inertia` then substitutes it instead of splitting it.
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
    """The set of arms the designer allows: one range per physical parameter.

    Parameters
    ----------
    m1, m2, l1, l2, lc1, lc2, I1, I2, g : ParamRange
        Same units as :class:`RobotParams`.

    Notes
    -----
    c₀ and m of (11) are bounds over this box and all q₂ ∈ [−π, π].
    """

    m1: ParamRange  # [kg]
    m2: ParamRange  # [kg]
    l1: ParamRange  # [m]
    l2: ParamRange  # [m]
    lc1: ParamRange  # [m]
    lc2: ParamRange  # [m]
    I1: ParamRange  # [kg m^2]
    I2: ParamRange  # [kg m^2]
    g: ParamRange  # [m/s^2]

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
        """Return True when every parameter of ``params`` lies in its range.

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

    q_d: tuple[str, ...]
    tau_d: tuple[str, ...]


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

    e: tuple[float, ...]  # [rad]
    de: tuple[float, ...]  # [rad/s]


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
    disturbance : tuple of ParamRange
        Range of the amplitude d_i of τ_d (τ_d = d ∘ τ_d(t)), one range per joint; S
        covers it and the Monte Carlo draws from it. [-]
    initial_e : tuple of ParamRange
        Monte Carlo range of each component of e(0). [rad]
    initial_de : tuple of ParamRange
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
    disturbance: tuple[ParamRange, ParamRange]  # [-]
    initial_e: tuple[ParamRange, ParamRange]  # [rad]
    initial_de: tuple[ParamRange, ParamRange]  # [rad/s]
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

    tau_max: tuple[float, ...] = (math.inf, math.inf)  # [N m]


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
        MuJoCo's integrator (:data:`flnn_sym.scenario.limits.SIL_INTEGRATORS`), default ``RK4``.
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
    tau_max: tuple[float, ...] = (math.inf, math.inf)  # [N m]
    integrator: str = "RK4"
    timestep: float = 2.5e-4  # [s]

@dataclass(frozen=True, kw_only=True)
class RobotSource:
    """Where the arm's model comes from, and for an arm other than the paper's, its parameters.

    Parameters
    ----------
    kind : str
        ``paper`` (the two-link arm of Section 4, parameters in ``robot_true``,
        ``robot_nominal`` and ``uncertainty``), ``planar`` (a planar arm from link
        parameters, :mod:`flnn_sym.model.planar`) or ``urdf`` (:mod:`flnn_sym.model.urdf`).
    links : int
        ``planar``: the number of links.
    urdf : str
        ``urdf``: the file, as resolved when the scenario was loaded.
    urdf_sha256 : str
        ``urdf``: SHA-256 of the file's bytes when the scenario was loaded.
    joints : tuple of str
        ``urdf``: the chain's joints (empty: every moving joint).
    gravity : tuple of float
        ``urdf``: the gravity vector in the root frame. [m/s^2]
    joint_count : int
        n, the arm's number of joints.
    names : tuple of str
        The model's parameter names (empty for ``paper``: :data:`PARAM_NAMES`).
    true, nominal : tuple of float
        The plant and the nominal model of (4), one value per name.
    lower, upper : tuple of float
        The uncertainty box, one range per name.

    Notes
    -----
    :meth:`Scenario.param_names`, :meth:`Scenario.true_params`,
    :meth:`Scenario.nominal_params` and :meth:`Scenario.box` read the parameters of any
    arm from here or, for the paper's arm, from its named tables.
    """

    kind: str = "paper"
    links: int = 2
    urdf: str = ""
    urdf_sha256: str = ""
    joints: tuple[str, ...] = ()
    gravity: tuple[float, ...] = (0.0, 0.0, -9.81)
    joint_count: int = 2
    names: tuple[str, ...] = ()
    true: tuple[float, ...] = ()
    nominal: tuple[float, ...] = ()
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything one run of flnn_sym needs.

    Parameters
    ----------
    name : str
        Short name; the report goes to ``reports/<name>/``.
    description : str
        One line.
    robot_true, robot_nominal : RobotParams or None
        The paper's arm: the plant and the nominal model of (4) (None for another arm,
        whose parameters are in ``robot``).
    uncertainty : UncertaintyBox or None
        The paper's arm: the box the designer knows (None for another arm).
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
    robot : RobotSource
        Where the arm's model comes from (default: the paper's arm).

    Notes
    -----
    Built only by :func:`flnn_sym.scenario.parse.parse_scenario` (and so
    :func:`~flnn_sym.scenario.parse.load_scenario`), which validates every field;
    :func:`flnn_sym.scenario.write.scenario_to_toml` writes it back.
    """

    name: str
    description: str
    robot_true: RobotParams | None
    robot_nominal: RobotParams | None
    uncertainty: UncertaintyBox | None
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
    robot: RobotSource = RobotSource()

    @property
    def joints(self) -> int:
        """int : n, the arm's number of joints."""
        return self.robot.joint_count

    @property
    def is_paper_arm(self) -> bool:
        """bool : Whether the arm is the paper's two-link arm (the proofs serve it only)."""
        return self.robot.kind == "paper"

    def param_names(self) -> tuple[str, ...]:
        """The names of the arm's parameter vector p.

        Returns
        -------
        tuple of str
            :data:`PARAM_NAMES` for the paper's arm, else the model's names.

        Notes
        -----
        The order of :meth:`true_params`, :meth:`nominal_params` and :meth:`box`.
        """
        return PARAM_NAMES if self.is_paper_arm else self.robot.names

    def true_params(self) -> np.ndarray:
        """p of the true arm.

        Returns
        -------
        ndarray
            In :meth:`param_names` order.

        Notes
        -----
        The input ``p`` of the arm's model functions.
        """
        if self.is_paper_arm:
            return self.robot_true.vector()
        return np.array(self.robot.true, dtype=float)

    def nominal_params(self) -> np.ndarray:
        """p of the nominal arm of (4).

        Returns
        -------
        ndarray
            In :meth:`param_names` order.

        Notes
        -----
        The controller's model.
        """
        if self.is_paper_arm:
            return self.robot_nominal.vector()
        return np.array(self.robot.nominal, dtype=float)

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The uncertainty box as its lower and upper ends.

        Returns
        -------
        (ndarray, ndarray)
            In :meth:`param_names` order.

        Notes
        -----
        For the paper's arm, ``uncertainty.lower()`` and ``uncertainty.upper()``.
        """
        if self.is_paper_arm:
            return self.uncertainty.lower(), self.uncertainty.upper()
        return np.array(self.robot.lower, dtype=float), np.array(self.robot.upper, dtype=float)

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

