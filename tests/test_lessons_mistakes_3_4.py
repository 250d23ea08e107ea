"""The catalogue of wrong answers to exercises 3.1 (vpl_contribution), 4.1
(balance_heuristic) and 4.2 (power_heuristic): each plausible mistake must be rejected by
its check with an ExerciseError whose message names the mistake; the solutions, and the
mistakes that are equivalent to them on every valid input, must pass.

Like tests/test_lessons.py's MISTAKES, the right answers are the exercise functions of
lessons/solutions (extracted without running the lessons).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from flatland import lessons as lc
from flatland.lessons import ExerciseError
from test_lessons import SOLVED


# ------------------------------------------------------------------ 3.1 vpl_contribution

def _vpl(cos="abs", cos_y=True, cos_x=True, rpow=1, f_y=2.0, f_x=2.0, unnormalised=False,
         power_at=True, albedo_x=True, clamp="c", mutate=False):
    """A vpl_contribution with one mistake (the defaults are the right answer)."""
    def fn(y, n_y, power, ay, x, n_x, ax, cl):
        if mutate:
            d = x
            d -= y                          # writes into the caller's x
        else:
            d = x - y
        r = math.hypot(*d)
        w = d if unnormalised else d / r
        cy, cx = n_y @ w, -(n_x @ w)
        if cos == "abs":
            cy, cx = abs(cy), abs(cx)
        elif cos == "clamped":
            cy, cx = max(cy, 0.0), max(cx, 0.0)
        elif cos == "clamped_inward":       # as if the normals pointed away from the light
            cy, cx = max(-cy, 0.0), max(-cx, 0.0)
        elif cos == "signed_y":
            cx = abs(cx)
        G = (cy if cos_y else 1.0) * (cx if cos_x else 1.0) / r ** rpow
        c = ay / f_y * G * (ax if albedo_x else 1.0) / f_x
        p = power if power_at else 1.0
        if clamp == "c":
            return p * min(c, cl)
        if clamp == "none":
            return p * c
        if clamp == "power_c":
            return min(p * c, cl)
        if clamp == "threshold":
            return p * c if c <= cl else cl
        if clamp == "max":
            return p * max(c, cl)
        if clamp == "G":
            return p * ay / f_y * min(G, cl) * ax / f_x
        raise ValueError(clamp)
    return fn


VPL_MISTAKES = [
    ("3D BRDF ρ/π at both ends", _vpl(f_y=math.pi, f_x=math.pi), r"both BSDFs are ρ/π"),
    ("3D BRDF ρ/π at one end", _vpl(f_x=math.pi), r"one BSDF is ρ/π"),
    ("f = ρ (the 1/2 missing) at both ends", _vpl(f_y=1.0, f_x=1.0), r"1/2 of f = ρ/2 is missing at both ends"),
    ("3D falloff 1/r²", _vpl(rpow=2), r"1/r² instead of 1/r"),
    ("no distance in G", _vpl(rpow=0), r"1/‖x − y‖ of G is missing"),
    ("cosine at the VPL missing", _vpl(cos_y=False), r"cosine at the VPL.*is missing"),
    ("cosine at x missing", _vpl(cos_x=False), r"cosine at x.*is missing"),
    ("cosines clamped at zero", _vpl(cos="clamped"), r"0 wherever a normal points away.*clamp the cosine at both ends at zero"),
    ("cosines clamped at zero, other orientation", _vpl(cos="clamped_inward"),
     r"clamp the cosine at both ends at zero"),
    ("signed cosines", _vpl(cos="signed"), r"negative wherever.*signed cosine at both ends"),
    ("signed cosine at the VPL only", _vpl(cos="signed_y"), r"signed cosine at the VPL"),
    ("unnormalised direction", _vpl(unnormalised=True), r"unnormalised direction"),
    ("power missing", _vpl(power_at=False), r"VPL's power is missing"),
    ("albedo at x missing", _vpl(albedo_x=False), r"x's albedo ρ_x is missing"),
    ("no clamping", _vpl(clamp="none"), r"no clamping"),
    ("clamping power · c", _vpl(clamp="power_c"), r"you clamp power · c"),
    ("clamping G alone", _vpl(clamp="G"), r"clamp the geometry term alone"),
    ("returning the threshold", _vpl(clamp="threshold"), r"you return the threshold itself"),
    ("max for min", _vpl(clamp="max"), r"larger of c and clamp"),
    ("mutating the caller's x", _vpl(mutate=True), r"changes its input x"),
]


# ------------------------------------------------------------------ 4.1 balance_heuristic

def _mutating_balance(i, pdfs, counts):
    pdfs *= counts                          # the example: writes into the caller's array
    return pdfs[i] / pdfs.sum()


def _float32_balance(i, pdfs, counts):
    q = (counts * pdfs).astype(np.float32)
    return q[i] / q.sum() if q.any() else 0.0


def _guard(f):
    """f with the all-zero case handled (weight 0), so that only f's own mistake shows."""
    return lambda i, p, n, *b: f(i, p, n, *b) if np.any(p) else 0.0


