"""The re-checkable certificate of an enclosure, and its independent checker.

A certificate (:func:`certificate_of`) is a JSON-ready dict: the scenario as TOML, the
controller, the exact floats of p, d, k and s₀ (hexadecimal), the digest of the program built
from them, the Taylor order, and per step its time t, length h, kind and order, its a priori box
A and its box at t + h; then the claims (the bounds over [T/2, T]). The boxes are stored as
base64 of the little-endian float64 arrays (exact, deterministic, compact).

:func:`check_certificate` re-builds the right-hand side from the certificate alone (no
simulation), checks its digest, and replays every step: it re-evaluates the stored a priori
box's inclusion P + [0, h]ᴷ x_[K](A) ⊂ int A (first-order steps: X + [0, h] f(A) ⊂ int A),
computes its own enclosure at t + h and checks that the stored box holds it, and finally
re-derives the bounds and checks the claimed ones hold them. A certificate altered anywhere
(a box shrunk, a step lengthened, a claim tightened, another arm) is refuted, with the step and
the reason.
"""

from __future__ import annotations

import base64
import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .lohner import LohnerSet, ProgramStepper, StepFailure, StepRecord, euler_step, lohner_step
from .native import TaylorEvaluator, libm_holds
from .program import Program, loop_program
from .run import EnclosureResult, bounds_over
from .sources import (
    ClosedLoop,
    Interval,
    ScenarioError,
    scenario_from_toml,
)

__all__ = ["FORMAT", "CheckResult", "certificate_of", "check_certificate", "program_digest"]

FORMAT = "flnn-sym enclosure certificate 1"
"""The ``format`` field of every certificate."""


def program_digest(program: Program) -> str:
    """The sha256 of a program's arrays.

    Parameters
    ----------
    program : Program
        The program.

    Returns
    -------
    str
        64 hexadecimal digits.

    Notes
    -----
    Binds a certificate to the right-hand side it was made for.
    """
    digest = hashlib.sha256()
    for arr in (program.op, program.a1, program.a2, program.const, program.xin, program.dep,
                program.out):
        digest.update(np.ascontiguousarray(arr).tobytes())
    return digest.hexdigest()


def _pack(arr: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(arr, dtype="<f8").tobytes()).decode("ascii")


def _unpack(text: str, shape: tuple[int, ...]) -> np.ndarray:
    raw = base64.b64decode(text.encode("ascii"), validate=True)
    arr = np.frombuffer(raw, dtype="<f8").astype(float)
    if arr.size != int(np.prod(shape)):
        raise ValueError(f"a packed array has {arr.size} numbers, expected {np.prod(shape)}")
    return arr.reshape(shape)


def _hex(values) -> list[str]:
    return [float(v).hex() for v in np.asarray(values, float).ravel()]


def _unhex(values) -> np.ndarray:
    return np.array([float.fromhex(v) for v in values])


def certificate_of(result: EnclosureResult) -> dict:
    """The certificate of a proved (or stopped) enclosure.

    Parameters
    ----------
    result : EnclosureResult
        From :func:`flnn_sym.enclosure.run.enclose_run`.

    Returns
    -------
    dict
        JSON-serialisable; see the module docstring.

    Notes
    -----
    A stopped run's certificate holds the steps it proved and no claims.
    """
    steps = result.steps
    n = result.loop.state_size
    inputs = result.inputs
    program = loop_program(result.loop, inputs["p"], inputs["d"], inputs["k"])
    scenario_toml = result.extras.get("scenario_toml")
    return {
        "format": FORMAT,
        "scenario_toml": scenario_toml,
        "controller": result.controller,
        "p": _hex(inputs["p"]), "d": _hex(inputs["d"]), "k": _hex(inputs["k"]),
        "s0": _hex(inputs["s0"]),
        "program_sha256": program_digest(program),
        "order": int(result.settings.order),
        "jacobian_order": int(result.settings.jacobian_order),
        "pieces": int(result.settings.pieces),
        "t_final": float(result.t_final).hex(),
        "half": float(result.extras["half"]).hex(),
        "state_size": n,
        "steps": {
            "count": len(steps),
            "t": _hex([r.t for r in steps]),
            "h": _hex([r.h for r in steps]),
            "kind": "".join("T" if r.kind == "taylor" else "E" for r in steps),
            "apriori": _pack(np.array([[r.apriori.lo, r.apriori.hi] for r in steps])),
            "end": _pack(np.array([[r.end.lo, r.end.hi] for r in steps])),
        },
        "claims": None if not result.proved else {
            "max_abs_e": [[float(a).hex(), float(b).hex()] for a, b in result.max_abs_e],
            "max_norm_x": [float(v).hex() for v in result.max_norm_x],
        },
    }


@dataclass(frozen=True)
class CheckResult:
    """The verdict of :func:`check_certificate`.

    Parameters
    ----------
    ok : bool
        Every step and every claim re-verified.
    reason : str
        What was checked, or what failed.
    step : int or None
        The first step that failed, when one did.
    max_abs_e, max_norm_x : list or None
        The bounds the checker derived itself.

    Notes
    -----
    ``ok`` is False for a certificate of a stopped run that makes no claims only when a step
    fails; its steps alone can be valid.
    """

    ok: bool
    reason: str
    step: int | None = None
    max_abs_e: list | None = None
    max_norm_x: tuple[float, float] | None = None


def _contains(outer_lo, outer_hi, inner: Interval) -> bool:
    return bool(np.all(outer_lo <= inner.lo) and np.all(inner.hi <= outer_hi))


