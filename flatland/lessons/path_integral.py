"""Checks of lesson 1 (``lessons/01_path_integral.py``): the geometry term and the change of measure.

Exercises 1.1 ``geometry_term`` (G in the plane: one power of distance) and 1.2
``angle_to_area`` (a density per radian as a density per metre).
"""

from __future__ import annotations

import math

import numpy as np

from ..kernels import measure
from .diagnosis import (RTOL, ExerciseError, as_number, call_exercise, diagnose_scalar, first_index,
                        first_seen, fmt, fmt_args, mistake_key, say, seeded_rng, unit_vectors)


# ------------------------------------------------ helpers of lessons 1 and 2 (not shared)

# the formulas the exercises ask for are the kernels' own (one place for each), run as
# plain Python so that they take numpy arrays too
measure_geometry_term = measure.geometry_term.py_func
measure_angle_to_area = measure.angle_to_area.py_func


def call_unchanged(fn, args, names, head, where):
    """fn(*args) on copies of the array arguments; an ExerciseError if it changed one.

    The student's function gets copies, so that a mutation cannot spoil the next input;
    the copies are compared with the originals after the call.
    """
    copies = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
    out = call_exercise(fn, copies, head, where)
    for name, a, c in zip(names, args, copies):
        if isinstance(a, np.ndarray) and not np.array_equal(a, c, equal_nan=True):
            raise ExerciseError(
                f"{head}: your function changes its input {name} in place (`-=`, `+=`, `*=` or `/=` on "
                f"an argument, or on a name bound to it, such as `d = {name}; d -= …`).  The caller's "
                f"array is not yours to modify: the caller still needs it.\n  on the input {where}: "
                f"{name} came back as {fmt(c)}.")
    return out


def single_precision(out) -> bool:
    """Whether an exercise's answer is a single- (or half-) precision number or array."""
    dtype = getattr(out, "dtype", None)
    return dtype is not None and np.issubdtype(dtype, np.floating) and np.dtype(dtype).itemsize < 8


def reject_low_precision(head, got, want, wheres, raw=()):
    """An ExerciseError if the answers are float32 numbers, or right to ~7 digits only.

    Called before diagnose_scalar, whose fitted ratio would be "1" for such answers.
    """
    for out, where in zip(raw, wheres):
        if single_precision(out):
            raise ExerciseError(f"{head}: your function returns a {np.dtype(out.dtype).name} number: "
                                "single precision keeps about 7 significant digits, and a renderer "
                                "that sums millions of them drifts.  Compute in float64 (Python floats "
                                f"or numpy's default).\n  on the input {where}")
    got, want = np.asarray(got, float), np.asarray(want, float)
    err = got - want                    # rounding errors go both ways; an ε in a formula does not
    if np.all(np.isfinite(got)) and np.allclose(got, want, rtol=1e-4, atol=0) \
            and not np.allclose(got, want, rtol=RTOL, atol=0) and (err > 0).any() and (err < 0).any():
        i = first_index(~np.isclose(got, want, rtol=RTOL, atol=0))
        rel = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-300)))
        raise ExerciseError(f"{head}: right to about 7 significant digits only, or fewer (relative error up to "
                            f"{rel:.1e}): the computation runs in single precision (float32) somewhere. "
                            "Compute in float64 (Python floats or numpy's default).\n"
                            f"{first_seen(wheres[i], got[i], want[i])}")


def check_boundary_cases(head, fn, cases, names, reference, atol=1e-300):
    """Call fn on boundary inputs, each with what it probes; an ExerciseError naming the boundary.

    cases: [(args, what)], ``what`` saying which boundary and which mistake lives there;
    reference(*args) the right answer.  Run after the random inputs, so that a classic
    mistake gets its classic message first.
    """
    for args, what in cases:
        where = fmt_args(names, args)
        try:
            with np.errstate(all="ignore"):
                out = call_unchanged(fn, args, names, head, where)
        except ExerciseError as e:
            if "changes its input" in str(e):
                raise
            raise ExerciseError(f"{head}: fails at {what}\n  {str(e).split(': ', 1)[1]}") from e
        got = as_number(out, head, where)
        want = reference(*args)
        if not (math.isfinite(got) and math.isclose(got, want, rel_tol=RTOL, abs_tol=atol)):
            raise ExerciseError(f"{head}: wrong at {what}\n{first_seen(where, got, want)}")


