"""C code generation: a real-time controller library from the verified CasADi functions.

:func:`generate_library` writes a self-contained C99 library for Theorem 1 and/or Theorem 2,
in double or single precision (``real``), optionally with torque limits (``tau_max``):

- ``<prefix>.h``: the API a control loop calls (``<prefix>_init``, ``<prefix>_set_weights``,
  ``<prefix>_torque``, ``<prefix>_step``, ``<prefix>_status_string``; ``<prefix>_status``
  returns, a state of numbers and fixed-width integers without pointers), the version and
  the design's SHA-256;
- ``<prefix>.c``: the one file to compile, the package's ``api.c`` (plain C written once)
  after ``#include "<prefix>_config.h"`` (the prefix macros, the controllers, the status
  texts, the design constants as ``static const`` arrays); it includes
  ``<prefix>_kernels.h``, CasADi's ``CodeGenerator`` output for the kernels the API calls
  (per controller ``_law``: torque and adaptation fused, the design's structural zeros of
  ``k`` compiled out; ``_leakage``: (I + hL)⁻¹; ``_update``: the step) made ``static`` over
  ``restrict`` pointers (:func:`~flnn_sym.codegen.kernels.internal_kernels`), so the object
  exports the API and nothing else. No dynamic allocation, no mutable globals, libm only;
  the finiteness and range checks read the bits, so no compiler flag removes them;
- ``<prefix>_casadi.c`` / ``.h``: CasADi's output as CasADi wrote it, all five functions per
  controller exported (``torque`` and ``adaptation`` are the verified functions), for
  ``casadi.external``; not part of the library;
- ``main.c`` with ``<prefix>_plant.c`` / ``.h`` (CasADi: the arm's forward dynamics and the
  trajectory): an example that runs the default scenario's controller at 1 kHz against the
  simulated true arm (RK4) and prints the tracking errors;
- ``test_vectors.c`` and ``test_vectors.csv``: inputs and the Python functions' outputs, and a
  driver that checks the library against them (``make check``; in float against the
  tolerance :func:`~flnn_sym.codegen.precision.float_tolerance` derives);
- ``Makefile`` (``make lib`` for a cross build), ``CMakeLists.txt`` (``install()`` with an
  exported target), ``README.md``, ``scenario.toml`` and ``manifest.json``.

Every file but CasADi's is a template under ``flnn_sym/codegen/templates/``, filled by one
mechanism (:mod:`flnn_sym.codegen.render`). :func:`compile_library` builds the library with
gcc or clang (``subprocess.run``, never a shell string); :func:`run_test_vectors` and
:func:`fixed_step_difference` check the result against Python. The C step's benchmark,
against the same law written by hand in C, is :func:`flnn_sym.bench.bench_c_step`.

Modules: :mod:`~flnn_sym.codegen.names` (prefix, controllers, torque limits),
:mod:`~flnn_sym.codegen.status` (the status table), :mod:`~flnn_sym.codegen.literals`
(numbers as C), :mod:`~flnn_sym.codegen.render` (templates),
:mod:`~flnn_sym.codegen.kernels` (CasADi functions, CodeGenerator, internal kernels),
:mod:`~flnn_sym.codegen.config` (the configuration header),
:mod:`~flnn_sym.codegen.sources` (header, API, example, driver, build files),
:mod:`~flnn_sym.codegen.vectors` (test vectors), :mod:`~flnn_sym.codegen.precision`
(rounding-error bounds of the float library), :mod:`~flnn_sym.codegen.library`
(:func:`generate_library`) and :mod:`~flnn_sym.codegen.build` (compile and run).
"""

from .build import (
    SANITIZE_FLAGS,
    STRICT_CFLAGS,
    CompiledLibrary,
    CompileError,
    compile_library,
    fixed_step_difference,
    run_test_vectors,
)
from .config import design_sha256
from .kernels import REAL_TYPES, KernelFunctions, internal_kernels, kernel_functions
from .library import generate_library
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
from .status import STATUS_CODES, STATUS_TABLE, StatusCode
from .vectors import write_test_vectors

__all__ = [
    "CODEGEN_CONTROLLERS",
    "DEFAULT_PREFIX",
    "C_KEYWORDS",
    "REAL_TYPES",
    "STRICT_CFLAGS",
    "SANITIZE_FLAGS",
    "EXAMPLE_RATE",
    "STATUS_CODES",
    "STATUS_TABLE",
    "StatusCode",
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
