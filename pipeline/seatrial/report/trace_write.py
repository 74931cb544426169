"""Writing one trial's rerun trace: the entities of ``seatrial.report.traces`` (its module
docstring has the entity table) built as Arrow columns and written with one call.

How (issue #14, the CPU of the flagged traces): no ``rerun.RecordingStream``. A recording
stream per trace started a batcher and a file-sink thread, encoded every ``log`` /
``send_columns`` call as its own message and needed a sweep of the dropped streams'
threads (rerun issue #2116). Here the trace is a handful of Arrow record batches, one per
time index that its entities share (every frame sample; the curves' rows; the two ends of
a level line; the markers; the map positions; the events; one static batch), each turned
into its entities' chunks by one ``rerun.chunk.Chunk.from_record_batch`` call, and the
chunks are written by ``rerun.chunk.LazyChunkStream.from_iter(...).write_rrd`` on the
calling thread. The static columns (series names, colours, widths, markers) come from
rerun's own archetypes, converted once per distinct value (``_static_columns``, cached).
The component descriptors, Arrow types and values of every column are those that
``rec.log`` / ``rec.send_columns`` produced (same time conversion as ``rr.TimeColumn``):
``rerun rrd compare --unordered`` finds a trace equal to the stream's (tests/report/test_traces.py,
``python -m bench traces``). Only ``/__properties`` has fewer chunks: the recording's name and
start time (the trial's first UTC instant, else the time of writing), without the stream's
empty chunk and its own wall-clock start time that the trial's overrode.

rerun is imported inside the functions (``import rerun`` costs about 0.35 s).
"""

from __future__ import annotations

import functools
import os
import time
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from seatrial.common.atomic import atomic_write
from seatrial.common.rows import number_or_none
from seatrial.physics.imo import zigzag_label
from seatrial.report.trace_doc import properties_markdown

if TYPE_CHECKING:
    from rerun.components import MarkerShapeLike

__all__ = ["APPLICATION_ID", "CURVE_HZ", "MAP_POSITIONS_HZ", "TIMELINE", "UTC_TIMELINE", "curve_rows",
           "imo_limit_lines", "imo_verdict_text", "recording_id", "write_trace"]

APPLICATION_ID = "seatrial"
TIMELINE = "time"
UTC_TIMELINE = "utc"

# uuid5 namespace of trace recording ids: the same trial always gets the same id,
# so the viewer treats a re-run trace as the same recording.
_RECORDING_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "https://seatrial/traces")

_MEASURED_COLOR = (230, 230, 230)
_METHOD_COLORS = ((255, 159, 28), (66, 135, 245), (46, 204, 113))  # in the order of identify.METHODS
_GAP_COLORS = {"gap_base": (186, 104, 200), "gap_extended": (239, 83, 80)}
_FALLBACK_COLORS = ((0, 188, 212), (255, 235, 59), (141, 110, 99), (158, 158, 158), (233, 30, 99))
_TRIGGER_COLOR = (120, 120, 120)
_DEVIATION_COLOR = (66, 135, 245)
_MARKER_COLOR = (255, 64, 129)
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


def recording_id(vessel_id: str, trial_id: str) -> str:
    """Deterministic rerun recording id of a trial: uuid5 of ``<vessel_id>/<trial_id>`` (two
    vessels' trials of the same name are two recordings, the viewer never merges them)."""
    return str(uuid.uuid5(_RECORDING_NAMESPACE, f"{vessel_id}\0{trial_id}"))


