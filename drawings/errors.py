"""The drawings' error."""

from __future__ import annotations

from control.errors import TwincellError

__all__ = ["DrawingError"]


class DrawingError(TwincellError):
    """A drawing cannot be read as a part: its file, its units, or its outline (a chain
    that does not close, several outer loops, a loop that crosses itself). The message
    names the entities (type, handle, layer) and what is wrong with them.

    Attributes:
        entities: The entities at fault, as ``TYPE #handle (layer 'L')``.
    """

    def __init__(self, message: str, entities: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.entities = entities
