"""Checks of lesson 4 (``lessons/04_mis_1d.py``): the MIS heuristics in one dimension.

Exercises 4.1 ``balance_heuristic`` and 4.2 ``power_heuristic`` (with sample counts,
without overflow); their weights are explained as whole vectors over the techniques.
"""

from __future__ import annotations

import math

import numpy as np

from .diagnosis import (ExerciseError, as_number, call_exercise, first_index, first_seen, fmt,
                        fmt_args, say, seeded_rng)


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
            where = fmt_args(names, args)
            w.append(as_number(call_exercise(fn, args, head, where), head, where))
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
    i0 = first_index(bad)
    for values, message in candidates:
        if np.allclose(flat_g, np.concatenate(values), rtol=1e-6, atol=1e-12, equal_nan=True):
            raise ExerciseError(f"{head}: {message}\n  {why}\n{first_seen(wh[i0], flat_g[i0], flat_w[i0])}")
    nonfinite = ~np.isfinite(flat_g)
    if nonfinite.any():
        i = first_index(nonfinite)
        raise ExerciseError(f"{head}: returned {flat_g[i]} (not a number)\n  on the input {wh[i]}; "
                            f"the right weight is {fmt(flat_w[i])}.")
    for g, w, case in zip(got, want, cases):
        if w.sum() > 0 and not math.isclose(g.sum(), 1.0, rel_tol=1e-9):
            raise ExerciseError(
                f"{head}: your weights sum to {g.sum():.6g}, not 1, for {case_text(case)}\n"
                f"  your weights: {fmt(g)}\n  right weights: {fmt(w)}\n"
                "  MIS weights must sum to 1 over the techniques wherever some technique can sample "
                f"the point: that is what keeps the combination unbiased.  {why}")
    raise ExerciseError(f"{head}: your weights sum to 1 but are wrong\n  {why}\n"
                        f"{first_seen(wh[i0], flat_g[i0], flat_w[i0])}")


def check_balance_heuristic(balance_heuristic) -> None:
    """Exercise 4.1: ``balance_heuristic(i, pdfs, counts)`` = n_i p_i / Σ_j n_j p_j.

    ``pdfs[j]`` is technique j's density at the sample, ``counts[j]`` its number of
    samples (numpy arrays).  Diagnoses: sample counts ignored or used on one side
    only, no normalisation, the maximum heuristic, technique i left out of the sum,
    the index ignored; weights that do not sum to 1 (with the input).
    """
    head = "Exercise 4.1 (balance_heuristic)"
    cases = _heuristic_cases(seeded_rng())
    names = ("i", "pdfs", "counts")
    got, wheres = _weights(balance_heuristic, lambda i, c: (i, c[0].copy(), c[1].copy()), cases, head, names)
    want = [np.array([reference_balance_heuristic(i, p, n) for i in range(len(p))]) for p, n in cases]
    if all(np.allclose(g, w, rtol=1e-9, atol=1e-12) for g, w in zip(got, want)):
        say(f"✓ Exercise 4.1: balance_heuristic is correct ({len(cases)} sets of pdfs and sample counts)")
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
                      lambda c: f"pdfs = {fmt(c[0])}, counts = {fmt(c[1])}")
    

def check_power_heuristic(power_heuristic) -> None:
    """Exercise 4.2: ``power_heuristic(i, pdfs, counts, beta=2)`` = (n_i p_i)^β / Σ_j (n_j p_j)^β.

    Checked at β = 2, 3 and 1/2, and at densities of 10^±170 (as long paths produce),
    where (n p)^β over- or underflows unless computed relative to the largest n_j p_j.
    Diagnoses: β ignored or fixed at 2, the exponent applied to p alone, sample counts
    ignored, no normalisation, weights that do not sum to 1, overflow.
    """
    head = "Exercise 4.2 (power_heuristic)"
    base = _heuristic_cases(seeded_rng(), 40)
    cases = [(p, n, beta) for beta in (2.0, 3.0, 0.5) for p, n in base]
    names = ("i", "pdfs", "counts", "beta")
    got, wheres = _weights(power_heuristic, lambda i, c: (i, c[0].copy(), c[1].copy(), c[2]), cases,
                           head, names)
    want = [np.array([reference_power_heuristic(i, p, n, b) for i in range(len(p))]) for p, n, b in cases]
    text = lambda c: f"pdfs = {fmt(c[0])}, counts = {fmt(c[1])}, beta = {fmt(c[2])}"  # noqa: E731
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
            i = first_index(~np.isclose(g, w, rtol=1e-9, atol=1e-12) | ~np.isfinite(g))
            raise ExerciseError(
                f"{head}: right for ordinary densities, but {fmt(g[i])} instead of {fmt(w[i])} at "
                f"densities like {case[0][0]:.0e}: (n p)^β over- or underflows (1e170² = inf, "
                "1e−170² = 0).  Divide every n_j p_j by the largest one before raising to β: the "
                "weight is unchanged, and the largest term becomes 1 (flatland goes further and "
                f"works with logarithms of ratios, kernels/mis.py).\n  on the input {wh[i]}")
    say(f"✓ Exercise 4.2: power_heuristic is correct ({len(cases) + len(extreme)} sets of pdfs, "
        "β = 2, 3, 1/2, extreme densities included)")