def write_trace(path: str | os.PathLike, *, vessel, trial_id: str, frame, detection=None,
                kt_rows: Iterable[Mapping[str, Any]] = (),
                simulations: Mapping[str, Any] | None = None,
                events: Iterable[tuple] = (), gap: Mapping[str, Any] | None = None,
                properties: Mapping[str, Any] | None = None, utc_timeline: bool = True,
                imo: Mapping[str, Any] | None = None, track: Mapping[str, Any] | None = None) -> Path:
    """Write one trial's rerun trace to ``path`` (atomically) and return ``path``.

    Parameters
    ----------
    path : destination ``.rrd``; parent folders are created. The file is written
        under a hidden temporary name in the same folder and renamed once complete,
        so a partial file never has the final name.
    vessel : seatrial.vessel.Vessel
    trial_id : str
    frame : pandas.DataFrame, canonical columns (``t`` [s] and ``heading_deg``
        required; ``rudder_deg``, ``yaw_rate_deg_s``, ``speed_mps``, ``timestamp``,
        ``lat_deg``/``lon_deg`` logged when present)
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
    track : a turning test's track (seatrial.turning.trace_track): ``x_m``, ``y_m`` [m] (north and
        east, arrays of the frame's length, NaN where unknown) and ``marks``, (label, x [m], y [m])
        tuples (the rudder order, 10, 90 and 180 deg of heading change). Drawn in the ``track``
        view, north up. None: no track entities.

    Raises
    ------
    ValueError naming the parameter, for a frame without ``t``/``heading_deg`` or a
    simulation whose length differs from the frame's.
    """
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
    vessel_id = getattr(vessel, "id", "?")

    def record(tmp: Path) -> None:
        from rerun.chunk import LazyChunkStream

        cols = {c: _col(frame, c) for c in ("rudder_deg", "yaw_rate_deg_s", "speed_mps", "lat_deg", "lon_deg",
                                            "wind_rel_speed_mps", "wind_rel_angle_deg")
                if c in frame}
        utc = _utc_ns(frame) if utc_timeline else None
        out, times = _Batches(), _Times(t, utc)
        # the recording's name and start time (the trial's first UTC instant, else the time of
        # writing, as a RecordingStream's own start time was), one chunk each as rerun's
        # send_recording_name / send_recording_start_time_nanos write them
        out.static("/__properties", _recording_info(name=f"{vessel_id} / {trial_id}"))
        out.static("/__properties", _recording_info(start_time=int(utc[0]) if utc is not None and n
                                                    else time.time_ns()))
        _log_frame(out, times, cols, heading, sims)
        _log_detection(out, times, cols, heading, detection)
        _log_zigzag(out, times, heading, detection, imo)
        _log_map(out, cols, t, utc)
        if track is not None:
            _log_track(out, t, utc, track)
        _log_events(out, t, utc, events)
        out.static("properties", _text_document(properties_markdown(vessel, trial_id, frame, detection, kt_rows,
                                                                    sims, gap, properties, t=t, heading=heading)))
        LazyChunkStream.from_iter(out.chunks()).write_rrd(str(tmp), application_id=APPLICATION_ID,
                                                          recording_id=recording_id(vessel_id, trial_id))

    return atomic_write(path, record)


# --------------------------------------------------------------------------- Arrow columns

class _Batches:
    """The columns of one trace: one record batch per time index (``_Index``) and one of
    static columns; ``chunks()`` makes one rerun chunk per entity of each batch, one
    ``Chunk.from_record_batch`` call per batch."""

    def __init__(self) -> None:
        self._static: list[tuple[str, tuple]] = []
        self._temporal: list[tuple[_Index, str, tuple]] = []

    def static(self, entity: str, columns: tuple) -> None:
        """``columns``: (descriptor, one-row list array) pairs (``_static_columns``)."""
        self._static.append((_entity(entity), columns))

    def send(self, entity: str, index: _Index, columns: tuple) -> None:
        """``columns``: (descriptor, list array with one row per time of ``index``) pairs."""
        self._temporal.append((index, _entity(entity), columns))

    def chunks(self) -> list:
        from rerun.chunk import Chunk

        out = []
        groups: dict[int, tuple[_Index, list]] = {}
        for index, entity, columns in self._temporal:
            groups.setdefault(id(index), (index, []))[1].append((entity, columns))
        for index, members in groups.values():
            for rb in _record_batches(members, index):
                out += Chunk.from_record_batch(rb, index=index.names)
        for rb in _record_batches(self._static, None):
            out += Chunk.from_record_batch(rb, index=None)
        return out


