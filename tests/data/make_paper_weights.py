"""Regenerate ``paper_weights.json``: the ideal weights W of the paper certificate.

Run from the repository root: ``python tests/data/make_paper_weights.py``. It repeats what
``flnn-sym verify --controller thm1`` does for the ``paper`` certificate of the default
scenario (no Monte Carlo runs): the sample set of S joined with the default run, then the
Theorem 1 weight fit with the local search (``flnn_sym.verify._weight_fit``), ρ = ‖PB‖_F².
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from flnn_sym import verify as vf
from flnn_sym.certify.worst_case import cover_samples
from flnn_sym.design.controller import controller_design
from flnn_sym.scenario import load_scenario


def main() -> int:
    """Fit W and write the fixture next to this file."""
    t0 = time.perf_counter()
    scenario = load_scenario()
    design = controller_design(scenario)
    fn = vf.closed_loop("thm1", scenario.flnn, scenario.trajectory)
    spec = vf._default_spec(scenario)
    run = vf.integrate(fn=fn, scenario=scenario, design=design, spec=spec)
    runs = ((run.t, vf._x_of(fn, scenario, run.t, run.s), spec.p),)
    samples = vf.join_runs(vf._base_samples(scenario, design), scenario, design, runs)
    PB2 = float(np.linalg.norm(design.P[:, 2:4])) ** 2
    fit, samples, _ = vf._weight_fit(samples, scenario, design, PB2)
    fit = cover_samples(fit, samples)
    out = {
        "description": "Ideal weights W (N x 2) of the 'paper' Theorem 1 certificate of the "
                       "default scenario, as flnn-sym verify --controller thm1 fits them "
                       "(sample set of S + default run, weight fit with local search, "
                       "rho = ||PB||_F^2). eps_N is the max of ||f - W^T phi|| over those "
                       "samples only (not a proof).",
        "made_by": "python tests/data/make_paper_weights.py",
        "scenario": scenario.name,
        "rho": PB2,
        "kappa": design.kappa,
        "eps_N_sampled": fit.eps_N,
        "argmax": fit.argmax,
        "W": [[float(v) for v in row] for row in fit.W],
        "seconds": round(time.perf_counter() - t0, 1),
    }
    path = Path(__file__).with_name("paper_weights.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
