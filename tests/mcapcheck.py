"""Reading a run's MCAP recordings back as a user's tools do (the ``mcap`` reader and its
protobuf decoder, the schemas taken from the file), and checking one against the run's
own record: the CSV, events.jsonl, the saved pictures, and the forward kinematics of
the joints it logged (ours, and PyBullet's of the twin's URDF)."""

from __future__ import annotations

import json
import math
import tempfile
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import pybullet as pb
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from control.kinematics import fk
from twin.runfolder.layout import case_rows
from twin.sim.cell import HIDDEN_Z_M
from twin.sim.urdf import ARM_LINKS, arm_urdf

PERIODIC = ("/tf", "/control", "/deviation", "/drives", "/joints")


def matrix_from_quat(quat) -> np.ndarray:
    """A unit quaternion (x, y, z, w) as a rotation matrix (3, 3)."""
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def compose(frames, child: str, root: str = "world") -> np.ndarray:
    """The 4x4 transform of ``child`` in ``root`` through ``frames`` ((parent, child,
    translation, quaternion x y z w) each; a viewer's walk up a tree: each frame found by
    its child's name)."""
    by_child = {f[1]: f for f in frames}
    T = np.eye(4)
    name = child
    while name != root:
        if name not in by_child:
            raise KeyError(f"no frame leads from {root!r} to {child!r} (stuck at {name!r})")
        parent, _, p, quat = by_child[name]
        step = np.eye(4)
        step[:3, :3] = matrix_from_quat(quat)
        step[:3, 3] = p
        T = step @ T
        name = parent
    return T


def read_mcap(path: Path) -> dict[str, list[tuple[int, str, object]]]:
    """Every message of a finished recording, by topic: (log time [ns], schema, decoded),
    through the file's summary (the reader a viewer uses)."""
    out: dict[str, list] = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out[channel.topic].append((message.log_time, schema.name, decoded))
    return out


def read_truncated(path: Path) -> tuple[dict[str, list[tuple[int, object]]], str | None]:
    """The messages of a recording cut off anywhere (a killed run's), record by record
    from its start to where it breaks off, each decoded with its channel's schema; and
    how it ended (None: a complete file)."""
    factory = DecoderFactory()
    schemas, channels, decoders = {}, {}, {}
    out: dict[str, list] = defaultdict(list)
    ended = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                kind = type(record).__name__
                if kind == "Schema":
                    schemas[record.id] = record
                elif kind == "Channel":
                    channels[record.id] = record
                    schema = schemas[record.schema_id]
                    decoders[record.id] = factory.decoder_for(record.message_encoding, schema)
                elif kind == "Message":
                    topic = channels[record.channel_id].topic
                    out[topic].append((record.log_time, decoders[record.channel_id](record.data)))
        except Exception as e:  # (where the file breaks off)
            ended = f"{type(e).__name__}: {e}"
    return out, ended


def csv_rows(path: Path) -> tuple[list[str], np.ndarray]:
    """A case's CSV: its columns and its cells (empty: NaN); every row whole but a last
    one a kill cut short (left out: twin.runfolder.layout.case_rows)."""
    rows = case_rows(path)
    head = rows[0]
    cells = np.array([[float(v) if v else math.nan for v in r] for r in rows[1:]])
    return head, cells


def check_case(folder: Path, case: str, scene, wall_clock: bool = False) -> dict:
    """The case's recording against the run's own record (see the module's docstring);
    returns what it read, by topic, for a caller's further checks."""
    summary = json.loads((folder / "summary.json").read_text())
    rec = summary["cases"][case]["recording"]
    assert rec["file"] == f"{case}.mcap" and rec["dropped"] == 0, rec
    every = rec["every_periods"]
    msgs = read_mcap(folder / rec["file"])
    head, cells = csv_rows(folder / f"{case}.csv")
    col = {c: i for i, c in enumerate(head)}
    kept = cells[::every]
    # messages per channel as the period and the decimation say
    for topic in PERIODIC:
        assert len(msgs[topic]) == len(kept), (topic, len(msgs[topic]), len(kept))
    for topic, items in msgs.items():
        times = [t for t, _, _ in items]
        if topic in PERIODIC:
            assert all(b > a for a, b in zip(times, times[1:], strict=False)), topic
        else:
            assert times == sorted(times), topic
    control = [d for _, _, d in msgs["/control"]]
    t_csv = kept[:, col["t_s"]]
    t_rec = [c.t_s for c in control]
    assert np.allclose(t_rec, t_csv, rtol=1e-8, atol=1e-12)  # (the CSV: 9 digits)
    if not wall_clock:  # the simulated time
        assert [t for t, _, _ in msgs["/tf"]] == [round(t * 1e9) for t in t_rec]
    else:  # the monotonic clock, which moved with the periods
        times = np.array([t for t, _, _ in msgs["/tf"]]) * 1e-9
        assert abs((times[-1] - times[0]) - (t_csv[-1] - t_csv[0])) < 1.0
    for name in ("q7_m", "J1", "margin", "s_m"):
        got = np.array([getattr(c, name) for c in control])
        assert np.allclose(got, kept[:, col[name]], rtol=1e-8, atol=1e-12), name
    dev = [d for _, _, d in msgs["/deviation"]]
    if not np.isnan(kept[:, col["D_mm"]]).all():
        got = np.array([d.D_mm if d.HasField("D_mm") else math.nan for d in dev])
        assert np.allclose(got, kept[:, col["D_mm"]], rtol=1e-6, atol=1e-6, equal_nan=True)
    _check_frames(msgs, scene)
    _check_pictures(folder, case, msgs, summary["cases"][case])
    _check_events(folder, case, msgs, wall_clock)
    return msgs


