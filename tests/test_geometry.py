"""Ray casting: the BVH against brute force, watertightness at joints, skips, visibility.

Scenes go through :func:`flatland.scene.compile_scene`, so the SceneData and its BVH
are the ones the renderers see.
"""

import time

import numba
import numpy as np
import pytest

from flatland.kernels.bvh import MAX_LEAF, PYTHON_BUILD_MAX, STACK_SIZE, build_bvh
from flatland.kernels.geometry import (hit_point, intersect, intersect_brute,
                                       intersect_brute_many, intersect_few, intersect_many,
                                       visible)
from flatland.scene import Camera, Material, PointLight, Scene, Shape, compile_scene


def make_scene(*shapes):
    """SceneData of the given shapes: Shape objects, or (points, closed) pairs."""
    shapes = [s if isinstance(s, Shape) else Shape(np.asarray(s[0], float), "w", closed=s[1])
              for s in shapes]
    return compile_scene(Scene(Camera(), {"w": Material("w")}, shapes, [PointLight((0, 0), 1.0)]))


@numba.njit
def cast(sd, orig, dirs, tmin, tmax, skip0, skip1, brute):
    """Serial loop over rays with per-call interval and skips (the batch kernels have none)."""
    n = orig.shape[0]
    t_out = np.empty(n)
    s_out = np.empty(n, dtype=np.int64)
    for i in range(n):
        if brute:
            t, s = intersect_brute(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1],
                                   tmin, tmax, skip0, skip1)
        else:
            t, s = intersect(sd, orig[i, 0], orig[i, 1], dirs[i, 0], dirs[i, 1],
                             tmin, tmax, skip0, skip1)
        t_out[i] = t
        s_out[i] = s
    return t_out, s_out


@numba.njit
def visible_many(sd, p, seg_p, q, seg_q):
    out = np.empty(p.shape[0], dtype=np.bool_)
    for i in range(p.shape[0]):
        out[i] = visible(sd, p[i, 0], p[i, 1], seg_p[i], q[i, 0], q[i, 1], seg_q[i])
    return out


