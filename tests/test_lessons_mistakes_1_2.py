"""A catalogue of wrong answers to the exercises of lessons 1 and 2 (issue 15).

Every entry is a small, plausible wrong implementation of an exercise; the check must
reject it with an ExerciseError whose message names the mistake (and shows the input),
never crash inside the check.  The solutions' own functions (taken from
``lessons/solutions``, as tests/test_lessons.py does) must pass, and so must the
*documented equivalents* at the end: answers written differently from the solution
that are right on every valid input.
"""

import math
import re

import numpy as np
import pytest

from flatland import lessons as lc
from flatland.lessons import ExerciseError
from test_lessons import LESSONS, SOLUTIONS, _definitions


def _hyp(d):
    return math.hypot(d[0], d[1])


# ------------------------------------------------------------------ 1.1 geometry_term

def _G(x, nx, y, ny, power=1, cos_x=True, cos_y=True, cos=abs, scale=1.0, eps=0.0, dtype=float):
    d = y - x
    r = _hyp(d)
    w = d / r
    cx, cy = cos(float(nx @ w)), cos(float(ny @ -w))
    g = (cx if cos_x else 1) * (cy if cos_y else 1) / (r + eps) ** power * scale
    return dtype(g)


def _clamp(c):
    return max(c, 0.0)


def _g_mutating(x, nx, y, ny):
    d = y
    d -= x                                  # changes the caller's y
    r = _hyp(d)
    return abs(nx @ d) * abs(ny @ d) / r ** 3


def _g_logs(x, nx, y, ny):
    d = y - x
    r = _hyp(d)
    w = d / r                               # log of a zero cosine: a math domain error
    return math.exp(math.log(abs(nx @ w)) + math.log(abs(ny @ w))) / r


def _g_float32(x, nx, y, ny):
    x, nx, y, ny = (np.asarray(a, np.float32) for a in (x, nx, y, ny))
    d = y - x
    r = np.float32(np.hypot(d[0], d[1]))
    w = d / r
    return float(abs(nx @ w) * abs(ny @ w) / r)


GEOMETRY = [
    (lambda x, nx, y, ny: _G(x, nx, y, ny, power=2), r"one power of distance too many: 1/r² instead of 1/r"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, power=0), r"division by the distance ‖x − y‖ is missing"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, cos_x=False), r"the cosine at x is missing"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, cos_y=False), r"the cosine at y is missing"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, cos_x=False, cos_y=False), r"both cosines are missing"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, cos=float), r"G came out negative.*absolute values"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, cos=_clamp), r"clamp the cosines with max\(0, cos\)"),
    (lambda x, nx, y, ny: abs(nx @ (y - x)) * abs(ny @ (y - x)) / _hyp(y - x), r"unnormalised direction"),
    (lambda x, nx, y, ny: abs(nx @ (y - x)) ** 2 / _hyp(y - x) ** 3, r"both cosines are taken with n_x"),
    (lambda x, nx, y, ny: abs(nx @ ny) / _hyp(y - x), r"you used n_x · n_y"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, scale=0.5), r"constant factor 1/2 too many"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, dtype=np.float32), r"returns a float32 number"),
    (_g_float32, r"right to about 7 significant digits only.*float32"),
    (_g_mutating, r"changes its input y in place"),
    (lambda x, nx, y, ny: _G(x, nx, y, ny, eps=1e-6), r"wrong at a tiny distance.*ε"),
    (_g_logs, r"fails at a grazing edge.*exactly 0"),
    (lambda x, nx, y, ny: (_G(x, nx, y, ny), 0.0), r"should return one number"),
]


# ------------------------------------------------------------------ 1.2 angle_to_area

