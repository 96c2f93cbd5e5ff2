"""What a simulation writes: summaries, the trajectory CSV, the comparison table and figures.

:func:`run_simulations` runs :func:`flnn_sym.simulation.simulate.simulate` for each controller
and writes ``flnn-sym simulate``'s output directory (Section 4 of the paper).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..design.controller import (
    unpack_state,
)
from ..files import write_bytes, write_json, write_text
from ..scenario import MIN_ATOL, RTOL_RANGE, Scenario
from .simulate import (
    SimulationError,
    SimulationResult,
    ridge_ideal_weights,
    simulate,
)

__all__ = ["CSV_COLUMNS", "csv_columns", "summarize", "write_simulation", "comparison_rows",
           "comparison_table", "write_comparison", "run_simulations", "convergence_study"]


def summarize(result: SimulationResult) -> dict:
    """The ``summary.json`` of a run.

    Parameters
    ----------
    result : SimulationResult
        The run.

    Returns
    -------
    dict
        ``controller, t_final, c0, m, e_final, de_final, max_abs_e_late, rms_e_late,
        W_final_norm, tau_max_abs, tau_rms, integrator, wall_s`` (late: t ≥ t_final/2,
        both joints).

    Notes
    -----
    ``wall_s`` is the only entry that changes from run to run.
    """
    t, e, de, tau = result.t, result.outputs["e"], result.outputs["de"], result.outputs["tau"]
    late = t >= t[-1] / 2
    parts = unpack_state(result.s[:, -1], result.controller, result.design.flnn.neurons,
                         _joints(result))
    W_norm = float(np.linalg.norm(parts["W_hat"])) if "W_hat" in parts else 0.0
    return {
        "controller": result.controller,
        "t_final": float(t[-1]),
        "c0": result.design.c0,
        "m": result.design.m,
        "e_final": [float(v) for v in e[:, -1]],
        "de_final": [float(v) for v in de[:, -1]],
        "max_abs_e_late": float(np.abs(e[:, late]).max()),
        "rms_e_late": float(np.sqrt(np.mean(e[:, late] ** 2))),
        "W_final_norm": W_norm,
        "tau_max_abs": [float(v) for v in np.abs(tau).max(axis=1)],
        "tau_rms": [float(v) for v in np.sqrt(np.mean(tau**2, axis=1))],
        "integrator": dict(result.integrator),
        "wall_s": round(result.wall_s, 4),
    }


def _csv(result: SimulationResult) -> str:
    n = result.design.flnn.neurons
    parts = unpack_state(result.s, result.controller, n, _joints(result))
    W_norm = np.linalg.norm(parts["W_hat"], axis=(0, 1)) if "W_hat" in parts else \
        np.zeros(result.t.size)
    D_norm = np.linalg.norm(parts["Delta_hat"], axis=0) if "Delta_hat" in parts else \
        np.zeros(result.t.size)
    if result.controller in ("thm1", "thm2"):
        W = ridge_ideal_weights(result.outputs["phi"], result.outputs["f"], result.design.kappa)
        V = _lyapunov_series(result, W)
    else:
        V = None
    o = result.outputs
    joints = _joints(result)
    cols = [result.t, *parts["q"], *parts["dq"]]
    for key in ("e", "de", "tau", "u_c", "f_hat", "f"):
        cols += list(o[key][:joints])
    cols += [W_norm, D_norm]
    lines = [",".join(csv_columns(joints))]
    for i in range(result.t.size):
        row = [f"{c[i] + 0.0:.12g}" for c in cols]
        row.append("" if V is None else f"{V[i] + 0.0:.12g}")
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def write_simulation(result: SimulationResult, *, out_dir: str | Path) -> dict:
    """Write ``out_dir/<controller>/trajectory.csv`` and ``summary.json``.

    Parameters
    ----------
    result : SimulationResult
        The run.
    out_dir : str or Path
        The simulation directory.

    Returns
    -------
    dict
        The summary written.

    Notes
    -----
    Each file is written atomically; the CSV has a row every output sample (10 ms in the
    default scenario). V is (13) with the ridge stand-in for W (:func:`ridge_ideal_weights`).
    """
    folder = Path(out_dir) / result.controller
    summary = summarize(result)
    if result.controller in ("thm1", "thm2"):
        summary["V_ideal_weights"] = "ridge least squares of f on phi along this run " \
                                     "(a stand-in; flnn-sym verify computes the certificate's W)"
    write_text(folder / "trajectory.csv", _csv(result))
    write_json(folder / "summary.json", summary)
    return summary


def comparison_rows(summaries: dict[str, dict]) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """Header and rows of the comparison of several controllers.

    Parameters
    ----------
    summaries : dict of str to dict
        Controller → summary (from :func:`summarize`).

    Returns
    -------
    header : tuple of str
        Column titles.
    rows : list of tuple of str
        One row per controller: late max |e|, late RMS e, final e, ‖Ŵ‖, max |τ|, RMS τ.

    Notes
    -----
    "Late" is t ≥ t_final/2. Used by :func:`comparison_table` and by the report.
    """
    header = ("controller", "max |e|, t ≥ T/2 [rad]", "RMS e, t ≥ T/2 [rad]", "e(T) [rad]",
              "‖Ŵ(T)‖", "max |τ| [N m]", "RMS τ [N m]")
    rows = []
    for name, s in summaries.items():
        rows.append((f"{name}: {_LABELS.get(name, name).replace('$u_c$', 'u_c')}",
                     f"{s['max_abs_e_late']:.4g}", f"{s['rms_e_late']:.4g}",
                     _bracket(s["e_final"], ".3g"), f"{s['W_final_norm']:.4g}",
                     _bracket(s["tau_max_abs"], ".4g"), _bracket(s["tau_rms"], ".4g")))
    return header, rows


def _bracket(values, spec: str) -> str:
    return "[" + ", ".join(f"{v:{spec}}" for v in values) + "]"


def comparison_table(summaries: dict[str, dict]) -> str:
    """Markdown table of the summaries of several controllers.

    Parameters
    ----------
    summaries : dict of str to dict
        Controller → summary (from :func:`summarize`).

    Returns
    -------
    str
        The rows of :func:`comparison_rows` as a Markdown table.

    Notes
    -----
    ``|`` inside cells is escaped.
    """
    header, rows = comparison_rows(summaries)
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |",
             "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _figure_module():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.family": "DejaVu Sans", "svg.hashsalt": "flnn_sym",
                         "path.simplify": False})
    return plt


def _save(fig, path: Path) -> None:
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    write_bytes(path, buffer.getvalue())


def write_comparison(results: dict[str, SimulationResult], summaries: dict[str, dict], *,
                     out_dir: str | Path, scenario: Scenario) -> list[Path]:
    """Write the figures and ``comparison.md`` of a set of runs.

    Parameters
    ----------
    results : dict of str to SimulationResult
        Controller → run.
    summaries : dict of str to dict
        Controller → summary.
    out_dir : str or Path
        The simulation directory; figures go to ``figures/``.
    scenario : Scenario
        For titles.

    Returns
    -------
    list of Path
        Files written.

    Notes
    -----
    Fig. 2 (position errors) and Fig. 3 (velocity errors) of the paper are drawn for
    ``thm1`` when it was run; ``errors_all.png`` overlays every controller. PNGs carry no
    time stamp or software tag, so the same runs give the same bytes.
    """
    plt = _figure_module()
    out = Path(out_dir)
    written = []
    if "thm1" in results:
        r = results["thm1"]
        for key, fig_name, title, unit in (
                ("e", "fig2_position_errors_thm1.png", "Fig. 2: position tracking errors",
                 "rad"),
                ("de", "fig3_velocity_errors_thm1.png", "Fig. 3: velocity tracking errors",
                 "rad/s")):
            fig, ax = plt.subplots(figsize=(6.4, 3.6))
            sym = "e" if key == "e" else r"\dot e"
            for j, style in ((0, "-"), (1, "--")):
                ax.plot(r.t, r.outputs[key][j], style, label=f"${sym}_{j + 1}$ (joint {j + 1})")
            ax.set_xlabel("time t [s]")
            ax.set_ylabel(f"${sym}$ [{unit}]")
            ax.set_title(f"{title} (Theorem 1, scenario '{scenario.name}')")
            ax.grid(True, alpha=0.3)
            ax.legend()
            fig.tight_layout()
            _save(fig, out / "figures" / fig_name)
            plt.close(fig)
            written.append(out / "figures" / fig_name)
    joints = next(iter(results.values())).outputs["e"].shape[0] if results else 2
    fig, axes = plt.subplots(2, joints, figsize=(4.5 * joints, 5.6), sharex=True,
                             squeeze=False)
    for name, r in results.items():
        for j in range(joints):
            axes[0, j].plot(r.t, r.outputs["e"][j], label=_LABELS.get(name, name))
            axes[1, j].plot(r.t, r.outputs["de"][j], label=_LABELS.get(name, name))
    for j in range(joints):
        axes[0, j].set_ylabel(f"$e_{j + 1}$ [rad]")
        axes[1, j].set_ylabel(rf"$\dot e_{j + 1}$ [rad/s]")
        axes[1, j].set_xlabel("time t [s]")
        axes[0, j].set_title(f"joint {j + 1}")
        for i in range(2):
            axes[i, j].grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Tracking errors of all controllers (scenario '{scenario.name}')")
    fig.tight_layout()
    _save(fig, out / "figures" / "errors_all.png")
    plt.close(fig)
    written.append(out / "figures" / "errors_all.png")
    integrators = ", ".join(sorted({_INTEGRATOR_NAMES.get(r.integrator["name"],
                                                          r.integrator["name"])
                                    for r in results.values()}))
    md = (f"# Controller comparison, scenario `{scenario.name}`\n\n"
          f"Generated by `flnn-sym simulate`. True arm under each controller, t ∈ [0, "
          f"{scenario.simulation.t_final:g}] s, {integrators} (rtol "
          f"{scenario.simulation.rtol:g}, atol {scenario.simulation.atol:g}).\n\n"
          f"{comparison_table(summaries)}\n{_integrator_notes(results)}")
    written.append(write_text(out / "comparison.md", md))
    return written


def _integrator_notes(results: dict[str, SimulationResult]) -> str:
    """The fallbacks and cache notes of the runs, as a Markdown list (empty when none)."""
    lines = []
    for name, r in results.items():
        if "fallback" in r.integrator:
            lines.append(f"- {name}: integrated with CVODES instead of the compiled BDF: "
                         f"{r.integrator['fallback'].removesuffix(': CVODES')}.")
    cache = sorted({r.integrator["cache"] for r in results.values() if "cache" in r.integrator})
    lines += [f"- Compiled libraries: {note}." for note in cache]
    return "\nIntegrator notes:\n\n" + "\n".join(lines) + "\n" if lines else ""


def run_simulations(
    *, scenario: Scenario, controllers: tuple[str, ...], out_dir: str | Path,
    log=print,
) -> tuple[dict[str, SimulationResult], dict[str, dict], list[SimulationError]]:
    """Simulate ``controllers`` in turn and write every file of ``flnn-sym simulate``.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controllers : tuple of str
        Which controllers, in order.
    out_dir : str or Path
        Output directory.
    log : callable
        Receives one line per finished run (``print`` by default).

    Returns
    -------
    results : dict
        Controller → SimulationResult, for the runs that finished.
    summaries : dict
        Controller → summary (with the convergence study).
    failures : list of SimulationError
        Runs that diverged or failed; the files of the others are written regardless.

    Notes
    -----
    The comparison (figures and ``comparison.md``) covers the runs that finished.
    """
    results, summaries, failures, told = {}, {}, [], set()
    for name in controllers:
        try:
            result = simulate(scenario=scenario, controller=name)
        except SimulationError as exc:
            failures.append(exc)
            log(f"simulate: {exc}")
            continue
        summary = write_simulation(result, out_dir=out_dir)
        summary["convergence"] = convergence_study(result, scenario=scenario)
        write_json(Path(out_dir) / name / "summary.json", summary)
        results[name], summaries[name] = result, summary
        log(f"simulate: {name}: max |e| (t >= T/2) = {summary['max_abs_e_late']:.4g} rad, "
            f"max |tau| = {max(summary['tau_max_abs']):.4g} N m, "
            f"{summary['wall_s']:.2f} s")
        for key, text in (("fallback", "integrated with CVODES: {}"), ("cache", "{}")):
            note = result.integrator.get(key)
            if note is not None and note not in told:
                told.add(note)
                log(f"simulate: {name}: " + text.format(note.removesuffix(": CVODES")))
    if results:
        write_comparison(results, summaries, out_dir=out_dir, scenario=scenario)
    return results, summaries, failures


_LABELS = {"ct": "computed torque (4)", "nn": "CT + FLNN, no $u_c$",
           "thm1": "Theorem 1", "thm2": "Theorem 2"}


_INTEGRATOR_NAMES = {"csim": "compiled BDF (flnn_sym.simulation.csim)", "cvodes": "CVODES"}
"""How ``comparison.md`` names the integrators."""


def csv_columns(joints: int) -> tuple[str, ...]:
    """Columns of ``trajectory.csv`` for an arm of ``joints`` joints.

    Parameters
    ----------
    joints : int
        n.

    Returns
    -------
    tuple of str
        t, then q, q̇, e, ė, τ, u_c, f̂, f one column per joint (``q1`` … ``qn``), then
        ``W_norm``, ``Delta_hat_norm`` and ``V``.

    Notes
    -----
    ``Delta_hat_norm`` is 0 and ``V`` empty where not defined.
    """
    cols = ["t"]
    for name in ("q", "dq", "e", "de", "tau", "u_c", "f_hat", "f"):
        cols += [f"{name}{j + 1}" for j in range(joints)]
    return (*cols, "W_norm", "Delta_hat_norm", "V")


def _joints(result: SimulationResult) -> int:
    return int(np.asarray(result.outputs["e"]).shape[0])


CSV_COLUMNS = csv_columns(2)
"""Columns of ``trajectory.csv`` of the paper's two-joint arm (:func:`csv_columns`)."""