def _check_frames(msgs, scene) -> None:
    """Each link's frame (through /tf from the world) against the forward kinematics of
    the joints /joints logged in the same period: every link's origin and the tool's
    axes against fk's points (SPEC section 2: the elbow, the wrist centre, the TCP and
    a, b) to 1e-9 m, and every link's whole frame against PyBullet's of the twin's URDF
    (a second implementation; it answers in single precision: 1e-6); the robot's tree,
    where there is one, against fk of its feedback."""
    geom, axis = scene.robot.geometry, scene.axis
    cid = pb.connect(pb.DIRECT)
    try:
        with tempfile.TemporaryDirectory() as tmp:  # (the URDF names no mesh files)
            path = Path(tmp) / "arm.urdf"
            path.write_text(arm_urdf(geom), encoding="utf-8")
            arm = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
        tfs, joints = msgs["/tf"], msgs["/joints"]
        step = max(1, len(tfs) // 150)
        trees = _trees(msgs)
        for k, ((t, _, _), (t2, _, j)) in enumerate(zip(tfs, joints, strict=True)):
            if k % step:
                continue
            assert t == t2
            frames = trees[k]
            q = list(j.q_rad)
            pose = fk(geom, q)
            T_base = compose(frames, "base")
            to_base = np.linalg.inv(T_base)
            origins = {
                "link1": np.zeros(3),
                "link2": np.array([0.0, 0.0, geom.L1]),
                "link3": pose.elbow,
                "link4": pose.wrist,
                "link5": pose.wrist,
                "link6": pose.wrist,
                "tcp": pose.r,
            }
            for i, v in enumerate(q):
                pb.resetJointState(arm, i, v, physicsClientId=cid)
            for link, name in enumerate(ARM_LINKS[1:]):
                T = to_base @ compose(frames, name)
                assert np.allclose(T[:3, 3], origins[name], atol=1e-9, rtol=0), name
                state = pb.getLinkState(
                    arm, link, computeForwardKinematics=True, physicsClientId=cid
                )
                R_pb = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                assert np.allclose(T[:3, 3], state[4], atol=1e-6, rtol=0), name
                assert np.allclose(T[:3, :3], R_pb, atol=1e-6, rtol=0), name
            T_tcp = to_base @ compose(frames, "tcp")
            assert np.allclose(T_tcp[:3, 1], pose.a, atol=1e-9, rtol=0)
            assert np.allclose(T_tcp[:3, 2], pose.b, atol=1e-9, rtol=0)
            if len(j.q_robot_rad):
                T_rtcp = np.linalg.inv(compose(frames, "robot/base")) @ compose(frames, "robot/tcp")
                assert np.allclose(T_rtcp[:3, 3], fk(geom, list(j.q_robot_rad)).r, atol=1e-9)
        if axis.kind != "rail":
            assert np.allclose(compose(trees[-1], "base"), np.eye(4), atol=1e-12)
        # the first part where the scene puts it at the start, the others out of the cell
        # (where the twin keeps them), as the twin shows them
        for i, placed in enumerate(scene.parts):
            at = compose(trees[0], f"part{i + 1}")[:3, 3]
            want = placed.position_m if i == 0 else (0.0, 0.0, HIDDEN_Z_M)
            assert np.allclose(at, want, atol=1e-9), (i, at)
    finally:
        pb.disconnect(cid)


def _trees(msgs) -> list[list]:
    """The whole tree at each /tf message, as a viewer keeps it: the last transform of
    each frame from /tf_static (sent when it changes) and /tf (each recorded period)."""
    latest: dict[str, tuple] = {}
    statics = list(msgs.get("/tf_static", []))
    trees = []
    for t, _, tf in msgs["/tf"]:
        while statics and statics[0][0] <= t:
            latest.update(_frames(statics.pop(0)[2]))
        latest.update(_frames(tf))
        trees.append(list(latest.values()))
    return trees


def _frames(tf) -> dict[str, tuple]:
    return {
        f.child_frame_id: (
            f.parent_frame_id,
            f.child_frame_id,
            (f.translation.x, f.translation.y, f.translation.z),
            (f.rotation.x, f.rotation.y, f.rotation.z, f.rotation.w),
        )
        for f in tf.transforms
    }


def _check_pictures(folder: Path, case: str, msgs, case_summary: dict) -> None:
    """Each picture the case took, in the recording, decodes to the PNG it saved."""
    images = msgs.get("/camera/image", [])
    captures = case_summary.get("captures", [])
    assert len(images) == len(captures), (len(images), len(captures))
    for (_, _, img), cap in zip(images, captures, strict=True):
        saved = cv2.imread(str(folder / Path(cap["image"]).name), cv2.IMREAD_UNCHANGED)
        got = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert img.format == "png" and np.array_equal(got, saved), cap["image"]
    if images:
        cal = msgs["/camera/calibration"][-1][2]
        assert cal.width > 0 and len(cal.K) == 9 and cal.frame_id == "camera"


def _check_events(folder: Path, case: str, msgs, wall_clock: bool) -> None:
    """The recording's /events are the case's lines of events.jsonl, in order."""
    lines = [json.loads(x) for x in (folder / "events.jsonl").read_text().splitlines()]
    want = []
    for e in lines:
        if e["case"] != case:
            continue
        joint = f" q{e['joint']}" if "joint" in e else ""
        detail = f": {e['detail']}" if e.get("detail") else ""
        want.append((e["time_s"], f"{e['kind']}{joint}{detail}"))
    got = msgs.get("/events", [])
    assert [m.message for _, _, m in got] == [w for _, w in want]
    if not wall_clock:
        assert [t for t, _, _ in got] == [round(w * 1e9) for w, _ in want]
    assert all(m.name == case for _, _, m in got)
