"""Draws the conveyor board's wiring (README, "Wiring the conveyor board") with matplotlib:
``.venv/bin/python tools/wiring_diagram.py [-o docs/conveyor_wiring.png]``.

The drawing is the wiring table of the README as a schematic: the Nano's pins, the
MD30B's inputs with their pull-downs, the E38S6's open-collector outputs with their
pull-ups, the home switch, and the emergency stop in the motor's power line."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = _ROOT / "docs" / "conveyor_wiring.png"

RED, BLUE, GREY, GREEN = "#c0392b", "#2c3e8f", "#555555", "#1e7b34"


def _box(ax, x, y, w, h, title, left=(), right=()):
    """A part with named pins on its left and right sides; returns {pin: (x, y)} of the
    pin ends (a name on both sides: the right one gets a trailing "'")."""
    ax.add_patch(
        FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02", fc="#f4f4f4", ec="black", lw=1.2)
    )
    ax.text(x + w / 2, y + h + 0.12, title, ha="center", va="bottom", fontsize=10, weight="bold")
    ends = {}
    for pins, side in ((left, -1), (right, 1)):
        step = h / (len(pins) + 1)
        px = x + w if side > 0 else x
        for k, name in enumerate(pins):
            py = y + h - step * (k + 1)
            ax.plot([px, px + 0.25 * side], [py, py], color="black", lw=1)
            ax.text(
                px - 0.08 * side,
                py,
                name,
                ha="right" if side > 0 else "left",
                va="center",
                fontsize=8,
            )
            key = name + "'" if side > 0 and name in ends else name
            ends[key] = (px + 0.25 * side, py)
    return ends


def _wire(ax, a, b, color, via_x=None):
    """A wire from a to b, with its vertical run at via_x (default: halfway)."""
    mx = (a[0] + b[0]) / 2 if via_x is None else via_x
    ax.plot([a[0], mx, mx, b[0]], [a[1], a[1], b[1], b[1]], color=color, lw=1.6)


def _resistor(ax, x, y0, y1, label, color):
    """A resistor on a vertical run from (x, y0) to (x, y1), its value beside it."""
    ym = (y0 + y1) / 2
    ax.plot([x, x], [y0, ym - 0.18], color=color, lw=1.3)
    ax.plot([x, x], [ym + 0.18, y1], color=color, lw=1.3)
    ax.add_patch(plt.Rectangle((x - 0.07, ym - 0.18), 0.14, 0.36, fc="white", ec=color, lw=1.3))
    ax.text(x + 0.12, ym, label, fontsize=7.5, va="center", color=color)
    ax.plot([x], [y0], "o", color=color, ms=3.5)


def draw(out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(12, 7.4))
    ax.set_xlim(0, 12)
    ax.set_ylim(0, 7.4)
    ax.axis("off")
    nano = _box(
        ax, 4.6, 1.3, 1.9, 4.4, "Arduino Nano", ["5V", "D2", "D3", "D4", "GND"], ["D9", "D8", "GND"]
    )
    ax.text(5.55, 1.05, "USB to the PC (115200 baud)", ha="center", fontsize=8, color=GREY)
    enc = _box(
        ax, 0.5, 3.9, 1.7, 1.9, "E38S6 encoder\n(NPN open collector)", right=["+V", "A", "B", "0V"]
    )
    sw = _box(ax, 0.5, 1.4, 1.7, 1.0, "home switch (NC)", right=["C", "NC"])
    md = _box(ax, 9.0, 3.4, 1.9, 1.9, "Cytron MD30B", ["PWM", "DIR", "GND"], ["MA", "MB"])

    # the encoder at 5 V; A and B to D2 and D3, pulled up to 5 V
    rail5 = 6.5
    ax.plot([2.9, 3.95], [rail5, rail5], color=RED, lw=1.6)
    ax.text(
        2.9,
        rail5 + 0.08,
        "+5 V (the Nano's 5V pin); 1.5 kOhm pull-ups on A, B",
        fontsize=8,
        color=RED,
    )
    _wire(ax, enc["+V"], (2.9, rail5), RED, via_x=2.9)
    _wire(ax, nano["5V"], (3.95, rail5), RED, via_x=3.95)
    _wire(ax, enc["A"], nano["D2"], BLUE, via_x=3.15)
    _wire(ax, enc["B"], nano["D3"], BLUE, via_x=3.3)
    _resistor(ax, 3.5, nano["D2"][1], rail5, "", RED)
    _resistor(ax, 3.75, nano["D3"][1], rail5, "", RED)
    # grounds
    gnd_y = 0.55
    ax.plot([2.35, 11.3], [gnd_y, gnd_y], color="black", lw=1.8)
    ax.text(11.35, gnd_y, "GND", fontsize=8, va="center")
    _wire(ax, enc["0V"], (2.6, gnd_y), "black", via_x=2.6)
    _wire(ax, nano["GND"], (4.2, gnd_y), "black", via_x=4.2)
    _wire(ax, nano["GND'"], (6.85, gnd_y), "black", via_x=6.85)
    # home switch: NC to GND, C to D4 (the Nano's pull-up on)
    _wire(ax, sw["NC"], (2.4, gnd_y), "black", via_x=2.4)
    _wire(ax, sw["C"], nano["D4"], GREEN, via_x=3.0)
    ax.text(
        0.5, 1.0, "open at home: D4 reads high\n(so does a broken wire)", fontsize=7.5, color=GREEN
    )
    # the driver's inputs, pulled down
    _wire(ax, nano["D9"], md["PWM"], BLUE, via_x=7.6)
    _wire(ax, nano["D8"], md["DIR"], BLUE, via_x=7.9)
    _resistor(ax, 8.3, md["PWM"][1], gnd_y, "", GREY)
    _resistor(ax, 8.55, md["DIR"][1], gnd_y, "", GREY)
    ax.text(
        8.95,
        1.55,
        "10 kOhm pull-downs:\nD8/D9 float from reset\nuntil setup() (0.5-2 s,\nat each port open)",
        fontsize=7.5,
        color=GREY,
    )
    _wire(ax, md["GND"], (8.75, gnd_y), "black", via_x=8.75)
    # the motor's power through the emergency stop
    ax.add_patch(plt.Rectangle((10.1, 6.55), 1.3, 0.5, fc="#fdecea", ec=RED, lw=1.3))
    ax.text(10.75, 6.8, "24 V supply", ha="center", va="center", fontsize=8)
    ax.add_patch(plt.Rectangle((10.1, 5.85), 1.3, 0.45, fc="white", ec=RED, lw=1.3))
    ax.text(10.75, 6.075, "E-stop contactor", ha="center", va="center", fontsize=7.5, color=RED)
    ax.plot([10.75, 10.75], [6.55, 6.3], color=RED, lw=1.8)
    ax.plot([10.75, 10.75], [5.85, 5.32], color=RED, lw=1.8)
    ax.text(10.8, 5.6, "VB+", fontsize=7)
    _wire(ax, md["MA"], (11.6, 2.95), "black", via_x=11.6)
    ax.plot([md["MB"][0], 11.45, 11.45], [md["MB"][1], md["MB"][1], 2.95], color="black", lw=1.6)
    ax.add_patch(plt.Circle((11.5, 2.6), 0.38, fc="white", ec="black", lw=1.3, zorder=3))
    ax.text(11.5, 2.6, "M", ha="center", va="center", fontsize=11, zorder=4)
    ax.text(11.5, 2.0, "gear motor", ha="center", fontsize=8)
    ax.set_title(
        "The conveyor board's wiring (pins: hardware/conveyor_firmware/config.h)", fontsize=11
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=DEFAULT_OUT, help="the PNG to write")
    args = ap.parse_args(argv)
    print(draw(args.output))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
