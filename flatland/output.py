"""What the command line writes: ``.npz`` archives and labelled strip images (``.png``).

``flatland mlt --out`` writes an :class:`~flatland.integrators.mlt.MLTImage`
(:func:`save_mlt`).  ``flatland render --out`` writes a :class:`~flatland.integrators.bpt.TechniqueImages`
(:func:`save_result`), ``flatland bpt --out`` a
:class:`~flatland.integrators.bpt.BPTImages` (:func:`save_bpt`): as arrays, or as a
figure of strips, one per technique or per length, drawn with
:mod:`flatland.figures.strips` (a 1D image as a horizontal strip, one exposure per
figure, printed in it).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from .figures.page import BACKGROUND
from .figures.strips import Strip, auto_white, strip_figure
from .kernels.technique import CAN_SAMPLE
from .path_class import percent
from .technique import Technique


def _mean_note(values, stderr):
    return f"mean {values.mean():.4g} ± {np.sqrt((stderr ** 2).sum()) / len(values):.2g}"


def _missed_note(result, s: int) -> str:
    """"; cannot sample L D S E, L S S E (74 % of the image)" for a result split by
    path class, where technique s misses classes that carry light; else ""."""
    c = result.classes
    rows = [] if c is None else [r for r in c.cannot_sample(s) if r[2] > 0]
    if not rows:
        return ""
    named = ", ".join(r[0] for r in rows[:2]) + (" …" if len(rows) > 2 else "")
    return f"; cannot sample {named} ({percent(sum(r[2] for r in rows))} of the image)"
def _has_merges(result) -> bool:
    return getattr(result, "merge_unweighted", None) is not None


def technique_strips(result, which: str = "unweighted") -> list[Strip]:
    """One strip per technique of a :class:`~flatland.integrators.bpt.TechniqueImages`
    (with path classes, the note names the classes a technique cannot sample; for a VCM
    render, one strip per merging technique after them)."""
    out = []
    for i, s in enumerate(result.s):
        values = getattr(result, which)[i] if result.can_sample[i] else None
        err = getattr(result, which + "_stderr")[i]
        note = result.why_not[i] if values is None else \
            _mean_note(values, err) + _missed_note(result, int(s))
        out.append(Strip(Technique(result.length, int(s)).label, values, note))
    if _has_merges(result):
        for q, i in enumerate(result.merge_vertex):
            values = getattr(result, "merge_" + which)[q] if result.merge_can_sample[q] else None
            err = getattr(result, "merge_" + which + "_stderr")[q]
            note = result.merge_why_not[q] if values is None else _mean_note(values, err)
            out.append(Strip(Technique.merge(result.length, int(i)).label, values, note))
    return out


def class_strips(result, limit: int = 10) -> list[Strip]:
    """The combined image split by path class, the largest classes first (at most
    ``limit``), each noted with its share and the techniques that cannot sample it."""
    c = result.classes
    share = c.shares()
    out = []
    for i in np.argsort(-share)[:limit]:
        if share[i] <= 0:
            break
        # (a technique that samples nothing in the scene says so in its own strip)
        unable = [int(s) for s in result.s
                  if result.can_sample[s] and c.obstacle[s, i] != CAN_SAMPLE]
        why = f"; s = {', '.join(map(str, unable))} cannot sample it" if unable else ""
        out.append(Strip(c.names[i], c.image[i], f"{percent(share[i])} of the image{why}"))
    return out


def weight_strips(result) -> list[Strip]:
    """Per-pixel MIS weight (weighted / unweighted) of each technique, in [0, 1]."""
    w = result.weights
    out = [Strip(Technique(result.length, int(s)).label, w[i] if result.can_sample[i] else None,
                 result.why_not[i] if not result.can_sample[i] else f"share {result.shares[i].mean():.2f}")
           for i, s in enumerate(result.s)]
    if _has_merges(result):
        mw, ms = result.merge_weights, result.merge_shares
        out += [Strip(Technique.merge(result.length, int(i)).label,
                      mw[q] if result.merge_can_sample[q] else None,
                      result.merge_why_not[q] if not result.merge_can_sample[q]
                      else f"share {ms[q].mean():.2f}")
                for q, i in enumerate(result.merge_vertex)]
    return out


def technique_figure(result) -> Image.Image:
    """Unweighted contributions, MIS weights, weighted contributions and the combined image."""
    sub = f"{result.spp} spp, seed {result.seed}, {result.mis} heuristic"
    if _has_merges(result):
        sub += (f", {result.estimator.upper()} radius {result.radius:g}"
                + (f" → {result.radius_final:.3g} (α = {result.alpha:g})" if result.alpha < 1 else ""))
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
    if result.classes is not None and len(result.classes.names):
        panels.append(strip_figure(
            class_strips(result), "the combined image by path class (L light, D diffuse, "
            "G glossy, S mirror or glass, E eye)", white=white,
            subtitle="each technique's own estimate misses the classes it cannot sample"))
    W = max(p.width for p in panels)
    H = sum(p.height for p in panels)
    img = Image.new("RGB", (W, H), BACKGROUND)
    y = 0
    for p in panels:
        img.paste(p, (0, y))
        y += p.height
    return img


def _write_atomically(path: Path, write) -> Path:
    """Run ``write(file)`` on a temporary file beside ``path``, then rename it to ``path``:
    a failure or an interruption never leaves a half-written output behind."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        # mkstemp makes the file private (0600); give it the mode a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path


