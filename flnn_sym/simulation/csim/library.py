"""A compiled closed loop loaded with ctypes, and one run of it.

:func:`compiled_loop` returns the :class:`CompiledLoop` of a :class:`ClosedLoop` (built or
read from the disk cache by :mod:`flnn_sym.simulation.csim.build`, then kept in memory by
:func:`flnn_sym.caches.cached`); :meth:`CompiledLoop.run` integrates one run over a grid in
one C call (ctypes releases the GIL, so runs may go in parallel threads).
"""

from __future__ import annotations

import ctypes
import dataclasses
import enum
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...caches import cached
from ..closed_loop import ClosedLoop
from .build import (
    SCRATCH_PREFIX,
    BuiltLibrary,
    CompilerUnavailable,
    build_library,
    cache_root,
    compiler_command,
    evict,
    owner_tag,
    remove_stale_builds,
    state_order,
)

__all__ = ["Status", "COUNTER_NAMES", "MAX_STEPS", "METHOD", "AGREEMENT_E_ATOL",
           "AGREEMENT_STATE_RTOL", "CompiledRun", "CompiledLoop", "agreement", "compiled_loop"]

METHOD = "BDF (NDF, orders 1-5, quasi-constant step; Shampine & Reichelt 1997)"
"""The integrator of ``bdf.c``, as recorded in ``SimulationResult.integrator``."""

MAX_STEPS = 500_000
"""Accepted steps per run before it ends with :attr:`Status.TOO_MANY_STEPS` (the default
20 s run takes about 3000)."""


AGREEMENT_E_ATOL = 1e-6
"""Stated agreement with CVODES: largest |e_compiled − e_CVODES| over joints and samples. [rad]"""

AGREEMENT_STATE_RTOL = 1e-5
"""Stated agreement with CVODES: largest |s_i − s_i,CVODES| / max_t |s_i,CVODES| over states."""


def agreement(e: np.ndarray, s: np.ndarray, e_reference: np.ndarray,
              s_reference: np.ndarray) -> dict[str, float | bool]:
    """How far a run is from a reference run, in the measures of the stated tolerance.

    Parameters
    ----------
    e, s : (2, T) and (n, T) ndarray
        Tracking error and states of the run.
    e_reference, s_reference : ndarray
        The same of the reference (CVODES), on the same grid.

    Returns
    -------
    dict
        ``max_e_difference`` [rad], ``max_state_relative_difference`` (each state's
        difference over its largest magnitude in the reference; a state that stays 0 is
        measured absolutely) and ``agrees`` (both within :data:`AGREEMENT_E_ATOL` and
        :data:`AGREEMENT_STATE_RTOL`).

    Notes
    -----
    The measures of the tolerance stated in :mod:`flnn_sym.simulation.csim`.
    """
    e_difference = float(np.abs(np.asarray(e) - np.asarray(e_reference)).max())
    scale = np.abs(s_reference).max(axis=1, keepdims=True)
    relative = float((np.abs(np.asarray(s) - s_reference) / np.where(scale > 0, scale, 1.0))
                     .max())
    return {"max_e_difference": e_difference, "max_state_relative_difference": relative,
            "agrees": bool(e_difference <= AGREEMENT_E_ATOL
                           and relative <= AGREEMENT_STATE_RTOL)}


class Status(enum.IntEnum):
    """The status of a run: ``enum flnn_csim_status`` of ``bdf.h``.

    Parameters
    ----------
    value : int
        The C status code.
    names, module, qualname, type, start, boundary : optional
        The functional API of :class:`enum.Enum` (not used here).

    Notes
    -----
    ``tests/test_csim.py`` checks that the members are those of ``bdf.h``.
    """

    OK = 0
    TOO_MANY_STEPS = 1
    STEP_TOO_SMALL = 2
    NEWTON_FAILURE = 3
    NON_FINITE = 4
    STOPPED = 5
    BAD_INPUT = 6
    NO_MEMORY = 7
    MODEL_ERROR = 8


COUNTER_NAMES = ("steps", "rhs_calls", "jacobians", "lu_factorizations",
                 "error_test_failures", "newton_failures", "newton_iterations", "samples")
"""``enum flnn_csim_counter`` of ``bdf.h``, in order."""


@dataclass(frozen=True)
class CompiledRun:
    """One run of a :class:`CompiledLoop`.

    Parameters
    ----------
    status : Status
        How it ended; ``STOPPED`` means ‖[e; ė]‖ exceeded x_max at the last sample.
    states : (n, T) ndarray
        The state at each grid sample; NaN after the last one written.
    outputs : (n_out, T) ndarray or None
        The stacked outputs at each sample (when asked for); NaN after the last one.
    samples : int
        Samples written (the grid's length when ``status`` is OK).
    t_reached : float
        The last time the integrator reached. [s]
    counters : dict of str to int
        :data:`COUNTER_NAMES` → count.

    Notes
    -----
    States are in the loop's order (q, q̇, vec Ŵ, Δ̂), not the integrator's.
    """

    status: Status
    states: np.ndarray
    outputs: np.ndarray | None
    samples: int
    t_reached: float
    counters: dict


@dataclass(frozen=True)
class CompiledLoop:
    """A closed loop's compiled library.

    Parameters
    ----------
    loop : ClosedLoop
        The loop it was generated from.
    path : Path
        The shared library (may be gone when built without a cache; it stays loaded).
    key : str
        The sha256 that names it (:func:`flnn_sym.simulation.csim.build.library_key`).
    compiled : bool
        Whether this process compiled it (False: read from the disk cache).
    library : ctypes.CDLL
        The loaded library.
    sizes : tuple of int
        Lengths of s, p, d, k and of the stacked outputs.
    output_names : tuple of str
        The loop's outputs in their order (``e, de, tau, u_c, f_hat, f, phi, tau_d``).
    output_sizes : tuple of int
        Their lengths.
    order : tuple of int
        The integrator's state x[i] = s[order[i]]
        (:func:`flnn_sym.simulation.csim.build.state_order`).
    cache_note : str or None
        What went wrong with the disk cache, when something did: it could not be used (the
        library was compiled into a temporary directory), or the cached library could not
        be loaded (it was evicted and built again). None: nothing.

    Notes
    -----
    Made by :func:`compiled_loop`; shared by every caller (and thread) of the process.
    """

    loop: ClosedLoop
    path: Path
    key: str
    compiled: bool
    library: ctypes.CDLL
    sizes: tuple[int, ...]
    output_names: tuple[str, ...]
    output_sizes: tuple[int, ...]
    order: tuple[int, ...]
    cache_note: str | None = None

    def run(self, *, grid: np.ndarray, s0: np.ndarray, p: np.ndarray, d: np.ndarray,
            k: np.ndarray, rtol: float, atol: float, x_max: float = math.inf,
            outputs: bool = True, max_steps: int = MAX_STEPS) -> CompiledRun:
        """Integrate one run from s(grid[0]) = s0 over ``grid``.

        Parameters
        ----------
        grid : (T,) ndarray
            Increasing output times. [s]
        s0 : (n,) ndarray
            Initial state.
        p, d, k : ndarray
            True arm (9), disturbance amplitudes (2), design constants.
        rtol, atol : float
            Local error weights rtol |s_i| + atol.
        x_max : float
            With ``outputs``: the run stops at the first sample with ‖[e; ė]‖ > x_max.
        outputs : bool
            Evaluate the loop's outputs at every sample.
        max_steps : int
            Accepted steps before giving up.

        Returns
        -------
        CompiledRun
            States, outputs, status and counters.

        Raises
        ------
        ValueError
            When an input has the wrong size.

        Notes
        -----
        One C call (``flnn_csim_simulate`` of ``loop.c``) with the GIL released; nothing is
        built per run, so a new design, arm or disturbance costs nothing extra.
        """
        vectors = [np.ascontiguousarray(v, dtype=float) for v in (grid, s0, p, d, k)]
        for name, vector, size in zip(("s0", "p", "d", "k"), vectors[1:], self.sizes[:4],
                                      strict=True):
            if vector.size != size:
                raise ValueError(f"{name} has {vector.size} values; the library takes {size}")
        samples, n, n_out = vectors[0].size, self.sizes[0], self.sizes[4]
        # one block for both (C fills it, NaN after the last good sample): one allocation
        # the allocator reuses from run to run, where two would be returned to the system
        block = np.empty(samples * (n + (n_out if outputs else 0)))
        states = block[:samples * n].reshape(n, samples)
        stacked = block[samples * n:].reshape(n_out, samples) if outputs else None
        t_reached = ctypes.c_double(0.0)
        counters = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
        status = self.library.flnn_csim_simulate(
            samples, *(v.ctypes.data for v in vectors), rtol, atol, max_steps, x_max,
            self._order.ctypes.data, states.ctypes.data,
            None if stacked is None else stacked.ctypes.data, ctypes.byref(t_reached),
            counters.ctypes.data)
        return CompiledRun(status=Status(status), states=states, outputs=stacked,
                           samples=int(counters[-1]), t_reached=t_reached.value,
                           counters=dict(zip(COUNTER_NAMES, (int(c) for c in counters),
                                             strict=True)))

    @property
    def _order(self) -> np.ndarray:
        """:attr:`order` as the C ``int`` array ``flnn_csim_simulate`` takes."""
        return np.asarray(self.order, dtype=np.intc)

    def split_outputs(self, stacked: np.ndarray) -> dict[str, np.ndarray]:
        """The stacked outputs of :meth:`run` as the loop's named outputs.

        Parameters
        ----------
        stacked : (n_out, T) ndarray
            ``CompiledRun.outputs``.

        Returns
        -------
        dict of str to ndarray
            Name → (size, T) rows (views of ``stacked``).

        Notes
        -----
        The names and sizes are those of the loop's ``outputs`` function.
        """
        offsets = np.cumsum((0, *self.output_sizes))
        return {name: stacked[start:stop] for name, start, stop
                in zip(self.output_names, offsets[:-1], offsets[1:], strict=True)}


