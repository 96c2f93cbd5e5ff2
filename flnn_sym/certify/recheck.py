"""Re-checking a certificate file from scratch: ``flnn-sym check-certificate``.

A stage after :mod:`flnn_sym.verify`: it reads ``certificate.json``
(:mod:`flnn_sym.verify.certificate_file`) and re-verifies every claim in it without caches
and, where it can, by a different code path from the one that built it:

- the scenario is read back from the file's own ``scenario_toml`` (unless one is given);
- λ_min(Q): Q_eff = −(AᵀP + PA) is formed *exactly* in rationals from the file's float P
  (A from k_p, k_v), and Q_eff − λ_min(Q)·I ≻ 0 is decided exactly (:mod:`flnn_sym.proof.exact`):
  the V̇ of the proof uses that very P. That P solves its Lyapunov equation for the file's Q is
  checked exactly too. Every other eigenvalue bound and ‖PB‖_F is decided exactly; a false
  one is refuted by a vector whose exact Rayleigh quotient breaks it;
- c₀ and m are re-derived by the interval branch and bound of :mod:`flnn_sym.certify.inertia` with
  its disk and memory caches bypassed;
- λ, δ and the ultimate bounds are recomputed from the claimed constants in outward-rounded
  interval arithmetic (:mod:`mpmath`), and the closure in exact rationals;
- ε_N (Theorem 1) and η (Theorem 2) are attacked: ‖f − Wᵀφ‖ − ε_N (‖f‖ − η(‖x‖)) is
  evaluated at scrambled Sobol points of S (seeded, not the verifier's seeds) at every corner
  of the disturbance box, then maximised locally (L-BFGS-B within the box) from the best of
  them and from the file's own worst sample; a point whose interval enclosure
  (:mod:`flnn_sym.proof.tape`) lies wholly above the claim refutes it. When none is found the
  claim is *not proved* — unless a prover (:func:`prove_eps_N`, :func:`prove_eta`) proves it.

Each item is ``proved``, ``refuted`` (with a counterexample) or ``not proved``; the file is
refuted if any item is, proved if every item is, else not proved (exit 1, 0, 3).
"""

from __future__ import annotations

import json
import math
import os
import re
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path

import casadi as ca
import mpmath
import numpy as np
from scipy.optimize import minimize

try:                                    # the same fallback as flnn_sym.scenario (Python 3.10)
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib
from scipy.stats import qmc
from sympy.polys.matrices import DomainMatrix

from ..design.controller import DELTA_SIZE, ControllerDesign
from ..progress import reports_to_log
from ..proof import exact
from ..proof.tape import interval_function
from ..scenario import (
    MAX_T_FINAL,
    PARAM_NAMES,
    ROBOT_RANGE,
    Interval,
    Scenario,
    ScenarioError,
    UncertaintyBox,
    scenario_from_toml,
    scenario_to_toml,
)
from ..verify.certificate_file import FORMAT, scenario_hash
from ..verify.scope import EVERY_T, HORIZON, ON_HORIZON, ULTIMATE
from .samples import model_error_function

__all__ = [
    "PROVED",
    "REFUTED",
    "NOT_PROVED",
    "EXIT_CODES",
    "SEARCH_POINTS",
    "SEARCH_STARTS",
    "SEARCH_SEED",
    "SEARCH_SCALES",
    "START_SEPARATION",
    "CORNER_TIMES",
    "LYAPUNOV_RTOL",
    "CertificateFileError",
    "MAX_CERTIFICATE_BYTES",
    "MAX_JSON_NESTING",
    "MAX_INTEGER_DIGITS",
    "read_certificate_file",
    "RecheckItem",
    "CertificateRecheck",
    "RecheckResult",
    "check_certificate",
    "prove_eps_N",
    "prove_eta",
]

PROVED, REFUTED, NOT_PROVED = "proved", "refuted", "not proved"
"""The three outcomes of an item, of a certificate and of a file."""

EXIT_CODES = {PROVED: 0, REFUTED: 1, NOT_PROVED: 3}
"""``flnn-sym check-certificate`` exits with these (2: a missing or malformed file)."""

SEARCH_POINTS = 8192
"""Scrambled Sobol points of S per scale of :data:`SEARCH_SCALES` (each at every corner of
the disturbance box) in the search for a point above ε_N or η."""

SEARCH_STARTS = 24
"""Local maximisations (L-BFGS-B within S) started from the best points searched, each at
least :data:`START_SEPARATION` from the others (else they climb the same maximum)."""

START_SEPARATION = 0.05
"""Least distance between two starts, as a fraction of the width of S along some axis."""

CORNER_TIMES = 257
"""Times (uniform on [0, T]) at which every corner of the x-box × arm box is searched: the
largest residuals sit on the faces of S."""

SEARCH_SEED = 20011
"""Root seed of the search (other than the verifier's, so its points are new)."""

SEARCH_SCALES = (1.0, 0.25, 0.0625)
"""The x-box is searched at these scales: η(‖x‖) is smallest near x = 0."""

LYAPUNOV_RTOL = 1e-9
"""Largest exact residual max|AᵀP + PA + Q| / max|Q| accepted as "P solves its Lyapunov
equation" (a float solve leaves ~1e-15; a changed P leaves far more)."""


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
    """Read and parse a certificate file, within bounds, for :func:`check_certificate`.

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
    The fields themselves are checked by :func:`check_certificate`, each a JSON number
    (finite, of its shape), string, boolean or object as the checker needs it: a missing or
    ill-typed field makes the file malformed (exit 2), never refuted or not proved.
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


@dataclass(frozen=True)
class RecheckItem:
    """One re-checked claim.

    Parameters
    ----------
    id : str
        The claim, e.g. ``lam_min_Q`` or ``eps_N``.
    status : str
        ``proved``, ``refuted`` or ``not proved``.
    detail : str
        Why, in one line.
    counterexample : dict or None
        For a refutation: the point (or vector) that breaks the claim.

    Notes
    -----
    Built by :func:`check_certificate`.
    """

    id: str
    status: str
    detail: str
    counterexample: dict | None = None

    def as_dict(self) -> dict:
        """Return the item as a JSON-ready dict.

        Returns
        -------
        dict
            ``id, status, detail`` and ``counterexample`` when there is one.

        Notes
        -----
        The counterexample's numbers are floats.
        """
        out = {"id": self.id, "status": self.status, "detail": self.detail}
        if self.counterexample is not None:
            out["counterexample"] = self.counterexample
        return out


def _overall(statuses) -> str:
    statuses = list(statuses)
    if REFUTED in statuses:
        return REFUTED
    return PROVED if statuses and all(s == PROVED for s in statuses) else NOT_PROVED


@dataclass(frozen=True)
class CertificateRecheck:
    """The re-check of one certificate of the file.

    Parameters
    ----------
    theorem : str
        ``thm1`` or ``thm2``.
    name : str
        The certificate's name (``paper``, ``gamma``, ...).
    items : tuple of RecheckItem
        Every claim re-checked.

    Notes
    -----
    Its status is refuted if an item is, proved if every item is, else not proved.
    """

    theorem: str
    name: str
    items: tuple[RecheckItem, ...]

    @property
    def status(self) -> str:
        """str : The certificate's outcome."""
        return _overall(i.status for i in self.items)

    def item(self, id: str) -> RecheckItem:
        """The item ``id``.

        Parameters
        ----------
        id : str
            E.g. ``eps_N``.

        Returns
        -------
        RecheckItem
            The item.

        Notes
        -----
        Raises StopIteration for an unknown id.
        """
        return next(i for i in self.items if i.id == id)

    def as_dict(self) -> dict:
        """Return the re-check as a JSON-ready dict.

        Returns
        -------
        dict
            ``theorem, name, status, items``.

        Notes
        -----
        One entry of :meth:`RecheckResult.as_dict`'s ``certificates``.
        """
        return {"theorem": self.theorem, "name": self.name, "status": self.status,
                "items": [i.as_dict() for i in self.items]}


