"""Multiple importance sampling weights for the techniques of one path.

The pdf of technique s for the path x̄ = x_0 … x_k (x_0 on a light, x_k on the
camera) is

    p_s(x̄) = ∏_{i<s} p→(x_i) · ∏_{i≥s} p←(x_i),

with p→(x_i) the area density of sampling x_i from x_{i−1} walking away from the
light (p→(x_0): the light's position pdf) and p←(x_i) that of sampling it from
x_{i+1} walking away from the camera (p←(x_k): the camera's position pdf).
Neighbouring techniques differ in one vertex only:

    p_{s+1} / p_s = p→(x_s) / p←(x_s).                                    (1)

So, from the 2(k+1) numbers p→, p← of the path, every p_{s'}/p_s follows by a
running product along the path (pbrt's and SmallVCM's idea).  The products are
taken as they are while every ratio stays within 10^±290 and every term of the
heuristic's sum within 10^±150, which no product, square or sum can overflow or
underflow (:func:`linear_weight`: balance and power-2, the defaults); a path that
leaves these ranges, and the other heuristics, take logarithms, where nothing
can overflow at all (a zero pdf is log 0 = −∞, a technique with zero
probability).  Either way a zero pdf ends the running product (no 0/0 can arise),
and the two agree to rounding (tests/test_mis.py).  The sub-paths record p→ and
p← at their vertices (subpath.py); the four values that depend on the connection
— p←(y_{s−1}), p←(y_{s−2}), p→(z_{t−1}), p→(z_{t−2}) — are computed when
connecting.

Which techniques can sample x̄ at all is decided by flags, never by a zero pdf,
and by one rule, ``technique.path_obstacle``: s' = 0 needs x_0 on an area light,
s' = k+1 a lens, any other s' a connection x_{s'−1} x_{s'} whose ends scatter
smoothly.  A delta vertex elsewhere on the path is no obstacle: its forward and
reverse "pdfs" (discrete probability × η|cos θ|, see bsdf.delta_measure) appear
once in the numerator and once in the denominator of every ratio that crosses it.

Sample counts (``technique.sample_count``).  Light tracing (t = 1) and t = 0 land
anywhere in the image and spend P samples per pixel sample, the others one, so the
heuristics compare n_s p_s (Veach's multi-sample model):

    balance  w_s = n_s p_s / Σ n_i p_i
    power    w_s = (n_s p_s)^β / Σ (n_i p_i)^β
    maximum  w_s = 1 if n_s p_s is the largest (ties share equally), else 0
    uniform  w_s = 1 / (number of techniques that can sample x̄)
    none     w_s = 1 (each technique's own estimate; their sum is not an image)
"""

import math

import numba
import numpy as np

from .bsdf import bsdf_pdf
from .camera import camera_pdf_angle, camera_pdf_area
from .lights import light_pdf_angle, light_pdf_area
from .scenedata import POINT_LIGHT, THIN_LENS
from .measure import angle_to_area
from .merging import merge_length
from .nrt import filled
from .subpath import (F_NX, F_NY, F_PDF_AREA_FWD, F_PDF_AREA_REV, F_PX, F_PY, F_WX, F_WY,
                      I_DELTA, I_KIND, I_LIGHT, I_MAT, I_SEG, L_PDF_AREA, L_X, L_Y, LIGHT_VERTEX,
                      SURFACE_VERTEX, arrival_cos)
from .technique import (CAN_SAMPLE, merge_obstacle, merge_sample_count, path_obstacle, sample_count,
                        splats)

BALANCE = 0
POWER = 1
MAXIMUM = 2
UNIFORM = 3
NONE = 4
HEURISTICS = {"balance": BALANCE, "power": POWER, "max": MAXIMUM, "uniform": UNIFORM, "none": NONE}


# nogil, as the render kernel that calls it: numba compiles an overload (np.empty) once
# per set of compiler flags of its callers, so equal flags share one compile
@numba.njit(cache=True, nogil=True)
def mis_buffers(S):
    """Scratch arrays (pf, pr, delta, logp, valid) for paths of up to S − 1 edges."""
    return (filled(S, 0.0, np.float64), filled(S, 0.0, np.float64), filled(S, 0, np.int64),
            filled(S, 0.0, np.float64), filled(S, False, np.bool_))


@numba.njit(cache=True)
def _log(x):
    return math.log(x) if x > 0.0 else -math.inf


