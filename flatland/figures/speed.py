"""Speed against accuracy, measured: RMSE against a converged reference, by samples and
by seconds, for every technique, for MIS, for path tracing and for bidirectional path
tracing; the course's equal-time comparison (Veach: BPT at 25 spp beside PT at 56
spp); and the time each method needs to reach 1 % relative RMSE.

Scenes: the Cornell box (``cornell``, lit directly by a ceiling light shining down),
the pool (``pool``, caustics on its bottom: L S D S E paths only s = 0 samples) and
the Cornell box with its light turned to face the ceiling (``cornell_up``, built here:
the room is lit only indirectly, by the bright patch of ceiling, as in the scene of
Veach's comparison).

Measures.  The error of an image I against the reference R over the P pixels is the
relative RMSE, sqrt(mean_j (I_j − R_j)²) / mean_j R_j.  The reference is a long
bidirectional render (balance heuristic, all lengths 1 … K, another seed), kept in
memory for the run; its own relative standard error is reported and is a fraction of
the smallest RMSE measured (the RMSE it adds in quadrature is printed too).

Fixed length k (3 in the Cornell boxes, 4 in the pool): every technique s on its
own, unweighted, on its own sub-paths (``independent=True``, so that its time is its
own), and the MIS combinations (balance, power; sub-path reuse).  All lengths 1 … K
(K = 6): path tracing (``techniques="pt"``: s ≤ 1, balance), BPT (balance, power),
and single technique families (s = 0 only: path tracing without next-event
estimation; t = 1 only: light tracing).

Time is wall-clock seconds of :func:`flatland.integrators.bpt.render_bpt` with warm kernels
(time.perf_counter; the best of a few repeats, since other work on the machine can
only slow a render down).  Times to 1 % are extrapolated from a fit
RMSE = c / sqrt(t) to the measured points: t₁ % = (c / 0.01)².  A method whose error
stops falling because it cannot sample part of the image (the bias test below) never
gets there.

:func:`compute` returns the numbers; :func:`write` also draws
``speed_convergence_<scene>.png``, ``speed_equal_time.png`` and
``speed_time_to_1pct.png``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..technique import Technique, can_sample_scene
from ..scene import Scene, compile_scene
from .gallery import jsonable
from .page import BACKGROUND, INK, MUTED, WARN, font, mpl_figure, mpl_image, paragraph
from .strips import strip_image

SCENES = ("cornell", "pool", "cornell_up")
#: the fixed path length of the per-technique comparison, per scene
FIXED_LENGTH = {"cornell": 3, "pool": 4, "cornell_up": 3}
#: the longest path of the full images
MAX_LENGTH = 6
#: Veach's comparison: BPT at 25 spp
BPT_SPP = 25
TARGET = 0.01
#: the fits leave out the smallest renders, whose time is mostly fixed overhead
FIT_MIN_SPP = 8
#: seeds over which the equal-time RMSEs are averaged (the figure shows the first)
EQ_SEEDS = 4

SETTINGS = {
    True: dict(ref_spp=2048, sweep=(4, 8, 16, 32), repeats=2, eq_repeats=5,
               pt_probe=(25, 50, 100)),
    False: dict(ref_spp=12288, sweep=(4, 8, 16, 32, 64, 128), repeats=3, eq_repeats=7,
                pt_probe=(25, 50, 100, 200)),
}

_REFERENCES: dict = {}
#: renders that are timed run on this many threads: on a shared machine a parallel
#: render waits for its slowest thread, and one busy core can double its time; one
#: thread per render, best of a few repeats, is what stays reproducible.  (Both sides
#: of every comparison run alike, so ratios do not depend on it.)
TIMING_THREADS = 1


class _threads:
    """Context manager: numba's thread count set to n (None: leave it) and restored."""

    def __init__(self, n):
        self.n = n

    def __enter__(self):
        import numba
        self.old = numba.get_num_threads()
        if self.n is not None:
            numba.set_num_threads(max(1, min(int(self.n), numba.config.NUMBA_NUM_THREADS)))
        return self

    def __exit__(self, *exc):
        import numba
        numba.set_num_threads(self.old)
        return False


# =====================================================================================
# scenes
# =====================================================================================

def ceiling_lit_cornell() -> Scene:
    """The Cornell box with its light lowered to y = 0.7, shortened to 0.3 and turned
    to shine up (its back side), at the same power: the room sees only the lit ceiling."""
    from ..scene import load_scene
    sc = load_scene("cornell")
    i, sh = next((i, s) for i, s in enumerate(sc.shapes) if sc.materials[s.materials[0]].emission > 0)
    m = sc.materials[sh.materials[0]]
    a, b = sh.points[0], sh.points[-1]
    length0 = float(np.hypot(*(b - a)))
    half = 0.15
    pts = np.array([[-half, 0.7], [half, 0.7]])
    shapes = list(sc.shapes)
    shapes[i] = replace(sh, points=pts, name="light facing the ceiling")
    mats = dict(sc.materials)
    mats[m.name] = replace(m, emission_side="back", emission=m.emission * length0 / (2 * half))
    return replace(sc, shapes=shapes, materials=mats, name="cornell_up")


def scene_by_name(name: str) -> Scene:
    if name == "cornell_up":
        return ceiling_lit_cornell()
    from ..scene import load_scene
    return load_scene(name)


SCENE_TITLES = {"cornell": "Cornell box (light shines down)",
                "pool": "pool (caustics on the bottom)",
                "cornell_up": "Cornell box, light turned to the ceiling"}


