"""Exact references for short paths: nested composite Gauss–Legendre quadrature.

What is computed
----------------
For a pinhole camera at ``c`` the value of pixel ``j`` is the mean radiance arriving
through it (docs/conventions.md, "Camera and pixels")::

    I_j = (1/Δu) ∫_{u_j}^{u_j+Δu} L(c ← ω(u)) du,      ω(u) = normalize(d + u r).

(This is the measurement ∫ W_e L cos θ dθ with W_e = 1/(Δu cos³θ): since u = tan θ,
du = dθ / cos²θ.)  :func:`quadrature_image` returns the part carried by paths with
exactly ``k`` edges, ``x_0`` on a light and ``x_k = c``, i.e. the measurement
contribution f_j(x̄) integrated over x_0 … x_{k−2} (arc length on the segments) and over
x_{k−1} (parameterised by u).  Written as a recursion on the outgoing radiance
``R_n(x, s)`` of a surface point ``x`` toward its side ``s`` (+1 front, −1 back), carried
by light that has travelled ``n`` edges before reaching ``x``::

    R_0(x, s) = Le(x, s)                                    emission, W·m⁻¹·rad⁻¹
    R_n(x, s) = ρ(x)/2 · Σ_segments ∫ V(x,y) cos⁺_s θ_x |cos θ_y| / ‖x−y‖
                                       · R_{n−1}(y, side of y facing x) dℓ(y)
              + [n = 1] ρ(x)/2 · Σ_point lights I cos⁺_s θ_x / ‖x−p‖ · V(x, p)

``cos⁺_s θ_x`` is the cosine at ``x`` toward ``y`` when ``y`` lies on side ``s`` of x's
segment and 0 otherwise: a two-sided Lambertian surface (f = ρ/2, rad⁻¹) reflects but
never transmits.  ``G = V cos cos / r`` has units m⁻¹ and dℓ units m, so every term is a
radiance.  A point light gives irradiance E = I |cos θ| / r and has no cosine of its
own.  Along the camera ray, each mirror hit (a Dirac delta in direction) is one path
vertex: it multiplies by the reflectance ρ_s and the ray goes on.  With ``m`` mirror
vertices before the first diffuse hit ``x``, the ray carries ``ρ_s^m · R_{k−1−m}(x, s)``,
``s`` being the side of x that faces the incoming ray.

How it is integrated
--------------------
Everything is plain numpy with its own ray casting and visibility tests; nothing of the
Monte Carlo renderers is used.

* Visibility is exact, not sampled.  In 2D the set of points visible from ``x`` on a
  segment changes only where a ray from ``x`` passes through a *vertex* (an endpoint or
  a crossing of two segments).  Each integral over a segment ``y ∈ τ`` is therefore cut
  at the projections from ``x`` of all vertices; inside a piece V is constant, so it is
  tested once, at the piece's midpoint, with a brute-force segment–segment test.
* The kernel cos cos / r is nearly singular when ``x`` is close to ``τ`` (corners of a
  room): the pieces are graded geometrically (ratio 2) toward the point of ``τ``
  nearest to ``x``, so that no panel is longer than its distance to ``x``.
* Each piece gets ``nodes`` Gauss–Legendre nodes.  Between breakpoints the integrands
  are analytic, so the rule converges exponentially rather than at the O(h) rate a
  visibility jump inside a panel would allow.
* ``R_1`` (direct lighting) is needed at the inner vertices of length-3 paths.  It
  depends only on the point and the side, so it is precomputed once per segment at
  Chebyshev points (2·``nodes`` per piece) and interpolated (barycentric formula).  Its
  pieces are cut where a line through two vertices (point lights included) crosses the
  segment: exactly the places where direct lighting has shadow edges (point lights)
  or penumbra kinks (segment lights), so each piece is analytic.  Analytic is not
  enough: R_1 is a sum of terms like I h / (s² + h²) (a point light at height h) or
  sin θ(x, v) (a lamp's or an occluder's end v), whose singularities lie off the real
  axis at the complex "foot" t_v ± i δ_v of every vertex v at distance δ_v from the
  segment.  A lamp 1e-5 from a wall of length 1 makes R_1 vary on a scale 1e-5, which
  24 Chebyshev points on a piece of length 0.25 cannot see.  So the pieces are
  bisected until none is longer than its distance to such a foot (or to another
  segment that an end of this one comes close to): a geometric grading of ratio 2
  toward it, as for the inner integrals.  Each piece is then checked against R_1
  evaluated directly between its Chebyshev nodes, and bisected further where the
  interpolant misses (see :class:`_DirectTable`); the miss that remains goes into the
  error estimate.  The inner integrals over R_1 are cut at the table's pieces, and
  the camera's at the graded pieces too (R_1 and R_2 vary as fast there).
* The outer integral over ``u`` is cut at every direction in which the camera sees a
  vertex or one of those breakpoints, directly or through up to ``k − 1`` mirror
  reflections (images of the points in the mirror lines); each piece is split into
  ``panels`` equal panels of ``nodes`` nodes.

Point lights seen by the camera
------------------------------
A pinhole that sees a point light, directly (k = 1) or through k − 1 mirrors, receives a
Dirac delta of radiance; that single deterministic path puts I (1 + u_p²) / (r Δu)
(times the mirror reflectances) into the one pixel containing u_p.  Seen directly, this
is what the light-tracing connection (s = 1, t = 1) estimates; a path tracer that only
finds emitters by hitting them (s = 0) cannot see it.  Seen through mirrors
(L_point S⁺ E) no technique can sample it at all — every connection would touch a
delta — so ``unsampleable=False`` leaves it out, to compare with a renderer.  See
:func:`_point_lights_seen`.

Scope
-----
Pinhole camera; segments of material type ``diffuse`` (possibly emitting, on the sides
given by ``emission_side``) and ``mirror`` (two-sided, reflectance ρ_s); point lights;
path lengths ``1 ≤ k ≤ 3``.  Mirrors are followed only along the camera ray.  A mirror
that a reflecting diffuse vertex inside the path can see (light → mirror → diffuse →
camera, a caustic path) is not integrated: :class:`~flatland.errors.SceneError` is
raised when that situation arises (this needs k = 3).  Thin-lens cameras,
``dielectric`` and ``glossy`` materials, emitting mirrors and ``k > 3`` raise
:class:`SceneError` too (it is a ``ValueError``): they are refused, never approximated.

Node counts, cost and accuracy
------------------------------
Defaults ``nodes=12``, ``panels=4``: per pixel, each smooth piece of the u range gets
4 panels × 12 nodes; each inner integral gets 12 nodes on every piece between
breakpoints (typically 10–60 pieces per segment, most of them the geometric grading
near corners); the R_1 table holds 24 Chebyshev points per piece (~2 log₂(ℓ/δ)
pieces more per lamp or vertex at a distance δ ≪ ℓ from a segment of length ℓ).  For the scenes of
:mod:`flatland.reference.scenes` (12 pixels, ≤ 3 segments) every image with k ≤ 3
takes < 0.1 s; a 9-segment room with 16 pixels takes ~3 s at k = 3 (mostly the
interpolation of R_1).  All rules converge exponentially in ``nodes``: in a non-convex
furnace room the error is 6e-5 at ``nodes=4``, 6e-8 at 8, 1e-11 at 12 and 1e-15 at 16
(relative); the test scenes agree with closed forms to 1e-15 … 1e-11 relative.
:func:`quadrature_image_with_error` returns, with the image, the change when ``nodes``
is halved, plus (k = 3) the R_1 table's remaining interpolation miss and a 1e-12
relative floor for rounding: a conservative bound, typically 1e-12 … 1e-5 relative.
Halving ``nodes`` cannot reveal a feature that neither rule resolves (a lamp 1e-6
from a wall, on a table piece of length 0.25, is missed alike by 12 and by 24
Chebyshev points, and by any check between them): that is why the pieces are graded
by geometry, the check being only a safety net.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..errors import SceneError
from ..scene import Scene

MAX_LENGTH = 3

# Relative tolerance on segment parameters (t ∈ [0, 1]) for breakpoints and tests.
_TTOL = 1e-10
# Upper bound on array elements per vectorised chunk (memory, not accuracy).
_CHUNK = 1_500_000
# Bisections of one piece of the R_1 table at most, when its interpolant misses.
_MAX_SPLITS = 20
# … of which at most this many in a row that do not halve the miss.
_STALL = 3


def _cross(p, q):
    """z component of the 2D cross product, broadcast over leading axes."""
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def _dot(p, q):
    return p[..., 0] * q[..., 0] + p[..., 1] * q[..., 1]


def _gauss_legendre(q: int):
    """Gauss–Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(q)
    return 0.5 * (x + 1.0), 0.5 * w


