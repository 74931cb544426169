"""What runs on a worker (a local process or a Dask worker).

``process_trials(batch)``: per trial ingest -> detect (with the sidecar) -> approach speed
-> normalized Parquet (the detection in its key-value metadata) -> identify -> record
criterion. ``process_vessel(job)``: the vessel-level steps (predicted J, model gaps) and the
rerun traces, on the frame and the detection read back from that one Parquet file: a trial
is detected once, with its sidecar, and every later step (gaps, traces, ``seatrial trace``)
uses that detection, also on a rerun that does not re-ingest it and on a Dask worker. Both
return plain rows; neither touches DuckDB (the driver is the single writer). Any failure of
one trial is caught and becomes a recorded status: one bad file never stops the batch.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import time
import traceback
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from seatrial.common import storage
from seatrial.common.atomic import sha256_file
from seatrial.common.errors import OutputWriteError, SeatrialError, TrialDataError
from seatrial.common.names import id_component
from seatrial.report import trace_write
from seatrial.report.traces import TRACE_NONE
from seatrial.run.jobs import TrialJob, TrialResult, VesselJob, VesselResult
from seatrial.vessel import TrialMeta, Vessel

__all__ = ["DETECTION_KEY", "ID_COLUMNS", "detection_from_json", "detection_to_json", "normalized_rel_path",
           "process_trial", "process_trials", "process_vessel", "read_normalized", "read_trial", "stored_detection",
           "write_parquet_atomic"]

ID_COLUMNS = ("vessel_id", "trial_id")


def normalized_rel_path(vessel_id: str, trial_id: str) -> str:
    """``normalized/vessel_id=<V>/trial_id=<T>.parquet`` (T encoded by names.id_component:
    ``/`` of a sub-folder trial becomes ``%2F``, a very long id is cut and hashed)."""
    return f"normalized/vessel_id={vessel_id}/" + id_component(trial_id, "trial_id=", ".parquet")


def write_parquet_atomic(frame: pd.DataFrame, path: Path | str, vessel_id: str | None = None,
                         trial_id: str | None = None, metadata: dict[bytes, bytes] | None = None,
                         options: storage.StorageOptions | None = None) -> dict:
    """Write to a hidden temporary sibling then rename: a partial file is never visible.
    Returns the written bytes' ``normalized_sha256`` and ``normalized_size`` (the ``trials``
    columns that pin the file, issue #26), hashed before the rename or the upload.

    With ``vessel_id``/``trial_id`` every row carries both ids as columns. ``vessel_id`` is
    stored dictionary-encoded, the type a hive reader gives the ``vessel_id=V`` folder, so
    DuckDB ``read_parquet(..., hive_partitioning = true)`` and pandas/pyarrow reading the
    folder both agree with the file's own column (the file's value wins, as a string: a
    vessel '0001' stays '0001'). ``metadata``: key-value pairs added to the file's schema
    metadata (``DETECTION_KEY``: the trial's detection). ``path`` may be a URL (``--data-out
    s3://...``): one whole-object PUT (``common.storage.write_atomic``)."""
    # column by column: the same arrays as pa.Table.from_pandas (NaN null, tz-aware timestamps,
    # the same types; a test compares them) without its pandas metadata, which cost 4.5 ms of
    # a 15-min 10 Hz trial's 5 ms (0.8 ms this way, measured); read_trial gives the same frame
    names = [c for c in frame.columns if c not in ID_COLUMNS]
    table = pa.Table.from_arrays([pa.Array.from_pandas(frame[c]) for c in names], names=[str(c) for c in names])
    if vessel_id is not None and trial_id is not None:
        n = table.num_rows
        table = table.append_column(
            "vessel_id", pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32), pa.int32()),
                                                        pa.array([str(vessel_id)], pa.string())))
        table = table.append_column("trial_id", pa.repeat(pa.scalar(str(trial_id), pa.string()), n))
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    # Dictionary encoding only where it pays (the ids: one value per file); floats byte-stream-split
    # before zstd. Measured per 15-min 10 Hz trial (helper "nmea", best of 12): 0.51x the CPU of
    # dictionary-everywhere zstd, 208 kB instead of 285 kB; pyarrow and DuckDB read the same values.
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    ids = [c for c in ID_COLUMNS if c in table.column_names]
    stamp: dict = {}

    def write(tmp: Path) -> None:
        # pyarrow-stubs type both as bool; pyarrow takes a list of column names too (its docstring)
        pq.write_table(table, tmp, compression="zstd", use_dictionary=ids or False,  # type: ignore[arg-type]
                       use_byte_stream_split=floats or False)  # type: ignore[arg-type]
        stamp.update(normalized_sha256=sha256_file(tmp), normalized_size=tmp.stat().st_size)

    storage.write_atomic(path, write, options)
    return stamp


