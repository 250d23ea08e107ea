"""Every course figure, in one run: ``flatland figures [--out figures/] [--quick] [--seed S]``.

``FIGURES`` lists the figure modules in the order of the course; each one's ``write(out_dir,
quick, seed)`` returns {"files": [paths], "data": {numbers behind the figures}}.
:func:`write_all` runs them all, then writes ``index.json`` (every file and every data
dict) and ``README.md`` (a gallery: each figure with the course point it makes).

Modules written by other parts of the project are imported lazily: one that is not
there yet is skipped with a warning (printed, and listed under "skipped" in the index),
never silently.  Everything is a function of the seed: the same seed writes the same
figures and the same index.  Each module writes into a staging folder beside the others
(``.<name>.partial``), whose files are renamed into place when the module is done; Ctrl-C
therefore leaves every figure whole: the modules finished so far are in place (and in
``index.json`` and ``README.md``, beside the earlier run's entries for the rest), and the
command exits with status 130.  ``quick`` makes every module use small sample counts (a
smoke test and a preview: the whole quick run takes well under two minutes); the full
run takes several minutes on two cores.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SceneError


def jsonable(x):
    """numpy → Python, non-finite floats → None (JSON has no inf or nan), paths → str."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, Path):
        return str(x)
    return x


@dataclass(frozen=True)
class FigureModule:
    name: str            # key in index.json
    module: str          # flatland.figures.<module>, imported when the figures are written
    function: str        # its function: write(out_dir, quick=, seed=) -> {"files", "data"}
    title: str           # the gallery's section title
    point: str           # the course point, one paragraph (for modules that bring no captions)
    adapter: object = None   # adapter(module, out_dir, quick, seed) for another signature


#: the merging radius of the gallery's VCM technique figures (Cornell box, scene units)
TECHNIQUES_RADIUS = 0.01


def _techniques(mod, out_dir, quick: bool, seed: int) -> dict:
    """flatland.figures.techniques for the Cornell box, length 4 (it returns a list of paths):
    the bidirectional figures, then their VCM versions (*_vcm.png) with radius
    TECHNIQUES_RADIUS and as many iterations as BPT has samples per pixel."""
    from .. import load_scene
    spp = 64 if quick else 1024
    scene = load_scene("cornell")
    files = mod.write_technique_figures(scene, 4, out_dir, spp=spp, seed=seed)
    files += mod.write_technique_figures(scene, 4, out_dir, spp=spp, seed=seed,
                                         merge=TECHNIQUES_RADIUS)
    files.append(mod.write_specular_example(load_scene("pool"), 4, out_dir, TECHNIQUES_RADIUS,
                                            seed=seed, name="all_techniques_vcm_pool.png"))
    return {"files": [str(f) for f in files], "data": {"scene": "cornell", "length": 4, "spp": spp,
                                                        "seed": seed, "radius": TECHNIQUES_RADIUS,
                                                        "specular_scene": "pool"}}


FIGURES: list[FigureModule] = [
    FigureModule("vpl", "flatland.figures.vpl", "write", "VPL rendering is one path sampling technique",
                 "Instant radiosity samples light sub-paths (the VPLs) and camera rays, and connects "
                 "them: the technique s = k − 1, t = 2."),
    FigureModule("mis1d", "flatland.figures.mis1d", "write", "Multiple importance sampling in one dimension",
                 "The course's first MIS slide, with numbers."),
    FigureModule("veach", "flatland.figures.veach", "write", "Veach's MIS scene",
                 "BSDF sampling against light sampling, and MIS of the two."),
    FigureModule("techniques", "flatland.figures.techniques", "write_technique_figures",
                 "Every bidirectional technique of a path, with and without merging (Cornell box, length 4)",
                 "All the ways of sampling one path, each with the terms it does not importance "
                 "sample, and their MIS weights.", adapter=_techniques),
    FigureModule("classes", "flatland.figures.classes", "write",
                 "Which technique can sample which paths (path classes)",
                 "Each technique is unbiased for the path classes it can sample and misses the "
                 "others: a connection cannot touch a mirror or glass."),
    FigureModule("sds", "flatland.figures.sds", "write", "Specular–diffuse–specular paths",
                 "The limits of local path sampling: caustics seen through water."),
    FigureModule("plane", "flatland.figures.plane", "write", "The plane lit: where the light goes",
                 "The fluence of the whole plane, path length by path length, beside the "
                 "camera's importance: what the light reaches and what the camera can see."),
    FigureModule("speed", "flatland.figures.speed", "write", "Sub-path reuse and speed",
                 "Reusing sub-paths buys speed, not robustness."),
    FigureModule("mlt", "flatland.figures.mlt", "write", "Metropolis light transport",
                 "Global path sampling explores a path once it has one; the first path still "
                 "comes from local path sampling."),
    FigureModule("vcm", "flatland.figures.vcm", "write", "Vertex connection and merging",
                 "The way out of the pool: merging, a biased but consistent technique, combined with "
                 "the connections by MIS."),
]

