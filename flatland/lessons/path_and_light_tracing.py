"""Checks of lesson 2 (``lessons/02_path_and_light_tracing.py``): next event and light tracing.

Exercises 2.1 ``next_event_point_light`` (the radiance a point light gives a surface
point) and 2.2 ``light_tracing_contribution`` (a light vertex connected to the
pinhole: its pixel and its value, with W_e = 1/(Δu cos³θ)).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .diagnosis import (ExerciseError, RTOL, as_number, diagnose_scalar, first_index, fmt,
                        fmt_args, mistake_key, say, seeded_rng, unit_vectors)
from .path_integral import (accept_or_reject_precision, call_unchanged, reject_low_precision,
                            single_precision)


def reference_next_event_point_light(x, n_x, f_x, light_pos, intensity) -> float:
    """L(x → camera) from a point light: f_s · E, E = I |cos θ_x| / r (visibility 1)."""
    d = np.asarray(light_pos, float) - np.asarray(x, float)
    r = math.hypot(d[0], d[1])
    return f_x * intensity * abs(float(np.dot(n_x, d))) / r / r


def check_next_event_point_light(next_event_point_light) -> None:
    """Exercise 2.1: ``next_event_point_light(x, n_x, f_x, light_pos, intensity)``.

    The radiance that x reflects toward the camera from a point light of intensity I,
    f_s · I |cos θ_x| / ‖light − x‖ (visibility 1, x seen from the lit side).
    Diagnoses: 1/r² (3D), a missing cosine, signed or clamped cosines, a forgotten
    f_s or I, stray factors of 2π (the light's direction pdf) or π.
    """
    head = "Exercise 2.1 (next_event_point_light)"
    rng = seeded_rng()
    rows = []
    while len(rows) < 160:
        x, lp = rng.uniform(-2, 2, (2, 2))
        (n,) = unit_vectors(rng, 1)
        d = lp - x
        r = math.hypot(*d)
        c = float(n @ d) / r
        if r < 0.05 or abs(c) < 0.05:
            continue
        rows.append((x, n, float(rng.uniform(0.05, 0.5)), lp, float(rng.uniform(0.2, 5)), c, r))
    names = ("x", "n_x", "f_x", "light_pos", "intensity")
    got, wheres, raw = [], [], []
    for x, n, f, lp, I, c, r in rows:
        where = fmt_args(names, (x, n, f, lp, I))
        out = call_unchanged(next_event_point_light, (x, n, f, lp, I), names, head, where)
        got.append(as_number(out, head, where))
        raw.append(out)
        wheres.append(where)
    got = np.array(got)
    f, I, c, r = (np.array([row[i] for row in rows]) for i in (2, 4, 5, 6))
    want = f * I * np.abs(c) / r
    cases = _next_event_boundary_cases()
    if accept_or_reject_precision(head, next_event_point_light, got, want, wheres, raw, cases, names,
                                  reference_next_event_point_light,
                                  f"✓ Exercise 2.1: next_event_point_light is correct ({len(rows)} "
                                  f"random inputs, {len(cases)} boundary cases)"):
        return
    why = ("A point light of intensity I (W·rad⁻¹) sends its power 2πI out over circles around it; "
           "the irradiance is the power crossing a short piece of x's segment per unit length, and the "
           "radiance x reflects toward the camera is f_s times the irradiance.")
    labels = {"f": "f_x", "I": "I", "c": "|cos θ_x|", "r": "r"}
    known = {
        mistake_key(1, {"r": -1}): ("1/r² instead of 1/r: that is the 3D point light's falloff.", why),
        mistake_key(1, {"r": 1}): ("the division by the distance r is missing.", why),
        mistake_key(1, {"r": 2}): ("the cosine is computed from the unnormalised direction "
                                   "light − x (a dot product with light − x is r times the cosine).", why),
        mistake_key(1, {"c": -1}): ("the cosine at x is missing.", why),
        mistake_key(1, {"f": -1}): ("the BSDF value f_x is missing: E is the irradiance, the reflected "
                                    "radiance is f_x · E.", why),
        mistake_key(1, {"I": -1}): ("the intensity is missing.", why),
        mistake_key(2 * math.pi, {}): ("a factor 2π too many: next-event estimation evaluates the light "
                                       "directly, no direction pdf (1/(2π)) is involved.", why),
        mistake_key(1 / (2 * math.pi), {}): ("a factor 1/(2π) too many: I is already per radian.", why),
        mistake_key(1 / math.pi, {}): ("a factor 1/π too many (a 3D habit: ρ/π is the 3D "
                                       "Lambertian BSDF, and f_x is given).", why),
        mistake_key(math.pi, {}): ("a factor π too many.", why),
        mistake_key(2, {}): ("a factor 2 too many (f_x is the BSDF value already, ρ/2 included).", why),
        mistake_key(0.5, {}): ("a factor 1/2 too many (f_x is the BSDF value already, ρ/2 included).", why),
        mistake_key(1, {"r": -2}): ("1/r³: a power of distance for the falloff and the unnormalised "
                                    "direction's r on top of the 3D 1/r²?", why),
    }
    signs = [("c", c, "negative where n_x points away from the light: use |cos θ_x| (normals are the "
                      "segments' front normals; surfaces are two-sided).")]
    zeros = [(c < 0, "0 wherever n_x points away from the light: you clamp the cosine at zero.  "
                     "flatland's normals are front normals and surfaces are two-sided: here the "
                     "camera sees x from the lit side, so use |cos θ_x|.")]
    diagnose_scalar(head, got, want, wheres, {"f": f, "I": I, "c": np.abs(c), "r": r}, labels, known,
                    signs, zeros)


def _next_event_boundary_cases():
    """Grazing light (E = 0 exactly), the light on the back side, tiny and huge distances."""
    a = np.array
    up = a([0.0, 1.0])
    eps = ("distance to the light, where an ε added to it (r + ε, max(r, ε), r² + ε …) changes the "
           "answer: x is never at the light here, so there is nothing to guard against.")
    return [
        ((a([0.1, 0.2]), up, 0.3, a([0.1, 0.2 + 1e-6]), 1.0), "a tiny " + eps),
        ((a([0.0, 0.0]), up, 0.3, a([3e-4, 4e-4]), 1.0), "a tiny " + eps),
        ((a([0.0, 0.0]), up, 0.4, a([2.0, 0.0]), 1.0), "grazing light: the light lies in the plane of "
         "x's segment (n_x ⟂ light − x), where the irradiance is exactly 0 (no nan, no error)."),
        ((a([0.0, 0.0]), up, 0.4, a([0.5, -1.0]), 2.0), "a light on the back side of n_x (the front "
         "normal; the surface is two-sided)."),
        ((a([0.0, 0.0]), up, 0.3, a([0.0, 1e7]), 5.0), "a huge distance to the light, 1e7: the "
         "radiance is tiny but not 0."),
        ((a([0.0, 0.0]), up, 0.0, a([0.0, 1.0]), 1.0), "a black surface, f_x = 0: the radiance is 0."),
    ]


@lru_cache(maxsize=None)
def _camera_scene(position, look_at, fov, pixels):
    from ..scene import Camera, Material, Scene, Shape, compile_scene
    cam = Camera(position=position, look_at=look_at, fov=fov, pixels=pixels)
    scene = Scene(camera=cam, materials={"lamp": Material("lamp", emission=1.0)},
                  shapes=[Shape([(50.0, 50.0), (51.0, 50.0)], "lamp")], name="camera only")
    return cam, compile_scene(scene)


def reference_light_tracing_contribution(y, n_y, f_y, beta, camera):
    """(pixel, β f_y G(y ↔ c) W_e) of a light sub-path vertex y connected to a pinhole.

    Pixel and W_e = 1/(Δu cos³θ) come from flatland's camera kernel; (−1, 0) when y
    is behind the camera or outside the field of view (visibility 1).
    """
    from ..kernels.camera import camera_importance
    _, sd = _camera_scene(tuple(camera.position), tuple(camera.look_at), camera.fov, camera.pixels)
    c = np.asarray(camera.position, float)
    d = np.asarray(y, float) - c
    r = math.hypot(d[0], d[1])
    w = d / r
    We, pixel = camera_importance(sd, c[0], c[1], w[0], w[1])
    if pixel < 0:
        return -1, 0.0
    cos_c = float(w @ camera.direction)
    cos_y = abs(float(np.dot(n_y, w)))
    return int(pixel), beta * f_y * cos_y * cos_c / r * We


def check_light_tracing_contribution(light_tracing_contribution) -> None:
    """Exercise 2.2: ``light_tracing_contribution(y, n_y, f_y, beta, camera)`` → (pixel, value).

    A light sub-path vertex y (normal n_y, throughput β, BSDF value f_y toward the
    camera) connected to the pinhole ``camera`` (a :class:`flatland.Camera`): the pixel
    it lands in and β f_y G(y ↔ c) W_e; (−1, 0.0) outside the view.  The vertices
    include, for every camera, points just outside each edge of the view and just either
    side of pixel edges.  Diagnoses, for the pixel: mirrored index, off by one, rounding
    to the nearest or up, int() truncation (which puts points just left of the view in
    pixel 0), pixel P accepted, equal angles for equal steps of u = tan θ, points outside
    the view not rejected; for the value: cos⁴ (3D) for cos³, a missing cosine at either
    end, a signed or clamped cosine at y, 1/r², a missing Δu, float32; and inputs changed
    in place.
    """
    head = "Exercise 2.2 (light_tracing_contribution)"
    cams, rows = _light_tracing_inputs(seeded_rng())
    names = ("y", "n_y", "f_y", "beta", "camera")
    gp, gv, wp, wv, wheres, raw = [], [], [], [], [], []
    for cam, y, n, f, beta, theta, r in rows:
        where = fmt_args(names[:4], (y, n, f, beta)) + (f", camera = Camera(position={fmt(np.asarray(cam.position))}, "
                                                        f"direction={fmt(cam.direction)}, fov={cam.fov:g}, pixels={cam.pixels})")
        with np.errstate(all="ignore"):
            out = call_unchanged(light_tracing_contribution, (y, n, f, beta, cam), names, head, where)
        try:
            pixel, value = out
        except (TypeError, ValueError):
            raise ExerciseError(f"{head}: should return a pair (pixel, value), got {out!r}\n"
                                f"  on the input {where}") from None
        try:
            if isinstance(pixel, (float, np.floating)) and not float(pixel).is_integer():
                raise ValueError
            pixel = int(pixel)
        except (TypeError, ValueError, OverflowError):
            raise ExerciseError(f"{head}: the pixel should be a whole number (−1 outside the view), "
                                f"got {pixel!r}\n  on the input {where}") from None
        gp.append(pixel)
        gv.append(as_number(value, head, where, "a number as the value"))
        raw.append(value)
        p, v = reference_light_tracing_contribution(y, n, f, beta, cam)
        wp.append(p)
        wv.append(v)
        wheres.append(where)
    gp, gv, wp, wv = map(np.array, (gp, gv, wp, wv))
    if np.array_equal(gp, wp) and np.allclose(gv, wv, rtol=RTOL, atol=0) and not any(map(single_precision, raw)):
        say(f"✓ Exercise 2.2: light_tracing_contribution is correct ({len(rows)} vertices, "
            f"{len(cams)} cameras, view and pixel edges included)")
        return
    _diagnose_light_tracing_pixels(head, gp, wp, wheres, rows)
    inside = wp >= 0
    outside = ~inside
    if np.any((gp[outside] >= 0) | (gv[outside] != 0)):
        _diagnose_outside(head, gp, gv, wheres, rows, outside)
    theta = np.array([row[5] for row in rows])
    r = np.array([row[6] for row in rows])
    P = np.array([row[0].pixels for row in rows])
    du = np.array([row[0].pixel_width for row in rows])
    cos_c = np.cos(theta)
    cos_y_signed = np.array([float(row[2] @ ((row[1] - np.asarray(row[0].position)) / row[6])) for row in rows])
    cos_y = np.abs(cos_y_signed)
    f = np.array([row[3] for row in rows])
    beta = np.array([row[4] for row in rows])
    sel = inside
    sel_wheres = [w for w, s in zip(wheres, sel) if s]
    reject_low_precision(head, gv[sel], wv[sel], sel_wheres, [v for v, s in zip(raw, sel) if s])
    why = ("The value is the factors of f_j on the connection: β, f_y, the geometry term of the edge "
           "y ↔ c (the camera has no surface: its cosine is the one from the view direction) and the "
           "camera's importance W_e, whose powers of cos θ come from du = dθ / cos²θ and from the "
           "pixel being a mean over its width Δu (docs/conventions.md, \"Camera and pixels\").")
    labels = {"cc": "cos θ", "cy": "|cos θ_y|", "r": "r", "du": "Δu", "P": "P",
              "f": "f_y", "b": "β", "th": "tan(φ/2)"}
    known = {
        mistake_key(1, {"cc": -1}): ("your value is 1/cos θ too large: either W_e = 1/(Δu cos⁴θ), which is "
                                     "the 3D importance (in the plane it has cos³θ), or the cosine at the "
                                     "camera is missing from G.", why),
        mistake_key(1, {"cc": 1}): ("your value has one cos θ too many: W_e with cos²θ for cos³θ, or "
                                    "the cosine at the camera counted twice.", why),
        mistake_key(1, {"cc": 2}): ("your value is cos²θ too small: W_e's 1/cos³θ is missing, or written as "
                                    "1/cos θ.", why),
        mistake_key(1, {"cc": 3}): ("W_e's 1/cos³θ is missing.", why),
        mistake_key(1, {"r": -1}): ("1/r² instead of 1/r: that is the 3D geometry term.", why),
        mistake_key(1, {"r": 1}): ("the 1/r of the geometry term is missing.", why),
        mistake_key(1, {"r": 2}): ("the cosines are computed from the unnormalised direction y − c (a dot "
                                   "product with y − c is r times the cosine).", why),
        mistake_key(1, {"du": 1}): ("the 1/Δu of W_e is missing (Δu = camera.pixel_width, the pixel's "
                                    "width on the image line).", why),
        mistake_key(1, {"du": -1}): ("one 1/Δu too many: W_e has one.", why),
        mistake_key(1, {"P": -1}): ("you divide by the image's full width 2 tan(φ/2) instead of the pixel's "
                                    "width Δu.", why),
        mistake_key(1, {"cy": -1}): ("the cosine at y is missing from G.", why),
        mistake_key(1, {"f": -1}): ("f_y is missing.", why),
        mistake_key(1, {"b": -1}): ("the throughput β is missing.", why),
        mistake_key(2 * math.pi, {}): ("a factor 2π too many: β already holds the light's 1/p_σ.", why),
        mistake_key(1 / (2 * math.pi), {}): ("a factor 1/(2π) too many: β already holds the light's "
                                             "direction pdf.", why),
    }
    signs = [("cy", cos_y_signed[sel], "negative where n_y faces away from the camera: the cosine at y "
                                       "is taken in absolute value (flatland's normals are front normals; "
                                       "surfaces are two-sided).")]
    zeros = [(cos_y_signed[sel] < 0, "0 wherever n_y faces away from the camera: you clamp the cosine at y "
                                     "at zero.  flatland's normals are front normals and its surfaces "
                                     "two-sided: take the cosine in absolute value.")]
    fac = {"cc": cos_c, "cy": cos_y, "r": r, "du": du, "P": P.astype(float), "f": f, "b": beta}
    diagnose_scalar(head, gv[sel], wv[sel], sel_wheres, {k: v[sel] for k, v in fac.items()}, labels, known,
                    signs, zeros)


def _image_coordinate(rows):
    """x = (u + tan(φ/2)) / Δu of every row: pixel j holds j ≤ x < j + 1."""
    return np.array([(math.tan(row[5]) + row[0].tan_half) / row[0].pixel_width for row in rows])


def _diagnose_outside(head, gp, gv, wheres, rows, outside):
    """Raise an ExerciseError for a vertex outside the view that got a pixel or a value."""
    P = np.array([row[0].pixels for row in rows])
    x = _image_coordinate(rows)
    wrong = outside & ((gp >= 0) | (gv != 0))
    i = first_index(wrong)
    seen = f"  on the input {wheres[i]} you returned ({gp[i]}, {fmt(gv[i])})."
    in_pixel = outside & (gp >= 0)
    behind = np.array([abs(row[5]) >= math.pi / 2 for row in rows])
    if in_pixel.any():
        j = first_index(in_pixel)
        seen = f"  on the input {wheres[j]} you returned ({gp[j]}, {fmt(gv[j])})."
        if np.all((gp[wrong] == 0) & (x[wrong] > -1) & (x[wrong] < 0)):
            raise ExerciseError(f"{head}: a vertex just left of the view lands in pixel 0: int() truncates "
                                f"toward zero, so −1 < (u + tan(φ/2)) / Δu < 0 becomes 0 instead of a "
                                f"pixel left of pixel 0.  Round toward −∞, or test u itself against the "
                                f"view.\n{seen}")
        if np.all((gp[wrong] == P[wrong]) & ~behind[wrong]):
            raise ExerciseError(f"{head}: a vertex just right of the view lands in pixel P = camera.pixels, "
                                f"which does not exist: the pixels are 0 … P − 1, and the right edge of "
                                f"the view, u = tan(φ/2), belongs to none.\n{seen}")
        if np.all(behind[wrong]):
            raise ExerciseError(f"{head}: a vertex behind the camera (ω · d ≤ 0) got a pixel: the ray from "
                                f"it reaches the image line through the back of the camera, which a "
                                f"pinhole does not see.\n{seen}")
    raise ExerciseError(f"{head}: this vertex is outside the camera's view (behind it, or "
                        f"|u| ≥ tan(φ/2)): return (−1, 0.0).\n{seen}")


def _light_tracing_inputs(rng):
    """(cameras, rows): five pinholes, and 36 light vertices for each, 30 of them in view;
    a row is (camera, y, n_y, f_y, β, θ, r) with θ the angle at the camera, r the distance."""
    from ..scene import Camera
    cams = []
    for fov, P in ((70.0, 16), (40.0, 64), (110.0, 9), (90.0, 32), (25.0, 5)):
        pos = rng.uniform(-1, 1, 2)
        look = pos + unit_vectors(rng, 1)[0]
        cams.append(Camera(position=tuple(pos), look_at=tuple(look), fov=fov, pixels=P))
    rows = []
    for cam in cams:
        half = math.radians(cam.fov) / 2
        for j in range(36):
            inside = j < 30
            theta = rng.uniform(-half, half) * 0.98 if inside else \
                rng.choice([-1, 1]) * rng.uniform(half * 1.05, math.pi * 0.97)
            r = math.exp(rng.uniform(math.log(0.1), math.log(4)))
            d, rt = cam.direction, cam.right
            w = math.cos(theta) * d + math.sin(theta) * rt
            y = np.asarray(cam.position) + r * w
            (n,) = unit_vectors(rng, 1)
            if abs(float(n @ w)) < 0.05:
                n = -w + 0.1 * rt
                n = n / np.hypot(*n)
            rows.append((cam, y, n, float(rng.uniform(0.05, 0.5)), float(rng.uniform(0.5, 20)), theta, r))
        rows += _edge_rows(rng, cam)
    return cams, rows


def _edge_rows(rng, cam):
    """Vertices where pixel mistakes live: just outside each edge of the view (within one
    pixel), just inside it, and just either side of three inner pixel edges."""
    T, du, P = cam.tan_half, cam.pixel_width, cam.pixels
    tiny = 1e-6 * du
    us = [-T - 0.5 * du, -T - 0.05 * du, -T - tiny, -T + tiny, T - tiny, T + tiny, T + 0.05 * du,
          T + 0.5 * du]
    for j in sorted({1, P // 2, P - 1} - {0, P}):
        us += [-T + j * du - tiny, -T + j * du + tiny]
    rows = []
    for u in us:
        theta = math.atan(u)
        r = math.exp(rng.uniform(math.log(0.2), math.log(3)))
        w = math.cos(theta) * cam.direction + math.sin(theta) * cam.right
        y = np.asarray(cam.position) + r * w
        (n,) = unit_vectors(rng, 1)
        if abs(float(n @ w)) < 0.05:
            n = -w
        rows.append((cam, y, n, float(rng.uniform(0.05, 0.5)), float(rng.uniform(0.5, 20)), theta, r))
    return rows


def _diagnose_light_tracing_pixels(head, gp, wp, wheres, rows):
    """Raise an ExerciseError if a vertex in view got the wrong pixel (mirrored, off by one,
    equal steps of the angle, …)."""
    P = np.array([row[0].pixels for row in rows])
    theta = np.array([row[5] for row in rows])
    inside = wp >= 0
    conv = ("Pixel j covers u ∈ [−tan(φ/2) + jΔu, −tan(φ/2) + (j+1)Δu) on the image line at unit "
            "distance, u = (ω·r)/(ω·d) = tan θ with r = camera.right (d turned clockwise); "
            "pixel 0 is the leftmost (docs/conventions.md).")
    if not np.array_equal(gp[inside], wp[inside]):
        bad = inside & (gp != wp)
        i = first_index(bad)
        seen = f"  First seen at {wheres[i]}: your pixel {gp[i]}, right pixel {wp[i]}."
        angle_pixel = np.floor((theta + np.radians([row[0].fov for row in rows]) / 2)
                               / (np.radians([row[0].fov for row in rows]) / P)).astype(int)
        if np.array_equal(gp[inside], (P - 1 - wp)[inside]):
            raise ExerciseError(f"{head}: the pixel index is mirrored (you count from the right).\n"
                                f"  {conv}\n{seen}")
        x = _image_coordinate(rows)
        for other, what in ((np.round(x), "you round to the nearest pixel: pixel j is the whole interval "
                                          "j ≤ (u + tan(φ/2)) / Δu < j + 1, so round down"),
                            (np.floor(x) + 1, "your pixels are one too far right: you round up "
                                              "(ceil), or count the pixels from 1; pixel 0 is the "
                                              "leftmost, and pixel j is the interval j ≤ (u + tan(φ/2)) "
                                              "/ Δu < j + 1"),
                            (np.floor(x) - 1, "your pixels are one too far left: pixel 0 starts at the left "
                                              "edge of the view, u = −tan(φ/2)")):
            other = np.where((other >= 0) & (other < P), other, -1).astype(int)   # rejected off the image
            if np.array_equal(gp[inside], other[inside]):
                raise ExerciseError(f"{head}: {what}.\n  {conv}\n{seen}")
        returned = inside & (gp >= 0)
        if np.all(np.abs(gp - wp)[returned] <= 1) and not np.array_equal(gp[returned], wp[returned]):
            raise ExerciseError(f"{head}: the pixel is off by one on some inputs (rounding, or the "
                                f"origin of u).\n  {conv}\n{seen}")
        if np.array_equal(gp[inside], np.clip(angle_pixel, 0, P - 1)[inside]):
            raise ExerciseError(f"{head}: your pixels are equal steps of the angle θ; they are equal "
                                f"steps of u = tan θ on the image line.\n  {conv}\n{seen}")
        raise ExerciseError(f"{head}: wrong pixel for a vertex inside the view.\n  {conv}\n{seen}")
