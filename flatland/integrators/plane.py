"""The plane lit: the fluence of the whole plane, or the camera's importance, on a grid.

The friendly face of kernels/plane.py (the track-length estimator, its formula and
units are there):

>>> from flatland import load_scene
>>> r = render_plane(load_scene("cornell"), paths=200_000, size=(256, 256))
>>> r.image.shape, r.extent          # fluence φ (W·m⁻¹), row 0 at the top
((256, 256), (-1.0, 1.0, -1.0, 1.0))

* ``what="fluence"``: φ(x) = ∫ L(x, ω) dθ from light sub-paths (W·m⁻¹);
* ``what="importance"``: ψ(x) = ∫ W(x, ω) dθ from camera sub-paths, the importance of
  the mean pixel value: the mean pixel value a unit point light at x would give (m⁻¹
  for a pinhole).

Lengths: the ray from vertex k−1 to vertex k is the length-k part; ``image`` holds
lengths ``min_length`` … ``max_length`` together, ``by_length[k − min_length]`` each one
alone when asked for.  Standard errors come from ``batches`` independent batches of
paths: path n always has the random stream (seed, n), batch b always the same paths,
and the batches are added in order, so the result is the same on any number of
threads.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError
from ..scene import Scene, compile_scene

#: independent batches behind every standard error (fewer if there are fewer paths)
BATCHES = 32
#: the grid's default width in cells; the height follows the extent's aspect
DEFAULT_WIDTH = 512
MAX_CELLS = 1 << 24
#: memory the work images may take (bytes): beyond it a render is refused up front
MAX_BYTES = 2 << 30
WHATS = ("fluence", "importance")


@dataclass
class PlaneImages:
    """A fluence (or importance) picture of the plane, with standard errors.

    ``image[i, j]``: the mean over cell (i, j), centred at x = X0 + (j + ½)Δx,
    y = Y1 − (i + ½)Δy, of lengths min_length … max_length; ``by_length[k −
    min_length]`` of length k alone (None unless asked for).  ``extent`` =
    (X0, X1, Y0, Y1).  ``stderr``s from the spread of ``batches`` independent batches.
    """

    scene: str
    what: str
    image: np.ndarray
    stderr: np.ndarray
    by_length: np.ndarray | None
    by_length_stderr: np.ndarray | None
    min_length: int
    max_length: int
    extent: tuple
    paths: int
    seed: int
    batches: int
    seconds: float

    @property
    def lengths(self) -> list[int]:
        return list(range(self.min_length, self.max_length + 1))

    @property
    def cell(self) -> tuple[float, float]:
        """(Δx, Δy) in metres."""
        H, W = self.image.shape
        X0, X1, Y0, Y1 = self.extent
        return (X1 - X0) / W, (Y1 - Y0) / H

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x [W] and y [H] of the cell centres (y falling with the row index)."""
        H, W = self.image.shape
        X0, X1, Y0, Y1 = self.extent
        dx, dy = self.cell
        return X0 + (np.arange(W) + 0.5) * dx, Y1 - (np.arange(H) + 0.5) * dy


def _whole(where, value, low, high=None):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low \
            or (high is not None and value > high):
        span = f"{low} … {high}" if high is not None else f"≥ {low}"
        raise SceneError(where, f"must be a whole number {span}, got {value!r}")
    return int(value)


def check_settings(scene: Scene, what="fluence", min_length=1, max_length=6, paths=10 ** 6,
                   size=None, extent=None, seed=0, by_length=False, batches=BATCHES):
    """The settings of :func:`render_plane`, checked (one-line ``SceneError``s) and completed:
    returns (extent, (W, H), batches)."""
    if what not in WHATS:
        raise SceneError("what", f"unknown {what!r}: use {' or '.join(WHATS)}")
    max_length = _whole("max_length", max_length, 1, 64)
    min_length = _whole("min_length", min_length, 1, max_length)
    paths = _whole("paths", paths, 2, 10 ** 12)
    _whole("seed", seed, 0, 2 ** 63 - 1)
    batches = min(_whole("batches", batches, 2), paths)
    bounds = extent is None
    if bounds:
        lo, hi = scene.bounds()
        extent = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
    try:
        extent = tuple(float(v) for v in extent)
    except (TypeError, ValueError):
        raise SceneError("extent", f"give four numbers X0 X1 Y0 Y1, got {extent!r}") from None
    if len(extent) != 4 or not all(math.isfinite(v) for v in extent):
        raise SceneError("extent", f"give four finite numbers X0 X1 Y0 Y1, got {extent!r}")
    X0, X1, Y0, Y1 = extent
    if not (X1 > X0 and Y1 > Y0):
        raise SceneError("extent", f"need X0 < X1 and Y0 < Y1, got {X0:g} {X1:g} {Y0:g} {Y1:g}"
                         + (" (the scene's bounds are flat: give --extent)" if bounds else ""))
    if size is None:
        W = DEFAULT_WIDTH
        H = max(1, round(W * (Y1 - Y0) / (X1 - X0)))
        if H > 4 * W:
            H, W = 4 * W, max(1, round(4 * W * (X1 - X0) / (Y1 - Y0)))
    else:
        if len(size) != 2:
            raise SceneError("size", f"give two whole numbers W H, got {size!r}")
        W, H = _whole("size", size[0], 1, 16384), _whole("size", size[1], 1, 16384)
    if W * H > MAX_CELLS:
        raise SceneError("size", f"{W} × {H} cells is more than {MAX_CELLS:,}: give a smaller --size")
    n_images = (max_length - min_length + 1) if by_length else 1
    need = 8 * W * H * (n_images * (4 + 3) + 3)
    if need > MAX_BYTES:
        raise SceneError("size", f"{W} × {H} cells × {n_images} lengths needs about "
                         f"{need / 2 ** 30:.1f} GiB: give a smaller --size or fewer lengths")
    return extent, (W, H), batches


