"""1D images drawn as strips: one column per camera pixel, one exposure per figure.

A flatland image is a row of P pixels; a figure shows it as a horizontal strip.  All
strips of one figure share one exposure (``white``, the radiance drawn as white) so
that techniques can be compared by eye.  Values are mapped to sRGB with the standard
transfer curve (:func:`srgb`); values above white are clipped, negative values (there
should be none) would show as black.  A technique that cannot sample the scene has no
image: its place is hatched (:func:`hatch_box`).

* Pillow: :func:`strip_image` (one strip), :func:`weight_strip` and :func:`colorbar`
  (MIS weights through viridis), :func:`strip_figure` (labelled strips, one per row,
  as :class:`Strip`);
* matplotlib: :func:`strip_rgb` and :func:`draw_strips` (labelled strips in one axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from .page import BACKGROUND, INK, MUTED, font

#: a pixel where a technique found no path (in a weight strip)
NO_CONTRIBUTION = (214, 214, 210)
#: the outline of a strip
FRAME = (180, 180, 176)


def srgb(x: np.ndarray) -> np.ndarray:
    """Linear [0, 1] → 8-bit sRGB."""
    x = np.clip(x, 0.0, 1.0)
    y = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(255 * y).astype(np.uint8)


def auto_white(images: list[np.ndarray]) -> float:
    """An exposure for a set of images: the 99th percentile of their positive values."""
    vals = np.concatenate([np.ravel(im) for im in images]) if images else np.zeros(1)
    vals = vals[np.isfinite(vals) & (vals > 0)]
    return float(np.percentile(vals, 99)) if vals.size else 1.0


def _resized(row: Image.Image, n: int, width: int, height: int) -> Image.Image:
    """A one-row image of n pixels stretched to width × height: whole pixels (nearest)
    when width is a multiple of n, box-filtered otherwise."""
    return row.resize((width, height), Image.NEAREST if width % n == 0 else Image.BOX)


def strip_image(values, width: int, height: int, white: float, gamma: bool = True) -> Image.Image:
    """A 1D image as a width × height strip: values / white in sRGB (``gamma=False``: linear grey)."""
    x = np.asarray(values, float) / (white if white > 0 else 1.0)
    v = srgb(x) if gamma else np.round(255 * np.clip(x, 0, 1)).astype(np.uint8)
    row = Image.fromarray(np.ascontiguousarray(v[None, :])).convert("RGB")
    return _resized(row, len(v), width, height)


def weight_strip(weights, mask, width: int, height: int) -> Image.Image:
    """Weights in [0, 1] through viridis; pixels outside ``mask`` (no contribution) grey."""
    from matplotlib import colormaps
    rgb = (colormaps["viridis"](np.clip(weights, 0, 1))[:, :3] * 255).round().astype(np.uint8)
    rgb[~mask] = NO_CONTRIBUTION
    row = Image.fromarray(np.ascontiguousarray(rgb[None, :, :]))
    return _resized(row, len(weights), width, height)


def colorbar(width: int, height: int) -> Image.Image:
    """The weight strips' scale, viridis from 0 (left) to 1 (right)."""
    from matplotlib import colormaps
    x = np.linspace(0, 1, width)
    rgb = (colormaps["viridis"](x)[:, :3] * 255).round().astype(np.uint8)
    return Image.fromarray(np.ascontiguousarray(np.repeat(rgb[None], height, axis=0)))


def hatch_box(img: Image.Image, box, text: str | None = None, f=None) -> None:
    """Hatch ``box`` = (x0, y0, x1, y1) of ``img`` (no image: cannot sample), with a centred label."""
    x0, y0, x1, y1 = (int(v) for v in box)
    w, h = x1 - x0, y1 - y0
    if w <= 0 or h <= 0:
        return
    yy, xx = np.mgrid[0:h, 0:w]
    hatch = np.where((xx + yy) % 10 < 2, 196, 228).astype(np.uint8)
    img.paste(Image.fromarray(hatch).convert("RGB"), (x0, y0))
    if text:
        ImageDraw.Draw(img).text(((x0 + x1) / 2, (y0 + y1) / 2), text, font=f or font(13),
                                 fill=MUTED, anchor="mm", stroke_width=3,
                                 stroke_fill=(228, 228, 228))


