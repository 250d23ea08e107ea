"""``flatland bench``: the figures that say how fast flatland is, and on what machine.

Printed, never asserted (speed targets live here, not in tests):

* closest-hit ray casts per second against closed polygons of 16 … 10⁶ segments,
  one thread and all threads, beside the same brute-force loop in plain C
  (``flatland/bench/raycast.py``);
* samples per second of each technique on its own (its own sub-paths only) and of
  bidirectional path tracing with MIS (sub-path reuse, every technique), at path
  lengths 2, 4, 8, 16, in the Cornell box and the pool;
* the cost of all techniques of length k as k grows (2 … 32), and its log-log slope
  (ratio-based MIS is O(k) per technique, O(k²) for all of them);
* the speed-up from one thread to all threads;
* ``--seconds T`` against T, and the time and spp ``--until E`` takes (:mod:`.budget`);
* the Sobol' sampler against the independent one at equal time (:mod:`.sampler`);
* the plane view: a 512 × 512 fluence picture of the Cornell box from 10⁶ light paths
  (:mod:`.plane`);
* Metropolis light transport: mutations per second (PSSMLT and its multiplexed form)
  at k = 4 in the Cornell box, beside BPT's samples per second in the same run;
* vertex merging: a VCM sample against a BPT sample at k = 4 in the Cornell box, the
  two timed alternately in one run (target: VCM ≤ 2× BPT), and the cost of the merging
  structure as the light vertices of an iteration grow (N_L = P light sub-paths per
  iteration, so the pixel count sets them);
* start-up: the first-ever run (empty kernel cache, so JIT compilation included) and
  a warm run of ``flatland render cornell --length 4``, with peak memory, and the
  peak memory of a 512-pixel render; ``flatland bench --first-run [N]`` runs only the
  first-ever run, N times (default 3), each with wall and CPU time and the load.

A "sample" is one pixel sample: one camera and one light sub-path and every
technique evaluated on them (for a single technique: the sub-paths it needs).

The ray-casting benchmark is :mod:`.raycast`; :mod:`.machine` records what both ran on.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from .machine import best_time, loadavg, machine


def _time_render(scene, sd, k_min, k_max, spp, techniques=None, independent=False, repeats=3):
    """Best of ``repeats`` wall-clock seconds of one render (kernels already compiled)."""
    from ..integrators.bpt import render_bpt
    best = np.inf
    for r in range(repeats):
        t0 = time.perf_counter()
        render_bpt(scene, k_min, k_max, spp, seed=r, compiled=sd, techniques=techniques,
                   independent=independent)
        best = min(best, time.perf_counter() - t0)
    return best


def technique_throughput(names=("cornell", "pool"), lengths=(2, 4, 8, 16), quick=False) -> list[dict]:
    """Samples per second per technique (independent sub-paths) and for BPT with MIS."""
    from .. import load_scene
    from ..scene import compile_scene
    rows = []
    for name in names:
        scene = load_scene(name)
        sd = compile_scene(scene)
        P = scene.camera.pixels
        for k in lengths:
            spp = max(1, (20_000 if quick else 200_000) // (P * k))
            _time_render(scene, sd, k, k, 1, repeats=1)  # warm-up
            sec = _time_render(scene, sd, k, k, spp, repeats=1 if quick else 3)
            rows.append({"scene": name, "length": k, "technique": "BPT+MIS (reuse, all s)",
                         "samples_per_second": P * spp / sec})
            for s in (sorted({0, 1, k // 2, k, k + 1}) if not quick else [0, k]):
                sec = _time_render(scene, sd, k, k, spp, techniques=lambda kk, ss, s=s: ss == s,
                                   independent=True, repeats=1 if quick else 2)
                rows.append({"scene": name, "length": k, "technique": f"s={s} t={k + 1 - s} alone",
                             "samples_per_second": P * spp / sec})
    return rows


def mlt_throughput(name="cornell", length=4, quick=False) -> dict:
    """Mutations per second of both MLT forms beside BPT samples per second, interleaved
    (BPT, PSSMLT, multiplexed, twice over; the best of each).  A PSSMLT mutation
    evaluates every technique of one camera and one light sub-path, as a BPT sample does;
    a multiplexed one evaluates a single technique.  Each chain's bootstrap (1 000 points,
    5 % of its 20 000 mutations) is included in the time."""
    from .. import load_scene
    from ..integrators.mlt import render_mlt
    from ..scene import compile_scene
    scene = load_scene(name)
    sd = compile_scene(scene)
    P = scene.camera.pixels
    chains, mutations, boot = (4, 5_000, 250) if quick else (16, 20_000, 1_000)
    spp = max(1, (20_000 if quick else 320_000) // P)
    _time_render(scene, sd, length, length, 1, repeats=1)
    for mux in (False, True):
        render_mlt(scene, length, 100, chains=2, bootstrap=10, compiled=sd, multiplexed=mux)
    best = {"bpt": math.inf, "pssmlt": math.inf, "multiplexed": math.inf}
    for r in range(1 if quick else 2):
        best["bpt"] = min(best["bpt"], _time_render(scene, sd, length, length, spp, repeats=1))
        for key, mux in (("pssmlt", False), ("multiplexed", True)):
            t0 = time.perf_counter()
            render_mlt(scene, length, mutations, chains=chains, bootstrap=boot, seed=r,
                       compiled=sd, multiplexed=mux)
            best[key] = min(best[key], time.perf_counter() - t0)
    return {"scene": name, "length": length, "chains": chains, "mutations": mutations,
            "bootstrap": boot, "bpt_samples_per_second": P * spp / best["bpt"],
            "pssmlt_mutations_per_second": chains * mutations / best["pssmlt"],
            "multiplexed_mutations_per_second": chains * mutations / best["multiplexed"]}


def vcm_cost(name="cornell", k=4, radius=0.01, quick=False) -> dict:
    """Seconds per sample of VCM (radius ``radius``) and of BPT, length k, timed alternately
    (best of each); then both at growing pixel counts P, whose N_L = P light sub-paths of
    an iteration, ≈ P·k light vertices, fill the hash grid that every camera vertex queries."""
    from .. import load_scene
    from ..integrators.bpt import render_bpt
    from ..integrators.vcm import render_vcm_lengths
    from ..scene import compile_scene

    def pair(scene, spp, repeats):
        sd = compile_scene(scene)
        P = scene.camera.pixels
        bpt = lambda r: render_bpt(scene, k, k, spp, seed=r, compiled=sd)
        vcm = lambda r: render_vcm_lengths(scene, k, k, spp, seed=r, radius=radius, compiled=sd)
        bpt(0), vcm(0)   # compile, warm caches
        b, v = np.inf, np.inf
        for r in range(repeats):   # interleaved: the machine's load falls on both alike
            b = min(b, best_time(bpt, 1)[0])
            v = min(v, best_time(vcm, 1)[0])
        return {"pixels": P, "light_vertices_per_iteration": P * k,
                "bpt_us_per_sample": b / (P * spp) * 1e6, "vcm_us_per_sample": v / (P * spp) * 1e6,
                "ratio": v / b}
    scene = load_scene(name)
    load_before = loadavg()
    main = pair(scene, max(1, (20_000 if quick else 200_000) // scene.camera.pixels), 2 if quick else 5)
    growth = [pair(scene.with_camera(pixels=P), max(1, (20_000 if quick else 100_000) // P),
                   1 if quick else 3)
              for P in ((128, 1024) if quick else (128, 1024, 8192))]
    return {"scene": name, "length": k, "radius": radius, **main, "growth": growth,
            "loadavg": [load_before, loadavg()]}


def length_scaling(name="cornell", lengths=(2, 4, 8, 16, 32), quick=False) -> dict:
    """Seconds per sample of all techniques of length k (one length at a time), and the slope."""
    from .. import load_scene
    from ..scene import compile_scene
    scene = load_scene(name)
    sd = compile_scene(scene)
    P = scene.camera.pixels
    per_sample = []
    for k in lengths:
        spp = max(1, (10_000 if quick else 60_000) // P)
        _time_render(scene, sd, k, k, 1, repeats=1)
        per_sample.append(_time_render(scene, sd, k, k, spp, repeats=1 if quick else 3) / (P * spp))
    slope = float(np.polyfit(np.log(lengths), np.log(per_sample), 1)[0])
    # the part that grows fastest: from the two longest lengths
    tail = float(np.log(per_sample[-1] / per_sample[-2]) / np.log(lengths[-1] / lengths[-2]))
    return {"scene": name, "lengths": list(lengths), "seconds_per_sample": per_sample,
            "loglog_slope": slope, "loglog_slope_longest": tail}


def thread_speedup(name="cornell", k=4, quick=False) -> dict:
    """One thread against all threads, BPT with MIS; best of several wall-clock runs.

    Also the process CPU time of the best all-threads run over one thread's: 1 means
    the threads do no extra work, so that a speed-up below the thread count comes
    from the machine (other processes on the cores), not from the renderer.
    """
    import numba
    from .. import load_scene
    from ..integrators.bpt import render_bpt
    from ..scene import compile_scene
    scene = load_scene(name)
    sd = compile_scene(scene)
    P = scene.camera.pixels
    spp = max(1, (100_000 if quick else 500_000) // (P * k))
    _time_render(scene, sd, k, k, 1, repeats=1)
    n_all = numba.config.NUMBA_NUM_THREADS
    old = numba.get_num_threads()
    load_before = loadavg()

    def best(repeats):
        return best_time(lambda r: render_bpt(scene, k, k, spp, seed=r, compiled=sd), repeats)
    try:
        numba.set_num_threads(1)
        one, one_cpu = best(3 if quick else 5)
        numba.set_num_threads(n_all)
        many, many_cpu = best(3 if quick else 5)
    finally:
        numba.set_num_threads(old)
    return {"scene": name, "length": k, "threads": n_all, "one_thread_sps": P * spp / one,
            "all_threads_sps": P * spp / many, "speedup": one / many,
            "cpu_efficiency": one_cpu / many_cpu if many_cpu > 0 else None,
            "loadavg": [load_before, loadavg()]}


# Peak memory is the child's VmHWM (Linux): ru_maxrss would be wrong, since Linux
# carries the parent's peak over into a child across fork/vfork + exec, so that after
# the ray-casting benchmarks every child would report the benchmark's own peak.
_CHILD = """
import resource, sys, time
t0 = time.perf_counter()
from flatland.cli import main
main(sys.argv[1:])
print("SECONDS", time.perf_counter() - t0)
peak = None
try:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                peak = int(line.split()[1])
except OSError:
    pass
