"""The software-in-the-loop run: the C controller at its sample rate against MuJoCo's arm.

At each sample t_i = i·h the arm is measured (with the ``[sil]`` noise and delay), the C
library's ``<prefix>_torque`` computes τ_i from the measurement and the desired trajectory,
the drives apply τ_i (saturated at ``[sil] tau_max``) for the whole period while MuJoCo
steps ``substeps`` times with the disturbance −τ_d as a generalised force, and
``<prefix>_step`` advances the adaptation over h. :func:`run_loop` is that loop;
:func:`own_sampled_loop` runs the library's own example program, the same C in the same
fixed-step loop against the derived model (RK4 at the sample rate), which
:func:`compare_runs` sets against the MuJoCo run.
"""

from __future__ import annotations

import math
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..scenario import Scenario
from ..trajectory import trajectory_function
from .binding import BuiltLibrary, ControllerLibrary
from .config import LoopTiming, require_mujoco
from .plant import Plant

__all__ = ["AGREEMENT_RTOL", "CHECK_EVERY", "WARNINGS_KEPT", "SilRun", "late_mask", "run_loop",
           "own_sampled_loop", "compare_runs"]

AGREEMENT_RTOL = 0.01
"""Largest relative difference of the late max |e| and of the late RMS of e between the
MuJoCo run with every effect off and the library's own sampled loop at the same rate."""

CHECK_EVERY = 64
"""Samples between the loop's checks of ‖x‖ against ``simulation.x_max`` (vectorised over
the block; a run is cut at the first sample beyond it)."""

WARNINGS_KEPT = 8
"""MuJoCo warnings a run keeps."""

_BLOCK = 4096
"""Samples whose trajectory values are evaluated at once (bounded memory for long runs)."""


def late_mask(t: np.ndarray) -> np.ndarray:
    """The late samples, t >= t_final/2 (as :func:`flnn_sym.simulation.output.summarize`).

    Parameters
    ----------
    t : (T,) ndarray
        Sample times. [s]

    Returns
    -------
    (T,) ndarray of bool
        The mask.

    Notes
    -----
    "Late max |e|" in every summary of this package is max over these and both joints.
    """
    return t >= t[-1] / 2