@numba.njit(cache=True)
def technique_log_pdfs(pf, pr, delta, k, s, x0_point, xk_pinhole, enabled, logp, valid):
    """log(p_{s'}/p_s) for every s' = 0 … k+1 by the ratios (1), and which s' can sample.

    ``pf[i]``, ``pr[i]`` are p→(x_i), p←(x_i); ``delta[i]`` flags delta vertices;
    ``enabled[s']`` says which techniques the renderer runs at all (path tracing is
    s ∈ {0, 1}; everything, for bidirectional path tracing).
    Writes ``logp[s']`` (−inf where p_{s'} = 0) and ``valid[s']``.
    """
    logp[s] = 0.0
    for sp in range(s + 1, k + 2):
        num = _log(pf[sp - 1])
        den = _log(pr[sp - 1])
        logp[sp] = -math.inf if den == -math.inf else logp[sp - 1] + num - den
    for sp in range(s - 1, -1, -1):
        num = _log(pr[sp])
        den = _log(pf[sp])
        logp[sp] = -math.inf if den == -math.inf else logp[sp + 1] + num - den
    for sp in range(k + 2):
        valid[sp] = (path_obstacle(delta, k, sp, x0_point, xk_pinhole) == CAN_SAMPLE
                     and enabled[sp] and logp[sp] > -math.inf)


@numba.njit(cache=True)
def weight_from_log_pdfs(logp, valid, k, s, heuristic, beta, n_pixels):
    """The weight of technique s from log(p_{s'}/p_s) and validity (see module doc)."""
    if heuristic == NONE:
        return 1.0
    if not valid[s]:
        return 0.0
    log_np = math.log(n_pixels)
    own = log_np if splats(k, s) else 0.0  # log n_s
    if heuristic == UNIFORM:
        n = 0
        for sp in range(k + 2):
            if valid[sp]:
                n += 1
        return 1.0 / n
    if heuristic == MAXIMUM:
        best = -math.inf
        for sp in range(k + 2):
            if valid[sp]:
                v = logp[sp] + (log_np if splats(k, sp) else 0.0)
                best = max(best, v)
        mine = own  # logp[s] = 0
        if mine < best:
            return 0.0
        ties = 0
        for sp in range(k + 2):
            if valid[sp] and logp[sp] + (log_np if splats(k, sp) else 0.0) == best:
                ties += 1
        return 1.0 / ties
    b = 1.0 if heuristic == BALANCE else beta
    # w_s = 1 / Σ_{s'} exp(b (log p_{s'}/p_s + log n_{s'} − log n_s)), the s' = s term being 1
    total = 0.0
    for sp in range(k + 2):
        if valid[sp]:
            x = b * (logp[sp] + (log_np if splats(k, sp) else 0.0) - own)
            total += math.exp(min(x, 700.0))
    return 1.0 / total


