"""``flnn-sym report``: derive → simulate → verify → codegen, written up as one report.

:func:`build_report` runs every stage on a scenario and writes, into ``reports/<name>/``
by default: ``report.md`` (Markdown with LaTeX), ``report.html`` (self-contained, math as
MathML from SymPy's printer, figures embedded), ``results.json`` (every number the report
quotes), ``figures/`` and ``timing.json``. Everything but ``timing.json`` is byte-for-byte
deterministic: the same scenario gives the same bytes. The directory is built next to the
target and renamed into place, so an interrupted run leaves the previous report intact.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from ..certify.inertia import inertia_bounds
from ..derivation.checks import format_residual
from ..derivation.derive import DOCUMENTS, Derivation, derive
from ..derivation.document import (
    Block,
    Bullets,
    Code,
    Figure,
    Heading,
    Math,
    Paragraph,
    Table,
    to_html,
    to_markdown,
)
from ..design.controller import CONTROLLERS
from ..design.lyapunov_design import lyapunov_design
from ..files import json_text, replace_directory, write_text
from ..progress import quiet_log, reporting
from ..scenario import Scenario, load_scenario, scenario_to_toml
from ..simulation.output import comparison_rows, run_simulations
from .sections import (
    _check_verification,
    _codegen_stage,
    _integrator_text,
    _tune_stage,
    _verify_stage,
)
from .stale import _owner, remove_stale_builds
from .summary import _summary_blocks, _verdict_line
from .text import _copy_figure, _sig

__all__ = ["ERRATA", "Progress", "ReportResult", "build_report", "scenario_rows",
           "default_report_dir"]


ERRATA: tuple[tuple[str, str, str], ...] = (
    ("Sec. 4, G", "the OCR prints cos(q̇₁ + q̇₂) in the gravity vector",
     "cos(q₁ + q₂): gravity depends on the angles; `dynamics.printed_G` fails on the OCR "
     "reading"),
    ("(4), (5), (8)", "ζ printed as q_d − k_p e − k_p e (and q̇_d, k_x, k_z in (3))",
     "ζ = q̈_d − k_v ė − k_p e, the computed-torque reference of (2)"),
    ("(5)", "the OCR closes the bracket of f(x) after ΔM(·)",
     "f(x) = M⁻¹[ΔMζ + ΔH − τ_d]; `error_system.f_ocr_erratum` shows the two differ"),
    ("(15)", "the last term prints as tr(ŴF⁻¹Ŵᵀ) (hat and dot lost)",
     "tr(W̃ᵀF⁻¹ d/dt W̃), the derivative of the second term of V in (13)"),
    ("(22)", "the OCR drops the dots: d₂‖q‖ and d₄‖q‖²", "d₂‖q̇‖ + d₄‖q̇‖²"),
    ("(25), (27)", "‖Rᵀ P_x‖ and ‖Δ̂ᵀΨ‖²", "‖xᵀPB‖ and (Δ̂ᵀΨ)² (a scalar squared)"),
    ("Sec. 4, p", "p = [1 eᵀ ėᵀ ζᵀ ‖q₁‖ ‖q₂‖]", "‖qᵢ‖ of a scalar is |qᵢ|"),
    ("Sec. 4, τ_d", "sin²(πt) could also read 2 sin(πt)",
     "the literal reading sin²(πt) is the default; change it in the scenario"),
    ("Sec. 4, q_d", "[cos t − sin t]ᵀ could also read [cos t, sin t]ᵀ",
     "the literal reading [cos t, −sin t]ᵀ is the default; change it in the scenario"),
    ("(11)", "c₀ ≥ ‖I − M⁻¹‖ and m = λ_min(M⁻¹) without saying over what",
     "bounds over all q₂ ∈ [−π, π] and the whole uncertainty box, certified by interval "
     "arithmetic; the matrix norm is Frobenius, as the paper says"),
    ("(18)", "W and ε_N are not said how to get", "the certificate of `flnn-sym verify`: W "
     "minimises δ on samples of S, and ε_N is proved on all of S by a branch and bound in "
     "outward-rounded affine arithmetic (`flnn_sym.proof`)"),
    ("Thm. 2", "the proof stops at 'proceed as in Theorem 1'",
     "completed in derivations/lyapunov.md, with its assumptions (Δ̂ ≥ 0 kept by a diagonal Γ)"),
)
"""(where, what the OCR or paper says, the reading flnn_sym implements)."""


def default_report_dir(scenario: Scenario) -> Path:
    """``reports/<scenario name>``, relative to the working directory.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    Path
        The default output directory.

    Notes
    -----
    The committed ``reports/paper/`` is this directory for the default scenario.
    """
    return Path("reports") / scenario.name


class Progress:
    """Stage-by-stage progress on the terminal.

    Parameters
    ----------
    quiet : bool
        Print nothing.
    stream : callable
        Receives each line (``print`` by default).

    Notes
    -----
    Each stage prints ``[i/n] name ...`` when it starts and its wall time when it ends.
    """

    def __init__(self, *, quiet: bool = False, stream: Callable[[str], None] = print) -> None:
        self.quiet = quiet
        self.stream = stream
        self.timings: dict[str, float] = {}
        self._start = 0.0
        self._name = ""

    def start(self, index: int, total: int, name: str) -> None:
        """Announce stage ``name``.

        Parameters
        ----------
        index, total : int
            Position of the stage.
        name : str
            Stage name.

        Returns
        -------
        None
            Prints a line unless quiet.

        Notes
        -----
        Paired with :meth:`done`.
        """
        self._name, self._start = name, time.perf_counter()
        if not self.quiet:
            self.stream(f"[{index}/{total}] {name} ...")

    def done(self, summary: str) -> None:
        """Close the current stage with a one-line summary.

        Parameters
        ----------
        summary : str
            What the stage found.

        Returns
        -------
        None
            Prints a line unless quiet.

        Notes
        -----
        Records the wall time in :attr:`timings`.
        """
        elapsed = time.perf_counter() - self._start
        self.timings[self._name] = elapsed
        if not self.quiet:
            self.stream(f"      {summary} ({elapsed:.1f} s)")


@dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` produced.

    Parameters
    ----------
    out_dir : Path
        Where the report is.
    results : dict
        The content of ``results.json``.
    passed : bool
        Every derivation check passed and no verification check was violated.
    verdict : str
        The verification's verdict, each theorem's (``Theorem 1 not certifiable, Theorem 2
        proved``), as written in the report and printed.
    exit_code : int
        0 the report is complete and nothing failed or was violated (an inconclusive
        certificate included, unless ``strict``), 1 a check failed or a bound was violated,
        3 inconclusive under ``strict``.

    Notes
    -----
    ``results`` is what ``results.json`` holds (timing kept apart in ``timing.json``).
    """

    out_dir: Path
    results: dict
    passed: bool
    verdict: str
    exit_code: int


def _value_text(value: object) -> str:
    if hasattr(value, "lo") and hasattr(value, "hi"):
        return f"[{value.lo:g}, {value.hi:g}]"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        arr = np.array(value)
        if np.array_equal(arr, np.diag(np.diag(arr))):
            diag = np.diag(arr)
            if np.all(diag == diag[0]):
                return f"{diag[0]:g}·I_{len(diag)}"
            return "diag(" + ", ".join(f"{v:g}" for v in diag) + ")"
        return "[" + "; ".join(", ".join(f"{v:g}" for v in row) for row in arr) + "]"
    if isinstance(value, tuple):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    return str(value)


_FROM_PAPER = {"gains", "trajectory", "initial", "flnn", "theorem1.F", "theorem1.kappa",
               "theorem1.nu"}
_CHOSEN = {"robot_true", "robot_nominal", "uncertainty", "theorem1.Q", "theorem2",
              "simulation.t_final"}


def scenario_rows(scenario: Scenario) -> list[tuple[str, str, str]]:
    """Every value of the scenario with where it comes from.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    list of (field, value, source)
        ``source`` is "paper (Sec. 4)" for the values the paper gives, "chosen (the paper
        leaves it out)" for the values the packaged scenario fixes where the paper is
        silent, "flnn_sym default" for the tool's own numerics (tolerances, sampling,
        verification set), and "this scenario" for a value that differs from the default.

    Notes
    -----
    The comparison is with the packaged ``paper`` scenario. The paper's arm is given by its
    named tables, so its ``robot`` source (the default) is not listed.
    """
    default = load_scenario()
    rows = []
    skip = ("name", "description", "robot") if scenario.is_paper_arm else ("name", "description")
    for section in (f.name for f in dataclasses.fields(scenario) if f.name not in skip):
        obj, ref = getattr(scenario, section), getattr(default, section)
        for name in obj.__dataclass_fields__:
            value, ref_value = getattr(obj, name), getattr(ref, name)
            if value == () and ref_value == ():
                continue
            label = f"{section.replace('robot_', 'robot.')}.{name}"
            keys = {section, f"{section}.{name}"}
            if value != ref_value:
                source = "this scenario"
            elif keys & _FROM_PAPER:
                source = "paper (Sec. 4)"
            elif keys & _CHOSEN:
                source = "chosen (the paper leaves it out)"
            else:
                source = "flnn_sym default (numerics of the tool)"
            rows.append((label, _value_text(value), source))
    return rows


