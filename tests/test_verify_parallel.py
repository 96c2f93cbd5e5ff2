"""Tests of flnn_sym/verify/parallel.py: the second process returns what this one computes,
bit for bit, hands back each task's log lines in order, re-raises a task's exception and
reports a process that died."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from flnn_sym.certify.samples import sample_set
from flnn_sym.design.controller import controller_design
from flnn_sym.verify.parallel import SecondProcess, SecondProcessError


def _logs_then_returns(*, n: int, log=print) -> int:
    for i in range(n):
        log(f"line {i}")
    print("a stray print must not reach the results")
    return os.getpid()


def _raises(*, message: str) -> None:
    raise ValueError(message)


def _dies() -> None:
    os._exit(3)


@pytest.mark.slow
def test_second_process_computes_the_same_numbers(paper_scenario, paper_bounds):
    """S sampled and evaluated in the second process equals S computed here, to the bit;
    log lines come back in order, and a failing task raises its own exception here."""
    small = replace(paper_scenario, verify=replace(paper_scenario.verify, samples=256))
    design = controller_design(small)
    here = sample_set(small, design)
    lines: list = []
    with SecondProcess([(sample_set, {"scenario": small, "design": design}),
                        (_logs_then_returns, {"n": 3}),
                        (_raises, {"message": "no such field"})]) as second:
        there = second.result(second.pending[0])
        pid = second.result(second.pending[1], log=lines.append)
        with pytest.raises(ValueError, match="no such field"):
            second.result(second.pending[2])
    for name in ("t", "x", "p", "source", "phi", "f"):
        assert np.array_equal(getattr(here, name), getattr(there, name)), name
    assert lines == ["line 0", "line 1", "line 2"]
    assert pid != os.getpid()


def _here(*, value: int, log=print) -> tuple:
    log("computed")
    return value, os.getpid()


@pytest.mark.fast
def test_a_second_process_that_dies_is_reported():
    """A process that exits without a result is an error naming its exit code, not a hang;
    by default the tasks it did not finish are computed in this process instead."""
    with SecondProcess([(_dies, {})]) as second, \
            pytest.raises(SecondProcessError, match="exit code 3"):
        second.result(second.pending[0], here=False)
    lines: list = []
    with SecondProcess([(_dies, {}), (_here, {"value": 5})]) as second:
        assert second.result(second.pending[1], log=lines.append) == (5, os.getpid())
    assert "exit code 3" in lines[0] and "computing it in this process" in lines[0]
    assert lines[1:] == ["computed"]
