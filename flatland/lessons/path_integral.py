"""Checks of lesson 1 (``lessons/01_path_integral.py``): the geometry term and the change of measure.

Exercises 1.1 ``geometry_term`` (G in the plane: one power of distance) and 1.2
``angle_to_area`` (a density per radian as a density per metre).
"""

from __future__ import annotations

import math

import numpy as np

from .diagnosis import (RTOL, as_number, call_exercise, diagnose_scalar, fmt_args, mistake_key,
                        say, seeded_rng, unit_vectors)


def reference_geometry_term(x, nx, y, ny) -> float:
    """G(x ↔ y) = |cos θ_x| |cos θ_y| / ‖x − y‖ (visibility 1): one power of distance in 2D."""
    d = np.asarray(y, float) - np.asarray(x, float)
    r = math.hypot(d[0], d[1])
    w = d / r
    return abs(float(np.dot(nx, w))) * abs(float(np.dot(ny, w))) / r


def reference_angle_to_area(pdf_angle, cos_y, dist) -> float:
    """p_A(y) = p_σ(ω) |cos θ_y| / ‖x − y‖ (docs/conventions.md)."""
    return pdf_angle * abs(cos_y) / dist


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


def check_geometry_term(geometry_term) -> None:
    """Exercise 1.1: ``geometry_term(x, nx, y, ny)`` = G(x ↔ y), visibility taken as 1.

    x, y are points (numpy arrays of 2), nx, ny unit normals.  Diagnoses: a missing
    cosine at either end, 1/r² for 1/r, unnormalised directions, signed cosines, cosines
    clamped at zero, constant factors, the wrong normal used at one end.
    """
    head = "Exercise 1.1 (geometry_term)"
    rows = _geometry_inputs()
    names = ("x", "n_x", "y", "n_y")
    got, want, wheres = [], [], []
    for x, nx, y, ny, cx, cy, r in rows:
        where = fmt_args(names, (x, nx, y, ny))
        got.append(as_number(call_exercise(geometry_term, (x.copy(), nx.copy(), y.copy(), ny.copy()), head, where),
                             head, where))
        want.append(abs(cx) * abs(cy) / r)
        wheres.append(where)
    got, want = np.array(got), np.array(want)
    if np.allclose(got, want, rtol=RTOL, atol=0):
        say(f"✓ Exercise 1.1: geometry_term is correct ({len(rows)} random pairs of points)")
        return
    cx = np.array([row[4] for row in rows])
    cy = np.array([row[5] for row in rows])
    r = np.array([row[6] for row in rows])
    labels = {"cx": "|cos θ_x|", "cy": "|cos θ_y|", "r": "‖x − y‖"}
    planar = ("In the plane G = V |cos θ_x| |cos θ_y| / ‖x − y‖ (docs/conventions.md): a small "
              "segment dℓ at distance r subtends the angle |cos θ_y| dℓ / r, not dA / r² as in 3D.")
    known = {
        mistake_key(1, {"r": -1}): ("one power of distance too many: 1/r² instead of 1/r (that is the 3D "
                                    "geometry term).", planar),
        mistake_key(1, {"r": 1}): ("the division by the distance ‖x − y‖ is missing.", planar),
        mistake_key(1, {"r": 2}): ("the cosines are computed from the unnormalised direction y − x: "
                                   "n·(y − x) = ‖y − x‖ cos θ.",
                                   "Divide y − x by its length before taking the dot products."),
        mistake_key(1, {"r": -2}): ("two powers of distance too many (1/r³).", planar),
        mistake_key(1, {"cx": -1}): ("the cosine at x, |cos θ_x| = |n_x · (y − x)| / ‖y − x‖, is missing.",
                                     planar),
        mistake_key(1, {"cy": -1}): ("the cosine at y, |cos θ_y| = |n_y · (x − y)| / ‖x − y‖, is missing.",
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
    got, wheres = [], []
    for p, c, r in zip(pdf, cos, dist):
        where = fmt_args(names, (p, c, r))
        got.append(as_number(call_exercise(angle_to_area, (float(p), float(c), float(r)), head, where), head, where))
        wheres.append(where)
    got = np.array(got)
    want = pdf * np.abs(cos) / dist
    if np.allclose(got, want, rtol=RTOL, atol=0):
        say(f"✓ Exercise 1.2: angle_to_area is correct ({n} random inputs)")
        return
    why = ("From x, the directions dθ reach the arc length dℓ = ‖x − y‖ dθ / |cos θ_y| at y, so "
           "p_A(y) = p_σ(ω) dθ/dℓ = p_σ |cos θ_y| / ‖x − y‖ (one power of distance in 2D).")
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
    diagnose_scalar(head, got, want, wheres, {"p": pdf, "c": np.abs(cos), "r": dist}, labels, known,
                    signs, zeros)
