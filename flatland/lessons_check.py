"""Checks for the exercises of the lessons (``lessons/*.py``), and their figure output.

Every exercise of a lesson is one function the student writes.  ``check_<name>(fn)``
calls it on inputs drawn with a fixed seed, compares each answer with flatland's own,
and then either prints one line, ``✓ Exercise 1.1: geometry_term is correct (…)``, or
raises :class:`ExerciseError` (an ``AssertionError``) whose message names the mistake
and shows the input where it showed::

    Exercise 1.1 (geometry_term): one power of distance too many: 1/r² instead of 1/r.
      In the plane G = V |cos θ_x| |cos θ_y| / ‖x − y‖ …
      yours / right = 1/‖x − y‖ on every input.
      First seen at x = (0.29, −1.1), n_x = …: yours 0.0866, right 0.151.

How a mistake is diagnosed
--------------------------
1. A stub that still raises ``NotImplementedError`` is left alone: its message (what
   to write) is the lesson's error.  Any other exception, a non-number or a nan is
   reported with the input that caused it.
2. Answers that differ from the right ones are held against *known mistakes*: a
   candidate wrong implementation per mistake (counts ignored, ratios inverted, the
   clamp applied to the whole contribution, an off-by-one pixel …).  If the answers
   match one on every input, the message names that mistake.
3. Otherwise the ratio yours / right is fitted, on every input at once, by a
   constant times integer powers of the quantities involved (the cosines, the
   distance, Δu, …).  An exact fit *is* the diagnosis: ratio = 1/|cos θ_y| is a
   missing cosine, ratio = 1/r is 1/r² in place of 1/r, ratio = 2/π is ρ/π in
   place of ρ/2.  Sign and zero patterns are read the same way (a signed cosine
   where |cos| belongs; cos clamped to zero on the back side).
4. For MIS weights, weights that do not sum to 1 over the techniques are reported
   with the sum and the offending input.
5. Anything else: the first input where yours and the right answer differ.

The reference answers are flatland's: the MIS weights of paths sampled in the built-in
scenes come from :func:`flatland.reference.mis.reference_weights`; the camera's
importance and pixel from :func:`flatland.kernels.camera.camera_importance`; the
other references are the formulas of CONVENTIONS.md, written once below.

Figures
-------
:func:`pyplot` gives matplotlib's pyplot with the Agg backend when a lesson runs as a
script, and :func:`show` then saves the figure to ``<lesson dir>/figures/`` (or
``$FLATLAND_LESSON_FIGURES``); in a notebook :func:`show` displays it inline.
"""

from __future__ import annotations

import math
import os
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = [
    "ExerciseError", "check_geometry_term", "check_angle_to_area", "check_next_event_point_light",
    "check_light_tracing_contribution", "check_vpl_contribution", "check_balance_heuristic",
    "check_power_heuristic", "check_mis_weight", "check_can_sample",
    "reference_geometry_term", "reference_angle_to_area", "reference_next_event_point_light",
    "reference_light_tracing_contribution", "reference_vpl_contribution",
    "reference_balance_heuristic", "reference_power_heuristic", "reference_can_sample",
    "mis_test_paths", "pyplot", "show", "draw_scene", "in_notebook", "figure_dir",
]

SEED = 20240607
RTOL = 1e-7


class ExerciseError(AssertionError):
    """An exercise's function gives a wrong answer; the message says which mistake and where."""


# =====================================================================================
# shared machinery
# =====================================================================================

def _say(text: str) -> None:
    try:
        print(text, flush=True)
    except UnicodeEncodeError:  # a terminal that cannot show ✓
        print(text.replace("✓", "OK").encode("ascii", "replace").decode(), flush=True)


def _fmt(v) -> str:
    """A short, readable rendering of an input value."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.6g}" if math.isfinite(v) else str(float(v))
    if isinstance(v, np.ndarray):
        if v.dtype == bool:
            return "[" + ", ".join("T" if b else "F" for b in v) + "]"
        inner = ", ".join(_fmt(x) for x in v.tolist())
        return f"({inner})" if v.shape == (2,) else f"[{inner}]"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(v)


def _fmt_args(names, args) -> str:
    return ", ".join(f"{n} = {_fmt(a)}" for n, a in zip(names, args))


def _call(fn, args, head: str, where: str):
    """fn(*args), turning any exception but the stub's NotImplementedError into an ExerciseError."""
    try:
        return fn(*args)
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001 — any failure of the student's code is reported
        raise ExerciseError(f"{head}: your function raised {type(e).__name__}: {e}\n"
                            f"  on the input {where}") from e


def _number(out, head: str, where: str, what: str = "one number") -> float:
    try:
        arr = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        raise ExerciseError(f"{head}: should return {what}, got {out!r}\n  on the input {where}") from None
    if arr.size != 1:
        raise ExerciseError(f"{head}: should return {what}, got an array of shape {arr.shape}\n"
                            f"  on the input {where}")
    return float(arr.reshape(()))


_SUPERSCRIPT = {-4: "⁻⁴", -3: "⁻³", -2: "⁻²", -1: "⁻¹", 1: "", 2: "²", 3: "³", 4: "⁴",
                -0.5: "^(−1/2)", 0.5: "^(1/2)", -1.5: "^(−3/2)", 1.5: "^(3/2)"}

_CONSTANTS = [
    (2.0, "2"), (0.5, "1/2"), (4.0, "4"), (0.25, "1/4"), (math.pi, "π"), (1 / math.pi, "1/π"),
    (2 / math.pi, "2/π"), (math.pi / 2, "π/2"), ((2 / math.pi) ** 2, "(2/π)²"),
    ((math.pi / 2) ** 2, "(π/2)²"), (2 * math.pi, "2π"), (1 / (2 * math.pi), "1/(2π)"),
    (-1.0, "−1"), (3.0, "3"), (1 / 3, "1/3"), (8.0, "8"), (0.125, "1/8"),
]


def _constant_name(c: float) -> str:
    for value, name in _CONSTANTS:
        if abs(c - value) <= 1e-6 * abs(value):
            return name
    return f"{c:.6g}"


def _power_law(got, want, factors: dict):
    """Fit |got/want| = c · Π factor^a with integer (or half-integer) a, exactly.

    Returns (c, {name: a} for a ≠ 0) if the fit holds to 1e-6 on every input where
    both are nonzero and finite, else None.  The factors must be positive arrays.
    """
    got = np.asarray(got, float)
    want = np.asarray(want, float)
    ok = np.isfinite(got) & np.isfinite(want) & (got != 0) & (want != 0)
    if ok.sum() < len(factors) + 3:
        return None
    y = np.log(np.abs(got[ok] / want[ok]))
    names = list(factors)
    cols = [np.log(np.asarray(factors[n], float)[ok]) for n in names]
    A = np.column_stack(cols + [np.ones(ok.sum())])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    exps = np.round(coef[:-1] * 2) / 2
    rest = y - A[:, :-1] @ exps
    logc = float(np.median(rest))
    if not np.all(np.abs(rest - logc) < 1e-6):
        return None
    return math.exp(logc), {n: float(a) for n, a in zip(names, exps) if a != 0}


def _describe(c: float, exps: dict, labels: dict) -> str:
    """"yours / right = 2 · |cos θ_x|⁻¹" in words and symbols."""
    parts = [] if abs(c - 1) < 1e-6 else [_constant_name(c)]
    for n, a in exps.items():
        a = int(a) if float(a).is_integer() else a
        parts.append(f"{labels[n]}{_SUPERSCRIPT.get(a, f'^{a}')}")
    return " · ".join(parts) if parts else "1"


def _hints(c: float, exps: dict, labels: dict) -> str:
    out = []
    for n, a in exps.items():
        p = _SUPERSCRIPT.get(abs(a), f"^{abs(a)}")
        if a < 0:
            out.append(f"a factor {labels[n]}{p} is missing (or you divide by it once too often)")
        else:
            out.append(f"an extra factor {labels[n]}{p} (or a division by it is missing)")
    if abs(c - 1) > 1e-6:
        out.append(f"a constant factor {_constant_name(c)} too many")
    return "; ".join(out)


def _key(c: float, exps: dict):
    return (_constant_name(c), frozenset(exps.items()))