@dataclass(frozen=True)
class SilRun:
    """One software-in-the-loop run, sample by sample.

    Parameters
    ----------
    controller : str
        ``thm1`` or ``thm2``.
    timing : LoopTiming
        Rate, samples, physics steps.
    t : (S + 1,) ndarray
        Sample times t_i (the last one ends the last period). [s]
    q, dq : (2, S + 1) ndarray
        The arm's angles and velocities at t_i (MuJoCo's state). [rad, rad/s]
    e, de : (2, S + 1) ndarray
        Tracking errors q − q_d, q̇ − q̇_d. [rad, rad/s]
    q_measured, dq_measured : (2, S) ndarray
        What the controller was given at t_i (noise and delay included).
    tau_command : (2, S) ndarray
        The torque the C library returned. [N m]
    tau_applied : (2, S) ndarray
        The torque the drives applied (after saturation). [N m]
    tau_d : (2, S) ndarray
        The disturbance at t_i. [N m]
    W_hat_norm, Delta_hat_norm : (S,) ndarray
        ‖Ŵ‖_F and ‖Δ̂‖ after each torque.
    library_saturated : (S,) ndarray of bool
        The library's own anti-windup flag (only with ``codegen --tau-max``).
    status_torque, status_step : (S,) ndarray of int
        The codes ``<prefix>_torque`` and ``<prefix>_step`` returned.
    status_names : dict of int to (str, str)
        Code → (name, the library's text) for every code returned.
    diverged : str or None
        Why the run was cut short (‖x‖ beyond ``simulation.x_max`` or not finite), with
        when; None for a complete run.
    engine_warnings : tuple of str
        MuJoCo's warnings during the run (the first :data:`WARNINGS_KEPT`), e.g. an unstable
        simulation; they are collected instead of printed.
    wall_s : float
        Wall time of the loop. [s]

    Notes
    -----
    A run cut short has arrays up to the sample it stopped at.
    """

    controller: str
    timing: LoopTiming
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    e: np.ndarray
    de: np.ndarray
    q_measured: np.ndarray
    dq_measured: np.ndarray
    tau_command: np.ndarray
    tau_applied: np.ndarray
    tau_d: np.ndarray
    W_hat_norm: np.ndarray
    Delta_hat_norm: np.ndarray
    library_saturated: np.ndarray
    status_torque: np.ndarray
    status_step: np.ndarray
    status_names: dict
    diverged: str | None
    engine_warnings: tuple[str, ...]
    wall_s: float

    def statuses(self) -> dict:
        """Counts of every status the library returned.

        Returns
        -------
        dict
            ``{"torque": {name: count}, "step": {name: count}, "texts": {name: text}}``.

        Notes
        -----
        Names as in :data:`flnn_sym.codegen.STATUS_TABLE` (``OK``, ``ERR_…``).
        """
        out: dict = {"torque": {}, "step": {}, "texts": {}}
        for key, codes in (("torque", self.status_torque), ("step", self.status_step)):
            values, counts = np.unique(codes, return_counts=True)
            for value, count in zip(values, counts, strict=True):
                name, text = self.status_names[int(value)]
                out[key][name] = int(count)
                out["texts"][name] = text
        return out

    def summary(self, tau_max: tuple[float, float]) -> dict:
        """The numbers of ``summary.json``.

        Parameters
        ----------
        tau_max : tuple of float
            The drives' saturation (``[sil] tau_max``). [N m]

        Returns
        -------
        dict
            ``samples, t_final, late_max_abs_e, rms_e_late`` (None for a run cut short:
            it has no late window), ``max_abs_e, e_final,
            peak_tau_command, peak_tau_applied, rms_tau`` (None for a run stopped before its
            first period ended), ``saturated_fraction`` (samples at
            which some joint's command exceeded its drive's limit),
            ``saturated_fraction_joint``, ``library_saturated_fraction``, ``statuses``,
            ``faults`` (samples with a status other than OK), ``first_fault``,
            ``diverged``, ``engine_warnings``.

        Notes
        -----
        Late: t >= t_final/2, both joints (:func:`late_mask`).
        """
        limit = np.array(tau_max, dtype=float)[:, None]
        over = np.abs(self.tau_command) > limit
        late = late_mask(self.t)
        bad = (self.status_torque != 0) | (self.status_step != 0)
        first = None
        if bad.any():
            i = int(np.argmax(bad))
            code = int(self.status_torque[i] if self.status_torque[i] != 0
                       else self.status_step[i])
            first = {"t": float(self.t[i]), "status": self.status_names[code][0],
                     "text": self.status_names[code][1]}
        samples = self.tau_command.shape[1]
        complete = self.diverged is None
        return {
            "samples": int(samples),
            "t_final": float(self.t[-1]),
            "late_max_abs_e": float(np.abs(self.e[:, late]).max()) if complete else None,
            "rms_e_late": float(np.sqrt(np.mean(self.e[:, late] ** 2))) if complete else None,
            "max_abs_e": float(np.abs(self.e).max()),
            "e_final": [float(v) for v in self.e[:, -1]],
            "peak_tau_command": _per_joint(np.abs(self.tau_command), np.max),
            "peak_tau_applied": _per_joint(np.abs(self.tau_applied), np.max),
            "rms_tau": _per_joint(self.tau_applied ** 2, lambda v, axis: np.sqrt(
                np.mean(v, axis=axis))),
            "saturated_fraction": float(over.any(axis=0).mean()) if samples else 0.0,
            "saturated_fraction_joint": _per_joint(over, np.mean) or [0.0, 0.0],
            "library_saturated_fraction": float(self.library_saturated.mean())
            if samples else 0.0,
            "statuses": self.statuses(),
            "faults": int(bad.sum()),
            "first_fault": first,
            "diverged": self.diverged,
            "engine_warnings": list(self.engine_warnings),
        }


def _per_joint(values: np.ndarray, reduce) -> list[float] | None:
    """``reduce`` over the samples of each joint; None for a run without a period."""
    if values.shape[1] == 0:
        return None
    return [float(v) for v in reduce(values, axis=1)]


def _index(addresses: np.ndarray):
    """A slice for consecutive addresses (a view, no copy, in the loop), else the array."""
    if np.array_equal(addresses, np.arange(addresses[0], addresses[0] + addresses.size)):
        return slice(int(addresses[0]), int(addresses[0]) + addresses.size)
    return addresses


