"""The gap workflow's view of a vessel's zigzags (seatrial.gaps, docs/model_gaps.md "Method" 1, 7).

Each zigzag on the vessel's common fit grid with cell-mean rudder (:func:`prepare_trial`: half-cycles,
speed per cell, the straight approach), a model test brought to full scale (:func:`at_full_scale`),
and the split into the trials fitted on and those only evaluated (:func:`prepare_vessel`,
:func:`choose_fit_trials`). Units: time [s], angles [deg], speeds [m/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from seatrial.common.errors import IdentificationError
from seatrial.detect import APPROACH_WINDOW_S, MIN_APPROACH_SAMPLES
from seatrial.physics.cells import cell_average
from seatrial.physics.gap_model import Trial
from seatrial.physics.speed import approach_speed
from seatrial.physics.wind import Windage, windage_of

__all__ = ["FIT_DT_S", "MAX_FIT_TRIALS", "VesselTrials", "approach_summary", "at_full_scale", "choose_fit_trials",
           "half_cycles", "prepare_trial", "prepare_vessel"]

FIT_DT_S = 1.0  # fit grid [s]: heading dynamics with T >= 10 s need no more; gaps are validated at the logged rate
MAX_FIT_TRIALS = 8  # zigzags a vessel's model is fitted on; the others are evaluated with it (cost)


def half_cycles(rudder: np.ndarray, amp: float) -> tuple[np.ndarray, np.ndarray]:
    """Half-cycle starts (where the rudder starts moving to the new side) and sides."""
    side = np.zeros(rudder.size, dtype=int)
    side[rudder > 0.5 * amp] = 1
    side[rudder < -0.5 * amp] = -1
    idx = np.where(side != 0, np.arange(side.size), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = side[idx]  # last non-zero side carried forward (0 before the first)
    change = np.nonzero((filled[1:] != filled[:-1]) & (filled[1:] != 0))[0] + 1
    # from each change back to where the rudder started moving to the new side s: the last
    # j <= k where the ramp does not continue, i.e. not ((rudder[j-1] - rudder[j]) s < 0 and
    # |rudder[j-1]| < 1.5 amp) (or j = 0), for all changes at once
    starts = np.zeros(change.size, dtype=int)
    back = np.zeros(rudder.size, dtype=bool)
    for s in (1, -1):
        back[1:] = ((rudder[:-1] - rudder[1:]) * s < 0) & (np.abs(rudder[:-1]) < 1.5 * amp)
        stop = np.where(back, 0, np.arange(rudder.size))
        np.maximum.accumulate(stop, out=stop)
        sel = filled[change] == s
        starts[sel] = stop[change[sel]]
    hc_side = filled[change] if change.size else np.zeros(0, dtype=int)
    return starts, hc_side


def _speed_on_cells(tr_raw, s_raw, t_nodes, u0: float | None = None) -> tuple[np.ndarray | None, bool]:
    """Smoothed speed per cell over the trial's approach speed ``u0`` [m/s] (the speed K and T
    refer to, docs/conventions.md §5; the first cell's when None), and whether it varies.

    The speed "varies" when the range (5-95 %) of its 30 s running mean exceeds
    both 1 % of the speed and 6 times the noise left in that mean (noise from the
    sample-to-sample differences). A constant speed with SOG noise fails this, so
    speed loss (which rescales K and T with the measured speed) is never fitted
    to noise.
    """
    fin = np.isfinite(s_raw) & (s_raw > 0.1)
    if fin.mean() <= 0.8 or fin.sum() < 10:
        return None, False
    ts, ss = tr_raw[fin], s_raw[fin]
    noise = float(np.std(np.diff(ss)) / math.sqrt(2.0))
    dt = float(np.median(np.diff(ts)))
    w = max(1, int(round(30.0 / dt)))
    if w > 1 and ss.size > w:
        c = np.concatenate([[0.0], np.cumsum(ss)])
        run = (c[w:] - c[:-w]) / w
    else:
        run = ss
    p5, p95 = np.percentile(run, [5, 95])
    varies = bool(p95 - p5 > max(0.01 * np.median(ss), 6.0 * noise / math.sqrt(w)))
    w4 = max(1, int(round(4.0 / dt)))  # 4 s moving average against SOG noise
    if w4 > 1 and ss.size > w4:
        pad = np.pad(ss, (w4 // 2, w4 - 1 - w4 // 2), mode="edge")
        ss = np.convolve(pad, np.ones(w4) / w4, mode="valid")
    cells = cell_average(t_nodes, ts, ss)
    return cells / (u0 if u0 is not None and u0 > 0 else cells[0]), varies


def _wind_on_cells(frame, ok: np.ndarray, tr: np.ndarray, t_nodes: np.ndarray, sp_raw: np.ndarray | None,
                   windage, u_ref: float | None) -> tuple[np.ndarray | None, dict]:
    """The wind load q per fit cell (seatrial.physics.wind.Windage.load; cell means of the logged
    samples) and a summary (mean apparent speed [m/s], mean angle [deg], the speed U [m/s] of q),
    or (None, {}) when the apparent wind is not logged on at least 80 % of the samples. U: the
    median logged speed of the record (the rudder's inflow scales with the whole record's speed,
    not an instant's; a model starting from rest would divide by zero), else ``u_ref``."""
    if windage is None or "wind_rel_speed_mps" not in frame or "wind_rel_angle_deg" not in frame:
        return None, {}
    vw = np.asarray(frame["wind_rel_speed_mps"], dtype=float)[ok]
    gw = np.asarray(frame["wind_rel_angle_deg"], dtype=float)[ok]
    fin = np.isfinite(vw) & np.isfinite(gw)
    if fin.mean() < 0.8:
        return None, {}
    u = None
    if sp_raw is not None:
        sp = sp_raw[np.isfinite(sp_raw) & (sp_raw > 0.05)]
        u = float(np.median(sp)) if sp.size > 10 else None
    u = u or u_ref
    if not u or u <= 0:
        return None, {}
    q = windage.load(vw[fin], gw[fin], u)
    cells = cell_average(t_nodes, tr[fin], q)
    lat = vw[fin] * np.sin(np.radians(gw[fin]))  # the apparent wind's lateral component, + from starboard
    return cells, {"speed_mps": float(np.mean(vw[fin])), "lateral_mps": float(np.mean(lat)),
                   "angle_deg": float(np.degrees(np.arctan2(np.mean(np.sin(np.radians(gw[fin]))),
                                                            np.mean(np.cos(np.radians(gw[fin])))))),
                   "ship_speed_mps": u, "load_mean": float(np.mean(q))}


def prepare_trial(trial_id: str, frame, detection, h: float, u0: float | None = None, windage=None,
             u_ref: float | None = None) -> Trial:
    """The gap workflow's view of one zigzag on the fit grid ``h`` [s]. ``u0``: the trial's
    measured approach speed [m/s], the reference of its speed cells and speed drop; None: the
    detection carries none, so it is computed here by the same definition
    (physics.speed.approach_speed before the first execute the rudder shows), or not measured.
    ``windage``: the vessel's seatrial.physics.wind.Windage (None: the wind is not used); ``u_ref``
    [m/s]: the speed of the wind load when the trial logs none."""
    t_raw = np.asarray(frame["t"], dtype=float)
    psi_raw = np.asarray(frame["heading_deg"], dtype=float)
    d_raw = np.asarray(frame["rudder_deg"], dtype=float)
    ok = np.isfinite(t_raw) & np.isfinite(psi_raw) & np.isfinite(d_raw)
    if ok.sum() < 20:
        raise IdentificationError(f"{trial_id}: fewer than 20 valid heading/rudder samples")
    t0 = t_raw[ok][0]
    tr, pr, dr = t_raw[ok] - t0, psi_raw[ok], d_raw[ok]
    n = int(math.floor(tr[-1] / h)) + 1
    if n < 20:
        raise IdentificationError(f"{trial_id}: record shorter than 20 fit intervals of {h:g} s")
    t = np.arange(n) * h
    heading = np.interp(t, tr, pr)
    ubar = cell_average(t, tr, dr)
    r0 = 0.0
    if "yaw_rate_deg_s" in frame:
        yr = np.asarray(frame["yaw_rate_deg_s"], dtype=float)[ok]
        head = yr[tr <= 2.0]
        if np.isfinite(head).any():
            r0 = float(np.nanmean(head))  # only a start value: r0 is fitted per trial
    amp = getattr(detection, "rudder_nominal_deg", None)
    if amp is None or not np.isfinite(amp) or amp <= 0:
        amp = float(np.round(np.percentile(np.abs(dr), 95)))
    trig = getattr(detection, "trigger_nominal_deg", None)
    if trig is None or not np.isfinite(trig) or trig <= 0:
        trig = amp
    hc_start, hc_side = half_cycles(dr, float(amp))
    fs = getattr(detection, "first_side", None)
    first_side = int(fs) if fs in (1, -1) else (int(hc_side[0]) if hc_side.size else 1)
    k_exec = int(hc_start[0]) if hc_start.size else 0
    sp_raw = np.asarray(frame["speed_mps"], dtype=float)[ok] if "speed_mps" in frame else None
    speed, varies = None, False
    if sp_raw is not None:
        if u0 is None and k_exec > 0:  # a detection without the trial's speed: the same definition
            res = approach_speed(tr, sp_raw, float(tr[k_exec]), 1.0, window_s=APPROACH_WINDOW_S,
                                 min_samples=MIN_APPROACH_SAMPLES)
            u0 = res.speed_mps if res.source == "measured" else None
        speed, varies = _speed_on_cells(tr, sp_raw, t, u0)
    wload, wsum = _wind_on_cells(frame, ok, tr, t, sp_raw, windage, u_ref)
    app = approach_summary(tr, dr, pr, sp_raw, k_exec, u0)
    if wsum:
        app["wind"] = wsum
    return Trial(trial_id, t, heading, ubar, tr, dr, pr, speed, varies, t_raw - t0, float(amp),
                  float(trig), first_side, r0, float(pr[k_exec]), hc_start, hc_side, app, wind_load=wload)


def approach_summary(t: np.ndarray, rudder: np.ndarray, heading: np.ndarray, speed: np.ndarray | None,
              k_exec: int, u0: float | None = None) -> dict:
    """The straight approach before the first execute: its length [s], mean rudder [deg],
    heading rate [deg/min] (least-squares slope), and the speed drop of the whole record
    (1 - 10th percentile of the 30 s running mean / the approach speed ``u0`` [m/s], the
    trial's one speed; without it, the mean speed before the first execute) when speed is logged."""
    out: dict = {"duration_s": float(t[k_exec] - t[0]) if k_exec > 0 else 0.0}
    if k_exec >= 5:
        ta, ha = t[:k_exec], heading[:k_exec]
        out["rudder_deg"] = float(np.mean(rudder[:k_exec]))
        out["rate_deg_min"] = float(np.polyfit(ta - ta[0], ha, 1)[0] * 60.0)
    if speed is not None and np.isfinite(speed).mean() > 0.8:
        fin = np.isfinite(speed)
        ts, ss = t[fin], speed[fin]
        dt = float(np.median(np.diff(ts))) if ts.size > 1 else 1.0
        w = max(1, int(round(30.0 / dt)))
        run = (np.convolve(ss, np.ones(w) / w, mode="valid") if ss.size > w else ss)
        out["speed_is_approach"] = u0 is not None  # the trial's approach speed, or a stand-in
        if u0 is None:
            u0 = float(np.mean(ss[:max(k_exec, w)]))
        if u0 > 0.1:
            out["speed_mps"] = u0
            out["speed_drop"] = float(1.0 - np.percentile(run, 10) / u0)
            # the zigzags' own speed (after the first execute): its median says whether the speed
            # dropped or rose (a model starting from rest accelerates through the record)
            after = ss[ts >= t[k_exec]] if k_exec > 0 else ss
            ra = (np.convolve(after, np.ones(w) / w, mode="valid") if after.size > w else after)
            if ra.size:
                out["speed_zigzag_mps"] = float(np.median(ra))
                out["speed_change"] = float(np.median(ra) / u0 - 1.0)
                out["speed_rise"] = float(np.percentile(ra, 90) / u0 - 1.0)
    return out



def choose_fit_trials(trials: list[Trial], cap: int) -> tuple[list[int], list[int]]:
    """Indices of at most ``cap`` trials to fit on, the rest to evaluate only.

    Round robin over the (amplitude, first side) groups, in log order within a
    group, so that the fitted set covers both amplitudes (Norrbin's signature) and
    both sides (the neutral rudder angle's) whenever the vessel has them.
    """
    if len(trials) <= cap:
        return list(range(len(trials))), []
    groups: dict[tuple, list[int]] = {}
    for i, tr in enumerate(trials):
        groups.setdefault((tr.amp_deg, tr.first_side), []).append(i)
    queues = [list(v) for _, v in sorted(groups.items())]
    chosen: list[int] = []
    while len(chosen) < cap:
        for q in queues:
            if q and len(chosen) < cap:
                chosen.append(q.pop(0))
    chosen.sort()
    return chosen, [i for i in range(len(trials)) if i not in chosen]


@dataclass(frozen=True)
class VesselTrials:
    """A vessel's zigzags prepared on one fit grid: ``fitted`` (at most MAX_FIT_TRIALS, both
    amplitudes and sides) and ``held`` (evaluated only), the fit interval h [s], the length
    L [m] and the one speed U [m/s] of K' = K L/U, T' = T U/L and of the search's
    nondimensional bounds (the median of the trials' approach speeds), the trials skipped
    (reasons). For a model test (``scale_ratio`` != 1) everything is at full scale
    (:func:`prepare_vessel`)."""

    vessel_id: str
    h: float
    fitted: list[Trial]
    held: list[Trial]
    n_zigzags: int
    skipped: list[str]
    L: float
    U: float
    U_source: str = "nominal"  # 'measured': median of the trials' approach speeds; 'nominal': vessel.toml
    scale_ratio: float = 1.0
    speeds: dict = field(default_factory=dict)  # trial_id -> (approach speed [m/s], source)
    windage: Windage | None = None  # the vessel's windage (None: no particulars for it)



def _trial_speed(det, froude: float = 1.0) -> tuple[float | None, str | None]:
    """(approach speed [m/s], source) the trial worker stored in the detection (the speed of the
    trial's kt_estimates), times ``froude`` (sqrt(lambda): at full scale), or (None, None) for a
    detection without one."""
    u = getattr(det, "approach_speed_mps", None)
    if u is not None and math.isfinite(u) and u > 0:
        return float(u) * froude, getattr(det, "approach_speed_source", None) or "measured"
    return None, None


#: frame columns that are speeds [m/s] (times sqrt(lambda) at full scale) and rates [deg/s] (over it)
_SPEED_COLUMNS = ("speed_mps", "sog_mps", "stw_mps", "u_mps", "v_mps", "wind_rel_speed_mps", "wind_true_speed_mps")
_RATE_COLUMNS = ("yaw_rate_deg_s",)


def at_full_scale(frame, froude: float):
    """A model test's frame at full scale by Froude similarity (docs/conventions.md §5 "Model
    scale"): t times ``froude`` = sqrt(lambda), speeds times it, yaw rates over it; angles are
    unchanged. The frame itself is not modified."""
    if froude == 1.0:
        return frame
    out = frame.copy()
    out["t"] = np.asarray(frame["t"], dtype=float) * froude
    for c in _SPEED_COLUMNS:
        if c in out:
            out[c] = np.asarray(out[c], dtype=float) * froude
    for c in _RATE_COLUMNS:
        if c in out:
            out[c] = np.asarray(out[c], dtype=float) / froude
    return out


def prepare_vessel(vessel, trials, cap: int = MAX_FIT_TRIALS) -> VesselTrials:
    """The zigzag trials of ``trials`` (see :func:`vessel_gaps`) on one fit grid (FIT_DT_S, or
    the coarsest logging interval if coarser), split into the trials fitted on and those only
    evaluated (at most ``cap`` fitted). The speed U is the median of the trials' approach speeds (each trial's one
    speed, the one of its kt_estimates; docs/conventions.md §5), the nominal vessel.toml
    speed when none is measured.

    A model test (vessel ``scale_ratio`` lambda != 1) is analysed at full scale (Froude: times
    and speeds times sqrt(lambda), L times lambda; :func:`at_full_scale`), so the workflow's
    fixed times (the 1 s fit grid, the 30 s speed means, the bounds of dead time and wave
    period) mean what they mean for a ship, and a model test and its full-scale record give the
    same result: every time, rate, K and T of the rows and the narrative is at full scale."""
    vid = getattr(vessel, "id", "vessel")
    lam = float(getattr(vessel, "scale_ratio", 1.0) or 1.0)
    froude = math.sqrt(lam)
    zz = [(str(tid), at_full_scale(fr, froude), det) for tid, fr, det in trials
          if getattr(det, "kind", "zigzag") == "zigzag"]
    dts = [float(np.median(np.diff(np.asarray(fr["t"], dtype=float)))) for _, fr, _ in zz if len(fr) > 1]
    h = max([FIT_DT_S] + [d for d in dts if np.isfinite(d)])
    prepared = []
    skipped = []
    speeds = {}
    nominal = float(getattr(vessel, "speed_mps", 7.0)) * froude
    windage = windage_of(vessel) if hasattr(vessel, "beam_m") and hasattr(vessel, "rudder_area_m2") else None
    for trial_id, frame, det in zz:
        u0, src = _trial_speed(det, froude)
        try:
            prepared.append(prepare_trial(trial_id, frame, det, h, u0 if src == "measured" else None, windage,
                                     u0 or nominal))
        except IdentificationError as exc:
            skipped.append(str(exc))
            continue
        if u0 is None:
            app = prepared[-1].approach
            u0 = app.get("speed_mps") if app.get("speed_is_approach") else None
            src = "measured" if u0 is not None else "nominal"
        speeds[trial_id] = (u0, src) if src == "measured" else (nominal, "nominal")
    if not prepared:
        raise IdentificationError(f"vessel {vid}: no usable zigzag trial for the model-gap workflow")
    L = float(getattr(vessel, "lpp_m", 100.0)) * lam
    measured = [u for u, src in speeds.values() if src == "measured"]
    if measured:
        U, U_source = float(np.median([u for u, _ in speeds.values()])), "measured"
    else:
        U, U_source = nominal, "nominal"
    fit_idx, eval_idx = choose_fit_trials(prepared, cap)
    return VesselTrials(vid, h, [prepared[i] for i in fit_idx], [prepared[i] for i in eval_idx],
                         len(prepared), skipped, L, U, U_source, lam, speeds, windage)

