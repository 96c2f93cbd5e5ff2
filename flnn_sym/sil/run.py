"""``flnn_sym.sil.sil``: build the library and the plant, check the plant, run, compare.

One call does what ``flnn-sym sil`` does for one controller: it generates and compiles the
scenario's C library (:mod:`~flnn_sym.sil.binding`), builds MuJoCo's arm with the ``[sil]``
effects (:mod:`~flnn_sym.sil.plant`) and checks it against the derived model, runs the
loop (:mod:`~flnn_sym.sil.loop`), runs the library's own sampled loop at the same rate and
the continuous closed loop (:func:`flnn_sym.simulation.simulate.simulate`), and returns everything
as
one :class:`SilResult`.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from dataclasses import dataclass, replace

from .. import __version__
from ..codegen import REAL_TYPES, CodegenError, validate_tau_max
from ..design.controller import ControllerDesign
from ..scenario import Scenario, SilConfig
from ..simulation.output import summarize
from ..simulation.simulate import SimulationError, SimulationResult, simulate
from .binding import BuiltLibrary, ControllerLibrary, build_controller_library
from .config import LoopTiming, SilError, loop_timing, require_mujoco
from .loop import SilRun, compare_runs, own_sampled_loop, run_loop
from .plant import Plant, PlantCheck, arm_source, build_plant, check_plant

__all__ = ["SIL_CONTROLLERS", "GENERATOR", "BENCH_TARGET_S", "SilResult", "effects_on",
           "with_sil", "sil", "bench_loop"]

SIL_CONTROLLERS = ("thm1", "thm2")
"""The controllers ``flnn-sym sil`` runs (those of the C library)."""

GENERATOR = "flnn-sym sil"
"""The ``generator`` entry of ``summary.json``."""

BENCH_TARGET_S = 2.0
"""Target wall time of the loop over 20 s at 1 kHz (Python ↔ C ↔ MuJoCo, 20 000 periods of
4 RK4 steps of MuJoCo) on a 2-core machine. [s]"""


def effects_on(config: SilConfig) -> list[str]:
    """The unmodelled effects a ``[sil]`` section switches on.

    Parameters
    ----------
    config : SilConfig
        The section.

    Returns
    -------
    list of str
        Among ``damping``, ``friction``, ``armature``, ``noise``, ``delay``, ``tau_max``.

    Notes
    -----
    Empty: the simulated arm is the scenario's true arm (the check of the plant applies).
    """
    out = [name for name in ("damping", "friction", "armature") if any(getattr(config, name))]
    if any(config.noise_q) or any(config.noise_dq):
        out.append("noise")
    if config.delay:
        out.append("delay")
    if any(v < float("inf") for v in config.tau_max):
        out.append("tau_max")
    return out


@dataclass(frozen=True)
class SilResult:
    """Everything one software-in-the-loop run produced.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str
        ``thm1`` or ``thm2``.
    timing : LoopTiming
        Rate and physics steps.
    library : dict
        The library that ran: ``prefix``, ``real``, ``tau_max``, ``sha256`` of the shared
        object, ``design_sha256``.
    plant : Plant
        MuJoCo's arm.
    plant_check : PlantCheck
        The arm against the derived model (effects included as modelled: armature on M's
        diagonal, the passive torque −b q̇).
    run : SilRun
        The loop.
    own_sampled_loop : dict
        The library's example at the same rate (:func:`~flnn_sym.sil.loop.own_sampled_loop`).
    comparison : dict
        :func:`~flnn_sym.sil.loop.compare_runs`.
    continuous : SimulationResult or None
        The continuous closed loop (None when not asked for or when it failed).
    continuous_error : str or None
        Why it failed.

    Notes
    -----
    :meth:`summary` is ``summary.json``; :meth:`exit_code` the command's.
    """

    scenario: Scenario
    controller: str
    timing: LoopTiming
    library: dict
    plant: Plant
    plant_check: PlantCheck
    run: SilRun
    own_sampled_loop: dict
    comparison: dict
    continuous: SimulationResult | None
    continuous_error: str | None

    @property
    def effects(self) -> list[str]:
        """list of str : the effects switched on (:func:`effects_on`)."""
        return effects_on(self.scenario.sil)

    def summary(self) -> dict:
        """The contents of ``summary.json``.

        Returns
        -------
        dict
            ``generator``, ``version``, ``scenario``, ``controller``, ``rate_hz``, the
            physics (``engine``, ``integrator``, ``timestep``, ``substeps``, ``plant``), the
            ``effects`` and ``sil`` section, ``library``, ``plant_check``, the run's
            numbers (:meth:`SilRun.summary`), ``own_sampled_loop`` (the comparison),
            ``continuous`` (its late max |e|, RMS and peak torque) and ``wall_s``.

        Notes
        -----
        ``wall_s`` is the only entry that changes from run to run.
        """
        mujoco = require_mujoco()
        sil = self.scenario.sil
        continuous = None
        if self.continuous is not None:
            s = summarize(self.continuous)
            continuous = {"late_max_abs_e": s["max_abs_e_late"], "rms_e_late": s["rms_e_late"],
                          "peak_tau": s["tau_max_abs"], "integrator": s["integrator"]["name"],
                          "dt": self.scenario.simulation.dt}
        comparison = {k: v for k, v in self.comparison.items()}
        comparison["returncode"] = self.own_sampled_loop["returncode"]
        comparison["applies"] = not self.effects
        return {
            "generator": GENERATOR,
            "version": __version__,
            "scenario": self.scenario.name,
            "controller": self.controller,
            "rate_hz": self.timing.rate_hz,
            "engine": f"MuJoCo {mujoco.__version__}",
            "integrator": self.plant.integrator,
            "timestep": self.timing.timestep,
            "substeps": self.timing.substeps,
            "plant": self.plant.source.origin,
            "effects": self.effects,
            "sil": {"damping": list(sil.damping), "friction": list(sil.friction),
                    "armature": list(sil.armature), "noise_q": list(sil.noise_q),
                    "noise_dq": list(sil.noise_dq), "seed": sil.seed, "delay": sil.delay,
                    "tau_max": [v if v < float("inf") else None for v in sil.tau_max]},
            "library": dict(self.library),
            "plant_check": self.plant_check.as_dict(),
            **self.run.summary(sil.tau_max),
            "own_sampled_loop": comparison,
            "continuous": continuous,
            "continuous_error": self.continuous_error,
            "wall_s": round(self.run.wall_s, 4),
        }

    def summary_lines(self) -> list[str]:
        """What ``flnn-sym sil`` prints.

        Returns
        -------
        list of str
            The plant check, the run, the comparison, one line each.

        Notes
        -----
        The last line is the verdict.
        """
        c, s = self.plant_check, self.run.summary(self.scenario.sil.tau_max)
        lines = [f"sil: plant check ({c.states} random states) M {c.M_rel:.1e}, C dq + G "
                 f"{c.bias_rel:.1e}, G {c.G_rel:.1e} relative to the derived model: "
                 f"{'passed' if c.passed else 'FAILED'} (tolerance {c.rtol:g})",
                 f"sil: {self.controller} at {self.timing.rate_hz:g} Hz, MuJoCo "
                 f"{self.plant.integrator} at {self.timing.timestep:.3g} s, effects "
                 f"{', '.join(self.effects) or 'none'}: " + (
                     f"late max |e| {s['late_max_abs_e']:.4g} rad, RMS {s['rms_e_late']:.4g} "
                     f"rad" if s["late_max_abs_e"] is not None else
                     f"stopped after {s['samples']} samples, max |e| {s['max_abs_e']:.4g} rad")
                 + ", peak |tau| "
                 f"{', '.join(f'{v:.4g}' for v in s['peak_tau_applied'] or ()) or '—'} N m, "
                 f"saturated "
                 f"{100 * s['saturated_fraction']:.3g} % of samples, {s['faults']} faults; "
                 f"{self.run.wall_s:.2f} s"]
        if self.run.engine_warnings:
            lines.append(f"sil: MuJoCo warned: {self.run.engine_warnings[0]}")
        if self.run.diverged:
            lines.append(f"sil: the run diverged: {self.run.diverged}")
        cmp = self.comparison
        if cmp.get("comparable") and not self.run.diverged:
            what = "agrees with" if cmp["agrees"] else "differs from"
            if self.effects:
                what = "(effects on) differs from"
            lines.append(f"sil: {what} the library's own sampled loop at the same rate: late "
                         f"max |e| {100 * cmp['late_max_rel']:.3g} %, RMS "
                         f"{100 * cmp['rms_rel']:.3g} % (max |e_SIL - e_own| "
                         f"{cmp['max_abs_e_difference']:.3g} rad)")
        return lines

    @property
    def exit_code(self) -> int:
        """int : 0 a complete run with OK statuses (and, with every effect off, a plant and
        a loop that agree with the derived model's), 1 otherwise."""
        s = self.run.summary(self.scenario.sil.tau_max)
        failed = (not self.plant_check.passed or self.run.diverged is not None
                  or s["faults"] > 0)
        if not self.effects:
            failed = failed or not self.comparison.get("agrees", False)
        return 1 if failed else 0


def sil(*, scenario: Scenario, controller: str = "thm2", rate_hz: float | None = None,
        design: ControllerDesign | None = None, real: str = "double",
        tau_max: tuple[float, float] | None = None, continuous: bool = True,
        check_states: int = 64, library: BuiltLibrary | None = None) -> SilResult:
    """Run the scenario's generated C controller against MuJoCo's simulation of its arm.

    Parameters
    ----------
    scenario : Scenario
        The scenario: its true arm is simulated, its ``[sil]`` section adds the effects.
    controller : str
        ``thm1`` or ``thm2``.
    rate_hz : float or None
        Sample rate; default ``[deployment] rate_hz``. [Hz]
    design : ControllerDesign or None
        The constants; default the scenario's, as ``codegen``.
    real : str
        The library's number type, ``double`` or ``float``.
    tau_max : tuple of float or None
        The library's own torque limits (``codegen --tau-max``, anti-windup); the drives'
        saturation is ``[sil] tau_max``. [N m]
    continuous : bool
        Also simulate the continuous closed loop (for the figures).
    check_states : int
        Random states of the plant check.
    library : BuiltLibrary or None
        A library of ``controller`` already built for this scenario with this ``design``,
        ``real`` and ``tau_max`` (:func:`~flnn_sym.sil.binding.build_controller_library`);
        default: build one.

    Returns
    -------
    SilResult
        The run and its checks.

    Raises
    ------
    SilError
        A bad controller or rate, a delay not shorter than the run, a model MuJoCo
        rejects.
    SilUnavailable
        Without MuJoCo.
    flnn_sym.codegen.CodegenError
        A bad real type or torque limit.

    Notes
    -----
    The library is the code ``flnn-sym codegen --controller <controller>`` writes, built in
    a temporary directory and loaded in this process. The check of the plant and the
    comparison with the library's own sampled loop always run; they are verdicts only with
    every effect off.
    """
    require_mujoco()
    if controller not in SIL_CONTROLLERS:
        raise SilError("controller", f"must be one of {', '.join(SIL_CONTROLLERS)} (got "
                                     f"{controller!r})")
    tau_max = _library_options(real, tau_max)
    rate = scenario.deployment.rate_hz if rate_hz is None else rate_hz
    timing = loop_timing(sil=scenario.sil, rate_hz=rate, t_final=scenario.simulation.t_final)
    plant = build_plant(arm_source(scenario), sil=scenario.sil, timestep=timing.timestep)
    check = check_plant(plant, scenario.robot_true, states=check_states)
    with tempfile.TemporaryDirectory(prefix="flnn_sil_") as tmp:
        built = library or build_controller_library(scenario=scenario, controller=controller,
                                                    directory=tmp, design=design, real=real,
                                                    tau_max=tau_max)
        if built.controller != controller:
            raise SilError("library", f"is built for {built.controller}, not {controller}")
        loaded = ControllerLibrary(built.shared, built.prefix)
        run = run_loop(scenario=scenario, controller=controller, library=loaded,
                       plant=plant, timing=timing)
        reference = own_sampled_loop(built, rate_hz=timing.rate_hz)
        info = _library_info(built, real=real, tau_max=tau_max)
    result, error = None, None
    if continuous:
        try:
            result = simulate(scenario=scenario, controller=controller, design=design)
        except SimulationError as exc:
            error = str(exc)
    return SilResult(scenario=scenario, controller=controller, timing=timing, library=info,
                     plant=plant, plant_check=check, run=run, own_sampled_loop=reference,
                     comparison=compare_runs(run, reference), continuous=result,
                     continuous_error=error)


def _library_options(real: str, tau_max):
    """The library's real type and torque limits checked before anything is built."""

    if real not in REAL_TYPES:
        raise CodegenError("real", f"must be one of {', '.join(REAL_TYPES)} (got {real!r})")
    return validate_tau_max(tau_max)


def _library_info(built: BuiltLibrary, *, real: str, tau_max) -> dict:
    """What ``summary.json`` records of the library."""

    manifest = json.loads((built.directory / "manifest.json").read_text(encoding="utf-8"))
    return {"prefix": built.prefix, "controller": built.controller, "real": real,
            "tau_max": None if tau_max is None else [float(v) for v in tau_max],
            "design_sha256": manifest.get("design_sha256"),
            "shared_object_sha256": built.sha256}


def with_sil(scenario: Scenario, **changes) -> Scenario:
    """The scenario with some ``[sil]`` fields replaced (the sweep's points).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    **changes
        Fields of :class:`~flnn_sym.scenario.SilConfig`.

    Returns
    -------
    Scenario
        A copy.

    Notes
    -----
    ``dataclasses.replace``; the values are the caller's to validate.
    """
    return replace(scenario, sil=replace(scenario.sil, **changes))


def bench_loop(*, scenario: Scenario, controller: str = "thm2", runs: int = 3,
               t_final: float = 20.0, rate_hz: float = 1000.0) -> dict:
    """Time the software-in-the-loop loop against MuJoCo stepping alone (``sil_loop``).

    Parameters
    ----------
    scenario : Scenario
        The scenario; its horizon and rate are replaced by ``t_final`` and ``rate_hz``.
    controller : str
        ``thm1`` or ``thm2``.
    runs : int
        Runs of each; the median is reported.
    t_final : float
        Horizon. [s]
    rate_hz : float
        Sample rate. [Hz]

    Returns
    -------
    dict
        ``name, value`` (the loop's wall time), ``unit, baseline, baseline_value`` (the same
        number of MuJoCo steps in one ``mj_step`` call, no controller), ``ratio``
        (baseline / value: the share of the loop that is physics), ``overhead_per_period_us``
        (what a control period costs beyond the physics: the Python loop, the three calls
        into the C library, the measurement), ``real_time_factor`` (simulated over wall
        time), ``periods``, ``substeps``, ``integrator``, ``target_s``
        (:data:`BENCH_TARGET_S`), ``meets_target``.

    Notes
    -----
    Built once (library and plant), warmed up by one run, then timed; both sides in this
    process.
    """

    mujoco = require_mujoco()
    scenario = replace(scenario, simulation=replace(scenario.simulation, t_final=t_final))
    timing = loop_timing(sil=scenario.sil, rate_hz=rate_hz, t_final=t_final)
    plant = build_plant(arm_source(scenario), sil=scenario.sil, timestep=timing.timestep)
    with tempfile.TemporaryDirectory(prefix="flnn_sil_bench_") as tmp:
        built = build_controller_library(scenario=scenario, controller=controller,
                                         directory=tmp)
        library = ControllerLibrary(built.shared, built.prefix)
        loops = []
        for _ in range(runs + 1):
            run = run_loop(scenario=scenario, controller=controller, library=library,
                           plant=plant, timing=timing)
            loops.append(run.wall_s)
    value = statistics.median(loops[1:])
    steps = timing.samples * timing.substeps
    physics = []
    for _ in range(runs):
        data = mujoco.MjData(plant.model)
        start = time.perf_counter()
        mujoco.mj_step(plant.model, data, steps)
        physics.append(time.perf_counter() - start)
    baseline = statistics.median(physics)
    return {"name": "sil_loop", "controller": controller, "value": value, "unit": "s",
            "baseline": f"MuJoCo alone: the same {steps} steps in one mj_step call",
            "baseline_value": baseline, "ratio": baseline / value, "runs": runs,
            "overhead_per_period_us": 1e6 * (value - baseline) / timing.samples,
            "real_time_factor": t_final / value, "periods": timing.samples,
            "substeps": timing.substeps, "integrator": plant.integrator,
            "t_final": t_final, "rate_hz": rate_hz, "target_s": BENCH_TARGET_S,
            "meets_target": bool(value <= BENCH_TARGET_S), "diverged": run.diverged}
