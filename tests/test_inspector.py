"""The inspector, headless: drive it with synthesized events and check what it draws.

Every interaction goes through the figure's own callbacks (synthesized MouseEvent /
KeyEvent objects, widgets' set_val / set_active), as a user's would.  Timing is
recorded, never asserted beyond loose sanity: speed targets belong in benchmarks.
"""

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

import inspectors  # noqa: E402  (tests/inspectors.py)
from flatland import Camera, Material, PointLight, Scene, Shape, render_techniques  # noqa: E402
from inspectors import strip_data  # noqa: E402
from flatland.inspector import InspectorState  # noqa: E402
from flatland.inspector.state import pass_seed, pass_sizes  # noqa: E402
from flatland.inspector.app import Inspector, screenshot  # noqa: E402
from flatland.kernels.scenedata import POINT_LIGHT, SEGMENT_LIGHT  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TIMINGS = {}


def small(name, pixels=48):
    return inspectors.small(name, pixels)


@pytest.fixture
def inspector():
    yield from inspectors.made(48, spp=16, length=2)


def light_powers(sd):
    """Power of every compiled light: 2π I, or 2 Le length × sides."""
    out = []
    for i, kind in enumerate(sd.light_type):
        if kind == POINT_LIGHT:
            out.append(2 * math.pi * sd.light_value[i])
        else:
            seg = sd.light_seg[i]
            m = sd.seg_mat[seg]
            sides = sd.mat_emit_front[m] + sd.mat_emit_back[m]
            out.append(2 * sd.light_value[i] * sd.seg_len[seg] * sides)
    return np.array(out)


# --- the state on its own -------------------------------------------------------------------


def test_first_pass_is_a_plain_render_and_passes_combine_by_sample_count():
    scene = small("cornell", 32)
    st = InspectorState(scene, length=2, spp=12, seed=3, first_spp=2)
    assert pass_sizes(12, 2, 32) == [2, 2, 4, 4]
    st.step()
    r0 = render_techniques(scene, 2, 2, 3)
    assert np.array_equal(st.images().image, r0.image)
    st.refine()
    assert st.done and st.rendered_spp == 12 and [p.spp for p in st.passes] == [2, 2, 4, 4]
    parts = [render_techniques(scene, 2, n, pass_seed(3, i)) for i, n in enumerate([2, 2, 4, 4])]
    im = st.images()
    want = sum(p.spp * p.unweighted for p in parts) / 12
    want_err = np.sqrt(sum((p.spp * p.unweighted_stderr) ** 2 for p in parts)) / 12
    assert np.allclose(im.unweighted, want, rtol=1e-12, atol=0)
    assert np.allclose(im.unweighted_stderr, want_err, rtol=1e-12, atol=0)
    assert np.array_equal(im.samples, sum(p.samples for p in parts))
    # deterministic from the seed; more spp continues, fewer starts again
    again = InspectorState(scene, length=2, spp=12, seed=3, first_spp=2)
    again.refine()
    assert np.array_equal(again.images().image, im.image)
    st.set_spp(24)
    assert st.rendered_spp == 12 and not st.done
    st.refine()
    assert st.rendered_spp == 24
    st.set_spp(4)
    assert st.rendered_spp == 0


def test_pixel_paths_pdfs_and_weights():
    st = InspectorState(small("thin_lens", 32), length=3, spp=4)
    pp = st.select_pixel(16)
    S = 5
    assert sorted(pp.paths) == list(range(S))
    assert any(pp.paths[s] for s in range(S))
    for p in pp.all():
        assert p.positions.shape == (4, 2) and len(p.pdfs) == S
        assert p.s == 0 or p.t == 0 or len(p.connection) == 2
        assert np.isclose(p.weights.sum(), 1.0)
        assert np.allclose(p.weights, p.fast_weights, rtol=1e-6, atol=1e-9)
        assert p.pdfs[p.s] > 0 and p.value > 0
        assert p.t >= 2 or p.splat_pixel == 16


