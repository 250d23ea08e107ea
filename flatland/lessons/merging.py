"""Checks of lesson 7 (``lessons/07_merging.py``): vertex merging in the plane.

Exercise 7.1 ``merge_estimate``: the merging estimate at one camera vertex, a uniform 1D
kernel along the surface — the merging "area" of the plane is the length 2r of the
interval |y − z| < r, so the normalization is 1/(2r · N_L);
exercise 7.2 ``merging_pdf``: the density of the merging technique at x_i,
p_{M,i}(x̄) = 2r · p→(x_i) · p_{s=i}(x̄) (0 at a specular vertex);
exercise 7.3 ``vcm_weight``: the balance-heuristic weight of a connection or a merging
technique among all of them, with merging's sample count N_L, so that merging at x_i
enters as η · p→(x_i) · p_{s=i} with η = 2r · N_L.

The references here are written from the derivation in the lesson (and
docs/conventions.md for p→, p←), not taken from flatland's kernels.
"""

from __future__ import annotations

import math

import numpy as np

from .bidirectional import mis_test_paths
from .diagnosis import (ExerciseError, as_number, call_exercise, diagnose_scalar, first_index,
                        first_seen, fmt, fmt_args, mistake_key, refuse_imprecise_weights, say,
                        seeded_rng)

# ------------------------------------------------------------------ 7.1 merge_estimate


def reference_merge_estimate(z, n_z, w_z, albedo, specular, beta_camera, ys, w_ys, betas, radius,
                             n_light) -> float:
    """β^C · Σ_{|y_j − z| < r, same side} (ρ/2) β^L_j / (2r · N_L); 0 at a specular vertex.

    The light vertices y_j lie on the straight segment through z, so the distance along
    the surface is |y_j − z|; a light vertex whose incident direction lies on the other
    side of the surface than the camera's (w_z) has f_s = 0 (Lambertian, docs/conventions.md).
    """
    if specular:
        return 0.0
    ys = np.asarray(ys, float).reshape(-1, 2)
    w_ys = np.asarray(w_ys, float).reshape(-1, 2)
    d = np.hypot(ys[:, 0] - z[0], ys[:, 1] - z[1])
    same = (w_ys @ n_z) * float(w_z @ n_z) > 0
    inside = (d < radius) & same
    return float(beta_camera * 0.5 * albedo * np.sum(np.asarray(betas, float)[inside])
                 / (2.0 * radius * n_light))


def _merge_variant(case, norm="2r", support=1.0, n_l=True, found=False, side=True, f=0.5,
                   cosine=0, squared=False, front=False, given=False):
    """The merging estimate of ``case`` with one mistake (the defaults are the right answer)."""
    r = case["radius"]
    d, same, cos_y, betas = case["d"], case["same"], case["cos_y"], case["betas"]
    inside = (d ** 2 < r) if squared else (d < support * r)
    if side:
        inside = inside & same
    if front:
        inside = inside & case["front"]
    total = float(np.sum((betas * cos_y ** cosine)[inside]))
    length = {"2r": 2 * r, "pi r2": math.pi * r * r, "r": r, "4r": 4 * r, "1": 1.0}[norm]
    count = (int(inside.sum()) or 1) if found else (case["n_light"] if n_l else 1)
    if given:
        count = len(d) or 1
    return case["beta_camera"] * f * case["albedo"] * total / (length * count)


def _merge_cases():
    """Camera vertices with light vertices along their segment, inside and outside the radius,
    on both sides, a few at specular vertices, one with no light vertex at all."""
    rng = seeded_rng()
    cases = []
    for c in range(120):
        z = rng.uniform(-1, 1, 2)
        phi = rng.uniform(0, 2 * math.pi)
        tangent = np.array([math.cos(phi), math.sin(phi)])
        n = np.array([-tangent[1], tangent[0]])
        radius = float(np.exp(rng.uniform(math.log(0.004), math.log(0.4))))
        m = 0 if c == 7 else int(rng.integers(1, 12))
        u = rng.uniform(-2.5, 2.5, m) * radius
        # keep away from the boundaries of every plausible support (r/2, r, 2r, √r)
        for edge in (0.5 * radius, radius, 2 * radius, math.sqrt(radius)):
            close = np.abs(np.abs(u) - edge) < 1e-3 * radius
            u[close] *= 1.01
        ys = z + u[:, None] * tangent
        side_z = 1.0 if rng.uniform() < 0.5 else -1.0

        def direction(side, min_cos=0.08):
            while True:
                a = rng.uniform(-math.pi / 2, math.pi / 2)
                if abs(math.cos(a)) > min_cos:
                    return side * (math.cos(a) * n) + math.sin(a) * tangent
        w_z = direction(side_z)
        sides = np.where(rng.uniform(size=m) < 0.75, side_z, -side_z)
        w_ys = np.array([direction(s) for s in sides]).reshape(-1, 2)
        betas = np.exp(rng.uniform(math.log(0.05), math.log(20), m))
        cases.append(dict(
            z=z, n_z=n, w_z=w_z, albedo=float(rng.uniform(0.1, 1.0)),
            specular=bool(c % 9 == 4), beta_camera=float(np.exp(rng.uniform(-1.5, 1.5))),
            ys=ys, w_ys=w_ys, betas=betas, radius=radius,
            n_light=int(rng.integers(20, 5000)),
            d=np.abs(u), same=(w_ys @ n) * float(w_z @ n) > 0, cos_y=np.abs(w_ys @ n),
            front=(w_ys @ n > 0) & (float(w_z @ n) > 0)))
    return cases


