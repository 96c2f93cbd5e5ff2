"""A complete, well-typed certificate file without a verification behind it, for the tests of
how ``check-certificate`` reads and classifies a file (tests/test_recheck.py,
tests/test_fuzz.py): every field the checker reads is there and of its type, so reading
accepts it, and a check of it would refute it (its numbers are placeholders)."""

from __future__ import annotations

import numpy as np

from flnn_sym.certify.recheck_file import _read_certificate, _read_set, _scenario_of
from flnn_sym.scenario import PARAM_NAMES, scenario_to_toml
from flnn_sym.verify.certificate_file import FORMAT


def _entry(theorem: str, neurons: int = 9) -> dict:
    """A certificate object with every field the checker reads, well typed (the values are
    placeholders: reading must accept it, checking would refute it)."""
    eye = np.eye(4).tolist()
    entry = {"theorem": theorem, "name": "paper", "design": "scenario", "kp": 4.0, "kv": 16.0,
             "W": np.zeros((neurons, 2)).tolist(), "P": eye, "Q": eye,
             "F": np.eye(neurons).tolist(), "nu": 0.05, "c0": 1.0, "m": 0.1,
             "lam_min_Q": 1.0, "lam_max_P": 1.0, "lam_min_P": 1.0, "PB_norm": 1.0,
             "lam_max_F_inv": 1.0, "lam_min_F_inv": 1.0, "lam": 0.5, "delta": 1.0,
             "x_bound": 2.0, "W_tilde_bound": 2.0, "applies": True, "verdict": "proved"}
    if theorem == "thm1":
        entry.update({"eps_N": 80.0, "kappa": 0.1, "gamma": 1.0,
                      "eps_N_argmax": {"value": 80.0, "t": 1.0, "e": [0.1, 0.2],
                                       "de": [0.3, 0.4], "arm": {"m1": 0.5, "m2": 2.0},
                                       "d": [0.0, 1.0], "source": "sobol"},
                      "status": {"eps_N": {"status": "sampled", "arms": "box"}}})
    else:
        entry.update({"eta": [1.0, 2.0, 3.0], "Delta": [0.0] * 5,
                      "Gamma": (5 * np.eye(5)).tolist(), "kappa1": 0.1, "kappa2": 0.1,
                      "lam_max_Gamma_inv": 0.2, "lam_min_Gamma_inv": 0.2,
                      "Delta_tilde_bound": 3.0,
                      "status": {"eta": {"status": "proved", "global": True, "arms": "true"}}})
    return entry


def complete_document(scenario) -> dict:
    """The file: the scenario and one certificate object of each theorem, each with its S."""
    box = scenario.uncertainty
    arm = {"kind": "box", "names": list(PARAM_NAMES), "lower": list(box.lower()),
           "upper": list(box.upper())}
    disturbance = [[0.0, 1.0], [0.0, 1.0]]
    thm1, thm2 = _entry("thm1", scenario.flnn.neurons), _entry("thm2", scenario.flnn.neurons)
    thm1.update({"claim": "comparison bound on [0, T]",
                 "S": {"x": {"kind": "box", "half_widths": list(scenario.verify.x_box)},
                       "arm": dict(arm), "disturbance": disturbance,
                       "time": {"kind": "[0, T]", "t_final": 20.0}}})
    thm2.update({"claim": "ultimate bound",
                 "S": {"x": {"kind": "every x"}, "arm": dict(arm), "disturbance": disturbance,
                       "time": {"kind": "t >= 0"}}})
    return {"format": FORMAT, "scenario_toml": scenario_to_toml(scenario),
            "certificates": [thm1, thm2]}


def read_fields(doc: dict, neurons: int = 9) -> list[dict]:
    """What check_certificate reads before any check runs: the scenario, each object's S,
    each object."""
    scenario, _ = _scenario_of(doc, None)
    for i, c in enumerate(doc["certificates"]):
        _read_set(c, f"certificates[{i}].", scenario)
    return [_read_certificate(c, i, neurons) for i, c in enumerate(doc["certificates"])]