def accept_or_reject_precision(head, fn, got, want, wheres, raw, cases, names, reference,
                               done) -> bool:
    """The first steps of a scalar check: True, after the boundary cases pass and ``done``
    (the ✓ line) is said, when every answer is right in float64; otherwise a float32
    answer is rejected, and an answer right to 1e-3 meets the boundary cases, which say
    where it goes wrong.  False: the caller diagnoses the mistake."""
    if np.allclose(got, want, rtol=RTOL, atol=0) and not any(map(single_precision, raw)):
        check_boundary_cases(head, fn, cases, names, reference)
        say(done)
        return True
    reject_low_precision(head, got, want, wheres, raw)
    if np.allclose(got, want, rtol=1e-3, atol=0):       # nearly right: the boundaries say why
        check_boundary_cases(head, fn, cases, names, reference)
    return False


def reference_geometry_term(x, nx, y, ny) -> float:
    """G(x ↔ y) of two points and their normals (visibility 1): the kernels' geometry term."""
    d = np.asarray(y, float) - np.asarray(x, float)
    r = math.hypot(d[0], d[1])
    w = d / r
    return float(measure_geometry_term(abs(float(np.dot(nx, w))), abs(float(np.dot(ny, w))), r))


def reference_angle_to_area(pdf_angle, cos_y, dist) -> float:
    """p_A(y) from p_σ(ω): the kernels' change of measure (docs/conventions.md)."""
    return float(measure_angle_to_area(pdf_angle, abs(cos_y), dist))


def _geometry_inputs(n=160):
    rng = seeded_rng()
    rows = []
    while len(rows) < n:
        x, y = rng.uniform(-2, 2, (2, 2))
        nx, ny = unit_vectors(rng, 2)
        d = y - x
        r = math.hypot(*d)
        if r < 0.05:
            continue
        cx, cy = float(nx @ d) / r, float(ny @ -d) / r
        if min(abs(cx), abs(cy)) < 0.05:
            continue
        rows.append((x, nx, y, ny, cx, cy, r))
    return rows


def _geometry_boundary_cases():
    """Grazing edges (G = 0, exactly), tiny and huge distances, normals pointing away."""
    a = np.array
    up, down, right = a([0.0, 1.0]), a([0.0, -1.0]), a([1.0, 0.0])
    eps = ("distance, where an ε added to it (r + ε, max(r, ε), r² + ε …) changes the answer: the "
           "points here are never equal, so there is nothing to guard against.")
    return [
        ((a([0.0, 0.0]), up, a([1.0, 0.0]), up), "a grazing edge: y lies in the plane of x's segment "
         "(n_x ⟂ y − x), where G is exactly 0 (no nan, no error)."),
        ((a([0.0, 0.0]), right, a([0.0, 2.0]), right), "a grazing edge at both ends (n_x and n_y ⟂ y − x), "
         "where G is exactly 0."),
        ((a([0.3, -0.2]), up, a([0.3, -0.2 + 1e-6]), down), "a tiny " + eps),
        ((a([0.0, 0.0]), up, a([3e-4, 4e-4]), right), "a tiny " + eps),
        ((a([0.0, 0.0]), up, a([0.0, 1e6]), down), "a huge distance (‖x − y‖ = 1e6): G is tiny but not 0."),
        ((a([0.0, 0.0]), down, a([0.6, 0.8]), right), "an edge where n_x points away from y: G is the same "
                                                         "as with n_x turned round (two-sided surfaces)."),
    ]


