"""The driver's DuckDB writes of a run's phases (``driver._run_phases``; the driver is the
single writer): the finished results waiting to be written (``ResultBuffer``), the trial
and vessel results written together in one transaction (``write_results``), and the
deletions of trials and vessel-level results the ledger diff asks for. Every function
here runs inside the caller's transaction but ``write_results``, which opens one."""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING

from seatrial.run.jobs import TrialResult, VesselResult
from seatrial.store import db
from seatrial.store.db import transaction

if TYPE_CHECKING:
    from seatrial.run.jobs import RunSummary

__all__ = ["ResultBuffer", "TRIAL_CHILD_TABLES", "delete_trials", "delete_vessel_results", "trial_owners",
           "write_results"]

log = logging.getLogger("seatrial.run.driver")  # a vessel's "analysed" record is the driver's

TRIAL_CHILD_TABLES = ("zigzag_periods", "zigzag_characteristics", "kt_estimates", "turning_tests",
                      "course_keeping_estimates")


def trial_owners(con, pairs) -> dict[tuple[str, str], str]:
    """(vessel_id, trial_id) -> the source path of its trials row, for the pairs that have one."""
    pairs = sorted(set(pairs))
    if not pairs:
        return {}
    rows = con.execute("SELECT vessel_id, trial_id, path FROM trials WHERE "
                       "struct_pack(v := vessel_id, t := trial_id) IN "
                       "(SELECT struct_pack(v := unnest(?), t := unnest(?)))",
                       [[p[0] for p in pairs], [p[1] for p in pairs]]).fetchall()
    return {(v, t): path for v, t, path in rows}


def delete_trials(con, pairs) -> None:
    """Delete the rows of these (vessel_id, trial_id) pairs from trials and its child tables."""
    pairs = sorted(set(pairs))
    if pairs:
        for t in ("trials",) + TRIAL_CHILD_TABLES + ("criterion",):
            db.delete_keys(con, t, db.TRIAL_KEY, pairs)


def delete_vessel_results(con, vessel_id: str) -> None:
    """The vessel-level results of one vessel (predicted J, weights, model gaps, narrative)."""
    con.execute("DELETE FROM criterion WHERE vessel_id = ? AND trial_id IS NULL", [vessel_id])
    for t in ("weighting_factors", "model_gaps", "gap_narratives"):
        con.execute(f"DELETE FROM {t} WHERE vessel_id = ?", [vessel_id])


class ResultBuffer:
    """The finished trial batches and vessel results the driver has not written yet, in the
    order they finished. Writing them together costs a transaction and one statement per
    table for all of them instead of for each: a batch of 20 trials alone costs about 30 ms
    of the driver's CPU, five together about 10 ms each (measured with the real results of
    20-trial batches replayed into a fresh database), and on a 2-core machine every
    CPU-second of the driver is taken from a worker. What waits here is not committed: a
    kill loses it and the next run redoes it from the ledger, as for a batch in flight.

    ``due``: write when ``batches`` trial batches wait, when the oldest result waited
    ``max_s`` [s], or when no task is queued to be submitted: then a worker finishing its
    task would find nothing to do, and only a write can give it work (the vessel jobs its
    trial batches make due). Waiting for the trial batches still in flight there had left
    the workers idle at the end of the trial phase: the last vessel result came 2.7 s after
    the last trial batch of 1000 trials, against 0.7 s when each batch was written at once."""

    def __init__(self, batches: int, max_s: float):
        self.batches, self.max_s = max(1, batches), max_s
        self.trials: list[list[TrialResult]] = []
        self.vessels: list[VesselResult] = []
        self.since: float | None = None

    def __bool__(self) -> bool:
        return bool(self.trials or self.vessels)

    def add(self, kind: str, result) -> None:
        (self.trials if kind == "trials" else self.vessels).append(result)
        if self.since is None:
            self.since = time.monotonic()

    def wait_s(self) -> float | None:
        """How long the driver may wait for the next result before this buffer is due (None:
        as long as it takes, the buffer is empty)."""
        return None if self.since is None else max(0.0, self.since + self.max_s - time.monotonic())

    def due(self, queued: bool) -> bool:
        # since is set with the first result (a non-empty buffer has one)
        return bool(self) and self.since is not None and (not queued or len(self.trials) >= self.batches
                               or time.monotonic() - self.since >= self.max_s)

    def take(self) -> tuple[list[TrialResult], list[VesselResult]]:
        trials = [r for batch in self.trials for r in batch]
        vessels, self.trials, self.vessels, self.since = self.vessels, [], [], None
        return trials, vessels


