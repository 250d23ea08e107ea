"""Fast checks of the numbers behind figures/sds.py (L S D S E in the pool) and
figures/speed.py (RMSE against time, equal-time PT against BPT): no drawing."""

import math

import numpy as np
import pytest

from flatland.figures import sds
from flatland.figures import speed
from flatland.integrators.bpt import render_techniques


@pytest.fixture(scope="module")
def pool():
    base = sds.pool_scene()
    pl = sds.with_point_light(base)
    return base, pl, sds.caustic_pixels(pl)["caustic"]


def test_point_light_keeps_the_power(pool):
    base, pl, _ = pool
    assert len(pl.lights) == 1 and not any(m.emission > 0 for m in pl.materials.values())
    assert 2 * math.pi * pl.lights[0].intensity == pytest.approx(sds.lamp_power(base))
    for length in (0.2, 0.001):
        assert sds.lamp_power(sds.with_segment_light(base, length)) == pytest.approx(sds.lamp_power(base))


def test_caustic_pixels_see_the_bottom_through_the_water(pool):
    base, pl, mask = pool
    assert mask.sum() >= 20
    # the shipped lamp (finite size) does light them at length 4, through s = 0 ...
    r = render_techniques(base, sds.CAUSTIC_LENGTH, spp=64, seed=3)
    assert r.unweighted[0, mask].mean() > 0
    # ... and nothing else does: every other technique's estimate there is exactly 0
    assert np.all(r.unweighted[1:, mask] == 0)


def test_no_technique_samples_the_caustic_under_a_point_light_and_a_pinhole(pool):
    _, pl, mask = pool
    z = sds.zero_check(pl, spp=64, seed=1, mask=mask, lengths=(4,))
    k4 = z["lengths"][4]
    assert max(k4["max_abs_unweighted"]) == 0.0
    assert max(k4["max_abs_weighted"]) == 0.0
    assert k4["max_abs_image"] == 0.0
    # the flags say why s = 0 and t = 0 are out; the connections are zeroed per path
    assert k4["can_sample"][0] is False and k4["can_sample"][-1] is False
    # the rest of the image is not black: the techniques do work elsewhere
    assert z["result"].image[~mask].mean() > 0


def test_caustic_path_is_l_s_d_s_e(pool):
    _, pl, _ = pool
    p = sds.caustic_path(pl)
    sd = sds.compile_scene(pl)
    kinds = [int(sd.mat_type[sd.seg_mat[s]]) if s >= 0 else -1 for s in p["segments"]]
    assert kinds == [-1, 2, 0, 2, -1]          # light, dielectric, diffuse, dielectric, camera
    assert np.allclose(p["points"][0], pl.lights[0].position)
    assert np.allclose(p["points"][-1], pl.camera.position)


def test_s0_variance_grows_as_the_light_shrinks(pool):
    base, _, mask = pool
    sw = sds.sweep("light", [0.2, 0.0005], spp=[128, 2048], seeds=[1, 2, 3], mask=mask, base=base,
                   check_spp=[16, 64])
    rv, se = np.array(sw["relvar_mean"]), np.array(sw["relvar_se"])
    assert np.all(np.isfinite(rv)) and np.all(np.isfinite(se))
    # the smallest light's relative variance exceeds the largest's by more than 3 of
    # the combined standard errors (over seeds) of the two
    assert rv[1] - rv[0] > 3 * math.hypot(se[0], se[1])
    assert sds.loglog_slope(sw["sizes"], rv)["slope"] < 0
    # and the other techniques stay exactly 0 over the caustic pixels
    assert sw["others_all_zero"]


@pytest.fixture(scope="module")
def small_cornell():
    sc = speed.scene_by_name("cornell").with_camera(pixels=32)
    sd = speed.compile_scene(sc)
    speed.warm_up()
    ref, _ = speed.reference(sc, spp=2048, seed=99, sd=sd)
    return sc, sd, ref


def test_rmse_is_finite_and_falls_with_samples(small_cornell):
    sc, sd, ref = small_cornell
    cfgs = {c["key"]: c for c in speed.configurations(sc, 3)}
    for key in ("full_bpt_balance", "full_pt", "k3_s1"):
        c = speed.convergence(sc, sd, ref, cfgs[key], spps=(4, 16, 64), seed=5, repeats=1)
        assert all(math.isfinite(e) and e > 0 for e in c["rmse"])
        assert c["rmse"][-1] < c["rmse"][0]
        assert all(t > 0 for t in c["seconds"])
        assert c["converges"] and math.isfinite(c["seconds_to_1pct"])


def test_a_technique_that_misses_the_caustic_never_reaches_one_percent(pool):
    base = pool[0].with_camera(pixels=32)
    sd = speed.compile_scene(base)
    ref, _ = speed.reference(base, spp=256, seed=98, sd=sd)
    cfg = next(c for c in speed.configurations(base, 4) if c["key"] == "k4_s2")
    c = speed.convergence(base, sd, ref, cfg, spps=(4, 16, 64), seed=5, repeats=1)
    assert not c["converges"] and c["seconds_to_1pct"] == math.inf


def test_equal_time_pt_spp_is_measured(small_cornell):
    sc, sd, ref = small_cornell
    eq = speed.equal_time(sc, sd, ref, seed=7, repeats=3, probes=(25, 50, 100))
    # the equal-time spp comes from timings: a test may check that it was measured, not
    # its value (speed figures belong in benchmarks; on a loaded machine it varies)
    assert math.isfinite(eq["pt_spp"]) and eq["pt_spp"] >= 1
    assert eq["pt_seconds"] > 0 and eq["bpt_seconds"] > 0
    # matched means CPU times within 5 %; the ratio is what was measured
    assert eq["matched"] == (abs(eq["pt_seconds"] / eq["bpt_seconds"] - 1) <= 0.05)
    assert eq["time_ratio"] == eq["pt_seconds"] / eq["bpt_seconds"]
    assert all(math.isfinite(eq[k]) for k in ("bpt_rmse", "pt_rmse", "bpt_power_rmse"))


def test_no_winner_is_named_when_the_times_were_not_matched():
    eq = dict(bpt_rmse=0.01, pt_rmse=0.03, time_ratio=0.71, matched=False)
    msg, _ = speed.verdict(eq)
    assert msg.startswith("no verdict") and "0.71" in msg and "wins" not in msg
    eq["matched"], eq["time_ratio"] = True, 1.03
    assert speed.verdict(eq)[0].startswith("BPT wins")
    eq["pt_rmse"] = 0.011
    assert speed.verdict(eq)[0].startswith("a draw")
