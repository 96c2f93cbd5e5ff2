"""Certified design: the gain search of ``flnn-sym tune`` and its stored runs."""

__all__: list[str] = []
