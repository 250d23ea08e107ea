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
    """Ordinary cases: 2–5 techniques, densities 1e−2 … 1e2 (some 0), unequal counts; then
    a tie of n p and a zero density between positive ones."""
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


# no technique can sample the point: every weight is 0 (a convention; the estimators never
# evaluate it, but a NaN there poisons any sum it enters)
ZERO_CASES = [(np.array([0.0, 0.0]), np.array([1, 3])), (np.array([0.0, 0.0, 0.0]), np.array([2, 1, 1]))]

# densities of long paths: all huge, all tiny, and huge beside tiny (mixed magnitudes)
EXTREME_CASES = [(np.array([3e170, 1e169, 2e171]), np.array([1, 4, 2]), 2.0),
                 (np.array([3e-170, 1e-169, 0.0]), np.array([2, 1, 1]), 2.0),
                 (np.array([5e-200, 2e-201]), np.array([1, 8]), 3.0),
                 (np.array([1e10, 1e-170]), np.array([1, 1]), 2.0),
                 (np.array([1e-170, 3e120, 1.0]), np.array([2, 1, 5]), 2.0),
                 (np.array([1e100, 1e-100]), np.array([1, 1]), 3.0),
                 (np.array([2e-150, 1e150, 0.0]), np.array([1, 3, 2]), 0.5)]


def _weights(fn, args_of, cases, head, names):
    """Call fn for every technique of every case; returns (list of arrays, list of wheres, the
    first input whose return value was single precision or None).  The input arrays must
    be unchanged by the call."""
    out, wheres, single = [], [], None
    for case in cases:
        w, wh = [], []
        for i in range(len(case[0])):
            args = args_of(i, case)
            where = fmt_args(names, args)
            value = call_exercise(fn, args, head, where)
            for name, given, before in zip(names[1:3], args[1:3], case[:2]):
                if not np.array_equal(given, before):
                    raise ExerciseError(
                        f"{head}: your function changes its input {name} (from {fmt(before)} to "
                        f"{fmt(given)}): an in-place operation such as pdfs *= counts writes into "
                        "the caller's array, and the caller passes the same array for every "
                        "technique i: every later weight is computed from densities you changed "
                        "(lesson 4's exact variances come out wrong, even negative).  Compute a "
                        f"new array instead.\n  on the input {fmt_args(names, (i, *case))}")
            if single is None and np.asarray(value).dtype in (np.float32, np.float16):
                single = where
            w.append(as_number(value, head, where))
            wh.append(where)
        out.append(np.array(w))
        wheres.append(wh)
    return out, wheres, single


FLOAT32 = ("your weights agree with the right ones to about 7 digits only: they are computed in "
           "single precision (float32).  Weights are summed over millions of samples, and path "
           "densities span more than float32's range (1e±38): use float64, numpy's default.")


def _diagnose_weights(head, got, want, wheres, candidates, why, cases, case_text, single=None):
    """Explain per-case weight vectors got ≠ want: known mistakes, float32, nans, sums ≠ 1."""
    flat_g = np.concatenate(got)
    flat_w = np.concatenate(want)
    bad = ~np.isclose(flat_g, flat_w, rtol=1e-9, atol=1e-12)
    wh = [w for ws in wheres for w in ws]
    i0 = first_index(bad) if bad.any() else 0          # float32 values can all round right
    for values, message in candidates:
        if np.allclose(flat_g, np.concatenate(values), rtol=1e-6, atol=1e-12, equal_nan=True):
            raise ExerciseError(f"{head}: {message}\n  {why}\n{first_seen(wh[i0], flat_g[i0], flat_w[i0])}")
    if single is not None or np.allclose(flat_g, flat_w, rtol=1e-5, atol=1e-7):
        where = single if single is not None else wh[i0]
        raise ExerciseError(f"{head}: {FLOAT32}\n  on the input {where}"
                            + ("" if single is not None else
                               f": yours {float(flat_g[i0])!r}, right {float(flat_w[i0])!r}."))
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


