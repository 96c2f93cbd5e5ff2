"""Validated integration of the closed loop: proved enclosures of the run itself."""

__all__: list[str] = []
