"""The generated C library in this process: built as ``codegen`` writes it, loaded with ctypes.

:func:`build_controller_library` writes the scenario's library with
:func:`flnn_sym.codegen.generate_library`, compiles it with
:func:`flnn_sym.codegen.compile_library` (position-independent, so that the same object
serves the example program and a shared object) and links ``lib<prefix>_sil.so`` from the
library's object and ``observe.c`` (this package's template: the size of the state, the
real type and three numbers read from the state, all through ``<prefix>.h``).
:class:`ControllerLibrary` loads that object and calls the library's public functions
``<prefix>_init``, ``<prefix>_torque``, ``<prefix>_step`` and ``<prefix>_status_string``;
the status codes are the library's own (their names from
:data:`flnn_sym.codegen.STATUS_TABLE`, their texts from the library). Nothing here copies
the layout of the state: it is an opaque buffer of the size the header gives.
"""

from __future__ import annotations

import ctypes
import hashlib
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..codegen import STATUS_TABLE, compile_library, generate_library
from ..codegen.build import run_command
from ..codegen.names import CONTROLLER_IDS, DEFAULT_PREFIX
from ..codegen.render import fill
from ..design.controller import ControllerDesign
from ..scenario import Scenario

__all__ = ["SIL_CFLAGS", "BuiltLibrary", "ControllerLibrary", "ControllerInstance",
           "build_controller_library", "load_library_bytes"]

SIL_CFLAGS = ("-std=c99", "-O2", "-fPIC")
"""Flags of the library, the example and the shared object (the optimisation of
``compile_library``'s strict flags, without ``-Werror``: the library's warnings are
``codegen``'s tests' business)."""


@dataclass(frozen=True)
class BuiltLibrary:
    """A compiled library of one controller.

    Parameters
    ----------
    directory : Path
        The ``codegen`` output (``<prefix>.h``, ``manifest.json``, …).
    prefix : str
        Its prefix.
    controller : str
        ``thm1`` or ``thm2``.
    shared : Path
        ``lib<prefix>_sil.so``: the library and ``observe.c``.
    example : Path
        The library's example program (its fixed-step loop against the derived model).
    sha256 : str
        SHA-256 of the shared object.

    Notes
    -----
    Built by :func:`build_controller_library` in a directory the caller owns.
    """

    directory: Path
    prefix: str
    controller: str
    shared: Path
    example: Path
    sha256: str


def build_controller_library(*, scenario: Scenario, controller: str, directory: str | Path,
                             design: ControllerDesign | None = None, real: str = "double",
                             tau_max: tuple[float, float] | None = None,
                             prefix: str = DEFAULT_PREFIX, cc: str = "gcc") -> BuiltLibrary:
    """Generate and compile the scenario's C library for ``controller``.

    Parameters
    ----------
    scenario : Scenario
        Its design is baked in.
    controller : str
        ``thm1`` or ``thm2``.
    directory : str or Path
        Where the library (``directory/c``) and its build (``directory/build``) go.
    design : ControllerDesign or None
        The constants; default the scenario's (certified c₀ and m), as ``codegen``.
    real : str
        ``double`` or ``float``.
    tau_max : tuple of float or None
        The library's own torque limits (``codegen --tau-max``); default none.
    prefix : str
        The C prefix.
    cc : str
        The C compiler.

    Returns
    -------
    BuiltLibrary
        The compiled library.

    Raises
    ------
    flnn_sym.codegen.CodegenError
        A bad real type or torque limit.
    flnn_sym.codegen.CompileError
        The compiler failed (its output in the message).

    Notes
    -----
    The sources are those of ``flnn-sym codegen --controller <controller>``, with one row of
    test vectors (the test driver is compiled by ``compile_library`` but not run here).
    """
    root = Path(directory)
    lib_dir = root / "c"
    generate_library(scenario=scenario, out_dir=lib_dir, controllers=(controller,),
                     design=design, prefix=prefix, real=real, tau_max=tau_max,
                     test_vector_count=1)
    compiled = compile_library(library_dir=lib_dir, build_dir=root / "build", cc=cc,
                               cflags=SIL_CFLAGS)
    template = resources.files("flnn_sym.sil").joinpath("templates", "observe.c").read_text(
        encoding="utf-8")
    observe = compiled.build_dir / "observe.c"
    observe.write_text(fill(template, "observe.c", p=prefix, P=prefix.upper()),
                       encoding="utf-8")
    shared = compiled.build_dir / f"lib{prefix}_sil.so"
    run_command([cc, *SIL_CFLAGS, "-shared", "-I", str(lib_dir.resolve()), "-o", str(shared),
                 str(observe), str(compiled.build_dir / f"{prefix}.o"), "-lm"])
    return BuiltLibrary(directory=lib_dir, prefix=prefix, controller=controller,
                        shared=shared, example=compiled.example,
                        sha256=hashlib.sha256(shared.read_bytes()).hexdigest())


_LOADED: dict[str, Path] = {}


