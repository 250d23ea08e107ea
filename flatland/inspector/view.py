"""The inspector's figure: the scene with a pixel's paths, the technique strips, the numbers.

    from flatland import load_scene
    from flatland.inspector import Inspector
    ins = Inspector(load_scene("cornell"), length=3)
    ins.show()                      # a desktop window; in Jupyter: %matplotlib widget first

Left, the scene: surfaces coloured by material (diffuse grey, mirror silver, dielectric
blue, glossy gold, emitters yellow with a glow on the side they emit from), point
lights as suns, the camera as a wedge as wide as its field of view (the lens drawn
across it for a thin lens), and the selected pixel's cone.  Over it, the sample paths
through the selected pixel: light sub-path vertices x_0 … x_{s−1} in orange, camera
sub-path vertices x_s … x_k in blue, the connection edge x_{s−1} x_s dashed.  The
selected path is drawn boldly and labelled, the others faintly.

Right, the image strips of the chosen length k (one column per pixel): the combined
image, then for every technique s its unweighted estimate f/p_s (same exposure as the
combined image) and its MIS weight per pixel (weighted / unweighted, 0 … 1).  Below,
the numbers: each technique's estimate of the selected pixel, and for the selected
path its contribution, p_{s'}(x̄) under every technique s' and the MIS weights.

Mouse and keys: click a strip pixel to select it (a technique's strip also selects the
technique); drag a light; scroll over a light (or the light-size slider) to resize
it; scroll over the other sliders to step them; n / p (or → / ←) for the next or
previous path; [ / ] for the pixel to the left or right; e to re-expose.

Every handler calls one :class:`InspectorState` method and then :meth:`redraw`; a
timer (``fig.canvas.new_timer``) runs one more progressive pass per tick until the
render reaches its sample count.  :class:`Inspector`'s ``click_pixel``,
``drag_light``, ``scroll_light``, ``press_key``, ``set_length`` … drive the same
handlers with synthesized events, for tests and for scripted figures.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.backend_bases import KeyEvent, MouseEvent
from matplotlib.colors import PowerNorm
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from matplotlib.widgets import RadioButtons, Slider

from ..technique import Technique
from ..figures.draw import (CAMERA, CAMERA_FILL, CAMERA_PATH, CONNECTION, DIELECTRIC, DIFFUSE,
                            EMITTER, EMITTER_EDGE, GLOSSY, GLOW, LIGHT_PATH, MIRROR)
from ..figures.page import BACKGROUND, INK, MUTED
from ..kernels.mis import HEURISTICS
from .state import InspectorState


def _rgb(c):
    return tuple(v / 255 for v in c)


BG, FG, GREY = _rgb(BACKGROUND), _rgb(INK), _rgb(MUTED)
WARM, COOL, DARK = _rgb(LIGHT_PATH), _rgb(CAMERA_PATH), _rgb(CONNECTION)
ACCENT = (0.85, 0.1, 0.45)          # the selected pixel, everywhere
WEIGHT_CMAP = "viridis"
MONO = "DejaVu Sans Mono"

def _halo(width=3.0):
    return [patheffects.withStroke(linewidth=width, foreground=BG)]


class InspectorView:
    """The figure's axes and artists, and :meth:`redraw`, which makes them show the state."""

    def __init__(self, state: InspectorState, fig=None, figsize=(16, 9), max_length: int = 6):
        self.state = state
        self.max_length = max(max_length, state.length)
        self.fig = fig if fig is not None else plt.figure(figsize=figsize, facecolor=BG)
        self.fig.set_facecolor(BG)
        f = self.fig
        self.title = f.text(0.01, 0.975, "", fontsize=17, weight="bold", color=FG, va="center")
        self.status = f.text(0.985, 0.978, "", fontsize=12, color=GREY, ha="right", va="center")
        self.scene_ax = f.add_axes([0.01, 0.33, 0.41, 0.595])
        # the technique buttons: placed beside their strips by _layout_strips
        self.tech_ax = f.add_axes([0.425, 0.40, 0.11, 0.53], facecolor=BG)
        self.strip_ax = f.add_axes([0.59, 0.40, 0.395, 0.53], facecolor=BG)
        self.est_ax = f.add_axes([0.43, 0.015, 0.245, 0.32], facecolor=BG)
        self.path_ax = f.add_axes([0.685, 0.015, 0.30, 0.32], facecolor=BG)
        self.mis_ax = f.add_axes([0.01, 0.01, 0.10, 0.14], facecolor=BG)
        self.help_ax = f.add_axes([0.12, 0.01, 0.30, 0.16], facecolor=BG)
        self.length_ax = f.add_axes([0.07, 0.285, 0.22, 0.028], facecolor=BG)
        self.spp_ax = f.add_axes([0.07, 0.245, 0.22, 0.028], facecolor=BG)
        self.size_ax = f.add_axes([0.07, 0.205, 0.22, 0.028], facecolor=BG)
        for ax in (self.tech_ax, self.est_ax, self.path_ax, self.mis_ax, self.help_ax):
            ax.set_axis_off()
        self.white = None            # the exposure: radiance drawn as white
        self._white_key = None
        self.active_light = 0        # the light the size slider and scroll act on
        self.light_artists: list = []
        self._light_extra: list = []
        self.path_artists: list[dict] = []
        self.table_rows: list[dict] = []
        self.estimate_rows: list[dict] = []
        self._table_artists: list = []
        self.strip_rows: list[dict] = []
        self.strip_images: dict = {}
        self._strip_key = None
        self._dynamic_scene: list = []
        self._draw_static_scene()
        self._draw_help()

    # --- the scene ----------------------------------------------------------------------

    def _draw_static_scene(self):
        ax, st = self.scene_ax, self.state
        ax.set_facecolor((1, 1, 1))
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        for sp in ax.spines.values():
            sp.set_color((0.8, 0.8, 0.8))
        scene = st.base_scene
        lo, hi = scene.bounds()
        pts = [lo, hi] + [np.asarray(l.centre) for l in st.lights]
        lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
        pad = 0.06 * max(hi - lo)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        self.size = float(np.hypot(*(hi - lo)))
        light_shapes = set(st.light_shapes)
        for i, sh in enumerate(scene.shapes):
            if i in light_shapes:
                continue
            a, b = sh.segments()
            for p, q, mname in zip(a, b, sh.materials):
                self._draw_segment(ax, p, q, scene.materials[mname])
        self._draw_camera()

    def _draw_segment(self, ax, p, q, m, artists=None):
        """One segment in its material's style; returns the artists."""
        out = []
        e = q - p
        n = np.array([e[1], -e[0]]) / math.hypot(*e)       # the front normal
        d = 0.012 * self.size
        if m.emission > 0:
            sides = {"both": (1, -1), "front": (1,), "back": (-1,)}[m.emission_side]
            for sgn in sides:
                for frac, alpha in ((1.0, 0.18), (0.55, 0.3)):
                    quad = np.array([p, q, q + sgn * frac * 1.6 * d * n, p + sgn * frac * 1.6 * d * n])
                    out.append(ax.add_patch(Polygon(quad, closed=True, facecolor=_rgb(GLOW),
                                                    edgecolor="none", alpha=alpha, zorder=2)))
            out += ax.plot(*np.array([p, q]).T, color=_rgb(EMITTER_EDGE), lw=6.5,
                           solid_capstyle="butt", zorder=3)
            out += ax.plot(*np.array([p, q]).T, color=_rgb(EMITTER), lw=4.0,
                           solid_capstyle="butt", zorder=3)
            return out
        if m.type == "diffuse":
            out += ax.plot(*np.array([p, q]).T, color=_rgb(DIFFUSE), lw=1.2 + 2.5 * m.albedo,
                           solid_capstyle="round", zorder=3)
        elif m.type == "mirror":
            ticks = []
            ell = math.hypot(*e)
            for u in np.arange(0.5 * d, ell, 1.2 * d) / ell:
                base = p + u * e
                ticks.append([base, base - 0.9 * d * n - 0.5 * d * e / ell])
            for t in ticks:
                out += ax.plot(*np.array(t).T, color=_rgb(MIRROR), lw=1.0, zorder=2)
            out += ax.plot(*np.array([p, q]).T, color=_rgb(MIRROR), lw=3.2, zorder=3)
        elif m.type == "dielectric":
            quad = np.array([p, q, q - 1.2 * d * n, p - 1.2 * d * n])
            out.append(ax.add_patch(Polygon(quad, closed=True, facecolor=_rgb(DIELECTRIC),
                                            edgecolor="none", alpha=0.25, zorder=2)))
            out += ax.plot(*np.array([p, q]).T, color=_rgb(DIELECTRIC), lw=2.6, zorder=3)
        else:
            out += ax.plot(*np.array([p, q]).T, color=_rgb(GLOSSY), lw=3.0, zorder=3)
        return out

    def _draw_camera(self):
        ax, cam = self.scene_ax, self.state.scene.camera
        c, d, r = np.asarray(cam.position), cam.direction, cam.right
        L = 0.11 * self.size
        T = cam.tan_half
        wedge = [c, c + L * (d - T * r) / math.hypot(1, T), c + L * (d + T * r) / math.hypot(1, T)]
        ax.add_patch(Polygon(wedge, closed=True, facecolor=_rgb(CAMERA_FILL), edgecolor=_rgb(CAMERA),
                             lw=1.2, alpha=0.55, zorder=4))
        if cam.type == "thin_lens":
            a = cam.aperture
            ax.plot(*np.array([c - 0.5 * a * r, c + 0.5 * a * r]).T, color=_rgb(CAMERA), lw=4,
                    solid_capstyle="butt", zorder=5)
            f = cam.focus_distance
            ax.plot(*np.array([c + f * (d - T * r), c + f * (d + T * r)]).T, color=_rgb(CAMERA),
                    lw=0.8, ls=":", alpha=0.6, zorder=2)
        body = [c - 0.02 * self.size * d + s * 0.014 * self.size * r for s in (-1, 1)]
        ax.plot(*np.array(body).T, color=_rgb(CAMERA), lw=7, solid_capstyle="butt", zorder=5)
        ax.plot(*c, "o", color=_rgb(CAMERA), ms=4, zorder=6)

    def _pixel_cone(self, j):
        cam = self.state.scene.camera
        c, d, r = np.asarray(cam.position), cam.direction, cam.right
        T, du = cam.tan_half, cam.pixel_width
        L = 1.5 * self.size
        u0, u1 = -T + j * du, -T + (j + 1) * du
        dirs = [(d + u * r) / math.hypot(1, u) for u in (u0, u1)]
        return np.array([c, c + L * dirs[0], c + L * dirs[1]])

    def _draw_dynamic_scene(self):
        """The lights, the selected pixel's cone and the sample paths."""
        for a in self._dynamic_scene:
            a.remove()
        self._dynamic_scene = []
        ax, st = self.scene_ax, self.state
        add = self._dynamic_scene.append
        cone = self._pixel_cone(st.pixel)
        add(ax.add_patch(Polygon(cone, closed=True, facecolor=ACCENT, edgecolor="none",
                                 alpha=0.12, zorder=1)))
        for edge in (cone[[0, 1]], cone[[0, 2]]):
            add(ax.plot(*edge.T, color=ACCENT, lw=0.7, alpha=0.5, zorder=1)[0])
        # lights
        self.light_artists = []
        for i, spec in enumerate(st.lights):
            pts = spec.points()
            if spec.kind == "point":
                art = ax.plot(*pts[0], marker="*", ms=22, color=_rgb(EMITTER),
                              markeredgecolor=_rgb(EMITTER_EDGE), markeredgewidth=1.5, zorder=7)[0]
            else:
                q = np.vstack([pts, pts[:1]]) if spec.closed else pts
                mats = spec.segment_materials(i)[0]
                for a, b, m in zip(q[:-1], q[1:], mats):
                    self._dynamic_scene.extend(self._draw_segment(ax, a, b, m))
                art = ax.plot(*q.T, color=_rgb(EMITTER), lw=4.0, solid_capstyle="butt", zorder=7)[0]
                if spec.size < 0.03 * self.size:      # too small to see or grab: mark it
                    add(ax.plot(*np.asarray(spec.centre), marker="o", ms=13, color=_rgb(EMITTER),
                                markeredgecolor=_rgb(EMITTER_EDGE), alpha=0.55, zorder=6)[0])
            self.light_artists.append(art)
            add(art)
        # paths
        self.path_artists = []
        sel = st.selected_path
        for p in st.visible_paths():
            self.path_artists.append(self._draw_path(p, selected=p is sel))

    def _draw_path(self, p, selected: bool) -> dict:
        ax = self.scene_ax
        lw, ms, alpha, z = (3.0, 8, 1.0, 12) if selected else (1.4, 5, 0.45, 9)
        out = {"path": p, "selected": selected, "labels": []}
        L, C = p.light_vertices, p.camera_vertices
        out["light"] = ax.plot(L[:, 0], L[:, 1], "-o", color=WARM, lw=lw, ms=ms, alpha=alpha,
                               markeredgecolor="white", markeredgewidth=0.8, zorder=z)[0]
        out["camera"] = ax.plot(C[:, 0], C[:, 1], "-o", color=COOL, lw=lw, ms=ms, alpha=alpha,
                                markeredgecolor="white", markeredgewidth=0.8, zorder=z)[0]
        conn = p.connection
        out["connection"] = None if conn is None else ax.plot(
            conn[:, 0], conn[:, 1], ls=(0, (4, 3)), color=DARK, lw=lw * 0.8, alpha=alpha, zorder=z)[0]
        arts = [out["light"], out["camera"]] + ([out["connection"]] if conn is not None else [])
        if selected:
            offset = 0.025 * self.size
            centre = p.positions.mean(axis=0)
            for i, x in enumerate(p.positions):
                away = x - centre
                away = away / (np.hypot(*away) or 1.0)
                color = WARM if i < p.s else COOL
                txt = ax.text(*(x + offset * away), f"$x_{{{i}}}$", color=color, fontsize=15,
                              ha="center", va="center", zorder=z + 1, path_effects=_halo(4))
                out["labels"].append(txt)
                arts.append(txt)
        self._dynamic_scene.extend(arts)
        return out

    # --- strips -------------------------------------------------------------------------

    #: height of one strip group (the combined image, or a technique's f/p and w rows)
    GROUP = 2.2

    def _layout_strips(self, im):
        """Rows: the combined image, then (unweighted, weight) for every technique.

        Every group is GROUP high, so that the technique buttons, evenly spaced by
        RadioButtons, can sit beside their strips (see :meth:`technique_axes_position`).
        """
        ax = self.strip_ax
        for a in list(ax.images) + list(ax.patches) + list(ax.texts) + list(ax.lines):
            a.remove()
        for child in list(ax.child_axes):
            child.remove()
        self.strip_rows, self.strip_images = [], {}
        k, P = im.length, len(im.image)
        H = self.GROUP
        ticks, labels = [], []
        self.strip_rows.append(dict(kind="image", s=None, y0=0.15, y1=1.8))
        for s in im.s:
            y = (1 + int(s)) * H
            self.strip_rows.append(dict(kind="unweighted", s=int(s), y0=y + 0.15, y1=y + 1.2))
            self.strip_rows.append(dict(kind="weight", s=int(s), y0=y + 1.27, y1=y + 1.8))
        for row in self.strip_rows:
            ticks.append(0.5 * (row["y0"] + row["y1"]))
            labels.append({"image": "combined", "unweighted": "f/p", "weight": "w"}[row["kind"]])
        n_groups = k + 3
        self._strip_height = n_groups * H
        ax.set_xlim(0, P)
        ax.set_ylim(n_groups * H - 0.1, -0.45)
        ax.set_yticks(ticks, labels)
        for lab, row in zip(ax.get_yticklabels(), self.strip_rows):
            lab.set_fontsize(12 if row["kind"] != "weight" else 11)
            lab.set_color(FG if row["kind"] != "weight" else GREY)
        ax.tick_params(axis="y", length=0, pad=5)
        ax.tick_params(axis="x", labelsize=10, colors=GREY)
        ax.set_xlabel("pixel j", fontsize=11, color=GREY, labelpad=1)
        for sp in ax.spines.values():
            sp.set_visible(False)
        norm = PowerNorm(1 / 2.2, vmin=0, vmax=1, clip=True)
        for row in self.strip_rows:
            extent = (0, P, row["y1"], row["y0"])
            s = row["s"]
            if row["kind"] != "image" and not im.can_sample[s]:
                ax.add_patch(Rectangle((0, row["y0"]), P, row["y1"] - row["y0"],
                                       facecolor=(0.93, 0.93, 0.91), edgecolor=(0.72, 0.72, 0.7),
                                       hatch="///", lw=0.5, zorder=1))
                if row["kind"] == "unweighted":
                    ax.text(P / 2, 0.5 * (row["y0"] + row["y1"]), "cannot sample: " + im.why_not[s],
                            ha="center", va="center", fontsize=11, color=GREY, zorder=2,
                            path_effects=_halo(3))
                continue
            if row["kind"] == "weight":
                img = ax.imshow(np.zeros((1, P)), cmap=WEIGHT_CMAP, vmin=0, vmax=1, extent=extent,
                                aspect="auto", interpolation="nearest", zorder=1)
            else:
                img = ax.imshow(np.zeros((1, P)), cmap="gray", norm=norm, extent=extent,
                                aspect="auto", interpolation="nearest", zorder=1)
            self.strip_images[(row["kind"], s)] = img
        # the selected pixel, the selected technique, a legend for each colour scale
        top, bottom = 0.0, n_groups * H - 0.3
        self._pixel_box = ax.add_patch(Rectangle((0, top), 1, bottom - top, fill=False,
                                                 edgecolor=ACCENT, lw=2.0, zorder=5, clip_on=False))
        self._pixel_mark = ax.plot([0.5], [top - 0.05], marker="v", ms=11, color=ACCENT, zorder=6,
                                   clip_on=False)[0]
        self._tech_box = ax.add_patch(Rectangle((0, 0), P, 1, fill=False, edgecolor=ACCENT, lw=1.5,
                                                zorder=4, visible=False, clip_on=False))
        cax = ax.inset_axes([0.86, 1.012, 0.14, 0.018])
        cax.imshow(np.linspace(0, 1, 64)[None, :], cmap=WEIGHT_CMAP, aspect="auto",
                   extent=(0, 1, 0, 1))
        cax.set_xticks([])
        cax.set_yticks([])
        for sp in cax.spines.values():
            sp.set_visible(False)
        for x, txt, ha in ((-0.04, "weight  0", "right"), (1.04, "1", "left")):
            cax.text(x, 0.5, txt, transform=cax.transAxes, ha=ha, va="center", fontsize=10.5,
                     color=GREY)
        self._exposure_text = ax.text(0, 1.012, "", transform=ax.transAxes, fontsize=10.5,
                                      color=GREY, va="bottom")
        self._strip_key = (im.length, tuple(im.can_sample))
        self.tech_ax.set_position(self.technique_axes_position(n_groups))

    def technique_axes_position(self, n_buttons: int):
        """Figure rectangle for n evenly spaced radio buttons centred on the strip groups.

        RadioButtons puts button i at height 1 − (i + 1)/(n + 1) of its axes; the
        groups' centres are GROUP apart, so the axes is (n + 1)·GROUP high, starting
        one GROUP above the first group's centre.
        """
        ax, H = self.strip_ax, self.GROUP
        centre0 = 0.5 * (0.15 + 1.8)
        to_fig = ax.transData + self.fig.transFigure.inverted()
        y_top = to_fig.transform((0, centre0 - H))[1]
        y_bot = to_fig.transform((0, centre0 + n_buttons * H))[1]
        x0, w = 0.425, 0.11
        return [x0, y_bot, w, y_top - y_bot]

    def strip_row(self, kind: str, s=None) -> dict:
        return next(r for r in self.strip_rows if r["kind"] == kind and r["s"] == s)

    def _update_strips(self, im):
        if self._strip_key != (im.length, tuple(im.can_sample)):
            self._layout_strips(im)
        if self.white is None or self._white_key != im.length:
            pos = im.image[np.isfinite(im.image) & (im.image > 0)]
            self.white = float(np.percentile(pos, 99)) if pos.size else 1.0
            self._white_key = im.length
        w = self.white if self.white > 0 else 1.0
        weights = im.weights
        for (kind, s), img in self.strip_images.items():
            if kind == "image":
                img.set_data(im.image[None, :] / w)
            elif kind == "unweighted":
                img.set_data(im.unweighted[s][None, :] / w)
            else:
                img.set_data(weights[s][None, :])
        j = self.state.pixel
        self._pixel_box.set_x(j)
        self._pixel_mark.set_xdata([j + 0.5])
        s = self.state.technique
        if s is None:
            self._tech_box.set_visible(False)
        else:
            r0, r1 = self.strip_row("unweighted", s), self.strip_row("weight", s)
            P = len(im.image)
            self._tech_box.set_bounds(-0.006 * P, r0["y0"] - 0.1, 1.012 * P, r1["y1"] - r0["y0"] + 0.2)
            self._tech_box.set_visible(True)
        self._exposure_text.set_text(f"radiance: white = {self.white:.3g} W·m⁻¹·rad⁻¹ (sRGB)")

    # --- numbers --------------------------------------------------------------------------

    def _update_tables(self, im):
        """The numbers under the strips: the selected pixel's, and the selected path's."""
        for a in self._table_artists:
            a.remove()
        self._table_artists = []
        self._pixel_table(im)
        self._path_table()

    #: line height of the tables, in axes fractions
    LINE = 1.0 / 11.5

    def _table_text(self, ax, x, y, s, **kw):
        """A line of a table (monospace unless ``family`` says otherwise), kept for removal."""
        kw.setdefault("fontsize", 11.5)
        kw.setdefault("family", MONO)
        kw.setdefault("color", FG)
        t = ax.text(x, y, s, transform=ax.transAxes, va="top", **kw)
        self._table_artists.append(t)
        return t

    def _pixel_table(self, im):
        """The selected pixel: every technique's estimate and weight."""
        st = self.state
        k, j, S = st.length, st.pixel, st.length + 2
        line, text = self.LINE, self._table_text
        ax = self.est_ax
        text(ax, 0, 1.0, f"pixel j = {j}", fontsize=14, weight="bold", family="DejaVu Sans")
        text(ax, 0, 1 - line, f"combined I = {im.image[j]:.4g} ± {im.image_stderr[j]:.2g}",
             color=ACCENT)
        text(ax, 0, 1 - 2.2 * line, f"{'s':>2} {'t':>2} {'f/p_s  (± stderr)':<20} {'w':>5}", color=GREY)
        self.estimate_rows = []
        weights = im.weights
        for s in range(S):
            y = 1 - (3.2 + s) * line
            bold = "bold" if s == st.technique else "normal"
            if not im.can_sample[s]:
                row = f"{s:>2} {k + 1 - s:>2}  cannot sample"
                t = text(ax, 0, y, row, color=GREY, weight=bold)
            else:
                est = f"{im.unweighted[s, j]:.4g} ± {im.unweighted_stderr[s, j]:.2g}"
                row = f"{s:>2} {k + 1 - s:>2} {est:<20} {weights[s, j]:5.3f}"
                t = text(ax, 0, y, row, weight=bold)
            self.estimate_rows.append(dict(s=s, text=t))

    def _path_table(self):
        """The selected path: its pdf under every technique, the sample counts and weights."""
        st = self.state
        k, j, S = st.length, st.pixel, st.length + 2
        line, text = self.LINE, self._table_text
        ax = self.path_ax
        p = st.selected_path
        self.table_rows = []
        if p is None:
            which = "every technique" if st.technique is None else f"technique s={st.technique}"
            text(ax, 0, 1.0, "no sample path", fontsize=14, weight="bold", family="DejaVu Sans")
            text(ax, 0, 1 - line, f"{which} built no path through pixel {j}", color=GREY)
            text(ax, 0, 1 - 2 * line, f"in {st.pixel_paths.pairs} sub-path pairs", color=GREY)
            return
        paths = st.visible_paths()
        n = paths.index(p) + 1
        text(ax, 0, 1.0, f"path by s={p.s}, t={p.t}  ({n} of {len(paths)}, n/p: next)",
             fontsize=14, weight="bold", family="DejaVu Sans")
        text(ax, 0, 1 - line, f"f/p_s = {p.value:.4g}   w_s = {p.weight:.3f}   "
             f"w·f/p = {p.weighted:.4g}", color=ACCENT)
        text(ax, 0, 1 - 2.2 * line, f"{'s':>2} {'t':>2} {'p_s(x̄)':>10} {'n_s':>4} {'w_s':>6}",
             color=GREY)
        bar_x, bar_w = 0.60, 0.30
        for s in range(S):
            y = 1 - (3.2 + s) * line
            bold = "bold" if s == p.s else "normal"
            if p.can_sample[s]:
                pdf_txt = f"{p.pdfs[s]:10.3e}"
                w_txt = f"{p.weights[s]:6.3f}"
                color = FG
            else:
                pdf_txt = f"{'—':>10}"
                w_txt = f"{p.weights[s]:6.3f}"
                color = GREY
            flag = "" if abs(p.weights[s] - p.fast_weights[s]) <= 1e-6 + 1e-6 * abs(p.weights[s]) \
                else f"  ≠ {p.fast_weights[s]:.3f}"
            t = text(ax, 0, y, f"{s:>2} {k + 1 - s:>2} {pdf_txt} {p.counts[s]:>4} {w_txt}{flag}",
                     color=color, weight=bold)
            bar_bg = Rectangle((bar_x, y - 0.7 * line), bar_w, 0.55 * line, transform=ax.transAxes,
                               facecolor=(0.9, 0.9, 0.88), edgecolor="none")
            bar = Rectangle((bar_x, y - 0.7 * line), bar_w * float(np.clip(p.weights[s], 0, 1)),
                            0.55 * line, transform=ax.transAxes,
                            facecolor=plt.get_cmap(WEIGHT_CMAP)(float(np.clip(p.weights[s], 0, 1))),
                            edgecolor="none")
            ax.add_patch(bar_bg)
            ax.add_patch(bar)
            self._table_artists += [bar_bg, bar]
            self.table_rows.append(dict(s=s, pdf=pdf_txt.strip(), weight=w_txt.strip(), text=t,
                                        bar=bar))
        total = float(np.sum(p.weights))
        text(ax, 0, 1 - (3.4 + S) * line, f"Σ w_s = {total:.3f}   ({st.mis} heuristic"
             + (f", β = {st.beta:g})" if st.mis == "power" else ")"), color=GREY)
        pp = st.pixel_paths
        text(ax, 0, 1 - (4.5 + S) * line,
             f"drawn ∝ f/p_s from the {pp.found.get(p.s, 0)} path"
             f"{'' if pp.found.get(p.s, 0) == 1 else 's'} s={p.s} built in {pp.pairs} sub-path pairs",
             color=GREY, fontsize=10, family="DejaVu Sans")

    # --- help, title ------------------------------------------------------------------------

    def _draw_help(self):
        lines = [
            ("click", "a strip pixel: inspect it"),
            ("drag", "a light: move it"),
            ("scroll", "on a light: resize it"),
            ("n / p", "next / previous path"),
            ("[ / ]", "pixel left / right"),
        ]
        ax = self.help_ax
        for i, (key, what) in enumerate(lines):
            y = 0.93 - i * 0.19
            ax.text(0.02, y, key, fontsize=11, weight="bold", color=FG, va="top", transform=ax.transAxes)
            ax.text(0.24, y, what, fontsize=11, color=GREY, va="top", transform=ax.transAxes)
        legend = [Line2D([], [], color=WARM, marker="o", lw=2.5, label=r"light sub-path $x_0 \ldots x_{s-1}$"),
                  Line2D([], [], color=COOL, marker="o", lw=2.5, label=r"camera sub-path $x_s \ldots x_k$"),
                  Line2D([], [], color=DARK, ls=(0, (4, 3)), lw=2, label=r"connection $x_{s-1}\,x_s$")]
        self.fig.legend(handles=legend, loc="upper left", bbox_to_anchor=(0.005, 0.958), fontsize=12,
                        ncols=3, frameon=False, handlelength=2.2, columnspacing=1.4)

    def _update_title(self, im):
        st = self.state
        tech = "all techniques" if st.technique is None else \
            f"technique s={st.technique}, t={st.length + 1 - st.technique}: " \
            f"{Technique(st.length, st.technique).name}"
        self.title.set_text(f"{st.scene.name} · length k = {st.length} · {tech}")
        state = "refining…" if not st.done else "done"
        self.status.set_text(f"{im.spp} spp in {len(st.passes)} passes, {im.seconds:.2f} s · {state} · "
                             f"{st.mis} heuristic")

    # --- everything ---------------------------------------------------------------------------

    def redraw(self):
        """Make every artist show the state, then ask the canvas to draw."""
        im = self.state.images()
        self._update_strips(im)
        self._draw_dynamic_scene()
        self._update_tables(im)
        self._update_title(im)
        self.fig.canvas.draw_idle()


