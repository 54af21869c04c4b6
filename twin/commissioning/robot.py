"""The robot checked without moving it: the controller's program answering (MXT's
command 0, which asks for the joints and commands nothing), its counters, the joints
read against the scene's limits, the TCP where the twin would put it, and the move the
run would make from there to the path's start. No move packet (command 1) and no end
packet (command 255: it would end the program's Mxt) is ever sent."""

from __future__ import annotations

import math
import time

import numpy as np

from control.errors import TwincellError
from control.kinematics import fk
from hardware.melfa import MelfaLink
from twin.commissioning.verdicts import Verdict, failed, passed
from twin.files.scene import Scene
from twin.files.tables import DivergenceSettings
from twin.plants.start import SETTLE_S

__all__ = ["LISTEN_PERIODS", "check_robot"]

LISTEN_PERIODS = 50
"""Command-0 exchanges after the first answer: the replies' share and their counters."""


def check_robot(scene: Scene, uri: str) -> list[Verdict]:
    """The verdicts on the robot at ``uri`` (``melfa://HOST:PORT`` or ``emulator``)."""
    from twin.plants.devices import open_scene_robot

    try:
        device = open_scene_robot(scene, uri)
    except TwincellError as e:
        return [failed("robot: address", str(e), "give it as melfa://HOST:PORT")]
    link = device.driver
    try:
        out = [passed("robot: address", f"{link.peer[0]}:{link.peer[1]} (UDP)")]
        J = _first_answer(link, out)
        if J is None:
            return out
        out.append(_listening(link))
        q = scene.robot.joint_map.to_model(J)
        out += _joints(scene, q)
        out.append(_tcp(scene, q))
        out.append(_to_the_start(scene, q))
        return out
    finally:
        device.close()  # (the socket closed: no end packet, which would end the Mxt)


def _first_answer(link: MelfaLink, out: list[Verdict]):
    """The controller's joints J1..J6 [rad] from its first reply to command 0, or None
    with the verdict that says why there was none."""
    J = None
    for _ in range(max(3, round(1.0 / link.period_s))):  # a second of asking
        J = link.poll()
        if J is not None:
            break
    if J is None:
        where = f"{link.peer[0]}:{link.peer[1]}"
        if link.last_foreign is not None:
            host, port = link.last_foreign
            out.append(
                failed(
                    "robot: program",
                    f"no reply from {where}; datagrams came from {host}:{port} instead",
                    f"the controller answers from port {port}: give "
                    f"melfa://{link.peer[0]}:{port}, or set the program's port (ENET:1, "
                    "docs/hardware.md) to the one asked for",
                )
            )
        elif link.stats.garbage:
            out.append(
                failed(
                    "robot: program",
                    f"{where} answers, but not as MXT ({link.stats.garbage} datagrams "
                    "that are not its 196-byte packets)",
                    "this is not the controller's real-time port: the program's ENET:1 "
                    "line names it (10000 by default)",
                )
            )
        else:
            out.append(
                failed(
                    "robot: program",
                    f"no answer from {where} in {link.stats.sent} requests",
                    "start the controller program (automatic mode, servo on, the program "
                    "running its Mxt line); check the PC is on the controller's network "
                    "(ping it) and the address and port",
                )
            )
        return None
    c = link.last_reply
    out.append(
        passed(
            "robot: program",
            f"answers command 0 (CCount {c.ccount}, TCount {c.tcount}; "
            f"{link.stats.sent} request{'s' if link.stats.sent > 1 else ''} to the first)",
        )
    )
    return J


def _listening(link: MelfaLink) -> Verdict:
    """A second of command 0 at the controller's period: the replies' share, their
    round trip, the controller's own count of communications not made."""
    tcount0 = link.last_reply.tcount
    trips = []
    got = 0
    for _ in range(LISTEN_PERIODS):
        t0 = time.monotonic()
        if link.poll() is not None:
            got += 1
            trips.append(time.monotonic() - t0)
        time.sleep(max(0.0, link.period_s - (time.monotonic() - t0)))
    missed = (link.last_reply.tcount - tcount0) & 0xFFFF
    trip = f"round trip median {1000 * float(np.median(trips)):.2f} ms" if trips else ""
    found = f"{got} of {LISTEN_PERIODS} replies, {trip}, TCount +{missed}"
    if got < 0.9 * LISTEN_PERIODS:
        return Verdict(
            "robot: link",
            "warn",
            found,
            "replies are lost: a switch or a busy network between the PC and the "
            "controller; use a direct cable",
        )
    return passed("robot: link", found)


def _joints(scene: Scene, q: np.ndarray) -> list[Verdict]:
    """Each joint against the scene's limits, its margin to the nearer one."""
    lo, hi = scene.limits.lower, scene.limits.upper
    out = []
    for j in range(6):
        deg, lo_d, hi_d = (math.degrees(v) for v in (q[j], lo[j], hi[j]))
        margin = min(deg - lo_d, hi_d - deg)
        found = f"q{j + 1} = {deg:+.1f} deg in [{lo_d:.0f}, {hi_d:.0f}], margin {margin:.1f}"
        if margin < 0:
            out.append(
                failed(
                    f"robot: q{j + 1}",
                    found,
                    f"jog q{j + 1} inside its limits from the teach pendant: the run "
                    "refuses a stance outside them",
                )
            )
        else:
            out.append(passed(f"robot: q{j + 1}", found))
    return out


def _tcp(scene: Scene, q: np.ndarray) -> Verdict:
    """The TCP of the joints read, in the robot's base frame (where the twin puts it)."""
    pose = fk(scene.robot.geometry, q)
    r = 1000.0 * pose.r
    a = pose.a
    return passed(
        "robot: TCP",
        f"({r[0]:+.1f}, {r[1]:+.1f}, {r[2]:+.1f}) mm in the base frame, tool axis "
        f"({a[0]:+.2f}, {a[1]:+.2f}, {a[2]:+.2f}): compare it with the pendant's",
    )


def _to_the_start(scene: Scene, q: np.ndarray) -> Verdict:
    """The joint-space move a run would make from ``q`` to the path's start: the largest
    joint travel and how long it takes at the lockstep's bring speed."""
    from twin.case.setup import build_cycle, initial_config, scene_path

    config = initial_config(scene)
    try:
        start = build_cycle(scene, config, False).step(
            scene_path(scene).sample(0.0)[0], scene.q7_start_m, scene.q7_start_m
        )
    except TwincellError as e:
        return failed("robot: to the start", str(e), "check the scene's first segment")
    if start.q is None:
        return failed(
            "robot: to the start",
            "the path's first point is out of the arm's reach",
            "check the scene's first segment and the axis's start",
        )
    dq = np.abs(np.asarray(start.q[:6]) - q[:6])
    j = int(np.argmax(dq))
    dt = scene.control.dt_s
    frac = (scene.lockstep or DivergenceSettings()).bring_speed_frac
    step = np.asarray(scene.robot.qd_max_rad_s) * dt
    periods = math.ceil(float(np.max(dq / (frac * step))))
    seconds = math.ceil(1.5 * periods) * dt + SETTLE_S
    p0, p1 = fk(scene.robot.geometry, q).r, fk(scene.robot.geometry, np.asarray(start.q)).r
    return Verdict(
        "robot: to the start",
        "pass",
        f"the run moves the arm on its own from here: q{j + 1} the most, "
        f"{math.degrees(dq[j]):.1f} deg; the TCP {1000 * np.linalg.norm(p1 - p0):.0f} mm, "
        f"in {seconds:.1f} s at {frac:g} of the joints' speeds (K = {config})",
    )
