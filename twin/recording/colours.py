"""The recording's colours and stamps: the scene's colours as Foxglove's, a time as its stamp."""

from __future__ import annotations

__all__ = []


def _colour(m, rgba) -> object:
    return m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _stamp(t_ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


_GREEN = (0.1, 0.8, 0.2, 1.0)


_BLUE = (0.2, 0.4, 1.0, 1.0)


_ORANGE = (1.0, 0.5, 0.0, 1.0)