_MERGE_NAMES = ("z", "n_z", "w_z", "albedo", "specular", "beta_camera", "ys", "w_ys", "betas",
                "radius", "n_light")

_MERGE_WHY = ("Merging counts the light vertices within the radius r of z along the surface, "
              "the interval |y − z| < r of length 2r: the kernel 1/(2r) integrates to 1 over it, "
              "and the N_L light sub-paths of the iteration are averaged (1/N_L), so that the "
              "estimate's expectation is the connection it replaces; f_s = ρ/2 in the plane.")


def _merge_args(case):
    return tuple(case[n] for n in _MERGE_NAMES)


def _call_merge(fn, case, head):
    args = _merge_args(case)
    where = fmt_args(_MERGE_NAMES, args)
    copies = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
    out = call_exercise(fn, copies, head, where)
    for name, a, c in zip(_MERGE_NAMES, args, copies):
        if isinstance(a, np.ndarray) and not np.array_equal(a, c):
            raise ExerciseError(f"{head}: your function changes its input {name} (in place: `-=`, "
                                "`*=`, or an assignment into it): the lesson passes the same light "
                                "vertices to every pixel; work on new arrays.\n"
                                f"  on the input {where}")
    return as_number(out, head, where), where


def check_merge_estimate(merge_estimate) -> None:
    """Exercise 7.1: ``merge_estimate(z, n_z, w_z, albedo, specular, beta_camera, ys, w_ys, betas,
    radius, n_light)``.

    The merging estimate at the camera vertex z (unit normal n_z, unit direction w_z toward
    the previous camera vertex, Lambertian albedo ρ, or a specular vertex) from the light
    vertices ys [M, 2] on z's segment (unit directions w_ys toward their previous light
    vertex, throughputs β^L = betas) of the N_L = n_light light sub-paths of an iteration,
    with a uniform kernel of radius r along the surface: β^C Σ (ρ/2) β^L_j / (2r N_L) over
    the light vertices within r on the camera's side.  120 cases (light vertices inside,
    outside and at twice the radius, on both sides, specular vertices, none at all).
    Diagnoses: πr² for 2r, N_L forgotten, the radius as the kernel's length or as its
    diameter, a support of 2r, d² < r, the found vertices averaged (a per-pixel count) or
    len(ys) instead of N_L, a cosine at z multiplied or divided, ρ/π or ρ for ρ/2, the sides
    ignored or the front side only, merging at a specular vertex, inputs changed; other constant or power-law
    factors of r, N_L, ρ, β^C.
    """
    head = "Exercise 7.1 (merge_estimate)"
    cases = _merge_cases()
    got, wheres = [], []
    for case in cases:
        g, where = _call_merge(merge_estimate, case, head)
        got.append(g)
        wheres.append(where)
    got = np.array(got)
    want = np.array([reference_merge_estimate(*_merge_args(c)) for c in cases])
    ok = np.isclose(got, want, rtol=1e-9, atol=1e-300)
    if ok.all():
        say(f"✓ Exercise 7.1: merge_estimate is correct ({len(cases)} camera vertices, light vertices "
            "inside and outside the radius, on both sides, specular vertices included)")
        return
    spec = np.array([c["specular"] for c in cases])
    plain = ~spec
    candidates = [
        (dict(norm="pi r2"), "you normalise by πr², the area of a disc: that is the 3D kernel.  In the "
         "plane a surface is a curve, and the light vertices within r of z along it fill the "
         "interval |y − z| < r, of length 2r: the kernel is 1/(2r)."),
        (dict(n_l=False), "N_L is forgotten: the light vertices come from the N_L = n_light light "
         "sub-paths of the iteration, all of which had their chance to land near z; the estimate "
         "is their average, so it divides by N_L — not by the one light sub-path of z's own pixel "
         "sample (that is BPT's count, not merging's)."),
        (dict(found=True), "you divide by the number of light vertices found within the radius "
         "(an average over the neighbours, or a count per pixel): the estimate divides by N_L, "
         "the number of light sub-paths traced in the iteration, however many landed near z — a "
         "sub-path that missed contributed 0, and those zeros belong in the average."),
        (dict(given=True), "you divide by the number of light vertices you were given (len(ys), "
         "those on z's segment): the estimate divides by N_L = n_light, the number of light "
         "sub-paths traced in the iteration — those that landed elsewhere, or left the scene, "
         "had their chance too."),
        (dict(norm="r"), "yours is twice the right answer on every input, which is one of two "
         "mistakes (no input tells them apart): you normalise the kernel by r — the support "
         "|y − z| < r is an interval of length 2r (r on each side of z), so the kernel is 1/(2r) — "
         "or you take f_s = ρ — in the plane the Lambertian BSDF is ρ/2 (∫ cos θ dθ = 2)."),
        (dict(norm="r", support=0.5), "you take r for the kernel's diameter (support |y − z| < r/2, "
         "normalised by r): r is its radius, the support reaches r on each side of z."),
        (dict(norm="4r", support=2.0), "your kernel reaches 2r on each side of z (support "
         "|y − z| < 2r, normalised by 4r): 2r is the length of the whole interval, r on each side; "
         "the support is |y − z| < r."),
        (dict(support=2.0), "your support is |y − z| < 2r: the radius is r, so the support is "
         "|y − z| < r."),
        (dict(norm="2r", squared=True), "you compare the squared distance with r (d² < r): compare "
         "d < r, or d² < r²."),
        (dict(norm="1"), "the kernel's normalization is missing altogether: 1/(2r) makes it "
         "integrate to 1 over the interval |y − z| < r; without it the estimate grows with r."),
        (dict(norm="1", n_l=False), "no normalization at all: neither 1/(2r) (the kernel) nor 1/N_L "
         "(the average over the iteration's light sub-paths)."),
        (dict(norm="pi r2", n_l=False), "πr² instead of 2r, and N_L forgotten."),
        (dict(cosine=1), "you multiply by the cosine at z of each light vertex's incident direction: "
         "that cosine is already in the density of the light vertices on the surface (a beam "
         "spreads over a length 1/|cos θ| times its width), so the kernel estimate is the "
         "irradiance as it is — a connection's G would count it twice."),
        (dict(cosine=-1), "you divide by the cosine at z of each light vertex's incident direction: "
         "the density of the light vertices on the surface is already the irradiance (flux per "
         "metre of surface), nothing to convert."),
        (dict(side=False), "light vertices on the other side of the surface are merged: a light "
         "vertex that arrived from the back of the segment does not light the side the camera "
         "sees (f_s = 0 across a Lambertian surface)."),
        (dict(side=False, front=True), "you merge only where both the light vertex's direction and "
         "the camera's lie on the front of the surface (n · w > 0): a Lambertian surface scatters "
         "from both sides; what counts is that the two lie on the same side, front or back."),
        (dict(f=1 / math.pi), "the BSDF is ρ/π, the 3D Lambertian BRDF: in the plane f_s = ρ/2 "
         "(∫ cos θ dθ = 2)."),
    ]
    for kw, message in candidates:
        values = np.array([_merge_variant(c, **kw) for c in cases])
        if np.allclose(got[plain], values[plain], rtol=1e-6, atol=1e-300):
            i = first_index(~ok & plain) if (~ok & plain).any() else first_index(~ok)
            raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[i], got[i], want[i])}")
    if not ok[plain].all():
        i_plain = np.flatnonzero(plain)
        sub = lambda a: np.asarray(a)[i_plain]  # noqa: E731
        labels = {"r": "r", "n": "N_L", "rho": "ρ", "bc": "β^C"}
        known = {
            mistake_key(2.0, {}): ("yours is twice the right answer: a factor 1/2 is missing "
                                   "(of f_s = ρ/2, or of the kernel's 1/(2r)).", _MERGE_WHY),
            mistake_key(0.5, {}): ("yours is half the right answer: a factor 2 too many (the kernel "
                                   "is 1/(2r), f_s = ρ/2).", _MERGE_WHY),
            mistake_key(1, {"rho": -1}): ("the albedo ρ is missing: f_s = ρ/2.", _MERGE_WHY),
            mistake_key(1, {"bc": -1}): ("the camera sub-path's throughput β^C is missing.", _MERGE_WHY),
        }
        diagnose_scalar(head, sub(got), sub(want), [wheres[i] for i in i_plain],
                        {"r": sub([c["radius"] for c in cases]), "n": sub([c["n_light"] for c in cases]),
                         "rho": sub([c["albedo"] for c in cases]),
                         "bc": sub([c["beta_camera"] for c in cases])}, labels, known)
    i = first_index(~ok)
    raise ExerciseError(f"{head}: right at diffuse vertices, but not 0 at a specular one (specular = "
                        "True): a mirror's or glass's BSDF is a delta, so no light vertex near z can be "
                        "continued toward the camera — merging needs a diffuse (non-delta) vertex; "
                        "the caustic is merged where the light lands, on the pool's bottom, not on "
                        f"the water.\n{first_seen(wheres[i], got[i], want[i])}")


