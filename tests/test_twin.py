"""The PyBullet twin: the drive model against its differential equation, every scene in
DIRECT mode without a PyBullet warning, and deterministic runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from scenes import SCENES_DIR
from twin.case.loop import initial_config, run_case
from twin.files.scene import load_scene
from twin.plants.twin import TwinPlant
from twin.sim import drive_core
from twin.sim.bullet import pb
from twin.sim.cell import Cell

SCENE = load_scene(SCENES_DIR / "paper_sim.toml")
POSE = (0.3, 0.4, -1.6, 0.2, 1.0, -0.3)


def _hold_and_push(cell: Cell, joint: int, volts: float, periods: int) -> np.ndarray:
    """Hold every joint at POSE with its controller, but drive ``joint`` open loop."""
    drives = cell.drives
    target = [*POSE, 0.0]
    speeds = []
    for _ in range(periods):
        q, qd = cell.state()
        M, h = cell.model(q, qd)
        drives.control(target, [0.0] * 7, [0.0] * 7, q, qd, M, h)
        drives.override_voltage(joint, volts)
        cell.step(q, qd, M, h)
        speeds.append(cell.state()[1][joint])
    return np.asarray(speeds)


def test_drive_step_response_matches_the_dc_motor_equation():
    """The rail's drive (q7) under a 10 V step, against solve_ivp of
    L di/dt = K_y U - R i - K_w n v, (m + J_E n^2) dv/dt = n K_M i - friction,
    with m the mass the rail moves (the twin's own mass matrix) and the arm held by its
    drives. The rotor's reflected inertia is more than the moved mass: leaving it out,
    or getting n wrong, fails this by far."""
    s = SCENE.twin.drives
    j = 6
    with Cell(SCENE, SCENE.twin) as cell:
        cell.reset(POSE, 0.0)
        q, qd = cell.state()
        moved = float(cell.model(q, qd)[0][j, j])
        dt = SCENE.twin.physics_dt_s
        n_steps = 600
        twin = _hold_and_push(cell, j, 10.0, n_steps)
    n, J = s.transmission[j], moved + s.reflected_inertia[j]
    assert s.reflected_inertia[j] > moved

    def rhs(_t, y):
        i, v = y
        di = (s.amp_gain * 10.0 - s.R_ohm[j] * i - s.K_w_Vs_rad[j] * n * v) / s.L_H[j]
        friction = s.viscous[j] * v + s.coulomb[j] * math.tanh(v / 1e-3)
        return [di, (n * s.K_M_Nm_A[j] * i - friction) / J]

    t = dt * np.arange(1, n_steps + 1)
    ref = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12).y[1]
    assert abs(ref[-1]) > 0.1  # the axis really moved
    assert np.max(np.abs(twin - ref)) <= 0.02 * np.max(np.abs(ref))


@pytest.mark.parametrize("path", sorted(SCENES_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_every_scene_loads_and_steps_in_direct_mode_without_warnings(path, capfd):
    scene = load_scene(path)
    if scene.twin is None:
        pytest.skip(f"{path.name} has no [drives]")
    capfd.readouterr()
    with Cell(scene, scene.twin) as cell:
        cell.reset(POSE, scene.q7_start_m)
        for _ in range(200):
            q, qd = cell.state()
            M, h = cell.model(q, qd)
            cell.drives.control(
                [*POSE, scene.q7_start_m],
                [0.0] * 7,
                [0.0] * 7,
                q,
                qd,
                M,
                h,
            )
            cell.step(q, qd, M, h)
        q, _ = cell.state()
    out = capfd.readouterr()
    text = (out.out + out.err).lower()
    assert "warning" not in text and "error" not in text, text
    assert np.allclose(q[:6], POSE, atol=1e-3)  # held where it was put


def test_two_worlds_coexist_and_runs_are_deterministic():
    """Two cells in one process at once, the same case on each: the same numbers."""
    results = []
    plants = [TwinPlant(SCENE), TwinPlant(SCENE)]
    try:
        for plant in plants:
            res = run_case(SCENE, "held", (0, -1, 1), plant=plant)
            results.append((res.D_max_mm, res.D_sum_sq_mm2, res.stopped_at_s, plant.measure()))
    finally:
        for plant in plants:
            plant.close()
    assert plants[0].cell.cid != plants[1].cell.cid
    assert results[0] == results[1]
    D_max, _, stopped, _ = results[0]
    # The paper's failure with q7 held (SPEC section 7), each part of it: the deviation D1
    # grows far past the path (up to 1.5 m in the paper; the jumps at the joints' wraps),
    # and the boundary's emergency stop ends the motion before point 7.
    assert D_max >= 100.0
    assert stopped is not None


def test_dynamic_run_command_writes_deviation_and_drive_data(tmp_path, capsys):
    import csv
    import json

    from twin.cli import main

    out = tmp_path / "run"
    assert main(["run", str(SCENES_DIR / "paper_sim.toml"), "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mode"] == "dynamic" and summary["finished"]
    assert summary["real_time_factor"] > 0
    assert summary["twin"]["controller"]
    held, system = summary["cases"]["held"], summary["cases"]["system"]
    # The paper's result (SPEC section 7): with q7 held the arm fails, D1 far past the
    # path and the boundary's emergency stop before the end; with the system, no event,
    # path completed, D2 <= 0.65 mm.
    assert held["D_max_mm"] >= 100.0
    assert not held["completed"] and "boundary" in held["events_by_kind"]
    assert system["completed"] and system["events"] == []
    assert system["D_max_mm"] <= 0.65
    assert system["D_rms_mm"] <= system["D_max_mm"]
    with (out / "system.csv").open() as f:
        header = next(csv.reader(f))
    needed = ["x_act_m", "y_act_m", "z_act_m", "D_mm", "U7_V", "I7_A", "q6_act_rad"]
    assert set(needed) <= set(header)
    for name in ("deviation.png", "joints_actual.png", "drives.png"):
        assert (out / name).stat().st_size > 10_000
    assert "real-time factor" in capsys.readouterr().out


def test_the_conveyors_pi_controller_tracks_q7(tmp_path):
    """rv2fb_demo drives its conveyor with the paper's PI (kp = 10000 V/m, kI = 300):
    the belt follows the relay's q7 reference within a couple of millimetres."""
    import csv

    from twin.runfolder.layout import CaseLog

    scene = load_scene(SCENES_DIR / "rv2fb_demo.toml")
    assert scene.twin.drives.q7_pi == (10000.0, 300.0)
    plant = TwinPlant(scene)
    try:
        with CaseLog(tmp_path / "system.csv") as log:
            res = run_case(scene, "system", initial_config(scene), log=log, plant=plant)
    finally:
        plant.close()
    assert res.completed and res.events == []
    with (tmp_path / "system.csv").open() as f:
        rows = list(csv.DictReader(f))
    q7 = np.array([float(r["q7_m"]) for r in rows])
    ref = np.array([float(r["q7_ref_m"]) for r in rows])
    assert np.ptp(ref) > 0.05  # the conveyor did move
    assert np.abs(q7[1:] - ref[:-1]).max() < 0.002


def test_the_belts_model_is_what_pybullet_computes_at_any_state():
    """The belt's mass and bias are taken once (one body on a straight joint): PyBullet's
    own mass matrix and inverse dynamics of it agree at other positions and speeds."""
    scene = load_scene(SCENES_DIR / "rv2fb_cell.toml")
    assert scene.axis.kind == "conveyor"
    with Cell(scene, scene.twin) as cell:
        belt = cell.conveyor
        for x, v in ((0.0, 0.0), (0.3, -0.2), (-0.25, 0.15)):
            q = [*POSE, x]
            qd = [0.0] * 6 + [v]
            M, h = cell.model(q, qd)
            m = pb.calculateMassMatrix(belt, [x], physicsClientId=cell.cid)[0][0]
            f = pb.calculateInverseDynamics(belt, [x], [v], [0.0], physicsClientId=cell.cid)
            assert M[6, 6] == pytest.approx(m, rel=1e-12)
            assert h[6] == pytest.approx(f[0], abs=1e-9)
            assert not M[6, :6].any() and not M[:6, 6].any()


@pytest.mark.parametrize("name", ["paper_sim.toml", "rv2fb_cell.toml"])
def test_the_measured_tool_is_where_pybullet_puts_the_tool_link(name):
    """The twin's actual TCP is the forward kinematics of its measured joints: the same
    point PyBullet's link state gives of its links, on the rail (the base moving with
    q7) and beside the conveyor, at poses all over the joints' ranges."""
    scene = load_scene(SCENES_DIR / name)
    plant = TwinPlant(scene)
    rng = np.random.default_rng(7)
    try:
        for _ in range(20):
            q = tuple(rng.uniform(-3.0, 3.0, 6))
            q7 = float(rng.uniform(-0.4, 0.4))
            plant.start(q, q7)
            got = plant.tcp_base()
            want = plant.cell.tcp_base(plant.last_q7())
            assert max(abs(g - w) for g, w in zip(got, want, strict=True)) < 1e-7
            assert plant.last_q7() == pytest.approx(q7, abs=1e-12)
    finally:
        plant.close()


@pytest.mark.parametrize("name", ["paper_sim.toml", "rv2fb_cell.toml"])
def test_the_links_model_is_what_pybullet_computes_of_the_same_bodies(name):
    """The mass matrix and bias the rotors' solve takes (twin.sim.dynamics) are PyBullet's
    own calculateMassMatrix and calculateInverseDynamics of the bodies it steps (the
    scene's mismatch draw on them), at states all over the joints' ranges and speeds: on
    the rail (its carriage the first joint) and beside the conveyor."""
    scene = load_scene(SCENES_DIR / name)
    assert scene.twin.mismatch is not None
    rng = np.random.default_rng(11)
    with Cell(scene, scene.twin) as cell:
        n = 7 if cell.layout == drive_core.LAYOUT_RAIL else 6
        for _ in range(25):
            q, qd = rng.uniform(-3.0, 3.0, 7), rng.uniform(-2.0, 2.0, 7)
            q[0 if n == 7 else 6] = rng.uniform(-0.4, 0.4)  # the axis [m]
            w = cell.readings(tuple(q), tuple(qd))
            M, h = np.empty((7, 7)), np.empty(7)
            drive_core.unpack(w, cell.layout, np.empty(7), np.empty(7), h, M)
            qa, qda = q[:n].tolist(), qd[:n].tolist()
            Mp = np.array(pb.calculateMassMatrix(cell.arm, qa, physicsClientId=cell.cid))
            hp = pb.calculateInverseDynamics(cell.arm, qa, qda, [0.0] * n, physicsClientId=cell.cid)
            if n == 7:  # the world's order (the rail first) against q1..q7's
                order = [1, 2, 3, 4, 5, 6, 0]
                Mp, hp = Mp[np.ix_(order, order)], np.asarray(hp)[order]
                M_arm, h_arm = M, h
            else:
                M_arm, h_arm = M[:6, :6], h[:6]
            assert np.abs(M_arm - Mp).max() <= 1e-12 * np.abs(Mp).max()
            assert np.abs(h_arm - hp).max() <= 1e-12 * np.abs(hp).max()


@pytest.mark.parametrize("x", [0.0, 3.0, -3.2, 7.0, -9.5, math.pi, -math.pi, 1e3, 2.5e-17])
def test_the_compiled_wrap_is_math_remainder(x):
    assert drive_core.wrap_pi(x) == pytest.approx(math.remainder(x, 2 * math.pi), abs=1e-12)


def test_the_run_log_keeps_every_cell_as_written(tmp_path):
    """The CSV's one-format-per-row fast path: a controller's 32-bit counter whole (not
    rounded to 9 digits), empty cells empty, text with a comma quoted, numbers to 9
    significant digits; read back by the csv module."""
    import csv

    from twin.runfolder.layout import CaseLog

    with CaseLog(tmp_path / "x.csv") as log:
        log.row(t_s=1 / 3, r=[1.0, 2.0], switch=1, margin="inf", robot={"robot_ccount": 4294967295})
        log.row(t_s=0.5, margin="a, b", devices={"div_rad": np.float64(0.25)})
    with (tmp_path / "x.csv").open() as f:
        first, second = csv.DictReader(f)
    assert first["t_s"] == "0.333333333" and first["robot_ccount"] == "4294967295"
    assert (first["x_m"], first["y_m"], first["z_m"]) == ("1", "2", "")
    assert first["switch"] == "1" and first["margin"] == "inf"
    assert second["margin"] == "a, b" and second["div_rad"] == "0.25"


def test_the_compiled_cells_are_pythons_own_digits():
    """The run log's compiled formatter against Python's %.9g, cell for cell: numbers of
    every size, short decimals, exact ties (half-even in Python, the kernel hands them
    back), integers of ten digits, zeros of both signs, infinities, NaN, the empty cell;
    an integer column's whole values whole, its fractions as any other number."""
    from twin.runfolder.cells import EMPTY, format_rows

    rng = np.random.default_rng(7)
    n = 200_000
    x = rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n)
    x[::7] = np.round(x[::7] * 1e3, 2)
    x[::11] = rng.integers(-(10**10), 10**10, x[::11].shape).astype(float)
    x[::13] = (rng.integers(0, 10**9, x[::13].shape) + 0.5) * 10.0 ** rng.integers(
        -9, 3, x[::13].shape
    )
    x[:10] = [0.0, -0.0, np.inf, -np.inf, np.nan, 1e22, 1e-4, 9.9999999997, 999999999.5, 5e-324]
    text = format_rows(x, np.zeros(8, dtype=bool)).decode()
    assert text.count("\r\n") == n // 8 and text.endswith("\r\n")
    assert text.replace("\r\n", ",").split(",")[:-1] == [f"{v:.9g}" for v in x]
    row = np.array([4294967295.0, 2.5, -3.0, EMPTY, np.nan, 1 / 3])
    whole = np.array([True, True, True, True, False, False])
    assert format_rows(row, whole) == b"4294967295,2.5,-3,,nan,0.333333333\r\n"
    with pytest.raises(ValueError, match="whole rows"):
        format_rows(row[:5], whole)


