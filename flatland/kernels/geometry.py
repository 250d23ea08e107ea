"""Ray casting against the scene's segments: closest hit and visibility.

A ray is ``o + t·d`` for t in the open interval (tmin, tmax); d need not be a unit
vector, so t is measured in units of |d|.  Everything is float64 and compiled without
fastmath: the watertightness argument below relies on IEEE arithmetic evaluating the
same expression the same way every time.

Watertight segment test.  With the 2D cross product ``cross(u, v) = u_x v_y − u_y v_x``,
the side of a point p with respect to the ray's line is the sign of

    D(p) = cross(d, p − o)        (> 0: p on the left of the ray, ≤ 0: on the right).

The line crosses segment [a, b] iff ``(D(a) > 0) != (D(b) > 0)``: zero counts as the
right side, so a vertex on the line belongs to exactly one side.  D depends on the
vertex only, so the two segments that share a vertex at a polyline joint see the same
number for it, bit for bit; a line through the joint therefore crosses exactly one of
them when they lie on opposite sides of it, and cannot slip between them.  A segment
parallel to the ray (D(a) = D(b), collinear included) is never crossed.

Given a crossing, the crossing point is ``a + s (b − a)`` with barycentric weight
``s = D(a) / (D(a) − D(b))`` in [0, 1] (the denominator cannot vanish: the signs
differ), and interpolating the projections ``T(p) = d · (p − o)`` gives

    t = (D(a) T(b) − D(b) T(a)) / ((D(a) − D(b)) · |d|²),

which equals cross(a − o, b − a) / cross(d, b − a), is symmetric in a and b, and,
being a convex combination of T(a) and T(b), stays (up to rounding) within the
segment's extent along the ray.

BVH traversal (layout in kernels/bvh.py): a slab test on the node boxes, ordered (the
nearer child first; the farther one is pushed with its entry distance and skipped on
pop once a closer hit is known), with a fixed stack of STACK_SIZE entries in the
kernel's own stack frame.  Leaves read their segments from ``bvh_segs``, a copy of
the end points in leaf order (bvh.leaf_segments): a leaf is one or two contiguous
cache lines, where the index ``bvh_prims[i]`` and the scattered ``seg_a[s]``,
``seg_b[s]`` were three dependent loads per segment (the index is read only for a
closer hit).  :func:`visible` has its own any-hit traversal (:func:`_occluded`):
same boxes, order and per-segment test, and it stops at the first blocker.

How the kernels stay fast under numba (measured; see flatland/bench/raycast.py):

* :func:`intersect` is inlined into its caller and only takes the data pointers out of
  the SceneData (or a SceneRef, kernels/nrt.py); the traversal sees them as
  ``numba.carray`` views, which carry no reference count.  Passing the 30-array SceneData through a call costs ~200 machine
  words per ray, and array variables that live across loops cost an atomic
  incref/decref pair per array per call whenever numba's reference-count pruning gives
  up — which it does, or not, depending on the shape of the caller's code.
* The traversal stack is an ``alloca`` (no heap allocation per ray).
* The rare "closer than the best hit so far" branch is marked unlikely (see
  :func:`_unlikely`); without the mark the brute-force loop ran at half gcc's speed.
* The grandchildren's boxes are prefetched one level ahead: beyond ~10⁴ segments the
  hierarchy outgrows the fast caches and a ray's cost is mostly waiting for memory.
"""

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

from .bvh import STACK_SIZE
from .nrt import SceneRef, scene_tuple

# Slab test safety: γₙ = nε/(1 − nε), ε = 2⁻⁵³.  Ize ("Robust BVH ray traversal", JCGT
# 2013) shows that enlarging the far distance by 2γ₃ makes the computed test accept
# every box the ray meets in exact arithmetic.  We fold the factor into the far-plane
# reciprocal, which costs two more roundings, hence 2γ₅.  (Scaling a reciprocal
# enlarges far distances t ≥ 0, the ones that matter for tmin ≥ 0.)
_EPS = 2.0 ** -53
_GAMMA5 = 5 * _EPS / (1 - 5 * _EPS)
FAR_SCALE = 1.0 + 2.0 * _GAMMA5
ROBUST = 2.0 * _GAMMA5          # the same enlargement for the current best distance

