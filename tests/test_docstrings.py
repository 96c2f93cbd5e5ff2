"""Every public name of every flnn_sym module has a numpydoc docstring (STYLE 7).

Modules are discovered with pkgutil (subpackages too), so a new stage is checked as soon as
it exists. For each function, class and public method listed in (or belonging to a class
listed in) a module's ``__all__``: a docstring with a Notes section; a Parameters section
that documents every argument, when there are arguments; a Returns section for functions
and methods.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest
from numpydoc.docscrape import NumpyDocString

import flnn_sym

MODULES = sorted(info.name for info in pkgutil.walk_packages(flnn_sym.__path__,
                                                             prefix="flnn_sym."))
"""Every module, subpackages (flnn_sym.verify, flnn_sym.codegen) included."""


def test_modules_are_discovered():
    assert {"flnn_sym.scenario", "flnn_sym.model.paper", "flnn_sym.certify.inertia",
            "flnn_sym.expressions", "flnn_sym.derivation.checks", "flnn_sym.cli"} <= set(MODULES)


def _documented_names(doc: NumpyDocString) -> set[str]:
    """Names in the Parameters section; ``a, b : float`` documents both a and b."""
    names = set()
    for param in doc["Parameters"]:
        for name in param.name.split(","):
            names.add(name.strip().lstrip("*"))
    return names


def _arguments(obj) -> list[str]:
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return []
    return [name for name, p in signature.parameters.items()
            if name not in ("self", "cls")
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _problems(obj, label: str, *, needs_returns: bool) -> list[str]:
    raw = inspect.getdoc(obj) if obj.__doc__ else None
    if not raw:
        return [f"{label}: no docstring"]
    doc = NumpyDocString(raw)
    problems = []
    arguments = _arguments(obj)
    if arguments:
        if not doc["Parameters"]:
            problems.append(f"{label}: no Parameters section")
        missing = [a for a in arguments if a not in _documented_names(doc)]
        if missing:
            problems.append(f"{label}: arguments not documented: {', '.join(missing)}")
    if needs_returns and not (doc["Returns"] or doc["Yields"]):
        problems.append(f"{label}: no Returns section")
    if not doc["Notes"]:
        problems.append(f"{label}: no Notes section")
    return problems


def _public_methods(cls):
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, property):
            yield name, member, "property"
        elif isinstance(member, (staticmethod, classmethod)):
            yield name, member.__func__, "method"
        elif inspect.isfunction(member):
            yield name, member, "method"


def _module_problems(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    problems = []
    if not module.__doc__:
        problems.append(f"{module_name}: no module docstring")
    if not hasattr(module, "__all__"):
        return problems + [f"{module_name}: no __all__"]
    for name in module.__all__:
        obj = getattr(module, name)
        label = f"{module_name}.{name}"
        if getattr(obj, "__module__", None) != module_name:
            continue  # re-exported (flnn_sym/__init__) or a constant; checked where defined
        if inspect.isclass(obj):
            problems += _problems(obj, label, needs_returns=False)
            for method_name, method, kind in _public_methods(obj):
                method_label = f"{label}.{method_name}"
                if kind == "property":
                    if not (method.__doc__ or "").strip():
                        problems.append(f"{method_label}: no docstring")
                else:
                    problems += _problems(method, method_label, needs_returns=True)
        elif inspect.isfunction(obj):
            problems += _problems(obj, label, needs_returns=True)
    return problems


@pytest.mark.parametrize("module_name", MODULES)
def test_docstrings(module_name):
    problems = _module_problems(module_name)
    assert not problems, "\n".join(problems)


def test_the_checker_finds_gaps():
    """The checker itself: a function with an undocumented argument and no sections fails."""
    def bad(x, y):
        """Do something.

        Parameters
        ----------
        x : float
            Documented.
        """
    problems = _problems(bad, "bad", needs_returns=True)
    assert "bad: arguments not documented: y" in problems
    assert "bad: no Returns section" in problems
    assert "bad: no Notes section" in problems

    def good(x, y):
        """Do something.

        Parameters
        ----------
        x, y : float
            Both documented.

        Returns
        -------
        float
            Their sum.

        Notes
        -----
        None.
        """
    assert _problems(good, "good", needs_returns=True) == []
