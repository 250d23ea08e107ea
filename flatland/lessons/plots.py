"""Figures in a lesson: inline in a notebook, files when the lesson runs as a script.

:func:`pyplot` gives matplotlib's pyplot with the Agg backend when a lesson runs as a
script, and :func:`show` then saves the figure to ``<lesson dir>/figures/`` (or
``$FLATLAND_LESSON_FIGURES``); in a notebook :func:`show` displays it inline.
:func:`draw_scene` draws a scene's segments, lights and camera on a matplotlib axes
in world coordinates, for the lessons to draw their paths over.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from .diagnosis import say


def in_notebook() -> bool:
    """True inside a Jupyter kernel (figures are shown inline there)."""
    ip = sys.modules.get("IPython")
    if ip is None:
        return False
    shell = ip.get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


def pyplot():
    """matplotlib.pyplot, with the Agg backend unless running in a notebook."""
    import matplotlib
    if not in_notebook():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def figure_dir() -> Path:
    """Where a lesson run as a script saves its figures: $FLATLAND_LESSON_FIGURES, or
    ``figures/`` beside the lesson file."""
    env = os.environ.get("FLATLAND_LESSON_FIGURES")
    if env:
        return Path(env)
    main = sys.modules.get("__main__")
    script = getattr(main, "__file__", None)
    return (Path(script).resolve().parent if script else Path.cwd()) / "figures"


def show(fig, name: str) -> Path | None:
    """Show ``fig`` inline (notebook) or save it as ``<lesson>_<name>.png`` (script)."""
    plt = pyplot()
    if in_notebook():
        plt.show()
        return None
    main = sys.modules.get("__main__")
    stem = Path(getattr(main, "__file__", "lesson")).stem
    out = figure_dir()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}_{name}.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    say(f"  figure: {path}")
    return path


def draw_scene(ax, scene, ray_length: float | None = None):
    """Draw a scene's segments, lights and camera frustum on a matplotlib axis (plain lines)."""
    colors = {"diffuse": "0.35", "mirror": "tab:blue", "dielectric": "tab:cyan", "glossy": "tab:purple"}
    for shape in scene.shapes:
        a, b = shape.segments()
        for p, q, m in zip(a, b, shape.materials):
            mat = scene.materials[m]
            c = "gold" if mat.emission > 0 else colors[mat.type]
            ax.plot([p[0], q[0]], [p[1], q[1]], color=c, lw=3 if mat.emission > 0 else 1.6,
                    solid_capstyle="butt")
    for light in scene.lights:
        ax.plot(*light.position, marker="*", ms=14, color="gold", mec="darkorange")
    cam = scene.camera
    lo, hi = scene.bounds()
    L = ray_length or 0.35 * float(np.hypot(*(hi - lo)))
    c = np.asarray(cam.position)
    for sgn in (-1, 1):
        w = cam.direction + sgn * cam.tan_half * cam.right
        w = w / np.hypot(*w)
        ax.plot([c[0], c[0] + L * w[0]], [c[1], c[1] + L * w[1]], color="tab:red", lw=0.8, ls="--")
    ax.plot(*c, marker="o", color="tab:red")
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax
