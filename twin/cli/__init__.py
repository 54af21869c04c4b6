"""The ``twincell`` command line: the only place argparse lives, one module per group of
verbs (:mod:`.run`: run and inspect; :mod:`.camera`: plan and calibrate;
:mod:`.campaigns`: faults and mismatch; :mod:`.parts`: part and parts; :mod:`.study`;
:mod:`.robot`), the terminal's side of a run (:mod:`.terminal`: its lines and progress
bars) and the entry (:mod:`.launch`, which compiles the numeric core first).

May import every room of the project; nothing imports it. This module imports nothing,
so that ``twincell``'s entry starts before numpy: :func:`main` loads the parser on use.
"""

from __future__ import annotations

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """``twincell ARGS``: the exit code (:func:`twin.cli.parser.main`)."""
    from twin.cli.parser import main as _main

    return _main(argv)