# ------------------------------------------------------------------ 7.2 merging_pdf


def reference_merging_pdf(i, p_fwd, p_rev, delta, radius) -> float:
    """p_{M,i}(x̄) = 2r · ∏_{j ≤ i} p→(x_j) · ∏_{j ≥ i} p←(x_j), 0 if x_i is specular.

    The connection technique s = i (light vertices x_0 … x_{i−1}, camera vertices x_i …
    x_k) times the probability 2r · p→(x_i) that the light sub-path's next vertex lands
    within r of x_i along the surface.
    """
    if delta[i]:
        return 0.0
    return float(2.0 * radius * np.prod(p_fwd[:i + 1]) * np.prod(p_rev[i:]))


def _pdf_cases():
    rng = seeded_rng()
    cases = []
    for c in range(150):
        k = int(rng.integers(2, 7))
        pf = np.exp(rng.uniform(math.log(0.05), math.log(20), k + 1))
        pr = np.exp(rng.uniform(math.log(0.05), math.log(20), k + 1))
        delta = np.zeros(k + 1, bool)
        delta[1:k] = rng.uniform(size=k - 1) < 0.3
        i = int(rng.integers(1, k))
        if c % 10 == 3:
            delta[i] = True
        radius = float(np.exp(rng.uniform(math.log(1e-3), math.log(0.3))))
        cases.append((i, pf, pr, delta, radius))
    return cases


