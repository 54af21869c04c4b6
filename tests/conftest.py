"""Shared fixtures: the two arms of the paper; the emulated conveyor board."""

from __future__ import annotations

import pytest

from control.kinematics import ArmGeometry
from hardware.conveyor import ConveyorLink
from hardware.conveyor_emulator import ConveyorEmulator

# The modules whose tests hold a device's period in real time (lockstep with the emulated
# robot or board): under pytest-xdist (`make test` runs `-n auto --dist loadgroup`) they
# all go to one worker, one after another, while the others take the rest of the suite:
# one real-time test at a time, beside a busy core, as they are written to pass.
REALTIME_MODULES = frozenset(
    {
        "test_camera_replay",
        "test_conveyor_board",
        "test_conveyor_motor_rule",
        "test_conveyor_protocol",
        "test_conveyor_safety",
        "test_default_job_synchronized",
        "test_faults",
        "test_joint_envelope",
        "test_lockstep",
        "test_lockstep_conveyor",
        "test_melfa",
        "test_monitor",
        "test_q7_plan",
        "test_recording",
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        module = getattr(item, "module", None)
        if module is not None and module.__name__.rsplit(".", 1)[-1] in REALTIME_MODULES:
            item.add_marker(pytest.mark.xdist_group("realtime"))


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
