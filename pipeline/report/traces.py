"""Rerun traces: one ``.rrd`` per trial for visual spot-checks (issue #4 item 5).

``write_trace`` logs a trial's canonical frame, each model's simulated heading,
the residuals, execute/overshoot markers, trigger lines, a text log of events
and a markdown document of trial/vessel properties and K/T estimates.
``write_blueprint`` writes their layout once, ``OUT/traces/seatrial.rbl``
(not embedded per file: rerun 0.41 then never frees the recording), and
``open_viewer`` opens a trace with it. ``read_trace`` reads a file back with ``rerun.chunk.RrdReader``
(tests and users). ``should_trace`` implements ``--traces none|flagged|all``,
``trace_path`` the layout ``OUT/traces/<vessel_id>/<trial_id>.rrd`` and
``open_viewer`` spawns the viewer.

Entity paths (all on the timeline ``time`` = the frame's ``t`` [s]; series that
come from the frame also on ``utc`` when ``timestamp`` is complete). Only the measured
heading and rudder have a row per frame sample; the curves (models, residuals, yaw rate,
speed, heading deviation, the track) have the frame's first sample of each second and its
last (``CURVE_HZ``, ``curve_rows``): a 15-min 10 Hz trace is 0.9 MB instead of 3.7 MB.

=========================  ===============================================
``heading/measured``       heading_deg [deg], one row per frame sample
``heading/<model>``        simulated heading [deg] of each simulation (at most 1 Hz)
``heading/trigger_plus``   psi0 + trigger [deg] (2 rows: first, last t)
``heading/trigger_minus``  psi0 - trigger [deg]
``heading/overshoot``      markers at each heading extreme (t_max_s or detect's t_extreme_s)
``rudder/measured``        rudder_deg [deg], + = bow to starboard
``rudder/execute``         markers at each period's t_execute_s (measured rudder)
``yaw_rate/measured``      yaw_rate_deg_s [deg/s]
``speed/measured``         speed_mps [m/s] (only when any value is finite)
``residual/<model>``       heading_deg - simulated [deg]
``zigzag/heading_dev``     heading deviation psi - psi0 [deg] (psi0 of the detection); the
                           layout's zigzag view shows it with ``rudder/measured`` (the classic
                           zigzag plot; the rudder is not logged twice)
``zigzag/trigger_plus``    +trigger [deg] (``trigger_minus``: -trigger), 2 rows each
``zigzag/imo_first_plus``  +(trigger + first overshoot limit) [deg], MSC.137(76) §5.3.3
``zigzag/imo_first_minus`` -(trigger + first limit); ``imo_second_plus/minus`` likewise
``map/track``              rr.GeoLineStrings of the logged lat/lon [deg], static
``map/position``           rr.GeoPoints, the first position of each second [deg]
``events``                 rr.TextLog (text, level); the IMO verdict is the last row
``properties``             rr.TextDocument (markdown), static
=========================  ===============================================

The ``zigzag/*`` entities need a detection with psi0 (limit lines: a zigzag with an
``imo`` mapping); the ``map/*`` entities need finite ``lat_deg``/``lon_deg`` (absent
otherwise).

rerun is imported inside the functions (``import rerun`` costs about 0.35 s).
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import subprocess
import sys
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from seatrial.atomic import atomic_write
from seatrial.names import id_component
from seatrial.physics.imo import zigzag_label
from seatrial.rows import number_or_none

APPLICATION_ID = "seatrial"
TIMELINE = "time"
UTC_TIMELINE = "utc"
# `--traces` of `seatrial run` / `seatrial gaps` (``should_trace``): no trace, traces of the
# flagged trials only, a trace of every trial.
TRACE_NONE, TRACE_FLAGGED, TRACE_ALL = "none", "flagged", "all"
TRACE_POLICIES = (TRACE_NONE, TRACE_FLAGGED, TRACE_ALL)
DEFAULT_TRACE_POLICY = TRACE_FLAGGED

# uuid5 namespace of trace recording ids: the same trial always gets the same id,
# so the viewer treats a re-run trace as the same recording.
_RECORDING_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "https://seatrial/traces")

_MEASURED_COLOR = (230, 230, 230)
_METHOD_COLORS = ((255, 159, 28), (66, 135, 245), (46, 204, 113))  # in the order of identify.METHODS
_GAP_COLORS = {"gap_base": (186, 104, 200), "gap_extended": (239, 83, 80)}
_FALLBACK_COLORS = ((0, 188, 212), (255, 235, 59), (141, 110, 99), (158, 158, 158), (233, 30, 99))
_TRIGGER_COLOR = (120, 120, 120)
_DEVIATION_COLOR = (66, 135, 245)
#: at most this many map positions per second (the track's line string has the same points)
MAP_POSITIONS_HZ = 1.0
#: at most this many rows per second of the series a spot-check reads as curves (the models and
#: their residuals, yaw rate, speed, the zigzag's heading deviation): the model-gap fit's own grid
#: (seatrial.gaps.FIT_DT_S = 1 s). heading/measured and rudder/measured keep every logged sample.
#: A 15-min 10 Hz trace with five models: 3.7 MB -> 1.2 MB (every row carries a 16-byte row id
#: and two 8-byte times besides its float64: rerun 0.41 Scalars are float64, no float32).
CURVE_HZ = 1.0
_LEVELS = {"critical": "CRITICAL", "error": "ERROR", "warn": "WARN", "warning": "WARN",
           "info": "INFO", "debug": "DEBUG", "trace": "TRACE"}


class ViewerUnavailableError(RuntimeError):
    """The rerun viewer cannot be started here (no display, no binary)."""


# --------------------------------------------------------------------------- paths and policy

def trace_path(out_dir: str | os.PathLike, vessel_id: str, trial_id: str) -> Path:
    """``out_dir/traces/<vessel_id>/<trial_id>.rrd`` (the trial id encoded as one short path
    component by ``names.id_component``: ``/`` -> ``%2F``, a very long id cut and hashed)."""
    return Path(out_dir) / "traces" / str(vessel_id) / id_component(trial_id, suffix=".rrd")


def recording_id(vessel_id: str, trial_id: str) -> str:
    """Deterministic rerun recording id of a trial: uuid5 of ``<vessel_id>/<trial_id>`` (two
    vessels' trials of the same name are two recordings, the viewer never merges them)."""
    return str(uuid.uuid5(_RECORDING_NAMESPACE, f"{vessel_id}\0{trial_id}"))


def should_trace(policy: str, *, imo_pass: bool | None, gap_large: bool | None,
                 warnings: Iterable[str] | int | bool | None) -> bool:
    """Whether to write a trace under ``--traces none|flagged|all``.

    ``flagged``: the trial failed an IMO check (``imo_pass is False``; ``None``
    = not assessed, not a failure), has a large model gap, or any warning.
    ``warnings`` is a list of messages or a count/flag.
    """
    if policy not in TRACE_POLICIES:
        raise ValueError(f"Parameter `policy`: must be one of {', '.join(TRACE_POLICIES)}, got {policy!r}")
    if policy == TRACE_NONE:
        return False
    if policy == TRACE_ALL:
        return True
    if isinstance(warnings, (bool, int)) or warnings is None:
        has_warnings = bool(warnings)
    else:
        has_warnings = any(True for _ in warnings)
    return imo_pass is False or bool(gap_large) or has_warnings


# --------------------------------------------------------------------------- writing

def write_trace(path: str | os.PathLike, *, vessel, trial_id: str, frame, detection=None,
                kt_rows: Iterable[Mapping[str, Any]] = (),
                simulations: Mapping[str, Any] | None = None,
                events: Iterable[tuple] = (), gap: Mapping[str, Any] | None = None,
                properties: Mapping[str, Any] | None = None, utc_timeline: bool = True,
                imo: Mapping[str, Any] | None = None) -> Path:
    """Write one trial's rerun trace to ``path`` (atomically) and return ``path``.

    Parameters
    ----------
    path : destination ``.rrd``; parent folders are created. The file is written
        under a hidden temporary name in the same folder and renamed once the
        recording is closed, so a partial file never has the final name.
    vessel : seatrial.vessel.Vessel
    trial_id : str
    frame : pandas.DataFrame, canonical columns (``t`` [s] and ``heading_deg``
        required; ``rudder_deg``, ``yaw_rate_deg_s``, ``speed_mps``, ``timestamp``
        logged when present)
    detection : Detection or None (rejected / other records)
    kt_rows : kt_estimates rows (method, K [1/s], T [s], delta_r [deg], status, reason)
    simulations : {model name: simulated heading [deg], same length as frame}
    events : (t [s], level, text) tuples; level like "info", "warn", "error";
        t None/NaN puts the event at the first sample
    gap : model-gap information for this trial (shown in the properties document)
    properties : trial and vessel properties (shown in the properties document)
    utc_timeline : also log every row on the ``utc`` timeline (wall-clock time from
        ``timestamp``); about +27 % file size for a frame-length series
    imo : the trial's IMO MSC.137(76) check, keys of a ``zigzag_characteristics`` row:
        ``trigger_nominal_deg``, ``rudder_nominal_deg``, ``imo_first_limit_deg``,
        ``imo_second_limit_deg``, ``imo_first_overshoot_deg``, ``imo_second_overshoot_deg``,
        ``imo_pass``, ``imo_reason``, ``l_over_v_s`` [deg, s]. Draws the limit lines
        ±(trigger + limit) in the ``zigzag`` view and logs the verdict (``imo_verdict_text``)
        as the last event. None: no limit lines, no verdict.

    Raises
    ------
    ValueError naming the parameter, for a frame without ``t``/``heading_deg`` or a
    simulation whose length differs from the frame's.
    """
    import rerun as rr

    path = Path(path)
    t, heading = _frame_series(frame)
    n = t.size
    sims = {}
    for name, values in (simulations or {}).items():
        arr = np.asarray(values, dtype=float)
        if arr.shape != (n,):
            raise ValueError(f"Parameter `simulations`: {name!r} has shape {arr.shape}, "
                             f"the frame has {n} samples")
        sims[str(name)] = arr
    kt_rows = [dict(r) for r in kt_rows]
    events = sorted(((_event_time(e[0], t), _level(e[1]), str(e[2])) for e in events),
                    key=lambda e: e[0])
    if imo is not None:
        level, text = imo_verdict_text(imo)
        events.append((max([float(t[-1])] + [e[0] for e in events]) if t.size else 0.0, level, text))

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(getattr(vessel, "id", "?"), trial_id))

    def record(tmp: Path, rec=rec) -> None:  # rec bound here, so `del` below drops every reference
        try:
            has_speed = "speed_mps" in frame and bool(np.isfinite(_col(frame, "speed_mps")).any())
            # no embedded blueprint: in rerun 0.41 a blueprint sent with a recording keeps the
            # whole recording alive (about 2.3 MB per 15-min 10 Hz trace never freed in a
            # long-lived worker, measured); the layout lives in one BLUEPRINT_NAME file instead
            rec.save(tmp)
            rec.send_recording_name(f"{getattr(vessel, 'id', '?')} / {trial_id}")
            utc = _utc_ns(frame) if utc_timeline else None
            if utc is not None and n:
                rec.send_recording_start_time_nanos(int(utc[0]))
            _log_frame(rec, rr, frame, t, heading, utc, sims, has_speed)
            _log_detection(rec, rr, frame, t, heading, utc, detection)
            _log_zigzag(rec, rr, frame, t, heading, utc, detection, imo)
            _log_map(rec, rr, frame, t, utc)
            _log_events(rec, rr, t, utc, events)
            rec.log("properties",
                    rr.TextDocument(_properties_markdown(vessel, trial_id, frame, detection, kt_rows,
                                                         sims, gap, properties),
                                    media_type=rr.MediaType.MARKDOWN),
                    static=True)
            rec.flush()
        finally:
            rec.disconnect()  # closes the file sink (the file is complete) before the rename or removal

    try:
        atomic_write(path, record)
    finally:
        del rec, record
        _cleanup_recordings()
    return path


