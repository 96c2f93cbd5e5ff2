"""The desired trajectory q_d(t) and the disturbance τ_d(t) as CasADi functions of time.

The scenario gives both as whitelisted text (:mod:`flnn_sym.expressions`); q̇_d and q̈_d are
obtained here by symbolic differentiation, never asked of the user.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import sympy as sp

from .caches import cached
from .expressions import T, parse_time_expression, to_casadi

if TYPE_CHECKING:
    # the argument's type only, from the module that defines it: the scenario parser checks
    # q_d and τ_d with this module, which therefore imports no part of the scenario at run time
    from .scenario.schema import Trajectory

__all__ = ["TrajectoryExpressions", "trajectory_expressions", "trajectory_function"]


class TrajectoryExpressions:
    """SymPy expressions of q_d, q̇_d, q̈_d and τ_d.

    Parameters
    ----------
    trajectory : Trajectory
        The scenario's text.

    Notes
    -----
    Attributes ``q_d, dq_d, ddq_d, tau_d`` are (2, 1) SymPy matrices in :data:`T`.
    """

    def __init__(self, trajectory: Trajectory) -> None:
        self.q_d = sp.Matrix([parse_time_expression(s) for s in trajectory.q_d])
        self.dq_d = self.q_d.diff(T)
        self.ddq_d = self.dq_d.diff(T)
        self.tau_d = sp.Matrix([parse_time_expression(s) for s in trajectory.tau_d])


@cached(maxsize=32)
def trajectory_expressions(trajectory: Trajectory) -> TrajectoryExpressions:
    """Parse and differentiate the scenario's trajectory (cached).

    Parameters
    ----------
    trajectory : Trajectory
        The scenario's text.

    Returns
    -------
    TrajectoryExpressions
        q_d, q̇_d, q̈_d, τ_d.

    Notes
    -----
    Differentiation is exact (SymPy).
    """
    return TrajectoryExpressions(trajectory)


@cached(maxsize=32)
def trajectory_function(trajectory: Trajectory) -> ca.Function:
    """q_d, q̇_d, q̈_d and τ_d as one named CasADi function of t.

    Parameters
    ----------
    trajectory : Trajectory
        The scenario's text.

    Returns
    -------
    casadi.Function
        ``flnn_trajectory(t) -> (q_d, dq_d, ddq_d, tau_d)``, each (2, 1).

    Notes
    -----
    Built once from the SymPy expressions with :func:`flnn_sym.expressions.to_casadi`.
    """
    ex = trajectory_expressions(trajectory)
    t = ca.SX.sym("t")
    outs = [ca.vertcat(*[to_casadi(sp.sympify(v), {T: t}) for v in m])
            for m in (ex.q_d, ex.dq_d, ex.ddq_d, ex.tau_d)]
    return ca.Function("flnn_trajectory", [t], outs, ["t"], ["q_d", "dq_d", "ddq_d", "tau_d"])
