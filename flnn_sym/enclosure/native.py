"""The interval Taylor evaluator in C: its build, its cache, its libm check, its calls.

``taylor.c`` (package data) is one fixed source: it interprets a :class:`~.program.Program`
passed at run time, so one library serves every scenario and controller. It is compiled with
the system C compiler of :func:`flnn_sym.simulation.csim.build.compiler_command` and the package's
flags
(:data:`flnn_sym.simulation.csim.build.CFLAGS`, never ``-ffast-math``), with the libm error bounds
of
:mod:`flnn_sym.proof.intervals` as macros, into ``$FLNN_SYM_CACHE_DIR/enclosure`` (named by
:func:`flnn_sym.simulation.csim.build.library_key` of the source, the command and the flags;
written to a
temporary file and renamed into place).

The evaluator's exp, sin and cos are the C library's; the enclosure assumes the same error
bounds for them as :mod:`flnn_sym.proof.intervals` does for NumPy's, and :func:`libm_holds`
checks them on this machine with :func:`flnn_sym.proof.libm.check_functions` (against
mpmath) before any result is called proved.
"""

from __future__ import annotations

import ctypes
import functools
import os
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from importlib import resources
from pathlib import Path

import numpy as np

from .program import Program
from .sources import (
    CFLAGS,
    LIBM_ABS,
    LIBM_MAX_ARG,
    LIBM_REL,
    CompilerUnavailable,
    check_functions,
    compiler_command,
    disk_cache_location,
    library_key,
    owner_tag,
)

__all__ = ["SOURCE", "TaylorEvaluator", "TaylorCoefficients", "library", "libm_holds",
           "libm_summary"]

SOURCE = "taylor.c"
"""The evaluator's C source, package data of :mod:`flnn_sym.enclosure`."""


def _defines() -> tuple[str, ...]:
    return (f"-DENC_LIBM_ABS={LIBM_ABS!r}", f"-DENC_LIBM_REL={LIBM_REL!r}",
            f"-DENC_LIBM_MAX_ARG={LIBM_MAX_ARG!r}")


def _build(source: str, command: tuple[str, ...], output: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="flnn_enclosure_") as scratch:
        c_file = Path(scratch) / SOURCE
        c_file.write_text(source)
        built = Path(scratch) / "taylor.so"
        argv = [*command, *CFLAGS, *_defines(), "-shared", "-o", str(built), str(c_file), "-lm"]
        try:
            done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise CompilerUnavailable(f"{' '.join(argv)} failed: {exc}") from exc
        if done.returncode != 0:
            raise CompilerUnavailable(f"{' '.join(argv)} failed:\n{done.stdout}{done.stderr}")
        output.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=f".{output.name}.{owner_tag()}.",
                                       suffix=".tmp", dir=output.parent)
        os.close(fd)
        try:
            Path(partial).write_bytes(built.read_bytes())
            os.replace(partial, output)
        finally:
            Path(partial).unlink(missing_ok=True)


@functools.cache
def library() -> ctypes.CDLL:
    """The compiled evaluator (built on first use, then from the disk cache).

    Returns
    -------
    ctypes.CDLL
        With ``enc_taylor`` and ``enc_libm`` declared.

    Raises
    ------
    CompilerUnavailable
        When no C compiler works.

    Notes
    -----
    ``FLNN_SYM_CACHE_DIR=off`` builds into a temporary directory that lives as long as the
    process.
    """
    source = resources.files(__package__).joinpath(SOURCE).read_text()
    command = compiler_command()
    key = library_key({SOURCE: source}, command, (*CFLAGS, *_defines()))
    root = disk_cache_location("enclosure")
    if root is None:
        root = Path(tempfile.mkdtemp(prefix="flnn_enclosure_lib_"))
    path = root / f"{key}.so"
    if not path.exists():
        try:
            _build(source, command, path)
        except OSError:
            path = Path(tempfile.mkdtemp(prefix="flnn_enclosure_lib_")) / f"{key}.so"
            _build(source, command, path)
    lib = ctypes.CDLL(str(path))
    i32, f64, u8 = (np.ctypeslib.ndpointer(dtype=t, flags="C_CONTIGUOUS")
                    for t in (np.int32, np.float64, np.uint8))
    c_int, c_double = ctypes.c_int, ctypes.c_double
    lib.enc_taylor.restype = c_int
    lib.enc_taylor.argtypes = [c_int, i32, i32, i32, f64, i32, u8, c_int, c_int, i32, c_int,
                               c_double, c_double, f64, f64, c_int, c_int, c_int, f64, f64,
                               f64,
                               ctypes.POINTER(c_int), ctypes.POINTER(c_int)]
    lib.enc_libm.restype = None
    lib.enc_libm.argtypes = [c_int, c_int, f64, f64]
    return lib


def _libm_function(which: int):
    def fn(x):
        arr = np.ascontiguousarray(np.atleast_1d(np.asarray(x, dtype=float)))
        out = np.empty_like(arr)
        library().enc_libm(which, arr.size, arr, out)
        return out if np.ndim(x) else out[0]
    return fn


@functools.cache
def _libm_check():
    return check_functions({"exp": _libm_function(0), "sin": _libm_function(1),
                            "cos": _libm_function(2)})


def libm_holds() -> bool:
    """Whether the C library's exp, sin and cos meet the assumed error bounds here.

    Returns
    -------
    bool
        :func:`flnn_sym.proof.libm.check_functions` on the evaluator's own calls.

    Notes
    -----
    Run once per process (about a second); an enclosure is called proved only when it holds.
    """
    return _libm_check().holds


def libm_summary() -> str:
    """The libm check of the evaluator's exp, sin and cos in one line.

    Returns
    -------
    str
        :meth:`flnn_sym.proof.libm.LibmCheck.summary`.

    Notes
    -----
    Recorded in every certificate.
    """
    return _libm_check().summary()


class TaylorCoefficients:
    """Interval Taylor coefficients of the flow through a box, from one evaluator call.

    Parameters
    ----------
    x : (K + 1, n, 2) ndarray
        x_[k] as [lo, hi].
    g : (K + 1, ny, 2) ndarray
        g_[k] of the extra outputs.
    dx : (K + 1, n, n, 2) ndarray or None
        ∂x_[k]/∂x(t₀) as [lo, hi], when asked for.
    bad : int
        The instruction whose non-smoothness spoiled a coefficient, or −1.
    bad_order : int
        The order at which it did, or −1.

    Notes
    -----
    ``ok`` is True when every coefficient is finite.
    """

    def __init__(self, x, g, dx, bad: int, bad_order: int) -> None:
        self.x, self.g, self.dx, self.bad, self.bad_order = x, g, dx, bad, bad_order

    @property
    def ok(self) -> bool:
        """bool : Every coefficient is finite (the function is smooth on the box)."""
        return self.bad < 0 and bool(np.all(np.isfinite(self.x))) and \
            bool(np.all(np.isfinite(self.g)))


class TaylorEvaluator:
    """Calls of the compiled evaluator on one program.

    Parameters
    ----------
    program : Program
        The right-hand side and extra outputs.
    threads : int
        Threads for the gradients (each computes the values and a share of the directions).

    Notes
    -----
    Holds the program's arrays in the layout ``enc_taylor`` reads.
    """

    def __init__(self, program: Program, threads: int = 1) -> None:
        self.program = program
        self.threads = max(1, int(threads))
        self._lib = library()
        self._executor: ThreadPoolExecutor | None = None

    def coefficients(self, order: int, t: tuple[float, float], lo: np.ndarray, hi: np.ndarray,
                     *, gradients: bool | int = False) -> TaylorCoefficients:
        """Taylor coefficients of orders 0..order through the box [lo, hi] at times t.

        Parameters
        ----------
        order : int
            K ≥ 0.
        t : (float, float)
            The time interval [t_lo, t_hi].
        lo, hi : (n,) ndarray
            The box of states.
        gradients : bool or int
            Also ∂x_[k]/∂x(t₀) (forward mode), split over :attr:`threads` threads by
            direction: True for every order, an int J for the orders below J (the others
            are returned as 0).

        Returns
        -------
        TaylorCoefficients
            Enclosures of the coefficients over the box.

        Notes
        -----
        The coefficient x_[k] is x⁽ᵏ⁾/k!; the t series is (t, 1, 0, …).
        """
        n = self.program.n
        lo = np.ascontiguousarray(lo, dtype=float)
        hi = np.ascontiguousarray(hi, dtype=float)
        if gradients is False or gradients == 0:
            return self._call(order, t, lo, hi, None)
        levels = order + 1 if gradients is True else min(int(gradients), order + 1)
        cuts = np.linspace(0, n, self.threads + 1).astype(int)
        ranges = [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
        if len(ranges) == 1:
            return self._call(order, t, lo, hi, ranges[0], levels)
        parts = list(self._pool().map(lambda r: self._call(order, t, lo, hi, r, levels),
                                      ranges))
        first = parts[0]
        for part in parts[1:]:
            if first.bad < 0 <= part.bad:
                first.bad, first.bad_order = part.bad, part.bad_order
        dx = np.concatenate([part.dx for part in parts], axis=2)
        return TaylorCoefficients(first.x, first.g, dx, first.bad, first.bad_order)

    def _pool(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=self.threads)
        return self._executor

    def close(self) -> None:
        """Stop the worker threads (a later call starts them again).

        Returns
        -------
        None
            Nothing.

        Notes
        -----
        Called by the run when it ends.
        """
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None

    def _call(self, order, t, lo, hi, directions, levels=0) -> TaylorCoefficients:
        p = self.program
        n, ny = p.n, p.ny
        d0, d1 = directions if directions is not None else (0, 0)
        nd = d1 - d0
        xc = np.empty((order + 1) * n * 2)
        gc = np.empty((order + 1) * ny * 2)
        xg = np.empty((order + 1) * n * nd * 2 if directions is not None else 1)
        bad, bad_order = ctypes.c_int(-1), ctypes.c_int(-1)
        status = self._lib.enc_taylor(
            p.size, p.op, p.a1, p.a2, p.const, p.xin, p.dep, n, ny, p.out, order,
            float(t[0]), float(t[1]), lo, hi, int(levels), d0, d1, xc, gc, xg,
            ctypes.byref(bad), ctypes.byref(bad_order))
        if status < 0:
            raise MemoryError("interval Taylor evaluator: out of memory")
        dx = xg.reshape(order + 1, n, nd, 2) if directions is not None else None
        return TaylorCoefficients(xc.reshape(order + 1, n, 2), gc.reshape(order + 1, ny, 2),
                                  dx, bad.value, bad_order.value)
