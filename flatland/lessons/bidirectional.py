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
                        fmt_args, say)


#: (scene, length) pairs the MIS weight is checked on: diffuse, glossy, specular
#: (dielectric water, a mirror), point lights, a thin lens (t = 0).
_MIS_SCENES = (("cornell", 2), ("cornell", 3), ("cornell", 4), ("furnace", 3), ("pool", 3),
               ("pool", 4), ("glossy_plates", 3), ("thin_lens", 2), ("thin_lens", 3),
               ("point_light_floor", 2), ("mirror_lamp", 3), ("mirror_lamp", 2))


def _load_check_scene(name):
    from ..reference import scenes as ref
    from ..scene import load_scene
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
                         + fmt_args(names, args))
                g = as_number(call_exercise(mis_weight, args, head, where), head, where)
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
        say(f"✓ Exercise 5.1: mis_weight is correct ({len(cases)} paths from {len(_MIS_SCENES)} "
            f"scene/length pairs, {len(got)} weights, balance and power heuristics)")
        return
    why = ("p_{s'}(x̄) = ∏_{i<s'} p→(x_i) · ∏_{i≥s'} p←(x_i), so p_{s+1}/p_s = p→(x_s)/p←(x_s), and "
           "w_s = (n_s p_s)^β / Σ_{s' that can sample x̄} (n_{s'} p_{s'})^β.")
    bad = ~np.isclose(got, want, rtol=1e-9, atol=1e-12)
    i0 = first_index(bad)
    cv = np.array(cand_vals, dtype=float)
    for j, message in enumerate(cand_msgs):
        if np.allclose(got, cv[:, j], rtol=1e-6, atol=1e-12, equal_nan=False):
            raise ExerciseError(f"{head}: {message}\n  {why}\n{first_seen(wheres[i0], got[i0], want[i0])}")
    nonfinite = ~np.isfinite(got)
    if nonfinite.any():
        i = first_index(nonfinite)
        raise ExerciseError(f"{head}: returned {got[i]} (not a number)\n  on the input {wheres[i]};"
                            f" the right weight is {fmt(want[i])}.  A ratio p→/p← is always "
                            "finite when you walk outward from the technique s that sampled the path "
                            "(its own densities are all > 0).")
    for case, beta, g, ref in per_path:
        if not math.isclose(g.sum(), 1.0, rel_tol=1e-9):
            raise ExerciseError(
                f"{head}: your weights sum to {g.sum():.6g}, not 1, over the techniques that can sample "
                f"this path ({case['scene']}, k = {case['k']}, β = {beta:g})\n"
                f"  p_fwd = {fmt(case['p_fwd'])}\n  p_rev = {fmt(case['p_rev'])}\n"
                f"  can_sample = {fmt(case['can_sample'])}, counts = {fmt(case['counts'])}\n"
                f"  your weights:  {fmt(g)}\n  right weights: {fmt(ref)}\n  {why}")
    raise ExerciseError(f"{head}: your weights sum to 1 but are wrong\n  {why}\n"
                        f"{first_seen(wheres[i0], got[i0], want[i0])}")
