"""Checks of lesson 3 (``lessons/03_vpl.py``): a VPL's contribution, clamped.

Exercise 3.1 ``vpl_contribution``: power · min(f_y G f_x, clamp).
"""

from __future__ import annotations

import math

import numpy as np

from .diagnosis import (ExerciseError, RTOL, as_number, call_exercise, diagnose_scalar,
                        first_index, first_seen, fmt_args, mistake_key, say, seeded_rng,
                        unit_vectors)
from .path_integral import reference_geometry_term


def reference_vpl_contribution(y, n_y, power, albedo_y, x, n_x, albedo_x, clamp) -> float:
    """power · min(f_y G(y ↔ x) f_x, clamp) with Lambertian f = ρ/2 (kernels/vpl.py)."""
    c = 0.5 * albedo_y * reference_geometry_term(y, n_y, x, n_x) * 0.5 * albedo_x
    return power * min(c, clamp)


def check_vpl_contribution(vpl_contribution) -> None:
    """Exercise 3.1: ``vpl_contribution(y, n_y, power, albedo_y, x, n_x, albedo_x, clamp)``.

    The contribution of a VPL at y (normal n_y, power β = its light sub-path's
    throughput, Lambertian albedo ρ_y) to the point x (n_x, ρ_x) seen by the camera:
    β · min(c, clamp), c = (ρ_y/2) G(y ↔ x) (ρ_x/2).  ``clamp`` may be ``inf``.
    Diagnoses: ρ/π (3D) for ρ/2, a missing 1/2, the geometry term's mistakes, no
    clamping, clamping β·c or G alone instead of c, max for min.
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
    names = ("y", "n_y", "power", "albedo_y", "x", "n_x", "albedo_x", "clamp")
    got, wheres = [], []
    for row in rows:
        args = row[:8]
        where = fmt_args(names, args)
        call = (args[0].copy(), args[1].copy(), *args[2:4], args[4].copy(), args[5].copy(), *args[6:])
        got.append(as_number(call_exercise(vpl_contribution, call, head, where), head, where))
        wheres.append(where)
    got = np.array(got)
    power, ry, rx, clamp, cy, cx, r, c = (np.array([row[i] for row in rows]) for i in (2, 3, 6, 7, 8, 9, 10, 11))
    want = power * np.minimum(c, clamp)
    if np.allclose(got, want, rtol=RTOL, atol=0):
        say(f"✓ Exercise 3.1: vpl_contribution is correct ({len(rows)} VPL–point pairs, half of "
            "them clamped)")
        return
    free = np.isinf(clamp)
    why = ("The VPL's contribution is β · c with the connection factor c = f_y G(y ↔ x) f_x, "
           "Lambertian f = ρ/2 in the plane (∫ cos θ dθ = 2) and G = |cos θ_y| |cos θ_x| / ‖x − y‖.")
    candidates = [
        (power * c, "no clamping: return power · min(c, clamp), c = f_y G f_x."),
        (np.minimum(power * c, clamp), "you clamp power · c; flatland clamps the connection factor "
         "c = f_y G f_x alone (units m⁻¹·rad⁻²), so that the threshold does not depend on the "
         "VPL's power, i.e. on how many VPLs there are: power · min(c, clamp)."),
        (power * np.maximum(c, clamp), "max(c, clamp): clamping bounds the connection factor from "
         "above, min(c, clamp)."),
        (power * 0.25 * ry * rx * np.minimum(np.abs(cy * cx) / r, clamp),
         "you clamp the geometry term alone; clamp the whole connection factor c = f_y G f_x "
         "(the BSDFs are what makes spiky materials blow up too)."),
    ]
    wanted_free = want[free]
    for values, message in candidates:
        if np.allclose(got, values, rtol=1e-6, atol=1e-300):
            i = first_index(~free & ~np.isclose(got, want, rtol=RTOL, atol=0))
            raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[i], got[i], want[i])}")
    if not np.allclose(got[free], wanted_free, rtol=RTOL, atol=0):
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
            mistake_key(1, {"cy": -1}): ("the cosine at the VPL, |cos θ_y|, is missing.", why),
            mistake_key(1, {"cx": -1}): ("the cosine at x, |cos θ_x|, is missing.", why),
            mistake_key(1, {"ry": -1}): ("the VPL's albedo ρ_y is missing.", why),
            mistake_key(1, {"rx": -1}): ("x's albedo ρ_x is missing.", why),
            mistake_key(1, {"p": -1}): ("the VPL's power is missing.", why),
        }
        signs = [("cycx", cy * cx, "negative: use |cos θ| at both ends (front normals, two-sided "
                                   "surfaces).")]
        zeros = [(((cy < 0) | (cx < 0)), "0 wherever a normal points away: you clamp a cosine at "
                                         "zero; use |cos θ| (two-sided surfaces, front normals).")]
        diagnose_scalar(head + ", unclamped (clamp = inf)", got[free], wanted_free,
                        [w for w, f in zip(wheres, free) if f],
                        {"ry": ry[free], "rx": rx[free], "cy": np.abs(cy[free]), "cx": np.abs(cx[free]),
                         "r": r[free], "p": power[free]}, labels, known, signs, zeros)
    bad = ~np.isclose(got, want, rtol=RTOL, atol=0)
    i = first_index(bad)
    raise ExerciseError(f"{head}: right without clamping, wrong with it.  The clamped contribution is "
                        f"power · min(c, clamp) with c = f_y G f_x.\n{first_seen(wheres[i], got[i], want[i])}")