def read_normalized(path: Path) -> pd.DataFrame:
    """A normalized Parquet as the canonical frame (the id columns dropped)."""
    return read_trial(path)[0]


# ---------------------------------------------------------------- the detection in the Parquet

#: key of the trial's detection (JSON of detect.Detection, or ``null`` when detection failed)
#: in the normalized Parquet's key-value metadata
DETECTION_KEY = b"seatrial.detection"


def _json_default(v):
    """numpy scalars (and anything with ``item()``) as Python numbers."""
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


def detection_to_json(det) -> str:
    """The detection of a trial as JSON (``null`` for None). Every field of detect.Detection
    is kept (NaN written as NaN: the reader is Python's json), so a field added to the
    dataclass is carried without a change here."""
    if det is None:
        return "null"
    return json.dumps(dataclasses.asdict(det), default=_json_default, allow_nan=True)


def detection_from_json(text: str | bytes):
    """detect.Detection from :func:`detection_to_json` (None for ``null``). Keys the dataclass
    does not know are ignored and missing ones take their defaults (a file written by another
    version); segments come back as (t0, t1) tuples."""
    from seatrial.detect import Detection

    d = json.loads(text)
    if d is None:
        return None
    names = {f.name for f in dataclasses.fields(Detection)}
    d = {k: v for k, v in d.items() if k in names}
    if d.get("segments") is not None:
        d["segments"] = [tuple(s) for s in d["segments"]]
    return Detection(**d)


def read_trial(path: Path | str, options: storage.StorageOptions | None = None
               ) -> tuple[pd.DataFrame, object | None, bool]:
    """A normalized Parquet: (canonical frame without the id columns, its detection, whether
    the file holds one). ``(frame, None, True)``: detection failed in the trial phase (the
    trial is 'other'); ``(frame, None, False)``: a file written before detections were
    stored. One read of the file (of the object, for a URL)."""
    table = pq.read_table(pa.BufferReader(storage.read_bytes(path, options)) if storage.is_url(path) else path)
    meta = table.schema.metadata or {}
    frame = table.to_pandas()
    frame = frame.drop(columns=[c for c in ID_COLUMNS if c in frame.columns])
    if DETECTION_KEY not in meta:
        return frame, None, False
    return frame, detection_from_json(meta[DETECTION_KEY]), True


def stored_detection(path: Path | str, vessel: Vessel, options: storage.StorageOptions | None = None):
    """(frame, detection, note) of a trial for the vessel-level steps and ``seatrial trace``:
    the stored detection (made once in the trial phase, with the sidecar), or for a file
    without one a detection of the data alone, with the note that says so."""
    import seatrial.detect as detect

    frame, det, stored = read_trial(path, options)
    if stored:
        return frame, det, None
    det = detect.detect_trial(frame, vessel, TrialMeta())
    return frame, det, ("no stored detection in its normalized Parquet (written by an older seatrial): "
                        "re-detected from the data alone, without the sidecar")


def _reject(job: TrialJob, reason: str, lines_total=None, lines_bad=None) -> TrialResult:
    """The result of a rejected trial: its ledger row with ``reason``, no trial rows."""
    row = dict(job.file_row, status="rejected", reason=reason,
               lines_total=lines_total, lines_bad=lines_bad, warnings=None)
    return TrialResult(file_row=row)


def _side_name(side) -> str | None:
    if side in (1, "starboard", "stbd"):
        return "starboard"
    if side in (-1, "port"):
        return "port"
    return None


