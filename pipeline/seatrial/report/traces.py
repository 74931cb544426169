"""Rerun traces: one ``.rrd`` per trial for visual spot-checks (issue #4 item 5).

``write_trace`` logs a trial's canonical frame, each model's simulated heading,
the residuals, execute/overshoot markers, trigger lines, a text log of events
and a markdown document of trial/vessel properties and K/T estimates (it lives in
``trace_write``, which builds the entities below as Arrow columns and writes the file
without a ``RecordingStream``; the document in ``trace_doc``).
``select_traces`` picks the trials ``--traces flagged`` traces (one per reason, a cap per
vessel); ``write_blueprint`` writes their layout once, ``OUT/traces/seatrial.rbl``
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
``wind/relative_speed``    wind_rel_speed_mps [m/s]; ``wind/relative_angle`` wind_rel_angle_deg [deg]
                           (where the wind comes from, + = starboard; only where wind is logged)
``residual/<model>``       heading_deg - simulated [deg]
``zigzag/heading_dev``     heading deviation psi - psi0 [deg] (psi0 of the detection); the
                           layout's zigzag view shows it with ``rudder/measured`` (the classic
                           zigzag plot; the rudder is not logged twice)
``zigzag/trigger_plus``    +trigger [deg] (``trigger_minus``: -trigger), 2 rows each
``zigzag/imo_first_plus``  +(trigger + first overshoot limit) [deg], MSC.137(76) §5.3.3
``zigzag/imo_first_minus`` -(trigger + first limit); ``imo_second_plus/minus`` likewise
``map/track``              rr.GeoLineStrings of the logged lat/lon [deg], static
``map/position``           rr.GeoPoints, the first position of each second [deg]
``track/path``             a turning test's track [m], rr.LineStrips2D (east, -north: north up), static
``track/marks``            rr.Points2D, labelled: rudder order, 10, 90, 180 deg (advance, transfer, TD)
``track/position``         rr.Points2D, the ship at the time cursor (first sample of each second)
``events``                 rr.TextLog (text, level); the IMO verdict is the last row
``properties``             rr.TextDocument (markdown), static
=========================  ===============================================

The ``zigzag/*`` entities need a detection with psi0 (limit lines: a zigzag with an
``imo`` mapping); the ``map/*`` entities need finite ``lat_deg``/``lon_deg`` (absent
otherwise); the ``track/*`` entities a turning test (seatrial.turning.trace_track: positions
or dead reckoning), whose quantities are also events (seatrial.turning.turning_events; the
last one is its IMO §5.3.1 / §5.3.2 verdict).

rerun is imported inside the functions (``import rerun`` costs about 0.35 s).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from seatrial.common.atomic import atomic_write
from seatrial.common.names import id_component
from seatrial.common.storage import is_url, join, write_atomic
from seatrial.report.trace_write import (
    APPLICATION_ID,
    TIMELINE,
    UTC_TIMELINE,
)

__all__ = ["BLUEPRINT_NAME", "DEFAULT_TRACE_POLICY", "FLAGGED_PER_VESSEL", "GAP_FLAG_DEG", "TRACE_ALL", "TRACE_FLAGGED",
           "TRACE_NONE", "TRACE_POLICIES", "TraceCandidate", "ViewerUnavailableError", "WEB_HOST",
           "ZIGZAG_VIEW_CONTENTS", "blueprint_for", "free_port", "open_viewer", "read_trace", "select_traces",
           "should_trace", "trace_path", "trace_rel_path", "viewer_command", "viewing_advice", "web_viewer_command",
           "web_viewer_url", "write_blueprint"]

# `--traces` of `seatrial run` / `seatrial gaps` (``should_trace``): no trace, traces of the
# flagged trials only, a trace of every trial.
TRACE_NONE, TRACE_FLAGGED, TRACE_ALL = "none", "flagged", "all"
TRACE_POLICIES = (TRACE_NONE, TRACE_FLAGGED, TRACE_ALL)
DEFAULT_TRACE_POLICY = TRACE_FLAGGED


class ViewerUnavailableError(RuntimeError):
    """The rerun viewer cannot be started here (no display, no binary)."""


# --------------------------------------------------------------------------- paths and policy

def trace_rel_path(vessel_id: str, trial_id: str) -> str:
    """``traces/<vessel_id>/<trial_id>.rrd``, relative to the output folder (or to ``--data-out``;
    the trial id encoded as one short path component by ``names.id_component``: ``/`` ->
    ``%2F``, a very long id cut and hashed)."""
    return f"traces/{vessel_id}/" + id_component(trial_id, suffix=".rrd")


def trace_path(out_dir: str | os.PathLike, vessel_id: str, trial_id: str) -> Path:
    """``out_dir/traces/<vessel_id>/<trial_id>.rrd`` (``trace_rel_path`` under ``out_dir``)."""
    return Path(out_dir) / trace_rel_path(vessel_id, trial_id)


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


#: the final model's gap [deg] above which a trial counts as a "large model gap" (worker)
GAP_FLAG_DEG = 1.0
#: ``--traces flagged`` writes at most this many traces per vessel: one per reason below
FLAGGED_PER_VESSEL = 3


@dataclass(frozen=True)
class TraceCandidate:
    """What the ``flagged`` policy weighs of one trial: its IMO verdict (False = fails) and
    worst margin [deg], the final model's heading gap [deg] (None: no gap fit) and its warnings."""

    trial_id: str
    imo_pass: bool | None = True
    imo_margin_deg: float | None = None
    gap_deg: float | None = None
    warnings: tuple[str, ...] = ()