def _record_batches(members: list[tuple[str, tuple]], index: _Index | None) -> list:
    """Record batches of ``members`` ((entity, columns) pairs) with the ``index`` columns (None:
    static). An entity given twice (a simulation named like another entity) starts another
    batch: a batch has one column per entity and component, as each ``send_columns`` call had."""
    import pyarrow as pa

    out: list[tuple[list[pa.Field], list[pa.Array]]] = []
    seen: set[str] = set()
    fields: list[pa.Field] = []
    arrays: list[pa.Array] = []
    for entity, columns in members:
        if entity in seen:
            out.append((fields, arrays))
            seen, fields, arrays = set(), [], []
        seen.add(entity)
        for desc, arr in columns:
            fields.append(_field(entity, desc, arr.type))
            arrays.append(arr)
    out.append((fields, arrays))
    head_fields, head_arrays = (list(index.fields), list(index.arrays)) if index is not None else ([], [])
    return [pa.RecordBatch.from_arrays(head_arrays + a, schema=pa.schema(head_fields + f)) for f, a in out if f]


class _Index:
    """The index columns of one group of rows: ``time`` (duration [ns], converted as
    ``rr.TimeColumn(duration=float seconds)`` does: ``(t * 1e9).astype('timedelta64[ns]')``)
    and, with ``utc_ns``, ``utc`` (timestamp [ns])."""

    def __init__(self, ts: np.ndarray, utc_ns: np.ndarray | None):
        import pyarrow as pa

        ts = np.asarray(ts, dtype=float)
        self.size = ts.size
        self.names = [TIMELINE]
        self.arrays: list[pa.Array] = [pa.array((ts * 1e9).astype("timedelta64[ns]"), pa.duration("ns"))]
        if utc_ns is not None:
            self.names.append(UTC_TIMELINE)
            self.arrays.append(pa.array(np.asarray(utc_ns).astype("datetime64[ns]"), pa.timestamp("ns")))
        self.fields = [pa.field(name, arr.type, metadata={"rerun:kind": "index", "rerun:index_name": name})
                       for name, arr in zip(self.names, self.arrays)]


def _entity(entity: str) -> str:
    return entity if entity.startswith("/") else "/" + entity


def _field(entity: str, desc, arrow_type):
    return _field_of(entity, desc.component, desc.archetype or "", desc.component_type or "", arrow_type)


@functools.lru_cache(maxsize=4096)
def _field_of(entity: str, component: str, archetype: str, component_type: str, arrow_type):
    """The Arrow field of a component column: rerun's metadata name the entity and the
    component descriptor (``Chunk.from_record_batch`` groups the columns by entity)."""
    import pyarrow as pa

    return pa.field(f"{entity}:{component}", arrow_type, metadata={
        "rerun:kind": "data", "rerun:entity_path": entity, "rerun:archetype": archetype,
        "rerun:component": component, "rerun:component_type": component_type})


@functools.lru_cache(maxsize=16)
def _unit_offsets(n: int):
    """Offsets of ``n`` one-element rows (as ``ComponentColumn``'s default partition)."""
    import pyarrow as pa

    return pa.array(np.arange(n + 1, dtype=np.int32))


@functools.lru_cache(maxsize=1)
def _scalars_descriptor():
    import rerun as rr

    return rr.Scalars.descriptor_scalars()


def _scalars(values) -> tuple:
    """The column ``rr.Scalars.columns(scalars=values)`` makes: one float64 per row."""
    import pyarrow as pa

    arr = pa.array(np.asarray(values, dtype=np.float64).ravel(), pa.float64())
    return ((_scalars_descriptor(), pa.ListArray.from_arrays(_unit_offsets(len(arr)), arr)),)


def _component_columns(columns) -> tuple:
    """(descriptor, list array) pairs of a ``rr.<Archetype>.columns(...)`` result."""
    return tuple((c.component_descriptor(), c.as_arrow_array()) for c in columns)


