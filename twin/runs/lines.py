"""What a finished case says in words: the lines ``twincell run`` prints under it (its
end, events, deviation, the parts against their drawings, the tool's speed, q7's travel,
the lockstep's figures), made from its summary.json entry and nothing else."""

from __future__ import annotations

__all__ = ["case_lines"]


def case_lines(case: str, s: dict) -> list[str]:
    """The lines of the finished case ``case`` whose summary is ``s``: its headline, then
    indented lines of what else it measured."""
    lines = [_headline(case, s)]
    extra = [*_parts(s), *_speed_and_shaping(s)]
    if extra:
        lines.append("          " + "; ".join(extra))
    for e in s.get("events", []):
        if e["kind"] == "plan_predicts":  # (what the plan could not avoid, in its words)
            lines.append(f"          foreseen at {e['time_s']:.2f} s: {e['detail']}")
    unforeseen = s.get("events_unforeseen") or []
    if case == "planned" and unforeseen:
        kinds = ", ".join(sorted({e["kind"] for e in unforeseen}))
        lines.append(f"          unforeseen: {kinds}")
    lines += _q7(s) + _lockstep(s)
    return lines


def _headline(case: str, s: dict) -> str:
    """How the case ended, its events, q7's range and the deviations."""
    kinds = ", ".join(f"{k} x{len(v)}" for k, v in s["events_by_kind"].items())
    end = (
        f"completed in {s['duration_s']:.2f} s"
        if s["completed"]
        else f"stopped at {s['stopped_at_s']:.3f} s ({s['end']['reason']})"
    )
    deviation = ""
    if s["dynamic"]:
        deviation = f", D max {s['D_max_mm']:.3f} mm rms {s['D_rms_mm']:.3f} mm"
        if s["D_contour_max_mm"] is not None:
            deviation += (
                f" (on the contours: max {s['D_contour_max_mm']:.3f} mm, "
                f"rms {s['D_contour_rms_mm']:.3f} mm)"
            )
    if s.get("D_robot_max_mm") is not None:
        deviation += f"; from the robot's own feedback: D max {s['D_robot_max_mm']:.3f} mm"
        if s["D_robot_contour_max_mm"] is not None:
            deviation += f" (on the contours {s['D_robot_contour_max_mm']:.3f} mm)"
    q7 = s["q7_range_m"]
    q7_text = f", q7 in [{q7[0]:+.3f}, {q7[1]:+.3f}] m" if q7 is not None else ""
    return f"  {case:<6}: {end}, events: {kinds or 'none'}{q7_text}{deviation}"


def _parts(s: dict) -> list[str]:
    """The tool against the parts' true edges, and each part against its drawing."""
    out = []
    parts = [c for c in s.get("contours", []) if c.get("D_part_max_mm") is not None]
    if parts:  # the answer the report leads with: the tool against the parts' real edges
        each = ", ".join(f"part {c['part']} {c['D_part_max_mm']:.3f}" for c in parts)
        out.append(f"the tool against the parts' true edges, D_part max [mm]: {each}")
    for c in s.get("captures", []):
        ins = c.get("inspection")
        if ins is None:
            continue
        d = next((x for x in s.get("contours", []) if x["part"] == c["part"]), {})
        d_drawing = d.get("D_drawing_robot_max_mm") or d.get("D_drawing_max_mm")
        out.append(
            f"part {c['part']} against {ins['drawing']['file']}: {ins['verdict']}, profile "
            f"{ins['profile_max_mm']:+.3f} mm (tolerance {ins['tolerance_mm']:g}), pose "
            f"({ins['pose']['x_mm']:.2f}, {ins['pose']['y_mm']:.2f}) mm "
            f"{ins['pose']['yaw_deg']:.2f} deg"
            + (f", {ins['holes_in_words']}" if ins.get("holes") else "")
            + ("" if d_drawing is None else f", D_drawing max {d_drawing:.3f} mm")
        )
    return out


def _speed_and_shaping(s: dict) -> list[str]:
    """Where the tool slowed, and what the references' shaping cut."""
    out = []
    if s.get("tool_speed_min_m_s") is not None:
        v = s["tool_speed_min_m_s"] * 1000.0
        where = s.get("tool_speed_min_at_m")
        cause = {"joints": "for the arm's joints", "bend": "round the tightest bend"}.get(
            s.get("tool_speed_min_cause"), "round the tightest bend"
        )
        at = "" if where is None else f" at s = {where:.3f} m"
        out.append(f"the tool slowed to {v:.1f} mm/s {cause}{at}")
    shaping = s.get("shaping")
    if shaping is not None:
        out.append(
            f"the shaping cut {shaping['limited_periods']} periods' references (peak "
            f"acceleration {shaping['peak_accel_ratio']:.2f}, speed "
            f"{shaping['peak_speed_ratio']:.2f} of the arm's limits)"
        )
    return out


def _q7(s: dict) -> list[str]:
    """q7's travel and reversals (a case that moved it: the relay's, the planned)."""
    q = s.get("q7") or {}
    if not q.get("travel_m"):
        return []
    said = [f"travel {q['travel_m']:.3f} m", f"{q['reversals']} reversals"]
    if q.get("reversals_per_min") is not None:
        said.append(f"{q['reversals_per_min']:.1f} a minute")
    if q.get("reversal_gap_min_s") is not None:
        said.append(f"the shortest {q['reversal_gap_min_s']:.3f} s apart")
    said.append(f"peak acceleration {q['belt_accel_peak_m_s2']:.3f} m/s^2 (measured)")
    return ["          q7: " + ", ".join(said)]


def _lockstep(s: dict) -> list[str]:
    """The lockstep's warnings, missed periods and its stop."""
    lockstep = s.get("lockstep")
    if lockstep is None:
        return []
    out = []
    if not lockstep["realtime"]["sched_fifo"]:
        out.append("          (the lockstep loop ran without real-time scheduling)")
    stop = lockstep.get("stop") or {}
    out.append(
        f"          lockstep: {lockstep['warning_periods']} warnings, "
        f"{lockstep['missed_periods']} missed periods; ended by {stop.get('reason')} "
        f"({stop.get('periods')} periods of decelerating stop, peak acceleration "
        f"{stop.get('peak_accel_ratio')} of the limit)"
    )
    return out
