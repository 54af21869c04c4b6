"""Program device and paths: streaming equals whole, orientation stays orthonormal."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from control.errors import InputError
from control.path import SplinePath, Waypoints
from control.program_device import ProgramDevice


def _frame(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    return a, np.array([0.0, 0.0, 1.0])


def _segments() -> list[Waypoints]:
    rng = np.random.default_rng(3)
    segs = []
    for n in (4, 3, 2):
        r = rng.uniform(-0.5, 0.5, (n, 3))
        frames = [_frame(y) for y in rng.uniform(-2, 2, n)]
        segs.append(
            Waypoints(r, np.array([f[0] for f in frames]), np.array([f[1] for f in frames]))
        )
    return segs


def _stream(arrivals: list[int]) -> list[tuple]:
    """Run a PD where segment i is appended at period arrivals[i]."""
    path = SplinePath()
    pd = ProgramDevice(path, 0.5, 0.001, (0, -1, 1))
    segs = _segments()
    out = []
    for k in range(60000):
        while segs and arrivals[len(arrivals) - len(segs)] <= k:
            path.append(segs.pop(0))
            if not segs:
                path.finish()
        o = pd.step()
        out.append((o.sample.r, o.sample.a, o.sample.b, o.dry, o.sample.s_m))
        if o.done:
            return out
    raise AssertionError("the path never ended")


def test_streamed_path_gives_the_same_references_as_whole():
    whole = _stream([0, 0, 0])
    streamed = _stream([0, 5, 6])  # each segment arrives before the PD needs it
    assert len(whole) == len(streamed)
    assert np.array_equal(np.array([w[0] for w in whole]), np.array([s[0] for s in streamed]))
    assert np.array_equal(np.array([w[1] for w in whole]), np.array([s[1] for s in streamed]))


def test_a_dry_path_holds_the_last_pose_and_says_so():
    late = _stream([0, 12000, 12001])
    dry = [i for i, row in enumerate(late) if row[3]]
    assert dry, "the PD never reported running dry"
    held = late[dry[0]][0]
    assert all(late[i][0] == held for i in dry)
    # Before and after the hold, the references are those of the whole path at the same
    # arc length: the tool resumes where it stopped.
    whole = SplinePath()
    for seg in _segments():
        whole.append(seg)
    hint = 0
    for r, _, _, is_dry, s_m in late:
        if not is_dry:
            sample, hint = whole.sample(s_m, hint)
            assert np.allclose(r, sample.r, atol=1e-12)


def test_constant_speed_and_orthonormal_orientation():
    path = SplinePath()
    for seg in _segments():
        path.append(seg)
    path.finish()
    pd = ProgramDevice(path, 0.5, 0.001, (0, -1, 1))
    pts, frames = [], []
    while True:
        o = pd.step()
        pts.append(o.sample.r)
        frames.append((o.sample.a, o.sample.b))
        if o.done:
            break
    steps = np.linalg.norm(np.diff(np.array(pts), axis=0), axis=1)[:-1]
    assert np.allclose(steps, 0.0005, rtol=2e-3)
    a = np.array([f[0] for f in frames])
    b = np.array([f[1] for f in frames])
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-12)
    assert np.allclose(np.einsum("ij,ij->i", a, b), 0.0, atol=1e-12)


def test_bad_waypoints_are_named():
    a, b = _frame(0.0)
    with pytest.raises(InputError, match="two waypoints"):
        SplinePath().append(Waypoints(np.zeros((1, 3)), a[None], b[None]))
    with pytest.raises(InputError, match="orthogonal"):
        SplinePath().append(Waypoints(np.eye(3)[:2], np.array([a, a]), np.array([a, a])))
    path = SplinePath()
    path.append(Waypoints(np.eye(3)[:2], np.array([a, a]), np.array([b, b])))
    path.finish()
    with pytest.raises(InputError, match="finished"):
        path.append(Waypoints(np.eye(3)[:2], np.array([a, a]), np.array([b, b])))


def test_segments_prepared_elsewhere_attach_to_the_same_path():
    """Segments prepared from the path's end (pickled there and back, as a worker process
    sends them) and attached give exactly the path that appending makes; one prepared on
    an end that has moved on is refused."""
    import pickle

    from control.path import prepare_segment

    whole, parts = SplinePath(), SplinePath()
    for w in _segments():
        whole.append(w)
        end = pickle.loads(pickle.dumps(parts.end()))
        parts.attach(pickle.loads(pickle.dumps(prepare_segment(end, w))))
    assert parts.s_list == whole.s_list and parts.r_list == whole.r_list
    assert parts.a_list == whole.a_list and parts.b_list == whole.b_list
    assert parts.k_list == whole.k_list and len(whole.k_list) == len(whole.s_list)
    assert parts.labels == whole.labels and parts.length_m == whole.length_m
    stale = prepare_segment(whole.end(), _segments()[1])
    whole.append(_segments()[2])
    with pytest.raises(InputError, match="another end"):
        whole.attach(stale)


def test_a_segment_sampled_in_the_thread_joins_where_the_path_ends():
    """The wall clock's segment sampler (twin.case.segments): nothing until the thread
    is done, then the very samples an append makes (kept while the end stays, as the
    loop asks ahead of a segment's arrival); asked again from the new end when the path
    grew meanwhile (another segment came first), never attached stale."""
    from twin.case.segments import SegmentPreparer

    first, second, third = _segments()
    whole = SplinePath()
    for w in (first, second, third):
        whole.append(w)
    path = SplinePath()
    path.append(first)
    prep = SegmentPreparer()
    try:
        assert prep.ready(path.end(), third) is None  # asked: under way
        path.append(second)  # the end moves before it is done
        got = None
        for _ in range(2000):  # bounded: 2000 x 5 ms
            got = prep.ready(path.end(), third)
            if got is not None:
                break
            time.sleep(0.005)
        assert got is not None
        assert (got.start.segments, got.start.length_m) == (2, path.length_m)
        assert prep.ready(path.end(), third) is got  # kept until used: not sampled anew
        path.attach(got)
    finally:
        prep.close()
    assert path.s_list == whole.s_list
    assert path.r_list == whole.r_list


def _corner_path() -> SplinePath:
    """Along x, a corner a fraction of a millimetre round, then along y (the kind a path
    within a tolerance of a sharp-cornered part has)."""
    rc = 2e-4
    arc = [
        (0.03 - rc + rc * np.sin(t), rc - rc * np.cos(t), 0.0) for t in np.linspace(0, np.pi / 2, 7)
    ]
    along_x = [(x, 0.0, 0.0) for x in np.arange(0.0, 0.0298, 1e-3)]
    along_y = [(0.03, y, 0.0) for y in np.arange(1.2e-3, 0.03, 1e-3)]
    r = np.array(along_x + arc + along_y)
    a = np.tile([0.0, 0.0, -1.0], (len(r), 1))
    b = np.tile([1.0, 0.0, 0.0], (len(r), 1))
    path = SplinePath()
    path.append(Waypoints(r, a, b))
    path.finish()
    return path


def _speeds(pd: ProgramDevice, dt: float) -> tuple[np.ndarray, np.ndarray]:
    s = []
    for _ in range(100_000):
        o = pd.step()
        s.append(o.sample.s_m)
        if o.done:
            break
    s = np.asarray(s)
    return s[1:], np.diff(s) / dt


def test_an_acceleration_limit_slows_the_tool_round_a_tight_corner_only():
    """The speed round the corner within sqrt(a / kappa) of the path there, no change
    of speed from one period to the next above a dt, and full speed on the straights;
    without the limit, the paper's constant speed through the corner."""
    dt, v, a = 0.005, 0.025, 0.5
    s, speed = _speeds(ProgramDevice(_corner_path(), v, dt, (0, -1, 1)), dt)
    assert np.allclose(speed[:-1], v)
    path = _corner_path()
    pd = ProgramDevice(path, v, dt, (0, -1, 1), accel_m_s2=a)
    s, speed = _speeds(pd, dt)
    # the path's curvature at each period's place, from its stored samples
    ps, pr = np.asarray(path.s_list), np.asarray(path.r_list)
    h = np.diff(ps)
    d = np.diff(pr, axis=0) / h[:, None]
    kappa = np.zeros(len(ps))
    kappa[1:-1] = np.linalg.norm(np.diff(d, axis=0), axis=1) * 2 / (h[:-1] + h[1:])
    k_at = np.interp(s, ps, kappa)
    tight = k_at > 1000.0  # a bend under 1 mm round
    assert tight.any()
    assert np.all(speed[tight] <= np.sqrt(a / k_at[tight]) * 1.3 + a * dt)
    assert speed.min() < 0.4 * v
    # a dt a period (braking on speeds taken at each period's start overshoots that by
    # (a dt)^2 / 2v, and the last period is cut short by the path's end)
    change = np.abs(np.diff(speed))[:-1]
    assert np.all(change <= a * dt * 1.1)
    straight = (s > 0.005) & (s < 0.015)
    assert np.allclose(speed[straight], v)
    assert 0 < pd.slowest_m_s < 0.4 * v
    with pytest.raises(InputError, match="positive acceleration"):
        ProgramDevice(path, v, dt, (0, -1, 1), accel_m_s2=0.0)


def test_a_path_still_growing_is_braked_to_at_its_end_and_left_at_speed_once_it_grows():
    """With an acceleration limit the tool that catches up with a path still growing
    stops at its end within the limit (running into it at speed stopped the tool in one
    period: the default job's arm waiting at point 1 while the belt moved, its joints'
    references cut by the shaping), and goes on from rest within it once a segment is
    appended; a segment appended in time costs only the brake's last stretch."""
    dt, v, a = 0.005, 0.025, 0.5
    pts = [(x, 0.0, 0.0) for x in np.arange(0.0, 0.0101, 1e-3)]
    more = [(0.01 + x, 0.0, 0.0) for x in np.arange(0.0, 0.0101, 1e-3)]
    down, along = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])

    def seg(pts):
        return Waypoints(np.array(pts), np.tile(down, (len(pts), 1)), np.tile(along, (len(pts), 1)))

    path = SplinePath()
    path.append(seg(pts))
    pd = ProgramDevice(path, v, dt, (0, -1, 1), accel_m_s2=a)
    s, dry = [], []
    for k in range(2000):
        if k == 800:  # long after the tool got to the first segment's end
            path.append(seg(more))
            path.finish()
        o = pd.step()
        s.append(o.sample.s_m)
        dry.append(o.dry)
        if o.done:
            break
    assert o.done and any(dry)
    speed = np.diff(s) / dt
    assert speed.max() == pytest.approx(v)
    assert np.all(np.abs(np.diff(speed)) <= a * dt * 1.1)  # never a step: in, out, at the end
    first = int(np.argmax(dry))  # where it stood: the first segment's end, at rest
    assert s[first] == pytest.approx(0.01, abs=1e-9) and speed[first - 1] < 2 * a * dt


