"""The lessons: every solution runs to the end, every check passes on the solutions and
names the mistake in a wrong answer, and an unsolved lesson says what to write.

The lessons run as a student runs them, in a subprocess with the source tree first on
the path (as in test_cli.py) and the Agg backend; their figures go to a temporary
directory.
"""

import ast
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatland import lessons as lc
from flatland.lessons import ExerciseError

ROOT = Path(__file__).resolve().parents[1]
LESSONS = ROOT / "lessons"
SOLUTIONS = LESSONS / "solutions"
NAMES = sorted(p.name for p in SOLUTIONS.glob("0*.py"))
CELL = re.compile(r"^# %%.*$", re.M)
EXERCISE = '# %% tags=["exercise"]'


def _env(figures):
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
            "MPLBACKEND": "Agg", "FLATLAND_LESSON_FIGURES": str(figures), "PYTHONIOENCODING": "utf-8"}


def _start(path, figures):
    return subprocess.Popen([sys.executable, str(path)], cwd=ROOT, env=_env(figures), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, encoding="utf-8")


def _cells(text):
    starts = [m.start() for m in CELL.finditer(text)]
    return [text[:starts[0]]] + [text[a:b] for a, b in zip(starts, starts[1:] + [len(text)])]


def _definitions(path):
    """The functions a lesson defines in cells of nothing but definitions (the exercises and
    their helpers), executed into one namespace, without running the lesson."""
    ns = {"np": np, "math": math}
    for cell in _cells(path.read_text(encoding="utf-8"))[1:]:
        header, _, body = cell.partition("\n")
        if "[markdown]" in header:
            continue
        tree = ast.parse(body)
        if tree.body and all(isinstance(n, (ast.FunctionDef, ast.Import, ast.ImportFrom)) for n in tree.body):
            exec(compile(tree, str(path), "exec"), ns)
    return ns


def _exercise_functions(path):
    out = []
    for cell in _cells(path.read_text(encoding="utf-8")):
        if cell.startswith(EXERCISE):
            body = cell.partition("\n")[2]
            out += [n.name for n in ast.parse(body).body if isinstance(n, ast.FunctionDef)]
    return out


# ------------------------------------------------------------------ the lessons as scripts

@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every solution, and lesson 1 unsolved, started at once (they are independent)."""
    procs = {}
    for name in NAMES:
        fig = tmp_path_factory.mktemp(name[:2] + "_solution")
        procs[("solution", name)] = (_start(SOLUTIONS / name, fig), fig)
    fig = tmp_path_factory.mktemp("01_lesson")
    procs[("lesson", NAMES[0])] = (_start(LESSONS / NAMES[0], fig), fig)
    out = {}
    for key, (p, fig) in procs.items():
        stdout, stderr = p.communicate(timeout=600)
        out[key] = (p.returncode, stdout, stderr, fig)
    return out


def test_there_are_eight_lessons_each_with_its_solution():
    assert NAMES == ["01_path_integral.py", "02_path_and_light_tracing.py", "03_vpl.py",
                     "04_mis_1d.py", "05_bidirectional.py", "06_sds.py", "07_merging.py",
                     "08_metropolis.py"]
    for name in NAMES:
        assert (LESSONS / name).exists(), name


# the lessons run as a student runs them (every solution and lesson 1 unsolved, 21 s on
# two cores): in CI's slow suite, so that the README's command stays under 5 minutes cold
@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_solution_runs_to_the_end(runs, name):
    code, stdout, stderr, fig = runs[("solution", name)]
    assert code == 0, f"{name} failed:\n{stderr[-3000:]}"
    n_exercises = len(_exercise_functions(SOLUTIONS / name))
    assert stdout.count("✓ Exercise") == n_exercises, stdout
    figures = sorted(p.name for p in fig.glob("*.png"))
    assert figures and all(f.startswith(name[:-3] + "_") for f in figures), figures


@pytest.mark.slow
def test_unsolved_lesson_1_fails_saying_what_to_write(runs):
    """Run as a student would, before writing anything: a loud stop, at the first exercise,
    with the stub's message last, and no numba machinery in the traceback."""
    code, stdout, stderr, fig = runs[("lesson", NAMES[0])]
    assert code == 1
    assert stderr.strip().splitlines()[-1] == (
        "NotImplementedError: Exercise 1.1: write geometry_term — the geometry term G(x ↔ y) of "
        "two points of flatland's segments, visibility 1")
    assert "numba" not in stderr.lower(), stderr
    assert "✓" not in stdout and not list(fig.glob("*.png"))