def _cleanup_recordings() -> None:
    """Free the native threads of dropped recordings.

    rerun keeps a dropped Python RecordingStream's batcher and stream threads
    alive until an explicit sweep (rerun issue #2116; ``rr.init`` does the same
    sweep). Without it a worker keeps 4 idle threads per trace written. (A
    blueprint sent with the recording would keep 2 more threads and the whole
    recording's data alive: hence the separate ``seatrial.rbl``.)
    """
    try:
        import rerun_bindings
    except ImportError:  # pragma: no cover - rerun-sdk always ships it
        return
    cleanup = getattr(rerun_bindings, "flush_and_cleanup_orphaned_recordings", None)
    if cleanup is not None:
        cleanup()


def _col(frame, name: str) -> np.ndarray:
    return np.asarray(frame[name], dtype=float)


def _frame_series(frame) -> tuple[np.ndarray, np.ndarray]:
    for name in ("t", "heading_deg"):
        if name not in frame:
            raise ValueError(f"Parameter `frame`: missing canonical column {name!r}")
    t = _col(frame, "t")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("Parameter `frame`: column 't' must be strictly increasing")
    return t, _col(frame, "heading_deg")


def _utc_ns(frame) -> np.ndarray | None:
    """UTC instants [ns since epoch] of the frame, or None if absent or incomplete."""
    if "timestamp" not in frame:
        return None
    import pandas as pd

    ts = pd.to_datetime(frame["timestamp"], utc=True)
    if ts.isna().any():
        return None
    return ts.dt.tz_convert(None).to_numpy(dtype="datetime64[ns]").astype(np.int64)


