"""The parsers of the scenario's sections: each checks one TOML table and builds its dataclass.

One function per section (the arms, the uncertainty box, the trajectory, the network, the
``[verify]`` set, the optional ``[actuators]``, ``[deployment]`` and ``[sil]``), each raising
:class:`~flnn_sym.scenario.limits.ScenarioError` on the first field that breaks a rule;
:func:`flnn_sym.scenario.parse.parse_scenario` calls them in the order of the file.
"""

from __future__ import annotations

import math
from dataclasses import fields

from .fields import (
    _in_robot_range,
    _nonnegative,
    _number,
    _positive,
    _short,
    _table,
    _vector,
)
from .limits import MAX_SAMPLES, RATE_RANGE, SIL_INTEGRATORS, SIL_TIMESTEP_RANGE, ScenarioError
from .schema import (
    PARAM_NAMES,
    ActuatorConfig,
    DeploymentConfig,
    FLNNConfig,
    InitialError,
    Matrix,
    ParamRange,
    RobotParams,
    SilConfig,
    UncertaintyBox,
    VerifyConfig,
)

__all__: list[str] = []

def _robot(raw: object, field: str) -> RobotParams:
    raw = _table(raw, field, PARAM_NAMES, PARAM_NAMES)
    values = {}
    for name in ("m1", "m2", "l1", "l2", "g"):
        values[name] = _in_robot_range(_positive(raw[name], f"{field}.{name}"),
                                       f"{field}.{name}", True)
    for name in ("I1", "I2"):
        values[name] = _in_robot_range(_nonnegative(raw[name], f"{field}.{name}"),
                                       f"{field}.{name}", False)
    for name, link in (("lc1", "l1"), ("lc2", "l2")):
        v = _in_robot_range(_nonnegative(raw[name], f"{field}.{name}"), f"{field}.{name}",
                            False)
        if v > values[link]:
            raise ScenarioError(f"{field}.{name}", f"must lie within its link, 0 <= {name} <= "
                                                  f"{link} = {values[link]} (got {v})")
        values[name] = v
    arm = RobotParams(**values)
    a2 = arm.m2 * arm.lc2**2 + arm.I2
    det_min = a2 * (arm.m1 * arm.lc1**2 + arm.I1) + arm.m2 * arm.l1**2 * arm.I2
    if not (a2 > 0 and det_min > 0):
        raise ScenarioError(field, "must have a positive definite inertia matrix for every q2: "
                                   "m2*lc2^2 + I2 > 0 and (m2*lc2^2 + I2)(m1*lc1^2 + I1) + "
                                   "m2*l1^2*I2 > 0 (det M at q2 = 0)")
    return arm


def _uncertainty(raw: object, field: str, nominal: RobotParams,
                 true: RobotParams) -> UncertaintyBox:
    raw = _table(raw, field, PARAM_NAMES, PARAM_NAMES)
    boxes = {}
    for name in PARAM_NAMES:
        f = f"{field}.{name}"
        lo, hi = _vector(raw[name], f, 2)
        if lo > hi:
            raise ScenarioError(f, f"must have lo <= hi (got [{lo}, {hi}])")
        if name in ("m1", "m2", "l1", "l2", "g") and lo <= 0:
            raise ScenarioError(f, f"must be positive (got lo = {lo})")
        if lo < 0:
            raise ScenarioError(f, f"must be >= 0 (got lo = {lo})")
        positive = name in ("m1", "m2", "l1", "l2", "g")
        _in_robot_range(lo, f, positive)
        _in_robot_range(hi, f, positive)
        span = ParamRange(lo=lo, hi=hi)
        for label, arm in (("nominal", nominal), ("true", true)):
            if not span.contains(getattr(arm, name)):
                raise ScenarioError(f, f"must contain the {label} value {getattr(arm, name)} "
                                       f"(got [{lo}, {hi}])")
        boxes[name] = span
    for name, link in (("lc1", "l1"), ("lc2", "l2")):
        if boxes[name].hi > boxes[link].lo:
            raise ScenarioError(f"{field}.{name}", f"must lie within its link for every arm of "
                                                  f"the box ({name}.hi <= {link}.lo)")
    # det M(q) = a2(m1 lc1^2 + I1) + m2 l1^2 I2 + (m2 l1 lc2 sin q2)^2 with a2 = m2 lc2^2 + I2:
    # smallest at q2 = 0 and non-decreasing in every (non-negative) parameter, so the lower
    # corner of the box is its worst arm.
    low = {name: boxes[name].lo for name in PARAM_NAMES}
    a2 = low["m2"] * low["lc2"] ** 2 + low["I2"]
    det_min = (a2 * (low["m1"] * low["lc1"] ** 2 + low["I1"])
               + low["m2"] * low["l1"] ** 2 * low["I2"])
    if not (a2 > 0 and det_min > 0):
        raise ScenarioError(field, "must have a positive definite inertia matrix for every arm "
                                   "of the box: (m2*lc2^2 + I2)(m1*lc1^2 + I1) + m2*l1^2*I2 > 0 "
                                   "at the lower ends (det M at q2 = 0, its smallest value)")
    return UncertaintyBox(**boxes)


