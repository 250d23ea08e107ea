"""The lecture figures of ``flatland techniques``: files, diagrams, and the numbers behind them.

The figures are checked as images only for being there and not blank; what they
claim is checked on the data they are drawn from (mis_weights_data, example_path,
measurement_contribution), against the kernels and against the course's argument:
a short connection edge gets a small MIS weight, and the weight cancels the 1/r of
the geometry term.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw

from flatland import compile_scene, load_scene
from flatland.figures.draw import draw_path, draw_scene, finish
from flatland.figures.techniques import example_path, mis_weights_data, write_technique_figures
from flatland.kernels.bsdf import is_delta
from flatland.kernels.diagnostics import sample_technique_paths
from flatland.kernels.mis import BALANCE
from flatland.reference.contribution import measurement_contribution, path_numbers

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("technique_table.png", "all_techniques.png", "mis_weights.png")


def run(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "flatland.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600, env=env)


@pytest.fixture(scope="module")
def cornell():
    scene = load_scene("cornell")
    return scene, compile_scene(scene)


@pytest.mark.slow   # a subprocess rendering three figures: CI's slow suite
def test_cli_writes_three_sensible_figures(tmp_path):
    out = tmp_path / "figs"
    r = run("techniques", "cornell", "--length", "4", "--out", str(out), "--spp", "32")
    assert r.returncode == 0, r.stderr
    # without --merge: the bidirectional figures only (the VCM ones are *_vcm.png)
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURES)
    for name in FIGURES:
        path = out / name
        assert path.exists(), name
        assert str(path) in r.stdout
        img = Image.open(path)
        assert img.width >= 1400 and img.height >= 700, (name, img.size)
        grey = np.asarray(img.convert("L"), dtype=float)
        assert grey.std() > 20, f"{name} looks blank"
        # drawn, not just text: a good part of the figure is not background
        assert (np.abs(grey - grey[2, 2]) > 30).mean() > 0.03, name
    table = np.asarray(Image.open(out / "technique_table.png").convert("RGB"), dtype=int)
    chroma = table.max(axis=2) - table.min(axis=2)
    assert (chroma > 60).mean() > 0.005, "the weight strips (viridis) are missing"


@pytest.mark.slow   # a subprocess rendering three figures: CI's slow suite
def test_cli_quiet_and_errors(tmp_path):
    r = run("techniques", "cornell", "--length", "2", "--out", str(tmp_path), "--spp", "4",
            "--quiet")
    assert r.returncode == 0 and r.stdout == "", r.stderr
    r = run("techniques", "no_such_scene", "--out", str(tmp_path))
    assert r.returncode == 2 and "cornell" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = run("techniques", "cornell", "--length", "0", "--out", str(tmp_path))
    assert r.returncode == 2 and "--length" in r.stderr and "Traceback" not in r.stderr
    afile = tmp_path / "a_file"
    afile.write_text("")
    r = run("techniques", "cornell", "--out", str(afile), "--spp", "1")
    assert r.returncode == 2 and "Traceback" not in r.stderr


@pytest.mark.slow   # renders the three figures twice: CI's slow suite
def test_figures_are_deterministic(tmp_path, cornell):
    scene, _ = cornell
    a = write_technique_figures(scene, 3, tmp_path / "a", spp=8, seed=5)
    b = write_technique_figures(scene, 3, tmp_path / "b", spp=8, seed=5)
    for pa, pb in zip(a, b):
        assert pa.read_bytes() == pb.read_bytes(), pa.name


# --- draw.py ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["cornell", "pool", "glossy_plates", "thin_lens"])
def test_transform_maps_the_scene_inside_the_image(name):
    scene = load_scene(name)
    W, H = 640, 480
    canvas, tf = draw_scene(scene, size=(W, H))
    assert canvas.size == (W * tf.supersample, H * tf.supersample)
    pts = [p for s in scene.shapes for p in s.points] + [l.position for l in scene.lights]
    pts.append(scene.camera.position)
    xy = tf(np.array(pts))
    assert np.all((xy[:, 0] > 0) & (xy[:, 0] < W) & (xy[:, 1] > 0) & (xy[:, 1] < H))
    assert np.allclose(tf.inverse(xy), pts)
    assert np.allclose(tf.canvas(pts), xy * tf.supersample)
    # y points up in the world and down in the image; the aspect ratio is kept
    a, b = tf(np.array([[0.0, 0.0], [0.0, 1.0]])), tf(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert a[1, 1] < a[0, 1]
    assert abs(a[0, 1] - a[1, 1]) == pytest.approx(b[1, 0] - b[0, 0])
    img = finish(canvas, tf)
    assert img.size == (W, H) and img.mode == "RGB"


def test_draw_path_colours_the_two_sub_paths(cornell):
    scene, _ = cornell
    pts = np.array([[0.0, 0.95], [0.9, 0.2], [-0.5, -1.0], [-0.9, 0.5]])
    for s in range(5):
        canvas, tf = draw_scene(scene, size=(400, 400), supersample=2)
        note = draw_path(ImageDraw.Draw(canvas), tf, pts, s, labels=False, arrows=False)
        assert (note is None) == (1 <= s <= 3)
        a = np.asarray(finish(canvas, tf), dtype=int)
        orange = (np.abs(a - np.array([226, 112, 18])).sum(axis=2) < 40).sum()
        blue = (np.abs(a - np.array([34, 102, 196])).sum(axis=2) < 40).sum()
        assert (orange > 50) == (s >= 1) and (blue > 50) == (s <= 3), (s, orange, blue)
    with pytest.raises(ValueError):
        draw_path(ImageDraw.Draw(canvas), tf, pts, 5)


# --- the numbers ------------------------------------------------------------------------

def test_measurement_contribution_matches_the_kernels(cornell):
    """f_j(x̄) / p_s(x̄) from the definitions equals every technique's sampled estimate."""
    _, sd = cornell
    checked = 0
    for k in (2, 3, 4):
        for pixel in (10, 64, 120):
            pos, seg, val, _, light, splat, _ = sample_technique_paths(sd, k, pixel, 11, 40, BALANCE, 2.0)
            for i, s in zip(*np.nonzero(val)):
                nums = path_numbers(sd, pos[i, s], seg[i, s], light[i, s], BALANCE, 2.0)
                assert nums["unweighted"][s] == pytest.approx(val[i, s], rel=1e-9)
                f, px = measurement_contribution(sd, pos[i, s], seg[i, s], light[i, s])
                assert px == splat[i, s]
                checked += 1
    assert checked > 100


