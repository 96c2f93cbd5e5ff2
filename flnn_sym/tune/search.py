"""Certified design: gains for which the theorem proves a small bound, within the limits of the arm.

``flnn-sym tune`` searches the parameters Theorems 1 and 2 leave free, subject to the
arm's torque limits (``[actuators] tau_max``) and the rate the controller will run at
(``[deployment] rate_hz``):

- **Theorem 2.** η of (23) is proved for every x and t and every arm of the uncertainty box
  (:func:`flnn_sym.certify.eta_bound.prove_eta`: the guarantee holds for whichever arm of the box is
  the real one) and depends only on the box, k_p, k_v, the trajectory and the disturbance,
  so for fixed
  gains the guaranteed limsup ‖x‖ ≤ √(2δ₂/(λ₂λ_min(P))) is a closed-form function of Q, F,
  κ₁, κ₂, Γ and ν (:func:`flnn_sym.certify.certificates.theorem2_numbers`), and its closure holds
  (η needs no box). :func:`tune` minimises it with SciPy's COBYLA (derivative-free,
  constrained) over :data:`THM2_RANGES`, subject to the peak |τ_i| of the continuous loop
  along the default run and a seeded Monte Carlo of initial errors, arms and disturbances
  (drawn from the scenario's ``[verify]`` ranges) staying within a torque level; sweeping
  the level traces the Pareto front. Each front design is then generated as C
  (:func:`flnn_sym.codegen.generate_library`), compiled, and its sampled loop run at
  several rates (the library's own example loop: zero-order hold, the library's step, an
  RK4 arm); the tuned design is the front design with the smallest proved bound whose
  continuous runs and whose sampled loop at ``rate_hz`` stay within ``tau_max`` and whose
  sampled tracking error stays within :data:`SAMPLED_E_TOL` of the continuous one.
- **Theorem 2 with the gains** (``search_gains``). k_p and k_v change A, hence P, and η
  (δ₂ of (23) grows with ‖(k_p, k_v)‖), so η is proved again at every gain pair, rounded
  to :data:`GAIN_DIGITS` so that each pair is proved once. An outer COBYLA over
  (log k_p, log k_v) in :data:`GAIN_RANGES` (constrained by the scenario's own gain
  condition) evaluates :data:`GAIN_PAIRS` pairs, each by an inner COBYLA over (Γ, ν) at the
  torque limit, warm-started from the best design so far carried over to the pair (by the
  gauge of :data:`THM2_RANGES`), together on :data:`GAIN_SHARE` of the budget; the Pareto
  sweep then runs from the best pair. Every design keeps its gains: its P, η, constants
  ``k`` (which carry k_p and k_v into the closed loop, the replica and the C library) and
  ``tuned.toml``'s ``[gains]``.
- **Theorem 1.** ε_N is only sampled, so no design gets a proved bound;
  :mod:`flnn_sym.certify.certifiability` proves a lower bound on the region any certificate of the
  theorem's form promises. Its residual bound b does not depend on the design, so it is
  computed once per box scale, and COBYLA searches Q, F, κ, ν (within ``tau_max``) for the
  design that comes closest to closing. The claim covers exactly the designs evaluated.

:func:`write_tune` writes ``tuned.toml`` (the scenario with the tuned design),
``certificate.json`` (from :func:`flnn_sym.verify.verify` on it, independently),
``tune.json``, ``tune.md`` and ``figures/pareto.png``.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..progress import Progress, reports_to_log
from ..scenario import GAIN_CONDITION_MAX, Gains, Scenario, ScenarioError, gain_condition

__all__ = ["TuneError", "TuneResult", "THM2_RANGES", "THM1_RANGES", "GAIN_RANGES",
           "GAIN_DIGITS", "GAIN_PAIRS", "GAIN_SHARE", "SAMPLED_E_TOL", "PEAK_DT", "EARLY_T",
           "FRONT_DESIGNS", "DEFAULT_BUDGET", "DEFAULT_MONTE_CARLO", "LEVELS", "RATE_FACTORS",
           "design_from_parameters", "tuned_scenario", "tune", "write_tune",
           "pareto_figure", "bench_iteration"]

THM2_RANGES = {
    "Q_shape_b": (-4.0, 4.0), "Q_shape_c": (-10.0, 10.0), "joint_weight": (0.05, 20.0),
    "Gamma": (0.1, 1e5), "kappa2": (1e-7, 10.0), "nu": (1e-3, 100.0), "F": (0.01, 1e3),
    "kappa1": (1e-4, 100.0),
}
"""The searched range of Theorem 2's free parameters. Q = λ_min(Q)·(Q₁ ⊗ D)/λ_min(Q₁ ⊗ D)
with Q₁ = LLᵀ, L = [[1, 0], [c, e^b]] (a Cholesky factor: every 2 × 2 shape) and
D = diag(1, joint_weight) (each joint its own weight). λ_min(Q) stays the scenario's: the map
(P, ν, Γ, F, κ₁, κ₂) → (αP, αν, Γ/α, F/α, ακ₁, ακ₂) leaves the closed loop (u_c of (25) and
the laws (26), (27)) and the bound √(2δ₂/(λ₂λ_min(P))) unchanged, so the scale of Q is no
degree of freedom. Γ = Γ·I₅ and F = F·I_N (the bound uses only λ_min(Γ) and λ_min(F), and
every larger eigenvalue only adds adaptation speed, hence torque). Searched in log
coordinates (b and c linearly)."""

THM1_RANGES = {"lam_min_Q": (1.5, 1e3)} | {
    key: THM2_RANGES[key] for key in ("Q_shape_b", "Q_shape_c", "joint_weight", "F", "nu")} | {
    "kappa": (1e-4, 10.0)}
"""The searched range of Theorem 1's free parameters (Q's shape, F and ν as for Theorem 2;
λ_min(Q) ≥ 1.5, since the theorem needs λ_min(Q) > 1 and the "− 1" of λ breaks the scale
invariance; κ)."""

GAIN_RANGES = {"kp": (1.0, 400.0), "kv": (2.0, 80.0)}
"""The searched range of the computed-torque gains of (4) with ``--search-gains`` (Theorem 2
only): k_p [1/s²] and k_v [1/s], in log coordinates, and within it only the pairs the scenario
itself accepts (:func:`flnn_sym.scenario.gain_condition` ≤
:data:`flnn_sym.scenario.GAIN_CONDITION_MAX`: k_v ≤ 44 at k_p = 1, k_v ≥ 5.1 at
k_p = 100, k_v ≥ 21 at k_p = 200, no k_v at k_p = 400). The search treats that condition as
a constraint."""

GAIN_DIGITS = 3
"""Significant digits the searched gains are rounded to. η of (23) is proved once per rounded
pair (:func:`flnn_sym.certify.eta_bound.prove_eta`, 2–6 s each), so the optimiser's small steps
reuse the proof instead of proving it again."""

GAIN_PAIRS = 14
"""Default number of gain pairs the outer search (COBYLA over log k_p, log k_v) evaluates."""

GAIN_SHARE = 0.7
"""Share of the budget the gain search spends (split evenly over its gain pairs, each an
inner search over (Γ, ν) at that pair); the rest goes to the Pareto sweep of every design
parameter from the best pair."""

_LINEAR = ("Q_shape_b", "Q_shape_c")

SAMPLED_E_TOL = 0.01
"""Largest allowed max_t |e_C(t) − e(t)| between the sampled loop of the generated C at
``rate_hz`` and the continuous loop [rad]: 1 % of the 1-rad goal of the guaranteed bound,
and about 30 times the paper design's own deviation at 1 kHz (3.4e-4 rad)."""

PEAK_DT = 1e-3
"""Output period of the early window of the continuous runs [s]: the high-gain designs'
torque spikes last a few milliseconds after t = 0 (the 10 ms grid of ``simulation.dt``
misses them; a 0.1 ms grid changed the peak of an extreme design by 1 %)."""

EARLY_T = 1.0
"""Length of that early window [s]. The peak torque of a continuous run is the largest |τ_i|
on the run's own output grid (``simulation.dt``) and on the PEAK_DT grid of [0, EARLY_T];
the sampled loop of the C library gives the exact peak of its zero-order hold."""

DEFAULT_BUDGET = 240
"""Default number of design evaluations of the optimiser (each: one batch of closed-loop
runs, the default run and the Monte Carlo runs)."""

DEFAULT_MONTE_CARLO = 8
"""Default number of Monte Carlo runs whose peak torque is constrained with the default run."""

LEVELS = (0.5, 1.0)
"""Torque levels of the Pareto sweep: the constraint peak/tau_max <= u₀ + (1 − u₀)·level,
with u₀ the scenario design's own peak/tau_max (the headroom it leaves, swept)."""

FRONT_DESIGNS = 5
"""Designs of the evaluated points' Pareto front (besides the best of each level) that are
generated as C and run at every rate, for the table and the figure."""

RATE_FACTORS = (0.5, 1.0, 2.0)
"""The sample rates of the sampled-loop check and of the Pareto figure, times ``rate_hz``."""