# --- the figure, driven by events -----------------------------------------------------------


def test_length_changes_the_strips(inspector):
    ins = inspector("cornell", length=2)
    v = ins.view

    def technique_rows():
        return [r["s"] for r in v.strip_rows if r["kind"] == "unweighted"]

    assert technique_rows() == [0, 1, 2, 3]
    before = strip_data(ins, "image")
    ins.set_length(4)                       # the slider, through its callback
    assert ins.state.length == 4
    assert technique_rows() == list(range(6))          # k + 2 techniques
    after = strip_data(ins, "image")
    assert not np.allclose(before, after)
    im = ins.state.images()
    assert np.allclose(after, im.image / v.white)
    for s in range(6):
        if im.can_sample[s]:
            assert np.allclose(strip_data(ins, "unweighted", s), im.unweighted[s] / v.white)
            assert np.allclose(strip_data(ins, "share", s), im.shares[s])
        else:
            assert ("unweighted", s) not in v.strip_values


def test_technique_and_pixel_click_draw_the_paths_and_numbers(inspector):
    ins = inspector("cornell", length=3)
    ins.set_technique(2)
    assert ins.state.technique == 2
    ins.click_pixel(30, technique=2)
    st = ins.state
    assert st.pixel == 30 and st.technique == 2
    paths = st.visible_paths()
    assert paths and all(p.s == 2 for p in paths)
    assert [a["path"] for a in ins.view.path_artists] == paths
    for a in ins.view.path_artists:
        p = a["path"]
        drawn = np.column_stack([np.concatenate([a["light"].get_xdata(), a["camera"].get_xdata()]),
                                 np.concatenate([a["light"].get_ydata(), a["camera"].get_ydata()])])
        assert np.allclose(drawn, p.positions)
        assert np.allclose(np.asarray(a["light"].get_xydata()), p.positions[:2])
        assert np.allclose(np.asarray(a["connection"].get_xydata()), p.positions[1:3])
    assert sum(a["selected"] for a in ins.view.path_artists) == 1
    # the numbers: p_s' for every technique, weights summing to one
    rows = ins.view.table_rows
    p = st.selected_path
    assert [r["s"] for r in rows] == list(range(5))
    for r in rows:
        if p.can_sample[r["s"]]:
            assert r["pdf"] == f"{p.pdfs[r['s']]:.3e}"
    assert abs(sum(float(r["weight"]) for r in rows) - 1) < 5 * 5e-4
    assert np.isclose(p.weights.sum(), 1.0)
    assert "p_s(x̄)" in " ".join(t.get_text() for t in ins.view.path_ax.texts)
    # clicking a technique's strip selects that technique too
    ins.click_pixel(31, technique=1)
    assert st.pixel == 31 and st.technique == 1
    assert "s=1, t=3" in ins.view.title.get_text()
    assert all(a["path"].s == 1 for a in ins.view.path_artists)
    # keys: next path, pixel to the right
    n = len(st.visible_paths())
    ins.press_key("n")
    assert st.path_index == (1 % n if n else 0)
    assert sum(a["selected"] for a in ins.view.path_artists) == (1 if n else 0)
    assert ins.view.path_artists[st.path_index]["selected"]
    ins.press_key("]")
    assert st.pixel == 32


