"""Numba's cache directory follows the package's sources (pde_search/__init__.py)."""
import os
import subprocess
import sys

from pde_search import _numba_cache_dir


def test_cache_directory_changes_when_any_source_file_changes(tmp_path):
    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "sweep.py").write_text("def looks_j(): return 1\n")
    (tmp_path / "fitness.py").write_text("from .model.sweep import looks_j\n")
    before = _numba_cache_dir(tmp_path)
    assert before == _numba_cache_dir(tmp_path)  # stable
    (tmp_path / "model" / "sweep.py").write_text("def looks_j(): return 2\n")  # only the callee's file
    after = _numba_cache_dir(tmp_path)
    assert after != before and os.path.dirname(after) == str(tmp_path / "__pycache__")


def test_an_explicit_numba_cache_dir_is_kept(tmp_path):
    code = "import pde_search, numba; print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert out.stdout.strip() == str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"})
    assert out.stdout.strip() == _numba_cache_dir()