def test_sampling_a_segment_in_a_thread_leaves_the_collector_alone(monkeypatch):
    """A real-time loop turns the cyclic collector off for its run; a segment sampled in
    a thread meanwhile must not switch it (a thread that found it on and turned it back
    on after would undo the loop's). The main thread's sampling turns it off for the
    while, and back on as it was."""
    import gc
    import threading
    import types

    from control import path as path_module

    calls = []
    spy = types.SimpleNamespace(
        isenabled=gc.isenabled,
        disable=lambda: calls.append(("disable", threading.current_thread().name)),
        enable=lambda: calls.append(("enable", threading.current_thread().name)),
    )
    monkeypatch.setattr(path_module, "gc", spy)
    segs = _segments()
    t = threading.Thread(target=lambda: SplinePath().append(segs[0]), name="sampler")
    t.start()
    t.join(timeout=30)
    assert not t.is_alive() and calls == []
    SplinePath().append(segs[0])
    main = threading.main_thread().name
    assert calls == [("disable", main)] + ([("enable", main)] if gc.isenabled() else [])


def test_a_run_samples_each_of_the_scenes_segments_once(monkeypatch):
    """The length estimate's samples are the path's (paper_sim's two segments were
    sampled twice a case, a tenth of its run), and a run still gives the references a
    path sampled on its own does."""
    import control.path
    from scenes import SCENES_DIR
    from twin.case import loop as case_module
    from twin.case import setup
    from twin.files.scene import load_scene

    scene = load_scene(SCENES_DIR / "paper_sim.toml")
    config = case_module.initial_config(scene)
    calls = []
    real = control.path.prepare_segment

    def counted(end, w):
        calls.append(end.segments)
        return real(end, w)

    monkeypatch.setattr(control.path, "prepare_segment", counted)
    monkeypatch.setattr(setup, "prepare_segment", counted)
    res = case_module.run_case(scene, "system", config)
    assert res.completed and sorted(calls) == [0, 1]
    whole = SplinePath()
    for seg in scene.segments:
        whole.attach(real(whole.end(), seg.waypoints))
    assert res.path_length_m == whole.length_m


