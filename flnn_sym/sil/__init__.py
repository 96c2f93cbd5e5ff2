"""Software in the loop: the generated C controller against an independent physics engine.

``flnn-sym sil`` runs the C library that ``flnn-sym codegen`` writes, loaded in this process,
at the controller's sample rate against MuJoCo's simulation of the scenario's arm, with the
unmodelled effects of the scenario's ``[sil]`` section (viscous damping, Coulomb friction,
armature, seeded sensor noise, a measurement delay of k samples, drive saturation), each off
by default. With every effect off the simulated arm is checked against the derived model
(M, C q̇ + G and G at random states) and the run against the library's own sampled loop at
the same rate. MuJoCo is an optional dependency (``pip install 'flnn_sym[sil]'``).

Modules, in the order a run uses them:

- :mod:`~flnn_sym.sil.config`: MuJoCo's availability, the run's timing, the errors;
- :mod:`~flnn_sym.sil.plant`: the arm's model source (an MJCF from the parameters; a URDF
  slots in), the effects and drives added with ``MjSpec``, the check against the model;
- :mod:`~flnn_sym.sil.binding`: the library built as ``codegen`` writes it and loaded with
  ctypes, through its public functions and status codes;
- :mod:`~flnn_sym.sil.loop`: the sampled loop, the library's own sampled loop, their
  comparison;
- :mod:`~flnn_sym.sil.run`: :func:`sil`, the whole run as one call;
- :mod:`~flnn_sym.sil.sweep`: one effect over a grid, on a pool or on Dask;
- :mod:`~flnn_sym.sil.output`: the files of a run;
- :mod:`~flnn_sym.sil.section`: the report's section "Against an independent physics
  engine";
- :mod:`~flnn_sym.sil.command`: the options and the run of ``flnn-sym sil``.

Nothing here imports MuJoCo at import time: :func:`~flnn_sym.sil.config.require_mujoco`
does, when a run starts, and says how to install it where it is missing.
"""

from .binding import (
    SIL_CFLAGS,
    BuiltLibrary,
    ControllerInstance,
    ControllerLibrary,
    build_controller_library,
    load_library_bytes,
)
from .command import SIL_DESCRIPTION, add_sil_arguments, run_sil_command
from .config import (
    INSTALL_HINT,
    MAX_PHYSICS_STEPS,
    LoopTiming,
    SilError,
    SilUnavailable,
    loop_timing,
    require_mujoco,
)
from .loop import AGREEMENT_RTOL, SilRun, compare_runs, late_mask, own_sampled_loop, run_loop
from .output import CSV_COLUMNS, trajectory_csv, write_sil
from .plant import (
    INERTIA_FLOOR_MINIMUM,
    INERTIA_FLOOR_RELATIVE,
    PLANT_RTOL,
    ArmSource,
    Plant,
    PlantCheck,
    arm_source,
    build_plant,
    check_plant,
    link_inertias,
    two_link_mjcf,
)
from .run import (
    BENCH_TARGET_S,
    GENERATOR,
    SIL_CONTROLLERS,
    SilResult,
    bench_loop,
    effects_on,
    sil,
    with_sil,
)
from .section import sil_section
from .sweep import (
    NOISE_VELOCITY_RATIO,
    SWEEPS,
    SweepAxis,
    SweepContext,
    SweepPoint,
    SweepResult,
    apply_effect,
    sweep,
    sweep_markdown,
    sweep_task,
    sweep_values,
    write_sweep,
)

__all__ = [
    "INSTALL_HINT", "MAX_PHYSICS_STEPS", "SilError", "SilUnavailable", "LoopTiming",
    "require_mujoco", "loop_timing",
    "INERTIA_FLOOR_RELATIVE", "INERTIA_FLOOR_MINIMUM", "PLANT_RTOL", "ArmSource", "Plant",
    "PlantCheck", "link_inertias", "two_link_mjcf", "arm_source", "build_plant", "check_plant",
    "SIL_CFLAGS", "BuiltLibrary", "ControllerLibrary", "ControllerInstance",
    "build_controller_library", "load_library_bytes",
    "AGREEMENT_RTOL", "SilRun", "late_mask", "run_loop", "own_sampled_loop", "compare_runs",
    "SIL_CONTROLLERS", "GENERATOR", "BENCH_TARGET_S", "SilResult", "effects_on", "with_sil",
    "sil", "bench_loop",
    "NOISE_VELOCITY_RATIO", "SweepAxis", "SWEEPS", "SweepPoint", "SweepContext", "SweepResult",
    "sweep_values", "apply_effect", "sweep_task", "sweep", "sweep_markdown", "write_sweep",
    "CSV_COLUMNS", "trajectory_csv", "write_sil",
    "sil_section",
    "SIL_DESCRIPTION", "add_sil_arguments", "run_sil_command",
]
