"""The flatland command: bidirectional path sampling in the plane, technique by technique.

    flatland render SCENE --length K --spp N --seed S --out FILE [--mis H] [--classes] [--quiet]
    flatland render SCENE --seconds T | --until 1%   # to a time budget or a target error
    flatland render SCENE --length K --spp N --merge R [--merge-only] [--alpha A]   # VCM, BPM
    flatland bpt SCENE --max-length K --spp N [--independent] [--compare] [--out FILE]
    flatland mlt SCENE --length K --mutations N [--chains C] [--large-step P] [--seed S] --out FILE
    flatland techniques SCENE --length K --out DIR [--spp N] [--seed S] [--mis H] [--merge R] [--quiet]
    flatland view SCENE --out plane.png|plane.npz [--length K | --max-length K] [--by-length]
                  [--what fluence|importance|both] [--paths N] [--extent X0 X1 Y0 Y1]
                  [--size W H] [--seed S]
    flatland lessons --out DIR [--solutions]   # the lessons as notebooks
    flatland scenes                      # list the built-in scenes

SCENE is a ``.toml`` file or the name of a built-in scene.  Bad input ends in one
line naming the place and the problem, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

from .errors import SceneError

#: samples per pixel of the table of ``flatland techniques`` (cornell, k ≤ 4: about 2 s)
DEFAULT_FIGURE_SPP = 2048
#: samples per pixel of ``render`` and ``bpt`` without --spp, --seconds or --until
DEFAULT_SPP = 64


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flatland", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("render", help="render every technique of one path length")
    r.add_argument("scene", help="a .toml scene file or a built-in scene name")
    r.add_argument("--length", "-k", type=int, default=3, help="path length k (edges), default 3")
    r.add_argument("--spp", type=int, default=None,
                   help="samples per pixel, default 64 (with --seconds/--until: the most to take)")
    r.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    r.add_argument("--pixels", type=int, default=None, help="override the camera's pixel count")
    r.add_argument("--out", "-o", default=None, help="output file: .png (strips) or .npz (arrays)")
    _budget_arguments(r)
    _mis_arguments(r)
    r.add_argument("--classes", action="store_true",
                   help="split every image by path class (L D S E, …) and say which classes "
                        "each technique cannot sample, and why")
    r.add_argument("--merge", type=float, default=None, metavar="R",
                   help="vertex connection and merging (VCM): merge light and camera vertices "
                        "within radius R (scene units) beside the connections")
    r.add_argument("--merge-only", action="store_true",
                   help="with --merge: bidirectional photon mapping (BPM), the merges and s = 0 only")
    r.add_argument("--alpha", type=float, default=None, metavar="A",
                   help="with --merge: shrink the radius every iteration, r_{n+1} = r_n (n+A)/(n+1), "
                        "0 < A ≤ 1 (default: a fixed radius)")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")

    b = sub.add_parser("bpt", help="bidirectional path tracing of every length up to a maximum")
    b.add_argument("scene", help="a .toml scene file or a built-in scene name")
    b.add_argument("--max-length", "-K", type=int, default=6, help="longest path length, default 6")
    b.add_argument("--min-length", type=int, default=1, help="shortest path length, default 1")
    b.add_argument("--spp", type=int, default=None,
                   help="samples per pixel, default 64 (with --seconds/--until: the most to take)")
    b.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    b.add_argument("--pixels", type=int, default=None, help="override the camera's pixel count")
    _budget_arguments(b)
    b.add_argument("--independent", action="store_true",
                   help="sample every technique's sub-paths independently (no sub-path reuse)")
    b.add_argument("--compare", action="store_true",
                   help="run with and without sub-path reuse and compare variance and cost")
    b.add_argument("--out", "-o", default=None, help="output file: .png (strips) or .npz (arrays)")
    _mis_arguments(b)
    b.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")

    m = sub.add_parser("mlt", help="Metropolis light transport (primary sample space) of one "
                       "path length, over the bidirectional estimator")
    m.add_argument("scene", help="a .toml scene file or a built-in scene name")
    m.add_argument("--length", "-k", type=int, required=True, help="path length k (edges)")
    m.add_argument("--mutations", "-n", type=int, required=True, help="mutations per chain")
    m.add_argument("--chains", type=int, default=16,
                   help="independent chains (≥ 2; their spread is the standard error), default 16")
    m.add_argument("--large-step", type=float, default=0.3,
                   help="probability of a large step (all numbers fresh), default 0.3")
    m.add_argument("--bootstrap", type=int, default=None,
                   help="bootstrap points per chain, default max(10000, mutations/10)")
    m.add_argument("--multiplexed", action="store_true",
                   help="multiplexed MLT: the technique (s, t) is part of the chain's state")
    m.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    m.add_argument("--pixels", type=int, default=None, help="override the camera's pixel count")
    m.add_argument("--out", "-o", required=True, help="output file: .png (strip) or .npz (arrays)")
    _mis_arguments(m)
    m.add_argument("--quiet", "-q", action="store_true", help="no summary")

    f = sub.add_parser("techniques", help="lecture figures: the table of techniques, every "
                       "technique of one path, high and low MIS weights")
    f.add_argument("scene", help="a .toml scene file or a built-in scene name")
    f.add_argument("--length", "-k", type=int, default=4,
                   help="length of the example path and of the table's longest row, default 4")
    f.add_argument("--max-length", "-K", type=int, default=None,
                   help="the table's longest row, if not --length")
    f.add_argument("--out", "-o", required=True, help="directory to write the .png figures to")
    f.add_argument("--spp", type=int, default=DEFAULT_FIGURE_SPP,
                   help=f"samples per pixel of the table, default {DEFAULT_FIGURE_SPP}")
    f.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    f.add_argument("--merge", type=float, default=None, metavar="R",
                   help="vertex connection and merging with radius R (scene units): write the "
                        "VCM versions (technique_table_vcm.png, all_techniques_vcm.png, "
                        "mis_weights_vcm.png; with mirrors or glass also "
                        "all_techniques_vcm_specular.png), the merging techniques beside the "
                        "connections")
    _mis_arguments(f)
    f.add_argument("--quiet", "-q", action="store_true", help="print nothing")

    bench = sub.add_parser("bench", help="benchmarks: rays, techniques, scaling, threads, start-up")
    bench.add_argument("--quick", action="store_true", help="small sizes (under 3 minutes)")
    bench.add_argument("--json", default=None, help="also write the figures to this JSON file")
    bench.add_argument("--inspector", action="store_true",
                       help="only the inspector's responsiveness (click, refinement, idle) in a "
                            "window and in a notebook (ipympl's canvas, pixel ratios 1 and 2)")
    bench.add_argument("--first-run", type=int, nargs="?", const=3, default=None, metavar="N",
                       help="only the first-ever `flatland render cornell --length 4` (empty "
                            "kernel cache), N times (default 3): wall and CPU time, load")

    i = sub.add_parser("inspect", help="live inspector: how a pixel got its value, "
                       "technique by technique (--screenshot FILE: headless .png)")
    i.add_argument("scene", help="a .toml scene file or a built-in scene name")
    i.add_argument("--length", "-k", type=int, default=3, help="path length k (edges), default 3")
    i.add_argument("--spp", type=int, default=1024,
                   help="samples per pixel the progressive render refines to, default 1024")
    i.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    i.add_argument("--pixel", type=int, default=None,
                   help="the pixel to inspect (default: the middle one; with --screenshot, "
                        "one where every technique finds paths)")
    i.add_argument("--technique", "-s", type=int, default=None,
                   help="show the paths of technique s only (default: all)")
    i.add_argument("--pixels", type=int, default=None, help="override the camera's pixel count")
    i.add_argument("--merge", type=float, default=None, metavar="R",
                   help="start with vertex connection and merging (VCM), merging radius R "
                        "(scene units); the key m turns it on and off")
    _mis_arguments(i)
    i.add_argument("--screenshot", default=None, metavar="FILE",
                   help="render headless, save a .png and exit")

    g = sub.add_parser("figures", help="every course figure, index.json and a README gallery")
    g.add_argument("--out", "-o", default=None,
                   help="directory to write to, default figures/ (with --quick: figures-quick/, so "
                        "that a preview never overwrites the gallery)")
    g.add_argument("--quick", action="store_true", help="small sample counts (under 2 minutes)")
    g.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    g.add_argument("--only", default=None, metavar="NAMES",
                   help="only these figure modules (comma-separated, e.g. vcm,sds); the gallery "
                        "keeps the other modules' figures and entries")

    v = sub.add_parser("view", help="the plane lit: the fluence of the whole plane (or the "
                       "camera's importance), from light paths rasterized along every ray")
    v.add_argument("scene", help="a .toml scene file or a built-in scene name")
    v.add_argument("--out", "-o", required=True, help="output file: .png (pictures) or .npz (arrays)")
    v.add_argument("--length", "-k", type=int, default=None,
                   help="only paths of this length (edges); default: every length up to --max-length")
    v.add_argument("--max-length", "-K", type=int, default=None, help="longest path length, default 6")
    v.add_argument("--by-length", action="store_true",
                   help="one picture per length k = 1 … K (in the .npz: <kind>_by_length)")
    v.add_argument("--what", default="fluence", choices=["fluence", "importance", "both"],
                   help="the light's fluence, the camera's importance, or both; default fluence")
    v.add_argument("--paths", "-n", type=int, default=10 ** 6,
                   help="light (or camera) sub-paths per picture, default 1000000")
    v.add_argument("--extent", type=float, nargs=4, default=None, metavar=("X0", "X1", "Y0", "Y1"),
                   help="the world rectangle shown, default: the scene's bounds")
    v.add_argument("--size", type=int, nargs=2, default=None, metavar=("W", "H"),
                   help="cells across and down, default 512 across (the height from the extent)")
    v.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    v.add_argument("--quiet", "-q", action="store_true", help="print nothing")
    les = sub.add_parser("lessons", help="write the lessons as Jupyter notebooks (.ipynb)")
    les.add_argument("--out", "-o", default="flatland-lessons",
                     help="folder to write to, default flatland-lessons/")
    les.add_argument("--solutions", action="store_true",
                     help="also the solutions, in OUT/solutions/")
    les.add_argument("--force", action="store_true",
                     help="overwrite notebooks that exist (they may hold your answers)")

    sub.add_parser("scenes", help="list the built-in scenes")
    return p


def _budget_arguments(p):
    p.add_argument("--sampler", default="independent", choices=["independent", "sobol"],
                   help="independent random numbers (default) or Owen-scrambled Sobol' points "
                        "per pixel, with error bars from --replicas independent scrambles")
    p.add_argument("--replicas", type=int, default=None,
                   help="replicas of a --sampler sobol render, default 8 (spp is split among them)")
    p.add_argument("--seconds", type=float, default=None, metavar="T",
                   help="render for T seconds (warm; whole passes) instead of a fixed spp")
    p.add_argument("--until", default=None, metavar="E",
                   help="render until the image's relative RMS standard error is at most E "
                        "(e.g. 1%% or 0.01)")


def _budget(args) -> dict:
    """The render's sample count or stopping rule from --spp, --seconds and --until."""
    if args.seconds is None and args.until is None:
        if args.spp is None:
            args.spp = DEFAULT_SPP
        return {}
    from .integrators.progressive import StoppingRule
    rule = StoppingRule(args.seconds, args.until, args.spp)     # checks the values
    cap = args.spp
    args.spp = cap if cap is not None else DEFAULT_SPP
    return dict(seconds=rule.seconds, until=rule.until, max_spp=cap)