class TuneError(RuntimeError):
    """No design in the searched range meets the limits; names the limit that binds.

    Parameters
    ----------
    limit : str
        The binding limit, e.g. ``actuators.tau_max[0]``.
    message : str
        One line: the limit, its value and the best the search found.

    Notes
    -----
    ``flnn-sym tune`` prints it and exits 1.
    """

    def __init__(self, limit: str, message: str) -> None:
        self.limit = limit
        super().__init__(message)


# --------------------------------------------------------------------------- parameters
def _names(theorem: str) -> tuple[str, ...]:
    return tuple((THM2_RANGES if theorem == "thm2" else THM1_RANGES).keys())


def _ranges(theorem: str) -> dict:
    return THM2_RANGES if theorem == "thm2" else THM1_RANGES


def _to_unit(theorem: str, values: dict) -> np.ndarray:
    """Parameters → the optimiser's coordinates (log, or linear for the shape)."""
    out = []
    for name, (lo, hi) in _ranges(theorem).items():
        v = float(np.clip(values[name], lo, hi))
        out.append(v if name in _LINEAR else math.log(v))
    return np.array(out)


def _from_unit(theorem: str, z: np.ndarray, fixed: dict | None = None) -> dict:
    out = dict(fixed or {})
    for (name, (lo, hi)), v in zip(_ranges(theorem).items(), z, strict=True):
        value = float(v) if name in _LINEAR else math.exp(float(np.clip(v, -700, 700)))
        out[name] = float(np.clip(value, lo, hi))
    return out


def _bounds(theorem: str) -> list[tuple[float, float]]:
    return [(lo, hi) if name in _LINEAR else (math.log(lo), math.log(hi))
            for name, (lo, hi) in _ranges(theorem).items()]


def _Q_of(values: dict) -> np.ndarray:
    """Q = λ_min(Q)·(Q₁ ⊗ D)/λ_min(Q₁ ⊗ D), exactly symmetric."""
    L = np.array([[1.0, 0.0], [values["Q_shape_c"], math.exp(values["Q_shape_b"])]])
    Q = np.kron(L @ L.T, np.diag([1.0, values["joint_weight"]]))
    Q = values["lam_min_Q"] * Q / float(np.linalg.eigvalsh(Q)[0])
    return 0.5 * (Q + Q.T)


def _lyapunov_meaningful(Q: np.ndarray, gains: tuple[float, float]) -> bool:
    """κ(k_p, k_v)·cond(Q) within :data:`flnn_sym.scenario.LYAPUNOV_CONDITION_MAX`: the rule a
    scenario's Q must keep, so a tuned design always loads as a scenario."""
    from ..scenario import LYAPUNOV_CONDITION_MAX, gain_condition

    eig = np.linalg.eigvalsh(Q)
    return gain_condition(*gains) * float(eig[-1] / eig[0]) <= LYAPUNOV_CONDITION_MAX


def _gains_of(scenario: Scenario, values: dict) -> Gains:
    """The gains of a design (``values`` kp, kv, else the scenario's), checked by the rules
    of the scenario's ``[gains]``: positive, finite, and a Lyapunov equation of bounded
    condition."""
    kp, kv = (float(values.get(name, getattr(scenario.gains, name))) for name in ("kp", "kv"))
    for name, value in (("kp", kp), ("kv", kv)):
        if not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"gains.{name}", f"must be positive and finite (got {value})")
    condition = gain_condition(kp, kv)
    if not condition <= GAIN_CONDITION_MAX:
        raise ScenarioError("gains", f"must keep the condition of AᵀP + PA = −Q within "
                                     f"{GAIN_CONDITION_MAX:g} (got {condition:.3g} for kp = "
                                     f"{kp:g}, kv = {kv:g})")
    return Gains(kp=kp, kv=kv)


def _round_gains(kp: float, kv: float) -> tuple[float, float]:
    """(k_p, k_v) clipped into :data:`GAIN_RANGES` and rounded to :data:`GAIN_DIGITS`."""
    out = []
    for name, value in (("kp", kp), ("kv", kv)):
        lo, hi = GAIN_RANGES[name]
        out.append(float(f"{float(np.clip(value, lo, hi)):.{GAIN_DIGITS}g}"))
    return out[0], out[1]


def _paper_values(scenario: Scenario, theorem: str) -> dict:
    """The scenario's own design in the search's coordinates (the start of the search)."""
    Q = scenario.matrix("theorem1.Q")
    Q1, D = Q[::2, ::2], np.diag(Q)[:2]
    L = np.linalg.cholesky(Q1 / Q1[0, 0])
    values = {"lam_min_Q": float(np.linalg.eigvalsh(Q)[0]),
              "Q_shape_b": math.log(L[1, 1]), "Q_shape_c": float(L[1, 0]),
              "joint_weight": float(D[1] / D[0]),
              "F": float(np.linalg.eigvalsh(scenario.matrix("theorem1.F"))[0]),
              "nu": scenario.theorem1.nu, "kp": scenario.gains.kp, "kv": scenario.gains.kv}
    if theorem == "thm2":
        values.update({"Gamma": float(np.linalg.eigvalsh(scenario.matrix("theorem2.Gamma"))[0]),
                       "kappa2": scenario.theorem2.kappa2, "kappa1": scenario.theorem2.kappa1})
    else:
        values["kappa"] = scenario.theorem1.kappa
    return values


def design_from_parameters(scenario: Scenario, values: dict, *, theorem: str = "thm2"):
    """The controller design of a point of the searched range.

    Parameters
    ----------
    scenario : Scenario
        Gains, nominal arm, network, certified c₀ and m.
    values : dict
        One value per key of :data:`THM2_RANGES` (``thm2``) or :data:`THM1_RANGES`, and
        optionally ``kp`` and ``kv`` (default: the scenario's gains).
    theorem : str
        ``thm2`` or ``thm1``.

    Returns
    -------
    design : ControllerDesign
        k_p, k_v, and P solving AᵀP + PA = −Q with A of those gains
        (:func:`flnn_sym.design.lyapunov_design.solve_lyapunov`).
    Q : (4, 4) ndarray
        The Q of the design.

    Raises
    ------
    ScenarioError
        When the gains break the scenario's own rules (``gains.kp``, ``gains.kv`` positive
        and finite; ``gains``: the condition of the Lyapunov equation), naming the field.

    Notes
    -----
    Only the searched fields change; the rest is the scenario's design.
    """
    from ..design.controller import controller_design
    from ..design.lyapunov_design import solve_lyapunov, state_matrices

    gains = _gains_of(scenario, values)
    base = controller_design(scenario)
    Q = _Q_of(values)
    A, _ = state_matrices(gains)
    P = solve_lyapunov(A, Q)
    n = scenario.flnn.neurons
    changes = {"kp": gains.kp, "kv": gains.kv, "P": P, "F": values["F"] * np.eye(n),
               "nu": values["nu"]}
    if theorem == "thm2":
        changes.update({"Gamma": values["Gamma"] * np.eye(5), "kappa2": values["kappa2"],
                        "kappa1": values["kappa1"]})
    else:
        changes["kappa"] = values["kappa"]
    return replace(base, **changes), Q


def tuned_scenario(scenario: Scenario, values: dict, *, theorem: str = "thm2") -> Scenario:
    """The scenario with a tuned design (what ``tuned.toml`` holds).

    Parameters
    ----------
    scenario : Scenario
        The scenario tuned.
    values : dict
        The design (see :func:`design_from_parameters`).
    theorem : str
        ``thm2`` or ``thm1``.

    Returns
    -------
    Scenario
        Named ``<name>_tuned_<theorem>``, validated by a round trip through TOML.

    Notes
    -----
    Q, F, ν and the gains are shared by both theorems in a scenario, so the tuned ones also
    change the Theorem 1 controller of the file.
    """
    from ..scenario import parse_scenario, scenario_to_toml

    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib

    Q = _Q_of(values)
    n = scenario.flnn.neurons
    rows = lambda a: tuple(tuple(float(v) for v in r) for r in a)  # noqa: E731
    theorem1 = replace(scenario.theorem1, Q=rows(Q), F=rows(values["F"] * np.eye(n)),
                       nu=float(values["nu"]),
                       kappa=float(values.get("kappa", scenario.theorem1.kappa)))
    theorem2 = scenario.theorem2
    if theorem == "thm2":
        theorem2 = replace(theorem2, kappa1=float(values["kappa1"]),
                           kappa2=float(values["kappa2"]),
                           Gamma=rows(values["Gamma"] * np.eye(5)))
    name = f"{scenario.name}_tuned_{theorem}"
    out = replace(scenario, name=name, description=f"{scenario.name} with the design "
                                                   f"flnn-sym tune found for {theorem}",
                  gains=_gains_of(scenario, values), theorem1=theorem1, theorem2=theorem2)
    return parse_scenario(tomllib.loads(scenario_to_toml(out)))