def _expressions(raw: object, field: str, joints: int = 2) -> tuple[str, ...]:
    # imported when first used: SymPy (0.6 s), and `import flnn_sym.scenario` stays light
    from ..expressions import ExpressionError, parse_time_expression

    if not isinstance(raw, list) or len(raw) != joints \
            or not all(isinstance(s, str) for s in raw):
        raise ScenarioError(field, f"must be a list of {joints} expression strings, one per "
                                   f"joint")
    for i, text in enumerate(raw):
        try:
            parse_time_expression(text)
        except ExpressionError as exc:
            raise ScenarioError(f"{field}[{i}]", f"is not a valid expression of t: {exc}") \
                from None
    return tuple(raw)


def _flnn(raw: object, field: str, inputs: int = 9) -> FLNNConfig:
    raw = _table(raw, field, ("neurons", "activation", "input_weights", "centers", "widths"),
                 ("neurons", "activation"))
    n = raw["neurons"]
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 200:
        raise ScenarioError(f"{field}.neurons", f"must be an integer in [1, 200] "
                                                f"(got {_short(n)})")
    activation = raw["activation"]
    if activation not in ("sigmoid", "rbf"):
        raise ScenarioError(f"{field}.activation", f"must be 'sigmoid' or 'rbf' "
                                                   f"(got {_short(activation)})")

    def matrix(key: str, rows: int, cols: int) -> Matrix:
        value = raw[key]
        if not isinstance(value, list) or len(value) != rows:
            raise ScenarioError(f"{field}.{key}", f"must be a list of {rows} rows of {cols}")
        return tuple(_vector(r, f"{field}.{key}[{i}]", cols) for i, r in enumerate(value))

    if activation == "sigmoid":
        for key in ("centers", "widths"):
            if key in raw:
                raise ScenarioError(f"{field}.{key}", "is only for activation = 'rbf'")
        weights = matrix("input_weights", n, inputs) if "input_weights" in raw else ()
        if not weights and n != inputs:
            raise ScenarioError(f"{field}.input_weights", f"is required when neurons != "
                                                          f"{inputs} (the identity needs N = "
                                                          f"{inputs}, the input's length)")
        return FLNNConfig(neurons=n, activation=activation, input_weights=weights)
    if "input_weights" in raw:
        raise ScenarioError(f"{field}.input_weights", "is only for activation = 'sigmoid'")
    for key in ("centers", "widths"):
        if key not in raw:
            raise ScenarioError(f"{field}.{key}", "is required for activation = 'rbf'")
    centers = matrix("centers", n, inputs)
    widths = _vector(raw["widths"], f"{field}.widths", n)
    for i, w in enumerate(widths):
        if w <= 0:
            raise ScenarioError(f"{field}.widths[{i}]", f"must be positive (got {w})")
    return FLNNConfig(neurons=n, activation=activation, centers=centers, widths=widths)