def _stopped(result_spp: int, stopped_by: str, args) -> str:
    """How the render ended, for the summary line (with --seconds/--until), and its sampler."""
    if args.sampler != "independent":
        from .integrators.sampler import DEFAULT_REPLICAS
        R = args.replicas or DEFAULT_REPLICAS
        return f"{result_spp} spp ({args.sampler} sampler, {R} replicas of {result_spp // R})"
    if args.seconds is None and args.until is None:
        return f"{result_spp} spp"
    why = {"seconds": f"the {args.seconds} s budget", "until": f"relative error ≤ {args.until}",
           "spp": "the --spp cap"}.get(stopped_by, stopped_by)
    return f"{result_spp} spp (stopped by {why})"


def _mis_arguments(p):
    p.add_argument("--mis", default="balance", choices=["balance", "power", "max", "uniform", "none"],
                   help="MIS heuristic, default balance")
    p.add_argument("--beta", type=float, default=2.0, help="power heuristic exponent, default 2")


def _check_out(out, flag="--out", suffixes=(".png", ".npz")):
    """Refuse an output file that could not be written, before any work starts."""
    if not out:
        return
    import tempfile
    from pathlib import Path
    path = Path(out)
    if path.is_dir():
        raise SceneError(flag, f"{out!r} is a directory: give a file name")
    if path.suffix.lower() not in suffixes:
        raise SceneError(flag, f"unknown output type {out!r}: use a {' or '.join(suffixes)} file")
    # the nearest directory that exists (the writer makes the rest): can we make a file there?
    existing = next(p for p in path.absolute().parents if p.exists())
    if not existing.is_dir():
        raise SceneError(flag, f"cannot write {out!r}: {str(existing)!r} is a file, not a directory")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
        if path.exists():
            with open(path, "ab"):
                pass
    except OSError as e:
        raise SceneError(flag, f"cannot write {out!r}: {e.strerror or e}") from None


