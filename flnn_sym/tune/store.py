"""Results of ``flnn-sym tune`` kept on disk, for the report's "certified design" section.

A tuning run costs minutes (hundreds of closed-loop batches, the generated C at several
rates, the independent verification of the tuned scenario), so the report does not search
again each time it is built. Each finished run is stored as a JSON entry keyed by
everything its result depends on (:func:`tune_key`): the scenario (its TOML), the options of
:func:`flnn_sym.tune.search.tune`, and the source of the modules that decide what the search
evaluates and measures (:data:`TUNE_SOURCES`). A changed scenario, option or module never
reuses an old run. Entries live in two places: shipped with the package
(``flnn_sym/tune/tuned/``, for the default scenario; read only; written by
``python tools/ship.py tune``) and the user's cache (``$FLNN_SYM_CACHE_DIR/tune``, else
``~/.cache/flnn_sym/tune``; ``FLNN_SYM_CACHE_DIR=off`` disables it).

A stored run is data, not proof. What the report states as proved is proved again when an
entry is read (:func:`recheck`): the tuned scenario is parsed and validated from its TOML,
η is proved again for it (:func:`flnn_sym.certify.eta_bound.prove_eta`), its Theorem 2 certificate
is rebuilt, and the guaranteed bound must reproduce the stored one to
:data:`RECHECK_RTOL`; an entry that fails is not used. The measured columns (peak torques,
observed errors, the sampled loop of the C library) are the stored run's measurements and
are labelled so.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..caches import disk_cache_dir, disk_cache_failed
from ..scenario import Scenario, scenario_from_toml

__all__ = ["FORMAT", "SHIPPED", "TUNE_SOURCES", "RECHECK_RTOL", "DEFAULT_OPTIONS",
           "StoredTune", "tune_key", "recheck", "stored_tune", "cached_tune", "entry_name"]

FORMAT = "flnn_sym-tune/1"
"""The ``format`` field of an entry."""

SHIPPED = Path(__file__).with_name("tuned")
"""Entries shipped with the package (the default scenario's runs)."""

TUNE_SOURCES = ("tune/parameters.py", "tune/designs.py", "tune/evaluation.py",
                "tune/sweep.py", "tune/search.py", "tune/result.py",
                "scenario/lyapunov_rule.py", "simulation/simulate.py",
                "simulation/closed_loop.py", "design/controller.py", "certify/eta_bound.py",
                "certify/samples.py", "certify/fits.py", "certify/worst_case.py",
                "certify/certificates.py", "certify/tightening.py", "certify/closure.py",
                "design/lyapunov_design.py", "simulation/csim/bdf.c",
                "simulation/csim/bdf.h", "simulation/csim/loop.c", "simulation/csim/build.py",
                "simulation/csim/library.py")
"""Files of the package whose source is part of the key: the search (every module of
:mod:`flnn_sym.tune` but this one, and the scenario's Lyapunov rule, which decides the gain
pairs and designs it may evaluate), the runs it measures (the compiled loop's C and its
builder included), the loop, the proved η and the certificate."""

RECHECK_RTOL = 1e-9
"""A stored guaranteed bound must reproduce to this relative error when it is re-proved."""

DEFAULT_OPTIONS = {"thm2": {"theorem": "thm2", "search_gains": True}}
"""The runs the report shows for a scenario, by theorem: :func:`flnn_sym.tune.search.tune`'s
defaults (its budget, Monte Carlo runs, seed, levels and rates) with the gains k_p, k_v
searched too (``flnn-sym tune --search-gains``)."""


def tune_key(scenario: Scenario, options: dict) -> str:
    """The digest of everything a tuning run depends on.

    Parameters
    ----------
    scenario : Scenario
        The scenario tuned.
    options : dict
        Keyword arguments of :func:`flnn_sym.tune.search.tune` (JSON data).

    Returns
    -------
    str
        SHA-256 (hex) of the scenario's TOML, the options and the sources of
        :data:`TUNE_SOURCES`.

    Notes
    -----
    The options are serialised with sorted keys, so their order does not matter.
    """
    from ..scenario import scenario_to_toml

    digest = hashlib.sha256()
    digest.update(scenario_to_toml(scenario).encode())
    digest.update(json.dumps(options, sort_keys=True).encode())
    package = Path(__file__).parents[1]
    for name in TUNE_SOURCES:
        digest.update(name.encode())
        digest.update((package / name).read_bytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class StoredTune:
    """A tuning run, read back and re-checked.

    Parameters
    ----------
    key : str
        :func:`tune_key`.
    source : str
        ``shipped``, ``cache`` or ``computed``.
    data : dict
        ``tune.json`` of the run (:meth:`flnn_sym.tune.result.TuneResult.as_dict`).
    tuned : Scenario
        The tuned scenario, parsed from the stored TOML.
    tuned_toml : str
        That TOML.
    recheck : dict
        What :func:`recheck` proved again (``x_bound``, ``lam``, ``delta``, ``eta``).

    Notes
    -----
    Made by :func:`stored_tune` or :func:`cached_tune`, never from an entry that failed its
    re-check.
    """

    key: str
    source: str
    data: dict
    tuned: Scenario
    tuned_toml: str
    recheck: dict


def recheck(data: dict, tuned: Scenario) -> dict:
    """Prove again what a stored run claims for its tuned design.

    Parameters
    ----------
    data : dict
        The run's ``tune.json``.
    tuned : Scenario
        Its tuned scenario.

    Returns
    -------
    dict
        ``x_bound, lam, delta, eta`` of the rebuilt Theorem 2 certificate.

    Raises
    ------
    ValueError
        When the stored bound does not reproduce to :data:`RECHECK_RTOL` (the message gives
        both values) or the entry is not a Theorem 2 run.

    Notes
    -----
    η is proved for every arm of the uncertainty box, as :func:`flnn_sym.tune.search.tune` proves
    it, and cached per
    process by what it depends on, so a report that has verified the same gains pays
    nothing for it.
    """
    from ..certify.certificates import theorem2_certificate
    from ..certify.eta_bound import prove_eta
    from ..design.controller import controller_design

    if data.get("theorem") != "thm2":
        raise ValueError(f"theorem: only thm2 runs are re-checked (got {data.get('theorem')!r})")
    stored = data["summary"]["certificate"]["x_bound"]
    eta = prove_eta(tuned, arms="box")
    cert = theorem2_certificate(design=controller_design(tuned), Q=tuned.matrix("theorem1.Q"),
                                fit=eta, label="tuned")
    if not (isinstance(stored, (int, float)) and math.isfinite(cert.x_bound)
            and abs(cert.x_bound - stored) <= RECHECK_RTOL * abs(stored)):
        raise ValueError(f"summary.certificate.x_bound: stored {stored!r}, re-proved "
                         f"{cert.x_bound!r}")
    return {"x_bound": float(cert.x_bound), "lam": float(cert.lam), "delta": float(cert.delta),
            "eta": [float(v) for v in eta.eta]}


def _read(path: Path, key: str, source: str) -> StoredTune | None:
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
        if entry.get("format") != FORMAT or entry.get("key") != key:
            return None
        tuned = scenario_from_toml(entry["tuned_toml"])
        checked = recheck(entry["tune"], tuned)
    except (OSError, ValueError, KeyError, TypeError, RecursionError):   # a corrupted file
        return None
    return StoredTune(key=key, source=source, data=entry["tune"], tuned=tuned,
                      tuned_toml=entry["tuned_toml"], recheck=checked)


def entry_name(scenario: Scenario, options: dict) -> str:
    """The file name of a stored run.

    Parameters
    ----------
    scenario : Scenario
        The scenario tuned.
    options : dict
        The options of the run (``theorem`` among them).

    Returns
    -------
    str
        ``<scenario>-<theorem>.json``.

    Notes
    -----
    The key inside the entry, not its name, decides whether it is read back.
    """
    return f"{scenario.name}-{options.get('theorem', 'thm2')}.json"


def stored_tune(scenario: Scenario, options: dict) -> StoredTune | None:
    """The stored run of ``options`` on ``scenario``, shipped or cached, re-checked.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    options : dict
        Keyword arguments of :func:`flnn_sym.tune.search.tune`.

    Returns
    -------
    StoredTune or None
        None when no entry has the key or every entry fails its re-check.

    Notes
    -----
    The shipped entry is tried first, then the user's cache. An unreadable, cut-off or
    foreign file counts as no entry.
    """
    key = tune_key(scenario, options)
    name = entry_name(scenario, options)
    places = [(SHIPPED / name, "shipped")]
    user = disk_cache_dir("tune")
    if user is not None:
        places.append((user / name, "cache"))
    for path, source in places:
        if path.is_file():
            found = _read(path, key, source)
            if found is not None:
                return found
    return None


def _entry(scenario: Scenario, options: dict, log) -> dict:
    from ..scenario import scenario_to_toml
    from .search import tune

    result = tune(scenario=scenario, log=log, **options)
    return {"format": FORMAT, "key": tune_key(scenario, options), "options": options,
            "tune": result.as_dict(), "tuned_toml": scenario_to_toml(result.tuned)}


def cached_tune(scenario: Scenario, options: dict, *, log=print,
                directory: Path | None = None) -> StoredTune:
    """The run of ``options`` on ``scenario``: stored if there is one, else run and stored.

    Parameters
    ----------
    scenario : Scenario
        The scenario (it must set ``[actuators] tau_max``).
    options : dict
        Keyword arguments of :func:`flnn_sym.tune.search.tune` (JSON data).
    log : callable
        Receives progress lines (a search runs for minutes).
    directory : Path or None
        Where a new entry is written; default the user's cache (nothing written when it is
        off). With a directory, only a shipped entry is reused (the cache is not).

    Returns
    -------
    StoredTune
        Re-checked.

    Raises
    ------
    flnn_sym.tune.search.TuneError
        When the limits are infeasible.

    Notes
    -----
    A new entry is written atomically (temporary file, then rename).
    """
    from ..files import json_text, write_text

    found = stored_tune(scenario, options)
    if found is not None and (directory is None or found.source == "shipped"):
        return found
    log(f"tune_store: no stored run of {options} on {scenario.name}: running flnn-sym tune "
        f"(minutes)")
    entry = _entry(scenario, options, log)
    target = directory if directory is not None else disk_cache_dir("tune")
    if target is not None:
        try:
            write_text(Path(target) / entry_name(scenario, options), json_text(entry))
        except OSError as exc:
            if directory is not None:        # an explicit directory is output, not a cache
                raise
            disk_cache_failed(Path(target), exc)
    tuned = scenario_from_toml(entry["tuned_toml"])
    return StoredTune(key=entry["key"], source="computed", data=entry["tune"], tuned=tuned,
                      tuned_toml=entry["tuned_toml"], recheck=recheck(entry["tune"], tuned))
