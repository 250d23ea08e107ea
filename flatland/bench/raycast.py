"""Closest-hit ray casting: flatland's BVH against brute force and a plain C loop.

Scenes are closed noisy circles of N segments: vertex k at angle 2πk/N and radius
1 + 0.5·h·ξ_k, ξ_k uniform in [-1, 1], h = 2π/N the edge length (noise in proportion
to the edges, so every N looks alike at its own scale).  Rays start uniformly in the
disc of radius 0.5 and go in uniformly random directions (unit length), tmin = 0,
tmax = inf; every ray hits.  The same rays are used for every method.

N = 16, 256, 4096, 65536, 10^5 and 10^6 (quick mode: no 10^6, 200 000 rays instead
of 10^6).  Reported per N: BVH build time; flatland BVH casts per second on one thread
and on all threads (``intersect_many``, a numba.prange batch), and on one thread for
the same rays sorted into a coherent order; flatland brute force
(``intersect_brute_many``, one thread); and the same brute-force loop in plain C
(gcc -O2, called through ctypes; its results are checked bit for bit against
flatland's brute force).  Headline: flatland BVH at 16 segments, one thread, over C
brute force at 16 segments.

Clocks.  One-thread figures are the CPU time of the working thread, which leaves out
the time other processes hold the core; multi-thread figures are wall time, each run
started when the machine is idle, and come with the CPU time of the run, which shows
whether the threads did extra work.  The waiting for an idle machine is capped: at
most 30 s before a run and 60 s in all (quick mode: 5 s and 10 s), so that a busy
machine costs a minute, not half an hour; the report says how many runs started
idle.  numba compiles for the host CPU, gcc -O2 for baseline x86-64; both
brute-force loops are scalar and branchy.

    python -m flatland.bench.raycast [--quick]     (or: flatland bench)
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numba
import numpy as np

from flatland.bench.machine import loadavg, machine
from flatland.kernels.bvh import build_bvh
from flatland.kernels.geometry import intersect_brute_many, intersect_many
from flatland.scene import Camera, Material, PointLight, Scene, Shape, compile_scene

SIZES = (16, 256, 4096, 65536, 100_000, 1_000_000)
QUICK_SIZES = (16, 256, 4096, 65536, 100_000)
BRUTE_WORK = 3e8        # segment tests allowed per brute-force measurement (full mode)
QUICK_BRUTE_WORK = 5e7
IDLE_BUDGET = 60.0      # seconds of waiting for an idle machine, all runs together
QUICK_IDLE_BUDGET = 10.0
IDLE_PER_WAIT = 30.0    # at most this long before any one run
QUICK_IDLE_PER_WAIT = 5.0

C_SOURCE = r"""
#include <math.h>
#include <stdint.h>

/* The brute-force loop of flatland.kernels.geometry.intersect_brute, in C:
   D(p) = cross(d, p - o), crossed iff (D(a) > 0) != (D(b) > 0),
   t = (D(a) T(b) - D(b) T(a)) / ((D(a) - D(b)) |d|^2), T(p) = d . (p - o). */