def process_trial(job: TrialJob) -> TrialResult:
    """One trial log: ingest, split into its manoeuvres (seatrial.segment, run.manoeuvres), and
    per manoeuvre write its normalized Parquet (atomically), detect, identify K/T, record J (a
    turning circle: the turning stage's rows). Reads the raw file, vessel and format; writes only
    ``OUT/normalized/vessel_id=V/trial_id=T.parquet``, one per trial. A file that cannot be
    ingested is rejected with a coded reason; a stage that fails after ingest is a warning and
    the trial stays ingested. A kill leaves at most a ``.tmp`` Parquet the next run deletes."""
    import seatrial.run.manoeuvres as manoeuvres
    from seatrial.ingest import ingest_file

    if job.reject:
        return _reject(job, job.reject)
    if job.vessel is None:
        return _reject(job, job.vessel_error or "invalid_vessel_toml: vessel.toml missing or invalid")
    if job.meta_error:
        return _reject(job, job.meta_error)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    try:
        res = ingest_file(job.path if job.data is not None else Path(job.path), job.vessel, job.meta,
                          job.formats_dir, source=job.data,
                          **({"max_bytes": job.max_log_bytes} if job.max_log_bytes else {}))
    except TrialDataError as exc:  # a designed message naming the file and the field
        return _reject(job, f"{exc.reason}: {exc}")
    except OSError as exc:  # the OS's stable message, not a traceback
        return _reject(job, f"io_error: {job.rel_path}: cannot be read ({exc.strerror or type(exc).__name__})")
    except SeatrialError as exc:  # designed messages (a VesselConfigError names the file and key)
        return _reject(job, f"invalid_input: {exc}")
    except ValueError as exc:  # unexpected: coded reason, the exception text goes to the warnings
        out = _reject(job, f"internal_error: {job.rel_path}: ingest failed unexpectedly (detail in the warnings)")
        out.file_row["warnings"] = f"ingest raised {type(exc).__name__}: {exc}"
        return out
    timings["ingest"] = time.perf_counter() - t0
    frame = res.frame
    base_warnings = list(res.warnings)
    t1 = time.perf_counter()
    seg = None
    try:
        seg = manoeuvres.segment_frame(frame, job.vessel)
        base_warnings += list(seg.warnings)
        units = manoeuvres.units_of(frame, job.trial_id, job.vessel, job.meta, seg)
        why = manoeuvres.sidecar_warning(job.meta, seg, units)
        if why:
            base_warnings.append(why)
    except Exception as exc:  # recorded; the record is then analysed whole, as one trial
        base_warnings.append(f"segmentation failed: {type(exc).__name__}: {exc}")
        units = [manoeuvres.Unit(job.trial_id, None, frame, 0.0, float(frame["t"].iloc[-1]))]
    timings["segment"] = time.perf_counter() - t1
    out = TrialResult(file_row={}, timings=timings)
    file_warnings = list(base_warnings)
    for unit in units:
        row, tables, det, warnings = _analyse_unit(job, res, unit, list(base_warnings), timings)
        out.trial_rows.append(row)
        out.detections.append(det)
        for name, rows in tables.items():
            out.tables.setdefault(name, []).extend(rows)
        own = warnings[len(base_warnings):]
        file_warnings += own if len(units) == 1 else [f"{unit.trial_id}: {w}" for w in own]
    if seg is not None:
        out.tables["record_stretches"] = manoeuvres.stretch_rows(seg, units, job.rel_path, job.vessel_id,
                                                                 job.trial_id)
    out.file_row = dict(job.file_row, status="ingested", reason=None, lines_total=res.lines_total,
                        lines_bad=res.lines_bad, warnings="; ".join(file_warnings) or None)
    return out


def _add_time(timings: dict, key: str, t0: float) -> None:
    timings[key] = timings.get(key, 0.0) + time.perf_counter() - t0


