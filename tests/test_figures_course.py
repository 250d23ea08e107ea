"""The course figures: `flatland figures --quick` writes every figure, and the numbers
behind them say what the figures claim.

The command runs once for the module (it takes a minute or two); the statistical
checks read its index.json.  The unit tests of flatland/integrators/mis1d.py are fast and
independent of it.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from flatland.integrators import mis1d

# every figure of `flatland figures --quick` (about 45 s): CI runs these after the README's
# test command (-m slow)
pytestmark = pytest.mark.slow
from flatland.testing import chi2_counts, integrate_bins

ROOT = Path(__file__).resolve().parents[1]

#: the figures this module's modules write (others' modules are checked generically)
MINE = {"vpl": ["vpl_splotches_glossy.png", "vpl_splotches_corners.png", "vpl_clamping.png"],
        "mis1d": ["mis1d.png"], "veach": ["veach_mis.png", "veach_mis_grid.png"],
        "techniques": ["technique_table.png", "all_techniques.png", "mis_weights.png",
                       "technique_table_vcm.png", "all_techniques_vcm.png", "mis_weights_vcm.png",
                       "all_techniques_vcm_pool.png"]}


def run(*args, cwd=None, timeout=1800):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "flatland.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    r = run("figures", "--quick", "--out", str(out))
    assert r.returncode == 0, r.stderr[-4000:]
    index = json.loads((out / "index.json").read_text())
    return out, index, r


# --- the files -------------------------------------------------------------------------

def test_every_figure_is_written_and_not_blank(figures):
    out, index, _ = figures
    for name, files in MINE.items():
        assert name in index["figures"], (name, index["skipped"])
        assert sorted(Path(f).name for f in index["figures"][name]["files"]) == sorted(files)
    n = 0
    for name, entry in index["figures"].items():
        assert entry["files"], name
        for f in entry["files"]:
            p = out / f
            assert p.is_file(), p
            img = np.asarray(Image.open(p).convert("RGB"), dtype=float)
            assert img.shape[0] >= 300 and img.shape[1] >= 600, (f, img.shape)
            # not blank: real contrast, and many distinct colours
            assert img.std() > 10, f
            assert len(np.unique(img.reshape(-1, 3)[::7], axis=0)) > 50, f
            n += 1
    assert n >= sum(len(v) for v in MINE.values())


def test_readme_gallery_and_index(figures):
    out, index, r = figures
    readme = (out / "README.md").read_text()
    for entry in index["figures"].values():
        for f in entry["files"]:
            assert f"]({f})" in readme, f
    assert index["seed"] == 0 and index["quick"] is True
    for name, why in index["skipped"].items():       # a skipped module is said so, not silently
        assert name in r.stderr and "warning" in r.stderr


def test_bad_seed_and_out_are_one_line_errors(tmp_path):
    r = run("figures", "--seed", "-1", "--out", str(tmp_path / "x"), timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--seed" in r.stderr
    f = tmp_path / "file"
    f.write_text("")
    r = run("figures", "--out", str(f), timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--out" in r.stderr


# --- VPL: the bias curve says how much darker the clamped image is ---------------------

@pytest.mark.parametrize("key", ["glossy", "corners"])
def test_bias_curve_shape(figures, key):
    c = figures[1]["figures"]["vpl"]["data"][key]["curve"]
    t = np.array(c["thresholds"])
    loss = np.array(c["loss"])
    se = np.array(c["loss_stderr"])
    order = np.argsort(-t)                       # from no clamping down to hard clamping
    # the same VPL sets serve every threshold, so a lower one can only remove energy
    assert np.all(np.diff(loss[order]) >= -1e-12)
    # unclamped VPL rendering is unbiased; hard clamping loses most of the energy
    u = c["unclamped"]
    assert abs(u["loss"]) < 4 * u["loss_stderr"] + 1e-3, u
    assert loss[order][-1] > 0.5
    assert np.all(se > 0)


@pytest.mark.parametrize("key", ["glossy", "corners"])
def test_clamped_render_is_darker_by_what_the_curve_says(figures, key):
    """An independent clamped render (another seed: in the figure run, and here again)
    is darker than the converged reference, by the curve's amount within the errors."""
    from flatland.figures.vpl import KMAX, KMIN, vpl_scenes
    from flatland.integrators.vpl import render_vpl
    d = figures[1]["figures"]["vpl"]["data"][key]
    c, chk, ref = d["curve"], d["check"], d["reference"]
    q = c["thresholds"].index(chk["threshold"])
    assert chk["loss"] > 4 * chk["loss_stderr"]                     # clearly darker
    assert abs(chk["z_vs_curve"]) < 4
    # again, here, with a seed the figures never used
    r = render_vpl(vpl_scenes()[key], KMIN, KMAX, c["light_paths"], c["spp"], 987654, c["replicas"],
                   [chk["threshold"]])
    m = r.replica_images[:, 0, KMIN:].sum(axis=1).mean(axis=1)
    mean, se = m.mean(), m.std(ddof=1) / np.sqrt(len(m))
    loss = (ref["mean"] - mean) / ref["mean"]
    assert loss > 4 * np.hypot(se, ref["stderr"]) / ref["mean"]
    # the reference is common to the curve and this render: compare the VPL means directly
    assert abs(mean - c["mean"][q]) < 4 * np.hypot(se, c["stderr"][q]), (mean, c["mean"][q])


