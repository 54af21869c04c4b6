"""The runs' MCAP recordings (twin/recording): the cell's frames, a recording read back
against the run's own record, a run killed with SIGKILL, the live view over Foxglove's
WebSocket protocol. (The default job's recordings, twin alone and synchronized, are
checked in tests/test_default_job_synchronized.py, beside the runs that make them.)"""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from control.kinematics import fk
from scenes import SCENES_DIR
from twin.cli import main
from twin.files.scene import load_scene
from twin.recording import CaseRecording
from twin.recording.frames import CellFrames, quat_from_matrix
from twin.recording.model import cell_model
from twin.recording.packing import SignalPacker, TransformsPacker, slot_values
from twin.recording.schemas import SIGNALS, message_classes
from twin.runfolder.layout import CSV_COLUMNS

from .mcapcheck import check_case, compose, csv_rows, matrix_from_quat, read_mcap, read_truncated

PAPER = SCENES_DIR / "paper_sim.toml"
CELL = SCENES_DIR / "rv2fb_cell.toml"
ROOT = Path(__file__).resolve().parents[1]


def test_the_arm_frames_compose_to_the_forward_kinematics():
    rng = np.random.default_rng(0)
    for path in (CELL, PAPER):  # (a conveyor; a rail, whose base rides q7)
        scene = load_scene(path)
        geom, c = scene.robot.geometry, np.asarray(scene.axis.direction)
        frames = CellFrames(cell_model(scene))
        for _ in range(200):
            q, q7 = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-0.5, 0.5)
            tree = frames.still((0, 0.0)) + frames.moving(q, q7, (0, 0.0))
            base = compose(tree, "base")
            assert np.allclose(base[:3, 3], q7 * c if frames.rail else 0.0, atol=1e-12)
            T = np.linalg.inv(base) @ compose(tree, "tcp")
            pose = fk(geom, q)
            assert np.allclose(T[:3, 3], pose.r, atol=1e-12)
            assert np.allclose(T[:3, 1], pose.a, atol=1e-12)
            assert np.allclose(T[:3, 2], pose.b, atol=1e-12)
            wrist = np.linalg.inv(base) @ compose(tree, "link4")
            assert np.allclose(wrist[:3, 3], pose.wrist, atol=1e-12)
            # the path frame where the axis puts the path: to_base of its origin
            path = np.linalg.inv(base) @ compose(tree, "path")
            assert np.allclose(path[:3, 3], scene.axis.to_base(np.zeros(3), q7), atol=1e-12)
            assert np.allclose(path[:3, :3], scene.axis.R_base_path, atol=1e-12)


def test_quaternions_round_trip_every_rotation():
    rng = np.random.default_rng(1)
    turns = [np.diag(d) for d in ([1, -1, -1], [-1, 1, -1], [-1, -1, 1])]  # (half turns)
    for R in [*turns, *(_random_rotation(rng) for _ in range(300))]:
        quat = quat_from_matrix(R)
        assert abs(np.linalg.norm(quat) - 1.0) < 1e-12 and quat[3] >= 0.0
        assert np.allclose(matrix_from_quat(quat), R, atol=1e-12)


