"""flnn-sym: the robust FLNN computed-torque controller of Bai, Fang and Ge (2001), from the
paper to verified C.

``report`` runs the whole pipeline on a scenario and writes one report (Markdown, HTML and
JSON). The stages on their own: ``derive`` writes the symbolic derivation and its machine
checks; ``simulate`` runs the closed loop under each controller; ``verify`` checks the
ultimate bounds of Theorems 1 and 2 along simulated runs and writes a certificate;
``check-certificate`` re-verifies that certificate from scratch; ``tune`` searches the design
for the smallest proved bound within the arm's torque limits; ``codegen`` writes the
controller as a C99 library; ``sil`` runs the generated C against MuJoCo's simulation of
the arm (software in the loop); ``enclose`` proves an enclosure of the run itself by
validated integration; ``bench`` measures speed against baselines run in the same process;
``scenario show`` prints the resolved scenario as TOML and ``scenario list`` the packaged
ones.

Every command takes ``--scenario FILE`` (a file or a packaged scenario's name; default:
``paper``) and is a
thin layer over a public function of the package. Bad input gives a one-line message that
names the field and the rule, and exit code 2.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import textwrap
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from . import __version__
from .scenario import ScenarioError, load_scenario, scenario_to_toml

__all__ = ["UsageError", "build_parser", "main", "plain_text", "run"]

CONTROLLER_CHOICES = ("ct", "nn", "thm1", "thm2", "all")


class UsageError(ValueError):
    """Bad command-line input. ``str(err)`` is one line naming the option and the rule.

    Parameters
    ----------
    field : str
        The option, e.g. ``--out``.
    rule : str
        The rule it breaks.

    Notes
    -----
    :func:`main` prints it as ``flnn-sym: error: <message>`` and returns 2.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"option '{field}' {rule}" if field else rule)


_ROLE = re.compile(r":(?:func|mod|class|meth|attr|data|obj|exc):`~?([^`<]+?)(?: <[^>]*>)?`")
_LITERAL = re.compile(r"``(.+?)``|`([^`]+)`", flags=re.DOTALL)

EXIT_CODES = """exit codes:
  0  done: every check holds (report: complete, nothing failed or violated)
  1  a check failed, a bound or a certificate's claim is violated or tune's limits are
     infeasible
  2  bad input: a one-line message names the field and the rule
  3  inconclusive (report: only with --strict; check-certificate: held on samples or
     inconclusive)
  4  verify: nothing is violated, but a design is proved not certifiable"""
"""The exit codes of every command, shown at the end of ``flnn-sym --help``."""


def plain_text(text: str) -> str:
    """A docstring's reStructuredText inline markup removed, for ``--help``.

    Parameters
    ----------
    text : str
        Text with roles (``:func:`x```), literals (````x````) and interpreted text
        (```x```).

    Returns
    -------
    str
        The same text with the markup removed and the names kept (``:func:`~a.b``` gives
        ``b``'s full name ``a.b``).

    Notes
    -----
    The help texts come from docstrings, which are written for Sphinx and numpydoc; a
    terminal shows them as plain text.
    """
    text = _ROLE.sub(lambda m: m.group(1), text)
    return _LITERAL.sub(lambda m: m.group(1) if m.group(1) is not None else m.group(2), text)


def _filled(text: str, width: int = 88) -> str:
    """Each blank-line separated paragraph of ``text`` refilled to ``width`` columns."""
    paragraphs = [" ".join(p.split()) for p in text.strip().split("\n\n")]
    return "\n\n".join(textwrap.fill(p, width, break_on_hyphens=False) for p in paragraphs
                       if p)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and raise instead of exiting."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        raise UsageError("", f"{self.prog}: {message}")


def _scenario_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", metavar="FILE", default=None,
                        help="scenario TOML file or packaged scenario name (default: "
                             "'paper'; see 'flnn-sym scenario list' and 'scenario show')")


