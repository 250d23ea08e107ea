"""Ctrl-C during ``flatland figures``: finished modules stay written and indexed, the
interrupted one leaves nothing half-written, earlier figures stay, exit status 130."""

import json
from types import SimpleNamespace

from flatland.figures import gallery


def _module(name, write):
    return gallery.FigureModule(name, "json", "dumps", f"title {name}", f"point {name}",
                                adapter=lambda mod, out, quick, seed: write(out))


def _writes(name, text):
    def write(out):
        p = out / f"{name}.png"
        p.write_text(text)
        return {"files": [str(p)], "data": {"n": 1}}
    return write


def _interrupts(name):
    def write(out):
        (out / f"{name}.png").write_text("half")
        raise KeyboardInterrupt
    return write


def test_ctrl_c_keeps_finished_modules_and_earlier_figures(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(gallery, "FIGURES", [_module("a", _writes("a", "old a")),
                                             _module("b", _writes("b", "old b")),
                                             _module("c", _writes("c", "old c"))])
    gallery.write_all(tmp_path, progress=False)                     # an earlier full run
    monkeypatch.setattr(gallery, "FIGURES", [_module("a", _writes("a", "new a")),
                                             _module("b", _interrupts("b")),
                                             _module("c", _writes("c", "new c"))])
    args = SimpleNamespace(out=str(tmp_path), quick=False, seed=0)
    assert gallery.run_cli(args) == 130
    err = capsys.readouterr().err
    assert "interrupted; 1 of 3 figure modules written (a)" in err
    assert (tmp_path / "a.png").read_text() == "new a"
    assert (tmp_path / "b.png").read_text() == "old b"              # not the half-written one
    assert (tmp_path / "c.png").read_text() == "old c"
    assert not list(tmp_path.glob(".*.partial"))
    index = json.loads((tmp_path / "index.json").read_text())
    assert index["interrupted"] == ["a"]
    assert sorted(index["figures"]) == ["a", "b", "c"] and index["figures"]["b"]["files"] == ["b.png"]
    assert "b.png" in (tmp_path / "README.md").read_text()


def test_ctrl_c_on_a_first_run_lists_the_missing_modules(tmp_path, monkeypatch):
    monkeypatch.setattr(gallery, "FIGURES", [_module("a", _writes("a", "a")),
                                             _module("b", _interrupts("b"))])
    index = gallery.write_all(tmp_path, progress=False)
    assert index["interrupted"] == ["a"] and "b" in index["skipped"]
    assert not (tmp_path / "b.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "a.png", "index.json"]


def test_only_rewrites_the_named_modules_and_keeps_the_others(tmp_path, monkeypatch):
    monkeypatch.setattr(gallery, "FIGURES", [_module("a", _writes("a", "old a")),
                                             _module("b", _writes("b", "old b"))])
    gallery.write_all(tmp_path, progress=False)
    monkeypatch.setattr(gallery, "FIGURES", [_module("a", _writes("a", "new a")),
                                             _module("b", _writes("b", "new b"))])
    args = SimpleNamespace(out=str(tmp_path), quick=False, seed=0, only="b")
    assert gallery.run_cli(args) == 0
    assert (tmp_path / "a.png").read_text() == "old a"
    assert (tmp_path / "b.png").read_text() == "new b"
    index = json.loads((tmp_path / "index.json").read_text())
    assert sorted(index["figures"]) == ["a", "b"] and "interrupted" not in index
    readme = (tmp_path / "README.md").read_text()
    assert "a.png" in readme and "b.png" in readme


def test_only_refuses_an_unknown_module_and_a_gallery_of_other_settings(tmp_path, monkeypatch):
    import pytest
    from flatland.errors import SceneError
    monkeypatch.setattr(gallery, "FIGURES", [_module("a", _writes("a", "a"))])
    gallery.write_all(tmp_path, progress=False, seed=3)
    with pytest.raises(SceneError, match="no figure module 'z'"):
        gallery.write_all(tmp_path, progress=False, seed=3, only=["z"])
    with pytest.raises(SceneError, match="seed 3"):
        gallery.write_all(tmp_path, progress=False, seed=0, only=["a"])
    assert (tmp_path / "a.png").read_text() == "a"
