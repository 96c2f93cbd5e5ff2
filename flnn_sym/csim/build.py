"""The closed loop's C sources, their compilation, and the on-disk cache of the libraries.

:func:`write_sources` writes CasADi's C of the loop's right-hand side, its dense Jacobian
and its outputs (``flnn_csim_model.c``/``.h``, with p, d and k as run-time inputs) next to
the package's integrator (``bdf.h``, ``bdf.c``, ``loop.c``). :func:`build_library` compiles
them with the system C compiler (:func:`compiler_command`: ``$CC``, else ``cc``) into
``$FLNN_SYM_CACHE_DIR/csim`` (else ``~/.cache/flnn_sym/csim``; ``FLNN_SYM_CACHE_DIR=off``: a
temporary directory), named by the sha256 of the sources, the compiler command and the
flags. A library is written to a temporary file and renamed into place, and the sha256 of
its bytes is stored beside it (``<key>.so.sha256``, also renamed into place); a library
whose bytes do not match is not loaded but built again, so neither a half-written nor a
corrupted file reaches ``dlopen``.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

import casadi as ca

from ..caches import cached, disk_cache_dir
from ..closed_loop import ClosedLoop
from ..files import write_text

__all__ = ["PACKAGE_SOURCES", "GENERATED", "CFLAGS", "STRICT_CFLAGS", "CompilerUnavailable",
           "compiler_command", "state_order", "model_functions", "write_sources", "cache_root",
           "library_key", "build_library"]

PACKAGE_SOURCES = ("bdf.h", "bdf.c", "loop.c")
"""The integrator and its driver: plain C, package data of flnn_sym.csim."""

GENERATED = ("flnn_csim_model", "flnn_csim_jacobian")
"""Stems of the CasADi-generated files (``.c`` and ``.h``) that ``loop.c`` includes: the
right-hand side and outputs, and the Jacobian (apart, so that the two compile at once)."""

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra")
"""Flags of each object of the library (IEEE arithmetic: never -ffast-math); the objects
are linked with ``-shared``."""

STRICT_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")
"""Flags the package's C (bdf.c, loop.c) must compile cleanly with (gcc and clang)."""


