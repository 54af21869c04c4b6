"""Shared fixtures: the two arms of the paper; the emulated conveyor board."""

from __future__ import annotations

import pytest

from control.kinematics import ArmGeometry
from hardware.conveyor import ConveyorLink
from hardware.conveyor_emulator import ConveyorEmulator

PAPER_SIM = ArmGeometry(L1=0.5, L2=0.5, L3=0.5, L4=0.15)
RV2FB = ArmGeometry(L1=0.295, L2=0.23, L3=0.27, L4=0.07, d23=0.05)


@pytest.fixture(params=[PAPER_SIM, RV2FB], ids=["plain", "rv2fb"])
def geom(request: pytest.FixtureRequest) -> ArmGeometry:
    return request.param


@pytest.fixture
def board():
    """The conveyor's firmware on the emulated board, and a link to it (not opened)."""
    from .conveyorboard import DT

    emu = ConveyorEmulator(report_ms=2.0).start()
    link = ConveyorLink(emu.port, period_s=DT)
    yield emu, link
    link.close()
    emu.close()