#: one paragraph per file: the course point the figure makes (for the gallery)
CAPTIONS = {
    "vpl_splotches_glossy.png":
        "**Splotches from a spiky BRDF.** The Cornell box with a glossy tall box (Phong exponent "
        "1000), indirect light only (path lengths 3–4), rendered with 64 VPLs, next to the converged "
        "reference and to bidirectional path tracing at the same number of rays. The VPL image is "
        "smooth but wrong in big coherent bumps; BPT's image is noisy. Plotted as curves (a flatland "
        "image is 1D), the difference is plain: a VPL's error is shared by all the pixels it lights "
        "(neighbouring pixels' errors are strongly correlated), BPT's errors are independent from "
        "pixel to pixel. Splotches are variance, just correlated, and here they are the glossy "
        "lobe's fault: the connection factor c = f_s G f_s is huge when either end is spiky "
        "(course slides 5 and 11). On the left, the instant radiosity slide: step 1 distributes "
        "the VPLs (set 1 drawn in the scene, each dot's area its power β), which stand for the "
        "light leaving the surfaces (below: its fluence in the plane view, k = 2–3); step 2 "
        "gathers them at the camera rays.",
    "vpl_splotches_corners.png":
        "**Splotches near corners.** The diffuse Cornell box: now the splotches sit where VPLs come "
        "close to the shaded surfaces (the corner of the tall box and the floor, the narrow gap "
        "between the tall box and the green wall), because G = cos cos / r diverges as the VPL "
        "approaches the point. Nothing about the connection edge is importance sampled (slide 10). "
        "Left: the 64 VPLs in the scene, sized by their power, above the fluence they stand for.",
    "vpl_clamping.png":
        "**Clamping trades splotches for bias.** Every VPL's factor c is replaced by min(c, c_max). "
        "Left: the energy lost against the converged reference as a function of c_max (log axis; "
        "'off' = no clamping, which is unbiased), for the image and for each path length, with ±2 "
        "standard errors from independent VPL sets, and one independent clamped render (×) that "
        "lands on the curve. Right: where the clamped image darkens, pixel by pixel: first at the "
        "corner and on (and in the reflections of) the glossy box, then everywhere (slide 6: "
        "clamping \"removes a lot of energy\", darkening surfaces and changing the look of materials).",
    "mis1d.png":
        "**MIS in 1D.** An integrand with a broad bump and a narrow spike, a pdf p_a that matches the "
        "bump (with a thin tail under the spike) and a pdf p_b that matches the spike. A p_a sample "
        "that lands in the spike is an outlier hundreds of times the mean: 99 % of p_a's variance "
        "comes from 0.1 % of its samples. The one-sample combined estimator f / ((p_a + p_b)/2) "
        "(slide 15) and the multi-sample balance and power heuristics divide by a density that is "
        "large wherever either technique is good: variances computed exactly by quadrature and "
        "measured, with the orderings that are guaranteed (balance ≤ one-sample / 2; Veach's bound) "
        "and the one that is only expected (power ≤ balance).",
    "veach_mis.png":
        "**Veach's scene, in 1D.** Four glossy plates (exponents 10⁶ … 10³) reflect four lights of "
        "equal power and increasing size (scene `veach_mis`). Path length 2: BSDF sampling alone (the "
        "camera ray's reflection hits a light, s = 0), light sampling alone (next event, s = 1), and "
        "MIS over just those two with the balance and the power heuristic, at 16 spp, plate by plate "
        "as curves against the reference; then each estimator's per-pixel relative error (MIS "
        "follows the better technique) and the per-pixel weight of BSDF sampling.",
    "veach_mis_grid.png":
        "**Who wins where.** Veach's 4 × 4 picture as a table: for each plate and light, the share of "
        "the MIS image carried by BSDF sampling and the relative error of each estimator. BSDF "
        "sampling wins for sharp plates and large lights (a light sample rarely falls in a narrow "
        "lobe), light sampling for rough plates and small lights (a BSDF sample rarely hits a small "
        "light); MIS is robust across the whole grid.",
    "technique_table.png":
        "**Every technique, every length.** Bidirectional path tracing of the Cornell box: each "
        "technique (s, t) of each path length as its own unweighted estimate, its MIS weight and its "
        "weighted contribution; no single technique is good everywhere, their MIS combination is "
        "(slides 13–17).",
    "all_techniques.png":
        "**All the ways to sample one path.** One length-4 path of the Cornell box, sampled by each "
        "technique s = 0 … 5: light sub-path vertices, camera sub-path vertices and the connection; "
        "each technique importance samples some terms of the measurement contribution and not "
        "others (slide 14).",
    "mis_weights.png":
        "**MIS weights of a path.** How the weights of the techniques change along a family of paths; "
        "a short connection edge gets a low weight in the techniques that connect along it: the "
        "singularity is cancelled (slide 16).",
    "vcm_pool.png":
        "**VCM fixes the pool.** The pool under a point light, seen by a pinhole: bidirectional path "
        "tracing is exactly zero on the caustic pixels (every connection of L S D S E touches a delta "
        "vertex, and neither end can be hit), while VCM — BPT's connections and merging at every "
        "smooth vertex under one MIS — converges there to an independent reference: a round lamp of "
        "radius a and radiance Le has the intensity 2a·Le in every direction, like the point light, "
        "and s = 0 samples its caustic. Below, VCM technique by technique: merging at the bottom "
        "vertex x₂ carries the caustic alone (course: \"nearly there\", vertex connection and merging).",
    "vcm_radius.png":
        "**The radius is a speed-for-accuracy knob.** Merging alone (k = 2) on a floor under a point "
        "light, with a blocker casting a hard shadow; its image is known in closed form. Left: the "
        "squared bias is exact — the closed form blurred by the 1D box of half-width r (the merging "
        "\"area\" of the plane is the length 2r), against the quadrature — and grows with r as the "
        "blur reaches the shadow's edges and the peak; the variance of one iteration, measured, falls "
        "like 1/r (in 3D, 1/r²). Middle: at equal CPU time the error bias² + variance · t / T has a "
        "best radius, which shrinks as the budget T grows (predicted for four budgets from the "
        "measured variance and time per iteration; the circles are renders of one budget, measured "
        "against the exact image). Right: what merging converges to at three radii.",
    "vcm_time.png":
        "**Error against time in the pool with its small lamp.** RMSE over the caustic pixels against "
        "CPU time, each point an independent render whose sample count was set from a timed pilot. "
        "BPT samples the caustic only by s = 0 (a camera path that happens to hit the small lamp); "
        "VCM is several times more accurate at every time shown. Progressive VCM shrinks the radius "
        "by the 2D rule r_{n+1} = r_n (n + α)/(n + 1), so its bias keeps falling, while a fixed "
        "radius converges to a blurred caustic; at these times both are still above that bias, so "
        "they agree. The reference is a long BPT render, whose own variance is subtracted; its "
        "remaining error is the dotted floor, and a point whose error falls below it is left out.",
    "technique_table_vcm.png":
        "**Every technique with merging.** The same table under vertex connection and merging (radius "
        "r = 0.01, N_L = 128 light sub-paths per iteration): under each length k, a row of its k − 1 "
        "merging techniques (merging at x₁ … x_{k−1}, each between the connections s = i and s = i + 1), "
        "each with its own image, its MIS weight and its share. One MIS over all 2k + 1 techniques; "
        "in the diffuse Cornell box merging takes about a quarter to a third of each row, from every "
        "connection alike.",
    "all_techniques_vcm.png":
        "**All the ways to sample one path, merging included.** The same length-4 path: its six "
        "connections and its three merges. Merging at xᵢ makes no edge: the light sub-path ends at "
        "yᵢ, which counts when it lands within r of the camera sub-path's xᵢ along the surface (the "
        "1D kernel's support of length 2r, magnified in the insets); every edge is importance sampled, "
        "and the price is the blur over 2r (a bias ∝ r²). No merging at a specular vertex. Every weight "
        "is a VCM weight from the kernels; they sum to 1.",
    "all_techniques_vcm_pool.png":
        "**No merging at a specular vertex.** The same diagram for a caustic path of the pool "
        "(light → water → bottom → water → eye, k = 4): every connection touches the water, a delta, "
        "and cannot build it (only s = 0, a camera path that hits the small lamp, can); of the merges, "
        "the two at the water cannot either (a light vertex beside a mirror-like vertex arrives from a "
        "direction it never sends on), and merging at the bottom, x₂, carries almost all of the path's "
        "weight: where the caustic comes from under VCM. Every reason is the technique model's.",
    "mis_weights_vcm.png":
        "**MIS weights with merging (slide 16 again).** The long and the short connection edge and the "
        "family of corner paths of the figure above, weighed over the connections and the merges "
        "together: the connection's weight still falls with the edge, and merging keeps its share "
        "along the family (both merges sample the short edge, as s = 1 and s = 3 do), until the "
        "edge is shorter than r and the corner clips the kernel. Below right: the short path as the "
        "radius grows, where merging takes over.",
}