BALANCE_MISTAKES = [
    ("sample counts ignored", _guard(lambda i, p, n: p[i] / p.sum()), r"sample counts are ignored"),
    ("counts divided instead of multiplied", _guard(lambda i, p, n: p[i] / n[i] / (p / n).sum()),
     r"you divide by the sample counts"),
    ("counts in the numerator only", _guard(lambda i, p, n: n[i] * p[i] / p.sum()),
     r"counts appear in the numerator only"),
    ("counts in the denominator only", _guard(lambda i, p, n: p[i] / (n * p).sum()),
     r"counts appear in the denominator only"),
    ("counts applied twice", _guard(lambda i, p, n: n[i] ** 2 * p[i] / (n ** 2 * p).sum()),
     r"counts are applied twice"),
    ("no normalisation", lambda i, p, n: n[i] * p[i], r"no normalisation"),
    ("ratio inverted", _guard(lambda i, p, n: (n * p).sum() / (n[i] * p[i])), r"upside down"),
    ("technique i left out of the sum", _guard(lambda i, p, n: n[i] * p[i] / ((n * p).sum() - n[i] * p[i])),
     r"leaves technique i out"),
    ("index ignored", _guard(lambda i, p, n: n[0] * p[0] / (n * p).sum()), r"technique 0's weight"),
    ("uniform weights", lambda i, p, n: 1.0 / len(p), r"uniform weights"),
    ("max heuristic with argmax", _guard(lambda i, p, n: float(i == np.argmax(n * p))), r"maximum heuristic"),
    ("max heuristic with >=", _guard(lambda i, p, n: float(n[i] * p[i] >= (n * p).max())), r"maximum heuristic"),
    ("mutating pdfs (pdfs *= counts)", _mutating_balance, r"changes its input pdfs"),
    ("float32", _float32_balance, r"float32"),
    ("NaN where every pdf is 0", lambda i, p, n: n[i] * p[i] / (n * p).sum(), r"every pdf is 0"),
    ("an epsilon against division by 0", lambda i, p, n: n[i] * p[i] / ((n * p).sum() + 1e-12),
     r"epsilon.*swamps"),
    ("weights that do not sum to 1", _guard(lambda i, p, n: 0.9 * n[i] * p[i] / (n * p).sum() + 0.01),
     r"your weights sum to 0\.94, not 1, for pdfs = \["),
]


# ------------------------------------------------------------------ 4.2 power_heuristic

def _mutating_power(i, pdfs, counts, beta=2.0):
    pdfs *= counts
    pdfs /= pdfs.max()
    t = pdfs ** beta
    return t[i] / t.sum()


def _by_smallest(i, p, n, b=2.0):
    q = n * p
    q = q / q[q > 0].min()                  # the example: relative to the smallest
    t = q ** b
    return t[i] / t.sum()


def _float32_power(i, p, n, b=2.0):
    q = (n * p).astype(np.float32)
    q = q / q.max()
    t = q ** np.float32(b)
    return t[i] / t.sum()


POWER_MISTAKES = [
    ("β ignored (balance)", _guard(lambda i, p, n, b=2.0: n[i] * p[i] / (n * p).sum()), r"β is ignored"),
    ("β fixed at 2", _guard(lambda i, p, n, b=2.0: (n[i] * p[i]) ** 2 / ((n * p) ** 2).sum()),
     r"right for β = 2 only"),
    ("β rounded to a whole number",
     _guard(lambda i, p, n, b=2.0: (n[i] * p[i] / (n * p).max()) ** int(b)
            / ((n * p / (n * p).max()) ** int(b)).sum()),
     r"β is rounded to a whole number"),
    ("exponent on p alone", _guard(lambda i, p, n, b=2.0: n[i] * p[i] ** b / (n * p ** b).sum()),
     r"exponent is applied to p alone"),
    ("exponent on n alone", _guard(lambda i, p, n, b=2.0: n[i] ** b * p[i] / (n ** b * p).sum()),
     r"exponent is applied to n alone"),
    ("exponent on the sum", _guard(lambda i, p, n, b=2.0: (n[i] * p[i]) ** b / (n * p).sum() ** b),
     r"applied to the sum"),
    ("exponent in the numerator only", _guard(lambda i, p, n, b=2.0: (n[i] * p[i]) ** b / ((n * p).sum())),
     r"exponent.*numerator only"),
    ("sample counts ignored", _guard(lambda i, p, n, b=2.0: p[i] ** b / (p ** b).sum()), r"sample counts are ignored"),
    # the same function as "exponent on the sum", written another way: the same message
    ("balance weights raised to β", _guard(lambda i, p, n, b=2.0: (n[i] * p[i] / (n * p).sum()) ** b),
     r"applied to the sum.*raising the balance heuristic's weights to β"),
    ("no normalisation", lambda i, p, n, b=2.0: (n[i] * p[i]) ** b, r"no normalisation"),
    ("overflow: (n p)^β computed as is", _guard(lambda i, p, n, b=2.0: (n[i] * p[i]) ** b / ((n * p) ** b).sum()),
     r"over- or underflows"),
    ("normalised by the smallest positive n p", _guard(_by_smallest), r"smallest"),
    ("mutating pdfs", _guard(_mutating_power), r"changes its input pdfs"),
    ("float32", _guard(_float32_power), r"float32"),
    ("NaN where every pdf is 0", lambda i, p, n, b=2.0: (lambda t: t[i] / t.sum())((n * p / (n * p).max()) ** b),
     r"every pdf is 0"),
]


