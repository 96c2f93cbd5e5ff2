"""Shared, once-per-process pieces of the flnn_sym.verify tests (tests/test_verify*.py).

The heavy objects (the default verification, the runs and certificates of the low-level
tests) are cached here with functools.cache, so that the test modules split by concept
build them once per pytest process, not once per module.
"""

from __future__ import annotations

import functools

import numpy as np

from flnn_sym import verify as V
from flnn_sym.certify.certificates import theorem1_certificate, theorem2_certificate
from flnn_sym.certify.fits import fit_eta, fit_ideal_weights
from flnn_sym.design.controller import controller_design

SAMPLED_CHECKS = ("vdot_fd", "chain.eq15", "chain.15_16", "comparison_20", "ultimate_bound",
                  "assumption.eps_N", "assumption.eta", "assumption.in_S")
"""Checks that rest on samples: they may hold on samples, never be reported proved."""


def checks_by_id(cert_json: dict) -> dict:
    """The checks of one certificate's JSON entry, by id."""
    return {c["id"]: c for c in cert_json["checks"]}


@functools.cache
def default_report(scenario) -> V.VerifyReport:
    """The default verification of both controllers, tightened (about 10-30 s)."""
    return V.verify(scenario=scenario, log=lambda *_: None)


@functools.cache
def pieces(scenario) -> dict:
    """Pieces for the low-level tests: design, S, paper certificates, loops and runs."""
    sc = scenario
    design = controller_design(sc)
    out = {"design": design, "samples": V.base_samples(sc, design)}
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    Q = sc.matrix("theorem1.Q")
    out["cert"] = {
        "thm1": theorem1_certificate(design=design, Q=Q, gamma=1.0, label="paper",
                                     fit=fit_ideal_weights(out["samples"], kappa=design.kappa,
                                                           rho=PB2)),
        "thm2": theorem2_certificate(design=design, Q=Q, fit=fit_eta(out["samples"]),
                                     label="paper")}
    for controller in ("thm1", "thm2"):
        fn = V.closed_loop(controller, sc.flnn, sc.trajectory)
        out[controller] = {"fn": fn, "run": V.integrate(fn=fn, scenario=sc, design=design,
                                                        spec=V.default_spec(sc))}
    return out


def run_checks(sc, base, controller, certificate=None, run=None, fn=None, design=None,
               registry=V.REGISTRY):
    """Every check of one run (the paper certificate and default run unless given)."""
    certificate = base["cert"][controller] if certificate is None else certificate
    fn = base[controller]["fn"] if fn is None else fn
    design = base["design"] if design is None else design
    run = base[controller]["run"] if run is None else run
    static = V.static_checks(certificate, scenario=sc, design=design, samples=base["samples"])
    chain = V.chain_function(fn, certificate, design, rtol=sc.simulation.rtol,
                             atol=sc.simulation.atol)
    checks, numbers = V.run_checks(certificate, run=run, chain=chain, scenario=sc,
                                   static=static, neurons=fn.neurons, controller=controller,
                                   fn=fn, design=design, registry=registry)
    return {c.id: c for c in checks}, numbers
