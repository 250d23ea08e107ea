"""Batch wrappers of the sampling kernels, for tests, lessons and the inspector.

Each takes a seed and draws sample i from stream (seed, i, tag), so a batch is
reproducible and independent of how it is split.  Angles are world-frame polar
angles φ of the direction (cos φ, sin φ).
"""

import math

import numba
import numpy as np

from .bsdf import bsdf_eval, bsdf_pdf, bsdf_sample
from .camera import camera_sample_ray
from .lights import sample_light_direction, sample_light_point
from .merging import merge_accepts, merge_length, mergeable
from .mis import (all_vcm_weights, all_weights, gather_path_pdfs, mis_buffers, mis_weight,
                  vcm_buffers, vcm_weight)
from .rng import seed_stream
from .subpath import (F_PDF_AREA_FWD, F_PDF_AREA_REV, F_PX, F_PY, I_LIGHT, I_SEG, L_X, L_Y, NF,
                      NI, NL, camera_subpath, light_subpath, subpath_buffers)
from .techniques import technique_contribution
from .vcm import merge_estimate


@numba.njit(cache=True)
def sample_bsdf_batch(sd, m, nx, ny, wox, woy, mode, seed, n):
    """n samples of bsdf_sample: (angle, weight, pdf, delta) arrays; weight 0 = lost."""
    angle = np.zeros(n)
    weight = np.zeros(n)
    pdf = np.zeros(n)
    delta = np.zeros(n, dtype=np.bool_)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, i, 1)
        wx, wy, w, p, d = bsdf_sample(sd, m, nx, ny, wox, woy, mode, state)
        angle[i] = math.atan2(wy, wx)
        weight[i] = w
        pdf[i] = p
        delta[i] = d
    return angle, weight, pdf, delta


@numba.njit(cache=True)
def bsdf_batch(sd, m, nx, ny, wox, woy, angles):
    """(f_s, p_σ) at each direction (cos φ, sin φ) for the given wo."""
    f = np.zeros(angles.shape[0])
    p = np.zeros(angles.shape[0])
    for i in range(angles.shape[0]):
        wx, wy = math.cos(angles[i]), math.sin(angles[i])
        f[i] = bsdf_eval(sd, m, nx, ny, wox, woy, wx, wy)
        p[i] = bsdf_pdf(sd, m, nx, ny, wox, woy, wx, wy)
    return f, p


@numba.njit(cache=True)
def sample_light_batch(sd, seed, n):
    """n light samples: (light, x, y, pdf_area, angle, pdf_angle) arrays."""
    light = np.zeros(n, dtype=np.int64)
    x = np.zeros(n)
    y = np.zeros(n)
    pdf_area = np.zeros(n)
    angle = np.zeros(n)
    pdf_angle = np.zeros(n)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, i, 2)
        l, px, py, seg, nx, ny, pp = sample_light_point(sd, state)
        wx, wy, pd = sample_light_direction(sd, l, nx, ny, state)
        light[i] = l
        x[i] = px
        y[i] = py
        pdf_area[i] = pp
        angle[i] = math.atan2(wy, wx)
        pdf_angle[i] = pd
    return light, x, y, pdf_area, angle, pdf_angle


@numba.njit(cache=True)
def sample_camera_batch(sd, pixel, seed, n):
    """n camera rays through ``pixel``: (ox, oy, angle, pdf_area, pdf_angle) arrays."""
    ox = np.zeros(n)
    oy = np.zeros(n)
    angle = np.zeros(n)
    pdf_area = np.zeros(n)
    pdf_angle = np.zeros(n)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, i, 3)
        x, y, wx, wy, pp, pd = camera_sample_ray(sd, pixel, state)
        ox[i] = x
        oy[i] = y
        angle[i] = math.atan2(wy, wx)
        pdf_area[i] = pp
        pdf_angle[i] = pd
    return ox, oy, angle, pdf_area, pdf_angle


@numba.njit(cache=True)
def path_vertices(k, s, Lf, Li, Cf, Ci, lf, pos, seg):
    """The vertices x_0 … x_k of technique s's path (x_q = y_q for q < s, z_{k−q} after;
    with t = 0, x_k on the lens) into ``pos`` [k+1, 2] and their segments into ``seg``;
    returns the light index of x_0."""
    t = k + 1 - s
    for q in range(k + 1):
        if t == 0 and q == k:  # x_k on the lens (s = k + 1 > q: test this first)
            pos[q, 0] = lf[k, L_X]
            pos[q, 1] = lf[k, L_Y]
        elif q < s:
            pos[q, 0] = Lf[q, F_PX]
            pos[q, 1] = Lf[q, F_PY]
            seg[q] = Li[q, I_SEG]
        else:
            pos[q, 0] = Cf[k - q, F_PX]
            pos[q, 1] = Cf[k - q, F_PY]
            seg[q] = Ci[k - q, I_SEG]
    return Li[0, I_LIGHT] if s > 0 else Ci[k, I_LIGHT]


@numba.njit(cache=True)
def sample_technique_paths(sd, k, pixel, seed, n, heuristic, beta):
    """n sub-path pairs through ``pixel``; for every technique s of length k the path
    it builds, its unweighted contribution and its fast MIS weight.

    Returns (pos [n, S, k+1, 2], seg [n, S, k+1], value [n, S], weight [n, S],
    light [n, S], splat_pixel [n, S], weights_all [n, S, S]); seg is the segment a
    vertex lies on (a segment light's own segment at x_0), −1 at a point light, the
    camera or the lens; value 0 where the technique built no path;
    weights_all[i, s] the fast weights of every technique for technique s's path.
    """
    S = k + 2
    maxv = k + 1
    pos = np.zeros((n, S, k + 1, 2))
    seg = np.full((n, S, k + 1), -1, dtype=np.int64)
    value = np.zeros((n, S))
    weight = np.zeros((n, S))
    light = np.full((n, S), -1, dtype=np.int64)
    splat_pixel = np.full((n, S), -1, dtype=np.int64)
    weights_all = np.zeros((n, S, S))
    Lf, Li, Cf, Ci, lf, li, no_lf, no_li = subpath_buffers(maxv)
    pf, pr, dl, logp, valid = mis_buffers(S)
    enabled = np.ones(S, dtype=np.bool_)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, pixel, i)
        nC = camera_subpath(sd, pixel, state, maxv, Cf, Ci, no_lf, no_li)
        nL = light_subpath(sd, state, maxv, Lf, Li, lf, li)
        for s in range(S):
            v, pix = technique_contribution(sd, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, pixel)
            if v == 0.0:
                continue
            value[i, s] = v
            splat_pixel[i, s] = pix
            weight[i, s] = mis_weight(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled, pf, pr,
                                      dl, logp, valid)
            all_weights(sd, heuristic, beta, k, s, Lf, Li, Cf, Ci, lf, enabled, weights_all[i, s])
            light[i, s] = path_vertices(k, s, Lf, Li, Cf, Ci, lf, pos[i, s], seg[i, s])
    return pos, seg, value, weight, light, splat_pixel, weights_all


