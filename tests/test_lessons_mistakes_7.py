"""The catalogue of wrong answers to exercises 7.1 (merge_estimate), 7.2 (merging_pdf) and
7.3 (vcm_weight): each plausible mistake must be rejected by its check with an
ExerciseError whose message names the mistake; the solutions, and the mistakes that are
equivalent to them on every valid input, must pass.

The wrong answers are written here from scratch, as a student would write them, not
taken from the checks' own candidates (flatland/lessons/merging.py).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from flatland import lessons as lc
from flatland.lessons import ExerciseError
from test_lessons import SOLVED


# ------------------------------------------------------------------ 7.1 merge_estimate

def _merge(norm=lambda r: 2 * r, n_l=True, specular=True, side=True, f=0.5, cosine=0,
           found=False, support=1.0, squared=False, mutate=False, float32=False, front=False):
    """A merge_estimate with one mistake (the defaults are the right answer)."""
    def fn(z, n_z, w_z, albedo, spec, beta_camera, ys, w_ys, betas, radius, n_light):
        if spec and specular:
            return 0.0
        if mutate:
            ys -= z                                   # writes into the caller's array
            d = np.hypot(ys[:, 0], ys[:, 1])
        else:
            d = np.hypot(ys[:, 0] - z[0], ys[:, 1] - z[1])
        near = (d * d < radius) if squared else (d < support * radius)
        if front:                                     # both on the front, as if one-sided
            near &= (w_ys @ n_z > 0) & (w_z @ n_z > 0)
        elif side:
            near &= (w_ys @ n_z) * (w_z @ n_z) > 0
        weight = betas * np.abs(w_ys @ n_z) ** cosine
        count = max(int(near.sum()), 1) if found else (n_light if n_l else 1)
        value = beta_camera * f * albedo * weight[near].sum() / (norm(radius) * count)
        return np.float32(value) if float32 else value
    return fn


MERGE_MISTAKES = [
    ("πr² instead of 2r", _merge(norm=lambda r: math.pi * r * r), r"πr², the area of a disc"),
    ("N_L forgotten", _merge(n_l=False), r"N_L is forgotten"),
    ("πr² and no N_L", _merge(norm=lambda r: math.pi * r * r, n_l=False), r"πr² instead of 2r, and N_L forgotten"),
    # these two give the same numbers on every input: one message names both
    ("normalised by r", _merge(norm=lambda r: r), r"twice the right answer.*normalise the kernel by r.*length 2r"),
    ("r taken for the diameter", _merge(norm=lambda r: r, support=0.5), r"r for the kernel's diameter"),
    ("support 2r, normalised by 4r", _merge(norm=lambda r: 4 * r, support=2.0), r"reaches 2r on each side"),
    ("support 2r, normalised by 2r", _merge(support=2.0), r"support is \|y − z\| < 2r"),
    ("d² compared with r", _merge(squared=True), r"squared distance with r"),
    ("no kernel normalization", _merge(norm=lambda r: 1.0), r"normalization is missing altogether"),
    ("nothing normalised", _merge(norm=lambda r: 1.0, n_l=False), r"no normalization at all"),
    ("divided by the number of light vertices given",
     lambda z, n, w, a, sp, bc, ys, wy, b, r, nl: _merge()(z, n, w, a, sp, bc, ys, wy, b, r, max(len(ys), 1)),
     r"number of light vertices you were given"),
    ("averaged over the vertices found (per-pixel count)", _merge(found=True),
     r"divide by the number of light vertices found"),
    ("merging at a specular vertex", _merge(specular=False), r"not 0 at a specular one"),
    ("a cosine at z multiplied", _merge(cosine=1), r"multiply by the cosine at z"),
    ("a cosine at z divided", _merge(cosine=-1), r"divide by the cosine at z"),
    ("the sides ignored", _merge(side=False), r"other side of the surface are merged"),
    ("the front side only", _merge(front=True), r"only where both .* on the front"),
    ("f = ρ/π", _merge(f=1 / math.pi), r"ρ/π, the 3D Lambertian"),
    ("f = ρ", _merge(f=1.0), r"twice the right answer.*you take f_s = ρ.*ρ/2"),
    ("f = ρ/4 (a stray 1/2)", _merge(f=0.25), r"half the right answer"),
    ("albedo forgotten",
     lambda z, n, w, a, sp, bc, ys, wy, b, r, nl: _merge()(z, n, w, 1.0, sp, bc, ys, wy, b, r, nl),
     r"albedo ρ is missing"),
    ("camera throughput forgotten",
     lambda z, n, w, a, sp, bc, ys, wy, b, r, nl: _merge()(z, n, w, a, sp, 1.0, ys, wy, b, r, nl),
     r"throughput β\^C is missing"),
    ("mutating the caller's ys", _merge(mutate=True), r"changes its input ys"),
]


# ------------------------------------------------------------------ 7.2 merging_pdf

def _pdf(length=lambda r: 2 * r, at=lambda pf, pr, i: pf[i] * pr[i], shift=0, swap=False,
         specular=True, mutate=False):
    def fn(i, p_fwd, p_rev, delta, radius):
        if specular and delta[i]:
            return 0.0
        if mutate:
            p_fwd[i] *= 2 * radius                    # folds the chance into the caller's array
            return np.prod(p_fwd[:i + 1]) * np.prod(p_rev[i:])
        pf, pr = (p_rev, p_fwd) if swap else (p_fwd, p_rev)
        j = i + shift
        return length(radius) * np.prod(pf[:j]) * at(pf, pr, j) * np.prod(pr[j + 1:])
    return fn


PDF_MISTAKES = [
    ("πr² instead of 2r", _pdf(length=lambda r: math.pi * r * r), r"πr² for 2r"),
    ("r instead of 2r", _pdf(length=lambda r: r), r"r for 2r"),
    ("4r instead of 2r", _pdf(length=lambda r: 4 * r), r"4r for 2r"),
    ("no kernel length", _pdf(length=lambda r: 1.0), r"factor 2r is missing"),
    ("divided by 2r", _pdf(length=lambda r: 1 / (2 * r)), r"you divide by 2r"),
    ("the connection s = i (p→(x_i) missing)", _pdf(at=lambda pf, pr, i: pr[i]), r"p→\(x_i\) is missing"),
    ("2r times the connection s = i+1 (p←(x_i) missing)", _pdf(at=lambda pf, pr, i: pf[i]),
     r"p←\(x_i\) is missing"),
    ("p→(x_i) twice", _pdf(at=lambda pf, pr, i: pf[i] ** 2 * pr[i]), r"p→\(x_i\) appears twice"),
    ("p←(x_i) twice", _pdf(at=lambda pf, pr, i: pf[i] * pr[i] ** 2), r"p←\(x_i\) appears twice"),
    ("merged at x_{i+1}", _pdf(shift=1), r"you merge at x_\{i\+1\}"),
    ("merged at x_{i−1}", _pdf(shift=-1), r"you merge at x_\{i−1\}"),
    ("p→ and p← swapped", _pdf(swap=True), r"p→ and p← are swapped"),
    ("merging at a specular vertex", _pdf(specular=False), r"not 0 where x_i is specular"),
    ("mutating p_fwd", _pdf(mutate=True), r"changes its input p_fwd"),
]


# ------------------------------------------------------------------ 7.3 vcm_weight

def _vcm(eta=lambda r, n: 2 * r * n, density="fwd", specular=False, ends=False, merging=True,
         connections=True, counts_used=True, direct=False, float32=False, mutate=False,
         use_can=True):
    """A vcm_weight with one mistake (the defaults are the right answer), by ratios to
    connection ``index`` as lesson 5 builds them, or by direct products (``direct``)."""
    def fn(kind, index, p_fwd, p_rev, delta, can_sample, counts, radius, n_light):
        k = len(p_fwd) - 1
        if mutate:
            p_fwd /= p_rev                            # "saves" the ratios in the caller's array
            p_fwd *= p_rev
        dt = np.float32 if float32 else np.float64
        pf, pr = p_fwd.astype(dt), p_rev.astype(dt)
        if direct:
            ratio = np.array([np.prod(pf[:s]) * np.prod(pr[s:]) for s in range(k + 2)])
        else:
            ratio = np.zeros(k + 2, dt)
            ratio[index] = 1.0
            for s in range(index + 1, k + 2):
                ratio[s] = ratio[s - 1] * pf[s - 1] / pr[s - 1]
            for s in range(index - 1, -1, -1):
                ratio[s] = ratio[s + 1] * pr[s] / pf[s]
        n = counts if counts_used else np.ones(k + 2)
        able = can_sample if use_can else np.ones(k + 2, bool)
        conn = np.where(able, n * ratio, 0.0) if connections else np.zeros(k + 2)
        e = eta(radius, n_light)
        merge = np.zeros(k + 1)
        lo, hi = (0, k) if ends else (1, k - 1)
        for i in range(lo, hi + 1):
            if delta[i] and not specular:
                continue
            if density == "fwd":
                merge[i] = e * pf[i] * ratio[i]
            elif density == "rev":
                merge[i] = e * pr[i] * ratio[i]
            elif density == "none":
                merge[i] = e * ratio[i]
            elif density == "next":
                merge[i] = e * pf[i] * ratio[i + 1]
        own = (n * ratio)[index] if kind == "connect" else merge[index]
        if not merging:
            merge = np.zeros(k + 1)
            if kind == "merge":
                merge[index] = own
        if not connections and kind == "connect":
            conn[index] = own
        return float(own / (conn.sum() + merge.sum()))
    return fn


VCM_MISTAKES = [
    ("η = πr² N_L", _vcm(eta=lambda r, n: math.pi * r * r * n), r"η = πr² · N_L"),
    ("η = 2r (N_L missing)", _vcm(eta=lambda r, n: 2 * r), r"N_L is missing from merging's weight"),
    ("η = N_L (2r missing)", _vcm(eta=lambda r, n: n), r"merging length 2r is missing"),
    ("η = r N_L", _vcm(eta=lambda r, n: r * n), r"η = r · N_L"),
    ("η = 4r N_L", _vcm(eta=lambda r, n: 4 * r * n), r"η = 4r · N_L"),
    ("η inverted", _vcm(eta=lambda r, n: 1 / (2 * r * n)), r"η is inverted"),
    ("η = 2r / N_L", _vcm(eta=lambda r, n: 2 * r / n), r"N_L divides merging's weight"),
    ("merging density with p←(x_i)", _vcm(density="rev"), r"merging's density uses p←\(x_i\)"),
    ("merging density without p→(x_i)", _vcm(density="none"), r"lacks the density at x_i"),
    ("merging relative to s = i+1 with p→(x_i)", _vcm(density="next"), r"p→\(x_i\) times p_\{s=i\+1\}"),
    ("merging at specular vertices", _vcm(specular=True), r"merging at a specular vertex gets weight"),
    ("merging at x_0 and x_k", _vcm(ends=True), r"end points x_0 \(the light\) or x_k"),
    ("BPT weights (merging left out)", _vcm(merging=False), r"merging techniques are left out"),
    ("BPM weights (connections left out)", _vcm(connections=False), r"connections are left out"),
    ("connection counts ignored", _vcm(counts_used=False), r"sample counts are ignored"),
    ("can_sample ignored", _vcm(use_can=False), r"connections that cannot sample the path get weight"),
    ("direct products overflow", _vcm(direct=True), r"units 1e±120 times smaller"),
    ("float32", _vcm(float32=True), r"single precision"),
    ("mutating p_fwd", _vcm(mutate=True), r"changes its input p_fwd"),
]

# Mistakes that are no mistakes: equal to the right answer on every valid input.
EQUIVALENT = [
    # d ≤ r for d < r: no light vertex of the check lies exactly on the boundary (a set of
    # measure zero, where the two differ)
    ("merge_estimate", lambda z, n, w, a, sp, bc, ys, wy, b, r, nl: 0.0 if sp else
     bc * a / 2 * b[(np.hypot(*(ys - z).T) <= r) & ((wy @ n) * (w @ n) > 0)].sum() / (2 * r * nl)),
    # the kernel written as a density times the vertex count: (count / N_L) · mean β / (2r)
    ("merge_estimate", lambda z, n, w, a, sp, bc, ys, wy, b, r, nl: 0.0 if sp else
     (lambda m: bc * a / 2 * (m.sum() / nl) * (b[m].mean() if m.any() else 0.0) / (2 * r))(
         (np.hypot(*(ys - z).T) < r) & ((wy @ n) * (w @ n) > 0))),
    # merging relative to connection s = i + 1: η p←(x_i) p_{s=i+1} is the same density
    ("merging_pdf", lambda i, pf, pr, d, r: 0.0 if d[i] else 2 * r * np.prod(pf[:i + 1]) * pr[i] * np.prod(pr[i + 1:])),
    # logarithms instead of ratios
    ("vcm_weight", lambda kind, index, pf, pr, d, can, n, r, nl: _log_weight(kind, index, pf, pr, d, can, n, r, nl)),
]


def _log_weight(kind, index, pf, pr, delta, can, counts, radius, n_light):
    k = len(pf) - 1
    with np.errstate(divide="ignore"):
        lf, lr = np.log(pf), np.log(pr)
    lp = np.array([lf[:s].sum() + lr[s:].sum() for s in range(k + 2)])
    terms = [math.log(counts[s]) + lp[s] for s in range(k + 2) if can[s]]
    merge = {i: math.log(2 * radius * n_light) + lf[i] + lp[i] for i in range(1, k) if not delta[i]}
    own = math.log(counts[index]) + lp[index] if kind == "connect" else merge[index]
    allv = np.array(terms + list(merge.values()))
    return float(math.exp(own - allv.max()) / np.exp(allv - allv.max()).sum())


CATALOGUE = ([("merge_estimate", *m) for m in MERGE_MISTAKES]
             + [("merging_pdf", *m) for m in PDF_MISTAKES]
             + [("vcm_weight", *m) for m in VCM_MISTAKES])
EXERCISES = ("merge_estimate", "merging_pdf", "vcm_weight")


def test_the_catalogue_has_at_least_eight_mistakes_per_exercise():
    for fn in EXERCISES:
        assert sum(1 for f, *_ in CATALOGUE if f == fn) >= 8, fn


@pytest.mark.parametrize("fn, what, wrong, message", CATALOGUE,
                         ids=[f"{fn}-{what}" for fn, what, _, _ in CATALOGUE])
def test_the_check_rejects_the_mistake_and_names_it(fn, what, wrong, message):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError) as err:
        getattr(lc, f"check_{fn}")(wrong)
    text = str(err.value)
    assert text.startswith("Exercise 7."), text
    assert re.search(message, text, re.S), f"{what}:\n{text}"
    assert re.search(r"First seen|on the input", text), text          # says where


@pytest.mark.parametrize("fn", EXERCISES)
def test_the_solution_passes(fn, capsys):
    getattr(lc, f"check_{fn}")(SOLVED[fn])
    assert "✓ Exercise 7." in capsys.readouterr().out


@pytest.mark.parametrize("fn, right", EQUIVALENT, ids=[f"{fn}-{i}" for i, (fn, _) in enumerate(EQUIVALENT)])
def test_equivalent_forms_pass(fn, right, capsys):
    with np.errstate(all="ignore"):
        getattr(lc, f"check_{fn}")(right)
    assert "✓ Exercise 7." in capsys.readouterr().out


ODD_RETURNS = [None, "0.5", float("nan"), float("inf"), np.array([0.1, 0.2]), (1.0,)]


@pytest.mark.parametrize("fn", EXERCISES)
@pytest.mark.parametrize("value", ODD_RETURNS, ids=[repr(v)[:12] for v in ODD_RETURNS])
def test_odd_return_values_are_reported_not_crashed_on(fn, value):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError, match=r"^Exercise 7\."):
        getattr(lc, f"check_{fn}")(lambda *args: value)


@pytest.mark.parametrize("fn", EXERCISES)
def test_an_exception_in_the_students_code_is_reported_with_its_input(fn):
    def boom(*args):
        raise IndexError("index 3 is out of bounds")
    with pytest.raises(ExerciseError, match=r"raised IndexError.*\n  on the input "):
        getattr(lc, f"check_{fn}")(boom)


def test_the_references_agree_with_the_lessons_own_numbers():
    """The floor of lesson 7 (a point light of intensity I at height h): the chance that a
    light vertex lands within r of x is ∫ p→ over the interval, (atan((x+r)/h) − atan((x−r)/h))/2π,
    whose small-r limit is the reference merging_pdf's 2r p→(x_1) relative to connection s = 1."""
    h, x = 0.5, 0.3
    d = math.hypot(x, h)
    p_fwd = np.array([1.0, h / d / d / (2 * math.pi), 0.0])
    p_rev = np.array([0.0, 0.8, 1.0])
    for r in (1e-3, 1e-4):
        exact = (math.atan((x + r) / h) - math.atan((x - r) / h)) / (2 * math.pi)
        ratio = lc.reference_merging_pdf(1, p_fwd, p_rev, np.zeros(3, bool), r) / (p_fwd[0] * p_rev[1] * p_rev[2])
        assert abs(ratio / exact - 1) < 2 * r ** 2 / (h * h), r        # O(r²) relative error