def _ranges(value: object, field: str, count: int = 2) -> tuple[ParamRange, ...]:
    if not isinstance(value, list) or len(value) != count:
        raise ScenarioError(field, f"must be a list of {count} [lo, hi] intervals, one per "
                                   f"joint (got {_short(value)})")
    out = []
    for i, item in enumerate(value):
        lo, hi = _vector(item, f"{field}[{i}]", 2)
        if lo > hi:
            raise ScenarioError(f"{field}[{i}]", f"must have lo <= hi (got [{lo}, {hi}])")
        out.append(ParamRange(lo=lo, hi=hi))
    return tuple(out)


def _verify(raw: object, field: str, initial: InitialError) -> VerifyConfig:
    keys = ("x_box", "disturbance", "initial_e", "initial_de", "samples", "seed")
    raw = _table(raw, field, keys, keys)
    joints = len(initial.e)
    x_box = _vector(raw["x_box"], f"{field}.x_box", 2 * joints)
    for i, v in enumerate(x_box):
        if v <= 0:
            raise ScenarioError(f"{field}.x_box[{i}]", f"must be positive (got {v})")
    x0 = (*initial.e, *initial.de)
    for i, (v, half) in enumerate(zip(x0, x_box, strict=True)):
        if abs(v) > half:
            raise ScenarioError(f"{field}.x_box[{i}]", f"must contain the initial error "
                                                       f"x(0)[{i}] = {v} (got {half})")
    disturbance = _ranges(raw["disturbance"], f"{field}.disturbance", joints)
    for i, iv in enumerate(disturbance):
        if not iv.contains(1.0):
            raise ScenarioError(f"{field}.disturbance[{i}]", f"must contain 1.0, the "
                                                             f"scenario's own τ_d (got "
                                                             f"[{iv.lo}, {iv.hi}])")
    draws = {}
    for key, offset in (("initial_e", 0), ("initial_de", joints)):
        draws[key] = _ranges(raw[key], f"{field}.{key}", joints)
        for i, iv in enumerate(draws[key]):
            half = x_box[offset + i]
            if iv.lo < -half or iv.hi > half:
                raise ScenarioError(f"{field}.{key}[{i}]", f"must lie inside x_box "
                                                           f"[-{half}, {half}] (got "
                                                           f"[{iv.lo}, {iv.hi}])")
    samples = raw["samples"]
    if (isinstance(samples, bool) or not isinstance(samples, int) or samples < 64
            or samples > 2**21 or samples & (samples - 1)):
        raise ScenarioError(f"{field}.samples", f"must be a power of two in [64, 2097152] "
                                                f"(Sobol balance; got {_short(samples)})")
    seed = raw["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{field}.seed", f"must be an integer >= 0 (got {_short(seed)})")
    return VerifyConfig(x_box=x_box, disturbance=disturbance, initial_e=draws["initial_e"],
                        initial_de=draws["initial_de"], samples=samples, seed=seed)


def _actuators(raw: object, field: str, joints: int = 2) -> ActuatorConfig:
    raw = _table(raw, field, ("tau_max",), ())
    if "tau_max" not in raw:
        return ActuatorConfig(tau_max=(math.inf,) * joints)
    value = raw["tau_max"]
    if not isinstance(value, list) or len(value) != joints:
        raise ScenarioError(f"{field}.tau_max", f"must be a list of {joints} numbers, one per "
                                                f"joint (got {_short(value)})")
    limits = []
    for i, v in enumerate(value):
        name = f"{field}.tau_max[{i}]"
        if isinstance(v, float) and v == math.inf:
            limits.append(math.inf)             # no limit on this joint
            continue
        limit = _number(v, name)
        if limit <= 0:
            raise ScenarioError(name, f"must be positive, in N m, or inf for no limit "
                                      f"(got {limit})")
        limits.append(limit)
    return ActuatorConfig(tau_max=tuple(limits))


