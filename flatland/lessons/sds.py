"""Checks of lesson 6 (``lessons/06_sds.py``): which techniques can sample a path.

Exercise 6.1 ``can_sample``, from the delta flags of the path's vertices, checked
exhaustively for k = 1 … 5.
"""

from __future__ import annotations

import numpy as np

from ..technique import Technique
from .diagnosis import ExerciseError, call_exercise, first_index, fmt_args, say


def reference_can_sample(s, delta, point_light, pinhole) -> bool:
    """Whether technique s can produce a path with these delta flags (flags, not pdfs):
    the technique model's rule (flatland/technique.py)."""
    return Technique(len(delta) - 1, s).can_sample(delta, point_light, pinhole)


def _why_can_sample(s, delta, point_light, pinhole) -> str:
    k = len(delta) - 1
    technique = Technique(k, s)
    t = technique.t
    why_not = technique.reason(technique.obstacle(delta, point_light, pinhole), explain=True)
    if why_not is not None:
        return f"technique s = {s} (t = {t}) cannot sample it: {why_not}."
    if s == 0:
        return "s = 0 must hit the light with a camera sub-path: possible for an area light."
    if s == k + 1:
        return "t = 0 must hit the lens with a light sub-path: possible for a thin lens."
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
        where = f"k = {len(delta) - 1}, " + fmt_args(names, (s, delta, pl, ph))
        out = call_exercise(can_sample, (s, delta.copy(), pl, ph), head, where)
        if not isinstance(out, (bool, np.bool_)) and out not in (0, 1):
            raise ExerciseError(f"{head}: should return True or False, got {out!r}\n  on the input {where}")
        got.append(bool(out))
        want.append(reference_can_sample(s, delta, pl, ph))
        wheres.append(where)
    got, want = np.array(got), np.array(want)
    if np.array_equal(got, want):
        say(f"✓ Exercise 6.1: can_sample is correct (all {len(rows)} techniques of every delta pattern, "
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
    i0 = first_index(got != want)
    s, d, pl, ph = rows[i0]
    seen = (f"  First seen at {wheres[i0]}: you said {bool(got[i0])}, the answer is {bool(want[i0])}: "
            f"{_why_can_sample(s, d, pl, ph)}")
    for values, message in candidates:
        if np.array_equal(got, values):
            raise ExerciseError(f"{head}: {message}\n{seen}")
    raise ExerciseError(f"{head}: wrong on {int((got != want).sum())} of {len(rows)} inputs.\n{seen}")