@pytest.mark.parametrize("name", NAMES)
def test_every_stub_says_which_exercise_and_what_to_write(name):
    """The stubs, in order: Exercise N.1, N.2, … each naming its function and the formula."""
    n = int(name[:2])
    stubs = re.findall(r'raise NotImplementedError\("(Exercise (\d+)\.(\d+): write (\w+) — .+?)"\)',
                       (LESSONS / name).read_text(encoding="utf-8"))
    assert [fn for *_, fn in stubs] == _exercise_functions(LESSONS / name)
    assert [(int(a), int(b)) for _, a, b, _ in stubs] == [(n, i + 1) for i in range(len(stubs))]


# ------------------------------------------------------------- lessons and their solutions

@pytest.mark.parametrize("name", NAMES)
def test_lesson_equals_its_solution_outside_the_exercise_cells(name):
    lesson = _cells((LESSONS / name).read_text(encoding="utf-8"))
    solution = _cells((SOLUTIONS / name).read_text(encoding="utf-8"))
    assert [c.partition("\n")[0] for c in lesson] == [c.partition("\n")[0] for c in solution], \
        "the lesson and its solution have different cells"
    for i, (a, b) in enumerate(zip(lesson, solution)):
        if a.startswith(EXERCISE):
            assert 'raise NotImplementedError("Exercise ' in a, f"cell {i}: the exercise has no stub"
            assert "NotImplementedError" not in b, f"cell {i}: the solution is a stub"
            # the stub keeps the signatures and docstrings
            sig = lambda src: [(n.name, ast.unparse(n.args), ast.get_docstring(n))  # noqa: E731
                               for n in ast.parse(src.partition("\n")[2]).body if isinstance(n, ast.FunctionDef)]
            assert sig(a) == sig(b), f"cell {i}: the stub's signature or docstring differs"
        else:
            assert a == b, f"{name}, cell {i} differs between the lesson and its solution:\n{a[:300]}"


@pytest.mark.parametrize("name", NAMES)
def test_every_exercise_has_its_check_called_right_after(name):
    text = (LESSONS / name).read_text(encoding="utf-8")
    cells = _cells(text)
    for i, cell in enumerate(cells):
        if cell.startswith(EXERCISE):
            for fn in _exercise_functions_of(cell):
                assert hasattr(lc, f"check_{fn}"), fn
            following = "".join(cells[i + 1:i + 2])
            for fn in _exercise_functions_of(cell):
                assert f"lc.check_{fn}({fn})" in following, f"{fn}: no check in the next cell"


def _exercise_functions_of(cell):
    return [n.name for n in ast.parse(cell.partition("\n")[2]).body if isinstance(n, ast.FunctionDef)]


def test_lessons_open_as_notebooks():
    jupytext = pytest.importorskip("jupytext")
    for path in [LESSONS / n for n in NAMES] + [SOLUTIONS / n for n in NAMES]:
        nb = jupytext.read(path)
        kinds = {c.cell_type for c in nb.cells}
        assert kinds == {"markdown", "code"}, path
        tagged = [c for c in nb.cells if "exercise" in c.metadata.get("tags", [])]
        assert tagged and all(c.cell_type == "code" for c in tagged), path


# ---------------------------------------------------------------- the checks, in process

SOLVED = {}
for _name in NAMES:
    SOLVED.update(_definitions(SOLUTIONS / _name))
