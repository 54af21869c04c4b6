"""The planned q7 (control/q7_plan.py, twin/case/q7_planning.py): the programme against
every way through a small grid, the plan's limits on a scene's path, and the planned
case beside the relay's in a run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from control.program_device import ProgramDevice
from control.q7_headroom import headroom_grid
from control.q7_plan import (
    AxisLimits,
    plan_grid,
    plan_q7,
    plan_step,
    stations,
)
from control.q7_programme import programme
from scenes import SCENES_DIR
from twin.case.loop import initial_config, scene_path
from twin.cli import main
from twin.files.scene import load_scene

from . import contents

PAPER = SCENES_DIR / "paper_sim.toml"


def _ways(K, G, j0, u0, U, A, rest):
    """Every way through the grid by brute force: (nodes, velocities) of each."""
    out = []

    def go(k, j, u, js, us):
        if k == K - 1:
            out.append((js, us))
            return
        for un in range(max(-U, u - A), min(U, u + A) + 1):
            jn = j + u + un
            if not 0 <= jn < G or (k + 1 >= rest and un != 0):
                continue
            if u and un and (u > 0) != (un > 0):  # the turn inside the grid's range
                beyond = u * u / abs(u - un)
                if not 0 <= (j + beyond if u > 0 else j - beyond) <= G - 1:
                    continue
            go(k + 1, jn, un, js + [jn], us + [un])

    go(0, j0, u0, [j0], [u0])
    return out


def _cost(H, js, us, cap, reversal):
    short = sum((cap - H[k, j]) ** 2 for k, j in enumerate(js) if k > 0) * 1e6
    travel = sum(abs(us[k] + us[k + 1]) for k in range(len(us) - 1))
    starts = sum(
        1
        for k in range(len(us) - 1)
        if us[k + 1] != 0 and (us[k] == 0 or (us[k] > 0) != (us[k + 1] > 0))
    )
    return short + travel + reversal * starts


@pytest.mark.parametrize("seed", range(6))
def test_the_programme_finds_the_best_way_through_a_small_grid(seed):
    """On random headroom over 8 stations and 9 nodes (some nodes blocked), the
    programme's way has the greatest worst headroom of all ways that end at rest (the
    start's aside: where the axis is, worse than all), and among those the least cost
    (shortfall, travel, starts), as a search of every way finds."""
    rng = np.random.default_rng(seed)
    K, G, U, A, cap, reversal = 8, 9, 2, 1, 0.15, 1.5
    H = np.minimum(rng.uniform(-0.1, 0.2, (K, G)), cap)
    H[rng.random((K, G)) < 0.1] = -1e9
    H[3] = -0.15  # (a station as bad everywhere: the worst ties, the rest decides)
    j0, u0 = 4, 0
    H[0, j0] = -0.5
    js, us, ok = programme(H, j0, u0, U, A, reversal)
    ways = [w for w in _ways(K, G, j0, u0, U, A, K - 2) if w[1][-1] == 0]
    assert ok and ways
    worst = [min(H[k, j] for k, j in enumerate(w[0]) if k) for w in ways]
    best = max(worst)
    assert min(H[k, j] for k, j in enumerate(js) if k) == pytest.approx(best, abs=1e-12)
    kept = [w for w, v in zip(ways, worst, strict=True) if v >= best - 1e-9]
    least = min(_cost(H, w[0], w[1], cap, reversal) for w in kept)
    assert _cost(H, list(js), list(us), cap, reversal) == pytest.approx(least, rel=1e-9)


def test_tables_kept_from_plan_to_plan_give_the_plans_new_ones_give():
    """A planner keeps the programme's tables (PlanWork): whatever a plan before left in
    them (another size, junk), the next plan is the one fresh tables give."""
    from control.q7_programme import PlanWork

    rng = np.random.default_rng(7)
    work = PlanWork()
    for K, G in ((30, 40), (5, 60), (9, 25), (30, 40)):  # ((5, 60): a band narrower than G)
        H = np.minimum(rng.uniform(-0.1, 0.2, (K, G)), 0.15)
        H[rng.random((K, G)) < 0.1] = -1e9
        best, cost, pred = work.tables(K, G, 5)
        best[:], cost[:], pred[:] = np.nan, -1.0, 3  # (junk from before)
        kept = programme(H, G // 2, 0, 2, 1, 1.5, work=work)
        fresh = programme(H, G // 2, 0, 2, 1, 1.5)
        assert kept[2] and np.array_equal(kept[0], fresh[0])
        assert np.array_equal(kept[1], fresh[1])


def test_the_start_does_not_count_in_the_worst_headroom():
    """Where the axis starts past a threshold, every way shares that start: the worst
    headroom that matters is the rest's. Staying costs one deep dip (less shortfall in
    all); leaving keeps a little headroom everywhere: the programme leaves."""
    K, G, U, A, cap = 7, 5, 2, 1, 0.15
    H = np.zeros((K, G))
    H[:, 2] = cap
    H[4, 2] = -0.05  # (the dip, where q7 stays)
    H[0, 2] = -0.5  # (the start, past its threshold)
    js, us, ok = programme(H, 2, 0, U, A, 1.5)
    assert ok
    assert min(H[k, j] for k, j in enumerate(js) if k) == 0.0


def test_only_the_nodes_a_way_can_reach_are_solved_and_they_are_as_the_whole_grid_s():
    """The plan solves the band of nodes the start can reach by each station (and one
    station's reach more, for the wraps between stations): there, the headroom and the
    wraps a step can cross are the whole grid's; beyond it, nothing is reachable."""
    scene, config, samples = _paper_stations()
    lim, c = scene.limits, scene.control
    rows = samples[::200]
    nodes = np.linspace(-1.0, 1.0, 201)
    args = (scene.robot.geometry, lim, config, c.thresholds, scene.axis)
    pose = (rows[:, 1:4], rows[:, 4:7], rows[:, 7:10], nodes)
    H, W = headroom_grid(*args, *pose)
    j0, step = 100, 6
    Hb, Wb = headroom_grid(*args, *pose, reach=(j0, step))
    for k in range(len(rows)):
        lo, hi = max(0, j0 - k * step), min(len(nodes), j0 + k * step + 1)
        assert np.array_equal(Hb[k, lo:hi], H[k, lo:hi])
        lo, hi = max(0, j0 - (k + 1) * step), min(len(nodes), j0 + (k + 1) * step + 1)
        assert np.array_equal(np.diff(Wb[k, lo:hi]), np.diff(W[k, lo:hi]))
        assert (Hb[k, :lo] == -1e9).all() and (Hb[k, hi:] == -1e9).all()
    assert (W > 0).any()  # (paper_sim's path wraps a joint somewhere on this grid)


def test_a_step_across_a_joint_s_wrap_counts_as_an_event():
    """Below node 2 the headroom is the cap, from node 2 up it is 0; but a joint wraps
    between nodes 1 and 2 at every station (its limit at +-pi lies between them): the
    way across would meet the limit, so the programme stays with less headroom."""
    K, G, U, A, cap = 6, 5, 2, 1, 0.15
    H = np.full((K, G), cap)
    H[:, 2:] = 0.0
    wraps = np.zeros((K, G), dtype=np.int64)
    wraps[:, 2:] = 1
    js, _, ok = programme(H, 3, 0, U, A, 1.5, wraps=wraps)
    assert ok and min(js) >= 2
    js, _, ok = programme(H, 3, 0, U, A, 1.5)  # (no wrap: down to the cap)
    assert ok and js[-1] < 2


def _paper_stations():
    scene = load_scene(PAPER)
    config = initial_config(scene)
    c = scene.control
    pd = ProgramDevice(scene_path(scene), c.tool_speed_m_s, c.dt_s, config)
    samples = pd.prepare(0.0)[0]
    return scene, config, samples


@pytest.mark.parametrize("accel", [None, 0.5])
def test_the_plan_keeps_the_drives_limits_and_ends_at_rest(accel):
    """paper_sim's whole path planned: q7 in its range, its speed and acceleration within
    the drive's at every millisecond (between the stations too), at rest at the end; its
    worst headroom above that of q7 held, the headroom it reports the indicators' there.
    With the scene's acceleration, and with one so low that a velocity step a station at
    the grid's first spacing would pass it."""
    scene, config, samples = _paper_stations()
    lim, c = scene.limits, scene.control
    axis = AxisLimits(lim.lower[6], lim.upper[6], c.v7_m_s, accel or c.q7_accel_m_s2)
    grid = plan_grid(axis, nodes=600)
    s, idx, t = stations(samples[:, 0], np.full(len(samples), c.tool_speed_m_s), grid.tau_s)
    rows = samples[idx]
    plan = plan_q7(
        scene.robot.geometry, lim, config, c.thresholds, scene.axis,
        s, rows[:, 1:4], rows[:, 4:7], rows[:, 7:10], t, 0.0, axis, grid,
    )  # fmt: skip
    tt = np.arange(0.0, t[-1], 1e-3)
    q = np.array([plan.at_t(x) for x in tt])
    v, a = np.diff(q) / 1e-3, np.diff(q, 2) / 1e-6
    assert q.min() >= axis.q7_min_m - 1e-12 and q.max() <= axis.q7_max_m + 1e-12
    assert np.abs(v).max() <= axis.speed_m_s * (1 + 1e-6)
    assert np.abs(a).max() <= axis.accel_m_s2 * (1 + 1e-3)
    assert plan.v_m_s[-1] == 0.0 and plan.q7_m[-1] == plan.q7_m[-2]
    assert plan.travel_m > 0.5  # (paper_sim needs the rail)
    held = headroom_grid(
        scene.robot.geometry, lim, config, c.thresholds, scene.axis,
        rows[:, 1:4], rows[:, 4:7], rows[:, 7:10], np.array([0.0]),
    )[0]  # fmt: skip
    assert plan.worst_headroom > held.min() + 0.1
    again = [
        headroom_grid(
            scene.robot.geometry, lim, config, c.thresholds, scene.axis,
            rows[k : k + 1, 1:4], rows[k : k + 1, 4:7], rows[k : k + 1, 7:10],
            np.array([plan.q7_m[k]]),
        )[0][0, 0]
        for k in range(0, len(s), 7)
    ]  # fmt: skip
    assert np.allclose(again, plan.headroom[::7], atol=1e-12)


def test_the_planned_case_runs_beside_the_relay(tmp_path):
    """paper_sim, --q7 both, kinematic: three cases; the planned one completes, moves q7
    within the drive's speed every period, reverses it far less than the relay, and says
    how long its plans took; the guard's events are in events.jsonl."""
    assert main(["run", str(PAPER), "--kinematic", "--q7", "both", "-o", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    cases = summary["cases"]
    assert set(cases) == {"held", "system", "planned"}
    planned, relay = cases["planned"]["q7"], cases["system"]["q7"]
    assert cases["planned"]["completed"]
    assert planned["speed_peak_m_s"] <= 0.5 * (1 + 1e-9)
    assert planned["reversals"] * 20 < relay["reversals"]
    assert planned["plans"] >= 1 and planned["plan_time_ms"]["max"] > 0
    assert planned["worst_margin"] <= relay["worst_margin"]
    guards = [
        json.loads(line)
        for line in (tmp_path / "events.jsonl").read_text().splitlines()
        if '"q7_guard"' in line
    ]
    assert len(guards) == len(cases["planned"]["events_by_kind"].get("q7_guard", []))
    planned_rows = contents.table(tmp_path / "planned.csv", ("t_s", "q7_m", "q7_ref_m"))
    assert len(planned_rows) == cases["planned"]["periods"], len(planned_rows)


def test_a_lockstep_run_s_planning_process_makes_the_twin_s_plan():
    """The same path, the same start: the plan a wall-clock run makes in its planning
    process (a spawned, niced process) is the twin's, made in the loop, number for number."""
    from twin.case.q7_planning import CasePlanner

    scene = load_scene(PAPER)
    config = initial_config(scene)
    c = scene.control
    plans = []
    for background in (False, True):
        pd = ProgramDevice(scene_path(scene), c.tool_speed_m_s, c.dt_s, config)
        planner = CasePlanner(scene, config, background=background)
        try:
            planner.first(pd, scene.q7_start_m)
            plans.append(planner._first[1])
        finally:
            planner.close()
    twin, lockstep = plans
    assert len(twin.s_m) > 10 and twin.travel_m > 0.1
    for name in ("s_m", "t_s", "q7_m", "v_m_s", "headroom"):
        assert np.array_equal(getattr(twin, name), getattr(lockstep, name)), name


def test_the_period_s_step_keeps_the_drives_limits():
    """plan_step, the control period's read of a plan: a plan that asks for twice the
    drive's speed is followed within its speed and acceleration, from rest."""

    s = np.linspace(0, 1, 11)
    plan_table = np.zeros((12, 6))
    plan_table[0] = [11, 0, 0.02, 0.0, 0.5, 4.0]
    plan_table[1:, 0] = s
    plan_table[1:, 1] = s  # (1 s a metre)
    plan_table[1:, 2] = 5.0 * s  # (the plan asks for 5 m/s: twice the drive's)
    plan_table[1:, 3] = 5.0
    q7, v = 0.0, []
    for k in range(1, 200):
        nxt = plan_step(plan_table, k * 0.005, q7, 0.005)
        v.append((nxt - q7) / 0.005)
        q7 = nxt
    v = np.array([0.0, *v])  # (from rest)
    assert np.abs(v).max() <= 0.5 + 1e-12
    assert np.abs(np.diff(v)).max() / 0.005 <= 4.0 + 1e-9
    assert v[-1] == pytest.approx(0.5)  # (it reached the drive's speed, and held it)


def test_the_period_s_step_comes_back_onto_a_plan_without_overshooting():
    """Off its plan (it began moving away at the relay's full speed, as when a plan takes
    over from the relay), the step brakes, comes back and settles on the plan, crossing
    it once at most: the plan's velocity plus what can be braked in the distance left."""
    s = np.linspace(0, 4, 41)
    plan_table = np.zeros((42, 6))
    plan_table[0] = [41, 0, 0.02, 0.5, 0.5, 4.0]  # (moving at +0.5 m/s now)
    plan_table[1:, 0] = s
    plan_table[1:, 1] = s  # (1 s a metre)
    plan_table[1:, 2] = -0.1 * s  # (the plan goes the other way at 0.1 m/s)
    plan_table[1:, 3] = -0.1
    q7, err, v = 0.0, [], [0.5]
    for k in range(1, 600):
        nxt = plan_step(plan_table, k * 0.005, q7, 0.005)
        v.append((nxt - q7) / 0.005)
        q7 = nxt
        err.append(q7 - (-0.1 * k * 0.005))
    err, v = np.array(err), np.array(v)
    assert np.abs(v).max() <= 0.5 + 1e-12 and np.abs(np.diff(v)).max() / 0.005 <= 4.0 + 1e-9
    crossings = np.count_nonzero(np.diff(np.sign(err[np.abs(err) > 1e-9])))
    assert crossings <= 1
    assert np.abs(err[-100:]).max() < 1e-6  # (on the plan, and kept there)


def test_the_stations_are_timed_over_the_start_s_ramp():
    """From rest at the start (the program device's ramp): the stations' times are the
    ramp's, finite at zero speed; the last sample is reached at the ramp's time."""
    pd = ProgramDevice(scene_path(load_scene(PAPER)), 0.5, 0.001, (0, -1, 1), ramp_s=0.2)
    s = np.linspace(0.0, 0.05, 501)  # (the ramp covers V T / 2 = 0.05 m)
    v = pd.ramp_speed(s)
    assert v[0] == 0.0 and v[-1] == pytest.approx(0.5) and np.all(np.diff(v) >= 0)
    at, _, t = stations(s, v, 0.01)
    assert t[-1] == pytest.approx(0.2, abs=0.01)
    # each station where the smoothstep's s(t) = V T (x^3 - x^4 / 2) has the tool then,
    # within 10 ms (the first sample's interval, from rest, is taken at uniform acceleration)
    x = np.linspace(0.0, 1.0, 1001)
    t_true = np.interp(at, 0.5 * 0.2 * (x**3 - 0.5 * x**4), 0.2 * x)
    assert np.abs(t_true - t).max() < 0.01
    assert np.all(pd.ramp_speed(np.array([0.06, 1.0])) == 0.5)


@pytest.mark.parametrize(
    "line, said",
    [
        ('q7_mode = "greedy"', "q7_mode: expected one of 'relay', 'planned'"),
        ("plan_nodes = 1000.5", "plan_nodes: expected a whole number of nodes"),
        ("plan_nodes = 4", "plan_nodes: expected 10 to 100000 nodes"),
        ("plan_cap = -0.1", "plan_cap: expected a number >= 0"),
    ],
)
def test_bad_plan_settings_are_named(tmp_path, line, said):
    from control.errors import TwincellError

    text = PAPER.read_text().replace("[control]\n", f"[control]\n{line}\n", 1)
    scene = tmp_path / "paper_sim.toml"
    scene.write_text(text.replace('robot = "robots/', f'robot = "{SCENES_DIR}/robots/'))
    with pytest.raises(TwincellError, match=said.replace("(", r"\(").replace(")", r"\)")):
        load_scene(scene)
