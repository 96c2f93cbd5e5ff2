"""Proved bounds on the set S of the certificate (issue 11): ε_N of Theorem 1, η of Theorem 2.

Placeholder docstring; see the end of development.
"""
