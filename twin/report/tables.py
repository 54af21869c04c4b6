"""The report page's tables: each case's figures, the verdicts against the tolerance, q7's
travel and reversals, what the plan foresaw, the recordings; HTML from summary.json."""

from __future__ import annotations

import html

from twin.report.data import CASES

__all__ = ["DEFAULT_TOLERANCE_MM", "verdicts"]

DEFAULT_TOLERANCE_MM = 0.5  # a run folder's tolerance where its summary names none


def _mm(x: object) -> str:
    """A length in mm to what it means (0.01 mm); '-' when there is none."""
    return "-" if x is None or x == "" else f"{float(x):.2f}"


def _s(t: object) -> str:
    return "-" if t is None else f"{float(t):.2f} s"


def verdicts(summary: dict) -> list[dict]:
    """Per case and part: the figure judged, what it is, and pass or fail against the
    tolerance. The figure is D_part (the tool against the part's true edge) where the
    outline is known; the robot's own tool against the contour seen in a hardware run;
    else D on the contour (the tracking only, said so). A scene without parts is judged
    on D over the whole path. A part never reached, or a case that stopped, fails."""
    tol = float(summary.get("inspection", {}).get("tolerance_mm", DEFAULT_TOLERANCE_MM))
    out = []
    for case in CASES:
        c = summary.get("cases", {}).get(case)
        if c is None:
            continue
        ended = "completed" if c.get("completed") else f"stopped at {_s(c.get('stopped_at_s'))}"
        contours = c.get("contours") or []
        if not contours:
            value = c.get("D_max_mm") if c.get("dynamic") else None
            out.append(_verdict(case, "whole path", value, "D over the path", tol, c, {}))
            continue
        for p in contours:
            if not p.get("samples"):
                out.append(
                    {
                        "case": case,
                        "part": p["part"],
                        "what": "its contour was never reached",
                        "value_mm": None,
                        "budget": {},
                        "passed": False,
                        "ended": ended,
                    }
                )
                continue
            if p.get("D_part_max_mm") is not None:
                value, what = p["D_part_max_mm"], "D_part: the tool against the part's true edge"
            elif p.get("D_part_robot_max_mm") is not None:
                value, what = p["D_part_robot_max_mm"], "the robot's tool against the edge seen"
            else:
                value = p.get("D_contour_max_mm") if c.get("dynamic") else None
                what = "D on the contour (the tracking only: the edge is not known)"
            out.append(_verdict(case, p["part"], value, what, tol, c, p))
    return out


def _verdict(case, part, value, what, tol, c, p) -> dict:
    completed = bool(c.get("completed"))
    passed = completed and value is not None and value <= tol
    if value is None:
        what = "no figure (a kinematic run: the tool is the reference)"
    return {
        "case": case,
        "part": part,
        "what": what,
        "value_mm": value,
        "rms_mm": p.get("D_part_rms_mm"),
        "p95_mm": p.get("D_part_p95_mm"),
        "budget": p.get("budget") or {},
        "passed": passed,
        "ended": "completed" if completed else f"stopped at {_s(c.get('stopped_at_s'))}",
        "tolerance_mm": tol,
    }


_CASE_COLUMNS = (
    "case",
    "end",
    "D max [mm]",
    "D rms [mm]",
    "D on the contour, max [mm]",
    "D on the contour, rms [mm]",
    "D from the robot's feedback, max / on the contour [mm]",
    "q7 range [m]",
    "slowest tool speed [mm/s]",
    "periods the shaping cut (peak acceleration of the limit)",
    "events",
)