def _first(mask) -> int:
    return int(np.flatnonzero(mask)[0])


def _seen(where: str, got: float, want: float) -> str:
    return f"  First seen at {where}: yours {_fmt(got)}, right {_fmt(want)}."


def _diagnose_scalar(head, got, want, wheres, factors, labels, known, signs=None, zeros=None,
                     candidates=()):
    """Raise an ExerciseError that explains got ≠ want (arrays over the same inputs).

    factors   name → positive array, the quantities the ratio is fitted by;
    labels    name → printed symbol;
    known     _key(c, exps) → (title, explanation) for the classic mistakes;
    signs     [(name, signed array, message)]: got's sign follows that array → message;
    zeros     [(mask, message)]: got is 0 exactly where mask (and want ≠ 0) → message;
    candidates [(values, message)]: got equals these values on every input → message.
    """
    got = np.asarray(got, float)
    want = np.asarray(want, float)
    bad = ~np.isclose(got, want, rtol=RTOL, atol=0.0)
    i0 = _first(bad)
    for values, message in candidates:
        if np.allclose(got, values, rtol=1e-6, atol=1e-300, equal_nan=True):
            raise ExerciseError(f"{head}: {message}\n{_seen(wheres[i0], got[i0], want[i0])}")
    nonfinite = ~np.isfinite(got)
    if nonfinite.any():
        i = _first(nonfinite)
        raise ExerciseError(f"{head}: returned {got[i]} (not a finite number)\n"
                            f"  on the input {wheres[i]}; the right value is {_fmt(want[i])}.")
    zero = (got == 0) & (want != 0)
    if zero.any():
        for mask, message in zeros or ():
            if np.array_equal(zero, mask & (want != 0)):
                raise ExerciseError(f"{head}: {message}\n{_seen(wheres[_first(zero)], 0.0, want[_first(zero)])}")
        i = _first(zero)
        raise ExerciseError(f"{head}: returned 0 where the answer is not 0\n"
                            f"{_seen(wheres[i], 0.0, want[i])}")
    flipped = np.sign(got) != np.sign(want)
    if flipped.any():
        for name, signed, message in signs or ():
            if np.array_equal(flipped, np.asarray(signed) < 0):
                i = _first(flipped)
                raise ExerciseError(f"{head}: {message}\n{_seen(wheres[i], got[i], want[i])}")
        if flipped.all():
            raise ExerciseError(f"{head}: wrong sign on every input: the answer is never negative\n"
                                f"{_seen(wheres[0], got[0], want[0])}")
        i = _first(flipped)
        raise ExerciseError(f"{head}: wrong sign on some inputs (a pdf or a geometry term is never "
                            f"negative)\n{_seen(wheres[i], got[i], want[i])}")
    fit = _power_law(got, want, factors)
    if fit is not None:
        c, exps = fit
        ratio = _describe(c, exps, labels)
        if _key(c, exps) in known:
            title, why = known[_key(c, exps)]
            raise ExerciseError(f"{head}: {title}\n  {why}\n  yours / right = {ratio} on every input."
                                f"\n{_seen(wheres[i0], got[i0], want[i0])}")
        raise ExerciseError(f"{head}: yours / right = {ratio} on every input: "
                            f"{_hints(c, exps, labels)}.\n{_seen(wheres[i0], got[i0], want[i0])}")
    raise ExerciseError(f"{head}: wrong on {int(bad.sum())} of {len(bad)} inputs, and not by a "
                        "constant factor or a power of the cosines and distances\n"
                        f"{_seen(wheres[i0], got[i0], want[i0])}")


def _rng():
    return np.random.default_rng(SEED)


def _unit_vectors(rng, n):
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([np.cos(phi), np.sin(phi)], axis=1)


# =====================================================================================
# Lesson 1: the geometry term and the change of measure
# =====================================================================================

def reference_geometry_term(x, nx, y, ny) -> float:
    """G(x ↔ y) = |cos θ_x| |cos θ_y| / ‖x − y‖ (visibility 1): one power of distance in 2D."""
    d = np.asarray(y, float) - np.asarray(x, float)
    r = math.hypot(d[0], d[1])
    w = d / r
    return abs(float(np.dot(nx, w))) * abs(float(np.dot(ny, w))) / r


def reference_angle_to_area(pdf_angle, cos_y, dist) -> float:
    """p_A(y) = p_σ(ω) |cos θ_y| / ‖x − y‖ (CONVENTIONS.md)."""
    return pdf_angle * abs(cos_y) / dist


