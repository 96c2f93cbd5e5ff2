"""The symbolic derivation: machine checks, the document model, the Lyapunov analysis and
``flnn-sym derive``."""

__all__: list[str] = []