class Inspector:
    """The live inspector: an :class:`InspectorState`, its figure, widgets and events.

    ``Inspector(scene, length=3, technique=None, mis="balance", spp=1024, seed=0)``;
    ``.state``, ``.fig``, ``.view``.  ``live=False`` never starts the refinement timer
    (call :meth:`refine` instead), as in headless use.
    """

    SPP_LOG2 = (0, 14)

    def __init__(self, scene, length: int = 3, technique=None, mis: str = "balance",
                 spp: int = 1024, seed: int = 0, beta: float = 2.0, pixel=None, fig=None,
                 figsize=(16, 9), max_length: int = 6, live: bool = True, **state_options):
        self.state = InspectorState(scene, length=length, technique=technique, mis=mis, spp=spp,
                                    seed=seed, beta=beta, pixel=pixel, **state_options)
        self.view = InspectorView(self.state, fig=fig, figsize=figsize, max_length=max_length)
        self.fig = self.view.fig
        self.live = live
        self._drag = None
        self._syncing = False
        self.drag_render_seconds: list[float] = []   # first-pass times during drags
        self._make_widgets()
        canvas = self.fig.canvas
        self._cids = [canvas.mpl_connect("button_press_event", self._on_press),
                      canvas.mpl_connect("motion_notify_event", self._on_motion),
                      canvas.mpl_connect("button_release_event", self._on_release),
                      canvas.mpl_connect("scroll_event", self._on_scroll),
                      canvas.mpl_connect("key_press_event", self._on_key)]
        self.timer = canvas.new_timer(interval=40)
        self.timer.add_callback(self._on_timer)
        self.redraw()
        self._kick()

    # --- widgets ------------------------------------------------------------------------------

    def _make_widgets(self):
        v, st = self.view, self.state
        style = dict(color=COOL, track_color=(0.88, 0.88, 0.86), initcolor="none")
        self.length_slider = Slider(v.length_ax, "length k", 1, v.max_length, valinit=st.length,
                                    valstep=1, valfmt="%d", **style)
        self.spp_slider = Slider(v.spp_ax, "spp", *self.SPP_LOG2,
                                 valinit=round(math.log2(st.spp)), valstep=1, **style)
        lo, hi = self._size_range()
        size0 = st.lights[0].size if st.lights else 0.0
        self.size_slider = Slider(v.size_ax, "light size", lo, hi, valinit=self._size_to_slider(size0),
                                  **style)
        for s in (self.length_slider, self.spp_slider, self.size_slider):
            s.label.set_fontsize(12)
            s.valtext.set_fontsize(12)
        if not st.lights:
            self.size_slider.set_active(False)
            self.size_slider.valtext.set_text("no movable light")
        self.length_slider.on_changed(self._on_length)
        self.spp_slider.on_changed(self._on_spp)
        self.size_slider.on_changed(self._on_size)
        v.mis_ax.set_title("MIS heuristic", fontsize=12, loc="left", color=FG, pad=2)
        names = list(HEURISTICS)
        self.mis_radio = RadioButtons(v.mis_ax, names, active=names.index(st.mis),
                                      activecolor=ACCENT, label_props=dict(fontsize=[11.5]))
        self.mis_radio.on_clicked(self._on_mis)
        self.tech_radio = None
        self._make_technique_radio()
        self._sync_widgets()

    def _make_technique_radio(self):
        ax, st = self.view.tech_ax, self.state
        if self.tech_radio is not None:
            self.tech_radio.disconnect_events()
            ax.clear()
            ax.set_axis_off()
        k = st.length
        labels = ["all"] + [f"s={s} t={k + 1 - s}" for s in range(k + 2)]
        active = 0 if st.technique is None else st.technique + 1
        self.tech_radio = RadioButtons(ax, labels, active=active, activecolor=ACCENT,
                                       label_props=dict(fontsize=[12], family=[MONO]))
        for s, lab in enumerate(self.tech_radio.labels[1:]):
            ax.text(lab.get_position()[0], lab.get_position()[1], "\n" + Technique(k, s).name,
                    transform=ax.transAxes, fontsize=10, color=GREY, va="top", ha="left",
                    linespacing=0.9)
            lab.set_va("bottom")
        self.tech_radio.on_clicked(self._on_technique)
        self._tech_radio_length = k

    def _size_range(self):
        D = self.view.size
        return math.log10(D / 2000), math.log10(D / 2)

    def _size_to_slider(self, size):
        lo, hi = self._size_range()
        return lo if size <= 0 else float(np.clip(math.log10(size), lo, hi))

    def _slider_to_size(self, v):
        lo, _ = self._size_range()
        return 0.0 if v <= lo + 1e-9 else 10 ** v

    def _sync_widgets(self):
        """Widgets show the state (without firing their callbacks)."""
        was = self._syncing
        self._syncing = True
        try:
            if self._tech_radio_length != self.state.length:
                self._make_technique_radio()
            want = 0 if self.state.technique is None else self.state.technique + 1
            if self.tech_radio.value_selected != self.tech_radio.labels[want].get_text():
                self.tech_radio.set_active(want)
            if round(self.length_slider.val) != self.state.length:
                self.length_slider.set_val(self.state.length)
            self.spp_slider.valtext.set_text(f"{self.state.spp}")
            if self.state.lights:
                size = self.state.lights[self.view.active_light].size
                if abs(self._slider_to_size(self.size_slider.val) - size) > 1e-12 * (1 + size):
                    self.size_slider.set_val(self._size_to_slider(size))
                name = self.state.lights[self.view.active_light].name
                self.size_slider.valtext.set_text(("point" if size == 0 else f"{size:.3g}")
                                                  + f" · {name}"[:24])
        finally:
            self._syncing = was

    def redraw(self):
        self.view.redraw()
        self._sync_widgets()

    # --- handlers: each calls a state method, then redraws ---------------------------------------

    def _on_length(self, val):
        if self._syncing:
            return
        self.state.set_length(int(round(val)))
        self.redraw()
        self._kick()

    def _on_spp(self, val):
        if self._syncing:
            return
        self.state.set_spp(2 ** int(round(val)))
        self.redraw()
        self._kick()

    def _on_size(self, val):
        if self._syncing or not self.state.lights:
            return
        self.state.set_light_size(self.view.active_light, self._slider_to_size(val))
        self.redraw()
        self._kick()

    def _on_mis(self, label):
        if self._syncing:
            return
        self.state.set_mis(label)
        self.redraw()
        self._kick()

    def _on_technique(self, label):
        if self._syncing:
            return
        self.state.set_technique(None if label == "all" else int(label.split()[0][2:]))
        self.redraw()

    def _strip_hit(self, event):
        """(pixel, row) under a strip-axes event, or None."""
        if event.inaxes is not self.view.strip_ax or event.xdata is None:
            return None
        P = self.state.n_pixels
        j = int(np.clip(math.floor(event.xdata), 0, P - 1))
        row = next((r for r in self.view.strip_rows if r["y0"] - 0.05 <= event.ydata <= r["y1"] + 0.05),
                   None)
        return j, row

    def _light_tolerance(self):
        ax = self.view.scene_ax
        x0, x1 = ax.get_xlim()
        return 14 * (x1 - x0) / max(ax.bbox.width, 1)

    def _on_press(self, event):
        if event.button not in (1, None):
            return
        hit = self._strip_hit(event)
        if hit is not None:
            j, row = hit
            self.state.select_pixel(j)
            if row is not None and row["s"] is not None:
                self.state.set_technique(row["s"])
            self.redraw()
            return
        if event.inaxes is self.view.scene_ax and event.xdata is not None:
            xy = np.array([event.xdata, event.ydata])
            i = self.state.light_at(xy, self._light_tolerance())
            if i is not None:
                self.view.active_light = i
                self._drag = dict(light=i, offset=np.asarray(self.state.lights[i].centre) - xy,
                                  budget=self.state.max_pairs, moved=False)
                self.state.max_pairs = min(self.state.max_pairs, 1024)   # keep dragging smooth
                self._sync_widgets()

    def _on_motion(self, event):
        if self._drag is None or event.inaxes is not self.view.scene_ax or event.xdata is None:
            return
        d = self._drag
        self.state.move_light(d["light"], np.array([event.xdata, event.ydata]) + d["offset"])
        self.state.step()
        self.drag_render_seconds.append(self.state.first_render_seconds)
        d["moved"] = True
        self.redraw()

    def _on_release(self, event):
        if self._drag is None:
            return
        d, self._drag = self._drag, None
        self.state.max_pairs = d["budget"]
        if event.inaxes is self.view.scene_ax and event.xdata is not None:
            self.state.move_light(d["light"], np.array([event.xdata, event.ydata]) + d["offset"])
        elif d["moved"]:
            self.state.move_light(d["light"], self.state.lights[d["light"]].centre)
        else:
            return
        self.state.step()
        self.drag_render_seconds.append(self.state.first_render_seconds)
        self.redraw()
        self._kick()

    def _on_scroll(self, event):
        st, v = self.state, self.view
        if event.inaxes is v.scene_ax and event.xdata is not None and st.lights:
            i = st.light_at((event.xdata, event.ydata), self._light_tolerance())
            if i is None:
                return
            v.active_light = i
            self._scale_light(i, event.step)
        elif event.inaxes is v.size_ax and st.lights:
            self._scale_light(v.active_light, event.step)
        elif event.inaxes is v.length_ax:
            k = int(np.clip(st.length + np.sign(event.step), 1, v.max_length))
            st.set_length(k)
        elif event.inaxes is v.spp_ax:
            e = int(np.clip(round(math.log2(st.spp)) + np.sign(event.step), *self.SPP_LOG2))
            st.set_spp(2 ** e)
        else:
            return
        self.redraw()
        self._kick()

    def _scale_light(self, i, step):
        size = self.state.lights[i].size
        lo = 10 ** self._size_range()[0]
        if size == 0:
            new = 4 * lo if step > 0 else 0.0
        else:
            new = size * 1.25 ** step
            new = 0.0 if new < lo else min(new, 10 ** self._size_range()[1])
        self.state.set_light_size(i, new)

    def _on_key(self, event):
        st = self.state
        if event.key in ("n", "right"):
            st.select_path(st.path_index + 1)
        elif event.key in ("p", "left"):
            st.select_path(st.path_index - 1)
        elif event.key in ("]", "["):
            st.select_pixel(int(np.clip(st.pixel + (1 if event.key == "]" else -1), 0, st.n_pixels - 1)))
        elif event.key == "e":
            self.view.white = None
        else:
            return
        self.redraw()

    def _on_timer(self):
        if self.state.done:
            self.timer.stop()
            return
        self.state.step()
        self.redraw()

    def _kick(self):
        if self.live and not self.state.done:
            self.timer.start()

    # --- driving it from code: synthesized events through the same handlers ---------------------

    def _event(self, name, ax, xy, **kw):
        ax.apply_aspect()
        x, y = ax.transData.transform(xy)
        if name == "key_press_event":
            ev = KeyEvent(name, self.fig.canvas, kw["key"], x, y)
        else:
            ev = MouseEvent(name, self.fig.canvas, x, y, **kw)
        self.fig.canvas.callbacks.process(name, ev)
        return ev

    def click_pixel(self, j: int, technique=...):
        """Click pixel j of the combined strip, or of technique ``technique``'s strip."""
        row = self.view.strip_row("image") if technique is ... or technique is None \
            else self.view.strip_row("unweighted", technique)
        xy = (j + 0.5, 0.5 * (row["y0"] + row["y1"]))
        self._event("button_press_event", self.view.strip_ax, xy, button=1)
        self._event("button_release_event", self.view.strip_ax, xy, button=1)
        if technique is None and self.state.technique is not None:
            self.set_technique(None)

    def drag_light(self, i: int, to_xy, steps: int = 3):
        """Press on light i, move in ``steps`` motions to ``to_xy`` (its new centre), release."""
        start = np.asarray(self.state.lights[i].centre, float)
        grab = self._grab_point(i)
        to = np.asarray(to_xy, float) + (grab - start)
        ax = self.view.scene_ax
        self._event("button_press_event", ax, grab, button=1)
        for u in np.linspace(0, 1, steps + 1)[1:]:
            self._event("motion_notify_event", ax, grab + u * (to - grab), button=1)
        self._event("button_release_event", ax, to, button=1)

    def _grab_point(self, i):
        """A point on light i (its centre may lie off a bent polyline)."""
        spec = self.state.lights[i]
        pts = spec.points()
        if len(pts) == 1:
            return pts[0]
        return 0.5 * (pts[0] + pts[1])

    def scroll_light(self, i: int, steps: int = 1):
        self._event("scroll_event", self.view.scene_ax, self._grab_point(i),
                    button="up" if steps > 0 else "down", step=steps)

    def press_key(self, key: str):
        ax = self.view.scene_ax
        centre = (np.mean(ax.get_xlim()), np.mean(ax.get_ylim()))
        self._event("key_press_event", ax, centre, key=key)

    def set_length(self, k: int):
        self.length_slider.set_val(k)

    def set_spp(self, n: int):
        self.spp_slider.set_val(round(math.log2(n)))

    def set_mis(self, name: str):
        self.mis_radio.set_active(list(HEURISTICS).index(name))

    def set_technique(self, s):
        self.tech_radio.set_active(0 if s is None else s + 1)

    def set_light_size(self, size: float):
        """Move the light-size slider (it acts on the last light grabbed or scrolled)."""
        self.size_slider.set_val(self._size_to_slider(size))

    def refine(self, max_seconds: float | None = None):
        """What the timer does, synchronously: passes until done (or ``max_seconds``)."""
        import time
        start = time.perf_counter()
        while not self.state.done:
            self.state.step()
            if max_seconds is not None and time.perf_counter() - start > max_seconds:
                break
        self.redraw()

    def save(self, path, dpi: int = 120):
        """A PNG of the figure (16 × 9 in at 120 dpi: 1920 × 1080)."""
        self.fig.savefig(path, dpi=dpi, facecolor=self.fig.get_facecolor())

    def show(self):
        plt.show()

    def close(self):
        self.timer.stop()
        plt.close(self.fig)