class _Compiling:
    """Says, once, that the first run compiles the kernels, and shows its progress on a
    terminal while it does: seconds, kernels compiled (of how many the last first run
    compiled) and the one being compiled (nothing if the kernels are cached or ``quiet``).
    The estimate in the line is the last first-run compile measured on this machine
    (flatland/cache.py), or a typical figure before there is one."""

    def __init__(self, quiet: bool, kernel: str = "render.render_chunks"):
        from .kernels import compiled
        self.active = not quiet and not compiled(kernel)
        self._kernel = kernel
        self._stop = None
        self._listener = None

    def __enter__(self):
        if not self.active:
            return self
        import threading
        import time

        from numba.core import event

        from .cache import compile_estimate
        seconds, total = compile_estimate()
        about = (f"about {seconds:.0f} s, as the last time on this machine" if seconds
                 else "about 20 s on two cores")
        print(f"flatland: compiling the kernels once ({about}; later runs start in about a "
              "second) …", file=sys.stderr, flush=True)
        self._start = time.perf_counter()
        self._done, self._stack = 0, []
        outer = self

        def kernel(ev):
            f = getattr(ev.data.get("dispatcher"), "py_func", None)
            if f is not None and f.__module__.startswith("flatland.kernels."):
                return f"{f.__module__.rsplit('.', 1)[1]}.{f.__name__}"
            return None

        class Progress(event.Listener):
            # numba announces every function it compiles (callees inside their callers):
            # count flatland's kernels and show the innermost one being compiled
            def on_start(self, ev):
                name = kernel(ev)
                if name:
                    outer._stack.append(name)

            def on_end(self, ev):
                name = kernel(ev)
                if name:
                    outer._done += 1
                    if name in outer._stack:
                        outer._stack.remove(name)

        self._listener = Progress()
        event.register("numba:compile", self._listener)
        if sys.stderr.isatty():
            self._stop = threading.Event()
            of = f" of {total}" if total else ""

            def tick():
                while not self._stop.wait(0.5):
                    now = self._stack[-1] if self._stack else "…"
                    line = (f"  {time.perf_counter() - self._start:4.0f} s, "
                            f"{self._done}{of} kernels compiled, now {now}")
                    print(f"\r{line[:78]:78}", end="", file=sys.stderr, flush=True)
            threading.Thread(target=tick, daemon=True).start()
        return self

    def __exit__(self, exc_type, *exc):
        if not self.active:
            return False
        import time

        from numba.core import event

        from .cache import record_compile
        from .kernels import compiled
        seconds = time.perf_counter() - self._start
        event.unregister("numba:compile", self._listener)
        if self._stop is not None:
            self._stop.set()
            print(f"\r{'':78}\r", end="", file=sys.stderr)
        if exc_type is None and compiled(self._kernel):
            print(f"  compiled {self._done} kernels in {seconds:.0f} s", file=sys.stderr)
            record_compile(seconds, self._done)
        return False