def _load(loop: ClosedLoop, built: BuiltLibrary, *, scratch_copy: bool = False) -> CompiledLoop:
    """dlopen the library (its scratch copy if asked), declare its entry points and check its
    sizes against ``loop``."""
    path = built.scratch_copy if scratch_copy and built.scratch_copy is not None else built.path
    try:
        library = ctypes.CDLL(str(path))
        _declare(library)
    except (OSError, AttributeError) as exc:
        raise CompilerUnavailable(f"cannot load {path}: {exc}") from exc
    sizes = np.zeros(5, dtype=np.int64)
    library.flnn_csim_sizes(sizes.ctypes.data)
    outputs = loop.outputs
    output_sizes = tuple(outputs.numel_out(i) for i in range(outputs.n_out()))
    rhs = loop.rhs
    expected = (*(rhs.numel_in(i) for i in range(1, 5)), sum(output_sizes))
    if tuple(int(v) for v in sizes) != expected:
        raise CompilerUnavailable(f"{path} has sizes {tuple(sizes)}, expected {expected}")
    return CompiledLoop(loop=loop, path=built.path, key=built.key, compiled=built.compiled,
                        library=library, sizes=expected, output_names=tuple(outputs.name_out()),
                        output_sizes=output_sizes, order=state_order(loop),
                        cache_note=built.cache_note)


def _declare(library: ctypes.CDLL) -> None:
    """The signatures of the library's entry points (AttributeError: one is missing)."""
    library.flnn_csim_simulate.restype = ctypes.c_int
    library.flnn_csim_simulate.argtypes = (
        ctypes.c_long, *(ctypes.c_void_p,) * 5, ctypes.c_double, ctypes.c_double,
        ctypes.c_long, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
        ctypes.POINTER(ctypes.c_double), ctypes.c_void_p)
    library.flnn_csim_sizes.restype = None
    library.flnn_csim_sizes.argtypes = (ctypes.c_void_p,)


@cached(maxsize=32)
def _compiled(loop: ClosedLoop, command: tuple[str, ...],
              root: Path | None) -> CompiledLoop | CompilerUnavailable:
    """The library of ``loop`` for this compiler and cache; a failure is kept too (returned,
    not raised), so that a missing compiler is found out once per process. A cached library
    that cannot be loaded is evicted and built again."""
    remove_stale_builds(root)
    try:
        with tempfile.TemporaryDirectory(prefix=f"{SCRATCH_PREFIX}{owner_tag()}_") as scratch:
            built = build_library(loop, command, root, Path(scratch))
            try:
                return _load(loop, built)
            except CompilerUnavailable as exc:
                if built.compiled:
                    raise
                failure = exc.reason.splitlines()[0]
            not_removed = evict(built.path)
            rebuilt = build_library(loop, command, root, Path(scratch), reuse=False)
            loaded = _load(loop, rebuilt, scratch_copy=True)
            note = (f"the cached library could not be loaded ({failure}); "
                    + (f"it could not be evicted ({not_removed}), " if not_removed else
                       "evicted and ")
                    + "built again" + (f"; {rebuilt.cache_note}" if rebuilt.cache_note else ""))
            return dataclasses.replace(loaded, cache_note=note)
    except CompilerUnavailable as exc:
        return exc


def compiled_loop(loop: ClosedLoop) -> CompiledLoop:
    """The compiled library of ``loop``: in memory, else from the disk cache, else compiled.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop (controller, network, trajectory, fault).

    Returns
    -------
    CompiledLoop
        Ready to :meth:`~CompiledLoop.run`; one per loop serves every design, arm and
        disturbance.

    Raises
    ------
    CompilerUnavailable
        When there is no working C compiler (``$CC`` or ``cc``) or the build fails.

    Notes
    -----
    The compiler and the cache directory are read from the environment at each call and
    are part of the in-memory key, so changing ``CC`` or ``FLNN_SYM_CACHE_DIR`` takes
    effect at once.
    """
    result = _compiled(loop, compiler_command(), cache_root())
    if isinstance(result, CompilerUnavailable):
        raise CompilerUnavailable(result.reason)
    return result
