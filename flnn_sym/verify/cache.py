"""The cache policy of :mod:`flnn_sym.verify`: ``functools.lru_cache`` keyed by values.

Objects that are not hashable (a certificate with its arrays, a design) enter a cache key
through :class:`Keyed`: the key is a digest of their numbers (:func:`digest`), never their
identity.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Keyed", "digest"]


def digest(*arrays) -> str:
    """A short SHA-256 of strings and of the float bytes of arrays.

    Parameters
    ----------
    *arrays : str or array_like
        The values.

    Returns
    -------
    str
        16 hex digits.

    Notes
    -----
    Floats are hashed exactly (their bytes), so equal digests mean equal numbers.
    """
    h = hashlib.sha256()
    for a in arrays:
        if isinstance(a, str):
            h.update(a.encode())
        else:
            h.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Keyed:
    """A value that hashes and compares by a key of its numbers, for ``lru_cache``.

    Parameters
    ----------
    key : tuple
        Hashable values (e.g. a :func:`digest`) that determine what is built from ``value``.
    value : object
        The (unhashable) object itself; not part of the comparison.

    Notes
    -----
    The cache keeps the first ``value`` seen for a key; any other with the same key has the
    same numbers, so it builds the same thing.
    """

    key: tuple
    value: object = field(compare=False)
