"""Means and variances without cancellation (kernels/moments.py) — in the helpers and in
the renderer's standard errors, down to σ of 1e-12 of the mean."""

import math

import numpy as np
import pytest

from flatland import Camera, Material, Scene, Shape
from flatland.integrators.bpt import join_passes, render_bpt
from flatland.kernels import moments as M
from flatland.testing import chi2_sf


def _stream(rng, n, zero_share, mean, sigma):
    x = mean + sigma * rng.standard_normal(n)
    x[rng.random(n) < zero_share] = 0.0
    return x


def _accumulate(x):
    """The kernels' way: zeros skipped, shifted data of the others (shift: the first)."""
    s, q, k, m = 0.0, 0.0, 0.0, 0
    for v in x:
        if v != 0.0:
            if m == 0:
                k = v
            m += 1
            s += v
            q += (v - k) ** 2
    return s, M.shifted_m2(s, q, k, m, len(x))


def test_welford_steps_and_zeros_in_closed_form():
    """The image entries' way: Welford steps, zeros caught up on in closed form."""
    rng = np.random.default_rng(3)
    x = _stream(rng, 3000, 0.9, 2.0, 1e-6)
    s, m2, held = 0.0, 0.0, 0
    for n, v in enumerate(x):
        if v != 0.0:
            m2 += M.zeros_m2(s, held, n) + M.welford_m2(s, *M.reciprocals(n), v)
            s += v
            held = n + 1
    m2 += M.zeros_m2(s, held, len(x))
    assert m2 == pytest.approx(float(np.sum((x - x.mean()) ** 2)), rel=1e-9)


@pytest.mark.parametrize("zero_share", [0.0, 0.5, 0.99])
def test_helpers_match_a_two_pass_variance_at_sigma_1e_12_of_the_mean(zero_share):
    """Σx²/n − mean² cannot see σ = 1e-12·mean at all (it resolves ~1e-8); the
    moments must match numpy's two-pass variance to 1e-6 of it (zeros skipped or not,
    in one batch or joined from two)."""
    rng = np.random.default_rng(1)
    x = _stream(rng, 2000, zero_share, 1.0, 1e-12) if zero_share == 0 else \
        _stream(rng, 2000, zero_share, 1.0, 1e-3)
    ref = float(np.sum((x - x.mean()) ** 2))
    s, m2 = _accumulate(x)
    assert s == pytest.approx(x.sum(), rel=1e-15)
    assert m2 == pytest.approx(ref, rel=1e-6)
    (sa, ma), (sb, mb) = _accumulate(x[:700]), _accumulate(x[700:])
    sj, mj = M.combine(sa, ma, 700, sb, mb, 1300)
    assert mj == pytest.approx(ref, rel=1e-6)
    if zero_share == 0:
        naive = float(np.sum(x * x) / len(x) - x.mean() ** 2) * len(x)
        assert abs(naive - ref) > 0.5 * ref      # what the old formula gave: 0 or noise


def test_comoment_joins_like_a_two_pass_covariance():
    rng = np.random.default_rng(2)
    x = 5.0 + 1e-9 * rng.standard_normal(500)
    y = 0.5 * x + 1e-9 * rng.standard_normal(500)
    ref = float(np.sum((x - x.mean()) * (y - y.mean())))
    c = 0.0
    for n in range(len(x)):
        if n:
            c += (x[n] - x[:n].sum() / n) * (y[n] - y[:n + 1].sum() / (n + 1))
    assert c == pytest.approx(ref, rel=1e-6)
    ca = float(np.sum((x[:200] - x[:200].mean()) * (y[:200] - y[:200].mean())))
    cb = float(np.sum((x[200:] - x[200:].mean()) * (y[200:] - y[200:].mean())))
    cj = M.combine_comoment(ca, x[:200].sum(), y[:200].sum(), 200, cb, x[200:].sum(), y[200:].sum(), 300)
    assert cj == pytest.approx(ref, rel=1e-6)


def tiny_lamp_scene(width=1e-10):
    """A lamp of width 1e-10 at 45° to the view, a pinhole camera 1 away: light tracing
    (k = 1, s = 1) splats into one pixel a value that varies by ~1e-10 of itself
    (through the distance in G) with the point sampled on the lamp."""
    return Scene(camera=Camera(position=(0.0, 0.0), look_at=(1.0, 0.0), fov=40.0, pixels=8),
                 materials={"lamp": Material("lamp", albedo=0.0, emission=1.0 / width,
                                             emission_side="front")},
                 shapes=[Shape([(1.0 + width / 2 ** 0.5, 0.01 + width / 2 ** 0.5), (1.0, 0.01)],
                               "lamp", name="lamp")],
                 name="tiny lamp")


def test_the_renderers_standard_error_resolves_sigma_of_3e_12_of_the_mean():
    """The standard error the renderer reports against the spread of independent
    renders (a χ² test of the replicas’ variance), for an estimate whose σ is ~3e-12
    of its mean: sums of squares reported 5e-10 here, rounding noise (the extremes
    tests carried a floor for it)."""
    scene = tiny_lamp_scene()
    R, spp = 24, 32
    means, errs = [], []
    for seed in range(R):
        r = render_bpt(scene, 1, 1, spp=spp, seed=seed).lengths[0]
        means.append(r.unweighted[1])
        errs.append(r.unweighted_stderr[1])
    means, errs = np.array(means), np.array(errs)
    j = int(np.argmax(means[0]))
    assert np.count_nonzero(means[0]) == 1, "the lamp must land in one pixel"
    spread = means[:, j].std(ddof=1)
    rel = spread / means[:, j].mean()
    assert 1e-14 < rel < 1e-9, f"σ/mean of a render {rel:.2e}: not the regime this test is for"
    reported = math.sqrt(np.mean(errs[:, j] ** 2))
    stat = (R - 1) * spread ** 2 / reported ** 2
    p = min(chi2_sf(stat, R - 1), 1 - chi2_sf(stat, R - 1))
    assert p > 1e-4, (f"replicas' σ {spread:.3e} vs reported {reported:.3e} "
                      f"(relative {rel:.2e}): χ² = {stat:.1f} on {R - 1}")


def test_passes_join_to_the_moments_of_one_pass():
    """Two passes joined (join_passes) = one pass of their spp: the same samples (streams
    per seed, pixel and sample index), so sums and moments agree to rounding."""
    from flatland import compile_scene, load_scene
    from flatland.kernels.render import render_pass
    from flatland.integrators.bpt import technique_mask
    sd = compile_scene(load_scene("cornell").with_camera(pixels=16))
    en = technique_mask(4)
    one = render_pass(sd, 1, 4, 24, 0, 7, 16, 0, 2.0, False, en)[:5]
    a = render_pass(sd, 1, 4, 10, 0, 7, 16, 0, 2.0, False, en)[:5]
    b = render_pass(sd, 1, 4, 14, 10, 7, 16, 0, 2.0, False, en)[:5]
    # render_pass returns tech, splat, own, image_splat, cross; join_passes takes that order
    joined = join_passes(a, 10, b, 14, 16)
    for x, y in zip(one, joined):
        np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-12 * np.abs(x).max())
