"""The ``flatland`` command.

    flatland render SCENE --length K --spp N --seed S --out FILE [--quiet]
    flatland scenes                      # list the built-in scenes

SCENE is a ``.toml`` file or the name of a built-in scene.  Bad input ends in one
line naming the place and the problem, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

from .errors import SceneError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flatland", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("render", help="render every technique of one path length")
    r.add_argument("scene", help="a .toml scene file or a built-in scene name")
    r.add_argument("--length", "-k", type=int, default=3, help="path length k (edges), default 3")
    r.add_argument("--spp", type=int, default=64, help="samples per pixel, default 64")
    r.add_argument("--seed", type=int, default=0, help="random seed, default 0")
    r.add_argument("--pixels", type=int, default=None, help="override the camera's pixel count")
    r.add_argument("--out", "-o", default=None, help="output file: .png (strips) or .npz (arrays)")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")

    sub.add_parser("scenes", help="list the built-in scenes")
    return p


def _render(args) -> int:
    from . import load_scene
    from .output import save_result
    from .render import render_techniques

    if args.out and not args.out.endswith((".png", ".npz")):
        raise SceneError("--out", f"unknown output type {args.out!r}: use a .png or .npz file")
    scene = load_scene(args.scene)
    if args.pixels is not None:
        scene = scene.with_camera(pixels=args.pixels)
    result = render_techniques(scene, length=args.length, spp=args.spp, seed=args.seed,
                               progress=not args.quiet)
    if args.out:
        save_result(result, args.out)
    if not args.quiet:
        print(f"{scene.name}: length {result.length}, {result.spp} spp, seed {result.seed}, "
              f"{result.seconds:.2f} s")
        for i, s in enumerate(result.s):
            u = result.unweighted[i]
            err = (result.unweighted_stderr[i] ** 2).sum() ** 0.5 / len(u)
            tag = "" if result.can_sample[i] else "   (cannot sample)"
            print(f"  s={s:2d} t={result.t[i]:2d}  mean pixel {u.mean():.6g} ± {err:.2g}{tag}")
        if args.out:
            print(f"wrote {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "render":
            return _render(args)
        if args.command == "scenes":
            from . import builtin_names
            print("\n".join(builtin_names()))
            return 0
    except SceneError as e:
        print(f"flatland: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"flatland: error: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
