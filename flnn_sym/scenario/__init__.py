"""Scenario files: every number of a run, loaded from TOML into validated frozen dataclasses.

A scenario holds the true arm, the nominal arm of (4), the uncertainty box the designer
knows, the gains, the desired trajectory and disturbance, the FLNN, the constants of
Theorems 1 and 2 and the simulation settings. The package ships the default ``paper``
scenario (the paper's Section 4, docs/paper.md); :func:`load_scenario` reads it when no file
is given and :func:`scenario_to_toml` writes any scenario back as TOML.

Every field is validated on load. A violation raises :class:`ScenarioError`, whose message
is one line naming the field and the rule; the command line turns it into exit code 2.

This package's ``__init__`` is its public API: import every name from ``flnn_sym.scenario``.
Its modules, each importing only those above it:

- :mod:`~flnn_sym.scenario.limits` — :class:`ScenarioError` and the limits of every number.
- :mod:`~flnn_sym.scenario.schema` — the frozen dataclasses, :data:`PARAM_NAMES`.
- :mod:`~flnn_sym.scenario.lyapunov_rule` — the rule on the gains and Q
  (:func:`check_lyapunov`), A of (9) and the exact Lyapunov residual.
- :mod:`~flnn_sym.scenario.fields` — the validators of single fields.
- :mod:`~flnn_sym.scenario.run` — the rules of a run's settings (:func:`check_simulation`).
- :mod:`~flnn_sym.scenario.sections` — the parsers of the sections.
- :mod:`~flnn_sym.scenario.parse` — :func:`parse_scenario`, :func:`load_scenario`,
  :func:`scenario_from_toml`.
- :mod:`~flnn_sym.scenario.write` — :func:`scenario_to_toml`.

Importing it loads NumPy only: SciPy (the Lyapunov solve), SymPy and CasADi (the
expressions of t and the trajectory check) are imported when a scenario is first parsed.
"""

from __future__ import annotations

from .limits import (
    MAX_ATOL,
    MAX_FILE_BYTES,
    MAX_MAGNITUDE,
    MAX_NESTING,
    MAX_RUN_BYTES,
    MAX_SAMPLES,
    MAX_T_FINAL,
    MIN_ATOL,
    MIN_DT,
    RATE_RANGE,
    ROBOT_RANGE,
    RTOL_RANGE,
    SIL_INTEGRATORS,
    SIL_TIMESTEP_RANGE,
    SPD_EIGENVALUE_MIN,
    TRAJECTORY_CHECK_TIMES,
    ScenarioError,
)
from .lyapunov_rule import (
    GAIN_CONDITION_MAX,
    LYAP_RTOL,
    LYAPUNOV_CONDITION_MAX,
    check_lyapunov,
    gain_condition,
    lyapunov_gate_residual,
    lyapunov_residual,
    state_matrices,
    state_matrix,
)
from .parse import (
    PACKAGED,
    default_scenario_path,
    load_scenario,
    packaged_scenario_path,
    parse_scenario,
    scenario_from_toml,
)
from .run import check_simulation, run_bytes
from .schema import (
    PARAM_NAMES,
    ActuatorConfig,
    DeploymentConfig,
    FLNNConfig,
    Gains,
    InitialError,
    Matrix,
    ParamRange,
    RobotParams,
    RobotSource,
    Scenario,
    SilConfig,
    SimulationConfig,
    Theorem1Config,
    Theorem2Config,
    Trajectory,
    UncertaintyBox,
    VerifyConfig,
)
from .write import scenario_to_toml

__all__ = [
    "scenario_from_toml",
    "ScenarioError",
    "RobotParams",
    "RobotSource",
    "ParamRange",
    "UncertaintyBox",
    "Gains",
    "Trajectory",
    "InitialError",
    "FLNNConfig",
    "Theorem1Config",
    "Theorem2Config",
    "SimulationConfig",
    "VerifyConfig",
    "ActuatorConfig",
    "DeploymentConfig",
    "SilConfig",
    "SIL_INTEGRATORS",
    "SIL_TIMESTEP_RANGE",
    "Scenario",
    "Matrix",
    "PARAM_NAMES",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "MAX_MAGNITUDE",
    "ROBOT_RANGE",
    "MAX_T_FINAL",
    "MIN_DT",
    "MAX_SAMPLES",
    "MIN_ATOL",
    "MAX_ATOL",
    "RTOL_RANGE",
    "RATE_RANGE",
    "GAIN_CONDITION_MAX",
    "SPD_EIGENVALUE_MIN",
    "LYAPUNOV_CONDITION_MAX",
    "LYAP_RTOL",
    "MAX_RUN_BYTES",
    "TRAJECTORY_CHECK_TIMES",
    "gain_condition",
    "state_matrices",
    "state_matrix",
    "lyapunov_residual",
    "lyapunov_gate_residual",
    "check_lyapunov",
    "run_bytes",
    "check_simulation",
    "load_scenario",
    "parse_scenario",
    "scenario_to_toml",
    "default_scenario_path",
    "PACKAGED",
    "packaged_scenario_path",
]