# --------------------------------------------------------------------------- evaluation
@dataclass
class _Evaluator:
    """Closed-loop runs of designs: the default run and the Monte Carlo runs in one batch."""

    scenario: Scenario
    theorem: str
    monte_carlo: int
    seed: int
    count: int = 0
    cache: dict = field(default_factory=dict)
    backend: str = "auto"
    on_run: object = None
    """Called with ``count`` after each evaluation is counted (the search's progress)."""

    def __post_init__(self) -> None:
        import casadi as ca

        from ..design.controller import controller_functions
        from ..verify import draw_runs

        sc = self.scenario
        early = min(EARLY_T, sc.simulation.t_final)
        self.early = replace(sc, simulation=replace(sc.simulation, t_final=early, dt=PEAK_DT))
        specs = draw_runs(sc, self.monte_carlo, self.seed) if self.monte_carlo else []
        self.p = np.column_stack([sc.robot_true.vector()] + [s.p for s in specs])
        self.d = np.column_stack([np.ones(2)] + [s.d for s in specs])
        self.e0 = np.column_stack([np.array(sc.initial.e)] + [s.e0 for s in specs])
        self.de0 = np.column_stack([np.array(sc.initial.de)] + [s.de0 for s in specs])
        self.specs = specs
        fns = controller_functions(self.theorem, sc.flnn, sc.trajectory)
        t = ca.SX.sym("t")
        s = ca.SX.sym("s", fns.state_size)
        p, d = ca.SX.sym("p", 9), ca.SX.sym("d", 2)
        k = ca.SX.sym("k", fns.outputs.size1_in(4))
        e, de, tau = fns.outputs(t, s, p, d, k)[:3]
        signals = ca.Function("tune_signals", [t, s, p, d, k], [ca.vertcat(e, de), tau])
        self.grids, self.maps = {}, {}
        for name, scen in (("run", sc), ("early", self.early)):
            count = int(round(scen.simulation.t_final / scen.simulation.dt)) + 1
            self.grids[name] = np.linspace(0.0, count - 1, count) * scen.simulation.dt
            self.maps[name] = signals.map(count, "thread", 2)
        self.tau_max = np.array(sc.actuators.tau_max)
        self.rate = sc.deployment.rate_hz
        self.steps = int(math.floor(sc.simulation.t_final * self.rate + 0.5))
        self.replica = _sampled_replica(self.theorem, sc.flnn, sc.trajectory, self.rate,
                                        self.steps)
        # the replica's samples that fall on the output grid of the continuous run
        stride = self.rate * sc.simulation.dt
        self.stride = int(round(stride)) if abs(stride - round(stride)) < 1e-9 else 0

    def sampled(self, design, x_run: np.ndarray) -> dict:
        """Peak |τ_i| of the sampled loop at ``rate_hz`` (default run) and its largest
        tracking-error difference from the continuous run ``x_run`` on the output grid."""
        from ..design.controller import initial_state

        s0 = initial_state(self.scenario, self.theorem)
        z0 = np.concatenate([[0.0], s0, design.constants(), self.p[:, 0]])
        _, tau, e = self.replica(z0)
        tau, e = np.array(tau), np.array(e)
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(e))
                and np.abs(e).max() < 1e3):
            return {"ok": False, "peak": np.full(2, math.inf), "deviation": math.inf}
        deviation = math.nan
        if self.stride:
            on_grid = e[:, ::self.stride]
            count = min(on_grid.shape[1], x_run.shape[1])
            deviation = float(np.abs(on_grid[:, :count] - x_run[:2, :count]).max())
        return {"ok": True, "peak": np.abs(tau).max(axis=1), "deviation": deviation}

    def signals_of(self, design, S: np.ndarray, r: int, which: str = "run"):
        """x and τ of run ``r`` of the batch ``S`` on the grid ``which`` (run or early)."""
        x, tau = self.maps[which](self.grids[which][None, :], S[r], self.p[:, r],
                                  self.d[:, r], design.constants())
        return np.array(x), np.array(tau)

    def runs(self, design) -> dict:
        """Peak |τ_i| per joint over the default and Monte Carlo runs, and the default run."""
        from ..simulation.simulate import simulate_batch

        self.count += 1
        if self.on_run is not None:
            self.on_run(self.count)
        batches = {}
        for which, scen in (("run", self.scenario), ("early", self.early)):
            try:
                batches[which] = simulate_batch(scenario=scen, controller=self.theorem,
                                                p=self.p, d=self.d, e0=self.e0,
                                                de0=self.de0, design=design,
                                                backend=self.backend)
            except RuntimeError as exc:
                return {"ok": False, "reason": f"the integrator failed: {exc}"}
            if not np.all(np.isfinite(batches[which])):
                return {"ok": False, "reason": "a run failed (the integrator gave up) or diverged"}
        peaks, default = [], None
        for r in range(self.p.shape[1]):
            peak = np.zeros(2)
            for which, S in batches.items():
                x, tau = self.signals_of(design, S, r, which)
                if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(x))):
                    return {"ok": False, "reason": "a run diverged"}
                peak = np.maximum(peak, np.abs(tau).max(axis=1))
                if r == 0 and which == "run":
                    default = (x, tau)
            peaks.append(peak)
        peaks = np.array(peaks)
        x, tau = default
        grid = self.grids["run"]
        late = grid >= 0.5 * grid[-1]
        sampled = self.sampled(design, x)
        return {"ok": True, "peak_default": peaks[0], "peak_all": peaks.max(axis=0),
                "observed_late": float(np.linalg.norm(x[:, late], axis=0).max()),
                "replica_peak": sampled["peak"], "replica_deviation": sampled["deviation"],
                "replica_ok": sampled["ok"]}

    def utilisation(self, peak: np.ndarray) -> float:
        """max_i peak_i/τ_max,i (0 for joints without a limit)."""
        finite = np.isfinite(self.tau_max)
        return float(np.max(peak[finite] / self.tau_max[finite])) if finite.any() else 0.0


def _sampled_replica(theorem: str, flnn, trajectory, rate: float, steps: int):
    """The C library's example loop as one CasADi ``mapaccum``: at t_i = i·h the torque of
    (8) from the state, held over [t_i, t_i + h] while RK4 integrates the arm, then the
    semi-implicit adaptation step z⁺ = z + h(I + hL)⁻¹ż (the library's scheme, written for
    diagonal F and Γ, which is every design tune evaluates). The accumulated state carries
    i, y = (q, q̇), Ŵ, Δ̂, k and the arm p; per step it outputs τ_i and e_i."""
    import casadi as ca

    from ..design.controller import DELTA_SIZE, ConstantsLayout, controller_functions
    from ..model.paper import model_functions
    from ..trajectory import trajectory_function

    fns = controller_functions(theorem, flnn, trajectory)
    n = flnn.neurons
    layout = ConstantsLayout(n)
    nd = DELTA_SIZE if theorem == "thm2" else 0          # Δ̂ is part of Theorem 2's state
    size = 1 + 4 + 2 * n + nd + layout.size + 9
    z = ca.SX.sym("z", size)
    i, y = z[0], z[1:5]
    W = ca.reshape(z[5:5 + 2 * n], n, 2)
    D = z[5 + 2 * n:5 + 2 * n + nd] if nd else ca.SX.zeros(DELTA_SIZE, 1)
    k = z[5 + 2 * n + nd:5 + 2 * n + nd + layout.size]
    p = z[size - 9:]
    K = layout.unpack(k)
    h = 1.0 / rate
    t = i * h
    traj = trajectory_function(trajectory)
    q_d, dq_d, ddq_d, _ = traj(t)
    law = [y[0:2], y[2:4], q_d, dq_d, ddq_d, W, D, k]
    tau = fns.torque(*law)[0]
    dW, dD = fns.adaptation(*law)
    forward = model_functions().forward

    def plant(time, state):
        return ca.vertcat(state[2:4], forward(state[0:2], state[2:4], tau, traj(time)[3], p))

    k1 = plant(t, y)
    k2 = plant(t + h / 2, y + h / 2 * k1)
    k3 = plant(t + h / 2, y + h / 2 * k2)
    k4 = plant(t + h, y + h * k3)
    y_next = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    kappa = K["kappa1"] if theorem == "thm2" else K["kappa"]
    W_next = W + h * dW / ca.repmat(1 + h * kappa * ca.diag(K["F"]), 1, 2)
    parts = [i + 1, y_next, ca.reshape(W_next, 2 * n, 1)]
    if nd:
        parts.append(D + h * dD / (1 + h * K["kappa2"] * ca.diag(K["Gamma"])))
    z_next = ca.vertcat(*parts, k, p)
    step = ca.Function("tune_sampled_step", [z], [z_next, tau, y[0:2] - q_d])
    return step.mapaccum("tune_sampled_loop", steps)


