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
import math
import os
import re
import shutil
import socket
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
from ..derivation.lyapunov import theorem2_constants
from ..derivation.notation import display
from ..design.controller import CONTROLLERS, controller_design
from ..design.lyapunov_design import lyapunov_design
from ..files import json_text, replace_directory, write_bytes, write_text
from ..progress import current_log, quiet_log, reporting
from ..scenario import Scenario, load_scenario, scenario_to_toml
from ..simulation.simulate import comparison_rows, run_simulations

__all__ = ["ERRATA", "Progress", "ReportResult", "build_report", "scenario_rows",
           "default_report_dir", "STALE_SECONDS", "remove_stale_builds"]

STALE_SECONDS = 24 * 3600.0
"""A temporary report directory of a run that cannot be told alive or dead (another host,
an older name without its owner) is removed once nothing in it has changed for this long."""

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
    The comparison is with the packaged ``paper`` scenario.
    """
    default = load_scenario()
    rows = []
    for section in (f.name for f in dataclasses.fields(scenario)
                    if f.name not in ("name", "description")):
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


def _copy_figure(src: Path, build: Path, name: str) -> str:
    target = build / "figures" / name
    write_bytes(target, src.read_bytes())
    return f"figures/{name}"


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


_CONSTANT_ROWS = (
    ("lam_min_Q", "λ_min(Q)"), ("lam_max_P", "λ_max(P)"), ("lam_min_P", "λ_min(P)"),
    ("PB_norm", "‖PB‖_F"), ("c0", "c₀ (11)"), ("m", "m (11)"), ("kappa", "κ (12)"),
    ("kappa1", "κ₁ (26)"), ("kappa2", "κ₂ (27)"), ("nu", "ν (10)"),
    ("lam_max_F_inv", "λ_max(F⁻¹)"), ("lam_max_Gamma_inv", "λ_max(Γ⁻¹)"),
    ("W_norm", "‖W‖_F (ideal weights)"), ("eps_N", "ε_N on S"),
    ("Delta_norm", "‖Δ‖"), ("gamma", "γ (Young)"), ("lam", "λ (18)"), ("delta", "δ (18)"),
    ("x_bound", "limsup ‖x‖ ≤"), ("W_tilde_bound", "limsup ‖W̃‖ ≤"),
)


def _num(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, (int, float)):
        return f"{value:.6g}"
    return str(value)


def _sig(value, digits: int = 4) -> str:
    """``value`` to ``digits`` significant digits, the precision the summary and the printed
    lines use (a whole number from 10⁴ up, so no exponent where none is needed)."""
    if isinstance(value, bool) or value is None:
        return "—"
    value = float(value)
    if not math.isfinite(value):
        return "∞" if value > 0 else str(value)
    if value == 0:
        return "0"
    exponent = math.floor(math.log10(abs(value)))
    if exponent >= digits:
        return f"{value:.0f}"
    if exponent < -4:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"


_THEOREM_NAMES = {"thm1": "Theorem 1", "thm2": "Theorem 2"}

_CERTIFICATE_WORDS = {
    "paper": "the paper's design and certificate", "spectral": "‖PB‖₂ in the ε-step",
    "gamma": "Young weight γ optimised", "true arm": "W and ε_N for the true arm alone",
    "Q+gamma": "Q and γ optimised, a new controller", "Q": "Q optimised, a new controller",
    "simulated arm": "the paper's design, η for the simulated arm alone"}
"""What each certificate label of ``flnn-sym verify`` stands for, in the summary's words."""

_VERDICT_WORDS = {
    "proved": "The ultimate bound is a theorem for this design: every constant it rests on is "
              "proved",
    "not certifiable": "No guarantee for this design. The bound rests on constants that hold "
                       "only on a bounded set S of states, and it is proved that for every "
                       "choice of the certificate's free constants (the ideal weights W, "
                       "ε_N and the Young weight γ) the region the bound allows "
                       "reaches outside S, at every size of S tried, so the argument cannot "
                       "keep the state where its assumptions hold. No check is violated",
    "held on samples": "Every check holds at every sample, but not every constant the bound "
                       "rests on is proved, so the bound is not a theorem",
    "inconclusive": "A check could not be decided (section 6 gives the reason)",
    "violated": "A check fails (section 6 gives the counterexample)",
}
"""Each verdict of a certificate in plain words, as the summary and section 6 write it."""


