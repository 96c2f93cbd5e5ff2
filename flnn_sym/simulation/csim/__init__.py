"""Compiled closed-loop simulation: the loop's C from CasADi over a BDF integrator in C.

Stage after :mod:`flnn_sym.simulation.closed_loop`, before :mod:`flnn_sym.simulation.simulate`,
which uses it by
default. CVODES through CasADi's plugin costs about 2 µs of overhead per right-hand-side
call; here the whole run is compiled: CasADi generates C for the loop's right-hand side,
its dense Jacobian and its outputs, with the arm p, the disturbance d and the design
constants k as run-time inputs (one library per controller, network and trajectory serves
every design), and ``bdf.c``, a variable-order (1–5), variable-step BDF (the NDF of
Shampine and Reichelt, 1997) written for this package, integrates it over the output grid
in one C call, evaluating the outputs and the divergence test at every sample.

- :mod:`flnn_sym.simulation.csim.build` — the sources, the compiler, the on-disk cache (an unusable
  cache compiles into a temporary directory; leftovers of killed builds are removed).
- :mod:`flnn_sym.simulation.csim.library` — the loaded library (ctypes) and one run of it (a cached
  library that cannot be loaded is evicted and built again).

Robustness: a small ν of Theorem 1 or 2 makes the robustifying term u_c a saturation thinner
than the error tolerance (its Jacobian is of order 1/ν inside it); after a Newton failure the
BDF re-evaluates J at the retried step's predictor and quarters the step (up to 20 times in
one step), so that it integrates Theorem 1 at ν = 1e-8 and Theorem 2 at ν = 1e-7 (default
tolerances) and both at ν = 1e-6 with rtol 1e-6, where it used to give up; CVODES gives up
from ν = 1e-9 (Theorem 1) and 1e-8 (Theorem 2). A run it still gives up on is integrated
again with CVODES by :func:`flnn_sym.simulation.simulate.simulate` (``integrator["fallback"]``).
``tests/test_bdf_stiff.py`` runs ``bdf.c`` on Robertson's kinetics, van der Pol's oscillator
(μ = 1e3) and HIRES against independent references.

Agreement with CVODES (the reference of :mod:`flnn_sym.verify`): both integrators meet the
same local tolerances (rtol, atol), so their trajectories differ by the global errors of
the two methods, not by rounding. The stated tolerance, on the default scenario (rtol 1e-8,
atol 1e-10, 20 s, Theorems 1 and 2), is

- max over both joints and all samples of |e_compiled − e_CVODES| ≤ :data:`AGREEMENT_E_ATOL`
  (1e-6 rad, the bound the bench holds CVODES to against SciPy's LSODA), and
- max over every state s_i and sample of |s_i,compiled − s_i,CVODES| / max_t |s_i,CVODES|
  ≤ :data:`AGREEMENT_STATE_RTOL` (1e-5),

measured by :func:`agreement` (about 3e-8 rad and 3e-7: each integrator is that far from a
run at rtol 1e-11); ``tests/test_csim.py`` checks both, and that an arm 0.1 % off fails them.
"""

from .build import (
    CFLAGS,
    GENERATED,
    PACKAGE_SOURCES,
    STALE_SECONDS,
    STRICT_CFLAGS,
    BuiltLibrary,
    CompilerUnavailable,
    build_library,
    cache_root,
    compiler_command,
    evict,
    library_key,
    model_functions,
    remove_stale_builds,
    state_order,
    write_sources,
)
from .library import (
    AGREEMENT_E_ATOL,
    AGREEMENT_STATE_RTOL,
    COUNTER_NAMES,
    MAX_STEPS,
    METHOD,
    CompiledLoop,
    CompiledRun,
    Status,
    agreement,
    compiled_loop,
)

__all__ = ["CFLAGS", "GENERATED", "PACKAGE_SOURCES", "STALE_SECONDS", "STRICT_CFLAGS",
           "BuiltLibrary", "CompilerUnavailable", "build_library", "cache_root",
           "compiler_command", "evict", "library_key", "model_functions", "remove_stale_builds",
           "state_order", "write_sources", "AGREEMENT_E_ATOL", "AGREEMENT_STATE_RTOL",
           "COUNTER_NAMES", "MAX_STEPS", "METHOD", "CompiledLoop", "CompiledRun", "Status",
           "agreement", "compiled_loop"]
