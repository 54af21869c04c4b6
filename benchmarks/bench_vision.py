"""The image-to-path step on 1280 x 960 frames the twin renders of three parts (with a light
gradient, blur and noise added), against OpenCV's bare Otsu threshold and contour search
on the same frames in the same run (no light correction, no sub-pixel step, no path).

Run: .venv/bin/python benchmarks/bench_vision.py [--repeat 30]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import SCENES_DIR, movable_text  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.sim.cell import Cell  # noqa: E402
from vision.camera import CameraModel  # noqa: E402
from vision.plan import plan_image  # noqa: E402
from vision.toolpath import ToolPathSettings  # noqa: E402

SIZE = (1280, 960)


def _frame(part: str, folder: Path, rng: np.random.Generator) -> tuple[np.ndarray, object]:
    text = movable_text("paper_sim.toml")
    text = text.replace('scheme = "rail"', 'scheme = "conveyor"')
    text += f"""
[part]
file = "{SCENES_DIR / "parts" / part}.toml"
position_m = [-0.8, 0.8, 0.0]
yaw_deg = 20.0

[camera]
position_m = [-0.78, 0.81, 0.5]
target_m = [-0.78, 0.81, 0.0]
up = [0.0, 1.0, 0.0]
fov_deg = 38.0
size_px = [{SIZE[0]}, {SIZE[1]}]
"""
    path = folder / f"{part}.toml"
    path.write_text(text)
    scene = load_scene(path)
    with Cell(scene, scene.twin) as cell:
        cell.reset((0.3, 0.5, -1.5, 0.0, 1.0, 0.0), 0.0)
        bgr = cell.render()[:, :, ::-1].astype(np.float32)
    ramp = np.linspace(0.6, 1.25, SIZE[0], dtype=np.float32)[None, :, None]
    bgr = cv2.GaussianBlur(bgr * ramp, (0, 0), 1.2) + rng.normal(0, 6.0, bgr.shape)
    return np.clip(bgr, 0, 255).astype(np.uint8), scene


def _interleaved_ms(fns, frames, repeat: int) -> list[float]:
    """Each function's median time per frame [ms], the functions taken in turn on each
    frame (a machine whose speed drifts slows them alike)."""
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for f in frames:
            for k, fn in enumerate(fns):
                t0 = time.perf_counter()
                fn(f)
                times[k].append(time.perf_counter() - t0)
    return [statistics.median(ts) * 1000.0 for ts in times]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30, help="passes over the frames (30)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        made = [_frame(p, Path(tmp), rng) for p in ("bracket", "lplate", "cam")]
    frames = [f for f, _ in made]
    cam = made[0][1].camera
    camera = CameraModel.look_at(cam.position_m, cam.target_m, cam.up, cam.fov_deg, SIZE)
    settings = ToolPathSettings(offset_m=0.003)

    def ours(img: np.ndarray) -> None:
        plan_image(img, camera, 0.01, settings)

    def bare(img: np.ndarray) -> None:
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        _, mask = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)

    ours(frames[0])
    t_ours, t_bare = _interleaved_ms((ours, bare), frames, args.repeat)
    print(f"{len(frames)} frames of {SIZE[0]} x {SIZE[1]} px, {args.repeat} passes")
    print(f"image to tool path (contour, metres, path): median {t_ours:6.2f} ms per frame")
    print(f"opencv bare otsu + findContours:           median {t_bare:6.2f} ms per frame")
    print(f"ratio ours / bare: {t_ours / t_bare:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