def _deployment(raw: object, field: str, t_final: float) -> DeploymentConfig:
    raw = _table(raw, field, ("rate_hz",), ())
    if "rate_hz" not in raw:
        return DeploymentConfig()
    rate = _number(raw["rate_hz"], f"{field}.rate_hz")
    lo, hi = RATE_RANGE
    if not lo <= rate <= hi:
        raise ScenarioError(f"{field}.rate_hz", f"must lie in [{lo:g}, {hi:g}] Hz (got "
                                                f"{rate:g})")
    if rate * t_final > MAX_SAMPLES:
        raise ScenarioError(f"{field}.rate_hz", f"must give at most {MAX_SAMPLES:g} steps over "
                                                f"t_final = {t_final:g} s (got {rate:g} Hz)")
    return DeploymentConfig(rate_hz=rate)


def _sil_pair(raw: dict, key: str, field: str, *, infinite: bool = False) -> tuple[float, float]:
    """Two numbers >= 0, one per joint (``inf`` allowed where ``infinite``)."""
    value = raw[key]
    name = f"{field}.{key}"
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(name, f"must be a list of 2 numbers, one per joint (got "
                                  f"{_short(value)})")
    out = []
    for i, v in enumerate(value):
        if infinite and isinstance(v, float) and v == math.inf:
            out.append(math.inf)
            continue
        number = _number(v, f"{name}[{i}]")
        if infinite and number <= 0:
            raise ScenarioError(f"{name}[{i}]", f"must be positive, in N m, or inf for no "
                                                f"limit (got {number})")
        if number < 0:
            raise ScenarioError(f"{name}[{i}]", f"must be >= 0 (got {number})")
        out.append(number)
    return out[0], out[1]


def _sil_count(raw: dict, key: str, field: str, limit: int) -> int:
    value = raw[key]
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= limit:
        shown = value if not isinstance(value, int) or abs(value) < 10**30 else "a huge integer"
        raise ScenarioError(f"{field}.{key}", f"must be an integer in [0, {limit}] (got "
                                              f"{shown!r})")
    return value


def _sil(raw: object, field: str, t_final: float, rate_hz: float) -> SilConfig:
    """The optional ``[sil]`` section; the delay must be shorter than the run."""
    keys = tuple(f.name for f in fields(SilConfig))
    raw = _table(raw, field, keys, ())
    values: dict = {}
    for key in ("damping", "friction", "armature", "noise_q", "noise_dq"):
        if key in raw:
            values[key] = _sil_pair(raw, key, field)
    if "tau_max" in raw:
        values["tau_max"] = _sil_pair(raw, "tau_max", field, infinite=True)
    if "seed" in raw:
        values["seed"] = _sil_count(raw, "seed", field, 2**64 - 1)
    steps = int(math.floor(t_final * rate_hz + 0.5))
    if "delay" in raw:
        values["delay"] = _sil_count(raw, "delay", field, MAX_SAMPLES)
        if values["delay"] >= steps:
            raise ScenarioError(f"{field}.delay", f"must be shorter than the run, fewer than "
                                                  f"its {steps} samples (t_final = "
                                                  f"{t_final:g} s at {rate_hz:g} Hz; got "
                                                  f"{values['delay']})")
    if "integrator" in raw:
        if raw["integrator"] not in SIL_INTEGRATORS:
            raise ScenarioError(f"{field}.integrator", f"must be one of "
                                                       f"{', '.join(SIL_INTEGRATORS)} (got "
                                                       f"{_short(raw['integrator'])})")
        values["integrator"] = raw["integrator"]
    if "timestep" in raw:
        step = _positive(raw["timestep"], f"{field}.timestep")
        lo, hi = SIL_TIMESTEP_RANGE
        if not lo <= step <= hi:
            raise ScenarioError(f"{field}.timestep", f"must lie in [{lo:g}, {hi:g}] s (got "
                                                     f"{step:g})")
        values["timestep"] = step
    return SilConfig(**values)


