"""The frames a notebook's inspector sends its page, made quickly.

ipympl's canvas is matplotlib's webagg canvas: every draw or blit ends in a *frame*, a
PNG of the whole figure that is either ``full`` or a ``diff`` (the changed pixels, fully
transparent elsewhere), which the page draws over what it shows.  matplotlib makes it
with Pillow at zlib's default level over every pixel, however few changed: a median
22 ms a frame for the notebook's 960 × 840 px, 87 ms at pixel ratio 2 (a high-density
screen), more than drawing the changed panels takes.  :func:`use_fast_frames` gives one
canvas a frame maker of its own with the same frames (the same pixels, the same modes):
each scanline unfiltered and deflated at zlib level 1, the rows without a change
spliced in already deflated, horizontal bands on several threads.  Measured over a
session of clicks and refinements (2 cores): 7.0 ms and 54 kB a frame against 22 ms and
43 kB; at pixel ratio 2, 19 ms and 158 kB against 87 ms and 106 kB.
"""

from __future__ import annotations

import os
import struct
import sys
import types
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: what a canvas must have for :func:`use_fast_frames` (matplotlib's webagg canvas state)
WEBAGG_STATE = ("get_diff_image", "get_renderer", "set_image_mode", "_png_is_old", "_force_full",
                "_last_buff")


def sends_frames(canvas) -> bool:
    """Whether each draw or blit of ``canvas`` sends a frame of the whole figure (webagg,
    ipympl), whatever the box blitted: then a picture is one blit, not one a panel."""
    from matplotlib.backends.backend_webagg_core import FigureCanvasWebAggCore
    return isinstance(canvas, FigureCanvasWebAggCore)


def _chunk(kind: bytes, data: bytes) -> bytes:
    """A PNG chunk: length, type, data, CRC-32 of type and data (big-endian)."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


#: zlib's header for a 32 KiB window and its fastest levels; (0x78 · 256 + 0x01) % 31 = 0
ZLIB_HEADER = b"\x78\x01"
#: a final, empty deflate block (fixed codes, at once the end of block)
FINAL_BLOCK = b"\x03\x00"
ADLER_BASE = 65521
#: the alpha byte of an RGBA pixel read as one native word
ALPHA = np.uint32(0xFF000000 if sys.byteorder == "little" else 0x000000FF)
_zero_blocks: dict = {}


def _deflated(data, level: int) -> bytes:
    """``data`` as raw deflate blocks that end on a byte and refer to nothing before them
    (a full flush): such pieces, laid end to end, are one deflate stream."""
    c = zlib.compressobj(level, zlib.DEFLATED, -15)
    return c.compress(data) + c.flush(zlib.Z_FULL_FLUSH)


def _deflated_zeros(n: int, level: int) -> bytes:
    """``n`` zero bytes deflated (as :func:`_deflated`), from cached pieces of 2^k zero
    bytes: a frame's unchanged rows cost no compression."""
    out = []
    for k in range(n.bit_length()):
        if n >> k & 1:
            key = (1 << k, level)
            if key not in _zero_blocks:
                _zero_blocks[key] = _deflated(bytes(1 << k), level)
            out.append(_zero_blocks[key])
    return b"".join(out)


def _adler_join(a1: int, a2: int, n2: int) -> int:
    """Adler-32 of X then Y from those of X and of Y (n2 bytes), as zlib's adler32_combine:
    A = A1 + A2 − 1, B = B1 + B2 + n2 (A1 − 1), mod 65521."""
    A1, B1, A2, B2 = a1 & 0xFFFF, a1 >> 16, a2 & 0xFFFF, a2 >> 16
    return ((B1 + B2 + n2 * (A1 - 1)) % ADLER_BASE) << 16 | (A1 + A2 - 1) % ADLER_BASE


def _deflated_rows(index, pixels, n_rows: int, W: int, level: int):
    """Rows 0 … n_rows − 1 of an RGBA image as PNG scanlines (filter byte 0), deflated in
    pieces (:func:`_deflated`): (pieces, Adler-32 from 1, bytes).  Only rows ``index``
    (ascending) hold ``pixels``; the others are zero and are spliced in already deflated,
    entering the checksum in closed form (n zero bytes: A stays, B += n·A)."""
    line = 1 + 4 * W
    pieces, adler, at = [], 1, 0
    for start, stop in _runs(index):            # runs of consecutive rows that may be non-zero
        if index[start] > at:                   # the zero rows before them
            n = int(index[start] - at) * line
            pieces.append(_deflated_zeros(n, level))
            adler = _adler_join(adler, (n % ADLER_BASE) << 16 | 1, n)
        scanlines = np.zeros((stop - start, line), np.uint8)
        scanlines[:, 1:] = pixels[start:stop].reshape(stop - start, 4 * W)
        pieces.append(_deflated(scanlines, level))
        adler = zlib.adler32(scanlines, adler)
        at = int(index[stop - 1]) + 1
    if at < n_rows:
        n = (n_rows - at) * line
        pieces.append(_deflated_zeros(n, level))
        adler = _adler_join(adler, (n % ADLER_BASE) << 16 | 1, n)
    return pieces, adler, n_rows * line


def _png(W: int, H: int, bands) -> bytes:
    """The PNG of the bands' deflated rows, top to bottom (as from :func:`_deflated_rows`)."""
    pieces, adler = [ZLIB_HEADER], 1
    for band_pieces, band_adler, nbytes in bands:
        pieces += band_pieces
        adler = _adler_join(adler, band_adler, nbytes)
    pieces += [FINAL_BLOCK, struct.pack(">I", adler)]
    header = struct.pack(">IIBBBBB", W, H, 8, 6, 0, 0, 0)   # depth 8, colour type 6: RGBA
    return (PNG_SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", b"".join(pieces))
            + _chunk(b"IEND", b""))


def encode_png(rgba: np.ndarray, level: int = 1, rows=None) -> bytes:
    """A PNG of an (H, W, 4) uint8 image: 8-bit RGBA, not interlaced, every scanline with
    filter type 0 (none), one IDAT deflated at zlib ``level``.

    ``rows``: (indices, their pixels), the only rows that are not all zero (``rgba`` is
    then only its shape): the zero rows cost no compression."""
    H, W, channels = rgba.shape
    if channels != 4:
        raise ValueError(f"encode_png: an (H, W, 4) RGBA image, got shape {rgba.shape}")
    if rows is None:
        index, pixels = np.arange(H), np.ascontiguousarray(rgba, dtype=np.uint8)
    else:
        index, pixels = np.asarray(rows[0], np.int64), np.asarray(rows[1], np.uint8)
    return _png(W, H, [_deflated_rows(index, pixels, H, W, level)])


def _runs(index):
    """(start, stop) positions in ``index`` of its runs of consecutive values."""
    if len(index) == 0:
        return []
    breaks = np.flatnonzero(np.diff(index) != 1) + 1
    starts = np.concatenate([[0], breaks])
    stops = np.concatenate([breaks, [len(index)]])
    return list(zip(starts.tolist(), stops.tolist()))


#: a frame is made in horizontal bands, one a thread (numpy and zlib let go of the GIL);
#: below BAND_PIXELS pixels, in one
BANDS = max(1, min(4, os.cpu_count() or 1))
BAND_PIXELS = 200_000
_pool = None


def _band(now, last, r0: int, r1: int, full: bool, level: int):
    """Rows r0 … r1 − 1 of a frame: (deflated rows, whether a pixel there is not opaque).
    A diff band keeps the changed pixels only and brings ``last`` up to date there."""
    band = now[r0:r1]
    transparent = bool(((band & ALPHA) != ALPHA).any())
    W = now.shape[1]
    if full:
        rows, pixels = np.arange(r1 - r0), band
    else:
        changed = band != last[r0:r1]
        rows = np.flatnonzero(changed.any(axis=1))
        pixels = np.where(changed[rows], band[rows], 0)
        last[r0 + rows] = band[rows]             # the page will show them
    pixels = np.ascontiguousarray(pixels).view(np.uint8).reshape(len(rows), W, 4)
    return _deflated_rows(rows, pixels, r1 - r0, W, level), transparent


def _frame(now, last, full: bool, level: int = 1):
    """(PNG, whether a pixel is not opaque) of the frame of ``now``: whole, or the pixels
    that differ from ``last`` (which then becomes ``now``)."""
    global _pool
    H, W = now.shape
    n = BANDS if H * W >= BAND_PIXELS and H >= 2 * BANDS else 1
    cuts = [H * i // n for i in range(n + 1)]
    jobs = [(now, last, cuts[i], cuts[i + 1], full, level) for i in range(n)]
    if n == 1:
        done = [_band(*jobs[0])]
    else:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=BANDS, thread_name_prefix="flatland-frames")
        done = list(_pool.map(lambda job: _band(*job), jobs))
    return _png(W, H, [rows for rows, _ in done]), any(t for _, t in done)


def _next_frame(canvas):
    """The canvas's next frame (None if nothing was drawn since the last): full when the
    page asked for one, the size changed or a pixel is not opaque (a diff cannot show
    those), else the pixels that differ from the last frame's, zero elsewhere — only the
    rows with a change are copied and compressed, in bands on several threads."""
    if not canvas._png_is_old:
        return None
    rgba = np.asarray(canvas.get_renderer().buffer_rgba())
    now = rgba.view(np.uint32)[..., 0]       # a pixel a word: one comparison each
    last, full = canvas._last_buff, canvas._force_full
    canvas._force_full = canvas._png_is_old = False
    if not full and now.shape == last.shape and last.dtype == now.dtype:
        png, transparent = _frame(now, last, full=False)
        if not transparent:
            canvas.set_image_mode("diff")
            return png
    canvas.set_image_mode("full")
    canvas._last_buff = now.copy()
    return _frame(now, None, full=True)[0]


def use_fast_frames(canvas) -> bool:
    """Give a webagg canvas :func:`_next_frame` as its frame maker; whether it did (not on
    other canvases, nor on a webagg whose state is not the one this knows)."""
    if not sends_frames(canvas) or not all(hasattr(canvas, name) for name in WEBAGG_STATE):
        return False
    canvas.get_diff_image = types.MethodType(_next_frame, canvas)
    return True
