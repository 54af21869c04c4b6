"""A scene file's data as read before it is checked: its base scene merged in, the files it
names rebased on its own folder (so that a scene written elsewhere, as a study's trials
are, still finds them)."""

from __future__ import annotations

from pathlib import Path

from twin.files.toml import DataFileError, read_toml

__all__ = ["movable_scene_data", "scene_data"]


# The keys that name files, as (table, key); "part" is each [[part]]'s table.
_FILE_KEYS = (
    (None, "robot"),
    ("drives", "q7_drive"),
    ("part", "file"),
    ("part", "drawing"),
    ("camera", "calibration"),
)


def _rebased(data: dict, folder: Path) -> dict:
    """``data`` (a base scene's) with the files it names made absolute from ``folder``."""
    out = dict(data)
    for table, key in _FILE_KEYS:
        if table is None:
            holders = [out]
        else:
            value = out.get(table)
            if isinstance(value, dict):
                holders = [dict(value)]
                out[table] = holders[0]
            elif isinstance(value, list):
                holders = [dict(t) if isinstance(t, dict) else t for t in value]
                out[table] = holders
            else:
                continue
        for h in holders:
            if isinstance(h, dict) and isinstance(h.get(key), str):
                h[key] = str((folder / h[key]).resolve())
    return out


def _merged(base: dict, over: dict) -> dict:
    """``over`` laid on ``base``: tables merged key by key, anything else replaced."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def scene_data(path: Path, _seen: tuple[Path, ...] = ()) -> dict:
    """A scene file's tables with its ``base`` (and the base's own) laid under them."""
    path = Path(path)
    data = read_toml(path)
    if "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str):
        raise DataFileError(path, "base", f"expected a scene file name, got {base!r}")
    file = (path.parent / base).resolve()
    if file in _seen or file == path.resolve():
        chain = " -> ".join(str(p) for p in (*_seen, path.resolve(), file))
        raise DataFileError(path, "base", f"the bases go round in a circle: {chain}")
    if not file.is_file():
        raise DataFileError(path, "base", f"no scene file at {file}")
    under = _rebased(scene_data(file, (*_seen, path.resolve())), file.parent)
    return _merged(under, data)


def movable_scene_data(path: Path) -> dict:
    """A scene file's tables (its base laid under them) with every file it names made
    absolute: written anywhere, they load as the file does (a study's trials)."""
    path = Path(path)
    return _rebased(scene_data(path), path.parent)
