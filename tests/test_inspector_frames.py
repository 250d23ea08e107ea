"""The frames a notebook's inspector sends its page (webagg, as ipympl speaks it).

The page is played by :class:`flatland.bench.browser.WebAggPage`: it answers draw events
and composes the frames as mpl.js does.  What it shows after clicks, keys and a
refinement, blitted panel by panel and sent as diff frames, must be the figure drawn
whole; our frame maker must send the pixels matplotlib's own would.
"""

import io
import struct
import zlib

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from flatland import load_scene  # noqa: E402
from flatland.bench.browser import WebAggPage  # noqa: E402
from flatland.bench.inspector import _loop  # noqa: E402
from flatland.inspector.app import Inspector  # noqa: E402
from flatland.inspector.frames import encode_png, use_fast_frames  # noqa: E402


def _idat(png: bytes) -> bytes:
    """The zlib stream of a PNG's IDAT chunks, their CRCs checked."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    at, data = 8, b""
    while at < len(png):
        n, kind = struct.unpack(">I4s", png[at:at + 8])
        body = png[at + 8:at + 8 + n]
        assert struct.unpack(">I", png[at + 8 + n:at + 12 + n])[0] == zlib.crc32(kind + body)
        if kind == b"IDAT":
            data += body
        at += 12 + n
    return data


def test_encode_png_round_trips_dense_and_with_only_some_rows():
    rng = np.random.default_rng(3)
    for trial in range(40):
        H, W = (int(v) for v in rng.integers(1, 160, 2))
        img = rng.integers(0, 256, (H, W, 4), dtype=np.uint8)
        keep = rng.random(H) < (rng.random() if trial else 0.0)   # trial 0: nothing changed
        img[~keep] = 0
        for rows in (None, (np.flatnonzero(keep), img[keep])):
            png = encode_png(img, rows=rows)
            back = np.asarray(Image.open(io.BytesIO(png)))
            assert back.shape == img.shape and (back == img).all(), (trial, rows is None)
            # zlib checks the spliced stream's Adler-32 (PIL may stop before it)
            raw = zlib.decompress(_idat(png))
            lines = np.frombuffer(raw, np.uint8).reshape(H, 1 + 4 * W)
            assert (lines[:, 0] == 0).all() and (lines[:, 1:].reshape(H, W, 4) == img).all()
    with pytest.raises(ValueError, match="RGBA"):
        encode_png(np.zeros((4, 4, 3), np.uint8))


@pytest.mark.parametrize("bands", [1, 2, 3])
def test_a_frame_in_bands_is_one_png_with_the_right_checksum(bands, monkeypatch):
    """Frames made in 1, 2 or 3 bands (uneven cuts; threads when more than one): the
    spliced stream inflates (zlib checks the joined Adler-32) to the diff's scanlines,
    or the whole."""
    from flatland.inspector import frames
    monkeypatch.setattr(frames, "BANDS", bands)
    rng = np.random.default_rng(5)
    H, W = 421, 700
    assert H * W >= frames.BAND_PIXELS
    before = rng.integers(0, 256, (H, W, 4), dtype=np.uint8)
    before[..., 3] = 255
    after = before.copy()
    for r0, c0 in ((3, 10), (200, 300), (209, 0), (415, 650)):     # boxes, some across bands
        after[r0:r0 + 5, c0:c0 + 50, :3] ^= 0x5A
    last, now = before.view(np.uint32)[..., 0], after.view(np.uint32)[..., 0]
    for full in (False, True):
        mine = last.copy()
        png, transparent = frames._frame(now, mine, full=full)
        assert not transparent
        raw = np.frombuffer(zlib.decompress(_idat(png)), np.uint8).reshape(H, 1 + 4 * W)
        want = after if full else np.where((after != before).any(axis=2)[..., None], after, 0)
        assert (raw[:, 0] == 0).all() and (raw[:, 1:].reshape(H, W, 4) == want).all()
        if not full:
            assert (mine == now).all()        # the last frame is now this one
        assert (np.asarray(Image.open(io.BytesIO(png))) == want).all()


def _drive(fast: bool, compare=None, ratio: int = 1):
    with plt.ioff():    # ratio 2: ipympl on a high-density screen doubles the dpi
        fig = plt.figure(figsize=(6.4, 5.6), dpi=100 * ratio)
    page = WebAggPage(fig)
    ins = Inspector(load_scene("cornell").with_camera(pixels=64), length=3, spp=64, fig=fig,
                    first_spp=1)
    assert ins.blit and ins.fast_frames
    if not fast:                                 # matplotlib's own frame maker
        del fig.canvas.get_diff_image
    if compare is not None:
        fig.canvas.get_diff_image = compare(fig.canvas)
    ins._kick()
    _loop(ins, page)
    ins.click_pixel(20)
    _loop(ins, page)
    ins.press_key("n")
    ins.click_pixel(40, technique=1)
    _loop(ins, page)
    ins.set_technique(None)
    st = ins.state
    st.move_light(0, np.asarray(st.lights[0].centre) + np.array([0.04, 0.0]) * ins.view.size)
    ins._touch()
    _loop(ins, page)
    return ins, page


# the README's test command keeps the first; CI's slow suite runs all three
@pytest.mark.parametrize("fast, ratio", [
    pytest.param(True, 1, id="our frames"),
    pytest.param(False, 1, id="matplotlib's frames", marks=pytest.mark.slow),
    pytest.param(True, 2, id="our frames at pixel ratio 2", marks=pytest.mark.slow)])
def test_the_page_shows_what_a_whole_draw_shows(fast, ratio, tmp_path):
    ins, page = _drive(fast, ratio=ratio)
    try:
        modes = [m for _, m, _ in page.frames]
        assert modes[0] == "full" and modes.count("diff") >= 4, modes
        assert ins.blits >= 4                        # panels were blitted, not drawn whole
        shown = page.shown().astype(int)
        ins.save(tmp_path / "whole.png")
        whole = np.asarray(Image.open(tmp_path / "whole.png").convert("RGB")).astype(int)
        assert shown.shape == whole.shape
        diff = np.abs(shown - whole)
        # as in test_blitted_updates_show_what_a_full_draw_shows: a stale panel differs in blocks
        assert (diff.max(axis=2) > 25).mean() < 1e-3 and diff.mean() < 0.5
    finally:
        ins.close()


def test_our_frames_are_matplotlibs_frames():
    """At every frame of a session, from the same canvas state, both frame makers send
    the same mode and pixels and leave the same last frame behind."""
    from matplotlib.backends.backend_webagg_core import FigureCanvasWebAggCore
    checked = []

    def compare(canvas):
        ours = canvas.get_diff_image

        def both():
            state = (canvas._png_is_old, canvas._force_full, canvas._last_buff.copy(),
                     canvas._current_image_mode)
            theirs = FigureCanvasWebAggCore.get_diff_image(canvas)
            mode, last = canvas._current_image_mode, canvas._last_buff.copy()
            (canvas._png_is_old, canvas._force_full, canvas._last_buff,
             canvas._current_image_mode) = state
            frame = ours()
            assert (frame is None) == (theirs is None)
            if frame is not None:
                a, b = (np.asarray(Image.open(io.BytesIO(f)).convert("RGBA")) for f in (frame, theirs))
                assert canvas._current_image_mode == mode and (a == b).all()
                assert (canvas._last_buff == last).all()
                checked.append(mode)
            return frame
        return both

    ins, page = _drive(True, compare)
    ins.close()
    assert checked.count("full") >= 1 and checked.count("diff") >= 4, checked


def test_fast_frames_only_on_webagg_canvases():
    fig = plt.figure()
    assert not use_fast_frames(fig.canvas)          # Agg: it sends no frames
    plt.close(fig)
