"""The fleet report: one self-contained HTML page (``OUT/report/index.html``) that a fleet
superintendent reads without SQL.

Three modules, one role each:

* ``fleet_data``: reading, plain SQL on a read-only DuckDB connection (``load_report_data``);
* ``fleet_figures``: pure functions, data in, an inline ``<svg>`` string out;
* this module: the page, small functions that assemble escaped text (``html.escape`` on every
  value) and the figures; ``write_report(out_dir)`` is the entry point (temp file + rename),
  ``report_command`` the Typer command.

Sections (by id): ``overview``, ``checks``, ``rejected``, ``kt-hull-form``, ``kt-dates``, ``imo``,
``turning`` (``report.turning_report``), ``j-ranking``, ``model-gaps``, ``traces``.
"""

from __future__ import annotations

import html
import os
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import typer

from seatrial.common.atomic import atomic_write
from seatrial.common.errors import SeatrialError
from seatrial.report import fleet_figures, gap_findings
from seatrial.report.fleet_data import UNKNOWN_LOADING, ReportData, is_missing, load_report_data

__all__ = ["REPORT_DIR", "REPORT_NAME", "SECTIONS", "draw_figures", "render_html", "report_command", "write_report"]

REPORT_DIR = "report"
REPORT_NAME = "index.html"

SECTIONS = [
    ("overview", "Fleet overview"),
    ("checks", "Data checks"),
    ("rejected", "Rejected files"),
    ("kt-hull-form", "K′ against T′ by hull form"),
    ("kt-dates", "K′ and T′ over trial dates"),
    ("imo", "IMO manoeuvring margins"),
    ("turning", "IMO turning ability"),  # report.turning_report (issue #21)
    ("j-ranking", "Hasegawa's J ranking"),
    ("model-gaps", "Model-gap chains"),
    ("course-keeping", "Course keeping"),  # report/course_section.py (issue #23)
    ("traces", "Traces"),
]


# --------------------------------------------------------------------------- HTML assembly

# the page's building blocks (cells, tables, figures, sections) live in report/html_blocks.py,
# so the sections in their own modules (turning_report, course_section) need not import this one
from seatrial.report.html_blocks import cell_text, esc, figure, fmt_fixed, fmt_sig, section, section_chunks, table  # noqa: E402, F401 - the page's building blocks


def section_overview(data: ReportData) -> str:
    fc = data.file_counts
    n_of = lambda **kw: int(fc.loc[(fc[list(kw)] == pd.Series(kw)).all(axis=1), "n"].sum())  # noqa: E731
    kpis = [("vessels", len(data.vessels)), ("trials", len(data.trials)),
            ("trial logs ingested", n_of(role="trial", status="ingested")),
            ("files rejected", n_of(status="rejected")),
            ("files missing from the archive", n_of(status="missing")),
            ("files in the ledger", int(fc["n"].sum()))]
    kpi_html = "".join(f'<div class="kpi"><span class="v">{esc(v)}</span><span class="k">{html.escape(k)}</span></div>'
                       for k, v in kpis)
    if data.last_run:
        # key/value pairs, three to a row: one wide row of 15 columns ran off the page
        pairs = [f"<th>{html.escape(str(k).replace('_', ' '))}</th><td>{html.escape(run_value(v))}</td>"
                 for k, v in data.last_run.items()]
        rows = "".join(f'<tr>{"".join(pairs[i:i + 3])}</tr>' for i in range(0, len(pairs), 3))
        last = (f'<h3>Last run <span class="small">(from {html.escape(data.last_run_source)})</span></h3>'
                f'<table id="last-run" class="kv"><tbody>{rows}</tbody></table>')
    else:
        last = '<h3>Last run</h3><p id="last-run">No record of the last run (no runs table, no run_summary.json).</p>'
    vessels = data.vessels.copy()
    models = model_tests(vessels)
    cols = [("vessel_id", "vessel"), ("name", "name"), ("hull_form", "hull form"), ("block_coefficient", "C_B"),
            ("lpp_m", "Lpp [m]"), ("speed_kn", "speed [kn]")]
    if len(models):   # the particulars of a model test are the model's: say so beside them
        vessels["scale"] = [scale_text(x) for x in vessels["scale_ratio"]]
        cols = cols[:4] + [("scale", "scale"), ("lpp_m", "Lpp as tested [m]"),
                           ("lpp_full_scale_m", "Lpp full scale [m]"), ("speed_kn", "speed as tested [kn]")]
    cols += [("n_trials", "trials"), ("n_zigzags", "zigzags"), ("n_course_keeping", "course keeping"),
             ("first_date", "first trial"), ("last_date", "last trial")]
    vtab = table(vessels, cols, table_id="vessels-table",
                 fmt={"block_coefficient": fmt_fixed(3), "lpp_m": fmt_fixed(2 if len(models) else 1),
                      "lpp_full_scale_m": fmt_fixed(1),
                      "speed_kn": fmt_fixed(2)})
    note = ""
    if len(models):
        items = "".join(f"<li><b>{esc(r.vessel_id)}</b>: a free-running model test at scale 1:{r.scale_ratio:g} "
                        f"(λ = {r.scale_ratio:g}): model Lpp {r.lpp_m:.2f} m, full-scale Lpp "
                        f"{r.lpp_full_scale_m:.1f} m.</li>" for r in models.itertuples())
        note = ('<div class="note" id="model-tests"><p>Model tests. Their particulars and speeds are the model\'s; '
                "this report also gives K and T at full scale (Froude scaling: K / √λ, T · √λ; K′ and T′ are the "
                "same at both scales), and the IMO limits use the full-scale L/V (L/V of the model · √λ).</p>"
                f"<ul>{items}</ul></div>")
    return section("overview", "Fleet overview",
                   f'<div class="kpis">{kpi_html}</div>{last}<h3>Vessels</h3>{note}{vtab}')


