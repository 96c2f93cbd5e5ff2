"""How ``flnn-sym tune`` measures a design: its closed-loop runs and its sampled loop.

:class:`_Evaluator` runs a design's default run and seeded Monte Carlo runs (drawn from the
scenario's ``[verify]`` ranges) in one batch, over the horizon and over an early window on a
fine grid (:data:`PEAK_DT`, :data:`EARLY_T`), and returns the peak torques; it also runs a
CasADi replica of the generated C library's sampled loop at ``rate_hz``
(:func:`_sampled_replica`). :func:`_sampled_loop` generates and compiles the C library of a
design and runs its own example loop at several rates against the continuous loop.
"""

from __future__ import annotations

import math
import subprocess
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import casadi as ca
import numpy as np

from ..codegen import compile_library, generate_library
from ..design.controller import (
    DELTA_SIZE,
    ConstantsLayout,
    controller_functions,
    initial_state,
)
from ..model.paper import model_functions
from ..scenario import Scenario
from ..simulation.simulate import simulate_batch
from ..trajectory import trajectory_function
from ..verify import draw_runs

__all__ = ["SAMPLED_E_TOL", "PEAK_DT", "EARLY_T"]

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


def _sampled_loop(scenario: Scenario, design, theorem: str, rates: list[float],
                  evaluator: _Evaluator, log) -> dict:
    """Generate and compile the C library of ``design``; run its sampled loop at each rate
    and compare it with the continuous loop (:func:`~flnn_sym.simulation.simulate.simulate_batch`'s
    default integrator) at the same instants."""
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


