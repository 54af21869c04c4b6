"""The emulated conveyor board and the real driver, for the board's tests: the board
(the ``board`` fixture of conftest.py) started, and a real-time loop that commands it as
the lockstep does."""

from __future__ import annotations

from hardware.clock import PeriodClock
from hardware.conveyor import ConveyorLink
from hardware.conveyor_drive import load_conveyor_drive
from hardware.realtime import realtime_section

DT = 0.0071  # the lockstep's period [s]
M_PER_COUNT = load_conveyor_drive().m_per_count  # the drive the firmware was built for


def started(link: ConveyorLink, q7_m: float = 0.0) -> ConveyorLink:
    """The link started at ``q7_m`` within [-0.3, 0.4] m and its motor enabled."""
    link.start(q7_m, -0.3, 0.4)
    link.enable()
    return link


def drive(link, emu, ref_of_t, duration_s):
    """Sends ``ref_of_t(t)`` every period for ``duration_s``, from a real-time loop as
    the lockstep's; rows of (t, ref, measured q7 as the link has it, the model's belt
    position)."""
    rows = []
    with realtime_section(lock_memory=False):
        clock = PeriodClock(DT)
        clock.start()
        for k in range(round(duration_s / DT)):
            t = k * DT
            link.command(ref_of_t(t))
            truth = emu.truth()
            rows.append((t, ref_of_t(t), link.q7_m(), truth.x_m if truth else None))
            clock.wait()
    return rows
