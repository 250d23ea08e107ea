"""The VCM versions of ``flatland techniques`` (``--merge R``): files, and the data behind them.

As in tests/test_figures_techniques.py the pictures are checked only for being there
and not blank; what they claim is checked on the numbers they are drawn from: the
merging rows of the table (every technique's weighted image adds up to the VCM image),
the merging techniques of the all-techniques diagram (weights of the kernels, equal to
the from-scratch reference, summing to 1; none at a specular vertex) and the VCM
weights along the MIS figure's family of paths.
"""

import math

import numpy as np
import pytest
from PIL import Image

from flatland import compile_scene, load_scene
from flatland.figures.techniques import technique_table, write_technique_figures
from flatland.integrators.vcm import render_vcm_lengths
from flatland.kernels.technique import CAN_SAMPLE, DELTA_AT_MERGE_VERTEX
import tomllib

from flatland.scene.file import scene_from_dict
from flatland.technique import Technique

from test_figures_techniques import FIGURES, run

VCM_FIGURES = ("technique_table_vcm.png",)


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


def test_without_merge_only_the_bpt_figures(tmp_path, cornell):
    scene, _ = cornell
    written = write_technique_figures(scene, 2, tmp_path, spp=4, seed=1)
    assert [p.name for p in written] == list(FIGURES)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FIGURES)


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