def random_rays(rng, n, lo, hi, sd=None):
    """Origins uniform in the box [lo, hi]², directions of random angle and length, a
    tenth of them vertical, a tenth horizontal, a tenth diagonal (±1, ±1).

    With ``sd``, half of the vertical and horizontal rays start exactly on a BVH box
    plane or at a vertex's coordinate across their direction: the slab test's 0·inf
    case, and rays running exactly through vertices."""
    orig = rng.uniform(lo, hi, (n, 2))
    ang = rng.uniform(0, 2 * np.pi, n)
    length = np.exp(rng.uniform(-3, 3, n))
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1) * length[:, None]
    k = n // 10
    dirs[:k, 0] = 0.0                       # vertical
    dirs[k:2 * k, 1] = 0.0                  # horizontal
    dirs[2 * k:3 * k] = np.sign(rng.standard_normal((k, 2)))   # diagonal, exactly ±1
    if sd is not None:
        for axis, rows in ((0, slice(0, k // 2)), (1, slice(k, k + k // 2))):
            planes = np.concatenate([sd.bvh_min[:, axis], sd.bvh_max[:, axis],
                                     sd.seg_a[:, axis]])
            orig[rows, axis] = rng.choice(planes, rows.stop - rows.start)
    return orig, dirs


def assert_same_as_brute(sd, orig, dirs, tmin=0.0, tmax=np.inf):
    n = len(orig)
    t1, s1 = np.empty(n), np.empty(n, np.int64)
    t2, s2 = np.empty(n), np.empty(n, np.int64)
    intersect_many(sd, orig, dirs, tmin, tmax, t1, s1)
    intersect_brute_many(sd, orig, dirs, tmin, tmax, t2, s2)
    m = min(n, 1000)                                     # some of the rays on one thread
    t3, s3 = np.empty(m), np.empty(m, np.int64)
    intersect_few(sd, orig[:m], dirs[:m], tmin, tmax, t3, s3)
    assert np.array_equal(t3, t1[:m], equal_nan=True) and np.array_equal(s3, s1[:m])
    np.testing.assert_array_equal(t1, t2)
    # the segment can differ only where two segments are hit at exactly the same t
    differ = s1 != s2
    assert not differ.any() or np.isfinite(t1[differ]).all()
    assert differ.mean() < 1e-3, f"{differ.sum()} of {n} rays chose a different segment"
    assert ((s1 < 0) == np.isinf(t1)).all()
    return t1, s1


# ----------------------------------------------------------------------------------
# the hierarchy

def test_bvh_invariants():
    rng = np.random.default_rng(1)
    p = np.cumsum(rng.standard_normal((5001, 2)), axis=0)
    a, b = p[:-1], p[1:]
    bvh = build_bvh(a, b)
    S = len(a)
    n = len(bvh.node_left)
    assert sorted(bvh.prims) == list(range(S))
    leaf = bvh.node_left < 0
    assert bvh.node_count[leaf].max() <= MAX_LEAF and bvh.node_count[leaf].min() >= 1
    assert bvh.node_count[leaf].sum() == S
    assert bvh.node_count[0] == S and bvh.node_start[0] == 0
    inner = np.flatnonzero(~leaf)
    left = bvh.node_left[inner]
    assert (left > inner).all() and (left + 1 < n).all()
    # every node is the child of exactly one parent (or the root)
    children = np.concatenate([left, left + 1])
    assert sorted(children) == list(range(1, n))
    for kid in (left, left + 1):   # children inside their parent, ranges nested
        assert (bvh.node_min[kid] >= bvh.node_min[inner]).all()
        assert (bvh.node_max[kid] <= bvh.node_max[inner]).all()
    assert (bvh.node_count[left] + bvh.node_count[left + 1] == bvh.node_count[inner]).all()
    assert (bvh.node_start[left] == bvh.node_start[inner]).all()
    for node in np.flatnonzero(leaf):   # leaf boxes contain their segments
        seg = bvh.prims[bvh.node_start[node]:bvh.node_start[node] + bvh.node_count[node]]
        for e in (a[seg], b[seg]):
            assert (e >= bvh.node_min[node]).all() and (e <= bvh.node_max[node]).all()
    depth = np.zeros(n, int)
    for i in inner:
        depth[bvh.node_left[i]] = depth[bvh.node_left[i] + 1] = depth[i] + 1
    assert depth.max() < STACK_SIZE
    for arr in bvh:
        assert arr.flags.c_contiguous


def test_bvh_single_segment_and_empty():
    bvh = build_bvh(np.array([[0.0, 0.0]]), np.array([[1.0, 2.0]]))
    assert list(bvh.node_left) == [-1] and list(bvh.prims) == [0]
    assert list(bvh.node_count) == [1] and list(bvh.node_start) == [0]
    assert (bvh.node_min[0] <= [0, 0]).all() and (bvh.node_max[0] >= [1, 2]).all()
    empty = build_bvh(np.zeros((0, 2)), np.zeros((0, 2)))
    assert list(empty.node_left) == [-1] and list(empty.node_count) == [0]


def test_bvh_degenerate_centroids():
    """Segments crossing at one point (all centroids equal) still split down to leaves."""
    ang = np.linspace(0, np.pi, 40, endpoint=False)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    bvh = build_bvh(-u, u)
    assert bvh.node_count[bvh.node_left < 0].max() <= MAX_LEAF
    assert sorted(bvh.prims) == list(range(40))


def test_small_scenes_build_the_same_bvh_uncompiled():
    """Scenes of up to PYTHON_BUILD_MAX segments build their BVH in plain Python: the
    same arrays as the compiled build, also for collinear and coincident segments, over
    six orders of magnitude of scale."""
    from flatland.kernels import bvh as B
    rng = np.random.default_rng(5)
    for trial in range(120):
        S = int(rng.integers(0, PYTHON_BUILD_MAX + 1))
        a = rng.random((S, 2)) * 10.0 ** int(rng.integers(-6, 7))
        b = a + 0.05 * rng.standard_normal((S, 2))
        if trial % 3 == 1:
            a[:, 1] = b[:, 1] = 0.3
        if trial % 3 == 2 and S > 2:
            a[: S // 2], b[: S // 2] = a[0], b[0]
        py, nb = B._build_python(a, b), B._build(a, b)
        n = py[6]
        assert (py[6], py[7]) == (nb[6], nb[7])
        for x, y in zip(py[:5], nb[:5]):
            assert x.dtype == y.dtype and np.array_equal(x[:n], y[:n])
        assert py[5].dtype == nb[5].dtype and np.array_equal(py[5], nb[5])


def test_bvh_build_time_million_segments():
    x = np.linspace(0.0, 100.0, 10**6 + 1)
    p = np.stack([x, np.sin(7 * x)], axis=1)
    n = PYTHON_BUILD_MAX + 1     # compile / load the cache outside the timing
    build_bvh(p[:n], p[1:n + 1])
    t = time.perf_counter()
    bvh = build_bvh(p[:-1], p[1:])
    elapsed = time.perf_counter() - t
    assert len(bvh.prims) == 10**6
    assert elapsed < 5.0, f"building 10^6 segments took {elapsed:.2f} s"


# ----------------------------------------------------------------------------------
# BVH = brute force

def test_random_polylines_match_brute_force():
    rng = np.random.default_rng(2)
    shapes = []
    for _ in range(12):
        n = rng.integers(2, 60)
        start = rng.uniform(-5, 5, 2)
        shapes.append((start + np.cumsum(rng.normal(0, 0.4, (n, 2)), axis=0), False))
    sd = make_scene(*shapes)
    orig, dirs = random_rays(rng, 4000, -7, 7, sd)
    t, s = assert_same_as_brute(sd, orig, dirs)
    assert (s >= 0).mean() > 0.2   # the test is not vacuous
    # a finite interval
    assert_same_as_brute(sd, orig, dirs, tmin=0.3, tmax=2.0)


def test_closed_polygon_matches_brute_force_and_never_misses():
    rng = np.random.default_rng(3)
    n = 500
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(0.6, 1.0, n)
    sd = make_scene((np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1), True))
    rr = 0.4 * np.sqrt(rng.uniform(0, 1, 4000))
    phi = rng.uniform(0, 2 * np.pi, 4000)
    orig = np.stack([rr * np.cos(phi), rr * np.sin(phi)], axis=1)
    _, dirs = random_rays(rng, 4000, 0, 1)
    t, s = assert_same_as_brute(sd, orig, dirs)
    assert (s >= 0).all(), "a ray from inside a closed polygon escaped"


def test_wiggly_polyline_100k_matches_brute_force():
    rng = np.random.default_rng(4)
    x = np.linspace(-1, 1, 100_001)
    y = 0.2 * np.sin(40 * x) + 0.05 * np.sin(900 * x) + 1e-4 * rng.standard_normal(x.size)
    sd = make_scene((np.stack([x, y], axis=1), False))
    orig, dirs = random_rays(rng, 2000, -1.2, 1.2, sd)
    t, s = assert_same_as_brute(sd, orig, dirs)
    assert (s >= 0).mean() > 0.3


def test_batch_is_the_same_on_any_number_of_threads():
    rng = np.random.default_rng(12)
    sd = make_scene((np.cumsum(rng.normal(0, 0.3, (2000, 2)), axis=0), False))
    orig, dirs = random_rays(rng, 20000, -10, 10, sd)
    results = []
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(threads)
            t, s = np.empty(len(orig)), np.empty(len(orig), np.int64)
            intersect_many(sd, orig, dirs, 0.0, np.inf, t, s)
            results.append((t, s))
    finally:
        numba.set_num_threads(before)
    for t, s in results[1:]:
        np.testing.assert_array_equal(t, results[0][0])
        np.testing.assert_array_equal(s, results[0][1])


def test_misses_and_zero_direction():
    sd = make_scene(([[0, 0], [1, 0], [1, 1]], False))
    for args in [(5.0, 5.0, 1.0, 0.0), (5.0, 5.0, 0.0, 0.0), (0.5, -1.0, 0.0, -1.0),
                 (0.5, 0.5, 0.0, 0.0)]:
        assert intersect(sd, *args, 0.0, np.inf, -1, -1) == (np.inf, -1)
        assert intersect_brute(sd, *args, 0.0, np.inf, -1, -1) == (np.inf, -1)


def test_interval_is_open():
    """A vertical segment at x = 2 is hit at exactly t = 2 from the origin along +x."""
    sd = make_scene(([[2, -1], [2, 1]], False))
    assert intersect(sd, 0.0, 0.0, 1.0, 0.0, 0.0, np.inf, -1, -1) == (2.0, 0)
    assert intersect(sd, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, -1, -1) == (np.inf, -1)
    assert intersect(sd, 0.0, 0.0, 1.0, 0.0, 2.0, np.inf, -1, -1) == (np.inf, -1)
    assert intersect(sd, 0.0, 0.0, 0.5, 0.0, 0.0, np.inf, -1, -1) == (4.0, 0)  # t in |d|
    assert intersect(sd, 0.0, 0.0, -1.0, 0.0, 0.0, np.inf, -1, -1) == (np.inf, -1)  # behind
    assert hit_point(sd, 0, 0.0, 0.0, 0.5, 0.0, 4.0) == (2.0, 0.0)


def test_single_segment_scene():
    sd = make_scene(([[0, 0], [1, 1]], False))
    assert len(sd.bvh_left) == 1
    t, s = intersect(sd, 1.0, 0.0, -1.0, 1.0, 0.0, np.inf, -1, -1)
    assert s == 0 and t == pytest.approx(0.5)
    assert intersect(sd, 1.0, 0.0, 1.0, 1.0, 0.0, np.inf, -1, -1) == (np.inf, -1)
    assert intersect(sd, 1.0, 0.0, -1.0, 1.0, 0.0, np.inf, 0, -1) == (np.inf, -1)
    rng = np.random.default_rng(5)
    orig, dirs = random_rays(rng, 500, -1, 2, sd)
    assert_same_as_brute(sd, orig, dirs)


# ----------------------------------------------------------------------------------
# watertightness

def polygon_rays(verts, centre, rng):
    """Rays from the centre (and from points near it) exactly through each vertex, and
    through points 1 to 3 ulps and 1e-15 to 1e-12 (relative) away from each vertex."""
    origins, targets = [], []
    spread = 0.05 * np.abs(verts - centre).max()   # the origins stay well inside
    for o in [centre] + [centre + rng.uniform(-spread, spread, 2) for _ in range(3)]:
        for v in verts:
            near = [v]
            for axis in (0, 1):
                for sgn in (1, -1):
                    for k in (1, 2, 3):
                        w = v.copy()
                        w[axis] += sgn * k * np.spacing(v[axis])
                        near.append(w)
            scale = np.abs(v).max()
            for eps in (1e-15, 1e-13, 1e-12):
                for step in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1)):
                    near.append(v + eps * scale * np.array(step))
            origins.extend([o] * len(near))
            targets.extend(near)
    orig = np.array(origins, float)
    return orig, np.array(targets, float) - orig


def assert_never_escapes(sd, orig, dirs):
    for brute in (False, True):
        t, s = cast(sd, orig, dirs, 0.0, np.inf, -1, -1, brute)
        escaped = np.flatnonzero(s < 0)
        assert escaped.size == 0, (
            f"{escaped.size} rays escaped (brute={brute}), e.g. o={orig[escaped[0]]}, "
            f"d={dirs[escaped[0]]}")
    t1, _ = cast(sd, orig, dirs, 0.0, np.inf, -1, -1, False)
    np.testing.assert_array_equal(t1, t)


@pytest.mark.parametrize("scale", [1.0, 1e-6, 1e6])
def test_regular_heptagon_is_watertight(scale):
    ang = 2 * np.pi * np.arange(7) / 7 + 0.3
    verts = scale * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    sd = make_scene((verts, True))
    rng = np.random.default_rng(6)
    orig, dirs = polygon_rays(verts, np.zeros(2), rng)
    # the polygon is convex: a ray through a vertex hits one of its two segments there
    t, s = cast(sd, orig[:1], dirs[:1], 0.0, np.inf, -1, -1, False)
    assert s[0] in (6, 0) and t[0] == pytest.approx(1.0)
    assert_never_escapes(sd, orig, dirs)


def test_random_star_polygons_are_watertight():
    rng = np.random.default_rng(7)
    for trial in range(30):
        n = int(rng.integers(5, 200))
        # angular gaps below 2π·1.8/n ≤ 130°, radii in [0.3, 1]: the polygon contains
        # the disc of radius 0.3 cos(65°) > 0.12 around the centre, and the rays start
        # within 0.05·√2 of it
        ang = 2 * np.pi * (np.arange(n) + rng.uniform(0, 0.8, n)) / n
        r = rng.uniform(0.3, 1.0, n)
        centre = rng.uniform(-3, 3, 2)
        verts = centre + np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
        sd = make_scene((verts, True))
        orig, dirs = polygon_rays(verts, centre, rng)
        assert_never_escapes(sd, orig, dirs)


def test_axis_aligned_vertices_are_watertight():
    """A diamond with its vertices on the axes: rays along ±x and ±y go exactly through
    the vertices with a zero direction component (slab planes through the origin, 0·inf),
    and the vertices are the corners of the leaves' boxes."""
    diamond = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    square = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    # a many-sided version, so that the vertices are shared between leaves
    k = np.arange(64)
    octo = np.stack([np.round(np.cos(k * np.pi / 32), 3), np.round(np.sin(k * np.pi / 32), 3)], 1)
    for verts in (diamond, square, octo):
        sd = make_scene((verts, True))
        orig = np.zeros((len(verts), 2))
        assert_never_escapes(sd, orig, verts - orig)
        rng = np.random.default_rng(8)
        o2, d2 = polygon_rays(verts, np.zeros(2), rng)
        assert_never_escapes(sd, o2, d2)


def test_rays_through_polyline_joints_hit_one_side():
    """An open zig-zag: rays that cross it exactly at a joint always hit it there.

    The neighbours of a joint v are v + (±0.05, ∓0.1)-ish; they lie on opposite sides of
    a ray d through v iff |d_x| < d_y / 2, so the rays come from below within that cone
    (outside it a ray only grazes the joint, and may rightly miss)."""
    x = np.linspace(-1, 1, 41)
    y = np.where(np.arange(41) % 2 == 0, 0.0, 0.1)
    verts = np.stack([x, y], axis=1)
    sd = make_scene((verts, False))
    rng = np.random.default_rng(9)
    joints = verts[rng.integers(1, 40, 3000)]
    h = rng.uniform(0.5, 2.0, 3000)
    dirs = np.stack([rng.uniform(-0.45, 0.45, 3000) * h, h], axis=1)
    orig = joints - dirs
    for brute in (False, True):
        t, s = cast(sd, orig, dirs, 0.0, np.inf, -1, -1, brute)
        assert (s >= 0).all()
        np.testing.assert_allclose(t, 1.0, rtol=1e-12)


# ----------------------------------------------------------------------------------
# skips and visibility

def test_skip_arguments():
    # three parallel walls at x = 1, 2, 3, one segment each
    sd = make_scene(([[1, -1], [1, 1]], False), ([[2, -1], [2, 1]], False),
                    ([[3, -1], [3, 1]], False))
    ray = (0.0, 0.0, 1.0, 0.0, 0.0, np.inf)
    assert intersect(sd, *ray, -1, -1) == (1.0, 0)
    assert intersect(sd, *ray, 0, -1) == (2.0, 1)
    assert intersect(sd, *ray, -1, 0) == (2.0, 1)
    assert intersect(sd, *ray, 0, 1) == (3.0, 2)
    assert intersect(sd, *ray, 1, 0) == (3.0, 2)
    assert intersect(sd, *ray, 1, -1) == (1.0, 0)
    assert intersect_brute(sd, *ray, 0, 1) == (3.0, 2)
    # many random skips agree with brute force
    rng = np.random.default_rng(10)
    big = make_scene((np.cumsum(rng.normal(0, 0.3, (300, 2)), axis=0), False))
    orig, dirs = random_rays(rng, 300, -3, 3, big)
    for skip0, skip1 in [(5, -1), (-1, 17), (3, 4), (100, 101)]:
        t1, s1 = cast(big, orig, dirs, 0.0, np.inf, skip0, skip1, False)
        t2, s2 = cast(big, orig, dirs, 0.0, np.inf, skip0, skip1, True)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(s1, s2)
        assert not np.isin(s1, [k for k in (skip0, skip1) if k >= 0]).any()


def test_visible():
    # a wall from (0, -1) to (0, 1), a floor from (-3, -2) to (3, -2)
    sd = make_scene(([[0, -1], [0, 1]], False), ([[-3, -2], [3, -2]], False))
    wall, floor = 0, 1
    cases = [
        ((-1, 0), -1, (1, 0), -1, False),         # through the wall
        ((-1, 0), -1, (1, 3), -1, True),          # passes above its end
        ((-1, 0), -1, (-1, 5), -1, True),         # beside it
        ((-1, -1.5), -1, (1, -1.5), -1, True),    # below its end
        ((-2, -2), floor, (2, -2), floor, True),  # along the floor, on the floor
        ((-2, -2), floor, (2, 0.5), -1, False),   # from the floor through the wall
        ((-2, -2), floor, (0, 0.5), wall, True),  # from the floor to a point on the wall
        ((0, 0.5), wall, (0, 1.0), wall, True),   # along the wall itself
        ((-1, 0.5), -1, (0, -1), wall, True),     # to the wall's end point, on the wall
        ((-1, 0.5), -1, (0, 0), -1, True),        # to a point of the wall, not skipped:
    ]                                             # hit at t = 1, outside the open segment
    for p, sp, q, sq, expected in cases:
        assert visible(sd, float(p[0]), float(p[1]), sp, float(q[0]), float(q[1]), sq) \
            == expected, (p, sp, q, sq)
        assert visible(sd, float(q[0]), float(q[1]), sq, float(p[0]), float(p[1]), sp) \
            == expected, (q, sq, p, sp)
    # q at the joint of a polyline, on one of its two segments: the other one touches
    # q too (t = 1) and must not block; a line through the joint is blocked by it
    corner = make_scene(([[1, 1], [0, 0], [1, -1]], False))
    assert visible(corner, -1.0, 0.0, -1, 0.0, 0.0, 0)
    assert visible(corner, -1.0, 0.0, -1, 0.0, 0.0, 1)
    assert not visible(corner, -1.0, 0.0, -1, 2.0, 0.0, -1)
    assert not visible(corner, 2.0, 0.0, -1, -1.0, 0.0, -1)


def test_visible_matches_intersect_on_random_pairs():
    rng = np.random.default_rng(11)
    sd = make_scene((np.cumsum(rng.normal(0, 0.5, (200, 2)), axis=0), False))
    p = rng.uniform(-5, 5, (2000, 2))
    q = rng.uniform(-5, 5, (2000, 2))
    none = np.full(2000, -1)
    vis = visible_many(sd, p, none, q, none)
    t, _ = cast(sd, p, q - p, 0.0, 1.0, -1, -1, True)
    # blocked iff brute force finds a hit strictly inside (away from the margins)
    inside = (t > 1e-6) & (t < 1 - 1e-6)
    assert not (vis & inside).any()
    assert (vis | np.isfinite(t)).all()
    assert 0.05 < vis.mean() < 0.95
