"""Wrong answers to exercises 5.1 (mis_weight) and 6.1 (can_sample), each of which the
check must reject with a message that names the mistake; the solutions must pass, and so
must the mistakes that are equivalent to the right answer on every valid input."""

import math
import re

import numpy as np
import pytest

from flatland import lessons as lc
from flatland.lessons import ExerciseError
from test_lessons import SOLVED


# ------------------------------------------------------------------- 5.1 mis_weight

def _ratios(s, pf, pr, can, up=None, down=None, stop=False, skip=False):
    k = len(pf) - 1
    r = np.zeros(k + 2)
    r[s] = 1.0
    up = up or (lambda q: pf[q] / pr[q])
    down = down or (lambda q: pr[q] / pf[q])
    for q in range(s + 1, k + 2):
        if stop and not can[q]:
            break
        r[q] = r[q - 1] * (1.0 if skip and not can[q] else up(q - 1))
    for q in range(s - 1, -1, -1):
        if stop and not can[q]:
            break
        r[q] = r[q + 1] * (1.0 if skip and not can[q] else down(q))
    return r


def _w(s, r, can, n, beta):
    t = np.where(can, (n * r) ** beta, 0.0)
    return t[s] / t.sum()


def mis_inverted(s, pf, pr, can, n, beta=1.0):
    return _w(s, _ratios(s, pf, pr, can, up=lambda q: pr[q] / pf[q], down=lambda q: pf[q] / pr[q]),
              can, n, beta)


def mis_swapped_products(s, pf, pr, can, n, beta=1.0):     # p_s = ∏ p←(x_i<s) ∏ p→(x_i≥s)
    k = len(pf) - 1
    p = np.array([np.prod(pr[:q]) * np.prod(pf[q:]) for q in range(k + 2)])
    return _w(s, p, can, n, beta)


def mis_no_counts(s, pf, pr, can, n, beta=1.0):
    return _w(s, _ratios(s, pf, pr, can), can, np.ones_like(n), beta)


def mis_counts_numerator(s, pf, pr, can, n, beta=1.0):
    r = np.where(can, _ratios(s, pf, pr, can), 0.0)
    return n[s] * r[s] ** beta / np.sum(r ** beta)


def mis_counts_reversed(s, pf, pr, can, n, beta=1.0):     # counts[k+1−s'] for technique s'
    return _w(s, _ratios(s, pf, pr, can), can, n[::-1], beta)


def mis_stop(s, pf, pr, can, n, beta=1.0):
    return _w(s, _ratios(s, pf, pr, can, stop=True), can, n, beta)


def mis_skip(s, pf, pr, can, n, beta=1.0):
    return _w(s, _ratios(s, pf, pr, can, skip=True), can, n, beta)


def mis_shifted(s, pf, pr, can, n, beta=1.0):            # the ratio of x_{s+1}, not x_s
    k = len(pf) - 1
    return _w(s, _ratios(s, pf, pr, can, up=lambda q: pf[q + 1] / pr[q + 1] if q < k else 0.0,
                         down=lambda q: pr[q + 1] / pf[q + 1] if q < k else 0.0), can, n, beta)


def mis_no_can_sample(s, pf, pr, can, n, beta=1.0):
    return _w(s, _ratios(s, pf, pr, can), np.ones_like(can), n, beta)


def mis_direct(s, pf, pr, can, n, beta=1.0):             # products, not ratios: overflow
    k = len(pf) - 1
    p = np.array([np.prod(pf[:q]) * np.prod(pr[q:]) for q in range(k + 2)])
    t = np.where(can, (n * p) ** beta, 0.0)
    return t[s] / t.sum()


def mis_mutates(s, pf, pr, can, n, beta=1.0):
    ratio = pf
    ratio /= pr                                          # changes the caller's p_fwd
    return _w(s, _ratios(s, pf, pr, can, up=lambda q: ratio[q], down=lambda q: 1 / ratio[q]), can, n, beta)


def mis_float32(s, pf, pr, can, n, beta=1.0):
    return float(_w(s, _ratios(s, pf.astype(np.float32), pr.astype(np.float32), can).astype(np.float32),
                    can, n.astype(np.float32), np.float32(beta)))


