"""Light and camera sub-paths, with everything MIS needs recorded at each vertex.

A sub-path is stored in two small arrays: ``vf[i, F_*]`` (floats) and
``vi[i, I_*]`` (ints), one row per vertex.  Light sub-path vertices are
y_0 y_1 …, camera sub-path vertices z_0 z_1 …; in the path x̄ = x_0 … x_k of
technique s they are x_i = y_i (i < s) and x_{k−i} = z_i (i < t).

Recorded per vertex i:

* position, the unit front normal (the view direction d at a camera vertex), the
  unit direction toward vertex i−1 (``F_WX``, ``F_WY``);
* ``F_BETA``: the sub-path throughput up to and including vertex i:
  light: β_i = Le(y_0→y_1) G(y_0↔y_1) ∏ f_s G / p(y_0 … y_i)  (flux, W),
  camera: β_i = W_e G ∏ f_s G / p(z_0 … z_i)  (dimensionless; β_1 = 1);
  at vertex 0, β_0 = 1 / p_A(vertex 0) and the emission/importance is applied
  when the vertex is used.
* ``F_PDF_AREA_FWD``: the area density (m⁻¹) with which the walk sampled vertex i from
  vertex i−1: p_A(x_i) = p_σ(ω) |cos θ_i| / ‖x_i − x_{i−1}‖ (measure.angle_to_area).  At
  vertex 0 it is the light's or camera's position pdf.  After a delta vertex, p_σ
  is the discrete probability P of the specular event times ``delta_measure``
  (η |cos θ| of the sampled direction; see bsdf.delta_measure): the delta itself,
  written in the refraction-invariant measure, cancels in MIS ratios.
* ``F_PDF_AREA_REV``: the area density of sampling vertex i from vertex i+1 by a walk
  going the other way (0 where that is impossible: a point light, a pinhole).
* ``I_DELTA``: 1 if scattering at the vertex is a Dirac delta (mirror,
  dielectric) — an explicit flag, not inferred from a zero pdf.

The ray that ends a walk by leaving the scene (it hits nothing) is recorded too, in
the row after the last vertex, when there is one: ``vi[n, I_KIND] = ESCAPED``, with
``F_WX``, ``F_WY`` pointing back along it (toward vertex n−1) and ``F_BETA`` the
throughput it carries; a walk that ends otherwise marks that row ``NO_VERTEX``.  Only
the plane view (kernels/plane.py) reads it: an escaping ray still lights the plane on
its way out (a point light in empty space lights it through escaping rays alone).

For t = 0 (a light sub-path that enters a thin lens) the light walk also records,
for each ray n, whether it met the lens before any surface: ``lf[n]`` holds the
contribution β_n W_e, the lens point and its area pdf, ``li[n]`` the pixel.
"""

import math

import numba
import numpy as np

from .bsdf import (IMPORTANCE, RADIANCE, bsdf_pdf, bsdf_sample, delta_measure, delta_pdf_rev,
                   is_delta)
from .camera import camera_importance, camera_sample_ray, intersect_lens
from .geometry import intersect
from .measure import angle_to_area
from .nrt import filled
from .lights import emitted, light_cos, sample_light_direction, sample_light_point
from .scenedata import POINT_LIGHT, THIN_LENS

# float fields
F_PX, F_PY, F_NX, F_NY, F_WX, F_WY, F_BETA, F_PDF_AREA_FWD, F_PDF_AREA_REV = range(9)
NF = 9
# int fields
I_SEG, I_MAT, I_KIND, I_DELTA, I_LIGHT = range(5)
NI = 5
# vertex kinds
CAMERA_VERTEX = 0
LIGHT_VERTEX = 1
SURFACE_VERTEX = 2
ESCAPED = 3      # the row after the last vertex: the ray that left the scene
NO_VERTEX = -1   # the row after the last vertex: the walk ended without escaping
# Constants passed as arguments go through np.int64(…): numba would otherwise compile
# the callee once for each literal value (Literal[int](0), Literal[int](1), …).
NO_SEGMENT = np.int64(-1)
# lens records (t = 0)
L_VALUE, L_X, L_Y, L_PDF_AREA = range(4)
NL = 4


def new_subpath(max_vertices: int):
    """Empty (vf, vi) arrays for a sub-path of at most ``max_vertices`` vertices."""
    return np.zeros((max_vertices, NF)), np.zeros((max_vertices, NI), dtype=np.int64)