@numba.njit(cache=True)
def gather_path_pdfs(sd, k, s, Lf, Li, Cf, Ci, lf, pf, pr, delta):
    """Fill p→, p← and delta flags of technique s's path from the two sub-paths.

    Light vertices are x_i = y_i (i < s), camera vertices x_i = z_{k−i} (i ≥ s).
    The values that depend on the connection are recomputed here; the rest are
    the ones recorded by the walks.  Returns (x0_point, xk_pinhole).
    """
    t = k + 1 - s
    for i in range(s):
        pf[i] = Lf[i, F_PDF_AREA_FWD]
        pr[i] = Lf[i, F_PDF_AREA_REV]
        delta[i] = Li[i, I_DELTA]
    for i in range(s, k + 1):
        z = k - i
        pr[i] = Cf[z, F_PDF_AREA_FWD]
        pf[i] = Cf[z, F_PDF_AREA_REV]
        delta[i] = Ci[z, I_DELTA]
    xk_pinhole = sd.cam_type != THIN_LENS
    if s == 0:
        # x_0 = z_k lies on an emitter; as a light sample it has p→(x_0) = p_A, and
        # x_1 would follow from its emission pdf
        light = Ci[k, I_LIGHT]
        pf[0] = light_pdf_area(sd, light)
        wx, wy = Cf[k, F_WX], Cf[k, F_WY]
        dx = Cf[k - 1, F_PX] - Cf[k, F_PX]
        dy = Cf[k - 1, F_PY] - Cf[k, F_PY]
        dist = math.sqrt(dx * dx + dy * dy)
        pf[1] = angle_to_area(light_pdf_angle(sd, light, Cf[k, F_NX], Cf[k, F_NY], wx, wy),
                              arrival_cos(sd, Cf, Ci, k - 1, wx, wy), dist)
        return False, xk_pinhole
    x0_point = sd.light_type[Li[0, I_LIGHT]] == POINT_LIGHT
    y = s - 1
    if t == 0:
        # x_k is the lens point the light sub-path's k-th ray entered
        lx, ly = lf[k, L_X], lf[k, L_Y]
        pf[k] = lf[k, L_PDF_AREA]
        pr[k] = camera_pdf_area(sd)
        delta[k] = 0
        dx = Lf[k - 1, F_PX] - lx
        dy = Lf[k - 1, F_PY] - ly
        dist = math.sqrt(dx * dx + dy * dy)
        wx, wy = dx / dist, dy / dist  # from the lens toward y_{k-1}
        pr[k - 1] = angle_to_area(camera_pdf_angle(sd, wx, wy), arrival_cos(sd, Lf, Li, k - 1, wx, wy),
                                  dist)
        if k >= 2:
            pr[k - 2] = _reverse_through(sd, Lf, Li, k - 1, wx, wy)
        return x0_point, False
    z = t - 1
    dx = Cf[z, F_PX] - Lf[y, F_PX]
    dy = Cf[z, F_PY] - Lf[y, F_PY]
    dist = math.sqrt(dx * dx + dy * dy)
    wx, wy = dx / dist, dy / dist  # from y_{s-1} toward z_{t-1}
    # p←(y_{s−1}): sampled from z_{t−1} (its BSDF, or the camera if t = 1)
    if Ci[z, I_KIND] == SURFACE_VERTEX:
        pd = bsdf_pdf(sd, Ci[z, I_MAT], Cf[z, F_NX], Cf[z, F_NY], Cf[z, F_WX], Cf[z, F_WY], -wx, -wy)
    else:
        pd = camera_pdf_angle(sd, -wx, -wy)
    pr[y] = angle_to_area(pd, arrival_cos(sd, Lf, Li, y, wx, wy), dist)
    # p←(y_{s−2}): sampled from y_{s−1} arriving from z_{t−1}
    if s >= 2:
        pr[y - 1] = _reverse_through(sd, Lf, Li, y, -wx, -wy)
    # p→(z_{t−1}): sampled from y_{s−1} (its BSDF, or the light's emission if s = 1)
    if Li[y, I_KIND] == LIGHT_VERTEX:
        pd = light_pdf_angle(sd, Li[y, I_LIGHT], Lf[y, F_NX], Lf[y, F_NY], wx, wy)
    else:
        pd = bsdf_pdf(sd, Li[y, I_MAT], Lf[y, F_NX], Lf[y, F_NY], Lf[y, F_WX], Lf[y, F_WY], wx, wy)
    pf[s] = angle_to_area(pd, arrival_cos(sd, Cf, Ci, z, wx, wy), dist)
    # p→(z_{t−2}): sampled from z_{t−1} arriving from y_{s−1}
    if t >= 2:
        pf[s + 1] = _reverse_through(sd, Cf, Ci, z, wx, wy)
    return x0_point, xk_pinhole


@numba.njit(cache=True)
def _reverse_through(sd, vf, vi, v, ax, ay):
    """Area density of vertex v−1 sampled from v's BSDF, the walk arriving along −a.

    (ax, ay) is the unit direction from the *other* sub-path's end toward v, so the
    arriving walk's wo at v is −a and the sampled direction points to v−1.
    """
    px = vf[v - 1, F_PX] - vf[v, F_PX]
    py = vf[v - 1, F_PY] - vf[v, F_PY]
    dist = math.sqrt(px * px + py * py)
    ux, uy = px / dist, py / dist
    pd = bsdf_pdf(sd, vi[v, I_MAT], vf[v, F_NX], vf[v, F_NY], -ax, -ay, ux, uy)
    return angle_to_area(pd, arrival_cos(sd, vf, vi, v - 1, ux, uy), dist)


# The linear fast path of mis_weight keeps every running ratio p_{s'}/p_s within
# [1/RATIO_RANGE, RATIO_RANGE] and every term n_{s'} p_{s'} / (n_s p_s) within
# [1/TERM_RANGE, TERM_RANGE], so that no product, square or sum can overflow,
# underflow or lose precision; a path that leaves these ranges is weighted by logs.
RATIO_RANGE = 1e290
TERM_RANGE = 1e150


