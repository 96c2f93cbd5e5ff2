"""What ``flnn-sym sil`` writes: the trajectory, the summary, the models and the figures.

:func:`write_sil` writes one run into a directory: ``trajectory.csv`` (every sample),
``summary.json`` (:meth:`~flnn_sym.sil.run.SilResult.summary`), ``arm.xml`` (the arm's source
model, exact), ``plant.xml`` (MuJoCo's export of the complete model: effects, drives and
options; numbers to MuJoCo's six digits) and ``figures/`` (the tracking errors and torques
against the continuous simulation and the library's own sampled loop, and their
difference). Every file is written atomically (:mod:`flnn_sym.files`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import write_json, write_text
from ..simulation.output import _figure_module, _save
from .run import SilResult

__all__ = ["CSV_COLUMNS", "trajectory_csv", "write_sil", "error_figure", "torque_figure",
           "difference_figure"]

CSV_COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "e1", "e2", "de1", "de2", "q1_measured",
               "q2_measured", "dq1_measured", "dq2_measured", "tau1_command", "tau2_command",
               "tau1_applied", "tau2_applied", "tau_d1", "tau_d2", "W_hat_norm",
               "Delta_hat_norm", "status_torque", "status_step", "e1_own", "e2_own")
"""Columns of ``trajectory.csv``. Per sample t_i: the arm's state and errors, what the
controller measured, the torque the library returned and the one the drives applied over
[t_i, t_i + h), τ_d(t_i), ‖Ŵ‖, ‖Δ̂‖ and the two status codes after the torque, and the error
of the library's own sampled loop at t_i. The last row (the end of the last period) has the
state only."""


def trajectory_csv(result: SilResult) -> str:
    """The text of ``trajectory.csv``.

    Parameters
    ----------
    result : SilResult
        The run.

    Returns
    -------
    str
        A header of :data:`CSV_COLUMNS` and one row per sample (``%.12g``).

    Notes
    -----
    Per-period columns are empty on the last row; ``e1_own``, ``e2_own`` are empty where
    the own sampled loop has no sample.
    """
    run = result.run
    n = run.tau_command.shape[1]
    own = result.own_sampled_loop["e"]
    state = [run.q[0], run.q[1], run.dq[0], run.dq[1], run.e[0], run.e[1], run.de[0],
             run.de[1]]
    period = [run.q_measured[0], run.q_measured[1], run.dq_measured[0], run.dq_measured[1],
              run.tau_command[0], run.tau_command[1], run.tau_applied[0], run.tau_applied[1],
              run.tau_d[0], run.tau_d[1], run.W_hat_norm, run.Delta_hat_norm]
    lines = [",".join(CSV_COLUMNS)]
    for i in range(run.t.size):
        row = [f"{run.t[i] + 0.0:.12g}"] + [f"{c[i] + 0.0:.12g}" for c in state]
        if i < n:
            row += [f"{c[i] + 0.0:.12g}" for c in period]
            row += [str(int(run.status_torque[i])), str(int(run.status_step[i]))]
        else:
            row += [""] * (len(period) + 2)
        row += [f"{own[j, i] + 0.0:.12g}" if i < own.shape[1] else "" for j in range(2)]
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def error_figure(result: SilResult, path: Path) -> None:
    """Tracking errors: the MuJoCo run, the continuous loop and the own sampled loop.

    Parameters
    ----------
    result : SilResult
        The run.
    path : Path
        The PNG to write.

    Returns
    -------
    None
        Writes ``path``.

    Notes
    -----
    One panel per joint.
    """
    plt = _figure_module()
    run = result.run
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    own = result.own_sampled_loop
    for j, ax in enumerate(axes):
        if result.continuous is not None:
            ax.plot(result.continuous.t, result.continuous.outputs["e"][j], color="0.6",
                    lw=2.5, label="continuous closed loop (derived model)")
        ax.plot(own["t"], own["e"][j], "--", color="tab:orange", lw=1,
                label=f"library's own sampled loop (RK4 at {result.timing.rate_hz:g} Hz)")
        ax.plot(run.t, run.e[j], color="tab:blue", lw=0.8,
                label=f"C library against MuJoCo ({result.plant.integrator}, "
                      f"{result.timing.timestep:.3g} s)")
        ax.set_ylabel(f"e{j + 1} [rad]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    effects = ", ".join(result.effects) or "no unmodelled effect"
    axes[0].set_title(f"{result.scenario.name}: {result.controller} at "
                      f"{result.timing.rate_hz:g} Hz against MuJoCo ({effects})", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def torque_figure(result: SilResult, path: Path) -> None:
    """Joint torques: applied by the drives in the MuJoCo run, and of the continuous loop.

    Parameters
    ----------
    result : SilResult
        The run.
    path : Path
        The PNG to write.

    Returns
    -------
    None
        Writes ``path``.

    Notes
    -----
    The drives' saturation, when set, is drawn as dotted lines.
    """
    plt = _figure_module()
    run = result.run
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for j, ax in enumerate(axes):
        if result.continuous is not None:
            ax.plot(result.continuous.t, result.continuous.outputs["tau"][j], color="0.6",
                    lw=2.5, label="continuous closed loop")
        ax.step(run.t[:-1], run.tau_applied[j], where="post", color="tab:blue", lw=0.8,
                label="applied in the MuJoCo run (held over each period)")
        limit = result.scenario.sil.tau_max[j]
        if np.isfinite(limit):
            for sign in (-1, 1):
                ax.axhline(sign * limit, ls=":", color="tab:red", lw=1)
        ax.set_ylabel(f"tau{j + 1} [N m]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def difference_figure(result: SilResult, path: Path) -> None:
    """|e_SIL − e_own| per joint on a log scale: what the physics engine changes.

    Parameters
    ----------
    result : SilResult
        The run.
    path : Path
        The PNG to write.

    Returns
    -------
    None
        Writes ``path``.

    Notes
    -----
    With every effect off this is the difference of MuJoCo's integration and the
    example's RK4 at the sample rate; with effects on, their effect.
    """
    plt = _figure_module()
    run, own = result.run, result.own_sampled_loop
    count = min(run.t.size, own["t"].size)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for j in range(2):
        diff = np.abs(run.e[j, :count] - own["e"][j, :count])
        ax.semilogy(run.t[:count], np.maximum(diff, 1e-18), lw=0.8, label=f"joint {j + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e_MuJoCo − e_own| [rad]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def write_sil(result: SilResult, *, out_dir: str | Path) -> list[Path]:
    """Write one run into ``out_dir``.

    Parameters
    ----------
    result : SilResult
        The run.
    out_dir : str or Path
        The directory (created if missing).

    Returns
    -------
    list of Path
        The files written.

    Notes
    -----
    ``trajectory.csv``, ``summary.json``, ``arm.xml``, ``plant.xml``,
    ``figures/errors.png``, ``figures/torques.png``, ``figures/difference.png``.
    """
    out = Path(out_dir)
    files = [write_text(out / "trajectory.csv", trajectory_csv(result)),
             write_json(out / "summary.json", result.summary()),
             write_text(out / "arm.xml", result.plant.source.text),
             write_text(out / "plant.xml", result.plant.xml)]
    for name, draw in (("errors.png", error_figure), ("torques.png", torque_figure),
                       ("difference.png", difference_figure)):
        path = out / "figures" / name
        draw(result, path)
        files.append(path)
    return files