def _one_row(archetype) -> tuple:
    """(descriptor, one-row list array) pairs of an archetype instance: the row ``rec.log``
    of that archetype writes (each component batch one row)."""
    import pyarrow as pa

    out = []
    for batch in archetype.as_component_batches():
        arr = batch.as_arrow_array()
        out.append((batch.component_descriptor(),
                    pa.ListArray.from_arrays(pa.array([0, len(arr)], pa.int32()), arr)))
    return tuple(out)


@functools.lru_cache(maxsize=512)
def _static_columns(kind: str, name: str, color: tuple, size: float, marker: MarkerShapeLike | None = None) -> tuple:
    """The static row of a series' style, converted by rerun's own archetype once per distinct
    value (a fleet's traces repeat a few dozen): ``SeriesLines(names, colors, widths)`` or
    ``SeriesPoints(names, colors, markers, marker_sizes)``."""
    import rerun as rr

    if kind == "lines":
        return _one_row(rr.SeriesLines(names=name, colors=[color], widths=size))
    return _one_row(rr.SeriesPoints(names=name, colors=[color], markers=marker, marker_sizes=size))


@functools.lru_cache(maxsize=1)
def _map_styles() -> tuple:
    import rerun as rr

    return (rr.Radius.ui_points(2.0),
            _one_row(rr.GeoPoints.from_fields(radii=rr.Radius.ui_points(6.0), colors=[_MARKER_COLOR])))


def _recording_info(**fields) -> tuple:
    from rerun.archetypes import RecordingInfo

    return _one_row(RecordingInfo(**fields))


def _text_document(markdown: str) -> tuple:
    import rerun as rr

    return _one_row(rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN))


# --------------------------------------------------------------------------- frame series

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
    """UTC instants [ns since epoch] of the frame, or None if absent or incomplete (naive
    times are UTC; a column of text or objects is parsed by ``pd.to_datetime``)."""
    if "timestamp" not in frame:
        return None
    import pandas as pd

    values = frame["timestamp"].array
    if isinstance(values, pd.arrays.DatetimeArray):  # its int64 are UTC instants (naive: taken as UTC)
        if values.isna().any():
            return None
        # pandas-stubs lacks the datetime-like arrays' asi8 (pandas has it: DatetimeLikeArrayMixin.asi8)
        return np.asarray(values.as_unit("ns").asi8, dtype=np.int64)  # type: ignore[attr-defined]
    ts = pd.to_datetime(frame["timestamp"], utc=True)  # text, objects, Arrow timestamps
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


def _series(out: _Batches, entity: str, index: _Index, values, *, name: str, color, width: float = 1.5):
    out.static(entity, _static_columns("lines", name, tuple(color), float(width)))
    if index.size:
        out.send(entity, index, _scalars(values))


def _markers(out: _Batches, entity: str, index: _Index, values, *, name: str, marker: MarkerShapeLike):
    out.static(entity, _static_columns("points", name, _MARKER_COLOR, 5.0, marker))
    out.send(entity, index, _scalars(values))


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


class _Times:
    """The shared indexes of a trace: every frame sample, the curves' rows (``curve_rows``)
    and the two ends (built once, not once per series)."""

    def __init__(self, t: np.ndarray, utc: np.ndarray | None):
        self.t, self.utc = t, utc
        self.k = curve_rows(t)

    @functools.cached_property
    def full(self) -> _Index:
        return _Index(self.t, self.utc)

    @functools.cached_property
    def curve(self) -> _Index:
        return _Index(self.t[self.k], None if self.utc is None else self.utc[self.k])

    @functools.cached_property
    def ends(self) -> _Index:
        return _Index(self.t[[0, -1]], None if self.utc is None else self.utc[[0, -1]])


