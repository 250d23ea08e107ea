"""Warps shared by materials, lights and the camera."""

import math

import numba


@numba.njit(cache=True)
def sample_cosine(nx, ny, side, u):
    """Cosine-distributed direction on the ``side`` (±1) of normal n.

    θ = asin(2u − 1) has density p_σ(θ) = cos θ / 2 on (−π/2, π/2), because the
    CDF of cos θ / 2 is (1 + sin θ)/2.  Returns (wx, wy, cos θ).
    """
    s = 2.0 * u - 1.0                     # sin θ
    c = math.sqrt(max(0.0, 1.0 - s * s))  # cos θ
    # tangent t = (−n_y, n_x); w = side·cos θ·n + sin θ·t
    return side * c * nx - s * ny, side * c * ny + s * nx, c
