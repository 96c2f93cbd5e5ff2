"""Builds of ``flnn-sym report`` that a killed run left behind: found by owner and age, removed."""

from __future__ import annotations

import os
import re
import shutil
import socket
import time
from pathlib import Path

__all__ = ["STALE_SECONDS", "remove_stale_builds"]


STALE_SECONDS = 24 * 3600.0
"""A temporary report directory of a run that cannot be told alive or dead (another host,
an older name without its owner) is removed once nothing in it has changed for this long."""


def _host() -> str:
    """This machine's name as it appears in the names of temporary directories."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def _owner() -> str:
    """``<host>-<pid>``: who owns a temporary directory, written into its name."""
    return f"{_host()}-{os.getpid()}"


_BUILD = re.compile(r"^\..+\.build\.(?:(?P<host>[A-Za-z0-9-]+)-(?P<pid>\d+)\.)?[A-Za-z0-9_]{8}$")


_WORK = re.compile(r"^flnn_sym_report_(?:(?P<host>[A-Za-z0-9-]+)-(?P<pid>\d+)\.)?[A-Za-z0-9_]{8}$")


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (an unknown answer counts as yes)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError, ValueError):    # PermissionError: it exists, not ours
        return True
    return True


def _latest_change(path: Path) -> float:
    """The latest modification time of ``path`` and of everything under it (no symlink
    followed): a run that is still writing keeps it recent."""
    latest = path.lstat().st_mtime
    stack = [path]
    while stack:
        try:
            with os.scandir(stack.pop()) as entries:
                for entry in entries:
                    latest = max(latest, entry.stat(follow_symlinks=False).st_mtime)
                    if entry.is_dir(follow_symlinks=False):
                        stack.append(Path(entry.path))
        except OSError:
            continue
    return latest


def remove_stale_builds(directory: str | Path, *, now: float | None = None) -> list[Path]:
    """Remove the temporary report directories that killed runs left in ``directory``.

    Parameters
    ----------
    directory : str or Path
        Where :func:`build_report` assembles reports (the parent of the report directory)
        or keeps its scratch space (the system's temporary directory).
    now : float or None
        The current time (``time.time()``); for tests.

    Returns
    -------
    list of Path
        The directories removed.

    Notes
    -----
    Only directories named as :func:`build_report` names them are considered
    (``.<report>.build.<host>-<pid>.<random>`` and ``flnn_sym_report_<host>-<pid>.<random>``,
    and the older names without ``<host>-<pid>``), never a symlink. One is stale when its
    owner, a process of this host, no longer exists; or, when the owner cannot be checked
    (another host, no owner in the name) or its number now belongs to another process, when
    nothing under it has changed for :data:`STALE_SECONDS`. A directory of a run that is
    still alive on this host is never removed, nor this process's own.
    """
    directory = Path(directory)
    now = time.time() if now is None else now
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    host = _host()
    for entry in entries:
        match = _BUILD.match(entry.name) or _WORK.match(entry.name)
        if match is None or not entry.is_dir(follow_symlinks=False):
            continue
        path = Path(entry.path)
        pid = int(match["pid"]) if match["pid"] else None
        if pid is not None and match["host"] == host:
            if pid == os.getpid():
                continue
            stale = not _alive(pid) or now - _latest_change(path) > STALE_SECONDS
        else:
            stale = now - _latest_change(path) > STALE_SECONDS
        if stale:
            shutil.rmtree(path, ignore_errors=True)
            if not path.exists():
                removed.append(path)
    return removed
