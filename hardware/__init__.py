"""Drivers, firmware and emulators of the robot controller and the conveyor.

Built in later issues."""

__all__: list[str] = []
