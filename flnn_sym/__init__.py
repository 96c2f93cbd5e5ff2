"""flnn_sym: the robust FLNN compensating computed-torque controller of Bai, Fang and Ge (2001).

Pipeline stages, each a module that imports only earlier ones:

- :mod:`flnn_sym.caches` — the one cache policy: registered caches, read-only arrays.
- :mod:`flnn_sym.progress` — progress bars and lines of the long computations.
- :mod:`flnn_sym.derivation.checks` — the record of a machine check and the symbolic prover.
- :mod:`flnn_sym.expressions` — safe expressions of time; SymPy → CasADi.
- :mod:`flnn_sym.scenario` — TOML scenarios as validated frozen dataclasses.
- :mod:`flnn_sym.model.paper` — M, C, G from the Lagrangian, proved against Section 4.
- :mod:`flnn_sym.certify.inertia` — certified m and c₀ of eq. (11) by interval arithmetic.
- :mod:`flnn_sym.design.lyapunov_design` — the numeric A, B and P of AᵀP + PA = −Q.
- :mod:`flnn_sym.design.error_system` — (3), (5), (9) proved; the checks of P.
- :mod:`flnn_sym.derivation.lyapunov` — Theorem 1's chain (13)–(20) and the completed Theorem 2.
- :mod:`flnn_sym.derivation.derive` — runs the symbolic stages and writes ``derivations/``.
- :mod:`flnn_sym.trajectory` — q_d(t), τ_d(t) and their derivatives as CasADi functions.
- :mod:`flnn_sym.design.flnn` — the network of (6): input p, sigmoid or RBF φ.
- :mod:`flnn_sym.design.controller` — ct, nn, thm1, thm2 as CasADi functions; the closed loop.
- :mod:`flnn_sym.design.theorem` — the Theorem type (thm1, thm2) of certificates and verification.
- :mod:`flnn_sym.simulation.closed_loop` — the closed loop as a value; its one CVODES integrator
builder.
- :mod:`flnn_sym.simulation.csim` — the closed loop compiled: CasADi's C over a BDF integrator in C.
- :mod:`flnn_sym.simulation.simulate` — closed-loop runs (compiled, or CVODES), batches, figures
(Section 4).
- :mod:`flnn_sym.certify` — the samples of S, the fits of W, ε_N and η, the certificates'
constants of (18), their tightening and closure; proved η, c₀, m; the file's re-check.
- :mod:`flnn_sym.verify` — the checks of the bound along simulated runs, Monte Carlo.
- :mod:`flnn_sym.proof` — ε_N by branch and bound; sealed proof stores; the libm check.
- :mod:`flnn_sym.codegen` — the controller as a C99 library (CasADi CodeGenerator).
- :mod:`flnn_sym.sil` — the generated C against MuJoCo's simulation of the arm.
- :mod:`flnn_sym.bench` — speed against baselines run in the same process.
- :mod:`flnn_sym.derivation.document`, :mod:`flnn_sym.report.build` — the report, Markdown and HTML.
- :mod:`flnn_sym.cli` — the ``flnn-sym`` command.

The names below are re-exported lazily (PEP 562): ``import flnn_sym`` loads none of the
stages, so ``flnn-sym --help`` does not pay for CasADi, SymPy or python-control; a name's
module is imported on first access.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Check": "derivation.checks",
    "StageResult": "derivation.checks",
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
