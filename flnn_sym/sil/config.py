"""What a software-in-the-loop run needs before it starts: MuJoCo, and the timing it runs at.

:func:`require_mujoco` imports MuJoCo or raises :class:`SilUnavailable` with the command that
installs it; :func:`loop_timing` turns the sample rate, the horizon and ``[sil]`` into the
number of samples, the physics steps per sample and the physics step, and checks that the
measurement delay is shorter than the run (the rate may differ from the scenario's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..scenario import MAX_SAMPLES, RATE_RANGE, SilConfig

__all__ = ["INSTALL_HINT", "MAX_PHYSICS_STEPS", "SilError", "SilUnavailable", "LoopTiming",
           "require_mujoco", "loop_timing"]

INSTALL_HINT = "pip install 'flnn_sym[sil]' (or: pip install mujoco)"
"""How to install the physics engine ``flnn-sym sil`` runs on."""

MAX_PHYSICS_STEPS = 200_000_000
"""Most MuJoCo steps of one run (t_final / physics step): about half an hour for the two-link
arm at the ~9 µs per RK4 step measured on a loaded 2-core machine; beyond it a run is not a
test but a hang."""


class SilError(ValueError):
    """Bad input to a software-in-the-loop run. ``str(err)`` is one line naming the field.

    Parameters
    ----------
    field : str
        The argument, e.g. ``rate_hz``.
    rule : str
        The rule it breaks.

    Notes
    -----
    The command line prints it as ``flnn-sym: error: <message>`` and exits with code 2.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"sil: '{field}' {rule}")


class SilUnavailable(RuntimeError):
    """MuJoCo is not installed.

    Parameters
    ----------
    reason : str
        The import error.

    Notes
    -----
    The message names :data:`INSTALL_HINT`; the command line exits with code 2.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"flnn-sym sil needs the MuJoCo physics engine, which is not "
                         f"installed ({reason}): {INSTALL_HINT}")


def require_mujoco():
    """Import MuJoCo.

    Returns
    -------
    module
        ``mujoco``.

    Raises
    ------
    SilUnavailable
        When it cannot be imported.

    Notes
    -----
    MuJoCo is an optional dependency (the ``sil`` and ``test`` extras), so every entry point
    of :mod:`flnn_sym.sil` imports it through this function.
    """
    try:
        import mujoco
    except ImportError as exc:
        raise SilUnavailable(f"{type(exc).__name__}: {exc}") from None
    return mujoco


@dataclass(frozen=True)
class LoopTiming:
    """The instants of one run.

    Parameters
    ----------
    rate_hz : float
        Sample rate of the controller. [Hz]
    h : float
        Sample period 1/rate_hz. [s]
    samples : int
        Control periods over the horizon (round(t_final · rate_hz)).
    substeps : int
        MuJoCo steps per sample period.
    timestep : float
        MuJoCo's step h / substeps. [s]

    Notes
    -----
    The controller computes a torque at t_i = i·h, i = 0 … samples − 1; the arm is recorded
    at i = 0 … samples.
    """

    rate_hz: float
    h: float
    samples: int
    substeps: int
    timestep: float


def loop_timing(*, sil: SilConfig, rate_hz: float, t_final: float) -> LoopTiming:
    """The samples and physics steps of a run, checked.

    Parameters
    ----------
    sil : SilConfig
        The ``[sil]`` section (its largest step and its delay).
    rate_hz : float
        Sample rate. [Hz]
    t_final : float
        Horizon. [s]

    Returns
    -------
    LoopTiming
        The timing.

    Raises
    ------
    SilError
        A rate outside :data:`~flnn_sym.scenario.RATE_RANGE`, more than
        :data:`~flnn_sym.scenario.MAX_SAMPLES` samples or :data:`MAX_PHYSICS_STEPS`
        physics steps, or a delay not shorter than the run.

    Notes
    -----
    substeps = ⌈h / sil.timestep⌉ (less a rounding tolerance of 1e-9), so the physics step
    never exceeds ``sil.timestep`` and divides the sample period exactly.
    """
    lo, hi = RATE_RANGE
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz)
            and lo <= rate_hz <= hi):
        raise SilError("rate_hz", f"must be a number of Hz in [{lo:g}, {hi:g}] (got "
                                  f"{rate_hz!r})")
    samples = int(math.floor(t_final * rate_hz + 0.5))
    if samples < 1 or samples > MAX_SAMPLES:
        raise SilError("rate_hz", f"must give 1 to {MAX_SAMPLES:g} samples over t_final = "
                                  f"{t_final:g} s (got {samples} at {rate_hz:g} Hz)")
    if sil.delay >= samples:
        raise SilError("sil.delay", f"must be shorter than the run, fewer than its {samples} "
                                    f"samples at {rate_hz:g} Hz (got {sil.delay})")
    h = 1.0 / rate_hz
    substeps = max(1, math.ceil(h / sil.timestep - 1e-9))
    if samples * substeps > MAX_PHYSICS_STEPS:
        raise SilError("sil.timestep", f"must leave at most {MAX_PHYSICS_STEPS:g} physics "
                                       f"steps per run (got {samples * substeps:g}: "
                                       f"{samples} samples of {substeps} steps)")
    return LoopTiming(rate_hz=float(rate_hz), h=h, samples=samples, substeps=substeps,
                      timestep=h / substeps)
