"""The cases one after the other, in this process: on the twin, on the kinematic
stand-in, or (the lead case) on the devices in lockstep with the twin."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

from twin.files.scene import Scene
from twin.runs.options import RunOptions
from twin.runs.sinks import CaseSinks, run_case_into

__all__ = ["open_devices", "run_one_by_one"]


def open_devices(scene: Scene, options: RunOptions):
    """The robot and the conveyor the options name (from the device registry), in
    lockstep with the twin: a :class:`twin.plants.lockstep.LockstepPlant`, open."""
    from twin.plants.devices import open_scene_conveyor, open_scene_robot
    from twin.plants.lockstep import LockstepPlant

    robot = conveyor = None
    try:
        if options.robot is not None:
            robot = open_scene_robot(scene, options.robot)
        if options.conveyor is not None:
            conveyor = open_scene_conveyor(scene, options.conveyor, options.clear_faults)
            conveyor.driver.open()  # the port, and the board's boot line: it answers
        return LockstepPlant(
            scene, robot, conveyor, realtime=options.realtime, priority=options.rt_priority
        )
    except BaseException:
        for device in (robot, conveyor):
            if device is not None:
                device.close()
        raise


def _plant(scene: Scene, options: RunOptions):
    """A twin case's plant: the twin for a dynamic run, None (kinematic) otherwise."""
    if options.kinematic:
        return None
    from twin.plants.twin import TwinPlant

    return TwinPlant(scene, gui=options.gui)


def run_one_by_one(
    scene: Scene,
    cases: tuple[str, ...],
    config: tuple[int, int, int],
    sinks: dict[str, CaseSinks],
    options: RunOptions,
    devices=None,
    on_progress: Callable[[str, float], None] | None = None,
) -> Iterator[tuple[str, object, dict | None, object, BaseException | None, float]]:
    """Each case in turn (the first on ``devices`` where there are some): for each,
    (case, result, recorded, lockstep plant or None, error, wall seconds). A case that
    ended in an error is the last one yielded; the caller keeps its record and raises."""
    for case in cases:
        lockstep = devices is not None and case == cases[0]
        plant = devices if lockstep else _plant(scene, options)
        progress = None if on_progress is None else _progress_of(on_progress, case)
        t0 = time.perf_counter()
        try:
            result, recorded, error = run_case_into(
                sinks[case],
                scene,
                case,
                config,
                plant,
                options.camera_source,
                options.parts,
                progress,
            )
        finally:
            if plant is not None and not lockstep:
                plant.close()
        yield (
            case,
            result,
            recorded,
            (plant if lockstep else None),
            error,
            (time.perf_counter() - t0),
        )
        if error is not None:
            return


def _progress_of(on_progress: Callable[[str, float], None], case: str):
    """The case loop's progress callback (a fraction) for ``case``."""
    return lambda fraction: on_progress(case, fraction)