def _arm_words(cert: dict) -> str:
    """`` (every arm of the box)`` or `` (the simulated arm)``: the arms a certificate of
    ``verify.json`` covers (its ``scope``), or nothing without one."""
    arm = (cert.get("scope") or {}).get("arm", {}).get("kind")
    return {"box": " (every arm of the box)", "point": " (the simulated arm)"}.get(arm, "")


def _guaranteed(cert: dict) -> str:
    """The guaranteed limsup ‖x‖ of a certificate of ``verify.json``, or why there is none."""
    if cert.get("claim") == "comparison bound on [0, T]":
        return "none: (20) on [0, T] only"
    return _sig(cert.get("constants", {}).get("x_bound"))


def _verdict_words(status: str) -> str:
    return _VERDICT_WORDS.get(status, status)


def _theorem_verdicts(data: dict) -> dict[str, str]:
    """Theorem name → the verdict of its paper certificate (in the order verified)."""
    return {_THEOREM_NAMES.get(c, c): entry.get("certificates", {}).get("paper", {})
            .get("verdict", "?") for c, entry in data.get("controllers", {}).items()}


def _verdict_line(verification: dict) -> str:
    """One line on the verification's outcome: each theorem's verdict, else the overall one."""
    verdicts = _theorem_verdicts(verification.get("data", {}))
    if not verdicts:
        return verification.get("verdict", "")
    return ", ".join(f"{name} {status}" for name, status in verdicts.items())


