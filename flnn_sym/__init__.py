"""flnn_sym: the robust FLNN compensating computed-torque controller of Bai, Fang and Ge (2001).

Pipeline stages, each a module that imports only earlier ones:

- :mod:`flnn_sym.checks` — the record of a machine check and the symbolic prover.
- :mod:`flnn_sym.expressions` — safe expressions of time; SymPy → CasADi.
- :mod:`flnn_sym.scenario` — TOML scenarios as validated frozen dataclasses.
- :mod:`flnn_sym.dynamics` — M, C, G from the Lagrangian, proved against Section 4.
- :mod:`flnn_sym.inertia` — certified m and c₀ of eq. (11) by interval arithmetic.
- :mod:`flnn_sym.derive` — runs the stages and writes ``derivations/``.
- :mod:`flnn_sym.cli` — the ``flnn-sym`` command.
"""

from .checks import Check, StageResult
from .dynamics import build_dynamics, model_functions, printed_model, robot_symbols
from .inertia import InertiaBounds, inertia_bounds
from .scenario import (
    RobotParams,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_to_toml,
)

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
]

__version__ = "0.1.0"
