"""Checks of lesson 3 (``lessons/03_vpl.py``): a VPL's contribution, clamped.

Exercise 3.1 ``vpl_contribution``: a VPL's power times its clamped connection factor.
"""

from __future__ import annotations

import math

import numpy as np

from .diagnosis import (ExerciseError, RTOL, as_number, call_exercise, diagnose_scalar,
                        first_index, first_seen, fmt, fmt_args, mistake_key, say, seeded_rng,
                        unit_vectors)
from .path_integral import reference_geometry_term


def reference_vpl_contribution(y, n_y, power, albedo_y, x, n_x, albedo_x, clamp) -> float:
    """power · min(f_y G(y ↔ x) f_x, clamp) with Lambertian f = ρ/2 (kernels/vpl.py)."""
    c = 0.5 * albedo_y * reference_geometry_term(y, n_y, x, n_x) * 0.5 * albedo_x
    return power * min(c, clamp)


def _row(y, ny, power, ry, x, nx, rx, clamp_of_c):
    d = x - y
    r = math.hypot(*d)
    cy, cx = float(ny @ d) / r, float(nx @ -d) / r
    c = 0.25 * ry * rx * abs(cy) * abs(cx) / r
    return (y, ny, power, ry, x, nx, rx, clamp_of_c(c), cy, cx, r, c)


def _boundary_rows():
    """Pairs where mistakes show: near a corner (r → 0), grazing at either end, normals
    pointing away from the other point, the factor exactly at the threshold."""
    out = []
    a = 1e-3
    corner = np.array([1.0, -1.0])
    cases = [
        (corner + [-a, 0.0], np.array([0.0, 1.0]), corner + [0.0, a], np.array([-1.0, 0.0])),
        (corner + [-a, 0.0], np.array([0.0, -1.0]), corner + [0.0, a], np.array([1.0, 0.0])),
        (np.array([0.0, 0.0]), np.array([math.sin(1e-3), math.cos(1e-3)]), np.array([1.0, 0.0]),
         np.array([-1.0, 0.0])),
        (np.array([0.0, 0.0]), np.array([-1.0, 0.0]), np.array([1.0, 0.0]),
         np.array([-math.sin(1e-3), math.cos(1e-3)])),
    ]
    for y, ny, x, nx in cases:
        for clamp_of_c in (lambda c: math.inf, lambda c: c * (1 - 1e-6), lambda c: 0.5 * c):
            out.append(_row(y, ny, 3.0, 0.7, x, nx, 0.4, clamp_of_c))
    return out


def check_vpl_contribution(vpl_contribution) -> None:
    """Exercise 3.1: ``vpl_contribution(y, n_y, power, albedo_y, x, n_x, albedo_x, clamp)``.

    The contribution of a VPL at y (normal n_y, power β = its light sub-path's
    throughput, Lambertian albedo ρ_y) to the point x (n_x, ρ_x) seen by the camera,
    its connection factor clamped at ``clamp`` (which may be ``inf``).  Inputs: 200 random
    pairs, half clamped, and boundary pairs (near a corner, grazing at either end, the
    factor exactly at the threshold).  The input arrays must be unchanged by the call.
    Diagnoses: ρ/π (3D) for ρ/2, a missing 1/2, the geometry term's mistakes (1/r², a
    missing cosine, signed or zero-clamped cosines, an unnormalised direction), no
    clamping, clamping β·c or G alone, returning the threshold, max for min.
    """
    head = "Exercise 3.1 (vpl_contribution)"
    rng = seeded_rng()
    rows = []
    while len(rows) < 200:
        y, x = rng.uniform(-1, 1, (2, 2))
        ny, nx = unit_vectors(rng, 2)
        d = x - y
        r = math.hypot(*d)
        cy, cx = float(ny @ d) / r, float(nx @ -d) / r
        if r < 0.01 or min(abs(cy), abs(cx)) < 0.05:
            continue
        ry, rx = rng.uniform(0.1, 1, 2)
        power = float(np.exp(rng.uniform(np.log(0.1), np.log(30))))
        c = 0.25 * ry * rx * abs(cy) * abs(cx) / r
        clamp = math.inf if len(rows) % 2 == 0 else c * float(np.exp(rng.uniform(np.log(0.2), np.log(5))))
        rows.append((y, ny, power, float(ry), x, nx, float(rx), clamp, cy, cx, r, c))
    rows += _boundary_rows()
    names = ("y", "n_y", "power", "albedo_y", "x", "n_x", "albedo_x", "clamp")
    got, wheres = [], []
    for row in rows:
        args = row[:8]
        where = fmt_args(names, args)
        call = (args[0].copy(), args[1].copy(), *args[2:4], args[4].copy(), args[5].copy(), *args[6:])
        got.append(as_number(call_exercise(vpl_contribution, call, head, where), head, where))
        _check_unchanged(head, names, args, call, where)
        wheres.append(where)
    got = np.array(got)
    power, ry, rx, clamp, cy, cx, r, c = (np.array([row[i] for row in rows]) for i in (2, 3, 6, 7, 8, 9, 10, 11))
    want = power * np.minimum(c, clamp)
    if np.allclose(got, want, rtol=RTOL, atol=0):
        say(f"✓ Exercise 3.1: vpl_contribution is correct ({len(rows)} VPL–point pairs, clamped and "
            "not, corners and grazing angles included)")
        return
    free = np.isinf(clamp)
    why = ("In the plane a Lambertian BSDF is f = ρ/2 (∫ cos θ dθ = 2) and the geometry term has "
           "one power of the distance (lesson 1; docs/conventions.md).")
    over = ~free & (got > power * clamp * (1 + 1e-6))
    candidates = [
        (power * c, "no clamping: your contribution exceeds power · clamp where clamp is finite "
         "(the clamp argument is ignored)."),
        (np.minimum(power * c, clamp), "you clamp power · c; flatland clamps the connection factor "
         "c alone (units m⁻¹·rad⁻²), so that the threshold does not depend on the VPL's power, "
         "i.e. on how many VPLs share the light's power."),
        (np.where(c > clamp, clamp, power * c), "where the connection factor exceeds the threshold "
         "you return the threshold itself: the VPL's power is lost from the clamped contributions "
         "(the clamp bounds the connection factor, which the power still multiplies)."),
        (power * np.maximum(c, clamp), "you take the larger of c and clamp: clamping bounds the "
         "connection factor from above."),
        (power * 0.25 * ry * rx * np.minimum(np.abs(cy * cx) / r, clamp),
         "you clamp the geometry term alone; the threshold bounds the whole connection factor, "
         "BSDFs included (spiky materials blow up too)."),
    ]
    for values, message in candidates:
        if np.allclose(got, values, rtol=1e-6, atol=1e-300):
            i = first_index(~free & ~np.isclose(got, want, rtol=RTOL, atol=0))
            raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[i], got[i], want[i])}")
    if not np.allclose(got[free], want[free], rtol=RTOL, atol=0):
        _diagnose_unclamped(head, got[free], want[free], [w for w, f in zip(wheres, free) if f],
                            {"ry": ry[free], "rx": rx[free], "cy": cy[free], "cx": cx[free],
                             "r": r[free], "p": power[free]}, why)
    bad = ~np.isclose(got, want, rtol=RTOL, atol=0)
    i = first_index(bad)
    what = ("above power · clamp: the clamp does not bound the contribution" if over.any() else
            "not the clamped contribution where the connection factor exceeds the threshold")
    raise ExerciseError(f"{head}: right without clamping (clamp = inf), wrong with it: {what}.\n"
                        f"{first_seen(wheres[i], got[i], want[i])}")


def _check_unchanged(head, names, args, call, where) -> None:
    """The student's function must not write into its input arrays (the lesson reuses them)."""
    for name, before, after in zip(names, args, call):
        if isinstance(before, np.ndarray) and not np.array_equal(before, after):
            raise ExerciseError(
                f"{head}: your function changes its input {name} (from {fmt(before)} to {fmt(after)}): "
                "an in-place operation such as d = x; d -= y writes into the caller's array, and "
                "the lesson uses the same x and the same VPLs for every clamp and every pixel.  "
                f"Compute new arrays instead.\n  on the input {where}")


