"""The fleet report's turning section: the IMO turning ability of every turning test, with a track
plot per test (issue #21 item 3).

One section, ``turning`` ("IMO turning ability"), hooked into ``report.html`` (its ``SECTIONS``
and ``page_chunks``, beside the zigzag's ``imo`` section). It reads what it shows itself, on a
read-only connection to ``OUT/fleet.duckdb`` (view ``turning_trials``) and from each test's
normalized Parquet (the track, seatrial.turning.frame_track), so ``fleet_data.ReportData`` is
unchanged. The figures are matplotlib SVG like the rest of the page (``fleet_figures.figure_svg``:
no script, no font, byte-stable), in ship lengths with the original course up and starboard to
the right, the rudder order at the origin.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from seatrial.report.fleet_data import is_missing
from seatrial.store.queries import report_sql

SECTION = ("turning", "IMO turning ability")
#: the most track figures the section draws (the table lists every test)
MAX_TRACK_FIGURES = 48
TRACK_COLUMNS = ("t", "heading_deg", "lat_deg", "lon_deg", "x_m", "y_m", "u_mps", "v_mps", "speed_mps")


def load_turning(out_dir: Path, con=None) -> pd.DataFrame:
    """Every turning test (view ``turning_trials``) with its ``turning_tests`` row and normalized
    path, ordered by vessel and trial; an empty frame when the database or the view is absent.
    Read on ``con`` when given (the run's own connection), else read-only from ``OUT``
    (``sql/report/table_exists.sql``, ``turning_section.sql``)."""
    import duckdb

    from seatrial.store.db import DB_NAME

    own = con is None
    if own:
        path = Path(out_dir) / DB_NAME
        if not path.is_file():
            return pd.DataFrame()
        con = duckdb.connect(str(path), read_only=True)
    try:
        if not con.execute(report_sql("table_exists"), {"table": "turning_trials"}).fetchone()[0]:
            return pd.DataFrame()
        return con.execute(report_sql("turning_section")).df()
    finally:
        if own:
            con.close()


def track_in_lengths(frame: pd.DataFrame, row) -> tuple[np.ndarray, np.ndarray] | None:
    """(across, along) [L] of a test's track: along the original course from the rudder order's
    position, and across it, starboard positive (seatrial.turning.frame_track); None without one."""
    from seatrial.turning import frame_track

    x, y, _ = frame_track(frame)
    if x is None or y is None:   # both None together: no track
        return None
    t = frame["t"].to_numpy(dtype=float)
    te, p0, L = float(row["t_execute_s"]), math.radians(float(row["psi0_deg"])), float(row["lpp_m"])
    dx, dy = x - np.interp(te, t, x), y - np.interp(te, t, y)
    c, s = math.cos(p0), math.sin(p0)
    keep = (t >= te - 0.1 * (t[-1] - t[0])) & np.isfinite(dx) & np.isfinite(dy)
    return (-dx * s + dy * c)[keep] / L, (dx * c + dy * s)[keep] / L


def figure_turning_track(across, along, row) -> str:
    """The track [L] of one turning test with its advance, transfer and tactical diameter marked
    (an inline SVG)."""
    from seatrial.report.fleet_figures import figure_svg, new_figure, short_label

    fig = new_figure(3.6, 3.6)
    ax = fig.add_subplot()
    ax.plot(across, along, color="#1f77b4", lw=1.2)
    ax.plot([0.0], [0.0], "k^", ms=6)
    side = 1.0 if row["side_sign"] > 0 else -1.0
    for key, tkey, colour, label in (("advance_over_l", "time_to_90_s", "#d62728", "90°"),
                                     ("tactical_diameter_over_l", "time_to_180_s", "#2ca02c", "180°")):
        if is_missing(row.get(tkey)):
            continue
        if key == "advance_over_l" and not is_missing(row.get("advance_over_l")):
            a, tr = float(row["advance_over_l"]), side * float(row["transfer_over_l"])
            ax.plot([tr], [a], "o", color=colour, ms=5)
            ax.plot([0, tr], [a, a], ":", color=colour, lw=0.8)
            ax.annotate(f"{label}: A {a:.2f} L, T {abs(tr):.2f} L", (tr, a), fontsize=7, color=colour,
                        xytext=(4, 4), textcoords="offset points")
        elif key == "tactical_diameter_over_l" and not is_missing(row.get(key)):
            d = side * float(row[key])
            ax.axvline(d, ls=":", color=colour, lw=0.8)
            ax.annotate(f"{label}: TD {abs(d):.2f} L", (d, 0.0), fontsize=7, color=colour, xytext=(4, -10),
                        textcoords="offset points")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("across the original course [L] (starboard +)", fontsize=8)
    ax.set_ylabel("along the original course [L]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(short_label(f"{row['vessel_id']} / {row['trial_id']}"), fontsize=8)
    return figure_svg(fig, f"turning-{row['vessel_id']}-{row['trial_id']}")


def _verdict(p) -> str:
    if is_missing(p):
        return "n/a"
    return "pass" if bool(p) else "FAIL"


#: the columns of a test's row the track figure reads
FIGURE_ROW_KEYS = ("vessel_id", "trial_id", "side_sign", "advance_over_l", "transfer_over_l",
                   "tactical_diameter_over_l", "time_to_90_s", "time_to_180_s")


def figure_calls(out_dir: Path, con=None, df: pd.DataFrame | None = None) -> dict[tuple[str, str], tuple]:
    """The section's track figures, ``("turning_track", "VESSEL/TRIAL") -> (function, args)``, for
    ``report.html.figure_calls`` (drawn on the run's workers through the figure cache, never in
    the driver). The track is read here from the normalized Parquet (pyarrow only)."""
    df = load_turning(Path(out_dir), con) if df is None else df
    calls: dict[tuple[str, str], tuple] = {}
    for _, row in df.head(MAX_TRACK_FIGURES).iterrows():
        xy = _track_xy(Path(out_dir), row)
        if xy is not None:
            keys = {k: (None if is_missing(row.get(k)) else row.get(k)) for k in FIGURE_ROW_KEYS}
            calls[("turning_track", f"{row['vessel_id']}/{row['trial_id']}")] = (
                figure_turning_track, (xy[0], xy[1], keys))
    return calls


def section_turning(data, svgs=None) -> str:
    """The section's HTML (report.html's hook): the turning tests' table and their track plots
    (``svgs``: the page's drawn figures, ``(kind, key) -> SVG``; drawn here when absent)."""
    from seatrial.report.html_blocks import figure, fmt_fixed, section, table

    intro = ("IMO resolution MSC.137(76) §5.3.1: in the 35° turning circle the advance (distance along the "
             "original course at 90° of heading change) must not exceed 4.5 L and the tactical diameter "
             "(across it, at 180°) 5 L; §5.3.2: with 10° rudder the ship must not travel more than 2.5 L before "
             "the heading has changed 10°. Ratios to L are the same at model and full scale. A test that "
             "does not reach 90° or 180° has no advance or tactical diameter ('not measured' says why); "
             "other rudder angles are reported and not assessed.")
    df = load_turning(Path(data.out_dir))
    if df.empty:
        return section(SECTION[0], SECTION[1], '<p id="turning-none">No turning test.</p>', intro)
    df = df.copy()
    df["ability"] = [_verdict(p) for p in df["imo_pass"]]
    df["initial"] = [_verdict(p) for p in df["imo_initial_turning_pass"]]
    cols = [("vessel_id", "vessel"), ("trial_id", "trial"), ("side", "side"), ("rudder_deg", "rudder [deg]"),
            ("heading_change_deg", "heading change [deg]"), ("advance_over_l", "advance [L]"),
            ("transfer_over_l", "transfer [L]"), ("tactical_diameter_over_l", "tactical diameter [L]"),
            ("steady_diameter_over_l", "steady diameter [L]"), ("speed_loss", "speed loss [-]"),
            ("drift_angle_deg", "drift angle [deg]"), ("initial_turning_over_l", "to 10° [L]"),
            ("ability", "§5.3.1"), ("initial", "§5.3.2"), ("imo_reason", "reason"),
            ("not_measured", "not measured")]
    fmt = {c: fmt_fixed(2) for c in ("advance_over_l", "transfer_over_l", "tactical_diameter_over_l",
                              "steady_diameter_over_l", "speed_loss", "initial_turning_over_l")}
    fmt.update({"rudder_deg": fmt_fixed(1), "heading_change_deg": fmt_fixed(0), "drift_angle_deg": fmt_fixed(1)})
    tt = table(df, cols, table_id="turning-tests", fmt=fmt,
               row_class=lambda r: "bad" if "FAIL" in (r["ability"], r["initial"]) else "")
    figs = []
    calls = None
    for _, row in df.head(MAX_TRACK_FIGURES).iterrows():
        key = ("turning_track", f"{row['vessel_id']}/{row['trial_id']}")
        if svgs is not None and key in svgs:
            svg = svgs[key]
        else:
            calls = figure_calls(Path(data.out_dir), df=df) if calls is None else calls
            svg = calls[key][0](*calls[key][1]) if key in calls else None
        if svg:
            figs.append(figure(svg, f"fig-turning-{row['vessel_id']}-{row['trial_id']}",
                               f"{row['vessel_id']} / {row['trial_id']}: track from the rudder order (triangle), "
                               f"original course up."))
    more = (f'<p class="small">{len(df) - MAX_TRACK_FIGURES} more turning tests are in the table only.</p>'
            if len(df) > MAX_TRACK_FIGURES else "")
    grid = f'<div class="grid">{"".join(figs)}</div>' if figs else ""
    return section(SECTION[0], SECTION[1], f"{tt}{grid}{more}", intro)


def _track_xy(out_dir: Path, row) -> tuple[np.ndarray, np.ndarray] | None:
    """The track [L] of one test from its normalized Parquet (None when it cannot be read)."""
    import pyarrow.parquet as pq

    path = out_dir / str(row["normalized_path"])
    if not path.is_file():
        return None
    names = pq.read_schema(path).names
    frame = pq.read_table(path, columns=[c for c in TRACK_COLUMNS if c in names]).to_pandas()
    return track_in_lengths(frame, row)


__all__ = ["SECTION", "figure_calls", "figure_turning_track", "load_turning", "section_turning",
           "track_in_lengths"]
