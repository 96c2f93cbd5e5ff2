"""Closed-loop simulation: the loop as a value, its compiled integrator and CVODES, runs and
figures."""

__all__: list[str] = []
