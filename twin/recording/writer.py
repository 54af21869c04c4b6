"""The recording's own process: it takes what the case loop sends (:mod:`.recorder`),
turns it into Foxglove's messages and the signals' (:mod:`.schemas`), and writes them to
the case's MCAP (zstd chunks) and, with a live view, to a Foxglove WebSocket server.

Nothing here runs in the case's process: the loop only puts tuples on a queue it never
waits on. The process ignores SIGINT and SIGTERM (the case's process ends the recording
in order, however the case ends) and finishes the file when that process has gone
(killed with SIGKILL: what was written is there up to the last complete chunk; if this
process is killed too, a reader gets the chunks before).
"""

from __future__ import annotations

import multiprocessing
import signal

if multiprocessing.parent_process() is not None:  # pragma: no cover (the recording's child)
    # ignored from before the imports below (seconds of them, where a terminal's Ctrl-C
    # to the process group would land as a traceback): the case's process ends this one
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_sig, signal.SIG_IGN)

import contextlib  # noqa: E402
import math
import os
import select
import sys
import time
from dataclasses import dataclass

import numpy as np

from twin.recording.colours import _BLUE, _GREEN, _stamp
from twin.recording.entities import _Entities
from twin.recording.frames import CellFrames
from twin.recording.packing import (
    SignalPacker,
    TransformsPacker,
    groups,
    period_array,
    placed,
    slot_values,
)
from twin.recording.schemas import SIGNALS, file_descriptor_set
from twin.recording.wire import FrameReader
from twin.signals import SIGNALS as RUN_SIGNALS

__all__ = ["CHUNK_BYTES", "LIVE_HZ", "Setup", "process_main", "serve"]

CHUNK_BYTES = 256 * 1024
"""An MCAP chunk's size before compression: what a run killed with SIGKILL can lose at
most (a reader gets every chunk before)."""

LIVE_HZ = 30.0
"""The live view's most periods a second (of wall time); the rest goes out as it comes."""

TRACE_EVERY = 5
"""The tool's trace takes every this many recorded periods' TCP."""

TRACE_PIECE_S = 1.0
"""The trace goes out in pieces of this long [s] (each an entity of its own: the
recording's size grows with the trace, not with its square)."""

_BATCH_S = 0.25
"""How long the process lets the pipe fill between reads [s]: a batch is packed at once
(:mod:`.packing`; the bigger, the cheaper a period), and a pipe of 1 MiB holds some 1000
recorded periods, seconds of any run."""

_LIVE_BATCH_S = 0.02  # (with a live view: its 30 Hz)
_LIVE_REPEAT_S = 2.0  # the cell, the path and the calibration again for a viewer that joins


@dataclass(frozen=True)
class Setup:
    """What the recording process needs: the file, the case, the cell
    (:class:`twin.recording.frames.CellModel`), the live server's address (None: no live
    view), the case's process, and whether the run is on a wall clock."""

    path: str
    case: str
    model: object
    live: tuple[str, int] | None = None
    parent_pid: int = 0
    wall_clock: bool = False  # (a lockstep run: the recording yields to the cell)


def process_main(setup: Setup, inbox, ready) -> None:
    """The recording process: :func:`serve`, then its end without the interpreter's
    teardown (the file is closed and the word sent; unloading numpy and the SDK took a
    tenth of a second that the case waited for at its close)."""
    code = 1
    try:
        serve(setup, inbox, ready)
        code = 0
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)


