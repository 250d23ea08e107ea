"""Rendering to a budget or a target, timed: how close ``--seconds T`` stops to T, and
what ``--until E`` costs on the 256-pixel Cornell strip (lengths 1 … 8, BPT, balance).

Warm kernels, all threads, wall-clock seconds (what the flags promise); the load
average is printed with them, since other work on the machine stretches any pass.
"""

from __future__ import annotations

import time

from .machine import loadavg


def run(quick: bool = False) -> dict:
    from .. import load_scene
    from ..integrators.bpt import render_bpt
    from ..integrators.progressive import relative_error
    from ..scene import compile_scene
    scene = load_scene("cornell").with_camera(pixels=256)
    sd = compile_scene(scene)
    render_bpt(scene, 1, 8, spp=2, seed=0, compiled=sd)          # warm
    T = 1.0 if quick else 3.0
    budget = []
    for seed in range(2 if quick else 3):
        t0 = time.perf_counter()
        r = render_bpt(scene, 1, 8, seed=seed, compiled=sd, seconds=T)
        budget.append(dict(seconds=time.perf_counter() - t0, spp=r.spp, stopped_by=r.stopped_by))
    targets = []
    for E in ((0.02,) if quick else (0.02, 0.01)):
        for seed in range(2):
            t0 = time.perf_counter()
            r = render_bpt(scene, 1, 8, seed=10 + seed, compiled=sd, until=E)
            targets.append(dict(target=E, seconds=time.perf_counter() - t0, spp=r.spp,
                                error=relative_error(r.image, r.image_stderr),
                                stopped_by=r.stopped_by))
    return dict(scene="cornell, 256 pixels, lengths 1 … 8", budget_seconds=T, budget=budget,
                targets=targets, loadavg=loadavg())


def report(r: dict) -> list[str]:
    T = r["budget_seconds"]
    lines = [f"to a budget or a target ({r['scene']}; load average {r['loadavg']}):"]
    for b in r["budget"]:
        lines.append(f"  --seconds {T:g}: stopped after {b['seconds']:.2f} s "
                     f"({100 * (b['seconds'] / T - 1):+.1f} %; target within ±10 %), {b['spp']} spp")
    for t in r["targets"]:
        lines.append(f"  --until {100 * t['target']:g}%: {t['seconds']:.2f} s, {t['spp']} spp, "
                     f"relative error {100 * t['error']:.2f} %")
    return lines
