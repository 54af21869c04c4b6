"""The README and docs/ as a newcomer meets them: a README of at most 250 lines with the
two commands and the four uses, each use's commands running as pasted (or being the very
command the suite's own runs of the default job give), no path outside the repository,
every page it names there, and the default job's figures (the blocks ``make docs``
writes) those of the suite's own run of it."""

from __future__ import annotations

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]


def _block(text: str, name: str) -> list[str]:
    m = re.search(rf"<!-- generated:{name} -->\n(.*?)<!-- /generated:{name} -->", text, re.S)
    assert m, f"no generated block {name}"
    return [ln for ln in m.group(1).splitlines() if not ln.startswith("```")]


def _uses() -> list[str]:
    """The commands of the README's four uses, in order."""
    text = README.read_text()
    section = text.split("## The four uses", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```sh\n(.*?)```", section, re.S)
    return [ln for b in blocks for ln in b.splitlines() if ln.strip()]


def test_the_readme_is_short_and_has_the_two_commands():
    text = README.read_text()
    assert text.count("\n") <= 250
    assert "make run" in text and "make test" in text
    assert [line.split()[1] for line in _uses()] == [
        "plan",
        "run",
        "run",
        "check",
        "inspect",
        "parts",
    ]


def test_no_path_leads_outside_the_repository_and_every_page_named_is_there():
    for page in PAGES:
        text = page.read_text()
        if page.name != "scene-keys.md":  # (its values are files' own relative paths)
            assert "../" not in text, page.name
        for named in re.findall(r"\b(docs/[\w./-]+\.(?:md|png))", text):
            assert (ROOT / named).is_file(), (page.name, named)


def _run(argv: list[str], cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "twin.cli.launch", *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_the_uses_run_as_pasted(default_job_alone, tmp_path):
    """1 (plan from the picture in docs/images) runs as written (3's check: the next
    test), from a folder laid out as the project's (its docs/ and scenes/; what it writes
    goes there, as on a fresh clone with no runs/ yet); 2's and 3's runs are the suite's
    own (conftest's default job, the synchronized test's argv); 4's on the suite's run
    folder."""
    plan, alone, synced, check, inspect, parts = (shlex.split(u) for u in _uses())
    assert all(u[0] == ".venv/bin/twincell" for u in (plan, alone, synced, check, inspect))
    for name in ("docs", "scenes"):
        (tmp_path / name).symlink_to(ROOT / name)
    p = _run(plan[1:], cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "against cover.dxf: pass" in p.stdout
    assert (tmp_path / plan[plan.index("-o") + 1]).is_file()
    assert alone[1:] == ["run", "scenes/rv2fb_cell.toml", "-o", "runs/default"]
    assert synced[1:] == [
        "run",
        "scenes/rv2fb_cell.toml",
        "--robot",
        "emulator",
        "--conveyor",
        "emulator",
    ]
    folder, _ = default_job_alone
    assert inspect[1:] == ["inspect", "runs/default"]
    p = _run(["inspect", str(folder)])
    assert p.returncode == 0 and (folder / "report.html").is_file(), p.stderr
    p = _run(["parts", str(folder / "parts.sqlite"), "-o", str(folder / "parts.html")])
    assert p.returncode == 0 and "cover" in p.stdout, p.stdout + p.stderr


def test_the_readme_s_default_job_is_the_suite_s_run_of_it(default_job_alone):
    """The lines ``make docs`` put in the README are the ones the job prints today, and
    its table's twin-alone rows are the run's figures (the twin is deterministic)."""
    from twin.runs.lines import case_lines

    _, summary = default_job_alone
    text = README.read_text()
    printed = [ln for ln in _block(text, "default-job-output") if ln.startswith("  ")]
    printed = [ln for ln in printed if not ln.startswith("  running ")]
    expected = [
        ln for case in summary["run_cases"] for ln in case_lines(case, summary["cases"][case])
    ]
    assert printed == expected
    spec = importlib.util.spec_from_file_location(
        "docs_tool", ROOT / "tools" / "default_job_docs.py"
    )
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    rows = [r for r in tool.figures(summary, None) if r.startswith("| twin alone")]
    table = [r for r in _block(text, "default-job-figures") if r.startswith("| twin alone")]
    assert table == rows


def test_the_keys_page_is_the_readers_own():
    """docs/scene-keys.md is what tools/scene_keys.py writes from the readers today (a key
    added to a reader and a file shows, or this fails)."""
    p = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "scene_keys.py"), "--check"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stdout + p.stderr


def test_the_check_of_use_3_runs_as_pasted(tmp_path):
    """(with the real-time tests: its emulators run under SCHED_FIFO)"""
    check = shlex.split(_uses()[3])
    assert check[1] == "check"
    for name in ("docs", "scenes"):
        (tmp_path / name).symlink_to(ROOT / name)
    p = _run(check[1:], cwd=tmp_path)
    assert p.returncode == 0 and "all pass" in p.stdout, p.stdout + p.stderr