def serve(setup: Setup, inbox, ready) -> None:
    """The recording process's body: ``inbox`` (the reading end of the pipe, a
    multiprocessing connection) until its closing frame, or its end. ``ready`` (the
    writing end of a second pipe) is told ``("ok", live port or None)`` once the file,
    the server and the cell's geometry are made, or ``("error", why)``; and later
    ``("error", why)`` if the recording breaks off."""
    for sig in RUN_SIGNALS:  # the run's main process ends the recording (held back so far)
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, RUN_SIGNALS)
    # in lockstep, below everything else of the cell: the loop, the devices' drivers,
    # the emulators (a recording that falls behind drops periods and says so; a late
    # period is worse)
    if setup.wall_clock:
        with contextlib.suppress(OSError):
            os.nice(10)
    import foxglove
    from foxglove import mcap as fmcap

    options = fmcap.MCAPWriteOptions(
        compression=fmcap.MCAPCompression.Zstd,
        chunk_size=CHUNK_BYTES,
        compression_level=1,  # (zstd's fastest: half the default's time, 1 % larger)
        compression_threads=0,
        profile="",
    )
    writer = server = None
    try:
        try:  # (the file's folder gone, the port taken, ...)
            rec_ctx = foxglove.Context()
            writer = foxglove.open_mcap(
                setup.path, allow_overwrite=True, context=rec_ctx, writer_options=options
            )
            outs = [_Out(rec_ctx)]
            if setup.live is not None:
                live_ctx = foxglove.Context()
                host, port = setup.live
                server = foxglove.start_server(
                    name=f"twincell {setup.case}",
                    host=host,
                    port=port,
                    context=live_ctx,
                    capabilities=[],  # it only shows: no publishing, parameters, services
                )
                outs.append(_Out(live_ctx))
            recording = _Writer(setup, outs)
            recording.cell(0)  # (the heaviest message, made before the case starts)
        except Exception as e:
            ready.send(("error", f"{type(e).__name__}: {e}"))
            return
        ready.send(("ok", server.port if server is not None else None))
        try:
            recording.run(inbox)
        except Exception as e:  # the case goes on; its summary says the recording broke off
            ready.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        if writer is not None:
            writer.close()
        if server is not None:
            server.stop()


class _Out:
    """One sink's channels (the file's, or the live server's)."""

    def __init__(self, ctx) -> None:
        import foxglove
        from foxglove import channels as ch
        from foxglove.messages import FrameTransforms

        # a period's transforms and signals come packed (:mod:`.packing`): channels of
        # their schema that take the bytes as they are
        tf = FrameTransforms.get_schema()
        self.tf = foxglove.Channel("/tf", schema=tf, message_encoding="protobuf", context=ctx)
        self.tf_static = foxglove.Channel(
            "/tf_static", schema=tf, message_encoding="protobuf", context=ctx
        )
        self.cell = ch.SceneUpdateChannel("/cell", context=ctx)
        self.path = ch.SceneUpdateChannel("/path", context=ctx)
        self.trace = ch.SceneUpdateChannel("/tool/trace", context=ctx)
        self.contour = ch.SceneUpdateChannel("/vision/contour", context=ctx)
        self.image = ch.CompressedImageChannel("/camera/image", context=ctx)
        self.calibration = ch.CameraCalibrationChannel("/camera/calibration", context=ctx)
        self.events = ch.LogChannel("/events", context=ctx)
        data = file_descriptor_set()
        self.signals = {
            s.topic: foxglove.Channel(
                s.topic,
                schema=foxglove.Schema(name=s.full_name, encoding="protobuf", data=data),
                message_encoding="protobuf",
                context=ctx,
            )
            for s in SIGNALS
        }


