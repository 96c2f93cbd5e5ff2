"""The options of the ``enclose`` command, apart from the integrator so that building the
command line's parser stays light."""

from __future__ import annotations

import argparse

__all__ = ["add_arguments"]


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``enclose`` to a parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        A (sub-)parser.

    Returns
    -------
    argparse.ArgumentParser
        The same parser.

    Notes
    -----
    Numbers are parsed as strings and checked by :func:`run`, so a bad value gets the one-line
    message of :class:`~flnn_sym.enclosure.run.EnclosureInputError`.
    """
    parser.add_argument("--scenario", default=None, help="scenario TOML (default: paper)")
    parser.add_argument("--controller", default="thm2",
                        help="thm2 (Theorem 2, default) or another controller: ct, nn, thm1")
    parser.add_argument("--t-final", default=None, help="horizon T [s] (default: the scenario's)")
    parser.add_argument("--order", default="12", help="Taylor order (2-30)")
    parser.add_argument("--tolerance", default="1e-12",
                        help="target width of each step's Taylor remainder")
    parser.add_argument("--width-limit", default="1.0",
                        help="a box wider than this stops the run (not proved)")
    parser.add_argument("--threads", default="2", help="threads for the interval Jacobians")
    parser.add_argument("--out", default="enclosure", help="output directory")
    parser.add_argument("--no-figure", action="store_true", help="do not draw enclosure.png")
    parser.add_argument("--check", default=None, metavar="CERTIFICATE",
                        help="re-verify a certificate.json instead of enclosing")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser
