"""The fleet report's data: plain SQL on a read-only DuckDB connection, DataFrames out.

The statements are files of ``sql/report/`` (``fleet_*.sql`` and the shared ``table_*.sql``,
``view_names.sql``), loaded by ``store.queries.report_sql``.

``load_report_data(out_dir)`` reads everything the page shows into a ``ReportData`` (no
connection kept). Every join of per-trial tables is on both ``vessel_id`` and ``trial_id``.
The figures (``fleet_figures``) and the page (``html``) only read ``ReportData``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from seatrial.store import db
from seatrial.store.db import DB_NAME
from seatrial.store.queries import report_sql

if TYPE_CHECKING:
    from seatrial.store.checks import CheckResult

__all__ = ["LOADING_COLUMNS", "ReportData", "UNKNOWN_LOADING", "is_missing", "load_report_data"]

UNKNOWN_LOADING = "unknown"
# the sidecar's loading condition, under the column name another module may give it
LOADING_COLUMNS = ("loading", "loading_condition")



@dataclass
class ReportData:
    """Everything the report shows, as plain DataFrames and dicts (no connection)."""

    out_dir: Path
    generated_utc: str
    vessels: pd.DataFrame
    trials: pd.DataFrame
    file_counts: pd.DataFrame
    rejected: pd.DataFrame
    kt: pd.DataFrame                                      # output_error estimates per zigzag trial
    imo: pd.DataFrame
    criterion: pd.DataFrame
    gaps: pd.DataFrame
    traces: pd.DataFrame
    checks: list[CheckResult] = field(default_factory=list)
    last_run: dict | None = None                          # from the runs table or run_summary.json
    last_run_source: str = ""
    loading_column: str | None = None                     # trials column of the loading condition
    narratives: dict = field(default_factory=dict)
    j: pd.DataFrame | None = None                         # the j_ranking view (both J's, ranked); None: no view
    gap_params: pd.DataFrame | None = None                # the gap_parameters view, vessel-level rows; None: no view


def _columns(con, table: str) -> list[str]:
    return [r[0] for r in con.execute(report_sql("table_columns"), {"table": table}).fetchall()]


def _has_table(con, table: str) -> bool:
    return bool(con.execute(report_sql("table_exists"), {"table": table}).fetchone()[0])


def _last_run(con, out_dir: Path) -> tuple[dict | None, str]:
    """The last run's counts: the ``runs`` table when it exists (its newest row), else
    ``OUT/run_summary.json``; (None, '') when neither is there."""
    if _has_table(con, "runs"):
        cols = _columns(con, "runs")
        order = next((c for c in ("finished_at", "ended_at", "started_at", "start_time", "run_id") if c in cols), None)
        # the ORDER BY stays in Python: a column name cannot be a DuckDB parameter (fleet_last_run.sql)
        df = con.execute(report_sql("fleet_last_run", order_by=f'ORDER BY "{order}" DESC' if order else "")).df()
        if len(df):
            row = df.iloc[0].to_dict()
            return {k: v for k, v in row.items() if not is_missing(v)}, "runs table"
    path = Path(out_dir) / "run_summary.json"
    if path.is_file():
        try:
            s = json.loads(path.read_text())
        except (OSError, ValueError):
            return None, ""
        keep = ("archive", "files_seen", "ingested", "rejected", "unchanged", "missing", "vessels_analysed",
                "stale_lock_recovered")
        row = {k: s[k] for k in keep if k in s}
        if "vessels_analysed" in row:
            row["vessels_analysed"] = len(row["vessels_analysed"])
        if "total" in s.get("timings", {}):
            row["duration_s"] = round(float(s["timings"]["total"]), 1)
        row["warnings"] = len(s.get("warnings", []))
        row["failed_checks"] = len(s.get("failed_checks", []))
        return row, "run_summary.json"
    return None, ""


def is_missing(v) -> bool:
    """NULL as DuckDB's DataFrames give it: None, NaN, pd.NA (nullable columns), NaT."""
    if v is None or v is pd.NA or v is pd.NaT:
        return True
    return isinstance(v, float) and math.isnan(v)