def write_results(con, trial_results: list[TrialResult], vessel_results: list[VesselResult],
                   summary: RunSummary, stale: dict | None = None) -> None:
    """Finished trial results (of one or more batches) and vessel results in one transaction
    (``_write_trial_rows``, then ``_write_vessel_rows``: a vessel's result comes only after
    its trials were committed by an earlier call); the counts, narratives
    and timings go to ``summary`` after the COMMIT."""
    with transaction(con):
        if trial_results:
            _write_trial_rows(con, trial_results, stale or {})
        _write_vessel_rows(con, vessel_results)
    _count_trial_results(trial_results, summary)
    for res in vessel_results:
        _count_vessel_result(res, summary)


def _file_trials(con, paths) -> list[tuple[str, str]]:
    """(vessel_id, trial_id) of every ``trials`` row whose source file is one of ``paths``."""
    paths = sorted(set(paths))
    if not paths:
        return []
    return [(v, t) for v, t in con.execute("SELECT vessel_id, trial_id FROM trials WHERE path IN "
                                           "(SELECT unnest(?))", [paths]).fetchall()]


def _write_trial_rows(con, results: list[TrialResult], stale: dict) -> None:
    """Inside a transaction: the ``files`` rows, the ``trials`` rows (one per manoeuvre of a
    file, run.manoeuvres) and their child tables (replaced by (vessel_id, trial_id)), the files'
    ``record_stretches`` (replaced by path), and the results' vessels added to
    ``pending_vessels``. ``stale``: path -> the pair a file had before, when its trial id
    changed (its old rows go). A file's trials that it no longer holds (a rerun after the
    segmentation rules changed, or a rejected file) go with their child rows: nothing is
    orphaned. Rows owned by another source file (a file removed from the archive whose results
    are kept) are never deleted by a rejected file of the same id; when an ingested file takes
    over such an id, the removed file's ledger row says so."""
    db.upsert(con, "files", [r.file_row for r in results], ["path"])
    ok = [r for r in results if r.trial_rows]
    bad = {(r.file_row["vessel_id"], r.file_row["trial_id"]): r.file_row["path"] for r in results
           if not r.trial_rows and r.file_row.get("trial_id") and r.file_row.get("vessel_id")}
    old = {stale[r.file_row["path"]]: r.file_row["path"] for r in results if r.file_row["path"] in stale}
    new_keys = {(row["vessel_id"], row["trial_id"]) for r in ok for row in r.trial_rows}
    owners = trial_owners(con, list(bad) + list(old) + list(new_keys))
    # a changed file that is now rejected, or whose id changed: its old results go; and the
    # trials a file held before that it no longer holds (its manoeuvres changed)
    gone = [k for k, path in {**bad, **old}.items() if owners.get(k, path) == path]
    gone += [k for k in _file_trials(con, [r.file_row["path"] for r in results]) if k not in new_keys]
    delete_trials(con, gone)
    db.replace_children(con, "record_stretches", "path", [r.file_row["path"] for r in results],
                        [row for r in results for row in r.tables.get("record_stretches", [])])
    if ok:
        _write_ingested(con, ok, owners)
    vessels = sorted({r.file_row["vessel_id"] for r in results if r.file_row.get("vessel_id")})
    if vessels:
        db.upsert(con, "pending_vessels", [{"vessel_id": v} for v in vessels], ["vessel_id"])


def _count_trial_results(results: list[TrialResult], summary: RunSummary) -> None:
    for r in results:
        row = r.file_row
        if row["status"] == "ingested":
            summary.ingested += 1
            summary.count(row.get("vessel_id"))["ingested"] += 1
        else:
            summary.add_reject(row.get("vessel_id"), row["path"], row["reason"])
        summary.add_timings(r.timings)