@dataclass
class Strip:
    label: str
    values: np.ndarray | None      # None: the technique cannot sample this scene
    note: str = ""


def strip_figure(strips: list[Strip], title: str, white: float | None = None,
                 width: int = 768, strip_height: int = 30, subtitle: str = "",
                 gamma: bool = True) -> Image.Image:
    """Labelled strips, one per row, sharing one exposure (``gamma=False``: linear grey)."""
    if white is None:
        white = auto_white([s.values for s in strips if s.values is not None])
    white = white if white > 0 else 1.0
    f_title, f_label, f_note = font(18, bold=True), font(14), font(12)
    label_w = max([int(f_label.getlength(s.label)) for s in strips] + [60]) + 24
    note_w = max([int(f_note.getlength(s.note)) for s in strips] + [0]) + 24
    top = 58 if subtitle else 40
    gap = 8
    H = top + len(strips) * (strip_height + gap) + 28
    W = label_w + width + note_w + 12
    img = Image.new("RGB", (W, H), BACKGROUND)
    draw = ImageDraw.Draw(img)
    draw.text((12, 10), title, font=f_title, fill=INK)
    if subtitle:
        draw.text((12, 34), subtitle, font=f_note, fill=MUTED)
    for row, s in enumerate(strips):
        y0 = top + row * (strip_height + gap)
        draw.text((12, y0 + strip_height // 2), s.label, font=f_label, fill=INK, anchor="lm")
        box = (label_w, y0, label_w + width, y0 + strip_height)
        if s.values is None:
            hatch_box(img, box, "cannot sample", f_note)
        else:
            img.paste(strip_image(s.values, width, strip_height, white, gamma), box[:2])
        draw.rectangle(box, outline=FRAME)
        if s.note:
            draw.text((label_w + width + 12, y0 + strip_height // 2), s.note, font=f_note,
                      fill=MUTED, anchor="lm")
    if gamma:
        draw.text((12, H - 20), f"white = {white:.4g} W·m⁻¹·rad⁻¹ (shared exposure, sRGB)",
                  font=f_note, fill=MUTED)
    return img


# --- in matplotlib -------------------------------------------------------------------

def strip_rgb(values, white: float) -> np.ndarray:
    """A 1D image as a [1, P, 3] sRGB array, white = the radiance drawn as white."""
    v = srgb(np.asarray(values, float) / white)
    return np.repeat(v[None, :, None], 3, axis=2)


def draw_strips(ax, rows, white: float, P: int):
    """Stack labelled strips in one axes: rows = [(label, values or None, note)]."""
    n = len(rows)
    img = np.full((2 * n - 1, P, 3), 255, dtype=np.uint8)
    for i, (_, values, _) in enumerate(rows):
        img[2 * i] = strip_rgb(values, white)[0] if values is not None else 200
    ax.imshow(img, aspect="auto", interpolation="nearest", extent=(-0.5, P - 0.5, 2 * n - 1.5, -0.5))
    ax.set_yticks([2 * i for i in range(n)])
    ax.set_yticklabels([r[0] for r in rows], fontsize=10)
    ax.tick_params(axis="y", length=0)
    for i, (_, _, note) in enumerate(rows):
        if note:
            ax.text(P - 0.5 + P * 0.01, 2 * i, note, fontsize=9, va="center", ha="left", color="#555",
                    clip_on=False)
    for side in ("top", "right", "left", "bottom"):
        ax.spines[side].set_visible(False)
    ax.set_xticks([])
