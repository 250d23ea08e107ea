"""The lessons as notebooks: ``flatland lessons --out DIR``, and every solution executed
as a notebook (nbclient, a real kernel), not only as a script.

The conversion test is quick; executing the six solutions takes a few minutes on two
cores, so it is marked slow (CI runs it after the README's test command).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flatland.errors import SceneError

ROOT = Path(__file__).resolve().parents[1]
LESSONS = sorted((ROOT / "lessons").glob("0*.py"))


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
            "MPLBACKEND": "Agg"}


@pytest.mark.slow     # a subprocess converting every lesson: CI's slow suite runs it
def test_flatland_lessons_writes_every_lesson_as_a_notebook(tmp_path):
    jupytext = pytest.importorskip("jupytext", reason="jupytext is not installed (the [notebook] extra)")
    out = tmp_path / "nb"
    r = subprocess.run([sys.executable, "-m", "flatland.cli", "lessons", "--out", str(out),
                        "--solutions"], capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"wrote {2 * len(LESSONS)} notebooks" in r.stdout
    for src in LESSONS:
        for folder, source in ((out, src), (out / "solutions", src.parent / "solutions" / src.name)):
            nb = json.loads((folder / (src.stem + ".ipynb")).read_text())
            want = jupytext.read(source)
            assert [c["source"] if isinstance(c["source"], str) else "".join(c["source"])
                    for c in nb["cells"]] == [c.source for c in want.cells]
            assert nb["metadata"]["kernelspec"]["name"] == "python3"
    # a student's notebook is never overwritten without --force
    (out / "01_path_integral.ipynb").write_text("{}")
    r = subprocess.run([sys.executable, "-m", "flatland.cli", "lessons", "--out", str(out)],
                       capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 2 and "--force" in r.stderr and r.stderr.count("\n") == 1
    assert (out / "01_path_integral.ipynb").read_text() == "{}"
    r = subprocess.run([sys.executable, "-m", "flatland.cli", "lessons", "--out", str(out), "--force"],
                       capture_output=True, text=True, env=_env(), timeout=300)
    assert r.returncode == 0 and (out / "01_path_integral.ipynb").read_text() != "{}"


def test_lesson_sources_of_a_plain_install(tmp_path, monkeypatch):
    """Without a checkout beside the package, the copy a wheel installs under
    <prefix>/share/flatland/lessons is used; with neither, one line says so."""
    from flatland.lessons import notebooks
    share = tmp_path / "prefix" / notebooks.SHARE
    (share / "solutions").mkdir(parents=True)
    (share / "01_x.py").write_text("# %%\nx = 1\n")
    monkeypatch.setattr(notebooks, "__file__", str(tmp_path / "site" / "flatland" / "lessons" / "n.py"))
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "prefix"))
    assert notebooks.lesson_sources() == share
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "nowhere"))
    monkeypatch.setattr(notebooks.sysconfig, "get_path", lambda name: str(tmp_path / "nowhere"))
    monkeypatch.setattr(sys, "base_prefix", str(tmp_path / "nowhere"))
    with pytest.raises(SceneError, match="not installed"):
        notebooks.lesson_sources()


def test_pyproject_ships_the_lessons_in_a_wheel():
    import tomllib
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    data = cfg["tool"]["setuptools"]["data-files"]
    from flatland.lessons.notebooks import SHARE
    assert str(SHARE) in data and str(SHARE / "solutions") in data
    from glob import glob
    assert sorted(Path(p).name for pat in data[str(SHARE)] for p in glob(str(ROOT / pat))
                  if p.endswith(".py")) == [p.name for p in LESSONS]
    extras = cfg["project"]["optional-dependencies"]["notebook"]
    for need in ("jupyterlab", "ipympl", "jupytext", "nbclient", "ipykernel"):
        assert any(e.startswith(need) for e in extras), need


@pytest.mark.slow
@pytest.mark.parametrize("name", [p.name for p in LESSONS])
def test_solution_runs_as_a_notebook(tmp_path, name):
    jupytext = pytest.importorskip("jupytext", reason="jupytext is not installed (the [notebook] extra)")
    nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed (the [notebook] extra)")
    pytest.importorskip("ipykernel", reason="ipykernel is not installed (the [notebook] extra)")
    nb = jupytext.read(ROOT / "lessons" / "solutions" / name)
    env = {k: v for k, v in _env().items() if k != "MPLBACKEND"}   # the kernel's own: inline
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    old = dict(os.environ)
    os.environ.update(env)
    os.environ.pop("MPLBACKEND", None)
    try:
        client.execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.get("execution_count") for c in code)
    errors = [o for c in code for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors, errors[:1]
    text = "".join(o.get("text", "") for c in code for o in c.get("outputs", [])
                   if o.get("output_type") == "stream")
    assert "✓" in text            # the checks ran and passed