def test_a_row_of_the_wrong_kind_leaves_the_log_as_it_was(tmp_path):
    from twin.runfolder.cells import EMPTY
    from twin.runfolder.layout import CSV_COLUMNS, CaseLog

    with CaseLog(tmp_path / "x.csv") as log:
        log.cells([1.0] * len(CSV_COLUMNS))
        with pytest.raises(ValueError, match="numbers or EMPTY"):
            log.cells([2.0] * 10 + ["text"] + [2.0] * (len(CSV_COLUMNS) - 11))
        with pytest.raises(ValueError, match=f"has {len(CSV_COLUMNS)} cells"):
            log.cells([2.0])
        log.cells([EMPTY] * len(CSV_COLUMNS))
    lines = (tmp_path / "x.csv").read_text().splitlines()
    assert lines[1:] == [",".join(["1"] * len(CSV_COLUMNS)), "," * (len(CSV_COLUMNS) - 1)]


def test_a_last_row_cut_short_by_a_kill_is_left_out_and_the_rest_read(tmp_path):
    """A run killed in the middle of a write leaves its CSV cut anywhere (Linux ends the
    write at a page's edge): every whole row is read as written, the cut one left out,
    by the run folder's reader and the report's; so is a cut event's line."""
    from twin.report.data import read_csv, read_events
    from twin.runfolder.layout import CSV_COLUMNS, CaseLog, case_rows

    path = tmp_path / "system.csv"
    with CaseLog(path) as log:
        for k in range(50):
            log.row(t_s=k * 0.0071, s_m=k / 3, r=[k, -k / 7, 1e-9 * k])
    whole = path.read_bytes()
    ends = [i for i, b in enumerate(whole) if b == ord("\n")]
    for cut in (ends[-1] + 1, ends[-1] - 3, ends[20] + 5, ends[0] + 1, ends[0] - 2):
        path.write_bytes(whole[:cut])
        rows = case_rows(path)
        lines = sum(1 for i in ends if i < cut)  # (the whole lines before the cut)
        assert rows == _rows_of(whole)[:lines]
        assert all(len(r) == len(CSV_COLUMNS) for r in rows[1:])
        kept = max(lines - 1, 0)
        cols = read_csv(path)
        assert len(cols.get("t_s", [])) == kept
        if kept:
            assert cols["s_m"][-1] == float(f"{(kept - 1) / 3:.9g}")
    events = [{"case": "system", "kind": "jump", "time_s": k * 0.5} for k in range(3)]
    text = "".join(json.dumps(e) + "\n" for e in events)
    (tmp_path / "events.jsonl").write_text(text[:-7])  # (the third cut short)
    assert read_events(tmp_path) == {"system": events[:2]}