def _trajectory_block(traj, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """q_d, q̇_d, q̈_d, τ_d at ``times``, each (len, 2)."""
    values = traj.map(times.size)(times[None, :])
    return tuple(np.array(v).T for v in values)


def run_loop(*, scenario: Scenario, controller: str, library: ControllerLibrary, plant: Plant,
             timing: LoopTiming) -> SilRun:
    """Run the C controller against MuJoCo's arm at the sample rate.

    Parameters
    ----------
    scenario : Scenario
        Trajectory, disturbance, x(0), ``simulation.x_max`` and ``[sil]`` (noise, delay).
    controller : str
        ``thm1`` or ``thm2`` (in ``library``).
    library : ControllerLibrary
        The loaded C library.
    plant : Plant
        The arm, with the effects and the drives (its step is ``timing.timestep``).
    timing : LoopTiming
        Samples and physics steps.

    Returns
    -------
    SilRun
        The run.

    Notes
    -----
    Per period, at t_i: the reading r_i = (q, q̇)(t_i) + n_i, n_i ~ N(0, diag(σ²)) from
    ``numpy.random.default_rng(sil.seed)``; the controller gets r_{max(i−k, 0)} (k the
    delay) as the library's real type; ``<prefix>_torque`` writes τ_i (zero on any status
    but OK, as the library specifies), which is the drives' command for [t_i, t_i + h);
    MuJoCo takes ``substeps`` steps with ``qfrc_applied = −τ_d`` at the midpoint of each
    step (the midpoint rule: second order in the step for a smooth τ_d); then
    ``<prefix>_step(h)``. The arm starts at q(0) = q_d(0) + e(0), q̇(0) = q̇_d(0) + ė(0);
    τ_d is the scenario's (amplitude d = 1, as in ``simulate`` and the example). Every
    :data:`CHECK_EVERY` samples ‖x‖ is checked against ``simulation.x_max``.
    """
    mujoco = require_mujoco()
    sil = scenario.sil
    model = plant.model
    data = mujoco.MjData(model)
    if model.opt.timestep != timing.timestep:
        raise ValueError(f"the plant steps at {model.opt.timestep} s, the timing at "
                         f"{timing.timestep} s")
    S, sub, h, dt = timing.samples, timing.substeps, timing.h, timing.timestep
    traj = trajectory_function(scenario.trajectory)
    qadr, dadr = _index(plant.qpos), _index(plant.dof)
    # the initial state
    q_d0, dq_d0, _, _ = _trajectory_block(traj, np.zeros(1))
    data.qpos[qadr] = q_d0[0] + np.array(scenario.initial.e)
    data.qvel[dadr] = dq_d0[0] + np.array(scenario.initial.de)
    mujoco.mj_forward(model, data)
    # records: the state (q, dq) at each t_i, the rest per period
    t = np.arange(S + 1) * h
    states = np.full((S + 1, 4), np.nan)
    desired = np.full((S + 1, 4), np.nan)               # q_d, dq_d
    real = library.real
    tau_rows = np.zeros((S, 2), dtype=real)              # the library writes here
    tau_applied = np.zeros((S, 2))
    tau_d_at = np.zeros((S, 2))
    observed = np.zeros((S, 3))
    status_torque = np.zeros(S, dtype=np.int64)
    status_step = np.zeros(S, dtype=np.int64)
    sigma = np.array([*sil.noise_q, *sil.noise_dq])
    noise = np.random.default_rng(sil.seed).standard_normal((S, 4)) * sigma if sigma.any() \
        else None
    # the controller's inputs, one row per sample: q, dq, q_d, dq_d, ddq_d (library type)
    size = np.dtype(real).itemsize
    rows = np.zeros((_BLOCK, 10), dtype=real)
    instance = library.instance(controller)
    state = instance.address
    torque, step, observe = library.torque, library.step, library.observe
    tau_base, observed_base = tau_rows.ctypes.data, observed.ctypes.data
    mj_step = mujoco.mj_step
    qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
    applied, force = data.qfrc_applied, data.actuator_force
    actuators = _index(plant.actuators)
    k = sil.delay
    diverged = None
    x_max = scenario.simulation.x_max
    periods = S
    warnings: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: warnings.append(" ".join(str(text).split()))
                                if len(warnings) < WARNINGS_KEPT else None)
    start = time.perf_counter()
    try:
        with np.errstate(over="ignore", invalid="ignore"):    # a diverging run is measured
            for block in range(0, S, _BLOCK):
                count = min(_BLOCK, S - block)
                times = t[block:block + count]
                q_d, dq_d, ddq_d, tau_d_at[block:block + count] = \
                    _trajectory_block(traj, times)
                mid = (np.arange(block * sub, (block + count) * sub) + 0.5) * dt
                minus_tau_d = -_trajectory_block(traj, mid)[3]
                desired[block:block + count] = np.hstack([q_d, dq_d])
                rows[:count, 4:10] = np.hstack([q_d, dq_d, ddq_d])
                base = rows.ctypes.data
                for r in range(count):
                    i = block + r
                    states[i, 0:2], states[i, 2:4] = qpos[qadr], qvel[dadr]
                    j = i - k if i >= k else 0        # the reading the controller gets
                    if noise is None:
                        rows[r, 0:4] = states[j]
                    else:
                        np.add(states[j], noise[j], out=rows[r, 0:4], casting="unsafe")
                    a = base + r * 10 * size
                    status_torque[i] = torque(state, t[i], a, a + 2 * size, a + 4 * size,
                                              a + 6 * size, a + 8 * size,
                                              tau_base + i * 2 * size)
                    ctrl[actuators] = tau_rows[i]
                    observe(state, observed_base + i * 24)
                    for m in range(sub):
                        applied[dadr] = minus_tau_d[r * sub + m]
                        mj_step(model, data)
                    tau_applied[i] = force[actuators]
                    status_step[i] = step(state, h)
                    if (i + 1) % CHECK_EVERY == 0 or i + 1 == S:
                        diverged, periods = _check(states, desired, qpos[qadr], qvel[dadr],
                                                   i + 1, x_max, h, t)
                        if diverged is not None:
                            break
                if diverged is not None:
                    break
    finally:
        mujoco.set_mju_user_warning(previous)
    wall = time.perf_counter() - start
    if diverged is None:
        states[S, 0:2], states[S, 2:4] = qpos[qadr], qvel[dadr]
        q_d_end, dq_d_end, _, _ = _trajectory_block(traj, t[S:S + 1])
        desired[S, 0:2], desired[S, 2:4] = q_d_end[0], dq_d_end[0]
    n = periods                     # periods kept; states 0 … n
    reading = np.maximum(np.arange(n) - k, 0)
    measured = states[reading] + (noise[reading] if noise is not None else 0.0)
    codes = set(np.unique(status_torque[:n]).tolist()) | set(np.unique(status_step[:n]).tolist())
    names = {c: (library.status_name(c), library.status_text(c)) for c in codes}
    end = n + 1
    x = (states[:end] - desired[:end]).T
    return SilRun(controller=controller, timing=timing, t=t[:end], q=states[:end, 0:2].T,
                  dq=states[:end, 2:4].T, e=x[0:2], de=x[2:4],
                  q_measured=measured[:, 0:2].T, dq_measured=measured[:, 2:4].T,
                  tau_command=tau_rows[:n].T.astype(float), tau_applied=tau_applied[:n].T,
                  tau_d=tau_d_at[:n].T, W_hat_norm=observed[:n, 0],
                  Delta_hat_norm=observed[:n, 1], library_saturated=observed[:n, 2] > 0.5,
                  status_torque=status_torque[:n], status_step=status_step[:n],
                  status_names=names, diverged=diverged, engine_warnings=tuple(warnings),
                  wall_s=wall)