def _summary_blocks(results: dict, scenario: Scenario) -> list[Block]:
    """The report's opening summary, from the results every later section is built from."""
    derivation = results["derivation"]
    verification = results.get("verification", {})
    data = verification.get("data", {})
    late = f"t ≥ {scenario.simulation.t_final / 2:g} s"
    failed = derivation["failed"] > 0
    violated = verification.get("exit_code") == 1
    methods = ", ".join(f"{n} {m}" for m, n in derivation.get("methods", {}).items())
    outcome = ("Every derivation check passes and no verification check is violated."
               if not failed and not violated else
               f"{derivation['failed']} derivation check(s) fail." if failed and not violated
               else "A verification check is violated (section 6)." if not failed else
               f"{derivation['failed']} derivation check(s) fail and a verification check is "
               f"violated (sections 3 and 6).")
    checked = [
        (f"The derivation of the design, eqs. (1)–(31): {derivation['checks']} machine "
         f"checks ({methods}), {derivation['failed']} failed (section 3).",),
    ]
    sims = results.get("simulation", {})
    if sims:
        errors = ", ".join(f"{name} {_sig(s['max_abs_e_late'])}" for name, s in sims.items())
        checked.append((f"Section 4 of the paper simulated: the true arm under each "
                        f"controller for {scenario.simulation.t_final:g} s; largest tracking "
                        f"error |e| for {late} [rad]: {errors} (sections 4 and 5).",))
    if data:
        checked.append(("Theorems 1 and 2 verified: the constants of each ultimate bound "
                        "proved, and the Lyapunov chain (13)–(20), the assumptions and the "
                        "closure checked at every output sample of the default run "
                        "(sections 6–8).",))
    code = results.get("codegen", {})
    if "test_vector_rows" in code:
        loops = ", ".join(f"{c} {_sig(d['max_abs_e_difference'], 2)} rad"
                          for c, d in code.get("fixed_step_1kHz", {}).items())
        checked.append((f"The controllers generated as C: {code['test_vector_rows']} test-vector "
                        f"rows against the Python functions, worst relative error "
                        f"{format_residual(code['test_vectors_max_rel_error'])}, "
                        f"{code['test_vector_failures']} failures; the 1 kHz loop against the "
                        f"continuous one, max |Δe|: {loops} (section 9).",))
    design = results.get("certified_design", {})
    if design.get("run"):
        checked.append(("A design searched for the smallest proved bound within the torque "
                        "limits, and its bound proved again (section 10).",))

    rows = []
    for controller, entry in data.get("controllers", {}).items():
        certificates = entry.get("certificates", {})
        chosen = [(_CERTIFICATE_WORDS["paper"], certificates.get("paper"))]
        tighter = [(label, cert) for label, cert in certificates.items() if label != "paper"
                   and isinstance(cert.get("constants", {}).get("x_bound"), (int, float))]
        if tighter:
            label, best = min(tighter, key=lambda item: item[1]["constants"]["x_bound"])
            chosen.append((f"tightest: {_CERTIFICATE_WORDS.get(label, label)} (`{label}`)",
                           best))
        for what, cert in chosen:
            if cert is None:
                continue
            rows.append((_THEOREM_NAMES.get(controller, controller), what + _arm_words(cert),
                         _guaranteed(cert),
                         _sig(cert.get("observed_limsup_x")), _sig(cert.get("tightness_ratio")),
                         cert.get("verdict", "?")))
    if design.get("run"):
        tuned = design.get("tuned_row", {})
        rows.append(("Theorem 2", "certified design (section 10)",
                     _sig(design["recheck"]["x_bound"]), _sig(tuned.get("observed_late_x")),
                     _sig(tuned.get("ratio")), "proved"))

    verdicts = []
    for controller, entry in data.get("controllers", {}).items():
        paper = entry.get("certificates", {}).get("paper", {})
        name = _THEOREM_NAMES.get(controller, controller)
        text = f"**{name}: {paper.get('verdict', '?')}.** {_verdict_words(paper.get('verdict'))}"
        constants = paper.get("constants", {})
        if paper.get("verdict") == "proved":
            text += (f". With the paper's design every trajectory ends up within ‖x‖ ≤ "
                     f"{_sig(constants.get('x_bound'))} rad (limsup); the simulated run stays "
                     f"within {_sig(paper.get('observed_limsup_x'))} rad for {late}, a factor "
                     f"{_sig(paper.get('tightness_ratio'))} below the guarantee.")
        else:
            text += (f". The simulated run stays within {_sig(paper.get('observed_limsup_x'))} "
                     f"rad for {late}.")
        verdicts.append((text,))
    if design.get("run"):
        goals, tuned = design["goals"], design.get("tuned_row", {})
        paper_bound = (data.get("controllers", {}).get("thm2", {}).get("certificates", {})
                       .get("paper", {}).get("constants", {}).get("x_bound"))
        smaller = (f", a factor {_sig(paper_bound / design['recheck']['x_bound'], 3)} below the "
                   f"paper design's {_sig(paper_bound)} rad"
                   if isinstance(paper_bound, (int, float)) else "")
        peaks = ", ".join(_sig(v) for v in tuned.get("peak_tau_continuous") or ())
        sampled = ", ".join(_sig(v) for v in tuned.get("peak_tau_sampled") or ())
        verdicts.append((f"**Certified design: proved.** Theorem 2 with the searched design "
                         f"guarantees limsup ‖x‖ ≤ {_sig(design['recheck']['x_bound'])} rad"
                         f"{smaller}, with peak torques {peaks} N m in the continuous runs and "
                         f"{sampled} N m in the generated C loop at "
                         f"{design.get('rate_hz', 0):g} Hz (limit "
                         f"{', '.join(_sig(v) for v in design.get('tau_max', ()))} N m); "
                         f"the goal limsup ‖x‖ ≤ 1 rad is "
                         f"{'met' if goals['x_bound_le_1'] else 'not met'}.",))

    blocks: list[Block] = [
        Heading(2, "Summary", "summary"),
        Paragraph((f"{outcome} What was checked:",)),
        Bullets(tuple(checked)),
    ]
    if rows:
        blocks += [
            Paragraph((f"Guaranteed against observed: the ultimate bound each certificate "
                       f"proves, and the largest ‖x‖ of the simulated run for {late}.",)),
            Table(("theorem", "design", "guaranteed limsup ‖x‖ [rad]",
                   f"observed max ‖x‖, {late} [rad]", "guaranteed / observed", "verdict"),
                  tuple(rows)),
        ]
    if verdicts:
        blocks += [Paragraph(("The verdicts in plain words:",)), Bullets(tuple(verdicts))]
    return blocks


