"""Proved ε_N on disk: proofs of :func:`~flnn_sym.proof.bnb.prove_max` kept and reused.

A branch and bound of ε_N over S costs minutes, and verify needs one per certificate. Each
finished proof is written as a JSON entry keyed by everything it depends on: the set S
(:meth:`~flnn_sym.proof.model.ProofSet.as_dict`, the model constants, the trajectory and
disturbance expressions) and the source of the prover (:mod:`~flnn_sym.proof.model`,
:mod:`~flnn_sym.proof.intervals`, :mod:`~flnn_sym.proof.bnb`), so a changed set or prover
never reuses an old proof. Entries live in two places: shipped with the package
(``flnn_sym/proof/proved/``, for the default scenario, so that a fresh machine need not
spend minutes on them; read only) and the user's cache (``$FLNN_SYM_CACHE_DIR/proofs``, else
``~/.cache/flnn_sym/proofs``; ``FLNN_SYM_CACHE_DIR=off`` disables it).

A cached entry is data, not proof. It is read only when its seal holds
(:mod:`flnn_sym.proof.seal`: an HMAC under the user cache's own key, or for a shipped entry
its SHA-256 listed in :mod:`flnn_sym.proof.shipped`), so an edited bound is never taken.
What is read back is then re-checked: the key is recomputed
from the set, the entry's W and bound are finite and consistent (U >= the attained value),
and the attained value is evaluated again at the stored point by the point model. It is
then *transferred* to the certificate's W, soundly: every φ_i is a sigmoid in (0, 1), so
‖φ‖ < √N and

    ‖f − Wᵀφ‖ <= ‖f − W_cᵀφ‖ + ‖(W − W_c)ᵀφ‖ <= U(W_c) + √N ‖W − W_c‖_F      on S,

rounded up. An entry is used when that transfer costs at most :data:`TRANSFER_RTOL` of U;
otherwise a new proof is computed and stored. So a W that differs in its last bits on
another machine, or moves a little when Monte Carlo runs join the fit, still has a proof.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..caches import disk_cache_dir
from ..progress import Progress, against_time_limit, announce, format_seconds
from . import bnb, intervals, model
from .bnb import ProvedBound, _point_values, prove_max, residual_objective
from .libm import libm_check
from .model import ProofSet
from .seal import file_digest, seal_holds, sealed, shipped_holds

__all__ = ["EpsProof", "proved_eps_N", "set_key", "SHIPPED", "TRANSFER_RTOL", "FORMAT",
           "stored_entries", "store_entry", "write_shipped_digests", "LibmError",
           "new_proof_line", "store_text"]

FORMAT = "flnn_sym-proof/1"
"""The ``format`` field of an entry."""

SHIPPED = Path(__file__).with_name("proved")
"""Entries shipped with the package (the default scenario's certificates)."""

TRANSFER_RTOL = 0.005
"""Largest transfer term √N‖W − W_c‖_F, relative to U, for which a stored proof is reused."""

_RECHECK_RTOL = 1e-9
"""A stored attained value must reproduce to this relative error at its point."""


def set_key(ps: ProofSet) -> str:
    """The digest of everything a residual proof on ``ps`` depends on but W.

    Parameters
    ----------
    ps : ProofSet
        The set S and the model constants.

    Returns
    -------
    str
        SHA-256 (hex) of the set, the constants, the expressions and the prover's source.

    Notes
    -----
    The prover's source is part of the key, so an edited prover never reuses a proof.
    """
    digest = hashlib.sha256()
    data = {"set": ps.as_dict(), "varying": list(ps.varying), "p0": ps.p0, "kp": ps.kp,
            "kv": ps.kv, "V": np.asarray(ps.V, dtype=float).tolist(),
            "expressions": [str(e) for e in ps.q_d + ps.dq_d + ps.ddq_d + ps.tau_d]}
    digest.update(json.dumps(data, sort_keys=True).encode())
    for module in (bnb, intervals, model):
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()


class LibmError(RuntimeError):
    """The prover's assumption on libm's accuracy fails on this machine
    (:func:`flnn_sym.proof.libm.libm_check`): no ε_N can be proved here.

    Notes
    -----
    Its message is the check's one-line summary.
    """


@dataclass(frozen=True)
class EpsProof:
    """A proved ε_N for one W, and where it came from.

    Parameters
    ----------
    eps_N : float
        Proved: ‖f − Wᵀφ‖ <= eps_N on all of S.
    bound : ProvedBound
        The branch and bound the proof rests on (for the weights ``W_proved``).
    W_proved : (N, 2) ndarray
        The weights the branch and bound ran for.
    transfer : float
        √N‖W − W_proved‖_F rounded up (0 when W is W_proved).
    source : str
        ``computed``, ``cache`` or ``shipped``.
    key : str
        :func:`set_key`.

    Notes
    -----
    eps_N = bound.upper + transfer, rounded up.
    """

    eps_N: float
    bound: ProvedBound
    W_proved: np.ndarray
    transfer: float
    source: str
    key: str

    def as_dict(self) -> dict:
        """Return the proof as a JSON-ready dict.

        Returns
        -------
        dict
            ε_N, the branch and bound's upper and lower bounds, gap, cost, the transfer and
            the source.

        Notes
        -----
        ``lower`` is attained at ``argmax`` for ``W_proved``; the gap is the prover's.
        """
        b = self.bound
        return {"eps_N": self.eps_N, "upper": b.upper, "lower": b.lower, "gap": b.gap,
                "argmax": b.argmax, "boxes": b.boxes, "seconds": b.seconds,
                "converged": b.converged, "rtol": b.rtol, "workers": b.workers,
                "time": b.domain["time"], "method": b.method, "transfer": self.transfer,
                "key": self.key,
                "W_proved": np.asarray(self.W_proved, dtype=float).tolist()}


def _transfer(W: np.ndarray, W_c: np.ndarray) -> float:
    """√N‖W − W_c‖_F, rounded up."""
    if W.shape != W_c.shape:
        return math.inf
    diff = np.abs(W - W_c).ravel()
    if not np.any(diff):
        return 0.0
    norm = math.sqrt(math.fsum(float(v) * float(v) for v in diff)) * (1.0 + 1e-12)
    return math.nextafter(math.sqrt(W.shape[0]) * (1.0 + 1e-15) * norm, math.inf)


def _entry_bound(data: dict) -> ProvedBound:
    b = data["bound"]
    return ProvedBound(objective=b["objective"], upper=float(b["upper"]),
                       lower=float(b["lower"]), argmax=dict(b["argmax"]), gap=float(b["gap"]),
                       boxes=int(b["boxes"]), seconds=float(b["seconds"]),
                       converged=bool(b["converged"]), rtol=float(b["rtol"]),
                       domain=dict(b["domain"]), method=str(b["method"]),
                       workers=int(b["workers"]), label=str(b["label"]),
                       constants=dict(b["constants"]))


def _recheck(ps: ProofSet, key: str, data: dict) -> tuple[np.ndarray, ProvedBound] | None:
    """The entry's W and bound when the entry is well-formed and reproduces; else None."""
    try:
        if data.get("format") != FORMAT or data.get("key") != key:
            return None
        W = np.array(data["W"], dtype=float)
        bound = _entry_bound(data)
        if (bound.objective != "residual" or bound.label != "proved"
                or not np.all(np.isfinite(W)) or not math.isfinite(bound.upper)
                or bound.upper < bound.lower
                or bound.domain != json.loads(json.dumps(ps.as_dict()))
                or np.array(bound.constants["W"], dtype=float).tolist() != W.tolist()):
            return None
        point = np.array([bound.argmax[n] for n in ps.names], dtype=float)
        if np.any(point < ps.lower) or np.any(point > ps.upper):
            return None
        value, _ = _point_values(ps, residual_objective(W), point[None])
        if abs(float(value[0]) - bound.lower) > _RECHECK_RTOL * max(abs(bound.lower), 1.0):
            return None
    except (KeyError, TypeError, ValueError):
        return None
    return W, bound


def stored_entries(pattern: str):
    """The sealed entries of the stores whose file names match ``pattern``.

    Parameters
    ----------
    pattern : str
        A glob of entry file names (``eps-<key>-*.json``, ``eta-<key>.json``).

    Yields
    ------
    tuple of (str, dict)
        ``("shipped", entry)`` for entries shipped with the package whose digest the package
        lists, ``("cache", entry)`` for entries of the user's cache whose seal holds
        (:mod:`flnn_sym.proof.seal`); any other file is skipped.

    Notes
    -----
    A cached entry is never trusted for its numbers alone: an edited one fails its seal.
    """
    user = disk_cache_dir("proofs")
    for source, root in (("shipped", SHIPPED), ("cache", user)):
        try:
            if root is None or not root.is_dir():
                continue
            paths = sorted(root.glob(pattern))
        except OSError:
            continue
        for path in paths:
            try:
                data = path.read_bytes()
                entry = json.loads(data)
            except (OSError, ValueError):
                continue
            if not isinstance(entry, dict):
                continue
            ok = shipped_holds(path, data) if source == "shipped" else seal_holds(entry)
            if ok:
                yield source, entry


def _entries(key: str):
    yield from stored_entries(f"eps-{key[:24]}-*.json")


def store_entry(entry: dict, name: str) -> None:
    """Write an entry, sealed, to the user's cache (atomically; nothing without a cache).

    Parameters
    ----------
    entry : dict
        The entry.
    name : str
        Its file name in ``$FLNN_SYM_CACHE_DIR/proofs``.

    Returns
    -------
    None
        An unusable cache (not writable, a file in its place) is skipped silently: the
        proof is then computed again next time.

    Notes
    -----
    Written to a temporary file, then renamed.
    """
    root = disk_cache_dir("proofs")
    if root is None:
        return
    try:
        entry = sealed(entry)
        if entry is None:
            return
        root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=root, prefix=".tmp-", suffix=".json")
        with os.fdopen(fd, "w") as fh:
            json.dump(entry, fh, indent=1, sort_keys=True)
            fh.write("\n")
        os.replace(tmp, root / name)
    except OSError:
        pass