def _log_frame(out: _Batches, times: _Times, cols, heading, sims):
    _series(out, "heading/measured", times.full, heading, name="measured", color=_MEASURED_COLOR, width=2.0)
    k = times.k
    hk = heading[k]
    for i, (name, sim) in enumerate(sims.items()):
        color = _model_color(name, i)
        sk = sim[k]
        _series(out, f"heading/{name}", times.curve, sk, name=name, color=color)
        _series(out, f"residual/{name}", times.curve, hk - sk, name=f"measured − {name}", color=color)
    if "rudder_deg" in cols:
        _series(out, "rudder/measured", times.full, cols["rudder_deg"], name="rudder", color=_MEASURED_COLOR)
    if "yaw_rate_deg_s" in cols:
        _series(out, "yaw_rate/measured", times.curve, cols["yaw_rate_deg_s"][k], name="yaw rate",
                color=_MEASURED_COLOR)
    if "speed_mps" in cols and bool(np.isfinite(cols["speed_mps"]).any()):
        _series(out, "speed/measured", times.curve, cols["speed_mps"][k], name="speed", color=_MEASURED_COLOR)
    for c, entity, label in (("wind_rel_speed_mps", "wind/relative_speed", "relative wind speed [m/s]"),
                             ("wind_rel_angle_deg", "wind/relative_angle", "relative wind angle [deg]")):
        if c in cols and bool(np.isfinite(cols[c]).any()):  # the wind (issue #22), where it is logged
            _series(out, entity, times.curve, cols[c][k], name=label, color=_MEASURED_COLOR)


_finite = number_or_none  # a trace field: a finite float or None (seatrial.common.rows)


def _log_detection(out: _Batches, times: _Times, cols, heading, detection):
    t, utc = times.t, times.utc
    if detection is None or t.size == 0:
        return
    psi0 = _finite(getattr(detection, "psi0_deg", None))
    trig = _finite(getattr(detection, "trigger_nominal_deg", None))
    if psi0 is not None and trig is not None:
        for entity, sign, label in (("heading/trigger_plus", 1, "+"), ("heading/trigger_minus", -1, "−")):
            out.static(entity, _static_columns("lines", f"ψ0 {label} {trig:g}°", _TRIGGER_COLOR, 1.0))
            out.send(entity, times.ends, _scalars(np.full(2, psi0 + sign * trig)))
    periods = list(getattr(detection, "periods", None) or [])
    t_exec = np.array([v for p in periods if (v := _finite(p.get("t_execute_s"))) is not None])
    if t_exec.size and "rudder_deg" in cols:
        t_exec.sort()
        _markers(out, "rudder/execute", _Index(t_exec, _interp_utc(utc, t, t_exec)),
                 np.interp(t_exec, t, cols["rudder_deg"]), name="execute", marker="diamond")
    t_max = np.array([v for p in periods if (v := _finite(p.get("t_max_s", p.get("t_extreme_s")))) is not None])
    if t_max.size:
        t_max.sort()
        _markers(out, "heading/overshoot", _Index(t_max, _interp_utc(utc, t, t_max)),
                 np.interp(t_max, t, heading), name="overshoot", marker="up")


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
    word = ("PASS" if passed else "FAIL") if isinstance(passed, bool) else "NOT ASSESSED"
    text = f"{head}: {word}"
    if parts:
        text += ": " + "; ".join(parts)
    reason = imo.get("imo_reason")
    if word == "NOT ASSESSED" and reason:
        text += f" ({reason})"
    return ("INFO" if passed is True else "WARN"), text


def _log_zigzag(out: _Batches, times: _Times, heading, detection, imo):
    """The classic zigzag plot: heading deviation psi - psi0 and rudder in one view, with
    the trigger lines and the IMO limit lines (entity table in ``traces``' docstring)."""
    psi0 = _finite(getattr(detection, "psi0_deg", None)) if detection is not None else None
    if psi0 is None or times.t.size == 0:
        return
    # the rudder is not logged twice: the layout's zigzag view also shows /rudder/measured
    _series(out, "zigzag/heading_dev", times.curve, heading[times.k] - psi0, name="ψ − ψ0 [deg]",
            color=_DEVIATION_COLOR, width=2.0)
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
        out.static(entity, _static_columns("lines", label, color, 1.0))
        out.send(entity, times.ends, _scalars(np.full(2, value)))