def _case_row(case: str, c: dict | None) -> str:
    """The case's line of the cases' table."""
    if c is None:
        return f"<tr><td>{case}</td><td colspan=10>not run (interrupted before it)</td></tr>"
    kinds = ", ".join(f"{k} x{len(v)}" for k, v in c.get("events_by_kind", {}).items()) or "none"
    end = "completed" if c.get("completed") else f"stopped at {_s(c.get('stopped_at_s'))}"
    q7 = c.get("q7_range_m") or []
    values = (
        case,
        end,
        _mm(c.get("D_max_mm")),
        _mm(c.get("D_rms_mm")),
        _mm(c.get("D_contour_max_mm")),
        _mm(c.get("D_contour_rms_mm")),
        "-"
        if c.get("D_robot_max_mm") is None
        else f"{_mm(c['D_robot_max_mm'])} / {_mm(c.get('D_robot_contour_max_mm'))}",
        " to ".join(f"{v:+.3f}" for v in q7) if q7 else "-",
        # (where the program device slowed round a bend; "-": the constant speed)
        "-" if c.get("tool_speed_min_m_s") is None else f"{c['tool_speed_min_m_s'] * 1000:.1f}",
        _shaping(c.get("shaping")),
        kinds,
    )
    return "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in values) + "</tr>"


def _shaping(shaping: dict | None) -> str:
    """The shaping's cell: the periods it cut the joint references in (0: the reference
    came through unchanged throughout, the arm's limits never reached)."""
    if shaping is None:
        return "-"
    return f"{shaping['limited_periods']} ({shaping['peak_accel_ratio']:.2f})"


def _verdict_table(summary: dict) -> tuple[str, str]:
    """The verdict's sentence and table."""
    rows = verdicts(summary)
    tol = float(summary.get("inspection", {}).get("tolerance_mm", DEFAULT_TOLERANCE_MM))
    head = (
        "<tr><th>case</th><th>part</th><th>verdict</th><th>max [mm]</th><th>rms [mm]</th>"
        "<th>p95 [mm]</th><th>vision [mm]</th><th>path [mm]</th><th>tracking [mm]</th>"
        "<th>what is judged</th><th>case ended</th></tr>"
    )
    body = []
    for v in rows:
        b = v["budget"]
        word = "pass" if v["passed"] else "fail"
        cells = (
            v["case"],
            v["part"],
            f'<b class="{word}">{word}</b>',
            _mm(v["value_mm"]),
            _mm(v.get("rms_mm")),
            _mm(v.get("p95_mm")),
            _mm(b.get("vision_max_mm")),
            _mm(b.get("path_max_mm")),
            _mm(b.get("tracking_max_mm")),
            html.escape(v["what"]),
            html.escape(v["ended"]),
        )
        body.append("<tr>" + "".join(f"<td>{x}</td>" for x in cells) + "</tr>")
    lead = summary.get("lead_case", "system")
    system = [v for v in rows if v["case"] == lead]
    passed = sum(v["passed"] for v in system)
    who = "The system" if lead == "system" else "The planned q7"
    sentence = (
        f"{who}: {passed} of {len(system)} {'part' if len(system) == 1 else 'parts'} "
        f"within {tol:.2f} mm"
        + (" (all)" if system and passed == len(system) else "")
        + ". The held case is the baseline (q7 held): it is expected to fail."
    )
    table = f'<table id="verdict">{head}{"".join(body)}</table>'
    return sentence, table


