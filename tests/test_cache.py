"""The kernel cache's directories: marked in use, and only stale, unheld ones pruned."""

import os
import subprocess
import sys
import time

from flatland import cache

DAY = 86400.0


def old(path, days):
    t = time.time() - days * DAY
    os.utime(path, (t, t))


def make(root, name, days, lock=True):
    d = root / f"{cache.PREFIX}{name}"
    (d / "kernels").mkdir(parents=True)
    (d / "kernels" / "render.render_chunks-1.py311.nbi").write_bytes(b"x")
    old(d / "kernels" / "render.render_chunks-1.py311.nbi", days)
    if lock:
        (d / cache.LOCK).touch()
        old(d / cache.LOCK, days)
    return d


def test_only_stale_directories_no_process_holds_are_pruned(tmp_path):
    keep = make(tmp_path, "current", 30)
    stale = make(tmp_path, "stale", 30)
    recent = make(tmp_path, "recent", 1)
    legacy_stale = make(tmp_path, "legacy", 30, lock=False)      # an older flatland's, no lock
    legacy_recent = make(tmp_path, "legacy2", 1, lock=False)
    held = make(tmp_path, "held", 30)
    other = tmp_path / "not-ours"
    other.mkdir()
    old(other, 30)
    assert cache.use(held) is False            # this process now holds it (shared lock)
    old(held / cache.LOCK, 30)                 # ... even though its last use looks old
    removed = cache.prune(tmp_path, keep=keep)
    assert sorted(p.name for p in removed) == sorted([stale.name, legacy_stale.name])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [keep.name, recent.name, legacy_recent.name, held.name, "not-ours"])


def test_a_directory_held_by_another_process_is_kept(tmp_path):
    d = make(tmp_path, "busy", 30)
    code = ("import fcntl, sys, time; f = open(sys.argv[1], 'a+b'); "
            "fcntl.flock(f, fcntl.LOCK_SH); print('held', flush=True); time.sleep(60)")
    child = subprocess.Popen([sys.executable, "-c", code, str(d / cache.LOCK)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "held"
        old(d / cache.LOCK, 30)
        assert cache.prune(tmp_path, keep=tmp_path / "none") == []
        assert d.exists()
    finally:
        child.kill()
        child.wait()
    assert cache.prune(tmp_path, keep=tmp_path / "none") == [d]
    assert not d.exists()


def test_use_marks_the_directory_and_says_whether_it_is_new(tmp_path):
    d = tmp_path / f"{cache.PREFIX}x"
    assert cache.use(d) is True
    assert (d / cache.LOCK).exists()
    assert time.time() - cache.last_used(d) < 60
    assert cache.use(d) is False


def test_the_compile_estimate_round_trips(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert cache.compile_estimate() == (None, None)
    cache.record_compile(17.34, 58)
    assert cache.compile_estimate() == (17.3, 58)