def _geometry_inputs(n=160):
    rng = _rng()
    rows = []
    while len(rows) < n:
        x, y = rng.uniform(-2, 2, (2, 2))
        nx, ny = _unit_vectors(rng, 2)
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
        where = _fmt_args(names, (x, nx, y, ny))
        got.append(_number(_call(geometry_term, (x.copy(), nx.copy(), y.copy(), ny.copy()), head, where),
                           head, where))
        want.append(abs(cx) * abs(cy) / r)
        wheres.append(where)
    got, want = np.array(got), np.array(want)
    if np.allclose(got, want, rtol=RTOL, atol=0):
        _say(f"✓ Exercise 1.1: geometry_term is correct ({len(rows)} random pairs of points)")
        return
    cx = np.array([row[4] for row in rows])
    cy = np.array([row[5] for row in rows])
    r = np.array([row[6] for row in rows])
    labels = {"cx": "|cos θ_x|", "cy": "|cos θ_y|", "r": "‖x − y‖"}
    planar = ("In the plane G = V |cos θ_x| |cos θ_y| / ‖x − y‖ (CONVENTIONS.md): a small "
              "segment dℓ at distance r subtends the angle |cos θ_y| dℓ / r, not dA / r² as in 3D.")
    known = {
        _key(1, {"r": -1}): ("one power of distance too many: 1/r² instead of 1/r (that is the 3D "
                             "geometry term).", planar),
        _key(1, {"r": 1}): ("the division by the distance ‖x − y‖ is missing.", planar),
        _key(1, {"r": 2}): ("the cosines are computed from the unnormalised direction y − x: "
                            "n·(y − x) = ‖y − x‖ cos θ.",
                            "Divide y − x by its length before taking the dot products."),
        _key(1, {"r": -2}): ("two powers of distance too many (1/r³).", planar),
        _key(1, {"cx": -1}): ("the cosine at x, |cos θ_x| = |n_x · (y − x)| / ‖y − x‖, is missing.",
                              planar),
        _key(1, {"cy": -1}): ("the cosine at y, |cos θ_y| = |n_y · (x − y)| / ‖x − y‖, is missing.",
                              planar),
        _key(1, {"cx": -1, "cy": -1}): ("both cosines are missing.", planar),
        _key(1, {"cx": 1}): ("the cosine at x appears twice.", planar),
        _key(1, {"cy": 1}): ("the cosine at y appears twice.", planar),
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
    _diagnose_scalar(head, got, want, wheres, {"cx": np.abs(cx), "cy": np.abs(cy), "r": r}, labels,
                     known, signs, zeros, candidates)


def check_angle_to_area(angle_to_area) -> None:
    """Exercise 1.2: ``angle_to_area(pdf_angle, cos_y, dist)`` = p_σ |cos θ_y| / dist.

    Diagnoses: 1/dist² (3D), a missing or inverted cosine, the inverse conversion
    (area → angle), a signed cosine, constant factors.
    """
    head = "Exercise 1.2 (angle_to_area)"
    rng = _rng()
    n = 160
    pdf = np.exp(rng.uniform(np.log(0.01), np.log(20), n))
    cos = rng.uniform(0.05, 1.0, n) * rng.choice([-1, 1], n)
    dist = np.exp(rng.uniform(np.log(0.05), np.log(5), n))
    names = ("pdf_angle", "cos_y", "dist")
    got, wheres = [], []
    for p, c, r in zip(pdf, cos, dist):
        where = _fmt_args(names, (p, c, r))
        got.append(_number(_call(angle_to_area, (float(p), float(c), float(r)), head, where), head, where))
        wheres.append(where)
    got = np.array(got)
    want = pdf * np.abs(cos) / dist
    if np.allclose(got, want, rtol=RTOL, atol=0):
        _say(f"✓ Exercise 1.2: angle_to_area is correct ({n} random inputs)")
        return
    why = ("From x, the directions dθ reach the arc length dℓ = ‖x − y‖ dθ / |cos θ_y| at y, so "
           "p_A(y) = p_σ(ω) dθ/dℓ = p_σ |cos θ_y| / ‖x − y‖ (one power of distance in 2D).")
    labels = {"p": "p_σ", "c": "|cos θ_y|", "r": "dist"}
    known = {
        _key(1, {"r": -1}): ("1/dist² instead of 1/dist: the 3D conversion (solid angle → area).", why),
        _key(1, {"r": 1}): ("the division by dist is missing.", why),
        _key(1, {"r": 2}): ("you multiply by dist instead of dividing.", why),
        _key(1, {"c": -1}): ("the cosine at y is missing.", why),
        _key(1, {"c": -2}): ("you divide by |cos θ_y| instead of multiplying.", why),
        _key(1, {"c": -2, "r": 2}): ("this is the inverse conversion, area → angle "
                                      "(p_σ = p_A dist / |cos θ_y|).", why),
        _key(1, {"p": -2, "c": -2, "r": 2}): ("this is the inverse conversion, upside down.", why),
    }
    signs = [("c", cos, "negative where cos_y < 0: a density is never negative; use |cos θ_y| (cos_y "
                        "is signed because it is measured against the front normal).")]
    zeros = [(cos < 0, "0 wherever cos_y < 0: you clamp the cosine at zero.  The cosine is measured "
                       "against the segment's front normal; a ray that hits the back side has "
                       "cos_y < 0 and the same density: use |cos θ_y|.")]
    _diagnose_scalar(head, got, want, wheres, {"p": pdf, "c": np.abs(cos), "r": dist}, labels, known,
                     signs, zeros)


# =====================================================================================
# Lesson 2: next-event estimation and light tracing
# =====================================================================================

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
    rng = _rng()
    rows = []
    while len(rows) < 160:
        x, lp = rng.uniform(-2, 2, (2, 2))
        (n,) = _unit_vectors(rng, 1)
        d = lp - x
        r = math.hypot(*d)
        c = float(n @ d) / r
        if r < 0.05 or abs(c) < 0.05:
            continue
        rows.append((x, n, float(rng.uniform(0.05, 0.5)), lp, float(rng.uniform(0.2, 5)), c, r))
    names = ("x", "n_x", "f_x", "light_pos", "intensity")
    got, wheres = [], []
    for x, n, f, lp, I, c, r in rows:
        where = _fmt_args(names, (x, n, f, lp, I))
        got.append(_number(_call(next_event_point_light, (x.copy(), n.copy(), f, lp.copy(), I), head,
                                 where), head, where))
        wheres.append(where)
    got = np.array(got)
    f, I, c, r = (np.array([row[i] for row in rows]) for i in (2, 4, 5, 6))
    want = f * I * np.abs(c) / r
    if np.allclose(got, want, rtol=RTOL, atol=0):
        _say(f"✓ Exercise 2.1: next_event_point_light is correct ({len(rows)} random inputs)")
        return
    why = ("A point light of intensity I (W·rad⁻¹) gives the irradiance E = I |cos θ_x| / r in the "
           "plane (its power 2πI spreads over a circle of circumference 2πr), and x reflects "
           "L = f_s · E toward the camera.")
    labels = {"f": "f_x", "I": "I", "c": "|cos θ_x|", "r": "r"}
    known = {
        _key(1, {"r": -1}): ("1/r² instead of 1/r: that is the 3D point light's falloff.", why),
        _key(1, {"r": 1}): ("the division by the distance r is missing.", why),
        _key(1, {"r": 2}): ("the cosine is computed from the unnormalised direction "
                            "light − x (n·(light − x) = r cos θ).", why),
        _key(1, {"c": -1}): ("the cosine at x is missing.", why),
        _key(1, {"f": -1}): ("the BSDF value f_x is missing: E is the irradiance, the reflected "
                             "radiance is f_x · E.", why),
        _key(1, {"I": -1}): ("the intensity is missing.", why),
        _key(2 * math.pi, {}): ("a factor 2π too many: next-event estimation evaluates the light "
                                "directly, no direction pdf (1/(2π)) is involved.", why),
        _key(1 / (2 * math.pi), {}): ("a factor 1/(2π) too many: I is already per radian.", why),
        _key(1 / math.pi, {}): ("a factor 1/π too many.", why),
    }
    signs = [("c", c, "negative where n_x points away from the light: use |cos θ_x| (normals are the "
                      "segments' front normals; surfaces are two-sided).")]
    zeros = [(c < 0, "0 wherever n_x points away from the light: you clamp the cosine at zero.  "
                     "flatland's normals are front normals and surfaces are two-sided: here the "
                     "camera sees x from the lit side, so use |cos θ_x|.")]
    _diagnose_scalar(head, got, want, wheres, {"f": f, "I": I, "c": np.abs(c), "r": r}, labels, known,
                     signs, zeros)


@lru_cache(maxsize=None)
def _camera_scene(position, look_at, fov, pixels):
    from .scene import Camera, Material, Scene, Shape, compile_scene
    cam = Camera(position=position, look_at=look_at, fov=fov, pixels=pixels)
    scene = Scene(camera=cam, materials={"lamp": Material("lamp", emission=1.0)},
                  shapes=[Shape([(50.0, 50.0), (51.0, 50.0)], "lamp")], name="camera only")
    return cam, compile_scene(scene)


def reference_light_tracing_contribution(y, n_y, f_y, beta, camera):
    """(pixel, β f_y G(y ↔ c) W_e) of a light sub-path vertex y connected to a pinhole.

    Pixel and W_e = 1/(Δu cos³θ) come from flatland's camera kernel; (−1, 0) when y
    is behind the camera or outside the field of view (visibility 1).
    """
    from .kernels.camera import camera_importance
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
    it lands in and β f_y G(y ↔ c) W_e with W_e = 1/(Δu cos³θ); (−1, 0.0) outside
    the view.  Diagnoses, for the pixel: mirrored index, off by one, equal angles for
    equal steps of u = tan θ, points outside the view not rejected; for the value:
    cos⁴ (3D) for cos³, a missing cosine at either end, 1/r², a missing Δu.
    """
    from .scene import Camera
    head = "Exercise 2.2 (light_tracing_contribution)"
    rng = _rng()
    cams = []
    for fov, P in ((70.0, 16), (40.0, 64), (110.0, 9), (90.0, 32), (25.0, 5)):
        pos = rng.uniform(-1, 1, 2)
        look = pos + _unit_vectors(rng, 1)[0]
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
            (n,) = _unit_vectors(rng, 1)
            if abs(float(n @ w)) < 0.05:
                n = -w + 0.1 * rt
                n = n / np.hypot(*n)
            rows.append((cam, y, n, float(rng.uniform(0.05, 0.5)), float(rng.uniform(0.5, 20)), theta, r))
    names = ("y", "n_y", "f_y", "beta", "camera")
    gp, gv, wp, wv, wheres = [], [], [], [], []
    for cam, y, n, f, beta, theta, r in rows:
        where = _fmt_args(names[:4], (y, n, f, beta)) + (f", camera = Camera(position={_fmt(np.asarray(cam.position))}, "
                                                         f"direction={_fmt(cam.direction)}, fov={cam.fov:g}, pixels={cam.pixels})")
        out = _call(light_tracing_contribution, (y.copy(), n.copy(), f, beta, cam), head, where)
        try:
            pixel, value = out
        except (TypeError, ValueError):
            raise ExerciseError(f"{head}: should return a pair (pixel, value), got {out!r}\n"
                                f"  on the input {where}") from None
        try:
            pixel = int(pixel)
        except (TypeError, ValueError):
            raise ExerciseError(f"{head}: the pixel should be a whole number (−1 outside the view), "
                                f"got {pixel!r}\n  on the input {where}") from None
        gp.append(pixel)
        gv.append(_number(value, head, where, "a number as the value"))
        p, v = reference_light_tracing_contribution(y, n, f, beta, cam)
        wp.append(p)
        wv.append(v)
        wheres.append(where)
    gp, gv, wp, wv = map(np.array, (gp, gv, wp, wv))
    if np.array_equal(gp, wp) and np.allclose(gv, wv, rtol=RTOL, atol=0):
        _say(f"✓ Exercise 2.2: light_tracing_contribution is correct ({len(rows)} vertices, "
             f"{len(cams)} cameras)")
        return
    P = np.array([row[0].pixels for row in rows])
    du = np.array([row[0].pixel_width for row in rows])
    theta = np.array([row[5] for row in rows])
    r = np.array([row[6] for row in rows])
    inside = wp >= 0
    conv = ("Pixel j covers u ∈ [−tan(φ/2) + jΔu, −tan(φ/2) + (j+1)Δu) on the image line at unit "
            "distance, u = (ω·r)/(ω·d) = tan θ with r = camera.right (d turned clockwise); "
            "pixel 0 is the leftmost (CONVENTIONS.md).")
    if not np.array_equal(gp[inside], wp[inside]):
        bad = inside & (gp != wp)
        i = _first(bad)
        seen = f"  First seen at {wheres[i]}: your pixel {gp[i]}, right pixel {wp[i]}."
        angle_pixel = np.floor((theta + np.radians([row[0].fov for row in rows]) / 2)
                               / (np.radians([row[0].fov for row in rows]) / P)).astype(int)
        if np.array_equal(gp[inside], (P - 1 - wp)[inside]):
            raise ExerciseError(f"{head}: the pixel index is mirrored (you count from the right).\n"
                                f"  {conv}\n{seen}")
        returned = inside & (gp >= 0)
        if np.all(np.abs(gp - wp)[returned] <= 1) and not np.array_equal(gp[returned], wp[returned]):
            raise ExerciseError(f"{head}: the pixel is off by one on some inputs: round down, "
                                f"j = floor((u + tan(φ/2)) / Δu).\n  {conv}\n{seen}")
        if np.array_equal(gp[inside], np.clip(angle_pixel, 0, P - 1)[inside]):
            raise ExerciseError(f"{head}: your pixels are equal steps of the angle θ; they are equal "
                                f"steps of u = tan θ on the image line.\n  {conv}\n{seen}")
        raise ExerciseError(f"{head}: wrong pixel for a vertex inside the view.\n  {conv}\n{seen}")
    outside = ~inside
    if np.any((gp[outside] >= 0) | (gv[outside] != 0)):
        i = _first(outside & ((gp >= 0) | (gv != 0)))
        raise ExerciseError(f"{head}: this vertex is outside the camera's view (behind it, or "
                            f"|u| ≥ tan(φ/2)): return (−1, 0.0).\n  on the input {wheres[i]} "
                            f"you returned ({gp[i]}, {_fmt(gv[i])}).")
    cos_c = np.cos(theta)
    cos_y = np.array([abs(float(row[2] @ ((row[1] - np.asarray(row[0].position)) / row[6]))) for row in rows])
    f = np.array([row[3] for row in rows])
    beta = np.array([row[4] for row in rows])
    why = ("β f_y G W_e with G = |cos θ_y| cos θ / r (one power of distance; θ is the angle at the "
           "camera, from the view direction) and W_e = 1/(Δu cos³θ) in 2D (CONVENTIONS.md), so the "
           "value is β f_y |cos θ_y| / (r Δu cos²θ).")
    labels = {"cc": "cos θ", "cy": "|cos θ_y|", "r": "r", "du": "Δu", "P": "P",
              "f": "f_y", "b": "β", "th": "tan(φ/2)"}
    known = {
        _key(1, {"cc": -1}): ("your value is 1/cos θ too large: either W_e = 1/(Δu cos⁴θ), which is "
                              "the 3D importance (in the plane it is cos³θ), or the cosine at the "
                              "camera is missing from G.", why),
        _key(1, {"cc": 1}): ("your value has one cos θ too many: W_e = 1/(Δu cos³θ) (did you write "
                             "cos²θ?), times cos θ in G.", why),
        _key(1, {"cc": 2}): ("your value is cos²θ too small: W_e's 1/cos³θ is missing, or written as "
                             "1/cos θ.", why),
        _key(1, {"cc": 3}): ("W_e's 1/cos³θ is missing.", why),
        _key(1, {"r": -1}): ("1/r² instead of 1/r: that is the 3D geometry term.", why),
        _key(1, {"r": 1}): ("the 1/r of the geometry term is missing.", why),
        _key(1, {"du": 1}): ("the 1/Δu of W_e is missing (Δu = camera.pixel_width, the pixel's "
                             "width on the image line).", why),
        _key(1, {"P": -1}): ("you divide by the image's full width 2 tan(φ/2) instead of the pixel's "
                            "width Δu.", why),
        _key(1, {"cy": -1}): ("the cosine at y is missing from G.", why),
        _key(1, {"f": -1}): ("f_y is missing.", why),
        _key(1, {"b": -1}): ("the throughput β is missing.", why),
    }
    sel = inside
    fac = {"cc": cos_c, "cy": cos_y, "r": r, "du": du, "P": P.astype(float), "f": f, "b": beta}
    _diagnose_scalar(head, gv[sel], wv[sel], [w for w, s in zip(wheres, sel) if s],
                     {k: v[sel] for k, v in fac.items()}, labels, known)


# =====================================================================================
# Lesson 3: a VPL's contribution, clamped
# =====================================================================================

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
    rng = _rng()
    rows = []
    while len(rows) < 200:
        y, x = rng.uniform(-1, 1, (2, 2))
        ny, nx = _unit_vectors(rng, 2)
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
        where = _fmt_args(names, args)
        call = (args[0].copy(), args[1].copy(), *args[2:4], args[4].copy(), args[5].copy(), *args[6:])
        got.append(_number(_call(vpl_contribution, call, head, where), head, where))
        wheres.append(where)
    got = np.array(got)
    power, ry, rx, clamp, cy, cx, r, c = (np.array([row[i] for row in rows]) for i in (2, 3, 6, 7, 8, 9, 10, 11))
    want = power * np.minimum(c, clamp)
    if np.allclose(got, want, rtol=RTOL, atol=0):
        _say(f"✓ Exercise 3.1: vpl_contribution is correct ({len(rows)} VPL–point pairs, half of "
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
            i = _first(~free & ~np.isclose(got, want, rtol=RTOL, atol=0))
            raise ExerciseError(f"{head}: {message}\n{_seen(wheres[i], got[i], want[i])}")
    if not np.allclose(got[free], wanted_free, rtol=RTOL, atol=0):
        labels = {"ry": "ρ_y", "rx": "ρ_x", "cy": "|cos θ_y|", "cx": "|cos θ_x|", "r": "‖x − y‖",
                  "p": "power"}
        rho = "the 3D Lambertian BRDF; in the plane f = ρ/2 (CONVENTIONS.md)"
        known = {
            _key((2 / math.pi) ** 2, {}): (f"both BSDFs are ρ/π, {rho}.", why),
            _key(2 / math.pi, {}): (f"one BSDF is ρ/π, {rho}.", why),
            _key(4.0, {}): ("the 1/2 of f = ρ/2 is missing at both ends.", why),
            _key(2.0, {}): ("the 1/2 of f = ρ/2 is missing at one end.", why),
            _key(1, {"r": -1}): ("1/r² instead of 1/r in G: that is the 3D geometry term.", why),
            _key(1, {"r": 1}): ("the 1/‖x − y‖ of G is missing.", why),
            _key(1, {"cy": -1}): ("the cosine at the VPL, |cos θ_y|, is missing.", why),
            _key(1, {"cx": -1}): ("the cosine at x, |cos θ_x|, is missing.", why),
            _key(1, {"ry": -1}): ("the VPL's albedo ρ_y is missing.", why),
            _key(1, {"rx": -1}): ("x's albedo ρ_x is missing.", why),
            _key(1, {"p": -1}): ("the VPL's power is missing.", why),
        }
        signs = [("cycx", cy * cx, "negative: use |cos θ| at both ends (front normals, two-sided "
                                   "surfaces).")]
        zeros = [(((cy < 0) | (cx < 0)), "0 wherever a normal points away: you clamp a cosine at "
                                         "zero; use |cos θ| (two-sided surfaces, front normals).")]
        _diagnose_scalar(head + ", unclamped (clamp = inf)", got[free], wanted_free,
                         [w for w, f in zip(wheres, free) if f],
                         {"ry": ry[free], "rx": rx[free], "cy": np.abs(cy[free]), "cx": np.abs(cx[free]),
                          "r": r[free], "p": power[free]}, labels, known, signs, zeros)
    bad = ~np.isclose(got, want, rtol=RTOL, atol=0)
    i = _first(bad)
    raise ExerciseError(f"{head}: right without clamping, wrong with it.  The clamped contribution is "
                        f"power · min(c, clamp) with c = f_y G f_x.\n{_seen(wheres[i], got[i], want[i])}")


# =====================================================================================
# Lesson 4: MIS heuristics in 1D
# =====================================================================================

def reference_balance_heuristic(i, pdfs, counts) -> float:
    """n_i p_i / Σ_j n_j p_j (Veach's balance heuristic with sample counts)."""
    return reference_power_heuristic(i, pdfs, counts, 1.0)


def reference_power_heuristic(i, pdfs, counts, beta=2.0) -> float:
    """(n_i p_i)^β / Σ_j (n_j p_j)^β, computed relative to the largest n_j p_j (no overflow)."""
    q = np.asarray(counts, float) * np.asarray(pdfs, float)
    top = q.max()
    if not top > 0:
        return 0.0
    t = (q / top) ** beta
    return float(t[i] / t.sum())


def _heuristic_cases(rng, n=60):
    cases = []
    while len(cases) < n:
        m = int(rng.integers(2, 6))
        pdfs = np.exp(rng.uniform(np.log(1e-2), np.log(1e2), m))
        pdfs[rng.uniform(size=m) < 0.15] = 0.0
        if not pdfs.any():
            continue
        counts = rng.integers(1, 9, m)
        if len(set(counts.tolist())) == 1:
            counts[0] += 1
        cases.append((pdfs, counts))
    cases.append((np.array([0.5, 2.0]), np.array([4, 1])))     # equal n p: weights 1/2
    cases.append((np.array([3.0, 0.0, 1.0]), np.array([1, 5, 2])))
    return cases


def _weights(fn, args_of, cases, head, names):
    """Call fn for every technique of every case; returns (list of arrays, list of wheres)."""
    out, wheres = [], []
    for case in cases:
        w, wh = [], []
        for i in range(len(case[0])):
            args = args_of(i, case)
            where = _fmt_args(names, args)
            w.append(_number(_call(fn, args, head, where), head, where))
            wh.append(where)
        out.append(np.array(w))
        wheres.append(wh)
    return out, wheres


def _diagnose_weights(head, got, want, wheres, candidates, why, cases, case_text):
    """Explain per-case weight vectors got ≠ want: known mistakes, nans, sums ≠ 1, the rest."""
    flat_g = np.concatenate(got)
    flat_w = np.concatenate(want)
    bad = ~np.isclose(flat_g, flat_w, rtol=1e-9, atol=1e-12)
    wh = [w for ws in wheres for w in ws]
    i0 = _first(bad)
    for values, message in candidates:
        if np.allclose(flat_g, np.concatenate(values), rtol=1e-6, atol=1e-12, equal_nan=True):
            raise ExerciseError(f"{head}: {message}\n  {why}\n{_seen(wh[i0], flat_g[i0], flat_w[i0])}")
    nonfinite = ~np.isfinite(flat_g)
    if nonfinite.any():
        i = _first(nonfinite)
        raise ExerciseError(f"{head}: returned {flat_g[i]} (not a number)\n  on the input {wh[i]}; "
                            f"the right weight is {_fmt(flat_w[i])}.")
    for g, w, case in zip(got, want, cases):
        if w.sum() > 0 and not math.isclose(g.sum(), 1.0, rel_tol=1e-9):
            raise ExerciseError(
                f"{head}: your weights sum to {g.sum():.6g}, not 1, for {case_text(case)}\n"
                f"  your weights: {_fmt(g)}\n  right weights: {_fmt(w)}\n"
                "  MIS weights must sum to 1 over the techniques wherever some technique can sample "
                f"the point: that is what keeps the combination unbiased.  {why}")
    raise ExerciseError(f"{head}: your weights sum to 1 but are wrong\n  {why}\n"
                        f"{_seen(wh[i0], flat_g[i0], flat_w[i0])}")


def check_balance_heuristic(balance_heuristic) -> None:
    """Exercise 4.1: ``balance_heuristic(i, pdfs, counts)`` = n_i p_i / Σ_j n_j p_j.

    ``pdfs[j]`` is technique j's density at the sample, ``counts[j]`` its number of
    samples (numpy arrays).  Diagnoses: sample counts ignored or used on one side
    only, no normalisation, the maximum heuristic, technique i left out of the sum,
    the index ignored; weights that do not sum to 1 (with the input).
    """
    head = "Exercise 4.1 (balance_heuristic)"
    cases = _heuristic_cases(_rng())
    names = ("i", "pdfs", "counts")
    got, wheres = _weights(balance_heuristic, lambda i, c: (i, c[0].copy(), c[1].copy()), cases, head, names)
    want = [np.array([reference_balance_heuristic(i, p, n) for i in range(len(p))]) for p, n in cases]
    if all(np.allclose(g, w, rtol=1e-9, atol=1e-12) for g, w in zip(got, want)):
        _say(f"✓ Exercise 4.1: balance_heuristic is correct ({len(cases)} sets of pdfs and sample counts)")
        return
    why = "The balance heuristic with sample counts is w_i = n_i p_i / Σ_j n_j p_j (Veach 1997, §9.2)."
    cand = lambda f: [np.array([f(i, p, n) for i in range(len(p))]) for p, n in cases]  # noqa: E731
    with np.errstate(all="ignore"):
        candidates = [
            (cand(lambda i, p, n: p[i] / p.sum()), "the sample counts are ignored: technique i "
             "takes n_i samples, so its density counts n_i times."),
            (cand(lambda i, p, n: n[i] * p[i] / p.sum()), "the sample counts appear in the numerator "
             "only (so the weights do not sum to 1)."),
            (cand(lambda i, p, n: p[i] / (n * p).sum()), "the sample counts appear in the denominator "
             "only (so the weights do not sum to 1)."),
            (cand(lambda i, p, n: n[i] * p[i]), "no normalisation: divide n_i p_i by Σ_j n_j p_j."),
            (cand(lambda i, p, n: p[i]), "you return p_i itself: the weight is n_i p_i / Σ_j n_j p_j."),
            (cand(lambda i, p, n: float(n[i] * p[i] == (n * p).max()) / np.sum(n * p == (n * p).max())),
             "that is the maximum heuristic (weight 1 for the technique with the largest n p); the "
             "balance heuristic shares the weight in proportion to n_j p_j."),
            (cand(lambda i, p, n: n[i] * p[i] / ((n * p).sum() - n[i] * p[i])),
             "the sum in the denominator leaves technique i out; it runs over every j, i included."),
            (cand(lambda i, p, n: n[0] * p[0] / (n * p).sum()), "you return technique 0's weight "
             "whatever i is."),
            (cand(lambda i, p, n: 1.0 / len(p)), "uniform weights 1/m ignore the pdfs."),
        ]
    _diagnose_weights(head, got, want, wheres, candidates, why, cases,
                      lambda c: f"pdfs = {_fmt(c[0])}, counts = {_fmt(c[1])}")
    

def check_power_heuristic(power_heuristic) -> None:
    """Exercise 4.2: ``power_heuristic(i, pdfs, counts, beta=2)`` = (n_i p_i)^β / Σ_j (n_j p_j)^β.

    Checked at β = 2, 3 and 1/2, and at densities of 10^±170 (as long paths produce),
    where (n p)^β over- or underflows unless computed relative to the largest n_j p_j.
    Diagnoses: β ignored or fixed at 2, the exponent applied to p alone, sample counts
    ignored, no normalisation, weights that do not sum to 1, overflow.
    """
    head = "Exercise 4.2 (power_heuristic)"
    base = _heuristic_cases(_rng(), 40)
    cases = [(p, n, beta) for beta in (2.0, 3.0, 0.5) for p, n in base]
    names = ("i", "pdfs", "counts", "beta")
    got, wheres = _weights(power_heuristic, lambda i, c: (i, c[0].copy(), c[1].copy(), c[2]), cases,
                           head, names)
    want = [np.array([reference_power_heuristic(i, p, n, b) for i in range(len(p))]) for p, n, b in cases]
    text = lambda c: f"pdfs = {_fmt(c[0])}, counts = {_fmt(c[1])}, beta = {_fmt(c[2])}"  # noqa: E731
    why = "The power heuristic with sample counts is w_i = (n_i p_i)^β / Σ_j (n_j p_j)^β (Veach 1997, §9.2)."
    if not all(np.allclose(g, w, rtol=1e-9, atol=1e-12) for g, w in zip(got, want)):
        cand = lambda f: [np.array([f(i, p, n, b) for i in range(len(p))]) for p, n, b in cases]  # noqa: E731
        with np.errstate(all="ignore"):
            candidates = [
                (cand(lambda i, p, n, b: n[i] * p[i] / (n * p).sum()), "β is ignored: this is the "
                 "balance heuristic (β = 1)."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** 2 / ((n * p) ** 2).sum()), "right for β = 2 "
                 "only: use the argument beta (checked at β = 2, 3 and 1/2)."),
                (cand(lambda i, p, n, b: n[i] * p[i] ** b / (n * p ** b).sum()), "the exponent is "
                 "applied to p alone; it applies to n p: (n_i p_i)^β."),
                (cand(lambda i, p, n, b: p[i] ** b / (p ** b).sum()), "the sample counts are ignored."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** b), "no normalisation: divide by "
                 "Σ_j (n_j p_j)^β."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** b / (n * p).sum() ** b), "the exponent is "
                 "applied to the sum: the denominator is Σ_j (n_j p_j)^β, not (Σ_j n_j p_j)^β."),
            ]
        _diagnose_weights(head, got, want, wheres, candidates, why, cases, text)
    # extreme densities
    extreme = [(np.array([3e170, 1e169, 2e171]), np.array([1, 4, 2]), 2.0),
               (np.array([3e-170, 1e-169, 0.0]), np.array([2, 1, 1]), 2.0),
               (np.array([5e-200, 2e-201]), np.array([1, 8]), 3.0)]
    got_x, wheres_x = _weights(power_heuristic, lambda i, c: (i, c[0].copy(), c[1].copy(), c[2]), extreme,
                               head, names)
    want_x = [np.array([reference_power_heuristic(i, p, n, b) for i in range(len(p))]) for p, n, b in extreme]
    for g, w, wh, case in zip(got_x, want_x, wheres_x, extreme):
        if not np.allclose(g, w, rtol=1e-9, atol=1e-12):
            i = _first(~np.isclose(g, w, rtol=1e-9, atol=1e-12) | ~np.isfinite(g))
            raise ExerciseError(
                f"{head}: right for ordinary densities, but {_fmt(g[i])} instead of {_fmt(w[i])} at "
                f"densities like {case[0][0]:.0e}: (n p)^β over- or underflows (1e170² = inf, "
                "1e−170² = 0).  Divide every n_j p_j by the largest one before raising to β: the "
                "weight is unchanged, and the largest term becomes 1 (flatland goes further and "
                f"works with logarithms of ratios, kernels/mis.py).\n  on the input {wh[i]}")
    _say(f"✓ Exercise 4.2: power_heuristic is correct ({len(cases) + len(extreme)} sets of pdfs, "
         "β = 2, 3, 1/2, extreme densities included)")


