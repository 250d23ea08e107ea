"""The low-discrepancy sampler against the independent one, at equal time.

For each scene, both samplers render the same settings (``spp`` samples per pixel, all
threads, warm kernels); the error is the image's relative RMS standard error,
sqrt(mean_j σ_j²) / mean_j I_j — for ``sobol`` from its independent replicas, so both
are honest estimates of the RMSE against the truth — averaged (in squares) over a few
seeds.  At equal time means: the time to reach 1 % extrapolated as t·(E / 1 %)², valid
when the error falls as 1/√spp (the independent sampler's rate); the rate measured
between two spp is printed too (−0.5: no better than random; below −0.5: the
stratification pays more as spp grows).
"""

from __future__ import annotations

import math
import time

from .machine import loadavg

#: (scene, pixels or None, lengths): the Cornell strip of the 1-second target, the pool,
#: Veach's scene
SCENES = (("cornell", 256, (1, 8)), ("pool", None, (1, 6)), ("veach_mis", None, (1, 4)))


def _error(scene, sd, lengths, spp, sampler, seeds):
    from ..integrators.bpt import render_bpt
    from ..integrators.progressive import relative_error
    errs, secs = [], []
    for seed in seeds:
        t0 = time.perf_counter()
        r = render_bpt(scene, *lengths, spp=spp, seed=seed, compiled=sd, sampler=sampler)
        secs.append(time.perf_counter() - t0)
        errs.append(relative_error(r.image, r.image_stderr))
    return math.sqrt(sum(e * e for e in errs) / len(errs)), min(secs)


def run(quick: bool = False) -> dict:
    from .. import load_scene
    from ..integrators.bpt import render_bpt
    from ..scene import compile_scene
    spps = (32, 128) if quick else (64, 256)
    seeds = (1, 2) if quick else (1, 2, 3)
    rows = []
    for name, pixels, lengths in SCENES:
        scene = load_scene(name)
        if pixels:
            scene = scene.with_camera(pixels=pixels)
        sd = compile_scene(scene)
        for sampler in ("independent", "sobol"):
            render_bpt(scene, *lengths, spp=8, seed=0, compiled=sd, sampler=sampler)   # warm
            meas = [_error(scene, sd, lengths, n, sampler, seeds) for n in spps]
            (e0, t0), (e1, t1) = meas
            rate = math.log(e1 / e0) / math.log(spps[1] / spps[0]) if e0 > 0 and e1 > 0 else float("nan")
            rows.append(dict(scene=name, pixels=scene.camera.pixels, lengths=list(lengths),
                             sampler=sampler, spp=list(spps), error=[e0, e1], seconds=[t0, t1],
                             rate=rate, seconds_to_1pct=t1 * (e1 / 0.01) ** 2,
                             spp_to_1pct=spps[1] * (e1 / 0.01) ** 2))
    return dict(rows=rows, loadavg=loadavg())


def report(r: dict) -> list[str]:
    lines = [f"samplers at equal time (relative RMS standard error; sobol: from 8 replicas; "
             f"load average {r['loadavg']}):",
             f"  {'scene':10} {'P':>4} {'lengths':>7}  {'sampler':11} {'error at spp':>24} "
             f"{'rate':>6} {'time to 1 %':>12} {'spp to 1 %':>10}"]
    for w in r["rows"]:
        errs = ", ".join(f"{100 * e:.2f} % @ {n}" for e, n in zip(w["error"], w["spp"]))
        lines.append(f"  {w['scene']:10} {w['pixels']:4d} {w['lengths'][0]:>3}–{w['lengths'][1]:<3}  "
                     f"{w['sampler']:11} {errs:>24} {w['rate']:6.2f} {w['seconds_to_1pct']:10.2f} s "
                     f"{w['spp_to_1pct']:10.0f}")
    return lines
