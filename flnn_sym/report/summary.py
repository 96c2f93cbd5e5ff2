"""The summary the report opens with: what was checked, guaranteed against observed, the verdicts
in words."""

from __future__ import annotations

from ..derivation.checks import format_residual
from ..derivation.document import (
    Block,
    Bullets,
    Heading,
    Paragraph,
    Table,
)
from ..scenario import Scenario
from .text import _sig

__all__ = []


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