def test_dragging_the_light_moves_it_and_rerenders(inspector):
    ins = inspector("cornell", length=2)
    st = ins.state
    art = ins.view.light_artists[0]
    old_xy = np.asarray(art.get_xydata()).copy()
    old_image = strip_data(ins, "image")
    c0 = np.asarray(st.lights[0].centre)
    to = c0 + np.array([-0.4, -0.3])
    start = time.perf_counter()
    ins.drag_light(0, to, steps=3)
    TIMINGS["drag (3 motions + release)"] = time.perf_counter() - start
    assert np.allclose(st.lights[0].centre, to)
    new_xy = np.asarray(ins.view.light_artists[0].get_xydata())
    assert np.allclose(new_xy, old_xy + (to - c0))
    lights = [i for i, kind in enumerate(st.sd.light_type) if kind == SEGMENT_LIGHT]
    assert np.allclose(st.sd.light_pos[lights[0]], to)
    assert not np.allclose(strip_data(ins, "image"), old_image)
    assert len(ins.drag_render_seconds) == 3       # live=False: every motion renders; the
    #                                                release at the last motion's place does not
    TIMINGS["first re-render during drag"] = max(ins.drag_render_seconds)
    assert all(0 < t < 30 for t in ins.drag_render_seconds)      # sanity, not a speed test
    # the timer's callback refines, pass by pass, to the sample count
    ins.live = True
    ins._kick()
    err0 = st.images().image_stderr.mean()
    while not st.done:
        ins._on_timer()
    ins._on_timer()                                 # done: stops the timer
    assert st.rendered_spp == st.spp == 16
    assert st.images().image_stderr.mean() < err0
        # a press away from every light drags nothing
    ins._event("button_press_event", ins.view.scene_ax, (0.9, -0.9), button=1)
    ins._event("motion_notify_event", ins.view.scene_ax, (0.5, -0.5), button=1)
    ins._event("button_release_event", ins.view.scene_ax, (0.5, -0.5), button=1)
    assert np.allclose(st.lights[0].centre, to)


def test_light_size_keeps_power_and_point_lights_grow(inspector):
    ins = inspector("cornell", length=2)
    st = ins.state
    power = light_powers(st.sd).sum()
    size = st.lights[0].size
    ins.scroll_light(0, 2)
    assert np.isclose(st.lights[0].size, size * 1.25 ** 2)
    assert np.isclose(light_powers(st.sd).sum(), power)
    ins.set_light_size(0.0)                      # the slider's lowest value: a point light
    assert st.lights[0].kind == "point" and st.sd.light_type[0] == POINT_LIGHT
    assert np.isclose(light_powers(st.sd).sum(), power)
    assert len(ins.view.light_artists[0].get_xdata()) == 1
    # a scene with a point light: scrolling up makes it a segment light of equal power
    scene = Scene(camera=Camera(position=(0, -0.8), look_at=(0, 0), fov=60, pixels=32),
                  materials={"wall": Material("wall", albedo=0.6)},
                  shapes=[Shape(points=[(-1, -1), (1, -1), (1, 1), (-1, 1)], materials="wall",
                                closed=True)],
                  lights=[PointLight(position=(0.2, 0.5), intensity=2.0)], name="box")
    ins2 = inspector(scene, length=2)
    st2 = ins2.state
    assert st2.lights[0].kind == "point"
    ins2.scroll_light(0, 1)
    assert st2.lights[0].kind == "segment" and st2.sd.light_type[0] == SEGMENT_LIGHT
    assert np.isclose(light_powers(st2.sd).sum(), 2 * math.pi * 2.0)
    assert np.allclose(st2.lights[0].centre, (0.2, 0.5))


def test_mis_heuristic_changes_the_weights(inspector):
    ins = inspector("cornell", length=3)
    ins.click_pixel(20, technique=2)
    st = ins.state
    balance = [p.weights.copy() for p in st.visible_paths()]
    weight_strip = strip_data(ins, "share", 2)
    ins.set_mis("power")                        # the radio button, through its callback
    assert st.mis == "power"
    power = [p.weights.copy() for p in st.visible_paths()]
    assert balance and len(balance) == len(power)
    assert any(not np.allclose(a, b) for a, b in zip(balance, power))
    for p in st.visible_paths():
        assert np.isclose(p.weights.sum(), 1.0)
        assert np.allclose(p.weights, p.fast_weights, rtol=1e-6, atol=1e-9)
    rows = ins.view.table_rows
    assert abs(sum(float(r["weight"]) for r in rows) - 1) < 5 * 5e-4
    assert not np.allclose(strip_data(ins, "share", 2), weight_strip)
    assert "power heuristic" in " ".join(t.get_text() for t in ins.view.path_ax.texts)


