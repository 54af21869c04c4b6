"""The twin camera's picture of the default job's L plate (scenes/rv2fb_cell.toml's camera,
1280 x 960) in each of its image models: one sample a pixel (PyBullet's render as it is,
the peer), 3 x 3 samples a pixel, each edge pixel its exact area share (``area_edges``,
the scene's), and that through a lens of 0.8 px. For each: the median time of a picture,
its ratio to the peer's in the same run, and how far the vision's contour strays from
following the plate as it moves an eighth of a pixel at a time along the belt (the
centroid's largest error over the sweep [px]: a camera whose pixels gather their area
follows it; a render's step at each pixel centre does not).

Run: .venv/bin/python benchmarks/bench_twin_camera.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import movable_text  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.sim.cell import Cell  # noqa: E402
from vision.contours import ContourSettings, find_part_contours  # noqa: E402

Q_AWAY = (-2.5, -1.2, 1.0, 0.0, 0.5, 0.0)  # the arm turned away, out of the view
MODELS = {
    "1 sample a pixel (peer)": "samples_per_px = 1\narea_edges = false",
    "3 x 3 samples a pixel": "samples_per_px = 3\narea_edges = false",
    "area_edges (the scene's)": "samples_per_px = 1\narea_edges = true",
    "area_edges, blur 0.8 px": "samples_per_px = 1\narea_edges = true\nblur_px = 0.8",
}


def _scene(folder: Path, keys: str, name: str):
    """The default job with the L plate under its camera and the camera keys ``keys``."""
    text = movable_text("rv2fb_cell.toml").replace("area_edges = true\n", "")
    first = text.index("[[part]]\n")  # the cover's; the L plate's is the next
    text = text[:first] + text[text.index("[[part]]\n", first + 1) :]
    text = text.replace("size_px = [1280, 960]", f"size_px = [1280, 960]\n{keys}")
    path = folder / f"{name}.toml"
    path.write_text(text)
    return load_scene(path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="pictures timed per model (5)")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, keys) in enumerate(MODELS.items()):
            scene = _scene(Path(tmp), keys, f"m{k}")
            cam = scene.camera
            placed = scene.parts[0]
            top = cam.position_m[2] - placed.position_m[2] - placed.part.thickness_m
            px_per_m = (cam.height_px / 2) / (top * math.tan(math.radians(cam.fov_deg / 2)))
            settings = None if label.startswith("1 sample") else ContourSettings(smooth_px=0.0)
            with Cell(scene, scene.twin) as cell:
                cell.show_part(0, 0.0)
                times, seen = [], []
                for i in range(max(args.repeat, 9)):
                    cell.reset(Q_AWAY, (i % 9) / 8 / px_per_m)
                    t0 = time.perf_counter()
                    image = cell.render()
                    times.append(time.perf_counter() - t0)
                    if i < 9:
                        loop = find_part_contours(image[:, :, ::-1].copy(), settings)[0]
                        seen.append(Polygon(loop).centroid.x)
            moved = np.asarray(seen) - seen[0]
            worst = float(np.abs(moved - np.arange(9) / 8).max())
            rows.append((label, statistics.median(times) * 1e3, worst))
    peer = rows[0][1]
    print(f"the L plate, {cam.width_px} x {cam.height_px} px, {max(args.repeat, 9)} pictures each")
    print(f"{'image model':28s} {'median [ms]':>12s} {'x peer':>7s} {'centroid off [px]':>18s}")
    for label, ms, worst in rows:
        print(f"{label:28s} {ms:12.1f} {ms / peer:7.2f} {worst:18.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