# =====================================================================================
# measuring
# =====================================================================================

def warm_up():
    """Compile (or load) every kernel the measurements use, on a tiny render."""
    from ..integrators.bpt import render_bpt
    sc = scene_by_name("cornell").with_camera(pixels=4)
    render_bpt(sc, 1, 3, spp=1, seed=0)
    render_bpt(sc, 1, 3, spp=1, seed=0, techniques="pt")
    render_bpt(sc, 3, 3, spp=1, seed=0, techniques=lambda k, s: s == 1, independent=True)
    render_bpt(sc, 1, 3, spp=1, seed=0, mis="power")


def cpu_timed(fn, repeats: int = 1):
    """(result, best CPU seconds, best wall seconds) of ``repeats`` calls of fn()."""
    cpu, wall, out = [], [], None
    for _ in range(max(1, repeats)):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return out, min(cpu), min(wall)


def timed(fn, repeats: int = 1):
    """(result, best seconds, every seconds) of ``repeats`` calls of fn()."""
    times, out = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, min(times), times


def reference(scene: Scene, spp: int, seed: int, max_length: int = MAX_LENGTH, sd=None):
    """The converged reference: BPT (balance) over lengths 1 … K, cached for the run."""
    from ..integrators.bpt import render_bpt
    key = (repr(scene), max_length, spp, seed)
    if key not in _REFERENCES:
        sd = compile_scene(scene) if sd is None else sd
        t0 = time.perf_counter()
        r = render_bpt(scene, 1, max_length, spp=spp, seed=seed, compiled=sd)
        _REFERENCES[key] = (r, time.perf_counter() - t0)
    return _REFERENCES[key]


def rel_rmse(est, ref) -> float:
    """sqrt(mean_j (est_j − ref_j)²) / mean_j ref_j."""
    est, ref = np.asarray(est, float), np.asarray(ref, float)
    return float(np.sqrt(np.mean((est - ref) ** 2)) / np.mean(ref))


def rel_rms(stderr, ref) -> float:
    """sqrt(mean_j σ_j²) / mean_j ref_j: a render's expected relative RMSE from its stderr."""
    return float(np.sqrt(np.mean(np.asarray(stderr, float) ** 2)) / np.mean(ref))


def configurations(scene: Scene, k: int, K: int = MAX_LENGTH) -> list[dict]:
    """What is measured: per-technique (length k), MIS (length k), full-image methods."""
    able = can_sample_scene(scene, k)
    out = []
    for s in range(k + 2):
        if not able[s]:
            continue
        out.append(dict(key=f"k{k}_s{s}", group="length", s=s, t=k + 1 - s,
                        label=Technique(k, s).label.replace("  ", " "),
                        kmin=k, kmax=k, techniques=(lambda kk, ss, s=s: ss == s),
                        independent=True, mis="balance"))
    for mis in ("balance", "power"):
        out.append(dict(key=f"k{k}_{mis}", group="length", s=None, label=f"MIS, {mis} heuristic",
                        kmin=k, kmax=k, techniques=None, independent=False, mis=mis))
    out.append(dict(key="full_pt", group="full", s=None, label="PT: s ≤ 1 (next event), balance",
                    kmin=1, kmax=K, techniques="pt", independent=False, mis="balance"))
    for mis in ("balance", "power"):
        out.append(dict(key=f"full_bpt_{mis}", group="full", s=None, label=f"BPT, {mis} heuristic",
                        kmin=1, kmax=K, techniques=None, independent=False, mis=mis))
    out.append(dict(key="full_s0", group="full", s=None, label="s = 0 only (no next event)",
                    kmin=1, kmax=K, techniques=(lambda kk, ss: ss == 0), independent=False,
                    mis="balance"))
    out.append(dict(key="full_lt", group="full", s=None, label="t = 1 only (light tracing)",
                    kmin=1, kmax=K, techniques=(lambda kk, ss: kk + 1 - ss == 1),
                    independent=False, mis="balance"))
    return out


def _estimate(cfg, r):
    """(image, stderr) of a configuration from its render result."""
    if cfg["group"] == "full":
        return r.image, r.image_stderr
    res = r.lengths[0]
    if cfg["s"] is None:
        return res.image, res.image_stderr
    return res.unweighted[cfg["s"]], res.unweighted_stderr[cfg["s"]]


def fit_inverse_sqrt(x, rmse) -> dict:
    """Fit RMSE = c · x^(−1/2) (least squares in logs) and, freely, RMSE = c' x^slope.

    Returns c, the free slope (and its standard error) and x₁ % = (c / 0.01)².
    """
    x = np.asarray(x, float)
    y = np.asarray(rmse, float)
    ok = (x > 0) & (y > 0) & np.isfinite(y)
    lx, ly = np.log(x[ok]), np.log(y[ok])
    logc = float(np.mean(ly + 0.5 * lx))
    out = dict(c=math.exp(logc), x_at_target=math.exp(2 * (logc - math.log(TARGET))))
    if ok.sum() >= 2:
        A = np.stack([lx, np.ones_like(lx)], axis=1)
        coef = np.linalg.lstsq(A, ly, rcond=None)[0]
        out["free_slope"] = float(coef[0])
        if ok.sum() > 2:
            s2 = float(((ly - A @ coef) ** 2).sum()) / (ok.sum() - 2)
            out["free_slope_se"] = float(math.sqrt(s2 * np.linalg.inv(A.T @ A)[0, 0]))
    return out


