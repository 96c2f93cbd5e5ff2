"""What the library accepts and what it bakes in: plausibility limits and checked constants.

:class:`PlausibilityLimits` are the bounds beyond which an input is a fault rather than a
signal (``<PREFIX>_Q_MAX``, ``_DQ_MAX``, ``_DDQ_MAX``, ``_H_MAX``); :func:`baked_real` checks
that a number survives the rounding to the library's real type (a torque limit of 1e-50
would become ``0.0f`` and clamp every torque, 1e39 would become an infinity), and
:func:`check_baked_constants` applies it to every number generation writes into C.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..scenario import Scenario
from .names import CodegenError

__all__ = ["DEFAULT_Q_MAX", "DEFAULT_DQ_MAX", "DEFAULT_DDQ_MAX", "H_MAX_PERIODS",
           "PlausibilityLimits", "default_limits", "validate_limits", "baked_real",
           "check_baked_constants"]

DEFAULT_Q_MAX = 100.0
"""Default bound on |q_i| and |q_d_i| (about 16 turns; a continuous joint may turn that far,
an angle beyond it is a counter fault). [rad]"""

DEFAULT_DQ_MAX = 50.0
"""Default bound on |dq_i| and |dq_d_i| (a 1 m link at 50 rad/s moves its tip at 50 m/s).
[rad/s]"""

DEFAULT_DDQ_MAX = 1000.0
"""Default bound on |ddq_d_i|. [rad/s²]"""

H_MAX_PERIODS = 10.0
"""Default h_max in sample periods of the scenario's ``[deployment] rate_hz``: a step over
more than ten periods is a missed deadline, not a sample period."""

_FIELDS = {"q_max": "rad", "dq_max": "rad/s", "ddq_max": "rad/s^2", "h_max": "s"}


@dataclass(frozen=True)
class PlausibilityLimits:
    """Bounds beyond which the library refuses an input as a fault (and latches it).

    Parameters
    ----------
    q_max : float
        Bound on |q_i| and |q_d_i|. [rad]
    dq_max : float
        Bound on |dq_i| and |dq_d_i|. [rad/s]
    ddq_max : float
        Bound on |ddq_d_i|. [rad/s²]
    h_max : float
        Largest sample period ``<prefix>_step`` accepts. [s]

    Notes
    -----
    Plausibility, not the theorems' assumptions: the guarantees of Theorems 1 and 2 hold
    on the region the certificate names, whatever these are. :meth:`as_dict` is the JSON
    form (``manifest.json``).
    """

    q_max: float = DEFAULT_Q_MAX
    dq_max: float = DEFAULT_DQ_MAX
    ddq_max: float = DEFAULT_DDQ_MAX
    h_max: float = 1e-2

    def as_dict(self) -> dict:
        """Return the limits as a JSON-ready dict.

        Returns
        -------
        dict
            ``q_max``, ``dq_max``, ``ddq_max``, ``h_max``.

        Notes
        -----
        Field names as in the dataclass.
        """
        return asdict(self)


def default_limits(scenario: Scenario) -> PlausibilityLimits:
    """The limits a library of ``scenario`` gets unless told otherwise.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its ``[deployment] rate_hz``).

    Returns
    -------
    PlausibilityLimits
        :data:`DEFAULT_Q_MAX`, :data:`DEFAULT_DQ_MAX`, :data:`DEFAULT_DDQ_MAX` and
        h_max = :data:`H_MAX_PERIODS` / rate_hz.

    Notes
    -----
    1 ms at the default 1 kHz gives h_max = 10 ms.
    """
    return PlausibilityLimits(h_max=H_MAX_PERIODS / scenario.deployment.rate_hz)


def validate_limits(limits: object) -> PlausibilityLimits:
    """Check plausibility limits: four finite numbers > 0.

    Parameters
    ----------
    limits : object
        A :class:`PlausibilityLimits`.

    Returns
    -------
    PlausibilityLimits
        The limits, as floats.

    Raises
    ------
    CodegenError
        Field ``q_max``, ``dq_max``, ``ddq_max`` or ``h_max``: not a finite number > 0.

    Notes
    -----
    Their rounding to the library's real type is :func:`check_baked_constants`'s.
    """
    if not isinstance(limits, PlausibilityLimits):
        raise CodegenError("limits", f"must be a PlausibilityLimits (got {limits!r})")
    values = {}
    for name, unit in _FIELDS.items():
        raw = getattr(limits, name)
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise CodegenError(name, f"must be a number of {unit} (got {raw!r})") from None
        if not (math.isfinite(value) and value > 0):
            raise CodegenError(name, f"must be a finite number > 0 in {unit} (got {raw!r})")
        values[name] = value
    return PlausibilityLimits(**values)


def baked_real(field: str, label: str, value: float, real: str, *,
               positive: bool = False) -> float:
    """``value`` rounded to ``real``, checked to be the number it was meant to be.

    Parameters
    ----------
    field : str
        The option or input it comes from (the error's field).
    label : str
        The constant's name in the message, e.g. ``T1`` or ``design constant F[1,1]``.
    value : float
        The number.
    real : str
        ``double`` or ``float``.
    positive : bool
        Require a value > 0 after rounding.

    Returns
    -------
    float
        The value as the library will hold it.

    Raises
    ------
    CodegenError
        ``field``: the value is not finite, or after rounding it is infinite (beyond the
        largest ``real``), zero from a nonzero value, subnormal (below the smallest normal
        ``real``: it has lost precision, and an FPU in flush-to-zero mode reads it as 0)
        or, with ``positive``, not > 0.

    Notes
    -----
    Zero stays allowed where ``positive`` is False (a structural zero of the design).
    """
    v = float(value)
    info = np.finfo(np.float32 if real == "float" else np.float64)
    if not math.isfinite(v):
        raise CodegenError(field, f"{label} must be a finite number (got {v!r})")
    with np.errstate(over="ignore", under="ignore"):
        rounded = float(np.float32(v)) if real == "float" else v
    if not math.isfinite(rounded):
        raise CodegenError(field, f"{label} = {v!r} exceeds the largest {real} "
                                  f"({float(info.max):.6g})")
    if v != 0 and rounded == 0:
        raise CodegenError(field, f"{label} = {v!r} rounds to 0 in {real}")
    if rounded != 0 and abs(rounded) < float(info.tiny):
        raise CodegenError(field, f"{label} = {v!r} is subnormal in {real} (below "
                                  f"{float(info.tiny):.6g}): it would lose precision")
    if positive and not rounded > 0:
        raise CodegenError(field, f"{label} must be > 0 (got {v!r})")
    return rounded


def check_baked_constants(*, design, real: str, limits: PlausibilityLimits,
                          tau_max: tuple[float, float] | None,
                          initial: dict[str, np.ndarray]) -> None:
    """Check every number generation bakes into the library (:func:`baked_real`).

    Parameters
    ----------
    design : ControllerDesign
        The design constants ``k`` (field ``scenario``: they come from it).
    real : str
        ``double`` or ``float``.
    limits : PlausibilityLimits
        The plausibility limits (fields ``q_max`` …, > 0).
    tau_max : tuple of float or None
        Torque limits (field ``tau_max``, > 0).
    initial : dict
        Label → the initial weights and bounds written into ``<prefix>_config.h``.

    Returns
    -------
    None
        When all of them survive the rounding.

    Raises
    ------
    CodegenError
        The first that does not, named.

    Notes
    -----
    The limits and the torque limits must stay > 0 after rounding (a limit of 0 would
    refuse or clamp everything); the design constants and initial values may be 0.
    """
    for name in _FIELDS:
        baked_real(name, name, getattr(limits, name), real, positive=True)
    if tau_max is not None:
        for i, v in enumerate(tau_max):
            baked_real("tau_max", f"T{i + 1}", v, real, positive=True)
    values = design.layout.unpack(design.constants())
    for name, v in values.items():
        arr = np.atleast_2d(np.asarray(v, dtype=float))
        if np.ndim(v) == 1:
            arr = arr.T
        for (i, j), x in np.ndenumerate(arr):
            where = "" if arr.size == 1 else (f"[{i + 1}]" if arr.shape[1] == 1
                                              else f"[{i + 1},{j + 1}]")
            baked_real("scenario", f"design constant {name}{where}", x, real)
    for label, arr in initial.items():
        for i, x in enumerate(np.asarray(arr, dtype=float).ravel()):
            baked_real("scenario", f"{label}[{i + 1}]", x, real)