def _paper_arm(scenario, command: str):
    """The scenario, when its arm is the paper's; else a UsageError naming what serves it."""
    if scenario.is_paper_arm:
        return scenario
    raise UsageError("--scenario", f"must be a scenario of the paper's two-link arm for "
                                   f"{command} (this one's arm is a {scenario.robot.kind} arm "
                                   f"of {scenario.joints} joints; 'flnn-sym simulate' runs it)")


def _out_dir(value: str, option: str = "--out") -> Path:
    if not value or "\0" in value:
        raise UsageError(option, "must name a directory (got an empty name or a NUL byte)")
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise UsageError(option, f"must name a directory, and {path} is a file")
    # A directory that does not exist yet is created, which fails (with a traceback, after
    # all the work) when one of its parents is a file: check that here too.
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(option, f"must name a directory, and {parent} is a file")
            break
    return path


# --------------------------------------------------------------------------- commands
def _cmd_derive(args: argparse.Namespace) -> int:
    from .derivation.derive import derive, write_derivation

    out = _out_dir(args.out)
    scenario = load_scenario(args.scenario)
    start = time.perf_counter()
    derivation = derive(scenario)
    write_derivation(derivation, out_dir=out)
    failed = [c for c in derivation.checks if not c.passed]
    elapsed = time.perf_counter() - start
    print(f"derive: {len(derivation.checks)} checks, {len(failed)} failed, "
          f"{elapsed:.1f} s; wrote {out}/")
    for c in failed:
        print(f"  FAILED {c.id} {c.equation}: {c.detail}")
    return 1 if failed else 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .simulation.output import run_simulations

    out = _out_dir(args.out)
    scenario = load_scenario(args.scenario)
    names = CONTROLLER_CHOICES[:-1] if args.controller == "all" else (args.controller,)
    _, _, failures = run_simulations(scenario=scenario, controllers=names, out_dir=out)
    print(f"simulate: wrote {out}/")
    return 1 if failures else 0


def _cmd_bench(args: argparse.Namespace) -> int:
    import json

    from .benchmarks import BenchmarksMissing, benchmarks_module

    try:
        bench = benchmarks_module("bench")
    except BenchmarksMissing as exc:
        raise UsageError("", f"bench: {exc}") from None
    BENCHES, format_table, run_benches = bench.BENCHES, bench.format_table, bench.run_benches
    if args.only is not None and args.only not in BENCHES:
        raise UsageError("--only", f"must be one of {', '.join(BENCHES)} (got {args.only!r})")
    scenario = _paper_arm(load_scenario(args.scenario), "bench")
    entries = run_benches(scenario=scenario, only=args.only,
                          log=None if args.json else print)
    if args.json:
        print(json.dumps(entries, indent=2))
    else:
        print()
        print(format_table(entries))
    return 0


def _cmd_codegen(args: argparse.Namespace) -> int:
    import dataclasses

    from .codegen import (
        CODEGEN_CONTROLLERS,
        CodegenError,
        default_limits,
        generate_library,
        validate_c_identifier,
    )

    try:
        validate_c_identifier(args.prefix)
    except CodegenError as exc:
        raise UsageError("--prefix", exc.rule) from None
    out = _out_dir(args.out)
    scenario = _paper_arm(load_scenario(args.scenario), "codegen")
    names = CODEGEN_CONTROLLERS if args.controller == "all" else (args.controller,)
    try:
        tau_max = None if args.tau_max is None else tuple(args.tau_max.split(","))
        limits = default_limits(scenario)
        for name in ("q_max", "dq_max", "ddq_max", "h_max"):
            value = getattr(args, name)
            if value is not None:
                try:
                    number = float(value)
                except ValueError:
                    raise CodegenError(name, f"must be a number (got {value!r})") from None
                limits = dataclasses.replace(limits, **{name: number})
        files = generate_library(scenario=scenario, out_dir=out, controllers=names,
                                 prefix=args.prefix, real=args.real, tau_max=tau_max,
                                 limits=limits)
    except CodegenError as exc:
        raise UsageError(f"--{exc.field.replace('_', '-')}", exc.rule) from None
    print(f"codegen: wrote {len(files)} files ({', '.join(names)}, prefix {args.prefix}) to "
          f"{out}/; build and run: make -C {out} && {out}/example")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .report.build import build_report, default_report_dir

    scenario = _paper_arm(load_scenario(args.scenario), "report")
    out = _out_dir(args.out) if args.out is not None else default_report_dir(scenario)
    if out.exists() and not out.is_dir():
        raise UsageError("--out", f"must name a directory, and {out} is a file")
    result = build_report(scenario=scenario, out_dir=out, quiet=args.quiet, strict=args.strict)
    return result.exit_code


