"""Atomic file output: nothing already written is lost or left half-written.

Every file flnn_sym writes goes through :func:`write_text` or :func:`write_bytes`, which
write a temporary file in the target's directory and rename it over the target; a whole
output directory can be replaced at once with :func:`replace_directory`.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["write_text", "write_bytes", "write_json", "replace_directory", "json_text"]


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    Parameters
    ----------
    path : str or Path
        Target file; its directory is created if missing.
    data : bytes
        Content.

    Returns
    -------
    Path
        The target.

    Notes
    -----
    An interrupted write leaves the previous file intact.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 text atomically.

    Parameters
    ----------
    path : str or Path
        Target file.
    text : str
        Content; written with ``\\n`` line ends.

    Returns
    -------
    Path
        The target.

    Notes
    -----
    See :func:`write_bytes`.
    """
    return write_bytes(path, text.encode("utf-8"))


def json_text(obj: object) -> str:
    """Serialise ``obj`` as deterministic JSON (indent 2, keys in insertion order).

    Parameters
    ----------
    obj : object
        JSON-serialisable data; floats must be finite.

    Returns
    -------
    str
        The text, ending in a newline.

    Notes
    -----
    ``allow_nan=False``: a NaN in a result is an error, not a silent ``NaN`` token.
    """
    return json.dumps(obj, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def write_json(path: str | Path, obj: object) -> Path:
    """Write ``obj`` as deterministic JSON, atomically.

    Parameters
    ----------
    path : str or Path
        Target file.
    obj : object
        JSON-serialisable data.

    Returns
    -------
    Path
        The target.

    Notes
    -----
    See :func:`json_text`.
    """
    return write_text(path, json_text(obj))


def replace_directory(target: str | Path, build: Path) -> Path:
    """Move the fully written directory ``build`` into place as ``target``.

    Parameters
    ----------
    target : str or Path
        Where the directory should end up; an existing one is replaced.
    build : Path
        A complete directory on the same file system (e.g. a sibling temporary directory).

    Returns
    -------
    Path
        The target.

    Notes
    -----
    The old directory is first renamed aside, then the new one renamed in, then the old one
    removed; at every instant either the old or the new complete directory exists.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
        os.rmdir(old)
        os.replace(target, old)
    os.replace(build, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return target