# =====================================================================================
# Lesson 5: the MIS weight of a bidirectional technique from p→ and p←
# =====================================================================================

#: (scene, length) pairs the MIS weight is checked on: diffuse, glossy, specular
#: (dielectric water, a mirror), point lights, a thin lens (t = 0).
_MIS_SCENES = (("cornell", 2), ("cornell", 3), ("cornell", 4), ("furnace", 3), ("pool", 3),
               ("pool", 4), ("glossy_plates", 3), ("thin_lens", 2), ("thin_lens", 3),
               ("point_light_floor", 2), ("mirror_lamp", 3), ("mirror_lamp", 2))


def _load_check_scene(name):
    from .reference import scenes as ref
    from .scene import load_scene
    if name in ("point_light_floor", "light_two_walls", "mirror_lamp"):
        return getattr(ref, name)(pixels=8)
    return load_scene(name).with_camera(pixels=8)


@lru_cache(maxsize=None)
def mis_test_paths(per_scene: int = 12):
    """Paths sampled by flatland's techniques in built-in scenes, with their p→, p←.

    Returns a tuple of dicts: scene, k, s (the technique that sampled it), pos, seg,
    light, p_fwd, p_rev, delta, can_sample [k+2], counts [k+2], balance [k+2] and
    power [k+2] (β = 2) — the reference weights of every technique from
    :func:`flatland.reference.mis.reference_weights`.
    """
    from .kernels.diagnostics import sample_technique_paths
    from .kernels.mis import BALANCE, POWER
    from .reference.mis import PathPdfs, reference_weights
    from .scene import compile_scene

    out = []
    for name, k in _MIS_SCENES:
        scene = _load_check_scene(name)
        sd = compile_scene(scene)
        P = sd.cam_pixels
        found = []
        for pixel in range(P):
            pos, seg, value, _, light, _, _ = sample_technique_paths(sd, k, pixel, 7 + pixel, 64, BALANCE, 2.0)
            for i, s in zip(*np.nonzero(value)):
                found.append((int(s), pos[i, s].copy(), seg[i, s].copy(), int(light[i, s])))
        # spread the choice over the techniques that sampled something
        found.sort(key=lambda f: f[0])
        by_s = {}
        for f in found:
            by_s.setdefault(f[0], []).append(f)
        chosen = []
        while len(chosen) < per_scene and any(by_s.values()):
            for s in sorted(by_s):
                if by_s[s] and len(chosen) < per_scene:
                    chosen.append(by_s[s].pop(len(by_s[s]) // 2))
        for s, pos, seg, light in chosen:
            path = PathPdfs(sd, pos, seg, light)
            can = np.array([path.can_sample(q) for q in range(k + 2)])
            counts = np.array([P if k + 1 - q <= 1 else 1 for q in range(k + 2)])
            out.append(dict(scene=name, k=k, s=s, pos=pos, seg=seg, light=light,
                            p_fwd=path.fwd.copy(), p_rev=path.rev.copy(), delta=path.delta.copy(),
                            point_light=bool(path.point_light), pinhole=bool(path.pinhole),
                            can_sample=can, counts=counts,
                            pdf=np.array([path.technique_pdf(q) for q in range(k + 2)]),
                            balance=reference_weights(sd, pos, seg, light, BALANCE),
                            power=reference_weights(sd, pos, seg, light, POWER, 2.0)))
    return tuple(out)


def _mis_candidates(s, pf, pr, can, n, beta):
    """Weights of technique s under several classic mistakes (nan where undefined)."""
    k = len(pf) - 1
    S = k + 2
    with np.errstate(all="ignore"):
        prod = np.array([np.prod(pf[:q]) * np.prod(pr[q:]) for q in range(S)])
        swapped = np.array([np.prod(pr[:q]) * np.prod(pf[q:]) for q in range(S)])

        def walk(up, down):
            r = np.zeros(S)
            r[s] = 1.0
            for q in range(s + 1, S):
                r[q] = r[q - 1] * up(q - 1)
            for q in range(s - 1, -1, -1):
                r[q] = r[q + 1] * down(q)
            return r

        def w(ratio, counts=n, valid=can, b=beta, who=s):
            t = np.where(valid & (ratio > 0), (counts * ratio) ** b, 0.0)
            return t[who] / t.sum()

        def pw(ratio, b):  # exponent on p only
            t = np.where(can & (ratio > 0), n * ratio ** b, 0.0)
            return t[s] / t.sum()

        right = prod / prod[s]
        inverted = walk(lambda q: pr[q] / pf[q], lambda q: pf[q] / pr[q])
        shifted_up = walk(lambda q: pf[q + 1] / pr[q + 1] if q + 1 <= k else 0.0,
                          lambda q: pr[q + 1] / pf[q + 1] if q + 1 <= k else 0.0)
        shifted_dn = walk(lambda q: pf[q - 1] / pr[q - 1] if q >= 1 else 0.0,
                          lambda q: pr[q - 1] / pf[q - 1] if q >= 1 else 0.0)
        return [
            (w(right, counts=np.ones(S)), "the sample counts are ignored: light tracing (t = 1) and "
             "t = 0 splat into any pixel, so they take P samples per pixel sample, n_s = P "
             "(counts[s]); the others n_s = 1."),
            (w(right, valid=np.ones(S, bool)), "techniques that cannot sample the path get weight: a "
             "connection at a delta vertex (or s = 0 with a point light, t = 0 with a pinhole) "
             "has a finite 'pdf' made of the delta's probabilities, but the technique never "
             "produces the path — leave out every s' with can_sample[s'] False."),
            (w(inverted), "the ratios are upside down: p_{s+1}/p_s = p→(x_s) / p←(x_s) — technique "
             "s+1 samples x_s from the light side (p→), technique s from the camera side (p←)."),
            (w(shifted_up), "the ratio index is off by one: p_{s+1}/p_s = p→(x_s)/p←(x_s), the "
             "vertex x_s that changes sides, not x_{s+1}."),
            (w(shifted_dn), "the ratio index is off by one: p_{s+1}/p_s = p→(x_s)/p←(x_s), the "
             "vertex x_s that changes sides, not x_{s−1}."),
            (w(swapped / swapped[s]), "p→ and p← are swapped: p_s = ∏_{i<s} p→(x_i) · ∏_{i≥s} "
             "p←(x_i), the first s vertices come from the light."),
            (w(right, who=k + 1 - s) if can[k + 1 - s] else np.nan, "you return the weight of "
             "technique k+1−s: s counts light sub-path vertices, t = k+1−s camera ones."),
            (w(right, b=1.0), "beta is ignored: with beta = 2 the weight is the power heuristic "
             "(n_s p_s)^β / Σ (n_s' p_s')^β."),
            (pw(right, beta), "the exponent is applied to p alone; it applies to n p: "
             "(n_s p_s)^β / Σ (n_s' p_s')^β."),
            (w(right, b=0.0) if beta != 0 else np.nan, "uniform weights: 1/(number of techniques "
             "that can sample the path), whatever their pdfs."),
        ]


def check_mis_weight(mis_weight) -> None:
    """Exercise 5.1: ``mis_weight(s, p_fwd, p_rev, can_sample, counts, beta=1.0)``.

    The MIS weight of technique s for a path x_0 … x_k it sampled, from the
    per-vertex area densities p→(x_i) (``p_fwd``), p←(x_i) (``p_rev``), which
    techniques can sample the path (``can_sample[s']``) and their sample counts
    n_s' (``counts``); β = 1 is the balance heuristic, β = 2 the power heuristic.
    Checked against :func:`flatland.reference.mis.reference_weights` on paths that
    flatland's techniques sampled in built-in scenes (diffuse, glossy, water, a
    mirror, point lights, a thin lens), for every technique that can sample each
    path.  Diagnoses: counts ignored, can_sample ignored, inverted or shifted
    ratios, p→/p← swapped, s confused with t, β ignored or on p alone; weights that
    do not sum to 1 over the techniques.
    """
    head = "Exercise 5.1 (mis_weight)"
    cases = mis_test_paths()
    names = ("s", "p_fwd", "p_rev", "can_sample", "counts", "beta")
    got, want, wheres, cand_vals, cand_msgs, per_path = [], [], [], [], None, []
    for case in cases:
        k = case["k"]
        pf, pr, can, n = case["p_fwd"], case["p_rev"], case["can_sample"], case["counts"]
        for beta, key in ((1.0, "balance"), (2.0, "power")):
            ref = case[key]
            g_path = np.zeros(k + 2)
            for s in range(k + 2):
                if not (can[s] and case["pdf"][s] > 0):
                    continue
                args = (s, pf.copy(), pr.copy(), can.copy(), n.copy(), beta)
                where = (f"{case['scene']}, length k = {k}, path sampled by s = {case['s']}: "
                         + _fmt_args(names, args))
                g = _number(_call(mis_weight, args, head, where), head, where)
                g_path[s] = g
                got.append(g)
                want.append(ref[s])
                wheres.append(where)
                cands = _mis_candidates(s, pf, pr, can, n, beta)
                cand_vals.append([v for v, _ in cands])
                cand_msgs = [m for _, m in cands]
            per_path.append((case, beta, g_path, ref))
    got, want = np.array(got), np.array(want)
    if np.allclose(got, want, rtol=1e-9, atol=1e-12):
        _say(f"✓ Exercise 5.1: mis_weight is correct ({len(cases)} paths from {len(_MIS_SCENES)} "
             f"scene/length pairs, {len(got)} weights, balance and power heuristics)")
        return
    why = ("p_{s'}(x̄) = ∏_{i<s'} p→(x_i) · ∏_{i≥s'} p←(x_i), so p_{s+1}/p_s = p→(x_s)/p←(x_s), and "
           "w_s = (n_s p_s)^β / Σ_{s' that can sample x̄} (n_{s'} p_{s'})^β.")
    bad = ~np.isclose(got, want, rtol=1e-9, atol=1e-12)
    i0 = _first(bad)
    cv = np.array(cand_vals, dtype=float)
    for j, message in enumerate(cand_msgs):
        if np.allclose(got, cv[:, j], rtol=1e-6, atol=1e-12, equal_nan=False):
            raise ExerciseError(f"{head}: {message}\n  {why}\n{_seen(wheres[i0], got[i0], want[i0])}")
    nonfinite = ~np.isfinite(got)
    if nonfinite.any():
        i = _first(nonfinite)
        raise ExerciseError(f"{head}: returned {got[i]} (not a number)\n  on the input {wheres[i]};"
                            f" the right weight is {_fmt(want[i])}.  A ratio p→/p← is always "
                            "finite when you walk outward from the technique s that sampled the path "
                            "(its own densities are all > 0).")
    for case, beta, g, ref in per_path:
        if not math.isclose(g.sum(), 1.0, rel_tol=1e-9):
            raise ExerciseError(
                f"{head}: your weights sum to {g.sum():.6g}, not 1, over the techniques that can sample "
                f"this path ({case['scene']}, k = {case['k']}, β = {beta:g})\n"
                f"  p_fwd = {_fmt(case['p_fwd'])}\n  p_rev = {_fmt(case['p_rev'])}\n"
                f"  can_sample = {_fmt(case['can_sample'])}, counts = {_fmt(case['counts'])}\n"
                f"  your weights:  {_fmt(g)}\n  right weights: {_fmt(ref)}\n  {why}")
    raise ExerciseError(f"{head}: your weights sum to 1 but are wrong\n  {why}\n"
                        f"{_seen(wheres[i0], got[i0], want[i0])}")


# =====================================================================================
# Lesson 6: which techniques can sample a path
# =====================================================================================

def reference_can_sample(s, delta, point_light, pinhole) -> bool:
    """Whether technique s can produce a path with these delta flags (flags, not pdfs).

    s = 0 must hit an emitter: impossible for a point light.  s = k+1 (t = 0) must
    hit the lens: impossible for a pinhole.  Otherwise the connection edge
    x_{s−1} x_s needs both end points non-delta.
    """
    k = len(delta) - 1
    if s == 0:
        return not point_light
    if s == k + 1:
        return not pinhole
    return not delta[s - 1] and not delta[s]


def _why_can_sample(s, delta, point_light, pinhole) -> str:
    k = len(delta) - 1
    t = k + 1 - s
    if s == 0:
        return ("s = 0 must hit the light with a camera sub-path: " +
                ("impossible for a point light." if point_light else "possible for an area light."))
    if s == k + 1:
        return ("t = 0 must hit the lens with a light sub-path: " +
                ("impossible for a pinhole." if pinhole else "possible for a thin lens."))
    ends = [i for i in (s - 1, s) if delta[i]]
    if ends:
        return (f"technique s = {s} (t = {t}) connects x_{s - 1} to x_{s}, and "
                + " and ".join(f"x_{i}" for i in ends) + " is a delta vertex (mirror or glass).")
    return (f"technique s = {s} (t = {t}) connects x_{s - 1} to x_{s}, both non-delta" +
            (" (deltas elsewhere on the path are no obstacle)" if delta.any() else "") +
            (": a point light is a delta in position, not in direction, so a connection from it works"
             if s == 1 and point_light else "") +
            (": a pinhole is a delta in position, not in direction, so light tracing reaches it"
             if t == 1 and pinhole else "") + ".")


def check_can_sample(can_sample) -> None:
    """Exercise 6.1: ``can_sample(s, delta, point_light, pinhole)`` → bool.

    ``delta[i]`` (numpy bool array, i = 0 … k) flags delta vertices (mirror, glass);
    ``point_light``: x_0 is a point light; ``pinhole``: x_k is a pinhole.  Checked
    exhaustively for k = 1 … 5.  Diagnoses: off-by-one connection edges, one end
    only, any delta on the path taken as fatal, the point light or pinhole rules
    missing, swapped or over-applied (s = 1 with a point light, t = 1 with a pinhole).
    """
    head = "Exercise 6.1 (can_sample)"
    rows = []
    for k in range(1, 6):
        for bits in range(2 ** (k - 1)):
            delta = np.zeros(k + 1, bool)
            for i in range(1, k):
                delta[i] = bool(bits >> (i - 1) & 1)
            for point_light in (False, True):
                for pinhole in (False, True):
                    for s in range(k + 2):
                        rows.append((s, delta, point_light, pinhole))
    names = ("s", "delta", "point_light", "pinhole")
    got, want, wheres = [], [], []
    for s, delta, pl, ph in rows:
        where = f"k = {len(delta) - 1}, " + _fmt_args(names, (s, delta, pl, ph))
        out = _call(can_sample, (s, delta.copy(), pl, ph), head, where)
        if not isinstance(out, (bool, np.bool_)) and out not in (0, 1):
            raise ExerciseError(f"{head}: should return True or False, got {out!r}\n  on the input {where}")
        got.append(bool(out))
        want.append(reference_can_sample(s, delta, pl, ph))
        wheres.append(where)
    got, want = np.array(got), np.array(want)
    if np.array_equal(got, want):
        _say(f"✓ Exercise 6.1: can_sample is correct (all {len(rows)} techniques of every delta pattern, "
             "k = 1 … 5)")
        return

    def rule(f):
        return np.array([bool(f(s, d, pl, ph, len(d) - 1)) for s, d, pl, ph in rows])

    def inner(s, d, k, a, b):
        return all(not d[i] for i in (a, b) if 0 <= i <= k)

    candidates = [
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else not d.any()),
         "any delta vertex on the path makes your technique fail; only the two end points of the "
         "connection edge x_{s−1} x_s matter — deltas elsewhere lie on the sub-paths, which sample "
         "them (a mirror bounce is easy to sample, it is impossible to connect to)."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else inner(s, d, k, s, s + 1)),
         "the connection edge is off by one: technique s joins x_{s−1} (the last light vertex) to "
         "x_s (the first camera vertex), not x_s to x_{s+1}."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else inner(s, d, k, s - 2, s - 1)),
         "the connection edge is off by one: technique s joins x_{s−1} to x_s, not x_{s−2} to x_{s−1}."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else not d[s - 1]),
         "only x_{s−1} is tested; the connection needs both its end points non-delta, x_s too."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else not d[s]),
         "only x_s is tested; the connection needs both its end points non-delta, x_{s−1} too."),
        (rule(lambda s, d, pl, ph, k: (not ph) if s == 0 else (not pl) if s == k + 1 else not (d[s - 1] or d[s])),
         "point_light and pinhole are swapped: s = 0 (the camera sub-path hits the light) fails for a "
         "point light, t = 0 (the light sub-path hits the lens) fails for a pinhole."),
        (rule(lambda s, d, pl, ph, k: True if s in (0, k + 1) else not (d[s - 1] or d[s])),
         "s = 0 and t = 0 are always allowed here: s = 0 needs an area light to hit (not a point "
         "light), t = 0 a lens to hit (not a pinhole)."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else
              (not (d[s - 1] or d[s]) and not (s == 1 and pl) and not (s == k and ph))),
         "a point light forbids s = 1 here, or a pinhole t = 1: both are deltas in *position*, not in "
         "direction.  Next-event estimation connects to a point light (its emission I is known in "
         "every direction) and light tracing connects to a pinhole (W_e is known for every direction)."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else
              (not (d[s - 1] or d[s]) and not (s == 1 and pl))),
         "a point light forbids s = 1 here: a point light is a delta in position, not in direction; "
         "next-event estimation connects to it (its emission I is known in every direction)."),
        (rule(lambda s, d, pl, ph, k: (not pl) if s == 0 else (not ph) if s == k + 1 else
              (not (d[s - 1] or d[s]) and not (s == k and ph))),
         "a pinhole forbids t = 1 here: a pinhole is a delta in position, not in direction; light "
         "tracing connects to it (W_e is known for every direction)."),
    ]
    i0 = _first(got != want)
    s, d, pl, ph = rows[i0]
    seen = (f"  First seen at {wheres[i0]}: you said {bool(got[i0])}, the answer is {bool(want[i0])}: "
            f"{_why_can_sample(s, d, pl, ph)}")
    for values, message in candidates:
        if np.array_equal(got, values):
            raise ExerciseError(f"{head}: {message}\n{seen}")
    raise ExerciseError(f"{head}: wrong on {int((got != want).sum())} of {len(rows)} inputs.\n{seen}")


