"""``flatland mlt``: outputs, the no-seed-path warning, and bad values refused in one line."""

import re

import numpy as np
import pytest
from PIL import Image

from test_cli import ROOT, run


def caustic_view_toml(tmp_path):
    """pool.toml with a point light for its lamp and a 16° field of view that sees only the
    bottom through the water (tests/test_mlt.py, ``caustic_view``)."""
    text = (ROOT / "flatland/scene/builtin/pool.toml").read_text()
    text = text.replace("fov = 60.0", "fov = 16.0").replace("pixels = 128", "pixels = 16")
    lamp = text[text.index("[[lights]]"):]
    text = text.replace(lamp, '[[lights]]\ntype = "point"\nposition = [0.15, 0.9]\nintensity = 1.0\n')
    path = tmp_path / "caustic_view.toml"
    path.write_text(text)
    return path


def test_mlt_npz_and_png(tmp_path):
    npz = tmp_path / "m.npz"
    r = run("mlt", "furnace", "--length", "3", "--mutations", "400", "--chains", "3",
            "--bootstrap", "300", "--multiplexed", "--pixels", "8", "--seed", "2", "--out", str(npz))
    assert r.returncode == 0, r.stderr
    assert "acceptance" in r.stdout and "time in technique" in r.stdout
    d = np.load(npz)
    assert d["image"].shape == d["image_stderr"].shape == (8,)
    assert d["technique_share"].shape == (5,) and abs(d["technique_share"].sum() - 1) < 1e-12
    assert 0 < float(d["acceptance"]) <= 1 and d["chain_images"].shape == (3, 8)
    png = tmp_path / "m.png"
    r = run("mlt", "furnace", "--length", "2", "--mutations", "200", "--chains", "2",
            "--bootstrap", "200", "--pixels", "8", "--out", str(png), "--quiet")
    assert r.returncode == 0 and r.stdout == "", r.stderr
    assert Image.open(png).width > 600
    d = np.load(tmp_path / "m.npz")
    assert "technique_share" in d.files


def test_no_seed_path_is_a_warning_and_a_zero_image(tmp_path):
    npz = tmp_path / "z.npz"
    r = run("mlt", str(caustic_view_toml(tmp_path)), "--length", "4", "--mutations", "100",
            "--chains", "2", "--bootstrap", "5000", "--out", str(npz))
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if line.startswith("flatland: warning:")]
    assert len(warnings) == 1 and "found a path" in warnings[0] and "zero" in warnings[0]
    d = np.load(npz)
    assert not d["image"].any() and not bool(d["found_path"])


@pytest.mark.parametrize("args, flag", [
    (["--length", "0"], "--length"), (["--mutations", "0"], "--mutations"),
    (["--chains", "1"], "--chains"), (["--large-step", "1.5"], "--large-step"),
    (["--large-step", "nan"], "--large-step"), (["--seed", "-3"], "--seed"),
    (["--bootstrap", "0"], "--bootstrap"), (["--out", "x.txt"], "--out"),
])
def test_bad_values_are_refused_in_one_line(tmp_path, args, flag):
    base = {"--length": "3", "--mutations": "10", "--out": str(tmp_path / "o.npz")}
    for a, v in zip(args[::2], args[1::2]):
        base[a] = v
    argv = ["mlt", "furnace"] + [x for kv in base.items() for x in kv]
    r = run(*argv)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"flatland: error: {flag}"), r.stderr
    assert "compiling" not in r.stderr and not (tmp_path / "o.npz").exists()
    assert re.search(r"Traceback", r.stderr) is None