def missing_fraction(est, se, ref, ref_se) -> float:
    """Share of the reference's light in pixels where the estimate is exactly 0 with no
    spread (the technique sampled nothing there) although the reference is clearly
    positive (> 3 of its standard errors)."""
    est, se, ref, ref_se = (np.asarray(a, float) for a in (est, se, ref, ref_se))
    gone = (est == 0) & (se == 0) & (ref > 3 * ref_se)
    total = ref.sum()
    return float(ref[gone].sum() / total) if total > 0 else 0.0


def convergence_many(scene: Scene, sd, ref, cfgs, spps, seed: int, repeats: int) -> list[dict]:
    """:func:`convergence` of several configurations, their timings interleaved.

    Each render is repeated ``repeats`` times, in rounds that visit every
    configuration and spp once, so that a spell of other work on the machine slows
    all of them alike; a render's time is the best of its rounds (the image is the
    same every time: same seed).  CPU seconds (time.process_time) are kept beside
    the wall-clock ones as a check.
    """
    from ..integrators.bpt import render_bpt
    runs = {}
    for rep in range(max(1, repeats)):
        for ci, cfg in enumerate(cfgs):
            for spp in spps:
                w0, c0 = time.perf_counter(), time.process_time()
                r = render_bpt(scene, cfg["kmin"], cfg["kmax"], spp=int(spp), seed=seed,
                               mis=cfg["mis"], compiled=sd, independent=cfg["independent"],
                               techniques=cfg["techniques"])
                wall, cpu = time.perf_counter() - w0, time.process_time() - c0
                key = (ci, int(spp))
                if key not in runs:
                    runs[key] = [_estimate(cfg, r), wall, cpu]
                elif wall < runs[key][1]:
                    runs[key][1:] = [wall, cpu]
    return [_convergence_rows(cfg, ref, [(int(n), *runs[(ci, int(n))]) for n in spps])
            for ci, cfg in enumerate(cfgs)]


def convergence(scene: Scene, sd, ref, cfg: dict, spps, seed: int, repeats: int) -> dict:
    """RMSE (relative) of one configuration against the reference at each spp, and its
    time (best of ``repeats``); fits and the bias test, see :func:`_convergence_rows`."""
    return convergence_many(scene, sd, ref, [cfg], spps, seed, repeats)[0]


def _convergence_rows(cfg: dict, ref, measured) -> dict:
    """From [(spp, (estimate, stderr), seconds, cpu seconds)]: RMSEs, fits, times to 1 %.

    The fits (RMSE = c/√x in seconds and in spp) use the renders at ≥ FIT_MIN_SPP.  A
    configuration "stalls" — cannot sample part of the image, so its error has a
    floor — when its RMSE falls more slowly than spp^(−1/4); it never reaches 1 %.
    """
    if cfg["group"] == "full":
        R, R_se = ref.image, ref.image_stderr
    else:
        rk = ref.by_length(cfg["kmin"])
        R, R_se = rk.image, rk.image_stderr
    ref_rel = rel_rms(R_se, R)
    rows = []
    for spp, (est, se), secs, cpu in measured:
        e = rel_rmse(est, R)
        rows.append(dict(spp=int(spp), seconds=secs, cpu=cpu, rmse=e,
                         rmse_minus_reference=math.sqrt(max(e * e - ref_rel * ref_rel, 0.0)),
                         expected=rel_rms(se, R), missing=missing_fraction(est, se, R, R_se)))
    spp_arr = np.array([r["spp"] for r in rows], float)
    t_arr = np.array([r["seconds"] for r in rows], float)
    e_arr = np.array([r["rmse"] for r in rows], float)
    use = spp_arr >= min(FIT_MIN_SPP, spp_arr.max())
    by_t = fit_inverse_sqrt(t_arr[use], e_arr[use])
    by_n = fit_inverse_sqrt(spp_arr[use], e_arr[use])
    # cross-check: the time model t = a + b·spp fitted to the renders, at spp₁ %
    b_, a_ = np.polyfit(spp_arr, t_arr, 1) if len(spp_arr) > 1 else (t_arr[0] / spp_arr[0], 0.0)
    missing = rows[-1]["missing"]
    # biased (it cannot sample part of the image): the error stops falling with samples.
    # (A pixel left at exactly 0 is no proof: a rare-event technique may not have hit yet.)
    stalls = by_n.get("free_slope", -0.5) > -0.25
    converges = not stalls
    return dict(key=cfg["key"], label=cfg["label"], group=cfg["group"], s=cfg["s"],
                mis=cfg["mis"], kmin=cfg["kmin"], kmax=cfg["kmax"],
                independent=cfg["independent"], reference_rel_stderr=ref_rel,
                spp=[r["spp"] for r in rows], seconds=[r["seconds"] for r in rows],
                cpu_seconds=[r["cpu"] for r in rows], rmse=[r["rmse"] for r in rows],
                rmse_minus_reference=[r["rmse_minus_reference"] for r in rows],
                expected_rmse=[r["expected"] for r in rows],
                missing=missing, stalls=bool(stalls), converges=bool(converges),
                fit_time=by_t, fit_spp=by_n, fit_points_min_spp=int(spp_arr[use].min()),
                seconds_per_spp=float(b_), seconds_overhead=float(a_),
                seconds_to_1pct=by_t["x_at_target"] if converges else float("inf"),
                seconds_to_1pct_from_spp=(float(a_ + b_ * by_n["x_at_target"]) if converges
                                          else float("inf")),
                spp_to_1pct=by_n["x_at_target"] if converges else float("inf"))


