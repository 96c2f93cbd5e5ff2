"""C code generation: a real-time controller library from the verified CasADi functions.

:func:`generate_library` writes a self-contained C99 library for Theorem 1 and/or Theorem 2:

- ``<prefix>_casadi.c`` / ``.h``: written by CasADi's ``CodeGenerator`` from the same
  ``casadi.Function`` objects that :mod:`flnn_sym.controller` builds and the derivation
  verifies. Per controller: ``<prefix>_<c>_torque`` and ``<prefix>_<c>_adaptation`` (the
  verified functions, generic in the constants ``k``), ``<prefix>_<c>_law`` (both fused,
  common subexpressions shared, the design's structural zeros of ``k`` compiled out),
  ``<prefix>_<c>_leakage`` ((I + hL)⁻¹ of the adaptation step, L from CasADi's AD of the
  adaptation law) and ``<prefix>_<c>_update`` (the step itself);
- ``<prefix>.h`` / ``<prefix>.c``: the API a control loop calls (``<prefix>_init``,
  ``<prefix>_torque``, ``<prefix>_step``): a state struct, no dynamic allocation, no mutable
  globals, libm only. ``<prefix>.c`` is the package's ``api.c``, plain C written once, over
  ``<prefix>_config.h``: the prefix macros, the controllers, the status texts, the design
  constants as ``static const`` arrays, the version and a SHA-256 of the constants;
- ``main.c`` with ``<prefix>_plant.c`` / ``.h`` (CasADi: the arm's forward dynamics and the
  trajectory): an example that runs the default scenario's controller at 1 kHz against the
  simulated true arm (RK4) and prints the tracking errors;
- ``test_vectors.c`` and ``test_vectors.csv``: inputs and the Python functions' outputs, and a
  driver that checks the library against them (``make check``);
- ``Makefile``, ``CMakeLists.txt``, ``README.md``, ``scenario.toml`` and ``manifest.json``.

Every file but CasADi's is a template under ``flnn_sym/codegen/templates/``, filled by one
mechanism (:mod:`flnn_sym.codegen.render`). :func:`compile_library` builds the library with
gcc (``subprocess.run``, never a shell string); :func:`run_test_vectors` and
:func:`fixed_step_difference` check the result against Python. The C step's benchmark is
:func:`flnn_sym.bench.bench_c_step`.

Modules: :mod:`~flnn_sym.codegen.names` (prefix and controllers),
:mod:`~flnn_sym.codegen.status` (the status table), :mod:`~flnn_sym.codegen.literals`
(numbers as C), :mod:`~flnn_sym.codegen.render` (templates),
:mod:`~flnn_sym.codegen.kernels` (CasADi functions and CodeGenerator),
:mod:`~flnn_sym.codegen.config` (the configuration header),
:mod:`~flnn_sym.codegen.sources` (header, API, example, driver, build files),
:mod:`~flnn_sym.codegen.vectors` (test vectors), :mod:`~flnn_sym.codegen.library`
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
from .kernels import KernelFunctions, kernel_functions
from .library import generate_library
from .names import (
    C_KEYWORDS,
    CODEGEN_CONTROLLERS,
    DEFAULT_PREFIX,
    CodegenError,
    validate_c_identifier,
)
from .render import TemplateError
from .sources import EXAMPLE_RATE
from .status import STATUS_CODES, STATUS_TABLE, StatusCode
from .vectors import write_test_vectors

__all__ = [
    "CODEGEN_CONTROLLERS",
    "DEFAULT_PREFIX",
    "C_KEYWORDS",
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
    "kernel_functions",
    "design_sha256",
    "generate_library",
    "write_test_vectors",
    "compile_library",
    "run_test_vectors",
    "fixed_step_difference",
]