@pytest.mark.slow     # in CI's slow suite: test_cli_screenshot keeps one in the README's command
def test_screenshot_is_a_nonblank_png(tmp_path):
    out = tmp_path / "inspector.png"
    ins = screenshot(small("glossy_plates", 64), out, length=2, spp=8, technique=1)
    ins.close()
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (1080, 1920, 3)
    assert img.std() > 20
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200


def test_cli_screenshot(tmp_path):
    out = tmp_path / "f.png"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "flatland.cli", "inspect", "furnace", "--length", "2",
                        "--spp", "8", "--pixel", "10", "--screenshot", str(out)],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    assert "pixel 10" in r.stdout
    assert Image.open(out).size == (1920, 1080)


def test_cli_rejects_a_screenshot_that_is_not_png(tmp_path, capsys):
    from flatland.cli import main
    assert main(["inspect", "furnace", "--screenshot", str(tmp_path / "f.jpg")]) == 2
    assert "--screenshot" in capsys.readouterr().err


# --- what issue 11 found: panels that agree, keys that do not clash, a layout that fits ------


def test_pixel_shares_sum_to_one_and_each_panel_says_what_it_shows(inspector):
    """The pixel table's column is a technique's share of the pixel (Σ = 1 over s); the
    path table's is one path's weights (Σ = 1 over s'); the per-pixel ratio
    weighted/unweighted, which does not sum to 1, is shown nowhere."""
    ins = inspector("glass_and_mirror" if "glass_and_mirror" in _names() else "cornell",
                    length=3, spp=32)
    st = ins.state
    im = st.images()
    for j in range(0, st.n_pixels, 7):
        ins.click_pixel(j)
        shares = [r["share"] for r in ins.view.estimate_rows]
        if im.image[j] > 0:
            assert abs(sum(shares) - 1) < 1e-9
        assert np.allclose(shares, im.shares[:, j])
    texts = " ".join(t.get_text() for t in ins.view.est_ax.texts)
    assert "share" in texts and "Σ share" in texts
    path_texts = " ".join(t.get_text() for t in ins.view.path_ax.texts)
    assert "one path" in path_texts and "Σ w_s(x̄)" in path_texts
    # the ratio the old w column showed can exceed one in sum: it is not what is shown
    assert np.allclose(im.shares.sum(axis=0)[im.image > 0], 1.0)


def _names():
    from flatland import builtin_names
    return builtin_names()


def test_selected_path_does_not_change_while_refining(inspector):
    ins = inspector("cornell", length=3, spp=64, first_spp=1)
    st = ins.state
    ins.click_pixel(20)
    first = st.selected_path
    seen = []
    while st.step():
        ins.redraw()
        seen.append(st.selected_path)
    assert seen and all(p is first for p in seen)
    assert first.weighted == max(p.weighted for p in st.visible_paths())


def test_clicking_the_combined_strip_selects_every_technique(inspector):
    ins = inspector("cornell", length=3)
    ins.click_pixel(12, technique=2)
    assert ins.state.technique == 2
    ins.click_pixel(13)                           # the combined strip
    assert ins.state.technique is None and ins.state.pixel == 13
    # a technique's label, left of its strips, selects it without moving the pixel
    x, y = ins.strip_point(0, technique=1, row="share")
    bb = ins.view.strip_ax.bbox
    ins._event_px("button_press_event", bb.x0 - 0.5 * ins.view.layout.label_width * bb.width, y,
                  button=1)
    assert ins.state.technique == 1 and ins.state.pixel == 13