def _cmd_verify(args: argparse.Namespace) -> int:
    from .verify import FAULTS, verify, write_verify
    from .verify.montecarlo import SchedulerError, check_scheduler

    if args.fault is not None and args.fault not in FAULTS:
        raise UsageError("--fault", f"must be one of {', '.join(FAULTS)} (got {args.fault!r})")
    for option, value, low, high in (("--monte-carlo", args.monte_carlo, 0, 10**6),
                                     ("--seed", args.seed, 0, 2**64 - 1),
                                     ("--workers", args.workers, 1, 1024)):
        if value is not None and not low <= value <= high:
            raise UsageError(option, f"must be an integer in [{low}, {high}] (got "
                                     f"{value if abs(value) < 10**30 else 'a huge integer'})")
    if args.scheduler is not None:   # before any work: a bad address costs seconds, not minutes
        try:
            check_scheduler(args.scheduler, in_process=False)
        except SchedulerError as exc:
            raise UsageError("--scheduler", exc.rule) from None
    out = _out_dir(args.out)
    scenario = _paper_arm(load_scenario(args.scenario), "verify")
    controllers = ("thm1", "thm2") if args.controller == "both" else (args.controller,)
    try:
        report = verify(scenario=scenario, controllers=controllers,
                        monte_carlo=args.monte_carlo, seed=args.seed, workers=args.workers,
                        scheduler=args.scheduler, tighten=not args.no_tighten,
                        fault=args.fault)
    except SchedulerError as exc:   # the scheduler went away between the check and the work
        raise UsageError("--scheduler", exc.rule) from None
    except OSError as exc:
        if args.scheduler is None:
            raise
        raise UsageError("--scheduler", f"must be the address of a reachable Dask scheduler "
                                        f"({type(exc).__name__}: "
                                        f"{' '.join(str(exc).split())[:200]})") from None
    write_verify(report, out_dir=out, scenario=scenario)
    *lines, last = report.summary_lines()
    for line in lines:
        print(line)
    print(f"{last}; wrote {out}/verify.json, {out}/verify.md, {out}/certificate.json, "
          f"{out}/figures/")
    return report.exit_code