def _random_rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def test_packed_transforms_are_what_the_sdk_encodes():
    """A batch of /tf messages packed with numpy (twin/recording/packing) decodes with
    protobuf to what Foxglove's SDK encodes for the same frames, stamps of every length
    (a zero second, a zero nanosecond, the most seconds the SDK takes) and both trees."""
    from foxglove import messages as m
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    # the message class from the schema the SDK itself puts in a recording
    schema = m.FrameTransforms.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(f)
    FrameTransforms = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))

    scene = load_scene(CELL)
    frames = CellFrames(cell_model(scene))
    slots = frames.slots(1) + frames.slots(None, "robot/")
    rng = np.random.default_rng(2)
    B = 64
    t_ns = [0, 1, 127, 128, 999_999_999, 10**9, 10**9 + 1, (2**32 - 1) * 10**9 + 5] + [
        int(v) for v in rng.integers(0, 10**12, B - 8)
    ]
    q, q7 = rng.uniform(-np.pi, np.pi, (B, 6)), rng.uniform(-0.5, 0.5, B)
    travel = rng.uniform(-0.5, 0.5, B)
    P, Q = slot_values(slots, frames.c, q, q7, travel)
    names = [(s.parent, s.child) for s in slots]
    packed = TransformsPacker().pack(t_ns, names, P, Q)
    assert len(packed) == B
    for k in range(B):
        ours = FrameTransforms.FromString(packed[k])
        sdk = m.FrameTransforms(
            transforms=[
                m.FrameTransform(
                    timestamp=m.Timestamp(t_ns[k] // 10**9, t_ns[k] % 10**9),
                    parent_frame_id=parent,
                    child_frame_id=child,
                    translation=m.Vector3(x=p[0], y=p[1], z=p[2]),
                    rotation=m.Quaternion(x=r[0], y=r[1], z=r[2], w=r[3]),
                )
                for parent, child, p, r in frames.moving(q[k], q7[k], (1, q7[k] - travel[k]))
                + frames.moving(q[k], q7[k], None, "robot/")
            ]
        ).encode()
        theirs = FrameTransforms.FromString(sdk)
        assert len(ours.transforms) == len(theirs.transforms) == len(slots)
        for a, b in zip(ours.transforms, theirs.transforms, strict=True):
            assert (a.timestamp.seconds, a.timestamp.nanos) == (
                b.timestamp.seconds,
                b.timestamp.nanos,
            )
            assert (a.parent_frame_id, a.child_frame_id) == (b.parent_frame_id, b.child_frame_id)
            for u, v in ((a.translation, b.translation), (a.rotation, b.rotation)):
                assert np.allclose([u.x, u.y, u.z], [v.x, v.y, v.z], rtol=0, atol=1e-15)
            assert abs(a.rotation.w - b.rotation.w) <= 1e-15


def test_packed_signals_are_what_protobuf_encodes():
    """A batch of rows with NaN cells scattered, whole NaN groups and a value beyond a
    float's range: each packed signal decodes to what protobuf's own message of it
    holds, a NaN cell unset, a float beyond range infinite."""
    classes = message_classes()
    rng = np.random.default_rng(3)
    B = 200
    rows = rng.normal(0.0, 10.0, (B, len(CSV_COLUMNS)))
    rows[rng.random(rows.shape) < 0.2] = np.nan
    rows[: B // 2, [CSV_COLUMNS.index(f"q{i}_robot_rad") for i in range(1, 7)]] = np.nan
    rows[5, CSV_COLUMNS.index("U1_V")] = 1e300
    rows[6, CSV_COLUMNS.index("I2_A")] = -1e300
    for sig in SIGNALS:
        packed = SignalPacker(sig, CSV_COLUMNS).pack(rows)
        cls = classes[sig.topic]
        for k in range(B):
            ours = cls.FromString(packed[k])
            theirs = cls()
            for name in sig.fields:
                v = rows[k, CSV_COLUMNS.index(name)]
                if not np.isnan(v):
                    setattr(theirs, name, v)
            for name, cols in sig.groups:
                values = [rows[k, CSV_COLUMNS.index(c)] for c in cols]
                if not np.isnan(values).any():
                    getattr(theirs, name).extend(values)
            assert ours == cls.FromString(theirs.SerializeToString()), (sig.topic, k)
            if sig.topic == "/drives" and k in (5, 6):
                assert np.isinf(ours.U1_V if k == 5 else ours.I2_A)


def test_a_kinematic_run_is_recorded_whole(tmp_path):
    """paper_sim on the rail: every channel decodes, with the period's counts and times,
    the frames the forward kinematics of the joints logged, the events events.jsonl's."""
    assert main(["run", str(PAPER), "--kinematic", "-o", str(tmp_path)]) == 0
    scene = load_scene(PAPER)
    held = check_case(tmp_path, "held", scene)
    assert len(held["/events"]) > 10  # (the held case runs into its limits)
    system = check_case(tmp_path, "system", scene)
    q7 = [c.q7_m for _, _, c in system["/control"]]
    assert max(q7) - min(q7) > 1.0  # (the rail moved, the base with it: checked per frame)
    page = (tmp_path / "report.html").read_text()
    assert "<h2>Recordings</h2>" in page and "<code>system.mcap</code>" in page


@pytest.mark.parametrize(
    "extra, said",
    [
        (["--mcap-hz", "0"], "--mcap-hz: expected a positive rate"),
        (["--live", "--live-port", "70000"], "--live-port: expected 0..65535"),
        (["--live", "--no-mcap"], "--live serves what the recording makes"),
    ],
)
def test_bad_recording_options_are_one_line_and_no_run_folder(tmp_path, capsys, extra, said):
    out = tmp_path / "run"
    assert main(["run", str(PAPER), "--kinematic", *extra, "-o", str(out)]) == 1
    assert said in capsys.readouterr().err
    assert not out.exists()


def test_on_a_wall_clock_the_loop_never_waits_for_the_recording(tmp_path):
    """The recording process stopped (SIGSTOP) while a lockstep case sends its periods:
    each call returns (the pipe full, the periods are dropped and counted), the events
    wait and are all written once it goes on; what was sent is in the file."""
    scene = load_scene(CELL)
    rec = CaseRecording(scene, "system", tmp_path / "system.mcap", 1, wall_clock=True)
    pid = rec._proc.pid
    os.kill(pid, signal.SIGSTOP)
    # (were a call to wait, the process would go on after 60 s, and nothing be dropped)
    guard = threading.Timer(60.0, os.kill, (pid, signal.SIGCONT))
    guard.start()
    try:
        row = [0.0] * len(CSV_COLUMNS)
        n = 20000
        for k in range(n):
            row[0] = k * scene.control.dt_s
            rec.period(k, row[0], row, None)
            if k % 2000 == 0:
                rec.event(row[0], {"kind": "jump", "time_s": row[0], "detail": f"at {k}"})
        assert rec.dropped > 0
    finally:
        guard.cancel()
        os.kill(pid, signal.SIGCONT)
    dropped = rec.dropped
    summary = rec.close()
    assert summary["dropped"] == dropped
    msgs = read_mcap(tmp_path / "system.mcap")
    assert len(msgs["/control"]) == n - dropped
    assert [m.message for _, _, m in msgs["/events"]] == [
        f"jump: at {k}" for k in range(0, n, 2000)
    ]


def test_no_recording_with_no_mcap(tmp_path):
    assert main(["run", str(PAPER), "--kinematic", "--no-mcap", "-o", str(tmp_path)]) == 0
    assert not list(tmp_path.glob("*.mcap"))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "recording" not in summary["cases"]["system"]
    assert "<h2>Recordings</h2>" not in (tmp_path / "report.html").read_text()


def test_a_run_killed_with_sigkill_leaves_a_readable_recording(tmp_path):
    """The whole process group killed halfway (the run and its recording's process): the
    file is read, record by record, up to where it breaks off, and what it holds is the
    run's, in order."""
    cmd = [sys.executable, "-m", "twin.cli.launch", "run", str(PAPER), "--kinematic", "-j", "1"]
    cmd += ["--mcap-hz", "1000", "-o", str(tmp_path)]  # (every period: the file grows fast)
    p = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    held = tmp_path / "held.mcap"
    deadline = time.monotonic() + 300.0
    try:
        while time.monotonic() < deadline and p.poll() is None:
            # a recorded period is some 400 B of the file (zstd): killed at 400 kB, the
            # run had written ~1000 periods, the count asserted below, and a clean CI run
            # read 997; at 800 kB it is ~2000, more than a whole chunk's margin
            if held.exists() and held.stat().st_size > 800_000:
                break
            time.sleep(0.02)
        assert p.poll() is None, "the run ended before it could be killed"
        os.killpg(p.pid, signal.SIGKILL)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(30)
    msgs, ended = read_truncated(held)
    assert ended is not None  # (cut off: no footer)
    control = [m for _, m in msgs["/control"]]
    assert len(control) > 1000
    dt = load_scene(PAPER).control.dt_s
    t = np.array([c.t_s for c in control])
    assert np.allclose(t, dt * np.arange(len(t)), atol=1e-9)  # every period, in order
    assert abs(len(msgs["/tf"]) - len(control)) <= 5  # (a chunk holds every channel's)
    head, cells = csv_rows(tmp_path / "held.csv")
    n = min(len(cells), len(control))
    q7 = cells[:n, head.index("q7_m")]
    assert np.allclose([c.q7_m for c in control[:n]], q7, rtol=1e-8, atol=1e-12)


def test_the_live_view_serves_the_channels_and_takes_nothing(tmp_path):
    """A Foxglove WebSocket client connects to --live during a twin run: the server
    offers no way in (no publishing, parameters or services), advertises the channels,
    and sends messages on those subscribed; what the client sends changes nothing."""
    websockets = pytest.importorskip("websockets.sync.client")
    cmd = [sys.executable, "-u", "-m", "twin.cli.launch", "run", str(CELL), "-j", "1"]
    cmd += ["--live", "--live-port", "0", "-o", str(tmp_path)]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        uri = _live_address(p)
        got = _watch(websockets, uri)
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
        out, _ = p.communicate(timeout=120)
    info, channels, counts, control_t = got
    assert not set(info.get("capabilities", [])) & {
        "clientPublish",
        "parameters",
        "parametersSubscribe",
        "services",
        "connectionGraph",
        "assets",
    }, info
    topics = {c["topic"] for c in channels}
    want = {"/tf", "/control", "/deviation", "/drives", "/joints", "/cell", "/events"}
    assert want <= topics, topics
    assert counts["/tf"] > 10 and counts["/control"] > 10, counts
    assert all(b > a for a, b in zip(control_t, control_t[1:], strict=False))
    # the case ran on after the client's attempts, and ended by the SIGTERM, recorded
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["cases"]["system"]["end"]["how"] == "terminated", out[-2000:]
    assert summary["cases"]["system"]["recording"]["dropped"] == 0


def _live_address(p) -> str:
    """The live view's address, as the run prints it (the system case's, after held)."""
    deadline = time.monotonic() + 300.0
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        if not line:
            raise AssertionError("the run ended without a live view")
        m = re.search(r"live view of the system case: (ws://\S+)", line)
        if m:
            return m.group(1)
    raise AssertionError("no live view within 300 s")


def _watch(websockets, uri: str):
    """Connect, read the server's info and channels, subscribe to all, try to publish,
    and count what comes until 30 periods have: (info, channels, counts by topic, /control's
    t_s in order)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    with websockets.connect(
        uri, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=30
    ) as ws:
        info, channels = None, {}
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (info is None or len(channels) < 5):
            msg = json.loads(ws.recv(timeout=30))
            if msg["op"] == "serverInfo":
                info = msg
            elif msg["op"] == "advertise":
                channels.update({c["id"]: c for c in msg["channels"]})
        assert info is not None
        subs = [{"id": i, "channelId": cid} for i, cid in enumerate(channels)]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        by_sub = {s["id"]: channels[s["channelId"]] for s in subs}
        # what a client could try: its own channel, a message on it, a parameter
        ws.send(
            json.dumps(
                {
                    "op": "advertise",
                    "channels": [{"id": 7, "topic": "/q7", "encoding": "json", "schemaName": "x"}],
                }
            )
        )
        ws.send(b"\x01" + struct.pack("<I", 7) + b'{"q7_m": 0.5}')
        ws.send(json.dumps({"op": "setParameters", "parameters": [{"name": "v7", "value": 9}]}))
        control = by_sub[next(i for i, c in by_sub.items() if c["topic"] == "/control")]
        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(control["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        Control = message_factory.GetMessageClass(pool.FindMessageTypeByName(control["schemaName"]))
        counts: dict[str, int] = {}
        control_t: list[float] = []
        # until 30 periods have come (the case first waits for its first picture's path)
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline and len(control_t) < 30:
            try:
                data = ws.recv(timeout=60)
            except TimeoutError:
                break
            if isinstance(data, str) or data[0] != 0x01:
                continue
            sub = struct.unpack_from("<I", data, 1)[0]
            topic = by_sub[sub]["topic"]
            counts[topic] = counts.get(topic, 0) + 1
            if topic == "/control":
                control_t.append(Control.FromString(data[13:]).t_s)
    return info, list(channels.values()), counts, control_t