def run_value(v) -> str:
    """A cell of the last run: times to the second in UTC, a list as its items ('none' if empty)."""
    if isinstance(v, (pd.Timestamp, datetime)):
        t = pd.Timestamp(v)
        return (t.tz_convert("UTC") if t.tzinfo else t).strftime("%Y-%m-%d %H:%M:%S") + (" UTC" if t.tzinfo else "")
    if isinstance(v, (list, tuple, np.ndarray)):
        return ", ".join(str(x) for x in v) or "none"
    return cell_text(v)


def model_tests(vessels: pd.DataFrame) -> pd.DataFrame:
    """The vessels that are model tests (scale_ratio λ > 1)."""
    lam = pd.to_numeric(vessels.get("scale_ratio", pd.Series(dtype=float)), errors="coerce").fillna(1.0)
    return vessels[lam > 1.0]


def scale_text(scale_ratio) -> str:
    """'full scale' for λ = 1 (or unknown), else 'model 1:λ'."""
    if is_missing(scale_ratio) or float(scale_ratio) <= 1.0:
        return "full scale"
    return f"model 1:{float(scale_ratio):g}"


def section_checks(data: ReportData) -> str:
    rows = pd.DataFrame([{"name": c.name, "description": c.description,
                          "result": "ok" if c.passed else f"{c.n_rows} offending row(s)",
                          "passed": c.passed} for c in data.checks],
                        columns=["name", "description", "result", "passed"])
    n_fail = int((~rows["passed"]).sum()) if len(rows) else 0
    intro = (f"{len(rows)} checks run on the database now; each must return zero rows. "
             + ("All pass." if n_fail == 0 else f"{n_fail} FAIL: the tables are inconsistent; see `seatrial check`."))
    body = table(rows, [("name", "check"), ("description", "what it checks"), ("result", "result")],
                 table_id="checks-table", row_class=lambda r: "" if r["passed"] else "bad")
    # all green: the list folds away; any failure: it is open
    body = f'<details{"" if n_fail == 0 else " open"}><summary>the {len(rows)} checks</summary>{body}</details>'
    return section("checks", "Data checks", body, intro)


def section_rejected(data: ReportData) -> str:
    if data.rejected.empty:
        return section("rejected", "Rejected files", '<p id="rejected-table">No file was rejected.</p>')
    body = table(data.rejected, [("path", "file (relative to the archive)"), ("vessel_id", "vessel"),
                                 ("reason", "reason")], table_id="rejected-table")
    return section("rejected", "Rejected files", body,
                   f"{len(data.rejected)} file(s) of the archive could not be used; the reason says what to fix.")