# Mistakes that are no mistakes: equal to the right answer on every valid input, so the
# checks must accept them (documented here rather than silently accepted).
EQUIVALENT = [
    # dividing by Σ n p (not the largest) before the power: the ratios are the same and no
    # term exceeds 1, so nothing overflows; the smallest terms underflow only where their
    # weight is below 1e-308 anyway.
    ("power_heuristic", _guard(lambda i, p, n, b=2.0: ((n * p / (n * p).sum()) ** b)[i]
                               / ((n * p / (n * p).sum()) ** b).sum())),
    # logarithms: exp(β (log q_i − log max q)), normalised — the kernels' way
    ("power_heuristic", _guard(lambda i, p, n, b=2.0: (lambda t: t[i] / t.sum())(
        np.exp(b * (np.log(n * p) - np.log((n * p).max())))))),
    # the balance heuristic as the power heuristic with β = 1
    ("balance_heuristic", lambda i, p, n: SOLVED["power_heuristic"](i, p, n, 1.0)),
    # the max heuristic is not an exercise; which way its ties are broken does not matter
    # to its diagnosis (argmax: the first, >=: all, the reference: shared) — see the two
    # max-heuristic entries of BALANCE_MISTAKES.
    # 3.1 written with min(c, clamp) as `c if c < clamp else clamp`: the same on every input.
    ("vpl_contribution", lambda y, ny, pw, ay, x, nx, ax, cl: pw * (lambda c: c if c < cl else cl)(
        ay / 2 * SOLVED["geometry_term"](y, ny, x, nx) * ax / 2)),
]

CATALOGUE = ([("vpl_contribution", *m) for m in VPL_MISTAKES]
             + [("balance_heuristic", *m) for m in BALANCE_MISTAKES]
             + [("power_heuristic", *m) for m in POWER_MISTAKES])


def test_the_catalogue_has_at_least_eight_mistakes_per_exercise():
    for fn in ("vpl_contribution", "balance_heuristic", "power_heuristic"):
        assert sum(1 for f, *_ in CATALOGUE if f == fn) >= 8, fn


@pytest.mark.parametrize("fn, what, wrong, message", CATALOGUE,
                         ids=[f"{fn}-{what}" for fn, what, _, _ in CATALOGUE])
def test_the_check_rejects_the_mistake_and_names_it(fn, what, wrong, message):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError) as err:
        getattr(lc, f"check_{fn}")(wrong)
    text = str(err.value)
    assert text.startswith("Exercise "), text
    assert re.search(message, text, re.S), f"{what}:\n{text}"
    assert re.search(r"First seen|on the input|for pdfs = ", text), text     # says where


@pytest.mark.parametrize("fn", ["vpl_contribution", "balance_heuristic", "power_heuristic"])
def test_the_solution_passes(fn, capsys):
    getattr(lc, f"check_{fn}")(SOLVED[fn])
    assert "✓ Exercise" in capsys.readouterr().out


@pytest.mark.parametrize("fn, right", EQUIVALENT, ids=[f"{fn}-{i}" for i, (fn, _) in enumerate(EQUIVALENT)])
def test_equivalent_forms_pass(fn, right, capsys):
    with np.errstate(all="ignore"):
        getattr(lc, f"check_{fn}")(right)
    assert "✓ Exercise" in capsys.readouterr().out


# ------------------------------------------------- no crash inside a check, whatever comes back

ODD_RETURNS = [np.float32(0.5), None, "0.5", float("nan"), float("inf"), -1.0, 0.0, np.array([0.1, 0.2]), (1.0,), 1e300]


@pytest.mark.parametrize("fn, n_args", [("vpl_contribution", 8), ("balance_heuristic", 3),
                                        ("power_heuristic", 4)])
@pytest.mark.parametrize("value", ODD_RETURNS, ids=[repr(v)[:12] for v in ODD_RETURNS])
def test_odd_return_values_are_reported_not_crashed_on(fn, n_args, value):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError, match=r"^Exercise "):
        getattr(lc, f"check_{fn}")(lambda *args: value)


@pytest.mark.parametrize("fn", ["vpl_contribution", "balance_heuristic", "power_heuristic"])
def test_an_exception_in_the_students_code_is_reported_with_its_input(fn):
    def boom(*args):
        raise IndexError("index 3 is out of bounds")
    with pytest.raises(ExerciseError, match=r"raised IndexError.*\n  on the input "):
        getattr(lc, f"check_{fn}")(boom)
