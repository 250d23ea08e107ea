"""Every bidirectional technique of a path of length k, unweighted.

Technique s (t = k + 1 − s) builds x̄ = y_0 … y_{s−1} z_{t−1} … z_0 from s light
sub-path vertices and t camera sub-path vertices joined by the connection edge
y_{s−1} z_{t−1}.  Its estimate of the length-k pixel value is

    f_j(x̄) / p_s(x̄) = β^L_{s−1} · c_{s,t} · β^C_{t−1},

with the sub-path throughputs β of ``subpath.py`` and the connection factor

    c_{s,t} = f_s(y_{s−2} → y_{s−1} → z_{t−1}) G(y_{s−1} ↔ z_{t−1}) f_s(y_{s−1} → z_{t−1} → z_{t−2}),

where at a light vertex (s = 1) f_s is replaced by the emission Le(y_0 → z_{t−1}),
and at a camera vertex (t = 1) by the importance W_e(z_0 → y_{s−1}) (light tracing:
the estimate lands in the pixel that W_e selects, not the camera sub-path's own).
The unidirectional ends are:

* s = 0: the camera sub-path's vertex z_k lies on an emitter: β^C_k · Le(z_k → z_{k−1});
* t = 0: the light sub-path's k-th ray enters the thin lens: β^L_k · W_e.

A connection at a delta vertex (mirror, dielectric), s = 0 toward a point light and
t = 0 with a pinhole have zero probability (technique.py says which and why): those
techniques return exactly 0.
"""

import math

import numba

from .bsdf import bsdf_eval
from .camera import camera_importance
from .geometry import visible
from .lights import emitted, light_cos
from .measure import geometry_term
from .scenedata import THIN_LENS
from .technique import CAN_SAMPLE, connection_obstacle
from .subpath import (F_BETA, F_NX, F_NY, F_PX, F_PY, F_WX, F_WY, I_DELTA, I_KIND, I_LIGHT,
                      I_MAT, I_SEG, L_VALUE, LIGHT_VERTEX, SURFACE_VERTEX)


@numba.njit(cache=True)
def connection(sd, Lf, Li, s, Cf, Ci, t):
    """The connection factor c_{s,t} between y_{s−1} and z_{t−1} (s, t ≥ 1).

    Returns (c, pixel): pixel is the one W_e selects when t = 1, else −1.
    """
    y = s - 1
    z = t - 1
    if connection_obstacle(Li[y, I_DELTA] != 0, Ci[z, I_DELTA] != 0) != CAN_SAMPLE:
        return 0.0, -1
    if Li[y, I_SEG] >= 0 and Li[y, I_SEG] == Ci[z, I_SEG]:
        # two points of one straight segment: cos θ = 0 at both ends exactly (rounding
        # would leave ~1e-16 and a meaningless, tiny contribution)
        return 0.0, -1
    dx = Cf[z, F_PX] - Lf[y, F_PX]
    dy = Cf[z, F_PY] - Lf[y, F_PY]
    dist = math.sqrt(dx * dx + dy * dy)
    if not dist > 0.0:
        return 0.0, -1
    wx, wy = dx / dist, dy / dist  # from y toward z
    # the light end: emission (s = 1) or scattering at y_{s-1}
    if Li[y, I_KIND] == LIGHT_VERTEX:
        light = Li[y, I_LIGHT]
        fy = emitted(sd, light, Lf[y, F_NX], Lf[y, F_NY], wx, wy)
        cos_y = light_cos(sd, light, Lf[y, F_NX], Lf[y, F_NY], wx, wy)
    else:
        fy = bsdf_eval(sd, Li[y, I_MAT], Lf[y, F_NX], Lf[y, F_NY], Lf[y, F_WX], Lf[y, F_WY], wx, wy)
        cos_y = abs(Lf[y, F_NX] * wx + Lf[y, F_NY] * wy)
    if fy == 0.0:
        return 0.0, -1
    # the camera end: importance (t = 1) or scattering at z_{t-1}
    pixel = -1
    if Ci[z, I_KIND] == SURFACE_VERTEX:
        fz = bsdf_eval(sd, Ci[z, I_MAT], Cf[z, F_NX], Cf[z, F_NY], Cf[z, F_WX], Cf[z, F_WY], -wx, -wy)
        cos_z = abs(Cf[z, F_NX] * wx + Cf[z, F_NY] * wy)
    else:
        fz, pixel = camera_importance(sd, Cf[z, F_PX], Cf[z, F_PY], -wx, -wy)
        cos_z = abs(Cf[z, F_NX] * wx + Cf[z, F_NY] * wy)
    if fz == 0.0:
        return 0.0, -1
    if not visible(sd, Lf[y, F_PX], Lf[y, F_PY], Li[y, I_SEG], Cf[z, F_PX], Cf[z, F_PY], Ci[z, I_SEG]):
        return 0.0, -1
    return fy * geometry_term(cos_y, cos_z, dist) * fz, pixel


@numba.njit(cache=True)
def technique_contribution(sd, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, pixel):
    """Unweighted estimate f_j / p_s of technique s for length k, and its pixel.

    ``pixel`` is the camera sub-path's pixel; light tracing (t = 1) and t = 0 return
    the pixel they land in.  Returns (value, pixel), value 0 when the technique
    could not build a path from these sub-paths.
    """
    t = k + 1 - s
    if s == 0:
        if nC < k + 1:
            return 0.0, pixel
        light = Ci[k, I_LIGHT]
        if light < 0:
            return 0.0, pixel
        le = emitted(sd, light, Cf[k, F_NX], Cf[k, F_NY], Cf[k, F_WX], Cf[k, F_WY])
        return Cf[k, F_BETA] * le, pixel
    if t == 0:
        if sd.cam_type != THIN_LENS or li[k] < 0:
            return 0.0, -1
        return lf[k, L_VALUE], li[k]
    if nL < s or nC < t:
        return 0.0, pixel
    c, splat = connection(sd, Lf, Li, s, Cf, Ci, t)
    if c == 0.0:
        return 0.0, pixel
    if t == 1:
        return Lf[s - 1, F_BETA] * c * Cf[0, F_BETA], splat
    return Lf[s - 1, F_BETA] * c * Cf[t - 1, F_BETA], pixel
