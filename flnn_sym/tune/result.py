"""What ``flnn-sym tune`` found, and the files it writes.

:class:`TuneResult` holds the tuned scenario, the rows of the paper design and the Pareto
front, and the summary; :func:`write_tune` writes ``tuned.toml``, ``certificate.json``,
``tune.json``, ``tune.md`` and the Pareto figure (:func:`pareto_figure`).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import json_text, write_bytes, write_text
from ..scenario import Scenario, scenario_to_toml
from ..verify import write_certificate
from ..verify.verdict import jsonable

__all__ = ["TuneResult", "pareto_figure", "write_tune"]


@dataclass(frozen=True)
class TuneResult:
    """What :func:`flnn_sym.tune.search.tune` found.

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
    # imported when first used: matplotlib takes 0.8 s, which only a figure should pay
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [write_text(out / "tuned.toml", scenario_to_toml(result.tuned)),
             write_text(out / "tune.json", json_text(result.as_dict())),
             write_text(out / "tune.md", _markdown(result))]
    if result.certificate_report is not None:
        files.append(write_certificate(result.certificate_report, result.tuned, out_dir=out))
    if result.theorem == "thm2":
        (out / "figures").mkdir(exist_ok=True)
        pareto_figure(result, out / "figures" / "pareto.png")
        files.append(out / "figures" / "pareto.png")
    return files