AREA = [
    (lambda p, c, r: p * abs(c) / r ** 2, r"1/dist² instead of 1/dist: the 3D conversion"),
    (lambda p, c, r: p * abs(c), r"the division by dist is missing"),
    (lambda p, c, r: p * abs(c) * r, r"you multiply by dist instead of dividing"),
    (lambda p, c, r: p / r, r"the cosine at y is missing"),
    (lambda p, c, r: p / (abs(c) * r), r"you divide by \|cos θ_y\| instead of multiplying"),
    (lambda p, c, r: p * r / abs(c), r"inverse conversion, area → angle"),
    (lambda p, c, r: p * c / r, r"negative where cos_y < 0"),
    (lambda p, c, r: p * max(c, 0.0) / r, r"you clamp the cosine at zero"),
    (lambda p, c, r: p * r / c, r"you swapped cos_y and dist"),
    (lambda p, c, r: abs(c) / r, r"pdf_angle is missing"),
    (lambda p, c, r: np.float32(p * abs(c) / r), r"returns a float32 number"),
    (lambda p, c, r: float(np.float32(p) * np.float32(abs(c)) / np.float32(r)),
     r"right to about 7 significant digits only.*float32"),
    (lambda p, c, r: p * abs(c) / max(r, 1e-4), r"wrong at a tiny dist.*ε"),
    (lambda p, c, r: p / (r / abs(c)), r"fails at grazing incidence, cos_y = 0.*ZeroDivisionError"),
    (lambda p, c, r: p * abs(c) / r if c else math.nan, r"wrong at grazing incidence"),
]


# ---------------------------------------------------------- 2.1 next_event_point_light

def _nee(x, n, f, l, I, power=1, cos=abs, with_cos=True, with_f=True, with_I=True, scale=1.0, eps=0.0):
    d = l - x
    r = _hyp(d)
    c = cos(float(n @ d) / r) if with_cos else 1.0
    return (f if with_f else 1) * (I if with_I else 1) * c / (r + eps) ** power * scale


def _nee_mutating(x, n, f, l, I):
    d = l
    d -= x                                  # changes the caller's light_pos
    r = _hyp(d)
    return f * I * abs(n @ d) / r / r


def _nee_float32(x, n, f, l, I):
    d = (l - x).astype(np.float32)
    r = np.float32(np.hypot(d[0], d[1]))
    return float(np.float32(f) * np.float32(I) * abs(n.astype(np.float32) @ d) / r / r)


NEXT_EVENT = [
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, power=2), r"1/r² instead of 1/r: that is the 3D point light"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, power=0), r"the division by the distance r is missing"),
    (lambda x, n, f, l, I: f * I * abs(n @ (l - x)), r"unnormalised direction"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, with_cos=False), r"the cosine at x is missing"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, with_f=False), r"BSDF value f_x is missing"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, with_I=False), r"the intensity is missing"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, scale=2 * math.pi), r"factor 2π too many"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, scale=1 / (2 * math.pi)), r"factor 1/\(2π\) too many"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, scale=1 / math.pi), r"factor 1/π too many"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, scale=0.5), r"factor 1/2 too many.*ρ/2 included"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, cos=float), r"negative where n_x points away from the light"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, cos=_clamp), r"you clamp the cosine at zero"),
    (_nee_float32, r"right to about 7 significant digits only.*float32"),
    (lambda x, n, f, l, I: np.float32(_nee(x, n, f, l, I)), r"returns a float32 number"),
    (_nee_mutating, r"changes its input light_pos in place"),
    (lambda x, n, f, l, I: _nee(x, n, f, l, I, eps=1e-6), r"wrong at a tiny distance to the light.*ε"),
]


# ------------------------------------------------------ 2.2 light_tracing_contribution

def _lt(mod):
    def fn(y, n_y, f_y, beta, camera):
        c = np.asarray(camera.position)
        if mod == "mutate":
            d = y
            d -= c                                      # changes the caller's y
        else:
            d = y - c
        r = _hyp(d)
        w = d / r
        cos_c = float(w @ camera.direction)
        if cos_c <= 0 and mod != "behind":
            return -1, 0.0
        u = float(w @ camera.right) / cos_c
        x = (u + camera.tan_half) / camera.pixel_width
        if mod == "angle":
            half = math.radians(camera.fov) / 2
            x = (math.atan(u) + half) / (2 * half / camera.pixels)
        j = {"trunc": int, "round": round, "ceil": math.ceil}.get(mod, math.floor)(x)
        if mod == "mirror":
            j = camera.pixels - 1 - j
        if mod == "one_based":
            j += 1
        last = camera.pixels if mod == "accept_P" else camera.pixels - 1
        if not 0 <= j <= last and mod != "no_reject":
            return -1, 0.0
        cy = float(n_y @ w)
        cy = cy if mod == "signed" else (max(cy, 0.0) if mod == "clamp" else abs(cy))
        du = 2 * camera.tan_half if mod == "full_width" else camera.pixel_width
        We = 1 / (du * cos_c ** (4 if mod == "cos4" else 2 if mod == "cos2" else 3))
        if mod == "no_du":
            We *= camera.pixel_width
        value = beta * f_y * cy * cos_c / r ** (2 if mod == "r2" else 1) * We
        if mod == "no_cos_y":
            value /= abs(cy)
        return j, (np.float32(value) if mod == "float32" else value)
    return fn


