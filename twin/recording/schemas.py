"""The recording's own signals as protobuf messages (so Foxglove plots them and Rerun
decodes them from the schema embedded in the file, as it does Foxglove's own):
``twincell.Control``, ``twincell.Deviation``, ``twincell.Drives``, ``twincell.Joints``.

Each field is a column of the run's CSV (:data:`twin.runfolder.layout.CSV_COLUMNS`, the same
name and unit); a field whose cell is empty in the CSV is left unset (protobuf's
``optional``: a reader tells "none" from zero). The joints are doubles (a reader's
forward kinematics of them equals the twin's frames to 1e-9 m); the rest single floats.
"""

from __future__ import annotations

from dataclasses import dataclass

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

__all__ = ["SIGNALS", "Signal", "file_descriptor_set"]

_PACKAGE = "twincell"


@dataclass(frozen=True)
class Signal:
    """One protobuf message of the recording: its topic, its message type's name, its
    fields (each a CSV column), and whether they are doubles (else floats); ``repeated``:
    the fields are lists (one entry per joint) named by the group."""

    topic: str
    name: str
    fields: tuple[str, ...]
    double: bool = False
    groups: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @property
    def full_name(self) -> str:
        return f"{_PACKAGE}.{self.name}"


def _joints(kind: str) -> tuple[str, ...]:
    return tuple(f"q{i}{kind}_rad" for i in range(1, 7))


SIGNALS = (
    Signal(
        "/control",
        "Control",
        (
            "t_s",
            "s_m",
            "J1",
            "J2",
            "J3",
            "J4",
            "margin",
            "margin_plus",
            "switch",
            "dry",
            "q7_ref_m",
            "q7_m",
            "q7_vel_m_s",
            "q7_conveyor_m",
            "q7_reversals",
        ),
        double=True,
    ),
    Signal(
        "/deviation",
        "Deviation",
        ("D_mm", "D_part_mm", "D_robot_mm", "div_rad", "div_tcp_mm", "div_rot_deg", "div_q7_mm"),
    ),
    Signal(
        "/drives",
        "Drives",
        (*(f"U{i}_V" for i in range(1, 8)), *(f"I{i}_A" for i in range(1, 8))),
    ),
    Signal(
        "/joints",
        "Joints",
        (),
        double=True,
        groups=(
            ("q_ref_rad", _joints("")),
            ("q_rad", _joints("_act")),
            ("q_robot_rad", _joints("_robot")),
        ),
    ),
)
"""The signals' messages, by topic."""


def _file() -> descriptor_pb2.FileDescriptorProto:
    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(
        name="twincell/signals.proto", package=_PACKAGE, syntax="proto3"
    )
    for sig in SIGNALS:
        msg = fdp.message_type.add(name=sig.name)
        kind = F.TYPE_DOUBLE if sig.double else F.TYPE_FLOAT
        number = 1
        for field in sig.fields:
            # proto3 optional: a synthetic oneof per field, as protoc writes it
            msg.oneof_decl.add(name=f"_{field}")
            msg.field.add(
                name=field,
                number=number,
                type=kind,
                label=F.LABEL_OPTIONAL,
                oneof_index=len(msg.oneof_decl) - 1,
                proto3_optional=True,
            )
            number += 1
        for group, _ in sig.groups:
            msg.field.add(name=group, number=number, type=kind, label=F.LABEL_REPEATED)
            number += 1
    return fdp


def file_descriptor_set() -> bytes:
    """The schemas as a serialized FileDescriptorSet (what an MCAP's protobuf schema
    record holds)."""
    return descriptor_pb2.FileDescriptorSet(file=[_file()]).SerializeToString()


def message_classes() -> dict[str, type]:
    """The message class of each signal, by topic."""
    pool = descriptor_pool.DescriptorPool()
    pool.Add(_file())
    return {
        s.topic: message_factory.GetMessageClass(pool.FindMessageTypeByName(s.full_name))
        for s in SIGNALS
    }
