"""Wrong answers to exercises 8.1 (acceptance) and 8.2 (normalization), each of which the
check must reject with a message that names the mistake; the solutions must pass, and so
must the answers that are equivalent to the right one on every input."""

import math

import numpy as np
import pytest

from flatland import lessons as lc
from flatland.lessons import ExerciseError
from test_lessons import SOLVED


# ------------------------------------------------------------------- 8.1 acceptance

def _right(cc, cp, qf, qr):
    return SOLVED["acceptance"](cc, cp, qf, qr)


def _safe(fn):
    """fn with the zero state handled right, so the check reaches fn's real mistake."""
    return lambda cc, cp, qf, qr: 1.0 if cc == 0 else fn(cc, cp, qf, qr)


ACCEPTANCE_MISTAKES = {
    "symmetric": (_safe(lambda cc, cp, qf, qr: min(1.0, cp / cc)), "treated as symmetric"),
    "hastings inverted": (_safe(lambda cc, cp, qf, qr: min(1.0, cp * qf / (cc * qr))),
                          "Hastings factor is upside down"),
    "no target ratio": (_safe(lambda cc, cp, qf, qr: min(1.0, qr / qf)), "without the target ratio"),
    "accept all": (lambda cc, cp, qf, qr: 1.0, "every proposal is accepted"),
    "target inverted": (_safe(lambda cc, cp, qf, qr: min(1.0, cc * qr / (cp * qf)) if cp > 0 else 1.0),
                        "target ratio is upside down"),
    "all inverted": (_safe(lambda cc, cp, qf, qr: min(1.0, cc * qf / (cp * qr)) if cp > 0 else 1.0),
                     "whole ratio is upside down"),
    "no min": (_safe(lambda cc, cp, qf, qr: cp * qr / (cc * qf)), "min(1, ·) is missing"),
    "max": (_safe(lambda cc, cp, qf, qr: max(1.0, cp * qr / (cc * qf))), "max where min belongs"),
    "barker": (_safe(lambda cc, cp, qf, qr: cp * qr / (cp * qr + cc * qf)), "Barker's rule"),
    "clipped apart": (_safe(lambda cc, cp, qf, qr: min(1.0, cp / cc) * min(1.0, qr / qf)),
                      "clipped separately"),
    "zero state divides": (lambda cc, cp, qf, qr: min(1.0, cp * qr / (cc * qf)),
                           "division by zero from a state of zero contribution"),
    "zero state rejects": (lambda cc, cp, qf, qr: 0.0 if cc == 0 else _right(cc, cp, qf, qr),
                           "wrong from a state of zero contribution"),
    "zero state nan": (lambda cc, cp, qf, qr: min(1.0, cp * qr / (cc * qf)) if cc else math.nan,
                       "wrong from a state of zero contribution"),
    "overflow": (_safe(lambda cc, cp, qf, qr: min(1.0, cp / cc * qr / qf) if cp / cc < 1e290 else math.inf),
                 "not a probability"),
    "stub text returned": (lambda cc, cp, qf, qr: "min(1, r)", "should return one probability"),
    "array": (lambda cc, cp, qf, qr: np.array([_right(cc, cp, qf, qr)] * 2), "should return one probability"),
    "raises": (lambda cc, cp, qf, qr: [][0] if cp > 5 else _right(cc, cp, qf, qr), "raised IndexError"),
}


@pytest.mark.parametrize("name", list(ACCEPTANCE_MISTAKES))
def test_acceptance_mistakes_are_named(name):
    fn, message = ACCEPTANCE_MISTAKES[name]
    with pytest.raises(ExerciseError, match="Exercise 8.1") as e:
        lc.check_acceptance(fn)
    assert message in str(e.value), str(e.value)


EQUIVALENT_ACCEPTANCES = {
    # the ratio formed in logarithms: the same number, and no overflow either
    "logs": lambda cc, cp, qf, qr: 1.0 if cc <= 0 else (
        0.0 if cp == 0 else min(1.0, math.exp(min(0.0, math.log(cp) + math.log(qr) - math.log(cc) - math.log(qf))))),
    # the clip first on the target ratio when it is ≥ 1 … is not equivalent; clipping the
    # product with numpy is
    "numpy": lambda cc, cp, qf, qr: float(np.minimum(1.0, (cp * qr) / (cc * qf))) if cc > 0 else 1.0,
}


@pytest.mark.parametrize("name", list(EQUIVALENT_ACCEPTANCES))
def test_equivalent_acceptances_pass(name, capsys):
    lc.check_acceptance(EQUIVALENT_ACCEPTANCES[name])
    assert "✓ Exercise 8.1" in capsys.readouterr().out


def test_the_solutions_pass(capsys):
    lc.check_acceptance(SOLVED["acceptance"])
    lc.check_normalization(SOLVED["normalization"])
    out = capsys.readouterr().out
    assert "✓ Exercise 8.1" in out and "✓ Exercise 8.2" in out


# ---------------------------------------------------------------- 8.2 normalization

def _changes(c):
    c[0] = -1.0
    return float(np.mean(c))


NORMALIZATION_MISTAKES = {
    "sum": (lambda c: float(np.sum(c)), "the sum, not the mean"),
    "nonzero only": (lambda c: float(c[c > 0].mean()), "points that found a path only"),
    "n minus 1": (lambda c: float(c.sum() / (len(c) - 1)), "N − 1"),
    "twice": (lambda c: float(c.mean() / len(c)), "divided by N twice"),
    "reciprocal": (lambda c: float(1.0 / c.mean()), "the reciprocal"),
    "median": (lambda c: float(np.median(c)), "the median"),
    "max": (lambda c: float(c.max()), "the largest contribution"),
    "rms": (lambda c: float(np.sqrt(np.mean(c ** 2))), "root mean square"),
    "times share": (lambda c: float(c.mean() * (c > 0).mean()), "share of points that found a path"),
    "per point": (lambda c: c / len(c), "not one value per point"),
    "changes input": (_changes, "changed c_bootstrap"),
    "first point": (lambda c: float(c[0]), "mean of all N contributions"),
    "float32": (lambda c: float(np.mean(c.astype(np.float32))), "mean of all N contributions"),
}


@pytest.mark.parametrize("name", list(NORMALIZATION_MISTAKES))
def test_normalization_mistakes_are_named(name):
    fn, message = NORMALIZATION_MISTAKES[name]
    with pytest.raises(ExerciseError, match="Exercise 8.2") as e:
        lc.check_normalization(fn)
    assert message in str(e.value), str(e.value)


@pytest.mark.parametrize("fn", [lambda c: float(np.mean(c)), lambda c: float(np.average(c)),
                                lambda c: math.fsum(c) / len(c)])
def test_equivalent_normalizations_pass(fn, capsys):
    lc.check_normalization(fn)
    assert "✓ Exercise 8.2" in capsys.readouterr().out
