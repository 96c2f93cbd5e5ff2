"""Certified design: the gain search of ``flnn-sym tune`` and its stored runs.

Import each name from the module that defines it; this ``__init__`` exports nothing, so that
the command line's parser can read the searched ranges (:mod:`flnn_sym.tune.parameters`,
NumPy and the scenario only) without importing CasADi, SciPy and the code generator the search
needs. :mod:`~flnn_sym.tune.parameters` (the searched range), :mod:`~flnn_sym.tune.designs`
(a point as a design and as a scenario), :mod:`~flnn_sym.tune.evaluation` (the closed-loop
runs and the sampled loop), :mod:`~flnn_sym.tune.sweep` (the Pareto sweep and the gain
search), :mod:`~flnn_sym.tune.search` (:func:`~flnn_sym.tune.search.tune`),
:mod:`~flnn_sym.tune.result` (the result and its files), :mod:`~flnn_sym.tune.store` (the
stored runs).
"""

__all__: list[str] = []