def _thm2_bound(design, eta) -> tuple[float, dict]:
    """The guaranteed limsup ‖x‖ of Theorem 2 in floating point (the search's objective)."""
    from ..certify.certificates import theorem2_numbers

    I = np.eye(2)
    A = np.block([[np.zeros((2, 2)), I], [-design.kp * I, -design.kv * I]])
    Q = -(A.T @ design.P + design.P @ A)
    eq, ep = np.linalg.eigvalsh(Q), np.linalg.eigvalsh(design.P)
    ef, eg = np.linalg.eigvalsh(design.F), np.linalg.eigvalsh(design.Gamma)
    numbers = theorem2_numbers(
        lam_min_Q=float(eq[0]), lam_max_P=float(ep[-1]), lam_min_P=float(ep[0]),
        kappa1=design.kappa1, kappa2=design.kappa2, nu=design.nu,
        lam_max_F_inv=1 / float(ef[0]), lam_min_F_inv=1 / float(ef[-1]),
        lam_max_Gamma_inv=1 / float(eg[0]), lam_min_Gamma_inv=1 / float(eg[-1]),
        W_norm=0.0, Delta=np.array([*eta.eta, 0.0, design.c0]))
    return float(numbers["x_bound"]), numbers


# --------------------------------------------------------------------------- sampled loop
def _sampled_loop(scenario: Scenario, design, theorem: str, rates: list[float],
                  evaluator: _Evaluator, log) -> dict:
    """Generate and compile the C library of ``design``; run its sampled loop at each rate
    and compare it with the continuous loop (:func:`~flnn_sym.simulation.simulate.simulate_batch`'s
    default integrator) at the same instants."""
    import subprocess

    from ..codegen import compile_library, generate_library
    from ..design.controller import controller_functions
    from ..simulation.simulate import simulate_batch

    fns = controller_functions(theorem, scenario.flnn, scenario.trajectory)
    out = {}
    with tempfile.TemporaryDirectory(prefix="flnn_tune_") as tmp:
        lib_dir = Path(tmp) / "lib"
        generate_library(scenario=scenario, out_dir=lib_dir, controllers=(theorem,),
                         design=design, test_vector_count=1)
        lib = compile_library(library_dir=lib_dir, cflags=("-std=c99", "-O2"))
        for rate in rates:
            csv = Path(tmp) / f"run_{rate:g}.csv"
            # a nonzero exit is the example's report of faults (a diverged loop): measured
            proc = subprocess.run([str(lib.example), theorem, str(csv), repr(float(rate))],
                                  check=False, capture_output=True, text=True, timeout=600)
            data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
            if proc.returncode != 0:
                data[:, 1:] = np.nan
            e_c, tau_c = data[:, 1:5].T, data[:, 5:7].T
            fine = replace(scenario, simulation=replace(scenario.simulation, dt=1.0 / rate))
            S = simulate_batch(scenario=fine, controller=theorem, p=evaluator.p[:, :1],
                               d=evaluator.d[:, :1], e0=evaluator.e0[:, :1],
                               de0=evaluator.de0[:, :1], design=design)[0]
            count = min(S.shape[1], data.shape[0])
            ref = fns.outputs.map(count)(data[:count, 0][None, :], S[:, :count],
                                         evaluator.p[:, 0], evaluator.d[:, 0],
                                         design.constants())
            e_ref = np.array(ref[0])
            finite = bool(np.all(np.isfinite(data)))
            deviation = float(np.abs(e_c[:2, :count] - e_ref).max()) if finite else math.inf
            peak = np.abs(tau_c).max(axis=1) if finite else np.full(2, math.inf)
            out[f"{rate:g}"] = {"rate_hz": float(rate), "peak": [float(v) for v in peak],
                                "utilisation": evaluator.utilisation(peak),
                                "deviation": deviation, "finite": finite}
            log(f"tune: sampled loop at {rate:g} Hz: peak |tau| = "
                f"{', '.join(f'{v:.4g}' for v in peak)} N m, max |e_C - e| = "
                f"{deviation:.3g} rad")
    return out


