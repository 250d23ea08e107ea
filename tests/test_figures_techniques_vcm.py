"""The VCM versions of ``flatland techniques`` (``--merge R``): files, and the data behind them.

As in tests/test_figures_techniques.py the pictures are checked only for being there
and not blank; what they claim is checked on the numbers they are drawn from: the
merging rows of the table (every technique's weighted image adds up to the VCM image),
the merging techniques of the all-techniques diagram (weights of the kernels, equal to
the from-scratch reference, summing to 1; none at a specular vertex) and the VCM
weights along the MIS figure's family of paths.
"""

import numpy as np
import pytest
from PIL import Image

from flatland import compile_scene, load_scene
from flatland.figures.techniques import (example_path, merge_geometry, mis_weights_vcm_data,
                                        specular_example, technique_table, vcm_path_numbers,
                                        write_specular_example)
from flatland.kernels.diagnostics import sample_vcm_paths
from flatland.kernels.mis import BALANCE, POWER
from flatland.reference.mis import PathPdfs, reference_vcm_weights
from flatland.integrators.vcm import render_vcm_lengths
from flatland.kernels.technique import DELTA_AT_MERGE_VERTEX
import tomllib

from flatland.scene.file import scene_from_dict
from flatland.technique import Technique

from test_figures_techniques import FIGURES, run

# the VCM technique figures compile the VCM diagnostics (sample_vcm_paths): CI's
# slow suite runs them, so that the README's command stays under 5 minutes with a
# cold kernel cache
pytestmark = pytest.mark.slow

VCM_FIGURES = ("technique_table_vcm.png", "all_techniques_vcm.png", "mis_weights_vcm.png")


@pytest.fixture(scope="module")
def cornell():
    scene = load_scene("cornell")
    return scene, compile_scene(scene)


@pytest.fixture(scope="module")
def cornell_vcm(cornell):
    scene, sd = cornell
    return render_vcm_lengths(scene, 1, 4, spp=8, seed=2, radius=0.01, compiled=sd)


def _not_blank(path):
    img = Image.open(path)
    assert img.width >= 1400 and img.height >= 700, (path.name, img.size)
    grey = np.asarray(img.convert("L"), dtype=float)
    assert grey.std() > 20, f"{path.name} looks blank"
    assert (np.abs(grey - grey[2, 2]) > 30).mean() > 0.03, path.name