CHECKED = sorted({fn for n in NAMES for fn in _exercise_functions(SOLUTIONS / n)})


def test_exercises_are_the_ones_of_the_brief():
    assert CHECKED == sorted(["geometry_term", "angle_to_area", "next_event_point_light",
                              "light_tracing_contribution", "vpl_contribution", "balance_heuristic",
                              "power_heuristic", "mis_weight", "can_sample", "merge_estimate",
                              "merging_pdf", "vcm_weight", "acceptance", "normalization"])


@pytest.mark.parametrize("fn", CHECKED)
def test_every_check_passes_on_the_solution(fn, capsys):
    getattr(lc, f"check_{fn}")(SOLVED[fn])
    assert "✓ Exercise" in capsys.readouterr().out


def test_a_stub_is_reported_as_such_not_as_a_wrong_answer():
    def geometry_term(x, nx, y, ny):
        raise NotImplementedError("Exercise 1.1: write geometry_term")
    with pytest.raises(NotImplementedError, match="Exercise 1.1"):
        lc.check_geometry_term(geometry_term)
    assert issubclass(ExerciseError, AssertionError)


def _dist(a, b):
    return math.hypot(*(np.asarray(b) - np.asarray(a)))


def _G(x, nx, y, ny, power=1, cos_x=True, cos_y=True, signed=False, clamp=False):
    d = y - x
    r = math.hypot(*d)
    w = d / r
    cx, cy = nx @ w, ny @ -w
    if not signed:
        cx, cy = (max(cx, 0), max(cy, 0)) if clamp else (abs(cx), abs(cy))
    return (cx if cos_x else 1) * (cy if cos_y else 1) / r ** power


def _lt(mod):
    def fn(y, n_y, f_y, beta, camera):
        c = np.asarray(camera.position)
        d = y - c
        r = math.hypot(*d)
        w = d / r
        cos_c = w @ camera.direction
        if cos_c <= 0:
            return -1, 0.0
        j = math.floor(((w @ camera.right) / cos_c + camera.tan_half) / camera.pixel_width)
        if mod == "mirror":
            j = camera.pixels - 1 - j
        if not 0 <= j < camera.pixels and mod != "no_reject":
            return -1, 0.0
        We = 1 / (camera.pixel_width * cos_c ** (4 if mod == "cos4" else 3))
        if mod == "no_du":
            We *= camera.pixel_width
        return j, beta * f_y * abs(n_y @ w) * cos_c / r ** (2 if mod == "r2" else 1) * We
    return fn


def _vpl(mod):
    def fn(y, n_y, power, ay, x, n_x, ax, clamp):
        f = math.pi if mod == "rho_pi" else 2
        c = ay / f * _G(y, n_y, x, n_x, power=2 if mod == "r2" else 1) * ax / f
        if mod == "no_clamp":
            return power * c
        if mod == "clamp_all":
            return min(power * c, clamp)
        return power * min(c, clamp)
    return fn


def _mis(mod):
    def fn(s, pf, pr, can, n, beta=1.0):
        k = len(pf) - 1
        r = np.zeros(k + 2)
        r[s] = 1.0
        with np.errstate(all="ignore"):
            for q in range(s + 1, k + 2):
                r[q] = r[q - 1] * (pr[q - 1] / pf[q - 1] if mod == "inverted" else pf[q - 1] / pr[q - 1])
            for q in range(s - 1, -1, -1):
                r[q] = r[q + 1] * (pf[q] / pr[q] if mod == "inverted" else pr[q] / pf[q])
            n = np.ones(k + 2) if mod == "no_counts" else n
            can = np.ones(k + 2, bool) if mod == "no_can_sample" else can
            t = np.where(can & (r > 0), (n * r / n[s]) ** beta, 0.0)
            return t[s] / t.sum() * (0.5 if mod == "half" else 1.0)
    return fn