#: equal time means CPU times within this fraction of each other; otherwise no winner is named
EQUAL_TIME_TOLERANCE = 0.05


def equal_time(scene: Scene, sd, ref, seed: int, repeats: int, probes, K: int = MAX_LENGTH) -> dict:
    """BPT at 25 spp and path tracing (s ≤ 1) at the spp that costs the same CPU time.

    Time is CPU time (time.process_time, one thread: what the render itself spends,
    which other work on the machine does not inflate as it does wall-clock time).  The
    PT spp is measured: PT is timed at the ``probes`` spp, a line t = a + b·spp is
    fitted, the spp whose predicted time equals BPT's is rendered and timed, and the
    line is refitted through the measured points nearest BPT's time until the two
    times agree within 5 % (EQUAL_TIME_TOLERANCE; ``matched`` says whether they did).
    Every timing is the best of ``repeats``, and BPT is timed again beside each PT
    timing (interleaved, so that a spell of other work slows both alike); BPT's time
    is the best of all its timings.  The path tracer traces no light sub-path beyond
    its light point y₀ (kernels/render.py ``subpath_lengths``).
    """
    from ..integrators.bpt import render_bpt
    run = lambda spp, tech=None, mis="balance", ind=False: render_bpt(
        scene, 1, K, spp=int(spp), seed=seed, mis=mis, compiled=sd, techniques=tech,
        independent=ind)
    bpt_cpu, bpt_wall, pt_wall = [], [], {}
    results = {}

    def time_pair(spp, tech="pt"):
        """Best-of-repeats CPU time of PT at spp, interleaved with BPT at 25 spp."""
        best = np.inf
        for _ in range(repeats):
            b, cb, wb = cpu_timed(lambda: run(BPT_SPP))
            bpt_cpu.append(cb)
            bpt_wall.append(wb)
            results["bpt"] = b
            r, cp, wp = cpu_timed(lambda: run(spp, tech))
            best = min(best, cp)
            pt_wall[spp] = min(pt_wall.get(spp, np.inf), wp)
            results[("pt", spp)] = r
        return best

    probes = [int(n) for n in probes]
    probe_t = [time_pair(n) for n in probes]
    t_bpt = min(bpt_cpu)
    b, a = np.polyfit(np.asarray(probes, float), np.asarray(probe_t), 1)
    spp_pt = max(1, int(round((t_bpt - a) / b))) if b > 0 else probes[-1]
    tried = {}
    for _ in range(5):
        tried[spp_pt] = time_pair(spp_pt)
        t_bpt = min(bpt_cpu)
        if abs(tried[spp_pt] / t_bpt - 1) <= EQUAL_TIME_TOLERANCE:
            break
        pts = sorted(list(zip(probes, probe_t)) + list(tried.items()),
                     key=lambda q: abs(q[1] - t_bpt))[:3]
        b, a = np.polyfit([q[0] for q in pts], [q[1] for q in pts], 1)
        nxt = max(1, int(round((t_bpt - a) / b))) if b > 0 else spp_pt
        if nxt in tried:
            break
        spp_pt = nxt
    t_bpt = min(bpt_cpu)
    spp_pt = min(tried, key=lambda n: abs(tried[n] - t_bpt))
    t_pt = tried[spp_pt]
    matched = abs(t_pt / t_bpt - 1) <= EQUAL_TIME_TOLERANCE
    bpt, pt = results["bpt"], results[("pt", spp_pt)]
    bpt_power, t_power, _ = cpu_timed(lambda: run(BPT_SPP, mis="power"), repeats)
    R = ref.image
    # the RMSEs of single renders are noisy: average their squares over a few seeds
    per_seed = dict(bpt=[rel_rmse(bpt.image, R)], pt=[rel_rmse(pt.image, R)],
                    bpt_power=[rel_rmse(bpt_power.image, R)])
    for i in range(1, EQ_SEEDS):
        sd_i = seed + 101 * i
        one = lambda spp, tech=None, mis="balance": render_bpt(
            scene, 1, K, spp=int(spp), seed=sd_i, mis=mis, compiled=sd, techniques=tech).image
        per_seed["bpt"].append(rel_rmse(one(BPT_SPP), R))
        per_seed["pt"].append(rel_rmse(one(spp_pt, "pt"), R))
        per_seed["bpt_power"].append(rel_rmse(one(BPT_SPP, mis="power"), R))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in per_seed.items()}
    return dict(bpt_spp=BPT_SPP, bpt_seconds=t_bpt, bpt_seconds_all=bpt_cpu,
                pt_probe_spp=probes, pt_probe_seconds=probe_t,
                pt_fit_intercept=float(a), pt_fit_slope=float(b),
                pt_spp=spp_pt, pt_seconds=t_pt, pt_tried={int(n): v for n, v in tried.items()},
                time_ratio=t_pt / t_bpt, matched=bool(matched),
                bpt_rmse=rms["bpt"], pt_rmse=rms["pt"],
                bpt_power_rmse=rms["bpt_power"], rmse_seeds=per_seed,
                rmse_first_seed=dict(bpt=per_seed["bpt"][0], pt=per_seed["pt"][0]),
                bpt_power_seconds=t_power,
                load_average=list(os.getloadavg()),
                wall_seconds=dict(bpt=min(bpt_wall), pt=pt_wall[spp_pt],
                                  ratio=pt_wall[spp_pt] / min(bpt_wall)),
                images=dict(bpt=bpt.image, pt=pt.image, reference=R,
                            bpt_stderr=bpt.image_stderr, pt_stderr=pt.image_stderr))