def _rows_of(data: bytes) -> list[list[str]]:
    import csv
    import io

    return list(csv.reader(io.StringIO(data.decode(), newline="")))


def test_every_compiled_kernel_has_its_one_signature():
    """A numba kernel without a signature compiles anew for each new argument type, the
    first time in a run's period (tens of milliseconds: the controller misses its
    cycles). Every kernel of the compiled cores has exactly one, and an int where a float
    is declared is converted, not compiled for."""
    from numba.core.registry import CPUDispatcher

    from control import core, fk_core, ik_core, kinematics, period, shaping_core, stream_core
    from twin.runfolder import cells
    from twin.sim import dynamics
    from vision import (
        camera,
        gauss,
        isoline,
        levels,
        light,
        pixelwise,
        refine,
        resample,
        simplify,
        splines,
    )

    kernels = [
        (mod.__name__, name, obj)
        for mod in (core, ik_core, drive_core, kinematics, fk_core, isoline, cells, stream_core)
        + (shaping_core,)
        + (period, dynamics, camera, gauss, light, pixelwise, refine, resample, simplify)
        + (levels, splines)
        for name, obj in vars(mod).items()
        if isinstance(obj, CPUDispatcher)
    ]
    assert len(kernels) >= 25
    for mod, name, k in kernels:
        assert len(k.signatures) == 1 and not k._can_compile, (mod, name)
    assert drive_core.wrap_pi(7) == pytest.approx(math.remainder(7, 2 * math.pi))
    assert len(drive_core.wrap_pi.signatures) == 1