def test_example_path_can_be_built_by_every_connection(cornell):
    scene, sd = cornell
    ex = example_path(scene, 4, seed=1, compiled=sd)
    assert ex is not None and ex["k"] == 4 and ex["f"] > 0
    assert not any(is_delta(sd, sd.seg_mat[ex["seg"][i]]) for i in range(1, 4))
    # cornell: an area light (s = 0 works) and a pinhole (t = 0 does not)
    assert list(ex["can_sample"]) == [True] * 5 + [False]
    assert np.all(ex["weights"][:5] > 0) and ex["weights"][5] == 0
    assert ex["weights"].sum() == pytest.approx(1.0)


def test_short_connections_get_small_weights(cornell):
    scene, sd = cornell
    data = mis_weights_data(scene, seed=3, compiled=sd)
    s = data["s"]
    long, short, sweep = data["long"], data["short"], data["sweep"]
    assert long is not None and short is not None and sweep is not None
    for p in (long, short):
        assert p["k"] == 3 and p["f"] > 0
        assert p["weights"].sum() == pytest.approx(1.0)
        assert p["r"] == pytest.approx(np.hypot(*(p["pos"][s] - p["pos"][s - 1])))
    assert short["r"] < 0.05 * long["r"]
    # the course's point: high weight for the long edge, tiny for the short one ...
    assert long["weights"][s] > 0.4
    assert short["weights"][s] < 0.1 * long["weights"][s]
    # ... because the short edge's estimate alone is large (the 1/r of G) ...
    assert short["unweighted"][s] > 10 * long["unweighted"][s]
    # ... and MIS cancels it: as r → 0, f/p_s ∝ 1/r, w_s ∝ r, w_s f/p_s stays finite
    r, w, u, uw = sweep["r"], sweep["weight"], sweep["unweighted"], sweep["weighted"]
    assert np.all(np.diff(r) < 0)
    small = r < 0.01 * r[0]
    slope_u = np.polyfit(np.log(r[small]), np.log(u[small]), 1)[0]
    slope_w = np.polyfit(np.log(r[small]), np.log(w[small]), 1)[0]
    assert slope_u == pytest.approx(-1.0, abs=0.05)
    assert slope_w == pytest.approx(1.0, abs=0.05)
    assert uw.max() / uw.min() < 2.0
    assert w[-1] < 1e-3
    assert np.allclose(uw, w * u)