# =====================================================================================
# Figures: inline in a notebook, files when run as a script
# =====================================================================================

def in_notebook() -> bool:
    """True inside a Jupyter kernel (figures are shown inline there)."""
    ip = sys.modules.get("IPython")
    if ip is None:
        return False
    shell = ip.get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


def pyplot():
    """matplotlib.pyplot, with the Agg backend unless running in a notebook."""
    import matplotlib
    if not in_notebook():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def figure_dir() -> Path:
    """Where a lesson run as a script saves its figures: $FLATLAND_LESSON_FIGURES, or
    ``figures/`` beside the lesson file."""
    env = os.environ.get("FLATLAND_LESSON_FIGURES")
    if env:
        return Path(env)
    main = sys.modules.get("__main__")
    script = getattr(main, "__file__", None)
    return (Path(script).resolve().parent if script else Path.cwd()) / "figures"


def show(fig, name: str) -> Path | None:
    """Show ``fig`` inline (notebook) or save it as ``<lesson>_<name>.png`` (script)."""
    plt = pyplot()
    if in_notebook():
        plt.show()
        return None
    main = sys.modules.get("__main__")
    stem = Path(getattr(main, "__file__", "lesson")).stem
    out = figure_dir()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}_{name}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    _say(f"  figure: {path}")
    return path


