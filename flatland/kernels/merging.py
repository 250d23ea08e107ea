"""The merging kernel along a surface, and the hash grid that finds light vertices for it.

Vertex merging (docs/vertex_merging.md) accepts a light sub-path vertex y for a camera
vertex z when y lies on z's own segment within the radius r.  The kernel is a box of
half-width r along that segment, clipped to it and normalized by its clipped length

    ℓ_r(z) = min(r, ‖z − a‖) + min(r, ‖z − b‖)     (m; 2r away from the ends a, b),

so that it integrates to 1 over arc length wherever z lies (:func:`merge_length`): no
light leaks around a corner from the neighbouring segment, and no pixel within r of a
corner is darkened.  The merging estimate divides by ℓ_r(z) · N_L and the merging
technique's pdf carries the factor ℓ_r(x_i) · p→(x_i) (η = 2r · N_L in the interior).

The **hash grid** (SmallVCM's, in 2D): cells of side 2r, cell (⌊x/2r⌋, ⌊y/2r⌋) hashed
into a table of T buckets (T a power of two ≥ the number of vertices), filled by a
counting sort.  A disk of radius r around z overlaps at most 2 × 2 cells; their
buckets are visited once each (two cells may share a bucket), and every candidate is
then tested by segment and distance (:func:`merge_accepts`).  The grid only finds
candidates; it never decides.
"""

import math

import numba
import numpy as np

from .subpath import F_PX, F_PY, I_DELTA, I_KIND, SURFACE_VERTEX

# large odd multipliers of the cell hash (any pair that spreads neighbouring cells)
_HX = 73856093
_HY = 19349663


@numba.njit(cache=True)
def mergeable(vi, v):
    """Whether vertex v of a sub-path (its int row ``vi[v]``) can be merged at: a surface
    vertex that does not scatter by a delta (docs/vertex_merging.md: no density there)."""
    return vi[v, I_KIND] == SURFACE_VERTEX and vi[v, I_DELTA] == 0


@numba.njit(cache=True)
def merge_length(sd, seg, px, py, r):
    """ℓ_r: the length of segment ``seg`` within r of the point (px, py) on it (m)."""
    if seg < 0:
        return 0.0
    da = math.hypot(px - sd.seg_a[seg, 0], py - sd.seg_a[seg, 1])
    db = math.hypot(px - sd.seg_b[seg, 0], py - sd.seg_b[seg, 1])
    return min(r, da) + min(r, db)


@numba.njit(cache=True)
def merge_accepts(seg_y, yx, yy, seg_z, zx, zy, r):
    """Whether light vertex y lies in the kernel's support around camera vertex z:
    on z's segment, closer than r."""
    if seg_y != seg_z:
        return False
    dx = yx - zx
    dy = yy - zy
    return dx * dx + dy * dy < r * r


@numba.njit(cache=True, inline="always")
def _bucket(cx, cy, mask):
    return ((cx * _HX) ^ (cy * _HY)) & mask


@numba.njit(cache=True)
def grid_arrays(n_max):
    """Work arrays of a grid of at most ``n_max`` vertices: (start [T+1], items [n_max],
    buckets [n_max]) with T the power of two ≥ n_max."""
    T = 1
    while T < max(n_max, 1):
        T *= 2
    return (np.zeros(T + 1, dtype=np.int64), np.zeros(n_max, dtype=np.int64),
            np.zeros(n_max, dtype=np.int64))


@numba.njit(cache=True)
def build_grid(LF, LI, nL, r, start, items, buckets):
    """Sort the smooth surface vertices y_v (v ≥ 1) of the light sub-paths
    (``LF[p, v]``, ``LI[p, v]``, p < len(nL)) into the grid of cell side 2r.

    ``items`` receives the vertex ids p · maxv + v bucket by bucket, ``start[b]`` …
    ``start[b+1]`` the range of bucket b.  Returns the number of vertices stored.
    """
    T = start.shape[0] - 1
    mask = T - 1
    maxv = LF.shape[1]
    cell = 2.0 * r
    start[:] = 0
    n = 0
    for p in range(nL.shape[0]):
        for v in range(1, nL[p]):
            if not mergeable(LI[p], v):
                continue
            b = _bucket(np.int64(math.floor(LF[p, v, F_PX] / cell)),
                        np.int64(math.floor(LF[p, v, F_PY] / cell)), mask)
            buckets[n] = b
            items[n] = p * maxv + v   # kept in order: the fill below reads it back
            start[b + 1] += 1
            n += 1
    for b in range(T):
        start[b + 1] += start[b]
    # counting sort, stable: a second array would be a copy; ids go to their bucket in order
    order = np.empty(n, dtype=np.int64)
    fill = np.empty(T, dtype=np.int64)   # not start[:T].copy(): start may be a borrowed view
    fill[:] = start[:T]
    for q in range(n):
        order[fill[buckets[q]]] = items[q]
        fill[buckets[q]] += 1
    items[:n] = order
    return n


@numba.njit(cache=True)
def grid_buckets(start, zx, zy, r, out):
    """The distinct buckets (≤ 4) of the cells that a disk of radius r around z
    overlaps; returns how many were written to ``out``."""
    T = start.shape[0] - 1
    mask = T - 1
    cell = 2.0 * r
    cx0 = np.int64(math.floor((zx - r) / cell))
    cy0 = np.int64(math.floor((zy - r) / cell))
    n = 0
    for dx in range(2):
        for dy in range(2):
            b = _bucket(cx0 + dx, cy0 + dy, mask)
            seen = False
            for q in range(n):
                if out[q] == b:
                    seen = True
            if not seen:
                out[n] = b
                n += 1
    return n