void cast_brute(int64_t S, const double *a, const double *b, int64_t R,
                const double *o, const double *d, double tmin, double tmax,
                double *t_out, int64_t *seg_out)
{
    for (int64_t r = 0; r < R; r++) {
        double ox = o[2 * r], oy = o[2 * r + 1], dx = d[2 * r], dy = d[2 * r + 1];
        double dd = dx * dx + dy * dy, best = tmax;
        int64_t best_seg = -1;
        for (int64_t s = 0; s < S; s++) {
            double pax = a[2 * s] - ox, pay = a[2 * s + 1] - oy;
            double pbx = b[2 * s] - ox, pby = b[2 * s + 1] - oy;
            double da = dx * pay - dy * pax, db = dx * pby - dy * pbx;
            if ((da > 0.0) == (db > 0.0))
                continue;
            double ta = dx * pax + dy * pay, tb = dx * pbx + dy * pby;
            double t = (da * tb - db * ta) / ((da - db) * dd);
            if (t > tmin && t < best) {
                best = t;
                best_seg = s;
            }
        }
        t_out[r] = best_seg < 0 ? INFINITY : best;
        seg_out[r] = best_seg;
    }
}
"""


# ----------------------------------------------------------------------------------
# inputs

def noisy_circle(n: int, seed: int = 0) -> np.ndarray:
    """Vertices [n, 2] of the closed noisy circle described in the module docstring."""
    rng = np.random.default_rng(seed)
    h = 2 * np.pi / n
    ang = h * np.arange(n)
    r = 1.0 + 0.5 * h * rng.uniform(-1.0, 1.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def scene_data(points: np.ndarray):
    scene = Scene(Camera(), {"wall": Material("wall")}, [Shape(points, "wall", closed=True)],
                  [PointLight((0.0, 0.0), 1.0)])
    return compile_scene(scene)


def coherent_order(orig: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Ray order by the angle at which each ray reaches the unit circle (o + t·d with
    |o + t·d| = 1): neighbours in this order hit neighbouring segments, as coherent as
    a batch of rays gets, so memory and branch prediction are at their best."""
    od = np.einsum("ij,ij->i", orig, dirs)
    t = -od + np.sqrt(od * od - np.einsum("ij,ij->i", orig, orig) + 1.0)
    p = orig + t[:, None] * dirs
    return np.argsort(np.arctan2(p[:, 1], p[:, 0]), kind="stable")


