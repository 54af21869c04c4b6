"""Scenes for the tests of the twin's part and camera and of the vision: paper_sim's arm
and drives, a part placed on a rail's table or a conveyor's belt, a camera looking down
at it."""

from __future__ import annotations

from pathlib import Path

from scenes import SCENES_DIR, movable_text


def part_scene_text(
    part: str,
    *,
    scheme: str = "conveyor",
    position: tuple[float, float, float] = (-0.8, 0.8, 0.0),
    yaw_deg: float = 0.0,
    camera_at: tuple[float, float] = (-0.8, 0.8),
    camera_height_m: float = 0.6,
    fov_deg: float = 40.0,
    size_px: tuple[int, int] = (640, 480),
    path: str | None = None,
    replace: dict[str, str] | None = None,
) -> str:
    """paper_sim.toml with the robot path made absolute, ``scheme`` for the axis, the
    ``[part]`` and ``[camera]`` tables appended, and ``path`` (a ``[path]`` section) in
    place of paper_sim's when given."""
    text = movable_text("paper_sim.toml")
    text = text.replace('scheme = "rail"', f'scheme = "{scheme}"')
    for old, new in (replace or {}).items():
        text = text.replace(old, new)
    if path is not None:
        text = text[: text.index("[path]")] + path
    x, y, z = position
    cx, cy = camera_at
    return (
        text
        + f"""
[part]
file = "{SCENES_DIR / "parts" / part}.toml"
position_m = [{x}, {y}, {z}]
yaw_deg = {yaw_deg}

[camera]
position_m = [{cx}, {cy}, {camera_height_m}]
target_m = [{cx}, {cy}, 0.0]
up = [0.0, 1.0, 0.0]
fov_deg = {fov_deg}
size_px = [{size_px[0]}, {size_px[1]}]
"""
    )


def write_scene(folder: Path, name: str, text: str) -> Path:
    path = Path(folder) / f"{name}.toml"
    path.write_text(text)
    return path