# =====================================================================================
# everything, without drawing
# =====================================================================================

def compute(quick: bool = True, seed: int = 0, scenes=SCENES) -> dict:
    """All the numbers: per scene the reference, the convergence of every configuration,
    the equal-time comparison and the times to 1 %.  ``_images`` (popped by
    :func:`write`) holds the images of the equal-time figure."""
    cfg = SETTINGS[bool(quick)]
    t_start = time.perf_counter()
    warm_up()
    import numba
    out = dict(quick=bool(quick), seed=seed, max_length=MAX_LENGTH, target=TARGET,
               timing_threads=TIMING_THREADS, threads=numba.get_num_threads(),
               settings={k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.items()},
               scenes={}, _images={})
    for name in scenes:
        t_scene = time.perf_counter()
        sc = scene_by_name(name)
        sd = compile_scene(sc)
        k = FIXED_LENGTH[name]
        ref, ref_seconds = reference(sc, cfg["ref_spp"], seed + 1_000_003, sd=sd)
        with _threads(TIMING_THREADS):
            conv = convergence_many(sc, sd, ref, configurations(sc, k), cfg["sweep"], seed,
                                    cfg["repeats"])
            eq = equal_time(sc, sd, ref, seed + 7, cfg["eq_repeats"], cfg["pt_probe"])
        out["_images"][name] = eq.pop("images")
        rk = ref.by_length(k)
        ref_rel_full = rel_rms(ref.image_stderr, ref.image)
        ref_rel_k = rel_rms(rk.image_stderr, rk.image)
        smallest = dict(full=min(c["rmse"][-1] for c in conv if c["group"] == "full"),
                        length=min(c["rmse"][-1] for c in conv if c["group"] == "length"))
        out["scenes"][name] = dict(
            title=SCENE_TITLES[name], fixed_length=k, pixels=int(sc.camera.pixels),
            reference=dict(spp=cfg["ref_spp"], seed=seed + 1_000_003, seconds=ref_seconds,
                           mean=float(ref.image.mean()), rel_stderr=ref_rel_full,
                           mean_length_k=float(rk.image.mean()), rel_stderr_length_k=ref_rel_k,
                           smallest_rmse_full=smallest["full"],
                           smallest_rmse_length_k=smallest["length"],
                           ratio_full=smallest["full"] / ref_rel_full,
                           ratio_length_k=smallest["length"] / ref_rel_k),
            convergence={c["key"]: c for c in conv}, equal_time=eq,
            seconds=time.perf_counter() - t_scene)
    out["seconds"] = time.perf_counter() - t_start
    return out


# =====================================================================================
# drawing
# =====================================================================================

GOOD = (30, 120, 60)
#: one colour per technique s (matplotlib's tab10 order) and for the combinations
TECH_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
FULL_STYLE = {"full_pt": ("#ff7f0e", "-", "s"), "full_bpt_balance": ("#111111", "-", "o"),
              "full_bpt_power": ("#111111", "--", "D"), "full_s0": ("#1f77b4", ":", "v"),
              "full_lt": ("#9467bd", ":", "^")}


def duration(sec: float) -> str:
    """Seconds as a readable duration."""
    if not np.isfinite(sec):
        return "never"
    for unit, n in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if sec >= n:
            return f"{sec / n:.3g} {unit}"
    if sec >= 1:
        return f"{sec:.3g} s"
    return f"{1000 * sec:.3g} ms"


def _style(c: dict):
    key = c["key"]
    if c["group"] == "full":
        return FULL_STYLE[key]
    if c["s"] is not None:
        return TECH_COLORS[c["s"] % len(TECH_COLORS)], "-", "o"
    return ("#111111", "-", "o") if c["mis"] == "balance" else ("#111111", "--", "D")


