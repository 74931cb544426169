"""Turning results into what people read: trace inputs and the run summary.

No physics here: the model simulations for traces call seatrial.physics.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from seatrial.physics.nomoto import simulate_heading
from seatrial.store.queries import report_sql

__all__ = ["IMO_KEYS", "imo_of", "model_headings", "speed_properties", "summary_frames", "trace_inputs", "trial_events",
           "uniform_grid"]

def uniform_grid(frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """A uniform time grid over the frame at its median interval (seatrial.physics.grid) and the
    rudder resampled on it [deg]."""
    from seatrial.physics import grid

    t = frame["t"].to_numpy(float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    tu = grid.uniform_grid(t[0], t[-1] + 1e-9 * dt, dt)  # the last sample is on the grid despite rounding
    return tu, grid.resample(tu, t, frame["rudder_deg"].to_numpy(float))


def model_headings(frame: pd.DataFrame, kt_rows) -> dict[str, np.ndarray]:
    """Heading of each identified model (status ok) driven by the measured rudder,
    sampled at the frame's instants [deg]."""
    t = frame["t"].to_numpy(float)
    psi_m = frame["heading_deg"].to_numpy(float)
    r_m = frame["yaw_rate_deg_s"].to_numpy(float)
    tu, du = uniform_grid(frame)
    out = {}
    for row in kt_rows:
        K, T = row.get("K"), row.get("T")
        if row.get("status") != "ok" or K is None or T is None or not (T > 0) or not np.isfinite(K):
            continue
        dr = row.get("delta_r") or 0.0
        psi, _ = simulate_heading(tu, du, float(K), float(T), float(dr),
                                  r0_deg_s=float(r_m[0]) if np.isfinite(r_m[0]) else 0.0,
                                  psi0_deg=float(psi_m[0]))
        out[row["method"]] = np.interp(t, tu, psi)
    return out


def trial_events(detection, warnings) -> list[tuple[float, str, str]]:
    ev = []
    for p in getattr(detection, "periods", None) or []:
        te = p.get("t_execute_s", p.get("t2_s"))
        if te is not None and np.isfinite(te):
            ev.append((float(te), "INFO", f"execute {p.get('reversal', '')}: rudder ordered"))
        tm = p.get("t_extreme_s", p.get("t_max_s"))
        ov = p.get("overshoot_deg", p.get("imo_overshoot_deg"))
        if tm is not None and ov is not None and np.isfinite(tm):
            ev.append((float(tm), "INFO", f"overshoot {p.get('reversal', '')}: {ov:.2f} deg"))
    for w in warnings or []:
        ev.append((0.0, "WARN", str(w)))
    for w in getattr(detection, "warnings", None) or []:
        ev.append((0.0, "WARN", str(w)))
    return sorted(ev, key=lambda e: e[0])


IMO_KEYS = ("rudder_nominal_deg", "trigger_nominal_deg", "imo_first_limit_deg", "imo_second_limit_deg",
            "imo_first_overshoot_deg", "imo_second_overshoot_deg", "imo_pass", "imo_reason", "l_over_v_s")


def imo_of(detection, characteristics=None) -> dict | None:
    """The IMO check of a zigzag trial for ``trace_write.write_trace(imo=...)``: the stored
    ``zigzag_characteristics`` row when given, else the detection's; None for other records."""
    char = characteristics if characteristics is not None else getattr(detection, "characteristics", None)
    if not char or getattr(detection, "kind", "zigzag") != "zigzag":
        return None
    return {k: char.get(k) for k in IMO_KEYS}


def speed_properties(vessel, detection, kt_rows) -> dict:
    """What the trace shows of the trial's one speed and of scale: the approach speed U [m/s]
    and its source (the speed of K', T'; docs/conventions.md §5), the nondimensional K', T'
    per method and, for a model test (scale_ratio != 1), K and T at full scale."""
    out = {"approach_speed_mps": getattr(detection, "approach_speed_mps", None),
           "approach_speed_source": getattr(detection, "approach_speed_source", None)}
    lam = float(getattr(vessel, "scale_ratio", 1.0) or 1.0)
    if lam != 1.0:
        out["scale_ratio"] = lam
    for row in kt_rows or []:
        if row.get("status") != "ok":
            continue
        m = row.get("method")
        if row.get("K_prime") is not None and row.get("T_prime") is not None:
            out[f"{m} K', T' [-]"] = f"{row['K_prime']:.4g}, {row['T_prime']:.4g}"
        if lam != 1.0 and row.get("K_full_scale") is not None and row.get("T_full_scale") is not None:
            out[f"{m} K, T full scale [1/s, s]"] = f"{row['K_full_scale']:.4g}, {row['T_full_scale']:.4g}"
    return out


def trace_inputs(vessel, trial_id, frame, detection, kt_rows, gap_report, flags,
                 characteristics=None) -> dict:
    """Keyword arguments of ``trace_write.write_trace`` for one trial. ``characteristics``: the
    stored zigzag_characteristics row (IMO limits and verdict), else the detection's."""
    sims = model_headings(frame, kt_rows)
    gap_sims = (getattr(gap_report, "simulations", None) or {}).get(trial_id) if gap_report else None
    if gap_sims:
        for name, arr in gap_sims.items():
            arr = np.asarray(arr, float)
            if arr.shape == (len(frame),):
                sims[f"gap_{name}"] = arr
    props = {"vessel_id": vessel.id, "trial_id": trial_id, "vessel": vessel.name, "hull_form": vessel.hull_form,
             "lpp_m": vessel.lpp_m, "speed_kn": vessel.speed_kn,
             "kind": getattr(detection, "kind", None), "imo_pass": flags.get("imo_pass")}
    props.update(speed_properties(vessel, detection, kt_rows))
    events = trial_events(detection, flags.get("warnings"))
    track = None
    if getattr(detection, "kind", None) == "turning":  # its track and quantities (seatrial.turning)
        import seatrial.turning as turning

        rows = turning.turning_rows(frame, vessel)
        if rows:
            events += turning.turning_events(rows[0])
            track = turning.trace_track(frame, rows[0])
            props.update({k: rows[0].get(k) for k in turning.TRACE_PROPERTIES})
    return dict(vessel=vessel, trial_id=trial_id, frame=frame, detection=detection,
                kt_rows=list(kt_rows), simulations=sims, events=events, properties=props,
                imo=imo_of(detection, characteristics), track=track)


# ------------------------------------------------------------------ run summary

def _df(con, sql: str, params=None) -> pd.DataFrame:
    try:
        return con.execute(sql, params or []).df()
    except Exception:  # a table of a later stage may not exist yet
        return pd.DataFrame()


def summary_frames(con) -> dict[str, pd.DataFrame]:
    """The data of the end-of-run summary, per vessel and per trial (``sql/report/summary_*.sql``)."""
    out = {}
    out["vessels"] = _df(con, report_sql("summary_vessels"))
    out["kt"] = _df(con, report_sql("summary_kt"))
    out["lambda"] = _df(con, report_sql("summary_weighting_factors"))
    out["criterion"] = _df(con, report_sql("summary_criterion"))
    out["rejects"] = _df(con, report_sql("summary_rejects"))
    out["narratives"] = _df(con, report_sql("summary_narratives"))
    return out
