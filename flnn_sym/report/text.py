"""How the report prints numbers and copies figures."""

from __future__ import annotations

import math
from pathlib import Path

from ..files import write_bytes

__all__ = []


_CONSTANT_ROWS = (
    ("lam_min_Q", "λ_min(Q)"), ("lam_max_P", "λ_max(P)"), ("lam_min_P", "λ_min(P)"),
    ("PB_norm", "‖PB‖_F"), ("c0", "c₀ (11)"), ("m", "m (11)"), ("kappa", "κ (12)"),
    ("kappa1", "κ₁ (26)"), ("kappa2", "κ₂ (27)"), ("nu", "ν (10)"),
    ("lam_max_F_inv", "λ_max(F⁻¹)"), ("lam_max_Gamma_inv", "λ_max(Γ⁻¹)"),
    ("W_norm", "‖W‖_F (ideal weights)"), ("eps_N", "ε_N on S"),
    ("Delta_norm", "‖Δ‖"), ("gamma", "γ (Young)"), ("lam", "λ (18)"), ("delta", "δ (18)"),
    ("x_bound", "limsup ‖x‖ ≤"), ("W_tilde_bound", "limsup ‖W̃‖ ≤"),
)


def _num(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, (int, float)):
        return f"{value:.6g}"
    return str(value)


def _sig(value, digits: int = 4) -> str:
    """``value`` to ``digits`` significant digits, the precision the summary and the printed
    lines use (a whole number from 10⁴ up, so no exponent where none is needed)."""
    if isinstance(value, bool) or value is None:
        return "—"
    value = float(value)
    if not math.isfinite(value):
        return "∞" if value > 0 else str(value)
    if value == 0:
        return "0"
    exponent = math.floor(math.log10(abs(value)))
    if exponent >= digits:
        return f"{value:.0f}"
    if exponent < -4:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"


def _copy_figure(src: Path, build: Path, name: str) -> str:
    target = build / "figures" / name
    write_bytes(target, src.read_bytes())
    return f"figures/{name}"
