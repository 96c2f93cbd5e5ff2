"""Reading a certificate file for ``flnn-sym check-certificate``, within bounds, field by field.

:func:`read_certificate_file` reads and parses the file (size, encoding, nesting, integer
length, no ``NaN``); the readers below check each field a re-check needs — a JSON number
(finite, of its shape), string, boolean or object — and raise :class:`CertificateFileError`
(one line naming the field: exit 2) for a missing or ill-typed one, never a verdict.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:                                    # the same fallback as flnn_sym.scenario (Python 3.10)
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from ..design.controller import DELTA_SIZE
from ..scenario import (
    MAX_T_FINAL,
    PARAM_NAMES,
    ROBOT_RANGE,
    Scenario,
    ScenarioError,
    scenario_from_toml,
    scenario_to_toml,
)
from ..verify.scope import EVERY_T, HORIZON, ON_HORIZON, ULTIMATE
from ..verify.verdict import PROVED, VIOLATED
from .recheck_results import RecheckItem

__all__ = [
    "CertificateFileError",
    "MAX_CERTIFICATE_BYTES",
    "MAX_JSON_NESTING",
    "MAX_INTEGER_DIGITS",
    "read_certificate_file",
]


class CertificateFileError(ValueError):
    """A missing or malformed field of a certificate file (``str``: one line naming it).

    Parameters
    ----------
    field : str
        The field, e.g. ``certificates[0].P``.
    rule : str
        What is wrong with it.

    Notes
    -----
    ``flnn-sym check-certificate`` prints it and exits 2.
    """

    def __init__(self, field: str, rule: str) -> None:
        self.field = field
        self.rule = rule
        super().__init__(f"certificate field '{field}' {rule}" if field else rule)


MAX_CERTIFICATE_BYTES = 64 * 2**20
"""Largest certificate file read [bytes]. A file of four certificates with N = 200 neurons
(the most a scenario allows) takes about 4 MB; a device such as /dev/zero never ends."""

MAX_JSON_NESTING = 32
"""Deepest nesting of arrays and objects read (a certificate file nests 5 deep). Python's
JSON parser recurses once per level: 10⁵ nested arrays exhausted its stack."""

MAX_INTEGER_DIGITS = 1000
"""Longest integer literal read. Python refuses to convert more than 4300 digits, and no
number of a certificate has more than 309 (the largest double)."""

_JSON_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"')
"""A JSON string (skipped when the nesting of brackets is measured)."""


def _json_nesting(text: str) -> int:
    """Deepest nesting of arrays and objects in JSON text, without parsing it."""
    brackets = np.frombuffer(re.sub(r"[^\[\]{}]", "", _JSON_STRINGS.sub("", text))
                             .encode("ascii"), dtype=np.uint8)
    if brackets.size == 0:
        return 0
    step = np.where((brackets == ord("[")) | (brackets == ord("{")), 1, -1)
    return int(np.cumsum(step).max())


class _Malformed(ValueError):
    """A JSON literal beyond the limits of the reader."""


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INTEGER_DIGITS:
        raise _Malformed(f"integers must have at most {MAX_INTEGER_DIGITS} digits (one has "
                         f"{len(text.lstrip('-'))})")
    return int(text)


def _no_constant(text: str) -> float:
    raise _Malformed(f"{text} is not a JSON number")


def read_certificate_file(path) -> dict:
    """Read and parse a certificate file, within bounds, for ``flnn-sym check-certificate``.

    Parameters
    ----------
    path : str or Path
        The file (``certificate.json``); a pipe works too.

    Returns
    -------
    dict
        The parsed JSON object.

    Raises
    ------
    CertificateFileError
        One line: the file is missing or unreadable, larger than
        :data:`MAX_CERTIFICATE_BYTES`, not UTF-8, not JSON, nested deeper than
        :data:`MAX_JSON_NESTING`, holds an integer of more than :data:`MAX_INTEGER_DIGITS`
        digits or a ``NaN``/``Infinity`` token, or is not a JSON object.

    Notes
    -----
    The fields themselves are checked by :func:`flnn_sym.certify.recheck.check_certificate`,
    each a JSON number (finite, of its shape), string, boolean or object as the checker needs
    it: a missing or ill-typed field makes the file malformed (exit 2), never a verdict.
    """
    path = Path(path)
    try:
        with path.open("rb") as stream:
            data = stream.read(MAX_CERTIFICATE_BYTES + 1)
    except FileNotFoundError:
        raise CertificateFileError("", f"must name a certificate file, and {path} does not "
                                       f"exist") from None
    except OSError as exc:
        raise CertificateFileError("", f"must name a readable certificate file ({path}: "
                                       f"{exc.strerror or type(exc).__name__})") from None
    if len(data) > MAX_CERTIFICATE_BYTES:
        raise CertificateFileError("", f"must be a file of at most {MAX_CERTIFICATE_BYTES} "
                                       f"bytes ({path} is larger)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CertificateFileError("", f"must be UTF-8 text ({path}: {exc.reason} at byte "
                                       f"{exc.start})") from None
    depth = _json_nesting(text)
    if depth > MAX_JSON_NESTING:
        raise CertificateFileError("", f"must nest arrays and objects at most "
                                       f"{MAX_JSON_NESTING} deep ({path} nests {depth} deep)")
    try:
        document = json.loads(text, parse_int=_bounded_int, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise CertificateFileError("", f"must be a JSON certificate file ({path}: "
                                       f"{exc.msg} at line {exc.lineno} column "
                                       f"{exc.colno})") from None
    except (_Malformed, RecursionError, ValueError) as exc:
        raise CertificateFileError("", f"must be a JSON certificate file ({path}: "
                                       f"{exc if str(exc) else type(exc).__name__})") from None
    if not isinstance(document, dict):
        raise CertificateFileError("", f"must hold a JSON object ({path} holds "
                                       f"{_kind(document)})")
    return document


# --------------------------------------------------------------------------- the file
def _need(obj: dict, key: str, where: str):
    if not isinstance(obj, dict):
        raise CertificateFileError(where.rstrip("."), f"must be a JSON object (got "
                                                      f"{_kind(obj)})")
    if key not in obj:
        raise CertificateFileError(f"{where}{key}", "is missing")
    return obj[key]


def _kind(value) -> str:
    """What a JSON value is, for a message (never its whole text)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value[:20]!r}" + ("..." if len(value) > 20 else "")
    if isinstance(value, int) and value.bit_length() > 64:
        if value.bit_length() < 14_000:             # str() refuses more than 4300 digits
            return f"an integer of {len(str(abs(value)))} digits"
        return f"an integer of about {int(value.bit_length() * math.log10(2))} digits"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    return {list: "an array", dict: "an object"}.get(type(value), type(value).__name__)


