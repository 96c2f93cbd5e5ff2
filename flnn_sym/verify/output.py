"""Writing a verification: ``verify.json``, ``verify.md`` and the figures."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..files import json_text, write_bytes, write_text
from ..scenario import Scenario
from .certificate_file import write_certificate
from .results import VerifyReport

__all__ = ["write_verify", "markdown"]


def _figures(report: VerifyReport, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.family": "DejaVu Sans", "svg.hashsalt": "flnn_sym",
                         "path.simplify": False})
    written = []
    for controller, by_label in report.series.items():
        same_run: dict = {}
        for label, sr in by_label.items():
            same_run.setdefault(sr["x_norm"].tobytes(), []).append(label)
        for kind in ("V", "x"):
            fig, ax = plt.subplots(figsize=(7.0, 4.0))
            for j, (label, sr) in enumerate(by_label.items()):
                _plot_series(ax, kind, label, sr, f"C{j}", same_run[sr["x_norm"].tobytes()])
            ax.set_xlabel("time t [s]")
            ax.set_ylabel("V" if kind == "V" else "‖x‖ = ‖[e; ė]‖")
            title = {"V": "Lyapunov function against the comparison bound (20)",
                     "x": "tracking error against the ultimate bound"}[kind]
            ax.set_title(f"{title} ({controller})", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7, loc="best")
            fig.tight_layout()
            buffer = io.BytesIO()
            fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
            plt.close(fig)
            path = out / "figures" / f"{'V_bound' if kind == 'V' else 'x_bound'}_{controller}.png"
            write_bytes(path, buffer.getvalue())
            written.append(path)
    return written


def _plot_series(ax, kind: str, label: str, sr: dict, color: str, labels: list) -> None:
    """One certificate's curves: V and (20), or ‖x‖ (once per run), the envelope and b."""
    if kind == "x" and labels[0] == label:
        ax.semilogy(sr["t"], np.maximum(sr["x_norm"], 1e-300), "-", color=color,
                    label=f"‖x(t)‖, {' and '.join(labels)}"
                          + (" (same run)" if len(labels) > 1 else ""))
    if kind == "V":
        ax.semilogy(sr["t"], np.maximum(sr["V"], 1e-300), "-", color=color,
                    label=f"V(t), {label}")
        ax.semilogy(sr["t"], sr["bound20"], "--", color=color, label=f"bound (20), {label}")
    else:
        ax.semilogy(sr["t"], sr["envelope"], ":", color=color,
                    label=f"envelope of (20), {label}")
        ax.axhline(sr["x_bound"], ls="--", color=color,
                   label=f"ultimate bound {sr['x_bound']:.3g}, {label}")


