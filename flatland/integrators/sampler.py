"""The low-discrepancy sampler: renders from Owen-scrambled Sobol' points, with error
bars from independent replicas.

``render_bpt(..., sampler="sobol", replicas=R)`` renders R replicas of spp // R samples
per pixel, each from its own scramble of the per-pixel Sobol' sequences
(kernels/sobol.py, kernels/rng.py), and returns their mean, with standard errors from
the spread of the replicas: std_r / √R, per pixel and per technique.  Within one
replica the samples of a pixel are stratified, not independent, so their own spread
would overstate the error; across replicas they are independent, and each replica is
unbiased (every scrambled point is uniform on [0, 1)^D).

Which numbers are stratified: the first CAMERA_DIMS numbers of every camera sub-path
(its pixel position — or lens, then pixel — and first bounces) and the first
DIMENSIONS − CAMERA_DIMS of every light sub-path (light choice, position, direction,
first bounce); the rest are independent.  So it helps most where the image is made
of short paths with smooth integrands, and little for long paths, discontinuities
(visibility) and glossy rejection loops.  The bench (``flatland bench``) measures it.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError

SAMPLERS = ("independent", "sobol")
#: replicas of a ``sobol`` render unless told: enough for a standard error (7 degrees of
#: freedom), few enough that each replica keeps many stratified samples
DEFAULT_REPLICAS = 8


def check_sampler(sampler, replicas, spp):
    if sampler not in SAMPLERS:
        raise SceneError("sampler", f"unknown sampler {sampler!r}; expected one of {', '.join(SAMPLERS)}")
    if sampler == "independent":
        return None
    R = DEFAULT_REPLICAS if replicas is None else replicas
    if isinstance(R, bool) or not isinstance(R, (int, np.integer)) or R < 2:
        raise SceneError("replicas", f"need a whole number ≥ 2 of replicas for a standard error, got {R!r}")
    if spp < R:
        raise SceneError("spp", f"the sobol sampler splits the spp among {R} replicas: give --spp ≥ {R}")
    return int(R)


def _mean_and_stderr(stack):
    """Mean over replicas (axis 0) and its standard error std / √R."""
    stack = np.asarray(stack)
    return stack.mean(axis=0), stack.std(axis=0, ddof=1) / np.sqrt(stack.shape[0])


def combine_replicas(runs):
    """One BPTImages from R replica renders (each a BPTImages of the same settings)."""
    from dataclasses import replace
    R = len(runs)
    first = runs[0]
    spp = sum(r.spp for r in runs)
    lengths = []
    for i, t0 in enumerate(first.lengths):
        per = [r.lengths[i] for r in runs]
        fields = {}
        for name in ("unweighted", "weighted", "image"):
            m, e = _mean_and_stderr([getattr(p, name) for p in per])
            fields[name], fields[name + "_stderr"] = m, e
        samples = t0.samples // t0.spp * spp
        extra = dict(t0.extra, sampler="sobol", replicas=R)
        lengths.append(replace(t0, spp=spp, samples=samples, seconds=sum(p.seconds for p in per),
                               extra=extra, **fields))
    image, image_err = _mean_and_stderr([r.image for r in runs])
    return replace(first, lengths=lengths, image=image, image_stderr=image_err,
                   seconds=sum(r.seconds for r in runs), spp=spp)
