"""``flatland bench --inspector``: how quickly the inspector answers, on Agg.

Three targets (issue 11), measured warm (kernels compiled, one click and one
refinement done before timing) on a 1600 × 900 figure of the Cornell box, k = 3:

* **click → paths on screen ≤ 0.3 s**: a press on a strip pixel that has not been
  inspected yet, until the figure has been drawn with its paths and numbers (the
  press handler samples the pixel's paths, updates the artists and draws);
* **refinement to 1024 spp on screen ≤ 1.5 × its render time**: from the change that
  restarts the render (a light put down elsewhere, as at the end of a drag; a widget
  such as the MIS radio would add its own redraw of the whole figure) until the last
  pass is drawn, driving the inspector's own timer callback as an event loop does (a tick
  every ``interval`` ms); the render time is the sum of the passes' own seconds;
* **idle ≤ 1 s after the last interaction**: from the last event of an 8-motion drag
  of the light until the timer has stopped (nothing left to render or draw); the
  motions arrive together, as a window's queued events do, and only the latest light
  position is rendered.

On Agg ``draw_idle`` draws at once, so "on screen" means "drawn into the canvas"; a
window adds its own blit.  The real-window and real-browser versions are the tests
marked ``browser`` (tests/test_inspector_real.py).
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from .machine import loadavg, machine

TARGETS = {"click_seconds": 0.3, "refine_ratio": 1.5, "idle_seconds": 1.0}


def _loop(ins, max_seconds: float = 120.0) -> float:
    """Run the inspector's timer callback like an event loop until it stops; the seconds."""
    start = time.perf_counter()
    interval = ins.timer.interval / 1000
    while ins._timer_running and time.perf_counter() - start < max_seconds:
        time.sleep(interval)
        ins._on_timer()
    return time.perf_counter() - start


def run(scene: str = "cornell", length: int = 3, spp: int = 1024, size=(1600, 900),
        clicks: int = 5, progress: bool = True) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    from .. import load_scene
    from ..inspector.app import Inspector

    if progress:
        print("[bench] inspector (warming up) …", file=sys.stderr, flush=True)
    load = [loadavg()]
    ins = Inspector(load_scene(scene), length=length, spp=spp, live=True,
                    figsize=(size[0] / 100, size[1] / 100), dpi=100)
    ins._kick()
    _loop(ins)                                  # warm: compile, first refinement, a click
    P = ins.state.n_pixels
    ins.click_pixel(P // 3)
    _loop(ins)

    # clicks: new pixels, each sampled afresh
    click_seconds, path_seconds = [], []
    for j in np.linspace(P // 5, P - P // 5, clicks).astype(int):
        draws = ins.draws
        t0 = time.perf_counter()
        ins.click_pixel(int(j))
        t1 = time.perf_counter()
        assert ins.draws > draws and ins.state.pixel == int(j)
        click_seconds.append(t1 - t0)
        t2 = time.perf_counter()
        ins.state.drop_pixel_paths()
        ins.state.pixel_paths
        path_seconds.append(time.perf_counter() - t2)
        _loop(ins)

    # a refinement from scratch to spp, on screen: restarted by a light put down somewhere
    # else (the end of a drag; a widget would add its own redraw of the whole figure)
    c = np.asarray(ins.state.lights[0].centre)
    draws0 = ins.draws
    t0 = time.perf_counter()
    ins.state.move_light(0, c + np.array([0.05, 0.0]) * ins.view.size)
    ins._touch()
    ins._kick()
    _loop(ins)
    on_screen = time.perf_counter() - t0
    render = sum(p.seconds for p in ins.state.passes)
    draws_refine = ins.draws - draws0
    assert ins.state.done and ins.state.rendered_spp == spp

    # a drag: 8 motions queued together, then the release; idle when the timer stops
    st = ins.state
    c0 = np.asarray(st.lights[0].centre)
    grab = ins._grab_point(0)
    ax = ins.view.scene_ax
    to = grab + np.array([-0.3, -0.2]) * ins.view.size / 2.8
    renders_before = len(ins.drag_render_seconds)
    ins._event("button_press_event", ax, grab, button=1)
    for u in np.linspace(0, 1, 9)[1:]:
        ins._event("motion_notify_event", ax, grab + u * (to - grab), button=1)
    ins._event("button_release_event", ax, to, button=1)
    t_last = time.perf_counter()
    _loop(ins)
    idle = time.perf_counter() - t_last
    drag_renders = len(ins.drag_render_seconds) - renders_before
    moved = float(np.hypot(*(np.asarray(st.lights[0].centre) - c0)))
    # idle after a click, too
    ins.click_pixel(P // 2)
    t_last = time.perf_counter()
    _loop(ins)
    idle_click = time.perf_counter() - t_last
    load.append(loadavg())
    ins.close()
    out = dict(scene=scene, length=length, spp=spp, size=list(size), pixels=P,
               click_seconds=click_seconds, click_median=statistics.median(click_seconds),
               click_max=max(click_seconds), path_sampling_seconds=path_seconds,
               refine_render_seconds=render, refine_on_screen_seconds=on_screen,
               refine_ratio=on_screen / render, refine_passes=len(st.passes),
               refine_draws=draws_refine,
               drag_motions=8, drag_renders=drag_renders, drag_light_moved=moved,
               idle_after_drag_seconds=idle, idle_after_click_seconds=idle_click,
               loadavg=load)
    return out


def report(r: dict) -> str:
    ok = lambda good: "meets the target" if good else "MISSES the target"   # noqa: E731
    lines = [f"inspector on Agg ({r['scene']}, k = {r['length']}, {r['pixels']} pixels, "
             f"{r['size'][0]} × {r['size'][1]} px; load average {r['loadavg'][0]} → {r['loadavg'][1]}):",
             f"  click → paths on screen: median {r['click_median']:.3f} s, max {r['click_max']:.3f} s "
             f"over {len(r['click_seconds'])} new pixels (of which sampling the paths "
             f"{statistics.median(r['path_sampling_seconds']):.3f} s); target ≤ "
             f"{TARGETS['click_seconds']} s: {ok(r['click_max'] <= TARGETS['click_seconds'])}",
             f"  refinement to {r['spp']} spp: rendered in {r['refine_render_seconds']:.3f} s "
             f"({r['refine_passes']} passes, {r['refine_draws']} draws), on screen after {r['refine_on_screen_seconds']:.3f} s "
             f"= {r['refine_ratio']:.2f} × (target ≤ {TARGETS['refine_ratio']}: "
             f"{ok(r['refine_ratio'] <= TARGETS['refine_ratio'])})",
             f"  drag of 8 queued motions: {r['drag_renders']} render(s) of the light's latest "
             f"position; idle {r['idle_after_drag_seconds']:.3f} s after the release, "
             f"{r['idle_after_click_seconds']:.3f} s after a click (target ≤ "
             f"{TARGETS['idle_seconds']} s: "
             f"{ok(max(r['idle_after_drag_seconds'], r['idle_after_click_seconds']) <= TARGETS['idle_seconds'])})"]
    return "\n".join(lines)


def main(json_path: str | None = None) -> int:
    import json
    r = run()
    r["machine"] = machine()
    print(report(r))
    if json_path:
        with open(json_path, "w") as f:
            json.dump(r, f, indent=1, default=float)
    return 0