def test_pixel_cone_stops_at_the_first_wall():
    scene = small("cornell", 32)
    st = InspectorState(scene, length=2, spp=1)
    lo, hi = scene.bounds()
    for j in (0, 16, 31):
        cone = st.pixel_cone(j)
        assert np.allclose(cone[0], scene.camera.position)
        assert np.all(cone[1:] >= lo - 1e-9) and np.all(cone[1:] <= hi + 1e-9)
    # a wall in front of the camera: every ray of the cone ends on it
    d = np.asarray(scene.camera.direction)
    c = np.asarray(scene.camera.position)
    n = np.array([-d[1], d[0]])
    a, b = c + 0.2 * d - 5 * n, c + 0.2 * d + 5 * n
    blocked = Scene(camera=scene.camera, materials=scene.materials,
                    shapes=list(scene.shapes) + [Shape(points=[a, b], materials="wall"
                                                       if "wall" in scene.materials
                                                       else next(iter(scene.materials)))],
                    lights=scene.lights, name="blocked")
    st2 = InspectorState(blocked, length=2, spp=1)
    cone = st2.pixel_cone(16)
    dist_along = (cone[1:] - c) @ d
    assert np.allclose(dist_along, 0.2, atol=1e-9)


def test_keys_do_not_reach_matplotlib_and_are_all_in_the_help(inspector):
    import matplotlib.pyplot as plt
    from flatland.inspector.view import HELP
    ins = inspector("cornell", length=3)
    assert getattr(ins.fig.canvas.manager, "key_press_handler_id", None) is None
    ax = ins.view.scene_ax
    grid_before = ax.xaxis._major_tick_kw.get("gridOn", False)
    ins.press_key("g")                   # matplotlib's grid key: passed on? it must not be
    assert ax.xaxis._major_tick_kw.get("gridOn", False) == grid_before
    st = ins.state
    n, i0 = len(st.visible_paths()), st.path_index
    assert n > 1
    ins.press_key("p")                   # matplotlib's pan key: here, the previous path
    assert st.path_index == (i0 - 1) % n
    ins.press_key("right")               # matplotlib's forward key: here, the next path
    assert st.path_index == i0
    ins.press_key("2")
    assert st.technique == 2
    ins.press_key("a")
    assert st.technique is None
    ins.press_key("9")                   # no technique 9 at k = 3: nothing happens
    assert st.technique is None
    ins.press_key("e")
    assert ins.view.white is not None
    keys = " ".join(k for k, _ in HELP)
    for k in ("n", "→", "p", "←", "]", "[", "0", "9", "e", "b", "s", "f", "q"):
        assert k in keys
    assert "a: all" in " ".join(w for _, w in HELP)
    assert not ins.mis_radio._useblit     # the busy loop under ipympl
    plt.close("all")


@pytest.mark.parametrize("size", [(960, 840), (1280, 720), (1600, 900), (1920, 1080)])
def test_layout_fits_without_overlap_or_clipping(size):
    """Every text inside the figure and no two overlapping, at the four sizes, k = 1 … 8."""
    from flatland.inspector.layout import compute_layout, overlaps
    W, H = size
    for k in (1, 2, 8):
        L = compute_layout(W, H, 100, k + 2, 10, 5)
        assert overlaps(L) == []
    for k in (1, 8):
        ins = Inspector(small("cornell", 64), length=k, spp=2, live=False, figsize=(W / 100, H / 100),
                        max_length=8)
        try:
            ins.click_pixel(30)
            assert ins.view.text_problems() == []
        finally:
            ins.close()


def test_inspect_returns_the_inspector_without_displaying_it_twice(monkeypatch):
    import flatland
    import matplotlib.pyplot as plt
    shown = []
    monkeypatch.setattr(plt, "show", lambda *a, **k: shown.append(1))
    before = plt.get_fignums()
    ins = flatland.inspect(small("cornell", 32), length=2, spp=2)
    try:
        assert isinstance(ins, Inspector) and ins.state.length == 2
        assert shown == []                         # Agg: nothing to display, nothing shown
        assert "Inspector" in repr(ins)
        with pytest.raises(flatland.SceneError, match="length"):
            flatland.inspect("cornell", length=0)
    finally:
        ins.close()
    assert plt.get_fignums() == before


