"""Bidirectional path tracing: the MIS-combined image against exact references.

For every heuristic, with sub-path reuse and with independently sampled
techniques: the combined image of each length matches the furnace and the
quadrature references within 4σ, the weighted technique images sum to it, and the
lengths sum to the full image.
"""

import numpy as np
import pytest

from flatland import load_scene
from flatland.reference import scenes as ref_scenes
from flatland.reference.furnace import furnace_value
from flatland.reference.quadrature import quadrature_image_with_error
from flatland.integrators.bpt import render_bpt

from stats import assert_image_matches

HEURISTICS = ["balance", "power", "max", "uniform"]
FURNACES = {name: load_scene(name).with_camera(pixels=16) for name in ("furnace", "furnace_nonconvex")}


def _furnace_ref(scene, k):
    mat = next(iter(scene.materials.values()))
    return furnace_value(mat.albedo, mat.emission, k)


@pytest.mark.parametrize("independent", [False, True], ids=["reuse", "independent"])
@pytest.mark.parametrize("mis", HEURISTICS)
@pytest.mark.parametrize("name", list(FURNACES))
def test_combined_image_matches_the_furnace(name, mis, independent):
    scene = FURNACES[name]
    b = render_bpt(scene, 1, 5, spp=800, seed=21, mis=mis, independent=independent)
    for r in b.lengths:
        where = f"{name} {mis} {'independent' if independent else 'reuse'} k={r.length}"
        assert_image_matches(r.image, r.image_stderr, _furnace_ref(scene, r.length), where,
                             samples=r.samples.max())
        # the weighted technique images add up to the combined image
        assert np.allclose(r.weighted.sum(axis=0), r.image, rtol=1e-12, atol=1e-15)
    total = sum(_furnace_ref(scene, k) for k in range(1, 6))
    assert_image_matches(b.image, b.image_stderr, total, f"{name} {mis} all lengths",
                         samples=b.lengths[0].samples.max())
    assert np.allclose(sum(r.image for r in b.lengths), b.image, rtol=1e-12)


REFERENCE_SCENES = {"point_light_floor": ref_scenes.point_light_floor(blocker=True),
                    "light_two_walls": ref_scenes.light_two_walls(),
                    "mirror_lamp": ref_scenes.mirror_lamp()}


@pytest.mark.parametrize("independent", [False, True], ids=["reuse", "independent"])
@pytest.mark.parametrize("mis", HEURISTICS)
@pytest.mark.parametrize("name", list(REFERENCE_SCENES))
def test_combined_image_matches_quadrature(name, mis, independent):
    scene = REFERENCE_SCENES[name]
    b = render_bpt(scene, 1, 3, spp=3000, seed=5, mis=mis, independent=independent)
    for r in b.lengths:
        ref, err = quadrature_image_with_error(scene, r.length, unsampleable=False)
        assert_image_matches(r.image, r.image_stderr, ref, f"{name} {mis} k={r.length}", err)


def test_balance_heuristic_is_within_veach_bound_of_the_best_technique():
    """Veach (thesis, thm. 9.2): the balance heuristic's variance exceeds that of any
    other combination of the same samples — each single technique included — by at
    most (1/min_s n_s − 1/Σ_s n_s) μ².  In the furnace s = 0 has zero variance (every
    camera path ends on an emitter with throughput ρ^(k−1) exactly), so MIS cannot be
    *less* noisy than it; the bound says how much noisier it may be, and here we
    check it per pixel (with 4σ slack for the variance estimates).
    """
    scene = FURNACES["furnace"]
    spp = 4000
    b = render_bpt(scene, 2, 4, spp=spp, seed=2, mis="balance")
    P = scene.camera.pixels
    for r in b.lengths:
        n = r.samples.astype(float)
        mu = _furnace_ref(scene, r.length)
        # per-pixel variance of one "sample" of the combined estimator, in units of spp
        var_mis = r.image_stderr ** 2 * spp
        var_single = (r.unweighted_stderr ** 2 * n[:, None])[r.can_sample] / (n[r.can_sample, None] / spp)
        best = var_single.min(axis=0)
        n_rel = n[r.can_sample] / spp
        bound = best + (1 / n_rel.min() - 1 / n_rel.sum()) * mu ** 2
        # the variance estimates themselves scatter by ~ sqrt(2/(spp-1)) relative
        slack = 4 * np.sqrt(2 / (spp - 1)) * np.maximum(var_mis, bound)
        assert np.all(var_mis <= bound + slack), (r.length, var_mis, bound)
        # and MIS beats every technique but the zero-variance s = 0 on average
        assert var_mis.mean() < np.sort(var_single.mean(axis=1))[1]


@pytest.mark.parametrize("techniques", ["pt", "lt", lambda k, s: s in (1, k)], ids=["pt", "lt", "s=1,t=1"])
def test_a_subset_of_techniques_is_still_unbiased(techniques):
    """MIS over the enabled techniques only (a path tracer: s ≤ 1) stays unbiased."""
    scene = REFERENCE_SCENES["light_two_walls"]
    b = render_bpt(scene, 1, 3, spp=3000, seed=8, techniques=techniques)
    for r in b.lengths:
        ref, err = quadrature_image_with_error(scene, r.length, unsampleable=False)
        assert_image_matches(r.image, r.image_stderr, ref, f"subset k={r.length}", err)
        # the disabled techniques contribute nothing
        off = ~r.can_sample
        assert not r.weighted[off].any() and not r.unweighted[off].any()
