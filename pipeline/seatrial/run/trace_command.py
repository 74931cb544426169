"""``seatrial trace VESSEL TRIAL``: write the rerun trace of one stored trial, and record it in
the database (run/: it takes the run lock and writes ``fleet.duckdb``; the trace's contents come
from ``report.trace_data.trace_inputs`` and ``report.traces``; its statements are
``sql/report/trace_*.sql``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from seatrial.common.errors import SeatrialError
from seatrial.report import trace_write, traces
from seatrial.report.trace_data import trace_inputs
from seatrial.run.lock import RunLock
from seatrial.run.worker import stored_detection
from seatrial.store import db
from seatrial.store.db import DB_NAME
from seatrial.store.queries import find_trial, report_sql
from seatrial.vessel import Vessel


def make_trace(out_dir, trial_id: str, vessel_id: str | None = None) -> tuple[Path, str, str]:
    """``seatrial trace``: write one trial's trace now, from the stored Parquet and tables.

    Reads the vessel, the trial's normalized Parquet with the detection stored in it (the
    run's, made with the sidecar; ``worker.stored_detection``, as ``worker.process_vessel``
    does for traces), its kt_estimates and zigzag_characteristics rows from
    ``OUT/fleet.duckdb``, writes ``OUT/traces/<vessel>/<trial>.rrd``
    and the layout ``OUT/traces/seatrial.rbl``, and records the path in
    ``trials.trace_path``. Returns (path, vessel_id, trial_id).

    Why it writes the database: so ``seatrial show VESSEL TRIAL`` and the fleet report find
    the trace like one a run wrote; the advice "rerun with --traces all" was a dead end,
    since an unchanged rerun does no work. Writing means the run lock (one writer per
    output folder, ``RunLock``; a running ``seatrial run`` makes this fail with a clear
    message) and ``db.open_for_writing`` (a copy renamed into place: readers are not
    disturbed). The model-gap simulations of a run's trace are left out (they need the
    vessel's whole gap workflow); the models of kt_estimates are drawn.
    """
    out_dir = Path(out_dir)
    dbp = out_dir / DB_NAME
    if not dbp.exists():
        raise SeatrialError(f"{dbp}: no database; run `seatrial run ARCHIVE --out {out_dir}` first")
    with RunLock(out_dir), db.open_for_writing(dbp) as con:
        try:
            vessel_id, trial_id = find_trial(con, trial_id, vessel_id)
        except SeatrialError as exc:
            raise SeatrialError(f"{exc} ({dbp})") from None
        key = {"vessel_id": vessel_id, "trial_id": trial_id}
        vrow = _row(con, report_sql("trace_vessel"), {"vessel_id": vessel_id})
        trow = _row(con, report_sql("trace_trial"), key)
        assert trow is not None  # find_trial found it in trials, under the lock
        if vrow is None or not trow.get("normalized_path"):
            raise SeatrialError(f"trial '{trial_id}' of vessel '{vessel_id}' has no normalized data in {dbp} "
                                f"(rejected or not analysed): nothing to trace")
        vessel = Vessel.from_row(vrow)
        kt_rows = _rows(con, report_sql("trace_kt_rows"), key)
        char = _row(con, report_sql("trace_zigzag_characteristics"), key)
        parquet = out_dir / trow["normalized_path"]
        try:
            frame, det, note = stored_detection(parquet, vessel)
        except OSError as exc:
            raise SeatrialError(f"{parquet}: cannot read the normalized trial: {exc}") from None
        if det is not None and det.approach_speed_mps is None and trow.get("approach_speed_mps") is not None:
            det = dataclasses.replace(det, approach_speed_mps=trow["approach_speed_mps"],
                                      approach_speed_source=trow.get("approach_speed_source"))
        flags = {"imo_pass": None if char is None else char.get("imo_pass"),
                 "warnings": [w for w in (trow.get("warnings") or "").split("; ") if w] + ([note] if note else [])}
        kwargs = trace_inputs(vessel, trial_id, frame, det, kt_rows, None, flags, characteristics=char)
        path = trace_write.write_trace(traces.trace_path(out_dir, vessel_id, trial_id), **kwargs)
        traces.write_blueprint(out_dir / "traces")
        con.execute(report_sql("trace_set_path"), {"trace_path": str(path.relative_to(out_dir)), **key})
    return path, vessel_id, trial_id


def _rows(con, sql: str, params) -> list[dict]:
    cur = con.execute(sql, params)
    cols = [d[0] for d in cur.description]
    return [{c: (None if (isinstance(v, float) and not np.isfinite(v)) else v) for c, v in zip(cols, r)}
            for r in cur.fetchall()]


def _row(con, sql: str, params) -> dict | None:
    rows = _rows(con, sql, params)
    return rows[0] if rows else None


__all__ = ["make_trace"]
