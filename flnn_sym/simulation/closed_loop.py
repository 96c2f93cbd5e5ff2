"""The closed loop as a value, and the one builder of its CVODES integrator.

Stage after :mod:`flnn_sym.design.controller`, before :mod:`flnn_sym.simulation.simulate` and
:mod:`flnn_sym.verify`, which both integrate through :func:`closed_loop_integrator`: a
closed loop is named by hashable values (:class:`ClosedLoop`), and every integrator is built
once per (loop, grid, tolerances, constants) and reused (``functools.lru_cache``, no
identity-keyed caches). :func:`flnn_sym.clear_caches` empties both caches.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca

from ..caches import cached
from ..design.controller import ConstantsLayout, ControllerFunctions, controller_functions
from ..design.theorem import Theorem
from ..model.base import RobotModel
from ..scenario import FLNNConfig, Trajectory

__all__ = ["ClosedLoop", "closed_loop_functions", "closed_loop_integrator"]


@dataclass(frozen=True)
class ClosedLoop:
    """A closed loop, named by values: controller, network, trajectory, optional fault.

    Parameters
    ----------
    controller : str
        One of :data:`flnn_sym.design.controller.CONTROLLERS` (a
        :class:`flnn_sym.design.theorem.Theorem`
        is one).
    flnn : FLNNConfig
        The network.
    trajectory : Trajectory
        q_d(t), τ_d(t).
    flip_weight_sign : bool
        The fault ``weight_sign`` of :mod:`flnn_sym.verify`: the learning term of the weight
        law (12)/(26) has its sign flipped.
    robot : RobotModel or None
        The arm; None is the paper's two-link arm.

    Notes
    -----
    Hashable and compared by value, so it keys the caches of the functions
    (:func:`closed_loop_functions`), the integrators (:func:`closed_loop_integrator`) and the
    chain of :mod:`flnn_sym.verify`. ``rhs``, ``outputs``, ``neurons`` and ``state_size`` are
    those of its :class:`~flnn_sym.design.controller.ControllerFunctions`.
    """

    controller: str
    flnn: FLNNConfig
    trajectory: Trajectory
    flip_weight_sign: bool = False
    robot: RobotModel | None = None

    @property
    def functions(self) -> ControllerFunctions:
        """ControllerFunctions : The loop's functions (cached)."""
        return closed_loop_functions(self)

    @property
    def rhs(self) -> ca.Function:
        """casadi.Function : ``(t, s, p, d, k) -> ds``."""
        return self.functions.rhs

    @property
    def outputs(self) -> ca.Function:
        """casadi.Function : ``(t, s, p, d, k) -> (e, de, tau, u_c, f_hat, f, phi, tau_d)``."""
        return self.functions.outputs

    @property
    def neurons(self) -> int:
        """int : N."""
        return self.functions.neurons

    @property
    def state_size(self) -> int:
        """int : Length of the augmented state s."""
        return self.functions.state_size


@cached(maxsize=16)
def closed_loop_functions(loop: ClosedLoop) -> ControllerFunctions:
    """The functions of ``loop``, with the weight law broken when the loop says so.

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop.

    Returns
    -------
    ControllerFunctions
        :func:`flnn_sym.design.controller.controller_functions`; with ``flip_weight_sign``, ``rhs``
        is rebuilt from the public one: the Ŵ rows become −Ŵ̇ − 2κ vec(FŴ), i.e.
        Ŵ̇ = −Fφxᵀ PB − κFŴ instead of Fφxᵀ PB − κFŴ of (12)/(26).

    Notes
    -----
    Negating F instead would flip both terms of (12) and make F⁻¹ in V indefinite: a
    different fault (it destabilises the σ-modification), so the learning term alone is
    flipped here. controller.py is not changed.
    """
    controller = loop.controller
    fn = controller_functions(controller, loop.flnn, loop.trajectory, loop.robot)
    if not loop.flip_weight_sign:
        return fn
    n, j = fn.neurons, fn.joints
    layout = ConstantsLayout(n, joints=j, params=fn.rhs.size1_in(2))
    t, s = ca.SX.sym("t"), ca.SX.sym("s", fn.state_size)
    p, d = ca.SX.sym("p", fn.rhs.size1_in(2)), ca.SX.sym("d", j)
    k = ca.SX.sym("k", layout.size)
    K = layout.unpack(k)
    ds = fn.rhs(t, s, p, d, k)
    kappa = K["kappa1"] if controller == Theorem.THM2 else K["kappa"]
    x = 2 * j
    W_hat = ca.reshape(s[x:x + j * n], n, j)
    flipped = -ds[x:x + j * n] - 2 * kappa * ca.vec(K["F"] @ W_hat)
    parts = [ds[0:x], flipped]
    if controller == Theorem.THM2:
        parts.append(ds[x + j * n:])
    rhs = ca.Function(f"flnn_{controller}_rhs_weight_sign_flipped", [t, s, p, d, k],
                      [ca.vertcat(*parts)], ["t", "s", "p", "d", "k"], ["ds"])
    return replace(fn, rhs=rhs)


@cached(maxsize=256)
def closed_loop_integrator(loop: ClosedLoop, *, dt: float, samples: int, rtol: float,
                           atol: float, k: tuple[float, ...], pd: tuple[float, ...] = (),
                           error_on_fail: bool = True) -> ca.Function:
    """CVODES over ``samples`` output steps of ``dt`` from a start time t0 (cached).

    Parameters
    ----------
    loop : ClosedLoop
        The closed loop.
    dt : float
        Output step. [s]
    samples : int
        Output steps; the grid is dt, 2dt, …, samples·dt after t0.
    rtol, atol : float
        CVODES tolerances.
    k : tuple of float
        The design constants (:meth:`flnn_sym.design.controller.ControllerDesign.constants`).
    pd : tuple of float
        (p, d) built into the right-hand side (nine and two entries for the paper's arm),
        or empty for a batch.
    error_on_fail : bool
        Raise when CVODES gives up (else the states are NaN from there on).

    Returns
    -------
    casadi.Function
        ``flnn_<controller>_integrator(x0, p) -> xf``: with ``pd`` the parameter is t0;
        without, it is [t0, p, d], so one integrator serves a batch of arms and disturbances.

    Notes
    -----
    CVODES BDF with Newton on the exact AD Jacobian and dense output on the grid, so the inner
    loop never calls back into Python. The constants are built into the right-hand side
    (CasADi folds them, so a diagonal F costs nothing). The cache is keyed by the values
    themselves (the loop, the grid, the tolerances, the floats of k, p and d).
    """
    rhs = closed_loop_functions(loop).rhs
    x = ca.SX.sym("x", rhs.size1_in(1))
    tau = ca.SX.sym("tau")
    n_p, n_d = rhs.size1_in(2), rhs.size1_in(3)
    if pd:
        par = ca.SX.sym("par", 1)
        values = ca.DM(list(pd))
        p, d = values[0:n_p], values[n_p:n_p + n_d]
    else:
        par = ca.SX.sym("par", 1 + n_p + n_d)
        p, d = par[1:1 + n_p], par[1 + n_p:1 + n_p + n_d]
    dae = {"x": x, "t": tau, "p": par, "ode": rhs(par[0] + tau, x, p, d, ca.DM(list(k)))}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200_000,
            "error_on_fail": error_on_fail, "disable_internal_warnings": True}
    grid = [dt * i for i in range(1, samples + 1)]
    suffix = "_weight_sign_flipped" if loop.flip_weight_sign else ""
    return ca.integrator(f"flnn_{loop.controller}{suffix}_integrator", "cvodes", dae, 0.0,
                         grid, opts)
