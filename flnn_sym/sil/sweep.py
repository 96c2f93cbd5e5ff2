"""``flnn-sym sil --sweep``: one unmodelled effect over a grid, on a pool or a Dask cluster.

:func:`sweep` builds the C library once, then runs one software-in-the-loop run per grid
value with the effect set on both joints (the scenario's other ``[sil]`` settings as they
are), through :class:`flnn_sym.verify.Runner`, the runner of the Monte Carlo: in-process, on
a local process pool, or on a Dask scheduler. A worker receives the shared object's bytes
(:func:`~flnn_sym.sil.binding.load_library_bytes`), so it needs no shared file system.
:func:`write_sweep` writes the table and the figure of late max |e| and peak torque against
the effect.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import write_json, write_text
from ..scenario import MAX_MAGNITUDE, Scenario
from ..simulation.output import _figure_module, _save
from .binding import ControllerLibrary, build_controller_library, load_library_bytes
from .config import SilError, loop_timing, require_mujoco
from .loop import run_loop
from .plant import arm_source, build_plant
from .run import SIL_CONTROLLERS, _library_options, with_sil

__all__ = ["NOISE_VELOCITY_RATIO", "SweepAxis", "SWEEPS", "SweepPoint", "SweepContext",
           "SweepResult", "sweep_values", "apply_effect", "sweep_task", "sweep",
           "sweep_markdown", "write_sweep"]

NOISE_VELOCITY_RATIO = 10.0
"""σ_q̇ / σ_q of the noise sweep [1/s]: one grid value σ_q sets the angle noise σ_q and the
velocity noise 10 s⁻¹·σ_q on both joints (a velocity estimate filtered well below the
sample rate; set ``[sil] noise_dq`` to sweep another ratio by hand)."""


@dataclass(frozen=True)
class SweepAxis:
    """One effect a sweep can vary.

    Parameters
    ----------
    effect : str
        ``damping``, ``friction``, ``delay`` or ``noise``.
    label : str
        The axis label, with the unit.
    grid : tuple of float
        The default values.
    integer : bool
        Whether the values are whole numbers (the delay).

    Notes
    -----
    :func:`apply_effect` maps a value to the ``[sil]`` fields.
    """

    effect: str
    label: str
    grid: tuple[float, ...]
    integer: bool = False


SWEEPS = {
    "damping": SweepAxis("damping", "viscous joint damping b [N m s/rad]",
                         (0.0, 0.5, 1.0, 2.0, 5.0, 10.0)),
    "friction": SweepAxis("friction", "Coulomb joint friction f [N m]",
                          (0.0, 0.5, 1.0, 2.0, 5.0, 10.0)),
    "delay": SweepAxis("delay", "measurement delay [samples]", (0, 1, 2, 3, 5, 8), True),
    "noise": SweepAxis("noise", "angle noise σ_q [rad] (velocity noise 10/s · σ_q)",
                       (0.0, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2)),
}
"""The effects of ``--sweep`` and their default grids (both joints alike)."""


def sweep_values(effect: str, grid: tuple[float, ...] | None = None) -> tuple[float, ...]:
    """The grid of a sweep, checked.

    Parameters
    ----------
    effect : str
        A key of :data:`SWEEPS`.
    grid : tuple of float or None
        The values; default the effect's grid.

    Returns
    -------
    tuple of float
        The values (whole numbers for the delay).

    Raises
    ------
    SilError
        An unknown effect, an empty grid or more than 256 values, or a value that is not a
        finite number >= 0 within ±1e12 (a whole number for the delay).

    Notes
    -----
    The delay is checked against the run's length by :func:`sweep`.
    """
    if effect not in SWEEPS:
        raise SilError("sweep", f"must be one of {', '.join(SWEEPS)} (got {effect!r})")
    axis = SWEEPS[effect]
    values = axis.grid if grid is None else tuple(grid)
    if not 1 <= len(values) <= 256:
        raise SilError("grid", f"must hold 1 to 256 values (got {len(values)})")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or not 0 <= v <= MAX_MAGNITUDE:
            raise SilError("grid", f"must hold finite numbers in [0, {MAX_MAGNITUDE:g}] for "
                                   f"{effect} (got {v!r})")
        if axis.integer and float(v) != int(v):
            raise SilError("grid", f"must hold whole numbers of samples for the delay (got "
                                   f"{v!r})")
        out.append(float(int(v)) if axis.integer else float(v))
    return tuple(out)


def apply_effect(scenario: Scenario, effect: str, value: float) -> Scenario:
    """The scenario with one effect set to ``value`` on both joints.

    Parameters
    ----------
    scenario : Scenario
        The base scenario (its other ``[sil]`` settings are kept).
    effect : str
        A key of :data:`SWEEPS`.
    value : float
        The effect's value (:func:`sweep_values`).

    Returns
    -------
    Scenario
        A copy.

    Notes
    -----
    ``noise`` sets σ_q = value and σ_q̇ = :data:`NOISE_VELOCITY_RATIO`·value.
    """
    if effect == "damping":
        return with_sil(scenario, damping=(value, value))
    if effect == "friction":
        return with_sil(scenario, friction=(value, value))
    if effect == "delay":
        return with_sil(scenario, delay=int(value))
    if effect == "noise":
        return with_sil(scenario, noise_q=(value, value),
                        noise_dq=(NOISE_VELOCITY_RATIO * value,) * 2)
    raise SilError("sweep", f"must be one of {', '.join(SWEEPS)} (got {effect!r})")


@dataclass(frozen=True)
class SweepPoint:
    """One grid value of a sweep (a task of the runner).

    Parameters
    ----------
    index : int
        Its position in the grid.
    value : float
        The effect's value.

    Notes
    -----
    ``index`` keys the result, so completion order does not matter.
    """

    index: int
    value: float


@dataclass(frozen=True)
class SweepContext:
    """What every sweep task needs (plain, picklable data).

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    controller : str
        ``thm1`` or ``thm2``.
    effect : str
        The swept effect.
    rate_hz : float
        Sample rate. [Hz]
    library : bytes
        The shared object of the C library.
    prefix : str
        Its prefix.

    Notes
    -----
    Scattered once to a Dask cluster.
    """

    scenario: Scenario
    controller: str
    effect: str
    rate_hz: float
    library: bytes
    prefix: str


def sweep_task(point: SweepPoint, context: SweepContext) -> tuple[int, dict]:
    """Run one grid value.

    Parameters
    ----------
    point : SweepPoint
        The value.
    context : SweepContext
        The shared data.

    Returns
    -------
    tuple
        ``(index, row)``; the row holds ``value`` and the run's numbers (late max |e|,
        RMS, peak torques, saturated fraction, faults, statuses, ``diverged``, ``wall_s``).

    Notes
    -----
    Runs in a worker process (or in-process for one worker).
    """
    scenario = apply_effect(context.scenario, context.effect, point.value)
    timing = loop_timing(sil=scenario.sil, rate_hz=context.rate_hz,
                         t_final=scenario.simulation.t_final)
    plant = build_plant(arm_source(scenario), sil=scenario.sil, timestep=timing.timestep)
    library = ControllerLibrary(load_library_bytes(context.library), context.prefix)
    run = run_loop(scenario=scenario, controller=context.controller, library=library,
                   plant=plant, timing=timing)
    s = run.summary(scenario.sil.tau_max)
    keys = ("late_max_abs_e", "rms_e_late", "max_abs_e", "peak_tau_command",
            "peak_tau_applied", "saturated_fraction", "faults", "statuses", "diverged")
    return point.index, {"value": point.value, **{k: s[k] for k in keys},
                         "wall_s": round(run.wall_s, 4)}


@dataclass(frozen=True)
class SweepResult:
    """A sweep's rows.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    controller : str
        ``thm1`` or ``thm2``.
    effect : str
        The swept effect.
    rate_hz : float
        Sample rate. [Hz]
    rows : tuple of dict
        One per grid value (:func:`sweep_task`), in grid order.
    integrator : str
        MuJoCo's integrator.
    timestep : float
        MuJoCo's step. [s]

    Notes
    -----
    :meth:`as_dict` is ``sweep.json``.
    """

    scenario: Scenario
    controller: str
    effect: str
    rate_hz: float
    rows: tuple
    integrator: str
    timestep: float

    def as_dict(self) -> dict:
        """Return the sweep as a JSON-ready dict.

        Returns
        -------
        dict
            ``scenario, controller, effect, label, rate_hz, integrator, timestep, rows``
            (``wall_s`` left out, so that the file is the same on every run).

        Notes
        -----
        The wall times are in the command's output only.
        """
        return {"scenario": self.scenario.name, "controller": self.controller,
                "effect": self.effect, "label": SWEEPS[self.effect].label,
                "rate_hz": self.rate_hz, "integrator": self.integrator,
                "timestep": self.timestep,
                "rows": [{k: v for k, v in row.items() if k != "wall_s"} for row in self.rows]}


def sweep(*, scenario: Scenario, effect: str, controller: str = "thm2",
          rate_hz: float | None = None, grid: tuple[float, ...] | None = None,
          workers: int = 1, scheduler: str | None = None, real: str = "double",
          tau_max: tuple[float, float] | None = None) -> SweepResult:
    """Run the software-in-the-loop run over a grid of one effect.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    effect : str
        ``damping``, ``friction``, ``delay`` or ``noise`` (:data:`SWEEPS`).
    controller : str
        ``thm1`` or ``thm2``.
    rate_hz : float or None
        Sample rate; default ``[deployment] rate_hz``. [Hz]
    grid : tuple of float or None
        The values; default the effect's grid.
    workers : int
        Local worker processes (1: in-process).
    scheduler : str or None
        A Dask scheduler's address (then the runs go there).
    real : str
        The library's number type.
    tau_max : tuple of float or None
        The library's own torque limits (``codegen --tau-max``). [N m]

    Returns
    -------
    SweepResult
        One row per value.

    Raises
    ------
    SilError
        A bad effect, grid, controller or rate, or a delay of the grid not shorter than
        the run (checked before anything runs).
    SilUnavailable
        Without MuJoCo.

    Notes
    -----
    The same results in-process, on a pool and on Dask: each run is deterministic (the
    noise is seeded by ``[sil] seed``, the same for every grid value).
    """
    from ..verify.montecarlo import Runner

    require_mujoco()
    if controller not in SIL_CONTROLLERS:
        raise SilError("controller", f"must be one of {', '.join(SIL_CONTROLLERS)} (got "
                                     f"{controller!r})")
    values = sweep_values(effect, grid)
    tau_max = _library_options(real, tau_max)
    rate = scenario.deployment.rate_hz if rate_hz is None else rate_hz
    timings = [loop_timing(sil=apply_effect(scenario, effect, v).sil, rate_hz=rate,
                           t_final=scenario.simulation.t_final) for v in values]
    plant = build_plant(arm_source(scenario), sil=scenario.sil, timestep=timings[0].timestep)
    with tempfile.TemporaryDirectory(prefix="flnn_sil_sweep_") as tmp:
        built = build_controller_library(scenario=scenario, controller=controller,
                                         directory=tmp, real=real, tau_max=tau_max)
        data = built.shared.read_bytes()
    context = SweepContext(scenario=scenario, controller=controller, effect=effect,
                           rate_hz=float(rate), library=data, prefix=built.prefix)
    points = [SweepPoint(index=i, value=v) for i, v in enumerate(values)]
    with Runner(workers=min(workers, len(points)), scheduler=scheduler) as runner:
        results = runner.map(sweep_task, points, context, f"sil sweep {effect}")
    return SweepResult(scenario=scenario, controller=controller, effect=effect,
                       rate_hz=float(rate), rows=tuple(row for _, row in results),
                       integrator=plant.integrator, timestep=timings[0].timestep)


def _cell(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def sweep_markdown(result: SweepResult) -> str:
    """The sweep as a Markdown table.

    Parameters
    ----------
    result : SweepResult
        The sweep.

    Returns
    -------
    str
        A title line and one table row per value.

    Notes
    -----
    A diverged run has no late window (—); its peak torques cover the samples before it
    stopped.
    """
    axis = SWEEPS[result.effect]
    lines = [f"# {result.scenario.name}: {result.controller} at {result.rate_hz:g} Hz against "
             f"MuJoCo ({result.integrator}, {result.timestep:.3g} s), sweep of "
             f"{result.effect}", "",
             f"| {axis.label} | late max \\|e\\| [rad] | late RMS e [rad] | peak \\|τ₁\\| "
             f"[N m] | peak \\|τ₂\\| [N m] | saturated samples | faults | diverged |",
             "|---|---|---|---|---|---|---|---|"]
    for row in result.rows:
        peak = row["peak_tau_applied"] or (None, None)
        lines.append(f"| {_cell(row['value'])} | {_cell(row['late_max_abs_e'])} | "
                     f"{_cell(row['rms_e_late'])} | {_cell(peak[0])} | {_cell(peak[1])} | "
                     f"{100 * row['saturated_fraction']:.3g} % | {row['faults']} | "
                     f"{(row['diverged'] or 'no').replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"


def _sweep_figure(result: SweepResult, path: Path) -> None:
    """Late max |e| and peak torque against the effect."""
    plt = _figure_module()
    axis = SWEEPS[result.effect]
    x = np.array([row["value"] for row in result.rows])
    late = np.array([np.nan if row["late_max_abs_e"] is None else row["late_max_abs_e"]
                     for row in result.rows])
    peak = np.array([row["peak_tau_applied"] or (np.nan, np.nan) for row in result.rows])
    diverged = np.array([row["diverged"] is not None for row in result.rows])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    top.semilogy(x, late, "-o", color="tab:blue", label="late max |e| (t >= t_final/2)")
    if diverged.any():
        stopped = np.array([row["max_abs_e"] for row in result.rows])[diverged]
        top.semilogy(x[diverged], stopped, "x", color="tab:red", ms=10,
                     label="diverged: max |e| before the run was stopped")
    top.legend(fontsize=8)
    top.set_ylabel("late max |e| [rad]")
    top.grid(True, alpha=0.3, which="both")
    for j in range(2):
        bottom.plot(x, peak[:, j], "-s", label=f"joint {j + 1}")
    bottom.set_ylabel("peak |τ| applied [N m]")
    bottom.set_xlabel(axis.label)
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize=8)
    top.set_title(f"{result.scenario.name}: {result.controller} at {result.rate_hz:g} Hz "
                  f"against MuJoCo, {result.effect}", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def write_sweep(result: SweepResult, *, out_dir: str | Path) -> list[Path]:
    """Write ``sweep.json``, ``sweep.md``, ``sweep.csv`` and ``figures/sweep_<effect>.png``.

    Parameters
    ----------
    result : SweepResult
        The sweep.
    out_dir : str or Path
        The directory.

    Returns
    -------
    list of Path
        The files written.

    Notes
    -----
    ``sweep.csv`` has one row per value: value, late max |e|, late RMS, peak |τ₁|, |τ₂|,
    saturated fraction, faults, diverged (0/1); the late columns are empty for a diverged
    run.
    """
    out = Path(out_dir)
    lines = ["value,late_max_abs_e,rms_e_late,peak_tau1,peak_tau2,saturated_fraction,faults,"
             "diverged"]
    for row in result.rows:
        late, rms, peak1, peak2 = (("" if v is None else f"{v:.12g}") for v in (
            row["late_max_abs_e"], row["rms_e_late"], *(row["peak_tau_applied"] or (None,) * 2)))
        lines.append(f"{row['value']:.12g},{late},{rms},{peak1},{peak2},"
                     f"{row['saturated_fraction']:.12g},{row['faults']},"
                     f"{int(row['diverged'] is not None)}")
    files = [write_json(out / "sweep.json", result.as_dict()),
             write_text(out / "sweep.md", sweep_markdown(result)),
             write_text(out / "sweep.csv", "\n".join(lines) + "\n")]
    figure = out / "figures" / f"sweep_{result.effect}.png"
    _sweep_figure(result, figure)
    files.append(figure)
    return files
