"""The report's section "Against an independent physics engine".

:func:`sil_section` runs ``flnn-sym sil`` for both controllers at the scenario's rate with the
scenario's ``[sil]`` section (every effect off by default), and once per unmodelled effect
at one level (:data:`REPORT_EFFECTS`) for Theorem 2, and returns the report's blocks and the
numbers for ``results.json``. Where MuJoCo is not installed the section says so and how to
install it.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..derivation.checks import format_residual
from ..derivation.document import Block, Figure, Heading, Paragraph, Table
from .binding import build_controller_library
from .config import SilUnavailable, require_mujoco
from .output import error_figure
from .run import SIL_CONTROLLERS, sil
from .sweep import SWEEPS, SweepContext, SweepPoint, apply_effect, sweep_task

__all__ = ["REPORT_EFFECTS", "SECTION_TITLE", "sil_section"]

SECTION_TITLE = "Against an independent physics engine"
"""The section's title."""

REPORT_EFFECTS = (("damping", 1.0), ("friction", 1.0), ("delay", 2), ("noise", 1e-3))
"""The unmodelled effects the report shows, one level each (both joints): 1 N m s/rad of
viscous damping, 1 N m of Coulomb friction, a delay of two samples, σ_q = 1 mrad angle
noise (and 10 mrad/s velocity noise)."""


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def sil_section(scenario, *, build: Path, number: str = "11",
                controller_effects: str = "thm2") -> tuple[list[Block], dict]:
    """The report's blocks and results of the software-in-the-loop runs.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    build : Path
        The report's build directory (the figure goes to ``build/figures/``).
    number : str
        The section's number in the report.
    controller_effects : str
        The controller the effect table is run for.

    Returns
    -------
    blocks : list of Block
        The heading, the text, the tables and the figure.
    results : dict
        ``run`` (False without MuJoCo, with ``reason``), per controller the run's
        summary numbers, and ``effects`` (one row per effect).

    Notes
    -----
    Deterministic: the same scenario gives the same numbers and figure (MuJoCo and the C
    library are deterministic; the noise is seeded).
    """
    heading = Heading(2, f"{number}. {SECTION_TITLE}", "sil")
    try:
        mujoco = require_mujoco()
    except SilUnavailable as exc:
        return [heading, Paragraph((f"Not run: {exc}.",))], {"run": False,
                                                             "reason": str(exc)}
    results: dict = {"run": True, "engine": f"MuJoCo {mujoco.__version__}"}
    rows, summaries, first = [], {}, None
    with tempfile.TemporaryDirectory(prefix="flnn_sil_report_") as tmp:
        built = {c: build_controller_library(scenario=scenario, controller=c,
                                             directory=Path(tmp) / c) for c in SIL_CONTROLLERS}
        for controller in SIL_CONTROLLERS:
            summaries[controller] = sil(scenario=scenario, controller=controller,
                                        library=built[controller])
        data = built[controller_effects].shared.read_bytes()
        prefix = built[controller_effects].prefix
    for controller in SIL_CONTROLLERS:
        result = summaries[controller]
        first = first or result
        s = result.summary()
        own = s["own_sampled_loop"]
        cont = s["continuous"] or {}
        statuses = ", ".join(f"{name} {count}" for name, count in
                             s["statuses"]["torque"].items())
        rows.append((controller, _g(s["late_max_abs_e"]),
                     _g(own.get("late_max_abs_e", {}).get("own_sampled_loop")),
                     _g(cont.get("late_max_abs_e")),
                     f"{100 * own['late_max_rel']:.2g} %" if own.get("comparable") else "—",
                     f"{100 * own['rms_rel']:.2g} %" if own.get("comparable") else "—",
                     ", ".join(_g(v) for v in s["peak_tau_applied"] or (None,)), statuses))
        results[controller] = {
            "late_max_abs_e": s["late_max_abs_e"], "rms_e_late": s["rms_e_late"],
            "peak_tau_applied": s["peak_tau_applied"], "statuses": s["statuses"],
            "plant_check": s["plant_check"],
            "own_sampled_loop": {k: own[k] for k in ("late_max_rel", "rms_rel",
                                                     "max_abs_e_difference", "agrees")
                                 if k in own},
            "continuous_late_max_abs_e": cont.get("late_max_abs_e")}
    check = first.plant_check
    figure_name = f"sil_errors_{controller_effects}.png"
    error_figure(summaries[controller_effects], build / "figures" / figure_name)
    effect_rows, effect_results = _effects(scenario, controller_effects, data, prefix)
    results["effects"] = effect_results
    results["integrator"], results["timestep"] = first.plant.integrator, first.timing.timestep
    on = ", ".join(first.effects) or "none"
    blocks: list[Block] = [
        heading,
        Paragraph((f"`flnn-sym sil` runs the generated C library (the code `flnn-sym codegen` "
                   f"writes, loaded in process with ctypes) at {first.timing.rate_hz:g} Hz "
                   f"against {results['engine']}'s simulation of the true arm: an MJCF "
                   f"generated from the scenario's parameters, {first.plant.integrator} at "
                   f"{first.timing.timestep:.3g} s ({first.timing.substeps} steps per "
                   f"period), the torque held over each period, τ_d as a generalised force "
                   f"at each step's midpoint. The scenario's [sil] effects: {on}. MuJoCo's "
                   f"model agrees with the derived one at {check.states} random states to "
                   f"M {format_residual(check.M_rel)}, C q̇ + G "
                   f"{format_residual(check.bias_rel)}, G {format_residual(check.G_rel)} "
                   f"(relative; tolerance {check.rtol:g}). Against the "
                   f"library's own sampled loop (its example: RK4 on the derived model at "
                   f"the same rate, the same held torques) and the continuous closed loop, "
                   f"over t ≥ t_final/2:",)),
        Table(("controller", "late max |e| MuJoCo [rad]", "own sampled loop [rad]",
               "continuous [rad]", "Δ late max", "Δ late RMS", "peak |τ| [N m]",
               "statuses of the torque calls"), tuple(rows)),
        Figure(f"figures/{figure_name}",
               f"Tracking errors of {controller_effects} against MuJoCo, the library's own "
               f"sampled loop and the continuous closed loop"),
        Paragraph((f"Unmodelled effects, one at a time on both joints ({controller_effects}; "
                   f"`flnn-sym sil --sweep damping|friction|delay|noise` runs a grid):",)),
        Table(("effect", "level", "late max |e| [rad]", "late RMS e [rad]",
               "peak |τ| [N m]", "faults", "diverged"), tuple(effect_rows)),
    ]
    return blocks, results


def _effects(scenario, controller: str, data: bytes,
             prefix: str) -> tuple[list[tuple], list[dict]]:
    """One run per effect of :data:`REPORT_EFFECTS`, through the sweep's task, on the
    library ``data`` (the shared object's bytes) already built."""
    rows, out = [], []
    rate = scenario.deployment.rate_hz
    for i, (effect, level) in enumerate(REPORT_EFFECTS):
        if level and apply_effect(scenario, effect, level).sil.delay >= \
                scenario.simulation.t_final * rate:
            continue
        context = SweepContext(scenario=scenario, controller=controller, effect=effect,
                               rate_hz=rate, library=data, prefix=prefix)
        _, row = sweep_task(SweepPoint(index=i, value=float(level)), context)
        rows.append((SWEEPS[effect].label, _g(level), _g(row["late_max_abs_e"]),
                     _g(row["rms_e_late"]),
                     ", ".join(_g(v) for v in row["peak_tau_applied"] or (None,)),
                     str(row["faults"]), row["diverged"] or "no"))
        out.append({"effect": effect, "level": float(level),
                    **{k: row[k] for k in ("late_max_abs_e", "rms_e_late", "peak_tau_applied",
                                           "faults", "diverged")}})
    return rows, out