def convergence_figure(name: str, sc: dict, size=(1700, 1240)) -> Image.Image:
    """2 × 2 log-log: RMSE against spp and seconds, for length k and for all lengths."""
    W, H = size
    head = 150
    fig = mpl_figure((W, H - head))
    axes = fig.subplots(2, 2)
    fig.subplots_adjust(left=0.06, right=0.78, top=0.95, bottom=0.07, wspace=0.18, hspace=0.3)
    k = sc["fixed_length"]
    ref = sc["reference"]
    for row, group in enumerate(("length", "full")):
        convs = [c for c in sc["convergence"].values() if c["group"] == group]
        ref_err = ref["rel_stderr_length_k"] if group == "length" else ref["rel_stderr"]
        for col, xkey in enumerate(("spp", "seconds")):
            ax = axes[row, col]
            xmax = max(max(c[xkey]) for c in convs)
            for c in convs:
                color, ls, mk = _style(c)
                x = np.asarray(c[xkey], float)
                lab = c["label"] + ("" if c["converges"] else "  — stalls")
                ax.plot(x, c["rmse"], ls=ls, marker=mk, ms=5, color=color, lw=1.6,
                        label=lab, alpha=1.0 if c["converges"] else 0.75)
                if c["converges"]:
                    fit = c["fit_time"] if xkey == "seconds" else c["fit_spp"]
                    xt = fit["x_at_target"]
                    xx = np.geomspace(x[-1], xt, 30)
                    ax.plot(xx, fit["c"] / np.sqrt(xx), ls=(0, (2, 3)), color=color, lw=0.9,
                            alpha=0.6)
                    ax.plot([xt], [TARGET], marker=mk, ms=6, mfc="white", color=color)
                    xmax = max(xmax, xt)
            ax.axhline(TARGET, color="#c62828", lw=1, ls=":")
            ax.text(ax.get_xlim()[0] if False else 0.01, TARGET, " 1 %", color="#c62828",
                    transform=ax.get_yaxis_transform(), va="bottom", fontsize=10)
            ax.axhline(ref_err, color="#888888", lw=1, ls="-.")
            ax.text(0.01, ref_err, " reference's own error", color="#666666",
                    transform=ax.get_yaxis_transform(), va="bottom", fontsize=9)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlim(min(min(c[xkey]) for c in convs) / 1.5, xmax * 2)
            ax.grid(True, which="major", alpha=0.3)
            ax.set_facecolor((1, 1, 1))
            ax.set_xlabel("samples per pixel" if xkey == "spp" else "seconds (wall clock, warm kernels, 1 thread)",
                          fontsize=11)
            ax.set_ylabel("relative RMSE", fontsize=11)
            what = f"path length k = {k}" if group == "length" else f"all lengths 1 … {MAX_LENGTH}"
            ax.set_title(f"{what}: RMSE against {'samples' if xkey == 'spp' else 'time'}",
                         fontsize=13)
            if col == 1:
                ax.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    plot = mpl_image(fig)
    img = Image.new("RGB", (W, H), BACKGROUND)
    img.paste(plot, (0, head))
    d = ImageDraw.Draw(img)
    d.text((32, 16), f"{sc['title']}: error against samples and against time",
           font=font(26, bold=True), fill=INK)
    txt = (f"Relative RMSE = sqrt(mean over the {sc['pixels']} pixels of (estimate − reference)²) / "
           f"mean of the reference.  Reference: BPT (balance), lengths 1 … {MAX_LENGTH}, "
           f"{ref['spp']} spp, another seed; its own relative error is {ref['rel_stderr']:.2g} "
           f"(all lengths) and {ref['rel_stderr_length_k']:.2g} (k = {k}), "
           f"{ref['ratio_full']:.1f}× and {ref['ratio_length_k']:.1f}× below the smallest RMSE "
           f"measured (grey dash-dot line).  Top: each technique of length k = {k} on its own "
           f"sub-paths (unweighted) and the MIS combinations; bottom: whole images.  Thin dotted "
           f"lines: the fit RMSE = c/√x (to the points at ≥ {FIT_MIN_SPP} spp) extended to 1 % "
           f"(open marker), from which the times to 1 % are extrapolated; a method whose error "
           f"stops falling (“stalls”: it cannot sample part of the image) never gets there.")
    paragraph(d, (32, 56), txt, font(15), W - 64, fill=(70, 70, 70))
    return img


def equal_time_figure(data: dict, images: dict, size=(1700, None)) -> Image.Image:
    """BPT at 25 spp beside PT at the spp of equal time, per scene: strips and a 1D plot."""
    names = list(data["scenes"])
    W = size[0]
    block_h = 330
    head = 178
    H = head + len(names) * block_h + 90
    img = Image.new("RGB", (W, H), BACKGROUND)
    d = ImageDraw.Draw(img)
    d.text((32, 16), f"Equal time: bidirectional path tracing at {BPT_SPP} spp beside path tracing "
           "at the spp that takes as long (measured)", font=font(26, bold=True), fill=INK)
    txt = (f"As in the course (Veach: BPT 25 spp, PT 56 spp).  PT = next-event path tracing "
           f"(s ≤ 1, balance heuristic), BPT = every technique (balance), lengths 1 … "
           f"{MAX_LENGTH}; PT traces no light sub-path beyond the light point of next-event "
           f"estimation.  Time is CPU time, one thread: the PT spp is found by timing PT at a few "
           f"spp, fitting a line and rendering and timing at the predicted spp (best of "
           f"{data['settings']['eq_repeats']} runs each, interleaved with BPT's), until the two "
           f"CPU times agree within {100 * EQUAL_TIME_TOLERANCE:.0f} %; where they do not, no "
           f"winner is named.  Strips share one exposure per scene; the curves are the same pixels "
           f"as numbers.  Load average while measuring: "
           f"{max(sc['equal_time']['load_average'][0] for sc in data['scenes'].values()):.1f} "
           f"on {os.cpu_count()} cores.")
    paragraph(d, (32, 56), txt, font(15), W - 64, fill=(70, 70, 70))
    strip_w = 3 * 128
    for bi, name in enumerate(names):
        _equal_time_block(img, d, data["scenes"][name], images[name], head + bi * block_h, W,
                          strip_w, block_h)
    paragraph(d, (32, head + len(names) * block_h + 4),
              "BPT's extra techniques pay where light arrives indirectly (the box lit from its "
              "ceiling, like Veach's scene): a light path to the ceiling, connected to the camera "
              "path's first vertex (s = 2), does directly what path tracing must find by a random "
              "bounce (next-event estimation from the floor meets the lamp's unlit side).  Where "
              "next-event estimation "
              "already finds the light (the box as shipped), they cost time and the balance "
              "heuristic mixes in their noise.  On the pool's caustic neither helps: only s = 0 "
              "samples it, in both.", font(15), W - 64, fill=(60, 60, 60))
    return img


