"""A seen part against its drawing: registration and profile deviation
(:func:`twin.camera.against_drawing.check_seen_part`) against the vision's own image to
contour on the same picture (:func:`vision.plan.seen_contour`: the part's contour found
in the picture, sub-pixel, and mapped onto the plane of its top), in the same run. The
pictures are the default job's, each part where the scene puts it, rendered by the twin.
The issue's target: the inspection takes at most as long as the image to contour.

Run: .venv/bin/python benchmarks/bench_inspection.py [--repeat 30]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenes import SCENES_DIR  # noqa: E402
from twin.camera.against_drawing import check_seen_part  # noqa: E402
from twin.camera.capture import Capture  # noqa: E402
from twin.case.loop import build_cycle, initial_config, scene_path  # noqa: E402
from twin.files.scene import load_scene  # noqa: E402
from twin.sim.cell import Cell  # noqa: E402
from vision.plan import seen_contour  # noqa: E402

SCENE = SCENES_DIR / "rv2fb_cell.toml"


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1000.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30, help="timings of each (30)")
    args = parser.parse_args()
    scene = load_scene(SCENE)
    print(f"{SCENE.name}: each part's picture, {args.repeat} timings of each step, medians")
    ratios = []
    # the arm at the path's first point, out of the camera's view, as when the picture is
    # taken
    path = scene_path(scene)
    q = build_cycle(scene, initial_config(scene), True).step(path.sample(0.0)[0], 0.0, 0.0).q
    with Cell(scene, scene.twin) as cell:
        for i, placed in enumerate(scene.parts):
            cap = Capture(scene, i)
            cell.reset(tuple(q), 0.0)
            cell.show_part(i, 0.0)
            image = cell.render()[:, :, ::-1].copy()

            def contour(image=image, cap=cap):
                return seen_contour(image, cap.camera, cap.z_top_m, None, cap.thickness_m)

            _, contour_m = contour()
            located = (placed.position_m[0], placed.position_m[1], placed.yaw_rad)
            got = check_seen_part(placed, contour_m, located)

            def inspect(placed=placed, contour_m=contour_m, located=located):
                return check_seen_part(placed, contour_m, located)

            t_vision = _median_ms(contour, args.repeat)
            t_inspect = _median_ms(inspect, args.repeat)
            ratios.append(t_inspect / t_vision)
            print(
                f"  part {i + 1} ({placed.part.name}, {len(contour_m)} contour points, drawing "
                f"of {len(placed.check.drawing.outline_m)} vertices): image to contour "
                f"{t_vision:.2f} ms, registration and profile {t_inspect:.2f} ms, ratio "
                f"{t_inspect / t_vision:.2f} ({got.verdict}, profile {got.max_m * 1e3:+.3f} mm, "
                f"residual {got.residual_m * 1e3:.3f} mm)"
            )
    worst = max(ratios)
    print(
        f"worst ratio inspection / image to contour: {worst:.2f} (target <= 1: "
        f"{'met' if worst <= 1.0 else 'missed'})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
