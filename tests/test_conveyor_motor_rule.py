"""The motor's rule on the real firmware (the emulated ATmega328P, its real protocol over
a real pty): a host that asks for a reversal every period cannot make the belt reverse
more often than its drive file allows, nor accelerate past its limit, and the board says
why in its state lines. The twin's copy of the rule (control.belt_rule) moves its belt
the same way. The belt's truth is the emulator's model, on the emulated MCU's clock."""

from control.belt_rule import BELT_TICK_S, BeltRule
from hardware.clock import PeriodClock
from hardware.conveyor_drive import load_conveyor_drive
from hardware.conveyor_protocol import FLAG_ACCEL_LIMIT, FLAG_REVERSAL_WAIT
from hardware.realtime import realtime_section

from .conveyorboard import DT, started

DRIVE = load_conveyor_drive()


def _buzzing(t_s: float, k: int) -> float:
    """A host that would make a belt buzz [m]: a triangle 5 mm either side of 0 that
    turns every 0.2 s, and 50 um more either way, the side changing every period."""
    phase = (t_s / 0.4) % 1.0
    tri = 0.005 * (4.0 * phase - 1.0 if phase < 0.5 else 3.0 - 4.0 * phase)
    return tri + (50e-6 if k % 2 == 0 else -50e-6)


def _rule() -> BeltRule:
    """The drive file's rule, at rest at 0."""
    rule = BeltRule(
        DRIVE.speed_max_m_s,
        DRIVE.reference_accel_m_s2,
        DRIVE.reversal_min_s,
        DRIVE.reversal_speed_m_s,
    )
    rule.start(0.0)
    return rule


def _travel_speed(t: list[float], x: list[float], window_s: float):
    """The belt's speed over ``window_s`` windows back from each sample [m/s]."""
    out_t, out_v, j = [], [], 0
    for i in range(len(t)):
        while t[i] - t[j] > window_s:
            j += 1
        if j > 0 and t[i] - t[j - 1] >= window_s:
            out_t.append(t[i])
            out_v.append((x[i] - x[j - 1]) / (t[i] - t[j - 1]))
    return out_t, out_v


def _reversals(times: list[float], speeds: list[float], threshold: float) -> list[float]:
    """When a speed of at least ``threshold`` one way follows one so the other."""
    out, way = [], 0
    for t, v in zip(times, speeds, strict=True):
        if abs(v) >= threshold:
            d = 1 if v > 0 else -1
            if way and d != way:
                out.append(t)
            way = d
    return out


def test_a_host_reversing_every_period_cannot_make_the_belt_buzz(board):
    emu, link = board
    started(link)
    n = round(10.0 / DT)
    refs = [_buzzing(k * DT, k) for k in range(n)]
    truths, flags = [], 0
    with realtime_section(lock_memory=False):
        clock = PeriodClock(DT)
        clock.start()
        for ref in refs:
            st = link.command(ref)
            if st is not None:
                flags |= st.flags
            truth = emu.truth()
            if truth is not None and (not truths or truth.t_s > truths[-1].t_s):
                truths.append(truth)
            clock.wait()
    assert len(truths) > 500
    t = [x.t_s for x in truths]
    # the belt's travel reversed (it is driven), but never sooner than the motor allows:
    # its speed over 50 ms (the position loop, holding the belt at rest, turns the motor
    # a little either way for a few ms: +-4 mm/s seen, 0.01 mm; a servo's standstill,
    # not a reversal of the belt's travel)
    tw, vw = _travel_speed(t, [x.x_m for x in truths], 0.05)
    rev = _reversals(tw, vw, DRIVE.reversal_speed_m_s)
    gaps = [b - a for a, b in zip(rev, rev[1:], strict=False)]
    print(f"belt: {len(rev)} reversals in 10 s, gaps {[round(g, 3) for g in gaps]}")
    assert 2 <= len(rev) <= 10.0 / DRIVE.reversal_min_s + 1
    assert min(gaps) >= DRIVE.reversal_min_s - 0.05  # (the belt lags its reference)
    # its acceleration, the change of that speed over 50 ms, within the drive's limit
    _, va = _travel_speed(tw, vw, 0.05)
    accel = max(abs(a) for a in va)
    print(f"belt: peak acceleration {accel:.3f} m/s^2 (limit {DRIVE.accel_max_m_s2})")
    assert accel <= DRIVE.accel_max_m_s2
    # and the board said why: a reversal held back, a speed change cut
    assert flags & FLAG_REVERSAL_WAIT and flags & FLAG_ACCEL_LIMIT


def test_the_twin_s_copy_of_the_rule_keeps_it_as_the_firmware_does():
    """The same host's references through control.belt_rule: the same reversals and no
    more acceleration (the steps of the firmware's follow_reference in Python's floats)."""
    rule = _rule()
    n = round(10.0 / DT)
    t, v = [], []
    for k in range(n):
        _, speed = rule.follow(_buzzing(k * DT, k), DT)
        t.append((k + 1) * DT)
        v.append(speed)
    rev = _reversals(t, v, DRIVE.reversal_speed_m_s)
    gaps = [b - a for a, b in zip(rev, rev[1:], strict=False)]
    assert len(rev) >= 2 and min(gaps) >= DRIVE.reversal_min_s
    # (a host's period holds 7 or 8 of the rule's 1 ms ticks)
    dv = [abs(b - a) for a, b in zip(v, v[1:], strict=False)]
    assert max(dv) <= DRIVE.reference_accel_m_s2 * 8 * BELT_TICK_S * (1 + 1e-9)
    assert rule.wait_ticks > 0 and rule.cut_ticks > 0


def test_a_reference_that_keeps_the_rule_is_followed_as_it_is():
    """A ramp at the cell's 12.5 mm/s (reached within the limit): the rule's reference
    runs at the host's speed to a micrometre a second and within a tick's travel of the
    host's reference (its ticks, 1 ms apart, fall anywhere in the host's 7.1 ms), and it
    never cuts or waits."""
    rule = _rule()
    v, ref, refs, got, speeds = 0.0, 0.0, [], [], []
    for _ in range(400):
        v = min(0.0125, v + 0.1 * DT)  # (the default job's relay: 0.1 m/s^2)
        ref += v * DT
        refs.append(ref)
        at, speed = rule.follow(ref, DT)
        got.append(at)
        speeds.append(speed)
    lag = [g - r for g, r in zip(got, refs, strict=True)]
    print(f"the rule's reference less the host's: {1e6 * min(lag):.2f} to {1e6 * max(lag):.2f} um")
    assert max(abs(x) for x in lag) <= 0.0125 * 1e-3 + 1e-6
    assert all(abs(x - 0.0125) < 1e-6 for x in speeds[-200:])
    assert rule.wait_ticks == 0 and rule.cut_ticks == 0