LIGHT_TRACING = [
    (_lt("trunc"), r"just left of the view lands in pixel 0: int\(\) truncates toward zero"),
    (_lt("round"), r"you round to the nearest pixel"),
    # ceil and floor + 1 differ only exactly on a pixel edge, which no check can place a
    # vertex on to the last bit (the student's u may round differently): one message.
    (_lt("ceil"), r"one too far right: you round up \(ceil\)"),
    (_lt("one_based"), r"one too far right: .*count the pixels from 1"),
    (_lt("mirror"), r"pixel index is mirrored"),
    (_lt("angle"), r"equal steps of the angle θ"),
    (_lt("accept_P"), r"lands in pixel P = camera.pixels, which does not exist"),
    (_lt("no_reject"), r"outside the camera's view"),
    (_lt("behind"), r"behind the camera \(ω · d ≤ 0\) got a pixel"),
    (_lt("cos4"), r"cos⁴θ\), which is the 3D importance"),
    (_lt("cos2"), r"one cos θ too many"),
    (_lt("r2"), r"1/r² instead of 1/r: that is the 3D geometry term"),
    (_lt("no_du"), r"1/Δu of W_e is missing"),
    (_lt("full_width"), r"image's full width 2 tan\(φ/2\) instead of the pixel's width"),
    (_lt("no_cos_y"), r"the cosine at y is missing"),
    (_lt("signed"), r"negative where n_y faces away from the camera"),
    (_lt("clamp"), r"you clamp the cosine at y"),
    (_lt("float32"), r"returns a float32 number"),
    (_lt("mutate"), r"changes its input y in place"),
    (lambda y, n_y, f_y, beta, camera: 0.5, r"should return a pair \(pixel, value\)"),
    (lambda y, n_y, f_y, beta, camera: (0.5, 1.0), r"the pixel should be a whole number"),
]


CATALOGUE = ([("geometry_term", fn, m) for fn, m in GEOMETRY]
             + [("angle_to_area", fn, m) for fn, m in AREA]
             + [("next_event_point_light", fn, m) for fn, m in NEXT_EVENT]
             + [("light_tracing_contribution", fn, m) for fn, m in LIGHT_TRACING])


def test_the_catalogue_has_at_least_eight_mistakes_per_exercise():
    for fn in ("geometry_term", "angle_to_area", "next_event_point_light", "light_tracing_contribution"):
        assert sum(name == fn for name, _, _ in CATALOGUE) >= 8, fn


@pytest.mark.parametrize("name, wrong, message", CATALOGUE,
                         ids=[f"{name}-{i}" for i, (name, _, _) in enumerate(CATALOGUE)])
def test_every_mistake_is_rejected_with_its_name(name, wrong, message):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError) as err:
        getattr(lc, f"check_{name}")(wrong)
    text = str(err.value)
    assert text.startswith("Exercise "), text
    assert re.search(message, text, re.S), text
    assert re.search(r"First seen|on the input", text), text          # says where


# ------------------------------------------------------ the solutions and the equivalents

SOLVED = {**_definitions(SOLUTIONS / "01_path_integral.py"), **_definitions(SOLUTIONS / "02_path_and_light_tracing.py")}


@pytest.mark.parametrize("name", ["geometry_term", "angle_to_area", "next_event_point_light",
                                  "light_tracing_contribution"])
def test_the_solution_passes(name, capsys):
    getattr(lc, f"check_{name}")(SOLVED[name])
    assert "✓ Exercise" in capsys.readouterr().out


def _lt_view_first(y, n_y, f_y, beta, camera):
    """The view tested on u first: int() is then floor, since u + tan(φ/2) ≥ 0."""
    d = y - np.asarray(camera.position)
    r = _hyp(d)
    w = d / r
    cos_c = float(w @ camera.direction)
    if cos_c <= 0:
        return -1, 0.0
    u = float(w @ camera.right) / cos_c
    if not -camera.tan_half <= u < camera.tan_half:
        return -1, 0.0
    j = min(int((u + camera.tan_half) / camera.pixel_width), camera.pixels - 1)
    return j, beta * f_y * abs(float(n_y @ w)) / (r * camera.pixel_width * cos_c ** 2)


