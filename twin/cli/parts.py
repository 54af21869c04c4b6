"""The command line's parts verbs: ``twincell part import`` (a drawing to a part file)
and ``twincell parts`` (the parts log: its table and its page)."""

from __future__ import annotations

import argparse
from pathlib import Path

from control.errors import TwincellError

__all__ = ["add_part", "add_parts"]


def _cmd_part_import(args: argparse.Namespace) -> int:
    from drawings import read_dxf
    from twin.files.part import load_part
    from twin.files.part_writer import write_part_file

    drawing = read_dxf(
        Path(args.drawing), layer=args.layer, units=args.units, chord_mm=args.chord_mm
    )
    out = Path(args.output) if args.output else Path(args.drawing).with_suffix(".toml")
    if out.suffix != ".toml":
        raise TwincellError(f"-o {out}: a part file ends in .toml")
    colour = tuple(args.colour) if args.colour else None
    write_part_file(drawing, out, args.thickness_mm / 1000.0, args.name, args.mass_kg, colour)
    part = load_part(out)  # (read back as a scene would: it must load)
    s = drawing.summary()
    skipped = ", ".join(f"{n} {k}" for k, n in sorted(drawing.skipped.items()))
    print(
        f"{out}: {part.name}, {s['size_mm'][0]:.3f} x {s['size_mm'][1]:.3f} mm "
        f"({drawing.units}, from {drawing.units_from}), outline of {s['outline_vertices']} "
        f"vertices within {drawing.chord_m * 1e3:g} mm, {len(part.holes_m)} hole(s)"
        + (f"; read past {skipped}" if skipped else "")
    )
    return 0


def add_part(sub: argparse._SubParsersAction) -> None:
    """``twincell part import``."""
    p = sub.add_parser("part", help="part files: import one from a drawing (DXF)")
    verbs = p.add_subparsers(dest="part_command", metavar="VERB", required=True)
    q = verbs.add_parser(
        "import",
        help="a part file from a DXF drawing",
        description=(
            "Read a part's drawing (DXF: LINE, ARC, CIRCLE, ELLIPSE, LWPOLYLINE and POLYLINE "
            "with bulges, SPLINE; INSERTed blocks expanded) and write its part file: the "
            "outer loop is the part's outline, inner loops its holes, flattened within the "
            "chord tolerance. A chain that does not close, several outer loops or a loop "
            "that crosses itself is refused, naming the entities. The part file records "
            "the drawing and its hash, so a scene that places the part checks the seen "
            "part against the drawing."
        ),
    )
    q.add_argument("drawing", metavar="DRAWING.dxf")
    q.add_argument("-o", "--output", metavar="PART.toml", help="default: beside the drawing")
    q.add_argument("--layer", help="only this layer's entities (default: all layers)")
    q.add_argument(
        "--units",
        choices=("mm", "cm", "m", "in", "ft", "um"),
        help="the drawing's units (needed where its $INSUNITS says none)",
    )
    q.add_argument("--thickness-mm", type=float, required=True, help="the part's thickness [mm]")
    q.add_argument("--name", help="the part's name (default: the file's stem)")
    q.add_argument("--mass-kg", type=float, help="its mass [kg] (default 0.5)")
    q.add_argument("--colour", type=float, nargs=4, metavar=("R", "G", "B", "A"))
    q.add_argument(
        "--chord-mm", type=float, default=0.002, help="chord tolerance [mm] (default 0.002)"
    )
    q.set_defaults(func=_cmd_part_import)


def _cmd_parts(args: argparse.Namespace) -> int:
    import datetime as dt

    from twin.partslog import read_rows
    from twin.partslog.page import parts_page, parts_table

    db = Path(args.db)
    if not db.is_file():
        raise TwincellError(
            f"{db}: no parts log there (a run writes one where a part has a drawing; "
            "see twincell run --parts-db)"
        )
    since = None
    if args.since:
        try:
            since = dt.datetime.fromisoformat(args.since)
        except ValueError as e:
            raise TwincellError(f"--since {args.since!r}: expected a date, 2026-12-21") from e
        if since.tzinfo is None:
            since = since.replace(tzinfo=dt.UTC)
    rows = read_rows(db, args.part, since)
    print(parts_table(rows))
    out = Path(args.output) if args.output else db.with_name("parts.html")
    page = parts_page(rows, out, db)
    passed = sum(r["verdict"] == "pass" for r in rows)
    print(f"{len(rows)} parts, {passed} in tolerance; {page}")
    return 0


def add_parts(sub: argparse._SubParsersAction) -> None:
    """``twincell parts``."""
    p = sub.add_parser(
        "parts",
        help="the parts log: every part inspected against its drawing, and parts.html",
        description=(
            "Print the parts log (one row per part a run inspected against its drawing: "
            "the pose, the profile deviation and the verdict, the tool against the "
            "drawing) and write parts.html beside it: per part name the profile deviation "
            "and D_drawing over time as a control chart with the tolerance, and the pass "
            "rate."
        ),
    )
    p.add_argument(
        "db",
        nargs="?",
        default="runs/parts.sqlite",
        metavar="DB",
        help="the parts log (default runs/parts.sqlite)",
    )
    p.add_argument("--part", metavar="NAME", help="only this part's rows")
    p.add_argument("--since", metavar="DATE", help="only from this date (ISO, UTC): 2026-12-21")
    p.add_argument(
        "-o", "--output", metavar="HTML", help="the page (default: parts.html beside DB)"
    )
    p.set_defaults(func=_cmd_parts)