def _number(value, field: str) -> float:
    """A JSON number (not a string, not a boolean), finite as a double."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CertificateFileError(field, f"must be a finite JSON number (got {_kind(value)})")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise CertificateFileError(field, f"must be a finite JSON number (got {_kind(value)})")
    return number


def _float(obj: dict, key: str, where: str) -> float:
    return _number(_need(obj, key, where), f"{where}{key}")


def _array(obj: dict, key: str, where: str, shape: tuple) -> np.ndarray:
    value = _need(obj, key, where)
    field = f"{where}{key}"

    def numbers(v, dims: tuple, index: str):
        if not dims:
            return _number(v, f"{field}{index}")
        if not isinstance(v, list) or (dims[0] is not None and len(v) != dims[0]):
            got = f"{len(v)} entries" if isinstance(v, list) else _kind(v)
            raise CertificateFileError(f"{field}{index}", f"must be an array of shape "
                                                          f"{shape} of numbers (got {got})")
        return [numbers(x, dims[1:], f"{index}[{i}]") for i, x in enumerate(v)]

    rows = numbers(value, tuple(shape), "")
    try:
        arr = np.array(rows, dtype=float)
    except ValueError:               # ragged rows along a dimension of free length
        raise CertificateFileError(field, f"must be an array of shape {shape}") from None
    if arr.ndim != len(shape):
        raise CertificateFileError(field, f"must have shape {shape} (got {arr.shape})")
    return arr


def _string(obj: dict, key: str, where: str) -> str:
    value = _need(obj, key, where)
    if not isinstance(value, str):
        raise CertificateFileError(f"{where}{key}", f"must be a string (got {_kind(value)})")
    return value


def _boolean(obj: dict, key: str, where: str) -> bool:
    value = _need(obj, key, where)
    if not isinstance(value, bool):
        raise CertificateFileError(f"{where}{key}", f"must be true or false (got "
                                                    f"{_kind(value)})")
    return value


def _scenario_of(document: dict, scenario: Scenario | None
                 ) -> tuple[Scenario, RecheckItem | None]:
    """The scenario to re-check against and, when one is given, whether the file's own
    scenario is that one (an item refuting the file names the fields that differ)."""
    text = _string(document, "scenario_toml", "")
    try:
        embedded = scenario_from_toml(text)
    except ScenarioError as exc:
        if exc.field == "toml":
            raise CertificateFileError("scenario_toml", f"is not TOML that flnn_sym reads: "
                                                        f"{exc.rule}") from None
        raise CertificateFileError("scenario_toml", f"is not a valid scenario: {exc}") from None
    if scenario is None:
        return embedded, None
    differ = _differing_fields(tomllib.loads(scenario_to_toml(embedded)),
                               tomllib.loads(scenario_to_toml(scenario)))
    if not differ:
        return scenario, RecheckItem("scenario", PROVED,
                                     "the file's scenario is the given one (same content)")
    shown = ", ".join(differ[:8]) + (f" and {len(differ) - 8} more" if len(differ) > 8 else "")
    return scenario, RecheckItem("scenario", VIOLATED,
                                 f"the certificate was made for another scenario: {shown} "
                                 f"differ from the given scenario's")


def _differing_fields(a, b, prefix: str = "") -> list[str]:
    """The dotted names of the fields whose values differ between two TOML documents."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            name = f"{prefix}.{key}" if prefix else str(key)
            if key not in a or key not in b:
                out.append(name)
            else:
                out += _differing_fields(a[key], b[key], name)
        return out
    return [] if a == b else [prefix or "(root)"]


