"""Metropolis light transport (integrators/mlt.py) against exact references.

Both forms — Kelemen et al.'s PSSMLT over every technique of BPT and the multiplexed
form with the technique in the state — must give the furnace's Le·ρ^(k−1) for
k = 1 … 5 and the quadrature references for k ≤ 3, within 4 standard errors of the
independent chains (tests/stats.py, ``assert_chains_match``).  The proposal must keep
its target invariant: on a 1D target the chain's states, started from exact draws,
stay exact draws (χ²).
"""

import numpy as np
import pytest

from flatland import Camera, Material, Scene, Shape, load_scene
from flatland.errors import SceneError
from flatland.integrators.mlt import render_mlt
from flatland.kernels.mlt import metropolis_table
from flatland.reference import scenes
from flatland.reference.furnace import furnace_value
from flatland.reference.quadrature import quadrature_image_with_error
from flatland.testing import chi2_counts

from stats import assert_chains_match

RHO, LE = 0.6, 1.5
FURNACE = Scene(camera=Camera(position=(0.1, -0.3), look_at=(0.4, 1.0), fov=100, pixels=12),
                materials={"furnace": Material("furnace", albedo=RHO, emission=LE)},
                shapes=[Shape(points=[[-1, -1], [1, -1], [1, 1], [-1, 1]], materials="furnace",
                              closed=True, name="room")], name="square")
FORMS = {"pssmlt": False, "multiplexed": True}


@pytest.mark.parametrize("form", list(FORMS))
def test_furnace_every_length(form):
    for k in range(1, 6):
        r = render_mlt(FURNACE, k, mutations=6000, chains=16, bootstrap=2000, seed=k,
                       multiplexed=FORMS[form])
        assert r.found_path and not r.warning and r.lost == 0
        assert 0.0 < r.acceptance <= 1.0
        assert_chains_match(r.chain_images, furnace_value(RHO, LE, k), f"{form} k={k}")


QUADRATURE_CASES = {
    "point light over a floor": scenes.point_light_floor(),
    "point light, floor, blocker": scenes.point_light_floor(blocker=True),
    "segment light facing two walls": scenes.light_two_walls(),
    "mirror showing a lamp": scenes.mirror_lamp(),
}


@pytest.mark.parametrize("form", list(FORMS))
@pytest.mark.parametrize("name", list(QUADRATURE_CASES))
def test_quadrature_references(name, form):
    scene = QUADRATURE_CASES[name]
    compared = 0
    for k in (1, 2, 3):
        ref, err = quadrature_image_with_error(scene, k, unsampleable=False)
        assert err.max() < 1e-6 * max(1.0, abs(ref).max())
        r = render_mlt(scene, k, mutations=6000, chains=16, bootstrap=2000, seed=20 + k,
                       multiplexed=FORMS[form])
        if not ref.any():
            # nothing to find: the bootstrap says so and the image is exactly zero
            assert not r.found_path and r.warning and not r.image.any()
            continue
        compared += 1
        assert_chains_match(r.chain_images, ref, f"{name} {form} k={k}")
    assert compared > 0


def test_multiplexed_technique_share_follows_the_weighted_contributions():
    """The multiplexed chain spends in technique s the fraction b_s / b of the weighted
    contributions, which BPT measures directly (same MIS weights)."""
    from flatland.integrators.bpt import render_techniques
    k = 3
    r = render_mlt(FURNACE, k, mutations=6000, chains=16, bootstrap=2000, seed=5, multiplexed=True)
    b = render_techniques(FURNACE, k, spp=2000, seed=5)
    weighted = b.weighted.mean(axis=1)       # per technique, image mean
    expected = weighted / weighted.sum()
    share = r.technique_share
    assert share.shape == (k + 2,) and abs(share.sum() - 1) < 1e-12
    # shares from 16 chains of 6000 correlated steps: a loose but failing-capable bound
    assert np.abs(share - expected).max() < 0.03, (share, expected)