# nogil, as the render kernel that calls it: numba compiles an overload (np.empty) once
# per set of compiler flags of its callers, so equal flags share one compile
@numba.njit(cache=True, nogil=True)
def subpath_buffers(maxv):
    """Work arrays for one light and one camera sub-path of ≤ maxv vertices.

    Returns (Lf, Li, Cf, Ci, lf, li, no_lf, no_li): light and camera vertex arrays,
    the light walk's lens records, and the empty lens records a camera walk takes.
    """
    f8, i8 = np.float64, np.int64
    return (filled((maxv, NF), 0.0, f8), filled((maxv, NI), 0, i8),
            filled((maxv, NF), 0.0, f8), filled((maxv, NI), 0, i8),
            filled((maxv, NL), 0.0, f8), filled(maxv, -1, i8),
            filled((0, NL), 0.0, f8), filled(0, 0, i8))


@numba.njit(cache=True)
def arrival_cos(sd, vf, vi, i, wx, wy):
    """|cos θ| at vertex i for a walk arriving along ±w; 0 where no walk can arrive.

    A point light and a pinhole are points: no ray can hit them, so the area density
    of reaching them (:func:`~flatland.kernels.measure.angle_to_area`) is 0.
    """
    kind = vi[i, I_KIND]
    if kind == LIGHT_VERTEX:
        if sd.light_type[vi[i, I_LIGHT]] == POINT_LIGHT:
            return 0.0
    elif kind == CAMERA_VERTEX:
        if sd.cam_type != THIN_LENS:
            return 0.0
    return abs(vf[i, F_NX] * wx + vf[i, F_NY] * wy)


@numba.njit(cache=True)
def random_walk(sd, state, vf, vi, n, max_vertices, wx, wy, beta, pdf_angle, mode, lf, li):
    """Extend a sub-path whose last vertex is n−1 by tracing along unit w.

    ``beta`` is the throughput carried by the ray, ``pdf_angle`` the plane-angle pdf
    (or discrete probability, after a delta vertex) with which w was chosen.
    Returns the number of vertices n; row n, if n < max_vertices, records how the walk
    ended (``ESCAPED`` or ``NO_VERTEX``, see the module docstring).
    """
    record_lens = mode == IMPORTANCE and lf.shape[0] > 0
    while n < max_vertices:
        p = n - 1
        ox, oy = vf[p, F_PX], vf[p, F_PY]
        t, seg = intersect(sd, ox, oy, wx, wy, 0.0, math.inf, vi[p, I_SEG], NO_SEGMENT)
        if record_lens:
            tl, lx, ly = intersect_lens(sd, ox, oy, wx, wy)
            if tl < t:
                we, pix = camera_importance(sd, lx, ly, -wx, -wy)
                lf[n, L_VALUE] = beta * we
                lf[n, L_X] = lx
                lf[n, L_Y] = ly
                lf[n, L_PDF_AREA] = angle_to_area(pdf_angle, abs(wx * sd.cam_dir[0] + wy * sd.cam_dir[1]), tl)
                li[n] = pix
        if seg < 0:
            vf[n, F_WX] = -wx
            vf[n, F_WY] = -wy
            vf[n, F_BETA] = beta
            vi[n, I_KIND] = ESCAPED
            break
        px, py = ox + t * wx, oy + t * wy
        if not (px - ox) * (px - ox) + (py - oy) * (py - oy) > 0.0:
            # the hit is the ray's own origin, to the precision of the coordinates: two
            # segments that coincide (a box standing on a floor, a polyline retracing
            # itself).  No geometry term or change of measure exists on an edge of length
            # 0 (its 1/r would divide by zero), and such paths have measure zero: end here.
            vi[n, I_KIND] = NO_VERTEX
            break
        nx, ny = sd.seg_n[seg, 0], sd.seg_n[seg, 1]
        m = sd.seg_mat[seg]
        vf[n, F_PX] = px
        vf[n, F_PY] = py
        vf[n, F_NX] = nx
        vf[n, F_NY] = ny
        vf[n, F_WX] = -wx
        vf[n, F_WY] = -wy
        vf[n, F_BETA] = beta
        vf[n, F_PDF_AREA_FWD] = angle_to_area(pdf_angle, abs(nx * wx + ny * wy), t)
        vf[n, F_PDF_AREA_REV] = 0.0
        vi[n, I_SEG] = seg
        vi[n, I_MAT] = m
        vi[n, I_KIND] = SURFACE_VERTEX
        vi[n, I_DELTA] = 1 if is_delta(sd, m) else 0
        vi[n, I_LIGHT] = sd.seg_light[seg]
        n += 1
        if n >= max_vertices:
            break
        wox, woy = -wx, -wy
        nwx, nwy, weight, pdf, delta = bsdf_sample(sd, m, nx, ny, wox, woy, mode, state)
        if not weight > 0.0:
            vi[n, I_KIND] = NO_VERTEX
            break
        # density of going back: vertex p sampled from this vertex along −w
        if delta:
            pdf_back = delta_pdf_rev(sd, m, nx, ny, wox, woy, nwx, nwy) \
                * delta_measure(sd, m, nx, ny, wox, woy)
            pdf = pdf * delta_measure(sd, m, nx, ny, nwx, nwy)
        else:
            pdf_back = bsdf_pdf(sd, m, nx, ny, nwx, nwy, wox, woy)
        vf[p, F_PDF_AREA_REV] = angle_to_area(pdf_back, arrival_cos(sd, vf, vi, p, wx, wy), t)
        beta *= weight
        wx, wy, pdf_angle = nwx, nwy, pdf
    return n


