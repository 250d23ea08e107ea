"""The numbers behind figures/vcm.py (VCM in the pool, the radius trade-off, error against
time) against references that share no formula with the kernels: a round lamp rendered by
BPT's s = 0, and the floor's closed form blurred by the box kernel, integrated here."""

import math

import numpy as np
import pytest

from flatland.figures import vcm
from flatland.integrators.vcm import render_vcm
from flatland.reference.quadrature import quadrature_image
from flatland.reference.scenes import point_light_floor


def test_the_round_lamp_shows_its_mean_width_in_every_direction():
    """A regular polygon's projected width, over directions, lies within 2a cos(π/n) … 2a and
    averages perimeter/π (Cauchy): the intensity the reference's point light is given."""
    a, n = vcm.LAMP_RADIUS, vcm.LAMP_SIDES
    phi = 2 * math.pi * np.arange(n) / n
    pts = a * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    theta = np.linspace(0, math.pi, 2001)[:-1]
    dirs = np.stack([-np.sin(theta), np.cos(theta)], axis=1)          # across the line of sight
    width = (pts @ dirs.T).max(axis=0) - (pts @ dirs.T).min(axis=0)
    assert width.min() >= 2 * a * math.cos(math.pi / n) * (1 - 1e-12) and width.max() <= 2 * a * (1 + 1e-12)
    assert vcm.round_lamp_intensity() == pytest.approx(vcm.LAMP_LE * width.mean(), rel=1e-4)


@pytest.mark.parametrize("blocker", [False, True], ids=["floor", "shadow"])
def test_the_blurred_floor_at_zero_radius_is_the_quadrature(blocker):
    scene = point_light_floor(blocker=blocker, pixels=32)
    exact = quadrature_image(scene, 2)
    assert np.allclose(vcm.floor_blurred(scene, 0.0, n_u=4000), exact, rtol=2e-3, atol=1e-3 * exact.max())
    # a vanishing box gives the same image as no box
    assert np.allclose(vcm.floor_blurred(scene, 1e-7, n_u=4000), vcm.floor_blurred(scene, 0.0, n_u=4000),
                       rtol=1e-6, atol=1e-9)


def test_merging_on_the_floor_converges_to_the_blurred_image_and_its_variance_falls_like_1_over_r():
    """BPM at k = 2 (merging at x_1 alone: s = 0 cannot reach a point light): the mean image at
    each radius within 4σ of the closed form blurred by the box, and a variance ∝ 1/r."""
    scene = point_light_floor(blocker=True, pixels=32)
    exact = quadrature_image(scene, 2)
    var = []
    radii = (0.01, 0.04, 0.16)
    for r in radii:
        res = render_vcm(scene, 2, spp=128, seed=5, radius=r, merge_only=True)
        pred = vcm.floor_blurred(scene, r)
        se = math.sqrt((res.image_stderr ** 2).sum()) / len(pred)
        assert abs(res.image.mean() - pred.mean()) < 4 * se, (r, res.image.mean(), pred.mean(), se)
        var.append(np.mean(res.image_stderr ** 2))
    slope = np.polyfit(np.log(radii), np.log(var), 1)[0]
    assert -1.3 < slope < -0.7, slope
    # the bias is real at the largest radius: the blurred image differs from the exact one
    # by many standard errors at the peak
    peak = int(np.argmax(exact))
    assert vcm.floor_blurred(scene, 0.16)[peak] < exact[peak] * 0.97
    # and pixel by pixel, at the largest radius, the render follows the blurred image (χ²)
    z = (res.image - pred) / np.maximum(res.image_stderr, 1e-300)
    lit = res.image_stderr > 0
    assert np.sum(z[lit] ** 2) < lit.sum() + 5 * math.sqrt(2 * lit.sum()), np.sum(z[lit] ** 2)


@pytest.mark.slow
def test_vcm_fixes_the_pool():
    """BPT exactly 0 on the caustic pixels under a point light; VCM there within 4σ of the
    round lamp of the same intensity; merging at x_2 carries the caustic."""
    nums = vcm.pool_numbers(quick=True, seed=2, pixels=64)
    d = nums["data"]
    assert d["bpt_caustic_max"] == 0.0
    assert abs(d["z"]) < 4, d
    assert d["vcm_caustic_mean"] > 0.1
    assert d["merge_share_caustic"][2] > 0.999, d
