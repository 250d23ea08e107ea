"""``flatland bench --inspector``: how quickly the inspector answers.

Three targets (issue 11), measured warm (kernels compiled, a click and a refinement
done before timing) on the Cornell box, k = 3, in two places:

* ``window``: an Agg canvas as a Tk or Qt window has it, the inspector's default window
  of 1600 × 900 px at 100 dpi; a picture is on screen when it has been drawn or blitted
  into the canvas's buffer (the window's copy of those pixels follows);
* ``notebook``: the webagg canvas that ipympl draws on, at the size ``flatland.inspect``
  gives a notebook (960 × 840 px; pixel ratio 2, a high-density screen, doubles both),
  with :class:`flatland.bench.browser.WebAggPage` as the page; a picture is on screen
  when its PNG frame has been handed to the page (the wire and the browser's decoding
  follow: the real-browser test has those).

The targets:

* **click → paths on screen ≤ 0.3 s**: a press on a strip pixel not inspected yet, until
  its paths and numbers are on screen (the press handler samples the pixel's first
  batch of sub-path pairs, updates the artists and draws).  Where a technique found no
  path in that batch the timer draws the larger batch next: "all paths" is the time
  until that is on screen too;
* **refinement to 1024 spp on screen ≤ 1.5 × its render time**: from the change that
  restarts the render (a light put down elsewhere, as at the end of a drag; a widget
  such as the MIS radio would add its own redraw of the whole figure) until the image
  of the last pass is on screen, driving the inspector's own timer callback as an event
  loop does (a first tick after ``FIRST_TICK_MS``, then one every ``TICK_MS``).  The
  render time is the passes' own seconds; beside it, one ``render_techniques`` call of
  all the samples at once.  Five refinements, each with the light somewhere new (new
  numbers in every table: no text comes from the caches); the target is judged on
  their median, the maximum is shown;
* **idle ≤ 1 s after the last interaction**: from the last event of an 8-motion drag of
  the light until the timer has stopped (nothing left to render or draw); the motions
  arrive together, as a window's queued events do, and only the latest light position
  is rendered.

The real-window and real-browser versions are the tests marked ``browser``
(tests/test_inspector_real.py).
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from .machine import loadavg, machine

TARGETS = {"click_seconds": 0.3, "refine_ratio": 1.5, "idle_seconds": 1.0}
#: refinements measured, each from a new light position; the target is on their median
REFINEMENTS = 5
#: (mode, pixel ratio): a notebook on a high-density screen draws twice the pixels each way
MODES = (("window", 1), ("notebook", 1), ("notebook", 2))


def _loop(ins, page=None, max_seconds: float = 120.0) -> float:
    """Run the inspector's timer callback like an event loop until it stops (and the page,
    if any, has no draw to ask for); the seconds."""
    start = time.perf_counter()
    while (ins._timer_running or (page is not None and page.busy)) \
            and time.perf_counter() - start < max_seconds:
        time.sleep(ins.next_tick_ms / 1000)
        if page is not None:
            page.tick()
        if ins._timer_running:
            ins._on_timer()
    return time.perf_counter() - start


def _first_draw(shown, since: float, test) -> float | None:
    """Seconds from ``since`` to the first picture on screen after it that passes ``test``;
    ``shown``: (perf_counter, spp, render revision, paths shown) of each."""
    for t, spp, revision, paths in shown:
        if t > since and test(spp, revision, paths):
            return t - since
    return None


def _single_render(st, repeats: int = 3) -> float:
    """The best of ``repeats`` renders of all the samples in one call (no passes)."""
    from ..integrators.bpt import render_techniques
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        render_techniques(st.scene, st.length, st.spp, st.seed, st.mis, st.beta, compiled=st.sd,
                          classes=st.split_by_class)
        best = min(best, time.perf_counter() - t)
    return best


def run(scene: str = "cornell", length: int = 3, spp: int = 1024, size=None,
        clicks: int = 5, mode: str = "window", pixel_ratio: int = 1,
        progress: bool = True) -> dict:
    """One mode's figures: ``window`` (an Agg canvas, 1600 × 900 px by default) or
    ``notebook`` (a webagg canvas and :class:`WebAggPage`, by default the size
    ``flatland.inspect`` gives a notebook, 960 × 840 px, times ``pixel_ratio``: 2 is a
    high-density screen, where ipympl doubles the figure's dpi)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import load_scene
    from ..inspector.app import NOTEBOOK_SIZE, WINDOW_SIZE, Inspector
    from ..inspector.view import BG
    from .browser import WebAggPage

    if progress:
        print(f"[bench] inspector, {mode} (warming up) …", file=sys.stderr, flush=True)
    load = [loadavg()]
    if size is None:
        size = [round(100 * v) for v in (NOTEBOOK_SIZE if mode == "notebook" else WINDOW_SIZE)]
    with plt.ioff():
        fig = plt.figure(figsize=(size[0] / 100, size[1] / 100), dpi=100 * pixel_ratio,
                         facecolor=BG)     # as Inspector makes its own
    page, frames = None, []
    if mode == "notebook":
        page = WebAggPage(fig, on_frame=lambda: frames.append((time.perf_counter(), *ins._picture)))
    ins = Inspector(load_scene(scene), length=length, spp=spp, live=True, fig=fig)
    # on screen: a window's draw or blit into its buffer; a notebook's frame handed over
    shown = ins.draw_log if page is None else frames
    ins._kick()
    _loop(ins, page)                            # warm: compile, first refinement, a click
    P = ins.state.n_pixels
    for j in (P // 3, 0):                       # 0: a dark corner, the larger batch too
        ins.click_pixel(j)
        _loop(ins, page)
    st = ins.state

    # clicks: new pixels, each sampled afresh
    click_seconds, all_paths_seconds, larger, path_seconds = [], [], [], []
    for j in np.linspace(P // 5, P - P // 5, clicks).astype(int):
        t0 = time.perf_counter()
        ins.click_pixel(int(j))
        seconds = _first_draw(shown, t0, lambda spp, rev, paths: paths)
        assert seconds is not None and st.pixel == int(j)
        click_seconds.append(seconds)
        larger.append(not st.pixel_paths_complete)
        _loop(ins, page)
        all_paths_seconds.append(shown[-1][0] - t0)
        t2 = time.perf_counter()
        st.drop_pixel_paths()
        st.complete_pixel_paths()
        path_seconds.append(time.perf_counter() - t2)

    # refinements from scratch to spp, on screen: each restarted by a light put down
    # somewhere new (the end of a drag; a widget would add its own redraw of the figure)
    refine = []
    for i in range(REFINEMENTS):
        c = np.asarray(st.lights[0].centre)
        draws0 = ins.draws
        t0 = time.perf_counter()
        st.move_light(0, c + np.array([0.02 * (i + 1) * (-1) ** i, 0.0]) * ins.view.size)
        ins._touch()
        _loop(ins, page)
        rev = st.revision
        image = _first_draw(shown, t0, lambda n, r, paths: n == spp and r == rev)
        with_paths = _first_draw(shown, t0, lambda n, r, paths: n == spp and r == rev and paths)
        assert st.done and st.rendered_spp == spp and image is not None
        refine.append(dict(render=sum(p.seconds for p in st.passes), image=image,
                           with_paths=with_paths, passes=len(st.passes), draws=ins.draws - draws0))
    ratios = [r["image"] / r["render"] for r in refine]
    median = refine[int(np.argsort(ratios)[len(ratios) // 2])]
    single = _single_render(st)

    # a drag: 8 motions queued together, then the release; idle when the timer stops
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
    _loop(ins, page)
    idle = time.perf_counter() - t_last
    drag_renders = len(ins.drag_render_seconds) - renders_before
    moved = float(np.hypot(*(np.asarray(st.lights[0].centre) - c0)))
    # idle after a click, too
    ins.click_pixel(P // 2)
    t_last = time.perf_counter()
    _loop(ins, page)
    idle_click = time.perf_counter() - t_last
    load.append(loadavg())
    ins.close()
    physical = list(fig.canvas.get_width_height(physical=True))
    return dict(mode=mode, scene=scene, length=length, spp=spp, size=physical,
                pixel_ratio=pixel_ratio, blit=ins.blit, frames=len(frames), pixels=P,
                click_seconds=click_seconds, click_median=statistics.median(click_seconds),
                click_max=max(click_seconds), click_larger_batch=larger,
                click_all_paths_seconds=all_paths_seconds, path_sampling_seconds=path_seconds,
                refinements=refine, refine_ratios=ratios, refine_ratio_max=max(ratios),
                refine_render_seconds=median["render"], refine_single_render_seconds=single,
                refine_on_screen_seconds=median["image"],
                refine_with_paths_seconds=median["with_paths"],
                refine_ratio=median["image"] / median["render"],
                refine_ratio_single=median["image"] / single,
                refine_passes=median["passes"], refine_draws=median["draws"],
                drag_motions=8, drag_renders=drag_renders, drag_light_moved=moved,
                idle_after_drag_seconds=idle, idle_after_click_seconds=idle_click,
                loadavg=load)


def report(r: dict) -> str:
    ok = lambda good: "meets the target" if good else "MISSES the target"   # noqa: E731
    how = {"window": "an Agg canvas, as a Tk or Qt window: on screen when drawn or blitted "
                     "into its buffer",
           "notebook": "ipympl's webagg canvas: on screen when its PNG frame is handed to the "
                       "page"}
    draws = "blitting the changed panels" if r["blit"] else "drawing the whole figure"
    density = f", pixel ratio {r['pixel_ratio']}" if r["pixel_ratio"] != 1 else ""
    n_larger = sum(r["click_larger_batch"])
    lines = [f"inspector, {r['mode']}{density}: {how[r['mode']]}; {draws} ({r['scene']}, "
             f"k = {r['length']}, {r['pixels']} pixels, {r['size'][0]} × {r['size'][1]} px; load "
             f"average {r['loadavg'][0]} → {r['loadavg'][1]}):",
             f"  click → paths on screen: median {r['click_median']:.3f} s, max {r['click_max']:.3f} s "
             f"over {len(r['click_seconds'])} new pixels (sampling all of a pixel's paths: median "
             f"{statistics.median(r['path_sampling_seconds']):.3f} s, max "
             f"{max(r['path_sampling_seconds']):.3f} s); target ≤ "
             f"{TARGETS['click_seconds']} s: {ok(r['click_max'] <= TARGETS['click_seconds'])}",
             f"    {n_larger} of them needed the larger batch of sub-path pairs: every path on "
             f"screen after max {max(r['click_all_paths_seconds']):.3f} s",
             f"  refinement to {r['spp']} spp (the median of {len(r['refine_ratios'])}; max "
             f"{r['refine_ratio_max']:.2f} ×): rendered in {r['refine_render_seconds']:.3f} s "
             f"({r['refine_passes']} passes; one call: {r['refine_single_render_seconds']:.3f} s), "
             f"on screen after {r['refine_on_screen_seconds']:.3f} s = {r['refine_ratio']:.2f} × "
             f"the passes ({r['refine_ratio_single']:.2f} × the one call; {r['refine_draws']} draws; "
             f"the pixel's paths, sampled again after the image, at "
             f"{r['refine_with_paths_seconds']:.3f} s); target ≤ {TARGETS['refine_ratio']}: "
             f"{ok(r['refine_ratio'] <= TARGETS['refine_ratio'])}",
             f"  drag of 8 queued motions: {r['drag_renders']} render(s) of the light's latest "
             f"position; idle {r['idle_after_drag_seconds']:.3f} s after the release, "
             f"{r['idle_after_click_seconds']:.3f} s after a click (target ≤ "
             f"{TARGETS['idle_seconds']} s: "
             f"{ok(max(r['idle_after_drag_seconds'], r['idle_after_click_seconds']) <= TARGETS['idle_seconds'])})"]
    return "\n".join(lines)


def machine_line(m: dict) -> str:
    import matplotlib
    return (f"machine: {m['cpu']}, {m['cores']} cores, numba {m['numba_threads']} threads; "
            f"Python {m['python']}, numpy {m['numpy']}, numba {m['numba']}, matplotlib "
            f"{matplotlib.__version__}; {m['date']}")


def main(json_path: str | None = None) -> int:
    import json
    m = machine()
    print(machine_line(m))
    out = {"machine": m, "modes": {}}
    for mode, ratio in MODES:
        r = run(mode=mode, pixel_ratio=ratio)
        out["modes"][mode if ratio == 1 else f"{mode}_x{ratio}"] = r
        print(report(r), flush=True)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(out, f, indent=1, default=float)
    return 0
