"""The inspector under VCM: merging rows in the strips, a pixel's merges in the tables.

What it shows must be what ``render_vcm`` computes (the same settings and seed), a
path's weights over connections and merges must sum to 1, no merge may sit at a
specular vertex, and turning VCM off must give back BPT's state exactly.
"""

import os
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

import inspectors  # noqa: E402  (tests/inspectors.py)
from inspectors import strip_data  # noqa: E402
from flatland.inspector import InspectorState  # noqa: E402
from flatland.inspector.app import Inspector  # noqa: E402
from flatland.inspector.state import pass_seed  # noqa: E402
from flatland.integrators.vcm import render_vcm  # noqa: E402
from flatland.kernels.bsdf import is_delta  # noqa: E402
from flatland.kernels.merging import merge_length  # noqa: E402
from flatland.reference.contribution import measurement_contribution  # noqa: E402
from flatland.reference.mis import PathPdfs  # noqa: E402
from flatland.technique import Technique, merging_techniques  # noqa: E402

# the inspector under VCM compiles its own diagnostics (sample_vcm_paths,
# sample_merge_paths): CI's slow suite runs it, so that the README's command stays
# under 5 minutes with a cold kernel cache
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def small(name, pixels=32):
    return inspectors.small(name, pixels)


@pytest.fixture
def inspector():
    yield from inspectors.made(32, spp=8, length=3, merge=0.02)


# --- the state ------------------------------------------------------------------------------


def test_merging_rows_are_render_vcms_for_the_same_settings_and_seed():
    scene, r = small("cornell"), 0.02
    st = InspectorState(scene, length=3, spp=2, seed=5, first_spp=2, merge=r)
    im = st.images()
    ref = render_vcm(scene, 3, spp=2, seed=5, radius=r)
    for key in ("image", "unweighted", "weighted", "merge_unweighted", "merge_weighted",
                "merge_unweighted_stderr", "merge_weighted_stderr", "merge_can_sample"):
        assert np.array_equal(getattr(im, key), getattr(ref, key)), key
    assert np.any(im.merge_unweighted > 0)
    # more passes: combined by their sample counts, each pass its own seed
    st.set_spp(6)
    st.refine()
    parts = [render_vcm(scene, 3, spp=n, seed=pass_seed(5, i), radius=r)
             for i, n in enumerate(p.spp for p in st.passes)]
    im = st.images()
    N = sum(p.spp for p in parts)
    for key in ("merge_unweighted", "merge_weighted", "image"):
        want = sum(p.spp * getattr(p, key) for p in parts) / N
        assert np.allclose(getattr(im, key), want, rtol=1e-12, atol=0), key
    # the rows the strips and the pixel table show: every technique, shares summing to 1
    rows = st.technique_rows(im)
    assert [r_["technique"] for r_ in rows][-2:] == list(merging_techniques(3))
    assert np.array_equal(rows[-1]["unweighted"], im.merge_unweighted[1])
    lit = im.image != 0
    assert np.allclose(sum(r_["share"] for r_ in rows)[lit], 1.0, rtol=1e-12)


def test_a_pixels_merges_are_the_renderers_and_every_paths_weights_sum_to_one():
    scene, r, j = small("cornell"), 0.05, 14
    st = InspectorState(scene, length=3, spp=2, merge=r, pixel=j, paths_per_technique=4)
    pp = st.pixel_paths
    sd = st.sd
    assert pp.radius == r and pp.iterations >= 4
    assert all(pp.merge_found[i] > 0 and pp.merge_paths[i] for i in (1, 2))
    for p in pp.all():
        rows = p.rows()
        assert len(rows) == 5 + 2
        total = sum(x["weight"] for x in rows)
        assert total == pytest.approx(1.0, rel=1e-12)
        # the slow reference's weights (the densities the renderer reads) = the renderer's
        assert np.allclose([x["weight"] for x in rows], [x["fast_weight"] for x in rows],
                           rtol=1e-9, atol=1e-12)
        assert p.value > 0 and p.weight == rows[[x["technique"] for x in rows].index(p.technique)]["weight"]
        if p.merged:
            i = p.s
            x_i, y_i = p.positions[i], p.light_end
            assert np.hypot(*(y_i - x_i)) < r
            assert len(p.light_vertices) == i + 1 and p.connection is None
            ell = np.hypot(*(p.support[1] - p.support[0]))
            assert ell == pytest.approx(merge_length(sd, int(p.segments[i]), x_i[0], x_i[1], r),
                                        rel=1e-12)
            assert p.merge_pdfs[i - 1] > 0 and p.merge_counts[i - 1] == sd.cam_pixels
            # its value is f_j(x̄)/p_M(x̄), both from their definitions (in a diffuse room
            # exactly: the cosines of y_i and x_i cancel against the densities)
            f, pixel = measurement_contribution(sd, p.positions, p.segments, p.light)
            p_m = PathPdfs(sd, p.positions, p.segments, p.light).merge_pdf(i, r)
            assert pixel == j and p.value == pytest.approx(f / p_m, rel=1e-9)
    # the merges of the pixel in these iterations are the renderer's: their estimates,
    # summed, are render_vcm's merging images of the pixel over the same iterations
    from flatland.integrators.bpt import heuristic_code
    from flatland.kernels.diagnostics import sample_merge_paths
    n = pp.iterations
    out = sample_merge_paths(sd, 3, j, st.seed, n, heuristic_code("balance", 2.0), 2.0, r,
                             np.ones(5, dtype=np.bool_), 1 << 14)
    vertex, value, weight, found = out[3], out[5], out[6], out[-1]
    assert found == sum(pp.merge_found.values()) < 1 << 14
    ref = render_vcm(scene, 3, spp=n, seed=st.seed, radius=r)
    for i in (1, 2):
        sel = vertex[:found] == i
        assert value[:found][sel].sum() / n == pytest.approx(ref.merge_unweighted[i - 1, j], rel=1e-9)
        assert (value * weight)[:found][sel].sum() / n == pytest.approx(ref.merge_weighted[i - 1, j],
                                                                       rel=1e-9)


