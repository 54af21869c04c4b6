"""A case's set-up from its scene: the arm's configuration K, the relay, the control
cycle, the joints' envelope, and the scene's path sampled back to back."""

from __future__ import annotations

import numpy as np

from control.configuration import choose_config
from control.cycle import ControlCycle
from control.joint_envelope import JointEnvelope
from control.path import PreparedSegment, SplinePath, prepare_segment
from control.program_device import ARM_Q7_M
from control.relay import Relay
from twin.files.scene import Scene
from twin.plants.base import reference_shaper
from twin.runfolder.layout import CASES

__all__ = ["CASES", "build_cycle", "initial_config", "scene_path", "scene_relay"]


"""The cases a run may hold: q7 held (the paper's baseline), moved by the relay (the
paper's system) and planned ahead with the relay its guard (:mod:`control.q7_plan`)."""


def initial_config(scene: Scene, stretch_m: float = 0.05) -> tuple[int, int, int]:
    """K from the scene, or chosen automatically over the first ``stretch_m`` of the path."""
    if scene.control.config is not None:
        return scene.control.config
    path = SplinePath()
    path.append(scene.segments[0].waypoints)
    n = int(np.searchsorted(path.s_list, stretch_m)) + 1
    r = scene.axis.to_base(np.asarray(path.r_list[:n]), scene.q7_start_m)
    a = scene.axis.rotate(np.asarray(path.a_list[:n]))
    b = scene.axis.rotate(np.asarray(path.b_list[:n]))
    return choose_config(scene.robot.geometry, scene.limits, r, a, b, scene.q7_start_m).config


def scene_relay(scene: Scene) -> Relay:
    """The scene's switch and relay (its deadband, dwell, hysteresis, acceleration and
    slope: :class:`control.relay.Relay`)."""
    c = scene.control
    return Relay(
        c.v7_m_s,
        c.deadband,
        dt_s=c.dt_s,
        dwell_s=c.reversal_dwell_s,
        hysteresis=c.direction_hysteresis,
        accel_m_s2=c.relay_accel_m_s2,
        slope_full=c.relay_slope_full,
    )


def build_cycle(scene: Scene, config: tuple[int, int, int], hold_q7: bool) -> ControlCycle:
    """The scene's control cycle for configuration K (``hold_q7``: the baseline)."""
    c = scene.control
    return ControlCycle(
        scene.robot.geometry,
        scene.limits,
        c.thresholds,
        config,
        scene.axis,
        scene_relay(scene),
        c.dq7_m,
        c.dt_s,
        hold_q7=hold_q7,
        q7_lead_s=c.arm_q7_lead_s,
    )


def _joint_envelope(scene: Scene, config: tuple[int, int, int]) -> JointEnvelope | None:
    """The arm's speed cap along the path (:mod:`control.joint_envelope`), from the
    limits the reference shaping keeps (the joints' speeds, their acceleration over
    ``[lockstep] accel_time_s``); None where the program device has no acceleration limit
    to brake for it with (the paper's constant speed)."""
    c = scene.control
    if c.path_accel_m_s2 is None:
        return None
    shaper = reference_shaper(scene, hardware=True)  # (its limits)
    return JointEnvelope(
        scene.robot.geometry,
        config,
        scene.axis,
        shaper.v_max,
        shaper.a_max,
        c.path_accel_m_s2,
        c.tool_speed_m_s,
        c.v7_m_s,
        2.0 * ARM_Q7_M,  # (the window's taken again once q7 has moved this far)
    )


def scene_path(scene: Scene) -> SplinePath:
    """The scene's own segments as one finished path (no camera's path between them):
    what a study of the path alone, a benchmark or a test plans over."""
    path = SplinePath()
    _, sampled = _sampled_back_to_back(scene)
    for seg in scene.segments:
        if id(seg) in sampled:
            path.attach(sampled[id(seg)])
    path.finish()
    return path


def _sampled_back_to_back(scene: Scene) -> tuple[float, dict[int, PreparedSegment]]:
    """The static segments' length back to back (an estimate for the progress bar and
    the time limit: the camera's paths come between them), and each segment so sampled
    by its ``id`` (a segment that only returns to where the last ended, a camera's path
    coming between, is left out)."""
    path = SplinePath()
    sampled: dict[int, PreparedSegment] = {}
    for seg in scene.segments:
        w = seg.waypoints
        if path.length_m > 0 and all(np.allclose(r, path.r_list[-1]) for r in w.r):
            continue  # it only returns to where the last ended (a camera path comes between)
        prepared = prepare_segment(path.end(), w)
        path.attach(prepared)
        sampled[id(seg)] = prepared
    return path.length_m, sampled