def _interp_utc(utc: np.ndarray | None, t: np.ndarray, ts: np.ndarray) -> np.ndarray | None:
    if utc is None or t.size == 0:
        return None
    if t.size == 1:
        return (utc[0] + np.round((ts - t[0]) * 1e9)).astype(np.int64)
    # instants of events/markers: linear in t (extrapolated with the mean rate)
    rate = (utc[-1] - utc[0]) / (t[-1] - t[0])
    inside = np.interp(ts, t, utc.astype(float))
    out = np.where(ts < t[0], utc[0] + (ts - t[0]) * rate,
                   np.where(ts > t[-1], utc[-1] + (ts - t[-1]) * rate, inside))
    return np.round(out).astype(np.int64)


def _indexes(rr, ts: np.ndarray, utc_ns: np.ndarray | None) -> list:
    idx = [rr.TimeColumn(TIMELINE, duration=ts)]
    if utc_ns is not None:
        idx.append(rr.TimeColumn(UTC_TIMELINE, timestamp=utc_ns.astype("datetime64[ns]")))
    return idx


def _send_series(rec, rr, entity: str, ts, values, utc_ns, *, name: str, color, width: float = 1.5):
    rec.log(entity, rr.SeriesLines(names=name, colors=[color], widths=width), static=True)
    if len(ts):
        rec.send_columns(entity, indexes=_indexes(rr, ts, utc_ns),
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _send_markers(rec, rr, entity: str, ts, values, utc_ns, *, name: str, color, marker: str):
    rec.log(entity, rr.SeriesPoints(names=name, colors=[color], markers=marker, marker_sizes=5.0),
            static=True)
    rec.send_columns(entity, indexes=_indexes(rr, ts, utc_ns),
                     columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _model_color(name: str, i: int):
    from seatrial.identify import METHODS  # here, not at the top: identify loads scipy

    colors = {**dict(zip(METHODS, _METHOD_COLORS)), **_GAP_COLORS}
    return colors.get(name, _FALLBACK_COLORS[i % len(_FALLBACK_COLORS)])


def curve_rows(t: np.ndarray, hz: float = CURVE_HZ) -> np.ndarray:
    """Indices of the rows logged for a curve series: the first sample of each 1/hz [s] window
    from t[0] and the last sample (every sample of a log at or below hz)."""
    if t.size == 0:
        return np.zeros(0, dtype=int)
    _, first = np.unique(np.floor((t - t[0]) * hz), return_index=True)
    return first if first[-1] == t.size - 1 else np.append(first, t.size - 1)


def _log_frame(rec, rr, frame, t, heading, utc, sims, has_speed):
    _send_series(rec, rr, "heading/measured", t, heading, utc, name="measured",
                 color=_MEASURED_COLOR, width=2.0)
    k = curve_rows(t)
    tk, uk = t[k], None if utc is None else utc[k]
    for i, (name, sim) in enumerate(sims.items()):
        color = _model_color(name, i)
        _send_series(rec, rr, f"heading/{name}", tk, sim[k], uk, name=name, color=color)
        _send_series(rec, rr, f"residual/{name}", tk, heading[k] - sim[k], uk,
                     name=f"measured − {name}", color=color)
    if "rudder_deg" in frame:
        _send_series(rec, rr, "rudder/measured", t, _col(frame, "rudder_deg"), utc,
                     name="rudder", color=_MEASURED_COLOR)
    if "yaw_rate_deg_s" in frame:
        _send_series(rec, rr, "yaw_rate/measured", tk, _col(frame, "yaw_rate_deg_s")[k], uk,
                     name="yaw rate", color=_MEASURED_COLOR)
    if has_speed:
        _send_series(rec, rr, "speed/measured", tk, _col(frame, "speed_mps")[k], uk,
                     name="speed", color=_MEASURED_COLOR)


_finite = number_or_none  # a trace field: a finite float or None (seatrial.rows)


def _log_detection(rec, rr, frame, t, heading, utc, detection):
    if detection is None or t.size == 0:
        return
    psi0 = _finite(getattr(detection, "psi0_deg", None))
    trig = _finite(getattr(detection, "trigger_nominal_deg", None))
    if psi0 is not None and trig is not None:
        ends = np.array([t[0], t[-1]])
        ends_utc = None if utc is None else utc[[0, -1]]
        for entity, sign, label in (("heading/trigger_plus", 1, "+"), ("heading/trigger_minus", -1, "−")):
            rec.log(entity, rr.SeriesLines(names=f"ψ0 {label} {trig:g}°", colors=[_TRIGGER_COLOR], widths=1.0),
                    static=True)
            rec.send_columns(entity, indexes=_indexes(rr, ends, ends_utc),
                             columns=rr.Scalars.columns(scalars=np.full(2, psi0 + sign * trig)))
    periods = list(getattr(detection, "periods", None) or [])
    t_exec = np.array([v for p in periods if (v := _finite(p.get("t_execute_s"))) is not None])
    if t_exec.size and "rudder_deg" in frame:
        t_exec.sort()
        _send_markers(rec, rr, "rudder/execute", t_exec, np.interp(t_exec, t, _col(frame, "rudder_deg")),
                      _interp_utc(utc, t, t_exec), name="execute", color=(255, 64, 129), marker="diamond")
    t_max = np.array([v for p in periods if (v := _finite(p.get("t_max_s", p.get("t_extreme_s")))) is not None])
    if t_max.size:
        t_max.sort()
        _send_markers(rec, rr, "heading/overshoot", t_max, np.interp(t_max, t, heading),
                      _interp_utc(utc, t, t_max), name="overshoot", color=(255, 64, 129), marker="up")


def imo_limit_lines(imo: Mapping[str, Any]) -> dict[str, float]:
    """Heading-deviation levels [deg] of the IMO limits: ``{name: ±(trigger + limit)}``.

    MSC.137(76) §5.3.3 limits the overshoot angle, the heading deviation beyond the
    trigger at each extreme; the deviation |psi - psi0| may therefore reach trigger +
    limit. Only the limits the standard sets for the trial's rudder/trigger are returned.
    """
    trig = _finite(imo.get("trigger_nominal_deg"))
    out: dict[str, float] = {}
    if trig is None:
        return out
    for key, name in (("imo_first_limit_deg", "imo_first"), ("imo_second_limit_deg", "imo_second")):
        lim = _finite(imo.get(key))
        if lim is not None:
            out[f"{name}_plus"] = trig + lim
            out[f"{name}_minus"] = -(trig + lim)
    return out


def imo_verdict_text(imo: Mapping[str, Any]) -> tuple[str, str]:
    """(level, text) of the IMO verdict event: pass/fail with each overshoot, its limit and
    the margin = limit - overshoot [deg] (negative = exceeded). Level INFO for a pass,
    WARN for a failure or a check that could not be made."""
    rud, trig = _finite(imo.get("rudder_nominal_deg")), _finite(imo.get("trigger_nominal_deg"))
    name = zigzag_label(rud, trig) or "zigzag"
    passed = imo.get("imo_pass")
    parts = []
    for label, ov_key, lim_key in (("first", "imo_first_overshoot_deg", "imo_first_limit_deg"),
                                   ("second", "imo_second_overshoot_deg", "imo_second_limit_deg")):
        ov, lim = _finite(imo.get(ov_key)), _finite(imo.get(lim_key))
        if lim is None:
            continue
        if ov is None:
            parts.append(f"{label} overshoot not measured (limit {lim:.2f}°)")
        else:
            parts.append(f"{label} overshoot {ov:.2f}° {'<=' if ov <= lim else '>'} {lim:.2f}° "
                         f"(margin {lim - ov:+.2f}°)")
    lv = _finite(imo.get("l_over_v_s"))
    head = f"IMO MSC.137(76) {name} zigzag" + (f", L/V {lv:.2f} s" if lv is not None else "")
    word = {True: "PASS", False: "FAIL"}.get(passed if isinstance(passed, bool) else None, "NOT ASSESSED")
    text = f"{head}: {word}"
    if parts:
        text += ": " + "; ".join(parts)
    reason = imo.get("imo_reason")
    if word == "NOT ASSESSED" and reason:
        text += f" ({reason})"
    return ("INFO" if passed is True else "WARN"), text


def _log_zigzag(rec, rr, frame, t, heading, utc, detection, imo):
    """The classic zigzag plot: heading deviation psi - psi0 and rudder in one view, with
    the trigger lines and the IMO limit lines (entity table in the module docstring)."""
    psi0 = _finite(getattr(detection, "psi0_deg", None)) if detection is not None else None
    if psi0 is None or t.size == 0:
        return
    # the rudder is not logged twice: the layout's zigzag view also shows /rudder/measured
    k = curve_rows(t)
    _send_series(rec, rr, "zigzag/heading_dev", t[k], heading[k] - psi0, None if utc is None else utc[k],
                 name="ψ − ψ0 [deg]", color=_DEVIATION_COLOR, width=2.0)
    ends = np.array([t[0], t[-1]])
    ends_utc = None if utc is None else utc[[0, -1]]
    levels: dict[str, tuple[float, str, tuple]] = {}
    trig = _finite(getattr(detection, "trigger_nominal_deg", None))
    if trig is not None:
        levels["trigger_plus"] = (trig, f"+trigger {trig:g}°", _TRIGGER_COLOR)
        levels["trigger_minus"] = (-trig, f"−trigger {trig:g}°", _TRIGGER_COLOR)
    for name, value in (imo_limit_lines(imo) if imo is not None else {}).items():
        which = "1st" if name.startswith("imo_first") else "2nd"
        levels[name] = (value, f"IMO {which} overshoot limit {value:+.2f}°",
                        (239, 83, 80) if which == "1st" else (255, 159, 28))
    for name, (value, label, color) in levels.items():
        entity = f"zigzag/{name}"
        rec.log(entity, rr.SeriesLines(names=label, colors=[color], widths=1.0), static=True)
        rec.send_columns(entity, indexes=_indexes(rr, ends, ends_utc),
                         columns=rr.Scalars.columns(scalars=np.full(2, value)))


def _log_map(rec, rr, frame, t, utc):
    """The track from the logged lat/lon (only the samples where both are finite)."""
    if "lat_deg" not in frame or "lon_deg" not in frame or t.size == 0:
        return
    lat, lon = _col(frame, "lat_deg"), _col(frame, "lon_deg")
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not ok.any():
        return
    lat_lon = np.column_stack([lat[ok], lon[ok]])
    # the track through the first position of each 1/MAP_POSITIONS_HZ s and the last one (a ship
    # covers some metres per second: finer points draw the same line on a map)
    rec.log("map/track", rr.GeoLineStrings(lat_lon=[lat_lon[curve_rows(t[ok], MAP_POSITIONS_HZ)]],
                                           radii=rr.Radius.ui_points(2.0), colors=[_DEVIATION_COLOR]),
            static=True)
    rec.log("map/position", rr.GeoPoints.from_fields(radii=rr.Radius.ui_points(6.0),
                                                     colors=[(255, 64, 129)]), static=True)
    # the ship at the time cursor: the first logged position of each 1/MAP_POSITIONS_HZ s
    t_ok = t[ok]
    _, first = np.unique(np.floor((t_ok - t_ok[0]) * MAP_POSITIONS_HZ), return_index=True)
    idx = np.flatnonzero(ok)[first]
    rec.send_columns("map/position", indexes=_indexes(rr, t[idx], None if utc is None else utc[idx]),
                     columns=rr.GeoPoints.columns(positions=lat_lon[first]))


def _event_time(t_s, t: np.ndarray) -> float:
    v = _finite(t_s)
    if v is None:
        return float(t[0]) if t.size else 0.0
    return v


def _level(level) -> str:
    s = str(level or "info").strip()
    return _LEVELS.get(s.lower(), s.upper())


def _log_events(rec, rr, t, utc, events):
    if not events:
        return
    ts = np.array([e[0] for e in events], dtype=float)
    rec.send_columns("events", indexes=_indexes(rr, ts, _interp_utc(utc, t, ts)),
                     columns=rr.TextLog.columns(text=[e[2] for e in events],
                                                level=[e[1] for e in events]))


# --------------------------------------------------------------------------- properties document

def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.6g}"
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        parts = {k: x for k, x in dataclasses.asdict(v).items() if x is not None}
        return ", ".join(f"{k}={_fmt(x)}" for k, x in parts.items()) or "—"
    return str(v).replace("|", "\\|").replace("\n", " ")


def _kv_table(items: Iterable[tuple[str, Any]]) -> list[str]:
    lines = ["| key | value |", "| --- | --- |"]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in items]
    return lines