@dataclass(frozen=True)
class _Set:
    """The set S of one certificate of the file (its ``S`` object)."""

    x_box: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    disturbance: np.ndarray
    t_final: float
    every_x: bool = False
    every_t: bool = False

    @property
    def varying(self) -> np.ndarray:
        return np.flatnonzero(self.lower < self.upper)

    def corners(self) -> np.ndarray:
        axes = [sorted({a, b}) for a, b in self.disturbance]
        return np.array([[a, b] for a in axes[0] for b in axes[1]], dtype=float)


def _read_set(raw: dict, where: str, scenario: Scenario) -> _Set:
    """A certificate's own S: the x-set (a box or every x), the arm set (a point or a box),
    the disturbance set and the time domain (``t >= 0`` or ``[0, T]``)."""
    S = _need(raw, "S", where)
    if not isinstance(S, dict):
        raise CertificateFileError(f"{where}S", "must be an object")
    at = f"{where}S."
    arm = _need(S, "arm", at)
    if not isinstance(arm, dict):
        raise CertificateFileError(f"{at}arm", "must be an object")
    n = len(PARAM_NAMES)
    lower = _array(arm, "lower", f"{at}arm.", (n,))
    upper = _array(arm, "upper", f"{at}arm.", (n,))
    if np.any(lower > upper):
        raise CertificateFileError(f"{at}arm", "must have lower <= upper")
    _arm_box(lower, upper, f"{at}arm")
    if _need(arm, "kind", f"{at}arm.") != ("point" if np.array_equal(lower, upper)
                                            else "box"):
        raise CertificateFileError(f"{at}arm.kind", "must be 'point' for lower == upper, "
                                                    "else 'box'")
    x = _need(S, "x", at)
    if not isinstance(x, dict) or x.get("kind") not in ("box", "every x"):
        raise CertificateFileError(f"{at}x", "must be {'kind': 'box', 'half_widths': [...]} "
                                             "or {'kind': 'every x'}")
    every_x = x["kind"] == "every x"
    if every_x:
        x_box = np.asarray(scenario.verify.x_box, dtype=float)   # the search's scale only
    else:
        x_box = _array(x, "half_widths", f"{at}x.", (4,))
        if np.any(x_box <= 0):
            raise CertificateFileError(f"{at}x.half_widths", "must be positive")
    disturbance = _array(S, "disturbance", at, (2, 2))
    if np.any(disturbance[:, 0] > disturbance[:, 1]):
        raise CertificateFileError(f"{at}disturbance", "must hold two intervals [lo, hi], "
                                                       "lo <= hi")
    time = _need(S, "time", at)
    if not isinstance(time, dict):
        raise CertificateFileError(f"{at}time", f"must be an object (got {_kind(time)})")
    if time.get("kind") not in (EVERY_T, HORIZON):
        raise CertificateFileError(f"{at}time.kind", f"must be {EVERY_T!r} or {HORIZON!r}")
    every_t = time["kind"] == EVERY_T
    t_final = (float(scenario.simulation.t_final) if every_t
               else _float(time, "t_final", f"{at}time."))
    if not 0 < t_final <= MAX_T_FINAL:
        raise CertificateFileError(f"{at}time.t_final", f"must lie in (0, {MAX_T_FINAL:g}] s "
                                                        f"(got {t_final!r})")
    return _Set(x_box=x_box, lower=lower, upper=upper, disturbance=disturbance,
                t_final=t_final, every_x=every_x, every_t=every_t)


