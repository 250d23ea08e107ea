"""The plane view's benchmark: a 512 × 512 fluence picture of the Cornell box.

Target: 10⁶ light paths (every length up to ``flatland view``'s default 6) in under 5 s
on 2 cores.  Best wall-clock time of a few runs on one thread and on all threads,
with the process CPU time of each (CPU / wall close to the thread count means the
threads were busy; a speed-up below it then comes from other work on the machine).
"""

from __future__ import annotations

from .machine import best_time, loadavg


def run(quick: bool = False) -> dict:
    import numba
    from .. import load_scene
    from ..integrators.plane import render_plane
    from ..scene import compile_scene
    scene = load_scene("cornell")
    sd = compile_scene(scene)
    paths = 100_000 if quick else 1_000_000
    size = (512, 512)
    render_plane(scene, paths=2000, size=size, compiled=sd)      # compile / load the kernel
    n_all = numba.config.NUMBA_NUM_THREADS
    old = numba.get_num_threads()
    load_before = loadavg()

    def best(repeats):
        return best_time(lambda r: render_plane(scene, paths=paths, size=size, seed=r,
                                                compiled=sd), repeats)
    try:
        numba.set_num_threads(1)
        one, one_cpu = best(1 if quick else 2)
        numba.set_num_threads(n_all)
        many, many_cpu = best(2 if quick else 3)
    finally:
        numba.set_num_threads(old)
    return {"scene": "cornell", "size": list(size), "paths": paths, "max_length": 6,
            "threads": n_all, "one_thread_seconds": one, "one_thread_cpu_seconds": one_cpu,
            "all_threads_seconds": many, "all_threads_cpu_seconds": many_cpu,
            "loadavg": [load_before, loadavg()]}


def report(r: dict) -> str:
    return (f"plane view (`flatland view cornell`, {r['size'][0]} × {r['size'][1]} cells, "
            f"{r['paths']:,} light paths, k ≤ {r['max_length']}; target with 10⁶ paths: < 5 s on 2 cores):\n"
            f"  1 thread {r['one_thread_seconds']:.2f} s (CPU {r['one_thread_cpu_seconds']:.2f} s), "
            f"{r['threads']} threads {r['all_threads_seconds']:.2f} s (CPU {r['all_threads_cpu_seconds']:.2f} s), "
            f"load average {r['loadavg'][0]} before, {r['loadavg'][1]} after")
