"""The typed results of a verification: one certificate, one controller, the whole report.

Frozen dataclasses with ``as_dict()`` (the content of ``verify.json``) and
``summary_lines()`` (what ``flnn-sym verify`` prints); dicts exist only at that boundary.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from ..design.controller import ControllerDesign
from ..design.theorem import Theorem
from .montecarlo import MonteCarloSummary
from .registry import RunNumbers
from .scope import arms_text, claim_of, claims_limsup
from .verdict import (
    INCONCLUSIVE,
    NOT_CERTIFIABLE,
    PROVED,
    VIOLATED,
    CheckResult,
    exit_code,
    jsonable,
    worst_status,
)

__all__ = ["CertificateVerification", "ControllerVerification", "VerifyReport", "VERDICTS"]

VERDICTS = {0: "every check holds", 1: "a check is violated",
            3: "nothing is violated, but the certificate is inconclusive",
            4: "nothing is violated, but for a design the theorem guarantees nothing: it is "
               "proved that no certificate of its form keeps the bound's region inside the "
               "set S where its constants hold (not certifiable)"}
"""The overall verdict of each exit code."""

PROOF_CHECKS = {
    "thm1": ("chain.16_17", "chain.17_19", "assumption.eps_N", "assumption.horizon",
             "assumption.lam_min_Q", "assumption.c0", "assumption.m", "closure"),
    "thm2": ("chain.16_17", "chain.17_19", "assumption.eta", "assumption.Delta_hat_Psi",
             "assumption.horizon", "assumption.lam_min_Q", "assumption.c0", "assumption.m",
             "closure"),
}
"""The checks the ultimate bound rests on as a theorem: with every one ``proved`` (and the
symbolic lemmas of (15)–(19) passing), the certificate's bound is proved; the other checks
(the chain along the run, V(t) against (20), the envelope) corroborate it on samples."""


@dataclass(frozen=True)
class CertificateVerification:
    """One certificate checked along one run.

    Parameters
    ----------
    label : str
        ``paper``, ``gamma``, ``Q+gamma`` (Theorem 1), ``paper``, ``Q`` (Theorem 2).
    design : str
        ``scenario`` or ``tightened Q``: whose controller produced the run.
    certificate : Theorem1Certificate or Theorem2Certificate
        The claimed constants.
    static : dict of str to CheckResult
        Its static checks (reused by the Monte Carlo runs).
    checks : tuple of CheckResult
        The verdicts along the run, in report order.
    numbers : RunNumbers
        What the run measured.

    Notes
    -----
    Built by :func:`flnn_sym.verify.verify`.
    """

    label: str
    design: str
    certificate: object
    static: dict
    checks: tuple[CheckResult, ...]
    numbers: RunNumbers

    @property
    def verdict(self) -> str:
        """str : ``violated`` if a check is; ``not certifiable`` if closure is proved
        impossible; ``proved`` when every check of :data:`PROOF_CHECKS` is proved and the
        lemmas pass; else the worst status of its checks."""
        from .lemmas import lemma_results

        statuses = [c.status for c in self.checks]
        if VIOLATED in statuses:
            return VIOLATED
        if NOT_CERTIFIABLE in statuses:
            return NOT_CERTIFIABLE
        by_id = {c.id: c.status for c in self.checks}
        needed = PROOF_CHECKS[str(self.certificate.theorem)]
        lemmas = lemma_results(self.certificate.theorem)
        if all(by_id.get(cid) == PROVED for cid in needed) and \
                all(r.passed for r in lemmas.values()):
            return PROVED
        return worst_status(statuses)

    def as_dict(self) -> dict:
        """Return the certificate's entry of ``verify.json``.

        Returns
        -------
        dict
            ``constants, verdict, scope`` (the certificate's own S and time domain),
            ``claim`` (``ultimate bound`` or ``comparison bound on [0, T]``), ``checks,
            tightness_ratio, observed_limsup_x, V0, delta_over_lam, entry_observed,
            entry_predicted, closure, design``.

        Notes
        -----
        ``constants`` is :meth:`Theorem1Certificate.constants` (or Theorem 2's).
        """
        n = self.numbers
        scope = getattr(self.certificate, "scope", None) or {}
        return {"constants": self.certificate.constants(), "verdict": self.verdict,
                "scope": scope, "claim": claim_of(scope) if scope else None,
                "checks": [c.as_dict() for c in self.checks],
                "tightness_ratio": n.tightness_ratio, "observed_limsup_x": n.limsup_x,
                "V0": n.V0, "delta_over_lam": n.delta_over_lam,
                "entry_observed": n.entry_observed, "entry_predicted": n.entry_predicted,
                "closure": n.closure, "design": self.design}

    def tightness_row(self) -> dict:
        """Return the certificate's row of the tightness table.

        Returns
        -------
        dict
            ``certificate, design, gamma, lam, delta, x_bound, observed_limsup_x,
            tightness_ratio, closure`` (inside S).

        Notes
        -----
        One row of the ``tightness`` list of ``verify.json``.
        """
        c = self.certificate.constants()
        return {"certificate": self.label, "design": self.design, "gamma": c.get("gamma"),
                "lam": c["lam"], "delta": c["delta"], "x_bound": c["x_bound"],
                "observed_limsup_x": self.numbers.limsup_x,
                "tightness_ratio": self.numbers.tightness_ratio,
                "closure": self.numbers.closure["inside"]}

    def summary_lines(self, controller: str) -> list[str]:
        """The verdict line, then one line per violated or inconclusive check.

        Parameters
        ----------
        controller : str
            The controller's name, for the prefix.

        Returns
        -------
        list of str
            ``verify: <controller> [<label>]: <verdict>; limsup ||x|| <= …``.

        Notes
        -----
        The limsup part is left out when the run was cut short; a limsup is stated only for
        a proved certificate whose constants hold for every t >= 0.
        """
        scope = getattr(self.certificate, "scope", None)
        arms = f" ({arms_text(scope)})" if scope else ""
        head = f"verify: {controller} [{self.label}]{arms}: {self.verdict}"
        observed = jsonable(self.numbers.limsup_x)
        x_bound = jsonable(self.certificate.constants()["x_bound"])
        if observed and x_bound is not None:
            if self.verdict == PROVED and claims_limsup(self.certificate):
                head += (f"; limsup ||x|| <= {x_bound:.4g} (observed {observed:.3g}, ratio "
                         f"{self.numbers.tightness_ratio:.3g})")
            else:
                head += (f"; no limsup is proved (the certificate's level "
                         f"sqrt(2 delta/(lam lam_min(P))) = {x_bound:.4g}; observed "
                         f"late max ||x|| {observed:.3g})")
        return [head] + [f"  {c.status.upper()} {c.id} (check {c.check}): {c.detail}"
                         for c in self.checks
                         if c.status in (VIOLATED, INCONCLUSIVE, NOT_CERTIFIABLE)]


@dataclass(frozen=True)
class ControllerVerification:
    """The verification of one theorem's controller.

    Parameters
    ----------
    theorem : Theorem
        Which controller.
    design : ControllerDesign
        The scenario's design (with the fault, if any).
    sample_counts : dict
        The samples of S by source (:meth:`flnn_sym.certify.samples.SampleSet.counts`).
    certificates : tuple of CertificateVerification
        The scenario design's certificates, then the tightened one.
    runs : dict of str to RunData
        ``base`` (and ``tightened``): the default run of each design.
    tightened : dict or None
        ``design`` and ``optimisation`` (:func:`flnn_sym.certify.tightening.optimise_Q`) of the
        tightened Q.
    monte_carlo : MonteCarloSummary or None
        The Monte Carlo runs.
    wall : dict
        Wall times of the phases. [s]

    Notes
    -----
    Built by :func:`flnn_sym.verify.verify`.
    """

    theorem: Theorem
    design: ControllerDesign
    sample_counts: dict
    certificates: tuple[CertificateVerification, ...]
    runs: dict
    tightened: dict | None
    monte_carlo: MonteCarloSummary | None
    wall: dict

    def statuses(self) -> list[str]:
        """Every verdict: of each certificate and of each Monte Carlo run.

        Returns
        -------
        list of str
            The statuses.

        Notes
        -----
        They give the report's exit code; a certificate whose verdict is ``not certifiable``
        contributes that verdict (its other checks cannot change the conclusion).
        """
        # a certificate proved not certifiable counts as that verdict: whether its constants
        # hold for every t (assumption.horizon) cannot matter when no certificate closes
        out = [s for cert in self.certificates for s in (
            [cert.verdict] if cert.verdict == NOT_CERTIFIABLE else [c.status for c in cert.checks])]
        return out + (self.monte_carlo.statuses() if self.monte_carlo is not None else [])

    def certificate(self, label: str) -> CertificateVerification:
        """The certificate labelled ``label``.

        Parameters
        ----------
        label : str
            E.g. ``paper``.

        Returns
        -------
        CertificateVerification
            The first with that label.

        Notes
        -----
        Raises StopIteration for an unknown label.
        """
        return next(c for c in self.certificates if c.label == label)

    def as_dict(self) -> dict:
        """Return the controller's entry of ``verify.json``.

        Returns
        -------
        dict
            ``certificates`` (label → :meth:`CertificateVerification.as_dict`),
            ``sample_set``, ``tightened_design`` (if tightened), ``monte_carlo`` (if run),
            ``tightness`` (one row per certificate).

        Notes
        -----
        The ``controllers.<thm>`` entry of ``verify.json``.
        """
        entry: dict = {"certificates": {c.label: c.as_dict() for c in self.certificates},
                       "sample_set": self.sample_counts}
        if self.tightened is not None:
            opt = self.tightened["optimisation"]
            entry["tightened_design"] = {
                "Q": opt["Q"], "P": opt["P"],
                "gamma": opt["gamma"] if self.theorem == Theorem.THM1 else None,
                "PB_norm_fixed": opt["PB_norm"], "predicted_bound": opt["bound"],
                "nelder_mead": opt["nelder_mead"]}
        if self.monte_carlo is not None:
            entry["monte_carlo"] = self.monte_carlo.as_dict()
        entry["tightness"] = [c.tightness_row() for c in self.certificates]
        return entry

    def summary_lines(self) -> list[str]:
        """What ``flnn-sym verify`` prints for this controller.

        Returns
        -------
        list of str
            Each certificate's lines, then the Monte Carlo lines.

        Notes
        -----
        The CLI prints them; no nested dicts are formatted there.
        """
        lines = [line for c in self.certificates for line in c.summary_lines(self.theorem)]
        if self.monte_carlo is not None:
            lines += self.monte_carlo.summary_lines(self.theorem)
        return lines


@dataclass(frozen=True)
class VerifyReport:
    """Everything :func:`flnn_sym.verify.write_verify` writes.

    Parameters
    ----------
    scenario : str
        The scenario's name.
    fault : str or None
        The injected fault (a key of :data:`flnn_sym.verify.FAULTS`).
    monte_carlo_runs : int
        Monte Carlo runs per controller.
    seed : int
        Their root seed.
    controllers : tuple of ControllerVerification
        One per theorem verified, in order.
    wall_times : dict
        Wall times of the phases (the one non-reproducible field of ``verify.json``). [s]

    Notes
    -----
    Produced by :func:`flnn_sym.verify.verify`. ``exit_code`` is 0 when every check holds,
    1 when one is violated, 3 when none is violated but one is inconclusive.
    """

    scenario: str
    fault: str | None
    monte_carlo_runs: int
    seed: int
    controllers: tuple[ControllerVerification, ...]
    wall_times: dict

    @property
    def exit_code(self) -> int:
        """int : 1 a check is violated, 3 none violated but one inconclusive, 4 a design is
        not certifiable, else 0."""
        return exit_code(s for c in self.controllers for s in c.statuses())

    @property
    def verdict(self) -> str:
        """str : The overall verdict (:data:`VERDICTS`)."""
        return VERDICTS[self.exit_code]

    def controller(self, theorem: Theorem | str) -> ControllerVerification:
        """The verification of ``theorem``'s controller.

        Parameters
        ----------
        theorem : Theorem or str
            ``thm1`` or ``thm2``.

        Returns
        -------
        ControllerVerification
            Its results.

        Notes
        -----
        A string is converted with :class:`~flnn_sym.design.theorem.Theorem`.
        """
        return next(c for c in self.controllers if c.theorem == Theorem(theorem))

    @property
    def series(self) -> dict:
        """dict : Controller → certificate label → time series for the figures."""
        return {c.theorem: {cert.label: cert.numbers.series for cert in c.certificates}
                for c in self.controllers}

    def as_dict(self) -> dict:
        """Return the content of ``verify.json``.

        Returns
        -------
        dict
            ``scenario, fault, fault_description, monte_carlo_runs, seed, controllers,
            passed, violated, exit_code, verdict, tightness_ratio`` (of the first
            controller's paper certificate), ``wall_times_s``; JSON-ready.

        Notes
        -----
        The JSON boundary: every value is converted by ``jsonable`` here.
        """
        from .faults import FAULTS

        code = self.exit_code
        first = self.controllers[0].certificate("paper")
        return jsonable({
            "scenario": self.scenario, "fault": self.fault,
            "fault_description": FAULTS.get(self.fault, ""),
            "monte_carlo_runs": self.monte_carlo_runs, "seed": self.seed,
            "controllers": {c.theorem: c.as_dict() for c in self.controllers},
            "passed": code == 0, "violated": code == 1, "exit_code": code,
            "verdict": VERDICTS[code], "tightness_ratio": first.numbers.tightness_ratio,
            "wall_times_s": self.wall_times})

    @functools.cached_property
    def data(self) -> dict:
        """dict : :meth:`as_dict`, computed once."""
        return self.as_dict()

    def summary_lines(self) -> list[str]:
        """What ``flnn-sym verify`` prints: each controller's lines, then the verdict.

        Returns
        -------
        list of str
            The last line is ``verify: <verdict> (exit <code>)``.

        Notes
        -----
        ``flnn-sym verify`` appends where it wrote the files to the last line.
        """
        lines = [line for c in self.controllers for line in c.summary_lines()]
        return lines + [f"verify: {self.verdict} (exit {self.exit_code})"]
