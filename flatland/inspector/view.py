"""The inspector's figure: the scene with a pixel's paths, the technique strips, the numbers.

Left, the scene: surfaces coloured by material (diffuse grey, mirror silver, dielectric
blue, glossy gold, emitters yellow with a glow on the side they emit from), point
lights as suns, the camera as a wedge as wide as its field of view (the lens drawn
across it for a thin lens), and what the selected pixel sees (its cone, up to the first
surface).  Over it, the sample paths through the selected pixel: light sub-path
vertices x_0 … x_{s−1} in orange, camera sub-path vertices x_s … x_k in blue, the
connection edge x_{s−1} x_s dashed.  The selected path is drawn boldly and labelled.

Right, the image strips of the chosen length k (one column per pixel): the combined
image I, then for every technique s its unweighted estimate f/p_s (same exposure as
the combined image) and its *share* of the combined pixel, w·f/p_s ÷ I (0 … 1; the
shares of a pixel sum to 1).  Below, two tables that never mix their quantities:

* the pixel table — per technique, estimates of the whole pixel: f/p_s, the weighted
  w·f/p_s and the share; Σ share = 1;
* the path table — one path x̄: its pdf p_{s'}(x̄) under every technique s' and its
  MIS weights w_{s'}(x̄), Σ_{s'} w_{s'}(x̄) = 1.

A technique's share of a pixel is the weighted average of its path weights over the
paths that reach the pixel, so a technique can hold weight 0.66 on one path and a
share of 0.001 of the pixel: the share is what the strips and the pixel table show.

:class:`InspectorView` owns the axes and the artists and makes them show an
:class:`InspectorState`: :meth:`InspectorView.update` sets the data of artists made
once (strips, tables, path lines, labels), and makes new ones only when the layout
changes (the length, the canvas size) or a light moves.  Its panels' rectangles come
from :func:`flatland.inspector.layout.compute_layout`, recomputed when the canvas is
resized.  Hooks for other views: :meth:`set_backdrop` puts an image under the scene.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.colors import Normalize, PowerNorm
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from ..figures.draw import (CAMERA, CAMERA_FILL, CAMERA_PATH, CONNECTION, DIELECTRIC, DIFFUSE,
                            EMITTER, EMITTER_EDGE, GLOSSY, GLOW, LIGHT_PATH, MIRROR)
from ..figures.page import BACKGROUND, INK, MUTED
from ..technique import Technique, vertex_name
from .layout import compute_layout
from .state import InspectorState
from .strip_image import StripImage
from .text import cache_glyphs


#: a technique that misses path classes of the selected pixel (its row in the pixel table)
MISSED = "#9a4a22"


def _classes_line(classes, limit: int = 56) -> str:
    """"classes LDSE 58% (not s=2,3) · LDDE 30% · …": the pixel's path classes in
    Heckbert's compact notation, largest share first, as many as fit in ``limit``."""
    out = "classes"
    for n, (name, share, unable) in enumerate(classes):
        part = f" {name.replace(' ', '')} {100 * share:.0f}%"
        if unable:
            part += f" (not s={','.join(map(str, unable))})"
        part = part if n == 0 else " ·" + part
        if len(out) + len(part) > limit - 2:
            return out + " …"
        out += part
    return out


def _row_name(tq: Technique) -> str:
    """The first five characters of a table row: " s  t" of a connection, " m x₂" of merging
    at x₂ (the footnotes say what m means)."""
    if tq.is_merge:
        return f"{'m':>2} {vertex_name(tq.vertex):>2}"
    return f"{tq.s:>2} {tq.t:>2}"


def _rgb(c):
    return tuple(v / 255 for v in c)


BG, FG, GREY = _rgb(BACKGROUND), _rgb(INK), _rgb(MUTED)
WARM, COOL, DARK = _rgb(LIGHT_PATH), _rgb(CAMERA_PATH), _rgb(CONNECTION)
ACCENT = (0.85, 0.1, 0.45)          # the selected pixel, everywhere
SHARE_CMAP = "viridis"
#: (colour map, norm) of the radiance strips (sRGB-like γ, white = the exposure) and of
#: the share strips
STRIP_COLOURS = ((plt.get_cmap("gray"), PowerNorm(1 / 2.2, vmin=0, vmax=1, clip=True)),
                 (plt.get_cmap(SHARE_CMAP), Normalize(vmin=0, vmax=1)))
MONO = "DejaVu Sans Mono"

#: the keys and the mouse, as the help panel lists them (the keys are the app's)
HELP = (
    ("click", "a strip pixel: inspect it"),
    ("", "(a technique's row: select it)"),
    ("drag", "a light: move it"),
    ("scroll", "a light or a slider: step it"),
    ("n / →", "next path"),
    ("p / ←", "previous path"),
    ("] / [", "pixel right / left"),
    ("0 … 9", "technique s   a: all"),
    ("e", "re-expose the strips"),
    ("b", "the light's fluence under the scene"),
    ("m", "VCM on / off (merging within r)"),
    ("s  f  q", "save · full screen · close"),
)


def _halo(width=3.0):
    return [patheffects.withStroke(linewidth=width, foreground=BG)]


