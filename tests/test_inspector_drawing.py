"""How the inspector draws: texts from cached glyphs, a click's paths in two batches, a
restarted render drawn by the timer.  Pixels and paths are compared with matplotlib's
own drawing and with the whole search, never timed (speed: ``flatland bench --inspector``).
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from flatland import load_scene  # noqa: E402
from flatland.inspector import InspectorState  # noqa: E402
from flatland.inspector.app import Inspector  # noqa: E402
from flatland.inspector.text import AVAILABLE, CachedText, cache_glyphs  # noqa: E402


def _texts(fig):
    rows = [f"{s:>2} {3 - s:>2} {1.2345e-3 * 7 ** s:9.3e} {0.61 * s:8.1e} {0.25 * s:6.3f}"
            for s in range(5)]
    for i, row in enumerate(rows):
        fig.text(0.0131 + 0.0007 * i, 0.93 - 0.07 * i, row, family="DejaVu Sans Mono",
                 fontsize=9 + 0.37 * i, weight="bold" if i == 2 else "normal", color=(0.2 * i / 1.2, 0.2, 0.5))
    fig.text(0.61, 0.5, "1024 spp in 11 passes, 0.08 s · done", ha="right", va="center")
    fig.text(0.1, 0.3, "one path x̄, by s=2 t=2: Σ w_s(x̄) = 1.000 ≠ —", fontsize=11.3)
    fig.text(0.5, 0.1, "rotated", rotation=30)          # drawn the ordinary way
    fig.text(0.7, 0.1, r"$x_0 \ldots x_{s-1}$")          # math text: the ordinary way too


@pytest.mark.skipif(not AVAILABLE, reason="this matplotlib has no FT2Font._render_glyph")
def test_cached_text_draws_the_pixels_matplotlib_draws():
    plain = plt.figure(figsize=(6, 3), dpi=100)
    _texts(plain)
    plain.canvas.draw()
    want = np.asarray(plain.canvas.buffer_rgba()).astype(int)
    cached = plt.figure(figsize=(6, 3), dpi=100)
    _texts(cached)
    assert cache_glyphs(cached) == 9 and all(type(t) is CachedText for t in cached.texts)
    for _ in range(2):                   # the second draw comes from the caches
        cached.canvas.draw()
        got = np.asarray(cached.canvas.buffer_rgba()).astype(int)
        diff = np.abs(got - want)
        # where two glyphs overlap their coverage is combined once, not blended twice
        assert diff.max() <= 2 and (diff > 0).any(axis=2).sum() <= 20
    assert (want[..., :3] < 128).any(axis=2).sum() > 1000      # there was text to compare
    plt.close(plain)
    plt.close(cached)


@pytest.mark.skipif(not AVAILABLE, reason="this matplotlib has no FT2Font._layout")
@pytest.mark.filterwarnings("ignore:Glyph .* missing from font")   # ℓ: tofu in two fonts
def test_cached_metrics_are_matplotlibs_on_random_strings():
    """A line's (width, height, descent) from the cached layout equal what Agg's
    ``set_text`` measures, to the bit, for random strings of the inspector's characters
    and some it never uses (kerned pairs, ligatures, missing glyphs), fonts, sizes, dpi."""
    import random

    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    from flatland.inspector.text import text_metrics
    rng = random.Random(7)
    alphabet = "0123456789.e+-±·=/ ()[],:;…→←Σσηℓ×√ fiflffi AVTaWJ_pqy"
    fig = plt.figure()
    n = 0
    for dpi in (100, 200, 72.5):
        fig.set_dpi(dpi)
        renderer = fig.canvas.get_renderer()
        for family in ("DejaVu Sans", "DejaVu Sans Mono", "DejaVu Serif"):
            for size in (7.3, 9.5, 12.0, 15.25):
                prop = FontProperties(family=family, size=size, weight=rng.choice(["normal", "bold"]))
                for _ in range(20):
                    s = "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 45)))
                    want = RendererAgg.get_text_width_height_descent(renderer, s, prop, False)
                    assert text_metrics(renderer, s, prop, False) == want, (family, size, dpi, s)
                    n += 1
    plt.close(fig)
    assert n == 3 * 3 * 4 * 20


@pytest.mark.skipif(not AVAILABLE, reason="this matplotlib has no FT2Font._layout")
def test_a_kept_text_layout_follows_every_change_of_the_text():
    """A CachedText's kept layout is the one a plain Text computes, after each change of
    what a layout depends on (string, size, weight, alignment, rotation and its mode,
    spacing, dpi)."""
    fig = plt.figure(figsize=(4, 3), dpi=100)
    plain = fig.text(0.2, 0.5, "1.234e-05 ± 2.1e-06", family="DejaVu Sans Mono")
    cached = fig.text(0.2, 0.5, "1.234e-05 ± 2.1e-06", family="DejaVu Sans Mono")
    assert cache_glyphs(fig) == 2            # both become CachedText: make one plain again
    plain.__class__ = Text
    changes = [dict(text="0.5 · done\nsecond line"), dict(fontsize=13.5), dict(weight="bold"),
               dict(ha="right"), dict(va="top"), dict(rotation=30), dict(rotation_mode="anchor"),
               dict(rotation=0), dict(linespacing=1.7),
               dict(multialignment="center"), dict(text="x̄ ≠ —")]
    for change in changes + [None]:
        if change is None:
            fig.set_dpi(150)
        else:
            plain.set(**change)
            cached.set(**change)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        assert cached.get_window_extent(r).bounds == plain.get_window_extent(r).bounds, change
    plt.close(fig)


def test_the_inspector_draws_its_texts_from_cached_glyphs():
    ins = Inspector(load_scene("cornell").with_camera(pixels=48), length=2, spp=16, live=False)
    try:
        texts = ins.fig.findobj(lambda a: isinstance(a, Text))
        plain = [t for t in texts if type(t) is Text and t.get_text()]
        assert not AVAILABLE or not plain, [t.get_text() for t in plain[:5]]
    finally:
        ins.close()


def test_a_quick_search_shows_the_first_batch_and_ends_with_the_whole_search():
    scene = load_scene("cornell")
    whole = InspectorState(scene, length=3, spp=16)
    quick = InspectorState(scene, length=3, spp=16)
    quick.quick_paths = True
    # a pixel where some technique finds no path in the first batch of pairs
    j = next(j for j in (103, 0, 127, 5) if not (
        quick.select_pixel(j) and quick.pixel_paths_complete))
    first = quick.pixel_paths
    assert not first.complete and first.pairs < quick.max_pairs
    full = whole.select_pixel(j)
    assert full.complete and full.pairs == whole.max_pairs
    done = quick.complete_pixel_paths()
    assert done.complete and done.pairs == full.pairs and done.found == full.found
    for s in full.paths:
        assert [p.index for p in done.paths[s]] == [p.index for p in full.paths[s]]
    # the first batch's paths are the larger batch's first pairs: what it found stays found
    assert all(done.found[s] >= first.found[s] for s in first.found)


def _loop(ins, ticks=200):
    n = 0
    while ins._timer_running and n < ticks:
        ins._on_timer()
        n += 1
    return n


def test_a_restart_is_drawn_by_the_timer_image_first_then_the_paths():
    ins = Inspector(load_scene("cornell").with_camera(pixels=48), length=2, spp=64, live=True,
                    first_spp=1)
    try:
        _loop(ins)
        st = ins.state
        assert st.done and st.has_pixel_paths and not ins._timer_running
        draws = ins.draws
        st.move_light(0, np.asarray(st.lights[0].centre) + [0.05, 0.0])
        ins._touch()
        assert ins.draws == draws and ins._timer_running     # drawn by the timer, not here
        _loop(ins)
        log = [(spp, paths) for t, spp, rev, paths in ins.draw_log if rev == st.revision]
        # the finished image first (a render this short is not drawn half-way), then paths
        assert log[0] == (64, False) and log[-1] == (64, True), log
        assert st.done and st.has_pixel_paths and not ins._timer_running
        # a click draws at once, with its paths
        draws = ins.draws
        ins.click_pixel(10)
        assert ins.draws == draws + 1 and ins.draw_log[-1][3] and st.pixel == 10
    finally:
        ins.close()


def test_a_click_that_needs_the_larger_batch_draws_twice_and_ends_like_the_whole_search():
    scene = load_scene("cornell")
    ins = Inspector(scene, length=3, spp=16, live=True)
    try:
        _loop(ins)
        st = ins.state
        probe = InspectorState(scene, length=3, spp=16)
        probe.quick_paths = True
        j = next(j for j in (103, 0, 127, 5) if not (
            probe.select_pixel(j) and probe.pixel_paths_complete))
        draws = ins.draws
        ins.click_pixel(j)
        assert ins.draws == draws + 1 and not st.pixel_paths_complete
        assert "more sub-path pairs" in ins.view.status.get_text()
        _loop(ins)
        assert st.pixel_paths_complete and ins.draws == draws + 2
        assert "more sub-path pairs" not in ins.view.status.get_text()
        whole = InspectorState(scene, length=3, spp=16).select_pixel(j)
        assert st.pixel_paths.found == whole.found
        assert [p.index for p in st.visible_paths()] == \
            [ps[0].index for s, ps in sorted(whole.paths.items()) if ps]
    finally:
        ins.close()


def test_in_a_notebook_inspect_displays_the_inspector_once(monkeypatch):
    import IPython.display

    import flatland
    from flatland.inspector import app
    shown = []
    monkeypatch.setattr(app, "in_notebook", lambda: True)
    monkeypatch.setattr(IPython.display, "display", lambda obj: shown.append(obj))
    ins = flatland.inspect(load_scene("cornell").with_camera(pixels=32), length=2, spp=2)
    try:
        ins.redraw()                     # drawing again does not display again
        ins.show()
        assert len(shown) == 1 and shown[0] is ins.fig.canvas
    finally:
        ins.close()


def test_the_strip_image_puts_every_pixel_where_matplotlib_does_to_an_edge_row():
    from matplotlib.image import AxesImage

    from flatland.inspector.strip_image import StripImage
    rng = np.random.default_rng(1)
    bands, cols = 7, 50
    data = np.zeros((bands * 10, cols, 4), np.uint8)           # 7 bands of 10 equal rows
    data[..., 3] = 255
    data[..., :3] = np.repeat(rng.integers(0, 255, (bands, cols, 3)), 10, axis=0)
    data[30:40, :, 3] = 0                                       # a transparent gap
    out = []
    for cls in (AxesImage, StripImage):
        fig = plt.figure(figsize=(6.37, 4.13), dpi=100)
        ax = fig.add_axes([0.113, 0.097, 0.71, 0.77])
        ax.set_xlim(0, cols)
        ax.set_ylim(bands + 0.13, -0.07)
        im = cls(ax, interpolation="nearest")
        im.set_data(data)
        im.set_extent((0, cols, bands, 0))
        ax.add_image(im)
        fig.canvas.draw()
        out.append(np.asarray(fig.canvas.buffer_rgba()).astype(int).copy())
        plt.close(fig)
    want, got = out
    differ = (want != got).any(axis=2)
    assert (want[..., :3] != 255).any(axis=2).sum() > 50_000      # the image is there
    # a pixel may differ only where a band's edge landed one row over: it then shows the
    # colour of the pixel above or below it
    ys, xs = np.nonzero(differ)
    for y, x in zip(ys, xs):
        assert any((got[y, x] == want[y + d, x]).all() for d in (-1, 1)), (y, x)
    assert len(set(ys)) <= bands + 1                          # at most one row per edge