def _nested(blocks, *, levels: int) -> list[Block]:
    """The blocks of a derivation document as a part of the report: headings ``levels``
    deeper, anchors prefixed with ``derivation-`` (the report's own anchors stay unique)."""
    out = []
    for b in blocks:
        if isinstance(b, Heading):
            b = dataclasses.replace(b, level=b.level + levels,
                                    anchor=f"derivation-{b.anchor}" if b.anchor else "")
        out.append(b)
    return out


def _derivation_blocks(derivation: Derivation) -> list[Block]:
    """Section 3: the summary of the checks, then the derivation itself, stage by stage,
    from the same blocks as ``derivations/`` (each step with its checks and their status)."""
    kinds: dict[tuple[str, str], list[int]] = {}
    for c in derivation.checks:
        counts = kinds.setdefault((c.kind, c.method), [0, 0])
        counts[0] += 1
        counts[1] += 0 if c.passed else 1
    docs = ", ".join(f"`derivations/{name}`" for name, _ in DOCUMENTS)
    blocks: list[Block] = [
        Heading(2, "3. Derivation and its machine checks", "derivation"),
        Paragraph((f"`flnn-sym derive` derives the design stage by stage and checks every "
                   f"identity and inequality by machine: {len(derivation.checks)} checks, "
                   f"{sum(1 for c in derivation.checks if not c.passed)} failed. The "
                   f"derivation follows, step by step with the paper's equation numbers and "
                   f"each step's checks with their status; it is also written to {docs} "
                   f"(and as HTML beside each), and every check is in "
                   f"`derivations/checks.json`. Method `symbolic`: the "
                   f"difference of the two sides simplifies to exactly 0 (SymPy); `interval`: "
                   f"outward-rounded interval arithmetic (mpmath); `sampled`: evaluated at "
                   f"seeded random points, never reported as a proof.",)),
        Table(("kind", "method", "checks", "failed"),
              tuple((k, m, str(n), str(f)) for (k, m), (n, f) in sorted(kinds.items()))),
    ]
    for _, stages in DOCUMENTS:
        for stage_name in stages:
            blocks += _nested(derivation.stages[stage_name].blocks, levels=2)
    return blocks


def _symbols_18():
    names = ("lambda_minQ lambda_maxP lambda_minP kappa lambda_maxFinv nu c_0 epsilon_N "
             "gamma").split()
    return dict(zip(names, sp.symbols(" ".join(names), positive=True), strict=True))


