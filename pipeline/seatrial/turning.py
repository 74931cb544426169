"""Turning stage: the ``turning_tests`` row of a turning circle, its detection and its events.

A turning test (kind ``turning``) holds one rudder angle through a turn; what it yields is
computed by :func:`seatrial.physics.turning.analyse_turning` from the canonical frame
(docs/conventions.md §8): advance, transfer, tactical diameter, the steady turn (diameter,
yaw rate, speed, speed loss, drift angle), the distance to 10° of heading change, and the
IMO MSC.137(76) §5.3.1 / §5.3.2 verdicts. A turning test never feeds K/T, J, or the vessel's
model-gap fit: its detection has kind ``turning`` (identify runs on zigzags only, the record
criterion on zigzags and course keeping, the gap fit on zigzags), and a data check
(``sql/checks/turning_tests_not_identified.sql``) fails a run where one of its trials has
K/T or J rows.

The track (module ``seatrial.physics.turning``, "What each quantity needs"), best first:

1. ``x_m``/``y_m``, positions in the logger's local frame (a basin's, with the heading from
   its x axis);
2. ``lat_deg``/``lon_deg``, converted to local metres about the window's first position
   (WGS84 radii of curvature);
3. dead reckoning from the heading and ``u_mps``/``v_mps`` (surge and sway);
4. dead reckoning from the heading and ``speed_mps`` (the drift angle neglected: flagged).

Where a record is a stretch of a longer one (the segmentation of a trial day), ``t_start`` /
``t_end`` [s] limit the analysis to it.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from seatrial.common.rows import row_value
from seatrial.physics import turning as tp
from seatrial.physics.speed import MEASURED, NOMINAL, ApproachSpeed
from seatrial.vessel import TrialMeta, Vessel

__all__ = ["MIN_POSITION_SHARE", "TRACE_PROPERTIES", "analyse_frame", "approach_speed", "frame_track",
           "not_measured_text", "row_of", "trace_track", "turning_detection", "turning_events", "turning_rows",
           "verdict_text"]

#: a position column counts when at least this share of the window's samples is finite [-]
MIN_POSITION_SHARE = 0.5


def _window(frame: pd.DataFrame, t_start: float | None, t_end: float | None) -> pd.DataFrame:
    if t_start is None and t_end is None:
        return frame
    t = frame["t"].to_numpy(dtype=float)
    keep = np.ones(t.size, dtype=bool)
    if t_start is not None:
        keep &= t >= t_start
    if t_end is not None:
        keep &= t <= t_end
    return frame.loc[keep]


def _col(frame: pd.DataFrame, name: str) -> np.ndarray | None:
    if name not in frame.columns:
        return None
    v = frame[name].to_numpy(dtype=float)
    return v if np.isfinite(v).mean() >= MIN_POSITION_SHARE else None


def frame_track(frame: pd.DataFrame) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """(x [m], y [m], source) of the frame's track (module docstring for the order).

    x, y None and source ``none`` when the frame has neither positions nor a speed.

    Parameters
    ----------
    frame : DataFrame
        The canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg] and the track's
        columns (module docstring).

    Returns
    -------
    x : ndarray or None
        Track x, along heading 0 [m] (None: no track).
    y : ndarray or None
        Track y, 90 deg clockwise of heading 0 [m] (None: no track).
    source : str
        The track's source, one of ``seatrial.physics.turning.TRACK_*``.
    """
    t = frame["t"].to_numpy(dtype=float)
    x, y = _col(frame, "x_m"), _col(frame, "y_m")
    if x is not None and y is not None:
        return x, y, tp.TRACK_POSITIONS
    lat, lon = _col(frame, "lat_deg"), _col(frame, "lon_deg")
    if lat is not None and lon is not None:
        ok = np.flatnonzero(np.isfinite(lat) & np.isfinite(lon))
        x, y = tp.geodetic_to_local(lat, lon, float(lat[ok[0]]), float(lon[ok[0]]))
        return x, y, tp.TRACK_POSITIONS
    psi = frame["heading_deg"].to_numpy(dtype=float)
    u, v = _col(frame, "u_mps"), _col(frame, "v_mps")
    if u is not None and v is not None:
        fin = np.isfinite(u) & np.isfinite(v) & np.isfinite(psi)
        x, y = tp.dead_reckoning(t[fin], psi[fin], u[fin], v[fin])
        return np.interp(t, t[fin], x), np.interp(t, t[fin], y), tp.TRACK_UV
    sp = _col(frame, "speed_mps")
    if sp is not None:
        fin = np.isfinite(sp) & np.isfinite(psi)
        x, y = tp.dead_reckoning(t[fin], psi[fin], sp[fin])
        return np.interp(t, t[fin], x), np.interp(t, t[fin], y), tp.TRACK_HEADING
    return None, None, tp.TRACK_NONE


def analyse_frame(frame: pd.DataFrame, vessel: Vessel, *, t_start: float | None = None,
                  t_end: float | None = None) -> tp.TurningTest | None:
    """:func:`seatrial.physics.turning.analyse_turning` on the frame's window.

    Parameters
    ----------
    frame : DataFrame
        The canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg] and the track's
        columns (module docstring).
    vessel : Vessel
        The vessel: ``lpp_m`` [m], ``speed_mps`` [m/s] (the nominal speed), ``scale_ratio`` [-].
    t_start : float or None
        Start of the window in the frame's time [s]; None: from the frame's start.
    t_end : float or None
        End of the window in the frame's time [s]; None: to the frame's end.

    Returns
    -------
    TurningTest or None
        The test (its fields and units in :class:`seatrial.physics.turning.TurningTest`), or None:
        the rudder holds no angle of ``MIN_TURNING_RUDDER_DEG`` or more (no turning test), or
        the window has fewer than 3 samples.
    """
    f = _window(frame, t_start, t_end)
    if len(f) < 3:
        return None
    x, y, source = frame_track(f)
    return tp.analyse_turning(
        f["t"].to_numpy(dtype=float), f["heading_deg"].to_numpy(dtype=float), f["rudder_deg"].to_numpy(dtype=float),
        lpp_m=vessel.lpp_m, nominal_speed_mps=vessel.speed_mps, x_m=x, y_m=y, track_source=source,
        u_mps=_col(f, "u_mps"), v_mps=_col(f, "v_mps"), speed_mps=_col(f, "speed_mps"),
        scale_ratio=float(vessel.scale_ratio or 1.0))


def row_of(test: tp.TurningTest) -> dict:
    """The ``turning_tests`` row of one analysed test (without vessel_id / trial_id).

    Parameters
    ----------
    test : TurningTest
        The analysed test (:func:`analyse_frame`).

    Returns
    -------
    row : dict
        Column -> value; the columns and their units in ``sql/schema/024_turning_tests.sql``
        and docs/schema.md.
    """
    ability = tp.turning_ability_verdict(test)
    initial = tp.initial_turning_verdict(test)
    row = {
        "side": test.side, "rudder_deg": test.rudder_deg, "rudder_nominal_deg": test.rudder_nominal_deg,
        "t_execute_s": test.t_execute_s, "t_hold_end_s": test.t_hold_end_s, "psi0_deg": test.psi0_deg,
        "approach_speed_mps": test.approach_speed_mps, "approach_speed_source": test.approach_speed_source,
        "approach_yaw_rate_deg_s": test.approach_yaw_rate_deg_s, "track_source": test.track_source,
        "heading_change_deg": test.heading_change_deg, "time_to_90_s": test.time_to_90_s,
        "time_to_180_s": test.time_to_180_s,
        "advance_m": test.advance_m, "transfer_m": test.transfer_m, "tactical_diameter_m": test.tactical_diameter_m,
        "advance_over_l": test.over_l("advance_m"), "transfer_over_l": test.over_l("transfer_m"),
        "tactical_diameter_over_l": test.over_l("tactical_diameter_m"),
        "advance_full_scale_m": test.full_scale_m("advance_m"),
        "tactical_diameter_full_scale_m": test.full_scale_m("tactical_diameter_m"),
        "steady_start_deg": test.steady_start_deg, "steady_diameter_m": test.steady_diameter_m,
        "steady_diameter_over_l": test.over_l("steady_diameter_m"),
        "steady_yaw_rate_deg_s": test.steady_yaw_rate_deg_s, "steady_speed_mps": test.steady_speed_mps,
        "speed_loss": test.speed_loss, "drift_angle_deg": test.drift_angle_deg,
        "initial_turning_distance_m": test.initial_turning_distance_m,
        "initial_turning_over_l": test.over_l("initial_turning_distance_m"),
        "initial_turning_time_s": test.initial_turning_time_s,
        "lpp_m": test.lpp_m, "scale_ratio": test.scale_ratio,
        "imo_advance_limit_l": tp.ADVANCE_LIMIT_L, "imo_tactical_diameter_limit_l": tp.TACTICAL_DIAMETER_LIMIT_L,
        "imo_pass": ability.passed, "imo_reason": ability.reason,
        "imo_initial_turning_limit_l": tp.INITIAL_TURNING_LIMIT_L,
        "imo_initial_turning_pass": initial.passed, "imo_initial_turning_reason": initial.reason,
        "not_measured": not_measured_text(test.not_measured),
        "flags": "; ".join(test.flags) or None,
    }
    return {k: row_value(v) for k, v in row.items()}


def not_measured_text(not_measured: dict) -> str | None:
    """``quantity, quantity: reason; ...`` (the quantities that share a reason named together).

    Parameters
    ----------
    not_measured : dict
        Quantity name -> why it was not measured (``TurningTest.not_measured``).

    Returns
    -------
    text : str or None
        The text, or None when every quantity was measured.
    """
    by_reason: dict[str, list[str]] = {}
    for name, why in not_measured.items():
        by_reason.setdefault(why, []).append(name)
    return "; ".join(f"{', '.join(names)}: {why}" for why, names in by_reason.items()) or None


def turning_rows(frame: pd.DataFrame, vessel: Vessel, *, t_start: float | None = None,
                 t_end: float | None = None) -> list[dict]:
    """The ``turning_tests`` row of the turning test in ``frame`` (its window ``t_start`` .. ``t_end`` [s]).

    Parameters
    ----------
    frame : DataFrame
        The canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg] and the track's
        columns (module docstring).
    vessel : Vessel
        The vessel: ``lpp_m`` [m], ``speed_mps`` [m/s] (the nominal speed), ``scale_ratio`` [-].
    t_start : float or None
        Start of the window in the frame's time [s]; None: from the frame's start.
    t_end : float or None
        End of the window in the frame's time [s]; None: to the frame's end.

    Returns
    -------
    rows : list of dict
        The one row (:func:`row_of`), or no row when the rudder holds no angle of 5 deg or more.
    """
    test = analyse_frame(frame, vessel, t_start=t_start, t_end=t_end)
    return [] if test is None else [row_of(test)]


def approach_speed(row: dict | None, vessel: Vessel) -> tuple[ApproachSpeed, str | None]:
    """The trial's approach speed (the ``trials`` row's) from its turning row.

    The speed over one ship length before the rudder order, 'measured' from the positions or
    the speed column, else the nominal vessel.toml speed with the warning that says so.

    Parameters
    ----------
    row : dict or None
        The trial's ``turning_tests`` row (:func:`row_of`), or None when no turning test was
        found.
    vessel : Vessel
        The vessel: ``speed_mps`` [m/s] and ``speed_kn`` [kn], the nominal speed.

    Returns
    -------
    speed : ApproachSpeed
        The approach speed (its fields and units in
        :class:`seatrial.physics.speed.ApproachSpeed`).
    warning : str or None
        Why the nominal speed is used, or None when measured.
    """
    if row is None or row.get("approach_speed_source") in (None, "nominal"):
        why = "no turning test found" if row is None else "no positions and no speed before the rudder order"
        return (ApproachSpeed(vessel.speed_mps, NOMINAL, 0, None, why),
                f"approach speed not measured: {why}; the nominal vessel.toml speed_kn = {vessel.speed_kn:g} kn "
                f"is used (approach_speed_source = 'nominal')")
    t_e = float(row["t_execute_s"])
    return ApproachSpeed(float(row["approach_speed_mps"]), MEASURED, 0, (t_e, t_e)), None


def turning_detection(frame: pd.DataFrame, vessel: Vessel | None, meta: TrialMeta | None = None, *,
                      t_start: float | None = None, t_end: float | None = None):
    """The seatrial.detect.Detection of a record a sidecar (or the segmentation) calls a turning test.

    Kind ``turning`` with the held rudder's nominal angle, side and original heading; kind
    ``other`` with a warning when the rudder holds no angle of 5 deg or more. The data win over
    the sidecar, with a warning naming its field (``rudder_deg``, ``first_side``).

    Parameters
    ----------
    frame : DataFrame
        The canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg] and the track's
        columns (module docstring).
    vessel : Vessel or None
        The vessel (``lpp_m`` [m], ``speed_mps`` [m/s], ``scale_ratio`` [-]); None: no original
        heading (``psi0_deg`` None) and no heading-change warning.
    meta : TrialMeta or None
        The sidecar (``rudder_deg`` [deg], ``first_side``); None: an empty one.
    t_start : float or None
        Start of the window in the frame's time [s]; None: from the frame's start.
    t_end : float or None
        End of the window in the frame's time [s]; None: to the frame's end.

    Returns
    -------
    Detection
        The detection (its fields and units in :class:`seatrial.detect.Detection`).
    """
    from seatrial.detect import Detection, side_of

    meta = meta or TrialMeta()
    f = _window(frame, t_start, t_end)
    t = f["t"].to_numpy(dtype=float)
    hold = tp.held_rudder(t, f["rudder_deg"].to_numpy(dtype=float)) if len(f) >= 3 else None
    if hold is None:
        return Detection(kind="other", rudder_nominal_deg=None, trigger_nominal_deg=None, first_side=None,
                         psi0_deg=None, warnings=[
                             f"sidecar kind = 'turning' contradicts the data: the rudder holds no angle of "
                             f"{tp.MIN_TURNING_RUDDER_DEG:g} deg or more (kind 'other')"])
    warnings = []
    if meta.rudder_deg is not None and abs(float(meta.rudder_deg) - hold.nominal_deg) > tp.RUDDER_SNAP_DEG:
        warnings.append(f"sidecar rudder_deg = {meta.rudder_deg:g} contradicts the record: the rudder was held at "
                        f"{hold.level_deg:+.1f} deg; using the record ({hold.nominal_deg:g} deg)")
    ms = side_of(meta.first_side)
    if ms is not None and ms != hold.side:
        warnings.append(f"sidecar first_side = {meta.first_side} contradicts the rudder record "
                        f"({'starboard' if hold.side > 0 else 'port'}); using the record")
    test = analyse_frame(frame, vessel, t_start=t_start, t_end=t_end) if vessel is not None else None
    psi0 = test.psi0_deg if test is not None else None
    if test is not None and test.heading_change_deg < 90.0:
        warnings.append(f"turning test: the heading changed only {test.heading_change_deg:.0f} deg while the "
                        f"rudder was held (no advance, transfer or tactical diameter)")
    return Detection(kind="turning", rudder_nominal_deg=hold.nominal_deg, trigger_nominal_deg=None,
                     first_side=hold.side, psi0_deg=psi0, warnings=warnings)


def turning_events(row: dict) -> list[tuple[float, str, str]]:
    """The trace events of a turning test.

    The rudder order, 10, 90 and 180 deg of heading change with the quantity measured there,
    the steady turn, and (last) the IMO verdicts.

    Parameters
    ----------
    row : dict
        A ``turning_tests`` row (:func:`row_of`; the columns and their units in
        ``sql/schema/024_turning_tests.sql`` and docs/schema.md).

    Returns
    -------
    events : list of tuple
        (time in the record [s], level 'INFO' | 'WARN', text) each; none when the row has no
        rudder order.
    """
    t_e = row.get("t_execute_s")
    if t_e is None or not math.isfinite(t_e):
        return []
    side = "starboard" if row.get("side", 1) > 0 else "port"
    ev = [(t_e, "INFO", f"rudder order {row.get('rudder_deg', math.nan):+.1f} deg ({side} turn), "
                        f"original heading {row.get('psi0_deg', math.nan):.2f} deg, approach "
                        f"{row.get('approach_speed_mps', math.nan):.3f} m/s")]

    def fin(k):
        v = row.get(k)
        return v is not None and isinstance(v, (int, float)) and math.isfinite(v)

    if fin("initial_turning_time_s"):
        d = (f": {row['initial_turning_distance_m']:.1f} m travelled ({row['initial_turning_over_l']:.2f} L)"
             if fin("initial_turning_distance_m") else "")
        ev.append((t_e + row["initial_turning_time_s"], "INFO", f"heading changed 10 deg{d}"))
    if fin("time_to_90_s"):
        d = (f": advance {row['advance_m']:.1f} m ({row['advance_over_l']:.2f} L), transfer "
             f"{row['transfer_m']:.1f} m ({row['transfer_over_l']:.2f} L)" if fin("advance_m") else "")
        ev.append((t_e + row["time_to_90_s"], "INFO", f"heading changed 90 deg{d}"))
    if fin("time_to_180_s"):
        d = (f": tactical diameter {row['tactical_diameter_m']:.1f} m ({row['tactical_diameter_over_l']:.2f} L)"
             if fin("tactical_diameter_m") else "")
        ev.append((t_e + row["time_to_180_s"], "INFO", f"heading changed 180 deg{d}"))
    t_end = row.get("t_hold_end_s")
    if fin("steady_yaw_rate_deg_s") and t_end is not None:
        parts = [f"yaw rate {row['steady_yaw_rate_deg_s']:+.3f} deg/s"]
        if fin("steady_diameter_m"):
            parts.append(f"diameter {row['steady_diameter_m']:.1f} m ({row['steady_diameter_over_l']:.2f} L)")
        if fin("speed_loss"):
            parts.append(f"speed loss {100 * row['speed_loss']:.1f} %")
        if fin("drift_angle_deg"):
            parts.append(f"drift angle {row['drift_angle_deg']:.1f} deg")
        ev.append((float(t_end), "INFO", f"steady turn from {row['steady_start_deg']:.0f} deg: " + ", ".join(parts)))
    for text in (row.get("not_measured") or "").split("; "):
        if text:
            ev.append((t_e, "WARN", f"not measured: {text}"))
    ev.append((float(t_end) if t_end is not None else t_e, *verdict_text(row)))
    return ev


def verdict_text(row: dict) -> tuple[str, str]:
    """(level, text) of a turning test's IMO verdicts (§5.3.1 turning ability, §5.3.2 initial turning).

    Parameters
    ----------
    row : dict
        A ``turning_tests`` row (:func:`row_of`; the columns and their units in
        ``sql/schema/024_turning_tests.sql`` and docs/schema.md).

    Returns
    -------
    level : str
        'INFO' when it passes, 'WARN' when it fails or is not assessed.
    text : str
        The verdicts with the ratios to L and their limits, and the reasons.
    """
    def word(p):
        return {True: "PASS", False: "FAIL"}.get(p if isinstance(p, bool) else None, "NOT ASSESSED")

    a, i = row.get("imo_pass"), row.get("imo_initial_turning_pass")
    text = f"IMO MSC.137(76) §5.3.1 turning ability: {word(a)}"
    parts = [f"{name} {row[k]:.2f} L (limit {row[lim]:g} L)"
             for name, k, lim in (("advance", "advance_over_l", "imo_advance_limit_l"),
                                  ("tactical diameter", "tactical_diameter_over_l", "imo_tactical_diameter_limit_l"))
             if isinstance(row.get(k), float) and math.isfinite(row[k])]
    if parts:
        text += " (" + ", ".join(parts) + ")"
    if row.get("imo_reason"):
        text += f": {row['imo_reason']}"
    text += f"; §5.3.2 initial turning: {word(i)}"
    if row.get("imo_initial_turning_reason"):
        text += f" ({row['imo_initial_turning_reason']})"
    return ("INFO" if a is True and i is not False else "WARN"), text


#: the turning_tests columns the trace's properties document shows
TRACE_PROPERTIES = ("side", "rudder_deg", "heading_change_deg", "track_source", "approach_speed_mps",
                    "advance_m", "advance_over_l", "transfer_m", "transfer_over_l", "tactical_diameter_m",
                    "tactical_diameter_over_l", "steady_diameter_m", "steady_yaw_rate_deg_s", "speed_loss",
                    "drift_angle_deg", "initial_turning_distance_m", "imo_pass", "imo_initial_turning_pass")


def trace_track(frame: pd.DataFrame, row: dict) -> dict:
    """The ``track`` of seatrial.report.trace_write.write_trace for a turning test.

    x, y [m] of the frame (:func:`frame_track`, the stage's own track) and the marks at the
    rudder order and at 10, 90 and 180 deg of heading change, labelled with what is measured
    there.

    Parameters
    ----------
    frame : DataFrame
        The canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg] and the track's
        columns (module docstring).
    row : dict
        A ``turning_tests`` row (:func:`row_of`; the columns and their units in
        ``sql/schema/024_turning_tests.sql`` and docs/schema.md).

    Returns
    -------
    track : dict
        ``x_m``, ``y_m``: ndarray, the track [m] (NaN without a track); ``marks``: list of
        (label, x [m], y [m]).
    """
    x, y, _ = frame_track(frame)
    n = len(frame)
    if x is None:
        return {"x_m": np.full(n, np.nan), "y_m": np.full(n, np.nan), "marks": []}
    t = frame["t"].to_numpy(dtype=float)
    t_e = row.get("t_execute_s")
    marks = []

    def mark(label, dt_key):
        if t_e is None:
            return
        ts = t_e + (row.get(dt_key) or 0.0) if dt_key else t_e
        if dt_key and row.get(dt_key) is None:
            return
        marks.append((label, float(np.interp(ts, t, x)), float(np.interp(ts, t, y))))

    def fmt(k, unit="L"):
        v = row.get(k)
        return "" if v is None else f" {v:.2f} {unit}"

    mark("rudder order", None)
    mark("10°" + fmt("initial_turning_over_l"), "initial_turning_time_s")
    mark("90°: advance" + fmt("advance_over_l") + ", transfer" + fmt("transfer_over_l"), "time_to_90_s")
    mark("180°: tactical diameter" + fmt("tactical_diameter_over_l"), "time_to_180_s")
    return {"x_m": x, "y_m": y, "marks": marks}
