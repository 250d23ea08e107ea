"""The lessons as notebooks: ``flatland lessons --out DIR`` writes ``.ipynb`` files.

The lessons are jupytext percent-format scripts (``lessons/NN_name.py``, their solutions
in ``lessons/solutions/``): one text file is both the script and the notebook, and
diffs stay readable.  :func:`write_notebooks` converts them with jupytext.

Where the sources are found (:func:`lesson_sources`):

1. in a checkout (``pip install -e .``, or flatland run from the repository): the
   ``lessons/`` folder beside the ``flatland`` package;
2. in a plain install (``pip install .`` or a wheel): the copy the wheel installs
   under ``<prefix>/share/flatland/lessons`` (``[tool.setuptools.data-files]`` in
   pyproject.toml), the lessons as they were when flatland was built.

The repository's ``lessons/`` stays the one place the lessons live; a wheel carries a
copy of it as data, not as a Python package (``import lessons`` would be a name
clash waiting to happen, and the lessons are not a library).

Existing notebooks are never overwritten unless asked (``force``): a student's
notebook holds their answers.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

from ..errors import SceneError

#: the folder, relative to an installation prefix, that a wheel installs the lessons to
SHARE = Path("share") / "flatland" / "lessons"


def lesson_sources() -> Path:
    """The folder holding the lessons' ``.py`` sources (see the module docstring)."""
    checkout = Path(__file__).resolve().parents[2] / "lessons"
    candidates = [checkout]
    for prefix in dict.fromkeys([sys.prefix, sysconfig.get_path("data"), sys.base_prefix]):
        candidates.append(Path(prefix) / SHARE)
    for folder in candidates:
        if sorted(folder.glob("[0-9][0-9]_*.py")):
            return folder
    raise SceneError("lessons", "the lesson sources are not installed (looked in "
                     + ", ".join(str(c) for c in candidates)
                     + "): run from a checkout of flatland, or reinstall it")


def write_notebooks(out, solutions: bool = False, force: bool = False,
                    source: Path | None = None) -> list[Path]:
    """Write every lesson (and with ``solutions`` every solution, in ``out/solutions``) as
    ``.ipynb``; returns the files written.  Refuses, before writing anything, to
    overwrite an existing notebook unless ``force``."""
    try:
        import jupytext
    except ImportError:
        raise SceneError("lessons", "converting the lessons needs jupytext: "
                         "pip install \"flatland[notebook]\"") from None
    src = Path(source) if source is not None else lesson_sources()
    out = Path(out)
    jobs = [(p, out / (p.stem + ".ipynb")) for p in sorted(src.glob("[0-9][0-9]_*.py"))]
    if solutions:
        jobs += [(p, out / "solutions" / (p.stem + ".ipynb"))
                 for p in sorted((src / "solutions").glob("[0-9][0-9]_*.py"))]
    if out.exists() and not out.is_dir():
        raise SceneError("--out", f"{str(out)!r} is a file, not a directory")
    clash = [str(t) for _, t in jobs if t.exists()]
    if clash and not force:
        raise SceneError("--out", f"{clash[0]} exists (it may hold your answers): "
                         "choose another folder, or add --force to overwrite")
    written = []
    for path, target in jobs:
        nb = jupytext.read(path)
        nb.metadata.setdefault("kernelspec", {"display_name": "Python 3", "language": "python",
                                              "name": "python3"})
        target.parent.mkdir(parents=True, exist_ok=True)
        jupytext.write(nb, target)
        written.append(target)
    return written
