"""The ``flnn-sym sil`` command: its options, and the run behind them.

``flnn_sym.cli`` adds the options with :func:`add_sil_arguments` and calls
:func:`run_sil_command`, which checks them, runs :func:`~flnn_sym.sil.run.sil` or
:func:`~flnn_sym.sil.sweep.sweep`, writes the files and prints the summary. Bad input
raises :class:`~flnn_sym.sil.config.SilError` whose field is the option (``--rate-hz``),
which the command line prints as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..codegen import CodegenError
from ..scenario import Scenario
from .config import SilError
from .output import write_sil
from .run import sil
from .sweep import SWEEPS, sweep, write_sweep

__all__ = ["SIL_DESCRIPTION", "add_sil_arguments", "run_sil_command"]

SIL_DESCRIPTION = (
    "Build the scenario's C library (the code codegen writes), load it in process and run "
    "it at the sample rate against MuJoCo's simulation of the true arm, with the unmodelled "
    "effects of the scenario's [sil] section (damping, friction, armature, sensor noise, "
    "measurement delay, drive saturation; all off by default). Checks MuJoCo's M, C dq + G "
    "and G against the derived model and, with every effect off, the run against the "
    "library's own sampled loop at the same rate. Writes DIR/trajectory.csv, "
    "DIR/summary.json, DIR/arm.xml, DIR/plant.xml and DIR/figures/; with --sweep, "
    "DIR/sweep.md, sweep.json, sweep.csv and figures/sweep_EFFECT.png. Needs MuJoCo (pip "
    "install 'flnn_sym[sil]'). Exit 0 a complete run with OK statuses and the checks passed, "
    "1 a fault, a divergence or a failed check, 2 bad input.")
"""The command's ``--help`` description."""

_OPTIONS = {"rate_hz": "--rate-hz", "grid": "--grid", "sweep": "--sweep",
            "controller": "--controller", "tau_max": "--tau-max", "real": "--real"}


def add_sil_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``flnn-sym sil`` (all but ``--scenario``) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.

    Returns
    -------
    None
        Adds ``--controller``, ``--rate-hz``, ``--sweep``, ``--grid``, ``--workers``,
        ``--scheduler``, ``--real``, ``--tau-max`` and ``--out``.

    Notes
    -----
    The values are checked by :func:`run_sil_command`.
    """
    parser.add_argument("--controller", choices=("thm1", "thm2"), default="thm2",
                        help="which controller runs (default: thm2)")
    parser.add_argument("--rate-hz", metavar="R", type=float, default=None,
                        help="sample rate in Hz (default: the scenario's [deployment] "
                             "rate_hz)")
    parser.add_argument("--sweep", choices=tuple(SWEEPS), default=None,
                        help="run a grid of this effect, set alike on both joints, instead of "
                             "one run")
    parser.add_argument("--grid", metavar="V1,V2,...", default=None,
                        help="the sweep's values (default: damping 0-10 N m s/rad, friction "
                             "0-10 N m, delay 0-8 samples, noise 0-0.01 rad)")
    parser.add_argument("--workers", metavar="K", type=int, default=None,
                        help="local worker processes of the sweep (default: one per core)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="run the sweep on this Dask scheduler instead (e.g. "
                             "tcp://10.0.0.5:8786); same results as locally")
    parser.add_argument("--real", choices=("double", "float"), default="double",
                        help="the library's number type (default: double)")
    parser.add_argument("--tau-max", metavar="T1,T2", default=None,
                        help="the library's own torque limits in N m (codegen --tau-max: "
                             "clamp and anti-windup); the drives' saturation is the "
                             "scenario's [sil] tau_max")
    parser.add_argument("--out", metavar="DIR", required=True, help="output directory")


def _values(values) -> str:
    """Numbers for a line of output; — for none."""
    return "—" if not values else ", ".join(f"{v:.4g}" for v in values)


def _checked(args: argparse.Namespace) -> tuple[tuple[float, ...] | None, int]:
    """The grid and the worker count, or a SilError naming the option."""
    if args.sweep is None:
        for option, value in (("--grid", args.grid), ("--workers", args.workers),
                              ("--scheduler", args.scheduler)):
            if value is not None:
                raise SilError(option, "needs --sweep")
    workers = args.workers
    if workers is not None and not 1 <= workers <= 1024:
        shown = workers if abs(workers) < 10**30 else "a huge integer"
        raise SilError("--workers", f"must be an integer in [1, 1024] (got {shown})")
    grid = None
    if args.grid is not None:
        try:
            grid = tuple(float(v) for v in args.grid.split(","))
        except ValueError:
            raise SilError("--grid", f"must be numbers separated by commas (got "
                                     f"{args.grid!r})") from None
    return grid, workers or os.cpu_count() or 1


def run_sil_command(args: argparse.Namespace, *, out: Path, scenario: Scenario) -> int:
    """Run ``flnn-sym sil`` with parsed options.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_sil_arguments`.
    out : Path
        The output directory (checked by the command line).
    scenario : Scenario
        The loaded scenario.

    Returns
    -------
    int
        The exit code: :attr:`~flnn_sym.sil.run.SilResult.exit_code` for one run, 0 for a
        completed sweep (a diverged grid value is a result, not a failure).

    Raises
    ------
    SilError
        Bad input; the field is the option (``--rate-hz``, ``--grid``, …) or a scenario
        field (``sil.delay``).
    SilUnavailable
        Without MuJoCo.

    Notes
    -----
    Nothing is written before the run has succeeded.
    """

    grid, workers = _checked(args)
    tau_max = None if args.tau_max is None else tuple(args.tau_max.split(","))
    try:
        if args.sweep is not None:
            result = sweep(scenario=scenario, effect=args.sweep, controller=args.controller,
                           rate_hz=args.rate_hz, grid=grid, workers=workers,
                           scheduler=args.scheduler, real=args.real, tau_max=tau_max)
        else:
            result = sil(scenario=scenario, controller=args.controller, rate_hz=args.rate_hz,
                         real=args.real, tau_max=tau_max)
    except SilError as exc:
        if exc.field in _OPTIONS:
            raise SilError(_OPTIONS[exc.field], exc.rule) from None
        raise
    except CodegenError as exc:
        raise SilError(_OPTIONS.get(exc.field, f"--{exc.field}"), exc.rule) from None
    except OSError as exc:
        if args.scheduler is None:
            raise
        raise SilError("--scheduler", f"must be the address of a reachable Dask scheduler "
                                      f"({type(exc).__name__}: {exc})") from None
    if args.sweep is not None:
        write_sweep(result, out_dir=out)
        for row in result.rows:
            late = row["late_max_abs_e"]
            print(f"sil: {args.sweep} = {row['value']:g}: "
                  + (f"late max |e| {late:.4g} rad" if late is not None else "stopped")
                  + f", peak |tau| {_values(row['peak_tau_applied'])} N m"
                  + (f"; diverged: {row['diverged']}" if row["diverged"] else ""))
        print(f"sil: wrote {out}/sweep.md, {out}/sweep.json, {out}/sweep.csv, "
              f"{out}/figures/sweep_{args.sweep}.png")
        return 0
    write_sil(result, out_dir=out)
    for line in result.summary_lines():
        print(line)
    print(f"sil: wrote {out}/trajectory.csv, {out}/summary.json, {out}/arm.xml, "
          f"{out}/plant.xml, {out}/figures/")
    return result.exit_code