# Documented equivalents: written differently from the solution, right on every valid
# input, so the checks accept them (and must).
EQUIVALENT = [
    # G is symmetric: the arguments swapped pairwise, or the direction taken y → x.
    ("geometry_term", lambda x, nx, y, ny: SOLVED["geometry_term"](y, ny, x, nx)),
    ("geometry_term", lambda x, nx, y, ny: abs(nx @ (x - y)) * abs(ny @ (x - y)) / _hyp(x - y) ** 3),
    # the unnormalised direction with the powers of distance put right
    ("geometry_term", lambda x, nx, y, ny: abs((nx @ (y - x)) * (ny @ (y - x))) / float((y - x) @ (y - x)) ** 1.5),
    # abs of the whole: pdf_angle and dist are positive
    ("angle_to_area", lambda p, c, r: abs(p * c / r)),
    ("angle_to_area", lambda p, c, r: p * math.fabs(c) / r),
    # the direction from the light to x: the cosine is taken in absolute value
    ("next_event_point_light", lambda x, n, f, l, I: f * I * abs(n @ (x - l)) / _hyp(x - l) ** 2),
    # the normalised direction, the irradiance first
    ("next_event_point_light", lambda x, n, f, l, I: f * (I * abs(n @ ((l - x) / _hyp(l - x))) / _hyp(l - x))),
    # truncation is right once the view has been tested on u itself
    ("light_tracing_contribution", _lt_view_first),
]


@pytest.mark.parametrize("name, fn", EQUIVALENT, ids=[f"{n}-{i}" for i, (n, _) in enumerate(EQUIVALENT)])
def test_documented_equivalents_pass(name, fn, capsys):
    getattr(lc, f"check_{name}")(fn)
    assert "✓ Exercise" in capsys.readouterr().out


# ------------------------------------------------------------------ the lesson text

def test_the_stubs_name_what_to_write_not_the_formula():
    for lesson in ("01_path_integral.py", "02_path_and_light_tracing.py"):
        text = (LESSONS / lesson).read_text(encoding="utf-8")
        stubs = re.findall(r'raise NotImplementedError\("(.+?)"\)', text)
        assert len(stubs) == 2, stubs
        for stub in stubs:
            assert not re.search(r"cos θ|\|cos|/ r|/ ‖|W_e = |= 1/", stub), stub


def test_lesson_2_defines_W_e_before_using_it():
    text = (SOLUTIONS / "02_path_and_light_tracing.py").read_text(encoding="utf-8")
    first = text.index("W_e")
    assert "**importance**" in text[first - 200:first + 50], text[first - 200:first + 50]


def test_exercise_2_1_does_not_spell_out_the_irradiance():
    text = (LESSONS / "02_path_and_light_tracing.py").read_text(encoding="utf-8")
    before = text[:text.index("lc.check_next_event_point_light")]
    assert not re.search(r"E\(x\) = \\frac\{I", before)
    with pytest.raises(ExerciseError) as err:
        lc.check_next_event_point_light(lambda x, n, f, l, I: _nee(x, n, f, l, I, power=2))
    assert "I |cos θ_x| / r" not in str(err.value) and "|cos θ_x|" not in str(err.value).split("yours /")[0]


# ------------------------------------------------ no crash inside a check, whatever comes back

GARBAGE = [math.nan, math.inf, -math.inf, None, "0.5", np.zeros(3), np.float32(math.nan), -1.0, 0.0, 1e308]


@pytest.mark.parametrize("out", GARBAGE, ids=[repr(g)[:20] for g in GARBAGE])
@pytest.mark.parametrize("name", ["geometry_term", "angle_to_area", "next_event_point_light"])
def test_any_answer_gives_an_exercise_error_not_a_crash(name, out):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError, match=r"^Exercise \d\.\d"):
        getattr(lc, f"check_{name}")(lambda *args: out)


PAIRS = [(0, math.nan), (math.nan, 1.0), (math.inf, 1.0), (-1, math.inf), (10 ** 30, 1.0), (0, None),
         (np.int64(3), np.float32(1.0)), (-1, -1.0), ([0], 1.0), (0, np.zeros(2))]


@pytest.mark.parametrize("out", PAIRS, ids=[repr(p)[:30] for p in PAIRS])
def test_any_pair_gives_an_exercise_error_not_a_crash(out):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError, match=r"^Exercise 2\.2"):
        lc.check_light_tracing_contribution(lambda *args: out)
