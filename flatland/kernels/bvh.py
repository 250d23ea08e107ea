"""Bounding-volume hierarchy over the scene's segments, built by binned SAH.

Layout (flat arrays, node 0 is the root):

* ``node_min``, ``node_max`` [N, 2]: the node's axis-aligned box.
* ``node_left`` [N]: -1 for a leaf; an internal node's children are ``left`` and
  ``left + 1`` (siblings are stored side by side, so one index reaches both).
* ``node_start``, ``node_count`` [N]: the node's segments are
  ``prims[start : start + count]``.  This holds for internal nodes too (a subtree's
  segments are contiguous in ``prims``), but only a leaf is ever looped over.
* ``prims`` [S]: segment indices in leaf order.

Surface area heuristic in 2D.  By the Cauchy–Crofton formula the measure of the
lines that meet a convex set is proportional to its perimeter, so a random line that
meets a node's box B meets a child box B' with probability P(B') / P(B), where
P = 2 (w + h) is the perimeter.  A split into (L, R) is priced as

    C(L, R) = C_trav + (P(L) N_L + P(R) N_R) / P(B)

(segment tests cost 1, a box pair test costs C_trav), and the build takes the cheapest
split among the N_BINS - 1 bin boundaries of the centroid box on each axis.  C_trav
and P(B) are the same for every candidate, so only P(L) N_L + P(R) N_R is compared;
nodes of more than MAX_LEAF segments are always split, smaller ones never.

Boxes are padded by ``BOX_PAD`` times the largest coordinate magnitude.  The segment
test in ``geometry.py`` is decided by orientation signs, which can say "crossed" for a
ray that in exact arithmetic passes a hair (an ulp or so) outside the segment's end;
the slab test is made conservative for rays that do meet a box (see geometry.py), and
the padding extends that to rays passing within ~1e-12 of it, so watertightness at
joints is not undone by the hierarchy.

Order.  Nodes are numbered depth first (a split allocates the two children side by
side; the left subtree is built, and numbered, before the right one), so a subtree's
nodes, like its segments in ``prims``, are close together in memory.

Depth.  Traversal uses a fixed stack of ``STACK_SIZE`` entries, and its depth never
exceeds the tree's depth.  SAH is used down to depth ``SAH_MAX_DEPTH``; below that
(only reached by pathological inputs) nodes are split at the object median, which
halves the count, so the depth stays below SAH_MAX_DEPTH + log2(S / MAX_LEAF) + 1.
"""

import types
from typing import NamedTuple

import numba
import numpy as np

MAX_LEAF = 4          # at most this many segments in a leaf
N_BINS = 16           # SAH bins per axis
SAH_MAX_DEPTH = 32    # below this depth, split at the object median
STACK_SIZE = 64       # traversal stack entries (kernels/geometry.py)
BOX_PAD = 2.0 ** -40  # box padding relative to the largest |coordinate| (~9e-13)
#: a scene of at most this many segments builds its BVH with the same code uncompiled
#: (plain Python: ~1 ms for the Cornell box's 13 segments, ~30 ms at 128), so that a
#: first run does not spend ~2 s compiling the build; the result is the same, array for
#: array (IEEE double arithmetic either way, no fastmath)
PYTHON_BUILD_MAX = 128


class BVH(NamedTuple):
    node_min: np.ndarray    # [N, 2] float64
    node_max: np.ndarray    # [N, 2] float64
    node_left: np.ndarray   # [N] int64, -1 for a leaf, else children left, left + 1
    node_start: np.ndarray  # [N] int64, first index into prims
    node_count: np.ndarray  # [N] int64, number of segments under the node
    prims: np.ndarray       # [S] int64, segment indices in leaf order


def build_bvh(seg_a: np.ndarray, seg_b: np.ndarray) -> BVH:
    """Build the BVH of the segments ``[seg_a[i], seg_b[i]]`` (arrays [S, 2]).

    S = 0 gives a single empty leaf whose box is empty (min = +inf, max = -inf, the
    bounds of nothing), so every ray misses it.
    """
    seg_a = np.ascontiguousarray(seg_a, dtype=np.float64)
    seg_b = np.ascontiguousarray(seg_b, dtype=np.float64)
    if seg_a.ndim != 2 or seg_a.shape[1] != 2 or seg_a.shape != seg_b.shape:
        raise ValueError(f"seg_a and seg_b must both be [S, 2], "
                         f"got {seg_a.shape} and {seg_b.shape}")
    if not (np.isfinite(seg_a).all() and np.isfinite(seg_b).all()):
        raise ValueError("segment endpoints must be finite")
    out = (_build_python if seg_a.shape[0] <= PYTHON_BUILD_MAX else _build)(seg_a, seg_b)
    n_nodes, depth = int(out[6]), int(out[7])
    if depth >= STACK_SIZE:  # would take more than ~4e9 segments (see module docstring)
        raise ValueError(f"BVH depth {depth} exceeds the traversal stack ({STACK_SIZE})")
    # copies, so the arrays do not keep the over-allocated buffers alive
    return BVH(out[0][:n_nodes].copy(), out[1][:n_nodes].copy(), out[2][:n_nodes].copy(),
               out[3][:n_nodes].copy(), out[4][:n_nodes].copy(), out[5])