@numba.njit(cache=True)
def sample_vcm_paths(sd, k, pixel, seed, n, heuristic, beta, radius, merging, enabled):
    """As :func:`sample_technique_paths`, with the VCM weights (kernels/mis.py,
    ``vcm_weight``) over the connections ``enabled`` [k+2] and, if ``merging``, the
    merges at x_1 … x_{k−1} with radius ``radius`` and N_L = P.

    For every connection s that built a path: its own weight ``w_conn[i, s]``; the
    weight of merging at x_s on that same path (a merge's path is connection s's,
    docs/vertex_merging.md) ``w_merge[i, s]`` (0 unless 1 ≤ s ≤ k−1); and every weight
    of the path, connections ``all_conn[i, s]`` [k+2] and merges ``all_merge[i, s]``
    [k] (index i').  Returns (pos, seg, value, light, w_conn, w_merge, all_conn, all_merge,
    splat_pixel [n, S]: the pixel each path lands in).
    """
    S = k + 2
    maxv = k + 1
    pos = np.zeros((n, S, k + 1, 2))
    seg = np.full((n, S, k + 1), -1, dtype=np.int64)
    value = np.zeros((n, S))
    light = np.full((n, S), -1, dtype=np.int64)
    w_conn = np.zeros((n, S))
    w_merge = np.zeros((n, S))
    all_conn = np.zeros((n, S, S))
    all_merge = np.zeros((n, S, k))
    splat_pixel = np.full((n, S), -1, dtype=np.int64)
    Lf, Li, Cf, Ci, lf, li, no_lf, no_li = subpath_buffers(maxv)
    pf, pr, dl, logp, valid, ell, logm, mvalid = vcm_buffers(S)
    state = np.zeros(1, dtype=np.uint64)
    for i in range(n):
        seed_stream(state, seed, pixel, i)
        nC = camera_subpath(sd, pixel, state, maxv, Cf, Ci, no_lf, no_li)
        nL = light_subpath(sd, state, maxv, Lf, Li, lf, li)
        for s in range(S):
            v, pix = technique_contribution(sd, k, s, Lf, Li, nL, Cf, Ci, nC, lf, li, pixel)
            if v == 0.0:
                continue
            value[i, s] = v
            splat_pixel[i, s] = pix
            w_conn[i, s] = vcm_weight(sd, heuristic, beta, k, s, False, Lf, Li, Cf, Ci, lf, enabled,
                                      merging, radius, sd.cam_pixels, pf, pr, dl, logp, valid, ell,
                                      logm, mvalid)
            if 1 <= s <= k - 1:
                # merging at x_s on this very path: a light vertex y_s exactly at z_{k−s}, with
                # the densities its step from y_{s−1} would have recorded (then restored)
                gather_path_pdfs(sd, k, s, Lf, Li, Cf, Ci, lf, pf, pr, dl)
                fwd, rev = Lf[s, F_PDF_AREA_FWD], Lf[max(s - 2, 0), F_PDF_AREA_REV]
                Lf[s, F_PDF_AREA_FWD] = pf[s]
                if s >= 2:
                    Lf[s - 2, F_PDF_AREA_REV] = pr[s - 2]
                w_merge[i, s] = vcm_weight(sd, heuristic, beta, k, s, True, Lf, Li, Cf, Ci, lf,
                                           enabled, merging, radius, sd.cam_pixels, pf, pr, dl, logp,
                                           valid, ell, logm, mvalid)
                Lf[s, F_PDF_AREA_FWD] = fwd
                if s >= 2:
                    Lf[s - 2, F_PDF_AREA_REV] = rev
            all_vcm_weights(sd, heuristic, beta, k, s, False, Lf, Li, Cf, Ci, lf, enabled, merging,
                            radius, sd.cam_pixels, all_conn[i, s], all_merge[i, s])
            light[i, s] = path_vertices(k, s, Lf, Li, Cf, Ci, lf, pos[i, s], seg[i, s])
    return pos, seg, value, light, w_conn, w_merge, all_conn, all_merge, splat_pixel