def _can(mod):
    def fn(s, d, point_light, pinhole):
        k = len(d) - 1
        if s == 0:
            return True if mod == "ends_always" else not point_light
        if s == k + 1:
            return True if mod == "ends_always" else not pinhole
        if mod == "any_delta":
            return not d.any()
        if mod == "off_by_one":
            return not d[s] and not (d[s + 1] if s + 1 <= k else False)
        if mod == "nee_point":
            return not d[s - 1] and not d[s] and not (s == 1 and point_light)
        return not d[s - 1] and not d[s]
    return fn


MISTAKES = [
    # (check, wrong function, what the message must say)
    ("geometry_term", lambda x, nx, y, ny: _G(x, nx, y, ny, power=2), r"1/r² instead of 1/r"),
    ("geometry_term", lambda x, nx, y, ny: _G(x, nx, y, ny, cos_y=False), r"cosine at y.*is missing"),
    ("geometry_term", lambda x, nx, y, ny: _G(x, nx, y, ny, cos_x=False), r"cosine at x.*is missing"),
    ("geometry_term", lambda x, nx, y, ny: _G(x, nx, y, ny, signed=True), r"negative.*\|cos θ_x\| \|cos θ_y\|"),
    ("geometry_term", lambda x, nx, y, ny: _G(x, nx, y, ny, clamp=True), r"clamp the cosines with max\(0, cos\)"),
    ("geometry_term", lambda x, nx, y, ny: abs(nx @ (y - x)) * abs(ny @ (y - x)) / _dist(x, y),
     r"unnormalised direction"),
    ("geometry_term", lambda x, nx, y, ny: 2 * _G(x, nx, y, ny), r"yours / right = 2 .*constant factor 2"),
    ("geometry_term", lambda x, nx, y, ny: (1.0, 2.0), r"should return one number"),
    ("angle_to_area", lambda p, c, r: p * abs(c) / r ** 2, r"1/dist² instead of 1/dist"),
    ("angle_to_area", lambda p, c, r: p / r, r"cosine at y is missing"),
    ("angle_to_area", lambda p, c, r: p * r / abs(c), r"inverse conversion"),
    ("angle_to_area", lambda p, c, r: p * c / r, r"negative where cos_y < 0"),
    ("next_event_point_light", lambda x, n, f, l, I: f * I * abs(n @ (l - x)) / _dist(x, l) ** 3,
     r"1/r² instead of 1/r"),
    ("next_event_point_light", lambda x, n, f, l, I: f * I / _dist(x, l), r"cosine at x is missing"),
    ("next_event_point_light", lambda x, n, f, l, I: I * abs(n @ (l - x)) / _dist(x, l) ** 2,
     r"BSDF value f_x is missing"),
    ("next_event_point_light", lambda x, n, f, l, I: 2 * math.pi * f * I * abs(n @ (l - x)) / _dist(x, l) ** 2,
     r"factor 2π too many"),
    ("light_tracing_contribution", _lt("cos4"), r"cos⁴θ\), which is the 3D importance"),
    ("light_tracing_contribution", _lt("mirror"), r"pixel index is mirrored"),
    ("light_tracing_contribution", _lt("r2"), r"1/r² instead of 1/r"),
    ("light_tracing_contribution", _lt("no_du"), r"1/Δu of W_e is missing"),
    ("light_tracing_contribution", _lt("no_reject"), r"outside the camera's view"),
    ("vpl_contribution", _vpl("rho_pi"), r"both BSDFs are ρ/π.*f = ρ/2"),
    ("vpl_contribution", _vpl("r2"), r"1/r² instead of 1/r"),
    ("vpl_contribution", _vpl("no_clamp"), r"no clamping"),
    ("vpl_contribution", _vpl("clamp_all"), r"you clamp power · c"),
    ("balance_heuristic", lambda i, p, n: p[i] / p.sum(), r"sample counts are ignored"),
    ("balance_heuristic", lambda i, p, n: n[i] * p[i] / p.sum(), r"counts appear in the numerator only"),
    ("balance_heuristic", lambda i, p, n: 0.9 * n[i] * p[i] / (n * p).sum() + 0.01,
     r"your weights sum to 0\.94, not 1, for pdfs = \["),
    ("power_heuristic", lambda i, p, n, b=2.0: n[i] * p[i] / (n * p).sum(), r"β is ignored"),
    ("power_heuristic", lambda i, p, n, b=2.0: (n[i] * p[i]) ** 2 / ((n * p) ** 2).sum(), r"right for β = 2 only"),
    ("power_heuristic", lambda i, p, n, b=2.0: n[i] * p[i] ** b / (n * p ** b).sum(), r"exponent is applied to p alone"),
    ("power_heuristic", lambda i, p, n, b=2.0: (n[i] * p[i]) ** b / ((n * p) ** b).sum(), r"over- or underflows"),
    ("mis_weight", _mis("inverted"), r"ratios are upside down"),
    ("mis_weight", _mis("no_counts"), r"sample counts are ignored"),
    ("mis_weight", _mis("no_can_sample"), r"techniques that cannot sample the path get weight"),
    ("mis_weight", _mis("half"), r"your weights sum to 0\.5, not 1, over the techniques"),
    ("can_sample", _can("any_delta"), r"any delta vertex on the path"),
    ("can_sample", _can("off_by_one"), r"connection edge is off by one"),
    ("can_sample", _can("ends_always"), r"s = 0 and t = 0 are always allowed"),
    ("can_sample", _can("nee_point"), r"a point light forbids s = 1"),
]