def _chebyshev(D: int):
    """Chebyshev points of the first kind on [−1, 1] and their barycentric weights."""
    j = np.arange(D)
    theta = (2 * j + 1) * np.pi / (2 * D)
    return np.cos(theta), (-1.0) ** j * np.sin(theta)


class _Geometry:
    """The scene flattened to arrays, with the visibility-event vertices and breakpoints."""

    def __init__(self, scene: Scene, panels: int):
        if scene.camera.type != "pinhole":
            raise SceneError("camera", f"the quadrature reference supports only a pinhole "
                                       f"camera, got {scene.camera.type!r}")
        a, b, mirror, albedo, refl, lef, leb, names = [], [], [], [], [], [], [], []
        for i, shape in enumerate(scene.shapes):
            sa, sb = shape.segments()
            for j, mname in enumerate(shape.materials):
                mat = scene.materials[mname]
                where = f"{shape.name or f'shapes[{i}]'}, segment {j}"
                if mat.type not in ("diffuse", "mirror"):
                    raise SceneError(where, f"material {mname!r} is {mat.type!r}: the quadrature "
                                            "reference handles only diffuse and mirror surfaces")
                if mat.type == "mirror" and mat.emission > 0:
                    raise SceneError(where, f"material {mname!r} is an emitting mirror, which the "
                                            "quadrature reference does not support")
                is_mirror = mat.type == "mirror"
                a.append(sa[j])
                b.append(sb[j])
                names.append(where)
                mirror.append(is_mirror)
                albedo.append(0.0 if is_mirror else mat.albedo)
                refl.append(mat.reflectance if is_mirror else 0.0)
                lef.append(mat.emission if mat.emission_side in ("both", "front") else 0.0)
                leb.append(mat.emission if mat.emission_side in ("both", "back") else 0.0)
        self.a = np.array(a, float)
        self.b = np.array(b, float)
        self.e = self.b - self.a
        self.length = np.hypot(self.e[:, 0], self.e[:, 1])
        # front normal: the edge direction turned clockwise, n = (e_y, −e_x)/|e|
        self.n = np.stack([self.e[:, 1], -self.e[:, 0]], axis=1) / self.length[:, None]
        self.mirror = np.array(mirror, bool)
        self.albedo = np.array(albedo, float)
        self.reflectance = np.array(refl, float)
        self.le_front = np.array(lef, float)
        self.le_back = np.array(leb, float)
        self.names = names
        self.S = len(self.a)
        lights = [l for l in scene.lights if l.intensity > 0]
        self.light_pos = np.array([l.position for l in lights], float).reshape(-1, 2)
        self.light_I = np.array([l.intensity for l in lights], float)

        lo, hi = scene.bounds()
        self.scale = max(float(np.hypot(*(hi - lo))), 1e-300)
        self.eps = 1e-9 * self.scale          # ray offset (absolute length)

        # Occluder vertices: endpoints and crossings of segments.  Visibility from a point
        # changes only on rays through these.
        verts = [self.a, self.b]
        for i in range(self.S):
            for j in range(i + 1, self.S):
                p = self._crossing(i, j)
                if p is not None:
                    verts.append(p[None])
        self.vertices = np.unique(np.concatenate(verts), axis=0)
        # Event vertices: the occluder vertices and the point lights.  Direct lighting on a
        # segment is analytic between the places where lines through two event vertices
        # cross it (shadow edges, penumbra kinks, where an emitter's line is crossed).
        events = np.unique(np.concatenate([self.vertices, self.light_pos]), axis=0)
        self.breaks = [self._fixed_breaks(t, events, panels) for t in range(self.S)]
        # Where R_1 varies rapidly: near the foot of an event vertex (a lamp's end, a
        # point light, an occluder's corner) at a small distance from the segment, and
        # near an end of the segment that comes close to another segment.  On every
        # reflecting diffuse segment the fixed pieces are graded toward those places.
        self.graded = [self._graded_breaks(t, events) if not self.mirror[t] and
                       self.albedo[t] > 0 else self.breaks[t] for t in range(self.S)]

    def _crossing(self, i, j):
        den = _cross(self.e[i], self.e[j])
        if abs(den) <= 1e-14 * self.length[i] * self.length[j]:
            return None
        ab = self.a[j] - self.a[i]
        s = _cross(ab, self.e[j]) / den
        t = _cross(ab, self.e[i]) / den
        if _TTOL < s < 1 - _TTOL and _TTOL < t < 1 - _TTOL:
            return self.a[i] + s * self.e[i]
        return None

    def _fixed_breaks(self, tau, events, panels):
        a, e = self.a[tau], self.e[tau]
        ts = [np.linspace(0.0, 1.0, panels + 1)]
        i, j = np.triu_indices(len(events), k=1)
        p, w = events[i], events[j] - events[i]
        den = _cross(e, w)
        ok = np.abs(den) > 1e-12 * self.length[tau] * np.hypot(w[:, 0], w[:, 1])
        t = _cross(p[ok] - a, w[ok]) / den[ok]
        ts.append(t[(t > _TTOL) & (t < 1 - _TTOL)])
        t = np.unique(np.concatenate(ts))
        keep = np.concatenate([[True], np.diff(t) > 1e-9])   # merge near-duplicates
        t = t[keep]
        t[-1] = 1.0
        return t

    def near_features(self, tau, events):
        """(t_f, δ_f) [F, 2]: places on segment ``tau`` (parameter t_f) that a vertex or
        another segment approaches to the distance δ_f (in units of the segment's
        length, 0 < δ_f).  Direct lighting has complex singularities at t_f ± i δ_f
        (e.g. E = I h / (s² + h²) under a point light at height h, sin θ(x, v) for a
        lamp's or a shadow's end v), so a piece of the segment is resolved by a
        polynomial only if it is no longer than its distance to them.  An end of the
        segment close to another segment σ adds one: R_1 there is smooth, but R_2 (the
        kernel 1/‖x − y‖ toward σ) varies on that scale.  Things touching the segment
        (δ = 0: a shared corner, a crossing) make no singularity off the real axis
        and are left out."""
        a, e, ell = self.a[tau], self.e[tau], self.length[tau]
        tiny = 1e-12 * self.scale
        # vertices and point lights: their nearest point on τ
        t = np.clip(_dot(events - a, e) / ell**2, 0.0, 1.0)
        dist = np.hypot(*(events - (a + t[:, None] * e)).T)
        feats = [np.stack([t, dist], axis=1)[dist > tiny]]
        # the ends of τ: their distance to every other segment
        for t_end in (0.0, 1.0):
            p = a + t_end * e
            s = np.clip(_dot(p - self.a, self.e) / self.length**2, 0.0, 1.0)
            dist = np.hypot(*(p - (self.a + s[:, None] * self.e)).T)
            ok = (dist > tiny) & (np.arange(self.S) != tau)
            feats.append(np.stack([np.full(ok.sum(), t_end), dist[ok]], axis=1))
        f = np.concatenate(feats)
        f[:, 1] /= ell
        return f

    def _graded_breaks(self, tau, events):
        """The fixed breakpoints of ``tau``, with every piece bisected until it is no
        longer than its distance to each near feature (:meth:`near_features`): a
        geometric grading (ratio ≈ 2) toward the foot of a lamp or vertex close to the
        segment, as the inner integrals grade toward the point nearest to x."""
        return _refine(self.breaks[tau], self.near_features(tau, events))

    def reflect_points(self, mirror, p):
        """Mirror images of points ``p`` [..., 2] in the line of segment ``mirror``."""
        n = self.n[mirror]
        return p - 2.0 * _dot(p - self.a[mirror], n)[..., None] * n


