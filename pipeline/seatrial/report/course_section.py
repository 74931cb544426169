"""The report's course-keeping section (issue #23 item 4): per vessel the trend of K', T' from
course keeping and zigzags together (view kt_periods) with the T' drift per year (t_prime_trend),
course-keeping beside zigzag values (course_vs_zigzag), and which stretches were not informative
and why (course_keeping_estimates). Its own data (read-only SQL) and figures (inline SVG, one per
vessel); report/html.py only calls :func:`section_course_chunks`.

The figures go through the page's figure cache like the others (:func:`figure_calls`, drawn on
the run's workers): one small figure per vessel with an informative course-keeping period (a
vessel whose stretches were all not informative has only its zigzag values, already drawn in
the K′, T′ over dates section: it gets a line saying so, not a figure without course keeping).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Iterator

import duckdb
import pandas as pd

from seatrial.store.queries import report_sql

__all__ = ["COLORS", "SECTION", "figure_calls", "figure_trend", "has_course_keeping", "load", "section_course_chunks"]

SECTION = ("course-keeping", "K′ and T′ from course keeping: the trend")
COLORS = {"course_keeping": "#1f77b4", "zigzag": "#d62728", "combined": "#444444"}


def load(out_dir: Path, con=None) -> dict[str, pd.DataFrame]:
    """The section's tables from ``OUT/fleet.duckdb`` (empty frames for a database without them;
    the statements are ``sql/report/course_*.sql``)."""
    own = con is None
    if own:
        con = duckdb.connect(str(Path(out_dir) / "fleet.duckdb"), read_only=True)
    try:
        def q(sql):
            try:
                return con.execute(sql).df()
            except duckdb.Error:
                return pd.DataFrame()
        return {
            "periods": q(report_sql("course_periods")),
            "trend": q(report_sql("course_trend")),
            "side": q(report_sql("course_vs_zigzag")),
            "uninformative": q(report_sql("course_uninformative")),
        }
    finally:
        if own:
            con.close()


def figure_trend(periods: pd.DataFrame, vessel_id: str) -> str:
    """K' and T' over the periods, course keeping, zigzags and their combination with 95 % bars."""
    from seatrial.report.fleet_figures import figure_svg, new_figure

    fig = new_figure(6.4, 3.6)
    axk, axt = fig.subplots(2, 1, sharex=True)
    for key, g in periods.groupby("source"):
        src = str(key)  # a VARCHAR column's group key (pandas-stubs types it as any scalar)
        x = pd.to_datetime(g["period"])
        off = {"course_keeping": -6, "zigzag": 6, "combined": 0}.get(src, 0)
        x = x + pd.Timedelta(days=off)
        for ax, col in ((axk, "K_prime"), (axt, "T_prime")):
            y = g[col].to_numpy(dtype=float)
            err = [y - g[f"{col}_lo"].to_numpy(dtype=float), g[f"{col}_hi"].to_numpy(dtype=float) - y]
            ax.errorbar(x, y, yerr=err, fmt="o" if src != "combined" else "s", ms=4, capsize=2,
                        color=COLORS.get(src, "k"), label=src.replace("_", " "), alpha=0.9 if src != "combined" else 0.6)
        shifts = g[g["t_prime_shift"].notna()] if "t_prime_shift" in g else g.iloc[0:0]
        for _, r in shifts.iterrows():
            axt.axvline(pd.to_datetime(r["period"]), color="#888", ls="--", lw=0.8)
            axt.annotate(f"T′ {r['t_prime_shift']}", (pd.to_datetime(r["period"]), r["T_prime"]), fontsize=8)
    axk.set_ylabel("K′ [-]")
    axt.set_ylabel("T′ [-]")
    axk.legend(fontsize=8, loc="best")
    axk.set_title(vessel_id, fontsize=10)
    return figure_svg(fig, f"course-trend-{vessel_id}")


def figure_calls(out_dir: Path, con=None, d: dict | None = None) -> dict[tuple[str, str], tuple]:
    """The section's figures, ``("course_trend", vessel_id) -> (function, args)``, for
    ``report.html.figure_calls``."""
    d = load(out_dir, con) if d is None else d
    calls: dict[tuple[str, str], tuple] = {}
    side, periods = d["side"], d["periods"]
    if side.empty or periods.empty:
        return calls
    for vid in side["vessel_id"].drop_duplicates():
        p = periods[periods["vessel_id"] == vid].reset_index(drop=True)
        if has_course_keeping(p):
            calls[("course_trend", vid)] = (figure_trend, (p, vid))
    return calls


def has_course_keeping(periods: pd.DataFrame) -> bool:
    """Whether a vessel's periods (view kt_periods) hold a K′, T′ from course keeping: only then
    is its trend figure drawn (module docstring)."""
    return not periods.empty and bool((periods["source"] == "course_keeping").any())


def _fmt(v, digits=3) -> str:
    return "—" if v is None or pd.isna(v) else f"{v:.{digits}f}"


def section_course_chunks(out_dir: Path, con=None, svgs=None) -> Iterator[str]:
    """The section (its id and title in :data:`SECTION`) in pieces: the intro, the side-by-side
    table, one figure per vessel with its trend line, the not-informative stretches (``svgs``:
    the page's drawn figures, ``(kind, vessel_id) -> SVG``; drawn here when absent)."""
    from seatrial.report.html_blocks import figure, table

    d = load(out_dir, con)
    sid, title = SECTION
    yield (f'<section id="{sid}"><h2>{html.escape(title)}</h2><p class="intro">K′, T′ identified from everyday '
           "autopilot course keeping (direct prediction-error fit under feedback, stretches with set-course "
           "changes; docs/course_keeping.md), beside the zigzag values, and their trend per month: course keeping "
           "and zigzags combined by inverse variance, a T′ shift flagged where two periods' 95 % intervals do not "
           "overlap (a 'down' shift read as a docking), the T′ drift per year between dockings.</p>")
    side = d["side"]
    if side.empty:
        yield "<p>No course-keeping stretches in this database.</p></section>"
        return
    yield table(side, [("vessel_id", "vessel"), ("loading", "loading"), ("n_informative", "informative"),
                       ("n_stretches", "stretches"), ("K_prime_ck", "K′ course keeping"), ("K_prime_ck_lo", "K′ 95 % lo"),
                       ("K_prime_ck_hi", "K′ 95 % hi"), ("K_prime_zz", "K′ zigzag"), ("T_prime_ck", "T′ course keeping"),
                       ("T_prime_ck_lo", "T′ 95 % lo"), ("T_prime_ck_hi", "T′ 95 % hi"), ("T_prime_zz", "T′ zigzag"),
                       ("n_zigzags", "zigzags")],
                table_id="course-vs-zigzag", fmt={c: _fmt for c in ("K_prime_ck", "K_prime_ck_lo", "K_prime_ck_hi",
                                                               "K_prime_zz", "T_prime_ck", "T_prime_ck_lo",
                                                               "T_prime_ck_hi", "T_prime_zz")})
    trend = d["trend"]
    periods = d["periods"]
    for vid in side["vessel_id"].drop_duplicates():
        p = periods[periods["vessel_id"] == vid]
        if p.empty:
            continue
        if not has_course_keeping(p):
            yield (f'<p class="note" id="course-trend-{html.escape(vid)}">{html.escape(vid)}: no informative '
                   "course-keeping stretch, so no course-keeping K′, T′ to draw (its zigzag values are in the "
                   "K′ and T′ over trial dates section; the stretches and why are listed below).</p>")
            continue
        tr = trend[trend["vessel_id"] == vid]
        cap = f"{vid}: K′ and T′ per month (95 % intervals)"
        for _, r in tr.iterrows():
            cap += (f"; T′ {r['t_prime_pct_per_year']:+.1f} % a year [{r['t_prime_pct_per_year_lo']:+.1f}, "
                    f"{r['t_prime_pct_per_year_hi']:+.1f}] over {int(r['n_periods'])} periods, "
                    f"{int(r['n_dockings'])} docking(s)")
        key = ("course_trend", vid)
        svg = svgs[key] if svgs is not None and key in svgs else figure_trend(p.reset_index(drop=True), vid)
        yield figure(svg, f"course-trend-{vid}", cap)
    un = d["uninformative"]
    if not un.empty:
        yield f"<h3>Stretches not informative ({len(un)})</h3>"
        yield table(un, [("vessel_id", "vessel"), ("trial_id", "trial"), ("stretch", "stretch"),
                         ("trial_date", "date"), ("minutes", "min"), ("reason", "why")], table_id="course-uninformative")
    yield "</section>"
