"""Ray casting against the scene's segments: closest hit and visibility.

A ray is ``o + t·d`` for t in the open interval (tmin, tmax); d need not be a unit
vector, so t is measured in units of |d|.  Everything is float64 and compiled without
fastmath: the watertightness argument below relies on IEEE arithmetic computing the
same expression the same way every time.

Watertight segment test.  With the 2D cross product ``cross(u, v) = u_x v_y − u_y v_x``,
the orientation of a point p with respect to the ray's line is

    D(p) = cross(d, p − o)        (> 0: p on the left of the ray, ≤ 0: on the right).

The line crosses segment [a, b] iff ``(D(a) > 0) != (D(b) > 0)``: zero counts as the
right side, so a vertex on the line belongs to exactly one side.  D depends on the
vertex only, so the two segments that share a vertex at a polyline joint see the
same number for it, bit for bit; a line through the joint therefore crosses exactly
one of them when they lie on opposite sides of it, and cannot slip between them.  A
segment parallel to the ray (D(a) = D(b), collinear included) is never crossed.

Given a crossing, the crossing point is ``a + s (b − a)`` with barycentric weight
``s = D(a) / (D(a) − D(b))`` in [0, 1] (the denominator never vanishes, as the signs
differ), and interpolating the projections ``T(p) = d · (p − o)`` gives

    t = (D(a) T(b) − D(b) T(a)) / ((D(a) − D(b)) · |d|²),

which equals cross(a − o, b − a) / cross(d, b − a) and is symmetric in a and b.

BVH traversal (see kernels/bvh.py for the layout): slab test on the node boxes,
ordered (nearer child first, the farther one pushed with its entry distance and
skipped on pop once a closer hit is known), with a fixed stack of STACK_SIZE entries
kept in the kernel's own stack frame (no heap allocation per ray).
"""

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .bvh import STACK_SIZE

# Slab test safety factor: the far distance is enlarged by 2γ₃, γₙ = nε/(1 − nε),
# ε = 2⁻⁵³, which makes the computed test never reject a box that the ray meets in
# exact arithmetic (Ize, "Robust BVH ray traversal", JCGT 2013).
_EPS = 2.0 ** -53
ROBUST = 2.0 * (3 * _EPS) / (1.0 - 3 * _EPS)

# visible(): parametric margins at the two ends of the connection p → q (t ∈ (0, 1))
VIS_T_LO = 1e-9
VIS_T_HI = 1.0 - 1e-9


@intrinsic
def _stack_int64(typingctx):
    """Pointer to STACK_SIZE int64 in the calling function's stack frame.

    The alloca goes into the function's entry block (``cgutils.alloca_once``), so it
    happens once per call, not once per loop iteration, and costs nothing: a
    traversal stack without the heap allocation that ``np.empty`` would do per ray.
    """
    def codegen(context, builder, sig, args):
        return cgutils.alloca_once(builder, ir.IntType(64), size=STACK_SIZE)
    return types.CPointer(types.int64)(), codegen


@intrinsic
def _stack_float64(typingctx):
    """Pointer to STACK_SIZE float64 in the calling function's stack frame."""
    def codegen(context, builder, sig, args):
        return cgutils.alloca_once(builder, ir.DoubleType(), size=STACK_SIZE)
    return types.CPointer(types.float64)(), codegen


@numba.njit(cache=True, inline='always')
def ray_segment(ax, ay, bx, by, ox, oy, dx, dy, dd):
    """t where the line o + t·d crosses segment [a, b], or +inf if it does not.

    D(p) = cross(d, p − o), T(p) = d · (p − o), dd = |d|²:
    crossed iff (D(a) > 0) != (D(b) > 0), then
    t = (D(a) T(b) − D(b) T(a)) / ((D(a) − D(b)) · dd).
    The caller checks t against its interval (t may be negative).
    """
    pax = ax - ox
    pay = ay - oy
    pbx = bx - ox
    pby = by - oy
    da = dx * pay - dy * pax
    db = dx * pby - dy * pbx
    if (da > 0.0) == (db > 0.0):
        return np.inf
    ta = dx * pax + dy * pay
    tb = dx * pbx + dy * pby
    return (da * tb - db * ta) / ((da - db) * dd)


