"""What a lockstep run says of itself in summary.json: the periods missed and why, the
divergence's warnings and stop, the stop's deceleration, the real-time rights in force,
as :class:`twin.plants.lockstep.LockstepPlant`'s part."""

from __future__ import annotations

import math
import time

from hardware.realtime import (
    stolen_s,
)

MISS_LOG = 200
"""The controller's missed periods kept one by one for summary.json (the first so many)."""


class _LockstepReport:
    """LockstepPlant's part: see its module."""

    def _controller_misses(self, stopping: bool) -> None:
        """The rises of the controller's TCount in this period's reply: each warns and is
        judged; ``stop_controller_misses`` of them within ``miss_window_s`` stop."""
        if self._unjudged:
            self._judge_misses()
        misses = self.link.stats.controller_misses
        if misses <= self._misses_seen:
            return
        now, limit = time.monotonic(), self.settings.stop_controller_misses
        new = min(misses - self._misses_seen, limit)
        self._miss_times = [*self._miss_times, *[now] * new][-limit:]
        self._misses_seen = misses
        self._note_miss()
        self.monitor.warn("controller")
        window, recent = self.settings.miss_window_s, self._miss_times
        if len(recent) >= limit and now - recent[0] <= window and not stopping:
            self._stop(
                f"the controller missed {limit} communications within {window:g} s "
                f"(its TCount; {misses} in all)"
            )

    def _board_share(self, state) -> float:
        """How many periods the board's own clock (its state's uptime) went on since the
        last state compared: 0 without a new one (see DivergenceMonitor.compare)."""
        last, self._board_state = self._board_state, state
        if state is None or state is last:
            return 0.0
        if last is None:
            return 1.0
        gone_s = ((state.t_ms - last.t_ms) & 0xFFFFFFFF) / 1000.0
        return min(gone_s / self.clock.period_s, 10.0)

    def _note_miss(self) -> None:
        """This period's command went out for a cycle the controller had already passed:
        its cause is judged once the clock has judged the cycle (:meth:`_judge_misses`)."""
        sent, tick = self.link.last_sent_s, self.clock.tick
        late = sent - tick if sent is not None and tick is not None else 0.0
        # the stretch a stall of the machine's would have cost this command: the last
        # period's work and the wait for this tick, up to the send
        period = self.clock.period_s
        since = (tick if tick is not None else time.monotonic()) - period
        until = sent if sent is not None else time.monotonic()
        self._unjudged.append((self.clock.cycle, late, since, until))
        self._judge_misses()

    def _judge_misses(self, final: bool = False) -> None:
        """Why the controller went a cycle without a period's command: ``overrun``, the
        loop's work took more CPU time than the period, and would have at the machine's
        usual speed; ``slow``, it took more only because the processor ran slow then
        (the clock's own yardstick: :mod:`hardware.clock`); ``late``, the work fit and
        the command still went out more than half a period after its tick (the thread
        was not running: its virtual CPU taken by the hypervisor, or it was preempted or
        blocked); ``on_time``, it went out on its tick (the controller's clock drifting
        against the PC's, or the network). Before all of these, ``stalled``: the machine
        did not run even the stall witness's top-priority thread for half a period or
        more of that stretch (:mod:`hardware.stalls`), so neither the work's CPU time
        nor the send's time is the loop's. ``final``: the loop is over, nothing waits for
        a spin after it."""
        if final:
            self.clock.settle()
        waiting, half = [], 0.5 * self.clock.period_s
        for cycle, late, since, until in self._unjudged:
            cause = self.clock.cause(cycle)
            if cause == "pending":
                waiting.append((cycle, late, since, until))
                continue
            stalled = self.witness.stalled_s(since, until)
            if stalled >= half:
                cause = "stalled"
            elif cause is None:
                cause = "late" if late > half else "on_time"
            self.miss_periods[cause] = self.miss_periods.get(cause, 0) + 1
            if len(self.miss_log) < MISS_LOG:
                work = next(
                    (w for c, w, *_ in self.clock.overruns + self.clock.slow if c == cycle), 0.0
                )
                self.miss_log.append(
                    {
                        "cycle": cycle,
                        "cause": cause,
                        "late_ms": round(late * 1e3, 3),
                        "stalled_ms": round(stalled * 1e3, 3),
                        "work_cpu_ms": round(work * 1e3, 3),
                    }
                )
        self._unjudged = waiting

    def report(self) -> dict[str, object]:
        """The lockstep's figures for summary.json."""
        self._judge_misses(final=True)
        m = self.monitor
        out: dict[str, object] = {
            "stop_reason": self.stop_reason,
            "warning_periods": m.warnings,
            "warnings_by_kind": dict(m.warnings_by_kind),
            "late_cycles": len(self.clock.late),
            "latest_cycle_ms": round(
                max((late for _, late in self.clock.late), default=0.0) * 1e3, 3
            ),
            "missed_periods": self.clock.missed,
            "overrun_cycles": len(self.clock.overruns),
            "slow_cycles": len(self.clock.slow),
            "machine_speed": {
                "min": None if self.clock.speed_min is None else round(self.clock.speed_min, 3),
                "slow_spins": self.clock.slow_spins,
            },
            "work_cpu_ms": self.clock.work_figures_ms(),
            "work_at_full_speed_ms": self.clock.work_figures_ms(full_speed=True),
            "controller_miss_periods": dict(self.miss_periods),
            "stalls": self.witness.summary(),
            "misses": list(self.miss_log),
            "stolen_ms": None
            if self._stolen_at_start is None
            else round((stolen_s() - self._stolen_at_start) * 1e3),
            "realtime": self.realtime.summary(),
            "shaping": {
                "accel_time_s": self.settings.accel_time_s,
                "peak_accel_ratio": round(self.shaper.peak_accel_ratio, 6),
                "peak_speed_ratio": round(self.shaper.peak_speed_ratio, 6),
                "limited_periods": self.shaper.limited,
            },
            "stop": self.stop,
        }
        if self.link is not None:
            st = self.link.stats
            out["max_joint_diff_rad"] = round(m.max_joint_diff_rad, 6)
            out["max_tcp_diff_mm"] = round(m.max_tcp_diff_m * 1000.0, 4)
            out["max_rot_diff_deg"] = round(math.degrees(m.max_rot_diff_rad), 4)
            # the oldest the feedback was found (nominal: the scene's feedback_lag_periods)
            out["max_feedback_lag_periods"] = m.max_lag_periods
            out["packets"] = {
                "sent": st.sent,
                "received": st.received,
                "lost": st.lost,
                "late": st.late,
                "foreign": st.foreign,
                "garbage": st.garbage,
                "controller_misses": st.controller_misses,
                "last_ccount": self.link.last_reply.ccount if self.link.last_reply else None,
                "last_tcount": self.link.last_reply.tcount if self.link.last_reply else None,
            }
        if self.conveyor is not None:
            cs = self.conveyor.stats
            out["conveyor"] = {
                "board": self.conveyor.version,
                "max_q7_diff_mm": round(m.max_q7_diff_m * 1000.0, 4),
                # (the most its clock fell behind the PC's within a second)
                "max_board_behind_ms": round(
                    m.max_board_behind_periods * self.clock.period_s * 1e3, 1
                ),
                "lines_sent": cs.sent,
                "states": cs.states,
                "refused": cs.refused,
                "garbage": cs.garbage,
                "longest_line": cs.longest,
                "board_counters": None if (d := self._board_counters) is None else d._asdict(),
                "log": self.conveyor.log[-20:],
            }
        return out
