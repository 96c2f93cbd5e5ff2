"""The benchmarks of the source checkout, found from an installed package.

The benchmarks (speed against baselines run in the same process) are developer tools and live
beside the package, in ``benchmarks/`` at the root of the source checkout, not inside it.
``flnn-sym bench`` and the C-step timing of ``flnn-sym report`` (``timing.json``) load them
through :func:`benchmarks_module`: from the checkout the package was imported from (an
editable install or a run from the checkout), else from ``benchmarks/`` in the current
directory.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["BenchmarksMissing", "benchmarks_root", "benchmarks_module"]


class BenchmarksMissing(RuntimeError):
    """No ``benchmarks/`` directory is reachable (an installed package run outside its
    source checkout).

    Notes
    -----
    Its message is one line that says where the benchmarks were looked for.
    """


def benchmarks_root() -> Path | None:
    """The directory that holds ``benchmarks/``, or None.

    Returns
    -------
    pathlib.Path or None
        The parent of the package's directory when it holds ``benchmarks/bench.py``, else the
        current directory when it does, else None.

    Notes
    -----
    Looked up on every call; nothing is cached.
    """
    for root in (Path(__file__).resolve().parents[1], Path.cwd()):
        if (root / "benchmarks" / "bench.py").is_file():
            return root
    return None


def benchmarks_module(name: str) -> ModuleType:
    """Import ``benchmarks.<name>`` of the source checkout.

    Parameters
    ----------
    name : str
        ``bench`` or ``c_step``.

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    BenchmarksMissing
        When no checkout with ``benchmarks/`` is reachable.

    Notes
    -----
    The checkout's root is put first on ``sys.path`` once, so that ``benchmarks`` imports
    as a package.
    """
    root = benchmarks_root()
    if root is None:
        raise BenchmarksMissing("the benchmarks live in the source checkout (benchmarks/bench.py)"
                                "; run from its root")
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return importlib.import_module(f"benchmarks.{name}")