def _load(args):
    from . import load_scene
    scene = load_scene(args.scene)
    if args.pixels is not None:
        scene = scene.with_camera(pixels=args.pixels)
    return scene


def _bpt(args) -> int:
    from .output import save_bpt
    from .integrators.bpt import compare_reuse, render_bpt

    _check_out(args.out)
    budget = _budget(args)
    if args.compare and budget:
        raise SceneError("--compare", "it compares two renders of --spp samples: drop "
                         "--seconds/--until")
    if args.compare and args.out:
        raise SceneError("--compare", "it compares two renders and writes no file: drop --out "
                         "(or drop --compare to write the render)")
    if args.compare and args.independent:
        raise SceneError("--independent", "--compare runs both with and without sub-path reuse: "
                         "drop --independent")
    scene = _load(args)
    if args.compare:
        with _Compiling(args.quiet):
            rows = compare_reuse(scene, args.min_length, args.max_length, args.spp, args.seed,
                                 args.mis, args.beta, progress=not args.quiet)
        print(f"{scene.name}: lengths {args.min_length}…{args.max_length}, {args.spp} spp, {args.mis} heuristic")
        print(f"{'':>12} {'time (s)':>9} {'image mean':>11} {'variance/sample':>16} {'efficiency':>11}")
        for name, r in rows.items():
            print(f"{name:>12} {r['seconds']:9.3f} {r['mean']:11.5g} {r['variance']:16.4g} {r['efficiency']:11.4g}")
        print("efficiency = 1 / (variance per sample × seconds per sample); both are unbiased")
        return 0
    with _Compiling(args.quiet):
        result = render_bpt(scene, args.min_length, args.max_length, args.spp, args.seed, args.mis,
                            args.beta, progress=not args.quiet, independent=args.independent,
                            interruptible=True, sampler=args.sampler, replicas=args.replicas,
                            **budget)
    if args.out:
        save_bpt(result, args.out, scene.name)
    if not args.quiet:
        P = len(result.image)
        print(f"{scene.name}: lengths {args.min_length}…{args.max_length}, "
              f"{_stopped(result.spp, result.stopped_by, args)}, "
              f"{'independent' if args.independent else 'reuse'}, {args.mis}, {result.seconds:.2f} s")
        for r in result.lengths:
            err = (r.image_stderr ** 2).sum() ** 0.5 / P
            print(f"  k={r.length:2d}  mean pixel {r.image.mean():.6g} ± {err:.2g}")
        err = (result.image_stderr ** 2).sum() ** 0.5 / P
        print(f"  all   mean pixel {result.image.mean():.6g} ± {err:.2g}")
        if args.out:
            print(f"wrote {args.out}")
    return _interrupted(result.interrupted, result.spp, args)