def _write(entry: dict, key: str, W: np.ndarray) -> None:
    w_digest = hashlib.sha256(np.ascontiguousarray(W, dtype=float).tobytes()).hexdigest()
    store_entry(entry, f"eps-{key[:24]}-{w_digest[:12]}.json")


def entry_document(ps: ProofSet, W: np.ndarray, bound: ProvedBound) -> dict:
    """The JSON entry of one proof (what :func:`proved_eps_N` stores and reads).

    Parameters
    ----------
    ps : ProofSet
        The set S.
    W : (N, 2) ndarray
        The weights the proof is for.
    bound : ProvedBound
        The proof.

    Returns
    -------
    dict
        Format, key, W and the bound.

    Notes
    -----
    Written with sorted keys, so the same proof gives the same bytes.
    """
    return {"format": FORMAT, "key": set_key(ps), "W": np.asarray(W, dtype=float).tolist(),
            "bound": bound.as_dict()}


def proved_eps_N(ps: ProofSet, W, *, rtol: float = 0.05, workers: int = 2,
                 time_limit: float = 600.0, max_boxes: int = 50_000_000,
                 hints=None, log=None) -> EpsProof:
    """A proved ε_N >= max over S of ‖f − Wᵀφ‖: a stored proof transferred, or a new one.

    Parameters
    ----------
    ps : ProofSet
        The set S.
    W : (N, 2) array_like
        The certificate's ideal weights.
    rtol : float
        Target gap of a new branch and bound.
    workers : int
        Its processes.
    time_limit : float
        Its time limit per worker (the bound stays sound when it is hit; the gap is then
        larger).
    max_boxes : int
        Its box budget per worker.
    hints : array_like or None
        Known points of large residual (starting points of its lower bound).
    log : callable or None
        Receives, when a proof is computed, one line up front (which proof, that it runs
        once and is then stored, its time limit and workers), its progress
        (:class:`flnn_sym.progress.Progress`) and its closing line; None reports to
        :func:`flnn_sym.progress.current_log`.

    Returns
    -------
    EpsProof
        The proved ε_N and its provenance.

    Raises
    ------
    LibmError
        When the libm check (:func:`flnn_sym.proof.libm.libm_check`) fails on this machine.

    Notes
    -----
    See the module docstring for the re-check and the transfer.
    """
    check = libm_check()
    if not check.holds:
        raise LibmError(check.summary())
    W = np.array(W, dtype=float)
    key = set_key(ps)
    best = None
    for source, data in _entries(key):
        checked = _recheck(ps, key, data)
        if checked is None:
            continue
        W_c, bound = checked
        transfer = _transfer(W, W_c)
        if transfer > TRANSFER_RTOL * bound.upper:
            continue
        eps = math.nextafter(bound.upper + transfer, math.inf) if transfer else bound.upper
        if best is None or eps < best.eps_N:
            best = EpsProof(eps_N=eps, bound=bound, W_proved=W_c, transfer=transfer,
                            source=source, key=key)
    if best is not None:
        return best
    announce(new_proof_line(ps, W, rtol=rtol, workers=workers, time_limit=time_limit), log)
    with Progress("ε_N branch and bound", log=log, measure="of S resolved",
                  limit=time_limit) as progress:
        with against_time_limit(progress, time_limit):
            bound = prove_max(ps, residual_objective(W), rtol=rtol, workers=workers,
                              time_limit=time_limit, max_boxes=max_boxes, hints=hints)
        progress.close(f"ε_N <= {bound.upper:.4g}, gap {bound.gap:.1%}, {bound.boxes} boxes"
                       + ("" if bound.converged else ", stopped by its budget"))
    _write(entry_document(ps, W, bound), key, W)
    return EpsProof(eps_N=bound.upper, bound=bound, W_proved=W, transfer=0.0,
                    source="computed", key=key)


