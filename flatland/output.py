"""Writing results: ``.npz`` archives and labelled image strips (``.png``).

A 1D image is drawn as a horizontal strip, each pixel a column.  All strips of one
figure share one exposure so that techniques can be compared by eye; the exposure
(the radiance drawn as white) is printed in the figure.  Values are mapped to sRGB
with the standard transfer curve; values above white are clipped, negative values
(there should be none) would show as black.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

BACKGROUND = (250, 250, 248)
INK = (30, 30, 30)
MUTED = (120, 120, 120)


@lru_cache(maxsize=None)
def font(size: int, bold: bool = False) -> ImageFont.FreeTypeFont:
    """DejaVu Sans (shipped with matplotlib), so text is anti-aliased everywhere."""
    from matplotlib import font_manager
    path = font_manager.findfont(font_manager.FontProperties(
        family="DejaVu Sans", weight="bold" if bold else "normal"))
    return ImageFont.truetype(path, size)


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


@dataclass
class Strip:
    label: str
    values: np.ndarray | None      # None: the technique cannot sample this scene
    note: str = ""


def strip_figure(strips: list[Strip], title: str, white: float | None = None,
                 width: int = 768, strip_height: int = 30, subtitle: str = "") -> Image.Image:
    """Labelled strips, one per row, sharing one exposure."""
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
            yy, xx = np.mgrid[0:strip_height, 0:width]
            hatch = np.where((xx + yy) % 12 < 2, 200, 225).astype(np.uint8)
            img.paste(Image.fromarray(hatch).convert("RGB"), box[:2])
            draw.text(((box[0] + box[2]) // 2, y0 + strip_height // 2), "cannot sample",
                      font=f_note, fill=MUTED, anchor="mm")
        else:
            v = srgb(np.asarray(s.values, dtype=float) / white)
            row_img = Image.fromarray(np.ascontiguousarray(v[None, :])).convert("RGB")
            row_img = row_img.resize((width, strip_height), Image.NEAREST)
            img.paste(row_img, box[:2])
        draw.rectangle(box, outline=(180, 180, 176))
        if s.note:
            draw.text((label_w + width + 12, y0 + strip_height // 2), s.note, font=f_note,
                      fill=MUTED, anchor="lm")
    draw.text((12, H - 20), f"white = {white:.4g} W·m⁻¹·rad⁻¹ (shared exposure, sRGB)",
              font=f_note, fill=MUTED)
    return img


def technique_strips(result) -> list[Strip]:
    """One strip per technique of a :class:`~flatland.render.TechniqueImages`."""
    out = []
    for i, s in enumerate(result.s):
        t = result.t[i]
        name = {0: "  (hits light)"}.get(int(s), "")
        if t == 1:
            name = "  (light tracing)"
        elif t == 0:
            name = "  (hits lens)"
        values = result.unweighted[i] if result.can_sample[i] else None
        note = "" if values is None else f"mean {values.mean():.4g} ± {np.sqrt((result.unweighted_stderr[i] ** 2).sum()) / len(values):.2g}"
        out.append(Strip(f"s={s} t={t}{name}", values, note))
    return out


def save_result(result, path: str | Path) -> Path:
    """Write a render result as ``.npz`` (arrays) or ``.png`` (labelled strips)."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npz":
        np.savez_compressed(path, **result.to_npz_dict())
    elif path.suffix == ".png":
        title = f"{result.scene}: every technique of path length k = {result.length} (unweighted)"
        sub = f"{result.spp} spp, seed {result.seed}, {result.seconds:.2f} s"
        strip_figure(technique_strips(result), title, subtitle=sub).save(path)
    else:
        from .errors import SceneError
        raise SceneError("--out", f"unknown output type {path.suffix!r}: use .npz or .png")
    return path