def _interrupted(interrupted: bool, done: int, args) -> int:
    """Exit status 0, or 130 (Ctrl-C) with one line on what was kept."""
    if not interrupted:
        return 0
    kept = f"{args.out} holds them" if args.out else "nothing written (no --out)"
    of = "" if getattr(args, "seconds", None) is not None or getattr(args, "until", None) is not None \
        else f" of {args.spp}"
    print(f"flatland: interrupted after {done}{of} samples per pixel; {kept}", file=sys.stderr)
    return 130


def _techniques(args) -> int:
    import time

    from . import load_scene
    from .figures.techniques import write_technique_figures

    start = time.perf_counter()
    scene = load_scene(args.scene)
    paths = write_technique_figures(scene, args.length, args.out, spp=args.spp, seed=args.seed,
                                    mis=args.mis, beta=args.beta, max_length=args.max_length,
                                    merge=args.merge)
    if not args.quiet:
        for path in paths:
            print(f"wrote {path}")
        vcm = "" if args.merge is None else f"VCM radius {args.merge:g}, "
        print(f"{scene.name}: {vcm}{args.spp} spp, seed {args.seed}, {args.mis}, "
              f"{time.perf_counter() - start:.1f} s")
    return 0


def _check_merge_flags(args):
    """--merge-only and --alpha need --merge; refused in one line before any work."""
    if args.merge is None:
        for flag, given in (("--merge-only", args.merge_only), ("--alpha", args.alpha is not None)):
            if given:
                raise SceneError(flag, "it needs --merge R (the merging radius, scene units)")
    else:
        refused = (("--classes", args.classes), ("--seconds", args.seconds is not None),
                   ("--until", args.until is not None),
                   ("--sampler", args.sampler != "independent"), ("--replicas", args.replicas is not None))
        for flag, given in refused:
            if given:
                raise SceneError(flag, f"a merging render takes a fixed --spp: drop {flag} "
                                       "or --merge")


def _render(args) -> int:
    from .output import save_result
    from .integrators.bpt import render_techniques
    from .technique import Technique

    _check_out(args.out)
    _check_merge_flags(args)
    budget = _budget(args)
    scene = _load(args)
    with _Compiling(args.quiet):
        if args.merge is not None:
            from .integrators.vcm import render_vcm
            result = render_vcm(scene, length=args.length, spp=args.spp, seed=args.seed,
                                radius=args.merge, merge_only=args.merge_only,
                                alpha=1.0 if args.alpha is None else args.alpha, mis=args.mis,
                                beta=args.beta, progress=not args.quiet, interruptible=True)
        else:
            result = render_techniques(scene, length=args.length, spp=args.spp, seed=args.seed,
                                       mis=args.mis, beta=args.beta, progress=not args.quiet,
                                       interruptible=True, classes=args.classes,
                                       sampler=args.sampler, replicas=args.replicas, **budget)
    if args.out:
        save_result(result, args.out)
    if not args.quiet:
        merging = getattr(result, "merge_unweighted", None) is not None
        how = ""
        if merging:
            how = (f", {result.estimator.upper()} radius {result.radius:g}"
                   + (f" → {result.radius_final:.3g} (α = {result.alpha:g})" if result.alpha < 1 else ""))
        print(f"{scene.name}: length {result.length}, "
              f"{_stopped(result.spp, result.extra.get('stopped_by', 'spp'), args)}, seed {result.seed}{how}, "
              f"{result.seconds:.2f} s")
        P = result.unweighted.shape[1]
        print(f"  {'':26} {'unweighted':>22} {'weighted (' + result.mis + ')':>22}")
        for i, s in enumerate(result.s):
            u, w = result.unweighted[i], result.weighted[i]
            eu = (result.unweighted_stderr[i] ** 2).sum() ** 0.5 / P
            ew = (result.weighted_stderr[i] ** 2).sum() ** 0.5 / P
            tag = "" if result.can_sample[i] else f"   cannot sample: {result.why_not[i]}"
            label = Technique(result.length, int(s)).label
            print(f"  {label:26} {u.mean():12.6g} ± {eu:<8.2g} {w.mean():12.6g} ± {ew:<8.2g}{tag}")
            missed = result.classes.summary(int(s)) if result.classes and result.can_sample[i] else None
            if missed:
                print(f"  {'':26} {missed}")
        if merging:
            for q, i in enumerate(result.merge_vertex):
                u, w = result.merge_unweighted[q], result.merge_weighted[q]
                eu = (result.merge_unweighted_stderr[q] ** 2).sum() ** 0.5 / P
                ew = (result.merge_weighted_stderr[q] ** 2).sum() ** 0.5 / P
                why = result.merge_why_not[q]
                tag = "" if why is None else f"   cannot sample: {why}"
                label = Technique.merge(result.length, int(i)).label
                print(f"  {label:26} {u.mean():12.6g} ± {eu:<8.2g} {w.mean():12.6g} ± {ew:<8.2g}{tag}")
        err = (result.image_stderr ** 2).sum() ** 0.5 / P
        print(f"  {'combined':26} {result.image.mean():12.6g} ± {err:.2g}")
        if not merging:
            _print_classes(result, scene)
        if result.mis == "none":
            print("  (--mis none: every weight is 1, so the 'combined' sum counts each path once per "
                  "technique that can sample it; it is not an estimate of the image)")
        if args.out:
            print(f"wrote {args.out}")
    return _interrupted(result.extra.get("interrupted", False), result.spp, args)