def _log_map(out: _Batches, cols, t, utc):
    """The track from the logged lat/lon (only the samples where both are finite)."""
    if "lat_deg" not in cols or "lon_deg" not in cols or t.size == 0:
        return
    import rerun as rr

    lat, lon = cols["lat_deg"], cols["lon_deg"]
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not ok.any():
        return
    lat_lon = np.column_stack([lat[ok], lon[ok]])
    track_radius, position_style = _map_styles()
    # the track through the first position of each 1/MAP_POSITIONS_HZ s and the last one (a ship
    # covers some metres per second: finer points draw the same line on a map)
    out.static("map/track", _one_row(rr.GeoLineStrings(lat_lon=[lat_lon[curve_rows(t[ok], MAP_POSITIONS_HZ)]],
                                                       radii=track_radius, colors=[_DEVIATION_COLOR])))
    out.static("map/position", position_style)
    # the ship at the time cursor: the first logged position of each 1/MAP_POSITIONS_HZ s
    t_ok = t[ok]
    _, first = np.unique(np.floor((t_ok - t_ok[0]) * MAP_POSITIONS_HZ), return_index=True)
    idx = np.flatnonzero(ok)[first]
    out.send("map/position", _Index(t[idx], None if utc is None else utc[idx]),
             _component_columns(rr.GeoPoints.columns(positions=lat_lon[first])))


def _log_track(out: _Batches, t, utc, track: Mapping[str, Any]):
    """A turning test's track in metres, north up (view coordinates: east, -north): the path
    (``track/path``, static, through the first point of each second), the marks
    (``track/marks``, static, labelled) and the ship at the time cursor (``track/position``)."""
    import rerun as rr

    x = np.asarray(track["x_m"], dtype=float)
    y = np.asarray(track["y_m"], dtype=float)
    if x.shape != t.shape or y.shape != t.shape:
        raise ValueError(f"Parameter `track`: x_m, y_m need the frame's {t.size} samples, got {x.shape}, {y.shape}")
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    if ok.size < 2:
        return
    k = ok[curve_rows(t[ok])]
    pts = np.column_stack([y[k], -x[k]])
    out.static("track/path", _one_row(rr.LineStrips2D([pts], radii=rr.Radius.ui_points(1.5),
                                                      colors=[_DEVIATION_COLOR])))
    marks = [m for m in (track.get("marks") or []) if np.isfinite(m[1]) and np.isfinite(m[2])]
    if marks:
        out.static("track/marks", _one_row(rr.Points2D([(float(e), -float(n)) for _, n, e in marks],
                                                       labels=[str(lbl) for lbl, _, _ in marks],
                                                       radii=rr.Radius.ui_points(5.0), colors=[_MARKER_COLOR])))
    out.static("track/position", _one_row(rr.Points2D.from_fields(radii=rr.Radius.ui_points(6.0),
                                                                  colors=[_MARKER_COLOR])))
    out.send("track/position", _Index(t[k], None if utc is None else utc[k]),
             _component_columns(rr.Points2D.columns(positions=pts)))


def _event_time(t_s, t: np.ndarray) -> float:
    v = _finite(t_s)
    if v is None:
        return float(t[0]) if t.size else 0.0
    return v


def _level(level) -> str:
    s = str(level or "info").strip()
    return _LEVELS.get(s.lower(), s.upper())


def _log_events(out: _Batches, t, utc, events):
    if not events:
        return
    import rerun as rr

    # in time order (the verdict of an empty frame is at 0 s after the others), as rerun sorted
    # the chunk a RecordingStream sent
    events = [events[i] for i in np.argsort([e[0] for e in events], kind="stable")]
    ts = np.array([e[0] for e in events], dtype=float)
    out.send("events", _Index(ts, _interp_utc(utc, t, ts)),
             _component_columns(rr.TextLog.columns(text=[e[2] for e in events], level=[e[1] for e in events])))
