"""Camera images of parts to tool paths (OpenCV). Built in a later issue."""

__all__: list[str] = []