def random_rays(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Origins uniform in the disc of radius 0.5, unit directions of uniform angle."""
    rng = np.random.default_rng(seed)
    rad = 0.5 * np.sqrt(rng.random(n))
    phi = 2 * np.pi * rng.random(n)
    orig = np.stack([rad * np.cos(phi), rad * np.sin(phi)], axis=1)
    psi = 2 * np.pi * rng.random(n)
    dirs = np.stack([np.cos(psi), np.sin(psi)], axis=1)
    return orig, dirs


# ----------------------------------------------------------------------------------
# the C baseline

class CBrute:
    """The C brute-force loop, compiled with gcc -O2 into a temporary shared library."""

    def __init__(self, workdir: str):
        src = Path(workdir) / "brute.c"
        lib = Path(workdir) / "brute.so"
        src.write_text(C_SOURCE)
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)],
                       check=True, capture_output=True, text=True)
        self.lib = ctypes.CDLL(str(lib))
        p = ctypes.c_void_p
        self.lib.cast_brute.argtypes = [ctypes.c_int64, p, p, ctypes.c_int64, p, p,
                                        ctypes.c_double, ctypes.c_double, p, p]
        self.lib.cast_brute.restype = None

    def __call__(self, sd, orig, dirs, t_out, seg_out):
        a, b = sd.seg_a, sd.seg_b
        self.lib.cast_brute(len(a), a.ctypes.data, b.ctypes.data, len(orig), orig.ctypes.data,
                            dirs.ctypes.data, 0.0, np.inf, t_out.ctypes.data, seg_out.ctypes.data)


# ----------------------------------------------------------------------------------
# measurement

def _best_time(fn, repeats: int, min_total: float = 0.0, clock=time.perf_counter) -> float:
    """Shortest time of ``fn()`` by ``clock`` over ``repeats`` runs (more if they are short)."""
    best = np.inf
    total = 0.0
    runs = 0
    while runs < repeats or total < min_total:
        t = clock()
        fn()
        dt = clock() - t
        best = min(best, dt)
        total += max(dt, 1e-6)
        runs += 1
    return best


def _one_thread_time(fn, repeats: int, min_total: float = 0.0) -> float:
    """Shortest CPU time of the calling thread for ``fn()``, which runs on it.

    CPU time does not count the time other processes take the core away, which on a
    shared machine is most of the noise.  (numba runs a one-thread parallel loop on
    the calling thread; should a threading layer not, we fall back to wall time.)
    """
    cpu = _best_time(fn, repeats, min_total, time.thread_time)
    wall = _best_time(fn, 1)
    return cpu if cpu > 0.5 * wall else wall


def _idle_fraction(dt: float = 0.5) -> float:
    """Fraction of all CPUs' time spent idle over the next ``dt`` seconds (Linux)."""
    def sample():
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        return sum(fields), fields[3] + fields[4]   # total, idle + iowait
    try:
        t0, i0 = sample()
        time.sleep(dt)
        t1, i1 = sample()
    except (OSError, ValueError, IndexError):
        return 1.0
    return (i1 - i0) / max(1, t1 - t0)


def _wait_for_idle(max_wait: float = 30.0, threshold: float = 0.95) -> bool:
    """Wait until the machine is idle (other processes would share our cores)."""
    deadline = time.perf_counter() + max_wait
    while time.perf_counter() < deadline:
        if _idle_fraction() >= threshold:
            return True
    return False


class IdleWaiter:
    """Waits for an idle machine before multi-thread runs, within a total budget.

    A run waits at most ``per_wait`` seconds, and all runs together at most
    ``budget`` seconds: on a machine that stays busy the benchmark measures what it
    gets (and says so: ``waited``, ``idle``, ``busy``) instead of waiting 30 s per run.
    """

    def __init__(self, budget: float, per_wait: float):
        self.left = budget
        self.per_wait = per_wait
        self.waited = 0.0   # seconds spent waiting
        self.idle = 0       # runs started on an idle machine
        self.busy = 0       # runs started on a busy one (wait timed out, or no budget left)

    def wait(self) -> bool:
        if self.left <= 0:
            self.busy += 1
            return False
        t = time.perf_counter()
        ok = _wait_for_idle(min(self.per_wait, self.left))
        dt = time.perf_counter() - t
        self.left -= dt
        self.waited += dt
        if ok:
            self.idle += 1
        else:
            self.busy += 1
        return ok


def _parallel_times(fn, repeats: int, min_total: float, waiter: IdleWaiter | None = None
                    ) -> tuple[float, float]:
    """(shortest wall time, process CPU time of that run) of ``fn()``, each run started
    when the machine is idle (as far as ``waiter`` lets it wait)."""
    best = (np.inf, np.inf)
    total = 0.0
    runs = 0
    while runs < repeats or total < min_total:
        if waiter is not None:
            waiter.wait()
        w, c = time.perf_counter(), time.process_time()
        fn()
        w, c = time.perf_counter() - w, time.process_time() - c
        best = min(best, (w, c))
        total += w
        runs += 1
    return best


def _measure(n, rays, coherent_rays, threads, repeats, brute_work, c_brute, waiter) -> dict:
    """All figures for the noisy circle of n segments (see the module docstring)."""
    orig, dirs = rays
    n_rays = len(orig)
    points = noisy_circle(n)
    seg_a = np.ascontiguousarray(points)
    seg_b = np.ascontiguousarray(np.roll(points, -1, axis=0))
    build_repeats = 2 if n >= 10**6 else repeats
    row = {"build_s": _one_thread_time(lambda: build_bvh(seg_a, seg_b), build_repeats)}
    sd = scene_data(points)
    row["nodes"] = len(sd.bvh_left)

    t_bvh, s_bvh = np.empty(n_rays), np.empty(n_rays, np.int64)
    cast = lambda: intersect_many(sd, orig, dirs, 0.0, np.inf, t_bvh, s_bvh)
    t_coh, s_coh = np.empty(n_rays), np.empty(n_rays, np.int64)
    cast_coherent = lambda: intersect_many(sd, *coherent_rays, 0.0, np.inf, t_coh, s_coh)
    numba.set_num_threads(1)
    row["bvh_1t_rays_per_s"] = n_rays / _one_thread_time(cast, repeats, 0.5)
    row["bvh_1t_coherent_rays_per_s"] = n_rays / _one_thread_time(cast_coherent, repeats, 0.5)
    numba.set_num_threads(threads)
    if threads > 1:
        wall, cpu = _parallel_times(cast, repeats, 0.5, waiter)
        row[f"bvh_{threads}t_rays_per_s"] = n_rays / wall
        row[f"bvh_{threads}t_cpu_rays_per_s"] = n_rays / cpu
    row["misses"] = int((s_bvh < 0).sum())

    # brute force, on as many of the same rays as the work budget allows
    m = int(min(n_rays, max(200, brute_work / n)))
    reps = repeats if m * n < 5e7 else 1
    t_fl, s_fl = np.empty(m), np.empty(m, np.int64)
    numba.set_num_threads(1)
    dt = _one_thread_time(lambda: intersect_brute_many(sd, orig[:m], dirs[:m], 0.0, np.inf,
                                                       t_fl, s_fl), reps)
    numba.set_num_threads(threads)
    row["brute_rays"] = m
    row["brute_1t_rays_per_s"] = m / dt
    row["brute_equals_bvh"] = bool(np.array_equal(t_fl, t_bvh[:m]))
    if c_brute is not None:
        t_c, s_c = np.empty(m), np.empty(m, np.int64)
        dt = _one_thread_time(lambda: c_brute(sd, orig[:m], dirs[:m], t_c, s_c), reps)
        row["c_brute_rays_per_s"] = m / dt
        row["c_equals_flatland"] = bool(np.array_equal(t_c, t_fl) and np.array_equal(s_c, s_fl))
    return row


def run(quick: bool = False) -> dict:
    """Measure everything; returns a dict of the figures (see the module docstring)."""
    sizes = QUICK_SIZES if quick else SIZES
    n_rays = 200_000 if quick else 1_000_000
    brute_work = QUICK_BRUTE_WORK if quick else BRUTE_WORK
    repeats = 3 if quick else 5
    threads = numba.config.NUMBA_NUM_THREADS
    orig, dirs = random_rays(n_rays)
    order = coherent_order(orig, dirs)
    result = {"machine": machine(), "quick": quick, "n_rays": n_rays, "sizes": {}}
    waiter = (IdleWaiter(QUICK_IDLE_BUDGET, QUICK_IDLE_PER_WAIT) if quick
              else IdleWaiter(IDLE_BUDGET, IDLE_PER_WAIT))

    # compile (or load from the cache) outside the timings
    warm = scene_data(noisy_circle(16))
    t0, s0 = np.empty(8), np.empty(8, np.int64)
    intersect_many(warm, orig[:8], dirs[:8], 0.0, np.inf, t0, s0)
    intersect_brute_many(warm, orig[:8], dirs[:8], 0.0, np.inf, t0, s0)

    with tempfile.TemporaryDirectory(prefix="flatland-raycast-") as tmp:
        c_brute, result["c_note"] = None, None
        if shutil.which("gcc") is None:
            result["c_note"] = "gcc not found: the C baseline is skipped"
        else:
            try:
                c_brute = CBrute(tmp)
            except (subprocess.CalledProcessError, OSError) as err:
                result["c_note"] = f"the C baseline failed to build, skipped: {err}"
        for n in sizes:
            result["sizes"][n] = _measure(n, (orig, dirs), (orig[order], dirs[order]), threads,
                                          repeats, brute_work, c_brute, waiter)

    rows = result["sizes"]
    first = rows[sizes[0]]
    if c_brute is not None:
        result["headline_bvh16_over_c16"] = first["bvh_1t_rays_per_s"] / first["c_brute_rays_per_s"]
        result["brute_over_c"] = {n: r["brute_1t_rays_per_s"] / r["c_brute_rays_per_s"]
                                  for n, r in rows.items()}
    if 100_000 in rows:
        big = rows[100_000]
        result["cost_100k_over_16"] = first["bvh_1t_rays_per_s"] / big["bvh_1t_rays_per_s"]
        result["cost_100k_over_16_coherent"] = (first["bvh_1t_coherent_rays_per_s"]
                                                / big["bvh_1t_coherent_rays_per_s"])
    if threads > 1:
        result["thread_speedup"] = {n: r[f"bvh_{threads}t_rays_per_s"] / r["bvh_1t_rays_per_s"]
                                    for n, r in rows.items()}
        # one thread's CPU time per ray over all threads' together: 1 means the threads
        # do no extra work (no contention in the kernel), so that on an otherwise idle
        # machine the wall-clock speed-up is the number of threads
        result["parallel_cpu_efficiency"] = {
            n: r[f"bvh_{threads}t_cpu_rays_per_s"] / r["bvh_1t_rays_per_s"]
            for n, r in rows.items()}
    result["machine"]["loadavg_after"] = loadavg()
    result["idle_wait"] = {"seconds": waiter.waited, "idle_runs": waiter.idle,
                           "busy_runs": waiter.busy}
    return result


# ----------------------------------------------------------------------------------
# report

def report(res: dict) -> str:
    m = res["machine"]
    threads = m["numba_threads"]
    lines = [
        f"machine: {m['cpu']}, {m['cores']} cores, numba threads {threads}, "
        f"numba target {m['numba_cpu']}",
        f"python {m['python']}, numpy {m['numpy']}, numba {m['numba']}, "
        f"gcc {m['gcc'] or 'missing'}",
        f"load average: {m['loadavg']} before, {m['loadavg_after']} after"
        + ("   (other work on the machine: timings are noisy)"
           if max(m["loadavg"] or 0, m["loadavg_after"] or 0) > 0.5 else ""),
        f"rays: {res['n_rays']} from inside a noisy circle"
        + (" (quick mode)" if res["quick"] else ""),
        "",
        "1T: CPU time of the one working thread; %dT: wall time" % threads
        + (", %d of %d runs started on an idle machine (%.0f s spent waiting)"
           % (res["idle_wait"]["idle_runs"],
              res["idle_wait"]["idle_runs"] + res["idle_wait"]["busy_runs"],
              res["idle_wait"]["seconds"]) if "idle_wait" in res else ""),
        f"{'segments':>9} {'nodes':>8} {'build':>9} | {'BVH 1T':>9} {'BVH %dT' % threads:>9} "
        f"{'x':>5} {'ns/ray':>7} {'coh.':>6} | {'brute 1T':>9} {'C brute':>9} {'fl/C':>5}"
        "   (Mrays/s; ns/ray at 1T, random and coherent)",
    ]
    for n, r in res["sizes"].items():
        b1 = r["bvh_1t_rays_per_s"]
        bn = r.get(f"bvh_{threads}t_rays_per_s", b1)
        c = r.get("c_brute_rays_per_s")
        lines.append(
            f"{n:>9} {r['nodes']:>8} {r['build_s'] * 1e3:>7.2f}ms | "
            f"{b1 / 1e6:>9.3f} {bn / 1e6:>9.3f} "
            f"{bn / b1:>5.2f} {1e9 / b1:>7.1f} {1e9 / r['bvh_1t_coherent_rays_per_s']:>6.1f} | "
            f"{r['brute_1t_rays_per_s'] / 1e6:>9.4f} "
            + (f"{c / 1e6:>9.4f} {r['brute_1t_rays_per_s'] / c:>5.2f}" if c
               else f"{'-':>9} {'-':>5}")
            + ("" if r["brute_equals_bvh"] and r.get("c_equals_flatland", True)
               else "   MISMATCH")
            + ("" if r["misses"] == 0 else f"   {r['misses']} rays missed"))
    lines.append("")
    if res.get("c_note"):
        lines.append(res["c_note"])
    if "headline_bvh16_over_c16" in res:
        n0 = next(iter(res["sizes"]))
        lines.append(f"HEADLINE flatland BVH {n0} seg 1 thread / C brute {n0} seg: "
                     f"{res['headline_bvh16_over_c16']:.2f}   (target >= 0.7)")
        lines.append("flatland brute / C brute: " + ", ".join(
            f"{n}: {x:.2f}" for n, x in res["brute_over_c"].items()))
    if "cost_100k_over_16" in res:
        lines.append(f"cost per ray, 10^5 segments / 16 segments: {res['cost_100k_over_16']:.2f}"
                     f"   (target <= 3); coherent rays: {res['cost_100k_over_16_coherent']:.2f}")
    if "thread_speedup" in res:
        lines.append(f"speed-up on {threads} threads: " + ", ".join(
            f"{n}: {x:.2f}" for n, x in res["thread_speedup"].items()) + "   (target >= 1.8)")
        lines.append(f"CPU-time efficiency on {threads} threads (1 = no overhead): " + ", ".join(
            f"{n}: {x:.2f}" for n, x in res["parallel_cpu_efficiency"].items()))
    lines.append("C brute results equal flatland brute force bit for bit: "
                 + str(all(r.get("c_equals_flatland", True) for r in res["sizes"].values())))
    return "\n".join(lines)


if __name__ == "__main__":
    print(report(run(quick="--quick" in sys.argv[1:])))