def render_plane(scene: Scene, what: str = "fluence", min_length: int = 1, max_length: int = 6,
                 paths: int = 10 ** 6, size=None, extent=None, seed: int = 0,
                 by_length: bool = False, batches: int = BATCHES, compiled=None) -> PlaneImages:
    """Trace ``paths`` light (or camera) sub-paths of up to ``max_length`` edges and
    rasterize every ray they travel; see the module docstring.

    ``size`` = (W, H) cells (default 512 wide, the height from the extent's aspect),
    ``extent`` = (X0, X1, Y0, Y1) (default: the scene's bounds).
    """
    extent, (W, H), B = check_settings(scene, what, min_length, max_length, paths, size,
                                       extent, seed, by_length, batches)
    from ..kernels.plane import plane_batch
    from ..kernels.render import _executor, _threads
    sd = compiled if compiled is not None else compile_scene(scene)
    K = max_length - min_length + 1
    n_images = K if by_length else 1
    box = np.array(extent, dtype=np.float64)
    sizes = [paths // B + (1 if b < paths % B else 0) for b in range(B)]
    firsts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    camera = 1 if what == "importance" else 0

    def batch(b):
        out = np.zeros((n_images, H, W))
        plane_batch(sd, seed, int(firsts[b]), sizes[b], camera, min_length, max_length,
                    bool(by_length), box, out)
        return out

    # per image: Σ S_b, Σ S_b², Σ n_b S_b over the batches (S_b: the batch's sum of β·ℓ);
    # the total over lengths likewise, from each batch's own total
    acc = np.zeros((3, n_images, H, W))
    tot = np.zeros((3, H, W)) if by_length else None
    threads = max(1, _threads())
    start = time.perf_counter()
    for w0 in range(0, B, threads):
        wave = list(range(w0, min(B, w0 + threads)))
        outs = list(_executor(threads).map(batch, wave)) if len(wave) > 1 else [batch(wave[0])]
        for b, S in zip(wave, outs):          # batch order: the same sums on any thread count
            _fold(acc, S, sizes[b])
            if tot is not None:
                _fold(tot[:, None], S.sum(axis=0, keepdims=True), sizes[b])
    seconds = time.perf_counter() - start
    area = (extent[1] - extent[0]) / W * (extent[3] - extent[2]) / H
    mean, err = _mean_stderr(acc, paths, sizes, area)
    if by_length:
        image, stderr = _mean_stderr(tot[:, None], paths, sizes, area)
        image, stderr = image[0], stderr[0]
        per, per_err = mean, err
    else:
        image, stderr, per, per_err = mean[0], err[0], None, None
    return PlaneImages(scene=scene.name, what=what, image=image, stderr=stderr, by_length=per,
                       by_length_stderr=per_err, min_length=min_length, max_length=max_length,
                       extent=extent, paths=paths, seed=seed, batches=B, seconds=seconds)


def _fold(acc, S, n):
    acc[0] += S
    acc[1] += S * S
    acc[2] += n * S


def _mean_stderr(acc, N, sizes, area):
    """φ = ΣS / (N |A|) and its standard error from the batches.

    With batch sums S_b of n_b paths, φ̂ = Σ S_b / N is a ratio estimator; its variance
    is estimated as B/(B−1) Σ_b (S_b − n_b φ̂)² / N², expanded into the three running
    sums (for equal n_b it is the usual Σ (φ_b − φ̂)² / (B (B−1))).
    """
    B = len(sizes)
    n2 = float(np.sum(np.square(sizes, dtype=np.float64)))
    S, S2, nS = acc
    phi = S / N
    ss = np.maximum(S2 - 2 * phi * nS + phi * phi * n2, 0.0)
    err = np.sqrt(B / (B - 1) * ss) / N
    return phi / area, err / area