def section_kt_hull_form(data: ReportData, svgs: dict | None = None) -> str:
    svg = _vessel_svg(svgs, "kt_hull_form", "", fleet_figures.figure_kt_hull_form, data.kt)
    intro = ("Non-dimensional Nomoto indices from the output-error fit of each zigzag trial. A fuller hull "
             "(higher C_B) usually has a larger T′ (slower to answer the rudder). Points of one vessel far "
             "apart mean its steering changed between trials (loading, speed, amplitude).")
    kt = data.kt.copy()
    kt["zigzag"] = fleet_figures.zigzag_names(kt["rudder_nominal_deg"], kt["trigger_nominal_deg"])
    cols = [("vessel_id", "vessel"), ("trial_id", "trial"), ("zigzag", "zigzag"), ("K_prime", "K′ [-]"),
            ("T_prime", "T′ [-]")]
    fmt = {"K_prime": fmt_fixed(3), "T_prime": fmt_fixed(3),
           "K": fmt_sig(4), "T": fmt_sig(4), "K_full_scale": fmt_sig(4), "T_full_scale": fmt_sig(4)}
    if kt["speed_mps"].notna().any():   # the speed K′ and T′ were made nondimensional with
        cols.append(("speed_mps", "U of K′, T′ [m/s]"))
        fmt["speed_mps"] = fmt_fixed(3)
    if len(model_tests(data.vessels)):
        kt["scale"] = [scale_text(x) for x in kt["scale_ratio"]]
        cols += [("scale", "scale"), ("K", "K as tested [1/s]"), ("T", "T as tested [s]"),
                 ("K_full_scale", "K full scale [1/s]"), ("T_full_scale", "T full scale [s]")]
    else:
        cols += [("K", "K [1/s]"), ("T", "T [s]")]
    by_form = kt["vessel_id"].nunique() > fleet_figures.MAX_LEGEND_VESSELS
    caption = "K′ against T′; " + ("colour and marker = hull form." if by_form else "colour = hull form, marker = vessel.")
    body = (figure(svg, "fig-kt-hull-form", caption)
            + "<details><summary>K′, T′, K and T per zigzag trial</summary>"
            + table(kt, cols, table_id="kt-table", fmt=fmt) + "</details>")
    return section("kt-hull-form", "K′ against T′ by hull form", body, intro)


def vessel_figure_calls(data: ReportData) -> dict[tuple[str, str], tuple]:
    """The per-vessel figures of the page, ``(kind, vessel_id) -> (function, args)``: K′, T′
    over dates, the model-gap chain (the bulk of the page's drawing time) and the gap findings'
    table (``gap_findings.findings_block``: two zigzag simulations per failing overshoot and
    effect, so it is made on the workers and cached like a figure)."""
    calls: dict[tuple[str, str], tuple] = {}
    axis_max = gap_axis_max(data)
    found = gap_findings.inputs_by_vessel(data)
    for vid in data.vessels["vessel_id"]:
        d = data.kt[data.kt["vessel_id"] == vid]
        if not d.empty:
            calls[("kt_dates", vid)] = (fleet_figures.figure_kt_dates, (d, vid))
        chain = data.gaps[data.gaps["vessel_id"] == vid]
        if not chain.empty:
            calls[("gap_chain", vid)] = (fleet_figures.figure_gap_chain, (chain, vid, axis_max))
        args = found.get(vid)
        if args is not None:
            calls[("gap_findings", vid)] = (gap_findings.findings_block, args)
    return calls


def gap_axis_max(data: ReportData) -> float:
    """The gap charts' common axis [deg]: the fleet's largest heading RMS error, so a vessel's
    0.06° residual is drawn as small as it is beside another's 8°."""
    g = data.gaps
    if g is None or g.empty:
        return 1.0
    m = pd.concat([g["gap_before_deg"], g["gap_after_deg"]]).astype(float).max()
    return float(m) if m == m and m > 0 else 1.0


def figure_calls(data: ReportData, con=None) -> dict[tuple[str, str], tuple]:
    """Every figure of the page, ``(kind, vessel_id or '') -> (function, args)``: the fleet-wide
    ones (K′-T′ by hull form, IMO margins, the J ranking), ``vessel_figure_calls``, and the
    turning tracks and course-keeping trends of their sections (read on ``con`` when given).
    All are drawn together (``fleet_figures.render_many``: in parallel, through the figure
    cache), so the driver never draws one."""
    from seatrial.report import course_section, turning_report

    calls: dict[tuple[str, str], tuple] = {
        ("kt_hull_form", ""): (fleet_figures.figure_kt_hull_form, (data.kt,)),
        ("imo_margins", ""): (fleet_figures.figure_imo_margins, (data.imo,))}
    cons = _first_constraint(data.criterion)
    if cons is not None:
        calls[("j_ranking", "")] = (fleet_figures.figure_j_ranking, (j_ranking(data, cons),))
    calls.update(vessel_figure_calls(data))
    calls.update(turning_report.figure_calls(data.out_dir, con))
    calls.update(course_section.figure_calls(data.out_dir, con))
    return calls


def _vessel_svg(svgs: dict | None, kind: str, vid: str, fn, *args) -> str:
    return svgs[(kind, vid)] if svgs is not None and (kind, vid) in svgs else fn(*args)


def section_kt_dates(data: ReportData, svgs=None) -> str:
    return "".join(_kt_dates_chunks(data, svgs))


def _kt_dates_chunks(data: ReportData, svgs=None) -> Iterator[str]:
    intro = "The trend per vessel: hull fouling, a new rudder or another loading condition show up here."
    return section_chunks("kt-dates", "K′ and T′ over trial dates", _kt_dates_body(data, svgs), intro)


