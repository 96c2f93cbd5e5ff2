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

A cache that cannot be used (not writable, or its path names a regular file) does not stop
a run: the library is compiled into a temporary directory and the reason is returned
(:class:`BuiltLibrary`, recorded by :func:`flnn_sym.simulation.simulate.simulate`). A build killed
half-way leaves a partial library in the cache and a scratch directory in the system's
temporary directory; :func:`remove_stale_builds` removes those whose process is gone (each
name carries its process id and host) or that are older than :data:`STALE_SECONDS`.
"""

from __future__ import annotations

import hashlib
import os
import re
import shlex
import shutil
import socket
import subprocess
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import casadi as ca

from ...caches import cached, disk_cache_location
from ...files import write_text
from ..closed_loop import ClosedLoop

__all__ = ["PACKAGE_SOURCES", "GENERATED", "CFLAGS", "STRICT_CFLAGS", "CompilerUnavailable",
           "compiler_command", "state_order", "model_functions", "write_sources", "cache_root",
           "library_key", "STALE_SECONDS", "SCRATCH_PREFIX", "owner_tag", "remove_stale_builds",
           "BuiltLibrary", "build_library", "evict"]

PACKAGE_SOURCES = ("bdf.h", "bdf.c", "loop.c")
"""The integrator and its driver: plain C, package data of flnn_sym.simulation.csim."""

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
    :func:`flnn_sym.simulation.simulate.simulate` with ``backend="auto"`` falls back to CVODES on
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
    The same variable as the caches of :mod:`flnn_sym.certify.inertia` and
    :mod:`flnn_sym.proof.store`; read at every call.
    """
    return disk_cache_location("csim")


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


STALE_SECONDS = 3600.0
"""Age after which a build's leftover (partial library, scratch directory) is stale whatever
its owner: a build takes seconds (its compiler calls time out after 600 s). [s]"""

SCRATCH_PREFIX = "flnn_csim_"
"""Prefix of a build's scratch directory in the system's temporary directory."""

_TAG = re.compile(r"(\d+)@([A-Za-z0-9-]*)")


def owner_tag() -> str:
    """``<pid>@<host>`` of this process, as build leftovers carry it in their names.

    Returns
    -------
    str
        The process id and the host name (letters, digits and ``-`` only).

    Notes
    -----
    :func:`remove_stale_builds` removes an entry of this host whose process is gone; one of
    another host (a cache on a shared file system) only by its age.
    """
    host = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:64]
    return f"{os.getpid()}@{host}"


def _process_gone(tag: str) -> bool:
    """The owner named by ``<pid>@<host>`` is known to be gone (this host, no such pid)."""
    match = _TAG.fullmatch(tag)
    if match is None or match.group(2) != owner_tag().partition("@")[2]:
        return False
    pid = int(match.group(1))
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (PermissionError, OverflowError):
        return False
    return False


def remove_stale_builds(root: Path | None, *, now: float | None = None) -> list[Path]:
    """Remove the leftovers of killed builds: partial libraries and scratch directories.

    Parameters
    ----------
    root : Path or None
        The cache directory (:func:`cache_root`); None: only the scratch directories.
    now : float or None
        The time to measure ages against (default: now). [s since the epoch]

    Returns
    -------
    list of Path
        What was removed.

    Notes
    -----
    In ``root``: the partial libraries ``.<key>.<pid>@<host>.<random>.so.tmp`` and the
    partial digests ``.<key>.so.sha256.<random>.tmp``; in the system's temporary directory:
    the scratch directories ``flnn_csim_<pid>@<host>_<random>``. An entry is stale when its
    process (of this host) is gone, or when it is older than :data:`STALE_SECONDS`; only
    entries of this user that are not symbolic links are touched, and nothing else. A
    concurrent builder whose partial is removed (its process alive on another host, past
    the age) fails to store its library and runs from its scratch copy.
    """
    now = time.time() if now is None else now
    uid = os.getuid() if hasattr(os, "getuid") else None
    places = [(Path(tempfile.gettempdir()),
               re.compile(re.escape(SCRATCH_PREFIX) + r"(?:(\d+@[A-Za-z0-9-]*)_)?.+"), True)]
    if root is not None:
        places.append((root, re.compile(r"\.[0-9a-f]{64}\.(?:(\d+@[A-Za-z0-9-]*)\.)?"
                                        r".*\.so\.tmp|\.[0-9a-f]{64}\.so\.sha256\..*\.tmp"),
                       False))
    removed = []
    for directory, pattern, is_directory in places:
        try:
            entries = list(os.scandir(directory))
        except OSError:
            continue
        for entry in entries:
            match = pattern.fullmatch(entry.name)
            if match is None:
                continue
            try:
                info = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            if entry.is_symlink() or (uid is not None and info.st_uid != uid) or \
                    entry.is_dir(follow_symlinks=False) != is_directory:
                continue
            tag = match.group(1)
            if not (now - info.st_mtime > STALE_SECONDS or (tag and _process_gone(tag))):
                continue
            path = Path(entry.path)
            try:
                if is_directory:
                    shutil.rmtree(path)
                else:
                    path.unlink()
            except OSError:
                continue
            removed.append(path)
    return removed