def build_report(*, scenario: Scenario, out_dir: str | Path | None = None,
                 quiet: bool = False, stream: Callable[[str], None] = print,
                 measure_timing: bool = True, strict: bool = False,
                 verification=None) -> ReportResult:
    """Run derive → simulate → verify → codegen → certified design and write the report.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    out_dir : str or Path or None
        Target directory; default ``reports/<scenario name>``.
    quiet : bool
        No progress output.
    stream : callable
        Receives progress lines.
    measure_timing : bool
        Time the C step (``timing.json``); False skips the ~10 s of benchmarking (the
        report's other files do not depend on it).
    strict : bool
        Count an inconclusive verification as a failure (exit code 3); by default it is a
        verdict written in the report, and the exit code is 0.
    verification : VerifyReport or None
        The default verification of ``scenario`` (``verify(scenario=scenario)``) when it has
        already been run in this process; None runs it. Anything else raises ValueError.

    Returns
    -------
    ReportResult
        Where it went, the results, the verdict.

    Notes
    -----
    The report is assembled in a temporary sibling directory and renamed over ``out_dir``
    only when complete.
    """
    if verification is not None:
        _check_verification(verification, scenario)
    out = Path(out_dir) if out_dir is not None else default_report_dir(scenario)
    out.parent.mkdir(parents=True, exist_ok=True)
    progress = Progress(quiet=quiet, stream=stream)
    stale = remove_stale_builds(out.parent) + remove_stale_builds(tempfile.gettempdir())
    if stale and not quiet:
        stream(f"report: removed {len(stale)} temporary director"
               f"{'y' if len(stale) == 1 else 'ies'} of interrupted runs "
               f"({', '.join(p.name for p in stale[:3])}{', ...' if len(stale) > 3 else ''})")
    build = Path(tempfile.mkdtemp(prefix=f".{out.name}.build.{_owner()}.", dir=out.parent))
    work = Path(tempfile.mkdtemp(prefix=f"flnn_sym_report_{_owner()}."))
    try:
        with reporting(quiet_log if quiet else stream):   # the long proofs' progress
            result = _build(scenario, build, work, progress, measure_timing, verification)
        write_text(build / "timing.json", json_text(
            {"note": "wall times of this run: the only file of the report that changes from "
                     "run to run", "stages_s": {k: round(v, 3) for k, v in
                                                progress.timings.items()},
             **result.pop("_timing", {})}))
        replace_directory(out, build)
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
    failed = result["derivation"]["failed"] > 0
    verification = result.get("verification", {})
    verify_code = verification.get("exit_code", 0)
    verdict = _verdict_line(verification)
    if failed or verify_code == 1:
        exit_code = 1
    else:   # "not certifiable" (verify's 4) is a conclusive verdict, like "proved"
        exit_code = 3 if strict and verify_code == 3 else 0
    if not quiet:
        stream(f"report: wrote {out}/ (report.md, report.html, results.json, figures/); "
               f"derivation {result['derivation']['checks']} checks, "
               f"{result['derivation']['failed']} failed; verification: {verdict}"
               + (" (--strict: exit 3)" if exit_code == 3 else ""))
    return ReportResult(out_dir=out, results=result, passed=not failed and verify_code != 1,
                        verdict=verdict, exit_code=exit_code)


