#!/usr/bin/env python3
"""docs/scene-keys.md from the readers themselves: every key the file readers ask for
(twin/files, through twin.files.toml.Table) while they read every scene, study, robot and
part file under scenes/, with its default where the reader gives one, else "required"
(or "optional": a key it reads only when the file has it), its unit (the key's suffix)
and a value a file gives it.

    python tools/scene_keys.py [--check]

``--check``: exit 1 if docs/scene-keys.md is not what this writes (the suite runs it)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "docs" / "scene-keys.md"

UNITS = {
    "_mm": "mm",
    "_m": "m",
    "_deg": "deg",
    "_rad": "rad",
    "_s": "s",
    "_ms": "ms",
    "_hz": "Hz",
    "_px": "px",
    "_m_s": "m/s",
    "_m_s2": "m/s^2",
    "_rad_s": "rad/s",
    "_deg_s": "deg/s",
    "_kg": "kg",
    "_kg_m2": "kg m^2",
    "_V": "V",
    "_A": "A",
    "_ohm": "ohm",
    "_H": "H",
    "_Nm": "N m",
    "_Nm_A": "N m/A",
    "_Vs_rad": "V s/rad",
    "_um": "um",
}


def _unit(key: str) -> str:
    name = key.rsplit(".", 1)[-1]
    for suffix in sorted(UNITS, key=len, reverse=True):
        if name.endswith(suffix):
            return UNITS[suffix]
    return ""


def _kind(path: Path) -> str | None:
    try:
        parts = path.resolve().relative_to(ROOT).parts
    except ValueError:  # (a scene a study writes to try its keys)
        return None
    if "studies" in parts:
        return "study"
    if "parts" in parts:
        return "part"
    if "robots" in parts:
        return "robot"
    if "drives" in parts:
        return "drive"
    return "scene"


def collect() -> dict[str, dict[str, dict]]:
    """kind -> key -> {default, given}: every key read while reading the files."""
    from twin.campaigns.studies import load_study
    from twin.files import toml
    from twin.files.scene import load_scene

    seen: dict[str, dict[str, dict]] = {}
    real_get, real_has = toml.Table._get, toml.Table.has

    def has(self, key):
        self.__dict__.setdefault("_asked", set()).add(key)
        return real_has(self, key)

    def get(self, key, default):
        kind = _kind(self.path)
        if kind is None:
            return real_get(self, key, default)
        name = re.sub(r"\[\d+\]", "[]", self._key(key))
        entry = seen.setdefault(kind, {}).setdefault(name, {"given": None})
        if default is toml._REQUIRED:
            optional = key in self.__dict__.get("_asked", ())
            entry.setdefault("default", "optional" if optional else "required")
            if entry["default"] == "required" and optional:
                entry["default"] = "optional"
        elif default is None:
            entry["default"] = "optional"
        else:
            entry["default"] = repr(default) if not isinstance(default, str) else f'"{default}"'
        if isinstance(self.data.get(key), dict) or (
            isinstance(self.data.get(key), list)
            and self.data[key]
            and isinstance(self.data[key][0], dict)
        ):
            entry["table"] = True
        if key in self.data and entry["given"] is None and not isinstance(self.data[key], dict):
            value = self.data[key]
            entry["given"] = f'"{value}"' if isinstance(value, str) else repr(value)
        return real_get(self, key, default)

    toml.Table._get, toml.Table.has = get, has
    try:
        files = sorted((ROOT / "scenes").rglob("*.toml"), key=lambda f: (len(f.parts), f))
        for scene in files:
            kind = _kind(scene)
            if kind == "scene":
                load_scene(scene)
            elif kind == "study":
                load_study(scene)
    finally:
        toml.Table._get, toml.Table.has = real_get, real_has
    return seen


def page(seen: dict[str, dict[str, dict]]) -> str:
    lines = [
        "# Every key of the data files",
        "",
        "Written by `tools/scene_keys.py` (`make docs`) from the readers themselves, as they read",
        "every file under `scenes/`: a key no file there has and that the reader takes only when",
        "present is not listed; its meaning is in docs/scenes.md. A default is the reader's;",
        '"required": the file must give it; "optional": read only when given. Units are the',
        "key's suffix (metres, radians, seconds inside; the files give mm and deg where the",
        "suffix says so). `[]`: each table of a list of tables. A file's path is relative to",
        "the file that names it.",
        "",
    ]
    titles = {
        "scene": "Scene files (`scenes/*.toml`)",
        "part": "Part files (`scenes/parts/*.toml`)",
        "robot": "Robot files (`scenes/robots/*.toml`)",
        "drive": "Drive files (`scenes/drives/*.toml`)",
        "study": "Study files (`scenes/studies/*.toml`)",
    }
    for kind in ("scene", "part", "robot", "drive", "study"):
        keys = seen.get(kind)
        if not keys:
            continue
        lines += [
            f"## {titles[kind]}",
            "",
            "| key | default | unit | a file gives |",
            "|---|---|---|---|",
        ]
        for key in sorted(keys):
            e = keys[key]
            given = "" if e["given"] is None else e["given"].replace("|", "\\|")
            if len(given) > 40:
                given = given[:37] + "..."
            default = e.get("default", "required")
            if e.get("table"):
                default, given = f"a table, {default}", ""
            lines.append(f"| `{key}` | {default} | {_unit(key)} | {given} |")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    text = page(collect())
    if "--check" in sys.argv:
        if not OUT.is_file() or OUT.read_text() != text:
            print(f"{OUT.relative_to(ROOT)} is not the readers' list: run tools/scene_keys.py")
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
