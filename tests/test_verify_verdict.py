"""Tests of flnn_sym/verify/verdict.py and of the Theorem type (flnn_sym/design/theorem.py) through
the verify records: how parts combine, the exit code, the JSON form of a check."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flnn_sym import verify as V
from flnn_sym.design.theorem import THEOREMS, Theorem
from flnn_sym.verify.verdict import jsonable, worst_status

pytestmark = pytest.mark.fast


def test_a_sampled_part_never_becomes_a_proof():
    assert V.combine([("samples", V.SAMPLED, False)]) == V.SAMPLED
    assert V.combine([("samples", V.PROVED, False)]) == V.SAMPLED
    assert V.combine([("samples", V.SAMPLED, False), ("proof", V.PROVED, True)]) == V.PROVED
    assert V.combine([V.Part("samples", V.VIOLATED, False),
                      V.Part("proof", V.PROVED, True)]) == V.VIOLATED
    assert V.combine([("a", V.INCONCLUSIVE, False), ("b", V.SAMPLED, False)]) == V.INCONCLUSIVE
    assert V.combine([("a", V.INCONCLUSIVE, False), ("b", V.PROVED, True)]) == V.PROVED


def test_exit_code_and_worst_status():
    assert V.exit_code([]) == 0
    assert V.exit_code([V.PROVED, V.SAMPLED]) == 0
    assert V.exit_code([V.SAMPLED, V.INCONCLUSIVE]) == 3
    assert V.exit_code([V.INCONCLUSIVE, V.VIOLATED, V.PROVED]) == 1
    assert worst_status([V.PROVED, V.SAMPLED]) == V.SAMPLED
    assert worst_status([V.VIOLATED, V.INCONCLUSIVE]) == V.VIOLATED
    assert worst_status([]) == V.PROVED


def test_check_result_as_dict_names_the_check_and_its_parts():
    result = V.CheckResult("chain.17_19", V.PROVED, "exact",
                           worst={"margin": np.float64(0.5), "x": np.array([1.0, np.inf])},
                           parts=(V.Part("eigenvalue conditions", V.PROVED, True),))
    d = result.as_dict()
    assert (d["id"], d["check"], d["equation"], d["status"]) == ("chain.17_19", 2, "(19)",
                                                                 "proved")
    assert d["statement"] == "(17) <= −λV + δ"
    assert d["worst"] == {"margin": 0.5, "x": [1.0, None]}       # non-finite → null
    assert d["parts"] == [{"what": "eigenvalue conditions", "status": "proved",
                           "decisive": True}]
    assert result.check == 2
    json.dumps(d, allow_nan=False)


def test_theorem_is_typed_and_round_trips_through_json():
    assert THEOREMS == (Theorem.THM1, Theorem.THM2)
    assert Theorem("thm2") is Theorem.THM2 and Theorem.THM1 == "thm1"
    assert f"{Theorem.THM1}" == "thm1" and str(Theorem.THM2) == "thm2"
    data = jsonable({Theorem.THM1: {"theorem": Theorem.THM2, "x": math.inf}})
    text = json.dumps(data, allow_nan=False)
    assert text == '{"thm1": {"theorem": "thm2", "x": null}}'
    back = json.loads(text)
    assert Theorem(back["thm1"]["theorem"]) is Theorem.THM2
    assert {Theorem(k) for k in back} == {Theorem.THM1}
    with pytest.raises(ValueError):
        Theorem("thm3")


def test_certificates_carry_the_theorem_type():
    from flnn_sym.certify.certificates import Theorem1Certificate, Theorem2Certificate

    assert Theorem1Certificate.theorem is Theorem.THM1
    assert Theorem2Certificate.theorem is Theorem.THM2
