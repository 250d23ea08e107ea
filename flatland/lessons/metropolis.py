"""Checks of lesson 8 (``lessons/08_metropolis.py``): Metropolis–Hastings in primary sample space.

Exercise 8.1 ``acceptance(c_current, c_proposed, q_forward, q_reverse)``: the
Metropolis–Hastings acceptance probability

    a(u → u') = min(1, C(u') q(u' → u) / (C(u) q(u → u'))),

with C the target (the path's contribution as a function of the primary sample u) and
q the proposal density: q_forward = q(u → u'), q_reverse = q(u' → u).  From a state of
zero contribution every proposal is accepted (a = 1: the chain must leave it).

Exercise 8.2 ``normalization(c_bootstrap)``: the bootstrap estimate of
b = ∫ C(u) du, the mean of C over N independent uniform points — those that found no
path (C = 0) included.

The inputs are drawn with the lessons' fixed seed; each wrong answer is held against
the classic mistakes (a missing or inverted Hastings factor — an asymmetric proposal
treated as symmetric —, an acceptance without the target ratio, a missing min, Barker's
rule, a division by a zero contribution; a sum, the nonzero points only, N − 1, …).
"""

from __future__ import annotations

import math

import numpy as np

from .diagnosis import ExerciseError, as_number, call_exercise, first_seen, fmt_args, say, seeded_rng


def reference_acceptance(c_current, c_proposed, q_forward, q_reverse) -> float:
    """min(1, C(u') q(u'→u) / (C(u) q(u→u'))); 1 from a state with C(u) = 0."""
    if c_current <= 0.0:
        return 1.0
    return min(1.0, (c_proposed * q_reverse) / (c_current * q_forward))


def reference_normalization(c_bootstrap) -> float:
    """b̂ = (1/N) Σ C(u_i) over all N bootstrap points."""
    c = np.asarray(c_bootstrap, dtype=float)
    return float(c.sum() / c.size)


def _acceptance_inputs():
    rng = seeded_rng()
    rows = []
    for _ in range(60):
        cc, cp = rng.lognormal(0, 1.5, 2)
        qf, qr = rng.lognormal(0, 1.0, 2)
        rows.append((float(cc), float(cp), float(qf), float(qr)))
    for _ in range(6):                      # symmetric proposals (as in MLT's own steps)
        cc, cp, q = rng.lognormal(0, 1.0, 3)
        rows.append((float(cc), float(cp), float(q), float(q)))
    rows += [(0.0, 2.0, 1.5, 0.5), (0.0, 0.0, 1.0, 1.0),       # from a zero state
             (3.0, 0.0, 0.7, 1.3),                            # to a zero state
             (1e-300, 1e300, 1.0, 1.0), (1e300, 1e-300, 1.0, 1.0)]
    return rows


def _acceptance_mistakes():
    def hastings(cc, cp, qf, qr):
        return (cp * qr) / (cc * qf)
    return [
        (lambda cc, cp, qf, qr: min(1.0, cp / cc),
         "the proposal is treated as symmetric: the Hastings factor q(u'→u) / q(u→u') is missing. "
         "MLT's own small and large steps are symmetric, so it cancels there; this proposal is not."),
        (lambda cc, cp, qf, qr: min(1.0, (cp * qf) / (cc * qr)),
         "the Hastings factor is upside down: it is q(u'→u) / q(u→u') — the density of proposing the "
         "way back over the density of the way there."),
        (lambda cc, cp, qf, qr: min(1.0, qr / qf),
         "an acceptance without the target ratio C(u')/C(u): the chain then samples nothing of the "
         "contribution, only what the proposal would do anyway."),
        (lambda cc, cp, qf, qr: 1.0,
         "every proposal is accepted: an acceptance without the target ratio (and without the "
         "Hastings factor) — the chain is a random walk that ignores the contribution."),
        (lambda cc, cp, qf, qr: min(1.0, (cc * qr) / (cp * qf)),
         "the target ratio is upside down: accept a move in proportion to C(u')/C(u), the new "
         "state's contribution over the current one's."),
        (lambda cc, cp, qf, qr: min(1.0, (cc * qf) / (cp * qr)),
         "the whole ratio is upside down: a = min(1, C(u') q(u'→u) / (C(u) q(u→u')))."),
        (lambda cc, cp, qf, qr: hastings(cc, cp, qf, qr),
         "the min(1, ·) is missing: the ratio is a probability only once clipped at 1."),
        (lambda cc, cp, qf, qr: max(1.0, hastings(cc, cp, qf, qr)),
         "max where min belongs: the acceptance is min(1, ratio)."),
        (lambda cc, cp, qf, qr: (cp * qr) / (cp * qr + cc * qf),
         "Barker's rule r / (1 + r): it also keeps the target invariant, but accepts less often "
         "than Metropolis–Hastings (Peskun); this exercise asks for min(1, r)."),
        (lambda cc, cp, qf, qr: min(1.0, cp / cc) * min(1.0, qr / qf),
         "the target ratio and the Hastings factor are clipped separately; clip their product."),
    ]