def mis_no_beta(s, pf, pr, can, n, beta=1.0):
    return _w(s, _ratios(s, pf, pr, can), can, n, 1.0)


def mis_t_for_s(s, pf, pr, can, n, beta=1.0):           # the weight of technique t = k+1−s
    k = len(pf) - 1
    if not can[k + 1 - s]:
        return 0.0
    return _w(k + 1 - s, _ratios(s, pf, pr, can), can, n, beta)


def mis_logs(s, pf, pr, can, n, beta=1.0):
    """Equivalent: log-densities, normalised by the largest (what kernels/mis.py does)."""
    k = len(pf) - 1
    with np.errstate(divide="ignore"):   # a zero density is log 0 = −inf, as in the kernels
        lf, lr = np.log(pf), np.log(pr)
    lp = np.array([lf[:q].sum() + lr[q:].sum() for q in range(k + 2)]) + np.log(n)
    lp = np.where(can, beta * lp, -np.inf)
    return float(np.exp(lp[s] - lp.max()) / np.exp(lp - lp.max()).sum())


MIS_MISTAKES = [
    (mis_inverted, r"ratios are upside down"),
    (mis_swapped_products, r"p→ and p← are swapped"),
    (mis_no_counts, r"sample counts are ignored"),
    (mis_counts_numerator, r"counts appear in the numerator only"),
    (mis_counts_reversed, r"counts are applied to the wrong techniques"),
    (mis_stop, r"stop walking at the first technique that cannot sample"),
    (mis_skip, r"skip the vertex that changes sides"),
    (mis_shifted, r"ratio index is off by one.*not x_\{s\+1\}"),
    (mis_no_can_sample, r"techniques that cannot sample the path get weight"),
    (mis_direct, r"over- or underflow a float"),
    (mis_mutates, r"changes its input p_fwd"),
    (mis_float32, r"single precision"),
    (mis_no_beta, r"beta is ignored"),
    (mis_t_for_s, r"weight of technique k\+1−s"),
]

# ------------------------------------------------------------------- 6.1 can_sample


def _conn(s, d, a, b):
    k = len(d) - 1
    return all(not d[i] for i in (a, b) if 0 <= i <= k)


def can_any_delta_fatal(s, d, point_light, pinhole):
    if d.any():
        return False
    k = len(d) - 1
    return not point_light if s == 0 else not pinhole if s == k + 1 else True


def can_any_delta_connection(s, d, point_light, pinhole):
    k = len(d) - 1
    return not point_light if s == 0 else not pinhole if s == k + 1 else not d.any()


def can_edge_up(s, d, point_light, pinhole):          # x_s x_{s+1}: crashes at s = k
    k = len(d) - 1
    return not point_light if s == 0 else not pinhole if s == k + 1 else not d[s] and not d[s + 1]


def can_edge_down(s, d, point_light, pinhole):        # x_{s−2} x_{s−1}
    k = len(d) - 1
    return not point_light if s == 0 else not pinhole if s == k + 1 else _conn(s, d, s - 2, s - 1)


def can_light_end_only(s, d, point_light, pinhole):
    k = len(d) - 1
    return not point_light if s == 0 else not pinhole if s == k + 1 else not d[s - 1]


def can_camera_end_only(s, d, point_light, pinhole):
    k = len(d) - 1
    return not point_light if s == 0 else not pinhole if s == k + 1 else not d[s]


def can_swapped(s, d, point_light, pinhole):
    k = len(d) - 1
    return not pinhole if s == 0 else not point_light if s == k + 1 else not d[s - 1] and not d[s]


def can_ends_always(s, d, point_light, pinhole):
    k = len(d) - 1
    return True if s in (0, k + 1) else not d[s - 1] and not d[s]


def can_no_s0_case(s, d, point_light, pinhole):       # s = 0 falls into the connection rule
    k = len(d) - 1
    return not pinhole if s == k + 1 else not d[s - 1] and not d[s]


def can_point_forbids_nee(s, d, point_light, pinhole):
    k = len(d) - 1
    if s == 0:
        return not point_light
    if s == k + 1:
        return not pinhole
    return not d[s - 1] and not d[s] and not (s == 1 and point_light) and not (s == k and pinhole)


