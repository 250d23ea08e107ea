"""VPL rendering: unclamped, it is the connection technique (s, t = 2) in expectation;
clamped, it only loses energy.

VPL images are correlated across pixels (the same VPLs serve every pixel), so the
standard error of an image mean comes from the spread of independent replicas,
not from per-pixel errors.
"""

import numpy as np
import pytest

from flatland import load_scene
from flatland.reference import scenes as ref_scenes
from flatland.reference.furnace import furnace_value
from flatland.reference.quadrature import quadrature_image_with_error
from flatland.integrators.bpt import render_techniques
from flatland.integrators.vpl import render_vpl

CLAMPS = [np.inf, 3.0, 0.3]


def _z_mean(replicas, ref_mean):
    m = replicas.mean(axis=1)  # per replica, image mean
    return (m.mean() - ref_mean) / (m.std(ddof=1) / np.sqrt(len(m)))


def test_unclamped_vpl_matches_the_furnace():
    scene = load_scene("furnace").with_camera(pixels=12)
    r = render_vpl(scene, 2, 5, n_paths=150, spp=3, seed=4, replicas=24, clamps=CLAMPS)
    for k in range(2, 6):
        z = _z_mean(r.replica_images[:, 0, k], furnace_value(0.5, 1.0, k))
        assert abs(z) < 4, (k, z)


def test_unclamped_vpl_matches_quadrature_and_the_connection_technique():
    scene = ref_scenes.light_two_walls()
    r = render_vpl(scene, 2, 3, n_paths=300, spp=4, seed=9, replicas=24, clamps=CLAMPS)
    for k in (2, 3):
        ref, _ = quadrature_image_with_error(scene, k, unsampleable=False)
        assert abs(_z_mean(r.replica_images[:, 0, k], ref.mean())) < 4
        # the same expectation as technique s = k − 1, t = 2 of the bidirectional engine
        t = render_techniques(scene, k, spp=4000, seed=3)
        s = k - 1
        conn, err = t.unweighted[s].mean(), np.sqrt((t.unweighted_stderr[s] ** 2).sum()) / len(ref)
        vpl = r.replica_images[:, 0, k].mean(axis=1)
        se = np.hypot(err, vpl.std(ddof=1) / np.sqrt(len(vpl)))
        assert abs(vpl.mean() - conn) < 4 * se


def test_clamping_only_removes_energy():
    scene = load_scene("cornell").with_camera(pixels=32)
    r = render_vpl(scene, 2, 4, n_paths=128, spp=2, seed=1, replicas=4, clamps=[np.inf, 10.0, 1.0, 0.1])
    imgs = r.replica_images
    # with the same VPLs, a lower threshold can only lower every pixel of every replica
    assert np.all(np.diff(imgs, axis=1) <= 1e-15)
    assert imgs[:, -1].sum() < imgs[:, 0].sum()
    assert np.all(np.isfinite(imgs))


def test_bad_settings():
    from flatland import SceneError
    scene = load_scene("furnace")
    with pytest.raises(SceneError, match="clamps"):
        render_vpl(scene, clamps=[0.0])
    with pytest.raises(SceneError, match="replicas"):
        render_vpl(scene, replicas=1)
    with pytest.raises(SceneError, match="length"):
        render_vpl(scene, 1, 3)
