"""Writing results: ``.npz`` archives and labelled image strips (``.png``).

A 1D image is drawn as a horizontal strip, each pixel a column.  All strips of one
figure share one exposure so that techniques can be compared by eye; the exposure
(the radiance drawn as white) is printed in the figure.  Values are mapped to sRGB
with the standard transfer curve; values above white are clipped, negative values
(there should be none) would show as black.
"""

from __future__ import annotations

import math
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


def jsonable(x):
    """numpy → Python, non-finite floats → None (JSON has no inf or nan), paths → str."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, Path):
        return str(x)
    return x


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
            yy, xx = np.mgrid[0:strip_height, 0:width]
            hatch = np.where((xx + yy) % 12 < 2, 200, 225).astype(np.uint8)
            img.paste(Image.fromarray(hatch).convert("RGB"), box[:2])
            draw.text(((box[0] + box[2]) // 2, y0 + strip_height // 2), "cannot sample",
                      font=f_note, fill=MUTED, anchor="mm")
        else:
            x = np.asarray(s.values, dtype=float) / white
            v = srgb(x) if gamma else np.round(255 * np.clip(x, 0, 1)).astype(np.uint8)
            row_img = Image.fromarray(np.ascontiguousarray(v[None, :])).convert("RGB")
            row_img = row_img.resize((width, strip_height), Image.NEAREST)
            img.paste(row_img, box[:2])
        draw.rectangle(box, outline=(180, 180, 176))
        if s.note:
            draw.text((label_w + width + 12, y0 + strip_height // 2), s.note, font=f_note,
                      fill=MUTED, anchor="lm")
    if gamma:
        draw.text((12, H - 20), f"white = {white:.4g} W·m⁻¹·rad⁻¹ (shared exposure, sRGB)",
                  font=f_note, fill=MUTED)
    return img


def _mean_note(values, stderr):
    return f"mean {values.mean():.4g} ± {np.sqrt((stderr ** 2).sum()) / len(values):.2g}"


def technique_label(s: int, t: int) -> str:
    """The course's name for technique (s, t)."""
    name = ""
    if s == 0:
        name = "  (hits light)"
    elif t == 1:
        name = "  (light tracing)"
    elif t == 0:
        name = "  (hits lens)"
    elif s == 1:
        name = "  (next event)"
    return f"s={s} t={t}{name}"


def technique_strips(result, which: str = "unweighted") -> list[Strip]:
    """One strip per technique of a :class:`~flatland.integrators.bpt.TechniqueImages`."""
    out = []
    for i, s in enumerate(result.s):
        values = getattr(result, which)[i] if result.can_sample[i] else None
        err = getattr(result, which + "_stderr")[i]
        note = "" if values is None else _mean_note(values, err)
        out.append(Strip(technique_label(int(s), int(result.t[i])), values, note))
    return out


def weight_strips(result) -> list[Strip]:
    """Per-pixel MIS weight (weighted / unweighted) of each technique, in [0, 1]."""
    w = result.weights
    return [Strip(technique_label(int(s), int(result.t[i])), w[i] if result.can_sample[i] else None,
                  "" if not result.can_sample[i] else f"share {result.shares[i].mean():.2f}")
            for i, s in enumerate(result.s)]


def technique_figure(result) -> Image.Image:
    """Unweighted contributions, MIS weights, weighted contributions and the combined image."""
    sub = f"{result.spp} spp, seed {result.seed}, {result.mis} heuristic, {result.seconds:.2f} s"
    white = auto_white([result.unweighted[i] for i in range(len(result.s)) if result.can_sample[i]]
                       + [result.image])
    panels = [
        strip_figure(technique_strips(result), f"{result.scene}, path length k = {result.length}: "
                     "each technique's own estimate (unweighted)", white=white, subtitle=sub),
        strip_figure(weight_strips(result), "MIS weight per pixel (weighted / unweighted; black 0, white 1)",
                     white=1.0, gamma=False),
        strip_figure(technique_strips(result, "weighted") + [
            Strip("combined", result.image, _mean_note(result.image, result.image_stderr))],
            "MIS-weighted contributions; they sum to the combined image", white=white),
    ]
    W = max(p.width for p in panels)
    H = sum(p.height for p in panels)
    img = Image.new("RGB", (W, H), BACKGROUND)
    y = 0
    for p in panels:
        img.paste(p, (0, y))
        y += p.height
    return img


def save_bpt(result, path: str | Path, scene_name: str) -> Path:
    """Write a :class:`~flatland.integrators.bpt.BPTImages` as .npz or .png (one strip per length)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npz":
        data = {"image": result.image, "image_stderr": result.image_stderr,
                "lengths": np.array([r.length for r in result.lengths]),
                "length_images": np.stack([r.image for r in result.lengths]),
                "length_images_stderr": np.stack([r.image_stderr for r in result.lengths]),
                "independent": result.independent, "seconds": result.seconds}
        np.savez_compressed(path, **data)
        return path
    strips = [Strip(f"k = {r.length}", r.image, _mean_note(r.image, r.image_stderr)) for r in result.lengths]
    strips.append(Strip("all lengths", result.image, _mean_note(result.image, result.image_stderr)))
    first = result.lengths[0]
    title = f"{scene_name}: bidirectional path tracing, lengths {first.length}…{result.lengths[-1].length}"
    sub = (f"{first.spp} spp, seed {first.seed}, {first.mis} heuristic, "
           f"{'independent techniques' if result.independent else 'sub-path reuse'}, {result.seconds:.2f} s")
    strip_figure(strips, title, subtitle=sub).save(path)
    return path


def save_result(result, path: str | Path) -> Path:
    """Write a render result as ``.npz`` (arrays) or ``.png`` (labelled strips)."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npz":
        np.savez_compressed(path, **result.to_npz_dict())
    elif path.suffix == ".png":
        technique_figure(result).save(path)
    else:
        from .errors import SceneError
        raise SceneError("--out", f"unknown output type {path.suffix!r}: use .npz or .png")
    return path