def _rows_table(rows: list[Mapping[str, Any]], columns: list[str]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in columns) + " |" for r in rows]
    return lines


def _properties_markdown(vessel, trial_id, frame, detection, kt_rows, sims, gap, properties) -> str:
    md = [f"# Trial {trial_id}", ""]
    vessel_items = ([(f.name, getattr(vessel, f.name)) for f in dataclasses.fields(vessel)]
                    if dataclasses.is_dataclass(vessel) else list(vars(vessel).items()))
    md += ["## Trial", ""]
    t = _col(frame, "t")
    trial_items = [("trial_id", trial_id), ("samples", int(t.size)),
                   ("duration_s", float(t[-1] - t[0]) if t.size else None)]
    if "timestamp" in frame and len(frame):
        trial_items.append(("start_utc", frame["timestamp"].iloc[0]))
    trial_items += list((properties or {}).items())
    md += _kv_table(trial_items) + [""]
    md += ["## Vessel", ""]
    md += _kv_table((k, v) for k, v in vessel_items if _fmt(v) not in ("—", "", "{}")) + [""]
    if detection is not None:
        md += ["## Detection", ""]
        label = zigzag_label(getattr(detection, "rudder_nominal_deg", None),
                             getattr(detection, "trigger_nominal_deg", None))
        md += _kv_table([("kind", getattr(detection, "kind", None)), ("zigzag", label)]
                        + [(k, getattr(detection, k, None)) for k in
                           ("rudder_nominal_deg", "trigger_nominal_deg", "trigger_measured_deg", "first_side",
                            "psi0_deg")]) + [""]
        periods = list(getattr(detection, "periods", None) or [])
        if periods:
            cols = [c for c in ("reversal", "t_execute_s", "t_trigger_s", "t_max_s", "t_extreme_s", "y_max_deg",
                                "overshoot_deg") if any(c in p for p in periods)]
            md += ["### Periods", ""] + _rows_table(periods, cols) + [""]
        warns = list(getattr(detection, "warnings", None) or [])
        if warns:
            md += ["### Warnings", ""] + [f"- {_fmt(w)}" for w in warns] + [""]
    if kt_rows:
        cols = ["method", "K", "T", "delta_r", "status"]
        if any(r.get("reason") for r in kt_rows):
            cols.append("reason")
        md += ["## K / T estimates", ""] + _rows_table(kt_rows, cols) + [""]
    if sims:
        heading = _col(frame, "heading_deg")
        rows = []
        for name, sim in sims.items():
            res = heading - sim
            ok = np.isfinite(res)
            rows.append({"model": name,
                         "rms_residual_deg": float(np.sqrt(np.mean(res[ok] ** 2))) if ok.any() else None,
                         "max_abs_residual_deg": float(np.max(np.abs(res[ok]))) if ok.any() else None})
        md += ["## Simulations", ""] + _rows_table(rows, ["model", "rms_residual_deg",
                                                          "max_abs_residual_deg"]) + [""]
    if gap:
        md += ["## Model gap", ""] + _kv_table(gap.items()) + [""]
    return "\n".join(md)


