"""The functional-link neural network of eq. (6): f̂ = Ŵᵀ φ(p).

The input processing of Section 4 is p = [1, eᵀ, ėᵀ, ζᵀ, |q₁|, |q₂|]ᵀ ∈ R⁹ with
ζ = q̈_d − k_v ė − k_p e. The hidden layer is either the paper's sigmoid,
φ = σ(V p) with σ(z) = 1/(1 + e^{−z}) elementwise (V = I for N = 9), or a Gaussian radial
basis, φᵢ = exp(−‖p − cᵢ‖²/(2wᵢ²)). Only the output weights Ŵ ∈ R^{N×2} are learned.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..scenario import FLNNConfig

__all__ = ["INPUT_SIZE", "input_size", "flnn_input", "activation", "norm", "flnn_function"]

INPUT_SIZE = 9
"""Length of the paper's input vector p (two joints)."""


def input_size(joints: int) -> int:
    """Length of the input vector p of an arm of ``joints`` joints.

    Parameters
    ----------
    joints : int
        n.

    Returns
    -------
    int
        1 + 4n: p = [1, eᵀ, ėᵀ, ζᵀ, |q|ᵀ]ᵀ (9 for the paper's two joints).

    Notes
    -----
    Section 4's input processing, one entry per joint for each of e, ė, ζ and |q|.
    """
    return 1 + 4 * int(joints)


def norm(v: ca.SX) -> ca.SX:
    """Euclidean norm whose derivative at 0 is 0 instead of NaN.

    Parameters
    ----------
    v : casadi.SX
        A vector (or a matrix: Frobenius norm).

    Returns
    -------
    casadi.SX
        ‖v‖, exactly; ``if_else(‖v‖² > 0, √‖v‖², 0)``.

    Notes
    -----
    The value is the norm itself; only the derivative at the origin changes, where √ has
    none. CVODES's Newton iteration uses the Jacobian, and Ŵ(0) = 0 puts ‖Ŵᵀφ‖ exactly at
    that point at t = 0.
    """
    squared = ca.sumsqr(v)
    return ca.if_else(squared > 0, ca.sqrt(squared), 0)


def flnn_input(e: ca.SX, de: ca.SX, zeta: ca.SX, q: ca.SX) -> ca.SX:
    """The input vector p of Section 4.

    Parameters
    ----------
    e, de : (n, 1) casadi.SX
        Tracking error and its derivative.
    zeta : (n, 1) casadi.SX
        ζ = q̈_d − k_v ė − k_p e.
    q : (n, 1) casadi.SX
        Joint coordinates.

    Returns
    -------
    (1 + 4n, 1) casadi.SX
        p = [1, e, ė, ζ, |q₁|, …, |q_n|] (for two joints, Section 4's p ∈ R⁹).

    Notes
    -----
    The OCR prints ‖q₁‖; for a scalar that is |q₁|.
    """
    return ca.vertcat(1, e, de, zeta, ca.fabs(q))


def activation(p: ca.SX, config: FLNNConfig) -> ca.SX:
    """The hidden layer φ(p) ∈ R^N of eq. (6).

    Parameters
    ----------
    p : (1 + 4n, 1) casadi.SX
        Input vector.
    config : FLNNConfig
        Activation and its constants.

    Returns
    -------
    (N, 1) casadi.SX
        φ(p).

    Notes
    -----
    ``sigmoid``: φ = 1/(1 + exp(−V p)), V the scenario's input weights or the identity
    (the paper's φ(z) elementwise on p). ``rbf``: φᵢ = exp(−‖p − cᵢ‖²/(2wᵢ²)).
    """
    if config.activation == "sigmoid":
        V = np.array(config.input_weights) if config.input_weights else np.eye(p.numel())
        z = ca.mtimes(ca.DM(V), p)
        return 1 / (1 + ca.exp(-z))
    if config.activation == "rbf":
        centers = np.array(config.centers)
        widths = np.array(config.widths)
        rows = [ca.exp(-ca.sumsqr(p - ca.DM(centers[i])) / (2 * widths[i] ** 2))
                for i in range(config.neurons)]
        return ca.vertcat(*rows)
    raise ValueError(f"unknown activation {config.activation!r}")


def flnn_function(config: FLNNConfig, joints: int = 2) -> ca.Function:
    """The network as a named CasADi function.

    Parameters
    ----------
    config : FLNNConfig
        The network.
    joints : int
        n, the arm's joint count (p ∈ R^{1+4n}).

    Returns
    -------
    casadi.Function
        ``flnn_phi(p) -> phi`` with p ∈ R^{1+4n} (R⁹ for two joints), φ ∈ R^N.

    Notes
    -----
    The controllers inline the same expression (:func:`activation`).
    """
    p = ca.SX.sym("p", input_size(joints))
    return ca.Function("flnn_phi", [p], [activation(p, config)], ["p"], ["phi"])
