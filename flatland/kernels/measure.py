"""The changes of measure of the 2D path integral, each written once.

The measure on a surface is arc length dℓ (the 2D "area"); directions are plane
angles dθ.  Seen from x, the arc dℓ at y subtends the angle

    dθ = |cos θ_y| dℓ / ‖x − y‖,

one power of distance (in 3D, dA |cos| / r²).  Hence the two rules that every
sampler, connection and MIS weight of flatland uses, here and nowhere else:

* an angle pdf at x becomes an area pdf at y:  p_A(y) = p_σ(ω) |cos θ_y| / ‖x − y‖
  (:func:`angle_to_area`; m⁻¹ from rad⁻¹);
* the geometry term of the edge x ↔ y, G = |cos θ_x| |cos θ_y| / ‖x − y‖ (m⁻¹;
  :func:`geometry_term`, visibility tested by the caller).

The |cos θ_y| of a sub-path vertex that a walk arrives at (0 at a point light or a
pinhole, which no ray can hit) is ``subpath.arrival_cos``.

These are small inlined kernels.  The exact references (reference/) do not call
them on purpose: a wrong formula here must not cancel in the tests.
"""

import numba


@numba.njit(cache=True)
def angle_to_area(pdf_angle, cos_y, dist):
    """p_A(y) = p_σ |cos θ_y| / ‖x − y‖: a plane-angle pdf at x (rad⁻¹) as an arc-length
    density at y (m⁻¹).  ``cos_y`` is taken as given (pass |cos|)."""
    return pdf_angle * cos_y / dist


@numba.njit(cache=True)
def geometry_term(cos_x, cos_y, dist):
    """G(x ↔ y) = |cos θ_x| |cos θ_y| / ‖x − y‖ (m⁻¹), visibility excluded."""
    return cos_x * cos_y / dist