def _pdf_variant(case, length="2r", at="both", shift=0, swap=False, specular=True, invert=False):
    i, pf, pr, delta, r = case
    i = i + shift
    if swap:
        pf, pr = pr, pf
    if specular and delta[case[0]]:
        return 0.0
    k = len(pf) - 1
    if not 0 <= i <= k:
        return math.nan
    ell = {"2r": 2 * r, "r": r, "pi r2": math.pi * r * r, "1": 1.0, "4r": 4 * r}[length]
    if invert:
        ell = 1.0 / ell
    base = np.prod(pf[:i]) * np.prod(pr[i + 1:])       # every vertex but x_i
    at_i = {"both": pf[i] * pr[i], "fwd": pf[i], "rev": pr[i], "fwd2": pf[i] ** 2 * pr[i],
            "rev2": pf[i] * pr[i] ** 2}[at]
    return float(ell * base * at_i)


_PDF_NAMES = ("i", "p_fwd", "p_rev", "delta", "radius")


def check_merging_pdf(merging_pdf) -> None:
    """Exercise 7.2: ``merging_pdf(i, p_fwd, p_rev, delta, radius)``, the density of merging at x_i.

    p_{M,i} = 2r · ∏_{j ≤ i} p→(x_j) · ∏_{j ≥ i} p←(x_j) — the connection technique s = i
    times the probability 2r p→(x_i) that the light sub-path lands within r of x_i — and 0
    where x_i is specular.  150 random paths of length 2 … 6 with random delta vertices.
    Diagnoses: πr², r or no length for 2r, the length divided instead of multiplied, p→(x_i)
    or p←(x_i) missing (a connection's density), one of them twice, merging at x_{i±1}, p→
    and p← swapped, merging at a specular vertex, inputs changed.
    """
    head = "Exercise 7.2 (merging_pdf)"
    cases = _pdf_cases()
    got, wheres = [], []
    for case in cases:
        where = fmt_args(_PDF_NAMES, case)
        copies = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in case)
        out = call_exercise(merging_pdf, copies, head, where)
        for name, a, c in zip(_PDF_NAMES, case, copies):
            if isinstance(a, np.ndarray) and not np.array_equal(a, c):
                raise ExerciseError(f"{head}: your function changes its input {name} (in place): the "
                                    f"caller's array is not yours to change.\n  on the input {where}")
        got.append(as_number(out, head, where))
        wheres.append(where)
    got = np.array(got)
    want = np.array([reference_merging_pdf(*c) for c in cases])
    ok = np.isclose(got, want, rtol=1e-9, atol=1e-300)
    if ok.all():
        say(f"✓ Exercise 7.2: merging_pdf is correct ({len(cases)} paths of length 2 … 6, specular "
            "vertices included)")
        return
    spec = np.array([c[3][c[0]] for c in cases])
    plain = ~spec
    why = ("Merging at x_i: the light sub-path samples x_0 … x_{i−1} and then a vertex that must land "
           "within r of x_i (probability 2r · p→(x_i) along the surface); the camera sub-path samples "
           "x_k … x_i (∏_{j ≥ i} p←).  So x_i is sampled from both sides.")
    candidates = [
        (dict(length="pi r2"), "πr² for 2r: the light vertex must land in the interval |y − x_i| < r "
         "of the surface, whose length (the 2D 'area') is 2r; πr² is the 3D disc."),
        (dict(length="r"), "r for 2r: the interval |y − x_i| < r reaches r on each side of x_i, its "
         "length is 2r."),
        (dict(length="4r"), "4r for 2r: r is the radius, the interval |y − x_i| < r has length 2r."),
        (dict(length="1"), "the factor 2r is missing: merging accepts a light vertex within r of "
         "x_i, an event of probability 2r · p→(x_i), not a density at x_i."),
        (dict(invert=True), "you divide by 2r: the estimator divides by 2r (its kernel), so its "
         "density multiplies by it — the probability of landing in the interval is 2r · p→(x_i)."),
        (dict(at="rev"), "p→(x_i) is missing: that is the density of the connection technique "
         "s = i (x_i from the camera); merging also needs the light sub-path to land near x_i, "
         "probability 2r · p→(x_i)."),
        (dict(at="fwd"), "p←(x_i) is missing: that is 2r times the density of the connection "
         "technique s = i + 1 (x_i from the light); merging's x_i is sampled by the camera sub-path "
         "too (p←(x_i)), and the light vertex must land near it (2r · p→(x_i))."),
        (dict(at="fwd2"), "p→(x_i) appears twice: x_i is sampled once from each side, p→(x_i) · p←(x_i)."),
        (dict(at="rev2"), "p←(x_i) appears twice: x_i is sampled once from each side, p→(x_i) · p←(x_i)."),
        (dict(shift=1), "you merge at x_{i+1}: the merged vertex is x_i (light vertices x_0 … x_{i−1} "
         "and one near x_i, camera vertices x_k … x_i)."),
        (dict(shift=-1), "you merge at x_{i−1}: the merged vertex is x_i (light vertices x_0 … x_{i−1} "
         "and one near x_i, camera vertices x_k … x_i)."),
        (dict(swap=True), "p→ and p← are swapped: the light sub-path samples x_0 … x_i with p→, the "
         "camera sub-path x_i … x_k with p←."),
    ]
    for kw, message in candidates:
        values = np.array([_pdf_variant(c, **kw) for c in cases])
        if np.allclose(got[plain], values[plain], rtol=1e-6, atol=1e-300, equal_nan=True):
            i = first_index(~ok & plain)
            raise ExerciseError(f"{head}: {message}\n  {why}\n{first_seen(wheres[i], got[i], want[i])}")
    if ok[plain].all():
        i = first_index(~ok)
        raise ExerciseError(f"{head}: right at diffuse vertices, but not 0 where x_i is specular "
                            "(delta[i]): a delta BSDF cannot be evaluated for the merged pair of "
                            "directions, so merging never produces such a path — its density is 0 "
                            "(the flatland sub-paths still record a finite p→, p← at a delta vertex; "
                            f"they are for the connections' MIS, not a merging chance).\n"
                            f"{first_seen(wheres[i], got[i], want[i])}")
    i = first_index(~ok & plain)
    raise ExerciseError(f"{head}: wrong on {int((~ok & plain).sum())} of {int(plain.sum())} paths with a "
                        f"diffuse x_i, not by one of the classic mistakes.\n  {why}\n"
                        f"{first_seen(wheres[i], got[i], want[i])}")


