"""What crosses the driver–worker boundary: the jobs the driver sends and the results the
workers return.

A job is sent to another process (a ``ProcessPoolExecutor`` worker or a Dask worker,
possibly on another machine) and its result comes back the same way, so every type here is
plain picklable data: frozen dataclasses of strings, numbers, dicts of row values, and the
``Vessel`` / ``TrialMeta`` configuration records. No connection, open file, lock or
callback crosses: the driver is the single DuckDB writer and the workers never touch the
database (ARCHITECTURE.md "Contracts"). Fields are named, never unpacked by position, so a
new field cannot silently shift another.

Trial phase: ``TrialJob`` -> ``process_trials`` -> ``TrialResult`` (one per raw trial log).
Vessel phase: ``VesselJob`` (holding one ``VesselTrial`` per stored trial of the vessel)
-> ``process_vessel`` -> ``VesselResult``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from seatrial.common import storage
from seatrial.common.storage import StorageOptions
from seatrial.report.traces import DEFAULT_TRACE_POLICY
from seatrial.run.executor import DEFAULT_EXECUTOR
from seatrial.vessel import TrialMeta, Vessel

__all__ = ["OUTPUT_LAYOUT", "RunOptions", "RunSummary", "TrialJob", "TrialResult", "VesselJob", "VesselResult",
           "VesselTrial"]

# Version of what a trial's outputs look like (part of every trial's config hash, so a
# change re-analyses each trial once): 2 = Parquet rows carry vessel_id and trial_id;
# 3 = schema 4 (measured trigger, approach speed, full-scale K, T); 4 = schema 5 (course-keeping
# K, T per stretch, the set heading column, criterion.kt_source); 5 = schema 8 (a record's
# manoeuvres as trials, seatrial.segment: windows, ids, record_stretches); 6 = the wind columns
# of the normalized Parquet (issue #22).
OUTPUT_LAYOUT = 6


@dataclass
class RunOptions:
    """What ``seatrial run`` was asked to do (the CLI's options, as data)."""

    archive: Path | str           # a folder, or an s3:// URL (docs/object_storage.md)
    out: Path                     # the driver's folder: fleet.duckdb, the report, the lock
    executor: str = DEFAULT_EXECUTOR  # one of run.executor.EXECUTORS
    workers: int | None = None
    scheduler: str | None = None
    traces: str = DEFAULT_TRACE_POLICY  # one of report.traces.TRACE_POLICIES
    gaps: bool = True
    batch_size: int | None = None
    progress: Callable[[str, int, int], None] | None = None  # callable(kind, done, total) or None
    strict: bool = False         # exit code 3 when a file is rejected in the ledger
    report: bool = True          # write the HTML fleet report OUT/report/index.html
    overlap: bool = True         # vessel jobs start while trial batches still run (False: after the last one)
    # finished results are written together (``ResultBuffer``): when this many trial batches
    # are waiting, or the oldest waited this long [s], or no task is left to submit
    flush_batches: int = 4
    flush_s: float = 2.0
    # a folder of format files searched before ARCHIVE/formats/ and the built-in ones (--formats)
    formats: Path | None = None
    rebuild: bool = False        # --rebuild: a new database from the archive (the old one may be damaged)
    max_log_bytes: int | None = None  # --max-log-mb: ingest's size limit per log [bytes] (None: its default)
    # where the workers write the normalized Parquet and the traces: OUT (None), another folder,
    # or an s3:// URL; ``storage``: how the driver and the workers reach a URL (never printed)
    data_out: Path | str | None = None
    storage: storage.StorageOptions | None = None



@dataclass
class RunSummary:
    """What a run did: counts, rejects with reasons, narratives, warnings, timings [s], the
    exit code. Printed by the CLI, written to OUT/run_summary.json, one row of ``runs``."""

    archive: str
    out: str
    files_seen: int = 0
    unchanged: int = 0
    ingested: int = 0
    rejected: int = 0
    missing: int = 0
    rejects: list[tuple[str, str]] = field(default_factory=list)   # (path, reason)
    per_vessel: dict[str, Counter] = field(default_factory=dict)
    narratives: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    vessels_analysed: list[str] = field(default_factory=list)
    stale_lock_recovered: bool = False
    worker_retries: int = 0       # tasks run again on a fresh worker after their worker died
    failed_checks: list[tuple[str, int, str]] = field(default_factory=list)  # (check, rows, description)
    run_id: str = ""
    started_at: str = ""          # ISO 8601, UTC
    finished_at: str = ""         # ISO 8601, UTC
    rejected_in_ledger: int = 0   # files whose ledger status is rejected after the run (what --strict counts)
    exit_code: int = 0            # outcome.EXIT_*; recorded in the runs table
    error: str | None = None      # the fatal error of a failed run
    report_path: str | None = None  # OUT/report/index.html when written
    digest: dict = field(default_factory=dict)  # what the run changed (report.run_digest): printed first

    def to_json(self) -> dict:
        d = dict(self.__dict__)
        d["per_vessel"] = {k: dict(v) for k, v in self.per_vessel.items()}
        return d

    def count(self, vessel_id: str | None) -> Counter:
        """The per-vessel counter of ``vessel_id`` (files outside a vessel folder: ``(none)``)."""
        return self.per_vessel.setdefault(vessel_id or "(none)", Counter())

    def add_reject(self, vessel_id: str | None, path: str, reason: str) -> None:
        self.rejected += 1
        self.count(vessel_id)["rejected"] += 1
        self.rejects.append((path, reason))

    def add_timings(self, timings: dict[str, float]) -> None:
        for k, v in timings.items():
            self.timings[k] = self.timings.get(k, 0.0) + v



@dataclass(frozen=True)
class TrialJob:
    """One raw trial log to ingest and analyse (built by the driver from the scan and the
    ledger diff)."""

    path: str            # absolute path of the raw file, or its URL (s3://...) in object storage
    rel_path: str        # relative to the archive (ledger key)
    vessel_id: str
    trial_id: str
    vessel: Vessel | None  # None when vessel.toml is missing/invalid
    vessel_error: str | None
    meta: TrialMeta
    meta_error: str | None
    out_dir: str         # where the normalized Parquet goes: the output folder, or --data-out (a URL)
    formats_dir: str
    file_row: dict       # the ledger row so far: sha256, size, mtime_ns, config_hash, etag … (filled by the driver)
    reject: str | None = None  # a reason decided by the driver (unreadable file, …)
    max_log_bytes: int | None = None  # the size limit of ingest [bytes] (None: ingest's default)
    storage: StorageOptions | None = None  # how a worker reaches ``path``/``out_dir`` when they are URLs
    data: bytes | None = None  # the raw bytes, read on the worker from the store (set there, never sent)


@dataclass
class TrialResult:
    """What one trial job (one raw file) produced: its ledger row (always), its ``trials`` rows
    (one per manoeuvre of the record, run.manoeuvres; none when rejected), the child-table rows
    of all of them by table name (each row carries its trial id; ``record_stretches`` rows its
    file's path), their detections (dropped before the result crosses back to the driver), and
    per-step timings [s]."""

    file_row: dict
    trial_rows: list[dict] = field(default_factory=list)
    tables: dict[str, list[dict]] = field(default_factory=dict)
    detections: list = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def trial_row(self) -> dict | None:
        """The first ``trials`` row (the only one of a record that is one trial), or None."""
        return self.trial_rows[0] if self.trial_rows else None

    @property
    def detection(self):
        """The first trial's detection, or None."""
        return self.detections[0] if self.detections else None

    @detection.setter
    def detection(self, value) -> None:
        self.detections = [] if value is None else [value]

    def drop_detections(self) -> None:
        """Forget the detections (the driver writes only rows)."""
        self.detections = []


@dataclass(frozen=True)
class VesselTrial:
    """One stored trial of a vessel, as the vessel phase needs it (read from the database
    by the driver).

    ``trial_id`` is unique within its vessel (the key is ``(vessel.id, trial_id)``);
    ``normalized_path`` is relative to the output folder; ``kt_rows`` are its
    ``kt_estimates`` rows; ``changed`` is True when this run re-analysed the trial (its
    trace is rewritten); ``imo_pass`` is False only for a failed IMO check (None = not
    assessed counts as a pass); ``warnings`` are the trial's warning messages."""

    trial_id: str
    normalized_path: str
    kt_rows: tuple[dict, ...] = ()
    changed: bool = False
    imo_pass: bool = True
    warnings: tuple[str, ...] = ()
    normalized_sha256: str | None = None  # the Parquet's hash as written (None: not recorded)
    imo_margin_deg: float | None = None   # the worst IMO margin [deg] (limit - overshoot; None: no limit)

    def trace_flags(self) -> dict:
        """The flags the trace policy and the trace contents read (``report.trace_data``)."""
        return {"imo_pass": self.imo_pass, "warnings": list(self.warnings)}


@dataclass(frozen=True)
class VesselJob:
    """The vessel-level steps of one vessel: predicted J, weighting factors, model gaps and
    the rerun traces of its trials (``trace_policy``: one of ``report.traces.TRACE_POLICIES``)."""

    vessel: Vessel
    out_dir: str
    trials: tuple[VesselTrial, ...]
    trace_policy: str = DEFAULT_TRACE_POLICY
    run_gaps: bool = True
    storage: StorageOptions | None = None  # how a worker reaches ``out_dir`` when it is a URL


@dataclass
class VesselResult:
    """What one vessel job produced: rows by table name (criterion, weighting_factors,
    model_gaps), the gap narrative, the trace written per trial (trial_id -> path relative
    to the output folder), warnings and timings [s]."""

    vessel_id: str
    tables: dict[str, list[dict]] = field(default_factory=dict)
    narrative: str = ""
    traces: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    damaged: dict[str, str] = field(default_factory=dict)  # trial_id -> why its Parquet was not used
