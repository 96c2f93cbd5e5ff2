"""C code generation: a real-time controller library from the verified CasADi functions.

:func:`generate_library` writes a self-contained C99 library for Theorem 1 and/or Theorem 2,
in double or single precision (``real``), optionally with torque limits (``tau_max``), with
plausibility limits on its inputs (``limits``):

- ``<prefix>.h``: the API a control loop calls (``<prefix>_init``, ``_set_weights``,
  ``_torque``, ``_step``, ``_reset``, ``_save``, ``_restore``, ``_status_string``,
  ``_version_number``, ``_design_sha256``; ``<prefix>_status`` is an ``int32_t``), a state
  of numbers and fixed-width integers without pointers or padding, the version (string and
  numbers), the design's SHA-256, the limits, the size of a saved image and the stack each
  call uses;
- ``<prefix>.c``: the one file to compile, the package's ``api.c`` (plain C written once)
  after ``#include "<prefix>_config.h"`` (the prefix macros, the controllers, the status
  texts, the design constants as ``static const`` arrays, the bits of the limits); it
  includes ``<prefix>_kernels.h``, CasADi's ``CodeGenerator`` output for the kernels the API
  calls (per controller ``_law``: torque and adaptation fused, the design's structural zeros
  of ``k`` compiled out; ``_leakage``: (I + hL)⁻¹; ``_update``: the step) made ``static``
  over ``restrict`` pointers (:func:`~flnn_sym.codegen.casadi_text.internal_kernels`), so the
  object exports the API and nothing else. No dynamic allocation, no mutable globals, libm
  only; the finiteness and range checks read the bits, so no compiler flag removes them, a
  fault latches until ``<prefix>_reset``, and ``<prefix>_init`` refuses a build whose
  arithmetic is not IEEE 754 as written;
- ``<prefix>_casadi.c`` / ``.h``: CasADi's output (all five functions per controller
  exported; ``torque`` and ``adaptation`` are the verified functions) for
  ``casadi.external``, made warning-free (:func:`~flnn_sym.codegen.casadi_text.warning_free`);
  not part of the library;
- ``main.c`` with ``<prefix>_plant.c`` / ``.h`` (CasADi: the arm's forward dynamics and the
  trajectory): an example that runs the default scenario's controller at 1 kHz against the
  simulated true arm (RK4) and prints the tracking errors;
- ``test_vectors.c`` and ``test_vectors.csv``: inputs and the Python functions' outputs, and a
  driver that checks the library against them (``make check``; each quantity against its
  own tolerance: 1e-12 in double, the bound :func:`~flnn_sym.codegen.precision.float_tolerance`
  derives in float) and checks the API's answers to wrong input;
- ``Makefile`` (``make lib`` for a cross build), ``CMakeLists.txt`` (``install()`` with an
  exported target and a version file), ``README.md``, ``scenario.toml`` and
  ``manifest.json``.

Every file but CasADi's is a template under ``flnn_sym/codegen/templates/``, filled by one
mechanism (:mod:`flnn_sym.codegen.render`). Every number baked into C is checked to survive
the rounding to ``real`` (:func:`~flnn_sym.codegen.limits.check_baked_constants`).
:func:`compile_library` builds the library with gcc or clang (``subprocess.run``, never a
shell string); :func:`run_test_vectors` and :func:`fixed_step_difference` check the result
against Python. The C step's benchmark, against the same law written by hand in C, is
:func:`benchmarks.c_step.bench_c_step` (and :func:`benchmarks.c_step.bench_m4_step` on a
Cortex-M4F).

Modules: :mod:`~flnn_sym.codegen.names` (prefix, controllers, torque limits),
:mod:`~flnn_sym.codegen.limits` (plausibility limits, constants after rounding),
:mod:`~flnn_sym.codegen.status` (the status table), :mod:`~flnn_sym.codegen.literals`
(numbers as C), :mod:`~flnn_sym.codegen.render` (templates),
:mod:`~flnn_sym.codegen.kernels` (CasADi functions, CodeGenerator, internal kernels),
:mod:`~flnn_sym.codegen.config` (the configuration header),
:mod:`~flnn_sym.codegen.stack` (state, image and stack sizes),
:mod:`~flnn_sym.codegen.sources` (header, API, example, driver, build files),
:mod:`~flnn_sym.codegen.vectors` (test vectors), :mod:`~flnn_sym.codegen.precision`
(rounding-error bounds of the float library), :mod:`~flnn_sym.codegen.library`
(:func:`generate_library`) and :mod:`~flnn_sym.codegen.build` (compile and run).
"""

from .build import (
    CLANG_WARNINGS,
    GCC_WARNINGS,
    SANITIZE_FLAGS,
    STRICT_CFLAGS,
    CompiledLibrary,
    CompileError,
    compile_library,
    fixed_step_difference,
    run_test_vectors,
)
from .casadi_text import REAL_TYPES, internal_kernels
from .config import design_sha256
from .kernels import KernelFunctions, kernel_functions
from .library import generate_library
from .limits import PlausibilityLimits, baked_real, default_limits
from .names import (
    C_KEYWORDS,
    CODEGEN_CONTROLLERS,
    DEFAULT_PREFIX,
    CodegenError,
    validate_c_identifier,
    validate_tau_max,
)
from .precision import float_tolerance, rounding_bound
from .render import TemplateError
from .sources import EXAMPLE_RATE
from .status import LATCHING_STATUSES, STATUS_CODES, STATUS_TABLE, StatusCode
from .vectors import write_test_vectors

__all__ = [
    "CODEGEN_CONTROLLERS",
    "DEFAULT_PREFIX",
    "C_KEYWORDS",
    "REAL_TYPES",
    "STRICT_CFLAGS",
    "GCC_WARNINGS",
    "CLANG_WARNINGS",
    "SANITIZE_FLAGS",
    "EXAMPLE_RATE",
    "STATUS_CODES",
    "STATUS_TABLE",
    "LATCHING_STATUSES",
    "StatusCode",
    "PlausibilityLimits",
    "default_limits",
    "baked_real",
    "CodegenError",
    "CompileError",
    "TemplateError",
    "KernelFunctions",
    "CompiledLibrary",
    "validate_c_identifier",
    "validate_tau_max",
    "kernel_functions",
    "internal_kernels",
    "rounding_bound",
    "float_tolerance",
    "design_sha256",
    "generate_library",
    "write_test_vectors",
    "compile_library",
    "run_test_vectors",
    "fixed_step_difference",
]