# visible(): parametric margins at the two ends of the connection p → q (t ∈ (0, 1))
VIS_T_LO = 1e-9
VIS_T_HI = 1.0 - 1e-9

# the SceneData arrays the ray caster reads, and their element types
_GEOMETRY_FIELDS = (("bvh_min", types.float64, 2), ("bvh_max", types.float64, 2),
                    ("bvh_left", types.int64, 1), ("bvh_start", types.int64, 1),
                    ("bvh_count", types.int64, 1), ("bvh_prims", types.int64, 1),
                    ("bvh_segs", types.float64, 2), ("seg_a", types.float64, 2),
                    ("seg_b", types.float64, 2))
(G_MIN, G_MAX, G_LEFT, G_START, G_COUNT, G_PRIMS, G_SEGS, G_SEG_A, G_SEG_B, G_N_NODES,
 G_N_SEG) = range(len(_GEOMETRY_FIELDS) + 2)
_ROW = 16  # bytes per row of an [N, 2] float64 array (C-contiguous)


# ----------------------------------------------------------------------------------
# low-level helpers (intrinsics)

@intrinsic
def _geometry_pointers(typingctx, sd):
    """(data address of each _GEOMETRY_FIELDS array..., number of nodes, number of segments).

    Reads the addresses out of the SceneData value without creating array references,
    so no reference counting happens, whatever the caller's code looks like.
    """
    tt = sd.tuple_type if isinstance(sd, SceneRef) else sd
    index = {}
    for name, dtype, ndim in _GEOMETRY_FIELDS:
        i = tt.fields.index(name)
        ty = tt.types[i]
        if not (isinstance(ty, types.Array) and ty.dtype == dtype and ty.ndim == ndim
                and ty.layout == "C"):
            raise TypingError(f"SceneData.{name} must be a C-contiguous {ndim}D {dtype} array, "
                              f"got {ty}")
        index[name] = i
    ret = types.UniTuple(types.intp, len(_GEOMETRY_FIELDS) + 2)

    def codegen(context, builder, sig, args):
        _, value = scene_tuple(context, builder, sig.args[0], args[0])

        def array(name):
            i = index[name]
            return context.make_array(tt.types[i])(context, builder,
                                                   builder.extract_value(value, i))
        out = [builder.ptrtoint(array(name).data, cgutils.intp_t)
               for name, _, _ in _GEOMETRY_FIELDS]
        out.append(builder.extract_value(array("bvh_left").shape, 0))
        out.append(builder.extract_value(array("seg_a").shape, 0))
        return context.make_tuple(builder, sig.return_type, out)
    return ret(sd), codegen


@intrinsic
def _f64_ptr(typingctx, addr):
    """The address as a float64 pointer (for numba.carray)."""
    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))
    return types.CPointer(types.float64)(types.intp), codegen


@intrinsic
def _i64_ptr(typingctx, addr):
    """The address as an int64 pointer (for numba.carray)."""
    def codegen(context, builder, sig, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.IntType(64)))
    return types.CPointer(types.int64)(types.intp), codegen