def draw_scene(ax, scene, ray_length: float | None = None):
    """Draw a scene's segments, lights and camera frustum on a matplotlib axis (plain lines)."""
    colors = {"diffuse": "0.35", "mirror": "tab:blue", "dielectric": "tab:cyan", "glossy": "tab:purple"}
    for shape in scene.shapes:
        a, b = shape.segments()
        for p, q, m in zip(a, b, shape.materials):
            mat = scene.materials[m]
            c = "gold" if mat.emission > 0 else colors[mat.type]
            ax.plot([p[0], q[0]], [p[1], q[1]], color=c, lw=3 if mat.emission > 0 else 1.6,
                    solid_capstyle="butt")
    for light in scene.lights:
        ax.plot(*light.position, marker="*", ms=14, color="gold", mec="darkorange")
    cam = scene.camera
    lo, hi = scene.bounds()
    L = ray_length or 0.35 * float(np.hypot(*(hi - lo)))
    c = np.asarray(cam.position)
    for sgn in (-1, 1):
        w = cam.direction + sgn * cam.tan_half * cam.right
        w = w / np.hypot(*w)
        ax.plot([c[0], c[0] + L * w[0]], [c[1], c[1] + L * w[1]], color="tab:red", lw=0.8, ls="--")
    ax.plot(*c, marker="o", color="tab:red")
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax
