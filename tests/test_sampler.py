"""The low-discrepancy sampler (--sampler sobol): stratified points, unbiased renders
with error bars from replicas, the default sampler untouched."""

import numpy as np
import pytest

from flatland import load_scene
from flatland.errors import SceneError
from flatland.integrators.bpt import render_bpt
from flatland.kernels.sobol import DIMENSIONS, SOBOL_V, owen_sobol
from flatland.reference import scenes as ref_scenes
from flatland.reference.furnace import furnace_value
from flatland.reference.quadrature import quadrature_image_with_error

from stats import assert_image_matches


@pytest.mark.parametrize("seed", [0, 7, 2 ** 31 + 5])
def test_scrambled_sobol_prefixes_are_stratified(seed):
    """Every prefix of 2^m points of a pixel's scrambled sequence: one point in each of
    the 2^m intervals of every dimension, and dimensions 0, 1 a (0, m, 2)-net."""
    for m in (4, 8):
        N = 2 ** m
        U = np.array([[owen_sobol(SOBOL_V, i, d, np.uint64(seed % 2 ** 32), np.uint64((seed * 31 + d) % 2 ** 32))
                       for d in range(DIMENSIONS)] for i in range(N)])
        assert np.all((U >= 0) & (U < 1))
        for d in range(DIMENSIONS):
            assert sorted((U[:, d] * N).astype(int)) == list(range(N)), (m, d)
        for a in range(m + 1):
            cells = np.floor(U[:, 0] * 2 ** a) * 2 ** (m - a) + np.floor(U[:, 1] * 2 ** (m - a))
            assert len(set(cells.astype(int))) == N, (m, a)


def test_sobol_renders_match_the_furnace_and_quadrature():
    """Unbiased (each scrambled point is uniform), with standard errors from 16 replicas."""
    scene = load_scene("furnace").with_camera(pixels=16)
    mat = next(iter(scene.materials.values()))
    b = render_bpt(scene, 1, 3, spp=512, seed=3, sampler="sobol", replicas=16)
    assert b.sampler == "sobol" and b.replicas == 16 and b.spp == 512
    for r in b.lengths:
        assert_image_matches(r.image, r.image_stderr, furnace_value(mat.albedo, mat.emission, r.length),
                             f"furnace sobol k={r.length}", samples=r.samples.max())
        assert r.spp == 512 and r.extra["sampler"] == "sobol"
    scene = ref_scenes.light_two_walls()
    b = render_bpt(scene, 1, 3, spp=1024, seed=4, sampler="sobol", replicas=16)
    for r in b.lengths:
        ref, err = quadrature_image_with_error(scene, r.length, unsampleable=False)
        assert_image_matches(r.image, r.image_stderr, ref, f"two walls sobol k={r.length}", err)
        for s in range(len(r.s)):
            if r.can_sample[s]:
                assert_image_matches(r.unweighted[s], r.unweighted_stderr[s], ref,
                                     f"two walls sobol k={r.length} s={s}", err)


def test_the_default_sampler_is_the_independent_one():
    scene = load_scene("cornell").with_camera(pixels=8)
    a = render_bpt(scene, 1, 3, spp=8, seed=1)
    b = render_bpt(scene, 1, 3, spp=8, seed=1, sampler="independent")
    assert np.array_equal(a.image, b.image) and a.sampler == "independent"


@pytest.mark.parametrize("kw,where", [(dict(sampler="halton"), "sampler"), (dict(sampler="sobol", replicas=1), "replicas"),
                                      (dict(sampler="sobol", spp=4), "spp"),
                                      (dict(sampler="sobol", until="1%"), "sampler")])
def test_bad_sampler_settings(kw, where):
    kw = {"spp": 64, **kw}
    with pytest.raises(SceneError) as e:
        render_bpt(load_scene("furnace"), 1, 2, **kw)
    assert e.value.where == where
