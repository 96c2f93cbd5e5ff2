"""flnn_sym: the robust FLNN compensating computed-torque controller of Bai, Fang and Ge (2001).

Pipeline stages, each a module that imports only earlier ones:

- :mod:`flnn_sym.checks` — the record of a machine check and the symbolic prover.
- :mod:`flnn_sym.expressions` — safe expressions of time; SymPy → CasADi.
- :mod:`flnn_sym.scenario` — TOML scenarios as validated frozen dataclasses.
- :mod:`flnn_sym.dynamics` — M, C, G from the Lagrangian, proved against Section 4.
- :mod:`flnn_sym.inertia` — certified m and c₀ of eq. (11) by interval arithmetic.
- :mod:`flnn_sym.error_system` — (3), (5), (9); A, B and P of AᵀP + PA = −Q.
- :mod:`flnn_sym.lyapunov` — Theorem 1's chain (13)–(20) and the completed Theorem 2.
- :mod:`flnn_sym.derive` — runs the symbolic stages and writes ``derivations/``.
- :mod:`flnn_sym.trajectory` — q_d(t), τ_d(t) and their derivatives as CasADi functions.
- :mod:`flnn_sym.flnn` — the network of (6): input p, sigmoid or RBF φ.
- :mod:`flnn_sym.controller` — ct, nn, thm1, thm2 as CasADi functions; the closed loop.
- :mod:`flnn_sym.theorem` — the Theorem type (thm1, thm2) of certificates and verification.
- :mod:`flnn_sym.closed_loop` — the closed loop as a value; its one CVODES integrator builder.
- :mod:`flnn_sym.simulate` — CVODES closed-loop runs, batches, figures (Section 4).
- :mod:`flnn_sym.certificate` — ideal weights W, ε_N, η and the constants of (18).
- :mod:`flnn_sym.verify` — the checks of the bound along simulated runs, Monte Carlo.
- :mod:`flnn_sym.codegen` — the controller as a C99 library (CasADi CodeGenerator).
- :mod:`flnn_sym.bench` — speed against baselines run in the same process.
- :mod:`flnn_sym.document`, :mod:`flnn_sym.report` — the report, Markdown and HTML.
- :mod:`flnn_sym.cli` — the ``flnn-sym`` command.
"""

from .checks import Check, StageResult
from .controller import CONTROLLERS, controller_design, controller_functions
from .dynamics import build_dynamics, model_functions, printed_model, robot_symbols
from .inertia import InertiaBounds, inertia_bounds
from .scenario import (
    RobotParams,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_to_toml,
)
from .simulate import SimulationError

__all__ = [
    "Check",
    "StageResult",
    "RobotParams",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "scenario_to_toml",
    "robot_symbols",
    "build_dynamics",
    "printed_model",
    "model_functions",
    "InertiaBounds",
    "inertia_bounds",
    "CONTROLLERS",
    "controller_design",
    "controller_functions",
    "SimulationError",
]

__version__ = "0.1.0"