@intrinsic
def _prefetch(typingctx, addr):
    """Hint the cache line at ``addr`` into the caches (llvm.prefetch; never faults)."""
    def codegen(context, builder, sig, args):
        i8p = ir.PointerType(ir.IntType(8))
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
            "llvm.prefetch.p0")
        # read, maximal temporal locality, data cache
        builder.call(fn, [builder.inttoptr(args[0], i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()
    return types.void(types.intp), codegen


@intrinsic
def _unlikely(typingctx, cond):
    """``cond``, marked as rarely true for LLVM (llvm.expect, like C's __builtin_expect).

    Used on "this segment is closer than the best hit so far", which is rarely true.
    Unmarked, LLVM turns the update of the best hit into selects, which makes the
    best distance a loop-carried dependency (~10 cycles per segment: brute force ran
    at half the speed of the same loop compiled by gcc); marked, it stays a branch.
    """
    def codegen(context, builder, sig, args):
        i1 = ir.IntType(1)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(i1, [i1, i1]),
                                            "llvm.expect.i1")
        return builder.call(fn, [args[0], ir.Constant(i1, 0)])
    return types.boolean(types.boolean), codegen


@intrinsic
def _stack_int64(typingctx):
    """Pointer to STACK_SIZE int64 in the calling function's stack frame.

    ``cgutils.alloca_once`` puts the alloca in the function's entry block, so it is
    made once per call, not once per loop iteration, and costs nothing.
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


# ----------------------------------------------------------------------------------
# the per-segment and per-box tests

@numba.njit(cache=True, inline="always", error_model="numpy")
def ray_segment(ax, ay, bx, by, ox, oy, dx, dy, dd):
    """t where the line o + t·d crosses segment [a, b], or +inf if it does not.

    D(p) = cross(d, p − o), T(p) = d · (p − o), dd = |d|²:
    crossed iff (D(a) > 0) != (D(b) > 0), then
    t = (D(a) T(b) − D(b) T(a)) / ((D(a) − D(b)) · dd).
    The caller checks t against its interval (t may be negative).  This is the one
    place that intersects a ray with a segment; every caster here uses it.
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


@numba.njit(cache=True, inline="always", error_model="numpy")
def _box_entry(lox, loy, hix, hiy, ox, oy, idx, idy, idx_far, idy_far, flip_x, flip_y,
               t_lo, t_hi):
    """Entry distance of the ray into the box [lo, hi] within [t_lo, t_hi], +inf if missed.

    Slab test: on axis k the ray is inside the slab for t between
    (near_k − o_k) / d_k and (far_k − o_k) / d_k, near/far being lo/hi if d_k ≥ 0 and
    hi/lo otherwise (``flip``).  The box is entered at t₀ = max(t_lo, entries) and
    left at t₁ = min(t_hi, exits), exits computed with the enlarged reciprocals
    ``id_far = FAR_SCALE / d``; it is hit iff t₀ ≤ t₁ and t₀ < ∞.

    d_k = 0 (reciprocal +inf): an origin strictly outside the slab gives +inf or −inf
    for both planes (a miss), one strictly inside gives −inf/+inf (no constraint), and
    one exactly on a plane gives 0·inf = NaN for that plane.  ``if x > t0: t0 = x`` is
    false for a NaN, so a NaN never replaces the running bound and the other plane
    decides — right for a closed box.
    """
    if flip_x:
        lox, hix = hix, lox
    if flip_y:
        loy, hiy = hiy, loy
    tx0 = (lox - ox) * idx
    tx1 = (hix - ox) * idx_far
    ty0 = (loy - oy) * idy
    ty1 = (hiy - oy) * idy_far
    t0 = t_lo
    t1 = t_hi
    if tx0 > t0:
        t0 = tx0
    if ty0 > t0:
        t0 = ty0
    if tx1 < t1:
        t1 = tx1
    if ty1 < t1:
        t1 = ty1
    if t0 <= t1 and t0 < np.inf:
        return t0
    return np.inf


@numba.njit(cache=True, inline="always")
def _inv(x):
    """1/x, with 1/0 = +inf (see _box_entry for why +inf works for either sign of zero)."""
    return 1.0 / x if x != 0.0 else np.inf


# ----------------------------------------------------------------------------------
# closest hit

@numba.njit(cache=True, inline="always")
def intersect(sd, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """Closest hit of the ray o + t·d, tmin < t < tmax, through the BVH of ``sd``.

    Segments ``skip0`` and ``skip1`` are ignored (-1 = none), e.g. the surface the ray
    leaves from.  Returns (t, segment), or (inf, -1) on a miss.  The per-segment test
    is :func:`ray_segment`, so the result equals :func:`intersect_brute`'s, up to the
    choice among segments hit at exactly the same t.  A zero direction hits nothing.
    The BVH must come from :func:`flatland.kernels.bvh.build_bvh`, which keeps its depth
    below STACK_SIZE (the traversal stack is not bounds-checked).
    """
    return _intersect(_geometry_pointers(sd), ox, oy, dx, dy, tmin, tmax, skip0, skip1)


@numba.njit(cache=True, error_model="numpy")
def _intersect(g, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """:func:`intersect` on the arrays whose addresses ``g`` holds (_geometry_pointers)."""
    n_nodes = g[G_N_NODES]
    n_seg = g[G_N_SEG]
    bvh_min = numba.carray(_f64_ptr(g[G_MIN]), (n_nodes, 2))
    bvh_max = numba.carray(_f64_ptr(g[G_MAX]), (n_nodes, 2))
    bvh_left = numba.carray(_i64_ptr(g[G_LEFT]), n_nodes)
    bvh_start = numba.carray(_i64_ptr(g[G_START]), n_nodes)
    bvh_count = numba.carray(_i64_ptr(g[G_COUNT]), n_nodes)
    bvh_prims = numba.carray(_i64_ptr(g[G_PRIMS]), n_seg)
    segs = numba.carray(_f64_ptr(g[G_SEGS]), (n_seg, 4))

    dd = dx * dx + dy * dy
    idx = _inv(dx)
    idy = _inv(dy)
    idx_far = idx * FAR_SCALE
    idy_far = idy * FAR_SCALE
    flip_x = idx < 0.0   # the near plane is the box's max on this axis
    flip_y = idy < 0.0
    stack_node = numba.carray(_stack_int64(), STACK_SIZE)
    stack_t = numba.carray(_stack_float64(), STACK_SIZE)
    best_t = tmax
    best_seg = -1
    t_hi = best_t + abs(best_t) * ROBUST   # boxes entered beyond this are culled

    # The root's box is not tested: its children's boxes cull just as well, and rays
    # mostly start inside the scene.  `left` is the current node's first child (-1 for
    # a leaf); it is read one level early, while the parent tests the node's box, so
    # that descending costs one dependent memory access per level, not two.
    node = 0
    left = bvh_left[0]
    sp = 0
    while True:
        if left < 0:
            start = bvh_start[node]
            for i in range(start, start + bvh_count[node]):
                t = ray_segment(segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3],
                                ox, oy, dx, dy, dd)
                if _unlikely(t < best_t):
                    s = bvh_prims[i]
                    if t > tmin and s != skip0 and s != skip1:
                        best_t = t
                        best_seg = s
            t_hi = best_t + abs(best_t) * ROBUST
        else:
            right = left + 1
            left_left = bvh_left[left]
            right_left = bvh_left[right]
            # the grandchildren's boxes, for the next level (a leaf's -1 gives an
            # address just before the arrays: prefetching it is harmless)
            _prefetch(g[G_MIN] + _ROW * left_left)
            _prefetch(g[G_MAX] + _ROW * left_left)
            _prefetch(g[G_MIN] + _ROW * right_left)
            _prefetch(g[G_MAX] + _ROW * right_left)
            _prefetch(g[G_LEFT] + 8 * left_left)
            _prefetch(g[G_LEFT] + 8 * right_left)
            t_l = _box_entry(bvh_min[left, 0], bvh_min[left, 1], bvh_max[left, 0],
                             bvh_max[left, 1], ox, oy, idx, idy, idx_far, idy_far,
                             flip_x, flip_y, tmin, t_hi)
            t_r = _box_entry(bvh_min[right, 0], bvh_min[right, 1], bvh_max[right, 0],
                             bvh_max[right, 1], ox, oy, idx, idy, idx_far, idy_far,
                             flip_x, flip_y, tmin, t_hi)
            # Branches, not selects: written branch-free this was slower, as correctly
            # predicted branches let the CPU start on the next level early.
            if t_l <= t_r:
                if t_l < np.inf:
                    if t_r < np.inf:
                        stack_node[sp] = right
                        stack_t[sp] = t_r
                        sp += 1
                    node = left
                    left = left_left
                    continue
            else:  # t_r < t_l, so the right child is hit
                if t_l < np.inf:
                    stack_node[sp] = left
                    stack_t[sp] = t_l
                    sp += 1
                node = right
                left = right_left
                continue
        # pop the nearest pending node that can still hold a closer hit
        node = -1
        while sp > 0:
            sp -= 1
            if stack_t[sp] <= t_hi:
                node = stack_node[sp]
                break
        if node < 0:
            break
        left = bvh_left[node]
    if best_seg < 0:
        return np.inf, -1
    return best_t, best_seg


@numba.njit(cache=True, error_model="numpy")
def _occluded(g, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """Whether a segment other than skip0 and skip1 is hit at some t, tmin < t < tmax.

    Any-hit traversal for :func:`visible`: the boxes, the order (nearer child first)
    and the per-segment test (:func:`ray_segment`) of :func:`_intersect`, so it is
    true exactly when :func:`_intersect` would find a hit, but it stops at the first
    blocker and, as no closer hit is looked for, keeps no distances on its stack.
    """
    n_nodes = g[G_N_NODES]
    n_seg = g[G_N_SEG]
    bvh_min = numba.carray(_f64_ptr(g[G_MIN]), (n_nodes, 2))
    bvh_max = numba.carray(_f64_ptr(g[G_MAX]), (n_nodes, 2))
    bvh_left = numba.carray(_i64_ptr(g[G_LEFT]), n_nodes)
    bvh_start = numba.carray(_i64_ptr(g[G_START]), n_nodes)
    bvh_count = numba.carray(_i64_ptr(g[G_COUNT]), n_nodes)
    bvh_prims = numba.carray(_i64_ptr(g[G_PRIMS]), n_seg)
    segs = numba.carray(_f64_ptr(g[G_SEGS]), (n_seg, 4))

    dd = dx * dx + dy * dy
    idx = _inv(dx)
    idy = _inv(dy)
    idx_far = idx * FAR_SCALE
    idy_far = idy * FAR_SCALE
    flip_x = idx < 0.0
    flip_y = idy < 0.0
    stack_node = numba.carray(_stack_int64(), STACK_SIZE)
    t_hi = tmax + abs(tmax) * ROBUST
    node = 0
    left = bvh_left[0]
    sp = 0
    while True:
        if left < 0:
            start = bvh_start[node]
            for i in range(start, start + bvh_count[node]):
                t = ray_segment(segs[i, 0], segs[i, 1], segs[i, 2], segs[i, 3],
                                ox, oy, dx, dy, dd)
                if t < tmax and t > tmin:
                    s = bvh_prims[i]
                    if s != skip0 and s != skip1:
                        return True
        else:
            right = left + 1
            left_left = bvh_left[left]
            right_left = bvh_left[right]
            _prefetch(g[G_MIN] + _ROW * left_left)
            _prefetch(g[G_MAX] + _ROW * left_left)
            _prefetch(g[G_MIN] + _ROW * right_left)
            _prefetch(g[G_MAX] + _ROW * right_left)
            _prefetch(g[G_LEFT] + 8 * left_left)
            _prefetch(g[G_LEFT] + 8 * right_left)
            t_l = _box_entry(bvh_min[left, 0], bvh_min[left, 1], bvh_max[left, 0],
                             bvh_max[left, 1], ox, oy, idx, idy, idx_far, idy_far,
                             flip_x, flip_y, tmin, t_hi)
            t_r = _box_entry(bvh_min[right, 0], bvh_min[right, 1], bvh_max[right, 0],
                             bvh_max[right, 1], ox, oy, idx, idy, idx_far, idy_far,
                             flip_x, flip_y, tmin, t_hi)
            # the nearer child first: where there is a blocker, the nearer box tends
            # to hold it
            if t_l <= t_r:
                if t_l < np.inf:
                    if t_r < np.inf:
                        stack_node[sp] = right
                        sp += 1
                    node = left
                    left = left_left
                    continue
            else:
                if t_l < np.inf:
                    stack_node[sp] = left
                    sp += 1
                node = right
                left = right_left
                continue
        if sp == 0:
            return False
        sp -= 1
        node = stack_node[sp]
        left = bvh_left[node]


@numba.njit(cache=True, inline="always")
def intersect_brute(sd, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """Closest hit like :func:`intersect`, by testing every segment (the baseline)."""
    return _intersect_brute(_geometry_pointers(sd), ox, oy, dx, dy, tmin, tmax, skip0, skip1)


@numba.njit(cache=True, error_model="numpy")
def _intersect_brute(g, ox, oy, dx, dy, tmin, tmax, skip0, skip1):
    """:func:`intersect_brute` on the arrays whose addresses ``g`` holds."""
    n_seg = g[G_N_SEG]
    seg_a = numba.carray(_f64_ptr(g[G_SEG_A]), (n_seg, 2))
    seg_b = numba.carray(_f64_ptr(g[G_SEG_B]), (n_seg, 2))
    dd = dx * dx + dy * dy
    best_t = tmax
    best_seg = -1
    for s in range(n_seg):
        t = ray_segment(seg_a[s, 0], seg_a[s, 1], seg_b[s, 0], seg_b[s, 1], ox, oy, dx, dy, dd)
        if _unlikely(t < best_t):
            if t > tmin and s != skip0 and s != skip1:
                best_t = t
                best_seg = s
    if best_seg < 0:
        return np.inf, -1
    return best_t, best_seg


# ----------------------------------------------------------------------------------
# visibility and hit points

@numba.njit(cache=True, inline="always")
def visible(sd, px, py, seg_p, qx, qy, seg_q):
    """True iff no segment other than seg_p and seg_q crosses the open segment p–q.

    Casts o = p, d = q − p, so t ∈ (0, 1) is the open segment, narrowed to
    (VIS_T_LO, VIS_T_HI) = (1e-9, 1 − 1e-9).  Skipping seg_p and seg_q (-1 = none,
    e.g. a point light) removes the surfaces p and q lie on; the margins, relative to
    |q − p| since d is not normalised, remove what skipping cannot: rounding in p and
    q, and the neighbouring segment when p or q sits at (or within ~1e-9 |q − p| of)
    a polyline joint, where the neighbour is hit at t ≈ 0 or t ≈ 1.  Any-hit
    traversal (:func:`_occluded`): the answer is the closest-hit cast's, found sooner.
    """
    return not _occluded(_geometry_pointers(sd), px, py, qx - px, qy - py, VIS_T_LO, VIS_T_HI,
                         seg_p, seg_q)


@numba.njit(cache=True, inline="always")
def hit_point(sd, seg, ox, oy, dx, dy, t):
    """The point o + t·d (``sd`` and ``seg`` are unused; the signature is kept uniform)."""
    return ox + t * dx, oy + t * dy


# ----------------------------------------------------------------------------------
# batches

@numba.njit(cache=True, parallel=True)
def intersect_many(sd, orig, dirs, tmin, tmax, t_out, seg_out):
    """Closest hits of the rays orig[i] + t·dirs[i] (arrays [R, 2]) into t_out, seg_out.

    Threads: numba's, as set by ``numba.set_num_threads``.
    """
    for i in numba.prange(orig.shape[0]):
        t, s = intersect(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1], tmin, tmax,
                         np.int64(-1), np.int64(-1))
        t_out[i] = t
        seg_out[i] = s


@numba.njit(cache=True)
def intersect_few(sd, orig, dirs, tmin, tmax, t_out, seg_out):
    """:func:`intersect_many` on the calling thread, for a few rays (a pixel's cone): right
    after a parallel render, waking numba's threads for them cost ~4 ms, the rays ~0.01 ms."""
    for i in range(orig.shape[0]):
        t, s = intersect(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1], tmin, tmax,
                         np.int64(-1), np.int64(-1))
        t_out[i] = t
        seg_out[i] = s


@numba.njit(cache=True, parallel=True)
def intersect_brute_many(sd, orig, dirs, tmin, tmax, t_out, seg_out):
    """:func:`intersect_many` by :func:`intersect_brute`."""
    for i in numba.prange(orig.shape[0]):
        t, s = intersect_brute(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1], tmin, tmax,
                               np.int64(-1), np.int64(-1))
        t_out[i] = t
        seg_out[i] = s