def _check_verification(report, scenario: Scenario) -> None:
    """A verification given to :func:`build_report` must be the default one of ``scenario``."""
    from ..design.theorem import THEOREMS

    found = (report.scenario, report.fault, report.monte_carlo_runs,
             tuple(str(c.theorem) for c in report.controllers))
    wanted = (scenario.name, None, 0, tuple(str(t) for t in THEOREMS))
    if found != wanted:
        raise ValueError(f"verification: must be verify(scenario=<{scenario.name}>) with its "
                         f"defaults (scenario, fault, Monte Carlo runs, theorems = {wanted}), "
                         f"got {found}")


def _verify_stage(scenario: Scenario, work: Path, build: Path,
                  report=None) -> tuple[list[Block], dict]:
    """Run the verification of both theorems (unless given) and turn its results into
    report blocks; the announcements and progress of its long proofs go to the report's
    stream (:func:`flnn_sym.progress.current_log`), nowhere when quiet."""
    from ..verify import verify, write_verify

    if report is None:
        report = verify(scenario=scenario, log=current_log() or quiet_log)
    write_verify(report, out_dir=work / "verify", scenario=scenario)
    data = {k: v for k, v in report.data.items() if k != "wall_times_s"}
    blocks: list[Block] = [
        Heading(2, "6. Verification of the ultimate bound", "verification"),
        Paragraph((f"`flnn-sym verify` builds the certificates of Theorems 1 and 2 and checks "
                   f"every link of (15) ≤ (16) ≤ (17) ≤ (19), the bound (20), the ultimate bound, "
                   f"the assumptions and the closure along the simulated runs. Theorem 1: the "
                   f"ideal weights W minimise δ on samples of S (the scenario's box on x, t ∈ [0, "
                   f"T], the uncertainty box or, for the `true arm` certificate, the true arm), "
                   f"and ε_N is proved on all of S by branch and bound in outward-rounded affine "
                   f"arithmetic (on [0, T] only, so no limsup is claimed from it); the `spectral` "
                   f"certificate bounds the ε-step with ‖PB‖₂ instead of ‖PB‖_F; a "
                   f"linear-programming lower bound on the residual that every W must reach, "
                   f"re-evaluated in interval arithmetic, then proves whether any certificate of "
                   f"the theorem's form can close, at box scales from 1/8 to 32. Theorem 2: η of "
                   f"(23) is proved for every state x and every t ≥ 0 (the trajectory's periods "
                   f"checked symbolically; without a proved period η holds on [0, T] only, and "
                   f"the certificate then claims the comparison bound (20) on [0, T], no limsup), "
                   f"from the structure of f with interval branch and bound, for every arm of the "
                   f"uncertainty box (`paper` and `Q`: the guarantee that holds whichever arm of "
                   f"the box is the real one) and, labelled `simulated arm`, for the true arm "
                   f"alone; the certificate needs no box of states and its bound is a theorem. "
                   f"Each certificate states its own set S and claim as data in "
                   f"`certificate.json`. Verdict: **{_verdict_line({'data': data})}** (the "
                   f"summary at the top says what each means). A verdict is `proved` (every "
                   f"constant the bound rests on is proved), `held on samples` (at every sample, "
                   f"not between them), `not certifiable` (nothing is violated, but it is proved "
                   f"that no choice of the certificate's free constants keeps its bound's region "
                   f"inside the set S where its constants hold, so the theorem guarantees nothing "
                   f"for the design), `violated` (with the counterexample) or `inconclusive` "
                   f"(with the reason).",)),
    ]
    tightness_rows = []
    for controller, entry in data.get("controllers", {}).items():
        certificates = entry.get("certificates", {})
        paper = certificates.get("paper", {})
        constants = paper.get("constants", {})
        blocks.append(Heading(3, f"{'Theorem 1' if controller == 'thm1' else 'Theorem 2'} "
                                 f"({controller}): verdict {paper.get('verdict', '?')}",
                              f"verify-{controller}"))
        blocks.append(Table(("constant", "value"), tuple(
            (label, _num(constants[key])) for key, label in _CONSTANT_ROWS
            if key in constants)))
        blocks.append(Table(("check", "no.", "eq.", "verdict", "detail"), tuple(
            (f"`{c.get('id', '')}`", str(c.get("check", "")), c.get("equation", ""),
             c.get("status", ""), c.get("detail", "")) for c in paper.get("checks", []))))
        for label, cert in certificates.items():
            cons = cert.get("constants", {})
            tightness_rows.append((controller, label + _arm_words(cert),
                                   _num(cons.get("x_bound"))
                                   if cert.get("claim") != "comparison bound on [0, T]"
                                   else "none: (20) on [0, T] only",
                                   _num(cert.get("observed_limsup_x")),
                                   _num(cert.get("tightness_ratio")), cert.get("verdict", "")))
        for name, caption in ((f"V_bound_{controller}.png",
                               f"V(t) against the bound (20), {controller} (log scale)"),
                              (f"x_bound_{controller}.png",
                               f"‖x(t)‖ against the ultimate bound, {controller}")):
            src = work / "verify" / "figures" / name
            if src.exists():
                blocks.append(Figure(_copy_figure(src, build, name), caption))
    blocks += [
        Heading(2, "7. Tightness: the paper's bound, the tightened bound, the observed value",
                "tightness"),
        Paragraph(("The tightened certificates stay sound: γ of the generalised Young step "
                   "(derivations/lyapunov.md) and Q (hence P, hence a new controller, simulated "
                   "and verified again) are optimised to minimise the guaranteed bound.",)),
        Table(("controller", "certificate", "guaranteed limsup ‖x‖", "observed limsup ‖x‖",
               "ratio", "verdict"), tuple(tightness_rows)),
    ]
    t2 = display(theorem2_constants())
    blocks += [
        Heading(2, "8. Theorem 2, completed", "theorem2"),
        Paragraph(("The paper stops at 'proceed as in Theorem 1'; derivations/lyapunov.md "
                   "completes the proof under A1 (‖f‖ ≤ η on the region), A2 (Γ diagonal "
                   "positive and Δ̂(0) ≥ 0, which keep Δ̂ ≥ 0) and A3 (m ≤ λ_min(M⁻¹)):",
                   Math(sp.Eq(sp.Symbol("lambda_2"), t2["lam"]), display=True),
                   Math(sp.Eq(sp.Symbol("delta_2"), t2["delta"]), display=True),
                   "and limsup ‖x‖ ≤ ", Math(t2["x_bound"]),
                   ". There is no “− 1”: the adaptive robust term absorbs ε, so no Young "
                   "step is needed.")),
    ]
    return blocks, {"verdict": data.get("verdict", ""), "exit_code": report.exit_code,
                    "data": data}