class CompilerUnavailable(RuntimeError):
    """No working C compiler: none found, or building or loading the library failed.

    Parameters
    ----------
    reason : str
        What went wrong (the compiler's output is included where there is one).

    Notes
    -----
    :func:`flnn_sym.simulate.simulate` with ``backend="auto"`` falls back to CVODES on
    it and records the reason in ``SimulationResult.integrator``.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


def compiler_command() -> tuple[str, ...]:
    """The C compiler: ``$CC`` (split as a shell would) or ``cc``, resolved on the PATH.

    Returns
    -------
    tuple of str
        The program (absolute path) and any arguments that came with ``$CC``.

    Raises
    ------
    CompilerUnavailable
        When the program is not found.

    Notes
    -----
    ``CC`` and ``PATH`` are read at every call (a changed ``CC`` is seen at once); the
    look-up on the PATH is kept per (``CC``, ``PATH``).
    """
    found = _resolve(os.environ.get("CC", "").strip() or "cc", os.environ.get("PATH", ""))
    if isinstance(found, str):
        raise CompilerUnavailable(found)
    return found


@cached(maxsize=16)
def _resolve(cc: str, path: str) -> tuple[str, ...] | str:
    """``cc`` split and its program found on ``path``; the reason as a string when not."""
    words = shlex.split(cc)
    program = shutil.which(words[0], path=path) if words else None
    if program is None:
        return f"no C compiler: {words[0] if words else 'CC'!r} not found"
    return (program, *words[1:])


def state_order(loop: ClosedLoop) -> tuple[int, ...]:
    """The order in which the integrator holds the loop's state: adaptation first, arm last.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop; its state is s = (q, q̇, vec Ŵ, Δ̂).

    Returns
    -------
    tuple of int
        x[i] = s[order[i]]: (vec Ŵ, Δ̂, q, q̇).

    Notes
    -----
    Only the order of the unknowns changes (the error norm does not depend on it). The
    Newton matrix I − cJ is then nearly block diagonal in its leading (Ŵ) columns, so that
    LU with partial pivoting keeps it sparse (fill-in only in the arm's rows and columns);
    in the order (q, q̇, …) the pivots of the first columns come from the dense rows of q̈
    and the factors fill in completely.
    """
    n = loop.state_size
    return (*range(4, n), *range(4))


def model_functions(loop: ClosedLoop) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The three functions the library is generated from, over the integrator's state x.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop.

    Returns
    -------
    rhs, jac, outputs : casadi.Function
        ``flnn_csim_rhs(t, x, p, d, k) -> dx``, ``flnn_csim_jac(...) -> ∂dx/∂x`` (dense,
        column-major) and ``flnn_csim_outputs(...) -> [e; de; tau; u_c; f_hat; f; phi;
        tau_d]`` (the outputs of the loop stacked in their order), with x the loop's state
        in :func:`state_order`.

    Notes
    -----
    p, d and k stay symbolic, so nothing of a design is compiled in. CasADi's common
    subexpression elimination (``cse``) shortens the code (and its compile time).
    """
    rhs, outputs = loop.rhs, loop.outputs
    order = state_order(loop)
    t, x, p, d, k = (ca.SX.sym(name, rhs.size1_in(i), rhs.size2_in(i))
                     for i, name in enumerate(rhs.name_in()))
    position = {j: i for i, j in enumerate(order)}
    s = ca.vertcat(*(x[position[j]] for j in range(len(order))))
    ds = rhs(t, s, p, d, k)
    dx = ca.vertcat(*(ds[j] for j in order))
    args, names, cse = [t, x, p, d, k], rhs.name_in(), {"cse": True}
    return (ca.Function("flnn_csim_rhs", args, [dx], names, ["dx"], cse),
            ca.Function("flnn_csim_jac", args, [ca.densify(ca.jacobian(dx, x))], names,
                        ["jac_dx_x"], cse),
            ca.Function("flnn_csim_outputs", args, [ca.vertcat(*outputs(t, s, p, d, k))],
                        names, ["outputs"], cse))


def write_sources(loop: ClosedLoop, directory: str | Path) -> dict[str, str]:
    """Write the library's seven C files into ``directory``.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop.
    directory : str or Path
        An existing directory.

    Returns
    -------
    dict of str to str
        File name → text: the ``.c`` and ``.h`` of :data:`GENERATED` (CasADi) and
        :data:`PACKAGE_SOURCES`.

    Notes
    -----
    The texts are what :func:`library_key` hashes, so a changed model, integrator or
    CasADi version names a new library.
    """
    directory = Path(directory)
    rhs, jac, outputs = model_functions(loop)
    texts = {}
    for stem, functions in zip(GENERATED, ((rhs, outputs), (jac,)), strict=True):
        generator = ca.CodeGenerator(f"{stem}.c", {"with_header": True})
        for function in functions:
            generator.add(function)
        generator.generate(str(directory) + os.sep)
        texts.update({name: (directory / name).read_text() for name in (f"{stem}.c",
                                                                         f"{stem}.h")})
    package = resources.files(__package__)
    for name in PACKAGE_SOURCES:
        texts[name] = package.joinpath(name).read_text()
        write_text(directory / name, texts[name])
    return texts


def cache_root() -> Path | None:
    """Where libraries are kept: ``$FLNN_SYM_CACHE_DIR/csim`` or ``~/.cache/flnn_sym/csim``.

    Returns
    -------
    Path or None
        None when ``FLNN_SYM_CACHE_DIR=off`` (build in a temporary directory).

    Notes
    -----
    The same variable as the caches of :mod:`flnn_sym.inertia` and
    :mod:`flnn_sym.proof.store`; read at every call.
    """
    return disk_cache_dir("csim")


def library_key(sources: dict[str, str], command: tuple[str, ...],
                flags: tuple[str, ...] = CFLAGS) -> str:
    """The sha256 (hex) that names a library: its sources, compiler command and flags.

    Parameters
    ----------
    sources : dict of str to str
        From :func:`write_sources`.
    command : tuple of str
        From :func:`compiler_command`.
    flags : tuple of str
        Compiler flags.

    Returns
    -------
    str
        64 hexadecimal digits.

    Notes
    -----
    The compiler enters by its command (path and arguments), not its version: a library
    built by an older compiler at the same path is still a valid library.
    """
    digest = hashlib.sha256()
    for part in (*command, "\0", *flags, "\0"):
        digest.update(part.encode() + b"\0")
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + sources[name].encode() + b"\0")
    return digest.hexdigest()