def _kt_dates_body(data: ReportData, svgs=None) -> Iterator[str]:
    if data.loading_column is None:
        yield ('<p class="note" id="loading-note">The loading condition is not stored in the database '
               "(the trials table has no loading column), so every point is marked "
               f"“{UNKNOWN_LOADING}”.</p>")
    n = 0
    for vid in data.vessels["vessel_id"]:
        d = data.kt[data.kt["vessel_id"] == vid]
        if d.empty:
            continue
        if n == 0:
            yield '<div class="grid">'
        n += 1
        yield figure(_vessel_svg(svgs, "kt_dates", vid, fleet_figures.figure_kt_dates, d, vid),
                     f"fig-kt-dates-{vid}",
                     f"{vid}: K′ (left) and T′ (right) per trial date; colour = zigzag, marker = loading.")
    yield "</div>" if n else "<p>No zigzag trial with an identified K′, T′.</p>"


def vessel_imo_verdicts(imo: pd.DataFrame) -> pd.DataFrame:
    """Per vessel: fail when any zigzag trial fails, pass when at least one passes and none fails,
    'not assessed' otherwise; with the smallest margin [deg] and the failing trials."""
    rows = []
    for vid, d in imo.groupby("vessel_id", sort=True):
        v = [_verdict(p) for p in d["imo_pass"]]
        n_fail, n_pass = v.count("FAIL"), v.count("pass")
        margins = pd.concat([d["first_margin_deg"], d["second_margin_deg"]]).dropna()
        verdict = "FAIL" if n_fail else ("pass" if n_pass else "not assessed")
        rows.append({"vessel_id": vid, "verdict": verdict, "n_pass": n_pass, "n_fail": n_fail,
                     "n_not_assessed": len(d) - n_pass - n_fail,
                     "min_margin_deg": float(margins.min()) if len(margins) else None,
                     "failing_trials": ", ".join(t for t, x in zip(d["trial_id"], v) if x == "FAIL")})
    df = pd.DataFrame(rows, columns=["vessel_id", "verdict", "n_pass", "n_fail", "n_not_assessed",
                                     "min_margin_deg", "failing_trials"])
    # the worst margin first (a failing vessel has a negative one), unassessed vessels last
    return df.sort_values(["min_margin_deg", "vessel_id"], na_position="last", kind="stable").reset_index(drop=True)


def _verdict(imo_pass) -> str:
    """'pass' / 'FAIL' / 'n/a' (NULL: no criterion applies) of one trial's imo_pass."""
    if is_missing(imo_pass):
        return "n/a"
    return "pass" if bool(imo_pass) else "FAIL"


def section_imo(data: ReportData, svgs: dict | None = None) -> str:
    verdicts = vessel_imo_verdicts(data.imo)
    vt = table(verdicts, [("vessel_id", "vessel"), ("verdict", "IMO verdict"), ("n_pass", "trials passed"),
                          ("n_fail", "trials failed"), ("n_not_assessed", "not assessed"),
                          ("min_margin_deg", "smallest margin [deg]"), ("failing_trials", "failing trials")],
               table_id="imo-verdicts", fmt={"min_margin_deg": fmt_fixed(1)},
               row_class=lambda r: "bad" if r["verdict"] == "FAIL" else "")
    imo = data.imo.copy()
    imo["zigzag"] = fleet_figures.zigzag_names(imo["rudder_nominal_deg"], imo["trigger_nominal_deg"])
    imo["verdict"] = [_verdict(p) for p in imo["imo_pass"]]
    tt = table(imo, [("vessel_id", "vessel"), ("trial_id", "trial"), ("zigzag", "zigzag"),
                     ("l_over_v_s", "L/V full scale [s]"),
                     ("imo_first_overshoot_deg", "1st overshoot [deg]"), ("imo_first_limit_deg", "1st limit [deg]"),
                     ("first_margin_deg", "1st margin [deg]"), ("imo_second_overshoot_deg", "2nd overshoot [deg]"),
                     ("imo_second_limit_deg", "2nd limit [deg]"), ("second_margin_deg", "2nd margin [deg]"),
                     ("verdict", "verdict"), ("imo_reason", "reason")],
               table_id="imo-trials",
               fmt={c: fmt_fixed(1) for c in ("l_over_v_s", "imo_first_overshoot_deg", "imo_first_limit_deg",
                                              "first_margin_deg", "imo_second_overshoot_deg",
                                              "imo_second_limit_deg", "second_margin_deg")},
               row_class=lambda r: "bad" if r["verdict"] == "FAIL" else "")
    n_limited = int((imo["first_margin_deg"].notna() | imo["second_margin_deg"].notna()).sum())
    # a fleet's hundreds of trials fold away under their count; a few stay open
    per_trial = (tt if len(imo) <= fleet_figures.MAX_TRIAL_BARS
                 else f"<details><summary>the {len(imo)} zigzag trials</summary>{tt}</details>")
    intro = ("Both tables are sorted by margin, the smallest (worst) first. "
             "IMO resolution MSC.137(76): the overshoot angles of the 10°/10° and 20°/20° zigzags must stay "
             "below limits that depend on the ship's L/V (length / approach speed, at full scale: for a model test "
             "the model's L/V · √λ). Margin = limit − overshoot; a negative margin fails. Other zigzags (10/5, "
             "20/10, …) have no IMO limit and are not assessed.")
    return section("imo", "IMO manoeuvring margins",
                   f"<h3>Verdict per vessel</h3>{vt}"
                   + figure(_vessel_svg(svgs, "imo_margins", "", fleet_figures.figure_imo_margins, data.imo),
                            "fig-imo-margins",
                            "IMO margin per zigzag trial." if n_limited <= fleet_figures.MAX_TRIAL_BARS else
                            f"The smallest IMO margin per vessel ({n_limited} zigzag trials with a limit: "
                            "the table below lists each).")
                   + f"<h3>Per trial</h3>{per_trial}", intro)


