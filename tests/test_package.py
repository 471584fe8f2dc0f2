"""pde_search/__init__.py: numba's cache directory follows the package's sources; the package version."""
import os
import subprocess
import sys

from pde_search import _numba_cache_dir


def test_cache_directory_changes_when_any_source_file_changes(tmp_path):
    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "sweep.py").write_text("import numba\n@numba.njit\ndef looks_j(): return 1\n")
    (tmp_path / "fitness.py").write_text("import numba\nfrom .model.sweep import looks_j\n")
    (tmp_path / "cli.py").write_text("print('no kernels here')\n")
    before = _numba_cache_dir(tmp_path)
    assert before == _numba_cache_dir(tmp_path)  # stable
    (tmp_path / "cli.py").write_text("print('still no kernels')\n")  # a file without numba: same cache
    assert _numba_cache_dir(tmp_path) == before
    (tmp_path / "model" / "sweep.py").write_text("import numba\n@numba.njit\ndef looks_j(): return 2\n")
    after = _numba_cache_dir(tmp_path)  # only the callee's file changed
    assert after != before and os.path.dirname(after) == str(tmp_path / "__pycache__")


def test_an_explicit_numba_cache_dir_is_kept(tmp_path):
    code = "import pde_search, numba; print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)})
    assert out.stdout.strip() == str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"})
    assert out.stdout.strip() == _numba_cache_dir()


def test_directories_of_other_source_versions_are_pruned_when_stale(tmp_path):
    from pde_search import STALE_CACHE_S, _prune_stale

    current, old, recent = (tmp_path / n for n in ("numba-aaa", "numba-bbb", "numba-ccc"))
    for d in (current, old, recent):
        (d / "model").mkdir(parents=True)
        (d / "model" / "sweep.looks_j.nbi").write_bytes(b"x")
    now = old.stat().st_mtime + STALE_CACHE_S / 2
    os.utime(old, (now - 2 * STALE_CACHE_S, now - 2 * STALE_CACHE_S))
    _prune_stale(str(current), now=now)
    assert current.exists() and recent.exists() and not old.exists()


def test_a_read_only_package_directory_caches_under_the_user_cache(tmp_path, monkeypatch):
    """A system-wide install: the package directory is not writable (simulated: tests run as root)."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    writable = os.access
    monkeypatch.setattr(os, "access", lambda path, mode: False if str(path).startswith(str(pkg)) else
                        writable(path, mode))
    assert _numba_cache_dir(pkg).startswith(str(tmp_path / "cache" / "pde-search" / "numba-"))
    monkeypatch.setattr(os, "access", writable)
    assert _numba_cache_dir(pkg).startswith(str(pkg / "__pycache__" / "numba-"))


def test_package_version_is_the_installed_distributions():
    from importlib import metadata

    import pde_search

    assert pde_search.__version__ == metadata.version("pde-search")