@pytest.mark.slow
def test_cli_merge_writes_the_vcm_figures(tmp_path):
    out = tmp_path / "figs"
    r = run("techniques", "cornell", "--length", "4", "--merge", "0.01", "--spp", "8",
            "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "VCM radius 0.01" in r.stdout
    for name in VCM_FIGURES:
        assert (out / name).exists() and str(out / name) in r.stdout, name
        _not_blank(out / name)
    # the BPT figures are not written by a VCM run (one folder can hold both)
    assert not any((out / name).exists() for name in FIGURES)


@pytest.mark.parametrize("value, words", [("0", "positive"),
                                          ("nan", "positive"),
                                          ("50", "exceeds the scene's size")])
def test_cli_refuses_a_bad_radius_in_one_line_before_any_work(tmp_path, value, words):
    out = tmp_path / "figs"
    r = run("techniques", "cornell", "--merge", value, "--out", str(out))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flatland: error: --merge:"), r.stderr
    assert words in lines[0] and "Traceback" not in r.stderr
    assert not out.exists(), "work was done before the radius was refused"


# --- the table's merging rows -----------------------------------------------------------

def test_merging_rows_and_connections_add_up_to_the_vcm_image(cornell_vcm):
    """Per pixel, the weighted connections and merges of a row are its combined image: their
    shares sum to 1 wherever the image is not zero (the table's "carries %" notes add to 100)."""
    checked = 0
    for r in cornell_vcm.lengths:
        k = r.length
        assert list(r.merge_vertex) == list(range(1, k))
        assert r.merge_unweighted.shape == (k - 1, len(r.image))
        total = r.weighted.sum(axis=0) + r.merge_weighted.sum(axis=0)
        assert np.allclose(total, r.image, rtol=1e-9, atol=0.0)
        lit = r.image != 0
        if k >= 2:
            assert lit.mean() > 0.9, k
            shares = r.shares.sum(axis=0) + r.merge_shares.sum(axis=0)
            assert np.allclose(shares[lit], 1.0, rtol=1e-9)
            # every merging technique of the Cornell box (all diffuse) can sample, and carries light
            assert r.merge_can_sample.all()
            assert np.all(r.merge_weighted.sum(axis=1) > 0)
            w = r.merge_weights
            assert np.all((w >= 0) & (w <= 1 + 1e-12))
            checked += int(lit.sum())
    assert checked > 300


def test_table_has_a_merging_row_under_each_length(cornell, cornell_vcm):
    scene, _ = cornell
    img = technique_table(cornell_vcm, scene)
    a = np.asarray(img.convert("RGB"), dtype=int)
    # the merging rows' tint, one band per length k ≥ 2, between the rows of connections
    tint = np.all(a[:, 30] == (241, 238, 230), axis=1)
    bands = np.count_nonzero(np.diff(tint.astype(int)) == 1)
    assert bands == 3
    bpt_like = render_vcm_lengths(scene, 1, 2, spp=2, seed=0, radius=0.01)
    assert technique_table(bpt_like, scene).height < img.height


def test_no_merging_at_specular_vertices_in_a_mirror_room():
    """A room of mirrors lit by a point light: no surface to merge at, every merging cell
    hatched with the technique model's reason, and the merging images exactly zero."""
    scene = scene_from_dict(tomllib.loads("""
name = "mirrors"
[camera]
position = [0.0, -0.8]
look_at = [0.0, 0.0]
fov = 60.0
pixels = 32
[materials.mirror]
type = "mirror"
[[shapes]]
points = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
closed = true
material = "mirror"
[[lights]]
type = "point"
position = [0.0, 0.5]
intensity = 1.0
"""), "mirrors.toml")
    res = render_vcm_lengths(scene, 1, 3, spp=4, seed=0, radius=0.02)
    for r in res.lengths[1:]:
        assert not r.merge_can_sample.any()
        assert np.all(r.merge_obstacle == DELTA_AT_MERGE_VERTEX)
        assert np.all(r.merge_unweighted == 0) and np.all(r.merge_weighted == 0)
        assert r.merge_why_not == [Technique.merge(r.length, i).reason(DELTA_AT_MERGE_VERTEX, scene=True)
                                   for i in range(1, r.length)]
    img = np.asarray(technique_table(res, scene).convert("L"), dtype=int)
    assert img.std() > 10


# --- the all-techniques diagram's merges ------------------------------------------------

def test_example_path_under_vcm_weights_from_the_kernels(cornell):
    scene, sd = cornell
    ex = example_path(scene, 4, seed=1, compiled=sd)
    for heuristic, beta in ((BALANCE, 2.0), (POWER, 2.0)):
        v = vcm_path_numbers(sd, ex, 0.01, 1, heuristic, beta)
        # one MIS over the 6 connections and the 3 merges: Σ w = 1, as the reference has it
        assert v["weights"].shape == (6,) and v["merge_weights"].shape == (3,)
        assert v["weights"].sum() + v["merge_weights"].sum() == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(v["weights"], v["reference_weights"], rtol=1e-9, atol=1e-15)
        assert np.allclose(v["merge_weights"], v["reference_merge_weights"], rtol=1e-9, atol=1e-15)
        assert v["merge_can_sample"].all() and np.all(v["merge_weights"] > 0)
        assert v["weights"][5] == 0                      # t = 0: the pinhole
        # merging takes its share from the connections: each connection's weight drops
        able = ex["can_sample"]
        if heuristic == BALANCE:
            assert np.all(v["weights"][able] < ex["weights"][able])
    # the kernel's support of the diagram: length ℓ_r = 2r away from the segment ends
    assert np.allclose(v["merge_length"], 0.02) and np.allclose(v["eta"], 0.02 * 128)
    for i in range(1, 4):
        geo = merge_geometry(sd, ex["pos"], ex["seg"], i, 0.01)
        a, b = geo["support"]
        assert np.hypot(*(b - a)) == pytest.approx(0.02)
        assert np.hypot(*(geo["y"] - ex["pos"][i])) < 0.01          # y_i within r of x_i


def test_no_merging_at_a_specular_vertex_of_a_path():
    """A pool path L D S E (the bottom, then the water): merging at the water's x₂ is
    refused with the technique model's words, merging at the bottom's x₁ is not; the kernels
    give the specular merge weight 0, and the weights still sum to 1."""
    from flatland.kernels.bsdf import is_delta

    scene = load_scene("pool")
    sd = compile_scene(scene)
    found = 0
    for px in range(0, 128, 3):
        pos, seg, value, light, _, _, all_conn, all_merge, _ = sample_vcm_paths(
            sd, 3, px, 5, 24, BALANCE, 2.0, 0.01, True, np.ones(5, dtype=np.bool_))
        for i, s in zip(*np.nonzero(value)):
            delta = [seg[i, s, q] >= 0 and is_delta(sd, sd.seg_mat[seg[i, s, q]]) for q in (1, 2)]
            if delta != [False, True]:
                continue
            path = PathPdfs(sd, pos[i, s], seg[i, s], light[i, s])
            m1, m2 = Technique.merge(3, 1), Technique.merge(3, 2)
            assert m1.can_sample(path.delta, path.point_light, path.pinhole)
            assert m2.why_not(path.delta, path.point_light, path.pinhole) == \
                "x₂ is specular: no merging there"
            assert all_merge[i, s, 2] == 0
            assert all_conn[i, s].sum() + all_merge[i, s, 1:3].sum() == pytest.approx(1.0)
            found += 1
    assert found >= 3


@pytest.mark.slow
def test_the_pools_caustic_path_merges_at_the_bottom_only(tmp_path):
    """The diagram of the rule: a pool path with specular (water) and smooth (bottom) inner
    vertices; the merges at the water get weight 0 and the technique model's reason, the
    kernels' weights equal the reference's and sum to 1."""
    scene = load_scene("pool")
    sd = compile_scene(scene)
    ex, v = specular_example(scene, 4, 0.01, seed=1, compiled=sd)
    delta = ex["delta"]
    assert delta[1:4].any() and not delta[1:4].all()
    for q, i in enumerate(range(1, 4)):
        reason = Technique.merge(4, i).why_not(delta, False, True)
        assert bool(v["merge_can_sample"][q]) == (not delta[i])
        assert v["merge_why_not"][q] == reason
        if delta[i]:
            assert v["merge_weights"][q] == 0 and reason == f"x{'₀₁₂₃₄'[i]} is specular: no merging there"
    ref_c, ref_m = reference_vcm_weights(sd, ex["pos"], ex["seg"], ex["light"], BALANCE, 2.0,
                                         radius=0.01)
    assert np.allclose(v["weights"], ref_c, rtol=1e-9, atol=1e-15)
    assert np.allclose(v["merge_weights"], ref_m, rtol=1e-9, atol=1e-15)
    assert v["weights"].sum() + v["merge_weights"].sum() == pytest.approx(1.0)
    # a connection that touches the water cannot build it: its weight is 0
    assert np.all(v["weights"][~ex["can_sample"]] == 0)
    p = write_specular_example(scene, 4, tmp_path, 0.01, seed=0)
    assert p.name == "all_techniques_vcm_specular.png"
    _not_blank(p)
    # the Cornell box has no specular surface: no such path
    cornell = load_scene("cornell")
    assert specular_example(cornell, 4, 0.01) is None


# --- slide 16 with merging ----------------------------------------------------------------

def test_mis_figure_with_merging(cornell):
    scene, sd = cornell
    d = mis_weights_vcm_data(scene, 0.01, seed=3, compiled=sd)
    s = d["s"]
    long, short, sweep = d["long"], d["short"], d["sweep"]
    for p in (long, short):
        assert p["vcm_weights"].sum() + p["vcm_merge_weights"].sum() == pytest.approx(1.0)
        # the same paths as the bidirectional figure
        assert p["weights"].sum() == pytest.approx(1.0)
    # the long path was sampled: its weights by the kernels equal the reference's
    assert np.allclose(long["kernel_weights"], long["vcm_weights"], rtol=1e-9, atol=1e-15)
    assert np.allclose(long["kernel_merge_weights"], long["vcm_merge_weights"], rtol=1e-9, atol=1e-15)
    # along the family: Σ w = 1; the connection's weight still falls like the edge ...
    total = sweep["vcm_weights"].sum(axis=1) + sweep["vcm_merge_weights"].sum(axis=1)
    assert np.allclose(total, 1.0)
    r, w = sweep["r"], sweep["vcm_weights"][:, s]
    small = r < 0.01 * r[0]
    assert np.polyfit(np.log(r[small]), np.log(w[small]), 1)[0] == pytest.approx(1.0, abs=0.05)
    assert np.allclose(sweep["vcm_weighted"], w * sweep["unweighted"])
    assert sweep["vcm_weighted"].max() / sweep["vcm_weighted"].min() < 2.0
    # ... while merging keeps a share, as the techniques that sample the edge do: merging at
    # x_i and connection s = i have the pdf ratio η p→(x_i), which the shrinking edge leaves
    # finite (x_2 is sampled from x_1 in both); r ≫ edge: the kernel at x_2 is clipped by the
    # corner, so merging at x_2 loses part of its share
    m = sweep["vcm_merge_weights"]
    wide = r > 20 * d["radius"]
    assert np.all(m[wide] > 0.1) and np.ptp(m[wide, 0]) < 0.05
    assert m[-1, 1] < m[wide, 1].min()
    # more techniques in the balance heuristic's denominator: every connection loses weight
    assert np.all(w <= sweep["weight"] * (1 + 1e-12))
    for p in (long, short):
        assert np.all(p["vcm_weights"] <= p["weights"] * (1 + 1e-12))
    # where merging takes over: as r grows, η = 2r N_L grows and merging's share with it
    rs = d["radius_sweep"]
    share = rs["vcm_merge_weights"].sum(axis=1)
    assert np.all(np.diff(share) > -1e-12)
    assert share[0] < 0.02 and share[-1] > 0.9
    assert np.allclose(rs["vcm_weights"].sum(axis=1) + share, 1.0)
    assert rs["radius"][0] < d["radius"] < rs["radius"][-1]