def _cmd_check_certificate(args: argparse.Namespace) -> int:
    from .certify.recheck import check_certificate
    from .certify.recheck_file import CertificateFileError, read_certificate_file

    path = Path(args.file)
    if not args.file or "\0" in args.file:
        raise UsageError("FILE", "must name a certificate file (got an empty name or a NUL "
                                 "byte)")
    try:
        document = read_certificate_file(path)
    except CertificateFileError as exc:
        raise UsageError("FILE", str(exc)) from None
    seconds = args.prove_seconds
    if not (math.isfinite(seconds) and 0 <= seconds <= 86_400):
        raise UsageError("--prove-seconds", f"must be a number of seconds in [0, 86400] "
                                            f"(got {seconds!r})")
    scenario = (_paper_arm(load_scenario(args.scenario), "check-certificate")
                if args.scenario is not None else None)
    try:
        result = check_certificate(document, scenario=scenario, prove_seconds=seconds,
                                   log=print)
    except CertificateFileError as exc:
        raise UsageError("", f"{path}: {exc}") from None
    for line in result.summary_lines():
        print(line)
    return result.exit_code


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tune.parameters import GAIN_PAIRS
    from .tune.result import write_tune
    from .tune.search import TuneError, tune

    for option, value, low, high in (("--budget", args.budget, 1, 10**6),
                                     ("--monte-carlo", args.monte_carlo, 0, 10**4),
                                     ("--seed", args.seed, 0, 2**64 - 1)):
        if not low <= value <= high:
            raise UsageError(option, f"must be an integer in [{low}, {high}] (got "
                                     f"{value if abs(value) < 10**30 else 'a huge integer'})")
    if args.search_gains and args.controller != "thm2":
        raise UsageError("--search-gains", "searches the gains for Theorem 2 only; use it "
                                           "with --controller thm2")
    if args.gain_pairs is not None and not args.search_gains:
        raise UsageError("--gain-pairs", "needs --search-gains")
    pairs = GAIN_PAIRS if args.gain_pairs is None else args.gain_pairs
    if not 4 <= pairs <= 10**4:
        raise UsageError("--gain-pairs", f"must be an integer in [4, 10000] (got "
                                         f"{pairs if abs(pairs) < 10**30 else 'a huge integer'})")
    out = _out_dir(args.out)
    scenario = _paper_arm(load_scenario(args.scenario), "tune")
    if args.controller == "thm2" and not any(v < float("inf")
                                             for v in scenario.actuators.tau_max):
        raise UsageError("--scenario", "must set [actuators] tau_max for tune: without a "
                                       "torque limit the proved bound falls without limit "
                                       "as the gains grow")
    try:
        result = tune(scenario=scenario, theorem=args.controller, budget=args.budget,
                      monte_carlo=args.monte_carlo, seed=args.seed,
                      search_gains=args.search_gains, gain_pairs=pairs)
    except TuneError as exc:
        print(f"flnn-sym: {exc}", file=sys.stderr)
        return 1
    write_tune(result, out_dir=out)
    code = result.summary.get("verify", {}).get("exit_code", 0)
    print(f"tune: {result.summary['tuned']} -> {out}/tuned.toml; verify on it: "
          f"{result.summary.get('verify', {}).get('summary', 'not run')}; wrote {out}/")
    return 0 if code in (0, 4) else code


def _cmd_sil(args: argparse.Namespace) -> int:
    from .codegen import CodegenError
    from .sil import SilError, SilUnavailable, run_sil_command

    out = _out_dir(args.out)
    try:
        scenario = _paper_arm(load_scenario(args.scenario), "sil")
        return run_sil_command(args, out=out, scenario=scenario)
    except SilError as exc:   # an option's field is the option itself, e.g. --rate-hz
        option = exc.field.startswith("--")
        raise UsageError(exc.field if option else "", exc.rule if option else str(exc)) \
            from None
    except (SilUnavailable, CodegenError) as exc:
        raise UsageError("", str(exc)) from None

def _cmd_scenario_show(args: argparse.Namespace) -> int:
    if args.robot is not None:
        from .scenario import scenario_from_toml
        from .scenario.robots import urdf_scenario_text

        if args.scenario is not None:
            raise UsageError("--robot", "cannot be given with --scenario")
        joints = [j for j in args.joints.split(",") if j] if args.joints else None
        scenario = scenario_from_toml(urdf_scenario_text(args.robot, joints=joints))
        sys.stdout.write(scenario_to_toml(scenario))
        return 0
    sys.stdout.write(scenario_to_toml(load_scenario(args.scenario)))
    return 0


def _cmd_scenario_list(args: argparse.Namespace) -> int:
    from .scenario import PACKAGED

    for name in PACKAGED:
        scenario = load_scenario(name)
        print(f"{name:10s} {scenario.robot.kind:7s} {scenario.joints} joints  "
              f"{scenario.description}")
    return 0


