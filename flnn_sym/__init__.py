"""flnn_sym: the robust FLNN compensating computed-torque controller of Bai, Fang and Ge (2001).

Folders by stage, each importing only earlier ones:

- :mod:`flnn_sym.scenario` — TOML scenarios as validated frozen dataclasses;
  :mod:`flnn_sym.expressions` (safe expressions of time, SymPy → CasADi) and
  :mod:`flnn_sym.trajectory` (q_d(t), τ_d(t) as CasADi functions) beside it.
- :mod:`flnn_sym.model` — the robot model interface and its sources (the paper's arm).
- :mod:`flnn_sym.derivation` — machine checks, the document model, the Lyapunov analysis of
  (13)–(31), ``flnn-sym derive``.
- :mod:`flnn_sym.design` — the error system (3), (5), (9), A, B, P, the network of (6), the
  four control laws, the Theorem type.
- :mod:`flnn_sym.simulation` — the closed loop as a value, compiled (``csim``) or CVODES;
  runs, batches, figures (Section 4).
- :mod:`flnn_sym.proof` — outward-rounded intervals, exact arithmetic, ε_N by branch and
  bound, sealed proof stores, the libm check.
- :mod:`flnn_sym.certify` — m and c₀ of (11), η of (23), the certificates of (18), the
  re-check of a certificate file.
- :mod:`flnn_sym.verify` — the checks of the bound along simulated runs, Monte Carlo.
- :mod:`flnn_sym.tune` — certified design and its stored runs.
- :mod:`flnn_sym.codegen` — the controller as a C99 library (CasADi CodeGenerator).
- :mod:`flnn_sym.sil` — the generated C against MuJoCo's simulation of the arm.
- :mod:`flnn_sym.report` — every stage on one scenario, written up as one report.
- :mod:`flnn_sym.cli` — the ``flnn-sym`` command; :mod:`flnn_sym.caches`,
  :mod:`flnn_sym.files`, :mod:`flnn_sym.progress` — cache policy, atomic output, progress.

The benchmarks of ``flnn-sym bench`` live beside the package in ``benchmarks/``
(:mod:`flnn_sym.benchmarks` finds them); the maintainer's ship commands in ``tools/``.

The names below are re-exported lazily (PEP 562): ``import flnn_sym`` loads none of the
stages, so ``flnn-sym --help`` does not pay for CasADi, SymPy or python-control; a name's
module is imported on first access.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Check": "derivation.checks",
    "StageResult": "derivation.document",
    "clear_caches": "caches",
    "RobotParams": "scenario",
    "Scenario": "scenario",
    "ScenarioError": "scenario",
    "load_scenario": "scenario",
    "scenario_to_toml": "scenario",
    "robot_symbols": "model.paper",
    "build_dynamics": "model.paper",
    "printed_model": "model.paper",
    "model_functions": "model.paper",
    "InertiaBounds": "certify.inertia",
    "inertia_bounds": "certify.inertia",
    "CONTROLLERS": "design.controller",
    "controller_design": "design.controller",
    "controller_functions": "design.controller",
    "SimulationError": "simulation.simulate",
}

__all__ = list(_EXPORTS)

__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """Import the stage that defines ``name`` on first access (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'flnn_sym' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, with the lazy re-exports."""
    return sorted(set(globals()) | set(__all__))
