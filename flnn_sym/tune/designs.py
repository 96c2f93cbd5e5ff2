"""A point of ``flnn-sym tune``'s searched range as a controller design and as a scenario.

:func:`design_from_parameters` gives the controller design the closed-loop runs and the
generated C of a point use (P solved for the point's gains and Q); :func:`tuned_scenario` the
scenario ``tuned.toml`` holds, validated by a round trip through TOML.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..design.controller import controller_design
from ..design.lyapunov_design import solve_lyapunov
from ..scenario import Scenario, scenario_from_toml, scenario_to_toml, state_matrices
from .parameters import _gains_of, _Q_of

__all__ = ["design_from_parameters", "tuned_scenario"]


def design_from_parameters(scenario: Scenario, values: dict, *, theorem: str = "thm2"):
    """The controller design of a point of the searched range.

    Parameters
    ----------
    scenario : Scenario
        Gains, nominal arm, network, certified c₀ and m.
    values : dict
        One value per key of :data:`~flnn_sym.tune.parameters.THM2_RANGES` (``thm2``) or
        :data:`~flnn_sym.tune.parameters.THM1_RANGES`, and
        optionally ``kp`` and ``kv`` (default: the scenario's gains).
    theorem : str
        ``thm2`` or ``thm1``.

    Returns
    -------
    design : ControllerDesign
        k_p, k_v, and P solving AᵀP + PA = −Q with A of those gains
        (:func:`flnn_sym.design.lyapunov_design.solve_lyapunov`).
    Q : (4, 4) ndarray
        The Q of the design.

    Raises
    ------
    ScenarioError
        When the gains break the scenario's own rules (``gains.kp``, ``gains.kv`` positive
        and finite; ``gains`` and ``theorem1.Q``: the Lyapunov rule
        :func:`flnn_sym.scenario.check_lyapunov` with the point's Q), naming the field.

    Notes
    -----
    Only the searched fields change; the rest is the scenario's design.
    """
    gains = _gains_of(scenario, values)
    base = controller_design(scenario)
    Q = _Q_of(values)
    A, _ = state_matrices(gains)
    P = solve_lyapunov(A, Q)
    n = scenario.flnn.neurons
    changes = {"kp": gains.kp, "kv": gains.kv, "P": P, "F": values["F"] * np.eye(n),
               "nu": values["nu"]}
    if theorem == "thm2":
        changes.update({"Gamma": values["Gamma"] * np.eye(5), "kappa2": values["kappa2"],
                        "kappa1": values["kappa1"]})
    else:
        changes["kappa"] = values["kappa"]
    return replace(base, **changes), Q


def tuned_scenario(scenario: Scenario, values: dict, *, theorem: str = "thm2") -> Scenario:
    """The scenario with a tuned design (what ``tuned.toml`` holds).

    Parameters
    ----------
    scenario : Scenario
        The scenario tuned.
    values : dict
        The design (see :func:`design_from_parameters`).
    theorem : str
        ``thm2`` or ``thm1``.

    Returns
    -------
    Scenario
        Named ``<name>_tuned_<theorem>``, validated by a round trip through TOML.

    Notes
    -----
    Q, F, ν and the gains are shared by both theorems in a scenario, so the tuned ones also
    change the Theorem 1 controller of the file.
    """
    Q = _Q_of(values)
    n = scenario.flnn.neurons
    rows = lambda a: tuple(tuple(float(v) for v in r) for r in a)  # noqa: E731
    theorem1 = replace(scenario.theorem1, Q=rows(Q), F=rows(values["F"] * np.eye(n)),
                       nu=float(values["nu"]),
                       kappa=float(values.get("kappa", scenario.theorem1.kappa)))
    theorem2 = scenario.theorem2
    if theorem == "thm2":
        theorem2 = replace(theorem2, kappa1=float(values["kappa1"]),
                           kappa2=float(values["kappa2"]),
                           Gamma=rows(values["Gamma"] * np.eye(5)))
    name = f"{scenario.name}_tuned_{theorem}"
    out = replace(scenario, name=name, description=f"{scenario.name} with the design "
                                                   f"flnn-sym tune found for {theorem}",
                  gains=_gains_of(scenario, values), theorem1=theorem1, theorem2=theorem2)
    return scenario_from_toml(scenario_to_toml(out))