def _add_derive(sub) -> None:
    """Add the ``derive`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("derive", help="derive the design symbolically and check every step",
                       description="Derive the dynamics, the error system and the Lyapunov "
                                   "bounds; write Markdown documents and checks.json. Exit 1 "
                                   "if any check fails.")
    _scenario_option(p)
    p.add_argument("--out", metavar="DIR", default="derivations",
                   help="output directory (default: derivations/)")
    p.set_defaults(func=_cmd_derive)


def _add_simulate(sub) -> None:
    """Add the ``simulate`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("simulate", help="simulate the closed loop under each controller",
                       description="Simulate the true arm under plain computed torque (ct), "
                                   "CT + FLNN without u_c (nn), Theorem 1 (thm1) and Theorem 2 "
                                   "(thm2); write DIR/<controller>/trajectory.csv and "
                                   "summary.json, DIR/figures/ and DIR/comparison.md. Exit 1 if "
                                   "a run diverges (the other runs are still written).")
    _scenario_option(p)
    p.add_argument("--controller", choices=CONTROLLER_CHOICES, default="all",
                   help="which controller to simulate (default: all)")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory")
    p.set_defaults(func=_cmd_simulate)


def _add_bench(sub) -> None:
    """Add the ``bench`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("bench", help="time flnn_sym against baselines run in the same process",
                       description="Time each bench entry against a straightforward baseline "
                                   "run in the same process and print the ratio (how many "
                                   "times faster). Entries: simulate_thm1 (the default, "
                                   "compiled simulation vs SciPy LSODA over NumPy), "
                                   "simulate_compiled_vs_cvodes, simulate_batch_thm1 (a batch "
                                   "on two threads vs one by one), and the C controller step "
                                   "when codegen is available.")
    _scenario_option(p)
    p.add_argument("--json", action="store_true",
                   help="print one JSON list, an entry per benchmark (name, value, unit, "
                        "baseline, baseline_value, ratio, ...)")
    p.add_argument("--only", metavar="NAME", default=None, help="run just this entry")
    p.set_defaults(func=_cmd_bench)