@numba.njit(cache=True)
def sample_merge_paths(sd, k, pixel, seed, n, heuristic, beta, radius, enabled, max_out):
    """The merges of length k that land in ``pixel`` in iterations 0 … n−1 of
    kernels/vcm.py (radius ``radius``, N_L = P): in iteration u every pixel p draws its
    sub-paths from stream (seed, p, u) as the VCM renderer does, and pixel j's smooth
    camera vertex z_c (c = k − i) is merged with every light sub-path's vertex y_i on
    z_c's segment within r (found here by testing them all, not by the hash grid).

    The merge's path is x̄ = y_0 … y_{i−1} z_c … z_0 (x_i = z_c).  Returns, for the first
    ``max_out`` merges found: (pos [m, k+1, 2], seg [m, k+1], light [m], vertex i [m],
    y_i [m, 2], value [m] (the renderer's estimate of this one merge, with 1/N_L),
    weight [m] (its vcm_weight), all_conn [m, k+2], all_merge [m, k] (every weight of the
    path, index i'), fwd [m] (p→(y_i) as the walk recorded it), rev [m] (p←(y_{i−2}) as
    recorded; 0 for i < 2), ell [m] (ℓ_r(z_c)), iteration [m], light path p [m]) and the
    number of merges found (may exceed max_out; the rows beyond are not kept).
    """
    S = k + 2
    P = sd.cam_pixels
    maxv = k + 1
    n_light = P
    pos = np.zeros((max_out, k + 1, 2))
    seg = np.full((max_out, k + 1), -1, dtype=np.int64)
    light = np.full(max_out, -1, dtype=np.int64)
    vertex = np.zeros(max_out, dtype=np.int64)
    ypos = np.zeros((max_out, 2))
    value = np.zeros(max_out)
    weight = np.zeros(max_out)
    all_conn = np.zeros((max_out, S))
    all_merge = np.zeros((max_out, k))
    fwd = np.zeros(max_out)
    rev = np.zeros(max_out)
    ell_out = np.zeros(max_out)
    iteration = np.zeros(max_out, dtype=np.int64)
    which = np.zeros(max_out, dtype=np.int64)
    LF = np.zeros((P, maxv, NF))
    LI = np.zeros((P, maxv, NI), dtype=np.int64)
    LLF = np.zeros((P, maxv, NL))
    LLI = np.full((P, maxv), -1, dtype=np.int64)
    nL = np.zeros(P, dtype=np.int64)
    Cf = np.zeros((maxv, NF))
    Ci = np.zeros((maxv, NI), dtype=np.int64)
    Xf = np.zeros((maxv, NF))
    Xi = np.zeros((maxv, NI), dtype=np.int64)
    no_lf = np.zeros((0, NL))
    no_li = np.zeros(0, dtype=np.int64)
    pf, pr, dl, logp, valid, ell, logm, mvalid = vcm_buffers(S)
    st = np.zeros(1, dtype=np.uint64)
    found = 0
    for u in range(n):
        nC = 0
        for p in range(P):
            seed_stream(st, seed, p, u)
            if p == pixel:
                nC = camera_subpath(sd, p, st, maxv, Cf, Ci, no_lf, no_li)
            else:
                camera_subpath(sd, p, st, maxv, Xf, Xi, no_lf, no_li)
            nL[p] = light_subpath(sd, st, maxv, LF[p], LI[p], LLF[p], LLI[p])
        for i in range(1, k):
            zc = k - i
            if zc >= nC or not mergeable(Ci, zc):
                continue
            zx, zy = Cf[zc, F_PX], Cf[zc, F_PY]
            zseg = Ci[zc, I_SEG]
            ell_z = merge_length(sd, zseg, zx, zy, radius)
            if not ell_z > 0.0:
                continue
            for p in range(P):
                if i >= nL[p] or not mergeable(LI[p], i):
                    continue
                if not merge_accepts(LI[p, i, I_SEG], LF[p, i, F_PX], LF[p, i, F_PY], zseg, zx, zy,
                                     radius):
                    continue
                v = merge_estimate(sd, LF, p, i, Cf, Ci, zc, ell_z, n_light)
                if v == 0.0:
                    continue
                if found < max_out:
                    m = found
                    value[m] = v
                    weight[m] = vcm_weight(sd, heuristic, beta, k, i, True, LF[p], LI[p], Cf, Ci,
                                           LLF[p], enabled, True, radius, n_light, pf, pr, dl, logp,
                                           valid, ell, logm, mvalid)
                    all_vcm_weights(sd, heuristic, beta, k, i, True, LF[p], LI[p], Cf, Ci, LLF[p],
                                    enabled, True, radius, n_light, all_conn[m], all_merge[m])
                    # the merge's path is connection i's: y_0 … y_{i−1}, then z_c … z_0
                    light[m] = path_vertices(k, i, LF[p], LI[p], Cf, Ci, LLF[p], pos[m], seg[m])
                    vertex[m] = i
                    ypos[m, 0] = LF[p, i, F_PX]
                    ypos[m, 1] = LF[p, i, F_PY]
                    fwd[m] = LF[p, i, F_PDF_AREA_FWD]
                    rev[m] = LF[p, i - 2, F_PDF_AREA_REV] if i >= 2 else 0.0
                    ell_out[m] = ell_z
                    iteration[m] = u
                    which[m] = p
                found += 1
    return (pos, seg, light, vertex, ypos, value, weight, all_conn, all_merge, fwd, rev, ell_out,
            iteration, which, found)
