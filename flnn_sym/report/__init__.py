"""``flnn-sym report``: every stage on one scenario, written up as one report."""

__all__: list[str] = []