@dataclass(frozen=True)
class RecheckResult:
    """The re-check of a whole certificate file.

    Parameters
    ----------
    scenario : str
        The scenario's name.
    certificates : tuple of CertificateRecheck
        One per certificate of the file.
    search : dict
        What the search for counterexamples covered (points, local maximisations, seed).
    scenario_sha256 : str
        The content hash of the scenario the file was checked against (pin it).

    Notes
    -----
    Returned by :func:`check_certificate`; ``exit_code`` is what the CLI exits with.
    """

    scenario: str
    certificates: tuple[CertificateRecheck, ...]
    search: dict = field(default_factory=dict)
    scenario_sha256: str = ""

    @property
    def status(self) -> str:
        """str : ``proved``, ``refuted`` or ``not proved``."""
        return _overall(c.status for c in self.certificates)

    @property
    def exit_code(self) -> int:
        """int : 0 proved, 1 refuted, 3 not proved."""
        return EXIT_CODES[self.status]

    def certificate(self, theorem: str, name: str) -> CertificateRecheck:
        """The re-check of one certificate.

        Parameters
        ----------
        theorem : str
            ``thm1`` or ``thm2``.
        name : str
            Its name.

        Returns
        -------
        CertificateRecheck
            The first match.

        Notes
        -----
        Raises StopIteration when there is none.
        """
        return next(c for c in self.certificates if c.theorem == theorem and c.name == name)

    def as_dict(self) -> dict:
        """Return the result as a JSON-ready dict.

        Returns
        -------
        dict
            ``scenario, scenario_sha256, status, exit_code, search, certificates``.

        Notes
        -----
        ``flnn-sym check-certificate --json`` could print it; the CLI prints the summary.
        """
        return {"scenario": self.scenario, "scenario_sha256": self.scenario_sha256,
                "status": self.status,
                "exit_code": self.exit_code, "search": self.search,
                "certificates": [c.as_dict() for c in self.certificates]}

    def summary_lines(self) -> list[str]:
        """What ``flnn-sym check-certificate`` prints.

        Returns
        -------
        list of str
            The scenario's content hash, then per certificate a status line and one line per
            item that is not proved; the last line is ``check-certificate: <status> (exit <code>)``.

        Notes
        -----
        A refuted item's line carries its counterexample.
        """
        lines = [f"check-certificate: scenario {self.scenario!r}, content sha256 "
                 f"{self.scenario_sha256}"]
        for c in self.certificates:
            lines.append(f"check-certificate: {c.theorem} [{c.name}]: {c.status}")
            for i in c.items:
                if i.status == PROVED:
                    continue
                line = f"  {i.status.upper()} {i.id}: {i.detail}"
                if i.counterexample is not None:
                    line += f"; counterexample {_point_text(i.counterexample)}"
                lines.append(line)
        return lines + [f"check-certificate: {self.status} (exit {self.exit_code})"]


