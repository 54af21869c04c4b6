"""The end-to-end figure of a contour (twin.case.accuracy): signed distances to an
outline, and a part's D_part and its budget on outlines whose answer is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.cycle import AxisScheme
from twin.case.accuracy import ContourAccuracy, OutlineDistance

SQUARE = np.array([[0.0, 0.0], [0.04, 0.0], [0.04, 0.04], [0.0, 0.04]])  # 40 mm, CCW
AXIS = AxisScheme("conveyor", (1.0, 0.0, 0.0), ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), (0, 0, 0))


def test_signed_distance_to_a_square():
    d = OutlineDistance(SQUARE)
    pts = np.array([[0.02, 0.02], [0.05, 0.02], [0.02, -0.003], [0.045, 0.045], [0.039, 0.02]])
    want = [-0.02, 0.01, 0.003, math.hypot(0.005, 0.005), -0.001]
    assert d.signed(pts) == pytest.approx(want, abs=1e-12)
    # an L (concave corner): the notch's point is outside
    ell = OutlineDistance(np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]) * 0.01)
    assert ell.signed(np.array([[0.015, 0.015]]))[0] == pytest.approx(0.005)
    assert ell.signed(np.array([[0.005, 0.015]]))[0] == pytest.approx(-0.005)


def _along(outline: np.ndarray, offset_m: float, z: float, n: int = 400) -> np.ndarray:
    """Points on the square grown by offset (straight sides only, away from corners)."""
    t = np.linspace(0.1, 0.9, n)
    side = np.c_[0.04 * t, np.full(n, -offset_m), np.full(n, z)]
    return side


def test_a_tool_on_its_offset_path_has_no_error_and_a_shifted_vision_shows_in_the_budget():
    shift = 0.1e-3  # the vision's contour 0.1 mm off in y
    found = SQUARE + [0.0, shift]
    acc = ContourAccuracy(AXIS, 0.2, SQUARE, found, z_top_m=0.01, offset_m=0.002, height_m=0.003)
    budget = acc.figures(0.0)["budget"]
    assert budget["vision_max_mm"] == pytest.approx(0.1, abs=1e-3)
    # the path frame is the cell frame shifted by q7 on this belt: at q7_frame = 0.2 m
    # a point of the cell frame is 0.2 m less in x in the path frame
    for p in _along(SQUARE, 0.002, 0.013):
        ref = p + [-0.2, shift, 0.0]  # made from the found contour: exact against it
        tool = p + [-0.2, 0.0, 0.0]  # and the tool exactly at the true offset
        assert acc.add(tool.tolist(), ref.tolist()) == pytest.approx(0.0, abs=1e-9)
    fig = acc.figures(0.0)
    assert fig["D_part_max_mm"] == pytest.approx(0.0, abs=1e-6)
    assert fig["budget"]["path_max_mm"] == pytest.approx(0.0, abs=1e-6)


def test_a_tool_too_low_and_too_far_out_adds_up():
    acc = ContourAccuracy(AXIS, 0.0, SQUARE, SQUARE, z_top_m=0.0, offset_m=0.0, height_m=0.0)
    for p in _along(SQUARE, 0.0, 0.0, 10):
        acc.add((p + [0.0, -0.0003, -0.0004]).tolist(), p.tolist())  # 0.3 out, 0.4 down
    fig = acc.figures(0.5)
    assert fig["D_part_max_mm"] == pytest.approx(0.5, abs=1e-6)
    assert fig["D_part_p95_mm"] == pytest.approx(0.5, abs=1e-6)
    assert fig["budget"]["tracking_max_mm"] == 0.5
    unknown = ContourAccuracy(AXIS, 0.0, None, SQUARE, 0.0, 0.0, 0.0)
    assert unknown.add([0.02, 0.0, 0.0], [0.02, 0.0, 0.0]) is None
    assert unknown.figures(None)["D_part_max_mm"] is None
    unknown.add_robot([0.02, -0.001, 0.0])
    assert unknown.figures(None)["D_part_robot_max_mm"] == pytest.approx(1.0)