@pytest.mark.parametrize("fn, wrong, message", MISTAKES,
                         ids=[f"{fn}-{i}" for i, (fn, _, _) in enumerate(MISTAKES)])
def test_checks_name_the_mistake(fn, wrong, message):
    with np.errstate(all="ignore"), pytest.raises(ExerciseError) as err:
        getattr(lc, f"check_{fn}")(wrong)
    text = str(err.value)
    assert text.startswith("Exercise "), text
    assert re.search(message, text, re.S), text
    assert re.search(r"First seen|on the input|for pdfs = |p_fwd = ", text), text   # says where


def test_a_crash_in_the_students_code_is_reported_with_its_input():
    with pytest.raises(ExerciseError, match=r"raised ZeroDivisionError.*\n  on the input x = \("):
        lc.check_geometry_term(lambda x, nx, y, ny: 1 / 0)


# ------------------------------------------------------- the references agree with flatland

def test_heuristic_references_agree_with_mis1d():
    from flatland.integrators import mis1d
    pr = mis1d.Problem()
    x = np.linspace(0, 1, 101)
    pa, pb = pr.p_a(x), pr.p_b(x)
    wa, _ = mis1d.balance_weights(pa, pb)
    pw, _ = mis1d.power_weights(pa, pb, 2.0)
    ones = np.array([1, 1])
    assert np.allclose([lc.reference_balance_heuristic(0, np.array([a, b]), ones) for a, b in zip(pa, pb)], wa)
    assert np.allclose([lc.reference_power_heuristic(0, np.array([a, b]), ones, 2.0) for a, b in zip(pa, pb)], pw)


def test_can_sample_reference_agrees_with_the_path_pdfs_of_sampled_paths():
    for case in lc.mis_test_paths():
        k = case["k"]
        for s in range(k + 2):
            assert lc.reference_can_sample(s, case["delta"], case["point_light"], case["pinhole"]) \
                == case["can_sample"][s], (case["scene"], k, s)
    scenes = {c["scene"] for c in lc.mis_test_paths() if c["delta"].any()}
    assert {"pool", "mirror_lamp"} <= scenes          # delta vertices are in the test set
    assert any(c["point_light"] for c in lc.mis_test_paths())
    assert any(not c["pinhole"] and c["s"] == c["k"] + 1 for c in lc.mis_test_paths())   # t = 0