# --------------------------------------------------------------------------- blueprint

BLUEPRINT_NAME = "seatrial.rbl"


def write_blueprint(traces_dir: str | os.PathLike) -> Path:
    """Write the traces' layout (``traces_dir/seatrial.rbl``) atomically; returns its path.

    The viewer applies it to every seatrial trace it opens with it
    (``rerun TRACE.rrd traces/seatrial.rbl``; ``seatrial show`` does this).
    """
    import rerun as rr  # noqa: F401 - the blueprint module needs the SDK loaded

    traces_dir = Path(traces_dir)
    traces_dir.mkdir(parents=True, exist_ok=True)
    path = traces_dir / BLUEPRINT_NAME
    return atomic_write(path, lambda tmp: _blueprint(has_speed=True).save(APPLICATION_ID, str(tmp)))


#: the classic zigzag plot: heading deviation and its lines, with the measured rudder
ZIGZAG_VIEW_CONTENTS = ["$origin/**", "/rudder/measured"]


def _blueprint(*, has_speed: bool):
    import rerun.blueprint as rrb

    plots = [
        rrb.TimeSeriesView(origin="/zigzag", contents=ZIGZAG_VIEW_CONTENTS,
                           name="Zigzag: ψ − ψ0 and rudder [deg], trigger and IMO limits"),
        rrb.TimeSeriesView(origin="/heading", name="Heading [deg]: measured, models, trigger lines"),
        rrb.TimeSeriesView(origin="/rudder", name="Rudder [deg] with executes"),
        rrb.TimeSeriesView(origin="/yaw_rate", name="Yaw rate [deg/s]"),
        rrb.TimeSeriesView(origin="/residual", name="Residual measured − model [deg]"),
    ]
    shares = [3.0, 3.0, 2.0, 2.0, 2.0]
    if has_speed:
        plots.append(rrb.TimeSeriesView(origin="/speed", name="Speed [m/s]"))
        shares.append(1.0)
    texts = rrb.Horizontal(rrb.TextLogView(origin="/events", name="Events (last: IMO verdict)"),
                           rrb.TextDocumentView(origin="/properties", name="Properties"),
                           rrb.MapView(origin="/map", name="Track (logged lat/lon)"),
                           column_shares=[1.0, 1.0, 1.0])
    return rrb.Blueprint(rrb.Vertical(*plots, texts, row_shares=shares + [2.0]),
                         collapse_panels=False)


