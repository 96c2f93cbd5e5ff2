"""The certificates of Theorems 1 and 2: inertia bounds, η, ε_N's use, the constants of (18) and
their re-check."""

__all__: list[str] = []