def _analyse_unit(job: TrialJob, res, unit, warnings: list[str], timings: dict):
    """One trial of a record (a manoeuvre, or the whole record): detect, approach speed, its
    normalized Parquet (the detection in its metadata), identify, record J, or the turning
    stage for a turning circle. Returns (trials row, child tables, detection, warnings)."""
    import seatrial.course as course
    import seatrial.criterion as criterion
    import seatrial.detect as detect
    import seatrial.identify as identify
    import seatrial.plausibility as plausibility
    import seatrial.run.manoeuvres as manoeuvres

    assert job.vessel is not None  # process_trial rejects a job without a vessel before its units
    frame, m = unit.frame, unit.manoeuvre
    norm_rel = normalized_rel_path(job.vessel_id, unit.trial_id)
    tables: dict[str, list[dict]] = {}
    ids = {"vessel_id": job.vessel_id, "trial_id": unit.trial_id}
    det = None
    speed = None
    t2 = time.perf_counter()
    try:
        kind = m.kind if m is not None else ("turning" if job.meta.kind == "turning" else None)
        if kind == "turning":  # never K/T, J or the gap fit (kind 'turning'): the turning stage's rows
            det, rows, speed_why = manoeuvres.turning_detection(frame, job.vessel, job.meta, m)
            tables["turning_tests"] = [dict(r, **ids) for r in rows]
        elif kind == "course_keeping":
            det = detect.detect_trial(frame, job.vessel, TrialMeta(kind="course_keeping"))
            speed_why = None
        else:
            det = detect.detect_trial(frame, job.vessel, job.meta, manoeuvre=m)
            speed_why = None
        if m is not None:
            det.manoeuvre, det.record_t0_s = m.order, unit.record_t0_s
        warnings += list(det.warnings)
        speed, why = speed_why if speed_why is not None else identify.approach_speed_of(frame, det, job.vessel)
        det.approach_speed_mps, det.approach_speed_source = speed.speed_mps, speed.source
        if why:
            warnings.append(why)
        tables["zigzag_periods"] = [dict(r, **ids) for r in det.periods]
        if det.characteristics is not None:
            tables["zigzag_characteristics"] = [dict(det.characteristics, **ids)]
    except Exception as exc:  # recorded, the trial stays ingested
        warnings.append(f"detect failed: {type(exc).__name__}: {exc}")
        det = None
    _add_time(timings, "detect", t2)
    t1 = time.perf_counter()
    # the detection travels with the frame: the vessel phase and the traces read both from here
    stamp = write_parquet_atomic(frame, storage.join(job.out_dir, norm_rel), job.vessel_id, unit.trial_id,
                                 metadata={DETECTION_KEY: detection_to_json(det).encode("utf-8")},
                                 options=job.storage)
    _add_time(timings, "parquet", t1)
    t3 = time.perf_counter()
    if det is not None and det.kind == "zigzag":
        try:
            rows = identify.identify_trial(frame, det, job.vessel, warnings=warnings)
            if det.characteristics is not None:  # what makes a converged estimate not ok (stage 3b)
                rows = plausibility.check_estimates(rows, det, job.vessel, frame)
            tables["kt_estimates"] = [dict(r, **ids) for r in rows]
        except Exception as exc:  # each method has its own guard: this is a last resort
            warnings.append(f"identify failed: {type(exc).__name__}: {exc}")
            tables["kt_estimates"] = [dict(ids, method=mt, status="failed",
                                           reason=f"failed: {mt} not run: identification raised an internal "
                                                  f"error (detail in the trial warnings)")
                                      for mt in identify.METHODS]
    _add_time(timings, "identify", t3)
    t5 = time.perf_counter()
    ck_rows: list[dict] = []
    if det is not None and det.kind == "course_keeping":  # K, T from course keeping (issue #23)
        try:
            ck_rows = course.course_keeping_rows(frame, det, job.vessel, job.meta)
            tables["course_keeping_estimates"] = [dict(r, **ids) for r in ck_rows]
        except Exception as exc:
            warnings.append(f"course keeping failed: {type(exc).__name__}: {exc}")
    _add_time(timings, "course_keeping", t5)
    t4 = time.perf_counter()
    if det is not None:
        try:
            tables["criterion"] = [dict(r, **ids) for r in
                                   criterion.record_criterion(frame, det, job.vessel, trial_id=unit.trial_id,
                                                              course_rows=ck_rows)]
        except Exception as exc:
            warnings.append(f"criterion failed: {type(exc).__name__}: {exc}")
    _add_time(timings, "criterion", t4)
    dt = frame["t"].diff().median()
    trial_row = {
        **ids, "path": job.rel_path, "kind": det.kind if det is not None else "other",
        "start_time": frame["timestamp"].iloc[0], "duration_s": float(frame["t"].iloc[-1]),
        "sample_rate_hz": float(res.sample_rate_hz or (1.0 / dt if dt > 0 else 0.0)),
        "n_samples": int(len(frame)), "source_format": res.source_format,
        "rudder_nominal_deg": getattr(det, "rudder_nominal_deg", None),
        "trigger_nominal_deg": getattr(det, "trigger_nominal_deg", None),
        "trigger_measured_deg": getattr(det, "trigger_measured_deg", None),
        "first_side": _side_name(getattr(det, "first_side", None)),
        "trial_date": job.meta.date, "in_archive": True, "normalized_path": norm_rel,
        "loading": job.meta.loading, "notes": job.meta.notes,
        "trace_path": None, "warnings": "; ".join(warnings) or None,
        "approach_speed_mps": speed.speed_mps if speed is not None else None,
        "approach_speed_source": speed.source if speed is not None else None,
        "file_trial_id": job.trial_id, "manoeuvre": m.order if m is not None else None,
        "record_t0_s": unit.record_t0_s, "record_t1_s": unit.record_t1_s,
        **stamp,
        "speed_p90_mps": getattr(det, "speed_p90_mps", None),
        "speed_positions_mps": getattr(det, "speed_positions_mps", None),
        "speed_unit_problem": getattr(det, "speed_unit_problem", None),
    }
    return trial_row, tables, det, warnings


