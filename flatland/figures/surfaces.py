"""Which surface each camera pixel sees, and those surfaces named on image plots.

A 1D image is plotted as a curve over the pixels; :func:`surface_runs` cuts the pixels
into runs that see one surface (named by :func:`segment_names`: the Cornell box's walls
and boxes by side, other shapes by name) and marks where two runs meet in a concave
corner; :func:`label_surfaces` writes the names over a plot.  The camera rays are cast
through the pixel centres with the engine's ray caster (:func:`pixel_hits`).
"""

from __future__ import annotations

import numpy as np

from ..scene import Scene, compile_scene

#: names of the Cornell box's segments, by (shape name, segment index)
_CORNELL_NAMES = {
    "walls": ["floor", "green wall", "ceiling", "red wall"],
    "tall box": ["tall box bottom", "tall box, right side", "tall box top", "tall box, left side"],
    "short box": ["short box bottom", "short box, right side", "short box top", "short box, left side"],
}


def pixel_hits(scene: Scene):
    """For each pixel centre: the first segment its camera ray hits (−1: none) and where."""
    from ..kernels.geometry import intersect_many
    sd = compile_scene(scene)
    cam = scene.camera
    P = cam.pixels
    u = -cam.tan_half + (np.arange(P) + 0.5) * cam.pixel_width
    d = np.asarray(cam.direction)[None, :] + u[:, None] * np.asarray(cam.right)[None, :]
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.repeat(np.asarray(cam.position, float)[None, :], P, axis=0)
    t = np.zeros(P)
    seg = np.zeros(P, dtype=np.int64)
    intersect_many(sd, np.ascontiguousarray(o), np.ascontiguousarray(d), 1e-9, 1e30, t, seg)
    pts = o + np.where(seg >= 0, t, 0.0)[:, None] * d
    return seg, pts


def segment_names(scene: Scene, names=None) -> list[str]:
    """A name for every segment, in compile order (shape name, or a per-segment table)."""
    names = _CORNELL_NAMES if names is None else names
    out = []
    for sh in scene.shapes:
        n = len(sh.materials)
        if sh.name in names:
            out += list(names[sh.name])
        else:
            out += [sh.name or "shape"] * n
    return out


def surface_runs(scene: Scene, names=None) -> list[tuple[int, int, str, bool]]:
    """Runs of pixels that see the same surface: (first, last, name, starts_at_corner).

    ``starts_at_corner`` is True when the run meets the previous one in a *concave*
    corner: no jump in depth, and each surface in front of the other (so that VPLs on
    one come arbitrarily close to points on the other).  A convex edge or an occlusion
    edge is not a corner.
    """
    seg, pts = pixel_hits(scene)
    sd = compile_scene(scene)
    cam = np.asarray(scene.camera.position, float)
    nm = segment_names(scene, names)
    label = [nm[s] if s >= 0 else "(nothing)" for s in seg]

    def facing(j):  # the hit surface's normal, turned toward the camera
        n = sd.seg_n[seg[j]]
        return n if np.dot(n, cam - pts[j]) > 0 else -n

    bounds = [0] + [j for j in range(1, len(label)) if label[j] != label[j - 1]] + [len(label)]
    runs = []
    for i in range(len(bounds) - 1):
        a, b = bounds[i], bounds[i + 1] - 1
        corner = False
        if a > 0 and seg[a] >= 0 and seg[a - 1] >= 0:
            x = 0.5 * (pts[a] + pts[a - 1])
            if float(np.hypot(*(pts[a] - pts[a - 1]))) < 0.05:
                far_b = pts[min(a + 3, b)]
                far_a = pts[max(a - 4, bounds[i - 1])]
                corner = (np.dot(facing(a - 1), far_b - x) > 1e-9 and np.dot(facing(a), far_a - x) > 1e-9)
        runs.append((a, b, label[a], bool(corner)))
    return runs


def label_surfaces(ax, runs, y: float = 1.0, fontsize: float = 8.5, min_width: int = 5):
    """Names of the surfaces above an image-axis plot, boundaries as faint lines, corners marked."""
    import matplotlib.transforms as mt
    trans = mt.blended_transform_factory(ax.transData, ax.transAxes)
    for a, b, name, corner in runs:
        if b - a + 1 >= min_width:
            ax.text(0.5 * (a + b), y + 0.01, name, transform=trans, ha="center", va="bottom",
                    fontsize=fontsize, color="#444")
        if a > 0:
            ax.axvline(a - 0.5, color="#999" if not corner else "#c51b7d", lw=0.6 if not corner else 1.2,
                       ls=":" if not corner else "--", zorder=0)
            if corner:
                ax.text(a - 0.5, y - 0.02, "corner", transform=trans, ha="center", va="top",
                        fontsize=fontsize, color="#c51b7d",
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
