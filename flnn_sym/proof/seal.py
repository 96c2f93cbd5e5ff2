"""Seals on stored proofs: an entry read back from disk is used only when its seal holds.

A stored proof is data: a JSON file that says "max ‖f − Wᵀφ‖ <= U on S" can be edited to a
smaller U that no branch and bound ever proved, and a reader that only re-evaluates the
attained point would take it. So every entry the tool reads back carries a seal it checks
before it looks at a number:

- **The user's cache** (``$FLNN_SYM_CACHE_DIR``): HMAC-SHA256 of the entry's canonical JSON
  under a key private to that cache (``<cache>/seal.key``, 32 random bytes, created with mode
  0600 on first use). An entry written by the tool verifies; an edited one, or one copied
  from another cache, does not and is ignored (the proof is computed again).
- **Entries shipped with the package** (``flnn_sym/proof/proved/``): SHA-256 of the file's
  bytes, listed in :data:`flnn_sym.proof.shipped.DIGESTS` (code, written together with the
  entries by the maintainer's ship commands). An entry not listed, or whose bytes changed, is
  ignored.

The seal protects the cache against edits and corruption; it is no signature against someone
who can also edit the package or read the key.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import tempfile
from pathlib import Path

from ..caches import disk_cache_dir

__all__ = ["canonical", "seal", "sealed", "seal_holds", "shipped_holds", "file_digest",
           "KEY_NAME"]

KEY_NAME = "seal.key"
"""The key's file name in the root of the user's cache."""


def canonical(entry: dict) -> bytes:
    """The bytes an entry's seal is computed over: its JSON, sorted, without ``seal``.

    Parameters
    ----------
    entry : dict
        A stored entry.

    Returns
    -------
    bytes
        UTF-8 JSON with sorted keys and no insignificant blanks.

    Notes
    -----
    Floats are written by ``repr``, which reads back exactly, so a parsed entry re-serialises
    to the same bytes.
    """
    body = {k: v for k, v in entry.items() if k != "seal"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"),
                      allow_nan=False).encode()


def _key(create: bool) -> bytes | None:
    """The cache's key (created on first use when ``create``); None without a usable cache."""
    root = disk_cache_dir("")
    if root is None:
        return None
    path = root / KEY_NAME
    try:
        data = path.read_bytes()
        return data if len(data) == 32 else None
    except OSError:
        if not create:
            return None
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=root, prefix=".key-")
        try:
            os.fchmod(fd, 0o600)
            os.write(fd, secrets.token_bytes(32))
        finally:
            os.close(fd)
        try:
            os.link(tmp, path)            # atomic, and never replaces a key another run made
        except FileExistsError:
            pass
        finally:
            os.unlink(tmp)
        data = path.read_bytes()
        return data if len(data) == 32 else None
    except OSError:
        return None


def seal(entry: dict) -> str | None:
    """The HMAC-SHA256 seal of an entry under the user's cache key.

    Parameters
    ----------
    entry : dict
        The entry (its ``seal`` field, if any, is not sealed).

    Returns
    -------
    str or None
        The hex seal; None when there is no usable cache (nothing is then stored).

    Notes
    -----
    Creates the key on first use.
    """
    key = _key(create=True)
    return None if key is None else hmac.new(key, canonical(entry), hashlib.sha256).hexdigest()


def sealed(entry: dict) -> dict | None:
    """The entry with its ``seal`` field, or None when there is no usable cache.

    Parameters
    ----------
    entry : dict
        The entry to store.

    Returns
    -------
    dict or None
        A copy with ``seal`` set.

    Notes
    -----
    What the stores write to the user's cache.
    """
    value = seal(entry)
    return None if value is None else {**entry, "seal": value}


def seal_holds(entry: dict) -> bool:
    """Whether an entry of the user's cache carries a valid seal.

    Parameters
    ----------
    entry : dict
        The parsed entry.

    Returns
    -------
    bool
        True when its ``seal`` is the HMAC of its content under the cache's key.

    Notes
    -----
    Constant-time comparison; an entry without a key to check it against does not hold.
    """
    key = _key(create=False)
    claimed = entry.get("seal") if isinstance(entry, dict) else None
    if key is None or not isinstance(claimed, str):
        return False
    try:
        expected = hmac.new(key, canonical(entry), hashlib.sha256).hexdigest()
    except (TypeError, ValueError):
        return False
    return hmac.compare_digest(expected, claimed)


def file_digest(data: bytes) -> str:
    """SHA-256 of a file's bytes (hex).

    Parameters
    ----------
    data : bytes
        The file's content.

    Returns
    -------
    str
        The digest.

    Notes
    -----
    The digest :data:`flnn_sym.proof.shipped.DIGESTS` lists per shipped entry.
    """
    return hashlib.sha256(data).hexdigest()


def shipped_holds(path: Path, data: bytes) -> bool:
    """Whether a shipped entry is one the package lists, byte for byte.

    Parameters
    ----------
    path : Path
        The entry's file (its name is looked up).
    data : bytes
        Its content.

    Returns
    -------
    bool
        True when :data:`flnn_sym.proof.shipped.DIGESTS` lists its name with this digest.

    Notes
    -----
    The list is code, written by the ship commands together with the entries.
    """
    from .shipped import DIGESTS

    expected = DIGESTS.get(Path(path).name)
    return expected is not None and hmac.compare_digest(expected, file_digest(data))
