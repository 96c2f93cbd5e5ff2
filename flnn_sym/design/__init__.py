"""The controller's design: the error system, the Lyapunov matrix P, the network φ and the four
control laws."""

__all__: list[str] = []