#: the J ranking's columns (the view j_ranking's names, also those of `seatrial query j_ranking`)
J_COLUMNS = ["rank", "vessel_id", "hull_form", "J_given_autopilot", "J_optimal_autopilot", "J_saving", "rank_optimal",
             "kp_given", "kp_optimal", "kp_change", "kd_given", "kd_optimal", "kd_change"]


def j_ranking(data_or_criterion, constraint: str = "constant_speed") -> pd.DataFrame:
    """The vessels ranked by Hasegawa's predicted J [%] with the ship's own autopilot
    (``J_given_autopilot``, rank 1 = least power lost to steering), with J with the J-optimal
    autopilot, its rank, the saving and the gain change: the view ``j_ranking`` (``ReportData.j``);
    computed from the criterion rows under the same names for a database without the view."""
    if isinstance(data_or_criterion, ReportData):
        if data_or_criterion.j is not None:
            j = data_or_criterion.j
            return j[j["speed_constraint"] == constraint].reset_index(drop=True)
        criterion = data_or_criterion.criterion
    else:
        criterion = data_or_criterion
    c = criterion[(criterion["constraint_name"] == constraint) & (criterion["status"] == "ok")]
    opt = c[c["scope"] == "vessel_optimal_autopilot"].set_index("vessel_id")
    giv = c[c["scope"] == "vessel_given_autopilot"].set_index("vessel_id")
    ids = sorted(set(opt.index) | set(giv.index))

    def get(frame, v, col):
        return frame.loc[v, col] if v in frame.index else None

    rows = [{"vessel_id": v, "hull_form": get(opt if v in opt.index else giv, v, "hull_form"),
             "J_given_autopilot": get(giv, v, "J"), "J_optimal_autopilot": get(opt, v, "J"),
             "kp_given": get(giv, v, "kp"), "kd_given": get(giv, v, "kd"),
             "kp_optimal": get(opt, v, "kp"), "kd_optimal": get(opt, v, "kd")} for v in ids]
    df = pd.DataFrame(rows, columns=["vessel_id", "hull_form", "J_given_autopilot", "J_optimal_autopilot",
                                     "kp_given", "kd_given", "kp_optimal", "kd_optimal"])
    for a, b, out in (("J_given_autopilot", "J_optimal_autopilot", "J_saving"), ("kp_optimal", "kp_given", "kp_change"),
                      ("kd_optimal", "kd_given", "kd_change")):
        df[out] = pd.to_numeric(df[a], errors="coerce") - pd.to_numeric(df[b], errors="coerce")
    df["rank_optimal"] = df.sort_values(["J_optimal_autopilot", "vessel_id"], na_position="last").index.argsort() + 1
    df = df.sort_values(["J_given_autopilot", "vessel_id"], na_position="last").reset_index(drop=True)
    df.insert(0, "rank", range(1, len(df) + 1))
    df["speed_constraint"] = constraint
    return df


def _first_constraint(criterion: pd.DataFrame) -> str | None:
    """The constraint whose J ranking is drawn (constant speed first, then by name)."""
    constraints = sorted(set(criterion["constraint_name"])) if len(criterion) else []
    return min(constraints, key=lambda s: (s != "constant_speed", s)) if constraints else None


