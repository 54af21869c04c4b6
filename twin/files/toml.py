"""Strict reading of TOML data files: unknown keys, wrong types and missing units are
errors that name the file, the key and what was expected."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from control.errors import TwincellError

__all__ = ["DataFileError", "Table", "read_toml"]


class DataFileError(TwincellError):
    """A scene, robot or part file is malformed.

    Attributes:
        path: The file.
        key: The dotted key at fault ("" for the whole file).
    """

    def __init__(self, path: Path, key: str, message: str) -> None:
        where = f"{path}: {key}: " if key else f"{path}: "
        super().__init__(where + message)
        self.path = path
        self.key = key


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, wrapping I/O and syntax errors as :class:`DataFileError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise DataFileError(path, "", f"cannot read the file ({e.strerror})") from e
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise DataFileError(path, "", f"not valid TOML: {e}") from e


_REQUIRED = object()


class Table:
    """One TOML table being read: every key must be taken, or :meth:`done` complains."""

    def __init__(self, path: Path, data: dict[str, Any], prefix: str = "") -> None:
        self.path = Path(path)
        self.data = data
        self.prefix = prefix
        self._taken: set[str] = set()

    def _key(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, message: str) -> DataFileError:
        return DataFileError(self.path, self._key(key), message)

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        if key not in self.data:
            if default is _REQUIRED:
                raise self.error(key, "missing; this key is required")
            return default
        self._taken.add(key)
        return self.data[key]

    def raw(self, key: str, default: Any = _REQUIRED) -> Any:
        """The value as parsed, unchecked (for lists of tables the caller reads on)."""
        return self._get(key, default)

    def table(self, key: str, required: bool = True) -> Table | None:
        value = self._get(key, _REQUIRED if required else None)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {type(value).__name__}")
        return Table(self.path, value, self._key(key))

    def string(self, key: str, default: Any = None) -> str:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        return value

    def choice(self, key: str, allowed: tuple[str, ...], default: Any = None) -> str:
        """A string that must be one of ``allowed``."""
        value = self.string(key, default)
        if value not in allowed:
            raise self.error(key, f"expected one of {', '.join(allowed)}, got {value!r}")
        return value

    def boolean(self, key: str, default: Any = None) -> bool:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def number(self, key: str, default: Any = None, *, positive: bool = False) -> float:
        value = self._get(key, _REQUIRED if default is None else default)
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"expected a positive number, got {value!r}")
        return float(value)

    def numbers(self, key: str, length: int | None = None, default: Any = None) -> list[float]:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        ):
            raise self.error(key, f"expected a list of finite numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} numbers, got {len(value)}")
        return [float(v) for v in value]

    def angles(self, base: str, length: int, per_second: bool = False) -> list[float]:
        """Angles as ``base_deg`` or ``base_rad`` (rates: ``_deg_s``, ``_rad_s``), in [rad]."""
        tail = "_s" if per_second else ""
        deg, rad = f"{base}_deg{tail}", f"{base}_rad{tail}"
        if self.has(deg) and self.has(rad):
            raise self.error(base, f"give either {deg} or {rad}, not both")
        if self.has(deg):
            return [math.radians(v) for v in self.numbers(deg, length)]
        if self.has(rad):
            return self.numbers(rad, length)
        raise self.error(base, f"missing; expected {deg} (degrees) or {rad} (radians)")

    def done(self) -> None:
        """Raise on the first key that was present but never read."""
        unknown = sorted(set(self.data) - self._taken)
        if unknown:
            raise self.error(
                unknown[0],
                f"unknown key (known here: {', '.join(sorted(self._taken)) or 'none'}); "
                "check its spelling and its unit suffix",
            )
