"""pde-search: search-and-rescue drone path planner (the planner core; see the README).

Numba's on-disk cache (``cache=True``) is invalidated only when the file of a compiled
function changes, not when a function it calls (and compiled into itself) changes in another
file: after a partial update, a kernel could run stale machine code. So the cache lives in a
directory named after a hash of this package's sources, unless ``NUMBA_CACHE_DIR`` is set.
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path


def _numba_cache_dir(root: Path | None = None) -> str:
    """``<root>/__pycache__/numba-<hash of every .py file under root>`` (root: this package)."""
    root = Path(__file__).resolve().parent if root is None else root
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return str(root / "__pycache__" / f"numba-{digest.hexdigest()[:12]}")


if not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    if "numba" in sys.modules:  # numba read its configuration already: tell it too
        sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
