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



# =====================================================================================
# the lecture figures
# =====================================================================================

def _pool_scene() -> Scene:
    """The pool with its lamp made a point light of the same power (figures/sds.py): with a
    pinhole, no technique can then sample a caustic seen through the water."""
    from .sds import pool_scene, with_point_light
    return with_point_light(pool_scene())


POOL_EXTENT = (-1.0, 1.0, -0.84, 0.96)
POOL_LENGTHS = 4


def pool_figure(scene: Scene, fluence, importance) -> Image.Image:
    panels = []
    for r, cmap, title, note in (
            (fluence, "inferno", f"the light: fluence φ, k = 1 … {POOL_LENGTHS}",
             "light sub-paths from the lamp (a point)"),
            (importance, "viridis", f"the camera: importance ψ, k = 1 … {POOL_LENGTHS}",
             "camera sub-paths through the pinhole (a point)")):
        white = auto_white([r.image])
        panels.append(plane_panel(scene, r.image, r.extent, white, title,
                                  f"{note}; white = {white:.3g} {_unit(r.what)}", (600, 540), cmap))
    fig = row(panels, "The SDS problem in one picture: light and importance meet only at a "
              "diffuse vertex between two specular ones",
              f"{scene.name}: {fluence.paths:,} light and {importance.paths:,} camera sub-paths, "
              "track-length estimates drawn under the scene (white = the 99.5th percentile)")
    text = ("Left: the lamp's light refracts through the wavy water surface (S) and focuses into "
            "bright caustic lines in the water and on the bottom (D). Right: what the pinhole can "
            "see — its importance also refracts through the surface and reaches the same bottom. "
            "A caustic seen through the water is the path L S D S E: its only diffuse vertex lies "
            "on the bottom, between two specular ones. Every edge of it touches a delta (the point "
            "lamp, the refraction, the refraction, the pinhole), so no connection can join a light "
            "sub-path to a camera sub-path: both fields overlap on the bottom, yet no technique "
            "samples the path: seen through the water, a bidirectional render of this pool has "
            "no caustics on the bottom at all. A lamp of finite size (s = 0 can hit it) or a lens (t = 0) "
            "reopens one technique, with variance that grows as the lamp or the lens shrinks.")
    from .page import paragraph
    extra = 120
    out = Image.new("RGB", (fig.width, fig.height + extra), BACKGROUND)
    out.paste(fig, (0, 0))
    paragraph(ImageDraw.Draw(out), (12, fig.height + 4), text, font(13), fig.width - 24)
    return out


def cornell_lengths_figure(scene: Scene, r) -> Image.Image:
    white_k = auto_white(list(r.by_length))
    white_all = auto_white([r.image])
    panels = [plane_panel(scene, r.image, r.extent, white_all, f"all lengths, k ≤ {r.max_length}",
                          f"white = {white_all:.3g} W·m⁻¹", (420, 420))]
    for i, k in enumerate(r.lengths[:CORNELL_LENGTHS]):
        share = r.by_length[i].sum() / r.image.sum()
        panels.append(plane_panel(scene, r.by_length[i], r.extent, white_k, f"k = {k}",
                                  f"{100 * share:.0f} % of the light in the room; white = "
                                  f"{white_k:.3g} W·m⁻¹", (420, 420)))
    return row(panels, "The Cornell box lit, path length by path length",
               f"fluence φ from {r.paths:,} light sub-paths: k = 1 is the lamp's direct light, "
               "each further k one more diffuse bounce; one exposure for the panels k = 1 … "
               f"{CORNELL_LENGTHS}")


CAPTIONS = {
    "plane_pool_sds.png":
        "**The SDS problem in one picture.** The pool, its lamp a point light. Left, the fluence "
        "φ(x) = ∫ L dθ of the whole plane from the lamp's light sub-paths (a track-length "
        "estimate: every ray adds its length in each cell): the wavy water surface focuses it "
        "into caustics in the water and on the bottom. Right, the same estimator on camera "
        "sub-paths: the pinhole's importance, what the camera can see, which also refracts "
        "through the surface onto the bottom. The two meet only at the bottom, a diffuse vertex "
        "between two specular ones (L S D S E): every edge of the path touches a delta, so no "
        "connection can join them, and no technique renders these caustics.",
    "plane_cornell_lengths.png":
        "**Which bounce lights what.** The Cornell box's fluence, all lengths together and then "
        "k = 1 (direct light: the lamp's cone, sharp shadows behind the boxes), k = 2 (one bounce: "
        "the floor and the walls light the shadows), k = 3, k = 4, with one exposure: each bounce "
        "is dimmer and smoother, and by k = 4 the light is almost uniform.",
}


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Write the plane figures; return {"files": [...], "data": {numbers behind them}}."""
    from .. import load_scene
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files, data = [], {}

    pool = _pool_scene()
    n = POOL_PATHS_QUICK if quick else POOL_PATHS
    size = (300, 270) if quick else (600, 540)
    fl = render_plane(pool, "fluence", 1, POOL_LENGTHS, n, size, POOL_EXTENT, seed)
    im = render_plane(pool, "importance", 1, POOL_LENGTHS, n, size, POOL_EXTENT, seed + 1)
    p = out / "plane_pool_sds.png"
    pool_figure(pool, fl, im).save(p)
    files.append(str(p))
    data["pool"] = {"paths": n, "size": list(size), "extent": list(POOL_EXTENT),
                    "lengths": [1, POOL_LENGTHS], "fluence_max": float(fl.image.max()),
                    "importance_max": float(im.image.max())}

    cornell = load_scene("cornell")
    n = CORNELL_PATHS_QUICK if quick else CORNELL_PATHS
    size = (210, 210) if quick else (420, 420)
    r = render_plane(cornell, "fluence", 1, 6, n, size, (-1.0, 1.0, -1.0, 1.0), seed, by_length=True)
    p = out / "plane_cornell_lengths.png"
    cornell_lengths_figure(cornell, r).save(p)
    files.append(str(p))
    totals = r.by_length.sum(axis=(1, 2)) * np.prod(r.cell)
    data["cornell"] = {"paths": n, "size": list(size), "lengths": r.lengths,
                       "integral_by_length": totals.tolist(),
                       "share_by_length": (totals / totals.sum()).tolist()}
    return {"files": files, "data": data}
