"""The ``enclose`` command: prove the enclosure of a run, or re-check a certificate.

``add_arguments(parser)`` (:mod:`.arguments`) adds the options to an :mod:`argparse` parser
and ``run(args)``
executes them: it encloses the scenario's run (:func:`flnn_sym.enclosure.run.enclose_run`) and
writes ``summary.json``, ``certificate.json`` and ``enclosure.png`` into ``--out`` (each written
to a temporary file and renamed into place), or with ``--check FILE`` re-verifies a certificate
(:func:`flnn_sym.enclosure.certificate.check_certificate`). Exit codes: 0 proved (or the
certificate holds), 1 not proved (the breakdown is printed) or refuted, 2 bad input (one line
naming the field and the rule, no traceback).
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path

import numpy as np

from .certificate import certificate_of, check_certificate
from .run import EnclosureInputError, EnclosureResult, enclose_run
from .sources import (
    CompilerUnavailable,
    ScenarioError,
    load_scenario,
    quiet_log,
    simulate,
    write_bytes,
    write_json,
)

__all__ = ["run", "figure_png"]


def _int_arg(text: str, name: str) -> int:
    try:
        return int(str(text), 10)
    except ValueError:
        raise EnclosureInputError(name, f"must be an integer (got {text!r})") from None


def figure_png(result: EnclosureResult, reference=None) -> bytes:
    """The enclosure of e₁, e₂ over the run, the simulated run over it, and the widths.

    Parameters
    ----------
    result : EnclosureResult
        The enclosure.
    reference : SimulationResult or None
        A simulated run drawn over the enclosure.

    Returns
    -------
    bytes
        A PNG.

    Notes
    -----
    The bands are the output ranges of every step's sub-intervals.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    pieces = result.settings.pieces
    t_lo, lo, hi = [], [], []
    for r in result.steps:
        for i in range(pieces):
            t_lo.append(r.t + r.h * (i + 0.5) / pieces)
            lo.append(r.outputs.lo[i])
            hi.append(r.outputs.hi[i])
    t_arr, lo_arr, hi_arr = np.array(t_lo), np.array(lo), np.array(hi)
    for j, ax in enumerate(axes[:2]):
        if t_arr.size:
            ax.fill_between(t_arr, lo_arr[:, j], hi_arr[:, j], color="tab:blue", alpha=0.4,
                            label="proved enclosure")
        if reference is not None:
            ax.plot(reference.t, reference.outputs["e"][j], color="k", lw=0.6,
                    label="simulation")
        ax.set_ylabel(f"e{j + 1} [rad]")
        ax.legend(loc="upper right", fontsize=8)
    axes[2].semilogy(result.width["t"], np.maximum(result.width["max"], 1e-300),
                     color="tab:red")
    axes[2].set_ylabel("largest box width")
    axes[2].set_xlabel("t [s]")
    verdict = "proved" if result.proved else "not proved"
    fig.suptitle(f"{result.scenario}, {result.controller}: enclosure over "
                 f"[0, {result.t_final:g}] s ({verdict})")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _check(path: str, threads: int) -> int:
    try:
        cert = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise EnclosureInputError("--check", f"must name a readable JSON certificate ({exc})") \
            from None
    if not isinstance(cert, dict):
        raise EnclosureInputError("--check", "must name a JSON object (a certificate)")
    verdict = check_certificate(cert, threads=threads)
    print(("certificate holds: " if verdict.ok else "certificate refuted: ") + verdict.reason)
    return 0 if verdict.ok else 1


def run(args: argparse.Namespace) -> int:
    """Execute ``enclose`` with parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        From a parser set up by :func:`add_arguments`.

    Returns
    -------
    int
        0 proved (or the certificate holds), 1 not proved or refuted, 2 bad input.

    Notes
    -----
    Bad input prints one line ``flnn-sym: error: <field> <rule>`` to stderr; the output files are
    written only after the enclosure ends, each atomically.
    """
    try:
        threads = _int_arg(args.threads, "--threads")
        if args.check is not None:
            return _check(args.check, threads)
        scenario = load_scenario(args.scenario)
        log = quiet_log if args.quiet else (lambda line: print(line, file=sys.stderr))
        result = enclose_run(scenario, args.controller, t_final=args.t_final,
                             order=_int_arg(args.order, "--order"), tolerance=args.tolerance,
                             width_limit=args.width_limit, threads=threads, log=log)
    except (EnclosureInputError, ScenarioError, ValueError) as exc:
        print(f"flnn-sym: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    except CompilerUnavailable as exc:
        print(f"flnn-sym: error: no working C compiler ({exc.reason.splitlines()[0]})",
              file=sys.stderr)
        return 2
    out = Path(args.out)
    summary = result.summary()
    write_json(out / "certificate.json", certificate_of(result))
    if not args.no_figure:
        try:
            reference = simulate(scenario=scenario, controller=args.controller,
                                 t_final=round(result.t_final / scenario.simulation.dt)
                                 * scenario.simulation.dt)
        except Exception as exc:  # noqa: BLE001 — the figure is drawn without the run then
            reference, summary["figure_note"] = None, f"no simulated run drawn: {exc}"
        write_bytes(out / "enclosure.png", figure_png(result, reference))
    write_json(out / "summary.json", summary)
    if result.proved:
        e = result.max_abs_e
        x = result.max_norm_x
        print(f"proved: over [{result.t_final / 2:g}, {result.t_final:g}] s max|e1| in "
              f"[{e[0][0]:.6g}, {e[0][1]:.6g}], max|e2| in [{e[1][0]:.6g}, {e[1][1]:.6g}], "
              f"max||x|| in [{x[0]:.6g}, {x[1]:.6g}] ({len(result.steps)} steps, "
              f"{result.wall_s:.1f} s)")
        return 0
    b = result.breakdown
    print(f"not proved: stopped at t = {b.t:.6g} s"
          + (f", component {summary['breakdown']['component_name']}" if b.component is not None
             else "") + f": {b.reason}")
    return 1