def section_j(data: ReportData, svgs: dict | None = None) -> str:
    parts = []
    constraints = sorted(set(data.criterion["constraint_name"])) if len(data.criterion) else []
    first = True
    for cons in sorted(constraints, key=lambda s: (s != "constant_speed", s)):
        r = j_ranking(data, cons)
        if first:
            parts.append(figure(_vessel_svg(svgs, "j_ranking", "", fleet_figures.figure_j_ranking, r), "fig-j-ranking",
                                f"Predicted J per vessel ({cons}) in the order of the ranking: J_given_autopilot, "
                                "lowest first; J_optimal_autopilot beside it."))
            first = False
        parts.append(f"<h3>{html.escape(cons.replace('_', ' '))}</h3>")
        parts.append(table(r, [("rank", "rank"), ("vessel_id", "vessel"), ("hull_form", "hull form"),
                               ("J_given_autopilot", "J_given_autopilot [%] (ship's autopilot)"),
                               ("J_optimal_autopilot", "J_optimal_autopilot [%]"), ("J_saving", "J_saving [%]"),
                               ("rank_optimal", "rank_optimal"),
                               ("kp_given", "kp_given [deg/deg]"), ("kp_optimal", "kp_optimal [deg/deg]"),
                               ("kp_change", "kp_change [deg/deg]"), ("kd_given", "kd_given [s]"),
                               ("kd_optimal", "kd_optimal [s]"), ("kd_change", "kd_change [s]")],
                           table_id=f"j-{cons}",
                           fmt={"J_given_autopilot": fmt_fixed(3), "J_optimal_autopilot": fmt_fixed(3), "J_saving": fmt_fixed(3),
                                "kp_given": fmt_fixed(2), "kp_optimal": fmt_fixed(2), "kp_change": lambda v: f"{float(v):+.2f}",
                                "kd_given": fmt_fixed(1), "kd_optimal": fmt_fixed(1), "kd_change": lambda v: f"{float(v):+.1f}"}))
    if not parts:
        parts.append('<p id="j-none">No vessel with a predicted J.</p>')
    intro = ("Hasegawa's criterion J: the share of propulsion power lost to steering in a standard seaway, "
             "predicted from K and T. The ranking is by J_given_autopilot, J with the ship's own autopilot "
             "(vessel.toml [autopilot]; rank 1 = least power lost); J_optimal_autopilot is J with the J-optimal "
             "gains and rank_optimal the order it gives. kp_change and kd_change are the gain changes "
             "(rudder = −kp ψ − kd r) that get from the ship's autopilot to the J-optimal one, saving J_saving. "
             "The same columns: view j_ranking, `seatrial query j_ranking`.")
    return section("j-ranking", "Hasegawa's J ranking", "".join(parts), intro)


def section_gaps(data: ReportData, svgs=None) -> str:
    return "".join(_gaps_chunks(data, svgs))


def _gaps_chunks(data: ReportData, svgs=None) -> Iterator[str]:
    intro = ("Where the first-order Nomoto model misses the measured heading, and which physical effect closes "
             "the gap: the base model (step 0), then each effect the workflow found significant, in order. Beside "
             "each effect: its fitted values, the vessel's IMO failures with the effect's share of the failing "
             "overshoot (the fitted model's zigzag with and without the effect; explained when the overshoot less "
             "that share is within the limit) and what to do.")
    return section_chunks("model-gaps", "Model-gap chains", _gaps_body(data, svgs), intro)


def _gaps_body(data: ReportData, svgs=None) -> Iterator[str]:
    n = 0
    axis_max = gap_axis_max(data)
    found = gap_findings.inputs_by_vessel(data)
    for vid in data.vessels["vessel_id"]:
        chain = data.gaps[data.gaps["vessel_id"] == vid]
        if chain.empty and vid not in data.narratives:
            continue
        n += 1
        yield f'<h3 id="gaps-{html.escape(vid)}">{html.escape(vid)}</h3>'
        if not chain.empty:
            yield figure(_vessel_svg(svgs, "gap_chain", vid, fleet_figures.figure_gap_chain, chain, vid,
                                     axis_max),
                         f"fig-gaps-{vid}", f"{vid}: heading RMS error before and after each step "
                                            "(one scale for the fleet's vessels).")
            args = found.get(vid)
            block = "" if args is None else _vessel_svg(svgs, "gap_findings", vid, gap_findings.findings_block, *args)
            if block:
                yield block
            yield table(chain, [("step", "step"), ("effect", "effect"), ("gap_before_deg", "gap before [deg]"),
                                ("gap_after_deg", "gap after [deg]"), ("delta_bic", "ΔBIC"),
                                ("explanation", "why")],
                        fmt={"gap_before_deg": fmt_fixed(2), "gap_after_deg": fmt_fixed(2), "delta_bic": fmt_fixed(1)})
        if vid in data.narratives:
            yield ("<details><summary>narrative</summary>"
                   f"<pre>{html.escape(data.narratives[vid])}</pre></details>")
    if not n:
        yield "<p>No model-gap chain (run without --no-gaps).</p>"