def _add_codegen(sub) -> None:
    """Add the ``codegen`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("codegen", help="write the controller as a C99 library for a real-time "
                                       "loop",
                       description="Write a self-contained C99 library of the Theorem 1 and/or "
                                   "Theorem 2 controller with the scenario's design baked in: "
                                   "CasADi-generated kernels, a small API (DIR/<prefix>.h), an "
                                   "example that runs the controller at 1 kHz against the "
                                   "simulated arm, test vectors, a Makefile and a "
                                   "CMakeLists.txt. Build and run: make -C DIR && DIR/example.")
    _scenario_option(p)
    p.add_argument("--controller", choices=("thm1", "thm2", "all"), default="all",
                   help="which controller(s) the library contains (default: all)")
    p.add_argument("--prefix", metavar="NAME", default="flnn",
                   help="prefix of every C symbol and file name: a C identifier, not a "
                        "keyword (default: flnn)")
    p.add_argument("--out", metavar="DIR", required=True,
                   help="output directory; replaced as a whole, so it must be new, empty or "
                        "an earlier codegen output")
    p.add_argument("--real", choices=("double", "float"), default="double",
                   help="the library's number type: float for an FPU with single precision "
                        "only, e.g. Cortex-M4F (default: double)")
    p.add_argument("--tau-max", metavar="T1,T2", default=None,
                   help="optional joint torque limits in N m: the torque is clamped and the "
                        "adaptation frozen while it is (anti-windup; outside the theorems' "
                        "assumptions). Default: no limit")
    p.add_argument("--q-max", metavar="RAD", default=None,
                   help="plausibility limit on |q_i| and |q_d_i|: beyond it a torque call "
                        "is a latched fault (default: 100 rad)")
    p.add_argument("--dq-max", metavar="RAD_S", default=None,
                   help="plausibility limit on |dq_i| and |dq_d_i| (default: 50 rad/s)")
    p.add_argument("--ddq-max", metavar="RAD_S2", default=None,
                   help="plausibility limit on |ddq_d_i| (default: 1000 rad/s^2)")
    p.add_argument("--h-max", metavar="S", default=None,
                   help="largest sample period the step accepts (default: 10 periods of "
                        "[deployment] rate_hz, 0.01 s at 1 kHz)")
    p.set_defaults(func=_cmd_codegen)


def _add_report(sub) -> None:
    """Add the ``report`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("report", help="derive, simulate, verify and generate C, then write "
                                      "one report",
                       description="Run derive -> simulate -> verify -> codegen -> certified "
                                   "design (the stored tune run, its bound proved again) on "
                                   "the scenario and write report.md (opening with a summary), "
                                   "a self-contained report.html (MathML, no network), "
                                   "results.json and figures/ into DIR (default "
                                   "reports/<scenario name>/). The directory is replaced only "
                                   "when the new report is complete. Exit 0 when it is "
                                   "complete and nothing failed or was violated (an "
                                   "inconclusive certificate is a verdict in the report), 1 if "
                                   "a check fails or a bound is violated, 3 if inconclusive "
                                   "under --strict.")
    _scenario_option(p)
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory (default: reports/<scenario name>/)")
    p.add_argument("--quiet", action="store_true", help="print nothing (for scripts)")
    p.add_argument("--strict", action="store_true",
                   help="exit 3 when the verification is inconclusive (default: exit 0, the "
                        "verdict is written in the report and printed)")
    p.set_defaults(func=_cmd_report)


def _add_verify(sub) -> None:
    """Add the ``verify`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("verify", help="check the ultimate bounds of Theorems 1 and 2 against "
                                      "simulated runs",
                       description="Build the certificate of Theorem 1 (ideal weights W and "
                                   "eps_N on the scenario's set S) and of Theorem 2 (eta of "
                                   "(23)), tighten it (gamma and Q), and check the Lyapunov "
                                   "chain (13)-(20), the ultimate bound, the assumptions and "
                                   "the closure at every output sample of the default run and "
                                   "of Monte Carlo runs. Writes DIR/verify.json, DIR/verify.md, "
                                   "DIR/certificate.json and DIR/figures/. Exit 0 every check "
                                   "holds, 1 a check is violated, 3 nothing is violated but a "
                                   "certificate is inconclusive, 4 nothing is violated but a "
                                   "design is proved not certifiable (no choice of W, eps_N "
                                   "and gamma keeps the bound's region inside the set S where "
                                   "eps_N holds), 2 bad input or a theorem that does not "
                                   "apply.")
    _scenario_option(p)
    p.add_argument("--controller", choices=("thm1", "thm2", "both"), default="both",
                   help="which theorem's controller to verify (default: both)")
    p.add_argument("--monte-carlo", metavar="N", type=int, default=0,
                   help="also verify N runs drawn from the scenario's [verify] ranges "
                        "(default: 0)")
    p.add_argument("--seed", metavar="S", type=int, default=0,
                   help="root seed of the Monte Carlo draws (default: 0)")
    p.add_argument("--workers", metavar="K", type=int, default=None,
                   help="local worker processes for the Monte Carlo; without it, 2 or more "
                        "build Theorem 2, Theorem 1's true-arm certificate and its scan's "
                        "residual bounds in a second process, with the same results (default: "
                        "one per core; 1 computes everything in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the Monte Carlo on this Dask scheduler instead "
                        "(e.g. tcp://10.0.0.5:8786); same results as locally. Checked "
                        "before any work: it must answer within 5 s")
    p.add_argument("--no-tighten", action="store_true",
                   help="skip the gamma and Q optimisation (the paper's certificate only)")
    p.add_argument("--fault", metavar="NAME", default=None,
                   help="inject a deliberately broken design to see the checks reject it: "
                        "weight_sign, P_other_Q, m_nominal, eps_underestimated, "
                        "lambda_no_minus_one, disturbance")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory")
    p.set_defaults(func=_cmd_verify)