def _check(states, desired, q_now, dq_now, upto: int, x_max: float, h: float, t):
    """(reason, periods to keep) for the first sample of the last block with ‖x‖ > x_max or
    not finite (the state after the block included); (None, upto) when there is none."""
    lo = max(0, upto - CHECK_EVERY)
    x = states[lo:upto] - desired[lo:upto]
    norms = np.sqrt(np.sum(x * x, axis=1))
    bad = ~(norms <= x_max)
    if bad.any():
        i = lo + int(np.argmax(bad))
        # keep the state beyond x_max (it is finite), not a non-finite one
        keep = i if math.isfinite(norms[i - lo]) else i - 1
        return _reason(norms[i - lo], x_max, t[i]), max(keep, 0)
    if not (np.all(np.isfinite(q_now)) and np.all(np.isfinite(dq_now))):
        return f"the state became non-finite by t = {upto * h:.6g} s", upto - 1
    return None, upto


def _reason(norm: float, x_max: float, t: float) -> str:
    if not math.isfinite(norm):
        return f"the state became non-finite at t = {t:.6g} s"
    return f"||x|| = {norm:.6g} exceeded simulation.x_max = {x_max:g} at t = {t:.6g} s"


def own_sampled_loop(library: BuiltLibrary, *, rate_hz: float) -> dict:
    """The library's example program: the same C in a fixed-step loop on the derived model.

    Parameters
    ----------
    library : BuiltLibrary
        The compiled library (its example).
    rate_hz : float
        The sample rate. [Hz]

    Returns
    -------
    dict
        ``t`` (S + 1,), ``e``, ``de``, ``tau`` (2, S + 1) (the torque of the last sample
        repeats at the end), ``returncode``, ``stdout``.

    Notes
    -----
    The example (``main.c`` of ``flnn-sym codegen``) integrates the derived model of the
    true arm with RK4 at the sample rate (τ_d evaluated at RK4's stages), the torque held
    over the period, as ``flnn-sym tune`` runs it for its sampled-loop check. A nonzero
    exit status is the example's report of a fault or a non-finite error.
    """
    with tempfile.TemporaryDirectory(prefix="flnn_sil_ref_") as tmp:
        csv = Path(tmp) / "trajectory.csv"
        proc = subprocess.run([str(library.example), library.controller, str(csv),
                               repr(float(rate_hz))], check=False, capture_output=True,
                              text=True, timeout=3600)
        data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return {"t": data[:, 0], "e": data[:, 1:3].T, "de": data[:, 3:5].T,
            "tau": data[:, 5:7].T, "returncode": proc.returncode,
            "stdout": proc.stdout.strip()}