# --------------------------------------------------------------------------- the search
@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` found.

    Parameters
    ----------
    theorem : str
        ``thm2`` or ``thm1``.
    scenario : Scenario
        The scenario tuned.
    tuned : Scenario or None
        The scenario with the tuned design (None when nothing was feasible).
    rows : list of dict
        The paper design and the designs of the Pareto front: parameters, proved bound,
        observed late ‖x‖, ratio, peak torques (continuous and sampled), sampled deviation,
        feasibility.
    summary : dict
        Limits, budget, evaluations, wall time, the goals of the issue as measured, and for
        Theorem 1 the certifiability claim and the set it covers.
    certificate_report : object
        The :class:`flnn_sym.verify.VerifyReport` of ``tuned`` (None until verified).

    Notes
    -----
    :func:`write_tune` writes it.
    """

    theorem: str
    scenario: Scenario
    tuned: Scenario | None
    rows: list
    summary: dict
    certificate_report: object = None

    def as_dict(self) -> dict:
        """Return the result as JSON data (``tune.json``).

        Returns
        -------
        dict
            ``theorem, scenario, summary, rows``.

        Notes
        -----
        Infinite numbers are written as None.
        """
        from ..verify.verdict import jsonable

        def clean(obj):
            if isinstance(obj, float) and not math.isfinite(obj):
                return None
            if isinstance(obj, dict):
                return {k: clean(v) for k, v in obj.items()}
            if isinstance(obj, (list, tuple)):
                return [clean(v) for v in obj]
            if isinstance(obj, np.ndarray):
                return clean(obj.tolist())
            if isinstance(obj, np.floating):
                return clean(float(obj))
            return obj

        return jsonable(clean({"theorem": self.theorem, "scenario": self.scenario.name,
                               "summary": self.summary, "rows": self.rows}))


def _cobyla(objective, constraints, z0: np.ndarray, bounds, maxfun: int,
            rhobeg: float = 1.0) -> None:
    """SciPy's COBYLA on min objective(z) s.t. every constraint(z) >= 0 and the box."""
    from scipy.optimize import minimize

    cons = [{"type": "ineq", "fun": c} for c in constraints]
    for i, (lo, hi) in enumerate(bounds):
        cons.append({"type": "ineq", "fun": lambda z, i=i, lo=lo: z[i] - lo})
        cons.append({"type": "ineq", "fun": lambda z, i=i, hi=hi: hi - z[i]})
    minimize(objective, z0, method="COBYLA", constraints=cons,
             options={"maxiter": max(maxfun, len(z0) + 2), "rhobeg": rhobeg, "tol": 1e-3})


def _pair(values: dict) -> tuple[float, float]:
    return float(values["kp"]), float(values["kv"])


def _search(scenario: Scenario, theorem: str, *, budget: int, evaluator: _Evaluator,
            score, levels: tuple[float, ...], log, gain_pairs: int = 0
            ) -> tuple[list, list]:
    """The Pareto sweep: for each torque level, COBYLA from the best point so far; with
    ``gain_pairs`` > 0, first the search over the gains (:func:`_gain_search`) on
    :data:`GAIN_SHARE` of the budget.

    ``score(design, Q)`` returns the objective (smaller is better) and its details. Returns
    the evaluated points and, per level, the index of the best feasible one."""
    points: list[dict] = []
    paper_values = _paper_values(scenario, theorem)
    names = _names(theorem)

    def fixed_of(gains: tuple[float, float]) -> dict:
        fixed = {"kp": gains[0], "kv": gains[1]}
        if theorem == "thm2":
            fixed["lam_min_Q"] = paper_values["lam_min_Q"]
        return fixed

    def evaluate(z: np.ndarray, gains: tuple[float, float]) -> dict:
        key = (gains, tuple(np.round(np.asarray(z, dtype=float), 12)))
        if key in evaluator.cache:
            return evaluator.cache[key]
        values = _from_unit(theorem, np.asarray(z), fixed_of(gains))
        if not _lyapunov_meaningful(_Q_of(values), gains):
            # the scenario's rule (flnn_sym.scenario.LYAPUNOV_CONDITION_MAX): a tuned.toml
            # with this Q would be refused, so the design is infeasible
            point = {"values": values, "objective": math.inf, "util": math.inf}
            evaluator.cache[key] = point
            points.append(point)
            return point
        design, Q = design_from_parameters(scenario, values, theorem=theorem)
        objective, details = score(design, Q)
        point = {"values": values, "objective": objective, **details, "util": math.inf}
        if math.isfinite(objective) and evaluator.count < budget:
            runs = evaluator.runs(design)
            point["runs"] = runs
            if runs["ok"] and runs["replica_ok"]:
                dev = runs["replica_deviation"]
                point["util"] = max(evaluator.utilisation(runs["peak_all"]),
                                    evaluator.utilisation(runs["replica_peak"]))
                # the deviation limit enters as a utilisation too: dev/tol <= 1
                point["deviation_util"] = dev / SAMPLED_E_TOL if math.isfinite(dev) else 0.0
        elif evaluator.count >= budget:
            point["util"] = math.inf
        evaluator.cache[key] = point
        points.append(point)
        return point

    def search_level(z: np.ndarray, gains: tuple[float, float], level: float, count: int,
                     stage_one: float) -> None:
        """COBYLA at fixed gains within ``count`` evaluations: stage 1 on ``stage_one`` of
        them (Theorem 2), stage 2 restarted on the rest."""
        start_count = evaluator.count

        def objective(zz):
            p = evaluate(zz, gains)
            return math.log(p["objective"]) if math.isfinite(p["objective"]) and \
                p["objective"] > 0 else 50.0

        def constraint(zz):
            p = evaluate(zz, gains)
            return level - p["util"] if math.isfinite(p["util"]) else level - 3.0

        def deviation(zz):
            p = evaluate(zz, gains)
            d = p.get("deviation_util", math.inf)
            return 1.0 - d if math.isfinite(d) else -2.0

        if theorem == "thm2":
            # stage 1: the two dominant parameters, log Γ (the bound falls as 1/√Γ) and
            # log ν (the boundary layer of u_c: what keeps the sampled loop from
            # chattering), with κ₂ and κ₁ tied to their bound-optimal values; stage 2:
            # every parameter
            base = _from_unit(theorem, z, fixed_of(gains))
            lift = _stage_one(scenario, base)
            z1 = np.array([math.log(base["Gamma"]), math.log(base["nu"])])
            bounds1 = [_bounds(theorem)[names.index("Gamma")],
                       _bounds(theorem)[names.index("nu")]]
            _cobyla(lambda y: objective(lift(y)),
                    [lambda y: constraint(lift(y)), lambda y: deviation(lift(y))],
                    z1, bounds1, max(int(count * stage_one), 4), rhobeg=0.7)
            best = _best(points, level, gains)
            z = _to_unit(theorem, points[best]["values"]) if best is not None else z
        # stage 2, restarted from the best point while the budget lasts
        stop = start_count + count
        while evaluator.count < min(stop, budget) - len(z) - 2:
            before = evaluator.count
            _cobyla(objective, [constraint, deviation], z, _bounds(theorem),
                    stop - evaluator.count, rhobeg=0.3 if theorem == "thm2" else 0.7)
            best = _best(points, level, gains)
            z = _to_unit(theorem, points[best]["values"]) if best is not None else z
            if evaluator.count == before:
                break

    def violation(p: dict) -> float:
        return max(p["util"], p.get("deviation_util", math.inf))

    def pair_value(gains: tuple[float, float], per_pair: int) -> tuple[float, float]:
        """Stage 1 at a gain pair, warm-started from the best design so far carried over to
        the pair, or from the scenario's own design at the pair when that start breaks a
        limit; its best log bound (of the least-violating design when none is feasible,
        50 when none ran) and its constraint margin (>= 0: feasible)."""
        if evaluator.count >= budget:
            return 50.0, -2.0                 # the budget is spent: no runs, no proof
        i = _best(points, 1.0)
        start = _to_unit(theorem, _carry(scenario, points[i if i is not None else 0]["values"],
                                          gains))
        if violation(evaluate(start, gains)) > 1.0:
            start = _to_unit(theorem, paper_values)
        search_level(start, gains, 1.0, per_pair, 1.0)
        ran = [p for p in points if _pair(p["values"]) == gains
               and math.isfinite(p["objective"]) and math.isfinite(violation(p))]
        if not ran:
            log(f"tune: gains kp = {gains[0]:g}, kv = {gains[1]:g}: no design ran")
            return 50.0, -2.0
        best = min(ran, key=lambda p: (max(violation(p), 1.0), p["objective"]))
        log(f"tune: gains kp = {gains[0]:g}, kv = {gains[1]:g}: objective "
            f"{best['objective']:.4g} at peak/tau_max {best['util']:.3f}"
            f"{'' if violation(best) <= 1.0 else ' (no feasible design)'} "
            f"({evaluator.count} evaluations, {time.perf_counter() - t_start:.0f} s)")
        return math.log(best["objective"]), 1.0 - violation(best)

    t_start = time.perf_counter()
    paper_gains = _pair(paper_values)
    z_paper = _to_unit(theorem, paper_values)
    paper = evaluate(z_paper, paper_gains)
    best_per_level = []
    z, gains = z_paper, paper_gains
    u0 = paper["util"] if math.isfinite(paper["util"]) else 1.0
    if gain_pairs:
        per_pair = max(int(budget * GAIN_SHARE) // gain_pairs, 4)
        _gain_search(_round_gains(*paper_gains), pairs=gain_pairs,
                     value=lambda g: pair_value(g, per_pair))
        i = _best(points, 1.0)
        if i is not None:
            z, gains = _to_unit(theorem, points[i]["values"]), _pair(points[i]["values"])
    if u0 >= 1.0:
        levels = (1.0,)                       # no headroom to sweep: the limit itself
    per_level = max((budget - evaluator.count) // len(levels), 1)
    for fraction in levels:
        level = u0 + (1.0 - u0) * fraction if u0 < 1.0 else 1.0
        if evaluator.count < budget:
            search_level(z, gains, level, per_level, 2 / 5)
        i = _best(points, level)
        if i is not None:
            best_per_level.append((level, i))
            z, gains = _to_unit(theorem, points[i]["values"]), _pair(points[i]["values"])
            log(f"tune: {theorem} level {level:.3f} tau_max: objective "
                f"{points[i]['objective']:.4g} at peak/tau_max {points[i]['util']:.3f}, "
                f"kp = {gains[0]:g}, kv = {gains[1]:g} ({evaluator.count} evaluations, "
                f"{time.perf_counter() - t_start:.0f} s)")
        else:
            log(f"tune: {theorem} level {level:.3f} tau_max: no feasible design found")
    return points, best_per_level


def _gain_search(start: tuple[float, float], *, pairs: int, value) -> None:
    """COBYLA over (log k_p, log k_v) within :data:`GAIN_RANGES` and the scenario's gain
    condition, on at most ``pairs`` evaluations of ``value(gains) -> (objective,
    margin)`` (margin >= 0: a feasible design at the pair), at gains rounded by
    :func:`_round_gains` (each rounded pair evaluated once)."""
    seen: dict = {}

    def at(y: np.ndarray) -> tuple[float, float]:
        gains = _round_gains(math.exp(float(y[0])), math.exp(float(y[1])))
        if gains not in seen:
            condition = gain_condition(*gains)
            seen[gains] = value(gains) if condition <= GAIN_CONDITION_MAX else (50.0, -2.0)
        return seen[gains]

    def condition_margin(y: np.ndarray) -> float:
        condition = gain_condition(*_round_gains(math.exp(float(y[0])),
                                                 math.exp(float(y[1]))))
        return math.log(GAIN_CONDITION_MAX) - math.log(condition) \
            if math.isfinite(condition) else -10.0

    bounds = [(math.log(lo), math.log(hi)) for lo, hi in GAIN_RANGES.values()]
    _cobyla(lambda y: at(y)[0], [lambda y: at(y)[1], condition_margin],
            np.log(np.array(start)), bounds, pairs, rhobeg=0.7)


def _carry(scenario: Scenario, values: dict, gains: tuple[float, float]) -> dict:
    """``values`` moved to ``gains``: ν, κ₁ times and Γ, F over α = λ_max(P')/λ_max(P),
    P' the Lyapunov matrix of the new gains at the same Q (the gauge of :data:`THM2_RANGES`,
    exact when P' = αP), as the warm start of the search at the new pair."""
    from ..design.lyapunov_design import solve_lyapunov, state_matrices

    Q = _Q_of(values)
    old = solve_lyapunov(state_matrices(_gains_of(scenario, values))[0], Q)
    out = dict(values, kp=gains[0], kv=gains[1])
    new = solve_lyapunov(state_matrices(_gains_of(scenario, out))[0], Q)
    alpha = float(np.linalg.eigvalsh(new)[-1] / np.linalg.eigvalsh(old)[-1])
    out.update(nu=values["nu"] * alpha, kappa1=values["kappa1"] * alpha,
               Gamma=values["Gamma"] / alpha, F=values["F"] / alpha)
    return out


def _front_sample(points: list, count: int) -> list[int]:
    """Up to ``count`` designs of the non-dominated set of the evaluated points (proved bound
    against peak/tau_max, feasible in the replica), spread evenly along it."""
    ok = [i for i, p in enumerate(points) if math.isfinite(p["objective"])
          and p["util"] <= 1.0 and p.get("deviation_util", math.inf) <= 1.0]
    ok.sort(key=lambda i: (points[i]["util"], points[i]["objective"]))
    front, best = [], math.inf
    for i in ok:
        if points[i]["objective"] < best:
            front.append(i)
            best = points[i]["objective"]
    if len(front) <= count:
        return front
    picks = np.unique(np.round(np.linspace(0, len(front) - 1, count)).astype(int))
    return [front[j] for j in picks]


def _best(points: list, level: float, gains: tuple[float, float] | None = None) -> int | None:
    """Index of the feasible point (peak within ``level``, deviation within the limit) with
    the smallest objective, among those at ``gains`` (None: any)."""
    feasible = [i for i, p in enumerate(points) if p["util"] <= level
                and p.get("deviation_util", math.inf) <= 1.0 and math.isfinite(p["objective"])
                and (gains is None or _pair(p["values"]) == gains)]
    return min(feasible, key=lambda j: points[j]["objective"]) if feasible else None


def _stage_one(scenario: Scenario, base: dict):
    """(log Γ, log ν) → the full search coordinates, with κ₂ = λ_Q/P/Γ and
    κ₁ ≥ 1.01·λ_Q/P/F, where λ_Q/P = λ_min(Q)/λ_max(P): the values at which neither term of
    λ₂ = min{λ_min(Q)/λ_max(P), κ₁λ_min(F), κ₂λ_min(Γ)} falls below the first while δ₂'s
    ½κ₂‖Δ‖² is smallest."""
    from ..design.lyapunov_design import solve_lyapunov, state_matrices

    A, _ = state_matrices(_gains_of(scenario, base))

    def lift(y: np.ndarray) -> np.ndarray:
        values = dict(base)
        values["Gamma"] = math.exp(float(y[0]))
        values["nu"] = math.exp(float(y[1]))
        Q = _Q_of(values)
        P = solve_lyapunov(A, Q)
        ratio = float(np.linalg.eigvalsh(Q)[0] / np.linalg.eigvalsh(P)[-1])
        values["kappa2"] = ratio / values["Gamma"]
        values["kappa1"] = max(values["kappa1"], 1.01 * ratio / values["F"])
        return _to_unit("thm2", values)

    return lift


def _thm2_score(eta_of):
    """The proved bound of a design, with the η of its own gains (``eta_of((kp, kv))``)."""
    def score(design, Q):
        bound, numbers = _thm2_bound(design, eta_of((design.kp, design.kv)))
        return bound, {"lam": numbers["lam"], "delta": numbers["delta"]}
    return score


def _eta_proofs(scenario: Scenario, log):
    """η of (23) proved once per gain pair: :func:`flnn_sym.certify.eta_bound.prove_eta` on the
    scenario with those gains (every arm of the box); returns ``eta_of((kp, kv))`` and the dict of
    proofs it fills."""
    from ..certify.eta_bound import prove_eta

    proofs: dict = {}

    def eta_of(gains: tuple[float, float]):
        if gains not in proofs:
            t0 = time.perf_counter()
            at = replace(scenario, gains=Gains(kp=gains[0], kv=gains[1]))
            proofs[gains] = prove_eta(at, arms="box")
            log(f"tune: eta proved at kp = {gains[0]:g}, kv = {gains[1]:g}: "
                f"{', '.join(f'{v:.4g}' for v in proofs[gains].eta)} "
                f"({time.perf_counter() - t0:.1f} s)")
        return proofs[gains]

    return eta_of, proofs


def _binding(points: list, tau_max: np.ndarray, rate: float) -> TuneError:
    """The error naming the limit that binds for the least-violating design evaluated."""
    ok = [p for p in points if p.get("runs", {}).get("ok")]
    if not ok:
        return TuneError("actuators.tau_max", "tune: infeasible: no design of the searched "
                                              "range could be simulated to the end")

    def ratios(peak) -> list[float]:
        return [float(peak[i] / tau_max[i]) if math.isfinite(tau_max[i]) else 0.0
                for i in range(2)]

    def violations(p: dict) -> dict:
        runs = p["runs"]
        out = {f"continuous:{i}": r for i, r in enumerate(ratios(runs["peak_all"]))}
        out.update({f"sampled:{i}": r for i, r in enumerate(ratios(runs["replica_peak"]))})
        dev = runs["replica_deviation"]
        out["deviation"] = dev / SAMPLED_E_TOL if math.isfinite(dev) else 0.0
        if not runs["replica_ok"]:
            out["deviation"] = math.inf
        return out

    best = min(ok, key=lambda p: max(violations(p).values()))
    v = violations(best)
    key = max(v, key=v.get)
    runs = best["runs"]
    count = f"the {len(points)} designs evaluated"
    if key == "deviation":
        what = "diverges" if not runs["replica_ok"] else \
            f"leaves the continuous loop by {runs['replica_deviation']:.3g} rad > " \
            f"{SAMPLED_E_TOL:g} rad"
        return TuneError("deployment.rate_hz",
                         f"tune: infeasible: the binding limit is deployment.rate_hz = "
                         f"{rate:g} Hz: the sampled loop of the least-violating of {count} "
                         f"{what}")
    kind, j = key.split(":")
    j = int(j)
    peak = runs["peak_all"][j] if kind == "continuous" else runs["replica_peak"][j]
    where = "over the default and Monte Carlo runs" if kind == "continuous" else \
        f"in the sampled loop at {rate:g} Hz"
    return TuneError(f"actuators.tau_max[{j}]",
                     f"tune: infeasible: the binding limit is actuators.tau_max[{j}] = "
                     f"{tau_max[j]:g} N m (joint {j + 1}): the least-violating of {count} "
                     f"peaks at |tau_{j + 1}| = {peak:.4g} N m {where}")


def _rates(scenario: Scenario, factors: tuple[float, ...]) -> list[float]:
    base = scenario.deployment.rate_hz
    return sorted({float(f * base) for f in (*factors, 1.0)
                   if f * base * scenario.simulation.t_final <= 1e7 and f * base >= 1})


def _row(label: str, point: dict, *, sampled: dict | None, rate: float,
         tau_max: np.ndarray) -> dict:
    runs = point.get("runs", {})
    bound = point["objective"]
    observed = runs.get("observed_late", math.nan)
    main = (sampled or {}).get(f"{rate:g}", {})
    return {"design": label, "parameters": point["values"], "guaranteed_x_bound": bound,
            "observed_late_x": observed,
            "ratio": bound / observed if observed and math.isfinite(observed) else None,
            "peak_tau_default": [float(v) for v in runs.get("peak_default", [math.inf] * 2)],
            "peak_tau_continuous": [float(v) for v in runs.get("peak_all", [math.inf] * 2)],
            "utilisation_continuous": point["util"],
            "sampled": sampled or {},
            "peak_tau_sampled": main.get("peak"), "sampled_deviation": main.get("deviation"),
            "feasible": bool(point["util"] <= 1.0 and main
                             and main["utilisation"] <= 1.0
                             and main["deviation"] <= SAMPLED_E_TOL),
            "lam": point.get("lam"), "delta": point.get("delta"),
            "lowest_closure_ratio": point.get("lowest_closure_ratio"),
            "closure_impossible": point.get("closure_impossible")}


def _region_ratio(design, certificate, scenario: Scenario) -> float:
    """How far {V <= max(V(0), δ/λ)} of the default run reaches, in units of x_box."""
    from ..certify.closure import closure_extent, exact_level

    x0 = np.array([*scenario.initial.e, *scenario.initial.de])
    level = max(exact_level(x0=x0, P=certificate.P, W_tilde0=certificate.W, F=certificate.F,
                            Delta_tilde0=certificate.Delta - np.array(
                                scenario.theorem2.Delta0), Gamma=certificate.Gamma,
                            delta=certificate.delta, lam=certificate.lam))
    return float(closure_extent(P=certificate.P, level=level,
                                x_box=np.array(scenario.verify.x_box))["ratio"])


@reports_to_log
def tune(*, scenario: Scenario, theorem: str = "thm2", budget: int = DEFAULT_BUDGET,
         monte_carlo: int = DEFAULT_MONTE_CARLO, seed: int = 0, verify_tuned: bool = True,
         levels: tuple[float, ...] = LEVELS, rate_factors: tuple[float, ...] = RATE_FACTORS,
         front_designs: int = FRONT_DESIGNS, search_gains: bool = False,
         gain_pairs: int = GAIN_PAIRS, log=print) -> TuneResult:
    """Search the free parameters of a theorem for the best proved design within the limits.

    Parameters
    ----------
    scenario : Scenario
        The arm, the gains, the limits (``actuators.tau_max``, ``deployment.rate_hz``).
    theorem : str
        ``thm2`` (minimise the proved guaranteed limsup ‖x‖) or ``thm1`` (the
        certifiability of the designs in the range).
    budget : int
        Design evaluations of the optimiser (each one batch of closed-loop runs).
    monte_carlo : int
        Monte Carlo runs constrained with the default run (seeded, from ``[verify]``).
    seed : int
        Root seed of the Monte Carlo draws.
    verify_tuned : bool
        Verify the tuned scenario with :func:`flnn_sym.verify.verify` (for
        ``certificate.json``).
    levels : tuple of float
        Torque levels of the Pareto sweep, fractions of ``tau_max`` (:data:`LEVELS`).
    rate_factors : tuple of float
        Sample rates of the sampled-loop check, times ``rate_hz`` (:data:`RATE_FACTORS`;
        ``rate_hz`` itself is always included).
    front_designs : int
        Designs of the evaluated points' Pareto front also run as C (:data:`FRONT_DESIGNS`).
    search_gains : bool
        Also search k_p and k_v (Theorem 2 only) in :data:`GAIN_RANGES`: COBYLA over the
        gains on :data:`GAIN_SHARE` of the budget, each pair an inner search over (Γ, ν)
        with η proved at that pair; then the sweep from the best pair.
    gain_pairs : int
        Gain pairs the gain search evaluates (:data:`GAIN_PAIRS`; at least 4).
    log : callable
        Receives progress lines, and the progress of the design search and of every proof
        (:mod:`flnn_sym.progress`).

    Returns
    -------
    TuneResult
        The front, the tuned scenario and its verification.

    Raises
    ------
    TuneError
        When no design meets the limits (the message names the binding one).
    ValueError
        When ``search_gains`` is asked for Theorem 1 (its residual bound b would have to be
        computed again at every gain pair), or ``gain_pairs`` < 4.

    Notes
    -----
    See the module docstring for the method; every number of the result is measured or
    proved on this scenario, nothing is extrapolated.
    """
    if search_gains and theorem != "thm2":
        raise ValueError("search_gains: the gains are searched for Theorem 2 only")
    if search_gains and gain_pairs < 4:
        raise ValueError(f"gain_pairs must be at least 4 (COBYLA in two variables), got "
                         f"{gain_pairs}")
    start = time.perf_counter()
    tau_max = np.array(scenario.actuators.tau_max)
    rate = scenario.deployment.rate_hz
    evaluator = _Evaluator(scenario=scenario, theorem=theorem, monte_carlo=monte_carlo,
                           seed=seed)
    if theorem == "thm2":
        eta_of, proofs = _eta_proofs(scenario, log)
        score = _thm2_score(eta_of)
        claim = None
    else:
        score, claim = _thm1_score(scenario, log)
    with Progress("tune: design search", log=log,
                  measure=f"of {budget} design evaluations") as progress:
        evaluator.on_run = lambda count: progress.update(count / budget)
        points, front = _search(scenario, theorem, budget=budget, evaluator=evaluator,
                                score=score, levels=tuple(levels), log=log,
                                gain_pairs=gain_pairs if search_gains else 0)
        evaluator.on_run = None
    if not front:
        error = _binding(points, tau_max, rate)
        if claim is not None:
            c = claim(points)
            log(f"tune: thm1 certifiability of the designs evaluated: {c}")
            error = TuneError(error.limit, f"{error}; Theorem 1: {c['not_certifiable']} of "
                                           f"the {c['designs_evaluated']} designs evaluated "
                                           f"are proved not certifiable at every box scale "
                                           f"(least region/box {c['lowest_ratio']:.3g})")
        raise error
    rates = _rates(scenario, tuple(rate_factors))
    chosen = sorted({i for _, i in front} | set(_front_sample(points, front_designs)),
                    key=lambda i: points[i]["objective"])

    def sampled_of(i: int) -> dict:
        design, _ = design_from_parameters(scenario, points[i]["values"], theorem=theorem)
        return _sampled_loop(scenario, design, theorem, rates, evaluator, log)

    paper_sampled = sampled_of(0)
    rows = [_row("paper", points[0], sampled=paper_sampled, rate=rate, tau_max=tau_max)]
    for n, i in enumerate(chosen):
        level = max((lv for lv, j in front if j == i), default=None)
        label = f"tuned {n + 1} (peak <= {level:.3f} tau_max)" if level is not None else \
            f"front {n + 1} (peak {points[i]['util']:.3f} tau_max)"
        rows.append(_row(label, points[i],
                         sampled=paper_sampled if i == 0 else sampled_of(i), rate=rate,
                         tau_max=tau_max))
    feasible = [r for r in rows if r["feasible"]]
    if not feasible:
        worst = rows[1] if len(rows) > 1 else rows[0]
        main = worst["sampled"].get(f"{rate:g}", {})
        if main and main["utilisation"] > 1:
            j = int(np.argmax(np.array(main["peak"]) / tau_max))
            raise TuneError(f"actuators.tau_max[{j}]",
                            f"tune: infeasible: the binding limit is actuators.tau_max[{j}] = "
                            f"{tau_max[j]:g} N m: the sampled loop at deployment.rate_hz = "
                            f"{rate:g} Hz peaks at {main['peak'][j]:.4g} N m for every front "
                            f"design")
        if main and main["deviation"] > SAMPLED_E_TOL:
            raise TuneError("deployment.rate_hz",
                            f"tune: infeasible: the binding limit is deployment.rate_hz = "
                            f"{rate:g} Hz: the sampled loop leaves the continuous one by "
                            f"{main['deviation']:.3g} rad > {SAMPLED_E_TOL:g} rad")
        raise _binding(points, tau_max, rate)
    best = min(feasible, key=lambda r: r["guaranteed_x_bound"]
               if theorem == "thm2" else r["lowest_closure_ratio"])
    tuned = tuned_scenario(scenario, best["parameters"], theorem=theorem)
    summary = {"theorem": theorem, "tau_max": [float(v) for v in tau_max],
               "rate_hz": rate, "rates": rates, "budget": budget,
               "evaluations": evaluator.count, "monte_carlo": monte_carlo, "seed": seed,
               "levels": list(levels), "sampled_e_tol": SAMPLED_E_TOL, "peak_dt": PEAK_DT,
               "searched_range": {k: list(v) for k, v in _ranges(theorem).items()}
               | ({k: list(v) for k, v in GAIN_RANGES.items()} if search_gains else {}),
               "optimiser": "scipy.optimize.minimize(method='COBYLA') per torque level, "
                            "warm-started, constraint peak|tau|/tau_max <= level"
                            + ("; first COBYLA over (log kp, log kv), each pair COBYLA "
                               "over (log Gamma, log nu) at level 1" if search_gains else ""),
               "search_gains": search_gains,
               "gain_pairs": gain_pairs if search_gains else 0,
               "gains": {"kp": tuned.gains.kp, "kv": tuned.gains.kv},
               "tuned": best["design"]}
    report = None
    if theorem == "thm2":
        from ..certify.certificates import theorem2_certificate
        from ..design.controller import controller_design

        design = controller_design(tuned)
        eta = eta_of((tuned.gains.kp, tuned.gains.kv))
        cert = theorem2_certificate(design=design, Q=tuned.matrix("theorem1.Q"), fit=eta,
                                    label="tuned")
        region = _region_ratio(design, cert, tuned)
        paper_row = rows[0]
        summary.update({
            "eta": [float(v) for v in eta.eta],
            "eta_proofs": [{"kp": g[0], "kv": g[1], "eta": [float(v) for v in e.eta]}
                           for g, e in proofs.items()],
            "certificate": {"lam": cert.lam, "delta": cert.delta, "x_bound": cert.x_bound,
                            "lam_min_P": cert.lam_min_P},
            "region_over_x_box": region,
            "goals": {
                "x_bound_le_1": bool(cert.x_bound <= 1.0),
                "closure_box_le_4": bool(region <= 4.0),
                "peak_le_tau_max_continuous": bool(best["utilisation_continuous"] <= 1.0),
                "peak_le_tau_max_sampled": bool(
                    best["sampled"][f"{rate:g}"]["utilisation"] <= 1.0),
                "ratio": best["ratio"], "paper_ratio": paper_row["ratio"]}})
    else:
        summary["certifiability"] = claim(points)
    if verify_tuned:
        from ..verify import verify

        log(f"tune: verifying {tuned.name} ({theorem}) independently")
        report = verify(scenario=tuned, controllers=(theorem,), tighten=False, workers=1,
                        log=log)
        summary["verify"] = {"exit_code": report.exit_code,
                             "summary": report.summary_lines()[-1]}
    summary["wall_s"] = time.perf_counter() - start
    return TuneResult(theorem=theorem, scenario=scenario, tuned=tuned, rows=rows,
                      summary=summary, certificate_report=report)


# --------------------------------------------------------------------------- Theorem 1
def _thm1_score(scenario: Scenario, log):
    """The closure lower bound of :mod:`flnn_sym.certify.certifiability` per design (b computed once
    per box scale: it does not depend on the design), and the claim over the designs."""
    from ..certify.certifiability import closure_lower_bound
    from ..design.controller import controller_design
    from ..verify.pipeline import residual_bounds

    base = controller_design(scenario)
    t0 = time.perf_counter()
    scales = residual_bounds(scenario, base)
    log(f"tune: thm1 residual lower bounds b = "
        f"{', '.join(f'{b.b:.4g}' for _, _, b in scales)} at box scales "
        f"{', '.join(f'{s:g}' for s, _, _ in scales)} ({time.perf_counter() - t0:.1f} s)")

    def score(design, Q):
        rows = [closure_lower_bound(bound, design=design, Q=Q, x_box=box)
                for _, box, bound in scales]
        lowest = min(r.ratio for r in rows)
        return lowest, {"lowest_closure_ratio": lowest,
                        "closure_impossible": all(r.closes_impossible for r in rows)}

    def claim(points: list) -> dict:
        evaluated = [p for p in points if p.get("closure_impossible") is not None]
        impossible = [p for p in evaluated if p["closure_impossible"]]
        return {"designs_evaluated": len(evaluated), "not_certifiable": len(impossible),
                "all_not_certifiable": len(impossible) == len(evaluated),
                "lowest_ratio": min((p["lowest_closure_ratio"] for p in evaluated),
                                    default=None),
                "b": [b.b for _, _, b in scales],
                "scales": [s for s, _, _ in scales],
                "covers": "exactly the designs evaluated (their parameters are in rows and "
                          "tune.json), each at every box scale; nothing is claimed between "
                          "them",
                "method": "flnn_sym.certify.certifiability: LP dual on samples of S re-evaluated "
                          "in "
                          "interval arithmetic (every W), closure lower bound over every "
                          "gamma (exact)"}

    return score, claim


# --------------------------------------------------------------------------- output
def _fmt(v, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt(x, digits) for x in v) + ")"
    return f"{v:.{digits}g}"


def _markdown(result: TuneResult) -> str:
    s = result.summary
    rate = f"{s['rate_hz']:g}"
    lines = [f"# flnn-sym tune: {result.scenario.name}, {result.theorem}", "",
             f"Limits: tau_max = {_fmt(s['tau_max'])} N m, rate {rate} Hz; budget "
             f"{s['budget']} evaluations ({s['evaluations']} used), {s['monte_carlo']} Monte "
             f"Carlo runs (seed {s['seed']}), {s['wall_s']:.0f} s.", "",
             f"| design | k_p, k_v | guaranteed limsup ‖x‖ | observed late ‖x‖ | ratio | "
             f"peak τ continuous [N m] | peak τ sampled at {rate} Hz [N m] | max "
             f"\\|e_C − e\\| at {rate} Hz [rad] | feasible |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in result.rows:
        bound = r["guaranteed_x_bound"] if result.theorem == "thm2" else None
        gains = (r["parameters"]["kp"], r["parameters"]["kv"])
        lines.append(f"| {r['design']} | {_fmt(gains)} | {_fmt(bound)} | "
                     f"{_fmt(r['observed_late_x'], 3)} | "
                     f"{_fmt(r['ratio'], 3) if bound is not None else '—'} | "
                     f"{_fmt(r['peak_tau_continuous'])} | {_fmt(r['peak_tau_sampled'])} | "
                     f"{_fmt(r['sampled_deviation'], 3)} | {'yes' if r['feasible'] else 'no'} |")
    lines.append("")
    if result.theorem == "thm2" and "goals" in s:
        g = s["goals"]
        lines += [f"Tuned: {s['tuned']}, k_p = {s['gains']['kp']:g}, k_v = "
                  f"{s['gains']['kv']:g}; proved guaranteed limsup ‖x‖ = "
                  f"{s['certificate']['x_bound']:.4g} rad (λ₂ = {s['certificate']['lam']:.4g}, "
                  f"δ₂ = {s['certificate']['delta']:.4g}); η proved for every x, so closure "
                  f"holds; the region V ≤ max(V(0), δ/λ) reaches "
                  f"{s['region_over_x_box']:.3g} × x_box.", "",
                  f"Goals: limsup ‖x‖ ≤ 1 rad: {'met' if g['x_bound_le_1'] else 'not met'}; "
                  f"region within 4 × x_box: {'met' if g['closure_box_le_4'] else 'not met'}; "
                  f"peak ≤ tau_max (continuous, default + Monte Carlo): "
                  f"{'met' if g['peak_le_tau_max_continuous'] else 'not met'}; at {rate} Hz: "
                  f"{'met' if g['peak_le_tau_max_sampled'] else 'not met'}; "
                  f"guaranteed/observed {_fmt(g['ratio'], 3)} (paper design "
                  f"{_fmt(g['paper_ratio'], 3)}).", ""]
    if result.theorem == "thm1":
        c = s["certifiability"]
        lines += [f"Theorem 1: {c['not_certifiable']} of the {c['designs_evaluated']} designs "
                  f"evaluated are proved not certifiable at every box scale "
                  f"({', '.join(f'{v:g}' for v in c['scales'])} × x_box); lowest region/box "
                  f"ratio {_fmt(c['lowest_ratio'], 3)}. The claim covers {c['covers']}.", ""]
    if "verify" in s:
        lines += [f"Verification of tuned.toml: {s['verify']['summary']}.", ""]
    return "\n".join(lines)


def pareto_figure(result: TuneResult, path: Path) -> None:
    """Draw the Pareto figure of a Theorem 2 run: proved bound against peak torque.

    Parameters
    ----------
    result : TuneResult
        The run (only ``rows``, ``summary`` and ``scenario.name`` are read).
    path : Path
        The PNG file to write.

    Returns
    -------
    None
        The figure is written atomically; the same rows give the same bytes.

    Notes
    -----
    One curve for the continuous runs and one per sample rate of the C loop, both axes
    logarithmic, tau_max as a dashed line.
    """
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files import write_bytes

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    rows = sorted(result.rows, key=lambda r: r["guaranteed_x_bound"])
    ys = [r["guaranteed_x_bound"] for r in rows]
    ax.plot([max(r["peak_tau_continuous"]) for r in rows], ys, "k-o",
            label="continuous (default + Monte Carlo)")
    for key in sorted(result.rows[0]["sampled"], key=float):
        xs = [max(r["sampled"][key]["peak"]) for r in rows]
        ax.plot(xs, ys, "-s", label=f"sampled C loop (default run), {key} Hz")
    limit = max(result.summary["tau_max"])
    if math.isfinite(limit):
        ax.axvline(limit, color="grey", ls="--", label="tau_max")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("peak |τ| [N m]")
    ax.set_ylabel("proved guaranteed limsup ‖x‖")
    ax.set_title(f"{result.scenario.name}: Theorem 2 designs (Pareto front)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    write_bytes(path, buffer.getvalue())


def write_tune(result: TuneResult, *, out_dir: str | Path) -> list[Path]:
    """Write ``tuned.toml``, ``certificate.json``, ``tune.json``, ``tune.md`` and the figure.

    Parameters
    ----------
    result : TuneResult
        From :func:`tune`.
    out_dir : str or Path
        Output directory (created).

    Returns
    -------
    list of Path
        The files written.

    Notes
    -----
    ``certificate.json`` is :func:`flnn_sym.verify.write_certificate` of the tuned
    scenario's verification; ``flnn-sym check-certificate`` re-checks it.
    """
    from ..files import json_text, write_text
    from ..scenario import scenario_to_toml

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [write_text(out / "tuned.toml", scenario_to_toml(result.tuned)),
             write_text(out / "tune.json", json_text(result.as_dict())),
             write_text(out / "tune.md", _markdown(result))]
    if result.certificate_report is not None:
        from ..verify import write_certificate

        files.append(write_certificate(result.certificate_report, result.tuned, out_dir=out))
    if result.theorem == "thm2":
        (out / "figures").mkdir(exist_ok=True)
        pareto_figure(result, out / "figures" / "pareto.png")
        files.append(out / "figures" / "pareto.png")
    return files


def bench_iteration(*, scenario: Scenario, theorem: str = "thm2",
                    monte_carlo: int = DEFAULT_MONTE_CARLO, repeats: int = 3) -> dict:
    """Time one design evaluation of the search (``flnn-sym bench``'s ``tune_iteration``).

    Parameters
    ----------
    scenario : Scenario
        The scenario (the default one for the reported numbers).
    theorem : str
        ``thm2`` or ``thm1``.
    monte_carlo : int
        Monte Carlo runs of the batch (the search's default).
    repeats : int
        Repeats of each; the median is reported.

    Returns
    -------
    dict
        ``name, value, unit, baseline, baseline_value, ratio, runs, backend``, and
        ``same_peaks``: whether both evaluations found the same peak torques (to 1e-6
        relative).

    Notes
    -----
    One evaluation is what the optimiser pays per design: the batch of the default run and
    the Monte Carlo runs over the horizon and over the 1 ms early window, their torques and
    the sampled-loop replica at ``rate_hz``. The baseline is the same evaluation of the
    same design with the batch through CVODES (``backend="cvodes"``), in the same process;
    both are warmed up first.
    """
    import statistics

    design, _ = design_from_parameters(scenario, _paper_values(scenario, theorem),
                                       theorem=theorem)
    timings, peaks = {}, {}
    for backend in ("auto", "cvodes"):
        evaluator = _Evaluator(scenario=scenario, theorem=theorem, monte_carlo=monte_carlo,
                               seed=0, backend=backend)
        out = evaluator.runs(design)                 # warm-up: builds the integrators
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            out = evaluator.runs(design)
            times.append(time.perf_counter() - start)
        timings[backend] = statistics.median(times)
        peaks[backend] = np.asarray(out.get("peak_all", [math.nan, math.nan]), dtype=float)
    same = bool(np.allclose(peaks["auto"], peaks["cvodes"], rtol=1e-6, atol=0.0))
    return {"name": "tune_iteration", "value": timings["auto"], "unit": "s",
            "baseline": "the same design evaluation with the batch through CVODES",
            "baseline_value": timings["cvodes"], "ratio": timings["cvodes"] / timings["auto"],
            "runs": repeats, "batch_runs": 1 + monte_carlo, "same_peaks": same}
