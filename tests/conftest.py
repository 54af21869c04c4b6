"""Shared fixtures: the two arms of the paper."""

from __future__ import annotations

import pytest

from control.kinematics import ArmGeometry

PAPER_SIM = ArmGeometry(L1=0.5, L2=0.5, L3=0.5, L4=0.15)
RV2FB = ArmGeometry(L1=0.295, L2=0.23, L3=0.27, L4=0.07, d23=0.05)


@pytest.fixture(params=[PAPER_SIM, RV2FB], ids=["plain", "rv2fb"])
def geom(request: pytest.FixtureRequest) -> ArmGeometry:
    return request.param