def test_a_late_segment_joins_in_the_first_period_it_has_arrived(tmp_path):
    """paper_sim with its second segment known only well after the first is drawn: the
    tool waits (dry periods), and the segment joins in the first period at or after its
    arrival, not a period later (the loop skips its look at the pending segments until
    one can arrive)."""
    import csv
    import dataclasses

    from scenes import SCENES_DIR
    from twin.case import loop as case_module
    from twin.files.scene import load_scene
    from twin.runfolder.layout import CaseLog

    scene = load_scene(SCENES_DIR / "paper_sim.toml")
    first, second = scene.segments[0], scene.segments[1]
    arrive_s = 12.0173  # between two periods, after the first segment's end
    scene = dataclasses.replace(
        scene, segments=(first, dataclasses.replace(second, arrive_s=arrive_s))
    )
    config = case_module.initial_config(scene)
    with CaseLog(tmp_path / "late.csv") as log:
        res = case_module.run_case(scene, "system", config, log)
    assert res.completed
    with (tmp_path / "late.csv").open() as f:
        rows = [(float(r["t_s"]), r["dry"] == "1") for r in csv.DictReader(f)]
    dry_t = [t for t, dry in rows if dry]
    assert dry_t and dry_t[-1] < arrive_s  # it waited, until the segment came
    resumed = next(t for t, dry in rows if t > dry_t[-1])
    dt = scene.control.dt_s
    assert resumed >= arrive_s - 1e-9 and resumed < arrive_s + dt - 1e-9


