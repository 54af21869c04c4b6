"""The ``twincell`` command says when it compiles the numeric core, and compiles only
what numba's cache lacks."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from twin.cli import launch

ROOT = Path(__file__).resolve().parents[1]


def _kernel_package(root: Path) -> Path:
    pkg = root / "launchpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "plain.py").write_text('"""No kernel here (only the word @njit)."""\nX = 1\n')
    (pkg / "kern.py").write_text(
        "from numba import int64, njit\n\n\n@njit(int64(), cache=True)\ndef f():\n    return 1\n"
    )
    return pkg


def test_what_numba_would_compile_is_what_is_said(tmp_path, capsys, monkeypatch):
    """A kernel module never imported is stale; compiled (its module imported), it is
    not; its source changed, it is again (numba would compile it anew); a module with
    no kernel is never named."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = _kernel_package(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    kern = pkg / "kern.py"
    assert launch.stale_kernels([pkg]) == [kern]
    launch.compile_stale([kern], tmp_path)
    said = capsys.readouterr().err
    assert "compiling the numeric core, once (1 of its modules" in said
    assert "launchpkg/kern.py" in said and re.search(r"done in \d+ s\n$", said)
    assert launch.stale_kernels([pkg]) == []
    kern.write_text(kern.read_text() + "# changed\n")
    assert launch.stale_kernels([pkg]) == [kern]
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert launch.stale_kernels([pkg]) is None  # caches not beside the sources: unknown


def test_the_kernel_folders_are_every_one_with_a_kernel():
    """Every module of the project that defines a compiled kernel is in a folder the
    command looks at (a new kernel folder is not silently left out)."""
    found = {
        str(p.parent.relative_to(ROOT))
        for p in ROOT.glob("*/**/*.py")
        if ".venv" not in p.parts
        and "build" not in p.parts
        and p.parts[len(ROOT.parts)] not in ("tests", "benchmarks")
        and re.search(r"^@njit", p.read_text(encoding="utf-8"), re.MULTILINE)
    }
    assert found == set(launch.KERNEL_DIRS)


def test_the_command_says_nothing_more_once_compiled():
    """With the cache current (the suite has imported every kernel by now, or does it
    here), the command prints what it prints and no word of compiling."""
    launch.compile_stale(launch.stale_kernels([ROOT / d for d in launch.KERNEL_DIRS]) or [], ROOT)
    out = subprocess.run(
        [sys.executable, "-m", "twin.cli.launch", "--version"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    assert out.stdout.startswith("twincell ")
    assert "compiling" not in out.stderr
