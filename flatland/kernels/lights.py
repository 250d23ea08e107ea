"""Light sampling: choose a light, a point on it, a direction; their pdfs; emission.

A light is chosen with probability ∝ its power (``light_prob``, see
``compile_scene``).  Then

* point light at p, intensity I (W·rad⁻¹): position is a delta (pdf 1 in the
  discrete sense); direction uniform, p_σ = 1/(2π).  In the measurement
  contribution a point light contributes ``I`` in place of Le·|cos θ_0|: the
  geometry term of its first edge carries no cosine at the light, so a receiver at
  distance r sees irradiance E = I |cos θ| / r.
* segment light of radiance Le: position uniform in arc length,
  p_A = P(light) / length (m⁻¹); direction: one of the emitting sides uniformly,
  then cosine-distributed on it, p_σ = cos θ / 2 / n_sides.  The flux leaving the
  light, 2 Le length n_sides, is what a light sub-path's first throughput
  Le |cos θ| / (p_A p_σ) estimates.
"""

import math

import numba

from .rng import uniform
from .sampling import sample_cosine
from .scenedata import POINT_LIGHT


@numba.njit(cache=True)
def choose_light(sd, u):
    """Index of the light whose cumulative probability first exceeds u (binary search)."""
    lo = 0
    hi = sd.light_cdf.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if sd.light_cdf[mid] > u:
            hi = mid
        else:
            lo = mid + 1
    return lo


@numba.njit(cache=True)
def light_pdf_area(sd, light):
    """p_A(x_0) of choosing this light and the point on it (m⁻¹; point light: probability)."""
    if sd.light_type[light] == POINT_LIGHT:
        return sd.light_prob[light]
    return sd.light_prob[light] / sd.seg_len[sd.light_seg[light]]


@numba.njit(cache=True)
def sample_light_point(sd, state):
    """Choose a light and a point on it.  Returns (light, x, y, seg, nx, ny, pdf_area)."""
    light = choose_light(sd, uniform(state))
    if sd.light_type[light] == POINT_LIGHT:
        return (light, sd.light_pos[light, 0], sd.light_pos[light, 1], -1, 0.0, 0.0,
                sd.light_prob[light])
    seg = sd.light_seg[light]
    u = uniform(state)
    x = sd.seg_a[seg, 0] + u * (sd.seg_b[seg, 0] - sd.seg_a[seg, 0])
    y = sd.seg_a[seg, 1] + u * (sd.seg_b[seg, 1] - sd.seg_a[seg, 1])
    return light, x, y, seg, sd.seg_n[seg, 0], sd.seg_n[seg, 1], light_pdf_area(sd, light)


@numba.njit(cache=True)
def _sides(sd, light):
    m = sd.seg_mat[sd.light_seg[light]]
    return sd.mat_emit_front[m], sd.mat_emit_back[m]


@numba.njit(cache=True)
def emitted(sd, light, nx, ny, wx, wy):
    """Emission from the light toward unit direction w (pointing away from it).

    Segment light: radiance Le on an emitting side, else 0 (W·m⁻¹·rad⁻¹).  Point
    light: its intensity I (W·rad⁻¹), which stands for Le·|cos θ_0| (see module doc).
    """
    if sd.light_type[light] == POINT_LIGHT:
        return sd.light_value[light]
    front, back = _sides(sd, light)
    c = nx * wx + ny * wy
    if c > 0.0:
        return sd.light_value[light] * front
    if c < 0.0:
        return sd.light_value[light] * back
    return 0.0


@numba.njit(cache=True)
def light_cos(sd, light, nx, ny, wx, wy):
    """|cos θ_0| at the light for the geometry term; 1 for a point light (see module doc)."""
    if sd.light_type[light] == POINT_LIGHT:
        return 1.0
    return abs(nx * wx + ny * wy)


@numba.njit(cache=True)
def light_pdf_angle(sd, light, nx, ny, wx, wy):
    """p_σ(w) in rad⁻¹ of the emitted direction, given the point on the light."""
    if sd.light_type[light] == POINT_LIGHT:
        return 0.5 / math.pi
    front, back = _sides(sd, light)
    c = nx * wx + ny * wy
    if (c > 0.0 and front > 0.0) or (c < 0.0 and back > 0.0):
        return 0.5 * abs(c) / (front + back)
    return 0.0


@numba.njit(cache=True)
def sample_light_direction(sd, light, nx, ny, state):
    """Emitted direction.  Returns (wx, wy, pdf_angle) with pdf_angle = light_pdf_angle."""
    if sd.light_type[light] == POINT_LIGHT:
        phi = 2.0 * math.pi * uniform(state)
        return math.cos(phi), math.sin(phi), 0.5 / math.pi
    front, back = _sides(sd, light)
    side = 1.0
    if front > 0.0 and back > 0.0:
        if uniform(state) < 0.5:
            side = -1.0
    elif back > 0.0:
        side = -1.0
    wx, wy, c = sample_cosine(nx, ny, side, uniform(state))
    return wx, wy, 0.5 * c / (front + back)