@numba.njit(cache=True)
def linear_weight(pf, pr, delta, k, s, x0_point, xk_pinhole, enabled, squared, n_pixels):
    """Balance (or, ``squared``, power-2) weight of technique s by products of the ratios (1).

    The same sums as :func:`technique_log_pdfs` and :func:`weight_from_log_pdfs`, in
    plain products instead of logarithms (no log or exp per technique; as accurate:
    a product of k ratios is within k ulps).  A zero pdf ends the product exactly as
    log 0 = −∞ does.  Returns −1 when a ratio or a term leaves its safe range
    (RATIO_RANGE, TERM_RANGE): the caller then takes the logarithmic path.
    """
    if not (path_obstacle(delta, k, s, x0_point, xk_pinhole) == CAN_SAMPLE and enabled[s]):
        return 0.0
    own_n = sample_count(k, s, n_pixels)
    total = 1.0  # technique s itself
    # s' > s: p_{s'} = p_{s'-1} p→(x_{s'-1}) / p←(x_{s'-1})
    r = 1.0
    for sp in range(s + 1, k + 2):
        num = pf[sp - 1]
        den = pr[sp - 1]
        if not (num > 0.0 and den > 0.0):
            break  # p_{s'} = 0 for this s' and (as with logs) every one beyond it
        r = r * num / den
        if not (r > 1.0 / RATIO_RANGE and r < RATIO_RANGE):
            return -1.0
        if enabled[sp] and path_obstacle(delta, k, sp, x0_point, xk_pinhole) == CAN_SAMPLE:
            x = r * sample_count(k, sp, n_pixels) / own_n
            if not (x > 1.0 / TERM_RANGE and x < TERM_RANGE):
                return -1.0
            total += x * x if squared else x
    # s' < s: p_{s'} = p_{s'+1} p←(x_{s'}) / p→(x_{s'})
    r = 1.0
    for sp in range(s - 1, -1, -1):
        num = pr[sp]
        den = pf[sp]
        if not (num > 0.0 and den > 0.0):
            break
        r = r * num / den
        if not (r > 1.0 / RATIO_RANGE and r < RATIO_RANGE):
            return -1.0
        if enabled[sp] and path_obstacle(delta, k, sp, x0_point, xk_pinhole) == CAN_SAMPLE:
            x = r * sample_count(k, sp, n_pixels) / own_n
            if not (x > 1.0 / TERM_RANGE and x < TERM_RANGE):
                return -1.0
            total += x * x if squared else x
    return 1.0 / total


@numba.njit(cache=True)
def mis_weight(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled, pf, pr, delta, logp, valid):
    """MIS weight of technique s for the path it built from these sub-paths.

    ``enabled[s']``: the techniques in use.  ``pf``, ``pr``, ``delta``, ``logp``,
    ``valid`` are scratch arrays of length ≥ k+2.  The balance and power-2 heuristics
    (the defaults) take :func:`linear_weight`, the others and paths whose pdf ratios
    span more than ~10^±150 the logarithms.
    """
    if heuristic == NONE:
        return 1.0
    x0_point, xk_pinhole = gather_path_pdfs(sd, k, s, Lf, Li, Cf, Ci, lf, pf, pr, delta)
    if heuristic == BALANCE or (heuristic == POWER and beta == 2.0):
        w = linear_weight(pf, pr, delta, k, s, x0_point, xk_pinhole, enabled,
                          heuristic == POWER, float(sd.cam_pixels))
        if w >= 0.0:
            return w
    technique_log_pdfs(pf, pr, delta, k, s, x0_point, xk_pinhole, enabled, logp, valid)
    return weight_from_log_pdfs(logp, valid, k, s, heuristic, beta, sd.cam_pixels)


@numba.njit(cache=True)
def all_weights(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled, out):
    """The weights w_{s'} of every technique s' for the path technique s built.

    Same bookkeeping as :func:`mis_weight` (the ratios are re-based on each s'),
    so Σ_{s'} w_{s'} = 1 can be checked on the fast code itself.
    """
    S = k + 2
    pf, pr, delta, logp, valid = mis_buffers(S)
    shifted = np.zeros(S)
    x0_point, xk_pinhole = gather_path_pdfs(sd, k, s, Lf, Li, Cf, Ci, lf, pf, pr, delta)
    technique_log_pdfs(pf, pr, delta, k, s, x0_point, xk_pinhole, enabled, logp, valid)
    for sp in range(S):
        if heuristic != NONE and not valid[sp]:
            out[sp] = 0.0
            continue
        for q in range(S):
            shifted[q] = logp[q] - logp[sp]
        out[sp] = weight_from_log_pdfs(shifted, valid, k, sp, heuristic, beta, sd.cam_pixels)


