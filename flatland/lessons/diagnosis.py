"""Running an exercise's function and explaining a wrong answer: shared by every lesson.

:func:`call_exercise` and :func:`as_number` call the student's function and turn a
crash or a non-number into an :class:`ExerciseError` that shows the input;
:func:`diagnose_scalar` explains answers that differ from the right ones (known
mistakes, a power law of the quantities involved fitted to yours / right, sign and zero
patterns: see :mod:`flatland.lessons`).  The rest are small helpers: the fixed-seed
inputs (:func:`seeded_rng`, :func:`unit_vectors`), inputs written out (:func:`fmt`,
:func:`fmt_args`, :func:`first_seen`) and the ✓ line (:func:`say`).
"""

from __future__ import annotations

import math

import numpy as np

SEED = 20240607
RTOL = 1e-7


class ExerciseError(AssertionError):
    """An exercise's function gives a wrong answer; the message says which mistake and where."""


def say(text: str) -> None:
    """Print ``text`` (a check's ✓ line), in ASCII if the terminal cannot show ✓."""
    try:
        print(text, flush=True)
    except UnicodeEncodeError:  # a terminal that cannot show ✓
        print(text.replace("✓", "OK").encode("ascii", "replace").decode(), flush=True)


def fmt(v) -> str:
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
        inner = ", ".join(fmt(x) for x in v.tolist())
        return f"({inner})" if v.shape == (2,) else f"[{inner}]"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    return repr(v)


def fmt_args(names, args) -> str:
    """``name = value, …`` for the input of an exercise's function."""
    return ", ".join(f"{n} = {fmt(a)}" for n, a in zip(names, args))


def call_exercise(fn, args, head: str, where: str):
    """fn(*args), turning any exception but the stub's NotImplementedError into an ExerciseError."""
    try:
        return fn(*args)
    except NotImplementedError:
        raise
    except Exception as e:  # noqa: BLE001 — any failure of the student's code is reported
        raise ExerciseError(f"{head}: your function raised {type(e).__name__}: {e}\n"
                            f"  on the input {where}") from e


def as_number(out, head: str, where: str, what: str = "one number") -> float:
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


def mistake_key(c: float, exps: dict):
    """The key of a fitted ratio yours / right = c · Π factor^a in a table of known mistakes."""
    return (_constant_name(c), frozenset(exps.items()))


def first_index(mask) -> int:
    """The index of the first True of ``mask``."""
    return int(np.flatnonzero(mask)[0])


def first_seen(where: str, got: float, want: float) -> str:
    """The line of an error message that shows the first input where yours and right differ."""
    return f"  First seen at {where}: yours {fmt(got)}, right {fmt(want)}."


def refuse_imprecise_weights(head, got, want, wheres, plain, bad, why_finite: str = "") -> None:
    """The last two diagnoses of an array of MIS weights (got against want, over the inputs
    ``wheres``) on the plainly scaled inputs ``plain``: right only to single precision (a
    float32 somewhere), or not a number (``why_finite`` says why a right answer never is)."""
    with np.errstate(all="ignore"):
        close = np.isclose(got[plain], want[plain], rtol=1e-4, atol=1e-7)
    if close.all():
        i = first_index(bad & plain)
        raise ExerciseError(f"{head}: right to about 1e-7 only (single precision): a float32 array or "
                            f"np.float32 somewhere; compute in float64.\n"
                            f"{first_seen(wheres[i], got[i], want[i])}")
    nonfinite = ~np.isfinite(got) & plain
    if nonfinite.any():
        i = first_index(nonfinite)
        raise ExerciseError(f"{head}: returned {got[i]} (not a number)\n  on the input {wheres[i]}; the "
                            f"right weight is {fmt(want[i])}.{why_finite}")


def diagnose_scalar(head, got, want, wheres, factors, labels, known, signs=None, zeros=None,
                    candidates=()):
    """Raise an ExerciseError that explains got ≠ want (arrays over the same inputs).

    factors   name → positive array, the quantities the ratio is fitted by;
    labels    name → printed symbol;
    known     mistake_key(c, exps) → (title, explanation) for the classic mistakes;
    signs     [(name, signed array, message)]: got's sign follows that array → message;
    zeros     [(mask, message)]: got is 0 exactly where mask (and want ≠ 0) → message;
    candidates [(values, message)]: got equals these values on every input → message.
    """
    got = np.asarray(got, float)
    want = np.asarray(want, float)
    bad = ~np.isclose(got, want, rtol=RTOL, atol=0.0)
    i0 = first_index(bad)
    for values, message in candidates:
        if np.allclose(got, values, rtol=1e-6, atol=1e-300, equal_nan=True):
            raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[i0], got[i0], want[i0])}")
    nonfinite = ~np.isfinite(got)
    if nonfinite.any():
        i = first_index(nonfinite)
        raise ExerciseError(f"{head}: returned {got[i]} (not a finite number)\n"
                            f"  on the input {wheres[i]}; the right value is {fmt(want[i])}.")
    zero = (got == 0) & (want != 0)
    if zero.any():
        for mask, message in zeros or ():
            if np.array_equal(zero, mask & (want != 0)):
                raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[first_index(zero)], 0.0, want[first_index(zero)])}")
        i = first_index(zero)
        raise ExerciseError(f"{head}: returned 0 where the answer is not 0\n"
                            f"{first_seen(wheres[i], 0.0, want[i])}")
    flipped = np.sign(got) != np.sign(want)
    if flipped.any():
        for name, signed, message in signs or ():
            if np.array_equal(flipped, np.asarray(signed) < 0):
                i = first_index(flipped)
                raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[i], got[i], want[i])}")
        if flipped.all():
            raise ExerciseError(f"{head}: wrong sign on every input: the answer is never negative\n"
                                f"{first_seen(wheres[0], got[0], want[0])}")
        i = first_index(flipped)
        raise ExerciseError(f"{head}: wrong sign on some inputs (a pdf or a geometry term is never "
                            f"negative)\n{first_seen(wheres[i], got[i], want[i])}")
    fit = _power_law(got, want, factors)
    if fit is not None:
        c, exps = fit
        ratio = _describe(c, exps, labels)
        if mistake_key(c, exps) in known:
            title, why = known[mistake_key(c, exps)]
            raise ExerciseError(f"{head}: {title}\n  {why}\n  yours / right = {ratio} on every input."
                                f"\n{first_seen(wheres[i0], got[i0], want[i0])}")
        raise ExerciseError(f"{head}: yours / right = {ratio} on every input: "
                            f"{_hints(c, exps, labels)}.\n{first_seen(wheres[i0], got[i0], want[i0])}")
    raise ExerciseError(f"{head}: wrong on {int(bad.sum())} of {len(bad)} inputs, and not by a "
                        "constant factor or a power of the cosines and distances\n"
                        f"{first_seen(wheres[i0], got[i0], want[i0])}")


def seeded_rng():
    """The random generator every check draws its inputs from (seed SEED: the same inputs
    on every run)."""
    return np.random.default_rng(SEED)


def unit_vectors(rng, n):
    """n unit vectors [n, 2], uniform in angle."""
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([np.cos(phi), np.sin(phi)], axis=1)