@numba.njit(cache=True)
def light_subpath(sd, state, max_vertices, vf, vi, lf, li):
    """Sample y_0 … on the lights; returns the number of vertices (≥ 1).

    y_0 is chosen by the light's position pdf, the first direction by its
    emission pdf; the walk then samples the adjoint BSDF (IMPORTANCE mode).
    """
    for n in range(lf.shape[0]):
        lf[n, L_VALUE] = 0.0
        li[n] = -1
    light, x, y, seg, nx, ny, pdf_area = sample_light_point(sd, state)
    vf[0, F_PX] = x
    vf[0, F_PY] = y
    vf[0, F_NX] = nx
    vf[0, F_NY] = ny
    vf[0, F_WX] = 0.0
    vf[0, F_WY] = 0.0
    vf[0, F_BETA] = 1.0 / pdf_area
    vf[0, F_PDF_AREA_FWD] = pdf_area
    vf[0, F_PDF_AREA_REV] = 0.0
    vi[0, I_SEG] = seg
    vi[0, I_MAT] = sd.seg_mat[seg] if seg >= 0 else -1
    vi[0, I_KIND] = LIGHT_VERTEX
    vi[0, I_DELTA] = 0
    vi[0, I_LIGHT] = light
    wx, wy, pdf_angle = sample_light_direction(sd, light, nx, ny, state)
    beta = vf[0, F_BETA] * emitted(sd, light, nx, ny, wx, wy) \
        * light_cos(sd, light, nx, ny, wx, wy) / pdf_angle
    return random_walk(sd, state, vf, vi, 1, max_vertices, wx, wy, beta, pdf_angle,
                       np.int64(IMPORTANCE), lf, li)


@numba.njit(cache=True)
def camera_subpath(sd, pixel, state, max_vertices, vf, vi, lf, li):
    """Sample z_0 … through ``pixel``; returns the number of vertices (≥ 1).

    z_0 is the pinhole or a point on the lens; the first ray's weight
    W_e cos θ / (p_A p_σ) is exactly 1; the walk samples the BSDF (RADIANCE mode).
    ``lf``/``li`` are unused (a zero-length array is fine).
    """
    ox, oy, wx, wy, pdf_area, pdf_angle = camera_sample_ray(sd, pixel, state)
    vf[0, F_PX] = ox
    vf[0, F_PY] = oy
    vf[0, F_NX] = sd.cam_dir[0]
    vf[0, F_NY] = sd.cam_dir[1]
    vf[0, F_WX] = 0.0
    vf[0, F_WY] = 0.0
    vf[0, F_BETA] = 1.0 / pdf_area
    vf[0, F_PDF_AREA_FWD] = pdf_area
    vf[0, F_PDF_AREA_REV] = 0.0
    vi[0, I_SEG] = -1
    vi[0, I_MAT] = -1
    vi[0, I_KIND] = CAMERA_VERTEX
    vi[0, I_DELTA] = 0
    vi[0, I_LIGHT] = -1
    return random_walk(sd, state, vf, vi, 1, max_vertices, wx, wy, 1.0, pdf_angle,
                       np.int64(RADIANCE), lf, li)
