"""Re-prove and ship the default scenario's stored results with the package.

The package carries, for the default scenario, results that take minutes to compute: the
suprema over (q₂, arm) of η's proof (``flnn_sym/proof/proved/sups-*.json``), the ε_N proofs
of Theorem 1 (``eps-*.json``) and the certified-design run of ``flnn-sym tune``
(``flnn_sym/tune/tuned/``). Each is keyed by the sources it depends on, so an edit of those
sources makes the shipped entry stale, and a freshness test says which command to run::

    python tools/ship.py eta     # η's suprema, about 2 min on 2 cores
    python tools/ship.py eps     # ε_N, about 40 min (time limit per worker: --seconds)
    python tools/ship.py tune    # the tune run, about 3 min
    python tools/ship.py all     # in that order

Shipped entries are listed by SHA-256 in ``flnn_sym/proof/shipped.py`` (written here too) and
read only when their bytes match.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flnn_sym.certify import eta_bound  # noqa: E402
from flnn_sym.proof.store import SHIPPED, write_shipped_digests  # noqa: E402
from flnn_sym.scenario import load_scenario  # noqa: E402
from flnn_sym.tune import store as tune_store  # noqa: E402
from flnn_sym.verify import verify  # noqa: E402


def ship_eta() -> list[Path]:
    """Prove the suprema of η's proof for every arm of the box and for the true arm."""
    scenario = load_scenario()
    SHIPPED.mkdir(exist_ok=True)
    for old in SHIPPED.glob("sups-*.json"):
        old.unlink()
    written = []
    nominal = np.asarray(scenario.robot_nominal.vector(), dtype=float)
    true_arm = np.asarray(scenario.robot_true.vector(), dtype=float)
    for lo, hi in ((scenario.uncertainty.lower(), scenario.uncertainty.upper()),
                   (true_arm, true_arm)):
        key = eta_bound.sups_key(nominal, lo, hi, rtol=eta_bound.ETA_RTOL, max_boxes=20_000)
        sups = eta_bound.arm_sups(nominal, np.asarray(lo), np.asarray(hi),
                                  rtol=eta_bound.ETA_RTOL, max_boxes=20_000)
        path = SHIPPED / f"sups-{key[:32]}.json"
        path.write_text(json.dumps(eta_bound.sups_entry(key, sups), indent=1, sort_keys=True)
                        + "\n")
        written.append(path)
    write_shipped_digests()
    return written


def ship_eps(seconds: float) -> list[Path]:
    """Run Theorem 1's verification on an empty cache and ship the ε_N proofs it wrote."""
    saved = {k: os.environ.get(k) for k in ("FLNN_SYM_CACHE_DIR", "FLNN_SYM_EPS_SECONDS")}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["FLNN_SYM_CACHE_DIR"] = tmp
        os.environ["FLNN_SYM_EPS_SECONDS"] = repr(float(seconds))
        try:
            verify(scenario=load_scenario(), controllers=("thm1",), log=print)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        SHIPPED.mkdir(exist_ok=True)
        for old in SHIPPED.glob("eps-*.json"):
            old.unlink()
        written = []
        for path in sorted((Path(tmp) / "proofs").glob("eps-*.json")):
            entry = json.loads(path.read_text())
            entry.pop("seal", None)           # a shipped entry is listed, not sealed
            target = SHIPPED / path.name
            target.write_text(json.dumps(entry, indent=1, sort_keys=True) + "\n")
            written.append(target)
    write_shipped_digests()
    return written


def ship_tune() -> list[Path]:
    """Run (or keep, when fresh) the default scenario's shipped tune runs."""
    scenario = load_scenario()
    written = []
    for options in tune_store.DEFAULT_OPTIONS.values():
        stored = tune_store.cached_tune(scenario, dict(options), directory=tune_store.SHIPPED)
        path = tune_store.SHIPPED / tune_store.entry_name(scenario, options)
        print(f"tune: {path}: guaranteed bound {stored.recheck['x_bound']:.6g} rad, re-checked")
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    """The command line: ``python tools/ship.py {eta,eps,tune,all}``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("eta", "eps", "tune", "all"))
    parser.add_argument("--seconds", type=float, default=1500.0,
                        help="ε_N: time limit per worker of each branch and bound")
    args = parser.parse_args(argv)
    steps = ("eta", "eps", "tune") if args.what == "all" else (args.what,)
    for step in steps:
        paths = {"eta": ship_eta, "tune": ship_tune,
                 "eps": lambda: ship_eps(args.seconds)}[step]()
        for path in paths:
            print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
