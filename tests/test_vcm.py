"""Vertex merging, VCM and BPM (docs/vertex_merging.md) against exact references.

* The connections of a VCM render are BPT's: the same sub-paths, the same estimates.
* The fast VCM weights (kernels/mis.py, ``vcm_weight``) equal the weights computed from
  scratch, merging pdfs included (flatland.reference.mis), and sum to 1 over the
  connections and merges, for every heuristic, on random paths.
* In the white furnace the unweighted merging images are exactly unbiased for any radius
  (the radiance is uniform along every segment, and the kernel is clipped at corners):
  4σ at a large radius.  VCM and BPM combined images, k = 1 … 5, and against the
  quadrature references (k ≤ 3), match within 4σ plus the bias bound: the bias is
  O(r²) (derived), so at radius r it is at most (r / r₄)² times the bias measured at
  r₄ = 4r (its 4σ included), doubled for safety.
* The bias of merging shrinks as r² (measured: the bias at r and 2r).

Only the first three run in the fast suite (four scenes of the weights); the rest are
``slow``.
"""

import numpy as np
import pytest

from flatland import Camera, Material, Scene, Shape, compile_scene, load_scene
from flatland.integrators.bpt import render_techniques
from flatland.integrators.vcm import radius_schedule, render_vcm, render_vcm_lengths
from flatland.kernels.diagnostics import sample_vcm_paths
from flatland.kernels.mis import HEURISTICS, NONE
from flatland.reference import scenes as ref_scenes
from flatland.reference.furnace import furnace_value
from flatland.reference.mis import PathPdfs, reference_vcm_weights
from flatland.reference.quadrature import quadrature_image_with_error

from stats import Z_MAX, assert_image_matches
from test_mis import SCENES as MIS_SCENES

RHO, LE = 0.6, 1.5
FURNACE = Scene(camera=Camera(position=(0.1, -0.3), look_at=(0.4, 1.0), fov=100, pixels=12),
                materials={"furnace": Material("furnace", albedo=RHO, emission=LE)},
                shapes=[Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], materials="furnace",
                              closed=True, name="room")], name="square")


def test_vcm_connections_are_bpts():
    """Same seed, same sub-paths: every connection's unweighted estimate as in BPT, the
    same values summed in another order (VCM adds its chunks of iterations in chunk order),
    so equal to the rounding of the sums."""
    scene = load_scene("cornell").with_camera(pixels=16)
    v = render_vcm(scene, 3, spp=40, seed=5, radius=0.05)
    b = render_techniques(scene, 3, spp=40, seed=5)
    for s in range(5):
        assert np.allclose(v.unweighted[s], b.unweighted[s], rtol=1e-12, atol=1e-15), s
        assert v.unweighted[s].any() == b.unweighted[s].any(), s
    assert v.merge_unweighted.any() and v.merge_weighted.any()


def test_radius_schedule_is_the_2d_rule():
    r = radius_schedule(0.1, 0.75, 6)
    assert r[0] == 0.1
    for n in range(1, 6):      # r_{n+1} = r_n (n + α)/(n + 1), n = 1, 2, …
        assert r[n] == pytest.approx(r[n - 1] * (n + 0.75) / (n + 1), rel=1e-15)
    assert np.all(radius_schedule(0.1, 1.0, 5) == 0.1)
    assert np.array_equal(radius_schedule(0.1, 0.5, 4, first=3), radius_schedule(0.1, 0.5, 7)[3:])


# every built-in and reference scene, in the slow suite: the comparison compiles the VCM
# diagnostics (sample_vcm_paths), which the README's command leaves out to stay under 5
# minutes cold
WEIGHT_SCENES = [pytest.param(name, marks=pytest.mark.slow)
                 for name in ("cornell", "pool", "mirror_lamp", "emitting_thin_lens", "furnace",
                              "glossy_plates", "thin_lens", "veach_mis", "point_light_floor",
                              "light_two_walls", "emitting_pinhole")]