def load_library_bytes(data: bytes) -> Path:
    """Write a shared object's bytes to a private file once per process; return its path.

    Parameters
    ----------
    data : bytes
        The shared object (a worker of a pool or a Dask cluster gets the library this way,
        so it needs no shared file system).

    Returns
    -------
    Path
        The file, kept for the life of the process.

    Notes
    -----
    Keyed by SHA-256: the same library is written once per process (and loaded once:
    ``dlopen`` of the same path returns the same handle).
    """
    digest = hashlib.sha256(data).hexdigest()
    if digest not in _LOADED:
        directory = Path(tempfile.mkdtemp(prefix="flnn_sil_lib_"))
        path = directory / f"lib_{digest[:16]}.so"
        path.write_bytes(data)
        _LOADED[digest] = path
    return _LOADED[digest]


class ControllerLibrary:
    """The library's public functions, loaded from a shared object.

    Parameters
    ----------
    path : str or Path
        ``lib<prefix>_sil.so`` (:func:`build_controller_library`).
    prefix : str
        The library's prefix.

    Notes
    -----
    ``real`` is the NumPy type of the library's numbers (float64 or float32); signals are
    passed as pointers into arrays of that type. The raw ctypes functions are attributes
    (``torque``, ``step``) for the loop, which calls them with integer addresses.
    """

    def __init__(self, path: str | Path, prefix: str = DEFAULT_PREFIX) -> None:
        self.path = Path(path)
        self.prefix = prefix
        self._lib = ctypes.CDLL(str(self.path))

        def function(name: str, restype, argtypes):
            fn = getattr(self._lib, f"{prefix}_{name}")
            fn.restype, fn.argtypes = restype, argtypes
            return fn

        self.state_size = int(function("sil_state_size", ctypes.c_size_t, [])())
        bits = int(function("sil_real_bits", ctypes.c_int, [])())
        self.real = np.float64 if bits == 64 else np.float32
        real = ctypes.c_double if bits == 64 else ctypes.c_float
        pointer = ctypes.c_void_p
        self.init = function("init", ctypes.c_int, [pointer, ctypes.c_int])
        self.torque = function("torque", ctypes.c_int, [pointer, real] + [pointer] * 6)
        self.step = function("step", ctypes.c_int, [pointer, real])
        self.observe = function("sil_observe", None, [pointer, pointer])
        self._status_string = function("status_string", ctypes.c_char_p, [ctypes.c_int])

    def status_text(self, code: int) -> str:
        """The library's text of a status code.

        Parameters
        ----------
        code : int
            A value the library returned.

        Returns
        -------
        str
            What ``<prefix>_status_string`` returns.

        Notes
        -----
        Also for codes :data:`~flnn_sym.codegen.STATUS_TABLE` does not list.
        """
        text = self._status_string(int(code))
        return text.decode("utf-8", "replace") if text is not None else ""

    def status_name(self, code: int) -> str:
        """The name of a status code (``OK``, ``ERR_ARGUMENT``, …).

        Parameters
        ----------
        code : int
            A value the library returned.

        Returns
        -------
        str
            Its name in :data:`~flnn_sym.codegen.STATUS_TABLE`, or ``status <code>``.

        Notes
        -----
        ``<PREFIX>_<name>`` in the header.
        """
        names = {entry.value: entry.name for entry in STATUS_TABLE}
        return names.get(int(code), f"status {int(code)}")

    def instance(self, controller: str) -> ControllerInstance:
        """A new controller instance, initialised.

        Parameters
        ----------
        controller : str
            ``thm1`` or ``thm2``.

        Returns
        -------
        ControllerInstance
            Its state, after ``<prefix>_init``.

        Raises
        ------
        RuntimeError
            When ``<prefix>_init`` does not return OK (a library without ``controller``).

        Notes
        -----
        The state is a zeroed buffer of ``<prefix>_sil_state_size()`` bytes.
        """
        return ControllerInstance(self, controller)


class ControllerInstance:
    """One ``<prefix>_state``, as an opaque buffer.

    Parameters
    ----------
    library : ControllerLibrary
        The loaded library.
    controller : str
        ``thm1`` or ``thm2``.

    Notes
    -----
    ``address`` is the state's address for the raw calls; :meth:`observe` reads ‖Ŵ‖, ‖Δ̂‖
    and the anti-windup flag through ``observe.c``.
    """

    def __init__(self, library: ControllerLibrary, controller: str) -> None:
        self.library = library
        self.controller = controller
        self._buffer = ctypes.create_string_buffer(library.state_size)
        self.address = ctypes.addressof(self._buffer)
        self._observed = np.zeros(3)
        code = library.init(self.address, CONTROLLER_IDS[controller])
        if code != 0:
            raise RuntimeError(f"{library.prefix}_init({controller}): "
                               f"{library.status_text(code)}")

    def observe(self) -> np.ndarray:
        """(‖Ŵ‖_F, ‖Δ̂‖, saturated) of the state now.

        Returns
        -------
        (3,) ndarray
            A copy.

        Notes
        -----
        ``saturated`` is 1 when the last torque was limited by the library's own
        ``tau_max``.
        """
        self.library.observe(self.address, self._observed.ctypes.data)
        return self._observed.copy()
