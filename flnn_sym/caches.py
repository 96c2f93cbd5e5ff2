"""The one cache policy of the package: registered ``lru_cache``\\ s and read-only arrays.

Every in-memory cache is a :func:`functools.lru_cache` made by :func:`cached`, which also
registers it, so that :func:`clear_caches` empties all of them at once (a test that changes
a module, a long-running process that wants its memory back). No cache is keyed by
``id()``: keys are the frozen, hashable scenario dataclasses themselves.

A cached object is shared by every later caller, so the arrays inside it must not be
writable: :func:`readonly` returns a read-only copy, and :func:`freeze_arrays` (called from
a frozen dataclass's ``__post_init__``) makes every ndarray field read-only. Mutating one
then raises ``ValueError: assignment destination is read-only`` instead of silently
changing the value for everybody else.

A cache on disk holds data, not proof: what is read back is re-checked before it is used
(see :func:`flnn_sym.certify.inertia.inertia_bounds`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["cached", "clear_caches", "registered_caches", "readonly", "freeze_arrays",
           "disk_cache_dir", "disk_cache_location", "disk_cache_failed"]

_F = TypeVar("_F", bound=Callable[..., Any])
_REGISTRY: list[Any] = []


def cached(maxsize: int | None = 128) -> Callable[[_F], _F]:
    """Decorator: :func:`functools.lru_cache` with ``maxsize``, registered for :func:`clear_caches`.

    Parameters
    ----------
    maxsize : int or None
        Most entries kept (least recently used dropped first); None is unbounded.

    Returns
    -------
    callable
        The decorator. The wrapped function keeps ``cache_info()`` and ``cache_clear()``.

    Notes
    -----
    Arguments must be hashable: the frozen scenario dataclasses, tuples, strings, numbers.
    A cache keyed by ``id()`` would hand a dead object's entry to a new object at the same
    address; these are keyed by value.
    """
    def decorate(func: _F) -> _F:
        wrapper = functools.lru_cache(maxsize=maxsize)(func)
        _REGISTRY.append(wrapper)
        return wrapper  # type: ignore[return-value]
    return decorate


def registered_caches() -> tuple[Any, ...]:
    """Return every function cached with :func:`cached`, in registration order.

    Returns
    -------
    tuple of callable
        Each has ``cache_info()`` and ``cache_clear()``.

    Notes
    -----
    A function is registered when its module is imported.
    """
    return tuple(_REGISTRY)


def clear_caches() -> None:
    """Empty every cache registered by :func:`cached`.

    Returns
    -------
    None
        Afterwards ``cache_info().currsize`` is 0 for each of :func:`registered_caches`.

    Notes
    -----
    Only the caches of modules already imported exist to be cleared. The disk cache of the
    inertia bounds is not touched (it is keyed by the source of the modules it depends on, and
    re-checked when read).
    """
    for func in _REGISTRY:
        func.cache_clear()


def readonly(array: Any, dtype: Any = float) -> np.ndarray:
    """Return a read-only copy of ``array``.

    Parameters
    ----------
    array : array_like
        The values.
    dtype : data-type
        Of the copy (default float; None keeps the input's).

    Returns
    -------
    ndarray
        A new array with ``flags.writeable`` False; the input is left as it was.

    Notes
    -----
    A copy, so that a caller's own array is neither frozen nor shared.
    """
    out = np.array(array, dtype=dtype, copy=True)
    out.flags.writeable = False
    return out


def freeze_arrays(instance: Any) -> None:
    """Make every ndarray field of a (frozen) dataclass instance read-only, in place.

    Parameters
    ----------
    instance : dataclass instance
        Called from its ``__post_init__``; each field holding an ndarray is replaced by a
        read-only copy (``object.__setattr__``, since the dataclass is frozen).

    Returns
    -------
    None
        The fields are replaced.

    Notes
    -----
    A field that is already read-only and owns its data is kept as it is; a read-only view
    of a writable array is copied, since it would change with its base.
    """
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if isinstance(value, np.ndarray) and (value.flags.writeable or value.base is not None):
            object.__setattr__(instance, f.name, readonly(value, dtype=None))


_USABLE: set[str] = set()
"""Cache directories found writable in this process (probed once each)."""

_UNUSABLE: set[str] = set()
"""Cache directories that could not be used in this process (never probed again)."""

_NOTICED: set[str] = set()
"""Cache roots already reported on stderr (each is reported once per process)."""


def disk_cache_location(name: str) -> Path | None:
    """Where the user's on-disk cache for one kind of entry is configured, not probed.

    Parameters
    ----------
    name : str
        The kind's sub-directory.

    Returns
    -------
    Path or None
        ``$FLNN_SYM_CACHE_DIR/<name>``, else ``~/.cache/flnn_sym/<name>``; None when caching
        is ``off`` or no home directory resolves.

    Notes
    -----
    For a cache that handles an unusable location itself and says so in its results (the
    compiled closed loops of :mod:`flnn_sym.simulation.csim`); every other cache uses
    :func:`disk_cache_dir`.
    """
    root = os.environ.get("FLNN_SYM_CACHE_DIR", "")
    if root.strip().lower() == "off":
        return None
    if not root.strip():
        try:
            root = str(Path.home() / ".cache" / "flnn_sym")
        except (RuntimeError, KeyError):
            return None
    return Path(root) / name if name else Path(root)


def disk_cache_dir(name: str) -> Path | None:
    """The user's on-disk cache for one kind of entry, or None when there is none to use.

    Parameters
    ----------
    name : str
        The kind's sub-directory (``proofs``, ``tune``, ``csim``; empty for the root).

    Returns
    -------
    Path or None
        ``$FLNN_SYM_CACHE_DIR/<name>``, else ``~/.cache/flnn_sym/<name>`` (an empty
        ``FLNN_SYM_CACHE_DIR`` counts as unset); None when ``FLNN_SYM_CACHE_DIR`` is ``off``
        (any case, surrounding blanks ignored), and None when the directory cannot be
        created or written (a regular file in its place, no permission, a read-only file
        system): the command then runs without the disk cache, and says so once on stderr.

    Notes
    -----
    Read at every call, so a test or a re-check that sets the variable takes effect at
    once. The directory is created here and probed once per process with a temporary file
    (removed again); a cache only saves time, so no command stops because of it.
    """
    root = os.environ.get("FLNN_SYM_CACHE_DIR", "")
    if root.strip().lower() == "off":
        return None
    if not root.strip():
        try:
            root = str(Path.home() / ".cache" / "flnn_sym")
        except (RuntimeError, KeyError) as exc:   # no home directory to resolve
            disk_cache_failed(Path("~/.cache/flnn_sym"), exc)
            return None
    path = Path(root) / name if name else Path(root)
    key = str(path.absolute())
    if key in _USABLE:
        return path
    if key in _UNUSABLE:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except (OSError, ValueError) as exc:          # ValueError: a NUL byte in the path
        disk_cache_failed(path, exc)
        return None
    _USABLE.add(key)
    return path


def disk_cache_failed(directory: Path, error: BaseException) -> None:
    """Stop using the cache directory ``directory`` in this process, and say so once.

    Parameters
    ----------
    directory : Path
        The cache directory that could not be created, read or written.
    error : BaseException
        Why (an ``OSError``, usually).

    Returns
    -------
    None
        Later :func:`disk_cache_dir` calls for it return None; one line goes to stderr the
        first time a directory under the same root fails.

    Notes
    -----
    For writers that meet an error after :func:`disk_cache_dir` found the directory usable
    (the disk filled up, the permissions changed).
    """
    directory = Path(directory)
    _USABLE.discard(str(directory.absolute()))
    _UNUSABLE.add(str(directory.absolute()))
    root = os.environ.get("FLNN_SYM_CACHE_DIR", "").strip() or "~/.cache/flnn_sym"
    if root in _NOTICED:
        return
    _NOTICED.add(root)
    reason = getattr(error, "strerror", None) or type(error).__name__
    for place in (directory, *directory.parents):   # name the file in the way, if one is
        if place.exists() or place.is_symlink():
            if not place.is_dir():
                reason = f"{place} is a file, not a directory"
            break
    print(f"flnn-sym: note: the disk cache {directory} cannot be used ({reason}); running "
          f"without it (set FLNN_SYM_CACHE_DIR to a writable directory, or to off)",
          file=sys.stderr)
