"""pde-search: search-and-rescue drone path planner (the planner core; see the README).

Numba's on-disk cache (``cache=True``) is invalidated only when the file of a compiled
function changes, not when a function it calls (and compiled into itself) changes in another
file: after a partial update, a kernel could run stale machine code. So, unless
``NUMBA_CACHE_DIR`` is set, the cache lives in a directory named after a hash of this
package's numba sources (the files that mention numba; editing another file keeps the
cache): ``pde_search/__pycache__/numba-<hash>`` (or ``~/.cache/pde-search/`` when
the package directory is read-only). Directories of other source versions are removed
once they are an hour old. ``NUMBA_CACHE_DIR`` is process-wide: other packages' numba
caches then go there too.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

#: the package version (pyproject.toml; tests/test_package.py checks they agree): the GeoJSON
#: writer names it without importlib.metadata's scan of site-packages (~30 ms per command)
__version__ = "0.1.0"

#: a cache directory of another source version is removed when untouched for this long (s)
STALE_CACHE_S = 3600.0


def _sources(root: Path):
    """The .py files under root, as ``root.rglob("*.py")`` finds them, without walking the ``__pycache__``
    folders (no sources there, but numba's cache: hundreds of files, ~3 ms of every command)."""
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = [d for d in subfolders if d != "__pycache__"]
        yield from (Path(folder, f) for f in files if f.endswith(".py"))


def _numba_cache_dir(root: Path | None = None) -> str:
    """``<root>/__pycache__/numba-<hash of the .py files under root that mention numba>``
    (root: this package)."""
    root = Path(__file__).resolve().parent if root is None else root
    digest = hashlib.sha1()
    for path in sorted(_sources(root)):
        text = path.read_bytes()
        if b"numba" in text and path.name != "__init__.py":
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(text)
    name = f"numba-{digest.hexdigest()[:12]}"
    base = root / "__pycache__"
    if not os.access(base if base.exists() else root, os.W_OK):
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pde-search"
    return str(base / name)


def _prune_stale(current: str, now: float | None = None) -> None:
    """Remove sibling ``numba-*`` directories of other source versions untouched for STALE_CACHE_S."""
    now = time.time() if now is None else now
    here = Path(current)
    try:
        for other in here.parent.glob("numba-*"):
            if other.name != here.name and now - other.stat().st_mtime > STALE_CACHE_S:
                shutil.rmtree(other, ignore_errors=True)
    except OSError:
        pass


if not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    _prune_stale(os.environ["NUMBA_CACHE_DIR"])
    if "numba" in sys.modules:  # numba read its configuration already: tell it too
        sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