def check_acceptance(acceptance) -> None:
    """Exercise 8.1: ``acceptance(c_current, c_proposed, q_forward, q_reverse)`` → a ∈ [0, 1].

    Checked on random positive contributions and proposal densities, on symmetric
    proposals, from and to states of zero contribution, and at ratios of 10^±600 (which
    overflow if the two ratios are formed apart: C(u')/C(u) is fine, then it is clipped).
    """
    head = "Exercise 8.1 (acceptance)"
    names = ("c_current", "c_proposed", "q_forward", "q_reverse")
    rows = _acceptance_inputs()
    got, want, wheres = [], [], []
    for args in rows:
        where = fmt_args(names, args)
        if args[0] == 0.0:
            try:
                out = acceptance(*args)
            except NotImplementedError:
                raise
            except ZeroDivisionError as e:
                raise ExerciseError(
                    f"{head}: division by zero from a state of zero contribution, C(u) = 0.\n"
                    "  The chain can be in such a state (its start, before a path is found); from "
                    "there every proposal must be accepted: a = 1.\n"
                    f"  on the input {where}") from e
            except Exception as e:  # noqa: BLE001
                raise ExerciseError(f"{head}: your function raised {type(e).__name__}: {e}\n"
                                    f"  on the input {where}") from e
        else:
            out = call_exercise(acceptance, args, head, where)
        got.append(as_number(out, head, where, "one probability"))
        want.append(reference_acceptance(*args))
        wheres.append(where)
    got = np.array(got)
    want = np.array(want)
    ok = np.isclose(got, want, rtol=1e-9, atol=1e-12)
    if ok.all():
        say("✓ Exercise 8.1: acceptance is correct (Metropolis–Hastings with the Hastings factor, "
            "zero states included)")
        return
    i0 = int(np.flatnonzero(~ok)[0])
    zero_from = [i for i, r in enumerate(rows) if r[0] == 0.0]
    if all(ok[i] for i in range(len(rows)) if i not in zero_from):
        raise ExerciseError(
            f"{head}: wrong from a state of zero contribution, C(u) = 0: every proposal is "
            f"accepted there (a = 1), also one of zero contribution.\n"
            f"{first_seen(wheres[i0], got[i0], want[i0])}")
    regular = [i for i, r in enumerate(rows) if r[0] > 0 and 1e-200 < r[0] < 1e200 and 1e-200 < r[1] < 1e200]
    for fn, message in _acceptance_mistakes():
        if all(math.isclose(got[i], fn(*rows[i]), rel_tol=1e-9, abs_tol=1e-12) for i in regular):
            raise ExerciseError(f"{head}: {message}\n{first_seen(wheres[i0], got[i0], want[i0])}")
    if not np.all(np.isfinite(got)):
        i = int(np.flatnonzero(~np.isfinite(got))[0])
        raise ExerciseError(f"{head}: returned {got[i]}, not a probability\n  on the input "
                            f"{wheres[i]}; the right value is {want[i]:.6g}. Form C(u')q(u'→u) / "
                            "(C(u)q(u→u')) as one ratio and clip it at 1.")
    if np.any(got > 1 + 1e-12) or np.any(got < -1e-12):
        i = int(np.flatnonzero((got > 1 + 1e-12) | (got < -1e-12))[0])
        raise ExerciseError(f"{head}: {got[i]:.6g} is not a probability (it must lie in [0, 1])\n"
                            f"  on the input {wheres[i]}; the right value is {want[i]:.6g}.")
    if all(ok[i] for i in regular):
        raise ExerciseError(f"{head}: right on ordinary inputs but wrong at extreme ratios "
                            "(10^±600 overflows if C(u') / C(u) and the clip are formed apart)\n"
                            f"{first_seen(wheres[i0], got[i0], want[i0])}")
    raise ExerciseError(f"{head}: wrong on {int((~ok).sum())} of {len(ok)} inputs, and not one of "
                        f"the classic mistakes\n{first_seen(wheres[i0], got[i0], want[i0])}")


def _normalization_inputs():
    rng = seeded_rng()
    out = []
    for n, p_zero in ((200, 0.0), (500, 0.6), (1000, 0.95), (50, 0.3)):
        c = rng.lognormal(0, 1.2, n) * (rng.uniform(size=n) >= p_zero)
        out.append(c)
    out.append(np.array([0.0, 0.0, 4.0, 0.0]))
    return out


def _normalization_mistakes():
    return [
        (lambda c: c.sum(), "the sum, not the mean: b̂ = (1/N) Σ C(u_i) — the N points are a Monte "
         "Carlo estimate of ∫ C(u) du over the unit cube, whose volume is 1."),
        (lambda c: c[c > 0].mean(), "the mean over the points that found a path only: the points with "
         "C = 0 are samples too, and count as zeros (else b̂ grows with the share of failures)."),
        (lambda c: c.sum() / (c.size - 1), "divided by N − 1: that is for a sample variance; the mean "
         "divides by N."),
        (lambda c: c.mean() / c.size, "divided by N twice: b̂ = Σ C(u_i) / N."),
        (lambda c: 1.0 / c.mean(), "the reciprocal: b̂ is the mean of C; the chain's deposits are later "
         "multiplied by b̂ / C(u) each."),
        (lambda c: float(np.median(c)), "the median: the normalization is the mean, ∫ C(u) du."),
        (lambda c: c.max(), "the largest contribution: the normalization is the mean of C."),
        (lambda c: float(np.sqrt(np.mean(c ** 2))), "the root mean square: the normalization is the "
         "plain mean of C."),
        (lambda c: c[c > 0].sum() / c.size * (c > 0).mean(), "the mean times the share of points that "
         "found a path: the zeros are already in the mean."),
    ]


def check_normalization(normalization) -> None:
    """Exercise 8.2: ``normalization(c_bootstrap)`` → b̂, one number.

    ``c_bootstrap`` (numpy array) holds C(u_i) of N independent bootstrap points, zeros
    for those that found no path; it must be left unchanged.
    """
    head = "Exercise 8.2 (normalization)"
    for c in _normalization_inputs():
        arg = c.copy()
        where = (f"c_bootstrap of N = {c.size} points, {int((c == 0).sum())} of them zero "
                 f"(mean {c.mean():.6g})")
        out = call_exercise(normalization, (arg,), head, where)
        got = as_number(out, head, where, "one number, b̂ (not one value per point)")
        if not np.array_equal(arg, c):
            raise ExerciseError(f"{head}: your function changed c_bootstrap; compute b̂ without "
                                f"modifying it\n  on the input {where}")
        want = reference_normalization(c)
        if math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-300):
            continue
        for fn, message in _normalization_mistakes():
            try:
                cand = float(fn(c))
            except (ValueError, ZeroDivisionError, FloatingPointError):
                continue
            if math.isfinite(cand) and math.isclose(got, cand, rel_tol=1e-9):
                raise ExerciseError(f"{head}: {message}\n{first_seen(where, got, want)}")
        raise ExerciseError(f"{head}: b̂ should be the mean of all N contributions\n"
                            f"{first_seen(where, got, want)}")
    say("✓ Exercise 8.2: normalization is correct (the mean over every bootstrap point, zeros included)")