class BuiltLibrary(NamedTuple):
    """The outcome of :func:`build_library`.

    Parameters
    ----------
    path : Path
        The library: in the cache, or (compiled without a usable cache) in the scratch
        directory.
    key : str
        Its :func:`library_key`.
    compiled : bool
        Whether it was compiled now (False: read from the cache).
    scratch_copy : Path or None
        When compiled now: the library in the scratch directory (the same bytes), which a
        process that had loaded an older file at ``path`` must load instead.
    cache_note : str or None
        Why the cache was not used, when it could not be (None: it was, or it is off).

    Notes
    -----
    :func:`flnn_sym.simulation.csim.library.compiled_loop` loads ``path`` (``scratch_copy`` after an
    eviction) and carries ``cache_note`` into ``CompiledLoop.cache_note``.
    """

    path: Path
    key: str
    compiled: bool
    scratch_copy: Path | None
    cache_note: str | None


def _store(root: Path, key: str, built: Path) -> Path:
    """Copy ``built`` into the cache as ``<key>.so`` with its digest; both renamed into place."""
    root.mkdir(parents=True, exist_ok=True)
    remove_stale_builds(root)
    library = root / f"{key}.so"
    fd, partial = tempfile.mkstemp(prefix=f".{key}.{owner_tag()}.", suffix=".so.tmp",
                                   dir=root)
    os.close(fd)
    try:
        shutil.copyfile(built, partial)
        digest = _file_sha256(Path(partial))
        os.chmod(partial, 0o755)
        os.replace(partial, library)
    finally:
        Path(partial).unlink(missing_ok=True)
    write_text(library.with_name(library.name + ".sha256"), digest + "\n")
    return library


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def build_library(loop: ClosedLoop, command: tuple[str, ...], root: Path | None,
                  scratch: Path, *, reuse: bool = True) -> BuiltLibrary:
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
        An existing temporary directory for the sources and the library compiled now (the
        caller loads it before removing the directory).
    reuse : bool
        Use a cached library (False: compile anew and replace it, e.g. after one failed
        to load).

    Returns
    -------
    BuiltLibrary
        The library's path, key, whether it was compiled now, its scratch copy and, when
        the cache could not be used, why.

    Raises
    ------
    CompilerUnavailable
        When the compiler fails.

    Notes
    -----
    A cached library is used only when its bytes match the sha256 stored beside it; else
    (a half-written or corrupted file, or a writer that stopped between the two renames) it
    is built again and renamed over. The library is compiled in ``scratch`` and copied into
    the cache through a temporary file, so a reader never sees a partial one. A cache that
    cannot be read or written (an ``OSError``: no permission, a regular file in its path)
    leaves the library in ``scratch``, with the reason in ``cache_note``.
    """
    sources = write_sources(loop, scratch)
    key = library_key(sources, command)
    if root is not None and reuse and _verified(root / f"{key}.so"):
        return BuiltLibrary(root / f"{key}.so", key, False, None, None)
    built = scratch / f"{key}.so"
    _compile(command, scratch, built)
    if root is None:
        return BuiltLibrary(built, key, True, built, None)
    try:
        library = _store(root, key, built)
    except OSError as exc:
        note = (f"the cache {root} is not usable ({_reason(exc)}): compiled into a temporary "
                f"directory")
        return BuiltLibrary(built, key, True, built, note)
    return BuiltLibrary(library, key, True, built, None)


def evict(library: Path) -> str | None:
    """Remove a cached library and its digest (one that is intact but cannot be loaded).

    Parameters
    ----------
    library : Path
        ``<key>.so`` in the cache.

    Returns
    -------
    str or None
        Why it could not be removed (None: removed, or already gone).

    Notes
    -----
    A process that has it loaded keeps its mapping; the next build writes a new one.
    """
    try:
        library.with_name(library.name + ".sha256").unlink(missing_ok=True)
        library.unlink(missing_ok=True)
    except OSError as exc:
        return _reason(exc)
    return None