# ---- vertex connection and merging (docs/vertex_merging.md) ----
#
# Merging at x_i samples the path with pdf p_{M,i} = ℓ_r(x_i) p→(x_i) p_{s=i} and spends
# N_L samples per pixel sample, so beside the connections' n_s p_s the heuristics see
#
#     n_M p_{M,i} / p_s = N_L ℓ_r(x_i) p→(x_i) · p_{s=i} / p_s,
#
# the second factor being exp(logp[i]) of technique_log_pdfs.  A merge's own path is the
# one connection s = i would build (y_0 … y_{i−1}, then the camera sub-path z_{k−i} … z_0,
# x_i = z_{k−i}), so gather_path_pdfs(s = i) gives its p→, p← as for any connection.

#: the maximum heuristic of vcm_weight counts techniques within this (in log n p, a
#: relative 1e-12) of the largest as tied
TIE = 1e-12


@numba.njit(cache=True)
def vcm_buffers(S):
    """Scratch arrays (pf, pr, delta, logp, valid, ell, logm, mvalid) for vcm_weight."""
    return (np.zeros(S), np.zeros(S), np.zeros(S, dtype=np.int64), np.zeros(S),
            np.zeros(S, dtype=np.bool_), np.zeros(S), np.zeros(S), np.zeros(S, dtype=np.bool_))


@numba.njit(cache=True)
def path_merge_lengths(sd, k, s, Lf, Li, Cf, Ci, r, ell):
    """ℓ_r(x_i) for the interior vertices x_1 … x_{k−1} of technique s's path (m).

    x_i = y_i for i < s, z_{k−i} otherwise (merging.merge_length clips the box to the
    vertex's segment)."""
    for i in range(1, k):
        if i < s:
            ell[i] = merge_length(sd, Li[i, I_SEG], Lf[i, F_PX], Lf[i, F_PY], r)
        else:
            z = k - i
            ell[i] = merge_length(sd, Ci[z, I_SEG], Cf[z, F_PX], Cf[z, F_PY], r)


@numba.njit(cache=True)
def merged_path_pdfs(k, i, Lf, pf, pr):
    """The two densities of a merged path that the light sub-path's own step y_{i−1} → y_i
    decides, put in place of what gather_path_pdfs(s = i) computed for a connection
    y_{i−1} → z_{k−i}: p→(x_i) = p→(y_i) and p←(x_{i−2}) (through y_{i−1}, arriving from
    y_i), both as the walk recorded them.  At a specular y_{i−1} a connection has no
    density (bsdf_pdf is 0 off the delta direction), while the walk recorded the
    event's probability × η|cos| (bsdf.delta_measure), which cancels in the ratios like
    any delta (the caustic L S D S E is merged at x_2 after the specular x_1).  The
    other densities at the merge vertex use its camera position z_{k−i} and both
    directions, light's and camera's (docs/vertex_merging.md)."""
    pf[i] = Lf[i, F_PDF_AREA_FWD]
    if i >= 2:
        pr[i - 2] = Lf[i - 2, F_PDF_AREA_REV]