def test_detailed_balance_on_a_1d_target():
    """Started from exact draws of a piecewise-constant target (with a zero region and a
    spike), 40 steps of the chain's proposal and acceptance leave them exact: χ² of the
    final states of 40 000 independent chains against the target's bin masses."""
    table = np.array([1.0, 3.0, 0.0, 0.5, 8.0, 0.0, 0.0, 2.0, 1.0, 0.2, 4.0, 1.0])
    for p_large in (0.0, 0.3, 1.0):
        final = np.zeros(40_000)
        metropolis_table(table, final.shape[0], 40, p_large, 7, final)
        bins = 96
        counts = np.bincount(np.minimum((final * bins).astype(int), bins - 1), minlength=bins)
        expected = np.repeat(table / table.sum() / (bins // table.size), bins // table.size) * final.shape[0]
        assert counts[expected == 0].sum() == 0, "the chain entered a zero region"
        res = chi2_counts(counts[expected > 0], expected[expected > 0])
        assert res.p_value > 1e-4, f"p_large={p_large}: {res}"


def test_the_balance_test_can_fail():
    """The χ² above has power: chains started uniformly (not from the target) and run for
    one step are told apart from the target."""
    table = np.array([1.0, 3.0, 0.5, 8.0, 2.0, 1.0])
    uniform_start = np.ones(600)          # a fine table whose exact draws are uniform
    final = np.zeros(40_000)
    metropolis_table(uniform_start, final.shape[0], 0, 0.3, 7, final)   # uniform draws
    bins = table.size
    counts = np.bincount(np.minimum((final * bins).astype(int), bins - 1), minlength=bins)
    res = chi2_counts(counts, table / table.sum() * final.shape[0])
    assert res.p_value < 1e-10


def test_same_seed_same_image_whatever_the_threads():
    import numba
    sc = load_scene("cornell").with_camera(pixels=16)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = render_mlt(sc, 3, mutations=800, chains=4, bootstrap=500, seed=3, multiplexed=True)
        numba.set_num_threads(max(2, before))
        b = render_mlt(sc, 3, mutations=800, chains=4, bootstrap=500, seed=3, multiplexed=True)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(a.chain_images, b.chain_images)
    c = render_mlt(sc, 3, mutations=800, chains=4, bootstrap=500, seed=4, multiplexed=True)
    assert not np.array_equal(a.image, c.image)


def caustic_view():
    """The pool under a point light, seen by a pinhole with a 16° field of view that sees
    only the bottom through the water: every path of length 3 or 4 it sees is L D S E or
    L S D S E, which no technique samples (figures/sds.py)."""
    from flatland.figures.sds import with_point_light
    return with_point_light(load_scene("pool")).with_camera(fov=16.0, pixels=16)


@pytest.mark.parametrize("multiplexed", [False, True])
def test_no_seed_path_gives_a_warning_and_a_zero_image(multiplexed):
    """BPT renders the view black at k = 4 (exactly); MLT's bootstrap finds no path and
    says so, instead of returning a black image silently.  At k = 5 (L S D D S E: the
    bottom and a wall can be connected) it finds paths."""
    from flatland.integrators.bpt import render_techniques
    sc = caustic_view()
    assert not render_techniques(sc, 4, spp=64, seed=1).image.any()
    r = render_mlt(sc, 4, mutations=100, chains=2, bootstrap=20_000, seed=1, multiplexed=multiplexed)
    assert not r.found_path
    assert "found a path" in r.warning and "zero" in r.warning
    assert not r.image.any() and not r.stderr.any() and r.acceptance == 0.0
    assert render_mlt(sc, 5, mutations=100, chains=2, bootstrap=2000, seed=1,
                      multiplexed=multiplexed).found_path


@pytest.mark.parametrize("kw, where", [
    (dict(length=0), "length"), (dict(length=2.5), "length"), (dict(mutations=0), "mutations"),
    (dict(chains=1), "chains"), (dict(large_step=1.5), "large-step"),
    (dict(large_step=float("nan")), "large-step"), (dict(seed=-1), "seed"),
    (dict(bootstrap=0), "bootstrap"), (dict(start="middle"), "start"),
])
def test_bad_settings_are_refused_before_any_work(kw, where):
    args = dict(length=2, mutations=10, chains=2)
    args.update(kw)
    with pytest.raises(SceneError) as e:
        render_mlt(FURNACE, **args)
    assert e.value.where == where and "\n" not in str(e.value)


@pytest.mark.slow
@pytest.mark.parametrize("multiplexed", [False, True])
def test_pool_caustic_converges_to_the_bpt_reference(multiplexed):
    """Pool under a small lamp, k = 4: on the caustic pixels (every path L S D S E, which
    only s = 0 samples) MLT's image matches BPT at 40 000 spp, mean within 4σ of both
    errors combined, and no caustic pixel off by more than a Bonferroni-corrected t.

    64 chains, not 16: the caustic has several bright spots, and a chain crosses between
    them only by an accepted large step (~0.1 % of them in the multiplexed form).  With 16
    chains × 60 000 mutations, one spot was visited by 1 chain of 16 — an unbiased but
    very skewed per-pixel estimate whose spread 16 chains do not measure (t = 6.6).
    With 64 chains every spot is visited by several."""
    from scipy import stats as sstats
    from flatland.figures.sds import caustic_pixels
    from flatland.integrators.bpt import render_techniques
    sc = load_scene("pool").with_camera(pixels=32)
    caustic = caustic_pixels(sc)["caustic"]
    assert caustic.sum() >= 4
    ref = render_techniques(sc, 4, spp=40_000, seed=9)
    r = render_mlt(sc, 4, mutations=20_000, chains=64, seed=9, multiplexed=multiplexed)
    assert r.found_path and r.lost == 0
    C = r.chains
    m_chain = r.chain_images[:, caustic].mean(axis=1)
    se_mlt = m_chain.std(ddof=1) / np.sqrt(C)
    se_bpt = np.sqrt((ref.image_stderr[caustic] ** 2).sum()) / caustic.sum()
    z = (m_chain.mean() - ref.image[caustic].mean()) / np.hypot(se_mlt, se_bpt)
    assert abs(z) < 4, (m_chain.mean(), ref.image[caustic].mean(), se_mlt, se_bpt)
    t = np.abs(r.image - ref.image)[caustic] / np.hypot(r.stderr, ref.image_stderr)[caustic]
    p = 2 * sstats.t.sf(t.max(), C - 1) * caustic.sum()
    assert p > 1e-4, (t.max(), p)
    # the caustic is lit: the comparison is not between two zeros
    assert ref.image[caustic].mean() > 10 * se_bpt


def test_a_subnormal_contribution_does_not_overflow_the_image():
    """veach_mis, k = 2, chains started from the first path found: one chain starts on a
    path of subnormal contribution (~1e-310), where 1/C overflows; the deposits form
    value/C ≤ 1 first, so every image stays finite."""
    sc = load_scene("veach_mis").with_camera(pixels=64)
    r = render_mlt(sc, 2, 100, chains=256, bootstrap=300, seed=100, start="first")
    assert np.isfinite(r.chain_images).all()


def test_the_trace_replays_the_chain():
    """Chain 0's trace (the figures draw it): accepted proposals have C > 0 and complete
    paths of k + 1 vertices, the state changes exactly at accepted rows, and the jumps are
    the accepted large steps."""
    from flatland.figures.mlt import chain_states
    k = 3
    sc = load_scene("cornell").with_camera(pixels=16)
    r = render_mlt(sc, k, 400, chains=2, bootstrap=500, seed=2, multiplexed=True, trace=400)
    tr = r.trace
    assert tr.shape[0] == 400 and (tr[tr[:, 4] > 0, 5] > 0).all()
    paths, techs, jumps = chain_states(tr, k)
    first = int(np.flatnonzero(tr[:, 4] > 0)[0])
    assert all(p is None for p in paths[:first])
    assert all(p.shape == (k + 1, 2) and np.isfinite(p).all() for p in paths[first:])
    for m in range(first + 1, 400):
        assert (paths[m] is paths[m - 1]) == (tr[m, 4] == 0)
    assert jumps.sum() == ((tr[:, 3] > 0) & (tr[:, 4] > 0)).sum()