def test_the_compiled_period_follows_the_path_as_it_grows_and_ends():
    """The twin's period (control.period.ControlPeriod, which keeps the path's part of
    its arguments between changes) gives the program device's own references period
    for period while the path grows by a segment (not finished yet: the tool rides on
    into it) and then ends (its last period DONE), as ProgramDevice.step on the same
    path at the same times does."""
    from control.events import EventDetector
    from control.period import P_S, ControlPeriod
    from control.stream_core import DONE, DRY, N_SAMPLE
    from scenes import SCENES_DIR
    from twin.case.loop import build_cycle, initial_config
    from twin.files.scene import load_scene

    scene = load_scene(SCENES_DIR / "paper_sim.toml")
    c, config = scene.control, initial_config(scene)
    first, second = scene.segments[0].waypoints, scene.segments[1].waypoints
    paths = SplinePath(), SplinePath()
    pds = [ProgramDevice(p, c.tool_speed_m_s, c.dt_s, config, c.speed_ramp_s) for p in paths]
    detector = EventDetector(scene.limits, scene.robot.qd_max_rad_s, c.dt_s, scene.events)
    period = ControlPeriod(pds[1], build_cycle(scene, config, hold_q7=False), detector)
    for p in paths:
        p.append(first)
    first_periods = round(paths[0].length_m / (c.tool_speed_m_s * c.dt_s))
    grow_at, finish_at = first_periods // 2, first_periods + 300
    q7 = scene.q7_start_m  # (held: the references are the PD's whatever the cycle does)
    for k in range(10 * first_periods):
        if k == grow_at:
            for p in paths:
                p.append(second)
        if k == finish_at:
            for p in paths:
                p.finish()
        want = pds[0].step()
        bits = period.step(k * c.dt_s, q7, q7)
        got = period.per[P_S : P_S + N_SAMPLE]
        assert got[0] == want.sample.s_m and tuple(got[1:4]) == want.sample.r, k
        assert bool(bits & DRY) == want.dry and bool(bits & DONE) == want.done, k
        if want.done:
            break
    else:
        raise AssertionError("the path never ended")
    assert k > finish_at and pds[0].s_m > paths[0].length_m - 1e-9