@pytest.mark.parametrize("key", ["glossy", "corners"])
def test_splotches_are_correlated_noise_is_not(figures, key):
    s = figures[1]["figures"]["vpl"]["data"][key]["splotches"]
    assert s["neighbour_error_correlation"]["vpl"] > 0.5
    assert abs(s["neighbour_error_correlation"]["bpt"]) < 0.2
    assert s["bpt_spp_equal_cost"] >= 1


# --- MIS in 1D ----------------------------------------------------------------------------

def test_mis1d_variance_ordering(figures):
    d = figures[1]["figures"]["mis1d"]["data"]
    e, o, I = d["estimators"], d["orderings"], d["integral"]
    v = {k: e[k]["variance"] for k in e}
    # guaranteed: stratification by technique, and Veach's bound (n_a = n_b = 1: + I²/2)
    assert v["balance"] <= v["one_sample"] / 2
    assert math.isclose(v["one_sample"] / 2 - v["balance"], d["stratification_gap"], rel_tol=1e-6)
    for other in ("a", "b", "power"):
        assert v["balance"] <= v[other] + I * I / 2
    # expected for this f (not a theorem): p_a alone is far worse, power a little better
    assert e["a"]["variance_per_sample"] > 100 * e["balance"]["variance_per_sample"]
    assert e["b"]["variance_per_sample"] > 100 * e["balance"]["variance_per_sample"]
    assert v["power"] <= v["balance"]
    assert all(o[k] for k in ("balance_vs_one_sample", "balance_vs_a", "balance_vs_b",
                              "balance_vs_power", "power_vs_balance", "a_vs_balance"))
    # p_a's outliers: a few samples carry its variance
    assert e["a"]["top_share"] > 0.9 and e["a"]["max_over_mean"] > 100
    assert e["balance"]["max_over_mean"] < 5


# --- Veach's scene ----------------------------------------------------------------------

def test_veach_pattern(figures):
    d = figures[1]["figures"]["veach"]["data"]
    cells = d["cells"]
    exps = sorted({c["exponent"] for c in cells}, reverse=True)          # sharpest first
    sizes = sorted({c["light_length"] for c in cells})
    share = np.array([[next(c for c in cells if c["exponent"] == e and c["light_length"] == s)
                       ["bsdf_share_balance"] for s in sizes] for e in exps])
    assert np.isfinite(share).all()
    # BSDF sampling carries more for larger lights (along a row) and sharper plates (up a column)
    assert np.all(np.diff(share, axis=1) > 0)
    assert np.all(np.diff(share, axis=0) < 0)
    assert share[0, -1] > 0.9 and share[-1, 0] < 0.2
    r = d["mean_relative_variance_per_sample"]
    assert r["balance"] < min(r["bsdf"], r["light"]) and r["power"] < min(r["bsdf"], r["light"])


# --- unit tests of flatland/integrators/mis1d.py (fast) ---------------------------------------------

PR = mis1d.Problem()


def test_quadrature_is_exact_enough():
    assert math.isclose(PR.integrate(PR.f), PR.exact_integral(), rel_tol=1e-10)
    assert math.isclose(PR.integrate(PR.p_a), 1.0, rel_tol=1e-10)
    assert math.isclose(PR.integrate(PR.p_b), 1.0, rel_tol=1e-10)


def test_weights_sum_to_one_and_do_not_overflow():
    x = np.linspace(0, 1, 1001)
    for h in ("balance", "power"):
        wa, wb = PR.weights(x, h)
        assert np.allclose(wa + wb, 1.0) and np.all((wa >= 0) & (wa <= 1))
    wa, wb = mis1d.power_weights(np.array([1e-300, 1e300, 0.0]), np.array([1e300, 1e-300, 0.0]), 2.0)
    assert np.allclose(wa, [0, 1, 0]) and np.allclose(wb, [1, 0, 0])


@pytest.mark.parametrize("which", ["a", "b"])
def test_samplers_follow_their_pdfs(which):
    rng = np.random.default_rng(5)
    x = getattr(PR, f"sample_{which}")(rng, 200_000)
    assert np.all((x >= 0) & (x <= 1))
    edges = np.linspace(0, 1, 201)
    edges = np.union1d(edges, PR.mu_b + PR.gamma_b * np.linspace(-5, 5, 41))
    expected = integrate_bins(getattr(PR, f"p_{which}"), edges) * len(x)
    observed, _ = np.histogram(x, edges)
    res = chi2_counts(observed, expected)
    assert res.p_value > 1e-4, str(res)