def _refine(edges, feats, ratio=1.0):
    """Bisect the pieces of ``edges`` (sorted, in [0, 1]) until each piece is at most
    ``ratio`` times its distance to every feature (t_f, δ_f): the distance from the
    point t_f + i δ_f of the complex plane to the piece."""
    edges = np.asarray(edges, float)
    if len(feats) == 0:
        return edges
    tf, df = feats[:, 0], feats[:, 1]
    lo, hi = edges[:-1], edges[1:]
    done_lo, done_hi = [], []
    for _ in range(64):
        gap = np.maximum(0.0, np.maximum(lo[:, None] - tf, tf - hi[:, None]))
        dist = np.hypot(df, gap).min(axis=1)
        bad = (hi - lo > ratio * dist) & (hi - lo > 1e-14)
        done_lo.append(lo[~bad])
        done_hi.append(hi[~bad])
        if not bad.any():
            break
        mid = 0.5 * (lo[bad] + hi[bad])
        lo, hi = np.concatenate([lo[bad], mid]), np.concatenate([mid, hi[bad]])
    else:
        done_lo.append(lo)
    out = np.unique(np.concatenate(done_lo + [[1.0]]))
    return out


# ----------------------------------------------------------------------------- geometry

def _cast(geo: _Geometry, origin, direction, exclude):
    """First hit of rays o + t·d (t > eps) on any segment other than ``exclude``.

    Returns (segment index or −1, distance t).  Brute force over all segments.
    """
    N = len(origin)
    seg = np.full(N, -1, dtype=np.int64)
    best = np.full(N, np.inf)
    for j in range(geo.S):
        den = _cross(direction, geo.e[j])
        ao = geo.a[j] - origin
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross(ao, geo.e[j]) / den
            s = _cross(ao, direction) / den
        ok = (den != 0) & (t > geo.eps) & (s >= 0) & (s <= 1) & (exclude != j) & (t < best)
        best = np.where(ok, t, best)
        seg = np.where(ok, j, seg)
    return seg, best