def section_traces(data: ReportData, out_arg: str) -> str:
    if data.traces.empty:
        return section("traces", "Traces", '<p id="traces-table">No trial has a trace '
                       "(`seatrial run --traces all` writes one for every trial; "
                       "`seatrial trace VESSEL TRIAL --out OUT` makes one on demand).</p>")
    rows = []
    for r in data.traces.itertuples():
        href = "../" + str(r.trace_path).replace(os.sep, "/")
        cmd = f"seatrial show {r.vessel_id} {r.trial_id} --out {out_arg}"
        rows.append(f'<tr><td class="id">{esc(r.vessel_id)}</td><td class="id">{esc(r.trial_id)}</td>'
                    f"<td>{esc(r.kind)}</td>"
                    f'<td><a href="{html.escape(href)}">{esc(r.trace_path)}</a></td>'
                    f"<td><code>{html.escape(cmd)}</code></td></tr>")
    layout = Path(data.out_dir) / "traces" / "seatrial.rbl"
    note = (' The views\' layout is <a href="../traces/seatrial.rbl">traces/seatrial.rbl</a>; without a display, '
            "copy the .rrd and the .rbl to a machine with rerun and run <code>rerun TRIAL.rrd seatrial.rbl</code>."
            if layout.is_file() else "")
    body = ('<table id="traces-table"><thead><tr><th>vessel</th><th>trial</th><th>kind</th><th>trace</th>'
            f'<th>open it with</th></tr></thead><tbody>{"".join(rows)}</tbody></table>')
    intro_html = (f'<p class="intro">{len(rows)} traced trial(s): measured heading against the models, rudder, '
                  f"yaw rate, residuals and events, for the rerun viewer.{note}</p>")
    return f'<section id="traces"><h2>Traces</h2>{intro_html}{body}</section>'


CSS = """
body{font-family:"DejaVu Sans",Helvetica,Arial,sans-serif;margin:0;color:#222;background:#fff;font-size:14px}
header{background:#16324f;color:#fff;padding:14px 24px}
header h1{margin:0;font-size:22px} header p{margin:4px 0 0;font-size:12px;color:#cfd8e3;overflow-wrap:anywhere}
nav{padding:6px 24px;background:#eef2f6;border-bottom:1px solid #ccd;font-size:13px;display:flex;flex-wrap:wrap;gap:2px 0}
nav a{margin-right:14px;color:#16324f;white-space:nowrap}
main{padding:0 24px 40px;max-width:1100px}
section{margin-top:26px} h2{border-bottom:2px solid #16324f;padding-bottom:3px;font-size:18px}
h3{font-size:15px;margin:16px 0 6px;overflow-wrap:anywhere}
table{border-collapse:collapse;margin:6px 0 12px;font-size:12px;display:block;max-width:100%;overflow-x:auto}
th,td{border:1px solid #ccd;padding:3px 7px;text-align:left;vertical-align:top}
thead th{background:#eef2f6} td.num{text-align:right;font-variant-numeric:tabular-nums}
td.id,span.id{white-space:nowrap}
td.text{min-width:16em;max-width:42em}
td ul{margin:0;padding-left:16px}
table.kv th{background:#f6f8fa;font-weight:normal}
tr.bad td{background:#fde8e8}
.kpis{display:flex;flex-wrap:wrap;gap:10px;margin:10px 0}
.kpi{border:1px solid #ccd;border-radius:4px;padding:6px 14px;min-width:90px;background:#f6f8fa}
.kpi .v{display:block;font-size:22px;font-weight:bold} .kpi .k{font-size:11px;color:#555}
figure.fig{margin:8px 0 14px;width:760px;max-width:100%;overflow-x:auto}
figure.fig svg{width:100%;height:auto;display:block}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(100%,480px),1fr));gap:0 16px}
.grid figure.fig{width:auto}
figcaption{font-size:12px;color:#555}
.intro{color:#333;max-width:900px} .note{background:#fff7e0;border:1px solid #e8d080;padding:6px 10px}
.small{font-size:11px;color:#666;margin:0} code,pre{font-family:"DejaVu Sans Mono",monospace;font-size:12px}
pre{white-space:pre-wrap;overflow-wrap:anywhere;background:#f6f8fa;padding:8px;border:1px solid #ddd}
@media (max-width:640px){
 header{padding:10px 12px} nav{padding:6px 12px} main{padding:0 10px 30px}
 body{font-size:15px} table{font-size:13px} h2{font-size:17px}
}
"""