def check_certificate(cert: dict, *, threads: int = 2) -> CheckResult:
    """Re-verify a certificate without the simulation.

    Parameters
    ----------
    cert : dict
        From :func:`certificate_of` (e.g. read back from JSON).
    threads : int
        Threads for the interval Jacobians.

    Returns
    -------
    CheckResult
        ``ok`` only when every step's inclusion, every stored box and every claim holds.

    Notes
    -----
    The checker keeps its own Lohner set from s₀ on; a stored box is accepted only when it
    holds the checker's box at that time, so every later step rests on the checker's own
    computation. Malformed certificates are refuted with the reason, not raised.
    """
    try:
        if cert.get("format") != FORMAT:
            return CheckResult(False, f"format must be {FORMAT!r}")
        scenario = scenario_from_toml(cert["scenario_toml"])
        controller = cert["controller"]
        p, d, k, s0 = (_unhex(cert[name]) for name in ("p", "d", "k", "s0"))
        loop = ClosedLoop(controller, scenario.flnn, scenario.trajectory)
        program = loop_program(loop, p, d, k)
        if program_digest(program) != cert["program_sha256"]:
            return CheckResult(False, "the right-hand side built from the certificate does not "
                                      "match its digest")
        order, pieces = int(cert["order"]), int(cert["pieces"])
        jacobian_order = int(cert["jacobian_order"])
        steps = cert["steps"]
        count, n = int(steps["count"]), int(cert["state_size"])
        if n != program.n or s0.size != n:
            return CheckResult(False, "state size does not match the right-hand side")
        ts, hs = _unhex(steps["t"]), _unhex(steps["h"])
        kinds = steps["kind"]
        apriori = _unpack(steps["apriori"], (count, 2, n))
        ends = _unpack(steps["end"], (count, 2, n))
        t_final, half = float.fromhex(cert["t_final"]), float.fromhex(cert["half"])
        if len(ts) != count or len(hs) != count or len(kinds) != count:
            return CheckResult(False, "the step lists have different lengths")
    except (KeyError, TypeError, ValueError, ScenarioError) as exc:
        return CheckResult(False, f"malformed certificate: {exc}")
    evaluator = TaylorEvaluator(program, threads=threads)
    stepper = ProgramStepper(evaluator, order=order, pieces=pieces,
                             jacobian_order=jacobian_order)
    s = LohnerSet.from_box(0.0, Interval.point(s0))
    records: list[StepRecord] = []
    try:
        for i in range(count):
            if ts[i] != s.t:
                return CheckResult(False, f"step {i} starts at t = {ts[i]!r}, not where the "
                                          f"previous one ended ({s.t!r})", step=i)
            if not (hs[i] > 0 and math.isfinite(hs[i])):
                return CheckResult(False, f"step {i} has a non-positive length", step=i)
            box = Interval(apriori[i, 0], apriori[i, 1])
            try:
                if kinds[i] == "T":
                    center = stepper.center_coefficients(s)
                    new, rec, _ = lohner_step(stepper, s, float(hs[i]), center, apriori=box)
                elif kinds[i] == "E":
                    new, rec = euler_step(stepper, s, float(hs[i]), apriori=box)
                else:
                    return CheckResult(False, f"step {i} has an unknown kind", step=i)
            except StepFailure as exc:
                return CheckResult(False, f"step {i} (t = {ts[i]:.9g} s) refuted: {exc.reason}",
                                   step=i)
            if not _contains(ends[i, 0], ends[i, 1], new.box):
                return CheckResult(False, f"step {i} (t = {ts[i]:.9g} s): the stored box at "
                                          f"t + h does not hold the re-computed enclosure",
                                   step=i)
            records.append(rec)
            s = new
    finally:
        evaluator.close()
    if s.t != t_final:
        if cert.get("claims") is not None:
            return CheckResult(False, f"the steps end at t = {s.t!r}, not at t_final")
        return CheckResult(True, f"{count} steps re-verified up to t = {s.t:.9g} s; no claims")
    claims = cert.get("claims")
    if claims is None:
        return CheckResult(True, f"{count} steps re-verified up to t_final; no claims")
    if not libm_holds():
        return CheckResult(False, "the libm accuracy check fails on this machine")
    g = evaluator.coefficients(0, (s.t, s.t), s.box.lo, s.box.hi).g[0]
    per, norm = bounds_over(records, half, Interval(g[:, 0], g[:, 1]))
    try:
        claimed_e = [(float.fromhex(a), float.fromhex(b)) for a, b in claims["max_abs_e"]]
        claimed_x = tuple(float.fromhex(v) for v in claims["max_norm_x"])
    except (KeyError, TypeError, ValueError) as exc:
        return CheckResult(False, f"malformed claims: {exc}")
    for i, ((lo, hi), (c_lo, c_hi)) in enumerate(zip(per, claimed_e, strict=True)):
        if not (c_lo <= lo and hi <= c_hi):
            return CheckResult(False, f"claim max|e_{i + 1}| in [{c_lo:.9g}, {c_hi:.9g}] is not "
                                      f"implied by the steps ([{lo:.9g}, {hi:.9g}])",
                               max_abs_e=[list(v) for v in per], max_norm_x=norm)
    if not (claimed_x[0] <= norm[0] and norm[1] <= claimed_x[1]):
        return CheckResult(False, f"claim max||x|| in [{claimed_x[0]:.9g}, {claimed_x[1]:.9g}] "
                                  f"is not implied by the steps ([{norm[0]:.9g}, {norm[1]:.9g}])",
                           max_abs_e=[list(v) for v in per], max_norm_x=norm)
    return CheckResult(True, f"{count} steps and the claims re-verified",
                       max_abs_e=[list(v) for v in per], max_norm_x=norm)

