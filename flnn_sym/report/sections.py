"""The report's sections on verification, the generated C and the certified design."""

from __future__ import annotations

import math
import re
from pathlib import Path
from types import SimpleNamespace

import sympy as sp

from .. import codegen
from ..benchmarks import BenchmarksMissing, benchmarks_module
from ..derivation.checks import format_residual
from ..derivation.document import (
    Block,
    Code,
    Figure,
    Heading,
    Math,
    Paragraph,
    Table,
)
from ..derivation.lyapunov import theorem2_constants
from ..derivation.notation import display
from ..design.controller import controller_design
from ..design.theorem import THEOREMS
from ..progress import current_log, quiet_log
from ..scenario import Scenario
from ..tune.result import pareto_figure
from ..tune.store import DEFAULT_OPTIONS, cached_tune
from ..verify import verify, write_verify
from .summary import _arm_words, _verdict_line
from .text import _CONSTANT_ROWS, _copy_figure, _num

__all__ = []


def _check_verification(report, scenario: Scenario) -> None:
    """A verification given to :func:`build_report` must be the default one of ``scenario``."""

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
    timing = {}
    if measure_timing:
        try:
            bench_c_step = benchmarks_module("c_step").bench_c_step
        except BenchmarksMissing:
            bench_c_step = None   # timing.json then says the C step was not timed
        if bench_c_step is not None:
            timing = {c: bench_c_step(scenario=scenario, controller=c)
                      for c in codegen.CODEGEN_CONTROLLERS}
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


    rows = [dict(r, guaranteed_x_bound=_restored(r["guaranteed_x_bound"]),
                 peak_tau_continuous=_restored(r["peak_tau_continuous"]),
                 sampled=_restored(r["sampled"])) for r in stored.data["rows"]]
    path = work / "tune" / "pareto.png"
    pareto_figure(SimpleNamespace(rows=rows, summary=stored.data["summary"],
                                  scenario=scenario), path)
    return _copy_figure(path, build, "pareto_thm2.png")


def _tune_stage(scenario: Scenario, work: Path, build: Path, log) -> tuple[list[Block], dict]:
    """The "certified design" section: the stored ``flnn-sym tune`` run, re-checked."""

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
                   "by `python tools/ship.py tune`); the measured columns are that run's "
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