def _prototypes(header: str, prefix: str) -> str:
    """The function declarations of the generated wrapper header."""
    found = re.findall(rf"^(?:int |void |const char \*|{prefix}_status ){prefix}_\w+\([^;]*\);",
                       header,
                       flags=re.MULTILINE)
    return "\n".join(" ".join(d.split()) for d in found)


def _codegen_stage(scenario: Scenario, work: Path,
                   measure_timing: bool) -> tuple[list[Block], dict, dict]:
    """Generate, compile and check the C library; time one step (timing kept apart)."""
    from .. import codegen
    from ..bench import bench_c_step

    lib_dir = work / "c"
    codegen.generate_library(scenario=scenario, out_dir=lib_dir)
    compiled = codegen.compile_library(library_dir=lib_dir, build_dir=work / "c_build")
    vectors = codegen.run_test_vectors(executable=compiled.test_vectors,
                                       csv=lib_dir / "test_vectors.csv")
    worst = max(vectors["max_rel_error"].values()) if vectors["max_rel_error"] else 0.0
    loops = {c: codegen.fixed_step_difference(scenario=scenario, controller=c,
                                              example=compiled.example)
             for c in codegen.CODEGEN_CONTROLLERS}
    design = controller_design(scenario)
    kernels = {c: codegen.kernel_functions(controller=c, scenario=scenario, design=design)
               for c in codegen.CODEGEN_CONTROLLERS}
    operations = {c: k.law.n_instructions() + k.update.n_instructions()
                  for c, k in kernels.items()}
    timing = {c: bench_c_step(scenario=scenario, controller=c)
              for c in codegen.CODEGEN_CONTROLLERS} if measure_timing else {}
    header = (lib_dir / f"{codegen.DEFAULT_PREFIX}.h").read_text()
    results = {
        "controllers": list(codegen.CODEGEN_CONTROLLERS),
        "test_vector_rows": vectors["rows"],
        "test_vectors_max_rel_error": worst,
        "test_vector_failures": vectors["api_failures"] + vectors["status_failures"]
        + vectors["value_failures"],
        "fixed_step_1kHz": {c: {k: v for k, v in d.items()
                                if isinstance(v, (int, float))} for c, d in loops.items()},
        "casadi_operations": operations,
    }
    rows = tuple((c, f"{loops[c]['max_abs_e_difference']:.2g}",
                  f"{loops[c]['max_abs_de_difference']:.2g}",
                  str(operations[c])) for c in codegen.CODEGEN_CONTROLLERS)
    blocks: list[Block] = [
        Heading(2, "9. Generated C", "codegen"),
        Paragraph(("`flnn-sym codegen --out DIR` writes a self-contained C99 library from the "
                   "same CasADi functions that the derivation checks (CasADi's "
                   "CodeGenerator), with a wrapper API, a Makefile and CMakeLists.txt, an "
                   "example that runs the controller at 1 kHz against the simulated arm, and "
                   "test vectors. No dynamic allocation, no mutable globals, libm only; the "
                   "design constants are `static const`. The API:",)),
        Code(_prototypes(header, codegen.DEFAULT_PREFIX), "c"),
        Paragraph((f"Compiled with gcc {' '.join(codegen.STRICT_CFLAGS)}; the test "
                   f"driver checks {vectors['rows']} seeded rows of test vectors (torque and "
                   f"adaptation step) against the Python functions: worst relative error "
                   f"{format_residual(worst)}, {results['test_vector_failures']} failures. "
                   f"The 1 kHz "
                   f"fixed-step example against the continuous CVODES simulation over "
                   f"{scenario.simulation.t_final:g} s:",)),
        Table(("controller", "max |Δe| [rad]", "max |Δė| [rad/s]", "CasADi operations per "
               "step"), rows),
        Paragraph(("Time per step (torque + adaptation) in ns, against the same step through "
                   "the Python casadi.Function and through NumPy, is in `timing.json` (the "
                   "only file of this report that changes from run to run; "
                   "`flnn-sym bench --only c_step_thm1` measures it again); "
                   "docs/embedded-c.md gives the numbers measured on the development "
                   "machine.",)),
    ]
    timing_out = {c: {k: t[k] for k in ("value", "unit", "baseline_value", "ratio",
                                        "numpy_value", "ratio_numpy", "instructions",
                                        "hand_value", "hand_ratio", "hand_instructions",
                                        "hand_instructions_ratio", "meets_target", "machine")
                      if k in t}
                  for c, t in timing.items()}
    return blocks, results, timing_out