def store_text(kind: str) -> str:
    """Where a new proof goes, for the line that announces it.

    Parameters
    ----------
    kind : str
        What is stored (``this proof``), the subject of the sentence.

    Returns
    -------
    str
        ``<kind> runs once and is then stored, sealed, in <dir>``, or that it is not
        stored when ``FLNN_SYM_CACHE_DIR=off``.

    Notes
    -----
    The directory is :func:`flnn_sym.caches.disk_cache_dir` ``("proofs")``, read now.
    """
    root = disk_cache_dir("proofs")
    if root is None:
        return f"{kind} is not stored (FLNN_SYM_CACHE_DIR=off): it runs again next time"
    return f"{kind} runs once and is then stored, sealed, in {root}"


def new_proof_line(ps: ProofSet, W, *, rtol: float, workers: int, time_limit: float) -> str:
    """The line that announces a new branch and bound of ε_N, before it starts.

    Parameters
    ----------
    ps : ProofSet
        The set S.
    W : (N, 2) array_like
        The weights.
    rtol, workers, time_limit : float, int, float
        The branch and bound's target gap, processes and time limit per worker.

    Returns
    -------
    str
        Which proof (ε_N of Theorem 1 for this W, on which S), that it runs once for a new
        scenario and is then stored, its time limit and workers, and that the default
        scenario's proofs are shipped.

    Notes
    -----
    Printed by :func:`proved_eps_N` when no stored proof covers W.
    """
    W = np.asarray(W, dtype=float)
    arms = "every arm of the uncertainty box" if ps.varying else "the true arm"
    when = (f"t in [0, {ps.time.upper[0]:g}] s" if ps.time.kind == "horizon"
            else "every phase of q_d and tau_d")
    limit = (f"at most {format_seconds(time_limit)} per worker" if math.isfinite(time_limit)
             else "no time limit")
    workers = max(1, workers)
    return (f"ε_N: no stored proof covers this scenario and W; proving ε_N of Theorem 1 by "
            f"branch and bound (minutes: {limit}, {workers} worker"
            f"{'s' if workers > 1 else ''}) over S: {when}, {arms}, ‖W‖_F = "
            f"{np.linalg.norm(W):.4g}, target gap {rtol:.0%}. {store_text('This proof')} "
            f"(the default scenario's proofs ship with flnn_sym)")


def write_shipped_digests() -> Path:
    """List the SHA-256 of every shipped entry in :mod:`flnn_sym.proof.shipped`.

    Returns
    -------
    Path
        The module written.

    Notes
    -----
    Run by the ship commands after they replace the entries; an entry not listed there is
    never read.
    """
    digests = {path.name: file_digest(path.read_bytes())
               for path in sorted(SHIPPED.glob("*.json"))}
    lines = ['"""SHA-256 of each proof entry shipped in ``flnn_sym/proof/proved/``.',
             "",
             "Written by ``python tools/ship.py`` together with the entries; a shipped entry is",
             "read only when its bytes have the digest listed here (:mod:`flnn_sym.proof.seal`).",
             '"""',
             "",
             '__all__ = ["DIGESTS"]',
             "",
             "DIGESTS = {"]
    lines += [f'    "{name}":\n        "{digest}",' for name, digest in digests.items()]
    lines += ["}", '"""Entry file name to the SHA-256 (hex) of its bytes."""', ""]
    target = Path(__file__).with_name("shipped.py")
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".shipped-", suffix=".py")
    with os.fdopen(fd, "w") as fh:
        fh.write("\n".join(lines))
    os.replace(tmp, target)
    return target