def _build(scenario: Scenario, build: Path, work: Path, progress: Progress,
           measure_timing: bool, verification=None) -> dict:
    total = 5
    blocks: list[Block] = [
        Heading(1, f"FLNN compensating computed-torque control — report for scenario "
                   f"'{scenario.name}'"),
        Paragraph(("Bai, Fang and Ge (2001), \"Robust Neural-Network Compensating Control for "
                   "Robot Manipulator Based on Computed Torque Control\", taken from the paper "
                   "to verified code by flnn_sym. Generated by `flnn-sym report`; do not edit. "
                   f"Scenario: {scenario.description}",)),
    ]
    results: dict = {"scenario": scenario.name}

    # 1. scenario
    blocks += [
        Heading(2, "1. Scenario", "scenario"),
        Paragraph(("Every value of the run. The paper gives the gains, x(0), τ_d, q_d, the "
                   "network and F, κ, ν; the arm, the nominal model, the uncertainty box, Q, "
                   "the Theorem 2 constants and the horizon are chosen by the packaged "
                   "scenario (docs/paper.md says why). "
                   "`flnn-sym scenario show` prints it as TOML.",)),
        Table(("field", "value", "source"), tuple(scenario_rows(scenario))),
        Heading(2, "2. Errata and interpretations", "errata"),
        Paragraph(("Where the OCR text is garbled or the paper is silent, flnn_sym implements "
                   "the reading below.",)),
        Table(("where", "paper / OCR", "reading implemented"), ERRATA),
    ]

    # 2. derive
    progress.start(1, total, "derive")
    derivation = derive(scenario)
    failed = [c for c in derivation.checks if not c.passed]
    progress.done(f"{len(derivation.checks)} checks, {len(failed)} failed")
    blocks += _derivation_blocks(derivation)
    methods: dict[str, int] = {}
    for c in derivation.checks:
        methods[c.method] = methods.get(c.method, 0) + 1
    results["derivation"] = {"checks": len(derivation.checks), "failed": len(failed),
                             "failed_ids": [c.id for c in failed],
                             "methods": dict(sorted(methods.items()))}

    bounds = inertia_bounds(scenario.uncertainty)
    lyap = lyapunov_design(scenario)
    results["design"] = {
        "c0": bounds.c0, "c0_attained": bounds.c0_sampled, "m": bounds.m,
        "m_attained": bounds.m_sampled, "P": lyap.P.tolist(), "lam_min_P": lyap.lam_min_P,
        "lam_max_P": lyap.lam_max_P, "lam_min_Q": lyap.lam_min_Q, "PB_norm": lyap.PB_norm,
        "eig_A": [[float(v.real), float(v.imag)] for v in lyap.eig_A],
    }
    blocks += [
        Heading(3, "Design constants", "design"),
        Paragraph(("Certified over the uncertainty box and all q₂ (derivations/dynamics.md): ",
                   Math(sp.Eq(sp.Symbol("c_0"), sp.Float(bounds.c0, 10))), " (attained ",
                   f"{bounds.c0_sampled:.10g}), ", Math(sp.Eq(sp.Symbol("m"),
                                                            sp.Float(bounds.m, 10))),
                   f" (attained {bounds.m_sampled:.10g}); P solves AᵀP + PA = −Q with "
                   f"λ_min(P) = {lyap.lam_min_P:.6g}, λ_max(P) = {lyap.lam_max_P:.6g}, "
                   f"‖PB‖_F = {lyap.PB_norm:.6g} (derivations/error_system.md).")),
    ]

    # 3. simulate
    progress.start(2, total, "simulate")
    sim_dir = work / "simulate"
    lines: list[str] = []
    runs, summaries, failures = run_simulations(scenario=scenario, controllers=CONTROLLERS,
                                                out_dir=sim_dir, log=lines.append)
    progress.done(f"{len(runs)} controllers simulated, {len(failures)} failed")
    blocks += [Heading(2, "4. Reproduction of Section 4", "reproduction"),
               Paragraph((f"The true arm under each controller, t ∈ [0, "
                          f"{scenario.simulation.t_final:g}] s, {_integrator_text(runs)} "
                          f"(rtol {scenario.simulation.rtol:g}, atol "
                          f"{scenario.simulation.atol:g}); `flnn-sym simulate` writes the "
                          "trajectories.",))]
    for name, caption in (("fig2_position_errors_thm1.png",
                           "Fig. 2 of the paper: position tracking errors, Theorem 1"),
                          ("fig3_velocity_errors_thm1.png",
                           "Fig. 3 of the paper: velocity tracking errors, Theorem 1")):
        if (sim_dir / "figures" / name).exists():
            blocks.append(Figure(_copy_figure(sim_dir / "figures" / name, build, name),
                                 caption))
    blocks.append(Heading(2, "5. Comparison of the four controllers", "comparison"))
    if failures:
        blocks.append(Bullets(tuple((str(f),) for f in failures)))
    if summaries:
        header, rows = comparison_rows(summaries)
        blocks.append(Table(header, tuple(rows)))
        blocks.append(Figure(_copy_figure(sim_dir / "figures" / "errors_all.png", build,
                                          "errors_all.png"),
                             "Tracking errors of all controllers"))
    results["simulation"] = {
        name: {k: v for k, v in s.items() if k not in ("wall_s",)}
        for name, s in summaries.items()}
    results["simulation_failures"] = [str(f) for f in failures]

    # 4. verify
    progress.start(3, total, "verify")
    verify_blocks, verify_results = _verify_stage(scenario, work, build, verification)
    progress.done(_verdict_line(verify_results))
    blocks += verify_blocks
    results["verification"] = verify_results

    # 5. codegen
    progress.start(4, total, "codegen")
    code_blocks, code_results, code_timing = _codegen_stage(scenario, work, measure_timing)
    progress.done(f"C library compiled; test vectors: worst relative error "
                  f"{format_residual(code_results['test_vectors_max_rel_error'])}")
    blocks += code_blocks
    results["codegen"] = code_results
    results["_timing"] = {"c_step": code_timing}

    # 6. certified design
    progress.start(5, total, "certified design")
    tune_blocks, results["certified_design"] = _tune_stage(
        scenario, work, build, quiet_log if progress.quiet else progress.stream)
    progress.done(f"tuned bound {_sig(results['certified_design']['recheck']['x_bound'])} rad, "
                  "re-proved" if results["certified_design"]["run"] else "no tau_max")
    blocks += tune_blocks
    blocks[2:2] = _summary_blocks(results, scenario)

    # 7. against an independent physics engine (flnn_sym.sil; says so without MuJoCo)
    from ..sil import sil_section
    sil_blocks, results["sil"] = sil_section(scenario, build=build)
    blocks += sil_blocks

    blocks += [Heading(2, "Scenario file", "scenario-file"),
               Code(scenario_to_toml(scenario), "toml")]
    write_text(build / "report.md", to_markdown(blocks))
    write_text(build / "report.html",
               to_html(blocks, title=f"flnn_sym report: {scenario.name}", base_dir=build))
    timing = results.pop("_timing")
    write_text(build / "results.json", json_text(results))
    results["_timing"] = timing
    return results
