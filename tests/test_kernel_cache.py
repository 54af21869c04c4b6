"""numba's cache kept true to the sources: a kernel compiled with another file's kernel
is compiled anew when only that other file changes (numba itself would load the old one)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from control import kernel_cache

ROOT = Path(__file__).resolve().parents[1]


def _package(tmp_path: Path, refreshed: bool) -> Path:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    init = "from pathlib import Path\n"
    if refreshed:
        init += "from control import kernel_cache\n"
        init += "kernel_cache.refresh(Path(__file__).resolve().parent)\n"
    (pkg / "__init__.py").write_text(init)
    (pkg / "a.py").write_text(
        "from numba import int64, njit\n\n\n@njit(int64(), cache=True)\ndef f():\n    return 1\n"
    )
    (pkg / "b.py").write_text(
        textwrap.dedent(
            """\
            from numba import int64, njit

            from pkg import a


            @njit(int64(), cache=True)
            def g():
                return 10 * a.f()
            """
        )
    )
    return pkg


def _g(tmp_path: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = f"{tmp_path}{os.pathsep}{ROOT}"
    out = subprocess.run(
        [sys.executable, "-c", "from pkg import b; print(b.g())"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120, check=True,
    )  # fmt: skip
    return out.stdout.strip()


def _edit(pkg: Path) -> None:
    a = pkg / "a.py"
    a.write_text(a.read_text().replace("return 1", "return 2"))
    os.utime(a, (a.stat().st_atime + 5, a.stat().st_mtime + 5))  # (numba stamps by time)


def test_numba_alone_keeps_a_kernel_compiled_with_an_older_callee(tmp_path):
    """The hazard itself, so that the test below means something: without the refresh
    the caller's cached code still has the callee's old body."""
    pkg = _package(tmp_path, refreshed=False)
    assert _g(tmp_path) == "10"
    _edit(pkg)
    assert _g(tmp_path) == "10"  # stale: a.f returns 2 now


def test_a_changed_callee_drops_the_packages_cached_kernels(tmp_path):
    pkg = _package(tmp_path, refreshed=True)
    assert _g(tmp_path) == "10"
    assert (pkg / "__pycache__" / kernel_cache.STAMP).exists()
    assert list((pkg / "__pycache__").glob("*.nbi"))  # cached
    assert _g(tmp_path) == "10"  # (unchanged: loaded from the cache)
    _edit(pkg)
    assert _g(tmp_path) == "20"


def test_controls_caches_are_stamped_with_its_kernel_files():
    files = kernel_cache.kernel_files(ROOT / "control")
    names = {f.stem for f in files}
    assert {"ik_core", "core", "fk_core", "period", "stream_core"} <= names
    assert "errors" not in names  # a file without kernels does not drop them
    stamp = ROOT / "control" / "__pycache__" / kernel_cache.STAMP
    assert stamp.read_text().strip() == kernel_cache._digest(files)
