"""The parts log: every part a run inspected against its drawing, one row in a SQLite
database that outlives runs (:mod:`twin.partslog.db`), and its page, ``parts.html``
(:mod:`twin.partslog.page`)."""

from twin.partslog.db import COLUMNS, PartsLog, open_db, open_parts_log, parts_db_path, read_rows

__all__ = ["COLUMNS", "PartsLog", "open_db", "open_parts_log", "parts_db_path", "read_rows"]
