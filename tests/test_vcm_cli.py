"""The command line of vertex merging: --merge R, --merge-only, --alpha A, its files."""

import numpy as np
import pytest
from PIL import Image

from test_cli import run


def test_merge_render_npz_png_and_printout(tmp_path):
    npz = tmp_path / "v.npz"
    r = run("render", "cornell", "--length", "3", "--spp", "8", "--pixels", "16", "--merge", "0.05",
            "--out", str(npz))
    assert r.returncode == 0, r.stderr
    assert "VCM radius 0.05" in r.stdout and "merge at x₁" in r.stdout and "merge at x₂" in r.stdout
    d = np.load(npz)
    assert list(d["merge_vertex"]) == [1, 2]
    for key in ("merge_unweighted", "merge_unweighted_stderr", "merge_weighted", "merge_weighted_stderr"):
        assert d[key].shape == (2, 16), key
    assert float(d["radius"]) == 0.05 and str(d["estimator"]) == "vcm"
    # the combined image is every weighted connection and merge
    assert np.allclose(d["weighted"].sum(0) + d["merge_weighted"].sum(0), d["image"], rtol=1e-12)
    png = tmp_path / "v.png"
    r = run("render", "cornell", "--length", "3", "--spp", "8", "--pixels", "16", "--merge", "0.05",
            "--merge-only", "--alpha", "0.8", "--out", str(png), "--quiet")
    assert r.returncode == 0, r.stderr
    assert Image.open(png).height > Image.open(png).width / 4
    bpm = tmp_path / "b.npz"
    r = run("render", "cornell", "--length", "3", "--spp", "8", "--pixels", "16", "--merge", "0.05",
            "--merge-only", "--alpha", "0.8", "--out", str(bpm), "--quiet")
    d = np.load(bpm)
    assert str(d["estimator"]) == "bpm" and float(d["radius_final"]) < 0.05
    assert not d["weighted"][1:].any() and d["merge_weighted"].any()


@pytest.mark.parametrize("args,expect", [
    (("--merge", "-1"), "--merge"), (("--merge", "nan"), "--merge"), (("--merge", "0"), "--merge"),
    (("--merge", "1e9"), "--merge"), (("--merge", "0.05", "--alpha", "0"), "--alpha"),
    (("--merge", "0.05", "--alpha", "1.5"), "--alpha"), (("--merge-only",), "--merge-only"),
    (("--alpha", "0.7"), "--alpha")])
def test_bad_merge_flags_are_one_line(args, expect):
    r = run("render", "furnace", "--spp", "1", *args)
    assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