def check_geometry_term(geometry_term) -> None:
    """Exercise 1.1: ``geometry_term(x, nx, y, ny)`` = G(x ↔ y), visibility taken as 1.

    x, y are points (numpy arrays of 2), nx, ny unit normals.  Diagnoses: a missing
    cosine at either end, 1/r² for 1/r, unnormalised directions, signed cosines, cosines
    clamped at zero, constant factors, the wrong normal used at one end.
    """
    head = "Exercise 1.1 (geometry_term)"
    rows = _geometry_inputs()
    names = ("x", "n_x", "y", "n_y")
    got, want, wheres, raw = [], [], [], []
    for x, nx, y, ny, cx, cy, r in rows:
        where = fmt_args(names, (x, nx, y, ny))
        out = call_unchanged(geometry_term, (x, nx, y, ny), names, head, where)
        got.append(as_number(out, head, where))
        raw.append(out)
        want.append(measure_geometry_term(abs(cx), abs(cy), r))
        wheres.append(where)
    got, want = np.array(got), np.array(want)
    cases = _geometry_boundary_cases()
    if accept_or_reject_precision(head, geometry_term, got, want, wheres, raw, cases, names,
                                  reference_geometry_term,
                                  f"✓ Exercise 1.1: geometry_term is correct ({len(rows)} random "
                                  f"pairs of points, {len(cases)} boundary cases)"):
        return
    cx = np.array([row[4] for row in rows])
    cy = np.array([row[5] for row in rows])
    r = np.array([row[6] for row in rows])
    labels = {"cx": "|cos θ_x|", "cy": "|cos θ_y|", "r": "‖x − y‖"}
    planar = ("In the plane, the angle a short piece of segment subtends falls off like an arc's "
              "(arc = radius × angle), not like a patch's solid angle in 3D; and each end contributes "
              "the cosine of its own tilt (docs/conventions.md, \"The geometry term and changes of measure\").")
    known = {
        mistake_key(1, {"r": -1}): ("one power of distance too many: 1/r² instead of 1/r (that is the 3D "
                                    "geometry term).", planar),
        mistake_key(1, {"r": 1}): ("the division by the distance ‖x − y‖ is missing.", planar),
        mistake_key(1, {"r": 2}): ("the cosines are computed from the unnormalised direction y − x "
                                   "(a dot product with y − x is ‖y − x‖ times the cosine).",
                                   "A cosine is a dot product of two unit vectors."),
        mistake_key(1, {"r": -2}): ("two powers of distance too many (1/r³).", planar),
        mistake_key(1, {"cx": -1}): ("the cosine at x is missing.",
                                     planar),
        mistake_key(1, {"cy": -1}): ("the cosine at y is missing.",
                                     planar),
        mistake_key(1, {"cx": -1, "cy": -1}): ("both cosines are missing.", planar),
        mistake_key(1, {"cx": 1}): ("the cosine at x appears twice.", planar),
        mistake_key(1, {"cy": 1}): ("the cosine at y appears twice.", planar),
    }
    d = np.array([row[2] - row[0] for row in rows]) / r[:, None]
    nxs = np.array([row[1] for row in rows])
    nys = np.array([row[3] for row in rows])
    candidates = [
        (np.abs(np.sum(nxs * d, 1)) ** 2 / r, "both cosines are taken with n_x: the cosine at y "
         "is between n_y and the direction to x."),
        (np.abs(np.sum(nys * d, 1)) ** 2 / r, "both cosines are taken with n_y: the cosine at x "
         "is between n_x and the direction to y."),
        (np.abs(np.sum(nxs * nys, 1)) / r, "you used n_x · n_y: the cosines are between each normal "
         "and the direction of the edge x → y."),
    ]
    signs = [
        ("cxcy", cx * cy, "G came out negative: use |cos θ_x| |cos θ_y|, absolute values (flatland's "
         "surfaces are two-sided, and its normals are the segments' front normals, which may point "
         "away from the other point)."),
        ("cx", cx, "G came out negative where n_x points away from y: take |cos θ_x|."),
        ("cy", cy, "G came out negative where n_y points away from x: take |cos θ_y|."),
    ]
    zeros = [
        ((cx < 0) | (cy < 0), "G is 0 wherever a normal points away from the other point: you clamp "
         "the cosines with max(0, cos).  flatland's surfaces are two-sided and its normals are the "
         "segments' front normals: use |cos θ| (visibility is a separate factor, 1 here)."),
    ]
    diagnose_scalar(head, got, want, wheres, {"cx": np.abs(cx), "cy": np.abs(cy), "r": r}, labels,
                    known, signs, zeros, candidates)