def _arm_box(lower: np.ndarray, upper: np.ndarray, field: str = "S.arm") -> None:
    """S's arm box holds arms only, by the scenario's rules (the inertia bounds need them)."""
    index = {name: i for i, name in enumerate(PARAM_NAMES)}
    lo, hi = ROBOT_RANGE
    positive = [index[n] for n in ("m1", "m2", "l1", "l2", "g")]
    if np.any(lower < 0) or np.any(lower[positive] < lo) or np.any(upper > hi):
        raise CertificateFileError(field, f"must hold arms only: every parameter in [0, "
                                            f"{hi:g}], the masses, lengths and g at least "
                                            f"{lo:g}")
    if upper[index["lc1"]] > lower[index["l1"]] or upper[index["lc2"]] > lower[index["l2"]]:
        raise CertificateFileError(field, "must keep each centre of mass within its link "
                                            "(lc_i.upper <= l_i.lower)")
    m1, m2, l1, _, lc1, lc2, I1, I2, _ = (float(v) for v in lower)
    a2 = m2 * lc2**2 + I2
    if not (a2 > 0 and a2 * (m1 * lc1**2 + I1) + m2 * l1**2 * I2 > 0):
        raise CertificateFileError(field, "must have a positive definite inertia matrix for "
                                            "every arm (det M at the lower ends, q2 = 0)")


def _status(raw: dict, what: str, where: str) -> None:
    """The ``status`` object, and in it the claim of ``what`` (its scope: arms, global)."""
    status = _need(raw, "status", where)
    claim = _need(status, what, f"{where}status.")
    here = f"{where}status.{what}."
    _string(claim, "status", here)
    if "arms" in claim and claim["arms"] not in ("true", "box"):
        raise CertificateFileError(f"{here}arms", f"must be 'true' or 'box' (got "
                                                  f"{_kind(claim['arms'])})")
    if "global" in claim:
        _boolean(claim, "global", here)


def _argmax(raw: dict, where: str) -> dict | None:
    """The optional ``eps_N_argmax`` (a start of the search): a point of S, if given."""
    if "eps_N_argmax" not in raw:
        return None
    arg, here = raw["eps_N_argmax"], f"{where}eps_N_argmax."
    _float(arg, "t", here)
    for key in ("e", "de", "d"):
        _array(arg, key, here, (2,))
    arm = _need(arg, "arm", here)
    if not isinstance(arm, dict):
        raise CertificateFileError(f"{here}arm", f"must be a JSON object (got {_kind(arm)})")
    for name, value in arm.items():
        if name not in PARAM_NAMES:
            raise CertificateFileError(f"{here}arm", f"must name parameters of "
                                                     f"{', '.join(PARAM_NAMES)} (got "
                                                     f"{_kind(name)})")
        _number(value, f"{here}arm.{name}")
    return arg


_COMMON_FLOATS = ("kp", "kv", "nu", "c0", "m", "lam_min_Q", "lam_max_P", "lam_min_P",
                  "PB_norm", "lam_max_F_inv", "lam_min_F_inv")


def _read_certificate(raw: dict, index: int, neurons: int) -> dict:
    where = f"certificates[{index}]."
    theorem = _need(raw, "theorem", where)
    if theorem not in ("thm1", "thm2"):
        raise CertificateFileError(f"{where}theorem", f"must be thm1 or thm2 (got "
                                                      f"{_kind(theorem)})")
    c = {"theorem": theorem, "name": _string(raw, "name", where), "raw": raw, "index": index}
    if _need(raw, "claim", where) not in (ULTIMATE, ON_HORIZON):
        raise CertificateFileError(f"{where}claim", f"must be {ULTIMATE!r} or {ON_HORIZON!r} "
                                                    f"(got {_kind(raw['claim'])})")
    for key in _COMMON_FLOATS:
        c[key] = _float(raw, key, where)
    c["W"] = _array(raw, "W", where, (neurons, 2))
    for key in ("P", "Q"):
        c[key] = _array(raw, key, where, (4, 4))
    c["F"] = _array(raw, "F", where, (neurons, neurons))
    c["applies"] = _boolean(raw, "applies", where)
    derived = ("lam", "delta", "x_bound", "W_tilde_bound") + (
        ("Delta_tilde_bound",) if theorem == "thm2" else ())
    for key in derived:
        # the writer leaves them null exactly when the theorem does not apply
        value = _need(raw, key, where)
        c[key] = None if value is None and not c["applies"] else _float(raw, key, where)
    _string(raw, "verdict", where)
    _status(raw, "eps_N" if theorem == "thm1" else "eta", where)
    if theorem == "thm1":
        for key in ("eps_N", "kappa", "gamma"):
            c[key] = _float(raw, key, where)
        c["argmax"] = _argmax(raw, where)
    else:
        for key in ("kappa1", "kappa2", "lam_max_Gamma_inv", "lam_min_Gamma_inv"):
            c[key] = _float(raw, key, where)
        c["eta"] = _array(raw, "eta", where, (3,))
        c["Delta"] = _array(raw, "Delta", where, (DELTA_SIZE,))
        c["Gamma"] = _array(raw, "Gamma", where, (DELTA_SIZE, DELTA_SIZE))
    return c