def _print_classes(result, scene):
    """The combined image's path classes and their shares (``--classes``), or, without
    it, a hint where some technique may miss paths."""
    import numpy as np

    from .kernels.technique import CAN_SAMPLE
    from .path_class import percent, scene_letters
    c = result.classes
    if c is None:
        if "S" in scene_letters(scene):
            print("  (mirrors or glass: a technique whose connection would touch them misses "
                  "those paths, so the unweighted rows differ; --classes says which)")
        return
    share = c.shares()
    order = np.argsort(-share)
    print("  path classes of the combined image (Heckbert: L light, D diffuse, G glossy, "
          "S mirror or glass, E eye):")
    for i in order:
        if share[i] <= 0:
            continue
        unable = [int(s) for s in result.s
                  if result.can_sample[s] and c.obstacle[s, i] != CAN_SAMPLE]
        note = f"   not s = {', '.join(map(str, unable))}" if unable else ""
        print(f"    {c.names[i]:{2 * c.length + 3}} {percent(share[i]):>5}{note}")


def _view(args) -> int:
    import numpy as np

    from . import load_scene
    from .integrators.plane import check_settings, render_plane
    from .output import save_plane

    _check_out(args.out)
    if args.length is not None and args.by_length:
        raise SceneError("--by-length", "--length K shows one length: drop one of the two")
    if args.length is not None and args.max_length is not None:
        raise SceneError("--max-length", "--length K shows one length: drop one of the two")
    kmin, kmax = (args.length, args.length) if args.length is not None else \
        (1, 6 if args.max_length is None else args.max_length)
    if args.length is not None and not 1 <= args.length <= 64:
        raise SceneError("--length", f"must be a whole number 1 … 64, got {args.length}")
    scene = load_scene(args.scene)
    whats = ["fluence", "importance"] if args.what == "both" else [args.what]
    settings = dict(min_length=kmin, max_length=kmax, paths=args.paths, size=args.size,
                    extent=args.extent, seed=args.seed, by_length=args.by_length)
    for what in whats:   # every setting checked before any work
        check_settings(scene, what, **settings)
    with _Compiling(args.quiet, "plane.plane_batch"):
        results = [render_plane(scene, what, **settings) for what in whats]
    save_plane(results, args.out, scene)
    if not args.quiet:
        r0 = results[0]
        H, W = r0.image.shape
        X0, X1, Y0, Y1 = r0.extent
        print(f"{scene.name}: {W} × {H} cells over [{X0:g}, {X1:g}] × [{Y0:g}, {Y1:g}], lengths "
              f"{kmin}…{kmax}, {r0.paths:,} paths each, seed {r0.seed}, "
              f"{sum(r.seconds for r in results):.2f} s")
        for r in results:
            unit = "W·m⁻¹" if r.what == "fluence" else "m⁻¹"
            lit = r.image > 0
            rel = np.median(r.stderr[lit] / r.image[lit]) if lit.any() else 0.0
            print(f"  {r.what}: mean over the extent {r.image.mean():.5g} {unit}, largest "
                  f"{r.image.max():.4g}; median relative standard error of a lit cell "
                  f"{100 * rel:.2g} %")
        print(f"wrote {args.out}")
    return 0