# ------------------------------------------------------------------ 7.3 vcm_weight


def _log_terms(pf, pr, delta, can, counts, radius, n_light, variant=None):
    """log(n_T p_T) for every connection s = 0 … k+1 and every merging i = 0 … k (−inf where the
    technique cannot sample the path or is not used).  ``variant`` names a mistake."""
    v = variant or {}
    k = len(pf) - 1
    with np.errstate(divide="ignore"):
        lf, lr = np.log(pf), np.log(pr)
    # log p_s = Σ_{j<s} log p→ + Σ_{j≥s} log p←; a zero factor gives −inf, never used where can
    cf = np.concatenate([[0.0], np.cumsum(lf)])
    cr = np.concatenate([np.cumsum(lr[::-1])[::-1], [0.0]])
    with np.errstate(invalid="ignore"):
        log_conn = cf + cr
    n_c = np.ones(k + 2) if v.get("no_counts") else np.asarray(counts, float)
    if v.get("no_can"):
        can = np.isfinite(log_conn)
    conn = np.where(can, np.log(n_c) + np.where(can, log_conn, 0.0), -np.inf)
    eta = {"2r N": 2 * radius * n_light, "pi r2 N": math.pi * radius ** 2 * n_light,
           "2r": 2 * radius, "N": float(n_light), "r N": radius * n_light,
           "4r N": 4 * radius * n_light, "1/(2r N)": 1 / (2 * radius * n_light),
           "2r/N": 2 * radius / n_light}[v.get("eta", "2r N")]
    merge = np.full(k + 1, -np.inf)
    lo, hi = (0, k) if v.get("ends") else (1, k - 1)
    for i in range(lo, hi + 1):
        if delta[i] and not v.get("specular"):
            continue
        at = v.get("at", "fwd")
        with np.errstate(divide="ignore", invalid="ignore"):
            if at == "fwd":                   # η p→(x_i) p_{s=i}
                val = lf[i] + log_conn[i]
            elif at == "rev":                 # η p←(x_i) p_{s=i}
                val = lr[i] + log_conn[i]
            elif at == "none":                # η p_{s=i}
                val = log_conn[i]
            elif at == "next":                # η p→(x_i) p_{s=i+1}
                val = lf[i] + log_conn[i + 1]
        if np.isfinite(val):
            merge[i] = math.log(eta) + val
    return conn, merge


