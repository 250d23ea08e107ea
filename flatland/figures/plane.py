"""Figures: the plane lit — where the light goes, and what the camera can see.

A 1D image is abstract; the plane's fluence φ(x) = ∫ L(x, ω) dθ (W·m⁻¹, from the
track-length estimator of integrators/plane.py) shows the light itself, drawn under
the scene, and the camera's importance ψ(x) = ∫ W(x, ω) dθ shows, with the same
estimator on camera sub-paths, what the camera can see.  A pixel's value is where the
two meet: every technique joins a light sub-path to a camera sub-path.

``write(out_dir)`` writes

* ``plane_pool_sds.png``: the pool lit by a small lamp — its caustics in the water and
  on the bottom — beside the pinhole camera's importance, which enters the water
  through the same wavy surface.  Light and importance overlap on the bottom, but a
  caustic seen through the water is L S D S E: its only diffuse vertex sits between two
  specular ones, so no connection can join them there (the SDS problem);
* ``plane_cornell_lengths.png``: the Cornell box lit by path length, k = 1 … 4, and all
  lengths together: which bounce lights which part of the room.

Exposure: a picture's white is a high percentile of its values (printed on it); the
values are fluences, already divided by the number of paths, so more paths give the
same exposure with less noise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..integrators.plane import render_plane
from ..scene import Scene
from .draw import draw_scene, finish
from .page import BACKGROUND, INK, MUTED, font

#: the page under a fluence picture: the colour of no light
DARK = (10, 10, 14)
#: the percentile of the lit cells that is drawn white
WHITE_PERCENTILE = 99.5
POOL_PATHS, POOL_PATHS_QUICK = 4_000_000, 400_000
CORNELL_PATHS, CORNELL_PATHS_QUICK = 2_000_000, 200_000
CORNELL_LENGTHS = 4


def auto_white(images) -> float:
    """The exposure of one or more pictures: the WHITE_PERCENTILE-th percentile of their
    positive values (1 if there are none)."""
    v = np.concatenate([np.ravel(a) for a in images])
    v = v[v > 0]
    return float(np.percentile(v, WHITE_PERCENTILE)) if len(v) else 1.0


def tone(values: np.ndarray, white: float, cmap: str = "inferno") -> Image.Image:
    """values / white, clipped to [0, 1], square-rooted (a display gamma), coloured."""
    from matplotlib import colormaps
    x = np.sqrt(np.clip(np.asarray(values) / white, 0.0, 1.0))
    rgb = colormaps[cmap](x)[..., :3]
    return Image.fromarray(np.round(255 * rgb).astype(np.uint8), "RGB")


def plane_panel(scene: Scene, values: np.ndarray, extent, white: float, title: str,
                note: str = "", size=(520, 520), cmap: str = "inferno") -> Image.Image:
    """One picture of the plane under the scene drawing, with a title and a note."""
    X0, X1, Y0, Y1 = extent
    view = (X0, Y0, X1, Y1)
    canvas, tf = draw_scene(scene, size=size, view=view, margin=4, background=DARK,
                            backdrop=(tone(values, white, cmap), extent))
    pic = finish(canvas, tf)
    head = 46
    out = Image.new("RGB", (pic.width, pic.height + head), BACKGROUND)
    out.paste(pic, (0, head))
    d = ImageDraw.Draw(out)
    d.text((6, 4), title, font=font(15, bold=True), fill=INK)
    if note:
        d.text((6, 25), note, font=font(12), fill=MUTED)
    return out


def row(panels, header: str = "", sub: str = "") -> Image.Image:
    """Panels side by side under a header and a sub-header."""
    top = (34 if header else 0) + (22 if sub else 0)
    W = sum(p.width for p in panels) + 8 * (len(panels) + 1)
    H = max(p.height for p in panels) + top + 8
    img = Image.new("RGB", (W, H), BACKGROUND)
    d = ImageDraw.Draw(img)
    if header:
        d.text((10, 6), header, font=font(18, bold=True), fill=INK)
    if sub:
        d.text((10, 6 + (34 if header else 0) - 4), sub, font=font(13), fill=MUTED)
    x = 8
    for p in panels:
        img.paste(p, (x, top))
        x += p.width + 8
    return img


def _unit(what: str) -> str:
    return "W·m⁻¹" if what == "fluence" else "m⁻¹"


def _label(what: str) -> str:
    return "fluence φ" if what == "fluence" else "camera importance ψ"


def view_figure(scene: Scene, results, panel_size=(520, 520)) -> Image.Image:
    """What ``flatland view --out X.png`` draws: for each result (fluence, importance) its
    picture of all lengths, or one panel per length when it has them; one exposure per
    kind, from all its panels."""
    panels = []
    for r in results:
        if r.by_length is not None:
            shown = [(f"{_label(r.what)}, k = {k}", r.by_length[i]) for i, k in enumerate(r.lengths)]
        else:
            ks = (f"k = {r.min_length}" if r.min_length == r.max_length
                  else f"k = {r.min_length} … {r.max_length}")
            shown = [(f"{_label(r.what)}, {ks}", r.image)]
        white = auto_white([v for _, v in shown])
        cmap = "inferno" if r.what == "fluence" else "viridis"
        for title, v in shown:
            panels.append(plane_panel(scene, v, r.extent, white, title,
                                      f"white = {white:.3g} {_unit(r.what)}", panel_size, cmap))
    r0 = results[0]
    H, W = r0.image.shape
    header = f"{scene.name}: the plane lit"
    sub = (f"{r0.paths:,} paths per picture, seed {r0.seed}, {W} × {H} cells; track-length "
           f"estimate, white = the {WHITE_PERCENTILE:g}th percentile")
    return row(panels, header, sub)