def _mlt(args) -> int:
    from .integrators.mlt import check_mlt_settings, default_bootstrap, render_mlt
    from .output import save_mlt

    bootstrap = args.bootstrap if args.bootstrap is not None else default_bootstrap(args.mutations)
    check_mlt_settings(args.length, args.mutations, args.chains, args.large_step, args.seed, bootstrap)
    _check_out(args.out)
    scene = _load(args)
    with _Compiling(args.quiet):
        r = render_mlt(scene, args.length, args.mutations, chains=args.chains,
                       large_step=args.large_step, seed=args.seed, bootstrap=bootstrap,
                       multiplexed=args.multiplexed, mis=args.mis, beta=args.beta)
    if r.warning:
        print(f"flatland: warning: {r.warning}", file=sys.stderr)
    save_mlt(r, args.out)
    if not args.quiet:
        P = len(r.image)
        err = r.chain_images.mean(axis=1).std(ddof=1) / r.chains ** 0.5
        form = "multiplexed" if r.multiplexed else "PSSMLT"
        print(f"{scene.name}: {form}, length {r.length}, {r.chains} chains × {r.mutations} "
              f"mutations, large steps {r.large_step:g}, seed {r.seed}, {r.seconds:.2f} s")
        print(f"  mean pixel {r.image.mean():.6g} ± {err:.2g} over {P} pixels; acceptance "
              f"{r.acceptance:.3f} (large {r.acceptance_large:.3f}, small {r.acceptance_small:.3f})")
        if r.technique_share is not None:
            print("  time in technique s: " + ", ".join(
                f"s={s} {x:.3f}" for s, x in enumerate(r.technique_share)))
        print(f"wrote {args.out}")
    return 0


#: the parameters of the Python API that errors name, and the flags they come from here
_FLAGS = {"length": "--length", "min_length": "--min-length", "max_length": "--max-length",
          "spp": "--spp", "seed": "--seed", "mis": "--mis", "beta": "--beta", "pixel": "--pixel",
          "technique": "--technique", "pixels": "--pixels", "classes": "--classes",
          "seconds": "--seconds", "until": "--until", "sampler": "--sampler",
          "replicas": "--replicas", "paths": "--paths", "extent": "--extent", "size": "--size",
          "what": "--what", "mutations": "--mutations", "chains": "--chains",
          "large-step": "--large-step", "bootstrap": "--bootstrap", "radius": "--merge",
          "alpha": "--alpha", "merge_only": "--merge-only"}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "render":
            return _render(args)
        if args.command == "bpt":
            return _bpt(args)
        if args.command == "techniques":
            return _techniques(args)
        if args.command == "mlt":
            return _mlt(args)
        if args.command == "bench":
            from .bench import main as bench_main
            _check_out(args.json, "--json", (".json",))
            if args.inspector:
                from .bench.inspector import main as inspector_bench
                return inspector_bench(args.json)
            if args.first_run is not None and args.first_run < 1:
                raise SceneError("--first-run", f"needs a number of runs ≥ 1, not {args.first_run}")
            return bench_main(args.quick, args.json, first_run=args.first_run or 0)
        if args.command == "inspect":
            from .inspector.app import run as inspect_run
            return inspect_run(args)
        if args.command == "figures":
            from .figures.gallery import run_cli as figures_run
            return figures_run(args)
        if args.command == "view":
            return _view(args)
        if args.command == "lessons":
            from .lessons.notebooks import write_notebooks
            written = write_notebooks(args.out, solutions=args.solutions, force=args.force)
            print(f"wrote {len(written)} notebooks to {args.out}/ (open them with: jupyter lab {args.out})")
            return 0
        if args.command == "scenes":
            from . import builtin_names
            print("\n".join(builtin_names()))
            return 0
    except SceneError as e:
        where = _FLAGS.get(e.where, e.where)   # the Python API's parameter, as the flag typed
        print(f"flatland: error: {where + ': ' if where else ''}{e.problem}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"flatland: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flatland: interrupted before any pass of samples was finished; nothing written",
              file=sys.stderr)
        return 130
    return 1


if __name__ == "__main__":
    sys.exit(main())
