"""Checks of lesson 6 (``lessons/06_sds.py``): which techniques can sample a path.

Exercise 6.1 ``can_sample``, from the delta flags of the path's vertices, checked
exhaustively for k = 1 … 5.
"""

from __future__ import annotations

import numpy as np

from ..technique import Technique
from .diagnosis import ExerciseError, call_exercise, first_index, fmt, fmt_args, say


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
    exhaustively for k = 1 … 5; ``delta`` must be left unchanged.  A wrong answer is
    taken apart into its rules for s = 0, for t = 0 and for the connections, each
    compared with the classic mistakes: off-by-one connection edges, one end only, any
    delta on the path taken as fatal (for the connections, or for every technique), the
    point light or pinhole rules missing, swapped, inverted or over-applied (s = 1 with
    a point light, t = 1 with a pinhole, every connection); an index past delta[k] is
    explained.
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
        k = len(delta) - 1
        where = f"k = {k}, " + fmt_args(names, (s, delta, pl, ph))
        arg = delta.copy()
        try:
            out = call_exercise(can_sample, (s, arg, pl, ph), head, where)
        except ExerciseError as e:
            if isinstance(e.__cause__, IndexError):
                raise ExerciseError(
                    f"{e}\n  An index outside delta[0 … k]: " +
                    ("s = k+1 (t = 0) has no connection edge; the light sub-path must hit the lens."
                     if s == k + 1 else "s = 0 has no connection edge; the camera sub-path must hit the light."
                     if s == 0 else "technique s's connection edge lies within x_0 … x_k.")) from e.__cause__
            raise
        if not np.array_equal(arg, delta):
            raise ExerciseError(f"{head}: your function changes its input delta (now {fmt(arg)}): the "
                                f"caller's array is not yours to change.\n  on the input {where}")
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

    def inner(d, k, *idx):
        return all(not d[i] for i in idx if 0 <= i <= k)

    # A wrong answer as three parts: its rule for s = 0, for t = 0 and for the connections.
    start = [  # s = 0: the camera sub-path must hit the light
        (lambda d, pl, ph: not pl, None),
        (lambda d, pl, ph: True, "s = 0 is always allowed: the camera sub-path must hit the light by "
         "chance, which a point light (no area) never is."),
        (lambda d, pl, ph: not ph, "s = 0 follows the pinhole flag: s = 0 is the camera sub-path "
         "hitting the light, so the light decides."),
        (lambda d, pl, ph: False, "s = 0 is never allowed: a camera sub-path can hit an area light."),
        (lambda d, pl, ph: not pl and not d.any(), "s = 0 fails whenever the path has a delta vertex: "
         "the camera sub-path follows every mirror and refraction, it only has to hit the light."),
    ]
    end = [  # t = 0: the light sub-path must hit the lens
        (lambda d, pl, ph: not ph, None),
        (lambda d, pl, ph: True, "t = 0 (s = k+1) is always allowed: the light sub-path must hit the "
         "lens by chance, which a pinhole (no aperture) never is."),
        (lambda d, pl, ph: not pl, "t = 0 (s = k+1) follows the point-light flag: t = 0 is the light "
         "sub-path hitting the lens, so the camera decides."),
        (lambda d, pl, ph: False, "t = 0 (s = k+1) is never allowed: a light sub-path can hit a thin "
         "lens."),
        (lambda d, pl, ph: not ph and not d.any(), "t = 0 fails whenever the path has a delta vertex: "
         "the light sub-path follows every mirror and refraction, it only has to hit the lens."),
    ]
    middle = [  # 1 ≤ s ≤ k: the connection edge
        (lambda s, d, pl, ph, k: inner(d, k, s - 1, s), None),
        (lambda s, d, pl, ph, k: not d.any(), "any delta vertex on the path makes your connection "
         "fail; only the two end points of the connection edge matter — deltas elsewhere lie on "
         "the sub-paths, which sample them (a mirror bounce is easy to sample, it is impossible to "
         "connect to)."),
        (lambda s, d, pl, ph, k: inner(d, k, s, s + 1), "the connection edge is off by one: "
         "technique s has s light vertices, x_0 … x_{s−1}, so x_{s+1} is not on its edge."),
        (lambda s, d, pl, ph, k: inner(d, k, s - 2, s - 1), "the connection edge is off by one: "
         "technique s has s light vertices, x_0 … x_{s−1}, so x_{s−2} is not on its edge."),
        (lambda s, d, pl, ph, k: not d[s - 1], "only the light side of the connection is tested; "
         "the connection needs both its end points non-delta."),
        (lambda s, d, pl, ph, k: not d[s], "only the camera side of the connection is tested; the "
         "connection needs both its end points non-delta."),
        (lambda s, d, pl, ph, k: inner(d, k, s - 1, s) and not (s == 1 and pl) and not (s == k and ph),
         "a point light forbids s = 1 here, and a pinhole t = 1: both are deltas in *position*, not "
         "in direction.  Next-event estimation connects to a point light (its emission is known in "
         "every direction) and light tracing connects to a pinhole (its W_e is known for every "
         "direction)."),
        (lambda s, d, pl, ph, k: inner(d, k, s - 1, s) and not (s == 1 and pl),
         "a point light forbids s = 1 here: a point light is a delta in position, not in direction; "
         "next-event estimation connects to it (its emission is known in every direction)."),
        (lambda s, d, pl, ph, k: inner(d, k, s - 1, s) and not (s == k and ph),
         "a pinhole forbids t = 1 here: a pinhole is a delta in position, not in direction; light "
         "tracing connects to it (its W_e is known for every direction)."),
        (lambda s, d, pl, ph, k: inner(d, k, s - 1, s) and not pl and not ph,
         "a point light or a pinhole forbids every connection here: only hitting them is "
         "impossible (s = 0, t = 0); a connection to them works."),
    ]
    candidates = []
    for a, (fa, ma) in enumerate(start):
        for b, (fb, mb) in enumerate(end):
            for c, (fc, mc) in enumerate(middle):
                if a == b == c == 0:
                    continue
                values = rule(lambda s, d, pl, ph, k: fa(d, pl, ph) if s == 0 else
                              fb(d, pl, ph) if s == k + 1 else fc(s, d, pl, ph, k))
                if a == b == 4 and c == 1:
                    message = ("any delta vertex on the path makes every technique fail, s = 0 and "
                               "t = 0 included: only the end points of a connection edge matter; "
                               "a sub-path follows a mirror or a refraction without trouble (a mirror "
                               "bounce is easy to sample, it is impossible to connect to).")
                elif a == b == 2 and c == 0:
                    message = ("point_light and pinhole are swapped: s = 0 (the camera sub-path hits "
                               "the light) depends on the light, t = 0 (the light sub-path hits the "
                               "lens) on the camera.")
                elif a == b == 1 and c == 0:
                    message = ("s = 0 and t = 0 are always allowed here: hitting the light or the lens "
                               "by chance needs an area light or an aperture.")
                else:
                    message = "  ".join(m for m in (ma, mb, mc) if m)
                candidates.append((values, message))
    i0 = first_index(got != want)
    s, d, pl, ph = rows[i0]
    seen = (f"  First seen at {wheres[i0]}: you said {bool(got[i0])}, the answer is {bool(want[i0])}: "
            f"{_why_can_sample(s, d, pl, ph)}")
    for values, message in candidates:
        if np.array_equal(got, values):
            raise ExerciseError(f"{head}: {message}\n{seen}")
    wrong = got != want
    kind = np.array([0 if s == 0 else 2 if s == len(d) else 1 for s, d, _, _ in rows])
    parts = [f"{int(wrong[kind == g].sum())} of {int((kind == g).sum())} {what}"
             for g, what in ((0, "with s = 0"), (2, "with t = 0"), (1, "connections"))
             if wrong[kind == g].any()]
    raise ExerciseError(f"{head}: wrong on {int(wrong.sum())} of {len(rows)} inputs ({', '.join(parts)}), "
                        f"not by one of the classic mistakes (an edge off by one, one end only, any delta "
                        f"fatal, the point light and pinhole rules missing, swapped or over-applied).\n{seen}")