def process_trials(batch: list[TrialJob]) -> list[TrialResult]:
    """Run ``process_trial`` on each job; an unexpected error rejects that file only."""
    out = []
    for job in batch:
        try:
            out.append(process_trial(job))
        except OutputWriteError:  # a full disk is not the file's fault: the run fails (exit 1)
            raise
        except Exception as exc:  # coded reason; the exception text goes to the file's warnings
            tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
            res = _reject(job, f"internal_error: {job.rel_path}: processing failed unexpectedly "
                               f"(detail in the warnings)")
            res.file_row["warnings"] = tb
            out.append(res)
    return out


# ---------------------------------------------------------------- vessel level

def process_vessel(job: VesselJob) -> VesselResult:
    """The vessel-level steps of one vessel: reload each trial's normalized Parquet and the
    detection stored in it (:func:`stored_detection`: the trial phase's, with the sidecar)
    when the gaps or the traces need them, compute the vessel-scope criterion rows and weighting factors, the model
    gaps (``job.run_gaps``) and the rerun traces the policy asks for (a trial not changed
    by this run keeps its existing trace unless its gap is large). Reads
    ``OUT/normalized/``; writes only ``OUT/traces/`` (atomically). A failing step becomes a
    warning in the result."""
    vessel = job.vessel
    out = VesselResult(vessel_id=vessel.id)
    frames, dets, kt = _reload_trials(job, out)
    with _timed(out.timings, "vessel_criterion"):
        _vessel_criterion(job, [r for rows in kt.values() for r in rows], out)
    gap_report = None
    if job.run_gaps:
        with _timed(out.timings, "gaps"):
            gap_report = _vessel_gaps(job, frames, dets, out)
    with _timed(out.timings, "traces"):
        if job.trace_policy != TRACE_NONE:
            _vessel_traces(job, frames, dets, kt, gap_report, out)
    return out


@contextlib.contextmanager
def _timed(timings: dict[str, float], key: str) -> Iterator[None]:
    """Time the block [s] (wall clock) into ``timings[key]`` (when it ends without an error)."""
    t0 = time.perf_counter()
    yield
    timings[key] = time.perf_counter() - t0


def _reload_trials(job: VesselJob, out: VesselResult) -> tuple[dict, dict, dict[str, list]]:
    """The vessel's K/T rows per trial and, when the gaps or the traces need them, each trial's
    normalized frame and stored detection (``{trial_id: ...}``); a trial that cannot be reloaded
    becomes a warning in ``out``."""
    frames: dict = {}
    dets: dict = {}
    kt: dict[str, list] = {}
    # the vessel criterion and weights need only the K/T rows; the frames and detections are
    # reloaded for the gap step and the traces alone (a --no-gaps --traces none run had read
    # every normalized Parquet of the vessel again, 3 worker-s for 1000 trials, to drop it)
    # (a stat still tells of a lost file: the next run with gaps or traces could not use it)
    reload = job.run_gaps or job.trace_policy != TRACE_NONE
    for trial in job.trials:
        trial_id = trial.trial_id
        kt[trial_id] = list(trial.kt_rows)
        path = storage.join(job.out_dir, trial.normalized_path)
        if not reload:
            if not storage.exists(path, job.storage):
                out.warnings.append(f"{trial_id}: cannot reload for vessel-level steps: "
                                    f"normalized Parquet missing: {path}")
            continue
        try:
            frame, det, note = stored_detection(path, job.vessel, job.storage)
            frames[trial_id], dets[trial_id] = frame, det
            if note:
                out.warnings.append(f"{trial_id}: {note}")
        except Exception as exc:
            out.warnings.append(f"{trial_id}: cannot reload for vessel-level steps: {exc}")
    return frames, dets, kt


def _vessel_criterion(job: VesselJob, all_kt: list, out: VesselResult) -> None:
    """The vessel-scope criterion rows and weighting factors into ``out.tables`` (a failure: a warning)."""
    import seatrial.criterion as criterion

    vessel = job.vessel
    try:
        out.tables["criterion"] = [dict(r, vessel_id=vessel.id) for r in criterion.vessel_criterion(vessel, all_kt)]
        out.tables["weighting_factors"] = [dict(r, vessel_id=vessel.id) for r in criterion.weighting_factors(vessel)]
    except Exception as exc:
        out.warnings.append(f"criterion failed: {type(exc).__name__}: {exc}")


def _vessel_gaps(job: VesselJob, frames: dict, dets: dict, out: VesselResult):
    """The model gaps of the vessel's zig-zags into ``out`` (rows and narrative); returns the gap
    report (None: no zig-zag, or the workflow failed: a warning)."""
    gap_report = None
    try:
        import seatrial.gaps as gaps

        zz = [(tid, frames[tid], dets[tid]) for tid in frames
              if dets[tid] is not None and dets[tid].kind == "zigzag"]
        if zz:
            gap_report = gaps.vessel_gaps(job.vessel, zz)
            out.tables["model_gaps"] = [dict(r, vessel_id=job.vessel.id) for r in gap_report.rows]
            out.narrative = gap_report.narrative
    except Exception as exc:
        out.warnings.append(f"model gaps failed: {type(exc).__name__}: {exc}")
    return gap_report


def _vessel_traces(job: VesselJob, frames: dict, dets: dict, kt: dict[str, list], gap_report,
                   out: VesselResult) -> None:
    """The rerun traces the policy chooses (report.traces.select_traces) into ``out.traces``: a
    trial not changed by this run keeps its existing trace unless its gap is large; a failed
    trace is a warning (a full disk fails the run)."""
    from seatrial.report import traces

    vessel = job.vessel
    # which trials get a trace: report.traces.select_traces (flagged: a few per vessel)
    chosen = traces.select_traces(job.trace_policy, [
        traces.TraceCandidate(t.trial_id, imo_pass=t.imo_pass, imo_margin_deg=t.imo_margin_deg,
                              gap_deg=_gap_final(gap_report, t.trial_id) if gap_report is not None else None,
                              warnings=tuple(t.warnings)) for t in job.trials if t.trial_id in frames])
    for trial in job.trials:
        trial_id = trial.trial_id
        if trial_id not in frames or trial_id not in chosen:
            continue
        gap_large = bool(gap_report is not None and _gap_large(gap_report, trial_id))
        rel = traces.trace_rel_path(vessel.id, trial_id)
        path = storage.join(job.out_dir, rel)
        if not trial.changed and not gap_large and storage.exists(path, job.storage):
            out.traces[trial_id] = rel
            continue
        try:
            from seatrial.report.trace_data import trace_inputs

            kwargs = trace_inputs(vessel, trial_id, frames[trial_id], dets[trial_id], kt[trial_id],
                                  gap_report, trial.trace_flags())
            if storage.is_url(path):  # written locally, then one whole-object PUT
                storage.write_atomic(path, functools.partial(trace_write.write_trace, **kwargs), job.storage)
            else:
                trace_write.write_trace(path, **kwargs)
            out.traces[trial_id] = rel
        except OutputWriteError:  # a full disk fails the run, it is not a trace's warning
            raise
        except Exception as exc:
            out.warnings.append(f"{trial_id}: trace failed: {type(exc).__name__}: {exc}")


def _gap_final(report, trial_id: str) -> float | None:
    """The final model's heading gap of the trial [deg] (its row of the last step), or None."""
    rows = [r for r in getattr(report, "rows", []) if r.get("trial_id") == trial_id]
    if not rows:
        return None
    return max(rows, key=lambda r: r.get("step") or 0).get("gap_after_deg")


def _gap_large(report, trial_id: str, threshold_deg: float = 1.0) -> bool:
    """Whether the final model (the trial's row of the last step) leaves more than
    ``threshold_deg`` [deg] of heading unexplained (``gap_after_deg``): such a trial is always
    traced. Not the base model's row (step 0): its gap is what the named effects explain
    (a neutral rudder angle of 0.3 deg leaves 6-8 deg), it flagged every fitted trial."""
    rows = [r for r in getattr(report, "rows", []) if r.get("trial_id") == trial_id]
    if not rows:
        return False
    last = max(rows, key=lambda r: r.get("step") or 0)
    return (last.get("gap_after_deg") or 0) > threshold_deg
