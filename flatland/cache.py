"""The on-disk cache of compiled kernels: where it is, who uses it, and pruning old ones.

numba caches every kernel (``cache=True``).  flatland keys the whole cache by a hash of
the kernel sources (``kernels/__init__.py``): it lives in ``ROOT/flatland-<hash>``, with
ROOT = ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/flatland``, else ``~/.cache/flatland``.
Set ``NUMBA_CACHE_DIR`` to a directory of your own for a private cache (a benchmark of
the first-ever run does, so as not to disturb anyone else's).

Each edit of a kernel, and each new version of flatland, starts a new directory, and the
old ones (5–90 MB each) would pile up.  So:

* **In use.**  A process that loads the kernels holds a *shared* ``flock`` on
  ``<dir>/in-use.lock`` for as long as it runs, and touches that file (its mtime is the
  directory's last use).
* **Pruning.**  When a process starts a new directory (it is about to compile), it
  removes the others that were last used more than :data:`STALE_DAYS` ago and that no
  running process holds: it takes an *exclusive*, non-blocking lock on their
  ``in-use.lock`` (which fails while any process holds the shared one), renames the
  directory while holding it, then deletes it.  A process that starts to use a
  directory just then finds it gone and compiles again: slower, never wrong, since a
  directory only ever holds kernels compiled from the sources its name hashes.
  Directories written by a flatland from before this lock are judged by their newest
  file.  A process of such a version that is still running has read every kernel it
  has called already; at worst, its next new kernel compiles again.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

#: a cache directory unused for this long, and held by no running process, is removed
STALE_DAYS = 7.0

LOCK = "in-use.lock"
PREFIX = "flatland-"

_held = []          # the open lock files of this process (kept open: the locks last)


def cache_root() -> Path:
    root = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "flatland")
    return Path(root)


def use(directory: Path) -> bool:
    """Mark ``directory`` in use by this process (created if missing); True if it is new.

    Best effort: a cache that cannot be written (read-only home, no flock) is still used
    by numba as far as it can, and never pruned by this process.
    """
    new = not directory.exists()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        f = open(directory / LOCK, "a+b")
    except OSError:
        return new
    try:
        import fcntl
        fcntl.flock(f, fcntl.LOCK_SH)
        os.utime(f.fileno())
    except (OSError, ImportError):
        pass
    _held.append(f)
    return new


def last_used(directory: Path, lock: bool = True) -> float:
    """The mtime of the directory's lock file, or (an older flatland's, or ``lock`` False)
    of its newest file."""
    if lock:
        try:
            return (directory / LOCK).stat().st_mtime
        except OSError:
            pass
    newest = 0.0
    for p in directory.rglob("*"):
        try:
            if p.is_file() and p.name != LOCK:
                newest = max(newest, p.stat().st_mtime)
        except OSError:
            pass
    return newest


def prune(root: Path, keep: Path, stale_days: float = STALE_DAYS, now: float | None = None) -> list[Path]:
    """Remove the cache directories under ``root`` other than ``keep`` that were last used
    more than ``stale_days`` ago and that no running process holds.  Returns those removed."""
    try:
        import fcntl
    except ImportError:           # no flock (not POSIX): never prune, the user may delete by hand
        return []
    now = time.time() if now is None else now
    removed = []
    try:
        candidates = [p for p in root.iterdir()
                      if p.is_dir() and p.name.startswith(PREFIX) and p != keep]
    except OSError:
        return removed
    for d in candidates:
        legacy = not (d / LOCK).exists()
        if now - last_used(d) < stale_days * 86400:
            continue
        try:
            f = open(d / LOCK, "a+b")
        except OSError:
            continue
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:               # a running process holds it
            f.close()
            continue
        try:
            # judged again under the lock: a process may have touched it since
            if now - last_used(d, lock=not legacy) >= stale_days * 86400:
                doomed = d.with_name(f".{d.name}.removing-{os.getpid()}")
                d.rename(doomed)
                removed.append(d)
            else:
                doomed = None
        except OSError:
            doomed = None
        finally:
            f.close()
        if doomed is not None:
            shutil.rmtree(doomed, ignore_errors=True)
    return removed


# ------------------------------------------------------------- compile time, measured

ESTIMATE = "last-compile-seconds"


def compile_estimate() -> tuple[float | None, int | None]:
    """(seconds, kernels) of the last first-run compile on this machine, or (None, None)."""
    try:
        seconds, kernels = (cache_root() / ESTIMATE).read_text().split()[:2]
        return float(seconds), int(kernels)
    except (OSError, ValueError):
        return None, None


def record_compile(seconds: float, kernels: int) -> None:
    """Remember how long a first-run compile took (for the next one's estimate)."""
    try:
        root = cache_root()
        root.mkdir(parents=True, exist_ok=True)
        tmp = root / f".{ESTIMATE}.{os.getpid()}"
        tmp.write_text(f"{seconds:.1f} {kernels}\n")
        tmp.replace(root / ESTIMATE)
    except OSError:
        pass
