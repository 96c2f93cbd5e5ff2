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
(see :func:`flnn_sym.inertia.inertia_bounds`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["cached", "clear_caches", "registered_caches", "readonly", "freeze_arrays",
           "disk_cache_dir"]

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


def disk_cache_dir(name: str) -> Path | None:
    """The user's on-disk cache for one kind of entry, or None when caching is off.

    Parameters
    ----------
    name : str
        The kind's sub-directory (``proofs``, ``tune``, ``csim``; empty for the root).

    Returns
    -------
    Path or None
        ``$FLNN_SYM_CACHE_DIR/<name>``, else ``~/.cache/flnn_sym/<name>``; None when
        ``FLNN_SYM_CACHE_DIR`` is ``off`` (any case, surrounding blanks ignored).

    Notes
    -----
    Read at every call, so a test or a re-check that sets the variable takes effect at
    once. The directory is not created here.
    """
    root = os.environ.get("FLNN_SYM_CACHE_DIR")
    if root is None:
        root = str(Path.home() / ".cache" / "flnn_sym")
    if root.strip().lower() == "off":
        return None
    return Path(root) / name if name else Path(root)
