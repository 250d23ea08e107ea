"""The inspector's screenshots for the docs: one per layout the issue asked to fit.

    python -m flatland.inspector.shots docs/inspector

writes ``notebook_960x840.png`` (a 1000-px-wide JupyterLab cell holds the 960-px figure
:func:`flatland.inspect` makes), ``window_1280x720.png``, ``window_1920x1080.png`` and
``window_1280x720_k8.png`` (the tightest: the smallest window at length 8), each headless
on Agg at 100 dpi, and the same four under VCM (``vcm_*.png``: merging rows, a merge
selected and drawn with its radius; the 1920 × 1080 one the pool, whose caustic only
merging at x₂ samples well), and refuses to write one whose texts overlap or leave the
figure (:meth:`flatland.inspector.view.InspectorView.text_problems`).
"""

from __future__ import annotations

import sys
from pathlib import Path

#: (file, scene, length, size in px, pixel): the layouts a student meets
SHOTS = (
    ("notebook_960x840.png", "cornell", 3, (960, 840), None),
    ("window_1280x720.png", "cornell", 3, (1280, 720), None),
    ("window_1920x1080.png", "glossy_plates", 3, (1920, 1080), None),
    ("window_1280x720_k8.png", "cornell", 8, (1280, 720), None),
)
#: the same layouts under VCM: (file, scene, length, size, pixel, radius, merged vertex i
#: of the technique selected)
VCM_SHOTS = (
    ("vcm_notebook_960x840.png", "cornell", 3, (960, 840), None, 0.01, 2),
    ("vcm_window_1280x720.png", "cornell", 3, (1280, 720), None, 0.01, 1),
    ("vcm_window_1920x1080.png", "pool", 4, (1920, 1080), None, 0.01, 2),
    ("vcm_window_1280x720_k8.png", "cornell", 8, (1280, 720), None, 0.01, 7),
)


def write(out, spp: int = 256) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    from .. import load_scene
    from .app import screenshot

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    from ..technique import Technique

    shots = [(*shot, None, None) for shot in SHOTS] + list(VCM_SHOTS)
    for name, scene, k, size, pixel, merge, i in shots:
        # drawn beside the old shot and renamed over it only once it passes, so that a
        # refused shot leaves the committed one as it was
        trial = out / f".{name}.trial.png"
        ins = screenshot(load_scene(scene), trial, length=k, spp=spp, pixel=pixel, size=size,
                         merge=merge, technique=None if i is None else Technique.merge(k, i))
        try:
            problems = ins.view.text_problems()
            if problems:
                trial.unlink()
                raise RuntimeError(f"{name}: " + "; ".join(problems[:5]))
        finally:
            ins.close()
        trial.replace(out / name)
        written.append(out / name)
    return written


if __name__ == "__main__":
    for p in write(sys.argv[1] if len(sys.argv) > 1 else "docs/inspector"):
        print("wrote", p)