@pytest.mark.parametrize("name", WEIGHT_SCENES)
def test_fast_vcm_weights_equal_the_slow_reference(name):
    scene = MIS_SCENES[name]
    sd = compile_scene(scene)
    radius = 0.05 * float(sd.scene_size)
    checked = 0
    for k in (2, 3, 4):
        S = k + 2
        for estimator, enabled in (("vcm", np.ones(S, bool)), ("bpm", np.arange(S) == 0)):
            for pixel in range(0, sd.cam_pixels, 3):
                for h, code in HEURISTICS.items():
                    pos, seg, value, light, w_conn, w_merge, all_conn, all_merge, _ = sample_vcm_paths(
                        sd, k, pixel, 23, 30, code, 2.0, radius, True, enabled)
                    for i, s in zip(*np.nonzero(value)):
                        ref_c, ref_m = reference_vcm_weights(sd, pos[i, s], seg[i, s], light[i, s], code,
                                                             2.0, radius, connections=enabled)
                        where = f"{name} k={k} s={s} {estimator} {h}: path {pos[i, s].tolist()}"
                        assert w_conn[i, s] == pytest.approx(ref_c[s] if enabled[s] else 1.0 if code == NONE
                                                             else 0.0, rel=1e-9, abs=1e-12), where
                        if 1 <= s <= k - 1:
                            assert w_merge[i, s] == pytest.approx(ref_m[s - 1], rel=1e-9, abs=1e-12), where
                        if not enabled[s]:
                            continue
                        assert np.allclose(all_conn[i, s], ref_c, rtol=1e-9, atol=1e-12), where
                        assert np.allclose(all_merge[i, s, 1:k], ref_m, rtol=1e-9, atol=1e-12), where
                        if code != NONE:
                            total = all_conn[i, s].sum() + all_merge[i, s, 1:k].sum()
                            assert total == pytest.approx(1.0, rel=1e-12), where
                            path = PathPdfs(sd, pos[i, s], seg[i, s], light[i, s])
                            specular = [j for j in range(1, k) if path.delta[j]]
                            assert not all_merge[i, s, specular].any(), where
                        checked += 1
    assert checked > 50, f"too few paths to test anything: {checked}"


def _bias_allowance(image, stderr, ref, scale):
    """The O(r²) bias bound at radius r from a render at 4r: (|bias| + 4σ) / 16, doubled."""
    P = len(image)
    measured = abs(image.mean() - np.mean(ref)) + Z_MAX * np.sqrt((stderr ** 2).sum()) / P
    return 2.0 * measured * scale ** 2


def _assert_within(image, stderr, ref, allowance, where):
    P = len(image)
    sigma = np.sqrt((stderr ** 2).sum()) / P
    err = abs(image.mean() - np.mean(ref))
    assert err <= Z_MAX * sigma + allowance, \
        f"{where}: mean {image.mean():.6g} vs {np.mean(ref):.6g}: |Δ| = {err:.3g} > 4σ = " \
        f"{Z_MAX * sigma:.3g} + bias bound {allowance:.3g}"


@pytest.mark.slow
@pytest.mark.parametrize("merge_only", [False, True], ids=["vcm", "bpm"])
def test_furnace(merge_only):
    r = 0.02
    small = render_vcm_lengths(FURNACE, 1, 5, spp=2500, seed=3, radius=r, merge_only=merge_only)
    large = render_vcm_lengths(FURNACE, 1, 5, spp=2500, seed=4, radius=4 * r, merge_only=merge_only)
    wide = render_vcm_lengths(FURNACE, 1, 5, spp=1500, seed=5, radius=0.5, merge_only=merge_only)
    for a, b, c in zip(small.lengths, large.lengths, wide.lengths):
        ref = furnace_value(RHO, LE, a.length)
        where = f"furnace {'bpm' if merge_only else 'vcm'} k={a.length}"
        _assert_within(a.image, a.image_stderr, ref,
                       _bias_allowance(b.image, b.image_stderr, ref, 0.25), where)
        # exactly unbiased, however wide the radius (uniform radiance, clipped kernel)
        for i in range(a.length - 1):
            assert_image_matches(c.merge_unweighted[i], c.merge_unweighted_stderr[i], ref,
                                 f"{where} merge at x{i + 1}, r = 0.5")
        if merge_only:
            assert not a.weighted[1:].any()
    assert small.lengths[0].image.any()


QUADRATURE = {"point light over a floor": ref_scenes.point_light_floor(),
              "segment light facing two walls": ref_scenes.light_two_walls()}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(QUADRATURE))
@pytest.mark.parametrize("merge_only", [False, True], ids=["vcm", "bpm"])
def test_quadrature_references(name, merge_only):
    scene = QUADRATURE[name]
    r = 0.01
    small = render_vcm_lengths(scene, 1, 3, spp=4000, seed=11, radius=r, merge_only=merge_only)
    large = render_vcm_lengths(scene, 1, 3, spp=4000, seed=12, radius=4 * r, merge_only=merge_only)
    compared = 0
    for a, b in zip(small.lengths, large.lengths):
        ref, err = quadrature_image_with_error(scene, a.length, unsampleable=False)
        where = f"{name} {'bpm' if merge_only else 'vcm'} k={a.length}"
        _assert_within(a.image, a.image_stderr, ref,
                       _bias_allowance(b.image, b.image_stderr, ref, 0.25), where)
        compared += bool(ref.any())
    assert compared >= 1


@pytest.mark.slow
def test_bias_shrinks_as_r_squared():
    """Merging at x_1 under a point light over a floor (no corner in view): the RMS bias
    of the unweighted merging image against quadrature, at r and 2r, grows by 2^order
    with order 2 (blurring the closed-form radiance of the floor by the box, pixels taken
    as points, gives 1.87 between r = 0.3 and 0.6: the r⁴ term); an O(r) bias would give 1."""
    scene = ref_scenes.point_light_floor(pixels=48)
    ref, _ = quadrature_image_with_error(scene, 2, unsampleable=False)
    bias = {}
    for r, spp in ((0.3, 48000), (0.6, 6000)):   # enough that the noise is well below the bias
        m = render_vcm(scene, 2, spp=spp, seed=21, radius=r, merge_only=True)
        d, e = m.merge_unweighted[0] - ref, m.merge_unweighted_stderr[0]
        b2 = np.mean(d ** 2 - e ** 2)
        bias[r] = np.sqrt(max(b2, 0.0))
        # the noise must not be what is measured
        assert np.mean(e ** 2) < 0.25 * np.mean(d ** 2), (r, np.mean(e ** 2), np.mean(d ** 2))
    order = np.log(bias[0.6] / bias[0.3]) / np.log(2.0)
    assert 1.5 < order < 2.3, f"bias order {order:.2f} (r = 0.3: {bias[0.3]:.3g}, 0.6: {bias[0.6]:.3g})"


def _pool_with(light: str, a=0.01, le=50.0, n=64):
    """The pool with its lamp replaced by a point light of intensity 2a·Le, or by a tiny
    round lamp of radiance Le whose mean width is 2a (a regular n-gon: intensity 2a·Le
    in every direction, to 0.1 %); the figures' scenes (figures/vcm.py)."""
    from flatland.figures import vcm as figures
    R = a * np.pi / (n * np.sin(np.pi / n))   # mean width 2a = perimeter / π
    pool = load_scene("pool")
    if light == "point":
        return figures.point_pool(pool, 2 * a * le)
    lamp = figures.round_lamp(pool, R, le, n)
    assert figures.round_lamp_intensity(R, le, n) == pytest.approx(2 * a * le, rel=1e-12)
    return lamp


@pytest.mark.slow
def test_vcm_finds_the_pools_caustic():
    """Point light and pinhole: BPT is exactly zero where the camera looks through the
    water at the bottom (L S D S E, k = 4); VCM's merging at x₂ finds it, and its total
    over those pixels matches a tiny round lamp of the same intensity rendered by s = 0
    alone (blurring by the radius and by the lamp's size moves light between pixels, but
    keeps the total)."""
    point, lamp = _pool_with("point"), _pool_with("round")
    bpt = render_techniques(point, 4, spp=200, seed=1)
    ref = render_techniques(lamp, 4, spp=30000, seed=2, techniques=lambda k, s: s == 0)
    caustic = (bpt.image == 0) & (ref.image > 0)
    assert caustic.sum() >= 20, caustic.sum()
    assert not bpt.weighted[:, caustic].any()
    vcm = render_vcm(point, 4, spp=3000, seed=3, radius=0.004)
    v, ev = vcm.image[caustic].sum(), np.sqrt((vcm.image_stderr[caustic] ** 2).sum())
    q, eq = ref.image[caustic].sum(), np.sqrt((ref.image_stderr[caustic] ** 2).sum())
    assert abs(v - q) < Z_MAX * np.hypot(ev, eq), f"VCM {v:.4g} ± {ev:.2g}, round lamp {q:.4g} ± {eq:.2g}"
    # the caustic is the merging at the bottom's: x₂
    share = vcm.merge_weighted[1, caustic].sum() / v
    assert share > 0.99, share