def test_a_real_time_periods_upkeep_waits_for_the_time_and_never_longer_than_its_bound():
    """A real-time period short of time puts the path's upkeep off (control.period's
    ``upkeep`` False; twin.case.upkeep.UpkeepBudget decides it from the plant's spare
    time): the path's growth is taken UPKEEP_WAIT_MAX periods late at the latest, the
    references before it are the old path's, and the tool still reaches the end; with
    the time to spare nothing waits and the references are the program device's own."""
    from control.events import EventDetector
    from control.period import P_S, UPKEEP_WAIT_MAX, ControlPeriod
    from control.stream_core import DONE, N_SAMPLE
    from scenes import SCENES_DIR
    from twin.case.loop import build_cycle, initial_config
    from twin.case.upkeep import UpkeepBudget
    from twin.files.scene import load_scene

    scene = load_scene(SCENES_DIR / "paper_sim.toml")
    c, config = scene.control, initial_config(scene)
    first, second = scene.segments[0].waypoints, scene.segments[1].waypoints
    detector = EventDetector(scene.limits, scene.robot.qd_max_rad_s, c.dt_s, scene.events)
    paths = SplinePath(), SplinePath(), SplinePath()
    periods = [
        ControlPeriod(
            ProgramDevice(p, c.tool_speed_m_s, c.dt_s, config, c.speed_ramp_s),
            build_cycle(scene, config, hold_q7=False),
            detector,
        )
        for p in paths
    ]
    budgets = [UpkeepBudget(lambda: math.inf), UpkeepBudget(lambda: 0.0)]
    for p in paths:
        p.append(first)
    first_periods = round(paths[0].length_m / (c.tool_speed_m_s * c.dt_s))
    grow_at = first_periods // 2
    q7 = scene.q7_start_m
    took_at = None
    ends = [None, None, None]
    for k in range(10 * first_periods):
        if k == grow_at:
            for p in paths:
                p.append(second)
                p.finish()
        t = k * c.dt_s
        bits = [periods[0].step(t, q7, q7, upkeep=(k < grow_at or k > grow_at + 50))]
        bits += [b.step(pd, t, q7, q7) for b, pd in zip(budgets, periods[1:], strict=True)]
        cells = [pd.per[P_S : P_S + N_SAMPLE].tolist() for pd in periods]
        assert cells[1] == cells[0] or grow_at <= k <= grow_at + 50, k  # (no time: never)
        assert periods[0].waited <= UPKEEP_WAIT_MAX and periods[2].waited <= UPKEEP_WAIT_MAX
        if k >= grow_at and took_at is None and periods[0].waited == 0:
            took_at = k
        for i, b in enumerate(bits):
            if b & DONE and ends[i] is None:
                ends[i] = k
        if all(e is not None for e in ends):
            break
    assert took_at == grow_at + UPKEEP_WAIT_MAX, took_at
    assert all(e is not None for e in ends), ends  # the path's growth was taken: it ended
    assert budgets[0].waits == 0 and budgets[0].forced == 0
    assert budgets[1].waits > 0 and budgets[1].forced > 0
    # the one put off as long as it may be is as far behind as the wait, no further
    assert ends[0] - ends[1] <= UPKEEP_WAIT_MAX and ends[2] - ends[1] <= UPKEEP_WAIT_MAX
