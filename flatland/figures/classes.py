"""Which technique can sample which paths: path classes in a room with glass and a mirror.

Every technique is an unbiased estimate of the paths it can sample, and a connection
cannot touch a mirror or glass.  In a room with a glass block, a mirror and a glossy
floor (``reference.scenes.glass_mirror_room``) the techniques of one length give
different images, and the path classes (Heckbert's L D S E, ``flatland/path_class.py``)
say why: each technique's own image equals the combined image of the classes it can
sample, and it misses the others, named with their share of the image and the reason
(the technique model's rule).

``write(out_dir, quick=False, seed=0)`` writes ``path_classes.png`` and returns the
numbers behind it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..integrators.bpt import render_techniques
from ..kernels.technique import CAN_SAMPLE
from ..path_class import percent
from ..reference.scenes import glass_mirror_room
from ..technique import Technique
from . import draw as dr
from .page import BACKGROUND, INK, MUTED, font, paragraph, wrap_text
from .strips import FRAME, auto_white, hatch_box, strip_image

#: the path length of the figure
LENGTH = 4
#: the note naming what a technique misses
MISSED = (150, 70, 40)


def _mean(image, stderr):
    return float(image.mean()), float(np.sqrt((stderr ** 2).sum()) / image.shape[-1])


def classes_data(scene, length: int, spp: int, seed: int) -> dict:
    """The render behind the figure and its numbers: per technique, its mean, the mean
    of the combined image over the classes it can sample, and what it misses."""
    r = render_techniques(scene, length=length, spp=spp, seed=seed, classes=True)
    c = r.classes
    rows = []
    for s in r.s:
        s = int(s)
        able = [i for i in range(len(c.names)) if c.obstacle[s, i] == CAN_SAMPLE]
        mean, err = _mean(r.unweighted[s], r.unweighted_stderr[s])
        rows.append(dict(s=s, t=int(r.t[s]), can_sample=bool(r.can_sample[s]), mean=mean, stderr=err,
                         able_mean=float(c.image[able].mean(axis=1).sum()) if able else 0.0,
                         missing_share=c.missing_share(s),
                         missing=[dict(name=n, why=w, share=sh) for n, w, sh in c.cannot_sample(s)
                                  if sh > 0]))
    mean, err = _mean(r.image, r.image_stderr)
    return dict(result=r, scene=scene.name, length=length, spp=spp, seed=seed, techniques=rows,
                combined_mean=mean, combined_stderr=err,
                classes=dict(zip(c.names, (float(x) for x in c.shares()))))


def classes_figure(scene, data: dict, width: int = 1900) -> Image.Image:
    """The scene; per technique its own image over the combined image of the classes it
    can sample, and what it misses; then the combined image split by class."""
    r = data["result"]
    c = r.classes
    k = r.length
    P = len(r.image)
    f_title, f_sub, f_head = font(30, bold=True), font(17), font(17, bold=True)
    f_small, f_tiny = font(15), font(14)
    margin, scene_w = 32, 470
    x0 = margin + scene_w + 36                 # the table's left edge
    label_w = 190
    strip_w = width - x0 - label_w - margin - 560
    x_strip, x_note = x0 + label_w, x0 + label_w + strip_w + 16
    note_w = width - margin - x_note
    strip_h, pair_gap, row_gap = 26, 3, 20
    sub = (f"Length k = {k}, {r.spp} samples per pixel. Each technique is an unbiased estimate of "
           f"the paths it can sample, and a connection cannot touch a mirror or glass (a Dirac "
           f"delta in direction): so each technique's own image (upper strip) equals the combined "
           f"image of the path classes it can sample (lower strip), and it misses the others. A "
           f"class lists a path's vertices from the light to the eye: L light, D diffuse, G "
           f"glossy, S mirror or glass, E eye.")
    sub_lines = wrap_text(sub, f_sub, width - 2 * margin)
    y_table = 18 + 44 + len(sub_lines) * round(17 * 1.32) + 24
    row_h = 2 * strip_h + pair_gap + row_gap + 40
    share = c.shares()
    order = [int(i) for i in np.argsort(-share) if share[i] > 0][:8]
    y_classes = y_table + 30 + len(r.s) * row_h + 20
    H = y_classes + 40 + len(order) * (strip_h + 10) + 50
    img = Image.new("RGB", (width, H), BACKGROUND)
    draw = ImageDraw.Draw(img)
    draw.text((margin, 18), f"Which technique can sample which paths: {scene.name}", font=f_title,
              fill=INK)
    paragraph(draw, (margin, 18 + 46), sub, f_sub, width - 2 * margin, fill=MUTED)

    # the scene
    canvas, tf = dr.draw_scene(scene, size=(scene_w, scene_w))
    img.paste(dr.finish(canvas, tf), (margin, y_table))
    draw.text((margin, y_table + scene_w + 8), "the room: glossy floor (gold), mirror (silver), "
              "glass block (blue), lamp under the ceiling", font=f_tiny, fill=MUTED)

    white = auto_white([r.unweighted[s] for s in r.s if r.can_sample[s]] + [r.image])
    draw.text((x_strip, y_table), "own image  /  combined image of the classes it can sample",
              font=f_head, fill=INK)
    draw.text((x_note, y_table), "what it misses", font=f_head, fill=INK)
    for row in data["techniques"]:
        s = row["s"]
        y = y_table + 30 + s * row_h
        draw.text((x0, y + strip_h), Technique(k, s).label, font=f_small, fill=INK, anchor="lm")
        box = (x_strip, y, x_strip + strip_w, y + 2 * strip_h + pair_gap)
        if not row["can_sample"]:
            hatch_box(img, box, "cannot sample", f_tiny)
            draw.rectangle(box, outline=FRAME)
            draw.text((x_note, y + 4), r.why_not[s], font=f_small, fill=MUTED)
            continue
        able = c.obstacle[s] == CAN_SAMPLE
        img.paste(strip_image(r.unweighted[s], strip_w, strip_h, white), (x_strip, y))
        img.paste(strip_image(c.image[able].sum(axis=0), strip_w, strip_h, white),
                  (x_strip, y + strip_h + pair_gap))
        draw.rectangle((x_strip, y, x_strip + strip_w, y + strip_h), outline=FRAME)
        draw.rectangle((x_strip, y + strip_h + pair_gap, x_strip + strip_w, y + 2 * strip_h + pair_gap),
                       outline=FRAME)
        draw.text((x_strip, y + 2 * strip_h + pair_gap + 4),
                  f"mean {row['mean']:.4f} ± {row['stderr']:.4f}  /  {row['able_mean']:.4f} "
                  f"(combined {data['combined_mean']:.4f})", font=f_tiny, fill=MUTED)
        if not row["missing"]:
            draw.text((x_note, y + 4), "nothing: it can sample every class that carries light",
                      font=f_small, fill=MUTED)
            continue
        text = (f"misses {percent(row['missing_share'])} of the image: " + "; ".join(
            f"{m['name']} ({percent(m['share'])}, {m['why']})" for m in row["missing"][:3])
            + (f"; {len(row['missing']) - 3} more" if len(row["missing"]) > 3 else ""))
        lines = wrap_text(text, f_tiny, note_w)[:4]
        for li, line in enumerate(lines):
            draw.text((x_note, y + 2 + li * 18), line, font=f_tiny, fill=MISSED)

    # the combined image split by class
    draw.text((x0, y_classes), "the combined image, split by path class (largest first)",
              font=f_head, fill=INK)
    for n, i in enumerate(order):
        y = y_classes + 32 + n * (strip_h + 10)
        draw.text((x0, y + strip_h / 2), c.names[i], font=f_small, fill=INK, anchor="lm")
        img.paste(strip_image(c.image[i], strip_w, strip_h, white), (x_strip, y))
        draw.rectangle((x_strip, y, x_strip + strip_w, y + strip_h), outline=FRAME)
        unable = [int(s) for s in r.s if r.can_sample[s] and c.obstacle[s, i] != CAN_SAMPLE]
        note = f"{percent(share[i])} of the image" + (
            f"; s = {', '.join(map(str, unable))} cannot sample it" if unable else
            "; every technique that samples the room can sample it")
        draw.text((x_note, y + strip_h / 2), note, font=f_small, fill=MUTED, anchor="lm")
    draw.text((margin, H - 30), f"Strips: radiance, one exposure (white = {white:.3g} W·m⁻¹·rad⁻¹, "
              f"sRGB), one column per camera pixel ({P} pixels); seed {r.seed}.", font=f_tiny,
              fill=MUTED)
    return img


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Write ``path_classes.png`` (the glass-and-mirror room, length 4)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = glass_mirror_room(pixels=128)
    data = classes_data(scene, LENGTH, spp=64 if quick else 1024, seed=seed)
    p = out / "path_classes.png"
    classes_figure(scene, data).save(p)
    data.pop("result")
    return {"files": [p], "data": data}


CAPTIONS = {
    "path_classes.png":
        "**Which technique can sample which paths.** A room with a glass block, a mirror and a "
        "glossy floor, path length 4: the techniques' own images differ, and not by noise. Each "
        "is an unbiased estimate of the path classes it can sample (Heckbert's notation: L D S E "
        "is light → diffuse → mirror → eye): its image (upper strip) equals the combined image "
        "of those classes (lower strip). A connection cannot touch a mirror or glass, so each "
        "misses the classes whose connection would: named, with their share of the image. Below, "
        "the combined image split by class, with the techniques that cannot sample each.",
}