def render_html(data: ReportData, out_arg: str | None = None, workers: int | None = None,
                cache: Path | None = None) -> str:
    """The whole page as one string (pure given ``data``; the figures drawn by
    ``fleet_figures.render_many`` with ``workers``, through the figure cache folder ``cache``
    when given: the same bytes in any case)."""
    calls = figure_calls(data)
    svgs = dict(zip(calls, fleet_figures.render_many(list(calls.values()), workers, cache=cache)))
    return "".join(page_chunks(data, out_arg, svgs))


def page_chunks(data: ReportData, out_arg: str | None, svgs) -> Iterator[str]:
    """The page in pieces, in order (``render_html`` joins them, ``write_report`` writes them one
    by one); ``svgs``: ``(kind, vessel_id) -> SVG`` (a dict, or ``fleet_figures.CachedFigures``)."""
    out_arg = out_arg if out_arg is not None else str(data.out_dir)
    nav = "".join(f'<a href="#{sid}">{html.escape(title)}</a>' for sid, title in SECTIONS)
    yield ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           '<meta name="viewport" content="width=device-width, initial-scale=1">'
           "<title>seatrial fleet report</title>"
           f"<style>{CSS}</style></head><body>"
           f"<header><h1>seatrial fleet report</h1><p>{html.escape(out_arg)} · generated "
           f"{html.escape(data.generated_utc)}</p></header>"
           f"<nav>{nav}</nav><main>")
    for part in (section_overview(data), section_checks(data), section_rejected(data),
                 section_kt_hull_form(data, svgs)):
        yield part
    yield from _kt_dates_chunks(data, svgs)
    yield section_imo(data, svgs)
    from seatrial.report import turning_report  # its own data and figures (issue #21)

    yield turning_report.section_turning(data, svgs)
    yield section_j(data, svgs)
    yield from _gaps_chunks(data, svgs)
    from seatrial.report.course_section import section_course_chunks  # issue #23: its own data and figures

    yield from section_course_chunks(data.out_dir, svgs=svgs)
    yield section_traces(data, out_arg)
    yield "</main></body></html>\n"


def figure_cache_dir(out_dir: Path) -> Path:
    """``OUT/report/.figures``: the figures of the last page, one SVG file per figure input."""
    return Path(out_dir) / REPORT_DIR / fleet_figures.CACHE_DIR_NAME


def draw_figures(con, out_dir: Path, executor) -> int:
    """Draw the page's figures into the figure cache on ``executor`` (the run's workers, still
    up after the phases) from the run's own connection, so that the page written after the
    database is put in place finds them drawn. Returns how many were drawn. The page checks
    every figure against its own inputs: a figure drawn from other inputs is not used."""
    data = load_report_data(out_dir, con=con, checks=False)
    calls = figure_calls(data, con)
    return fleet_figures.fill_cache(list(calls.values()), figure_cache_dir(out_dir), executor)


def write_report(out_dir: Path, check_results: list | None = None) -> Path:
    """Write ``OUT/report/index.html`` from ``OUT/fleet.duckdb`` (read-only) and return its path.
    Written to a temporary name and renamed, so a reader never sees half a page. The figures
    come from the figure cache when their inputs are unchanged (a nightly run redraws only
    the vessels it changed); the cache keeps only this page's figures. The page is written
    piece by piece and each figure read from the cache as it is written, so the memory this
    takes does not grow with the fleet (measured: see docs/report.md). ``check_results``: the
    data checks the caller ran on this database (the run's driver, just before), not run again."""
    out_dir = Path(out_dir)
    data = load_report_data(out_dir, checks=True if check_results is None else check_results)
    cache = figure_cache_dir(out_dir)
    calls = figure_calls(data)
    svgs = fleet_figures.CachedFigures(dict(zip(calls, fleet_figures.ensure_cached(list(calls.values()), cache))))

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            for chunk in page_chunks(data, str(out_dir), svgs):
                fh.write(chunk)

    written = atomic_write(out_dir / REPORT_DIR / REPORT_NAME, write)
    fleet_figures.prune_cache(cache, [fleet_figures.figure_key(c) for c in calls.values()])
    return written


def report_command(out: Path = typer.Option(Path("out"), "--out", "-o",
                                            help="Output folder of `seatrial run` (holds fleet.duckdb).")) -> None:
    """Write the fleet report OUT/report/index.html (one self-contained page: open it in any browser)."""
    try:
        path = write_report(out)
    except (FileNotFoundError, duckdb.Error, SeatrialError) as exc:  # SeatrialError: a damaged database
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    typer.echo(f"wrote {path}")
