"""The runs a verification checks: their draws, the closed loop, CVODES on the output grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..design.controller import ControllerDesign, initial_state
from ..scenario import PARAM_NAMES, Scenario
from ..simulation.closed_loop import ClosedLoop, closed_loop_integrator

__all__ = ["RunSpec", "RunData", "closed_loop", "integrate", "x_of", "default_spec"]


@dataclass(frozen=True)
class RunSpec:
    """One run: initial error, true arm, disturbance amplitudes.

    Parameters
    ----------
    index : int
        −1 for the scenario's own run, 0… for Monte Carlo runs.
    e0, de0 : (2,) ndarray
        Initial error. [rad], [rad/s]
    p : (9,) ndarray
        True arm.
    d : (2,) ndarray
        Disturbance amplitudes (τ_d = d ∘ τ_d(t)).

    Notes
    -----
    Drawn by :func:`flnn_sym.verify.draw_runs` (one child seed each).
    """

    index: int
    e0: np.ndarray
    de0: np.ndarray
    p: np.ndarray
    d: np.ndarray

    def as_dict(self) -> dict:
        """Return the run's draws as a JSON-ready dict.

        Returns
        -------
        dict
            ``index, e0, de0, arm (varying parameters), d``.

        Notes
        -----
        All arm parameters are listed; the fixed ones equal the box's.
        """
        return {"index": self.index, "e0": [float(v) for v in self.e0],
                "de0": [float(v) for v in self.de0],
                "arm": {n: float(v) for n, v in zip(PARAM_NAMES, self.p, strict=True)},
                "d": [float(v) for v in self.d]}


@dataclass(frozen=True)
class RunData:
    """A closed-loop trajectory on the output grid (possibly cut short).

    Parameters
    ----------
    spec : RunSpec
        The run.
    t : (T,) ndarray
        Sample times. [s]
    s : (n, T) ndarray
        Augmented states.
    failure : str
        Empty when the run reached t_final; otherwise why it stopped (the samples up to the
        last good one are kept).

    Notes
    -----
    Produced by :func:`integrate`.
    """

    spec: RunSpec
    t: np.ndarray
    s: np.ndarray
    failure: str = ""


def closed_loop(controller: str, flnn, trajectory, *,
                flip_weight_sign: bool = False) -> ClosedLoop:
    """The closed loop of ``controller``, optionally with a broken weight law.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2`` (a :class:`flnn_sym.design.theorem.Theorem`).
    flnn : FLNNConfig
        The network.
    trajectory : Trajectory
        q_d(t), τ_d(t).
    flip_weight_sign : bool
        Replace the weight law (12)/(26) Ŵ̇ = Fφxᵀ PB − κFŴ by Ŵ̇ = −Fφxᵀ PB − κFŴ (the
        fault ``weight_sign``).

    Returns
    -------
    ClosedLoop
        :class:`flnn_sym.simulation.closed_loop.ClosedLoop` (its ``rhs`` has the Ŵ rows −Ŵ̇ − 2κ
        vec(FŴ)
        for the fault).

    Notes
    -----
    A value: equal arguments give equal loops, which share every cached function.
    """
    return ClosedLoop(controller, flnn, trajectory, flip_weight_sign)


def _key(values) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(values, dtype=float).ravel())


def integrator(fn: ClosedLoop, k, p, d, dt: float, samples: int, rtol: float, atol: float):
    """The shared CVODES integrator of ``fn`` with (k, p, d) built in (cached by value)."""
    return closed_loop_integrator(fn, dt=dt, samples=samples, rtol=rtol, atol=atol, k=_key(k),
                                  pd=_key(np.concatenate([np.ravel(p), np.ravel(d)])))


def x_of(scenario: Scenario, t: np.ndarray, s: np.ndarray) -> np.ndarray:
    """x = [e; ė] of augmented states ``s`` at times ``t``.

    Parameters
    ----------
    scenario : Scenario
        Supplies q_d(t).
    t : (T,) ndarray
        Times. [s]
    s : (n, T) ndarray
        Augmented states.

    Returns
    -------
    (4, T) ndarray
        The tracking error.

    Notes
    -----
    q_d and q̇_d come from :func:`flnn_sym.trajectory.trajectory_function`.
    """
    from ..trajectory import trajectory_function

    traj = trajectory_function(scenario.trajectory).map(t.size)
    q_d, dq_d, _, _ = (np.array(v) for v in traj(t.reshape(1, -1)))
    return np.vstack([s[0:2] - q_d, s[2:4] - dq_d])


def default_spec(scenario: Scenario, d_scale: float = 1.0) -> RunSpec:
    """The scenario's own run (index −1), its disturbance scaled by ``d_scale``.

    Parameters
    ----------
    scenario : Scenario
        Initial error and true arm.
    d_scale : float
        Both disturbance amplitudes.

    Returns
    -------
    RunSpec
        The run.

    Notes
    -----
    The fault ``disturbance`` scales d beyond the range the certificate covers.
    """
    return RunSpec(index=-1, e0=np.array(scenario.initial.e),
                   de0=np.array(scenario.initial.de), p=scenario.robot_true.vector(),
                   d=np.ones(2) * d_scale)


def integrate(*, fn: ClosedLoop, scenario: Scenario, design: ControllerDesign,
              spec: RunSpec) -> RunData:
    """Integrate the closed loop ``fn`` with CVODES on the scenario's output grid.

    Parameters
    ----------
    fn : ClosedLoop
        The closed loop (possibly broken, :func:`closed_loop`).
    scenario : Scenario
        Trajectory, horizon, tolerances, ``x_max``.
    design : ControllerDesign
        The constants ``k``.
    spec : RunSpec
        Initial error, arm, disturbance.

    Returns
    -------
    RunData
        The samples; a run that fails or whose ‖x‖ passes ``x_max`` is cut at its last good
        sample and says why.

    Notes
    -----
    The integrator of :func:`flnn_sym.simulation.simulate.simulate` (the one builder,
    :func:`flnn_sym.simulation.closed_loop.closed_loop_integrator`: CVODES BDF, the constants, arm
    and
    disturbance folded into the right-hand side, one call over the whole grid), so the sound
    closed loop reproduces ``simulate``; after a failure the run is re-integrated sample by
    sample to find the last good one.
    """
    sim = scenario.simulation
    n_steps = int(round(sim.t_final / sim.dt))
    grid = np.linspace(0.0, n_steps * sim.dt, n_steps + 1)
    k = design.constants()
    s0 = initial_state(scenario, fn.controller, e0=spec.e0, de0=spec.de0)
    integ = integrator(fn, k, spec.p, spec.d, sim.dt, n_steps, sim.rtol, sim.atol)
    try:
        xf = np.array(integ(x0=s0, p=0.0)["xf"])
        s = np.hstack([s0.reshape(-1, 1), xf])
        ok = np.all(np.isfinite(s), axis=0)
        if ok.all():
            ok = np.linalg.norm(x_of(scenario, grid, s), axis=0) <= sim.x_max
        if ok.all():
            return RunData(spec=spec, t=grid, s=s)
    except RuntimeError:
        pass
    return _step_by_step(fn, scenario, k, spec, grid, s0)


def _step_by_step(fn, scenario, k, spec, grid, s0) -> RunData:
    """Re-integrate a failed run one sample at a time, up to its last good sample."""
    sim = scenario.simulation
    step = integrator(fn, k, spec.p, spec.d, sim.dt, 1, sim.rtol, sim.atol)
    states, reason = [s0], ""
    for i in range(grid.size - 1):
        try:
            nxt = np.array(step(x0=states[-1], p=grid[i])["xf"]).ravel()
        except RuntimeError:
            reason = f"CVODES gave up after t = {grid[i]:.4f} s"
            break
        if not np.all(np.isfinite(nxt)):
            reason = f"the state became non-finite after t = {grid[i]:.4f} s"
            break
        x_next = x_of(scenario, grid[i + 1:i + 2], nxt.reshape(-1, 1))
        if np.linalg.norm(x_next) > sim.x_max:
            reason = f"‖x‖ passed x_max = {sim.x_max:g} at t = {grid[i + 1]:.4f} s"
            break
        states.append(nxt)
    s = np.column_stack(states)
    return RunData(spec=spec, t=grid[:s.shape[1]], s=s, failure=reason)