def _aligned_empty(shape, dtype, align=64):
    """An uninitialised C-contiguous array whose data starts on an ``align``-byte boundary."""
    dtype = np.dtype(dtype)
    nbytes = int(np.prod(shape)) * dtype.itemsize
    buf = np.empty(nbytes + align, dtype=np.uint8)
    off = (-buf.ctypes.data) % align
    return buf[off:off + nbytes].view(dtype).reshape(shape)


def leaf_segments(bvh: BVH, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """[S, 4] array of (a, b) of segment ``prims[i]``: the segments in leaf order.

    A leaf's segments are then contiguous, 32 bytes each, starting on a cache line
    boundary: testing a leaf reads one or two cache lines, instead of an index and
    two scattered end points per segment.
    """
    segs = _aligned_empty((len(bvh.prims), 4), np.float64)
    segs[:, 0:2] = seg_a[bvh.prims]
    segs[:, 2:4] = seg_b[bvh.prims]
    return segs


@numba.njit(cache=True)
def _bin_of(c, cmin, scale):
    """Bin k = floor((c - cmin) · scale), clamped to N_BINS - 1 (c = cmax lands on N_BINS)."""
    k = int((c - cmin) * scale)
    return k if k < N_BINS else N_BINS - 1


@numba.njit(cache=True)
def _stable_order(keys):
    """np.argsort(keys, kind="stable"), by a bottom-up merge sort.

    The same permutation (a stable sort's is unique), without compiling numba's
    general sorting machinery, which took a third of the build's compile time.
    """
    n = keys.shape[0]
    a = np.arange(n)
    b = np.empty(n, dtype=np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i = lo
            j = mid
            for q in range(lo, hi):
                if i < mid and (j >= hi or keys[a[i]] <= keys[a[j]]):
                    b[q] = a[i]
                    i += 1
                else:
                    b[q] = a[j]
                    j += 1
        a, b = b, a
        width *= 2
    return a


@numba.njit(cache=True)
def _build(seg_a, seg_b):
    """Top-down binned-SAH build with an explicit stack of pending nodes.

    Returns (node_min, node_max, node_left, node_start, node_count, prims, n_nodes,
    depth); the node arrays are over-allocated to 2S - 1 entries (a binary tree with
    non-empty leaves has at most that many) and valid up to n_nodes.
    """
    S = seg_a.shape[0]
    # per-segment box and centroid (a segment's midpoint is its box's centre)
    pmin = np.empty((S, 2))
    pmax = np.empty((S, 2))
    cen = np.empty((S, 2))
    mag = 0.0
    for i in range(S):
        for k in range(2):
            lo = min(seg_a[i, k], seg_b[i, k])
            hi = max(seg_a[i, k], seg_b[i, k])
            pmin[i, k] = lo
            pmax[i, k] = hi
            cen[i, k] = 0.5 * (lo + hi)
            mag = max(mag, abs(lo), abs(hi))
    pad = BOX_PAD * mag

    max_nodes = max(1, 2 * S - 1)
    node_min = np.empty((max_nodes, 2))
    node_max = np.empty((max_nodes, 2))
    node_left = np.full(max_nodes, -1, dtype=np.int64)
    node_start = np.zeros(max_nodes, dtype=np.int64)
    node_count = np.zeros(max_nodes, dtype=np.int64)
    prims = np.arange(S, dtype=np.int64)

    # bins: count and box per bin, and the sweep's prefix/suffix perimeters and counts
    bin_n = np.zeros(N_BINS, dtype=np.int64)
    bin_min = np.empty((N_BINS, 2))
    bin_max = np.empty((N_BINS, 2))
    right_p = np.empty(N_BINS)
    right_n = np.empty(N_BINS, dtype=np.int64)

    # pending nodes (node, depth); their [start, count] are already in node_start/count.
    # Depth-first, so at most one pending sibling per level: depth + 2 entries.
    cap = SAH_MAX_DEPTH + 64 + 2
    st_node = np.empty(cap, dtype=np.int64)
    st_depth = np.empty(cap, dtype=np.int64)
    sp = 1
    st_node[0] = 0
    st_depth[0] = 0
    node_start[0] = 0
    node_count[0] = S
    n_nodes = 1
    max_depth = 0

    while sp > 0:
        sp -= 1
        node = st_node[sp]
        depth = st_depth[sp]
        max_depth = max(max_depth, depth)
        start = node_start[node]
        count = node_count[node]
        end = start + count

        # node box and centroid box
        bx0 = np.inf
        by0 = np.inf
        bx1 = -np.inf
        by1 = -np.inf
        cx0 = np.inf
        cy0 = np.inf
        cx1 = -np.inf
        cy1 = -np.inf
        for i in range(start, end):
            p = prims[i]
            bx0 = min(bx0, pmin[p, 0])
            by0 = min(by0, pmin[p, 1])
            bx1 = max(bx1, pmax[p, 0])
            by1 = max(by1, pmax[p, 1])
            cx0 = min(cx0, cen[p, 0])
            cy0 = min(cy0, cen[p, 1])
            cx1 = max(cx1, cen[p, 0])
            cy1 = max(cy1, cen[p, 1])
        node_min[node, 0] = bx0 - pad
        node_min[node, 1] = by0 - pad
        node_max[node, 0] = bx1 + pad
        node_max[node, 1] = by1 + pad
        if count <= MAX_LEAF:
            continue  # a leaf (node_left is already -1)

        # choose the split: (axis, last bin of the left side), or a median split
        axis = -1
        split = -1
        ext_x = cx1 - cx0
        ext_y = cy1 - cy0
        if depth < SAH_MAX_DEPTH:
            best = np.inf
            for k in range(2):
                cmin = cx0 if k == 0 else cy0
                ext = ext_x if k == 0 else ext_y
                scale = N_BINS / ext if ext > 0.0 else np.inf
                if not scale < np.inf:
                    continue  # centroids (up to a subnormal spread) on a line across k
                for j in range(N_BINS):
                    bin_n[j] = 0
                    bin_min[j, 0] = np.inf
                    bin_min[j, 1] = np.inf
                    bin_max[j, 0] = -np.inf
                    bin_max[j, 1] = -np.inf
                for i in range(start, end):
                    p = prims[i]
                    j = _bin_of(cen[p, k], cmin, scale)
                    bin_n[j] += 1
                    bin_min[j, 0] = min(bin_min[j, 0], pmin[p, 0])
                    bin_min[j, 1] = min(bin_min[j, 1], pmin[p, 1])
                    bin_max[j, 0] = max(bin_max[j, 0], pmax[p, 0])
                    bin_max[j, 1] = max(bin_max[j, 1], pmax[p, 1])
                # suffix sweep: perimeter and count of bins j .. N_BINS-1
                x0 = np.inf
                y0 = np.inf
                x1 = -np.inf
                y1 = -np.inf
                n = 0
                for j in range(N_BINS - 1, 0, -1):
                    x0 = min(x0, bin_min[j, 0])
                    y0 = min(y0, bin_min[j, 1])
                    x1 = max(x1, bin_max[j, 0])
                    y1 = max(y1, bin_max[j, 1])
                    n += bin_n[j]
                    right_p[j] = 2.0 * ((x1 - x0) + (y1 - y0)) if n > 0 else 0.0
                    right_n[j] = n
                # prefix sweep; split after bin j: left = bins 0..j, right = j+1..
                x0 = np.inf
                y0 = np.inf
                x1 = -np.inf
                y1 = -np.inf
                n = 0
                for j in range(N_BINS - 1):
                    x0 = min(x0, bin_min[j, 0])
                    y0 = min(y0, bin_min[j, 1])
                    x1 = max(x1, bin_max[j, 0])
                    y1 = max(y1, bin_max[j, 1])
                    n += bin_n[j]
                    if n == 0 or right_n[j + 1] == 0:
                        continue
                    # C(L, R) · P(B), minus the constant C_trav · P(B)
                    cost = 2.0 * ((x1 - x0) + (y1 - y0)) * n + right_p[j + 1] * right_n[j + 1]
                    if cost < best:
                        best = cost
                        axis = k
                        split = j

        mid = start
        if axis >= 0:
            # partition prims[start:end] so that bins <= split come first
            cmin = cx0 if axis == 0 else cy0
            scale = N_BINS / (ext_x if axis == 0 else ext_y)
            i = start
            j = end - 1
            while i <= j:
                if _bin_of(cen[prims[i], axis], cmin, scale) <= split:
                    i += 1
                else:
                    tmp = prims[i]
                    prims[i] = prims[j]
                    prims[j] = tmp
                    j -= 1
            mid = i
        else:
            # object median along the longer centroid axis (deep nodes, or all
            # centroids in one point on both axes, where any halving will do)
            mid = start + count // 2
            if ext_x > 0.0 or ext_y > 0.0:
                k = 0 if ext_x >= ext_y else 1
                keys = np.empty(count)
                for i in range(count):
                    keys[i] = cen[prims[start + i], k]
                order = _stable_order(keys)
                sub = prims[start:end].copy()
                for i in range(count):
                    prims[start + i] = sub[order[i]]

        left = n_nodes
        n_nodes += 2
        node_left[node] = left
        node_start[left] = start
        node_count[left] = mid - start
        node_start[left + 1] = mid
        node_count[left + 1] = end - mid
        # push the right child first so the left subtree is built (and laid out) first
        st_node[sp] = left + 1
        st_depth[sp] = depth + 1
        st_node[sp + 1] = left
        st_depth[sp + 1] = depth + 1
        sp += 2

    return node_min, node_max, node_left, node_start, node_count, prims, n_nodes, max_depth


def _uncompiled(kernel, **callees):
    """The Python function behind a numba kernel, calling the Python functions behind
    the kernels named in ``callees`` (so that running it compiles nothing)."""
    f = kernel.py_func
    return types.FunctionType(f.__code__, {**f.__globals__, **callees}, f.__name__)


_build_python = _uncompiled(_build, _bin_of=_bin_of.py_func, _stable_order=_stable_order.py_func)
