"""The house's rules, read off the sources: no import circle among the project's modules
(imports inside functions included), nothing outside the command line imports it, the
report and the campaigns reach the run through ``twin``'s public names only, and no
module over 400 lines or function over 80 (compiled kernels excepted), argparse in the
command line alone."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("control", "drawings", "hardware", "inspection", "twin", "vision")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            name = ".".join(p.relative_to(ROOT).with_suffix("").parts)
            mods[name.removesuffix(".__init__")] = p
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The project's modules ``name`` imports, anywhere in it (a package's own
    ``__init__`` not counted: importing a submodule runs it, but it imports nothing of
    its children here)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = name.split(".")
                parts = parts if path.name == "__init__.py" else parts[:-1]
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join([*parts, *([base] if base else [])])
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in mods:
                t = t.rpartition(".")[0]
            if t and t != name and not name.startswith(t + "."):
                out.add(t)
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, mods) for m, p in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle, as the modules along it, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return stack[stack.index(w) :] + [w]
            if w not in state and (found := visit(w)):
                return found
        stack.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_no_import_circle(graph):
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_rule_sees_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_nothing_imports_the_command_line(graph):
    wrong = sorted(
        (m, t)
        for m, ts in graph.items()
        if not m.startswith("twin.cli")
        for t in ts
        if t == "twin.cli" or t.startswith("twin.cli.")
    )
    assert not wrong


def test_the_report_and_the_campaigns_reach_the_run_through_twin_alone(graph):
    """(the run, its case and its camera: :func:`twin.run_scene`, :func:`twin.run_case`)"""
    wrong = sorted(
        (m, t)
        for m, ts in graph.items()
        if m.startswith(("twin.report", "twin.campaigns"))
        for t in ts
        if t.startswith(("twin.runs", "twin.case", "twin.camera"))
    )
    assert not wrong


def _compiled(node: ast.FunctionDef) -> bool:
    return any("njit" in ast.unparse(d) for d in node.decorator_list)


def test_no_long_module_or_function():
    long_files, long_functions = [], []
    for name, path in _modules().items():
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > 400:
            long_files.append((name, text.count("\n")))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _compiled(node):
                n = node.end_lineno - node.lineno + 1
                if n > 80:
                    long_functions.append((f"{name}:{node.name}", n))
    assert not long_files and not long_functions, (long_files, long_functions)


def test_argparse_lives_in_the_command_line_alone():
    wrong = []
    for name, path in _modules().items():
        if name.startswith("twin.cli"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Import)
                and any(a.name == "argparse" for a in node.names)
                or isinstance(node, ast.ImportFrom)
                and node.module == "argparse"
            ):
                wrong.append(name)
    assert not wrong