def _add_check_certificate(sub) -> None:
    """Add the ``check-certificate`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("check-certificate", help="re-verify a certificate.json from scratch",
                       description="Re-verify a certificate file written by 'flnn-sym verify' "
                                   "(DIR/certificate.json) from scratch, without caches: P "
                                   "against its Lyapunov equation and every eigenvalue bound "
                                   "in exact arithmetic, c0 and m by interval branch and "
                                   "bound, lam, delta and the bounds in interval arithmetic, "
                                   "the closure exactly, a search of S for a point above "
                                   "eps_N (eta), and eps_N re-proved by branch and bound "
                                   "(eta re-derived). Exit 0 proved, 1 violated (with a "
                                   "counterexample), 3 held on samples or inconclusive, 2 a "
                                   "missing or malformed file.")
    p.add_argument("file", metavar="FILE", help="the certificate file (certificate.json)")
    p.add_argument("--scenario", metavar="FILE", default=None,
                   help="scenario TOML file (default: the one stored in the certificate)")
    p.add_argument("--prove-seconds", metavar="S", type=float, default=600.0,
                   help="time limit per worker of the branch and bound that re-proves each "
                        "eps_N from scratch (default 600; 0: search only, no proof)")
    p.set_defaults(func=_cmd_check_certificate)


def _add_tune(sub) -> None:
    """Add the ``tune`` command to the sub-parsers ``sub``."""
    from .tune.parameters import GAIN_PAIRS, GAIN_RANGES, GAIN_SHARE

    p = sub.add_parser("tune", help="search the design for the smallest proved bound within "
                                    "the arm's torque limits",
                       description="Search Q (shaped), F, kappa1, kappa2, Gamma and nu "
                                   "(Theorem 2, with --search-gains also kp and kv; Q, F, "
                                   "kappa, nu for Theorem 1) with SciPy's "
                                   "COBYLA for the smallest proved guaranteed limsup ||x||, "
                                   "subject to peak |tau| <= [actuators] tau_max along the "
                                   "default run and seeded Monte Carlo runs, and to the "
                                   "generated C library's sampled loop at [deployment] "
                                   "rate_hz staying within tau_max and close to the "
                                   "continuous loop. Writes DIR/tuned.toml, "
                                   "DIR/certificate.json (the tuned scenario verified "
                                   "independently), DIR/tune.json, DIR/tune.md and "
                                   "DIR/figures/pareto.png. Exit 0 done, 1 infeasible limits "
                                   "(the binding one is named), 2 bad input.")
    _scenario_option(p)
    p.add_argument("--controller", choices=("thm1", "thm2"), default="thm2",
                   help="which theorem's design to tune (default: thm2)")
    p.add_argument("--budget", metavar="N", type=int, default=240,
                   help="design evaluations of the optimiser, each one batch of closed-loop "
                        "runs (default: 240, about 5 min on 2 cores)")
    p.add_argument("--monte-carlo", metavar="N", type=int, default=8,
                   help="Monte Carlo runs whose peak torque is constrained too (default: 8)")
    p.add_argument("--seed", metavar="S", type=int, default=0,
                   help="root seed of the Monte Carlo draws (default: 0)")
    (kp_lo, kp_hi), (kv_lo, kv_hi) = GAIN_RANGES["kp"], GAIN_RANGES["kv"]
    p.add_argument("--search-gains", action="store_true",
                   help=f"also search the gains kp in [{kp_lo:g}, {kp_hi:g}] 1/s^2 and kv in "
                        f"[{kv_lo:g}, {kv_hi:g}] 1/s (log coordinates, within the scenario's "
                        f"gain condition; Theorem 2 only): COBYLA over the gains on "
                        f"{100 * GAIN_SHARE:.0f} %% of the budget, eta proved at each pair, "
                        f"then the sweep from the best pair; tuned.toml carries the tuned "
                        f"gains")
    p.add_argument("--gain-pairs", metavar="N", type=int, default=None,
                   help=f"gain pairs the gain search evaluates (with --search-gains; "
                        f"default: {GAIN_PAIRS}, at least 4)")
    p.add_argument("--out", metavar="DIR", required=True, help="output directory")
    p.set_defaults(func=_cmd_tune)


def _add_sil(sub) -> None:
    """Add the ``sil`` command to the sub-parsers ``sub``."""
    from .sil import SIL_DESCRIPTION, add_sil_arguments

    p = sub.add_parser("sil", help="run the generated C controller against MuJoCo's "
                                   "simulation of the arm (software in the loop)",
                       description=SIL_DESCRIPTION)
    _scenario_option(p)
    add_sil_arguments(p)
    p.set_defaults(func=_cmd_sil)

def _cmd_enclose(args: argparse.Namespace) -> int:
    from .enclosure.command import run

    if args.check is None:
        _paper_arm(load_scenario(args.scenario), "enclose")
    return run(args)


def _add_enclose(sub) -> None:
    """Add the ``enclose`` command to the sub-parsers ``sub``."""
    from .enclosure.arguments import add_arguments

    p = sub.add_parser("enclose", help="prove an enclosure of the run: max |e_i| and max ||x|| "
                                       "over [T/2, T] as proved intervals",
                       description="Enclose the closed-loop solution of the scenario's run by "
                                   "validated integration (interval Taylor series with "
                                   "Lohner's QR method, outward rounding) and write "
                                   "summary.json, certificate.json and enclosure.png; --check "
                                   "re-verifies a certificate. Exit 0 proved, 1 not proved or "
                                   "refuted, 2 bad input.")
    add_arguments(p)
    p.set_defaults(func=_cmd_enclose)


def _add_scenario(sub) -> None:
    """Add the ``scenario`` command to the sub-parsers ``sub``."""
    p = sub.add_parser("scenario", help="work with scenario files",
                       description="Work with scenario files.")
    scenario_sub = p.add_subparsers(dest="scenario_command", metavar="ACTION",
                                    parser_class=_Parser)
    show = scenario_sub.add_parser("show", help="print the resolved scenario as TOML",
                                   description="Print the resolved scenario as TOML, to copy "
                                               "and edit.")
    _scenario_option(show)
    show.add_argument("--robot", metavar="FILE.urdf", default=None,
                      help="print a complete scenario for this URDF arm instead")
    show.add_argument("--joints", metavar="J1,J2,...", default=None,
                      help="with --robot: the chain's joints (default: every moving joint)")
    show.set_defaults(func=_cmd_scenario_show)
    listing = scenario_sub.add_parser("list", help="list the packaged scenarios",
                                      description="List the scenarios shipped with flnn_sym "
                                                  "(--scenario NAME selects one).")
    listing.set_defaults(func=_cmd_scenario_list)


def build_parser() -> argparse.ArgumentParser:
    """Build the ``flnn-sym`` argument parser.

    Returns
    -------
    argparse.ArgumentParser
        With one sub-parser per command.

    Notes
    -----
    Each sub-parser sets ``func``, the function that runs the command.
    """
    parser = _Parser(prog="flnn-sym", description=_filled(plain_text(__doc__)),
                     epilog=EXIT_CODES,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                        help="print the version of flnn_sym and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_derive(sub)
    _add_simulate(sub)
    _add_bench(sub)
    _add_codegen(sub)
    _add_report(sub)
    _add_verify(sub)
    _add_check_certificate(sub)
    _add_tune(sub)
    _add_sil(sub)
    _add_enclose(sub)
    _add_scenario(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``flnn-sym`` with ``argv`` and return its exit code.

    Parameters
    ----------
    argv : sequence of str or None
        Arguments without the program name; None reads ``sys.argv``.

    Returns
    -------
    int
        0 success, 1 a check failed or a bound was violated, 2 bad input, 3 inconclusive.

    Notes
    -----
    Bad input (a scenario rule, an option) prints ``flnn-sym: error: <one line>`` on stderr
    and returns 2, without a traceback.
    """
    parser = build_parser()
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help and --version print and stop: their exit code
            return int(exc.code or 0)
        func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
        if func is None:
            sub = f" {args.command}" if getattr(args, "command", None) else ""
            raise UsageError("", f"flnn-sym{sub}: a command is required; see "
                                 f"'flnn-sym{sub} --help'")
        return func(args)
    except (ScenarioError, UsageError) as exc:
        print(f"flnn-sym: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"flnn-sym: error: cannot write or read{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2


def run() -> None:
    """Console-script entry point: ``sys.exit(main())``.

    Returns
    -------
    None
        Never returns; exits the process.

    Notes
    -----
    Declared in ``pyproject.toml`` as the ``flnn-sym`` script.
    """
    sys.exit(main())


if __name__ == "__main__":
    run()
