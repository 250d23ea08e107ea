"""Every technique against deterministic quadrature of the path integral, k = 1 … 3.

The references (flatland.reference.quadrature) integrate the measurement
contribution by nested Gauss–Legendre quadrature with exact visibility, in plain
numpy, sharing no code with the Monte Carlo kernels.  Their own accuracy is
checked against closed forms in test_quadrature.py (error ≲ 1e-10, far below the
Monte Carlo standard errors here).
"""

import pytest

from flatland.reference import scenes
from flatland.reference.quadrature import quadrature_image_with_error
from flatland.integrators.bpt import render_lengths

from stats import assert_techniques_match

CASES = {
    # name: (scene, {k: techniques that cannot sample these particular paths})
    "point light over a floor": (scenes.point_light_floor(), {}),
    "point light, floor, blocker": (scenes.point_light_floor(blocker=True), {}),
    "segment light facing two walls": (scenes.light_two_walls(), {}),
    # lamp → mirror → camera: every connection would touch the mirror; only s = 0 can
    "mirror showing a lamp": (scenes.mirror_lamp(), {2: (1, 2)}),
}


@pytest.mark.parametrize("name", list(CASES))
def test_every_technique_matches_quadrature(name):
    scene, unable = CASES[name]
    results = render_lengths(scene, 1, 3, spp=6000, seed=11)
    for r in results:
        ref, err = quadrature_image_with_error(scene, r.length, unsampleable=False)
        assert err.max() < 1e-6 * max(1.0, abs(ref).max())
        assert_techniques_match(r, ref, name, unable=unable.get(r.length, ()), reference_err=err)
    # the references are not all zero: the test compares something
    assert any(quadrature_image_with_error(scene, k, unsampleable=False)[0].any() for k in (1, 2, 3))