def _sign_patterns(cy, cx):
    """(mask, which) for every way of using a signed cosine: the inputs where its sign differs
    from the two-sided |cos| (either orientation of the direction at each end)."""
    out = []
    for sy, sx, which in ((1, 0, "at the VPL (θ_y)"), (-1, 0, "at the VPL (θ_y)"),
                          (0, 1, "at x (θ_x)"), (0, -1, "at x (θ_x)"),
                          (1, 1, "at both ends"), (1, -1, "at both ends"),
                          (-1, 1, "at both ends"), (-1, -1, "at both ends")):
        ly = sy * cy < 0 if sy else np.zeros(len(cy), bool)
        lx = sx * cx < 0 if sx else np.zeros(len(cx), bool)
        out.append((ly, lx, which))
    return out


def _diagnose_unclamped(head, got, want, wheres, q, why) -> None:
    """Explain a wrong unclamped contribution (clamp = inf); q holds the signed cosines."""
    cy, cx = q["cy"], q["cx"]
    zero = (got == 0) & (want != 0)
    neg = np.sign(got) == -np.sign(want)
    if zero.any() or neg.any():
        two_sided = ("Flatland's surfaces scatter from both sides, and the VPL was lit from the side "
                     "that faces x: neither cosine of the connection may vanish or change sign "
                     "with the orientation of the normals (docs/conventions.md).")
        for ly, lx, which in _sign_patterns(cy, cx):
            if zero.any() and np.array_equal(zero, ly | lx):
                i = first_index(zero)
                raise ExerciseError(
                    f"{head}, unclamped (clamp = inf): 0 wherever a normal points away from the other "
                    f"point: you clamp the cosine {which} at zero (max(cos, 0)).  {two_sided}\n"
                    f"{first_seen(wheres[i], got[i], want[i])}")
            if neg.any() and np.array_equal(neg, ly ^ lx):
                i = first_index(neg)
                raise ExerciseError(
                    f"{head}, unclamped (clamp = inf): negative wherever the normals' orientation "
                    f"flips a cosine: you use the signed cosine {which} (n · direction, without "
                    f"absolute value).  {two_sided}\n{first_seen(wheres[i], got[i], want[i])}")
    labels = {"ry": "ρ_y", "rx": "ρ_x", "cy": "|cos θ_y|", "cx": "|cos θ_x|", "r": "‖x − y‖",
              "p": "power"}
    rho = "the 3D Lambertian BRDF; in the plane f = ρ/2 (docs/conventions.md)"
    known = {
        mistake_key((2 / math.pi) ** 2, {}): (f"both BSDFs are ρ/π, {rho}.", why),
        mistake_key(2 / math.pi, {}): (f"one BSDF is ρ/π, {rho}.", why),
        mistake_key(4.0, {}): ("the 1/2 of f = ρ/2 is missing at both ends.", why),
        mistake_key(2.0, {}): ("the 1/2 of f = ρ/2 is missing at one end.", why),
        mistake_key(1, {"r": -1}): ("1/r² instead of 1/r in G: that is the 3D geometry term.", why),
        mistake_key(1, {"r": 1}): ("the 1/‖x − y‖ of G is missing.", why),
        mistake_key(1, {"r": 2}): ("yours is ‖x − y‖² times too large: the cosines are taken with "
                                   "the unnormalised direction x − y.", why),
        mistake_key(1, {"cy": -1}): ("the cosine at the VPL, |cos θ_y|, is missing.", why),
        mistake_key(1, {"cx": -1}): ("the cosine at x, |cos θ_x|, is missing.", why),
        mistake_key(1, {"ry": -1}): ("the VPL's albedo ρ_y is missing.", why),
        mistake_key(1, {"rx": -1}): ("x's albedo ρ_x is missing.", why),
        mistake_key(1, {"p": -1}): ("the VPL's power is missing.", why),
    }
    factors = {**q, "cy": np.abs(cy), "cx": np.abs(cx)}
    diagnose_scalar(head + ", unclamped (clamp = inf)", got, want, wheres, factors, labels, known)