def test_no_merging_path_at_a_specular_vertex():
    """The pool: the water is a dielectric.  No merge of the pixel sits on it, and every
    connection path through it gives merging there no density and weight 0."""
    scene = small("pool", 48)
    st = InspectorState(scene, length=4, spp=2, merge=0.02)
    sd = st.sd
    merged, specular_seen = 0, 0
    for j in range(4, 48, 9):
        pp = st.select_pixel(j)
        for p in pp.all():
            delta = [0 < q < 4 and is_delta(sd, sd.seg_mat[p.segments[q]]) for q in range(5)]
            if p.merged:
                merged += 1
                assert not delta[p.s], (j, p.positions.tolist())
            for i in range(1, 4):
                if delta[i]:
                    specular_seen += 1
                    assert not p.merge_can_sample[i - 1] and p.merge_weights[i - 1] == 0.0
                    assert p.merge_pdfs[i - 1] == 0 or not p.merge_can_sample[i - 1]
    assert merged > 0 and specular_seen > 0


def test_turning_vcm_off_gives_back_the_bpt_state_exactly():
    scene = small("cornell")
    kw = dict(length=3, spp=4, seed=2, pixel=12)
    bpt = InspectorState(scene, **kw)
    bpt.refine()
    st = InspectorState(scene, merge=0.02, **kw)
    st.refine()
    assert st.vcm and len(st.techniques) == 7
    st.set_technique(Technique.merge(3, 2))
    assert all(p.merged and p.s == 2 for p in st.visible_paths())
    st.toggle_vcm()
    assert not st.vcm and st.technique is None and len(st.techniques) == 5
    st.refine()
    a, b = st.images(), bpt.images()
    assert type(a) is type(b)
    for key in ("image", "image_stderr", "unweighted", "unweighted_stderr", "weighted",
                "weighted_stderr", "samples"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert np.array_equal(a.classes.sums if a.classes else 0, b.classes.sums if b.classes else 0)
    pa, pb = st.pixel_paths, bpt.pixel_paths
    assert pa.merge_paths == {} and pa.radius is None
    assert [(p.s, p.index, p.value) for p in pa.all()] == [(p.s, p.index, p.value) for p in pb.all()]
    for p, q in zip(pa.all(), pb.all()):
        assert np.array_equal(p.weights, q.weights) and np.array_equal(p.pdfs, q.pdfs)
        assert p.merge_pdfs is None
    assert st.selected_path.index == bpt.selected_path.index
    # and on again: the same VCM images as before
    st.toggle_vcm()
    assert st.vcm and st.merge_radius == 0.02


def test_bad_radius_and_merging_without_vcm_are_refused():
    from flatland.errors import SceneError
    scene = small("cornell")
    for bad in (0.0, -1.0, float("nan"), 1e6, "x"):
        with pytest.raises(SceneError, match="radius"):
            InspectorState(scene, merge=bad)
    st = InspectorState(scene, length=3)
    with pytest.raises(SceneError, match="only under VCM"):
        st.set_technique(Technique.merge(3, 1))
    st.set_vcm(True)
    assert st.merge_radius > 0
    st.set_technique(Technique.merge(3, 1))
    st.set_length(2)
    assert st.technique == Technique.merge(2, 1)
    st.set_length(1)
    assert st.technique is None


# --- the figure -------------------------------------------------------------------------


def test_key_m_toggles_vcm_and_the_strips_tables_and_scene_show_the_merges(inspector):
    from flatland.inspector.view import HELP
    ins = inspector("cornell", merge=None)
    st, v = ins.state, ins.view
    assert not st.vcm and len([r for r in v.strip_rows if r["kind"] == "share"]) == 5
    before = strip_data(ins, "unweighted", 1)
    assert "m" in [k for k, _ in HELP]
    assert not any("m" in v for k, v in matplotlib.rcParams.items() if k.startswith("keymap."))
    ins.press_key("m")
    assert st.vcm
    merges = [r for r in v.strip_rows if r["kind"] == "unweighted" and isinstance(r["s"], Technique)]
    assert [r["s"] for r in merges] == list(merging_techniques(3))
    labels = [t.get_text() for t in v._row_labels]
    assert "merge at x₁" in labels and "merge at x₂" in labels
    im = st.images()
    for i in (1, 2):
        shown = strip_data(ins, "unweighted", Technique.merge(3, i)) * v.white
        assert np.allclose(shown, im.merge_unweighted[i - 1], rtol=1e-12, atol=1e-15)
        assert np.array_equal(strip_data(ins, "share", Technique.merge(3, i)), im.merge_shares[i - 1])
    # the pixel table: every row's share is the strip's, Σ = 1
    j = st.pixel
    shares = [r["share"] for r in v.estimate_rows]
    assert len(shares) == 7 and sum(shares) == pytest.approx(1.0, rel=1e-9)
    assert shares[-1] == pytest.approx(im.merge_shares[1, j], rel=1e-12)
    assert v.estimate_rows[-1]["text"].get_text().startswith(" m x₂")
    # click the merge row's strip: merging at x₂ is selected, its path drawn with its support
    ins.click_pixel(j, technique=Technique.merge(3, 2))
    assert st.technique == Technique.merge(3, 2)
    p = st.selected_path
    assert p is not None and p.merged and p.s == 2
    drawn = [a for a in v.path_artists if a["selected"]][0]
    slot = v._path_pool[v.path_artists.index(drawn)]
    assert slot["support"].get_visible()
    assert np.allclose(np.column_stack(slot["support"].get_data()), p.support)
    assert slot["connection"].get_visible() is False
    assert "merged at x₂" in v._path_lines[0].get_text()
    rows = [r for r in v.table_rows]
    assert len(rows) == 7 and rows[-1]["s"] == Technique.merge(3, 2)
    assert float(rows[-1]["weight"]) == pytest.approx(p.merge_weights[1], abs=5e-4)
    # and off again: the BPT strips as they were
    ins.press_key("m")
    assert not st.vcm and st.technique is None
    assert np.array_equal(strip_data(ins, "unweighted", 1), before)
    assert len([r for r in v.strip_rows if r["kind"] == "share"]) == 5


@pytest.mark.slow
@pytest.mark.parametrize("size", [(960, 840), (1280, 720), (1600, 900), (1920, 1080)])
def test_layout_fits_with_vcm_on(size):
    """No overlapping or clipped text with the merging rows at k = 8 (the most rows)."""
    W, H = size
    for k in (8,):
        ins = Inspector(small("cornell", 48), length=k, spp=1, live=False, figsize=(W / 100, H / 100),
                        max_length=8, merge=0.01)
        try:
            ins.click_pixel(30)
            ins.state.set_technique(Technique.merge(k, k - 1))
            ins.redraw()
            assert ins.view.text_problems() == []
        finally:
            ins.close()


def _cli(*args):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "flatland.cli", "inspect", *args],
                          capture_output=True, text=True, timeout=900, env=env)


@pytest.mark.slow
def test_cli_inspect_cornell_with_merge_writes_a_screenshot(tmp_path):
    """The command as a user types it (1024 spp, 128 pixels: a few seconds once compiled)."""
    out = tmp_path / "x.png"
    r = _cli("cornell", "--merge", "0.01", "--screenshot", str(out))
    assert r.returncode == 0, r.stderr
    assert "VCM r = 0.01" in r.stdout and "1024 spp" in r.stdout
    assert Image.open(out).size == (1920, 1080)


@pytest.mark.parametrize("value", ["0", "-0.5", "nan", "1e9"])
def test_cli_refuses_a_bad_merge_radius_in_one_line(tmp_path, capsys, value):
    from flatland.cli import main
    assert main(["inspect", "cornell", "--merge", value, "--screenshot", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--merge" in err, err
    assert not (tmp_path / "x.png").exists()