def _ranges_text(ranges: dict) -> str:
    return "; ".join(f"{name} ∈ [{_num(lo)}, {_num(hi)}]" for name, (lo, hi) in ranges.items())


def _peaks(values) -> str:
    return "—" if values is None else ", ".join(_num(v) for v in values)


_INTEGRATOR_TEXT = {"csim": "flnn_sym's compiled BDF (`flnn_sym.simulation.csim`, agreeing "
                            "with CVODES "
                            "to 1e-6 rad)", "cvodes": "CVODES"}


def _integrator_text(runs: dict) -> str:
    """The integrators of the runs, named for the report."""
    names = sorted({run.integrator["name"] for run in runs.values()})
    return " and ".join(_INTEGRATOR_TEXT.get(name, name) for name in names)


def _tune_rows(data: dict) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """The table of a stored tuning run: the paper design and the tuned and front designs."""
    rate = f"{data['summary']['rate_hz']:g}"
    header = ("design", "guaranteed limsup ‖x‖ [rad] (proved)", "observed late ‖x‖", "ratio",
              "peak |τ| continuous [N m]", f"peak |τ| sampled at {rate} Hz [N m]",
              f"max |e_C − e| at {rate} Hz [rad]", "feasible")

    rows = tuple((r["design"], _num(r["guaranteed_x_bound"]), _num(r["observed_late_x"]),
                  _num(r["ratio"]), _peaks(r["peak_tau_continuous"]),
                  _peaks(r["peak_tau_sampled"]), _num(r["sampled_deviation"]),
                  "yes" if r["feasible"] else "no") for r in data["rows"])
    return header, rows