def select_traces(policy: str, candidates: Iterable[TraceCandidate],
                  per_vessel: int = FLAGGED_PER_VESSEL) -> dict[str, str]:
    """The trials of one vessel that get a trace, ``{trial_id: why}``.

    ``all``: every trial; ``none``: none. ``flagged`` picks the few a user should look at, one
    per reason, in this order (docs/report.md "Traces"), at most ``per_vessel``:

    1. the trial that fails IMO with the worst margin (``imo_fail``);
    2. the trial whose final model leaves the largest heading gap, when over ``GAP_FLAG_DEG``
       (``worst_gap``);
    3. the trial with the most warnings (``warnings``).

    A trial picked for one reason is not picked again; the next in line of the other reason
    takes its place. The other failing, large-gap or warned trials get a trace on demand
    (``seatrial trace VESSEL TRIAL``). Ties: by trial id."""
    if policy not in TRACE_POLICIES:
        raise ValueError(f"Parameter `policy`: must be one of {', '.join(TRACE_POLICIES)}, got {policy!r}")
    cands = sorted(candidates, key=lambda c: c.trial_id)
    if policy == TRACE_NONE:
        return {}
    if policy == TRACE_ALL:
        return {c.trial_id: "all" for c in cands}
    inf = float("inf")
    ranked = {
        "imo_fail": sorted((c for c in cands if c.imo_pass is False),
                           key=lambda c: c.imo_margin_deg if c.imo_margin_deg is not None else inf),
        "worst_gap": sorted((c for c in cands if c.gap_deg is not None and c.gap_deg > GAP_FLAG_DEG),
                            key=lambda c: -c.gap_deg if c.gap_deg is not None else inf),
        "warnings": sorted((c for c in cands if c.warnings), key=lambda c: -len(c.warnings)),
    }
    chosen: dict[str, str] = {}
    for why, queue in ranked.items():
        if len(chosen) >= per_vessel:
            break
        pick = next((c for c in queue if c.trial_id not in chosen), None)
        if pick is not None:
            chosen[pick.trial_id] = why
    return chosen


# --------------------------------------------------------------------------- blueprint

BLUEPRINT_NAME = "seatrial.rbl"


def write_blueprint(traces_dir: str | os.PathLike, options=None) -> Path:
    """Write the traces' layout (``traces_dir/seatrial.rbl``) atomically; returns its path.
    ``traces_dir`` may be a URL (``options``: its ``common.storage.StorageOptions``).

    The viewer applies it to every seatrial trace it opens with it
    (``rerun TRACE.rrd traces/seatrial.rbl``; ``seatrial show`` does this).
    """
    import rerun as rr  # noqa: F401 - the blueprint module needs the SDK loaded

    if options is not None or is_url(traces_dir):  # --data-out s3://...: one whole-object PUT
        target = join(traces_dir, BLUEPRINT_NAME)
        return write_atomic(target, lambda tmp: _blueprint(has_speed=True).save(APPLICATION_ID, str(tmp)), options)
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
    plots.append(rrb.TimeSeriesView(origin="/wind", name="Relative wind: speed [m/s], angle [deg] (where logged)"))
    shares.append(1.0)
    texts = rrb.Horizontal(rrb.TextLogView(origin="/events", name="Events (last: IMO verdict)"),
                           rrb.TextDocumentView(origin="/properties", name="Properties"),
                           rrb.MapView(origin="/map", name="Track (logged lat/lon)"),
                           rrb.Spatial2DView(origin="/track", name="Turning test: track [m], north up"),
                           column_shares=[1.0, 1.0, 1.0, 1.0])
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
            _read_static(entry, rb)
            continue
        temporal.setdefault(entity, []).append(rb)

    for entity, batches in temporal.items():
        parts: dict[str, list] = {}
        for rb in batches:
            _read_temporal(parts, rb)
        if "time" in parts:
            _join_parts(out[entity], parts)
    return out


def _read_static(entry: dict[str, Any], rb) -> None:
    """A static chunk of an entity: its last value per component into ``entry["static"]`` (the
    viewer's ``rerun.controls`` left out); a TextDocument's text as ``entry["text"]``."""
    static = entry.setdefault("static", {})
    for name in rb.schema.names:
        if name.startswith("rerun.controls"):
            continue
        static[name] = rb.column(name).to_pylist()[-1]
    if "TextDocument:text" in static and "text" not in entry:
        entry["text"] = list(static["TextDocument:text"] or [])


def _read_temporal(parts: dict[str, list], rb) -> None:
    """A temporal record batch on the ``time`` timeline: its times [s], UTC times, scalars,
    positions, texts and levels appended to ``parts`` (a batch without the timeline: nothing)."""
    import pyarrow as pa

    names = rb.schema.names
    if TIMELINE not in names:
        return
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


def _join_parts(entry: dict[str, Any], parts: dict[str, list]) -> None:
    """The parts of an entity's batches joined into ``entry``, sorted by time (stable); a
    column with fewer values than times (not logged on every row) is left out."""
    time = np.concatenate(parts["time"])
    order = np.argsort(time, kind="stable")
    entry["time"] = time[order]
    for key in ("utc", "values", "lat_lon"):
        if key in parts and sum(map(len, parts[key])) == time.size:
            entry[key] = np.concatenate(parts[key])[order]
    for key in ("text", "level"):
        if key in parts:
            entry[key] = list(np.concatenate(parts[key])[order])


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
