"""The page every PNG figure is drawn on: its colours, its font, text, and plots on it.

The figures are Pillow images, some with matplotlib plots pasted in.  They share the
page colour and the ink (:data:`BACKGROUND`, :data:`INK`, :data:`MUTED`, :data:`WARN`),
one font (DejaVu Sans, shipped with matplotlib, so text is anti-aliased everywhere),
wrapped paragraphs, and two ways of making a matplotlib figure: :func:`mpl_figure`
(an off-screen figure on the page colour, turned into an image by :func:`mpl_image`)
and :func:`pyplot_figure` (a pyplot figure on the Agg backend, saved with ``savefig``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image, ImageFont

BACKGROUND = (250, 250, 248)
INK = (30, 30, 30)
MUTED = (120, 120, 120)
#: what cannot be done: an impossible connection, a method that never converges
WARN = (196, 40, 40)


@lru_cache(maxsize=None)
def font(size: int, bold: bool = False) -> ImageFont.FreeTypeFont:
    """DejaVu Sans (shipped with matplotlib), so text is anti-aliased everywhere."""
    from matplotlib import font_manager
    path = font_manager.findfont(font_manager.FontProperties(
        family="DejaVu Sans", weight="bold" if bold else "normal"))
    return ImageFont.truetype(path, size)


def wrap_text(text: str, f, width: float) -> list[str]:
    """Words of ``text`` in lines no wider than ``width`` pixels in font ``f``."""
    out, line = [], ""
    for word in text.split(" "):
        trial = word if not line else line + " " + word
        if f.getlength(trial) <= width or not line:
            line = trial
        else:
            out.append(line)
            line = word
    if line:
        out.append(line)
    return out


def paragraph(draw, xy, text, f, width, fill=INK, spacing=1.32) -> int:
    """Wrapped text at xy; returns the y below it."""
    x, y = xy
    for line in wrap_text(text, f, width):
        draw.text((x, y), line, font=f, fill=fill)
        y += round(f.size * spacing)
    return y


def mpl_figure(size_px, dpi=100):
    """An off-screen matplotlib figure of ``size_px`` = (W, H) pixels on the page colour."""
    from matplotlib.figure import Figure
    return Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi,
                  facecolor=np.array(BACKGROUND) / 255)


def mpl_image(fig) -> Image.Image:
    """A matplotlib figure rendered (Agg) into an RGB image, to paste onto a page."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())


def pyplot_figure(size_inches):
    """A pyplot figure of ``size_inches`` at 100 dpi, on the Agg backend (no window)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt.figure(figsize=size_inches, dpi=100)
