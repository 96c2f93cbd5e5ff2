"""Prove ε_N (Theorem 1) or the η excess (Theorem 2) on a scenario's set S; print JSON.

Example: ``python -m flnn_sym.proof --weights tests/data/paper_weights.json --seconds 900``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..scenario import load_scenario
from .bnb import eta_objective, prove_max, residual_objective
from .model import proof_set

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run the branch and bound and print the :class:`~flnn_sym.proof.ProvedBound` as JSON.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.

    Notes
    -----
    ``--weights FILE`` (a JSON object with key ``W``) proves ε_N; ``--delta d1 d2 d3``
    proves the η excess. ``--time`` is ``horizon``, ``phases`` or ``auto``.
    """
    p = argparse.ArgumentParser(prog="python -m flnn_sym.proof", description=__doc__)
    p.add_argument("--scenario", default=None, help="scenario TOML (default: the paper's)")
    p.add_argument("--weights", type=Path, help="JSON file with the ideal weights W")
    p.add_argument("--delta", type=float, nargs=3, help="δ₁ δ₂ δ₃ of η (Theorem 2)")
    p.add_argument("--time", default="horizon", choices=("horizon", "phases", "auto"))
    p.add_argument("--rtol", type=float, default=0.01)
    p.add_argument("--seconds", type=float, default=600.0, help="time limit per worker")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--batch", type=int, default=2048)
    args = p.parse_args(argv)
    if (args.weights is None) == (args.delta is None):
        p.error("give exactly one of --weights and --delta")
    scenario = load_scenario(args.scenario)
    ps = proof_set(scenario, time=args.time)
    objective = (residual_objective(json.loads(args.weights.read_text())["W"])
                 if args.weights is not None else eta_objective(args.delta))
    result = prove_max(ps, objective, rtol=args.rtol, time_limit=args.seconds,
                       max_boxes=10**12, batch=args.batch, workers=args.workers)
    print(json.dumps(result.as_dict(), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