if peak is None:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print("MAXRSS_KB", peak)
"""


# the same render through the Python API: start-up without the command line's imports
_API = """
from flatland import load_scene, render_techniques
render_techniques(load_scene("cornell"), length=4, spp=64)
"""


def _child(args, cache_dir, code=None):
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    script = _CHILD if code is None else _CHILD.replace(
        "from flatland.cli import main\nmain(sys.argv[1:])\n", code.strip() + "\n")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True,
                         env=env, timeout=900)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"benchmark child failed: {out.stderr[-2000:]}")
    rss = int(next(l.split()[1] for l in out.stdout.splitlines() if l.startswith("MAXRSS_KB")))
    # the child's CPU time (user + system): on a shared machine, wall time also counts
    # the waits for a core, CPU time only the work
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_seconds": wall, "cpu_seconds": cpu, "peak_memory_mb": rss / 1024}


FIRST_RUN_ARGS = ["render", "cornell", "--length", "4", "--spp", "64", "--quiet"]


def first_runs(repeats: int = 1) -> list[dict]:
    """``repeats`` first-ever runs of ``flatland render cornell --length 4``, each with a
    private, empty kernel cache (so numba compiles everything it calls, without touching
    the user's cache): wall and CPU seconds, peak memory, load average before and after."""
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            load_before = loadavg()
            run = _child(FIRST_RUN_ARGS, cache)
            run["loadavg"] = [load_before, loadavg()]
            runs.append(run)
    return runs


def startup() -> dict:
    """First-ever (empty cache) and warm runs of ``flatland render cornell --length 4``."""
    args = FIRST_RUN_ARGS
    with tempfile.TemporaryDirectory() as cache:
        # a private, empty cache: the first-ever run, without touching the user's cache
        load_before = loadavg()
        cold = _child(args, cache)
        cold["loadavg"] = [load_before, loadavg()]
        warm = min((_child(args, cache) for _ in range(3)), key=lambda r: r["wall_seconds"])
        api = min((_child([], cache, _API) for _ in range(3)), key=lambda r: r["wall_seconds"])
        big = _child(args[:-1] + ["--pixels", "512", "--quiet"], cache)
        # memory against image size and path length (light paths splat anywhere)
        memory = [dict(pixels=P, length=k, **_child(["render", "cornell", "--length", str(k),
                                                      "--spp", "2", "--pixels", str(P), "--quiet"],
                                                     cache))
                  for P, k in ((1024, 16), (16384, 4), (16384, 16))]
    return {"command": "flatland " + " ".join(args), "first_ever": cold, "warm": warm,
            "warm_api": api, "warm_512_pixels": big, "memory": memory}


def run(quick: bool = False, progress: bool = True) -> dict:
    from . import budget, plane, raycast, sampler
    steps = [("raycast", lambda: raycast.run(quick)),
             ("techniques", lambda: technique_throughput(quick=quick,
                                                         lengths=(2, 4) if quick else (2, 4, 8, 16))),
             ("length_scaling", lambda: length_scaling(quick=quick,
                                                       lengths=(2, 4, 8, 16) if quick else (2, 4, 8, 16, 32))),
             ("threads", lambda: thread_speedup(quick=quick)),
             ("budget", lambda: budget.run(quick)),
             ("sampler", lambda: sampler.run(quick)),
             ("plane", lambda: plane.run(quick)),
             ("mlt", lambda: mlt_throughput(quick=quick)),
             ("vcm", lambda: vcm_cost(quick=quick)),
             ("startup", startup)]
    results = {"machine": machine(), "quick": quick}
    for name, fn in steps:
        if progress:
            print(f"[bench] {name} …", file=sys.stderr, flush=True)
        results[name] = fn()
    results["machine"]["loadavg_end"] = loadavg()
    return results


def report(r: dict) -> str:
    """The results as text."""
    m = r["machine"]
    lines = [f"flatland bench{' --quick' if r['quick'] else ''} on {m['cpu']}, {m['cores']} cores "
             f"({m['numba_threads']} numba threads), Python {m['python']}, numpy {m['numpy']}, "
             f"numba {m['numba']}, {m['date']}",
             f"load average {m.get('loadavg')} at the start, {m.get('loadavg_end')} at the end"
             + ("   (other work on the machine: timings are noisy)"
                if max(m.get("loadavg") or 0, m.get("loadavg_end") or 0) > 0.5 else ""), ""]
    from . import raycast
    lines.append(raycast.report(r["raycast"]))
    lines += ["", "samples per second (a sample = one pixel sample; target: cornell k = 4 "
              "BPT+MIS ≥ 300,000):",
              f"  {'scene':8} {'k':>3}  {'technique':26} {'samples/s':>12}"]
    for row in r["techniques"]:
        lines.append(f"  {row['scene']:8} {row['length']:3d}  {row['technique']:26} "
                     f"{row['samples_per_second']:12,.0f}")
    ls = r["length_scaling"]
    lines += ["", f"cost of all techniques of length k ({ls['scene']}, BPT with MIS):"]
    for k, sec in zip(ls["lengths"], ls["seconds_per_sample"]):
        lines.append(f"  k = {k:2d}: {sec * 1e6:8.2f} µs per sample")
    lines.append(f"  log-log slope {ls['loglog_slope']:.2f} overall, {ls['loglog_slope_longest']:.2f} "
                 "between the two longest lengths (target: ≤ 2)")
    th = r["threads"]
    lines += ["", f"threads ({th['scene']}, k = {th['length']}): 1 thread {th['one_thread_sps']:,.0f}/s, "
              f"{th['threads']} threads {th['all_threads_sps']:,.0f}/s, speed-up {th['speedup']:.2f}× "
              "(target ≥ 1.8)"
              + (f"; CPU-time efficiency {th['cpu_efficiency']:.2f} (1 = no extra work), "
                 f"load average {th['loadavg'][0]} before, {th['loadavg'][1]} after"
                 if th.get("cpu_efficiency") else "")]
    if "budget" in r:
        from . import budget
        lines += [""] + budget.report(r["budget"])
    if "sampler" in r:
        from . import sampler
        lines += [""] + sampler.report(r["sampler"])
    if "plane" in r:
        from . import plane
        lines += ["", plane.report(r["plane"])]
    ml = r.get("mlt")
    if ml:
        lines += ["", f"Metropolis light transport ({ml['scene']}, k = {ml['length']}, {ml['chains']} "
                  f"chains × {ml['mutations']:,} mutations, bootstrap {ml['bootstrap']:,} per chain, "
                  "all threads):",
                  f"  BPT+MIS (reuse, all s)    {ml['bpt_samples_per_second']:12,.0f} samples/s",
                  f"  PSSMLT (all s per state)  {ml['pssmlt_mutations_per_second']:12,.0f} mutations/s",
                  f"  multiplexed (one s)       {ml['multiplexed_mutations_per_second']:12,.0f} mutations/s"]
    if "vcm" in r:
        v = r["vcm"]
        lines += ["", f"vertex merging ({v['scene']}, k = {v['length']}, radius {v['radius']:g}, "
                  f"timed alternately with BPT): VCM {v['vcm_us_per_sample']:.2f} µs per sample, "
                  f"BPT {v['bpt_us_per_sample']:.2f} µs, ratio {v['ratio']:.2f} (target ≤ 2); "
                  f"load average {v['loadavg'][0]} before, {v['loadavg'][1]} after",
                  "  as the light vertices of an iteration grow (N_L = P light sub-paths):"]
        lines += [f"    P = {g['pixels']:5d} ({g['light_vertices_per_iteration']:6d} light vertices): "
                  f"VCM {g['vcm_us_per_sample']:.2f} µs, BPT {g['bpt_us_per_sample']:.2f} µs per sample, "
                  f"ratio {g['ratio']:.2f}" for g in v["growth"]]
    st = r["startup"]
    lines += ["", f"start-up of `{st['command']}`:",
              "  first-ever run (compiles): " + _first_run_line(st["first_ever"]),
              f"  warm run: {st['warm']['wall_seconds']:.2f} s, peak {st['warm']['peak_memory_mb']:.0f} MB"
              " (best of 3; target < 2 s)",
              *([f"  warm run through the Python API (render_techniques, no command-line "
                 f"imports): {st['warm_api']['wall_seconds']:.2f} s, "
                 f"peak {st['warm_api']['peak_memory_mb']:.0f} MB"] if "warm_api" in st else []),
              f"  warm run at 512 pixels: {st['warm_512_pixels']['wall_seconds']:.2f} s, "
              f"peak {st['warm_512_pixels']['peak_memory_mb']:.0f} MB (target < 500 MB)"]
    if "memory" in st:
        lines.append("  peak memory of `flatland render cornell --spp 2 --pixels P --length k` "
                     "(target at P = 16,384, k = 16: ≤ 300 MB):")
        lines += [f"    P = {m['pixels']:6,d}, k = {m['length']:2d}: {m['peak_memory_mb']:5.0f} MB, "
                  f"{m['wall_seconds']:.2f} s" for m in st["memory"]]
    return "\n".join(lines)


def _first_run_line(run: dict) -> str:
    cpu = f" ({run['cpu_seconds']:.1f} s CPU)" if "cpu_seconds" in run else ""
    load = (f"; load average {run['loadavg'][0]} before, {run['loadavg'][1]} after"
            if "loadavg" in run else "")
    return (f"{run['wall_seconds']:.1f} s wall{cpu}, peak {run['peak_memory_mb']:.0f} MB "
            f"(target < 20 s){load}")


def first_run_report(r: dict) -> str:
    """The first-ever runs (``flatland bench --first-run``) as text, with the machine."""
    m = r["machine"]
    runs = r["first_runs"]
    walls = sorted(x["wall_seconds"] for x in runs)
    lines = [f"flatland bench --first-run on {m['cpu']}, {m['cores']} cores, Python {m['python']}, "
             f"numba {m['numba']}, {m['date']}",
             f"first-ever `flatland {' '.join(FIRST_RUN_ARGS)}` (empty kernel cache: numba compiles "
             "what the command calls), target < 20 s:"]
    lines += [f"  run {i + 1}: " + _first_run_line(x) for i, x in enumerate(runs)]
    lines.append(f"  median {walls[len(walls) // 2]:.1f} s wall, best {walls[0]:.1f} s")
    return "\n".join(lines)


def main(quick: bool = False, json_path: str | None = None, first_run: int = 0) -> int:
    if first_run:
        r = {"machine": machine(), "first_runs": first_runs(first_run)}
        r["machine"]["loadavg_end"] = loadavg()
        print(first_run_report(r))
    else:
        r = run(quick)
        print(report(r))
    if json_path:
        with open(json_path, "w") as f:
            json.dump(r, f, indent=1, default=float)
    return 0