def _check_zero_cases(head, got, wheres) -> None:
    """Every weight is 0 where no technique can sample the point (all pdfs 0)."""
    for g, wh in zip(got, wheres):
        if np.any(g != 0):
            i = first_index(g != 0)
            what = "nan" if math.isnan(g[i]) else fmt(g[i])
            raise ExerciseError(
                f"{head}: {what} where every pdf is 0\n  on the input {wh[i]}.  No technique can "
                "sample such a point; its weights are never used by an estimate, but a NaN "
                "there poisons any sum it enters (the lesson's plots, flatland's kernels): the "
                "convention is weight 0 there.")


def _max_heuristic(tie):
    """The maximum heuristic with its ties split (the check's own), given to the first (argmax)
    or given to all (n p >= max), as students write it.  It is no exercise, only a wrong
    answer to 4.1; since the checks include a tie (pdfs (0.5, 2), counts (4, 1)), it is
    recognised whichever way the ties are broken, and named as the maximum heuristic."""
    def w(i, p, n):
        q = n * p
        top = q == q.max()
        if tie == "first":
            return float(i == np.argmax(q))
        return float(top[i]) / (top.sum() if tie == "split" else 1)
    return w


def check_balance_heuristic(balance_heuristic) -> None:
    """Exercise 4.1: ``balance_heuristic(i, pdfs, counts)``, Veach's balance heuristic with
    sample counts.

    ``pdfs[j]`` is technique j's density at the sample, ``counts[j]`` its number of
    samples (numpy arrays); where every pdf is 0 the weight is 0.  The input arrays must
    be unchanged by the call.  Diagnoses: sample counts ignored, used on one side only or
    twice, no normalisation, the ratio inverted, the maximum heuristic (ties broken any
    way), technique i left out of the sum, the index ignored, uniform weights, float32,
    input mutation, NaN where every pdf is 0; weights that do not sum to 1 (with the input).
    """
    head = "Exercise 4.1 (balance_heuristic)"
    cases = _heuristic_cases(seeded_rng())
    names = ("i", "pdfs", "counts")
    args_of = lambda i, c: (i, c[0].copy(), c[1].copy())  # noqa: E731
    got, wheres, single = _weights(balance_heuristic, args_of, cases, head, names)
    got_0, wheres_0, _ = _weights(balance_heuristic, args_of, ZERO_CASES, head, names)
    want = [np.array([reference_balance_heuristic(i, p, n) for i in range(len(p))]) for p, n in cases]
    if single is not None or not all(np.allclose(g, w, rtol=1e-9, atol=1e-12) for g, w in zip(got, want)):
        why = ("A sample of technique i at x could have been drawn by any technique j, which takes "
               "n_j samples; the balance heuristic makes every sample's f divided by the density "
               "of all the samples together (Veach 1997, §9.2).")
        cand = lambda f: [np.array([f(i, p, n) for i in range(len(p))]) for p, n in cases]  # noqa: E731
        with np.errstate(all="ignore"):
            candidates = [
                (cand(lambda i, p, n: p[i] / p.sum()), "the sample counts are ignored: technique j "
                 "takes n_j samples, and each of them could have drawn x."),
                (cand(lambda i, p, n: n[i] * p[i] / p.sum()), "the sample counts appear in the numerator "
                 "only (so the weights do not sum to 1)."),
                (cand(lambda i, p, n: p[i] / n[i] / (p / n).sum()), "you divide by the sample counts: "
                 "a technique that takes more samples is more likely to have drawn x, not less."),
                (cand(lambda i, p, n: p[i] / (n * p).sum()), "the sample counts appear in the denominator "
                 "only (so the weights do not sum to 1)."),
                (cand(lambda i, p, n: n[i] ** 2 * p[i] / (n ** 2 * p).sum()), "the sample counts are "
                 "applied twice (n²): each sample counts once."),
                (cand(lambda i, p, n: n[i] * p[i]), "no normalisation: your weights do not sum to 1 "
                 "over the techniques."),
                (cand(lambda i, p, n: p[i]), "you return the density p_i itself, not a weight (a "
                 "weight is dimensionless, between 0 and 1)."),
                (cand(lambda i, p, n: (n * p).sum() / (n[i] * p[i])), "the ratio is upside down: a "
                 "weight is a share, at most 1."),
                (cand(_max_heuristic("split")), "that is the maximum heuristic (weight 1 for the "
                 "technique with the largest n p); the balance heuristic shares the weight."),
                (cand(_max_heuristic("first")), "that is the maximum heuristic, ties to the first "
                 "(argmax); the balance heuristic shares the weight."),
                (cand(_max_heuristic("all")), "that is the maximum heuristic, ties to all (>=), so "
                 "tied weights sum to more than 1; the balance heuristic shares the weight."),
                (cand(lambda i, p, n: n[i] * p[i] / ((n * p).sum() - n[i] * p[i])),
                 "the sum in the denominator leaves technique i out; it runs over every technique."),
                (cand(lambda i, p, n: n[0] * p[0] / (n * p).sum()), "you return technique 0's weight "
                 "whatever i is."),
                (cand(lambda i, p, n: 1.0 / len(p)), "uniform weights 1/m ignore the densities."),
            ]
        _diagnose_weights(head, got, want, wheres, candidates, why, cases,
                          lambda c: f"pdfs = {fmt(c[0])}, counts = {fmt(c[1])}", single)
    # huge, tiny and mixed densities: no power, so nothing should over- or underflow
    extreme = [(p, n) for p, n, _ in EXTREME_CASES]
    got_x, wheres_x, _ = _weights(balance_heuristic, args_of, extreme, head, names)
    for g, wh, (p, n) in zip(got_x, wheres_x, extreme):
        w = np.array([reference_balance_heuristic(i, p, n) for i in range(len(p))])
        if not np.allclose(g, w, rtol=1e-9, atol=1e-12):
            i = first_index(~np.isclose(g, w, rtol=1e-9, atol=1e-12) | ~np.isfinite(g))
            raise ExerciseError(
                f"{head}: right for ordinary densities, but {fmt(g[i])} instead of {fmt(w[i])} for "
                f"pdfs = {fmt(p)}: densities of long paths reach 1e±170, and the weights are "
                "ordinary numbers between 0 and 1 whatever they are.  An epsilon added against "
                "division by 0 swamps densities of 1e−170 (where every pdf is 0 the weight is 0 "
                "by convention: test for it); a product or power of the densities themselves "
                f"over- or underflows.\n  on the input {wh[i]}")
    _check_zero_cases(head, got_0, wheres_0)
    say(f"✓ Exercise 4.1: balance_heuristic is correct ({len(cases) + len(extreme) + len(ZERO_CASES)} "
        "sets of pdfs and sample counts, ties, densities of 1e±170 and all-zero pdfs included)")