class InspectorView:
    """The figure's axes and artists, and :meth:`update`, which makes them show the state.

    ``fig``: a matplotlib figure (the app makes it, without showing it); the layout
    follows its size in pixels.  ``mis_options``: the number of MIS radio buttons the
    app puts in ``mis_ax`` (the layout leaves room for them).
    """

    def __init__(self, state: InspectorState, fig, mis_options: int = 5):
        self.state = state
        self.fig = fig
        self.fig.set_facecolor(BG)
        self.mis_options = mis_options
        f = self.fig
        self.title = f.text(0, 0, "", weight="bold", color=FG, va="center")
        self.status = f.text(0, 0, "", color=GREY, ha="right", va="center")
        self.scene_ax = f.add_axes([0, 0, 1, 1])
        self.strip_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.est_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.path_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.mis_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.help_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.length_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.spp_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        self.size_ax = f.add_axes([0, 0, 1, 1], facecolor=BG)
        for ax in (self.est_ax, self.path_ax, self.mis_ax, self.help_ax):
            ax.set_axis_off()
        for ax in (self.scene_ax, self.strip_ax, self.est_ax, self.path_ax, self.help_ax):
            ax.set_navigate(False)      # no pan / zoom: dragging moves lights
        self.white = None            # the exposure: radiance drawn as white
        self._white_key = None
        self.active_light = 0        # the light the size slider and scroll act on
        self.layout = None
        self._layout_key = None
        self.light_artists: list = []
        self._light_extra: list = []
        self._light_revision = None
        self.path_artists: list[dict] = []
        self._path_pool: list[dict] = []
        self._labels: list = []
        self.table_rows: list[dict] = []
        self.estimate_rows: list[dict] = []
        self.strip_rows: list[dict] = []
        self.strip_values: dict = {}     # (kind, s) → the values a strip shows, per pixel
        self.strip_image = None
        self._strip_key = None
        self._strip_artists: list = []
        self._row_labels: list = []
        self._tables_key = None
        self.backdrop = None
        self._glyph_key = None
        self._draw_static_scene()
        self._draw_help()
        self._make_cone()
        self.apply_layout()

    # --- layout -----------------------------------------------------------------------------

    @property
    def n_rows(self) -> int:
        """Technique rows of the strips and tables (under VCM the merges too)."""
        return len(self.state.techniques)

    def apply_layout(self, force: bool = False):
        """Place every panel for the canvas's current size (and the number of rows).

        In physical pixels, which is what the figure's dpi counts (ipympl on a
        high-density screen doubles both)."""
        W, H = self.fig.canvas.get_width_height(physical=True)
        key = (W, H, self.fig.dpi, self.n_rows)
        if key == self._layout_key and not force:
            return False
        L = compute_layout(W, H, self.fig.dpi, self.n_rows, len(HELP), self.mis_options)
        self.layout, self._layout_key = L, key
        for name, ax in (("scene", self.scene_ax), ("strips", self.strip_ax),
                         ("pixel_table", self.est_ax), ("path_table", self.path_ax),
                         ("mis", self.mis_ax), ("help", self.help_ax), ("length", self.length_ax),
                         ("spp", self.spp_ax), ("size", self.size_ax)):
            ax.set_position(L[name])
        fs = L.font
        lx, ly = 0.6 * L.line / W, 1 - 0.7 * L.line / H
        self.title.set_position((lx, ly))
        self.title.set_fontsize(1.3 * fs)
        self.status.set_position((1 - lx, ly))
        self.status.set_fontsize(fs)
        self._make_legend(fs)
        self.legend.set_bbox_to_anchor((0.3 * L.line / W, 1 - 1.25 * L.line / H), transform=self.fig.transFigure)
        for i, (k, w) in enumerate(self._help_texts):
            y = 1 - (1.25 + i * 1.12) * L.help_line / 1.12
            k.set_position((0.0, y))
            w.set_position((0.24, y))
            k.set_fontsize(0.95 * fs)
            w.set_fontsize(0.95 * fs)
        self._help_title.set_fontsize(fs)
        self._strip_key = None       # rebuilt at the next update, at the new font size
        self._tables_key = None
        return True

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

    def set_backdrop(self, image, extent, **imshow_options):
        """An image under the scene (e.g. the fluence of the plane), or None to remove it.

        ``extent`` = (x0, x1, y0, y1) in scene units; the image's first row is at y0.
        """
        if self.backdrop is not None:
            self.backdrop.remove()
            self.backdrop = None
        if image is not None:
            ax = self.scene_ax
            xlim, ylim = ax.get_xlim(), ax.get_ylim()
            imshow_options.setdefault("interpolation", "nearest")
            self.backdrop = ax.imshow(image, extent=extent, origin="lower", zorder=0.5,
                                      **imshow_options)
            ax.set_xlim(xlim)
            ax.set_ylim(ylim)

    def _draw_segment(self, ax, p, q, m):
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
            ell = math.hypot(*e)
            ticks = [np.nan * np.ones(2)]
            for u in np.arange(0.5 * d, ell, 1.2 * d) / ell:
                base = p + u * e
                ticks += [base, base - 0.9 * d * n - 0.5 * d * e / ell, np.nan * np.ones(2)]
            out += ax.plot(*np.array(ticks).T, color=_rgb(MIRROR), lw=1.0, zorder=2)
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

    def _make_cone(self):
        ax = self.scene_ax
        self.cone = ax.add_patch(Polygon(np.zeros((3, 2)), closed=True, facecolor=ACCENT,
                                         edgecolor="none", alpha=0.22, zorder=1))
        self.cone_edges = ax.plot([], [], color=ACCENT, lw=0.9, alpha=0.7, zorder=1)[0]
        self._cone_key = None

    def _update_cone(self):
        st = self.state
        key = (st.pixel, st.scene_revision)
        if key == self._cone_key:
            return
        poly = st.pixel_cone(st.pixel)
        self.cone.set_xy(poly)
        c, a, b = poly[0], poly[1], poly[-1]
        self.cone_edges.set_data([a[0], c[0], b[0]], [a[1], c[1], b[1]])
        self._cone_key = key

    def _update_lights(self):
        """The movable lights: made again only when a light changed."""
        st = self.state
        if self._light_revision == st.scene_revision:
            return
        for a in self._light_extra:
            a.remove()
        self._light_extra, self.light_artists = [], []
        ax = self.scene_ax
        for i, spec in enumerate(st.lights):
            pts = spec.points()
            if spec.kind == "point":
                art = ax.plot(*pts[0], marker="*", ms=22, color=_rgb(EMITTER),
                              markeredgecolor=_rgb(EMITTER_EDGE), markeredgewidth=1.5, zorder=7)[0]
            else:
                q = np.vstack([pts, pts[:1]]) if spec.closed else pts
                mats = spec.segment_materials(i)[0]
                for a, b, m in zip(q[:-1], q[1:], mats):
                    self._light_extra.extend(self._draw_segment(ax, a, b, m))
                art = ax.plot(*q.T, color=_rgb(EMITTER), lw=4.0, solid_capstyle="butt", zorder=7)[0]
                if spec.size < 0.03 * self.size:      # too small to see or grab: mark it
                    self._light_extra.append(ax.plot(
                        *np.asarray(spec.centre), marker="o", ms=13, color=_rgb(EMITTER),
                        markeredgecolor=_rgb(EMITTER_EDGE), alpha=0.55, zorder=6)[0])
            self.light_artists.append(art)
            self._light_extra.append(art)
        self._light_revision = st.scene_revision

    def _path_slot(self, i) -> dict:
        while len(self._path_pool) <= i:
            ax = self.scene_ax
            style = dict(markeredgecolor="white", markeredgewidth=0.8)
            self._path_pool.append(dict(
                light=ax.plot([], [], "-o", color=WARM, **style)[0],
                camera=ax.plot([], [], "-o", color=COOL, **style)[0],
                connection=ax.plot([], [], ls=(0, (4, 3)), color=DARK)[0],
                # a merge: the kernel's support along x_i's segment, and a ring at x_i
                support=ax.plot([], [], color=ACCENT, lw=7, alpha=0.45, solid_capstyle="butt")[0],
                merged=ax.plot([], [], "o", ms=15, mfc="none", mec=ACCENT, mew=1.6)[0]))
        return self._path_pool[i]

    def _update_paths(self, show: bool = True):
        st = self.state
        sel = st.selected_path if show else None
        paths = st.visible_paths() if show else []
        self.path_artists = []
        for i, p in enumerate(paths):
            slot = self._path_slot(i)
            selected = p is sel
            lw, ms, alpha, z = (3.0, 8, 1.0, 12) if selected else (1.4, 5, 0.45, 9)
            L, C, conn = p.light_vertices, p.camera_vertices, p.connection
            for key, xy in (("light", L), ("camera", C), ("connection", conn)):
                art = slot[key]
                if xy is None:
                    art.set_data([], [])
                    art.set_visible(False)
                    continue
                art.set_data(xy[:, 0], xy[:, 1])
                art.set(visible=True, lw=lw * (0.8 if key == "connection" else 1.0), alpha=alpha,
                        zorder=z)
                if key != "connection":
                    art.set_markersize(ms)
            for key, xy in (("support", p.support),
                            ("merged", None if p.support is None else p.positions[p.s:p.s + 1])):
                art = slot[key]
                if xy is None:
                    art.set_data([], [])
                    art.set_visible(False)
                else:
                    art.set_data(xy[:, 0], xy[:, 1])
                    art.set(visible=True, alpha=0.6 if selected else 0.25, zorder=z + 0.5)
            self.path_artists.append(dict(path=p, selected=selected, light=slot["light"],
                                          camera=slot["camera"],
                                          connection=slot["connection"] if conn is not None else None,
                                          labels=[]))
        for slot in self._path_pool[len(paths):]:
            for art in slot.values():
                art.set_visible(False)
        # the selected path's vertex labels
        n = 0 if sel is None else len(sel.positions)
        while len(self._labels) < n:
            self._labels.append(self.scene_ax.text(0, 0, "", ha="center", va="center", zorder=13,
                                                   path_effects=_halo(4)))
        for t in self._labels[n:]:
            t.set_visible(False)
        if sel is not None:
            offset = 0.025 * self.size
            centre = sel.positions.mean(axis=0)
            fs = 1.25 * self.layout.font
            ax = self.scene_ax
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            # a label stays inside the scene: its centre keeps a glyph's size (in data
            # units along each axis) from the edges, whatever the canvas size
            glyph = 1.1 * fs * self.fig.dpi / 72.0
            box = ax.bbox
            pad = 0.03 * max(x1 - x0, y1 - y0)
            pad_x = max(pad, glyph * (x1 - x0) / max(box.width, 1.0))
            pad_y = max(pad, glyph * (y1 - y0) / max(box.height, 1.0))
            for i, x in enumerate(sel.positions):
                away = x - centre
                away = away / (np.hypot(*away) or 1.0)
                at = x + offset * away
                at = (float(np.clip(at[0], x0 + pad_x, x1 - pad_x)),
                      float(np.clip(at[1], y0 + pad_y, y1 - pad_y)))
                t = self._labels[i]
                t.set(text=vertex_name(i), position=at, visible=True, fontsize=fs,
                      color=WARM if i < sel.s else COOL)
            for a in self.path_artists:
                if a["selected"]:
                    a["labels"] = self._labels[:n]

    # --- strips -------------------------------------------------------------------------

    def _layout_strips(self, im):
        """Rows: the combined image, then (f/p_s, share) for every technique, GROUP_LINES high.

        The rows are in data units of the strip axes: one group is 1 unit.
        """
        ax = self.strip_ax
        for a in self._strip_artists + self._row_labels:
            a.remove()
        for child in list(ax.child_axes):
            child.remove()
        self._strip_artists, self._row_labels = [], []
        self.strip_rows, self.strip_values = [], {}
        P, fs = len(im.image), self.layout.font
        rows = self.state.technique_rows(im)
        # a row's key s: the connection's s, or the merging technique itself
        keys = [r["technique"] if r["technique"].is_merge else r["technique"].s for r in rows]
        self.strip_rows.append(dict(kind="image", s=None, y0=0.06, y1=0.86))
        for i, s in enumerate(keys):
            y = 1 + i
            self.strip_rows.append(dict(kind="unweighted", s=s, y0=y + 0.06, y1=y + 0.58))
            self.strip_rows.append(dict(kind="share", s=s, y0=y + 0.62, y1=y + 0.92))
        n_groups = len(rows) + 1
        ax.set_xlim(0, P)
        ax.set_ylim(n_groups, -0.02)
        ax.set_yticks([])
        ax.tick_params(axis="x", labelsize=0.85 * fs, colors=GREY, pad=1.5, length=2.5)
        ax.set_xlabel("pixel j", fontsize=0.85 * fs, color=GREY, labelpad=0.5)
        for sp in ax.spines.values():
            sp.set_visible(False)
        # the row labels, left of the strips (x in axes fractions, y in data)
        tr = ax.get_yaxis_transform()
        xl = -self.layout.label_width
        add = self._row_labels.append
        add(ax.text(xl, 0.46, "combined I", transform=tr, fontsize=fs, color=FG, va="center",
                    weight="bold"))
        for i, r in enumerate(rows):
            tq = r["technique"]
            y = 1 + i
            add(ax.text(xl, y + 0.32, tq.label if tq.is_merge else f"s={tq.s} t={tq.t}",
                        transform=tr, fontsize=fs, color=FG, va="center", family=MONO))
            add(ax.text(xl, y + 0.77, f"r = {self.state.merge_radius:.3g}" if tq.is_merge
                        else tq.name, transform=tr, fontsize=0.8 * fs, color=GREY, va="center"))
            add(ax.text(-0.006, y + 0.77, "share", transform=tr, fontsize=0.7 * fs, color=GREY,
                        va="center", ha="right"))
            add(ax.text(-0.006, y + 0.32, "f/p", transform=tr, fontsize=0.7 * fs, color=GREY,
                        va="center", ha="right"))
        self._strip_rows_of = {}
        for row in self.strip_rows:
            s = row["s"]
            tech = None if row["kind"] == "image" else rows[keys.index(s)]
            if tech is not None and not tech["can_sample"]:
                self._strip_artists.append(ax.add_patch(Rectangle(
                    (0, row["y0"]), P, row["y1"] - row["y0"], facecolor=(0.93, 0.93, 0.91),
                    edgecolor=(0.72, 0.72, 0.7), hatch="///", lw=0.5, zorder=1)))
                if row["kind"] == "unweighted":
                    self._strip_artists.append(ax.text(
                        P / 2, 0.5 * (row["y0"] + row["y1"]),
                        "cannot sample: " + tech["why_not"],
                        ha="center", va="center", fontsize=0.9 * fs, color=GREY, zorder=2,
                        path_effects=_halo(3)))
                continue
            # the strip's rows of the one image of every strip (its edges are multiples
            # of 1 / STRIP_ROWS of a group)
            self._strip_rows_of[(row["kind"], s)] = slice(round(row["y0"] * self.STRIP_ROWS),
                                                          round(row["y1"] * self.STRIP_ROWS))
        # one image for all the strips (transparent between them): one resampling per draw
        self.strip_image = StripImage(ax, interpolation="nearest", zorder=1)
        self.strip_image.set_data(np.zeros((n_groups * self.STRIP_ROWS, P, 4), np.uint8))
        self.strip_image.set_extent((0, P, n_groups, 0))
        ax.add_image(self.strip_image)
        self._strip_artists.append(self.strip_image)
        # the selected pixel, the selected technique, a legend for the share colours
        bottom = n_groups - 0.04
        self._pixel_box = ax.add_patch(Rectangle((0, 0.0), 1, bottom, fill=False,
                                                 edgecolor=ACCENT, lw=1.6, zorder=5, clip_on=False))
        self._pixel_mark = ax.plot([0.5], [-0.02], marker="v", ms=0.9 * fs, color=ACCENT, zorder=6,
                                   clip_on=False)[0]
        self._tech_box = ax.add_patch(Rectangle((0, 0), P, 1, fill=False, edgecolor=ACCENT, lw=1.4,
                                                zorder=4, visible=False, clip_on=False))
        self._strip_artists += [self._pixel_box, self._pixel_mark, self._tech_box]
        cax = ax.inset_axes([0.76, 1.0 + 0.35 * self.layout.line / self._ax_px(ax)[1], 0.2,
                             0.55 * self.layout.line / self._ax_px(ax)[1]])
        cax.imshow(np.linspace(0, 1, 64)[None, :], cmap=SHARE_CMAP, aspect="auto",
                   extent=(0, 1, 0, 1))
        cax.set_xticks([])
        cax.set_yticks([])
        cax.set_navigate(False)
        for sp in cax.spines.values():
            sp.set_visible(False)
        for x, txt, ha in ((-0.03, "share of I   0", "right"), (1.03, "1", "left")):
            cax.text(x, 0.5, txt, transform=cax.transAxes, ha=ha, va="center", fontsize=0.85 * fs,
                     color=GREY)
        self._exposure_text = ax.text(0, 1.0 + 0.3 * self.layout.line / self._ax_px(ax)[1], "",
                                      transform=ax.transAxes, fontsize=0.85 * fs, color=GREY,
                                      va="bottom")
        self._strip_artists.append(self._exposure_text)
        self._strip_key = self._strips_of(im)

    def _ax_px(self, ax):
        x, y, w, h = ax.get_position().bounds
        W, H = self.fig.canvas.get_width_height(physical=True)
        return w * W, h * H

    def strip_row(self, kind: str, s=None) -> dict:
        return next(r for r in self.strip_rows if r["kind"] == kind and r["s"] == s)

    def _strips_of(self, im):
        """What the strips' layout depends on: remade when it changes."""
        merge = tuple(im.merge_can_sample) if getattr(im, "merge_can_sample", None) is not None else None
        return (im.length, tuple(im.s), tuple(im.can_sample), merge, self._layout_key)

    def _update_strips(self, im):
        if self._strip_key != self._strips_of(im):
            self._layout_strips(im)
        if self.white is None or self._white_key != im.length:
            pos = im.image[np.isfinite(im.image) & (im.image > 0)]
            self.white = float(np.percentile(pos, 99)) if pos.size else 1.0
            self._white_key = im.length
        w = self.white if self.white > 0 else 1.0
        rows = {r["technique"] if r["technique"].is_merge else r["technique"].s: r
                for r in self.state.technique_rows(im)}
        rgba = np.zeros(self.strip_image.get_array().shape, np.uint8)
        self.strip_values = {}
        for (kind, s), rows_of in self._strip_rows_of.items():
            if kind == "image":
                v = im.image / w
            elif kind == "unweighted":
                v = rows[s]["unweighted"] / w
            else:
                v = rows[s]["share"]
            self.strip_values[(kind, s)] = v
            cmap, norm = STRIP_COLOURS[kind == "share"]
            rgba[rows_of] = cmap(norm(v), bytes=True)[None]
        self.strip_image.set_data(rgba)
        j = self.state.pixel
        self._pixel_box.set_x(j)
        self._pixel_mark.set_xdata([j + 0.5])
        s = self.state.technique
        if s is None:
            self._tech_box.set_visible(False)
        else:
            r0, r1 = self.strip_row("unweighted", s), self.strip_row("share", s)
            P = len(im.image)
            self._tech_box.set_bounds(-0.004 * P, r0["y0"] - 0.04, 1.008 * P, r1["y1"] - r0["y0"] + 0.08)
            self._tech_box.set_visible(True)
        self._exposure_text.set_text(f"radiance: white = {self.white:.3g} W·m⁻¹·rad⁻¹ (sRGB)")

    # --- numbers --------------------------------------------------------------------------

    def _make_tables(self):
        """The text lines of both tables (one Text per line) and the weight bars: made once
        per layout, then only their text changes."""
        for ax in (self.est_ax, self.path_ax):
            for a in list(ax.texts) + list(ax.patches):
                a.remove()
        L, fs, S = self.layout, self.layout.font, self.n_rows
        line = L.table_line

        def lines(ax, n):
            out = []
            for i in range(n):
                out.append(ax.text(0, 1 - i * line, "", transform=ax.transAxes, va="top",
                                   fontsize=fs, family=MONO, color=FG))
            return out

        self._est_lines = lines(self.est_ax, S + 6)
        self._path_lines = lines(self.path_ax, S + 6)
        for t in (self._est_lines[0], self._path_lines[0]):
            t.set(family="DejaVu Sans", weight="bold", fontsize=1.1 * fs)
        self._bars = []
        W, _ = self._ax_px(self.path_ax)
        bar_x = 33 * 0.602 * fs * self.fig.dpi / 72 / W
        bar_w = max(0.05, 0.98 - bar_x)
        for s in range(S):
            y = 1 - (3.2 + s) * line
            bg = Rectangle((bar_x, y - 0.78 * line), bar_w, 0.55 * line, transform=self.path_ax.transAxes,
                           facecolor=(0.9, 0.9, 0.88), edgecolor="none")
            bar = Rectangle((bar_x, y - 0.78 * line), 0, 0.55 * line, transform=self.path_ax.transAxes,
                            edgecolor="none")
            self.path_ax.add_patch(bg)
            self.path_ax.add_patch(bar)
            self._bars.append((bg, bar, bar_w))
        self._tables_key = (self._layout_key, S)

    def _set_line(self, lines, i, text, y=None, color=FG, weight="normal", family=None,
                  fontsize=None):
        """Line i's text and style, each set only when it changed (Artist.set costs)."""
        t = lines[i]
        t.set_text(text)
        if t.get_color() != color:
            t.set_color(color)
        if t.get_fontweight() != weight:
            t.set_fontweight(weight)
        if family is not None and t.get_fontfamily() != [family]:
            t.set_fontfamily(family)
        if fontsize is not None and t.get_fontsize() != fontsize:
            t.set_fontsize(fontsize)
        if y is not None and t.get_position()[1] != y:
            t.set_y(y)
        return t

    def _update_tables(self, im, paths: bool = True):
        if self._tables_key != (self._layout_key, self.n_rows):
            self._make_tables()
        self._pixel_table(im)
        self._path_table(paths)

    def _pixel_table(self, im):
        """The selected pixel: every technique's estimate of it and its share."""
        st = self.state
        j = st.pixel
        rows = st.technique_rows(im)
        S = len(rows)
        line, lines = self.layout.table_line, self._est_lines
        for t in lines:
            t.set_text("")
        self._set_line(lines, 0, f"pixel j = {j}: its estimate by each technique", y=1.0,
                       weight="bold")
        self._set_line(lines, 1, f"combined I = {im.image[j]:.4g} ± {im.image_stderr[j]:.2g}",
                       y=1 - line, color=ACCENT)
        classes = st.pixel_classes(images=im) if im.classes is not None else []
        f = "f/p" if st.vcm else "f/p_s"      # under VCM a merge's rows too: f/p_M
        self._set_line(lines, 2, f"{'s':>2} {'t':>2} {f:>9} {'±':>8} {'w·' + f:>9} "
                       f"{'share':>6}", y=1 - 2.2 * line, color=GREY)
        self.estimate_rows = []
        for q, r in enumerate(rows):
            y = 1 - (3.2 + q) * line
            tq = r["technique"]
            s = tq if tq.is_merge else tq.s
            bold = "bold" if s == st.technique else "normal"
            if not r["can_sample"]:
                row = f"{_row_name(tq)}  cannot sample"
                t = self._set_line(lines, 3 + q, row, y=y, color=GREY, weight=bold)
            else:
                row = (f"{_row_name(tq)} {r['unweighted'][j]:9.3e} {r['unweighted_stderr'][j]:8.1e} "
                       f"{r['weighted'][j]:9.3e} {r['share'][j]:6.3f}")
                # a technique that misses path classes of this pixel: its row in red
                missed = st.pixel_missing_share(s, images=im) if classes else 0.0
                t = self._set_line(lines, 3 + q, row, y=y, weight=bold,
                                   color=MISSED if missed >= 0.005 else FG)
            self.estimate_rows.append(dict(s=s, text=t, share=float(r["share"][j])))
        total = float(sum(r["share"][j] for r in rows)) if im.image[j] != 0 else 0.0
        self._set_line(lines, 3 + S, f"Σ share = {total:.3f}   (share = w·{f} ÷ I)",
                       y=1 - (3.4 + S) * line, color=GREY)
        if len(classes) > 1 or any(unable for _, _, unable in classes):
            # the pixel's path classes (Heckbert: L D S E), what each technique misses
            self._set_line(lines, 4 + S, _classes_line(classes), y=1 - (4.5 + S) * line,
                           color=FG, family="DejaVu Sans", fontsize=0.85 * self.layout.font)
            self._set_line(lines, 5 + S, "of the pixel; red: a technique that cannot sample "
                           "some of them", y=1 - (5.35 + S) * line, color=GREY,
                           family="DejaVu Sans", fontsize=0.85 * self.layout.font)
            return
        if st.vcm:
            self._set_line(lines, 4 + S, f"m xᵢ: merging at xᵢ, a light vertex within "
                           f"r = {st.merge_radius:.3g}", y=1 - (4.5 + S) * line, color=GREY,
                           family="DejaVu Sans", fontsize=0.85 * self.layout.font)
            self._set_line(lines, 5 + S, "a share averages the weights of all the pixel's paths",
                           y=1 - (5.35 + S) * line, color=GREY, family="DejaVu Sans",
                           fontsize=0.85 * self.layout.font)
            return
        self._set_line(lines, 4 + S, "a share averages the path weights w over all the",
                       y=1 - (4.5 + S) * line, color=GREY, family="DejaVu Sans",
                       fontsize=0.85 * self.layout.font)
        self._set_line(lines, 5 + S, "paths of the pixel; right: one path's own weights",
                       y=1 - (5.35 + S) * line, color=GREY, family="DejaVu Sans",
                       fontsize=0.85 * self.layout.font)

    def _path_table(self, show: bool = True):
        """The selected path: its pdf under every technique, the sample counts and its weights."""
        st = self.state
        j, S = st.pixel, st.length + 2
        line, lines = self.layout.table_line, self._path_lines
        for t in lines:
            t.set_text("")
        for bg, bar, _ in self._bars:
            bg.set_visible(False)
            bar.set_visible(False)
        self.table_rows = []
        if not show:
            self._set_line(lines, 0, "sampling paths …", y=1.0, weight="bold")
            self._set_line(lines, 1, f"through pixel {j}, after the image", y=1 - line, color=GREY)
            return
        p = st.selected_path
        if p is None:
            which = "no technique" if st.technique is None else f"technique s={st.technique}: no"
            self._set_line(lines, 0, "no sample path", y=1.0, weight="bold")
            self._set_line(lines, 1, f"{which} path through pixel {j}", y=1 - line, color=GREY)
            self._set_line(lines, 2, f"in {st.pixel_paths.pairs} sub-path pairs", y=1 - 2 * line,
                           color=GREY)
            return
        paths = st.visible_paths()
        n = paths.index(p) + 1
        by = f"merged at {vertex_name(p.s)}" if p.merged else f"by s={p.s} t={p.t}"
        self._set_line(lines, 0, f"one path x̄, {by} ({n} of {len(paths)}): its weights",
                       y=1.0, weight="bold")
        sub = "M" if p.merged else "s"
        self._set_line(lines, 1, f"f/p_{sub} = {p.value:.4g} · w_{sub} = {p.weight:.3f} · "
                       f"w·f/p = {p.weighted:.4g}", y=1 - line, color=ACCENT)
        p_, n_, w_ = ("p(x̄)", "n", "w(x̄)") if p.merge_pdfs is not None else ("p_s(x̄)", "n_s", "w_s(x̄)")
        self._set_line(lines, 2, f"{'s':>2} {'t':>2} {p_:>10} {n_:>4} {w_:>7}",
                       y=1 - 2.2 * line, color=GREY)
        cmap = plt.get_cmap(SHARE_CMAP)
        for q, r in enumerate(p.rows()):
            y = 1 - (3.2 + q) * line
            tq = r["technique"]
            bold = "bold" if tq == p.technique else "normal"
            pdf_txt = f"{r['pdf']:10.3e}" if r["can_sample"] else f"{'—':>10}"
            w_txt = f"{r['weight']:7.3f}"
            fast = r["fast_weight"]
            flag = "" if not math.isfinite(fast) or abs(r["weight"] - fast) <= 1e-6 + 1e-6 * abs(r["weight"]) \
                else f" ≠{fast:.3f}"
            t = self._set_line(lines, 3 + q, f"{_row_name(tq)} {pdf_txt} {r['count']:>4} {w_txt}{flag}",
                               y=y, color=FG if r["can_sample"] else GREY, weight=bold)
            bg, bar, bar_w = self._bars[q]
            w = float(np.clip(r["weight"], 0, 1))
            bg.set_visible(True)
            bar.set(visible=True, width=bar_w * w, facecolor=cmap(w))
            self.table_rows.append(dict(s=tq if tq.is_merge else tq.s, pdf=pdf_txt.strip(),
                                        weight=w_txt.strip(), text=t, bar=bar))
        S = len(self.table_rows)
        total = float(sum(r["weight"] for r in p.rows()))
        self._set_line(lines, 3 + S, f"Σ {w_} = {total:.3f}   ({st.mis} heuristic"
                       + (f", β = {st.beta:g})" if st.mis == "power" else ")"),
                       y=1 - (3.4 + S) * line, color=GREY)
        pp = st.pixel_paths
        found = pp.found_by(p.technique)
        if p.merged:
            drawn = (f"drawn ∝ f/p_M from the {found} merge{'' if found == 1 else 's'} at "
                     f"{vertex_name(p.s)} in {pp.iterations} VCM iterations")
        else:
            drawn = (f"drawn ∝ f/p_s from the {found} path{'' if found == 1 else 's'} "
                     f"of s={p.s} in {pp.pairs} sub-path pairs")
        self._set_line(lines, 4 + S, drawn, y=1 - (4.5 + S) * line,
                       color=GREY, family="DejaVu Sans", fontsize=0.85 * self.layout.font)
        if p.merge_pdfs is not None:
            self._set_line(lines, 5 + S, "m xᵢ: p = ℓ_r(xᵢ)·p→(xᵢ)·p_i(x̄), n = N_L light paths",
                           y=1 - (5.35 + S) * line, color=GREY, family="DejaVu Sans",
                           fontsize=0.85 * self.layout.font)

    # --- help, title ------------------------------------------------------------------------

    def _draw_help(self):
        ax = self.help_ax
        self._help_title = ax.text(0.0, 1.0, "mouse and keys", color=FG, weight="bold", va="top",
                                   transform=ax.transAxes)
        self._help_texts = []
        for key, what in HELP:
            k = ax.text(0.0, 0, key, weight="bold", color=FG, va="top", transform=ax.transAxes,
                        family=MONO)
            w = ax.text(0.24, 0, what, color=GREY, va="top", transform=ax.transAxes)
            self._help_texts.append((k, w))
        self.legend = None
        self._make_legend(10.0)

    def _make_legend(self, fs):
        """The legend over the scene, at font size ``fs`` (its paddings and handles too, so
        that at a small font it stays within the header)."""
        if self.legend is not None:
            if self.legend.get_texts()[0].get_fontsize() == fs:
                return
            self.legend.remove()
        legend = [Line2D([], [], color=WARM, marker="o", lw=2.5, label=r"light sub-path $x_0 \ldots x_{s-1}$"),
                  Line2D([], [], color=COOL, marker="o", lw=2.5, label=r"camera sub-path $x_s \ldots x_k$"),
                  Line2D([], [], color=DARK, ls=(0, (4, 3)), lw=2, label=r"connection $x_{s-1}\,x_s$"),
                  Line2D([], [], color=ACCENT, lw=6, alpha=0.3, label="what pixel j sees")]
        self.legend = self.fig.legend(handles=legend, loc="upper left", bbox_to_anchor=(0.005, 0.958),
                                      ncols=4, frameon=False, handlelength=2.0, columnspacing=1.2,
                                      fontsize=fs)

    def _update_title(self, im):
        st = self.state
        if st.technique is None:
            tech = "all techniques"
        elif isinstance(st.technique, Technique):
            tech = f"technique {st.technique.label}"
        else:
            tech = f"technique s={st.technique}, t={st.length + 1 - st.technique}: " \
                f"{Technique(st.length, st.technique).name}"
        vcm = f" · VCM, r = {st.merge_radius:.3g}" if st.vcm else ""
        self.title.set_text(f"{st.scene.name} · length k = {st.length}{vcm} · {tech}")
        state = "refining…" if not st.done else "done"
        if st.has_pixel_paths and not st.pixel_paths_complete:
            state += " · more sub-path pairs…"      # the larger batch, at the next tick
        self.status.set_text(f"{im.spp} spp in {len(st.passes)} passes, {im.seconds:.2f} s · {state}")

    # --- what changes between two draws ---------------------------------------------------

    #: image rows per strip group (a strip's edges are multiples of 1 / STRIP_ROWS)
    STRIP_ROWS = 50

    #: the groups of dynamic artists, each redrawn over its own region (see group_region)
    GROUPS = ("header", "scene", "strips", "pixel_table", "path_table")

    def dynamic_groups(self) -> dict:
        """The artists a click, a pass or a drag changes, by panel (drawn over a cached
        background when the canvas can blit); everything else changes only with the layout."""
        scene = [self.cone, self.cone_edges] + list(self._light_extra) + list(self._labels)
        for slot in self._path_pool:
            scene += list(slot.values())
        strips = []
        if self._strip_key is not None:
            strips += [self.strip_image, self._pixel_box, self._pixel_mark, self._tech_box, self._exposure_text]
        est, path = [], []
        if self._tables_key is not None:
            est = list(self._est_lines)
            path = list(self._path_lines) + [a for bg, bar, _ in self._bars for a in (bg, bar)]
        groups = dict(header=[self.title, self.status], scene=scene, strips=strips,
                      pixel_table=est, path_table=path)
        return {k: sorted(v, key=lambda a: a.get_zorder()) for k, v in groups.items()}

    def dynamic_artists(self) -> list:
        return [a for g in self.dynamic_groups().values() for a in g]

    def group_region(self, name):
        """(x0, y0, x1, y1) in display pixels (y up) that holds group ``name``'s artists and
        no other group's: restored from the background before they are drawn again."""
        W, H = self.fig.canvas.get_width_height(physical=True)
        L = self.layout.line
        if name == "header":
            return (0, H - 1.28 * L, W, H)
        if name == "scene":
            b = self.scene_ax.bbox
            return (b.x0 - 2, b.y0 - 2, b.x1 + 2, b.y1 + 2)
        if name == "strips":
            b = self.strip_ax.bbox
            return (b.x0 - 0.01 * b.width - 3, b.y0 - 3, min(W, b.x1 + 0.01 * b.width + 3),
                    b.y1 + 1.3 * L)
        e, p = self.est_ax.bbox, self.path_ax.bbox
        if name == "pixel_table":
            return (e.x0 - 2, 0, p.x0 - 1, e.y1 + 2)
        return (p.x0 - 1, 0, W, p.y1 + 2)

    def layout_revision(self):
        """Changes whenever static artists were made or removed (then a cached background
        is stale); new dynamic artists (lights, path lines) are not in it anyway."""
        return (self._layout_key, self._strip_key, self._tables_key)

    # --- checks ---------------------------------------------------------------------------

    def _drawn_texts(self):
        """Every text the figure draws: its own, the legend's, and each axes' (texts, the
        tick labels in view, the axis labels)."""
        out = list(self.fig.texts) + list(self.legend.get_texts())
        axes = list(self.fig.axes)
        for ax in list(axes):
            axes += [c for c in ax.child_axes if c not in axes]
        for ax in axes:
            if not ax.get_visible():
                continue
            out += list(ax.texts)
            if ax.axison:
                lo, hi = sorted(ax.get_xlim())
                out += [t for t in ax.get_xticklabels() if lo <= t.get_position()[0] <= hi]
                lo, hi = sorted(ax.get_ylim())
                out += [t for t in ax.get_yticklabels() if lo <= t.get_position()[1] <= hi]
                out += [ax.xaxis.label, ax.yaxis.label]
            out += [ax.title]
        return out

    def text_problems(self, margin: float = 0.5) -> list[str]:
        """Texts that overlap one another or leave the figure (draws the canvas first).

        Every visible, non-empty text of the figure counts (tables, labels, ticks, widgets,
        legend) except the vertex labels over the scene, which must only stay inside it.
        """
        canvas = self.fig.canvas
        canvas.draw()
        renderer = canvas.get_renderer()
        W, H = canvas.get_width_height(physical=True)
        scene = set(self._labels)
        boxes, out = [], []
        for t in self._drawn_texts():
            if not t.get_visible() or not t.get_text().strip():
                continue
            bb = t.get_window_extent(renderer)
            name = repr(t.get_text()[:30])
            if t in scene:
                inside = self.scene_ax.bbox
                if bb.x0 < inside.x0 - margin or bb.x1 > inside.x1 + margin or \
                        bb.y0 < inside.y0 - margin or bb.y1 > inside.y1 + margin:
                    out.append(f"{name} leaves the scene")
                continue
            if bb.x0 < -margin or bb.y0 < -margin or bb.x1 > W + margin or bb.y1 > H + margin:
                out.append(f"{name} is clipped by the figure's edge")
            boxes.append((name, bb))
        for i, (na, a) in enumerate(boxes):
            for nb, b in boxes[i + 1:]:
                if min(a.x1, b.x1) - max(a.x0, b.x0) > margin and \
                        min(a.y1, b.y1) - max(a.y0, b.y0) > margin:
                    out.append(f"{na} overlaps {nb}")
        return out

    # --- everything ---------------------------------------------------------------------------

    def update(self, paths: bool = True):
        """Make every artist show the state (the canvas is not drawn: see :meth:`redraw`).

        ``paths=False``: if the pixel's paths are not sampled yet (a change dropped them),
        leave them out instead of sampling them now (the app shows a new image first).
        """
        self.apply_layout()
        im = self.state.images()
        show = paths or self.state.has_pixel_paths
        self._update_strips(im)
        self._update_cone()
        self._update_lights()
        self._update_paths(show)
        self._update_tables(im, show)
        self._update_title(im)
        key = (self.layout_revision(), len(self._labels))
        if key != self._glyph_key:      # texts were made: draw them from cached glyphs too
            cache_glyphs(self.fig)
            self._glyph_key = key

    def redraw(self):
        """:meth:`update`, then ask the canvas to draw when it is idle."""
        self.update()
        self.fig.canvas.draw_idle()
