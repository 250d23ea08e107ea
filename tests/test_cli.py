"""The command line as a newcomer uses it: renders, outputs, and clear errors."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image


ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=None, **environ):
    # the source tree first on the path, so the test exercises this checkout, installed or not
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           **environ}
    return subprocess.run([sys.executable, "-m", "flatland.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600, env=env)


def test_render_png_and_npz(tmp_path):
    png = tmp_path / "f.png"
    r = run("render", "furnace", "--length", "3", "--spp", "16", "--out", str(png))
    assert r.returncode == 0, r.stderr
    img = Image.open(png)
    assert img.width > 600 and img.height > 150
    npz = tmp_path / "f.npz"
    r = run("render", "furnace", "--length", "3", "--spp", "16", "--seed", "5", "--out", str(npz), "--quiet")
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    data = np.load(npz)
    assert list(data["s"]) == [0, 1, 2, 3, 4]
    assert data["unweighted"].shape == (5, data["unweighted"].shape[1])
    assert data["unweighted_stderr"].shape == data["unweighted"].shape
    assert data["can_sample"].dtype == bool and list(data["can_sample"]) == [True, True, True, True, False]
    assert np.isfinite(data["unweighted"]).all()
    for key in ("weighted", "weighted_stderr"):
        assert data[key].shape == data["unweighted"].shape
    assert data["image"].shape == data["image_stderr"].shape == data["unweighted"].shape[1:]
    assert np.allclose(data["weighted"].sum(axis=0), data["image"], rtol=1e-12)


def test_mis_option_and_bpt(tmp_path):
    r = run("render", "cornell", "--length", "2", "--spp", "4", "--mis", "power", "--beta", "3",
            "--out", str(tmp_path / "c.npz"), "--quiet")
    assert r.returncode == 0, r.stderr
    assert str(np.load(tmp_path / "c.npz")["mis"]) == "power"
    r = run("bpt", "cornell", "--max-length", "3", "--spp", "4", "--out", str(tmp_path / "b.png"))
    assert r.returncode == 0, r.stderr
    assert "all" in r.stdout and (tmp_path / "b.png").exists()
    r = run("bpt", "furnace", "--max-length", "2", "--spp", "4", "--compare")
    assert r.returncode == 0 and "independent" in r.stdout and "reuse" in r.stdout
    r = run("render", "cornell", "--mis", "median")
    assert r.returncode == 2 and "median" in r.stderr


def _bad_scene(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


GOOD = """
[camera]
position = [0.0, 0.0]
look_at = [0.0, 1.0]
pixels = 8
[materials.wall]
type = "diffuse"
albedo = 0.5
[[shapes]]
points = [[-1.0, 1.0], [1.0, 1.0]]
material = "wall"
[[lights]]
type = "point"
position = [0.0, 0.5]
intensity = 1.0
"""


@pytest.mark.parametrize("change,expect", [
    (("pixels = 8", "pixels = 0"), "pixels"),
    (("position = [0.0, 0.0]\n", ""), "position"),
    (('material = "wall"', 'material = "wal"'), "wal"),
    (("[[-1.0, 1.0], [1.0, 1.0]]", "[[1.0, 1.0], [1.0, 1.0]]"), "zero-length"),
    (("[[-1.0, 1.0], [1.0, 1.0]]", "[[-1.0, nan], [1.0, 1.0]]"), "finite"),
    (('type = "diffuse"', 'type = "velvet"'), "velvet"),
    (("albedo = 0.5", "albedo = 1.5"), "albedo"),
])
def test_bad_input_is_one_clear_line(tmp_path, change, expect):
    p = _bad_scene(tmp_path, GOOD.replace(*change))
    r = run("render", str(p), "--length", "2", "--spp", "1")
    assert r.returncode == 2
    assert expect in r.stderr
    assert "Traceback" not in r.stderr and "numba" not in r.stderr.lower()
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("args,expect", [
    (("--length", "0"), "--length"), (("--spp", "0"), "--spp"), (("--out", "x.jpg"), ".jpg"),
    (("--out", "/proc/x.png"), "cannot write"), (("--out", "."), "directory"),
    (("--out", "README.md/x.png"), "not a directory")])
def test_bad_settings(tmp_path, args, expect):
    (tmp_path / "README.md").write_text("a file\n")
    r = run("render", "furnace", "--spp", "1", *args, cwd=tmp_path)
    assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_output_suffix_in_capitals(tmp_path):
    for name in ("X.PNG", "X.NPZ"):
        r = run("render", "furnace", "--length", "2", "--spp", "1", "--out", str(tmp_path / name),
                "--quiet")
        assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X.NPZ", "X.PNG"]
    assert np.load(tmp_path / "X.NPZ")["unweighted"].shape[0] == 4


@pytest.mark.parametrize("args,expect", [
    (("--compare", "--out", "x.png"), "--compare"), (("--compare", "--independent"), "--independent")])
def test_bpt_refuses_options_that_would_do_nothing(tmp_path, args, expect):
    r = run("bpt", "furnace", "--spp", "1", "--max-length", "2", *args, cwd=tmp_path)
    assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr
    assert not list(tmp_path.iterdir())


def test_unknown_scene_lists_builtins():
    r = run("render", "no_such_scene")
    assert r.returncode == 2 and "cornell" in r.stderr


@pytest.mark.parametrize("quick,expect", [(True, "figures-quick"), (False, "figures")])
def test_a_quick_gallery_never_overwrites_the_committed_one(monkeypatch, quick, expect):
    from flatland.cli import _parser
    from flatland.figures import gallery
    seen = {}

    def write_all(out, quick, seed, progress, only=None):
        seen["out"] = out
        return {"figures": {}, "skipped": {}}

    monkeypatch.setattr(gallery, "write_all", write_all)
    args = _parser().parse_args(["figures"] + (["--quick"] if quick else []))
    assert gallery.run_cli(args) == 0 and seen["out"] == expect


def test_errors_name_the_flag_on_the_command_line_and_the_parameter_in_python(tmp_path):
    from flatland import SceneError, load_scene, render_techniques
    from flatland.integrators.bpt import render_bpt
    with pytest.raises(SceneError) as e:
        render_techniques(load_scene("furnace"), length=0)
    assert e.value.where == "length" and "--" not in str(e.value)
    with pytest.raises(SceneError) as e:
        render_bpt(load_scene("furnace"), 1, 0)
    assert e.value.where == "max_length"
    for args, flag in ((("bpt", "furnace", "--max-length", "0"), "--max-length: "),
                       (("bpt", "furnace", "--min-length", "3", "--max-length", "2"), "--min-length: "),
                       (("inspect", "furnace", "--pixel", "500", "--screenshot", str(tmp_path / "x.png")),
                        "--pixel: must be"),
                       (("inspect", "furnace", "--technique", "9", "--screenshot", str(tmp_path / "x.png")),
                        "--technique: must be")):
        r = run(*args)
        assert r.returncode == 2 and r.stderr.startswith(f"flatland: error: {flag}"), r.stderr


def test_same_settings_same_png_bytes_and_no_partial_files(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    for out in (a, b):
        r = run("render", "cornell", "--length", "3", "--spp", "4", "--pixels", "32", "--out", str(out),
                "--quiet")
        assert r.returncode == 0, r.stderr
    assert a.read_bytes() == b.read_bytes()
    umask = os.umask(0)
    os.umask(umask)
    assert (a.stat().st_mode & 0o777) == 0o666 & ~umask   # as a plain open() would make it
    r = run("bpt", "cornell", "--max-length", "3", "--spp", "4", "--pixels", "32", "--out",
            str(tmp_path / "c.png"), "--quiet")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png", "c.png"]


@pytest.mark.slow
def test_the_first_run_says_that_it_compiles(tmp_path):
    """With an empty kernel cache (a first run: some 15 s of compiling), one line says so."""
    cache = str(tmp_path / "cache")
    first = run("render", "furnace", "--length", "2", "--spp", "1", NUMBA_CACHE_DIR=cache)
    assert first.returncode == 0, first.stderr
    assert "compiling the kernels once (about" in first.stderr
    assert re.search(r"compiled \d+ kernels in \d+ s", first.stderr), first.stderr
    seconds, kernels = (tmp_path / "cache" / "last-compile-seconds").read_text().split()
    assert float(seconds) > 0 and int(kernels) > 10
    again = run("render", "furnace", "--length", "2", "--spp", "1", NUMBA_CACHE_DIR=cache)
    assert again.returncode == 0 and "compiling" not in again.stderr
    quiet = run("render", "furnace", "--length", "2", "--spp", "1", "--quiet",
                NUMBA_CACHE_DIR=str(tmp_path / "other"))
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == ""


def test_ctrl_c_keeps_what_was_finished(tmp_path):
    """SIGINT during a long render: the npz holds the finished passes, says how many
    samples are behind them, and the command exits with 130 and one line."""
    import re
    import signal
    import threading
    import time
    out = tmp_path / "part.npz"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    # `python -m flatland.cli …` with SIGINT handled as from a terminal: a shell's
    # background job (pytest … &) ignores SIGINT, and an ignored signal stays ignored
    # across exec (a preexec_fn would reset it, but is unsafe with threads about)
    as_from_a_terminal = ("import runpy, signal, sys; "
                          "signal.signal(signal.SIGINT, signal.default_int_handler); "
                          "sys.argv[0] = 'flatland'; runpy.run_module('flatland.cli', run_name='__main__')")
    p = subprocess.Popen([sys.executable, "-c", as_from_a_terminal, "render", "cornell", "--length", "4",
                          "--spp", "5000000", "--pixels", "16", "--out", str(out)],
                         stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)
    seen, done = [], threading.Event()

    def read():   # the progress bar: interrupt once it shows finished samples
        while True:
            c = p.stderr.read(1)
            if not c:
                return
            seen.append(c)
            if re.search(r"\| *[1-9][0-9]*/5000000", "".join(seen[-200:])):
                done.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert done.wait(240), "".join(seen)[-2000:]
    t_signal = time.perf_counter()
    p.send_signal(signal.SIGINT)
    rc = p.wait(timeout=120)
    reader.join(timeout=10)
    assert rc == 130, (f"exit {rc} {time.perf_counter() - t_signal:.1f} s after SIGINT; "
                       f"stderr: {''.join(seen)[-1500:]!r}")
    last = "".join(seen).strip().splitlines()[-1]
    assert last.startswith("flatland: interrupted after ") and str(out) in last
    data = np.load(out)
    spp = int(data["spp"])
    assert data["interrupted"] and 0 < spp < 5_000_000
    assert list(data["samples"]) == [spp] * 4 + [16 * spp] * 2
    assert np.isfinite(data["image"]).all() and data["image"].mean() > 0


def test_render_and_bpt_to_a_target_and_a_budget(tmp_path):
    """--until reaches its target and records the spp; --seconds with an --spp cap;
    bad values are one line naming the flag."""
    npz = tmp_path / "u.npz"
    r = run("render", "cornell", "--length", "2", "--until", "5%", "--out", str(npz))
    assert r.returncode == 0, r.stderr
    assert "stopped by relative error ≤ 5%" in r.stdout
    data = np.load(npz)
    assert str(data["stopped_by"]) == "until" and int(data["spp"]) >= 1
    P = data["image"].shape[0]
    assert np.sqrt(np.mean(data["image_stderr"] ** 2)) / data["image"].mean() <= 0.05
    assert list(data["samples"]) == [int(data["spp"])] * 2 + [P * int(data["spp"])] * 2
    npz = tmp_path / "s.npz"
    r = run("bpt", "furnace", "--max-length", "3", "--seconds", "30", "--spp", "7", "--out", str(npz),
            "--quiet")
    assert r.returncode == 0, r.stderr
    data = np.load(npz)
    assert int(data["spp"]) == 7 and str(data["stopped_by"]) == "spp" and not data["interrupted"]
    for args, flag in ((("--until", "x"), "--until"), (("--until", "0%"), "--until"),
                       (("--seconds", "-1"), "--seconds")):
        r = run("render", "furnace", *args)
        assert r.returncode == 2 and flag in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    r = run("bpt", "furnace", "--compare", "--seconds", "1")
    assert r.returncode == 2 and "--compare" in r.stderr