def check_power_heuristic(power_heuristic) -> None:
    """Exercise 4.2: ``power_heuristic(i, pdfs, counts, beta=2)``, the power heuristic with
    sample counts.

    Checked at β = 2, 3 and 1/2, where every pdf is 0 (weight 0), and at densities of
    10^±170 — all huge, all tiny and huge beside tiny, as long paths produce — where
    (n p)^β over- or underflows unless computed with care.  The input arrays must be
    unchanged by the call.  Diagnoses: β ignored or fixed at 2, the exponent applied to p
    alone, n alone, the sum or the numerator only, sample counts ignored, no normalisation,
    weights that do not sum to 1, float32, input mutation, NaN where every pdf is 0,
    overflow, and scaling by the smallest n p (which overflows on mixed magnitudes).
    """
    head = "Exercise 4.2 (power_heuristic)"
    base = _heuristic_cases(seeded_rng(), 40)
    cases = [(p, n, beta) for beta in (2.0, 3.0, 0.5) for p, n in base]
    names = ("i", "pdfs", "counts", "beta")
    args_of = lambda i, c: (i, c[0].copy(), c[1].copy(), c[2])  # noqa: E731
    got, wheres, single = _weights(power_heuristic, args_of, cases, head, names)
    want = [np.array([reference_power_heuristic(i, p, n, b) for i in range(len(p))]) for p, n, b in cases]
    text = lambda c: f"pdfs = {fmt(c[0])}, counts = {fmt(c[1])}, beta = {fmt(c[2])}"  # noqa: E731
    why = ("The power heuristic raises each technique's n_j p_j to the power β before sharing the "
           "weight as the balance heuristic does (Veach 1997, §9.2).")
    if single is not None or not all(np.allclose(g, w, rtol=1e-9, atol=1e-12) for g, w in zip(got, want)):
        cand = lambda f: [np.array([f(i, p, n, b) for i in range(len(p))]) for p, n, b in cases]  # noqa: E731
        with np.errstate(all="ignore"):
            candidates = [
                (cand(lambda i, p, n, b: n[i] * p[i] / (n * p).sum()), "β is ignored: this is the "
                 "balance heuristic (β = 1)."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** 2 / ((n * p) ** 2).sum()), "right for β = 2 "
                 "only: use the argument beta (checked at β = 2, 3 and 1/2)."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** int(b) / ((n * p) ** int(b)).sum()),
                 "β is rounded to a whole number: the exponent may be any positive number "
                 "(checked at β = 1/2 too)."),
                (cand(lambda i, p, n, b: n[i] * p[i] ** b / (n * p ** b).sum()), "the exponent is "
                 "applied to p alone, not to the sample count with it."),
                (cand(lambda i, p, n, b: n[i] ** b * p[i] / (n ** b * p).sum()), "the exponent is "
                 "applied to n alone, not to the density with it."),
                (cand(lambda i, p, n, b: p[i] ** b / (p ** b).sum()), "the sample counts are ignored."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** b), "no normalisation: your weights do not "
                 "sum to 1 over the techniques."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** b / (n * p).sum() ** b), "the exponent is "
                 "applied to the sum in the denominator (the same as raising the balance "
                 "heuristic's weights to β), so the weights do not sum to 1."),
                (cand(lambda i, p, n, b: (n[i] * p[i]) ** b / (n * p).sum()), "the exponent is in the "
                 "numerator only, so the weights do not sum to 1."),
            ]
        _diagnose_weights(head, got, want, wheres, candidates, why, cases, text, single)
    # extreme densities
    got_x, wheres_x, _ = _weights(power_heuristic, args_of, EXTREME_CASES, head, names)
    want_x = [np.array([reference_power_heuristic(i, p, n, b) for i in range(len(p))])
              for p, n, b in EXTREME_CASES]
    with np.errstate(all="ignore"):
        by_smallest = []
        for p, n, b in EXTREME_CASES:
            q = n * p
            t = (q / q[q > 0].min()) ** b
            by_smallest.append(t / t.sum())
    for g, w, wh, case, s in zip(got_x, want_x, wheres_x, EXTREME_CASES, by_smallest):
        if not np.allclose(g, w, rtol=1e-9, atol=1e-12):
            i = first_index(~np.isclose(g, w, rtol=1e-9, atol=1e-12) | ~np.isfinite(g))
            if np.allclose(g, s, rtol=1e-6, atol=1e-12, equal_nan=True):
                raise ExerciseError(
                    f"{head}: {fmt(g[i])} instead of {fmt(w[i])} where the densities span many "
                    f"orders of magnitude ({fmt(case[0])}): you scale by the smallest positive "
                    "n_j p_j, and relative to it the largest terms still overflow when raised to "
                    f"β (1e180² = inf).\n  on the input {wh[i]}")
            raise ExerciseError(
                f"{head}: right for ordinary densities, but {fmt(g[i])} instead of {fmt(w[i])} for "
                f"pdfs = {fmt(case[0])}: (n p)^β over- or underflows (1e170² = inf, "
                "1e−170² = 0), although the weights themselves are ordinary numbers between 0 "
                "and 1 — they depend only on the ratios of the n_j p_j.\n"
                f"  on the input {wh[i]}")
    # every pdf 0
    got_0, wheres_0, _ = _weights(power_heuristic, args_of, [(p, n, b) for p, n in ZERO_CASES
                                                             for b in (2.0, 0.5)], head, names)
    _check_zero_cases(head, got_0, wheres_0)
    say(f"✓ Exercise 4.2: power_heuristic is correct ({len(cases) + len(got_0) + len(EXTREME_CASES)} "
        "sets of pdfs, β = 2, 3, 1/2, all-zero, huge, tiny and mixed densities included)")
