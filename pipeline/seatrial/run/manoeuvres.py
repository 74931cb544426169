"""The manoeuvres of one record as trial rows (issue #21 item 2): which windows of a trial log
become trials, their ids, their frames, and the ``record_stretches`` rows of the file.

A record is split by seatrial.segment into stretches (approach, zigzag, turning, course
keeping, other). Every zigzag and turning circle becomes a trial, and so does every
course-keeping stretch of a record that holds one of them; a record with none is one trial of
the whole record, analysed as before (seatrial.detect decides zigzag or course keeping, the
sidecar's kind first). Ids (ARCHITECTURE.md "Trial identity"): a file with one manoeuvre keeps
its trial id; with several, ``<file id>#<order>-<kind>`` (``day1#2-turning``), order 1-based
in the record. The ledger stays per file (its ``files.trial_id`` is the file's id; each
``trials`` row names it in ``file_trial_id``). A manoeuvre's frame is its window of the record
(from the start of its steady approach, or a few seconds before its first execute, to its
end) with ``t`` from 0 at the window's start (``trials.record_t0_s`` says where that is).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import pandas as pd

import seatrial.segment as segment
from seatrial.common.rows import row_value
from seatrial.vessel import TrialMeta, Vessel

__all__ = ["ID_SEPARATOR", "Unit", "manoeuvre_trial_id", "segment_frame", "sidecar_warning", "stretch_rows",
           "turning_detection", "units_of", "window_frame"]

#: the separator of a manoeuvre's order and kind in its trial id (``day1#2-turning``)
ID_SEPARATOR = "#"


@dataclass(frozen=True)
class Unit:
    """One trial of a record: its id, the segmentation's manoeuvre (times relative to the
    frame; None: the whole record, the rule before segmentation), its frame, and where the
    frame starts / ends in the record [s]."""

    trial_id: str
    manoeuvre: segment.Manoeuvre | None
    frame: pd.DataFrame
    record_t0_s: float
    record_t1_s: float


def manoeuvre_trial_id(file_trial_id: str, manoeuvre: segment.Manoeuvre, n_manoeuvres: int) -> str:
    """The trial id of a manoeuvre: the file's id when it is the record's only one, else
    ``<file id>#<order>-<kind>``."""
    if n_manoeuvres <= 1:
        return file_trial_id
    return f"{file_trial_id}{ID_SEPARATOR}{manoeuvre.order}-{manoeuvre.kind}"


def segment_frame(frame: pd.DataFrame, vessel: Vessel) -> segment.Segmentation:
    """seatrial.segment.segment_record on the finite samples of a canonical frame."""
    t = frame["t"].to_numpy(dtype=float)
    psi = frame["heading_deg"].to_numpy(dtype=float)
    d = frame["rudder_deg"].to_numpy(dtype=float)
    ok = np.isfinite(t) & np.isfinite(psi) & np.isfinite(d)

    def col(name):
        return frame[name].to_numpy(dtype=float)[ok] if name in frame.columns else None

    gap = frame["gap_before"].to_numpy(dtype=bool)[ok] if "gap_before" in frame.columns else None
    return segment.segment_record(t[ok], psi[ok], d[ok], col("yaw_rate_deg_s"), col("speed_mps"), gap,
                                  lpp_m=vessel.lpp_m, nominal_speed_mps=vessel.speed_mps)


def _shifted(m: segment.Manoeuvre, dt: float) -> segment.Manoeuvre:
    """The manoeuvre with its times moved by ``-dt`` [s] (to its window's frame)."""
    def sh(x):
        return None if x is None else float(x) - dt

    app = None if m.approach_s is None else (m.approach_s[0] - dt, m.approach_s[1] - dt)
    return dataclasses.replace(m, t0_s=m.t0_s - dt, t1_s=m.t1_s - dt, t_execute_s=sh(m.t_execute_s), approach_s=app)


def window_frame(frame: pd.DataFrame, t0: float, t1: float) -> pd.DataFrame:
    """The samples with t0 <= t <= t1 [s], ``t`` from 0 at the first of them (the whole frame,
    unchanged, when that is all of it), ``gap_before`` false on the first sample."""
    t = frame["t"].to_numpy(dtype=float)
    i0 = int(np.searchsorted(t, t0, side="left"))
    i1 = int(np.searchsorted(t, t1, side="right"))
    if i0 == 0 and i1 >= len(frame) and (len(frame) == 0 or t[0] == 0.0):
        return frame
    out = frame.iloc[i0:i1].reset_index(drop=True).copy()
    if len(out):
        out["t"] = out["t"] - float(out["t"].iloc[0])
        if "gap_before" in out.columns:
            out.loc[0, "gap_before"] = False
    return out


