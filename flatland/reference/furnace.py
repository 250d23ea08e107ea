"""The analytic furnace: the length-k image of a closed, uniformly emitting Lambertian room.

Derivation (2D).  Take a closed enclosure whose every surface is Lambertian with albedo
ρ and emits radiance Le (W·m⁻¹·rad⁻¹) uniformly in angle on the inner side.  Split the
radiance leaving a surface point by path length: L_1 = Le is emission seen directly
(one edge, light → camera), and L_{k+1} is L_k scattered once more.

Suppose L_k is the same constant on every surface (true for k = 1).  At any surface point
every incident direction of the half-circle sees some surface of the closed room, so the
incident radiance is L_k from everywhere and the 2D irradiance is

    E = ∫_{-π/2}^{π/2} L_k cos θ dθ = 2 L_k          (W·m⁻¹).

A two-sided Lambertian surface reflects L = f · E with f = ρ/2 (rad⁻¹), so

    L_{k+1} = (ρ/2) · 2 L_k = ρ L_k,   hence   L_k = Le · ρ^(k−1),

again uniform, which closes the induction.  A pinhole camera inside the room sees a
uniform radiance field, and a uniform field L gives I_j = L in every pixel, so the
length-k part of every pixel is Le · ρ^(k−1); summed over k ≥ 1 it is Le / (1 − ρ).
"""

from __future__ import annotations

import math
import numbers


def furnace_value(albedo: float, emission: float, length: int) -> float:
    """The length-``length`` part of every pixel in the furnace: ``Le · ρ^(k−1)``.

    albedo    ρ ∈ [0, 1] of every surface.
    emission  Le ≥ 0, the emitted radiance (W·m⁻¹·rad⁻¹).
    length    k ≥ 1, the number of path edges (k = 1 is emission seen directly).
    Returns a radiance in W·m⁻¹·rad⁻¹.  See the module docstring for the derivation.
    """
    rho = float(albedo)
    le = float(emission)
    if not (math.isfinite(rho) and 0.0 <= rho <= 1.0):
        raise ValueError(f"albedo must be in [0, 1], got {albedo!r}")
    if not (math.isfinite(le) and le >= 0.0):
        raise ValueError(f"emission must be finite and >= 0, got {emission!r}")
    if isinstance(length, bool) or not isinstance(length, numbers.Integral) or length < 1:
        raise ValueError(f"length must be a whole number >= 1, got {length!r}")
    return le * rho ** (int(length) - 1)