class _Writer(_Entities):
    """The messages of one case, made once, logged to each sink (the live one at most
    :data:`LIVE_HZ` periods a second)."""

    def __init__(self, setup: Setup, outs: list[_Out]) -> None:
        from foxglove import messages as m

        self.m = m
        self.setup, self.outs = setup, outs
        self.model = model = setup.model
        self.col = {c: i for i, c in enumerate(model.columns)}
        self.levels = _levels()
        self.live_dt_s = 1.0 / LIVE_HZ
        self.live_last = -math.inf
        self.repeat_last = time.monotonic()
        self.statics: list[tuple[str, object, int]] = []  # (channel name, message, time)
        self.path_last: list[float] | None = None
        self.path_pieces = 0
        self.trace: list[tuple[float, float, float]] = []
        self.trace_start_ns: int | None = None
        self.trace_pieces = 0
        self.recorded = 0
        self.frames = CellFrames(model)
        self.still_part: int | None = None  # (the part whose still frames were sent)
        self.transforms = TransformsPacker()
        self.signals = [(s.topic, SignalPacker(s, model.columns)) for s in SIGNALS]
        self._q_act = [self.col[f"q{i}_act_rad"] for i in range(1, 7)]
        self._q_robot = [self.col[f"q{i}_robot_rad"] for i in range(1, 7)]
        self._r_act = [self.col[f"{c}_act_m"] for c in "xyz"]
        self._q7, self._q7_board = self.col["q7_m"], self.col["q7_conveyor_m"]

    def run(self, inbox) -> None:
        """The frames from ``inbox`` (the pipe's reading end) as they come, until the
        closing one, or the pipe's end (the case's process gone: the file is finished as
        it is)."""
        fd, frames = inbox.fileno(), FrameReader()
        parent = self.setup.parent_pid
        while True:
            ready, _, _ = select.select([fd], [], [], 0.5)
            if not ready:
                if parent and os.getppid() != parent:
                    return  # (gone, its pipe held open by a process it forked)
                self._repeat()
                continue
            try:
                data = os.read(fd, 1 << 20)
            except OSError:
                data = b""
            if not data:
                self._trace_piece(final=True)
                return
            periods: list[bytes] = []  # (packed a batch at a time: :mod:`.packing`)
            for kind, fields in frames.feed(data):
                if kind == b"p":
                    periods.append(fields[0])
                    continue
                if periods:  # (in the order they came)
                    self._periods(periods)
                    periods = []
                if kind == b"x":
                    self._trace_piece(final=True)
                    return
                getattr(self, _KINDS[kind])(*fields)
            if periods:
                self._periods(periods)
            self._repeat()
            # let the pipe fill a while: one read for many frames, and the case's writes
            # wake nobody (a reader waiting in select costs both sides a switch a frame)
            time.sleep(_LIVE_BATCH_S if len(self.outs) > 1 else _BATCH_S)

    # --- what comes -------------------------------------------------------------------

    def _periods(self, bodies: list[bytes]) -> None:
        """Recorded periods (their frames' bodies), in the order they came."""
        batch = period_array(bodies, len(self.model.columns))
        rows, t_ns = batch["row"], batch["t_ns"].tolist()
        tf = self._tf(rows, batch["part"], batch["q7_part"], t_ns)
        signals = [(topic, packer.pack(rows)) for topic, packer in self.signals]
        parts = batch["part"].tolist()
        trace = rows[:, self._r_act].tolist()
        live = None  # (the batch's last period goes to the live view, if it is due)
        now = time.monotonic()
        if len(self.outs) > 1 and now - self.live_last >= self.live_dt_s:
            self.live_last, live = now, len(t_ns) - 1
        file = self.outs[0]
        for k, t in enumerate(t_ns):
            index = parts[k]
            if index != self.still_part:  # (to every sink: a viewer keeps the last of each)
                self.still_part = index
                tf_still = self._still(t, self.frames.still(None if index < 0 else (index, 0.0)))
                self.statics.append(("tf_static", tf_still, t))
                for out in self.outs:
                    out.tf_static.log(tf_still, log_time=t)
            for out in (file, self.outs[1]) if k == live else (file,):
                out.tf.log(tf[k], log_time=t)
                for topic, messages in signals:
                    out.signals[topic].log(messages[k], log_time=t)
            self.recorded += 1
            if self.recorded % TRACE_EVERY == 1 or TRACE_EVERY == 1:
                r = tuple(trace[k])
                if not any(v != v for v in r):
                    if self.trace_start_ns is None:
                        self.trace_start_ns = t
                    self.trace.append(r)
                    if (t - self.trace_start_ns) * 1e-9 >= TRACE_PIECE_S:
                        self._trace_piece()

    def _tf(self, rows: np.ndarray, part: np.ndarray, q7_part: np.ndarray, t_ns) -> list:
        """The periods' ``/tf`` messages: the twin's tree, and the robot's where it has
        feedback (a stretch of periods at a time with the same frames)."""
        cell, c = self.frames, self.frames.c
        q, q7 = rows[:, self._q_act], rows[:, self._q7]
        q_robot = rows[:, self._q_robot]
        robot = ~np.isnan(q_robot).any(axis=1)  # (NaN: no robot)
        keys = list(zip(part.tolist(), robot.tolist(), strict=True))
        parts = []
        for (index, has_robot), idx in groups(keys):
            one = idx if len(idx) < len(keys) else slice(None)
            slots = cell.slots(None if index < 0 else index)
            P, Q = slot_values(slots, c, q[one], q7[one], q7[one] - q7_part[one])
            names = [(s.parent, s.child) for s in slots]
            if has_robot:
                board = rows[one, self._q7_board]
                q7_robot = np.where(np.isnan(board), q7[one], board)
                more = cell.slots(None, "robot/")
                P2, Q2 = slot_values(more, c, q_robot[one], q7_robot, np.zeros(len(idx)))
                P, Q = np.concatenate([P, P2], axis=1), np.concatenate([Q, Q2], axis=1)
                names += [(s.parent, s.child) for s in more]
            parts.append((idx, self.transforms.pack([t_ns[i] for i in idx], names, P, Q)))
        return placed(len(keys), parts)

    def _still(self, t_ns: int, frames: list) -> bytes:
        names = [(f[0], f[1]) for f in frames]
        P = np.array([[f[2] for f in frames]], dtype=float).reshape(1, -1, 3)
        Q = np.array([[f[3] for f in frames]], dtype=float).reshape(1, -1, 4)
        return self.transforms.pack([t_ns], names, P, Q)[0]

    def _event(self, t_ns: int, event: dict) -> None:
        m = self.m
        level = self.levels.get(event["kind"], m.LogLevel.Info)
        joint = f" q{event['joint']}" if event.get("joint") is not None else ""
        detail = f": {event['detail']}" if event.get("detail") else ""
        msg = m.Log(
            timestamp=_stamp(t_ns),
            level=level,
            message=f"{event['kind']}{joint}{detail}",
            name=self.setup.case,
        )
        for out in self.outs:
            out.events.log(msg, log_time=t_ns)

    def _picture(self, t_ns: int, png: bytes, contour_belt: list | None) -> None:
        m = self.m
        image = m.CompressedImage(timestamp=_stamp(t_ns), frame_id="camera", data=png, format="png")
        calibration = self._calibration(t_ns)
        for out in self.outs:
            out.image.log(image, log_time=t_ns)
            out.calibration.log(calibration, log_time=t_ns)
        if contour_belt:
            frame = "world" if self.model.rail else "belt"
            update = self._lines(t_ns, frame, f"contour-{t_ns}", contour_belt, _GREEN, loop=True)
            for out in self.outs:
                out.contour.log(update, log_time=t_ns)

    def _path(self, t_ns: int, points: list) -> None:
        if not points:
            return
        strip = ([self.path_last] if self.path_last else []) + [list(p) for p in points]
        self.path_last = strip[-1]  # (the next piece starts where this one ends)
        self.path_pieces += 1
        update = self._lines(t_ns, "path", f"path-{self.path_pieces}", strip, _BLUE)
        self.statics.append(("path", update, t_ns))
        for out in self.outs:
            out.path.log(update, log_time=t_ns)

    # --- made here --------------------------------------------------------------------

    def _repeat(self) -> None:
        """The live view's statics again now and then (a viewer that joins late)."""
        if len(self.outs) < 2:
            return
        now = time.monotonic()
        if now - self.repeat_last < _LIVE_REPEAT_S:
            return
        self.repeat_last = now
        live = self.outs[1]
        for name, msg, t_ns in self.statics:
            getattr(live, name).log(msg, log_time=t_ns)


_KINDS = {b"e": "_event", b"i": "_picture", b"s": "_path"}


def _levels() -> dict:
    from foxglove.messages import LogLevel

    warn = ("joint_limit", "jump", "shoulder_singularity", "wrist_singularity", "narrow_feature")
    errors = ("boundary", "safe_stop", "aborted")
    out = {k: LogLevel.Warning for k in warn}
    out.update({k: LogLevel.Error for k in errors})
    return out
