"""The rules of a run's settings: the horizon, the grid, the tolerances, memory, q_d and τ_d.

:func:`check_simulation` is the one rule set of a ``[simulation]`` section and of the
overrides ``simulate`` is given; :func:`run_bytes` is the memory one run's stored samples
take. The scenario parser also checks that the samples fit within
:data:`~flnn_sym.scenario.limits.MAX_RUN_BYTES` and that q_d, q̇_d, q̈_d and τ_d stay finite on
the horizon.
"""

from __future__ import annotations

import math

import numpy as np

from .limits import (
    MAX_ATOL,
    MAX_MAGNITUDE,
    MAX_RUN_BYTES,
    MAX_SAMPLES,
    MAX_T_FINAL,
    MIN_ATOL,
    MIN_DT,
    RTOL_RANGE,
    TRAJECTORY_CHECK_TIMES,
    ScenarioError,
)
from .schema import SimulationConfig, Trajectory

__all__ = ["run_bytes", "check_simulation"]

def run_bytes(neurons: int, samples: int, joints: int = 2) -> int:
    """Memory the stored samples of one run of the largest closed loop take.

    Parameters
    ----------
    neurons : int
        N, the FLNN's neurons.
    samples : int
        Output samples of the run (t_final / dt + 1).
    joints : int
        n, the arm's joints.

    Returns
    -------
    int
        8 bytes times ``samples`` times (1 + state + outputs): t; Theorem 2's state
        (q, q̇, vec Ŵ, Δ̂: 2n + nN + 5 numbers); its outputs (e, ė, τ, u_c, f̂, f, τ_d: n
        each, and φ: N).

    Notes
    -----
    :data:`~flnn_sym.scenario.limits.MAX_RUN_BYTES` bounds it; the sizes are those of
    :func:`flnn_sym.design.controller.state_size` and of the closed loop's ``outputs``.
    """
    state = 2 * joints + joints * neurons + 5
    outputs = 7 * joints + neurons
    return 8 * samples * (1 + state + outputs)


def _run_memory(sim: SimulationConfig, neurons: int, joints: int = 2) -> None:
    samples = int(round(sim.t_final / sim.dt)) + 1
    need = run_bytes(neurons, samples, joints)
    if need > MAX_RUN_BYTES:
        raise ScenarioError("simulation.dt", f"must keep the stored samples of a run within "
                                             f"{MAX_RUN_BYTES / 2**30:g} GiB (got {samples} "
                                             f"samples of {need // samples} bytes with "
                                             f"N = {neurons}: {need / 2**30:.3g} GiB); "
                                             f"use a larger dt or a shorter t_final")


_TRAJECTORY_NAMES = (("q_d", "q_d"), ("dq_d", "q_d"), ("ddq_d", "q_d"), ("tau_d", "tau_d"))


def _trajectory_values(trajectory: Trajectory, t_final: float) -> None:
    """q_d, q̇_d, q̈_d and τ_d finite, real and within MAX_MAGNITUDE on a grid of [0, T]."""
    # imported when first used: CasADi and SymPy (0.7 s), and `import flnn_sym.scenario`
    # stays light (flnn-sym --help, tests/test_scenario.py)
    from ..trajectory import trajectory_function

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