def teardown_module(module):
    if TIMINGS:
        print("\ninspector timings: " + ", ".join(f"{k} {v:.3f} s" for k, v in TIMINGS.items()))


def test_blitted_updates_show_what_a_full_draw_shows(inspector, tmp_path):
    """Clicks and refinement passes blit only their panels over the cached background; the
    canvas must then look like the figure drawn whole (savefig)."""
    ins = inspector("cornell", length=3, spp=64, first_spp=1)
    assert ins.blit                      # Agg can blit
    ins.live = True
    ins.click_pixel(20)
    ins.press_key("n")
    ins.click_pixel(70, technique=1)
    ins._kick()
    blits = ins.blits
    assert blits >= 2                    # the key and the second click
    for _ in range(3):                   # refinement ticks: header, strips, pixel table only
        ins._on_timer()
    assert ins.blits > blits and ins.state.done
    blitted = np.asarray(ins.fig.canvas.buffer_rgba())[..., :3].astype(int)
    ins.save(tmp_path / "whole.png")
    whole = np.asarray(Image.open(tmp_path / "whole.png").convert("RGB")).astype(int)
    assert blitted.shape == whole.shape
    # glyph edges may land a pixel apart; a stale or misplaced panel differs in whole blocks
    H, W = (s - s % 8 for s in whole.shape[:2])

    def blocks(im):
        return im[:H, :W].reshape(H // 8, 8, W // 8, 8, 3).mean(axis=(1, 3))
    # (and a translucent cone or path drawn over a wall instead of under it, in a few blocks)
    off = (np.abs(blocks(blitted) - blocks(whole)).max(axis=2) > 25).mean()
    assert off < 1e-3, f"{off:.2%} of the 8 × 8 blocks differ"
    # and the saved figure draws the changing panels once, as the screen does (savefig's
    # draw once drew them a second time over themselves: 2.5 % of the pixels here)
    differ = (np.abs(blitted - whole).max(axis=2) > 0).mean()
    assert differ < 1e-3, f"{differ:.3%} of the pixels differ"


@pytest.mark.slow
def test_bench_inspector_runs_and_reports_its_three_targets(tmp_path):
    """``flatland bench --inspector`` runs (so it cannot rot); its numbers are printed, not asserted."""
    out = tmp_path / "b.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-m", "flatland.cli", "bench", "--inspector", "--json", str(out)],
                       capture_output=True, text=True, timeout=1200, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    for what in ("click → paths on screen", "refinement to 1024 spp", "idle"):
        assert what in r.stdout
    assert "machine:" in r.stdout
    import json
    out = json.loads(out.read_text())
    assert out["machine"]["cores"] >= 1
    for mode in ("window", "notebook"):
        res = out["modes"][mode]
        assert res["drag_renders"] == 1             # 8 queued motions, one render: coalesced
        assert res["refine_render_seconds"] > 0
        assert res["refine_on_screen_seconds"] >= res["refine_render_seconds"]
        assert res["refine_with_paths_seconds"] >= res["refine_on_screen_seconds"]
        assert len(res["click_seconds"]) == 5 and all(t > 0 for t in res["click_seconds"])
        assert all(a >= c for a, c in zip(res["click_all_paths_seconds"], res["click_seconds"]))


def test_key_b_lays_the_plane_fluence_under_the_scene_and_takes_it_away(inspector):
    import matplotlib.pyplot as plt
    ins = inspector("cornell", length=2)
    ins.BACKDROP_PATHS = 2000
    ins.press_key("b")
    bd = ins.view.backdrop
    assert bd is not None
    img = np.asarray(bd.get_array())
    assert img.ndim == 3 and img.shape[1] == ins.BACKDROP_CELLS and img.std() > 0
    (x0, x1), (y0, y1) = ins.view.scene_ax.get_xlim(), ins.view.scene_ax.get_ylim()
    assert np.allclose(bd.get_extent(), (x0, x1, y0, y1))
    ins.press_key("b")
    assert ins.view.backdrop is None
    plt.close("all")