def _point_text(point: dict) -> str:
    parts = []
    for key, value in point.items():
        if isinstance(value, float):
            parts.append(f"{key} = {value:.6g}")
        elif isinstance(value, list) and all(isinstance(v, float) for v in value):
            parts.append(f"{key} = ({', '.join(f'{v:.6g}' for v in value)})")
        elif isinstance(value, dict):
            parts.append(f"{key} = {value}")
    return ", ".join(parts)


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
    return scenario, RecheckItem("scenario", REFUTED,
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


# --------------------------------------------------------------------------- exact matrices
def _to_float(M: DomainMatrix) -> np.ndarray:
    return np.array([[float(exact.as_fraction(v)) for v in row] for row in M.to_list()])


def _rayleigh(S: DomainMatrix, x: np.ndarray) -> Fraction:
    xs = exact.rational_matrix(np.asarray(x, dtype=float).reshape(-1, 1))
    return exact.as_fraction((xs.transpose() * S * xs).to_list()[0][0])


def _definite_item(id: str, S: DomainMatrix, claim: str) -> RecheckItem:
    """``claim`` holds iff the exact symmetric S is ≻ 0 (proved); refuted by xᵀSx < 0."""
    if exact.is_positive_definite(S):
        return RecheckItem(id, PROVED, f"{claim}: decided exactly (Sylvester)")
    values, vectors = np.linalg.eigh(_to_float(S))
    x = vectors[:, 0]
    if _rayleigh(S, x) < 0:
        return RecheckItem(id, REFUTED, f"{claim} is false: the exact xᵀ(·)x = "
                                        f"{float(_rayleigh(S, x)):.6g} < 0 at the vector x",
                           counterexample={"x": [float(v) for v in x]})
    return RecheckItem(id, NOT_PROVED, f"{claim}: the matrix is singular or too near it "
                                       f"(smallest eigenvalue ≈ {values[0]:.3g})")


def _symmetric_item(id: str, M: np.ndarray) -> RecheckItem | None:
    if exact.is_symmetric(M):
        return None
    i, j = np.unravel_index(int(np.argmax(np.abs(M - M.T))), M.shape)
    return RecheckItem(id, REFUTED, f"{id} is not symmetric: entry ({i}, {j}) is {M[i, j]!r}"
                                    f", ({j}, {i}) is {M[j, i]!r}",
                       counterexample={"entry": [float(i), float(j)]})


def _state_matrix(kp: float, kv: float) -> DomainMatrix:
    zero, one = np.zeros((2, 2)), np.eye(2)
    return exact.rational_matrix(np.block([[zero, one], [-kp * one, -kv * one]]))


def _matrix_items(c: dict) -> list[RecheckItem]:
    items = []
    matrices = [("P", c["P"]), ("Q", c["Q"]), ("F", c["F"])]
    if c["theorem"] == "thm2":
        matrices.append(("Gamma", c["Gamma"]))
    broken = [it for name, M in matrices if (it := _symmetric_item(name, M)) is not None]
    if broken:
        return broken
    A = _state_matrix(c["kp"], c["kv"])
    P = exact.rational_matrix(c["P"])
    lyap = A.transpose() * P + P * A                       # AᵀP + PA = −Q_eff
    residual = _to_float(lyap + exact.rational_matrix(c["Q"]))
    scale = float(np.abs(c["Q"]).max())
    rel = float(np.abs(residual).max()) / scale
    if rel <= LYAPUNOV_RTOL:
        items.append(RecheckItem("lyapunov", PROVED, f"P solves AᵀP + PA = −Q: exact residual "
                                                     f"{rel:.2g} of max|Q| "
                                                     f"(<= {LYAPUNOV_RTOL:g})"))
    else:
        i, j = np.unravel_index(int(np.argmax(np.abs(residual))), residual.shape)
        items.append(RecheckItem("lyapunov", REFUTED,
                                 f"P does not solve AᵀP + PA = −Q for the file's Q: exact "
                                 f"residual {residual[i, j]:.6g} at ({i}, {j}), {rel:.3g} of "
                                 f"max|Q|", counterexample={"entry": [float(i), float(j)],
                                                            "residual": float(residual[i, j])}))
    Q_eff = lyap * exact.rational(-1)
    items.append(_definite_item("lam_min_Q", exact.shifted(Q_eff, shift=-Fraction(
        c["lam_min_Q"])), f"λ_min(−(AᵀP + PA)) > lam_min_Q = {c['lam_min_Q']!r}"))
    items.append(_definite_item("lam_max_P", exact.shifted(P, scale=-1, shift=Fraction(
        c["lam_max_P"])), f"λ_max(P) < lam_max_P = {c['lam_max_P']!r}"))
    items.append(_definite_item("lam_min_P", exact.shifted(P, shift=-Fraction(
        c["lam_min_P"])), f"λ_min(P) > lam_min_P = {c['lam_min_P']!r}"))
    PB_sq = sum((Fraction(float(v)) ** 2 for v in c["P"][:, 2:4].ravel()), Fraction(0))
    # the ε-step needs PB_norm >= ‖PB‖₂ (implied by ‖PB‖_F <= PB_norm, the paper's form)
    if PB_sq <= Fraction(c["PB_norm"]) ** 2:
        items.append(RecheckItem("PB_norm", PROVED, f"‖PB‖_F² = {float(PB_sq):.17g} <= "
                                                    f"PB_norm² exactly (so ‖PB‖₂ <= PB_norm)"))
    else:
        PB = exact.rational_matrix(c["P"][:, 2:4])
        items.append(_definite_item("PB_norm", exact.shifted(
            PB.transpose() * PB, scale=-1, shift=Fraction(c["PB_norm"]) ** 2),
            f"‖PB‖₂ < PB_norm = {c['PB_norm']!r} (PB_norm² I − (PB)ᵀPB ≻ 0; ‖PB‖_F² = "
            f"{float(PB_sq):.17g} is above PB_norm², the spectral form)"))
    inverse = [("F", c["F"], "lam_max_F_inv", "lam_min_F_inv")]
    if c["theorem"] == "thm2":
        inverse.append(("Gamma", c["Gamma"], "lam_max_Gamma_inv", "lam_min_Gamma_inv"))
    for name, M, hi_key, lo_key in inverse:
        items.append(_definite_item(hi_key, exact.shifted(M, scale=Fraction(c[hi_key]),
                                                          shift=-1),
                                    f"λ_max({name}⁻¹) < {hi_key} = {c[hi_key]!r}"))
        items.append(_definite_item(lo_key, exact.shifted(M, scale=-Fraction(c[lo_key]),
                                                          shift=1),
                                    f"λ_min({name}⁻¹) > {lo_key} = {c[lo_key]!r}"))
    return items


# --------------------------------------------------------------------------- claim and S
def _claim_item(c: dict, S: _Set) -> RecheckItem:
    """The certificate's claim is no wider than the domain of its proofs: an ultimate bound
    (a limsup, every t >= 0) needs S's time domain and every proof it rests on (η, or ε_N)
    to cover every t >= 0; a claim on [0, T] needs nothing more."""
    where = "claim"
    claim = c["raw"].get("claim")
    if claim not in (ULTIMATE, ON_HORIZON):
        raise CertificateFileError(f"certificates[{c['index']}].claim",
                                   f"must be {ULTIMATE!r} or {ON_HORIZON!r}")
    if claim == ON_HORIZON:
        return RecheckItem(where, PROVED, "claims the comparison bound (20) on "
                                          f"[0, {S.t_final:g}] only (no limsup)")
    status = c["raw"].get("status", {})
    narrower = []
    if not S.every_t:
        narrower.append(f"S.time is {HORIZON}")
    if c["theorem"] == "thm2":
        domain = status.get("eta", {}).get("domain")
        if domain != EVERY_T:
            narrower.append(f"status.eta.domain is {domain!r}")
    else:
        kind = status.get("eps_N", {}).get("time", {}).get("kind")
        if kind != "phases":
            narrower.append(f"status.eps_N.time.kind is {kind!r} (every t >= 0 needs "
                            f"'phases')")
    if narrower:
        return RecheckItem(where, REFUTED,
                           f"the claim '{ULTIMATE}' (a limsup, every t >= 0) is wider than "
                           f"its proofs' domain: {'; '.join(narrower)}")
    return RecheckItem(where, PROVED, f"claims '{ULTIMATE}'; S and the proofs it rests on "
                                      f"cover every t >= 0")


def _design_items(c: dict, scenario: Scenario, S: _Set) -> list[RecheckItem]:
    """The certificate is for the scenario's controller, and S is the scenario's set."""
    expected = {"kp": scenario.gains.kp, "kv": scenario.gains.kv, "nu": scenario.theorem1.nu}
    matrices = {"F": scenario.matrix("theorem1.F")}
    if c["theorem"] == "thm1":
        expected["kappa"] = scenario.theorem1.kappa
    else:
        expected.update({"kappa1": scenario.theorem2.kappa1, "kappa2": scenario.theorem2.kappa2})
        matrices["Gamma"] = scenario.matrix("theorem2.Gamma")
    wrong = [f"{k} = {c[k]!r} (the scenario's {float(v)!r})" for k, v in expected.items()
             if c[k] != float(v)]
    wrong += [f"{k} differs from the scenario's" for k, v in matrices.items()
              if not np.array_equal(c[k], np.asarray(v, dtype=float))]
    items = []
    if wrong:
        items.append(RecheckItem("design", REFUTED, "not the scenario's controller: "
                                 + "; ".join(wrong)))
    else:
        items.append(RecheckItem("design", PROVED, "gains, κ, ν and F (Γ) are the scenario's"))
    box = scenario.uncertainty
    true_arm = np.asarray(scenario.robot_true.vector(), dtype=float)
    arms_ok = ((np.array_equal(S.lower, box.lower()) and np.array_equal(S.upper, box.upper()))
               or (np.array_equal(S.lower, true_arm) and np.array_equal(S.upper, true_arm)))
    same = (arms_ok
            and (S.every_x or np.array_equal(S.x_box,
                                             np.asarray(scenario.verify.x_box, dtype=float)))
            and np.array_equal(S.disturbance, [[iv.lo, iv.hi] for iv in
                                               scenario.verify.disturbance])
            and (S.every_t or S.t_final == float(scenario.simulation.t_final)))
    items.append(RecheckItem("S", PROVED if same else NOT_PROVED,
                             "S is the scenario's set (its box of arms or its true arm)"
                             if same else
                             "S differs from the scenario's [verify] set, uncertainty box "
                             "and true arm; the claims are re-checked on the file's S"))
    must = ["nu", "m", "lam_min_P", "lam_min_F_inv"] + (
        ["gamma", "kappa"] if c["theorem"] == "thm1" else
        ["kappa1", "kappa2", "lam_min_Gamma_inv"])
    wrong = [k for k in must if not c[k] > 0] + (["c0"] if c["c0"] < 0 else [])
    items.append(RecheckItem("signs", REFUTED if wrong else PROVED,
                             f"must be positive (c0: >= 0) and is not: {', '.join(wrong)}"
                             if wrong else f"{', '.join(must)} > 0 and c0 >= 0"))
    return items


@contextmanager
def _no_disk_cache():
    old = os.environ.get("FLNN_SYM_CACHE_DIR")
    os.environ["FLNN_SYM_CACHE_DIR"] = "off"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("FLNN_SYM_CACHE_DIR", None)
        else:
            os.environ["FLNN_SYM_CACHE_DIR"] = old


def _inertia(S: _Set):
    """c₀ and m over the file's arm box, recomputed (no memory or disk cache)."""
    from .inertia import inertia_bounds

    box = UncertaintyBox(**{n: Interval(lo=float(lo), hi=float(hi)) for n, lo, hi
                            in zip(PARAM_NAMES, S.lower, S.upper, strict=True)})
    with _no_disk_cache():
        return inertia_bounds.__wrapped__(box)


def _inertia_point(argmax: tuple, S: _Set) -> dict:
    """Where an extreme of the inertia bounds is attained: cos q₂ and the varying arm."""
    return {"cos_q2": float(argmax[0]),
            "arm": {PARAM_NAMES[int(i)]: float(v) for i, v in zip(S.varying, argmax[1:],
                                                                   strict=True)}}


def _inertia_items(c: dict, bounds, S: _Set) -> list[RecheckItem]:
    items = []
    if c["c0"] >= bounds.c0:
        items.append(RecheckItem("c0", PROVED, f"c0 = {c['c0']!r} >= the re-derived bound "
                                               f"{bounds.c0!r} (interval branch and bound)"))
    elif c["c0"] < bounds.c0_sampled * (1 - 1e-9):
        point = _inertia_point(bounds.frobenius_sq.argmax, S)
        items.append(RecheckItem("c0", REFUTED, f"c0 = {c['c0']!r} < ‖I − M⁻¹‖_F = "
                                                f"{bounds.c0_sampled!r} attained on the box",
                                 counterexample={**point, "value": float(bounds.c0_sampled)}))
    else:
        items.append(RecheckItem("c0", NOT_PROVED, f"c0 = {c['c0']!r} lies between the "
                                                   f"attained {bounds.c0_sampled!r} and the "
                                                   f"proved {bounds.c0!r}"))
    if c["m"] <= bounds.m:
        items.append(RecheckItem("m", PROVED, f"m = {c['m']!r} <= the re-derived bound "
                                              f"{bounds.m!r} (interval branch and bound)"))
    elif c["m"] > bounds.m_sampled * (1 + 1e-9):
        point = _inertia_point(bounds.lam_max_M.argmax, S)
        items.append(RecheckItem("m", REFUTED, f"m = {c['m']!r} > 1/λ_max(M) = "
                                               f"{bounds.m_sampled!r} attained on the box",
                                 counterexample={**point, "value": float(bounds.m_sampled)}))
    else:
        items.append(RecheckItem("m", NOT_PROVED, f"m = {c['m']!r} lies between the proved "
                                                  f"{bounds.m!r} and the attained "
                                                  f"{bounds.m_sampled!r}"))
    return items


# --------------------------------------------------------------------------- λ, δ, bounds
_iv = mpmath.iv


def _derived_item(id: str, claim: float | None, value, direction: str) -> RecheckItem:
    """``claim`` against the enclosure ``value``: ``lower`` claims must be <= it."""
    lo, hi = float(value.a), float(value.b)
    if claim is None:
        return RecheckItem(id, NOT_PROVED, f"no {id} is claimed (the theorem does not apply)")
    text = f"{id} = {claim!r}, recomputed in [{lo!r}, {hi!r}]"
    if direction == "lower":
        safe, wrong = value.a >= claim, value.b < claim
    else:
        safe, wrong = value.b <= claim, value.a > claim
    if safe:
        return RecheckItem(id, PROVED, text + " (interval arithmetic)")
    if wrong:
        side = "above" if direction == "lower" else "below"
        return RecheckItem(id, REFUTED, text + f": the claim is {side} it",
                           counterexample={"recomputed": [lo, hi], "claimed": claim})
    return RecheckItem(id, NOT_PROVED, text + ": within rounding of the claim")


def _derived_items(c: dict) -> list[RecheckItem]:
    v = {k: _iv.mpf(c[k]) for k in ("lam_min_Q", "lam_max_P", "lam_min_P", "PB_norm",
                                    "lam_max_F_inv", "lam_min_F_inv", "nu", "c0")}
    W_sq = sum((_iv.mpf(float(w)) ** 2 for w in c["W"].ravel()), _iv.mpf(0))
    if c["theorem"] == "thm1":
        gamma, kappa, eps = _iv.mpf(c["gamma"]), _iv.mpf(c["kappa"]), _iv.mpf(c["eps_N"])
        a, b = (v["lam_min_Q"] - gamma) / v["lam_max_P"], kappa / v["lam_max_F_inv"]
        lam = _iv.mpf([min(a.a, b.a), min(a.b, b.b)])
        delta = kappa * W_sq / 2 + v["PB_norm"] ** 2 * eps ** 2 / (2 * gamma) + v["nu"] * v["c0"]
        floors = [("x_bound", v["lam_min_P"]), ("W_tilde_bound", v["lam_min_F_inv"])]
    else:
        k1, k2 = _iv.mpf(c["kappa1"]), _iv.mpf(c["kappa2"])
        parts = [v["lam_min_Q"] / v["lam_max_P"], k1 / v["lam_max_F_inv"],
                 k2 / _iv.mpf(c["lam_max_Gamma_inv"])]
        lam = _iv.mpf([min(p.a for p in parts), min(p.b for p in parts)])
        Delta_sq = sum((_iv.mpf(float(e)) ** 2 for e in c["eta"]), _iv.mpf(0)) + W_sq \
            + v["c0"] ** 2
        delta = k1 * W_sq / 2 + k2 * Delta_sq / 2 + v["nu"]
        floors = [("x_bound", v["lam_min_P"]), ("W_tilde_bound", v["lam_min_F_inv"]),
                  ("Delta_tilde_bound", _iv.mpf(c["lam_min_Gamma_inv"]))]
    items = [_derived_item("lam", c["lam"], lam, "lower"),
             _derived_item("delta", c["delta"], delta, "upper")]
    if c["lam"] is None or c["delta"] is None or c["lam"] <= 0:
        items.append(RecheckItem("applies", NOT_PROVED, "λ is not positive: no bound follows"))
        return items
    lam_c, delta_c = _iv.mpf(c["lam"]), _iv.mpf(c["delta"])
    for key, floor in floors:
        items.append(_derived_item(key, c[key], _iv.sqrt(2 * delta_c / (lam_c * floor)),
                                   "upper"))
    return items


def _closure_item(c: dict, scenario: Scenario, S: _Set, *, eta_proved: bool = False
                  ) -> RecheckItem:
    """{V <= max(V(0), δ/λ)} projected on x inside the x-box of S, exactly (automatic when η
    is proved for every x: S then has no x-box)."""
    if c["lam"] is None or c["delta"] is None or c["lam"] <= 0:
        return RecheckItem("closure", NOT_PROVED, "no λ > 0: no region to close")
    if eta_proved:
        return RecheckItem("closure", PROVED, "η is proved for every x, so S has no x-box and "
                                              "every sublevel set of V lies in it")
    x0 = np.array([*scenario.initial.e, *scenario.initial.de], dtype=float)
    P = exact.rational_matrix(c["P"])
    xq = exact.rational_matrix(x0.reshape(-1, 1))
    V0 = exact.as_fraction((xq.transpose() * P * xq).to_list()[0][0]) / 2
    W = exact.rational_matrix(c["W"])                      # W̃(0) = W − Ŵ(0), Ŵ(0) = 0
    Y = exact.solve(c["F"], c["W"])
    V0 += sum((exact.as_fraction(a) * exact.as_fraction(b) for a, b in
               zip(W.to_list_flat(), Y.to_list_flat(), strict=True)), Fraction(0)) / 2
    if c["theorem"] == "thm2":
        D = c["Delta"] - np.asarray(scenario.theorem2.Delta0, dtype=float)
        Dq = exact.rational_matrix(D.reshape(-1, 1))
        Z = exact.solve(c["Gamma"], D.reshape(-1, 1))
        V0 += sum((exact.as_fraction(a) * exact.as_fraction(b) for a, b in
                   zip(Dq.to_list_flat(), Z.to_list_flat(), strict=True)), Fraction(0)) / 2
    level = max(V0, Fraction(c["delta"]) / Fraction(c["lam"]))
    P_inv = exact.solve(c["P"], np.eye(4)).to_list()
    squared = [2 * level * exact.as_fraction(P_inv[i][i]) for i in range(4)]
    ratios = [math.sqrt(float(sq)) / float(b) for sq, b in zip(squared, S.x_box, strict=True)]
    worst = int(np.argmax(ratios))
    closes = all(sq <= Fraction(float(b)) ** 2 for sq, b in zip(squared, S.x_box, strict=True))
    if c["raw"].get("verdict") == "not certifiable":
        # the file claims that no certificate of the theorem's form closes; this one must not
        if closes:
            return RecheckItem("closure", REFUTED,
                               f"the file says 'not certifiable', but {{V <= "
                               f"{float(level):.6g}}} lies inside the x-box (at most "
                               f"{ratios[worst]:.3g} of it, exact)")
        return RecheckItem("closure", PROVED,
                           f"does not close, as the file's verdict 'not certifiable' says: "
                           f"{{V <= max(V(0), δ/λ) = {float(level):.6g}}} reaches "
                           f"{ratios[worst]:.3g} times the x-box along axis {worst} (exact); "
                           f"that no W, ε_N, γ closes rests on verify's LP proof "
                           f"(status.certifiability), which is not re-run here")
    if closes:
        return RecheckItem("closure", PROVED, f"{{V <= {float(level):.6g}}} reaches at most "
                                              f"{ratios[worst]:.3g} of the x-box (exact)")
    return RecheckItem("closure", NOT_PROVED,
                       f"{{V <= max(V(0), δ/λ) = {float(level):.6g}}} reaches {ratios[worst]:.3g}"
                       f" times the x-box along axis {worst} (exact), so the trajectory may "
                       f"leave S, where ε_N/η were established")


# --------------------------------------------------------------------------- ε_N and η
PROVE_SECONDS = 600.0
"""Default time limit (per worker) of the branch and bound that re-proves a file's ε_N."""


def prove_eps_N(document_cert: dict, scenario: Scenario, S: _Set | None = None, *,
                seconds: float = PROVE_SECONDS, workers: int = 2) -> dict | None:
    """A proof of ε_N >= ‖f − Wᵀφ‖ on all of S, from scratch.

    Parameters
    ----------
    document_cert : dict
        The certificate's object of the file (its ``W`` and ``eps_N``).
    scenario : Scenario
        The scenario (f and φ; its ``[verify]`` box must be the file's S).
    S : _Set or None
        The file's S (x-box, arm box, disturbance range, horizon); None uses the scenario's.
    seconds : float
        Time limit per worker; 0 attaches no prover.
    workers : int
        Processes.

    Returns
    -------
    dict or None
        ``{"status": "proved", "method": ...}`` when a branch and bound over S
        (:func:`flnn_sym.proof.prove_max`, outward-rounded affine arithmetic, no stored
        proof) brings the upper bound down to the file's ε_N; ``{"status": "refuted",
        "point": ...}`` when it finds a point above it; None when it ran out of time.

    Notes
    -----
    The branch and bound stops at the file's ε_N (not at a gap), so a claim with slack is
    proved sooner than the original proof. It models f independently of the CasADi path
    that built the certificate (:mod:`flnn_sym.proof.model`).
    """
    if seconds <= 0 or document_cert.get("theorem") != "thm1":
        return None
    from ..proof.libm import libm_check

    if not libm_check().holds:
        return None
    from ..progress import Progress, against_time_limit, announce, format_seconds
    from ..proof import proof_set, prove_max, residual_objective

    if S is not None:
        if scenario.flnn.activation != "sigmoid":
            return None
        if np.array_equal(S.lower, S.upper):
            from ..verify.pipeline import true_arm_scenario

            if not np.array_equal(S.lower, np.asarray(scenario.robot_true.vector())):
                return None
            scenario = true_arm_scenario(scenario)
        box = scenario.uncertainty
        if not (np.array_equal(np.asarray(box.lower()), S.lower)
                and np.array_equal(np.asarray(box.upper()), S.upper)):
            return None
        scenario = replace(scenario, simulation=replace(scenario.simulation,
                                                        t_final=float(S.t_final)),
                           verify=replace(scenario.verify,
                                          x_box=tuple(float(v) for v in S.x_box)))
    claim = float(document_cert["eps_N"])
    ps = proof_set(scenario, time="horizon")
    announce(f"check-certificate: {document_cert.get('theorem')}/{document_cert.get('name')}: "
             f"proving ε_N <= {claim:.4g} from scratch by branch and bound (minutes: at most "
             f"{format_seconds(seconds)} per worker, {workers} workers; nothing stored is "
             f"read, nothing is stored)")
    with Progress("ε_N branch and bound", measure="of S resolved", limit=seconds) as progress:
        with against_time_limit(progress, seconds):
            bound = prove_max(ps, residual_objective(document_cert["W"]), target=claim,
                              time_limit=seconds, workers=workers, max_boxes=10**9)
        progress.close("proved" if bound.upper <= claim else "refuted" if bound.lower > claim
                       else "not proved within its time limit")
    if bound.lower > claim:
        return {"status": "refuted", "point": bound.argmax, "value": bound.lower}
    if bound.upper <= claim:
        return {"status": PROVED,
                "method": f"branch and bound over S from scratch (flnn_sym.proof, affine "
                          f"arithmetic, no stored proof): ‖f − Wᵀφ‖ <= {bound.upper:.8g} "
                          f"<= ε_N on {ps.time.statement}; {bound.boxes} boxes, "
                          f"{bound.seconds:.0f} s"}
    return None


def prove_eta(document_cert: dict, scenario: Scenario, S: _Set | None = None) -> dict | None:
    """A proof of ‖f‖ <= η(‖x‖) = δ₁ + δ₂‖x‖ + δ₃‖x‖², when the file claims one for every x.

    Parameters
    ----------
    document_cert : dict
        The certificate's object of the file.
    scenario : Scenario
        The scenario.
    S : _Set or None
        The certificate's own S: its arm set (the box or the true arm) and its time domain
        (a claim for every t >= 0 is proved only when η re-derives for every t >= 0).

    Returns
    -------
    dict or None
        ``{"status": "proved", "method": ...}`` when the file says η holds for every x
        (status ``eta.global``) and η, re-derived from the scenario from scratch (no cache)
        by :mod:`flnn_sym.certify.eta_bound`, is at most the claimed one, entry by entry; else None.

    Notes
    -----
    The re-derivation repeats the structural bound and its branch and bounds; it does not
    read the file's suprema.
    """
    claim = _global_eta(document_cert)
    if claim is None:
        return None
    from .eta_bound import ETA_RTOL, _prove_eta

    arms = claim["arms"]
    if S is not None:
        box, true_arm = scenario.uncertainty, np.asarray(scenario.robot_true.vector())
        if np.array_equal(S.lower, S.upper) and np.array_equal(S.lower, true_arm):
            arms = "true"
        elif np.array_equal(S.lower, box.lower()) and np.array_equal(S.upper, box.upper()):
            arms = "box"
        else:
            return None
        if not S.every_t:
            scenario = replace(scenario, simulation=replace(scenario.simulation,
                                                            t_final=float(S.t_final)))
    with _no_disk_cache():
        fresh = _prove_eta(scenario, arms=arms, rtol=ETA_RTOL, max_boxes=20_000)
    if S is not None and S.every_t and fresh.domain != EVERY_T:
        return None           # η re-derives on [0, T] only: a claim for every t is not proved
    claimed = np.asarray(document_cert["eta"], dtype=float)
    if np.all(claimed >= fresh.eta):
        return {"status": PROVED,
                "method": "re-derived from the scenario (flnn_sym.certify.eta_bound, no cache): "
                          f"η = "
                          f"({', '.join(f'{v:.6g}' for v in fresh.eta)}) <= the claim, for "
                          f"every x, {fresh.domain}, {arms} arm(s)"}
    return None


def _global_eta(document_cert: dict) -> dict | None:
    """The file's claim that η holds for every x (``status.eta.global``), if it makes one."""
    status = document_cert.get("status", {}).get("eta", {})
    if document_cert.get("theorem") != "thm2" or not status.get("global"):
        return None
    if status.get("arms") not in ("true", "box"):
        raise CertificateFileError("status.eta.arms", "must be 'true' or 'box' for a global η")
    return status


GLOBAL_SEARCH_SCALE = 20.0
"""How far beyond S's x-box the search for a counterexample to a global η looks."""


TIME_SEARCH_FACTOR = 100.0
"""A claim for every t >= 0 is searched on t in [0, TIME_SEARCH_FACTOR · T]: a disturbance
that is not periodic may exceed η only long after the simulated horizon."""


def _search_set(c: dict, scenario: Scenario, S: _Set) -> _Set:
    """The set the search for a counterexample covers: the certificate's S, with every x (a
    box :data:`GLOBAL_SEARCH_SCALE` times the scenario's x-box) for a global η, and times up
    to :data:`TIME_SEARCH_FACTOR` · T for a claim on every t >= 0."""
    t_final = S.t_final * TIME_SEARCH_FACTOR if S.every_t else S.t_final
    x_box = S.x_box * GLOBAL_SEARCH_SCALE if _global_eta(c["raw"]) is not None else S.x_box
    return replace(S, x_box=x_box, t_final=t_final)


def _excess_function(scenario: Scenario, S: _Set, c: dict) -> ca.Function:
    """z = (t, x, varying arm) ↦ ‖f − Wᵀφ‖ − ε_N (or ‖f‖ − η(‖x‖)) and its gradient."""
    fn = model_error_function(scenario.flnn, scenario.trajectory)
    varying = S.varying
    z = ca.SX.sym("z", 5 + varying.size)
    d = ca.SX.sym("d", 2)
    k = ca.SX.sym("k", fn.size1_in(4))
    p = ca.SX(ca.DM(S.lower))
    for j, i in enumerate(varying):
        p[int(i)] = z[5 + j]
    f, phi = fn(z[0], z[1:5], p, d, k)
    if c["theorem"] == "thm1":
        r = f - ca.DM(c["W"]).T @ phi
        excess = ca.norm_2(r) - c["eps_N"]
    else:
        x_norm = ca.norm_2(z[1:5])
        d1, d2, d3 = (float(v) for v in c["eta"])
        excess = ca.norm_2(f) - (d1 + d2 * x_norm + d3 * x_norm ** 2)
    return ca.Function("flnn_recheck_excess", [z, d, k], [excess, ca.gradient(excess, z)],
                       ["z", "d", "k"], ["excess", "grad"])


def _design_constants(c: dict, scenario: Scenario) -> np.ndarray:
    return ControllerDesign(
        kp=c["kp"], kv=c["kv"], P=c["P"], c0=c["c0"], m=c["m"], F=c["F"],
        kappa=c.get("kappa", c.get("kappa1")), nu=c["nu"],
        p0=scenario.robot_nominal.vector(), kappa1=c.get("kappa1", scenario.theorem2.kappa1),
        kappa2=c.get("kappa2", scenario.theorem2.kappa2),
        Gamma=c.get("Gamma", scenario.matrix("theorem2.Gamma")), flnn=scenario.flnn,
    ).constants()


def _bounds(S: _Set) -> tuple[np.ndarray, np.ndarray]:
    v = S.varying
    lo = np.concatenate([[0.0], -S.x_box, S.lower[v]])
    hi = np.concatenate([[S.t_final], S.x_box, S.upper[v]])
    return lo, hi


def _start_points(S: _Set, points: int) -> np.ndarray:
    lo, hi = _bounds(S)
    dim = lo.size
    out = []
    for level, scale in enumerate(SEARCH_SCALES):
        u = qmc.Sobol(d=dim, scramble=True, seed=SEARCH_SEED + level).random_base2(
            max(1, int(round(math.log2(max(points, 2))))))
        z = lo + (hi - lo) * u
        z[:, 1:5] *= scale
        out.append(z)
    return np.vstack(out)


def _argmax_point(c: dict, S: _Set) -> tuple[np.ndarray, np.ndarray] | None:
    arg = c.get("argmax")
    if not isinstance(arg, dict):
        return None
    try:
        arm = S.lower.copy()
        for name, value in dict(arg.get("arm", {})).items():
            arm[PARAM_NAMES.index(name)] = float(value)
        z = np.concatenate([[float(arg["t"])], [float(v) for v in arg["e"]],
                            [float(v) for v in arg["de"]], arm[S.varying]])
        d = np.array([float(v) for v in arg["d"]])
    except (KeyError, TypeError, ValueError):
        return None
    lo, hi = _bounds(S)
    return np.clip(z, lo, hi), d


def _describe(z: np.ndarray, d: np.ndarray, S: _Set) -> dict:
    return {"t": float(z[0]), "e": [float(v) for v in z[1:3]],
            "de": [float(v) for v in z[3:5]],
            "arm": {PARAM_NAMES[int(i)]: float(z[5 + j]) for j, i in enumerate(S.varying)},
            "d": [float(v) for v in d]}


def _enclosure(scenario: Scenario, S: _Set, c: dict, k: np.ndarray, z: np.ndarray,
               d: np.ndarray):
    """The residual (‖f − Wᵀφ‖ or ‖f‖) and its threshold at z, as intervals (the tape)."""
    tape = interval_function(model_error_function(scenario.flnn, scenario.trajectory))
    p = S.lower.copy()
    p[S.varying] = z[5:]
    f, phi = tape([z[0]], z[1:5], p, d, k)
    if c["theorem"] == "thm1":
        W = c["W"]
        r = [f[i] - sum((_iv.mpf(float(W[a, i])) * phi[a] for a in range(W.shape[0])),
                        _iv.mpf(0)) for i in range(2)]
        threshold = _iv.mpf(c["eps_N"])
    else:
        r = list(f)
        x_norm = _iv.sqrt(sum((_iv.mpf(float(v)) ** 2 for v in z[1:5]), _iv.mpf(0)))
        d1, d2, d3 = (_iv.mpf(float(v)) for v in c["eta"])
        threshold = d1 + d2 * x_norm + d3 * x_norm ** 2
    return _iv.sqrt(r[0] ** 2 + r[1] ** 2), threshold


def _corner_grid(S: _Set) -> np.ndarray:
    """Every corner of the x-box × the arm box at :data:`CORNER_TIMES` times of [0, T]."""
    signs = np.array(np.meshgrid(*[(-1.0, 1.0)] * 4, indexing="ij")).reshape(4, -1).T
    v = S.varying
    arms = (np.array(np.meshgrid(*[(S.lower[i], S.upper[i]) for i in v], indexing="ij"))
            .reshape(v.size, -1).T if v.size else np.zeros((1, 0)))
    return np.array([np.concatenate([[t], s * S.x_box, a])
                     for t in np.linspace(0.0, S.t_final, CORNER_TIMES)
                     for s in signs for a in arms])


def _diverse_starts(Z: np.ndarray, values: np.ndarray, corners: np.ndarray,
                    width: np.ndarray) -> list:
    """The best points, skipping any within :data:`START_SEPARATION` of a chosen one."""
    chosen: list = []
    for o in np.argsort(values, axis=None)[::-1]:
        ci, j = np.unravel_index(o, values.shape)
        if not np.isfinite(values[ci, j]):
            break
        if any(cj == ci and np.max(np.abs(Z[j] - z) / width) < START_SEPARATION
               for cj, z in ((c, z) for z, d, c in chosen)):
            continue
        chosen.append((Z[j].copy(), corners[ci], ci))
        if len(chosen) >= SEARCH_STARTS:
            break
    return [(z, d) for z, d, _ in chosen]


def _search_item(c: dict, scenario: Scenario, S: _Set, points: int, log: dict,
                 prove_seconds: float = PROVE_SECONDS,
                 proofs: dict | None = None, own: _Set | None = None) -> RecheckItem:
    """Refute ε_N (η) by a point of S above it, else ask the prover; else not proved."""
    what = "eps_N" if c["theorem"] == "thm1" else "eta"
    fn = _excess_function(scenario, S, c)
    k = _design_constants(c, scenario)
    corners = S.corners()
    Z = np.vstack([_start_points(S, points), _corner_grid(S)])
    lo, hi = _bounds(S)
    mapped = fn.map(Z.shape[0], "serial")
    values = np.vstack([np.array(mapped(Z.T, np.tile(d.reshape(2, 1), (1, Z.shape[0])), k)[0]
                                 ).ravel() for d in corners])          # (C, K)
    values = np.where(np.isfinite(values), values, -np.inf)
    width = np.where(hi > lo, hi - lo, 1.0)
    starts = _diverse_starts(Z, values, corners, width)
    known = _argmax_point(c, S)
    if known is not None:
        starts.insert(0, known)
    top = np.unravel_index(int(np.argmax(values)), values.shape)
    candidates = [(float(values[top]), Z[top[1]], corners[top[0]])]
    for z0, d in starts:
        def objective(z, d=d):
            e, g = fn(z, d, k)
            e = float(e)
            if not math.isfinite(e):
                return 1e300, np.zeros_like(z)
            return -e, -np.array(g).ravel()

        res = minimize(objective, z0, jac=True, method="L-BFGS-B",
                       bounds=list(zip(lo, hi, strict=True)),
                       options={"maxiter": 200, "ftol": 1e-14, "gtol": 1e-10})
        z = np.clip(res.x, lo, hi)
        candidates.append((float(fn(z, d, k)[0]), z, d))
    candidates.sort(key=lambda item: -item[0])
    log[f"{c['theorem']}/{c['name']}"] = {"points": int(Z.shape[0]),
                                          "disturbance_corners": int(corners.shape[0]),
                                          "local_maximisations": len(starts),
                                          "best_excess": candidates[0][0]}
    claim = (f"eps_N = {c['eps_N']!r}" if what == "eps_N" else
             f"eta = ({', '.join(repr(float(v)) for v in c['eta'])})")
    for value, z, d in candidates[:4]:
        if value <= 0:
            break
        residual, threshold = _enclosure(scenario, S, c, k, z, d)
        excess = residual - threshold
        if excess.a > 0:
            point = _describe(z, d, S)
            point.update({"residual": float(residual.a), "threshold": float(threshold.b),
                          "residual_enclosure": [float(residual.a), float(residual.b)]})
            name = "‖f − Wᵀφ‖" if what == "eps_N" else "‖f‖"
            bound = "ε_N" if what == "eps_N" else "η(‖x‖)"
            return RecheckItem(what, REFUTED,
                               f"{claim} is exceeded on S: {name} >= {float(residual.a):.8g} "
                               f"> {bound} = {float(threshold.b):.8g} (interval enclosure)",
                               counterexample=point)
    best_value, best_z, best_d = candidates[0]
    if what == "eps_N":
        # certificates that share W and ε_N (the spectral one shares the paper's) share the
        # branch and bound of this run of the check (``proofs``; no cache across runs)
        proofs = {} if proofs is None else proofs
        key = (np.asarray(c["W"], dtype=float).tobytes(), float(c["eps_N"]),
               S.lower.tobytes(), S.upper.tobytes())
        if key not in proofs:
            proofs[key] = prove_eps_N(c["raw"], scenario, own or S, seconds=prove_seconds)
        proof = proofs[key]
    else:
        proof = prove_eta(c["raw"], scenario, own or S)
    if proof and proof.get("status") == "refuted":
        return RecheckItem(what, REFUTED,
                           f"{claim} is exceeded on S: the branch and bound found ‖f − Wᵀφ‖ "
                           f"= {proof['value']:.8g} > ε_N (floating point at the point)",
                           counterexample=proof["point"])
    if proof and proof.get("status") == PROVED:
        return RecheckItem(what, PROVED, f"{claim}: {proof.get('method', 'proved')}")
    said = c["raw"].get("status", {}).get(what, {}).get("status")
    if what == "eps_N":
        why_not = ("the branch and bound did not reach it in its time limit" if prove_seconds > 0
                   else "no branch and bound was asked for: --prove-seconds 0")
    else:
        why_not = ("η is re-derived only when the file claims it for every x, and the "
                   "re-derived η must not exceed the claim and must cover S's time domain")
    return RecheckItem(what, NOT_PROVED,
                       f"{claim}: no point of S found above it ({Z.shape[0]} points × "
                       f"{corners.shape[0]} disturbance corners, {len(starts)} local "
                       f"maximisations; best margin {-best_value:.6g} at "
                       f"{_point_text(_describe(best_z, best_d, S))}), but it is not proved "
                       f"between the points (the file says {said!r}; "
                       f"{why_not})")


# --------------------------------------------------------------------------- the whole file
@reports_to_log
def check_certificate(document: dict, *, scenario: Scenario | None = None,
                      search_points: int = SEARCH_POINTS,
                      prove_seconds: float = PROVE_SECONDS, log=None) -> RecheckResult:
    """Re-verify a certificate file from scratch.

    Parameters
    ----------
    document : dict
        The parsed ``certificate.json``.
    scenario : Scenario or None
        The scenario; None reads the file's own ``scenario_toml``.
    search_points : int
        Sobol points of S per scale of :data:`SEARCH_SCALES` in the search for a point
        above ε_N or η (rounded to a power of two).
    prove_seconds : float
        Time limit (per worker) of the branch and bound that re-proves each ε_N
        (:func:`prove_eps_N`); 0 attaches no prover.
    log : callable or None
        Receives the announcements and the progress of the long proofs (the branch and
        bounds of ε_N, c₀ and m, η's suprema; :mod:`flnn_sym.progress`); None: the
        enclosing :func:`flnn_sym.progress.reporting`, silent without one.

    Returns
    -------
    RecheckResult
        Every claim of every certificate: proved, refuted (with a counterexample) or not
        proved.

    Notes
    -----
    Raises :class:`CertificateFileError` (one line naming the field) for a missing or
    malformed field. Nothing is read from a cache: c₀ and m are re-derived by the interval
    branch and bound, the matrices decided exactly, λ, δ and the bounds recomputed in
    interval arithmetic.
    """
    if not isinstance(document, dict):
        raise CertificateFileError("", "the file must hold a JSON object")
    if _need(document, "format", "") != FORMAT:
        raise CertificateFileError("format", f"must be {FORMAT!r} (got "
                                             f"{_kind(document.get('format'))})")
    scenario, mismatch = _scenario_of(document, scenario)
    raw = _need(document, "certificates", "")
    if not isinstance(raw, list) or not raw:
        raise CertificateFileError("certificates", "must be a non-empty list")
    if not all(isinstance(r, dict) for r in raw):
        raise CertificateFileError("certificates", "must be a list of objects")
    sets = [_read_set(r, f"certificates[{i}].", scenario) for i, r in enumerate(raw)]
    certs = [_read_certificate(r, i, scenario.flnn.neurons) for i, r in enumerate(raw)]
    log: dict = {"seed": SEARCH_SEED, "scales": list(SEARCH_SCALES)}
    proofs: dict = {}
    inertia: dict = {}
    out = []
    for c, S in zip(certs, sets, strict=True):
        key = (S.lower.tobytes(), S.upper.tobytes())
        if key not in inertia:
            inertia[key] = _inertia(S)
        items = [] if mismatch is None else [mismatch]
        items += [_claim_item(c, S)]
        items += _design_items(c, scenario, S) + _matrix_items(c)
        items += _inertia_items(c, inertia[key], S) + _derived_items(c)
        search = _search_item(c, scenario, _search_set(c, scenario, S), search_points, log,
                              prove_seconds, proofs, S)
        eta_proved = _global_eta(c["raw"]) is not None and search.status == PROVED
        items.append(_closure_item(c, scenario, S, eta_proved=eta_proved))
        items.append(search)
        out.append(CertificateRecheck(theorem=c["theorem"], name=c["name"], items=tuple(items)))
    return RecheckResult(scenario=scenario.name, certificates=tuple(out), search=log,
                         scenario_sha256=scenario_hash(scenario_to_toml(scenario)))