def _fmt(value, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


_CONSTANT_KEYS = ("gamma", "lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm", "c0", "m", "kappa",
                  "kappa1", "kappa2", "nu", "lam_max_F_inv", "lam_max_Gamma_inv", "W_norm",
                  "eps_N", "eta", "Delta_norm", "lam", "delta", "delta_over_lam", "x_bound",
                  "W_tilde_bound", "Delta_tilde_bound")


def _tightness_md(entry: dict) -> list[str]:
    lines = ["### Tightness", "",
             "| certificate | design | γ | λ | δ | bound on limsup ‖x‖ | observed "
             "limsup ‖x‖ | ratio | closure |", "|---|---|---|---|---|---|---|---|---|"]
    for row in entry["tightness"]:
        lines.append(f"| {row['certificate']} | {row['design']} | {_fmt(row['gamma'])} | "
                     f"{_fmt(row['lam'])} | {_fmt(row['delta'])} | "
                     f"{_fmt(row['x_bound'])} | {_fmt(row['observed_limsup_x'])} | "
                     f"{_fmt(row['tightness_ratio'])} | "
                     f"{'inside S' if row['closure'] else 'fails'} |")
    return lines + [""]


def _certificate_md(label: str, cert: dict) -> list[str]:
    c = cert["constants"]
    lines = [f"### Certificate `{label}` ({cert['design']}): {cert['verdict']}", ""]
    keys = [k for k in _CONSTANT_KEYS if k in c]
    lines.append("| " + " | ".join(keys) + " |")
    lines.append("|" + "---|" * len(keys))
    lines.append("| " + " | ".join(_fmt(c[k], 6) if not isinstance(c[k], list) else
                                   ", ".join(_fmt(v, 6) for v in c[k])
                                   for k in keys) + " |")
    fit = c["fit"]
    where = fit.get("argmax") or fit.get("tightest")
    if where:
        optimal = "optimal" if fit["optimal"] else "NOT optimal"
        lines += ["", f"Fit: {fit['solver']} {fit['status']}, relative duality gap "
                      f"{fit['relative_gap']:.1e} ({optimal}), "
                      f"{fit['working_set']} constraints in the working set. "
                      f"{'Largest residual' if 'argmax' in fit else 'Tightest sample'}"
                      f" at t = {where['t']:.4g} s, e = {_fmt(where['e'][0])}, "
                      f"{_fmt(where['e'][1])}, ė = {_fmt(where['de'][0])}, "
                      f"{_fmt(where['de'][1])}, arm {where['arm']}, d = {where['d']} "
                      f"({where['source']})."]
    eps = c.get("proof", {}).get("eps_N")
    if eps:
        arms = "the true arm" if eps.get("arms") == "true" else "every arm of the box"
        any_W = eps.get("lower_any_W")
        best = (f" No W of the network can do better than {_fmt(any_W, 5)} on S (the LP "
                f"dual on samples of S, in interval arithmetic), so ε_N is "
                f"{_fmt(eps['eps_N'] / any_W, 3)}× the least of its form."
                if any_W and any_W > 0 else "")
        lines += ["", f"ε_N proved: ‖f − Wᵀφ‖ <= {_fmt(eps['eps_N'], 8)} on S "
                      f"({eps['time']['statement']}; {arms}; every disturbance in range), by "
                      f"branch and bound in outward-rounded affine arithmetic over "
                      f"{eps['boxes']} boxes; a point attains {_fmt(eps['lower'], 8)} "
                      f"(gap {eps['gap']:.2%}).{best}"]
    lines += ["", "| # | check | verdict | worst relative margin | detail |",
              "|---|---|---|---|---|"]
    for chk in cert["checks"]:
        margin = chk["worst"].get("relative_margin", chk["worst"].get("margin"))
        lines.append(f"| {chk['check']} | `{chk['id']}` {chk['statement']} | "
                     f"{chk['status']} | {_fmt(margin, 3)} | "
                     f"{_cell(chk['detail'])} |")
    return lines + [""]


def _monte_carlo_md(mc: dict) -> list[str]:
    lines = [f"### Monte Carlo: {mc['runs']} runs, {len(mc['failed_runs'])} stopped early", ""]
    for label in (k for k in mc if k not in ("runs", "failed_runs")):
        item = mc[label]
        lines += [f"Certificate `{label}`: tightness ratio "
                  + ", ".join(f"{k} {_fmt(v)}" for k, v in item["tightness_ratio"].items())
                  + ".", "", "| check | violated | inconclusive | held | proved | "
                             "worst relative margin (run) |", "|---|---|---|---|---|---|"]
        for cid, e in item["checks"].items():
            lines.append(f"| `{cid}` | {e['violated']} | {e['inconclusive']} | "
                         f"{e['held on samples']} | {e['proved']} | "
                         f"{_fmt(e['worst_relative_margin'], 3)} ({e['worst_run']}) |")
        lines.append("")
    return lines


def markdown(data: dict) -> str:
    """``verify.md``: the verdict, then per controller the tightness, certificates, Monte Carlo.

    Parameters
    ----------
    data : dict
        :meth:`VerifyReport.as_dict` (the content of ``verify.json``).

    Returns
    -------
    str
        The Markdown text, ending in a newline.

    Notes
    -----
    Rendered from the JSON content, so the two files cannot disagree.
    """
    lines = [f"# Verification of the ultimate bounds, scenario `{data['scenario']}`", "",
             f"Generated by `flnn-sym verify`. **Verdict: {data['verdict']}** "
             f"(exit code {data['exit_code']}).", ""]
    if data["fault"]:
        lines += [f"Injected fault `{data['fault']}`: {data['fault_description']}.", ""]
    lines += ["Verdicts: *proved* (exact rational or interval arithmetic), *held on samples* "
              "(every output sample, 10 ms apart, not proven between them), *violated* (with "
              "the counterexample), *inconclusive* (with the reason).", ""]
    for controller, entry in data["controllers"].items():
        lines += [f"## {controller}", "", f"Samples of S: {entry['sample_set']}.", ""]
        lines += _tightness_md(entry)
        for label, cert in entry["certificates"].items():
            lines += _certificate_md(label, cert)
        if "monte_carlo" in entry:
            lines += _monte_carlo_md(entry["monte_carlo"])
    return "\n".join(lines) + "\n"


def write_verify(report: VerifyReport, *, out_dir: str | Path,
                 scenario: Scenario | None = None) -> list[Path]:
    """Write ``verify.json``, ``verify.md``, the figures and (given the scenario) the certificate.

    Parameters
    ----------
    report : VerifyReport
        From :func:`flnn_sym.verify.verify`.
    out_dir : str or Path
        Output directory.
    scenario : Scenario or None
        The scenario verified; when given, ``certificate.json`` is written too
        (:func:`flnn_sym.verify.certificate_file.write_certificate`).

    Returns
    -------
    list of Path
        Files written.

    Notes
    -----
    The JSON boundary: the report becomes a dict here (:meth:`VerifyReport.as_dict`). Every
    file is written atomically and is byte-for-byte reproducible, except the one field
    ``wall_times_s`` of ``verify.json``; the PNGs carry no software tag or time.
    """
    out = Path(out_dir)
    data = report.as_dict()
    written = [write_text(out / "verify.json", json_text(data)),
               write_text(out / "verify.md", markdown(data))]
    written += _figures(report, out)
    if scenario is not None:
        written.append(write_certificate(report, scenario, out_dir=out))
    return written