def _blocked(geo: _Geometry, p, q, ex1, ex2):
    """True where some segment other than ``ex1``/``ex2`` crosses the open segment p→q."""
    d = q - p
    out = np.zeros(np.broadcast_shapes(p.shape[:-1], q.shape[:-1]), bool)
    for j in range(geo.S):
        den = _cross(d, geo.e[j])
        ap = geo.a[j] - p
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross(ap, geo.e[j]) / den
            s = _cross(ap, d) / den
        out |= (den != 0) & (t > _TTOL) & (t < 1 - _TTOL) & (s >= 0) & (s <= 1) \
            & (ex1 != j) & (ex2 != j)
    return out


# ------------------------------------------------------------------ the inner integral

def _segment_integral(geo, X, sigma, side, tau, q, value_fn=None, extra=None,
                      visible_only=False):
    """∫_τ V(x,y) cos⁺_s θ_x |cos θ_y| / ‖x−y‖ · value(y, side facing x) dℓ(y), per x.

    X [N,2] points on segments ``sigma`` [N], outgoing sides ``side`` [N] (±1); ``tau``
    one segment.  ``value_fn(t, facing)`` gives the radiance leaving τ at parameters
    ``t`` on side ``facing`` (+1 front), two arrays of the same shape.  ``extra`` are
    fixed breakpoints (parameters on τ) where ``value_fn`` is not smooth.  Returns [N] (W·m⁻¹·rad⁻¹ times
    rad, i.e. an irradiance, when value is a radiance).  With ``visible_only`` returns
    instead whether any part of τ is visible from x on side s, [N] bool.
    """
    N = len(X)
    if N == 0:
        return np.zeros(0, bool if visible_only else float)
    a, e, ell, nt = geo.a[tau], geo.e[tau], geo.length[tau], geo.n[tau]
    V = geo.vertices
    extra = np.zeros(0) if extra is None else np.asarray(extra)
    # geometric grading toward the point of τ nearest to x (in units of t)
    t_star = np.clip(_dot(X - a, e) / ell**2, 0.0, 1.0)
    delta = np.hypot(*(X - (a + t_star[:, None] * e)).T) / ell
    dmin = max(float(delta.min()), 1e-15)
    J = 0 if dmin >= 1 else min(int(np.ceil(np.log2(1.0 / dmin))) + 1, 60)
    M = 2 + len(V) + len(extra) + 2 * J        # breakpoints per (x, τ)
    g, gw = _gauss_legendre(q)
    step = max(1, _CHUNK // max(1, M * q * (1 if value_fn is None else 2)))
    out = np.zeros(N, bool if visible_only else float)
    for c0 in range(0, N, step):
        sl = slice(c0, min(N, c0 + step))
        x, sg, sd = X[sl], sigma[sl], side[sl]
        n = len(x)
        # 1. visibility breakpoints: vertex v seen from x, projected onto τ's line
        w = V[None, :, :] - x[:, None, :]
        den = _cross(e, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            tv = _cross((x - a)[:, None, :], w) / den
        tv = np.where(np.abs(den) > 0, tv, 0.0)
        steps = delta[sl, None] * 2.0 ** np.arange(J)
        ts = t_star[sl, None]
        brk = np.concatenate([np.zeros((n, 1)), np.ones((n, 1)), tv,
                              np.broadcast_to(extra, (n, len(extra))),
                              ts - steps, ts + steps], axis=1)
        brk = np.sort(np.clip(np.nan_to_num(brk), 0.0, 1.0), axis=1)
        lo, hi = brk[:, :-1], brk[:, 1:]
        width = hi - lo
        # 2. one visibility / side test per piece, at its midpoint
        mid = a + (0.5 * (lo + hi))[..., None] * e
        nsig = geo.n[sg]
        side_ok = sd[:, None] * _dot(mid - x[:, None, :], nsig[:, None, :]) > 0
        facing = np.sign(_dot(x - a, nt))            # which side of τ looks at x
        ok = (width > 0) & side_ok & (facing != 0)[:, None] & (sg != tau)[:, None]
        ok &= ~_blocked(geo, x[:, None, :], mid, sg[:, None], tau)
        if visible_only:
            out[sl] = ok.any(axis=1)
            continue
        # 3. Gauss–Legendre on every visible piece (flattened: most pieces are empty)
        row, col = np.nonzero(ok)
        lo_v, w_v = lo[row, col], width[row, col]
        t = lo_v[:, None] + w_v[:, None] * g                       # [K, q]
        wt = w_v[:, None] * gw * ell
        d = a + t[..., None] * e - x[row][:, None, :]
        r = np.maximum(np.sqrt(_dot(d, d)), 1e-300)
        cos_x = np.maximum(sd[row][:, None] * _dot(d, nsig[row][:, None, :]) / r, 0.0)
        cos_y = np.abs(_dot(d, nt)) / r
        val = value_fn(t, np.broadcast_to(facing[row][:, None], t.shape))
        piece = (wt * cos_x * cos_y / r * val).sum(axis=1)
        out[sl] = np.bincount(row, weights=piece, minlength=n)
    return out


# ------------------------------------------------------------- radiance by path length

def _emission(geo, seg, side):
    """R_0: emitted radiance of segment ``seg`` toward side ``side``."""
    return np.where(side > 0, geo.le_front[seg], geo.le_back[seg])


def _direct(geo, X, sigma, side, q):
    """R_1(x, s): one diffuse reflection of light arriving straight from a light."""
    out = np.zeros(len(X))
    live = geo.albedo[sigma] > 0                  # black surfaces reflect nothing
    if not live.all():
        out[live] = _direct(geo, X[live], sigma[live], side[live], q)
        return out
    irr = np.zeros(len(X))
    for tau in np.nonzero(geo.le_front + geo.le_back > 0)[0]:
        lf, lb = geo.le_front[tau], geo.le_back[tau]
        fn = lambda t, facing: np.where(facing > 0, lf, lb)
        irr += _segment_integral(geo, X, sigma, side, tau, q, fn)
    nsig = geo.n[sigma]
    for p, I in zip(geo.light_pos, geo.light_I):
        d = p - X
        r = np.hypot(d[:, 0], d[:, 1])
        cos_x = side * _dot(d, nsig) / r
        ok = (cos_x > 0) & ~_blocked(geo, X, np.broadcast_to(p, X.shape), sigma, -1)
        irr += np.where(ok, I * cos_x / r, 0.0)          # E = I cos θ / r
    return 0.5 * geo.albedo[sigma] * irr


class _DirectTable:
    """R_1 on every reflecting diffuse segment, for both sides, as piecewise
    Chebyshev interpolants.

    The pieces start as the segment's graded pieces (``geo.graded``: analytic between
    the fixed breakpoints, and no longer than their distance to a nearby lamp or
    vertex).  Each piece is then checked: R_1 is evaluated directly at a few points
    between the Chebyshev nodes (where the interpolation error peaks) and a piece whose
    interpolant misses by more than ``tol`` (relative to the largest R_1 on the
    segment) is bisected, as long as halving shrinks the miss (``_STALL`` halvings in
    a row that do not are allowed; a miss that never shrinks is the noise of the
    direct evaluation, or a jump that no piece boundary follows) and at most
    ``_MAX_SPLITS`` times.  ``residual`` is the largest
    miss that remains (absolute, W·m⁻¹·rad⁻¹): the interpolation error of the table,
    which :func:`quadrature_image_with_error` adds to its estimate.
    """

    def __init__(self, geo: _Geometry, q: int):
        D = self.D = 2 * q
        self.z, self.bw = _chebyshev(D)
        # check points: extrema of T_D (the nodal polynomial), at both ends and inside
        j = np.unique(np.clip(np.round(np.linspace(1, D - 1, 5)).astype(int), 1, D - 1))
        zc = np.cos(j * np.pi / D)
        self.tol = max(3.0 ** -D, 1e-10)
        self.tables = {}
        self.residual = 0.0
        self.splits = 0
        for tau in np.nonzero(~geo.mirror & (geo.albedo > 0))[0]:
            lo, hi = geo.graded[tau][:-1], geo.graded[tau][1:]
            parent = np.full(len(lo), np.inf)
            stall = np.zeros(len(lo), int)
            keep_lo, keep_v, keep_r = [], [], []
            scale = 0.0
            for round_ in range(_MAX_SPLITS + 1):
                vals, res = self._fit(geo, tau, lo, hi, q, zc)      # [2, P, D], [P]
                scale = max(scale, float(np.abs(vals).max(initial=0.0)))
                # split while the miss is above tolerance and halving still reduces it
                # (allowing _STALL halvings without progress, for a feature not yet
                # resolved at all): a miss that halving does not reduce is the noise of
                # the direct evaluation, or a jump that no polynomial follows; it is
                # kept, and reported.
                stall = np.where(res < 0.5 * parent, 0, stall + 1)
                bad = (res > self.tol * scale) & (stall <= _STALL) & (hi - lo > 1e-12)
                if round_ == _MAX_SPLITS:
                    bad[:] = False
                keep_lo.append(lo[~bad]); keep_v.append(vals[:, ~bad]); keep_r.append(res[~bad])
                if not bad.any():
                    break
                self.splits += int(bad.sum())
                mid = 0.5 * (lo[bad] + hi[bad])
                lo, hi = np.concatenate([lo[bad], mid]), np.concatenate([mid, hi[bad]])
                parent, stall = np.tile(res[bad], 2), np.tile(stall[bad], 2)
            lo = np.concatenate(keep_lo)
            order = np.argsort(lo)
            edges = np.append(lo[order], 1.0)
            vals = np.concatenate(keep_v, axis=1)[:, order]
            self.residual = max(self.residual, float(np.concatenate(keep_r).max(initial=0.0)))
            self.tables[tau] = (edges, vals)

    def _fit(self, geo, tau, lo, hi, q, zc):
        """R_1 at the Chebyshev nodes of pieces [lo, hi] (both sides) and the largest
        miss of their interpolants at the check points ``zc``."""
        P, D, C = len(lo), self.D, len(zc)
        w = hi - lo
        t = np.concatenate([lo[:, None] + w[:, None] * 0.5 * (self.z + 1.0),
                            lo[:, None] + w[:, None] * 0.5 * (zc + 1.0)], axis=1)   # [P, D+C]
        X = geo.a[tau] + t.reshape(-1, 1) * geo.e[tau]
        K = len(X)
        sides = np.concatenate([np.ones(K), -np.ones(K)])
        v = _direct(geo, np.concatenate([X, X]), np.full(2 * K, tau), sides, q)
        v = v.reshape(2, P, D + C)
        nodes, check = v[..., :D], v[..., D:]
        c = self.bw / (zc[:, None] - self.z)                        # [C, D]
        interp = np.einsum("spd,cd->spc", nodes, c) / c.sum(-1)
        return nodes, np.abs(interp - check).max(axis=(0, 2))

    def evaluator(self, tau):
        edges, vals = self.tables[tau]
        z, bw = self.z, self.bw

        def fn(t, facing):
            k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 2)
            zt = 2.0 * (t - edges[k]) / (edges[k + 1] - edges[k]) - 1.0
            f = vals[np.where(facing > 0, 0, 1), k]                    # [..., D]
            diff = zt[..., None] - z
            diff = np.where(diff == 0.0, 1e-300, diff)
            c = bw / diff
            return (c * f).sum(-1) / c.sum(-1)
        return fn


def _two_bounce(geo, X, sigma, side, q, table):
    """R_2(x, s): direct lighting R_1 on every segment, reflected once more at x."""
    out = np.zeros(len(X))
    live = geo.albedo[sigma] > 0                  # black surfaces reflect nothing
    if not live.all():
        out[live] = _two_bounce(geo, X[live], sigma[live], side[live], q, table)
        return out
    irr = np.zeros(len(X))
    for tau in range(geo.S):
        if geo.mirror[tau]:
            if geo.reflectance[tau] > 0 and _segment_integral(
                    geo, X, sigma, side, tau, q, visible_only=True).any():
                raise SceneError(geo.names[tau], "a mirror is visible from a diffuse vertex "
                                 "inside a length-3 path (light → mirror → diffuse → camera); "
                                 "the quadrature reference follows mirrors only along the "
                                 "camera ray")
            continue
        if tau in table.tables:
            irr += _segment_integral(geo, X, sigma, side, tau, q, table.evaluator(tau),
                                     extra=table.tables[tau][0][1:-1])
    return 0.5 * geo.albedo[sigma] * irr


# ------------------------------------------------------------------------ the camera

def _u_breakpoints(geo, camera, k):
    """Image-line coordinates u at which the camera sees a vertex or a fixed breakpoint,
    directly or through up to k − 1 mirror reflections."""
    # k ≥ 2: the pieces graded toward rapid variation of R_1 too (analytic, but narrow)
    brk = geo.breaks if k == 1 else geo.graded
    pts = [geo.vertices] + [geo.a[t] + brk[t][:, None] * geo.e[t] for t in range(geo.S)]
    level = np.concatenate(pts)
    images = [level]
    for _ in range(k - 1):
        # a point seen through mirrors M1 … Mm appears at R_M1(R_M2(… R_Mm(p)))
        level = np.concatenate([geo.reflect_points(m, level)
                                for m in np.nonzero(geo.mirror)[0]] or [np.zeros((0, 2))])
        images.append(level)
    p = np.concatenate(images) - np.asarray(camera.position)
    z = p @ camera.direction
    x = p @ camera.right
    u = x[z > 0] / z[z > 0]
    return np.unique(u[np.abs(u) < camera.tan_half])


def _camera_nodes(geo, camera, k, q, panels):
    """Composite Gauss–Legendre nodes u, weights (including 1/Δu) and pixel indices."""
    P, du, th = camera.pixels, camera.pixel_width, camera.tan_half
    ub = _u_breakpoints(geo, camera, k)
    g, gw = _gauss_legendre(q)
    U, W, J = [], [], []
    for j in range(P):
        u0, u1 = -th + j * du, -th + (j + 1) * du
        inner = ub[(ub > u0 + 1e-12 * du) & (ub < u1 - 1e-12 * du)]
        edges = np.concatenate([[u0], inner, [u1]])
        # every smooth piece split into `panels` equal panels
        sub = (edges[:-1, None] + np.diff(edges)[:, None] * np.arange(panels + 1) / panels)
        lo, hi = sub[:, :-1].ravel(), sub[:, 1:].ravel()
        U.append((lo[:, None] + (hi - lo)[:, None] * g).ravel())
        W.append(((hi - lo)[:, None] * gw).ravel() / du)
        J.append(np.full(len(lo) * q, j))
    return np.concatenate(U), np.concatenate(W), np.concatenate(J)


def _image(scene, geo, k, q, panels, unsampleable=True, info=None, mirrors=None):
    """The image; ``info`` (a dict), if given, receives ``table_error``: a bound on
    what the R_1 table's interpolation error (its residual) can change in a pixel.
    ``mirrors``: only the paths whose camera ray meets exactly that many mirrors before
    its first diffuse vertex (all of them if None)."""
    cam = scene.camera
    U, W, pix = _camera_nodes(geo, cam, k, q, panels)
    d = cam.direction[None, :] + U[:, None] * cam.right[None, :]
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    N = len(U)
    origin = np.broadcast_to(np.asarray(cam.position, float), (N, 2)).copy()
    exclude = np.full(N, -1)
    weight = np.ones(N)
    value = np.zeros(N)
    active = np.ones(N, bool)
    table = None
    for bounce in range(k):
        n_left = k - 1 - bounce              # edges of the path before this vertex
        idx = np.nonzero(active)[0]
        if len(idx) == 0:
            break
        seg, t = _cast(geo, origin[idx], d[idx], exclude[idx])
        active[idx[seg < 0]] = False         # escaped
        hit = seg >= 0
        idx, seg, t = idx[hit], seg[hit], t[hit]
        X = origin[idx] + t[:, None] * d[idx]
        mir = geo.mirror[seg]
        # diffuse vertex: the rest of the path is R_{n_left} toward the side facing the ray
        di, ds, dX = idx[~mir], seg[~mir], X[~mir]
        if mirrors is not None and bounce != mirrors:
            active[di] = False               # another number of mirrors than asked for
            di, ds, dX = di[:0], ds[:0], dX[:0]
        side = np.where(_dot(d[di], geo.n[ds]) < 0, 1.0, -1.0)
        if len(di):
            if n_left == 0:
                R = _emission(geo, ds, side)
            elif n_left == 1:
                R = _direct(geo, dX, ds, side, q)
            else:
                if table is None:
                    table = _DirectTable(geo, q)
                R = _two_bounce(geo, dX, ds, side, q, table)
            value[di] = weight[di] * R
            active[di] = False
        # mirror vertex: a delta in direction, one edge of the path, reflectance ρ_s
        mi, ms, mX = idx[mir], seg[mir], X[mir]
        if n_left == 0:
            active[mi] = False               # mirrors do not emit
        else:
            nm = geo.n[ms]
            d[mi] = d[mi] - 2.0 * _dot(d[mi], nm)[:, None] * nm
            origin[mi] = mX
            exclude[mi] = ms
            weight[mi] *= geo.reflectance[ms]
    image = np.bincount(pix, weights=W * value, minlength=cam.pixels)
    if info is not None:
        # |ΔR_2(x)| ≤ ρ(x)/2 · ∫ cos θ dθ · max|ΔR_1| ≤ ρ(x) max|ΔR_1|, mirrors only
        # attenuate; 2× for the miss between the check points
        info["table_error"] = 0.0 if table is None else \
            2.0 * float(geo.albedo.max(initial=0.0)) * table.residual
    if (k == 1 or unsampleable) and mirrors in (None, k - 1):
        image = image + _point_lights_seen(geo, cam, k)
    return image


def _point_lights_seen(geo, camera, k):
    """Point lights that the pinhole sees, directly (k = 1) or through k − 1 mirrors.

    Both ends of such a path are fixed points, so it is one deterministic path, not an
    integral.  A point light at distance r makes the incident radiance a Dirac delta in
    angle, L(c ← ω) = (I/r) δ(θ − θ_p), so that E = I cos θ / r.  With du = dθ / cos²θ the
    pixel containing u_p = tan θ_p receives

        I_j = (1/Δu) ∫ L du = ρ_s^m · I (1 + u_p²) / (r Δu),

    r being the unfolded length of the path (the distance from c to the light's image
    in the mirrors) and ρ_s^m the product of the m = k − 1 mirror reflectances.  This is
    the (s = 1, t = 1) light-tracing connection; a path tracer that only hits emitters
    (s = 0) never sees it.
    """
    image = np.zeros(camera.pixels)
    if len(geo.light_pos) == 0:
        return image
    c = np.asarray(camera.position, float)
    mirrors = np.nonzero(geo.mirror)[0]
    seqs = [()]
    for _ in range(k - 1):
        seqs = [(m,) + sq for sq in seqs for m in mirrors]
    for p, I in zip(geo.light_pos, geo.light_I):
        for sq in seqs:
            img = p.copy()
            for m in reversed(sq):           # image R_M1(R_M2(… R_Mm(p)))
                img = geo.reflect_points(m, img)
            v = img - c
            dist = float(np.hypot(*v))
            z = float(v @ camera.direction)
            if z <= 0 or dist <= geo.eps:
                continue
            u = float(v @ camera.right) / z
            if abs(u) >= camera.tan_half:
                continue
            # follow the actual ray: it must meet exactly these mirrors, then the light
            o, w, ex, travelled, gain = c, v / dist, -1, 0.0, 1.0
            for m in sq:
                seg, t = _cast(geo, o[None], w[None], np.array([ex]))
                if seg[0] != m or travelled + t[0] >= dist:
                    break
                o = o + t[0] * w
                w = w - 2.0 * (w @ geo.n[m]) * geo.n[m]
                ex, travelled, gain = m, travelled + t[0], gain * geo.reflectance[m]
            else:
                seg, t = _cast(geo, o[None], w[None], np.array([ex]))
                if seg[0] < 0 or travelled + t[0] > dist:
                    j = min(int((u + camera.tan_half) // camera.pixel_width), camera.pixels - 1)
                    image[j] += gain * I * (1.0 + u * u) / (dist * camera.pixel_width)
    return image


def _check(scene, length, nodes, panels):
    if not isinstance(scene, Scene):
        raise TypeError(f"expected a flatland Scene, got {type(scene).__name__}")
    for name, v, low in (("length", length, 1), ("nodes", nodes, 1), ("panels", panels, 1)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < low:
            raise SceneError(name, f"'{name}' must be a whole number >= {low}, got {v!r}")
    if length > MAX_LENGTH:
        raise SceneError("length", f"the quadrature reference integrates paths of up to "
                                   f"{MAX_LENGTH} edges exactly, got length {length}")


def quadrature_image(scene: Scene, length: int, nodes: int = 12, panels: int = 4,
                     unsampleable: bool = True, mirrors: int | None = None) -> np.ndarray:
    """The length-``length`` part of every pixel, by nested Gauss–Legendre quadrature.

    scene   a :class:`~flatland.scene.Scene` in scope (see the module docstring).
    length  k, the number of path edges, 1 ≤ k ≤ 3 (k = 1: emitters seen directly).
    nodes   Gauss–Legendre nodes per panel, at every level (R_1 is interpolated on
            2·nodes Chebyshev points per piece).
    panels  equal panels per smooth piece of each pixel, and the minimum number of
            pieces per segment for the R_1 table.
    unsampleable  include the paths that no technique can sample: a point light seen
            through mirrors by the pinhole (L_point S⁺ E, all vertices fixed or
            delta).  They are part of the true image; ``False`` drops them, which is
            what every technique of a bidirectional path tracer converges to.
    mirrors  only the paths whose camera ray meets exactly ``mirrors`` mirrors before
            its first diffuse vertex (the others are diffuse): with m mirrors, the
            paths L D^(k−1−m) S^m E in Heckbert's notation.  None: every path.
    Returns float64 [P], radiance in W·m⁻¹·rad⁻¹.
    """
    _check(scene, length, nodes, panels)
    geo = _Geometry(scene, panels)
    return _image(scene, geo, int(length), int(nodes), int(panels), bool(unsampleable),
                  mirrors=mirrors)


def quadrature_image_with_error(scene: Scene, length: int, nodes: int = 12, panels: int = 4,
                                unsampleable: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(image, error)``: :func:`quadrature_image` and a per-pixel error estimate.

    The estimate is |I(nodes) − I(nodes // 2)| + ε_table + 1e-12 · max|I|: the change
    when the Gauss–Legendre order is halved at every level, plus (k = 3) the largest
    miss ε_table of the R_1 table against R_1 evaluated directly, at check points
    between its Chebyshev nodes, times 2 ρ_max (what a miss of R_1 can change in R_2).
    The rules converge exponentially (see the module docstring), so this bounds the
    error of I(nodes) with a wide margin — provided every piece is resolved, which the
    grading of the R_1 table toward nearby lamps and vertices, and the check, see to.
    """
    _check(scene, length, nodes, panels)
    geo = _Geometry(scene, panels)
    args = int(length), int(nodes), int(panels), bool(unsampleable)
    info = {}
    img = _image(scene, geo, *args, info=info)
    half = _image(scene, geo, args[0], max(1, args[1] // 2), *args[2:])
    err = np.abs(img - half) + info["table_error"] + 1e-12 * float(np.abs(img).max(initial=0.0))
    return img, err
