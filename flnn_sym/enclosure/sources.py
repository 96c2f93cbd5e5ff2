"""Everything the enclosure takes from the rest of flnn_sym, imported in one place.

The closed loop (its CasADi right-hand side and outputs), the scenario and design, the
outward-rounded interval arithmetic and its libm check, the C compiler and the progress
reporting. The other modules of :mod:`flnn_sym.enclosure` import these names from here only.
"""

from __future__ import annotations

from ..caches import disk_cache_location
from ..certify.eta_bound import common_period
from ..design.controller import CONTROLLERS, ControllerDesign, controller_design, initial_state
from ..files import write_bytes, write_json, write_text
from ..progress import Progress, quiet_log, reporting
from ..proof.intervals import LIBM_ABS, LIBM_MAX_ARG, LIBM_REL, TINY, Interval, up
from ..proof.libm import check_functions
from ..scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_toml,
    scenario_to_toml,
)
from ..simulation.closed_loop import ClosedLoop
from ..simulation.csim.build import (
    CFLAGS,
    CompilerUnavailable,
    compiler_command,
    library_key,
    owner_tag,
)
from ..simulation.simulate import simulate
from ..trajectory import trajectory_expressions

__all__ = [
    "CFLAGS",
    "CONTROLLERS",
    "ClosedLoop",
    "CompilerUnavailable",
    "ControllerDesign",
    "Interval",
    "LIBM_ABS",
    "LIBM_MAX_ARG",
    "LIBM_REL",
    "Progress",
    "Scenario",
    "ScenarioError",
    "TINY",
    "check_functions",
    "common_period",
    "compiler_command",
    "controller_design",
    "disk_cache_location",
    "initial_state",
    "library_key",
    "load_scenario",
    "owner_tag",
    "quiet_log",
    "reporting",
    "scenario_from_toml",
    "scenario_to_toml",
    "simulate",
    "trajectory_expressions",
    "up",
    "write_bytes",
    "write_json",
    "write_text",
]