def _write_ingested(con, ok: list[TrialResult], owners: dict[tuple[str, str], str]) -> None:
    """Inside ``_write_trial_rows``' transaction: the ``trials`` rows and child tables of
    the ingested results; a removed file whose trial id an ingested file now uses gets a
    ledger reason naming it."""
    rows = [row for r in ok for row in r.trial_rows]
    ids = [(row["vessel_id"], row["trial_id"]) for row in rows]
    for row, k in zip(rows, ids):
        prev = owners.get(k)
        if prev is not None and prev != row["path"]:
            con.execute("UPDATE files SET reason = ? WHERE path = ? AND status = 'missing'",
                        [f"missing_from_archive: the file was removed from the archive; its trial "
                         f"id '{k[1]}' is now used by {row['path']}, whose results "
                         f"replaced its own", prev])
    db.upsert(con, "trials", rows, list(db.TRIAL_KEY))
    # child rows exist only beside a trials row (sql/checks/no_orphan_rows.sql): a trial new
    # to the database has none to delete, which spares a fresh fleet five DELETEs a batch
    had_rows = [k for k in ids if k in owners]
    for t in TRIAL_CHILD_TABLES + ("criterion",):
        db.replace_children(con, t, db.TRIAL_KEY, had_rows, [row for r in ok for row in r.tables.get(t, [])])


def _write_vessel_rows(con, results: list[VesselResult]) -> None:
    """Inside a transaction, for these vessels together (one statement per table for all of
    them): their vessel-scope criterion rows, weighting factors, model gaps and narratives
    (a vessel's kept as they were when its gap step failed with warnings and returned none),
    their trials' trace paths, and the vessels taken off ``pending_vessels``."""
    if not results:
        return
    ids = [res.vessel_id for res in results]

    def rows(table: str, of: list[VesselResult] = results) -> list[dict]:
        return [row for res in of for row in res.tables.get(table, [])]

    con.execute("DELETE FROM criterion WHERE vessel_id IN (SELECT unnest(?)) AND trial_id IS NULL", [ids])
    db.replace_children(con, "criterion", "vessel_id", [], rows("criterion"))
    db.replace_children(con, "weighting_factors", "vessel_id", ids, rows("weighting_factors"))
    gapped = [res for res in results if "model_gaps" in res.tables or not res.warnings]
    db.replace_children(con, "model_gaps", "vessel_id", [res.vessel_id for res in gapped], rows("model_gaps", gapped))
    db.replace_children(con, "gap_narratives", "vessel_id", [res.vessel_id for res in gapped],
                        [{"vessel_id": res.vessel_id, "narrative": res.narrative} for res in gapped if res.narrative])
    traces = [(res.vessel_id, t, rel) for res in results for t, rel in res.traces.items()]
    if traces:  # one statement for all the traces (one per trace cost 40 ms a vessel)
        con.execute("UPDATE trials SET trace_path = t.rel FROM (SELECT unnest(?) AS vessel_id, unnest(?) AS trial_id, "
                    "unnest(?) AS rel) AS t WHERE trials.vessel_id = t.vessel_id AND trials.trial_id = t.trial_id "
                    "AND trials.trace_path IS DISTINCT FROM t.rel",
                    [[v for v, _, _ in traces], [t for _, t, _ in traces], [r for _, _, r in traces]])
    con.execute("DELETE FROM pending_vessels WHERE vessel_id IN (SELECT unnest(?))", [ids])


def _count_vessel_result(res: VesselResult, summary: RunSummary) -> None:
    """After the COMMIT: a written vessel result's narrative, warnings and timings."""
    summary.narratives[res.vessel_id] = res.narrative
    log.info("vessel %s analysed: %d trace(s), %d warning(s)", res.vessel_id, len(res.traces),
             len(res.warnings), extra={"vessel": res.vessel_id, "warnings": len(res.warnings)})
    summary.warnings += [f"{res.vessel_id}: {w}" for w in res.warnings]
    summary.vessels_analysed.append(res.vessel_id)
    summary.add_timings(res.timings)