def verdict(eq: dict):
    """(sentence, colour) of an equal-time comparison: a winner only if the CPU times
    were matched within EQUAL_TIME_TOLERANCE, a draw if the RMSEs are within 25 %."""
    winner = "BPT" if eq["bpt_rmse"] < eq["pt_rmse"] else "PT"
    ratio = max(eq["bpt_rmse"], eq["pt_rmse"]) / min(eq["bpt_rmse"], eq["pt_rmse"])
    if not eq.get("matched", False):
        return (f"no verdict: the CPU times could not be matched (PT / BPT = {eq['time_ratio']:.2f}, "
                f"beyond ±{100 * EQUAL_TIME_TOLERANCE:.0f} %)", WARN)
    if ratio < 1.25:
        return f"a draw: RMSEs within {100 * (ratio - 1):.0f} % of each other", INK
    return (f"{winner} wins: {ratio:.2g}× lower RMSE at equal time, so ≈ {ratio ** 2:.2g}× "
            f"less time to the same error", GOOD if winner == "BPT" else WARN)


def _equal_time_block(img, d, sc: dict, im: dict, y0: int, W: int, strip_w: int, block_h: int):
    """One scene of the equal-time figure: strips, the verdict, and the 1D plot."""
    eq = sc["equal_time"]
    P = len(im["reference"])
    sw = (strip_w // P) * P if P <= strip_w else P
    white = float(np.percentile(im["reference"], 99)) or 1.0
    d.text((32, y0), sc["title"], font=font(20, bold=True), fill=INK)
    rows = [("reference", im["reference"], f"{sc['reference']['spp']} spp BPT"),
            (f"BPT, {eq['bpt_spp']} spp", im["bpt"],
             f"{1000 * eq['bpt_seconds']:.1f} ms CPU, RMSE {100 * eq['rmse_first_seed']['bpt']:.1f} % "
             f"(over {EQ_SEEDS} seeds: {100 * eq['bpt_rmse']:.1f} %)"),
            (f"PT, {eq['pt_spp']} spp", im["pt"],
             f"{1000 * eq['pt_seconds']:.1f} ms CPU, RMSE {100 * eq['rmse_first_seed']['pt']:.1f} % "
             f"(over {EQ_SEEDS} seeds: {100 * eq['pt_rmse']:.1f} %)")]
    for ri, (lab, vals, note) in enumerate(rows):
        y = y0 + 36 + ri * 58
        d.text((32, y + 15), lab, font=font(16), fill=INK, anchor="lm")
        img.paste(strip_image(vals, sw, 30, white), (170, y))
        d.rectangle((170, y, 170 + sw, y + 30), outline=(180, 180, 176))
        d.text((170, y + 33), note, font=font(13), fill=MUTED)
    msg, color = verdict(eq)
    yt = paragraph(d, (32, y0 + 36 + 3 * 58 + 2), msg, font(16, bold=True), 170 + sw - 32,
                   fill=color)
    paragraph(d, (32, yt + 2),
              f"white = {white:.3g} W·m⁻¹·rad⁻¹;  PT CPU time / BPT CPU time = "
              f"{eq['time_ratio']:.3f} (wall clock: {eq['wall_seconds']['ratio']:.2f});  "
              f"BPT with the power heuristic, {eq['bpt_spp']} spp: RMSE "
              f"{100 * eq['bpt_power_rmse']:.1f} %", font(13), 170 + sw - 32, fill=MUTED)
    img.paste(_equal_time_plot(im, eq, (W - (170 + sw + 60), block_h - 20)), (170 + sw + 40, y0 + 4))


def _equal_time_plot(im: dict, eq: dict, size) -> Image.Image:
    """The same pixels as numbers: BPT, PT and the reference over the image."""
    P = len(im["reference"])
    fig = mpl_figure(size)
    ax = fig.subplots()
    fig.subplots_adjust(left=0.08, right=0.99, top=0.93, bottom=0.16)
    j = np.arange(P)
    ax.step(j, im["bpt"], where="mid", color="#1f3f9f", lw=1.0, label=f"BPT {eq['bpt_spp']} spp")
    ax.step(j, im["pt"], where="mid", color="#e07010", lw=1.0, label=f"PT {eq['pt_spp']} spp")
    ax.step(j, im["reference"], where="mid", color="#111111", lw=1.8, label="reference")
    top = float(np.percentile(np.concatenate([im["bpt"], im["pt"], im["reference"]]), 99.5))
    ax.set_ylim(0, 1.15 * max(top, float(im["reference"].max())))
    ax.set_xlim(-0.5, P - 0.5)
    ax.set_xlabel("pixel", fontsize=10)
    ax.set_ylabel("W·m⁻¹·rad⁻¹", fontsize=10)
    ax.grid(True, alpha=0.25)
    ax.set_facecolor((1, 1, 1))
    ax.legend(fontsize=9, loc="upper right", frameon=False, ncol=3)
    return mpl_image(fig)


def _table_rows(data):
    """(group title, [(row label, key per scene or None)])."""
    names = list(data["scenes"])
    kmax = max(sc["fixed_length"] for sc in data["scenes"].values())
    rows = []
    for s in range(kmax + 2):
        keys = {}
        for n in names:
            k = data["scenes"][n]["fixed_length"]
            keys[n] = f"k{k}_s{s}" if s <= k + 1 else None
        rows.append((f"technique s = {s}  (t = k + 1 − s)", keys))
    for mis in ("balance", "power"):
        rows.append((f"MIS, {mis} heuristic", {n: f"k{data['scenes'][n]['fixed_length']}_{mis}" for n in names}))
    full = [("PT: s ≤ 1 (next event), balance", "full_pt"),
            ("BPT, balance heuristic", "full_bpt_balance"), ("BPT, power heuristic", "full_bpt_power"),
            ("s = 0 only (no next event)", "full_s0"), ("t = 1 only (light tracing)", "full_lt")]
    return [("one path length (k given per scene), each technique on its own", rows),
            (f"whole images, lengths 1 … {MAX_LENGTH}", [(lab, {n: key for n in names}) for lab, key in full])]


def time_to_target_table(data: dict) -> dict:
    """{scene: {key: dict(seconds, spp, converges, slope)}} for the table and the data."""
    out = {}
    for n, sc in data["scenes"].items():
        out[n] = {}
        for key, c in sc["convergence"].items():
            out[n][key] = dict(label=c["label"], seconds=c["seconds_to_1pct"], spp=c["spp_to_1pct"],
                               converges=c["converges"], free_slope_time=c["fit_time"].get("free_slope"),
                               free_slope_spp=c["fit_spp"].get("free_slope"))
    return out


def table_figure(data: dict) -> Image.Image:
    names = list(data["scenes"])
    groups = _table_rows(data)
    label_w, col_w, row_h = 380, 370, 34
    W = 32 + label_w + len(names) * col_w + 32
    n_rows = sum(len(r) for _, r in groups)
    H = 190 + n_rows * row_h + len(groups) * 56 + 170
    img = Image.new("RGB", (W, H), BACKGROUND)
    d = ImageDraw.Draw(img)
    d.text((32, 16), "Time to reach 1 % relative RMSE (extrapolated)", font=font(26, bold=True), fill=INK)
    paragraph(d, (32, 56), "Extrapolated from the fit RMSE = c/√t to the measured points at ≥ "
              f"{FIT_MIN_SPP} spp (the dotted lines of speed_convergence_*.png): t₁ % = (c / 0.01)², "
              "and likewise in samples per pixel.  "
              "Wall-clock seconds of one render at "
              f"{data['timing_threads']} thread, warm kernels, {MAX_LENGTH}-bounce images of "
              f"{data['scenes'][names[0]]['pixels']} pixels.  Bold: the fastest of its group.  "
              "“never”: the error stops falling (the method cannot sample part of the image).  "
              "“—”: cannot sample any path of that length here.", font(15), W - 64, fill=(70, 70, 70))
    y = 150
    for ci, n in enumerate(names):
        x = 32 + label_w + ci * col_w
        sc = data["scenes"][n]
        d.text((x, y), sc["title"], font=font(16, bold=True), fill=INK)
        d.text((x, y + 22), f"k = {sc['fixed_length']};  time  (spp)", font=font(14), fill=MUTED)
    y += 56
    for title, rows in groups:
        d.text((32, y + 6), title, font=font(17, bold=True), fill=INK)
        y += 36
        best = {}
        for n in names:
            conv = data["scenes"][n]["convergence"]
            vals = [conv[keys[n]]["seconds_to_1pct"] for _, keys in rows if keys[n] in conv]
            best[n] = min(vals) if vals else np.inf
        for ri, (lab, keys) in enumerate(rows):
            if ri % 2 == 0:
                d.rectangle((24, y - 4, W - 24, y + row_h - 8), fill=(240, 240, 236))
            d.text((44, y + 12), lab, font=font(15), fill=INK, anchor="lm")
            for ci, n in enumerate(names):
                x = 32 + label_w + ci * col_w
                conv = data["scenes"][n]["convergence"]
                key = keys[n]
                if key is None or key not in conv:
                    d.text((x, y + 12), "—", font=font(15), fill=MUTED, anchor="lm")
                    continue
                c = conv[key]
                if not c["converges"]:
                    d.text((x, y + 12), "never (error stalls)", font=font(15), fill=WARN, anchor="lm")
                    continue
                bold = c["seconds_to_1pct"] == best[n]
                txt = f"{duration(c['seconds_to_1pct'])}  ({c['spp_to_1pct']:.3g} spp)"
                d.text((x, y + 12), txt, font=font(15, bold=bold), fill=INK, anchor="lm")
            y += row_h
        y += 20
    eqs = [(data["scenes"][n]["title"], data["scenes"][n]["equal_time"]) for n in names]
    lines = [f"{t}: BPT {e['bpt_spp']} spp ≡ PT {e['pt_spp']} spp in CPU time "
             f"({'' if e['matched'] else 'not matched: '}PT / BPT = {e['time_ratio']:.2f}; "
             f"RMSE {100 * e['bpt_rmse']:.1f} % vs {100 * e['pt_rmse']:.1f} %)" for t, e in eqs]
    y = paragraph(d, (32, y), "Equal time (speed_equal_time.png):  " + ";  ".join(lines) + ".",
                  font(15), W - 64, fill=(60, 60, 60))
    return img


def write(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """compute() and draw the figures; returns {"files": [...], "data": {...}}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = compute(quick=quick, seed=seed)
    images = data.pop("_images")
    data["time_to_1pct"] = time_to_target_table(data)
    files = []
    for name, sc in data["scenes"].items():
        p = out / f"speed_convergence_{name}.png"
        convergence_figure(name, sc).save(p)
        files.append(str(p))
    p = out / "speed_equal_time.png"
    equal_time_figure(data, images).save(p)
    files.append(str(p))
    p = out / "speed_time_to_1pct.png"
    table_figure(data).save(p)
    files.append(str(p))
    return {"files": files, "data": jsonable(data)}