def load_report_data(out_dir: Path, con=None, checks: bool | list = True) -> ReportData:
    """Read everything the report needs from ``OUT/fleet.duckdb`` (read-only) and
    ``OUT/run_summary.json``. Raises FileNotFoundError when there is no database. ``con``: an
    open connection to read instead (the run's own, to draw the figures before the database
    is put in place; it is left open). ``checks=False``: the data checks are not run (the
    figures do not show them; the run's driver runs them once, after); a list: the results of
    ``store.checks.run_checks`` on this database already (the run's own), shown as they are."""
    from seatrial.store.checks import run_checks

    out_dir = Path(out_dir)
    db_path = out_dir / DB_NAME
    own = con is None
    if own and not db_path.is_file():
        raise FileNotFoundError(f"{db_path}: no database here; run `seatrial run ARCHIVE --out {out_dir}` first")
    if own:
        con = db.connect(db_path, read_only=True, verify=True)  # sandboxed (db.SANDBOX_CONFIG), every block read
    try:
        trial_cols = _columns(con, "trials")
        loading_col = next((c for c in LOADING_COLUMNS if c in trial_cols), None)
        loading_sql = f'CAST(t."{loading_col}" AS VARCHAR)' if loading_col else "NULL::VARCHAR"
        # schema 4: vessels.scale_ratio; a database of an older version reads as full scale
        lam = "coalesce(v.scale_ratio, 1.0)" if "scale_ratio" in _columns(con, "vessels") else "1.0"
        kt_cols = _columns(con, "kt_estimates")
        full_k, full_t = (("k.K_full_scale", "k.T_full_scale") if "K_full_scale" in kt_cols else ("NULL", "NULL"))
        speed = "k.speed_mps" if "speed_mps" in kt_cols else "NULL::DOUBLE"   # the U of K', T' (schema 4)
        # the slots (loading, lam, full_k, full_t, speed) stay in Python: a column an older database
        # lacks cannot be named in SQL (sql/report/fleet_kt.sql says which schema brought each)
        vessels = con.execute(report_sql("fleet_vessels", lam=lam)).df()
        trials = con.execute(report_sql("fleet_trials", loading=loading_sql)).df()
        file_counts = con.execute(report_sql("fleet_file_counts")).df()
        rejected = con.execute(report_sql("fleet_rejected")).df()
        check_results = list(checks) if isinstance(checks, list) else run_checks(con) if checks else []
        last_run, last_run_source = _last_run(con, out_dir)
        kt = con.execute(report_sql("fleet_kt", loading=loading_sql, lam=lam, full_k=full_k, full_t=full_t,
                                    speed=speed)).df()
        imo = con.execute(report_sql("fleet_imo")).df()
        criterion = con.execute(report_sql("fleet_criterion")).df()
        gaps = con.execute(report_sql("fleet_gaps")).df()
        narratives = dict(con.execute(report_sql("fleet_narratives")).fetchall())
        views = {r[0] for r in con.execute(report_sql("view_names")).fetchall()}
        j = con.execute(report_sql("fleet_j_ranking")).df() if "j_ranking" in views else None
        gap_params = (con.execute(report_sql("fleet_gap_parameters")).df() if "gap_parameters" in views else None)
        traces = con.execute(report_sql("fleet_traces")).df()
    finally:
        if own:
            con.close()
    return ReportData(out_dir=out_dir, generated_utc=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                      vessels=vessels, trials=trials, file_counts=file_counts, rejected=rejected,
                      checks=check_results, last_run=last_run, last_run_source=last_run_source, kt=kt, loading_column=loading_col,
                      imo=imo, criterion=criterion, gaps=gaps, narratives=narratives, traces=traces,
                      j=j, gap_params=gap_params)