def _weight_from_logs(conn, merge, kind, index, variant=None):
    """The balance-heuristic weight from the log terms; ``variant`` may leave the merging
    techniques (no_merge) or the connections (no_conn) out of the sum, all but the
    technique itself, as a student who forgets them computes it."""
    v = variant or {}
    own = conn[index] if kind == "connect" else merge[index]
    if not np.isfinite(own):
        return 0.0
    parts = []
    parts.append(conn if not v.get("no_conn") else np.array([own] if kind == "connect" else []))
    parts.append(merge if not v.get("no_merge") else np.array([own] if kind == "merge" else []))
    allv = np.concatenate(parts)
    allv = allv[np.isfinite(allv)]
    m = max(own, np.max(allv))
    return float(math.exp(own - m) / np.sum(np.exp(allv - m)))


def reference_vcm_weight(kind, index, p_fwd, p_rev, delta, can_sample, counts, radius,
                         n_light) -> float:
    """The balance-heuristic weight of connection s = ``index`` (kind "connect") or merging at
    x_index (kind "merge") among the connections that can sample the path (n_s p_s) and the
    merging techniques at its non-specular inner vertices (N_L · 2r · p→(x_i) · p_{s=i}),
    computed in logarithms."""
    conn, merge = _log_terms(np.asarray(p_fwd, float), np.asarray(p_rev, float), delta,
                             np.asarray(can_sample, bool), counts, radius, n_light)
    own = conn[index] if kind == "connect" else merge[index]
    allv = np.concatenate([conn, merge])
    allv = allv[np.isfinite(allv)]
    m = np.max(allv)
    return float(math.exp(own - m) / np.sum(np.exp(allv - m)))


#: (radius, n_light) pairs every test path is weighed with: a merging that barely counts
#: and one that matters (or dominates, on the paths connections sample badly)
_VCM_SETTINGS = ((0.002, 8), (0.05, 2048))

#: uniform rescalings, with the second setting: p→, p← times c and r / c leave every
#: weight unchanged
_VCM_SCALES = (1e120, 1e-120)

_VCM_NAMES = ("kind", "index", "p_fwd", "p_rev", "delta", "can_sample", "counts", "radius", "n_light")


def _vcm_cases():
    out = []
    for path in mis_test_paths():
        k = path["k"]
        for radius, n_light in _VCM_SETTINGS:
            for scale in (None,) + (_VCM_SCALES if (radius, n_light) == _VCM_SETTINGS[-1] else ()):
                c = 1.0 if scale is None else scale
                base = dict(path=path, pf=path["p_fwd"] * c, pr=path["p_rev"] * c,
                            radius=radius / c, n_light=n_light, scale=scale)
                techs = [("connect", s) for s in range(k + 2)
                         if path["can_sample"][s] and path["pdf"][s] > 0]
                techs += [("merge", i) for i in range(1, k) if not path["delta"][i]]
                out.append((base, techs))
    return out


_VCM_CONVENTIONS = ("Conventions: connection s' takes n_{s'} = counts[s'] samples of density "
                    "p_{s'} = ∏_{j<s'} p→(x_j) ∏_{j≥s'} p←(x_j) and counts if can_sample[s']; merging "
                    "at x_i (1 ≤ i ≤ k−1, x_i not specular) takes N_L samples of density "
                    "2r · p→(x_i) · p_{s=i}; the balance heuristic shares the weight in proportion "
                    "to n_T p_T.")