def _restored(value):
    """JSON's None back to +inf in the numeric fields the Pareto figure plots."""
    if isinstance(value, dict):
        return {k: _restored(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_restored(v) for v in value]
    return math.inf if value is None else value


def _tune_figure(stored, scenario: Scenario, work: Path, build: Path) -> str:
    from types import SimpleNamespace

    from ..tune.result import pareto_figure

    rows = [dict(r, guaranteed_x_bound=_restored(r["guaranteed_x_bound"]),
                 peak_tau_continuous=_restored(r["peak_tau_continuous"]),
                 sampled=_restored(r["sampled"])) for r in stored.data["rows"]]
    path = work / "tune" / "pareto.png"
    pareto_figure(SimpleNamespace(rows=rows, summary=stored.data["summary"],
                                  scenario=scenario), path)
    return _copy_figure(path, build, "pareto_thm2.png")


def _tune_stage(scenario: Scenario, work: Path, build: Path, log) -> tuple[list[Block], dict]:
    """The "certified design" section: the stored ``flnn-sym tune`` run, re-checked."""
    from ..tune.store import DEFAULT_OPTIONS, cached_tune

    blocks: list[Block] = [Heading(2, "10. Certified design", "certified-design")]
    if scenario.actuators.tau_max is None:
        blocks.append(Paragraph(("The scenario sets no `[actuators] tau_max`, so "
                                 "`flnn-sym tune` has no limit to design within; no run "
                                 "is shown.",)))
        return blocks, {"run": False}
    options = DEFAULT_OPTIONS["thm2"]
    stored = cached_tune(scenario, dict(options), log=log)
    data, s = stored.data, stored.data["summary"]
    goals, cert, rate = s["goals"], stored.recheck, f"{s['rate_hz']:g}"
    header, rows = _tune_rows(data)
    tuned_row = next(r for r in data["rows"] if r["design"] == s["tuned"])
    verify_line = s.get("verify", {}).get("summary", "not run")

    def met(flag: bool) -> str:
        return "met" if flag else "not met"

    blocks += [
        Paragraph(("The paper picks its gains by hand; its theorem proves nothing small for "
                   "them (section 7). `flnn-sym tune"
                   f"{' --search-gains' if s.get('search_gains') else ''}` searches the "
                   "parameters Theorem 2 leaves free (Q's shape, F, κ₁, κ₂, Γ, ν"
                   f"{'; and the gains k_p, k_v' if s.get('search_gains') else ''}) for the "
                   "smallest proved guaranteed limsup ‖x‖, with SciPy's COBYLA (searched "
                   f"range: {_ranges_text(s['searched_range'])}), subject to peak |τ_i| ≤ "
                   f"tau_max = {_num(s['tau_max'][0])}, {_num(s['tau_max'][1])} N m on the "
                   f"default run and on {s['monte_carlo']} seeded Monte Carlo run(s), and to the "
                   f"generated C library's sampled loop at {rate} Hz staying within "
                   f"{_num(s['sampled_e_tol'])} rad of the continuous loop and within "
                   f"tau_max. Budget {s['budget']} evaluations ({s['evaluations']} used). "
                   f"The run is stored (`flnn_sym/tune/tuned/`, key {stored.key[:12]}…, written "
                   "by `python -m flnn_sym.tune.store`); the measured columns are that run's "
                   "measurements. Its guaranteed bound was proved again for this report: η "
                   f"of (23) for the tuned design, δ₁, δ₂, δ₃ = "
                   f"{', '.join(_num(v) for v in cert['eta'])}, for every x and t; λ₂ = "
                   f"{_num(cert['lam'])}, δ₂ = {_num(cert['delta'])}, limsup ‖x‖ ≤ "
                   f"{_num(cert['x_bound'])} rad.",)),
        Table(header, rows),
        Table(("design goal", "measured", "verdict"), (
            ("proved limsup ‖x‖ ≤ 1 rad", f"{_num(cert['x_bound'])} rad",
             met(goals["x_bound_le_1"])),
            ("region V ≤ max(V(0), δ/λ) within 4 × x_box",
             f"{_num(s['region_over_x_box'])} × x_box", met(goals["closure_box_le_4"])),
            ("peak |τ| ≤ tau_max, continuous (default + Monte Carlo)",
             f"{_peaks(tuned_row['peak_tau_continuous'])} N m",
             met(goals["peak_le_tau_max_continuous"])),
            (f"peak |τ| ≤ tau_max, sampled C loop at {rate} Hz",
             f"{_peaks(tuned_row['peak_tau_sampled'])} N m",
             met(goals["peak_le_tau_max_sampled"])),
            ("guaranteed / observed (paper design in brackets)",
             f"{_num(goals['ratio'])} ({_num(goals['paper_ratio'])})", "measured"))),
        Paragraph((f"`flnn-sym verify` on the tuned scenario, independently: {verify_line}. "
                   "The tuned scenario:",)),
        Code(stored.tuned_toml, "toml"),
        Figure(_tune_figure(stored, scenario, work, build),
               "Proved guaranteed bound against peak torque: the front of the run, "
               "continuous and sampled at each rate"),
    ]
    return blocks, {"run": True, "key": stored.key, "tuned": s["tuned"], "recheck": cert,
                    "goals": goals, "region_over_x_box": s["region_over_x_box"],
                    "verify": verify_line, "tau_max": list(s["tau_max"]),
                    "rate_hz": s["rate_hz"], "budget": s["budget"],
                    "evaluations": s["evaluations"], "monte_carlo": s["monte_carlo"],
                    "tuned_row": tuned_row, "rows": data["rows"]}


def _host() -> str:
    """This machine's name as it appears in the names of temporary directories."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def _owner() -> str:
    """``<host>-<pid>``: who owns a temporary directory, written into its name."""
    return f"{_host()}-{os.getpid()}"


_BUILD = re.compile(r"^\..+\.build\.(?:(?P<host>[A-Za-z0-9-]+)-(?P<pid>\d+)\.)?[A-Za-z0-9_]{8}$")
_WORK = re.compile(r"^flnn_sym_report_(?:(?P<host>[A-Za-z0-9-]+)-(?P<pid>\d+)\.)?[A-Za-z0-9_]{8}$")


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (an unknown answer counts as yes)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError, ValueError):    # PermissionError: it exists, not ours
        return True
    return True


def _latest_change(path: Path) -> float:
    """The latest modification time of ``path`` and of everything under it (no symlink
    followed): a run that is still writing keeps it recent."""
    latest = path.lstat().st_mtime
    stack = [path]
    while stack:
        try:
            with os.scandir(stack.pop()) as entries:
                for entry in entries:
                    latest = max(latest, entry.stat(follow_symlinks=False).st_mtime)
                    if entry.is_dir(follow_symlinks=False):
                        stack.append(Path(entry.path))
        except OSError:
            continue
    return latest


def remove_stale_builds(directory: str | Path, *, now: float | None = None) -> list[Path]:
    """Remove the temporary report directories that killed runs left in ``directory``.

    Parameters
    ----------
    directory : str or Path
        Where :func:`build_report` assembles reports (the parent of the report directory)
        or keeps its scratch space (the system's temporary directory).
    now : float or None
        The current time (``time.time()``); for tests.

    Returns
    -------
    list of Path
        The directories removed.

    Notes
    -----
    Only directories named as :func:`build_report` names them are considered
    (``.<report>.build.<host>-<pid>.<random>`` and ``flnn_sym_report_<host>-<pid>.<random>``,
    and the older names without ``<host>-<pid>``), never a symlink. One is stale when its
    owner, a process of this host, no longer exists; or, when the owner cannot be checked
    (another host, no owner in the name) or its number now belongs to another process, when
    nothing under it has changed for :data:`STALE_SECONDS`. A directory of a run that is
    still alive on this host is never removed, nor this process's own.
    """
    directory = Path(directory)
    now = time.time() if now is None else now
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    host = _host()
    for entry in entries:
        match = _BUILD.match(entry.name) or _WORK.match(entry.name)
        if match is None or not entry.is_dir(follow_symlinks=False):
            continue
        path = Path(entry.path)
        pid = int(match["pid"]) if match["pid"] else None
        if pid is not None and match["host"] == host:
            if pid == os.getpid():
                continue
            stale = not _alive(pid) or now - _latest_change(path) > STALE_SECONDS
        else:
            stale = now - _latest_change(path) > STALE_SECONDS
        if stale:
            shutil.rmtree(path, ignore_errors=True)
            if not path.exists():
                removed.append(path)
    return removed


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
