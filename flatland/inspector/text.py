"""Text that Agg draws from cached glyphs: the inspector's numbers at a fraction of the cost.

matplotlib's Agg renderer (3.11) lays out every string and has FreeType render every
glyph of it at every draw, about 0.1 ms a glyph: the inspector's tables change ~400
glyphs per refinement pass, and drawing them cost ~0.1 s, more than the pass itself.

:class:`CachedText` is a :class:`matplotlib.text.Text` whose Agg drawing keeps

* the layout of each string it drew (its glyphs and their offsets, ``FT2Font._layout``),
  by (string, font properties, dpi);
* the bitmap of each glyph, by (font, size, dpi, glyph, subpixel phase).  Agg places a
  glyph by translating its outline to the pen position in 1/64 px; a translation by
  whole pixels moves the rasterized bitmap by whole pixels, so the bitmap rendered at
  phase (x mod 1, y mod 1) serves every position with that phase.  A table's columns
  sit at fixed positions, so after a few draws every digit at every column is cached;
* the bitmap of each line, by (string, font properties, dpi, phase): the glyphs' put
  together as Agg blends them one over another, coverage 1 − Π(1 − a_i), so that an
  unchanged line costs one ``draw_text_image`` call;
* each text's layout (``Text._get_layout``: its box and its lines' places), by what it
  depends on (the string, font properties, alignment, rotation, line spacing, dpi,
  hinting): a
  table that did not change is placed without being measured again;
* each string's metrics, the (width, height, descent) that ``Text`` lays a line out
  with, from the same layout: FreeType lays a new string out once, not twice (a new
  number costs ~8 µs a character each time).  matplotlib's ``set_text`` makes the width
  the pen's end, x of the last glyph plus its hinted advance, and the height and
  descent those of the union of the glyphs' control boxes at their pen positions, in
  1/64 px; ``tests/test_inspector_drawing.py`` compares both on random strings.

The pixels are matplotlib's own (the same glyphs at the same places, blended by the
same call, to a rounding of the coverage where two glyphs overlap);
``tests/test_inspector.py`` compares them.
Rotated text, math text, path effects, TeX and other renderers (PDF, SVG, a PNG saved by
another backend) draw the ordinary way; so does everything when this matplotlib lacks
the private glyph calls (then :data:`AVAILABLE` is False).
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from matplotlib import rcParams
from matplotlib.text import Text
from matplotlib.transforms import Bbox

try:
    from matplotlib.backends.backend_agg import RendererAgg, get_hinting_flag
    from matplotlib.ft2font import FT2Font, RenderMode
    AVAILABLE = all(hasattr(FT2Font, n) for n in ("_layout", "_render_glyph", "_set_transform"))
except ImportError:                                   # pragma: no cover (older matplotlib)
    AVAILABLE = False

#: entries kept in each cache before it is emptied (a layout change refills it in a draw)
CACHE_LIMIT = 20_000
LINE_LIMIT = 4_000
_IDENTITY = np.array([[0x10000, 0], [0, 0x10000]])
_layouts: dict = {}
_glyphs: dict = {}
_lines: dict = {}
_text_layouts: dict = {}


def _layout(renderer, s, prop, mtext):
    """The glyphs of ``s``: ((font, glyph index, x, y), …), x and y in pixels from the pen,
    and its metrics (:func:`_metrics`)."""
    features = mtext.get_fontfeatures() if mtext is not None else None
    language = mtext.get_language() if mtext is not None else None
    key = (s, prop, renderer.dpi, None if features is None else tuple(features), language)
    items = _layouts.get(key)
    if items is None:
        font = renderer._prepare_font(prop)
        glyphs = tuple((i.ft_object, i.glyph_index, i.x, i.y) for i in font._layout(
            s, flags=get_hinting_flag(), features=features, language=language))
        items = (glyphs, _metrics(glyphs, prop.get_size_in_points(), renderer.dpi))
        if len(_layouts) >= CACHE_LIMIT:
            _layouts.clear()
        _layouts[key] = items
    return items


def _metrics(glyphs, size, dpi):
    """(width, height, descent) in px of a laid-out string, as ``set_text`` measures it:
    the width is the pen's end (the last glyph's x plus its hinted advance), the height
    and descent those of the union of the glyphs' control boxes, all in 1/64 px."""
    if not glyphs:
        return 0.0, 0.0, 0.0
    flags = get_hinting_flag()
    y0 = y1 = None
    for font, index, x, y in glyphs:
        (_, b0, _, b1), advance = _box(font, size, dpi, index, flags)
        py = round(0x40 * y)
        y0 = b0 + py if y0 is None else min(y0, b0 + py)
        y1 = b1 + py if y1 is None else max(y1, b1 + py)
    end = round(0x40 * glyphs[-1][2]) + advance
    return end / 64.0, (y1 - y0) / 64.0, -y0 / 64.0


def _box(font, size, dpi, index, flags):
    """((x0, y0, x1, y1) control box, hinted advance) of a glyph, in 1/64 px."""
    key = ("box", id(font), size, dpi, index, flags)
    b = _glyphs.get(key)
    if b is None:
        font.set_size(size, dpi)
        g = font.load_glyph(index, flags)
        b = (tuple(g.bbox), g.horiAdvance, font)     # font: keeps id(font)
        if len(_glyphs) >= CACHE_LIMIT:
            _glyphs.clear()
        _glyphs[key] = b
    return b[:2]


def text_metrics(renderer, s, prop, ismath, mtext=None):
    """``RendererAgg.get_text_width_height_descent`` from the cached layout (plain text,
    without font features or a language: Agg measures without them, and matplotlib keeps
    the metrics for every text of the renderer by string and font alone)."""
    if ismath or not s or (mtext is not None and (mtext.get_fontfeatures() or mtext.get_language())):
        return RendererAgg.get_text_width_height_descent(renderer, s, prop, ismath)
    return _layout(renderer, s, prop, mtext)[1]