@numba.njit(cache=True)
def vcm_weight(sd, heuristic, beta, k, s, is_merge, Lf, Li, Cf, Ci, lf, enabled, merging, r,
               n_light, pf, pr, delta, logp, valid, ell, logm, mvalid):
    """MIS weight over the connections s' = 0 … k+1 and the merges at x_1 … x_{k−1}.

    ``is_merge``: the weight of merging at x_s (its path: connection s's, see above);
    otherwise of connection s.  ``enabled[s']``: the connections in use; ``merging``:
    whether the merges are; ``r`` the radius, ``n_light`` = N_L.  Always by logarithms
    (no product can overflow).  Sample counts: n_s of technique.sample_count for the
    connections, technique.merge_sample_count(N_L) for the merges.
    """
    if heuristic == NONE:
        return 1.0
    x0_point, xk_pinhole = gather_path_pdfs(sd, k, s, Lf, Li, Cf, Ci, lf, pf, pr, delta)
    if is_merge:
        merged_path_pdfs(k, s, Lf, pf, pr)
    technique_log_pdfs(pf, pr, delta, k, s, x0_point, xk_pinhole, enabled, logp, valid)
    path_merge_lengths(sd, k, s, Lf, Li, Cf, Ci, r, ell)
    n_pixels = sd.cam_pixels
    log_nm = math.log(merge_sample_count(n_light))
    for i in range(1, k):
        # log(n_M p_{M,i} / p_s)
        logm[i] = logp[i] + log_nm + _log(ell[i] * pf[i])
        mvalid[i] = merging and merge_obstacle(delta, k, i) == CAN_SAMPLE and logm[i] > -math.inf
    log_np = math.log(n_pixels)
    if is_merge:
        if not mvalid[s]:
            return 0.0
        own = logm[s]
    else:
        if not valid[s]:
            return 0.0
        own = log_np if splats(k, s) else 0.0
    if heuristic == UNIFORM:
        n = 0
        for sp in range(k + 2):
            if valid[sp]:
                n += 1
        for i in range(1, k):
            if mvalid[i]:
                n += 1
        return 1.0 / n
    if heuristic == MAXIMUM:
        best = -math.inf
        for sp in range(k + 2):
            if valid[sp]:
                best = max(best, logp[sp] + (log_np if splats(k, sp) else 0.0))
        for i in range(1, k):
            if mvalid[i]:
                best = max(best, logm[i])
        # a tie: within TIE of the largest (symmetric paths tie exactly, and the logs
        # of equal products may differ in the last bit)
        if own < best - TIE:
            return 0.0
        ties = 0
        for sp in range(k + 2):
            if valid[sp] and logp[sp] + (log_np if splats(k, sp) else 0.0) >= best - TIE:
                ties += 1
        for i in range(1, k):
            if mvalid[i] and logm[i] >= best - TIE:
                ties += 1
        return 1.0 / ties
    b = 1.0 if heuristic == BALANCE else beta
    total = 0.0
    for sp in range(k + 2):
        if valid[sp]:
            total += math.exp(min(b * (logp[sp] + (log_np if splats(k, sp) else 0.0) - own), 700.0))
    for i in range(1, k):
        if mvalid[i]:
            total += math.exp(min(b * (logm[i] - own), 700.0))
    return 1.0 / total


@numba.njit(cache=True)
def all_vcm_weights(sd, heuristic, beta, k, s, is_merge, Lf, Li, Cf, Ci, lf, enabled, merging, r,
                    n_light, out_conn, out_merge):
    """Every weight, connections s' (``out_conn`` [k+2]) and merges i' (``out_merge``
    [k], index i'), of the path that technique (s, is_merge) built: each re-based on
    the technique it weighs, so that Σ w = 1 can be checked on the fast code itself."""
    S = k + 2
    pf, pr, delta, logp, valid, ell, logm, mvalid = vcm_buffers(S)
    gs = s
    x0_point, xk_pinhole = gather_path_pdfs(sd, k, gs, Lf, Li, Cf, Ci, lf, pf, pr, delta)
    if is_merge:
        merged_path_pdfs(k, s, Lf, pf, pr)
    technique_log_pdfs(pf, pr, delta, k, gs, x0_point, xk_pinhole, enabled, logp, valid)
    path_merge_lengths(sd, k, gs, Lf, Li, Cf, Ci, r, ell)
    log_np = math.log(sd.cam_pixels)
    log_nm = math.log(merge_sample_count(n_light))
    terms = np.full(2 * S, -math.inf)
    ok = np.zeros(2 * S, dtype=np.bool_)
    for sp in range(S):
        terms[sp] = logp[sp] + (log_np if splats(k, sp) else 0.0)
        ok[sp] = valid[sp]
    for i in range(1, k):
        terms[S + i] = logp[i] + log_nm + _log(ell[i] * pf[i])
        ok[S + i] = merging and merge_obstacle(delta, k, i) == CAN_SAMPLE and terms[S + i] > -math.inf
    n_ok = 0
    best = -math.inf
    for q in range(2 * S):
        if ok[q]:
            n_ok += 1
            best = max(best, terms[q])
    ties = 0
    for q in range(2 * S):
        if ok[q] and terms[q] >= best - TIE:
            ties += 1
    b = 1.0 if heuristic == BALANCE else beta
    for q in range(2 * S):
        if heuristic == NONE:
            w = 1.0
        elif not ok[q]:
            w = 0.0
        elif heuristic == UNIFORM:
            w = 1.0 / n_ok
        elif heuristic == MAXIMUM:
            w = 1.0 / ties if terms[q] >= best - TIE else 0.0
        else:
            total = 0.0
            for p in range(2 * S):
                if ok[p]:
                    total += math.exp(min(b * (terms[p] - terms[q]), 700.0))
            w = 1.0 / total
        if q < S:
            out_conn[q] = w
        elif q - S < out_merge.shape[0]:
            out_merge[q - S] = w