@pytest.mark.parametrize("name", mis1d.ESTIMATORS)
def test_every_estimator_is_unbiased(name):
    rng = np.random.default_rng([17, mis1d.ESTIMATORS.index(name)])
    y = mis1d.primary_estimates(PR, name, rng, 400_000)
    I = PR.exact_integral()
    # the standard error from the exact variance (the empirical one is unreliable for p_a)
    se = math.sqrt(mis1d.exact_variance(PR, name) / len(y))
    assert abs(y.mean() - I) < 4 * se, (name, y.mean(), I, se)


@pytest.mark.parametrize("name", ["b", "one_sample", "balance", "power"])
def test_exact_variance_matches_the_empirical_one(name):
    rng = np.random.default_rng([23, mis1d.ESTIMATORS.index(name)])
    y = mis1d.primary_estimates(PR, name, rng, 400_000)
    d2 = (y - y.mean()) ** 2
    se_var = d2.std() / math.sqrt(len(y))          # the standard error of the sample variance
    assert abs(d2.mean() - mis1d.exact_variance(PR, name)) < 4 * se_var
    assert se_var < 0.05 * d2.mean()                # and the check has teeth


def test_exact_variance_of_a_without_outliers():
    """p_a's variance formula, where p_a's tail is not thin (a broad p_a, a broad spike):
    there the empirical variance is reliable."""
    pr = mis1d.Problem(sigma2=0.08, s_a=0.4)
    y = mis1d.primary_estimates(pr, "a", np.random.default_rng(3), 400_000)
    assert math.isclose(y.var(ddof=1), mis1d.exact_variance(pr, "a"), rel_tol=0.05)
    assert abs(y.mean() - pr.exact_integral()) < 4 * y.std() / math.sqrt(len(y))


def test_stratification_gap_identity():
    gap = mis1d.exact_variance(PR, "one_sample") / 2 - mis1d.exact_variance(PR, "balance")
    assert math.isclose(gap, mis1d.stratification_gap(PR), rel_tol=1e-8)
    assert gap > 0


def test_variance_table_is_deterministic():
    a = mis1d.variance_table(PR, n=20_000, seed=4)
    b = mis1d.variance_table(PR, n=20_000, seed=4)
    assert a == b


def test_veach_mis_geometry():
    """scene/builtin/veach_mis.toml: every plate shows every light (the light's mirror image lands on
    the plate, in order: sharpest plate first, smallest light first), no light is in view,
    and the lights have equal power."""
    from flatland import load_scene
    from flatland.figures.veach import highlight_pixels, plates_and_lights
    from flatland.figures.surfaces import pixel_hits, segment_names
    scene = load_scene("veach_mis")
    pix = highlight_pixels(scene)
    assert (pix >= 0).all()
    assert np.all(np.diff(pix.ravel()) > 0)
    seg, _ = pixel_hits(scene)
    names = segment_names(scene)
    plates, lights = plates_and_lights(scene)
    for i, pl in enumerate(plates):
        assert all(names[seg[p]] == pl.name for p in pix[i]), pl.name
    assert not any(names[s] in {li.name for li in lights} for s in seg if s >= 0)
    power = [2 * scene.materials[li.materials[0]].emission * np.hypot(*(li.points[1] - li.points[0]))
             for li in lights]
    assert np.allclose(power, power[0], rtol=1e-4)


# --- where local path sampling fails: the data behind the SDS figures ------------------

def test_no_technique_samples_the_caustic_under_a_point_light_and_pinhole(figures):
    """In `flatland figures --quick`'s own data: every technique's length-4 estimate
    (unweighted and weighted) and the combined image are exactly 0 on the pixels that
    see the pool bottom only through the water (L S D S E), while the rest of the
    image is lit, so the zeros are not a black render."""
    _, index, _ = figures
    zero = index["figures"]["sds"]["data"]["zero"]["lengths"]["4"]
    assert max(zero["max_abs_unweighted"]) == 0.0
    assert max(zero["max_abs_weighted"]) == 0.0
    assert zero["max_abs_image"] == 0.0
    assert zero["mean_image_elsewhere"] > 0.0


def test_the_hit_the_light_technique_degrades_as_the_light_shrinks(figures):
    """The fitted log-log slope of s = 0's relative variance against the light's size
    is negative by more than 4 of its standard errors."""
    _, index, _ = figures
    fit = index["figures"]["sds"]["data"]["light_slope"]
    assert fit["slope"] + 4 * fit["slope_se"] < 0, fit