def _file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _verified(library: Path) -> bool:
    """The library exists and its bytes have the sha256 stored beside it."""
    stamp = library.with_name(library.name + ".sha256")
    try:
        return stamp.read_text().strip() == _file_sha256(library)
    except OSError:
        return False


def _run_all(commands: list[list[str]]) -> None:
    """Run the commands at once (one process each); raise on the first that fails."""
    try:
        processes = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True) for argv in commands]
    except OSError as exc:
        raise CompilerUnavailable(f"{' '.join(commands[0])} failed: {exc}") from exc
    outputs = [process.communicate(timeout=600)[0] for process in processes]
    for argv, process, output in zip(commands, processes, outputs, strict=True):
        if process.returncode != 0:
            raise CompilerUnavailable(f"{' '.join(argv)} failed:\n{output}")


def _compile(command: tuple[str, ...], directory: Path, output: Path) -> None:
    """Compile the sources in ``directory`` (in parallel) and link the shared library
    ``output``."""
    sources = [f"{GENERATED[1]}.c", f"{GENERATED[0]}.c", "bdf.c", "loop.c"]  # longest first
    objects = [str(directory / f"{Path(name).stem}.o") for name in sources]
    _run_all([[*command, *CFLAGS, "-I", str(directory), "-c", "-o", obj, str(directory / name)]
              for name, obj in zip(sources, objects, strict=True)])
    _run_all([[*command, "-shared", "-o", str(output), *objects, "-lm"]])


def build_library(loop: ClosedLoop, command: tuple[str, ...], root: Path | None,
                  scratch: Path) -> tuple[Path, str, bool]:
    """The compiled library of ``loop``: from the cache when it is there and intact.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop.
    command : tuple of str
        The compiler (:func:`compiler_command`).
    root : Path or None
        The cache directory (:func:`cache_root`); None builds in ``scratch``.
    scratch : Path
        An existing temporary directory for the sources (and, without a cache, the
        library; the caller loads it before removing the directory).

    Returns
    -------
    path : Path
        The shared library.
    key : str
        Its :func:`library_key`.
    compiled : bool
        Whether it was compiled now (False: read from the cache).

    Raises
    ------
    CompilerUnavailable
        When the compiler fails.

    Notes
    -----
    A cached library is used only when its bytes match the sha256 stored beside it; else
    (a half-written or corrupted file, or a writer that stopped between the two renames) it
    is built again and renamed over. Concurrent builders each write their own temporary
    file, so a reader never sees a partial one.
    """
    sources = write_sources(loop, scratch)
    key = library_key(sources, command)
    if root is None:
        library = scratch / f"{key}.so"
        _compile(command, scratch, library)
        return library, key, True
    library = root / f"{key}.so"
    if _verified(library):
        return library, key, False
    root.mkdir(parents=True, exist_ok=True)
    fd, partial = tempfile.mkstemp(prefix=f".{key}.", suffix=".so.tmp", dir=root)
    os.close(fd)
    try:
        _compile(command, scratch, Path(partial))
        digest = _file_sha256(Path(partial))
        os.chmod(partial, 0o755)
        os.replace(partial, library)
    finally:
        Path(partial).unlink(missing_ok=True)
    write_text(library.with_name(library.name + ".sha256"), digest + "\n")
    return library, key, True