def units_of(frame: pd.DataFrame, file_trial_id: str, vessel: Vessel, meta: TrialMeta,
             seg: segment.Segmentation) -> list[Unit]:
    """The trials of a record (module docstring). A sidecar kind 'other' keeps the record whole
    (:func:`sidecar_warning` says what the data show); 'course_keeping' yields to a zigzag or
    turning circle the data show, 'zigzag' to a turning circle, each with a warning."""
    t = frame["t"].to_numpy(dtype=float)
    t_end = float(t[-1]) if t.size else 0.0
    mans = list(seg.manoeuvres)
    if not mans or meta.kind == "other":
        return [Unit(file_trial_id, None, frame, 0.0, t_end)]
    out = []
    for m in mans:
        wf = window_frame(frame, m.t0_s, m.t1_s)
        t0 = 0.0 if wf is frame or not len(wf) else float(t[int(np.searchsorted(t, m.t0_s, side="left"))])
        t1 = t0 + (float(wf["t"].iloc[-1]) if len(wf) else 0.0)
        out.append(Unit(manoeuvre_trial_id(file_trial_id, m, len(mans)), _shifted(m, t0), wf, t0, t1))
    return out


def stretch_rows(seg: segment.Segmentation, units: list[Unit], rel_path: str, vessel_id: str,
                 file_trial_id: str) -> list[dict]:
    """The ``record_stretches`` rows of a file: every stretch in record order, with the trial id
    it became part of (None for what is no manoeuvre's)."""
    by_order = {u.manoeuvre.order: u.trial_id for u in units if u.manoeuvre is not None}
    whole = len(units) == 1 and units[0].manoeuvre is None
    rows = []
    for i, s in enumerate(seg.stretches):
        tid = file_trial_id if whole else by_order.get(s.manoeuvre) if s.manoeuvre is not None else None
        rows.append({k: row_value(v) for k, v in {
            "vessel_id": vessel_id, "path": rel_path, "stretch": i + 1, "kind": s.kind,
            "t_start_s": s.t0_s, "t_end_s": s.t1_s, "duration_s": s.t1_s - s.t0_s, "trial_id": tid,
            "note": s.note}.items()})
    return rows


def turning_detection(frame: pd.DataFrame, vessel: Vessel, meta: TrialMeta, manoeuvre: segment.Manoeuvre | None):
    """The entry point of a turning stretch: (its detection, its ``turning_tests`` rows,
    (approach speed, warning) or None).

    The turning helper's stage ``seatrial.turning`` (``turning_detection``, ``turning_rows``,
    ``approach_speed``) computes advance, transfer, tactical diameter and the IMO verdicts when it
    is installed; without it the trial is still kind ``turning`` (never a zigzag or course
    keeping, no K/T, J or gap fit), with its held rudder, side and original heading."""
    turning: ModuleType | None
    try:
        import seatrial.turning as turning  # the turning stage (issue #21 item 3)
    except ImportError:
        turning = None
    if turning is not None:
        det = turning.turning_detection(frame, vessel, meta)
        rows = turning.turning_rows(frame, vessel)
        return det, rows, turning.approach_speed(rows[0] if rows else None, vessel)
    from seatrial.detect import Detection

    level = manoeuvre.plateaus[0] if manoeuvre is not None and manoeuvre.plateaus else math.nan
    t_ex = manoeuvre.t_execute_s if manoeuvre is not None else None
    psi0 = None
    if t_ex is not None:
        t = frame["t"].to_numpy(dtype=float)
        psi0 = float(np.interp(t_ex, t, frame["heading_deg"].to_numpy(dtype=float)))
    warn = [f"turning test ({manoeuvre.note if manoeuvre is not None else 'sidecar kind'}): its advance and "
            f"diameters come from the turning stage (seatrial.turning), not part of this build"]
    det = Detection(kind="turning", rudder_nominal_deg=round(abs(level)) if math.isfinite(level) else None,
                    trigger_nominal_deg=None, first_side=(1 if level > 0 else -1) if math.isfinite(level) else None,
                    psi0_deg=psi0, warnings=warn, manoeuvre=getattr(manoeuvre, "order", None))
    return det, [], None


def sidecar_warning(meta: TrialMeta, seg: segment.Segmentation, units: list[Unit]) -> str | None:
    """The warning of a sidecar kind the segmentation contradicts, or None: 'other' kept with
    zigzags or turning circles in the data; 'course_keeping' or 'zigzag' replaced by what the
    data show (the data win, flagged; 'zigzag' and 'course_keeping' over a zigzag are the
    detection's own flags)."""
    kinds = sorted({m.kind for m in seg.manoeuvres if m.kind in ("zigzag", "turning")})
    if not kinds or meta.kind is None:
        return None
    what = " and ".join(f"{sum(m.kind == k for m in seg.manoeuvres)} {k.replace('_', ' ')} stretch(es)" for k in kinds)
    if meta.kind == "other":
        return f"sidecar kind = 'other' kept (the whole record, no K/T, no J), although the data show {what}"
    if "turning" in kinds and meta.kind in ("course_keeping", "zigzag"):
        # (a zigzag in a record the sidecar calls course keeping is the detection's own flag)
        return (f"sidecar kind = '{meta.kind}' contradicts the data: {what}; analysed as the data show "
                f"({', '.join(u.trial_id for u in units)})")
    return None