def check_vcm_weight(vcm_weight) -> None:
    """Exercise 7.3: ``vcm_weight(kind, index, p_fwd, p_rev, delta, can_sample, counts, radius,
    n_light)``, the balance-heuristic weight of connection s = index (kind "connect") or of
    merging at x_index (kind "merge") under VCM.

    Checked on the paths lesson 5's check uses (sampled by flatland's techniques in built-in
    scenes: diffuse, glossy, water, mirrors, point lights, a thin lens), for every connection
    that can sample each path and every merging at a non-specular inner vertex, with two
    (r, N_L), and on copies of every path in units 10^±120 times smaller (p→, p← times c,
    r divided by c: the same weights, path densities beyond a float's range).
    Diagnoses: η = πr² N_L, 2r (no N_L), N_L (no 2r), r N_L or 4r N_L, inverted; the merging
    density with p←(x_i) or with no density at x_i, or relative to s = i + 1; merging at a
    specular vertex or at the end points x_0, x_k; can_sample ignored; merging or connections left out of the sum
    (BPT, BPM); the connections' counts ignored; overflow; float32; weights not summing to 1.
    """
    head = "Exercise 7.3 (vcm_weight)"
    got, want, wheres, scaled, meta = [], [], [], [], []
    per_path = []
    for base, techs in _vcm_cases():
        path = base["path"]
        g_path = []
        for kind, index in techs:
            args = (kind, index, base["pf"].copy(), base["pr"].copy(), path["delta"].copy(),
                    path["can_sample"].copy(), path["counts"].copy(), base["radius"], base["n_light"])
            where = (f"{path['scene']}, length k = {path['k']}"
                     + (f", in units {fmt(1 / base['scale'])} times as large (p→, p← × {fmt(base['scale'])}, "
                        f"r / {fmt(base['scale'])})" if base["scale"] else "")
                     + ": " + fmt_args(_VCM_NAMES, args))
            copies = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
            out = call_exercise(vcm_weight, copies, head, where)
            for name, a, c in zip(_VCM_NAMES, args, copies):
                if isinstance(a, np.ndarray) and not np.array_equal(a, c):
                    raise ExerciseError(f"{head}: your function changes its input {name} (in place): "
                                        f"the caller's array is not yours to change; work on a copy.\n"
                                        f"  on the input {where}")
            g = as_number(out, head, where)
            got.append(g)
            g_path.append(g)
            want.append(reference_vcm_weight(*args))
            wheres.append(where)
            scaled.append(base["scale"] is not None)
            meta.append((base, kind, index))
        if base["scale"] is None:
            per_path.append((base, techs, np.array(g_path)))
    got, want, scaled = np.array(got), np.array(want), np.array(scaled)
    n_paths = len(mis_test_paths())
    ok = np.isclose(got, want, rtol=1e-9, atol=1e-12)
    if ok.all():
        say(f"✓ Exercise 7.3: vcm_weight is correct ({n_paths} paths × {len(_VCM_SETTINGS)} radii and "
            f"N_L, and their copies in units 1e±120, {len(got)} weights of connections and mergings)")
        return
    plain = ~scaled
    bad = ~ok
    variants = [
        ({"eta": "pi r2 N"}, "η = πr² · N_L: πr² is the 3D disc; in the plane the light vertex must land "
         "in an interval of length 2r, so η = 2r · N_L."),
        ({"eta": "2r"}, "N_L is missing from merging's weight: merging at x_i takes N_L samples per "
         "camera sub-path (every light sub-path of the iteration may land near x_i), so its n p is "
         "N_L · 2r · p→(x_i) · p_{s=i}: η = 2r · N_L."),
        ({"eta": "N"}, "the merging length 2r is missing from merging's weight: the light vertex lands "
         "within r of x_i with probability 2r · p→(x_i), so η = 2r · N_L."),
        ({"eta": "r N"}, "η = r · N_L: the interval |y − x_i| < r has length 2r, η = 2r · N_L."),
        ({"eta": "4r N"}, "η = 4r · N_L: r is the radius, the interval |y − x_i| < r has length 2r, "
         "η = 2r · N_L."),
        ({"eta": "1/(2r N)"}, "η is inverted: the estimator divides by 2r · N_L, so merging's density "
         "(times its sample count) is multiplied by η = 2r · N_L."),
        ({"eta": "2r/N"}, "N_L divides merging's weight: merging takes N_L samples (one chance per light "
         "sub-path of the iteration), so it multiplies: η = 2r · N_L."),
        ({"at": "rev"}, "merging's density uses p←(x_i): relative to the connection s = i (which samples "
         "x_i from the camera, p←), merging adds the light sub-path's landing near x_i, 2r · p→(x_i)."),
        ({"at": "none"}, "merging's density lacks the density at x_i: relative to the connection s = i, "
         "merging adds the light sub-path's landing near x_i, probability 2r · p→(x_i) — not 2r alone."),
        ({"at": "next"}, "merging's density is p→(x_i) times p_{s=i+1}: p_{s=i+1} already samples x_i "
         "from the light; merging samples it from the camera (p_{s=i}) and lands the light vertex "
         "near it (2r · p→(x_i)): η · p→(x_i) · p_{s=i}, or equally η · p←(x_i) · p_{s=i+1}."),
        ({"specular": True}, "merging at a specular vertex gets weight: merging needs a non-delta x_i "
         "(a delta BSDF cannot be evaluated for the merged directions); the sub-paths' finite p→, "
         "p← at a delta vertex are no chance of merging there."),
        ({"ends": True}, "merging at the end points x_0 (the light) or x_k (the camera) gets weight: "
         "merging techniques are i = 1 … k−1, where both sub-paths have a vertex to merge."),
        ({"no_merge": True}, "the merging techniques are left out of the sum: these are BPT's weights "
         "(lesson 5); under VCM every merging at a non-specular inner vertex competes too."),
        ({"no_conn": True}, "the connections are left out of the sum: these are BPM's weights (merging "
         "only); under VCM every connection that can sample the path competes too."),
        ({"no_can": True}, "connections that cannot sample the path get weight: a connection at a "
         "delta vertex has a finite 'pdf' made of the delta's probabilities, but never produces "
         "the path (lesson 6) — leave out every s' with can_sample[s'] False."),
        ({"no_counts": True}, "the connections' sample counts are ignored: light tracing (t ≤ 1) takes "
         "counts[s'] = P samples per pixel sample, the others one (lesson 5)."),
    ]
    def variant_values(variant, indices):
        values = np.full(len(got), np.nan)
        last, terms = None, None
        for j in indices:
            base, kind, index = meta[j]
            if base is not last:                # the techniques of one path are consecutive
                path = base["path"]
                terms = _log_terms(base["pf"], base["pr"], path["delta"], path["can_sample"],
                                   path["counts"], base["radius"], base["n_light"], variant)
                last = base
            values[j] = _weight_from_logs(*terms, kind, index, variant)
        return values

    plain_idx = np.flatnonzero(plain)
    with np.errstate(all="ignore"):
        for variant, message in variants:
            head_idx = plain_idx[:400]          # most variants differ early: test a prefix first
            values = variant_values(variant, head_idx)
            if not np.allclose(got[head_idx], values[head_idx], rtol=1e-6, atol=1e-12):
                continue
            values = variant_values(variant, plain_idx)
            if np.allclose(got[plain], values[plain], rtol=1e-6, atol=1e-12):
                i = first_index(bad & plain) if (bad & plain).any() else first_index(bad)
                raise ExerciseError(f"{head}: {message}\n  {_VCM_CONVENTIONS}\n"
                                    f"{first_seen(wheres[i], got[i], want[i])}")
    if not bad[plain].any():
        i = first_index(bad)
        raise ExerciseError(
            f"{head}: right on the paths as sampled, wrong on the same paths in units 1e±120 times "
            "smaller (p→, p← times c, r divided by c): the weights do not change, but the path "
            "densities themselves (products of k+1 densities) over- or underflow a float.  Work with "
            "ratios to one technique's density, built one vertex at a time (lesson 5), or with "
            f"logarithms.\n{first_seen(wheres[i], got[i], want[i])}")
    refuse_imprecise_weights(head, got, want, wheres, plain, bad)
    for base, techs, g in per_path:
        if not math.isclose(g.sum(), 1.0, rel_tol=1e-9):
            path = base["path"]
            names = [f"{'s' if kind == 'connect' else 'merge at x_'}{'=' if kind == 'connect' else ''}{index}"
                     for kind, index in techs]
            right = [reference_vcm_weight(kind, index, base["pf"], base["pr"], path["delta"],
                                          path["can_sample"], path["counts"], base["radius"],
                                          base["n_light"]) for kind, index in techs]
            raise ExerciseError(
                f"{head}: your weights sum to {g.sum():.12g}, not 1, over the techniques that can "
                f"sample this path ({path['scene']}, k = {path['k']}, r = {fmt(base['radius'])}, "
                f"N_L = {base['n_light']})\n  techniques:    {', '.join(names)}\n"
                f"  your weights:  {fmt(g)}\n  right weights: {fmt(np.array(right))}\n  {_VCM_CONVENTIONS}")
    i = first_index(bad & plain)
    raise ExerciseError(f"{head}: your weights sum to 1 but are wrong\n  {_VCM_CONVENTIONS}\n"
                        f"{first_seen(wheres[i], got[i], want[i])}")
