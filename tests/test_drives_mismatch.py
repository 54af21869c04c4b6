"""The twin's drives without the twin's model, and a twin whose bodies are not what its
controllers are told (``[twin.mismatch]``): PyBullet in DIRECT mode."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from scenes import SCENES_DIR, movable_text
from twin.files.scene import load_scene
from twin.runs.scene_run import load_run_scene
from twin.sim import drive_core as core
from twin.sim.bullet import pb
from twin.sim.cell import Cell

POSE = (0.3, 0.9, -1.2, 0.4, 0.8, 0.2)  # the arm reaching out: gravity on q2, q3


def _exact(scene):
    return dataclasses.replace(scene, twin=dataclasses.replace(scene.twin, mismatch=None))


def _hold(cell: Cell, pose, seconds: float):
    """Holds ``pose`` (q7 at 0) with the drives' own controller, given nothing of the arm's
    model; the last (q, h) of the plant."""
    target = [*pose, 0.0]
    cell.reset(tuple(pose), 0.0)
    q, qd = cell.state()
    h = [0.0] * 7
    for _ in range(round(seconds / cell.settings.physics_dt_s)):
        q, qd = cell.state()
        M, h = cell.model(q, qd)
        cell.drives.control(target, [0.0] * 7, [0.0] * 7, q, qd)  # no model passed
        cell.step(q, qd, M, h)
    return cell.state()[0], h


def test_the_default_drives_hold_the_arm_on_their_own_load_estimate():
    """paper_sim's arm, stretched out: each drive sees its share of gravity only as a load
    it estimates (its disturbance observer, from its own current and speed); held, the
    estimates are the gravity torques PyBullet computes, and the arm stands where told."""
    scene = _exact(load_scene(SCENES_DIR / "paper_sim.toml"))
    assert scene.twin.drives.controller == "pid_dob"
    with Cell(scene, scene.twin) as cell:
        assert not cell.drives.needs_model
        q, h = _hold(cell, POSE, 1.5)
        assert max(abs(a - b) for a, b in zip(q[:6], POSE, strict=True)) < 1e-4
        d = cell.drives.disturbance
        for j in (1, 2):  # q2, q3 carry the arm's weight
            assert abs(h[j]) > 50.0  # N m: a real load
            assert d[j] == pytest.approx(h[j], rel=0.02), (j, d[j], h[j])


def test_without_its_observer_a_drive_sags_under_the_load():
    """The same hold with the observers' estimates forced to zero: the loop's integral
    alone, at the nominal inertia, leaves the arm well off at first (the test above can
    fail)."""
    scene = _exact(load_scene(SCENES_DIR / "paper_sim.toml"))
    with Cell(scene, scene.twin) as cell:
        drives = cell.drives  # an observer of no bandwidth: d stays 0
        drives.S[core.S_OBS_G], drives.S[core.S_OBS_DECAY] = 0.0, 1.0
        q, _ = _hold(cell, POSE, 0.3)
        assert max(abs(a - b) for a, b in zip(q[:6], POSE, strict=True)) > 1e-3


def _link_masses(body: int, cid: int) -> dict[str, float]:
    out = {}
    for j in range(pb.getNumJoints(body, physicsClientId=cid)):
        name = pb.getJointInfo(body, j, physicsClientId=cid)[12].decode()
        out[name] = pb.getDynamicsInfo(body, j, physicsClientId=cid)[0]
    return out


def _scene_with(tmp_path, controller: str, seed: int):
    text = movable_text("rv2fb_demo.toml")
    text = text.replace("[drives]\n", f'[drives]\ncontroller = "{controller}"\n', 1)
    text = text.replace("seed = 1\n", f"seed = {seed}\n", 1)
    path = tmp_path / f"{controller}_{seed}.toml"
    path.write_text(text)
    return load_scene(path)


def test_a_mismatch_draw_moves_the_bodies_not_what_the_controllers_are_told(tmp_path):
    scene = _scene_with(tmp_path, "computed_torque", 3)
    assert scene.twin.mismatch.seed == 3 and scene.twin.mismatch.payload_max_kg == 2.0
    exact = _exact(scene)
    with Cell(scene, scene.twin) as cell, Cell(exact, exact.twin) as told:
        draw = cell.mismatch
        assert draw == scene.twin.mismatch.draw()  # one draw per seed
        plant = _link_masses(cell.arm, cell.cid)
        nominal = _link_masses(told.arm, told.cid)
        for k in range(6):
            name = f"link{k + 1}"
            assert plant[name] == pytest.approx(nominal[name] * draw.link_mass[k], rel=1e-9)
        assert plant["tcp"] == pytest.approx(max(draw.payload_kg, 1e-3))
        assert 0.0 <= draw.payload_kg <= 2.0
        # the computed-torque controller is told the nominal arm: its model is the exact
        # cell's, the plant's another
        q, qd = (0.1, 0.3, 0.4, -1.6, 0.2, 1.0, -0.3), (0.05, 0.2, -0.1, 0.3, 0.0, 0.1, 0.2)
        assert cell.told_differs and not told.told_differs
        assert cell.readings(q, qd, told=True) == pytest.approx(told.readings(q, qd), rel=1e-12)
        assert np.abs(cell.readings(q, qd) - told.readings(q, qd)).max() > 1e-3
        # the drives: the plant's resistances and friction, the controller's as told
        d = cell.drives
        assert d.settings == scene.twin.drives
        for j in range(7):
            assert d.plant.R_ohm[j] == pytest.approx(d.settings.R_ohm[j] * draw.resistance[j])
            assert d.plant.viscous[j] == pytest.approx(d.settings.viscous[j] * draw.friction[j])
        assert all(0.9 <= f <= 1.1 for f in draw.resistance)
        assert all(0.5 <= f <= 2.0 for f in draw.friction)
        assert any(abs(f - 1.0) > 0.05 for f in draw.link_mass)
    other = _scene_with(tmp_path, "pid_dob", 4).twin.mismatch.draw()
    assert other != draw


def test_exact_model_drops_the_mismatch():
    path = SCENES_DIR / "paper_sim.toml"
    assert load_run_scene(path).twin.mismatch is not None
    assert load_run_scene(path, exact_model=True).twin.mismatch is None


def test_a_bad_mismatch_table_names_its_key(tmp_path, capsys):
    from twin.cli import main

    text = movable_text("paper_sim.toml").replace("seed = 1\n", "seed = 1\nmass_frac = 1.5\n")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["run", str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "twin.mismatch" in err and "mass_frac" in err


def test_the_run_names_the_controller_and_the_draw(tmp_path):
    import json

    from twin.cli import main

    out = tmp_path / "run"
    assert main(["run", str(SCENES_DIR / "paper_sim.toml"), "-o", str(out)]) == 0
    twin = json.loads((out / "summary.json").read_text())["twin"]
    assert twin["controller_key"] == "pid_dob" and "disturbance observer" in twin["controller"]
    assert twin["mismatch"]["seed"] == 1 and len(twin["mismatch"]["link_mass"]) == 6
    assert math.isfinite(twin["observer_rad_s"])