def compare_runs(run: SilRun, reference: dict) -> dict:
    """The MuJoCo run against the library's own sampled loop at the same instants.

    Parameters
    ----------
    run : SilRun
        The software-in-the-loop run.
    reference : dict
        :func:`own_sampled_loop`'s output.

    Returns
    -------
    dict
        ``late_max_abs_e`` and ``rms_e_late`` of both and their relative differences
        (``late_max_rel``, ``rms_rel``), ``max_abs_e_difference`` (max_t |e_SIL − e_own|),
        ``late_e_difference`` (the same over t >= t_final/2), ``peak_tau`` of both, and
        ``agrees`` (both relative differences within :data:`AGREEMENT_RTOL`).

    Notes
    -----
    Meaningful as a check with every ``[sil]`` effect off; with effects it measures them.
    """
    count = min(run.t.size, reference["t"].size)
    if count < 2 or not np.allclose(run.t[:count], reference["t"][:count], rtol=0,
                                    atol=1e-9 * max(1.0, run.t[-1])):
        return {"comparable": False, "agrees": False}
    t = run.t[:count]
    e_sil, e_own = run.e[:, :count], reference["e"][:, :count]
    late = late_mask(t)
    ours = (float(np.abs(e_sil[:, late]).max()), float(np.sqrt(np.mean(e_sil[:, late] ** 2))))
    own = (float(np.abs(e_own[:, late]).max()), float(np.sqrt(np.mean(e_own[:, late] ** 2))))
    late_rel = abs(ours[0] - own[0]) / own[0] if own[0] > 0 else math.inf
    rms_rel = abs(ours[1] - own[1]) / own[1] if own[1] > 0 else math.inf
    return {
        "comparable": True,
        "samples": int(count),
        "late_max_abs_e": {"sil": ours[0], "own_sampled_loop": own[0]},
        "rms_e_late": {"sil": ours[1], "own_sampled_loop": own[1]},
        "late_max_rel": late_rel,
        "rms_rel": rms_rel,
        "max_abs_e_difference": float(np.abs(e_sil - e_own).max()),
        "late_e_difference": float(np.abs(e_sil[:, late] - e_own[:, late]).max()),
        "peak_tau": {"sil": [float(v) for v in np.abs(run.tau_command).max(axis=1)],
                     "own_sampled_loop": [float(v) for v in
                                          np.abs(reference["tau"][:, :count - 1]).max(axis=1)]},
        "agrees": bool(late_rel <= AGREEMENT_RTOL and rms_rel <= AGREEMENT_RTOL),
        "rtol": AGREEMENT_RTOL,
    }