def _glyph(font, size, dpi, index, fx, fy, flags):
    """(alpha bitmap, left, top) of glyph ``index`` with its pen at (fx, fy) / 64 px."""
    key = (id(font), size, dpi, index, fx, fy)
    g = _glyphs.get(key)
    if g is None:
        font.set_size(size, dpi)
        font._set_transform(_IDENTITY, [fx, fy])
        bitmap = font._render_glyph(index, flags, RenderMode.NORMAL)
        g = (np.array(bitmap.buffer), int(bitmap.left), int(bitmap.top), font)  # font: keeps id(font)
        if len(_glyphs) >= CACHE_LIMIT:
            _glyphs.clear()
        _glyphs[key] = g
    return g


def _line(renderer, s, prop, mtext, fx, fy):
    """(alpha bitmap, left, top) of string ``s`` with its pen at (fx, fy) px (FreeType's y up,
    0 ≤ fx, fy < 1): its glyphs' bitmaps put together as Agg blends them one over another,
    coverage 1 − Π(1 − a_i)."""
    key = (s, prop, renderer.dpi, fx, fy, mtext.get_fontfeatures() if mtext is not None else None,
           mtext.get_language() if mtext is not None else None)
    line = _lines.get(key)
    if line is not None:
        return line
    size, dpi, flags = prop.get_size_in_points(), renderer.dpi, get_hinting_flag()
    placed = []
    for font, index, dx, dy in _layout(renderer, s, prop, mtext)[0]:
        # the pen position in 1/64 px, as RendererAgg computes it
        px, py = round(0x40 * (fx + dx)), round(0x40 * (fy + dy))
        buf, left, top, _ = _glyph(font, size, dpi, index, px & 63, py & 63, flags)
        if buf.size:
            placed.append((buf, left + (px >> 6), top + (py >> 6)))
    if not placed:
        line = (np.zeros((0, 0), np.uint8), 0, 0)
    elif len(placed) == 1:
        line = placed[0]
    else:
        x0 = min(left for _, left, _ in placed)
        x1 = max(left + b.shape[1] for b, left, _ in placed)
        y1 = max(top for _, _, top in placed)
        y0 = min(top - b.shape[0] for b, _, top in placed)
        clear = np.ones((y1 - y0, x1 - x0))          # Π (1 − a_i)
        for b, left, top in placed:
            r, c = y1 - top, left - x0
            clear[r:r + b.shape[0], c:c + b.shape[1]] *= 1 - b / 255.0
        line = (np.round(255 * (1 - clear)).astype(np.uint8), x0, y1)
    if len(_lines) >= LINE_LIMIT:
        _lines.clear()
    _lines[key] = line
    return line


def draw_text(renderer, gc, x, y, s, prop, angle, ismath=False, mtext=None):
    """``RendererAgg.draw_text`` from the caches (unrotated, antialiased, plain text)."""
    if ismath or angle or not gc.get_antialiased():
        return RendererAgg.draw_text(renderer, gc, x, y, s, prop, angle, ismath, mtext)
    H = renderer.height
    up = H - y                                   # FreeType's y is up
    X, Y = math.floor(x), math.floor(up)
    buf, left, top = _line(renderer, s, prop, mtext, x - X, up - Y)
    if buf.size:
        renderer._renderer.draw_text_image(buf, X + left, int(H) - (Y + top) + buf.shape[0], 0, gc)


class CachedText(Text):
    """A Text drawn from cached glyphs on Agg (see the module docstring); else as usual."""

    def _get_layout(self, renderer):
        """``Text._get_layout``, kept by everything it reads (wrapped and TeX texts, and
        other renderers, are laid out afresh)."""
        if not (AVAILABLE and type(renderer) is RendererAgg) or self.get_wrap() \
                or self.get_usetex():
            return super()._get_layout(renderer)
        key = (self.get_text(), self._fontproperties.copy(), self.get_rotation(),
               self.get_rotation_mode(), self._horizontalalignment, self._verticalalignment,
               self._get_multialignment(), self._linespacing, self.get_parse_math(),
               self.get_fontfeatures(), self.get_language(), renderer.dpi,
               self.get_figure(root=True).dpi, get_hinting_flag(),
               rcParams["text.hinting_factor"], rcParams["mathtext.fontset"])
        kept = _text_layouts.get(key)
        if kept is None:
            bbox, info, corner = super()._get_layout(renderer)
            kept = (bbox.bounds, tuple(info), corner)
            if len(_text_layouts) >= LINE_LIMIT:
                _text_layouts.clear()
            _text_layouts[key] = kept
        bounds, info, corner = kept
        return Bbox.from_bounds(*bounds), list(info), corner

    def draw(self, renderer):
        if not (AVAILABLE and type(renderer) is RendererAgg) or self.get_path_effects() \
                or self.get_usetex():
            return super().draw(renderer)
        # for this text only: its lines' metrics and glyphs from the caches
        renderer.draw_text = partial(draw_text, renderer)
        renderer.get_text_width_height_descent = partial(text_metrics, renderer, mtext=self)
        try:
            super().draw(renderer)
        finally:
            del renderer.draw_text
            del renderer.get_text_width_height_descent


def cache_glyphs(fig) -> int:
    """Make every plain Text of ``fig`` (its own, the axes', the widgets', the ticks') a
    :class:`CachedText`; returns how many it changed.  Call again after making texts."""
    if not AVAILABLE:
        return 0
    n = 0
    for t in fig.findobj(lambda a: type(a) is Text):
        t.__class__ = CachedText        # the same object and state, another draw method
        n += 1
    return n