@numba.njit(cache=True, inline='always')
def _inv(x):
    """1/x, with 1/0 = +inf (numba would raise; see the slab test for why +inf works)."""
    return 1.0 / x if x != 0.0 else np.inf


@numba.njit(cache=True, inline='always')
def intersect(sd, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """Closest hit of the ray o + t·d, tmin < t < tmax, through the BVH of ``sd``.

    Segments ``skip0`` and ``skip1`` are ignored (-1 = none), e.g. the surface the ray
    leaves from.  Returns (t, segment), or (inf, -1) on a miss.  The per-segment test
    is :func:`ray_segment`, so the result equals :func:`intersect_brute`'s (up to the
    choice among segments hit at exactly the same t).

    Slab test: for axis k the ray is inside the box's slab for t between
    (near_k − o_k) / d_k and (far_k − o_k) / d_k, where near/far are the box's min/max
    planes if d_k ≥ 0, else max/min; the box is entered at
    t₀ = max(tmin, slab entries) and left at t₁ = min(t_best, slab exits), and it is
    hit iff t₀ ≤ t₁ (1 + 2γ₃) and t₀ < ∞.  With d_k = 0 the reciprocal is +inf: an
    origin strictly outside the slab gives ±inf for both planes (a miss), one
    strictly inside gives −inf/+inf (no constraint), and one exactly on a plane gives
    0·inf = NaN for that plane, which the comparisons ignore (they are written so that
    a NaN never replaces the running bound), leaving the other plane to decide.

    Performance notes.  Inlined into the caller (``inline='always'``): a call would
    pass the whole SceneData, ~200 machine words, per ray.  Arrays are read as
    ``sd.field[i]`` rather than bound to locals: a local array held across the loops
    costs an atomic incref/decref pair per array per call, while a temporary used
    within one basic block has its pair removed by numba's reference-count pruning.
    """
    dd = dx * dx + dy * dy
    idx = _inv(dx)
    idy = _inv(dy)
    flip_x = idx < 0.0   # near plane is the box's max on this axis
    flip_y = idy < 0.0
    stack_node = numba.carray(_stack_int64(), STACK_SIZE)
    stack_t = numba.carray(_stack_float64(), STACK_SIZE)
    best_t = tmax
    best_seg = -1

    if _box_entry(sd, 0, ox, oy, idx, idy, flip_x, flip_y, tmin, best_t) == np.inf:
        return np.inf, -1
    node = 0
    sp = 0
    while True:
        left = sd.bvh_left[node]
        if left < 0:
            start = sd.bvh_start[node]
            for i in range(start, start + sd.bvh_count[node]):
                s = sd.bvh_prims[i]
                t = ray_segment(sd.seg_a[s, 0], sd.seg_a[s, 1], sd.seg_b[s, 0], sd.seg_b[s, 1],
                                ox, oy, dx, dy, dd)
                if t > tmin and t < best_t and s != skip0 and s != skip1:
                    best_t = t
                    best_seg = s
        else:
            t_l = _box_entry(sd, left, ox, oy, idx, idy, flip_x, flip_y, tmin, best_t)
            t_r = _box_entry(sd, left + 1, ox, oy, idx, idy, flip_x, flip_y, tmin, best_t)
            # nearer child first.  Written as selects and an unconditional store, not
            # branches: which child is nearer, and whether it is hit, is a coin toss
            # per level, and mispredicted branches were most of a level's cost.
            swap = t_r < t_l
            near = left + 1 if swap else left
            t_near = t_r if swap else t_l
            t_far = t_l if swap else t_r
            stack_node[sp] = (2 * left + 1) - near
            stack_t[sp] = t_far
            sp += t_far < np.inf   # keep the far child only if it is hit
            if t_near < np.inf:
                node = near
                continue
        # pop the nearest pending node that can still hold a closer hit
        node = -1
        limit = best_t + abs(best_t) * ROBUST
        while sp > 0:
            sp -= 1
            if stack_t[sp] <= limit:
                node = stack_node[sp]
                break
        if node < 0:
            break
    if best_seg < 0:
        return np.inf, -1
    return best_t, best_seg


@numba.njit(cache=True, inline='always')
def _box_entry(sd, n, ox, oy, idx, idy, flip_x, flip_y, t_lo, t_hi):
    """Entry distance of the ray into node n's box within [t_lo, t_hi], +inf if missed.

    See :func:`intersect` for the slab formulas and the NaN handling.
    """
    tx0 = (sd.bvh_min[n, 0] - ox) * idx
    tx1 = (sd.bvh_max[n, 0] - ox) * idx
    ty0 = (sd.bvh_min[n, 1] - oy) * idy
    ty1 = (sd.bvh_max[n, 1] - oy) * idy
    if flip_x:
        tx0, tx1 = tx1, tx0
    if flip_y:
        ty0, ty1 = ty1, ty0
    t0 = t_lo
    t1 = t_hi
    # "if x > t0: t0 = x": a NaN x compares false and leaves t0 alone
    if tx0 > t0:
        t0 = tx0
    if ty0 > t0:
        t0 = ty0
    if tx1 < t1:
        t1 = tx1
    if ty1 < t1:
        t1 = ty1
    # enlarge the far end by 2γ₃ relative (t1 = −inf gives NaN here: a miss, as it should)
    t1 = t1 + abs(t1) * ROBUST
    if t0 <= t1 and t0 < np.inf:
        return t0
    return np.inf


@numba.njit(cache=True, inline='always')
def intersect_brute(sd, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """Closest hit like :func:`intersect`, by testing every segment (the baseline)."""
    dd = dx * dx + dy * dy
    best_t = tmax
    best_seg = -1
    for s in range(sd.seg_a.shape[0]):
        t = ray_segment(sd.seg_a[s, 0], sd.seg_a[s, 1], sd.seg_b[s, 0], sd.seg_b[s, 1],
                        ox, oy, dx, dy, dd)
        if t > tmin and t < best_t and s != skip0 and s != skip1:
            best_t = t
            best_seg = s
    if best_seg < 0:
        return np.inf, -1
    return best_t, best_seg


@numba.njit(cache=True)
def visible(sd, px, py, seg_p, qx, qy, seg_q):
    """True iff no segment other than seg_p and seg_q crosses the open segment p–q.

    Casts o = p, d = q − p, so t ∈ (0, 1) is the open segment, narrowed to
    (VIS_T_LO, VIS_T_HI) = (1e-9, 1 − 1e-9).  Skipping seg_p and seg_q (-1 = none,
    e.g. a point light) removes the surfaces p and q lie on; the margins, relative to
    |q − p| because d is not normalised, remove what the skips cannot: rounding in p
    and q, and the neighbouring segment when p or q sits at (or within ~1e-9 |q − p|
    of) a polyline joint.
    """
    t, _ = intersect(sd, px, py, qx - px, qy - py, VIS_T_LO, VIS_T_HI, seg_p, seg_q)
    return t == np.inf


@numba.njit(cache=True)
def hit_point(sd, seg, ox, oy, dx, dy, t):
    """The point o + t·d (``sd`` and ``seg`` are unused, kept for a uniform call)."""
    return ox + t * dx, oy + t * dy


@numba.njit(cache=True, parallel=True)
def intersect_many(sd, orig, dirs, tmin, tmax, t_out, seg_out):
    """Closest hits of rays orig[i] + t·dirs[i] (arrays [R, 2]) into t_out, seg_out."""
    for i in numba.prange(orig.shape[0]):
        t, s = intersect(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1], tmin, tmax, -1, -1)
        t_out[i] = t
        seg_out[i] = s


@numba.njit(cache=True, parallel=True)
def intersect_brute_many(sd, orig, dirs, tmin, tmax, t_out, seg_out):
    """:func:`intersect_many` with :func:`intersect_brute`."""
    for i in numba.prange(orig.shape[0]):
        t, s = intersect_brute(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1], tmin, tmax,
                               -1, -1)
        t_out[i] = t
        seg_out[i] = s