def _lyapunov_series(result: SimulationResult, W: np.ndarray) -> np.ndarray:
    """V(t) of (13) with ideal weights W: ½xᵀPx + ½tr(W̃ᵀF⁻¹W̃)."""
    x = result.x
    P = result.design.P
    F_inv = np.linalg.inv(result.design.F)
    W_hat = unpack_state(result.s, result.controller, result.design.flnn.neurons,
                         _joints(result))["W_hat"]
    W_tilde = W[:, :, None] - W_hat
    v_x = 0.5 * np.einsum("it,ij,jt->t", x, P, x)
    v_w = 0.5 * np.einsum("ikt,ij,jkt->t", W_tilde, F_inv, W_tilde)
    return v_x + v_w


def convergence_study(result: SimulationResult, *, scenario: Scenario) -> dict:
    """Re-run with both tolerances halved and compare ``max_abs_e_late``.

    Parameters
    ----------
    result : SimulationResult
        A run at the scenario's tolerances.
    scenario : Scenario
        The same scenario.

    Returns
    -------
    dict
        ``rtol, atol`` of the re-run, its ``max_abs_e_late``, the ``relative_change`` and
        ``converged`` (relative change < 1 %); ``note`` when a tolerance was at its lower
        limit (:data:`flnn_sym.scenario.RTOL_RANGE`, :data:`flnn_sym.scenario.MIN_ATOL`)
        and could not be halved.

    Notes
    -----
    |q| in p and the norms in u_c are not smooth, so convergence is shown, not assumed.
    """
    rtol = max(result.integrator["rtol"] / 2, RTOL_RANGE[0])
    atol = max(result.integrator["atol"] / 2, MIN_ATOL)
    at_limit = [name for name, value in (("rtol", rtol), ("atol", atol))
                if value == result.integrator[name]]
    again = simulate(scenario=scenario, controller=result.controller, design=result.design,
                     p=result.p, d=result.d, rtol=rtol, atol=atol)
    a = summarize(result)["max_abs_e_late"]
    b = summarize(again)["max_abs_e_late"]
    change = abs(a - b) / max(abs(a), 1e-300)
    study = {"rtol": rtol, "atol": atol, "max_abs_e_late": b, "relative_change": change,
             "converged": bool(change < 0.01)}
    if at_limit:
        study["note"] = f"{' and '.join(at_limit)} at the lower limit: not halved"
    return study