def _module_doc(mod) -> str:
    doc = (mod.__doc__ or "").strip().split("\n\n")[0]
    return " ".join(doc.split())


def _captions(fm: FigureModule, mod=None) -> dict:
    """A module's captions (the shared ones, then its own) and its paragraph."""
    if mod is None:
        mod = _load(fm)[1]
    return {**CAPTIONS, **(getattr(mod, "CAPTIONS", None) or {}),
            "__doc__": (_module_doc(mod) if mod is not None else None) or fm.point}


def _load(fm: FigureModule):
    """The write function of a figure module, or (None, reason) if it is not there."""
    try:
        mod = importlib.import_module(fm.module)
    except ImportError as e:
        return None, None, f"{fm.module} is not available ({e})"
    fn = getattr(mod, fm.function, None)
    if fn is None:
        return None, mod, f"{fm.module} has no {fm.function}()"
    if fm.adapter is not None:
        return (lambda out, quick, seed: fm.adapter(mod, out, quick, seed)), mod, None
    return fn, mod, None


def write_all(out_dir="figures", quick: bool = False, seed: int = 0, progress: bool = True,
              only: list[str] | None = None) -> dict:
    """Run every figure module in order (or those named in ``only``, keeping the earlier
    run's entries for the rest); write ``index.json`` and ``README.md``; return the index.

    The index is {"seed", "quick", "figures": {name: {"title", "files", "data"}},
    "skipped": {name: reason}}; file paths are relative to ``out_dir``.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2 ** 31:
        raise SceneError("--seed", f"seed must be a whole number in 0 … 2^31 − 1, got {seed!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SceneError("--out", f"{str(out)!r} is a file; give a directory")
    modules = FIGURES if only is None else _only(only, out, quick, seed)
    out.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    index = {"seed": int(seed), "quick": bool(quick), "figures": {}, "skipped": {}}
    docs, seconds = {}, {}
    bar = tqdm(modules, desc="figures", unit="module", disable=not progress, file=sys.stderr)
    try:
        for fm in bar:
            bar.set_postfix_str(fm.name)
            fn, mod, why = _load(fm)
            if fn is None:
                print(f"flatland figures: warning: skipping {fm.name!r}: {why}", file=sys.stderr)
                index["skipped"][fm.name] = why
                continue
            start = time.perf_counter()
            result, files = _run_staged(fm, fn, out, quick, seed)
            seconds[fm.name] = time.perf_counter() - start
            index["figures"][fm.name] = {"title": fm.title, "files": files,
                                         "data": jsonable(result.get("data", {}))}
            docs[fm.name] = _captions(fm, mod)
        if only is not None:
            _keep_earlier_entries(index, docs, out, interrupted=False)
    except KeyboardInterrupt:
        _keep_earlier_entries(index, docs, out)
    finally:
        bar.close()
    from ..output import _write_atomically
    text = json.dumps(jsonable(index), indent=1, allow_nan=False) + "\n"
    _write_atomically(out / "index.json", lambda f: f.write(text.encode()))
    readme = gallery(index, docs)
    _write_atomically(out / "README.md", lambda f: f.write(readme.encode()))
    if progress:
        for name, s in seconds.items():
            print(f"  {name:<11} {s:7.1f} s", file=sys.stderr)
        print(f"  {'total':<11} {sum(seconds.values()):7.1f} s   ({'quick' if quick else 'full'}, seed {seed})",
              file=sys.stderr)
    index["seconds"] = seconds
    return index


def _run_staged(fm: FigureModule, fn, out: Path, quick: bool, seed: int):
    """Run one module into ``out/.<name>.partial``, then rename its files into ``out``
    (each rename atomic): an interruption leaves the module's earlier files untouched.
    Returns (result, files relative to ``out``)."""
    stage = out / f".{fm.name}.partial"
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        result = fn(stage, quick=quick, seed=seed)
        if isinstance(result, (list, tuple)):       # a module that returns only its files
            result = {"files": list(result), "data": {}}
        for path in sorted(p for p in stage.rglob("*") if p.is_file()):
            dest = out / path.relative_to(stage)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, dest)
        files = []
        for f in result.get("files", []):
            p = Path(f).absolute()
            try:
                files.append(str(p.relative_to(stage.absolute())))
            except ValueError:
                try:
                    files.append(str(p.resolve().relative_to(out.resolve())))
                except ValueError:
                    files.append(str(p))
        return result, files
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _only(names: list[str], out: Path, quick: bool, seed: int) -> list[FigureModule]:
    """The modules named (``--only``), checked against FIGURES and against the gallery they
    join: its other figures must have been written with the same seed and sample counts."""
    known = {fm.name: fm for fm in FIGURES}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SceneError("--only", f"no figure module {unknown[0]!r}; the modules are "
                                   f"{', '.join(known)}")
    try:
        earlier = json.loads((out / "index.json").read_text())
    except (OSError, ValueError):
        earlier = None
    if earlier is not None and (earlier.get("seed") != seed or bool(earlier.get("quick")) != quick):
        raise SceneError("--only", f"{out / 'index.json'} was written with seed {earlier.get('seed')}"
                                   f"{' and --quick' if earlier.get('quick') else ', full sample counts'}: "
                                   "give the same --seed and --quick, or regenerate every module")
    return [fm for fm in FIGURES if fm.name in names]


def _keep_earlier_entries(index: dict, docs: dict, out: Path, interrupted: bool = True):
    """Keep the earlier run's entries (its files are still in place) for the modules this
    run did not write: after Ctrl-C (the index is then marked interrupted), or with
    ``--only``."""
    if interrupted:
        index["interrupted"] = sorted(index["figures"])
    try:
        earlier = json.loads((out / "index.json").read_text())
    except (OSError, ValueError):
        earlier = {}
    for fm in FIGURES:
        if fm.name in index["figures"] or fm.name in index["skipped"]:
            continue
        entry = (earlier.get("figures") or {}).get(fm.name)
        if entry is not None:
            index["figures"][fm.name] = entry
            docs.setdefault(fm.name, _captions(fm))
        elif interrupted:
            index["skipped"][fm.name] = "interrupted (Ctrl-C) before it was written"


def gallery(index: dict, docs: dict) -> str:
    """The figures' README.md: one section per module, one paragraph per figure."""
    lines = ["# The course figures", "",
             "Written by `flatland figures` "
             f"({'`--quick`, small sample counts' if index['quick'] else 'full sample counts'}, seed "
             f"{index['seed']}); every number behind them is in [`index.json`](index.json). They follow "
             "Křivánek's course *Bidirectional path sampling techniques*; regenerate them with "
             "`flatland figures --out figures/` (a few minutes) or preview with `--quick`.", ""]
    for fm in FIGURES:
        entry = index["figures"].get(fm.name)
        if entry is None:
            if fm.name in index["skipped"]:
                lines += [f"## {fm.title}", "", f"*(not written: {index['skipped'][fm.name]})*", ""]
            continue
        lines += [f"## {fm.title}", ""]
        caps = docs.get(fm.name, {})
        for f in entry["files"]:
            name = Path(f).name
            text = caps.get(name) or caps.get("__doc__") or fm.point
            lines += [f"![{name}]({f})", "", text, ""]
    return "\n".join(lines)


def run_cli(args) -> int:
    """``flatland figures``: the command-line entry point (see flatland/cli.py)."""
    if args.out is None:
        args.out = "figures-quick" if args.quick else "figures"
    names = getattr(args, "only", None)
    only = None if names is None else [n.strip() for n in names.split(",") if n.strip()]
    index = write_all(args.out, quick=args.quick, seed=args.seed, progress=True, only=only)
    if "interrupted" in index:
        done = index["interrupted"]
        print(f"flatland: interrupted; {len(done)} of {len(FIGURES)} figure modules written "
              f"({', '.join(done) or 'none'}), the others as they were; "
              f"{Path(args.out) / 'index.json'} says which", file=sys.stderr)
        return 130
    n = sum(len(v["files"]) for v in index["figures"].values())
    print(f"wrote {n} figures, {Path(args.out) / 'index.json'} and {Path(args.out) / 'README.md'}")
    for name, why in index["skipped"].items():
        print(f"skipped {name}: {why}")
    return 0
