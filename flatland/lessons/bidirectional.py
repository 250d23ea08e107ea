"""Checks of lesson 5 (``lessons/05_bidirectional.py``): the MIS weight of a bidirectional technique.

Exercise 5.1 ``mis_weight``, from the per-vertex densities p→ and p← of paths that
flatland's techniques sampled in built-in scenes (:func:`mis_test_paths`), against
:func:`flatland.reference.mis.reference_weights`.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..technique import techniques_of_length
from .diagnosis import (ExerciseError, as_number, call_exercise, first_index, first_seen, fmt,
                        fmt_args, refuse_imprecise_weights, say)


#: (scene, length) pairs the MIS weight is checked on: diffuse, glossy, specular
#: (dielectric water, a mirror), point lights, a thin lens (t = 0), and the Cornell box
#: with a mirror for its green wall, whose L D S D E paths can be sampled by techniques
#: on both sides of two that cannot (s = 0, 1 and 4, not 2 and 3).
_MIS_SCENES = (("cornell", 2), ("cornell", 3), ("cornell", 4), ("furnace", 3), ("pool", 3),
               ("pool", 4), ("glossy_plates", 3), ("thin_lens", 2), ("thin_lens", 3),
               ("point_light_floor", 2), ("mirror_lamp", 2), ("cornell_mirror", 4),
               ("cornell_mirror", 5))

#: Scenes whose test paths are chosen among those with a sampleable technique on each
#: side of one that cannot sample them (a delta vertex between two non-delta ones).
_GAPPED = ("cornell_mirror",)

#: Per-vertex scale factors of the rescaled copies of the test paths: p→(x_i) and p←(x_i)
#: both times c_i leave every ratio p→/p←, and so every weight, unchanged, but put the
#: path densities p_s themselves (products of k+1 factors) out of the range of a float:
#: all large, all tiny, or mixed (1e200 for the first vertices, 1e-200 for the others,
#: whose partial products overflow and underflow although the whole is near 1).
_SCALES = ("1e120", "1e-120", "mixed")


def _scale_vector(name, k):
    if name == "mixed":
        return np.where(np.arange(k + 1) < (k + 2) // 2, 1e200, 1e-200)
    return np.full(k + 1, float(name))


def _load_check_scene(name):
    from dataclasses import replace

    from ..reference import scenes as ref
    from ..scene import Material, load_scene
    if name in ("point_light_floor", "light_two_walls", "mirror_lamp"):
        return getattr(ref, name)(pixels=8)
    if name == "cornell_mirror":
        scene = load_scene("cornell").with_camera(pixels=8)
        return replace(scene, materials={**scene.materials,
                                         "green": Material("green", "mirror", reflectance=0.8)},
                       name="cornell_mirror")
    return load_scene(name).with_camera(pixels=8)


def _gapped(can) -> bool:
    """Whether a technique that cannot sample lies between two that can."""
    idx = np.flatnonzero(can)
    return len(idx) >= 2 and not can[idx[0]:idx[-1] + 1].all()


@lru_cache(maxsize=None)
def mis_test_paths(per_scene: int = 12):
    """Paths sampled by flatland's techniques in built-in scenes, with their p→, p←.

    Returns a tuple of dicts: scene, k, s (the technique that sampled it), pos, seg,
    light, p_fwd, p_rev, delta, can_sample [k+2], counts [k+2], balance [k+2] and
    power [k+2] (β = 2) — the reference weights of every technique from
    :func:`flatland.reference.mis.reference_weights`.
    """
    from ..kernels.diagnostics import sample_technique_paths
    from ..kernels.mis import BALANCE, POWER
    from ..reference.mis import PathPdfs, reference_weights
    from ..scene import compile_scene

    out = []
    for name, k in _MIS_SCENES:
        scene = _load_check_scene(name)
        sd = compile_scene(scene)
        P = sd.cam_pixels
        found = []
        for pixel in range(P):
            pos, seg, value, _, light, _, _ = sample_technique_paths(sd, k, pixel, 7 + pixel, 64, BALANCE, 2.0)
            for i, s in zip(*np.nonzero(value)):
                if name in _GAPPED:
                    from ..reference.mis import is_delta
                    d = np.array([0 < j < k and bool(is_delta(sd, sd.seg_mat[seg[i, s][j]]))
                                  for j in range(k + 1)])
                    if not _gapped(np.array([tq.can_sample(d, False, True)
                                             for tq in techniques_of_length(k)])):
                        continue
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
            counts = np.array([tq.sample_count(P) for tq in techniques_of_length(k)])
            out.append(dict(scene=name, k=k, s=s, pos=pos, seg=seg, light=light,
                            p_fwd=path.fwd.copy(), p_rev=path.rev.copy(), delta=path.delta.copy(),
                            point_light=bool(path.point_light), pinhole=bool(path.pinhole),
                            can_sample=can, counts=counts,
                            pdf=np.array([path.technique_pdf(q) for q in range(k + 2)]),
                            balance=reference_weights(sd, pos, seg, light, BALANCE),
                            power=reference_weights(sd, pos, seg, light, POWER, 2.0)))
    return tuple(out)


def _scaled_cases(cases):
    """Copies of the test paths with p→(x_i), p←(x_i) both times c (``_SCALES``): the same
    weights, path densities of 1e±480 that no float holds."""
    out = []
    for case in cases:
        for name in _SCALES:
            c = _scale_vector(name, case["k"])
            out.append({**case, "p_fwd": case["p_fwd"] * c, "p_rev": case["p_rev"] * c, "scale": name})
    return out


#: The conventions a wrong answer is reminded of (not the formula).
_CONVENTIONS = ("Conventions: technique s' takes x_0 … x_{s'−1} from the light sub-path (p→) and "
                "x_{s'} … x_k from the camera sub-path (p←); it takes n_{s'} = counts[s'] samples; "
                "the techniques that can sample x̄ share its weight, the others get none.")


def _mis_candidates(s, pf, pr, can, n, beta):
    """Weights of technique s under several classic mistakes (nan where undefined)."""
    k = len(pf) - 1
    S = k + 2
    with np.errstate(all="ignore"):
        def walk(up, down, stop=False, skip=False):
            r = np.zeros(S)
            r[s] = 1.0
            for q in range(s + 1, S):
                if stop and not can[q]:
                    break
                r[q] = r[q - 1] * (1.0 if skip and not can[q] else up(q - 1))
            for q in range(s - 1, -1, -1):
                if stop and not can[q]:
                    break
                r[q] = r[q + 1] * (1.0 if skip and not can[q] else down(q))
            return r

        def w(ratio, counts=n, valid=can, b=beta, who=s):
            t = np.where(valid & (ratio > 0), (counts * ratio) ** b, 0.0)
            return t[who] / t.sum()

        def pw(ratio, b):  # exponent on p only
            t = np.where(can & (ratio > 0), n * ratio ** b, 0.0)
            return t[s] / t.sum()

        up, down = (lambda q: pf[q] / pr[q]), (lambda q: pr[q] / pf[q])
        right = walk(up, down)
        swapped = np.array([np.prod(pr[:q]) * np.prod(pf[q:]) for q in range(S)])
        shifted_up = walk(lambda q: pf[q + 1] / pr[q + 1] if q + 1 <= k else 0.0,
                          lambda q: pr[q + 1] / pf[q + 1] if q + 1 <= k else 0.0)
        shifted_dn = walk(lambda q: pf[q - 1] / pr[q - 1] if q >= 1 else 0.0,
                          lambda q: pr[q - 1] / pf[q - 1] if q >= 1 else 0.0)
        t_num = np.where(can & (right > 0), right, 0.0)
        return [
            (w(right, counts=np.ones(S)), "the sample counts are ignored: light tracing (t = 1) and "
             "t = 0 splat into any pixel, so each takes P samples per pixel sample (counts[s']), the "
             "others one."),
            (w(right, counts=1.0 / n), "the sample counts are inverted: a technique that takes more "
             "samples gets more weight, not less."),
            (n[s] * t_num[s] ** beta / np.sum(t_num ** beta), "the sample counts appear in the "
             "numerator only: every technique in the sum takes its own n_{s'} samples."),
            (w(right, counts=n[::-1]), "the sample counts are applied to the wrong techniques: "
             "counts[s'] belongs to technique s' (s' light vertices), not to k+1−s'."),
            (w(right, valid=np.ones(S, bool)), "techniques that cannot sample the path get weight: a "
             "connection at a delta vertex (or s = 0 with a point light, t = 0 with a pinhole) "
             "has a finite 'pdf' made of the delta's probabilities, but the technique never "
             "produces the path — leave out every s' with can_sample[s'] False."),
            (w(walk(up, down, stop=True)), "you stop walking at the first technique that cannot "
             "sample the path: a technique that cannot sample it still changes which vertex is on "
             "which side, and the techniques beyond it (s = 4 of L D S D E, from s = 1) can sample "
             "it — walk through it, give it no weight."),
            (w(walk(up, down, skip=True)), "you skip the vertex that changes sides at a technique "
             "that cannot sample the path: its ratio still belongs to the densities of the "
             "techniques beyond it — walk through it, give it no weight."),
            (w(walk(down, up)), "the ratios are upside down: moving to technique s+1 moves x_s from "
             "the camera sub-path to the light sub-path, so its p← leaves the product and its p→ "
             "enters."),
            (w(shifted_up), "the ratio index is off by one: moving from technique s to s+1 moves the "
             "vertex x_s to the light side, not x_{s+1}."),
            (w(shifted_dn), "the ratio index is off by one: moving from technique s to s+1 moves the "
             "vertex x_s to the light side, not x_{s−1}."),
            (w(swapped), "p→ and p← are swapped: the first s vertices of technique s come from the "
             "light (p→), the others from the camera (p←)."),
            (w(right, who=k + 1 - s) if can[k + 1 - s] else 0.0, "you return the weight of "
             "technique k+1−s: s counts light sub-path vertices, t = k+1−s camera ones."),
            (w(right, b=1.0), "beta is ignored: with beta = 2 the weight is the power heuristic."),
            (pw(right, beta), "the exponent is applied to p alone; it applies to n p, the density "
             "of all of a technique's samples."),
            (w(right, b=0.0) if beta != 0 else np.nan, "uniform weights: 1/(number of techniques "
             "that can sample the path), whatever their pdfs."),
        ]


_NAMES = ("s", "p_fwd", "p_rev", "can_sample", "counts", "beta")


def _call_unchanged(mis_weight, args, head, where):
    """mis_weight(*args) on copies; an ExerciseError if it changes one of them."""
    copies = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)
    out = call_exercise(mis_weight, copies, head, where)
    for name, a, c in zip(_NAMES, args, copies):
        if isinstance(a, np.ndarray) and not (c.dtype == a.dtype and c.shape == a.shape
                                              and np.array_equal(c, a)):
            raise ExerciseError(f"{head}: your function changes its input {name} (in place: `*=`, "
                                f"`/=`, or an assignment into it): the caller's array is not yours "
                                f"to change; work on a copy.\n  on the input {where}\n"
                                f"  {name} after your call: {fmt(c)}")
    return out


def check_mis_weight(mis_weight) -> None:
    """Exercise 5.1: ``mis_weight(s, p_fwd, p_rev, can_sample, counts, beta=1.0)``.

    The MIS weight of technique s for a path x_0 … x_k it sampled, from the
    per-vertex area densities p→(x_i) (``p_fwd``), p←(x_i) (``p_rev``), which
    techniques can sample the path (``can_sample[s']``) and their sample counts
    n_s' (``counts``); β = 1 is the balance heuristic, β = 2 the power heuristic.
    Checked against :func:`flatland.reference.mis.reference_weights` on paths that
    flatland's techniques sampled in built-in scenes (diffuse, glossy, water, a
    mirror, point lights, a thin lens, L D S D E paths whose sampleable techniques
    lie on both sides of unsampleable ones), for every technique that can sample each
    path, and on copies of those paths with p→(x_i), p←(x_i) both scaled by 1e±120 or 1e±200
    (the same weights, path densities beyond a float's range); the inputs must be
    left unchanged.  Diagnoses: counts ignored, inverted or in the numerator only,
    can_sample ignored, the walk stopped or a ratio skipped at an unsampleable
    technique, inverted or shifted ratios, p→/p← swapped, s confused with t, β ignored
    or on p alone, densities over/underflowing, single precision, inputs changed;
    weights that do not sum to 1 over the techniques.
    """
    head = "Exercise 5.1 (mis_weight)"
    cases = mis_test_paths()
    all_cases = [{**c, "scale": None} for c in cases] + _scaled_cases(cases)
    got, want, wheres, cand_vals, cand_msgs, per_path, scaled = [], [], [], [], None, [], []
    for case in all_cases:
        k = case["k"]
        pf, pr, can, n = case["p_fwd"], case["p_rev"], case["can_sample"], case["counts"]
        for beta, key in ((1.0, "balance"), (2.0, "power")):
            ref = case[key]
            g_path = np.zeros(k + 2)
            for s in range(k + 2):
                if not (can[s] and case["pdf"][s] > 0):
                    continue
                args = (s, pf.copy(), pr.copy(), can.copy(), n.copy(), beta)
                where = (f"{case['scene']}, length k = {k}, path sampled by s = {case['s']}"
                         + (f", p→(x_i), p←(x_i) times {fmt(_scale_vector(case['scale'], k))}"
                            if case["scale"] else "")
                         + ": " + fmt_args(_NAMES, args))
                g = as_number(_call_unchanged(mis_weight, args, head, where), head, where)
                g_path[s] = g
                got.append(g)
                want.append(ref[s])
                wheres.append(where)
                scaled.append(case["scale"] is not None)
                cands = _mis_candidates(s, pf, pr, can, n, beta)
                cand_vals.append([v for v, _ in cands])
                cand_msgs = [m for _, m in cands]
            if case["scale"] is None:
                per_path.append((case, beta, g_path, ref))
    got, want, scaled = np.array(got), np.array(want), np.array(scaled)
    n_paths = len(cases)
    if np.allclose(got, want, rtol=1e-9, atol=1e-12):
        say(f"✓ Exercise 5.1: mis_weight is correct ({n_paths} paths from {len(_MIS_SCENES)} "
            f"scene/length pairs and their rescaled copies, {len(got)} weights, balance and power "
            "heuristics)")
        return
    with np.errstate(all="ignore"):
        bad = ~np.isclose(got, want, rtol=1e-9, atol=1e-12)
    plain = ~scaled
    cv = np.array(cand_vals, dtype=float)
    with np.errstate(all="ignore"):
        for j, message in enumerate(cand_msgs):
            if np.allclose(got[plain], cv[plain, j], rtol=1e-6, atol=1e-12, equal_nan=True):
                i = first_index(bad & plain)
                raise ExerciseError(f"{head}: {message}\n  {_CONVENTIONS}\n"
                                    f"{first_seen(wheres[i], got[i], want[i])}")
    if not bad[plain].any():
        i = first_index(bad)
        raise ExerciseError(
            f"{head}: right on the sampled paths, wrong once their p→(x_i), p←(x_i) are both scaled "
            f"by 1e±120 or 1e±200 (vertex by vertex): the path densities p_{{s'}} themselves (products of "
            f"k+1 such factors) over- or underflow a float (inf/inf, 0/0), but their ratios to p_s "
            f"do not change.  Work with the ratios p_{{s'}}/p_s, built one vertex at a time, never "
            f"with the products.\n{first_seen(wheres[i], got[i], want[i])}")
    refuse_imprecise_weights(head, got, want, wheres, plain, bad,
                             "  Every density of the technique s that sampled the path is > 0, so "
                             "a ratio to p_s never divides by zero.")
    for case, beta, g, ref in per_path:
        if not math.isclose(g.sum(), 1.0, rel_tol=1e-9):
            raise ExerciseError(
                f"{head}: your weights sum to {g.sum():.12g}, not 1, over the techniques that can "
                f"sample this path ({case['scene']}, k = {case['k']}, β = {beta:g})\n"
                f"  p_fwd = {fmt(case['p_fwd'])}\n  p_rev = {fmt(case['p_rev'])}\n"
                f"  can_sample = {fmt(case['can_sample'])}, counts = {fmt(case['counts'])}\n"
                f"  your weights:  {fmt(g)}\n  right weights: {fmt(ref)}\n  {_CONVENTIONS}")
    i = first_index(bad & plain)
    raise ExerciseError(f"{head}: your weights sum to 1 but are wrong\n  {_CONVENTIONS}\n"
                        f"{first_seen(wheres[i], got[i], want[i])}")
