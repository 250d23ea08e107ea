"""MIS weights: a partition of unity, in [0, 1], and equal to the slow reference.

For random paths sampled in every built-in scene (and the reference scenes), for
every heuristic, the fast weights (ratios of recorded pdfs along the path,
kernels/mis.py) must equal the weights computed from scratch from p_s(x̄) for
every technique (flatland.reference.mis) to 1e-9, and sum to 1 over the
techniques that can sample the path.  Two more rooms put emission on every
material kind (diffuse, mirror, dielectric, glossy) beside a point light, seen by a
pinhole and by a thin lens: paths that start on a specular emitter are where the
fast bookkeeping once disagreed with the reference.
"""

import numpy as np
import pytest

from flatland import (Camera, Material, PointLight, Scene, Shape, builtin_names, compile_scene,
                      load_scene)
from flatland.kernels.diagnostics import sample_technique_paths
from flatland.kernels.mis import HEURISTICS, NONE
from flatland.reference.mis import PathPdfs, reference_weights
from flatland.reference import scenes as ref_scenes

SCENES = {name: load_scene(name).with_camera(pixels=8) for name in builtin_names()}
SCENES.update({"point_light_floor": ref_scenes.point_light_floor(), "light_two_walls": ref_scenes.light_two_walls(),
               "mirror_lamp": ref_scenes.mirror_lamp()})


def emitting_materials_room(camera: Camera) -> Scene:
    """A room whose walls, a glass block and a glossy fin all emit, and a point light."""
    mats = {"wall": Material("wall", albedo=0.5, emission=0.4),
            "mirror": Material("mirror", type="mirror", reflectance=0.8, emission=1.0),
            "glass": Material("glass", type="dielectric", ior=1.5, emission=0.7),
            "glossy": Material("glossy", type="glossy", albedo=0.7, exponent=30.0, emission=0.8,
                               emission_side="front")}
    room = Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], closed=True,
                 materials=["wall", "mirror", "glossy", "mirror"], name="room")
    glass = Shape(points=[[0.1, -0.2], [0.5, -0.2], [0.5, 0.2], [0.1, 0.2]], closed=True,
                  materials="glass", name="glass block")
    fin = Shape(points=[[-0.6, 0.5], [-0.2, 0.7]], materials="glossy", name="fin")
    return Scene(camera=camera, materials=mats, shapes=[room, glass, fin],
                 lights=[PointLight(position=(-0.3, 0.1), intensity=0.5)], name="emitting materials")


SCENES["emitting_pinhole"] = emitting_materials_room(
    Camera(position=(-0.6, -0.7), look_at=(0.4, 0.3), fov=100, pixels=8))
SCENES["emitting_thin_lens"] = emitting_materials_room(
    Camera(position=(-0.6, -0.7), look_at=(0.4, 0.3), fov=100, pixels=8, type="thin_lens",
           aperture=0.2, focus_distance=0.9))


# the two slowest scenes run in CI's slow suite; the README's test command keeps the rest
SLOW_SCENES = {"furnace", "furnace_nonconvex"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_SCENES
                                  else n for n in SCENES])
def test_fast_weights_equal_the_slow_reference(name):
    sd = compile_scene(SCENES[name])
    checked = {k: _check_paths(sd, name, k) for k in (1, 2, 3, 5)}
    assert sum(checked.values()) > 100, f"too few paths sampled to test anything: {checked}"


def _check_paths(sd, name, k):
    checked = 0
    for pixel in range(0, sd.cam_pixels, 3):
        paths = {h: sample_technique_paths(sd, k, pixel, 17, 60, code, 2.0) for h, code in HEURISTICS.items()}
        pos, seg, value, _, light, _, _ = paths["balance"]
        for i, s in zip(*np.nonzero(value)):
            path = PathPdfs(sd, pos[i, s], seg[i, s], light[i, s])
            assert path.can_sample(s)
            for h, code in HEURISTICS.items():
                fast, fast_all = paths[h][3][i, s], paths[h][6][i, s]
                ref = reference_weights(sd, pos[i, s], seg[i, s], light[i, s], code, 2.0)
                where = f"{name} k={k} s={s} {h}: path {pos[i, s].tolist()}"
                assert fast == pytest.approx(ref[s], rel=1e-9, abs=1e-12), where
                assert np.allclose(fast_all, ref, rtol=1e-9, atol=1e-12), where
                assert np.all((fast_all >= 0) & (fast_all <= 1 + 1e-12)), where
                if code != NONE:
                    assert fast_all.sum() == pytest.approx(1.0, rel=1e-12), where
                    assert not np.any(fast_all[[not path.can_sample(q) for q in range(k + 2)]]), where
            checked += 1
    return checked
