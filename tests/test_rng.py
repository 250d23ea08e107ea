"""The random-stream abstraction (kernels/rng.py): SplitMix64 and primary-sample vectors.

A primary-sample vector holding exactly the numbers a SplitMix64 stream would give
must make the walks trace the same sub-paths, bit for bit: the two kinds of stream
differ in where the numbers come from, nothing else.
"""

import numpy as np
import pytest

from flatland import load_scene
from flatland.kernels import rng
from flatland.kernels import subpath as sp
from flatland.scene import compile_scene


def splitmix_numbers(seed, a, b, n):
    state = np.zeros(1, dtype=np.uint64)
    rng.seed_stream(state, seed, a, b)
    return np.array([rng.uniform(state) for _ in range(n)])


def test_primary_vector_is_read_in_order_and_reports_its_end():
    ps = rng.primary_samples([0.25, 0.5, 0.75])
    assert [rng.uniform(ps) for _ in range(3)] == [0.25, 0.5, 0.75]
    assert not rng.exhausted(ps)
    assert rng.uniform(ps) == 0.5          # past the end
    assert rng.exhausted(ps)
    rng.rewind(ps)
    assert not rng.exhausted(ps) and rng.uniform(ps) == 0.25


@pytest.mark.parametrize("name", ["cornell", "pool", "glossy_plates", "thin_lens"])
def test_a_primary_vector_of_splitmix_numbers_replays_the_splitmix_subpaths(name):
    sd = compile_scene(load_scene(name))
    maxv = 6
    for pixel in (0, sd.cam_pixels // 2):
        for sample in range(20):
            # SplitMix64: the camera walk, then the light walk, from separate streams
            cam_state = np.zeros(1, dtype=np.uint64)
            light_state = np.zeros(1, dtype=np.uint64)
            rng.seed_stream(cam_state, 5, pixel, 2 * sample)
            rng.seed_stream(light_state, 5, pixel, 2 * sample + 1)
            Lf, Li, Cf, Ci, lf, li, no_lf, no_li = sp.subpath_buffers(maxv)
            nC = sp.camera_subpath(sd, pixel, cam_state, maxv, Cf, Ci, no_lf, no_li)
            nL = sp.light_subpath(sd, light_state, maxv, Lf, Li, lf, li)
            # the same numbers as primary-sample vectors (more than the walks read)
            cam_ps = rng.primary_samples(splitmix_numbers(5, pixel, 2 * sample, 400))
            light_ps = rng.primary_samples(splitmix_numbers(5, pixel, 2 * sample + 1, 400))
            Lf2, Li2, Cf2, Ci2, lf2, li2, no_lf2, no_li2 = sp.subpath_buffers(maxv)
            nC2 = sp.camera_subpath(sd, pixel, cam_ps, maxv, Cf2, Ci2, no_lf2, no_li2)
            nL2 = sp.light_subpath(sd, light_ps, maxv, Lf2, Li2, lf2, li2)
            assert not rng.exhausted(cam_ps) and not rng.exhausted(light_ps)
            assert (nC, nL) == (nC2, nL2)
            np.testing.assert_array_equal(Cf[:nC], Cf2[:nC])
            np.testing.assert_array_equal(Ci[:nC], Ci2[:nC])
            np.testing.assert_array_equal(Lf[:nL], Lf2[:nL])
            np.testing.assert_array_equal(Li[:nL], Li2[:nL])
            np.testing.assert_array_equal(lf, lf2)


def test_a_walk_that_reads_past_the_vector_is_reported():
    sd = compile_scene(load_scene("cornell"))
    Lf, Li, Cf, Ci, lf, li, no_lf, no_li = sp.subpath_buffers(6)
    ps = rng.primary_samples([0.3, 0.6])      # a light walk needs ≥ 4 numbers
    sp.light_subpath(sd, ps, 6, Lf, Li, lf, li)
    assert rng.exhausted(ps)
