"""Test vectors: seeded inputs and the Python functions' outputs, for ``test_vectors.c``.

:func:`write_test_vectors` writes ``test_vectors.csv``; the generated driver runs each row
through the C API and compares. The expected step is NumPy's, independent of the
generated leakage kernel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..design.controller import DELTA_SIZE, ControllerDesign, controller_functions
from ..files import write_text
from ..scenario import Scenario
from ..trajectory import trajectory_function
from .limits import PlausibilityLimits
from .names import CODEGEN_CONTROLLERS, resolve_controllers
from .status import STATUS_CODES

__all__ = ["TEST_VECTOR_SEED", "TEST_VECTOR_COUNT", "VECTOR_GROUPS", "DOUBLE_RTOL",
           "vector_csv_columns", "write_test_vectors"]

TEST_VECTOR_SEED = 20010601
"""Seed of the test vectors (and of the bench's input table)."""

TEST_VECTOR_COUNT = 48
"""Random rows per controller in a generated library's ``test_vectors.csv``."""

VECTOR_GROUPS = ("tau", "u_c", "f_hat", "dW_hat", "dDelta_hat", "W_hat_next", "Delta_hat_next")
"""The quantities the driver compares, each against its own tolerance."""

DOUBLE_RTOL = 1e-12
"""The double library's tolerance for every quantity: CasADi's instructions in double, a
few roundings of the rewritten kernels apart (:mod:`flnn_sym.codegen.kernels`)."""


def _vector_columns(name: str, size: int) -> list[str]:
    """``name1`` … ``name<size>``."""
    return [f"{name}{i + 1}" for i in range(size)]


def vector_csv_columns(neurons: int) -> list[str]:
    """The column names of ``test_vectors.csv``.

    Parameters
    ----------
    neurons : int
        N, the number of FLNN neurons.

    Returns
    -------
    list of str
        ``controller``, ``status``, ``step_status``, ``h``, ``t``, the inputs, then the
        expected outputs (vectors one column per entry, ``q1``, ``q2`` …).

    Notes
    -----
    The C driver checks the first line of the file against these names.
    """
    nw = 2 * neurons
    cols = ["controller", "status", "step_status", "h", "t"]
    for name in ("q", "dq", "q_d", "dq_d", "ddq_d"):
        cols += _vector_columns(name, 2)
    cols += _vector_columns("W_hat", nw) + _vector_columns("Delta_hat", DELTA_SIZE)
    for name in ("tau", "u_c", "f_hat"):
        cols += _vector_columns(name, 2)
    cols += _vector_columns("dW_hat", nw) + _vector_columns("dDelta_hat", DELTA_SIZE)
    cols += _vector_columns("W_hat_next", nw) + _vector_columns("Delta_hat_next", DELTA_SIZE)
    return cols


def _reference_row(controller: str, scenario: Scenario, design: ControllerDesign, *,
                   h: float, t: float, q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat,
                   limits: PlausibilityLimits, real: str = "double") -> list:
    """Inputs and the Python functions' outputs, as the C driver expects them.

    Each row is a fresh state (init, set_weights, torque, step): the statuses follow the
    header's PLAUSIBILITY LIMITS and STATUS, a refused torque latches (the step then gives
    ERR_FAULT_LATCHED). With ``real="float"`` the inputs and the limits are first rounded
    to single precision (the library sees those), and a result beyond the largest float
    counts as non-finite."""
    rnd = (lambda v: np.asarray(v, dtype=np.float32).astype(float)) if real == "float" \
        else (lambda v: np.asarray(v, dtype=float))
    with np.errstate(over="ignore"):
        h, t = float(rnd(h)), float(rnd(t))
        q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat = (
            rnd(v) for v in (q, dq, q_d, dq_d, ddq_d, W_hat, Delta_hat))
        q_max, dq_max, ddq_max, h_max = (float(rnd(v)) for v in (
            limits.q_max, limits.dq_max, limits.ddq_max, limits.h_max))
    big = float(np.finfo(np.float32).max) if real == "float" else np.inf
    n = scenario.flnn.neurons
    fns = controller_functions(controller, scenario.flnn, scenario.trajectory)
    k = design.constants()
    W_hat = np.asarray(W_hat, dtype=float).reshape((n, 2), order="F")
    Delta_hat = np.asarray(Delta_hat, dtype=float).ravel()
    signals = [np.asarray(v, dtype=float).ravel() for v in (q, dq, q_d, dq_d, ddq_d)]
    zeros = [np.zeros(2)] * 3 + [np.zeros(2 * n), np.zeros(DELTA_SIZE)]
    W_next, Delta_next = W_hat.ravel(order="F"), Delta_hat
    latched = STATUS_CODES["ERR_FAULT_LATCHED"]
    speeds = np.concatenate([signals[1], signals[3]])
    angles = np.concatenate([signals[0], signals[2]])
    with np.errstate(all="ignore"):
        if not all(np.all(np.isfinite(v)) for v in signals):
            status, step_status, outputs = STATUS_CODES["ERR_NONFINITE_INPUT"], latched, zeros
        elif not np.isfinite(t):
            status, step_status, outputs = STATUS_CODES["ERR_TIME"], latched, zeros
        elif np.any(np.abs(speeds) > dq_max):
            status, step_status, outputs = STATUS_CODES["ERR_SPEED_RANGE"], latched, zeros
        elif np.any(np.abs(angles) > q_max) or np.any(np.abs(signals[4]) > ddq_max):
            status, step_status, outputs = STATUS_CODES["ERR_INPUT_RANGE"], latched, zeros
        else:
            tau, u_c, f_hat = (np.array(v, dtype=float).ravel()
                               for v in fns.torque(*signals, W_hat, Delta_hat, k))
            dW, dD = fns.adaptation(*signals, W_hat, Delta_hat, k)
            dW, dD = np.array(dW, dtype=float), np.array(dD, dtype=float).ravel()
            outputs = [tau, u_c, f_hat, dW.ravel(order="F"), dD]
            if not all(np.all(np.abs(v) < big) for v in outputs[:3]):
                status, step_status, outputs = STATUS_CODES["ERR_NONFINITE_OUTPUT"], \
                    latched, zeros
            elif not 0 < h <= h_max:
                status, step_status = STATUS_CODES["OK"], STATUS_CODES["ERR_PERIOD"]
            else:   # a non-finite derivative with a finite torque is the step's to refuse
                status = STATUS_CODES["OK"]
                W_new, D_new = _semi_implicit_step(controller, design, h, W_hat, Delta_hat,
                                                   dW, dD)
                adapts = controller == "thm2"
                if (np.all(np.abs(W_new) < big) and np.all(np.abs(D_new) < big)
                        and not (adapts and np.any(D_new < 0))):
                    step_status = STATUS_CODES["OK"]
                    W_next, Delta_next = W_new.ravel(order="F"), D_new
                else:
                    step_status = STATUS_CODES["ERR_NONFINITE_OUTPUT"]
    values = [status, step_status, h, t, *signals, W_hat.ravel(order="F"), Delta_hat,
              *outputs, W_next, Delta_next]
    flat = []
    for v in values:
        flat.extend(np.atleast_1d(np.asarray(v, dtype=float)).tolist())
    return [controller] + flat


def _semi_implicit_step(controller: str, design: ControllerDesign, h: float,
                        W_hat: np.ndarray, Delta_hat: np.ndarray, dW: np.ndarray,
                        dD: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z+ = z + h (I + hL)⁻¹ ż with L = κF (κ₁F) and κ₂Γ, by NumPy's solve."""
    n = design.F.shape[0]
    kappa = design.kappa1 if controller == "thm2" else design.kappa
    W_next = W_hat + h * np.linalg.solve(np.eye(n) + h * kappa * design.F, dW)
    if controller == "thm2":
        L_D = design.kappa2 * design.Gamma
        Delta_next = Delta_hat + h * np.linalg.solve(np.eye(DELTA_SIZE) + h * L_D, dD)
    else:
        Delta_next = Delta_hat + h * dD
    return W_next, Delta_next


def _random_case(rng: np.random.Generator, controller: str, scenario: Scenario,
                 limits: PlausibilityLimits) -> dict:
    """One seeded row of inputs: near the trajectory or anywhere in a wide box; h within
    (0, h_max]."""
    n = scenario.flnn.neurons
    traj = trajectory_function(scenario.trajectory)
    if rng.random() < 0.5:   # near the desired trajectory, as in closed loop
        t = float(rng.uniform(0.0, scenario.simulation.t_final))
        q_d, dq_d, ddq_d, _ = (np.array(v, dtype=float).ravel() for v in traj(t))
        q = q_d + rng.normal(0.0, 0.2, 2)
        dq = dq_d + rng.normal(0.0, 0.5, 2)
    else:                    # anywhere in a wide box
        t = float(rng.uniform(0.0, 100.0))
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5.0, 5.0, 2)
        q_d, dq_d, ddq_d = (rng.uniform(-3.0, 3.0, 2) for _ in range(3))
    W_hat = rng.normal(0.0, 1.0, 2 * n) * rng.uniform(0.0, 3.0)
    Delta_hat = rng.uniform(0.0, 3.0, DELTA_SIZE) if controller == "thm2" \
        else np.zeros(DELTA_SIZE)
    h = float(rng.choice([1e-4, 1e-3, 0.1, 0.5, 1.0]) * (1.0 if rng.random() < 0.4
                                                         else limits.h_max))
    return dict(h=h, t=t, q=q, dq=dq, q_d=q_d, dq_d=dq_d, ddq_d=ddq_d, W_hat=W_hat,
                Delta_hat=Delta_hat)


def _nonfinite_cases(base: dict, limits: PlausibilityLimits, real: str = "double") -> list[dict]:
    """``base`` with a NaN, an infinity, an input beyond a limit, an overflowing weight or a
    period outside (0, h_max] in one input."""
    cases = []
    huge, overflow = (1e30, 3e38) if real == "float" else (1e308, 1e200)
    h_in = min(base["h"], limits.h_max)
    for key, index, value in (("q", 0, np.nan), ("ddq_d", 1, np.inf), ("dq", 1, -np.inf),
                              ("q_d", 0, huge), ("W_hat", None, overflow),
                              ("q", 1, 1.5 * limits.q_max), ("q_d", 1, -1.01 * limits.q_max),
                              ("dq", 0, 2.0 * limits.dq_max), ("dq_d", 1, -1.1 * limits.dq_max),
                              ("ddq_d", 0, 1.5 * limits.ddq_max)):
        case = {k: (np.array(v, dtype=float) if isinstance(v, np.ndarray) else v)
                for k, v in base.items()}
        if index is None:
            case[key] = np.full_like(case[key], value)
        else:
            case[key][index] = value
        case["h"] = h_in
        cases.append(case)
    cases += [dict(base, t=-np.inf), dict(base, t=np.nan), dict(base, h=1.5 * limits.h_max),
              dict(base, h=0.0), dict(base, h=-h_in), dict(base, h=np.nan),
              dict(base, h=limits.h_max)]
    return cases


def write_test_vectors(*, path: str | Path, scenario: Scenario, design: ControllerDesign,
                       controllers: tuple[str, ...] = CODEGEN_CONTROLLERS,
                       count: int = TEST_VECTOR_COUNT, seed: int = TEST_VECTOR_SEED,
                       nonfinite: bool = True, real: str = "double",
                       limits: PlausibilityLimits | None = None) -> Path:
    """Write the CSV of inputs and Python outputs that ``test_vectors.c`` checks.

    Parameters
    ----------
    path : str or Path
        Target file (written atomically).
    scenario : Scenario
        The scenario (network, trajectory).
    design : ControllerDesign
        The constants baked into the library.
    controllers : tuple of str
        Controllers of the library.
    count : int
        Random rows per controller (seeded, ``np.random.default_rng(seed)``).
    seed : int
        Seed.
    nonfinite : bool
        Also add the rows with NaN, infinite, out-of-range and overflowing inputs and
        refused periods (17 per controller).
    real : str
        The library's real type: with ``float`` every input is rounded to single precision
        before the reference is computed (in double), and the overflow rows overflow a
        float.
    limits : PlausibilityLimits or None
        The library's plausibility limits; default
        :func:`~flnn_sym.codegen.limits.default_limits` of the scenario.

    Returns
    -------
    Path
        The file.

    Notes
    -----
    Half the random rows lie near the desired trajectory (the closed-loop regime), half in
    a wide box; h ranges over 1e-4 s … 1 s and 1e-4 h_max … h_max, so the step is checked
    far beyond the default rate where h_max allows it. Expected outputs come from the
    verified ``torque`` and ``adaptation`` functions and the step from NumPy's ``solve`` of
    (I + hL) z+ = (I + hL) z + h ż, independently of the generated leakage. Values use
    ``repr`` (exact round trip; ``nan``, ``inf``).
    """
    from .limits import default_limits

    controllers = resolve_controllers(controllers)
    limits = default_limits(scenario) if limits is None else limits
    rng = np.random.default_rng(seed)
    lines = [",".join(vector_csv_columns(scenario.flnn.neurons))]
    for controller in controllers:
        cases = [_random_case(rng, controller, scenario, limits) for _ in range(count)]
        if nonfinite:
            cases += _nonfinite_cases(_random_case(rng, controller, scenario, limits), limits,
                                      real)
        for case in cases:
            row = _reference_row(controller, scenario, design, real=real, limits=limits,
                                 **case)
            lines.append(",".join([row[0]] + [repr(float(v)) for v in row[1:]]))
    return write_text(path, "\n".join(lines) + "\n")
