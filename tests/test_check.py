"""``twincell check``: the emulated cell passes with its table; a controller answering
from another port, a port nothing listens on and a board with a latched fault each fail
with one line that says what to do, exit non-zero and no traceback; and in every one of
them no motion command reaches the controller (the emulator counts every packet's
Command)."""

from __future__ import annotations

import json
import socket
import threading
import time

from hardware.conveyor import ConveyorLink
from hardware.conveyor_emulator import ConveyorEmulator
from hardware.melfa_emulator import MelfaEmulator
from hardware.mxt import CMD_MOVE, CMD_NONE, MxtPacket, joints_to_dat
from scenes import SCENES_DIR
from twin.cli import main
from twin.files.scene import load_scene
from twin.plants.devices import robot_emulation

from .conveyorboard import DT, drive, started

SCENE = SCENES_DIR / "rv2fb_cell.toml"


def _check(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["check", str(SCENE), *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _emulated_controller() -> MelfaEmulator:
    e = robot_emulation(load_scene(SCENE))
    return MelfaEmulator(e.J_start_rad, e.J_min_rad, e.J_max_rad, e.qd_max_rad_s)


def test_the_emulated_cell_passes_and_prints_its_table(capsys):
    code, out, err = _check(capsys, "--robot", "emulator", "--conveyor", "emulator")
    assert code == 0, out
    lines = out.splitlines()
    assert lines[0].startswith("twincell check of") and lines[-1].startswith("all pass")
    rows = [line for line in lines[1:-1] if not line.startswith(" ")]
    assert all(r.split()[0] in ("PASS", "WARN", "skip") for r in rows), out
    for item in ("robot: program", "robot: q6", "robot: to the start", "conveyor: build"):
        assert any(item in r and r.startswith("PASS") for r in rows), (item, out)
    assert "Traceback" not in err


def test_the_json_says_the_same(capsys):
    code, out, _ = _check(capsys, "--conveyor", "emulator", "--json")
    report = json.loads(out)
    assert code == 0 and report["pass"] is True
    items = {v["item"]: v["status"] for v in report["verdicts"]}
    assert items["robot"] == "skip" and items["conveyor: faults"] == "pass"


def test_no_motion_command_reaches_the_controller(capsys):
    with _emulated_controller() as emu:
        code, out, _ = _check(capsys, "--robot", f"melfa://127.0.0.1:{emu.address[1]}")
        assert code == 0, out
        assert emu.commands[CMD_NONE] > 10  # (it was asked, period after period)
        assert set(emu.commands) == {CMD_NONE}, emu.commands
        assert not emu.active and emu.alarm is None


def test_the_rule_on_motion_commands_sees_one():
    """(the emulator's count is what the test above trusts: a move shows in it)"""
    with _emulated_controller() as emu, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(1.0)
        packet = MxtPacket(command=CMD_MOVE, send_type=2, recv_type=2, dat=joints_to_dat(emu.J))
        s.sendto(packet.encode(), emu.address)
        s.recvfrom(2048)
        assert emu.commands[CMD_MOVE] == 1


class _AnswersFromAnotherPort:
    """A controller that takes packets on one port and answers from another (as one whose
    program's ENET line names a port other than the one given)."""

    def __init__(self) -> None:
        self.inbox = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.inbox.bind(("127.0.0.1", 0))
        self.inbox.settimeout(0.05)
        self.outbox = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.outbox.bind(("127.0.0.1", 0))
        self.port, self.other = self.inbox.getsockname()[1], self.outbox.getsockname()[1]
        self.commands: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        deadline = time.monotonic() + 60.0  # (bounded)
        while not self._stop.is_set() and time.monotonic() < deadline:
            try:
                data, addr = self.inbox.recvfrom(2048)
            except TimeoutError:
                continue
            p = MxtPacket.decode(data)
            self.commands.append(p.command)
            reply = MxtPacket(
                command=p.command, recv_type=p.recv_type, dat=joints_to_dat([0.0] * 6)
            )
            self.outbox.sendto(reply.encode(), addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.inbox.close()
        self.outbox.close()


def test_a_controller_answering_from_another_port_fails_naming_it(capsys):
    fake = _AnswersFromAnotherPort()
    try:
        code, out, err = _check(capsys, "--robot", f"melfa://127.0.0.1:{fake.port}")
    finally:
        fake.close()
    assert code == 1 and "Traceback" not in err
    failed = [line for line in out.splitlines() if line.startswith("FAIL")]
    assert len(failed) == 1 and "robot: program" in failed[0], out
    assert f"127.0.0.1:{fake.other} instead" in failed[0]
    assert f"melfa://127.0.0.1:{fake.other}" in out  # what to do
    assert fake.commands and set(fake.commands) == {CMD_NONE}


def test_a_port_nothing_listens_on_fails_saying_what_to_do(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, out, err = _check(capsys, "--robot", f"melfa://127.0.0.1:{port}")
    assert code == 1 and "Traceback" not in err
    failed = [line for line in out.splitlines() if line.startswith("FAIL")]
    assert len(failed) == 1 and f"no answer from 127.0.0.1:{port}" in failed[0], out
    assert "start the controller program" in out


def test_a_board_with_a_latched_fault_fails_saying_what_to_do(capsys):
    with ConveyorEmulator(report_ms=2.0, dtr_reset=False) as emu:
        link = ConveyorLink(emu.port, period_s=DT)
        started(link)
        drive(link, emu, lambda t: 0.0, 0.2)
        time.sleep(0.4)  # silent: the board's watchdog stops it, and keeps the fault
        link.close()
        code, out, err = _check(capsys, "--conveyor", f"serial://{emu.port}")
        assert emu.truth() is not None
    assert code == 1 and "Traceback" not in err
    failed = [line for line in out.splitlines() if line.startswith("FAIL")]
    assert len(failed) == 1 and "latched from before: watchdog" in failed[0], out
    assert "--clear-faults" in out


def test_the_camera_s_frames_are_read_against_its_calibration(capsys, tmp_path):
    """A picture of the calibration's size passes and is saved; one of another size fails
    naming both sizes."""
    import cv2
    import numpy as np

    picture = SCENES_DIR.parent / "docs" / "images" / "default_job_part1_camera.png"
    code, out, _ = _check(capsys, "--camera", f"file:{picture}", "-o", str(tmp_path))
    assert code == 0, out
    assert any(r.startswith("PASS") and "camera: frames" in r for r in out.splitlines())
    assert cv2.imread(str(tmp_path / "check_frame.png")).shape == cv2.imread(str(picture)).shape
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((480, 640, 3), np.uint8))
    code, out, err = _check(capsys, "--camera", f"file:{small}", "-o", str(tmp_path))
    assert code == 1 and "Traceback" not in err
    failed = [line for line in out.splitlines() if line.startswith("FAIL")]
    assert len(failed) == 1 and "640 x 480" in failed[0] and "1280 x 960" in failed[0], out