def _q7_table(summary: dict) -> str:
    """How each case moved q7 (the relay's system, the planned): the worst margin, its
    reference's travel, reversals (how many, per minute, the shortest time between two),
    peak speed and acceleration (the reference's, and the belt's as measured), the
    periods the relay drove (the planned case's: its guard's), the plans and their
    making."""
    cases = [
        (case, c["q7"])
        for case in CASES
        if isinstance(c := summary.get("cases", {}).get(case), dict) and c.get("q7")
    ]
    if not cases:
        return ""
    head = (
        "<tr><th>case</th><th>worst margin m</th><th>q7 travel [m]</th><th>reversals</th>"
        "<th>reversals per minute</th><th>shortest time between two [s]</th>"
        "<th>peak speed [m/s]</th><th>peak acceleration [m/s&sup2;]</th>"
        "<th>the belt's peak acceleration, measured [m/s&sup2;]</th>"
        "<th>periods the relay drove</th><th>plans (making: median / max [ms])</th></tr>"
    )

    def cell(q, key, fmt):
        v = q.get(key)
        return "-" if v is None else format(v, fmt)

    body = []
    for case, q in cases:
        plans = "-"
        if q.get("plans"):
            t = q["plan_time_ms"]
            plans = f"{q['plans']} ({t['median']:.1f} / {t['max']:.1f})"
        cells = (
            case,
            cell(q, "worst_margin", "+.4f"),
            cell(q, "travel_m", ".3f"),
            cell(q, "reversals", "d"),
            cell(q, "reversals_per_min", ".1f"),
            cell(q, "reversal_gap_min_s", ".3f"),
            cell(q, "speed_peak_m_s", ".4f"),
            cell(q, "accel_peak_m_s2", ".2f"),
            cell(q, "belt_accel_peak_m_s2", ".3f"),
            cell(q, "relay_periods", "d"),
            plans,
        )
        body.append("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in cells) + "</tr>")
    return (
        "<h2>How q7 moved</h2><p>The worst margin is the largest m = max_i (J_i - J_ith) "
        "of the case (below 0: every indicator under its threshold throughout). The "
        "planned case plans q7 ahead over the path it knows; where a margin passes the "
        "plan's own, its guard (the relay) drives until the next plan. A reversal is q7's "
        "velocity reference going from at least a tenth of v7 one way to a tenth the "
        "other (what a gear motor feels; the drive file says how soon it may come).</p>"
        f'<table id="q7">{head}{"".join(body)}</table>'
    )


def _foreseen_table(summary: dict) -> str:
    """What each case's plans foresaw they could not avoid (``plan_predicts``: when, for
    when, what, and the q7 speed that would have avoided it), and what came unforeseen
    (nothing without a planned case)."""
    rows = []
    for case in CASES:
        c = summary.get("cases", {}).get(case)
        if not isinstance(c, dict) or case != "planned":
            continue
        for e in c.get("events", []):
            if e.get("kind") == "plan_predicts":
                rows.append(
                    (case, f"{e['time_s']:.2f}", f"{e['at_s']:.2f}", e["predicts"], e["detail"])
                )
        for e in c.get("events_unforeseen", []):
            rows.append((case, "-", f"{e['time_s']:.2f}", e["kind"], "came unforeseen"))
    if not rows:
        return ""
    head = (
        "<tr><th>case</th><th>told at [s]</th><th>expected at / came at [s]</th>"
        "<th>event</th><th>what the plan said</th></tr>"
    )
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in r) + "</tr>" for r in rows
    )
    return (
        "<h2>What the plans foresaw</h2><p>Where the planned q7's best schedule still meets "
        "an event, the run says so when it plans, before the arm gets there; an event no "
        "plan told at least 0.5 s before is listed as unforeseen.</p>"
        f'<table id="foreseen">{head}{body}</table>'
    )


def _recordings(summary: dict) -> str:
    """The cases' MCAP recordings, and what opens them (nothing without any)."""
    files = [
        (case, c["recording"])
        for case, c in summary.get("cases", {}).items()
        if isinstance(c, dict) and c.get("recording")
    ]
    if not files:
        return ""
    items = "".join(
        f"<li><code>{html.escape(r['file'])}</code> ({case}: every {r['every_periods']} "
        f"periods, {r['size_bytes'] / 1e6:.1f} MB"
        + (f", <b class=fail>{r['dropped']} items dropped</b>" if r.get("dropped") else "")
        + (f", <b class=fail>broke off: {html.escape(r['error'])}</b>" if r.get("error") else "")
        + ")</li>"
        for case, r in files
    )
    return (
        "<h2>Recordings</h2><p>The cell in 3D, the camera, the path, the signals and the "
        "events, beside this page: open them in Foxglove or Lichtblick (Open local file), "
        "or <code>rerun FILE.mcap</code> (docs/run-folder.md says which topics).</p>"
        f"<ul>{items}</ul>"
    )