def check_angle_to_area(angle_to_area) -> None:
    """Exercise 1.2: ``angle_to_area(pdf_angle, cos_y, dist)`` = p_σ |cos θ_y| / dist.

    Diagnoses: 1/dist² (3D), a missing or inverted cosine, the inverse conversion
    (area → angle), a signed cosine, constant factors.
    """
    head = "Exercise 1.2 (angle_to_area)"
    rng = seeded_rng()
    n = 160
    pdf = np.exp(rng.uniform(np.log(0.01), np.log(20), n))
    cos = rng.uniform(0.05, 1.0, n) * rng.choice([-1, 1], n)
    dist = np.exp(rng.uniform(np.log(0.05), np.log(5), n))
    names = ("pdf_angle", "cos_y", "dist")
    got, wheres, raw = [], [], []
    for p, c, r in zip(pdf, cos, dist):
        where = fmt_args(names, (p, c, r))
        out = call_exercise(angle_to_area, (float(p), float(c), float(r)), head, where)
        got.append(as_number(out, head, where))
        raw.append(out)
        wheres.append(where)
    got = np.array(got)
    want = measure_angle_to_area(pdf, np.abs(cos), dist)
    cases = _angle_to_area_boundary_cases()
    if accept_or_reject_precision(head, angle_to_area, got, want, wheres, raw, cases, names,
                                  reference_angle_to_area,
                                  f"✓ Exercise 1.2: angle_to_area is correct ({n} random inputs, "
                                  f"{len(cases)} boundary cases)"):
        return
    why = ("The same sample, seen as a direction at x or as a point at y, has the same probability: "
           "p_A dℓ = p_σ dθ.  How long is the piece dℓ of y's segment that the directions dθ reach "
           "(section 1)?")
    labels = {"p": "p_σ", "c": "|cos θ_y|", "r": "dist"}
    known = {
        mistake_key(1, {"r": -1}): ("1/dist² instead of 1/dist: the 3D conversion (solid angle → area).", why),
        mistake_key(1, {"r": 1}): ("the division by dist is missing.", why),
        mistake_key(1, {"r": 2}): ("you multiply by dist instead of dividing.", why),
        mistake_key(1, {"c": -1}): ("the cosine at y is missing.", why),
        mistake_key(1, {"c": -2}): ("you divide by |cos θ_y| instead of multiplying.", why),
        mistake_key(1, {"c": -2, "r": 2}): ("this is the inverse conversion, area → angle "
                                            "(p_σ = p_A dist / |cos θ_y|).", why),
        mistake_key(1, {"p": -2, "c": -2, "r": 2}): ("this is the inverse conversion, upside down.", why),
    }
    signs = [("c", cos, "negative where cos_y < 0: a density is never negative; use |cos θ_y| (cos_y "
                        "is signed because it is measured against the front normal).")]
    zeros = [(cos < 0, "0 wherever cos_y < 0: you clamp the cosine at zero.  The cosine is measured "
                       "against the segment's front normal; a ray that hits the back side has "
                       "cos_y < 0 and the same density: use |cos θ_y|.")]
    known[mistake_key(1, {"p": -1})] = ("pdf_angle is missing: the density per metre is the density "
                                        "per radian times a change of measure.", why)
    candidates = [(pdf * dist / cos, "you swapped cos_y and dist (the arguments come in the order "
                                     "pdf_angle, cos_y, dist).")]
    diagnose_scalar(head, got, want, wheres, {"p": pdf, "c": np.abs(cos), "r": dist}, labels, known,
                    signs, zeros, candidates)


def _angle_to_area_boundary_cases():
    """Grazing incidence (p_A = 0), a back-side hit at grazing, tiny and huge distances."""
    eps = ("dist, where an ε added to it (dist + ε, max(dist, ε) …) changes the answer: dist is never 0 "
           "here, so there is nothing to guard against.")
    return [
        ((0.5, 0.0, 1.0), "grazing incidence, cos_y = 0, where the density per metre is exactly 0 (no "
                          "division by the cosine, no nan)."),
        ((0.5, -0.0, 2.0), "grazing incidence on the back side, cos_y = −0.0: the density is 0, not "
                           "nan."),
        ((0.3, 0.6, 1e-7), "a tiny " + eps),
        ((2.0, -1.0, 1e-5), "a tiny " + eps),
        ((0.3, 0.8, 1e7), "a huge distance, dist = 1e7: the density is tiny but not 0."),
        ((1e-12, 1.0, 1.0), "a tiny pdf_angle, 1e-12: the density is 1e-12 per metre, not 0."),
    ]