# --------------------------------------------------------------------------- reading

def read_trace(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Read a trace back: ``{entity path (no leading '/'): entry}``.

    Each entry may hold:
      ``time``   : ndarray [s] on the ``time`` timeline (sorted)
      ``utc``    : ndarray datetime64[ns], when that timeline exists
      ``values`` : ndarray float, the Scalars (one per row; NaN where a row is empty)
      ``text``   : list[str] (TextLog rows, or the TextDocument)
      ``level``  : list[str] (TextLog levels)
      ``lat_lon`` : ndarray (n, 2) [deg], GeoPoints positions (one per row)
      ``static`` : {component: list of values} of static data (series names, colours,
                   ``GeoLineStrings:line_strings``, ...)
    Entities that start with ``__`` (recording properties) are left out.
    """
    import pyarrow as pa
    from rerun.chunk import RrdReader

    store = RrdReader(str(path)).store()
    out: dict[str, dict[str, Any]] = {}
    temporal: dict[str, list] = {}
    for chunk in store.stream().to_chunks():
        entity = chunk.entity_path.lstrip("/")
        if entity.startswith("__") or chunk.num_rows == 0:
            continue
        rb = chunk.to_record_batch()
        entry = out.setdefault(entity, {})
        if chunk.is_static:
            static = entry.setdefault("static", {})
            for name in rb.schema.names:
                if name.startswith("rerun.controls"):
                    continue
                static[name] = rb.column(name).to_pylist()[-1]
            if "TextDocument:text" in static and "text" not in entry:
                entry["text"] = list(static["TextDocument:text"] or [])
            continue
        temporal.setdefault(entity, []).append(rb)

    for entity, batches in temporal.items():
        entry = out[entity]
        parts: dict[str, list] = {}
        for rb in batches:
            names = rb.schema.names
            if TIMELINE not in names:
                continue
            parts.setdefault("time", []).append(
                rb.column(TIMELINE).cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9)
            if UTC_TIMELINE in names:
                parts.setdefault("utc", []).append(
                    rb.column(UTC_TIMELINE).cast(pa.int64()).to_numpy(zero_copy_only=False)
                    .astype("datetime64[ns]"))
            if "Scalars:scalars" in names:
                parts.setdefault("values", []).append(_first_of_lists(rb.column("Scalars:scalars")))
            if "GeoPoints:positions" in names:
                parts.setdefault("lat_lon", []).append(
                    np.array([(row[0] if row else (np.nan, np.nan))
                              for row in rb.column("GeoPoints:positions").to_pylist()], dtype=float))
            if "TextLog:text" in names:
                parts.setdefault("text", []).append(np.array(_first_str(rb.column("TextLog:text")), dtype=object))
                lv = (_first_str(rb.column("TextLog:level")) if "TextLog:level" in names
                      else [None] * rb.num_rows)
                parts.setdefault("level", []).append(np.array(lv, dtype=object))
        if "time" not in parts:
            continue
        time = np.concatenate(parts["time"])
        order = np.argsort(time, kind="stable")
        entry["time"] = time[order]
        for key in ("utc", "values", "lat_lon"):
            if key in parts and sum(map(len, parts[key])) == time.size:
                entry[key] = np.concatenate(parts[key])[order]
        for key in ("text", "level"):
            if key in parts:
                entry[key] = list(np.concatenate(parts[key])[order])
    return out


def _first_of_lists(col) -> np.ndarray:
    """First element of each list row as float (NaN for null/empty rows)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks()
    lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
    if col.null_count == 0 and np.all(lengths == 1):
        return np.asarray(pc.list_flatten(col).to_numpy(zero_copy_only=False), dtype=float)
    return np.array([(row[0] if row else np.nan) for row in col.to_pylist()], dtype=float)


def _first_str(col) -> list:
    return [(row[0] if row else None) for row in col.to_pylist()]


# --------------------------------------------------------------------------- viewer

def viewer_command(path: str | os.PathLike, blueprint: str | os.PathLike | None = None) -> list[str]:
    """Command line that opens ``path`` (and the layout ``blueprint``, a .rbl) in the rerun
    viewer of the installed rerun-sdk."""
    exe = Path(sys.executable).with_name("rerun.exe" if os.name == "nt" else "rerun")
    if exe.exists():
        cmd = [str(exe)]
    elif (found := shutil.which("rerun")) is not None:
        cmd = [found]
    else:
        cmd = [sys.executable, "-m", "rerun_cli"]
    return cmd + [str(Path(path))] + ([str(Path(blueprint))] if blueprint else [])


def blueprint_for(path: str | os.PathLike) -> Path:
    """The layout of the trace ``path`` (``OUT/traces/<vessel>/<trial>.rrd`` ->
    ``OUT/traces/seatrial.rbl``), written now when missing (a trace made by ``seatrial
    trace`` before any run wrote one, or a deleted file), so a trace never opens without it."""
    bp = Path(path).parent.parent / BLUEPRINT_NAME
    if not bp.is_file():
        write_blueprint(bp.parent)
    return bp


def viewing_advice(path: str | os.PathLike, blueprint: str | os.PathLike) -> str:
    """How to open a trace elsewhere: the trace AND its layout (without the .rbl the viewer
    guesses a layout: no zigzag view, no IMO lines side by side)."""
    path, blueprint = Path(path).resolve(), Path(blueprint).resolve()
    return (f"Copy both files to a machine with a display and run `rerun {path} {blueprint}` there "
            f"(the .rbl is the layout), or serve the web viewer here: `seatrial show --web ...`.")


def open_viewer(path: str | os.PathLike, *, env: Mapping[str, str] | None = None,
                blueprint: str | os.PathLike | None = None) -> subprocess.Popen:
    """Spawn the rerun viewer on ``path`` with its layout (detached) and return the process.

    ``blueprint`` defaults to ``blueprint_for(path)`` (written when missing). Raises
    FileNotFoundError if the trace does not exist and ViewerUnavailableError when no display
    is available (Linux without DISPLAY / WAYLAND_DISPLAY); its message gives the command
    that opens the trace with its layout elsewhere (``viewing_advice``).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no trace at {path}")
    if blueprint is None:
        blueprint = blueprint_for(path)
    env = dict(os.environ if env is None else env)
    if sys.platform.startswith("linux") and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        raise ViewerUnavailableError(
            f"cannot open the rerun viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset). "
            f"{viewing_advice(path, blueprint)}")
    cmd = viewer_command(path, blueprint)
    try:
        return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                start_new_session=True)
    except OSError as exc:
        raise ViewerUnavailableError(f"cannot start the rerun viewer ({' '.join(cmd)}): {exc}") from exc


# --------------------------------------------------------------------------- web viewer

WEB_HOST = "127.0.0.1"


def free_port(host: str = WEB_HOST) -> int:
    """A TCP port free on ``host`` now (the OS's choice for port 0)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def web_viewer_command(path: str | os.PathLike, blueprint: str | os.PathLike | None, *,
                       web_port: int, grpc_port: int, host: str = WEB_HOST) -> list[str]:
    """``rerun --serve-web`` on the trace (and layout): the rerun 0.41 CLI hosts its bundled
    web viewer over HTTP on ``host:web_port`` and serves the recording over gRPC on
    ``host:grpc_port`` (``--bind`` applies to both; no browser is opened, unlike
    ``--web-viewer``)."""
    return viewer_command(path, blueprint) + ["--serve-web", "--bind", host,
                                              "--web-viewer-port", str(web_port), "--port", str(grpc_port)]


def web_viewer_url(web_port: int, grpc_port: int, host: str = WEB_HOST) -> str:
    """The URL of the served web viewer, connected to the recording's gRPC proxy."""
    from urllib.parse import quote

    return f"http://{host}:{web_port}/?url={quote(f'rerun+http://{host}:{grpc_port}/proxy', safe='')}"
