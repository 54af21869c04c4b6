"""What the conveyor's link raises: the board lost, reset, or faulted (with its fault flags)."""

from __future__ import annotations

from control.errors import TwincellError

__all__ = ["ConveyorError", "ConveyorFaultError", "ConveyorLostError", "ConveyorResetError"]


class ConveyorError(TwincellError):
    """The conveyor board cannot be used, or stopped being usable."""


class ConveyorLostError(ConveyorError):
    """No valid reply from the board for too long, or the port failed."""


class ConveyorResetError(ConveyorError):
    """The board reset during the run (its boot line arrived)."""


class ConveyorFaultError(ConveyorError):
    """The board reports a fault that stopped its motor (``flags``), or its replies do not
    answer what was sent (``flags`` 0)."""

    def __init__(self, message: str, flags: int = 0):
        super().__init__(message)
        self.flags = flags