def screenshot(scene, path, length: int = 3, spp: int = 256, pixel=None, technique=None,
               mis: str = "balance", seed: int = 0, dpi: int = 120, beta: float = 2.0) -> Inspector:
    """Render headless to ``spp``, select a pixel (default: one with paths of every technique
    that can sample the scene), save a PNG."""
    ins = Inspector(scene, length=length, spp=spp, seed=seed, mis=mis, beta=beta,
                    technique=technique, pixel=pixel, live=False)
    ins.refine()
    if pixel is None:
        ins.state.select_pixel(ins.state.suggest_pixel())
        ins.redraw()
    ins.save(path, dpi=dpi)
    return ins


def run(args) -> int:
    """``flatland inspect``: open the window, or save a screenshot with --screenshot.

    ``args`` carries the options that flatland/cli.py defines for ``inspect``: scene,
    length, spp, seed, pixel, technique, pixels, mis, beta, screenshot.
    """
    import sys

    from .. import load_scene
    from ..errors import SceneError

    if args.screenshot and not str(args.screenshot).lower().endswith(".png"):
        raise SceneError("--screenshot", f"a screenshot is a .png file, got {args.screenshot!r}")
    scene = load_scene(args.scene)
    if args.pixels is not None:
        scene = scene.with_camera(pixels=args.pixels)
    options = dict(length=args.length, spp=args.spp, seed=args.seed, mis=args.mis, beta=args.beta,
                   technique=args.technique, pixel=args.pixel)
    if args.screenshot:
        plt.switch_backend("Agg")
        ins = screenshot(scene, args.screenshot, **options)
        st = ins.state
        print(f"wrote {args.screenshot}: {scene.name}, length {st.length}, pixel {st.pixel}, "
              f"{st.rendered_spp} spp (first pass {st.first_render_seconds:.3f} s)")
        ins.close()
        return 0
    backend = plt.get_backend().lower()
    if backend in ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template"):
        print(f"flatland: error: matplotlib has no window to open (backend {backend!r}; no "
              "display?): use --screenshot FILE, or the Inspector class in Jupyter with "
              "%matplotlib widget (pip install ipympl)", file=sys.stderr)
        return 2
    ins = Inspector(scene, **options)
    ins.show()
    return 0