def save_bpt(result, path: str | Path, scene_name: str) -> Path:
    """Write a :class:`~flatland.integrators.bpt.BPTImages` as .npz or .png (one strip per
    length).  The render time goes into the .npz (``seconds``), not into the picture, so
    that the same settings and seed give the same PNG, byte for byte."""
    path = Path(path)
    if path.suffix.lower() == ".npz":
        data = {"image": result.image, "image_stderr": result.image_stderr,
                "lengths": np.array([r.length for r in result.lengths]),
                "length_images": np.stack([r.image for r in result.lengths]),
                "length_images_stderr": np.stack([r.image_stderr for r in result.lengths]),
                "independent": result.independent, "seconds": result.seconds,
                "spp": result.spp, "interrupted": result.interrupted, "stopped_by": result.stopped_by,
                "sampler": result.sampler, "replicas": result.replicas}
        return _write_atomically(path, lambda f: np.savez_compressed(f, **data))
    strips = [Strip(f"k = {r.length}", r.image, _mean_note(r.image, r.image_stderr)) for r in result.lengths]
    strips.append(Strip("all lengths", result.image, _mean_note(result.image, result.image_stderr)))
    first = result.lengths[0]
    title = f"{scene_name}: bidirectional path tracing, lengths {first.length}…{result.lengths[-1].length}"
    sub = (f"{first.spp} spp, seed {first.seed}, {first.mis} heuristic, "
           f"{'independent techniques' if result.independent else 'sub-path reuse'}")
    image = strip_figure(strips, title, subtitle=sub)
    return _write_atomically(path, lambda f: image.save(f, format="PNG"))


def save_result(result, path: str | Path) -> Path:
    """Write a render result as ``.npz`` (arrays) or ``.png`` (labelled strips), through a
    temporary file; the PNG holds no timing, so it is the same for the same settings."""
    path = Path(path)
    if path.suffix.lower() == ".npz":
        data = result.to_npz_dict()
        return _write_atomically(path, lambda f: np.savez_compressed(f, **data))
    if path.suffix.lower() == ".png":
        image = technique_figure(result)
        return _write_atomically(path, lambda f: image.save(f, format="PNG"))
    from .errors import SceneError
    raise SceneError("--out", f"unknown output type {path.suffix!r}: use .npz or .png")


def save_plane(results, path: str | Path, scene) -> Path:
    """Write ``flatland view``'s pictures of the plane (:class:`~flatland.integrators.plane.
    PlaneImages`, one per kind: fluence, importance) as .npz arrays or a .png figure.

    In the .npz, per kind (``fluence`` or ``importance``): ``<kind>`` [H, W] over the
    lengths asked for, ``<kind>_stderr``, and with ``--by-length`` ``<kind>_by_length``
    [lengths, H, W] and its ``_stderr``; then ``extent`` (X0, X1, Y0, Y1), ``length``
    (the path lengths included), ``paths``, ``seed``, ``batches``, ``seconds``.  Cell
    (i, j) is centred at x = X0 + (j + ½)Δx, y = Y1 − (i + ½)Δy (row 0 at the top).
    """
    path = Path(path)
    if path.suffix.lower() == ".npz":
        r0 = results[0]
        data = {"extent": np.array(r0.extent), "length": np.array(r0.lengths),
                "paths": r0.paths, "seed": r0.seed, "batches": r0.batches,
                "seconds": sum(r.seconds for r in results)}
        for r in results:
            data[r.what] = r.image
            data[r.what + "_stderr"] = r.stderr
            if r.by_length is not None:
                data[r.what + "_by_length"] = r.by_length
                data[r.what + "_by_length_stderr"] = r.by_length_stderr
        return _write_atomically(path, lambda f: np.savez_compressed(f, **data))
    from .figures.plane import view_figure
    image = view_figure(scene, results)
    return _write_atomically(path, lambda f: image.save(f, format="PNG"))


def save_mlt(result, path: str | Path) -> Path:
    """Write an :class:`~flatland.integrators.mlt.MLTImage` as ``.npz`` (``image``,
    ``image_stderr``, ``acceptance``, ``technique_share`` [k+2] for the multiplexed
    form, the chains' images and normalisations) or ``.png`` (a strip with its mean);
    the PNG holds no timing."""
    path = Path(path)
    if path.suffix.lower() == ".npz":
        data = {"image": result.image, "image_stderr": result.stderr,
                "acceptance": result.acceptance, "acceptance_large": result.acceptance_large,
                "acceptance_small": result.acceptance_small, "chain_images": result.chain_images,
                "normalization": result.normalization, "length": result.length,
                "mutations": result.mutations, "bootstrap": result.bootstrap,
                "large_step": result.large_step, "seed": result.seed,
                "multiplexed": result.multiplexed, "found_path": result.found_path,
                "lost": result.lost, "warning": result.warning, "seconds": result.seconds}
        if result.technique_share is not None:
            data["technique_share"] = result.technique_share
        return _write_atomically(path, lambda f: np.savez_compressed(f, **data))
    err = result.chain_images.mean(axis=1).std(ddof=1) / np.sqrt(result.chains)
    note = (f"mean {result.image.mean():.4g} ± {err:.2g}" if result.found_path
            else "zero: the bootstrap found no path")
    form = "multiplexed MLT" if result.multiplexed else "PSSMLT"
    strips = [Strip(f"{form}, k = {result.length}", result.image if result.found_path else None, note)]
    sub = (f"{result.chains} chains × {result.mutations} mutations, large steps {result.large_step:g}, "
           f"seed {result.seed}, acceptance {result.acceptance:.3f}")
    image = strip_figure(strips, f"{result.scene_name}: Metropolis light transport", subtitle=sub)
    return _write_atomically(path, lambda f: image.save(f, format="PNG"))