def can_pinhole_forbids_lt(s, d, point_light, pinhole):
    k = len(d) - 1
    if s == 0:
        return not point_light
    if s == k + 1:
        return not pinhole
    return not d[s - 1] and not d[s] and not (s == k and pinhole)


def can_deltas_everywhere_at_ends(s, d, point_light, pinhole):
    k = len(d) - 1
    if s == 0:
        return not point_light and not d.any()
    if s == k + 1:
        return not pinhole and not d.any()
    return not d[s - 1] and not d[s]


def can_mutates(s, d, point_light, pinhole):
    k = len(d) - 1
    d[0] = point_light                                 # marks the point light as a delta
    return not point_light if s == 0 else not pinhole if s == k + 1 else not d[s - 1] and not d[s]


def can_returns_text(s, d, point_light, pinhole):
    return "yes" if SOLVED["can_sample"](s, d, point_light, pinhole) else "no"


def can_reads_end_flags(s, d, point_light, pinhole):
    """Equivalent: also asks the end points not to be deltas — delta[0] and delta[k] are
    always False (the end points do not scatter), so this is the right answer."""
    k = len(d) - 1
    if s == 0:
        return not point_light and not d[0]
    if s == k + 1:
        return not pinhole and not d[k]
    return not d[s - 1] and not d[s]


CAN_MISTAKES = [
    (can_any_delta_fatal, r"any delta vertex on the path makes every technique fail, s = 0 and t = 0"),
    (can_any_delta_connection, r"any delta vertex on the path makes your connection fail"),
    (can_edge_up, r"raised IndexError.*technique s's connection edge lies within"),
    (can_edge_down, r"connection edge is off by one.*x_\{s−2\}"),
    (can_light_end_only, r"only the light side of the connection is tested"),
    (can_camera_end_only, r"only the camera side of the connection is tested"),
    (can_swapped, r"point_light and pinhole are swapped"),
    (can_ends_always, r"s = 0 and t = 0 are always allowed"),
    (can_no_s0_case, r"s = 0 is always allowed"),
    (can_point_forbids_nee, r"a point light forbids s = 1 here, and a pinhole t = 1"),
    (can_pinhole_forbids_lt, r"a pinhole forbids t = 1 here"),
    (can_deltas_everywhere_at_ends, r"s = 0 fails whenever the path has a delta vertex.*t = 0 fails"),
    (can_mutates, r"changes its input delta"),
    (can_returns_text, r"should return True or False"),
]


MISTAKES = [("mis_weight", f, m) for f, m in MIS_MISTAKES] + [("can_sample", f, m) for f, m in CAN_MISTAKES]


@pytest.mark.parametrize("fn, wrong, message", MISTAKES, ids=[w.__name__ for _, w, _ in MISTAKES])
def test_checks_name_the_mistake(fn, wrong, message):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError) as err:
        getattr(lc, f"check_{fn}")(wrong)
    text = str(err.value)
    assert text.startswith("Exercise "), text
    assert re.search(message, text, re.S), text
    assert re.search(r"First seen|on the input|p_fwd = ", text), text   # says where


@pytest.mark.parametrize("fn, right", [("mis_weight", SOLVED["mis_weight"]), ("mis_weight", mis_logs),
                                       ("can_sample", SOLVED["can_sample"]),
                                       ("can_sample", can_reads_end_flags)],
                         ids=["mis_solution", "mis_logs_equivalent", "can_solution", "can_end_flags_equivalent"])
def test_right_and_equivalent_answers_pass(fn, right, capsys):
    getattr(lc, f"check_{fn}")(right)
    assert "✓ Exercise" in capsys.readouterr().out


def test_the_test_paths_probe_gaps_and_magnitudes():
    """Paths with an unsampleable technique between sampleable ones, from every scene pair."""
    from flatland.lessons.bidirectional import _MIS_SCENES, _gapped
    cases = lc.mis_test_paths()
    assert {(c["scene"], c["k"]) for c in cases} == set(_MIS_SCENES)
    assert sum(_gapped(c["can_sample"]) for c in cases) >= 12
    assert max(c["p_fwd"].max() for c in cases) < 1e100     # the rescaled copies are what overflows
