"""The markdown properties document of a rerun trace (entity ``properties``, a static
``rr.TextDocument``): trial, vessel, detection, K/T estimates, the models' residuals and the
model gap. Pure text; ``trace_write.write_trace`` logs it."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from seatrial.physics.imo import zigzag_label

__all__ = ["fmt_value", "properties_markdown"]

def fmt_value(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.6g}"
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        parts = {k: x for k, x in dataclasses.asdict(v).items() if x is not None}
        return ", ".join(f"{k}={fmt_value(x)}" for k, x in parts.items()) or "—"
    return str(v).replace("|", "\\|").replace("\n", " ")


def _kv_table(items: Iterable[tuple[str, Any]]) -> list[str]:
    return _kv_lines((k, fmt_value(v)) for k, v in items)


def _kv_lines(formatted: Iterable[tuple[str, str]]) -> list[str]:
    lines = ["| key | value |", "| --- | --- |"]
    lines += [f"| {k} | {v} |" for k, v in formatted]
    return lines


def _rows_table(rows: Sequence[Mapping[str, Any]], columns: list[str]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]
    lines += ["| " + " | ".join(fmt_value(r.get(c)) for c in columns) + " |" for r in rows]
    return lines


def properties_markdown(vessel, trial_id, frame, detection, kt_rows, sims, gap, properties, *,
                        t: np.ndarray | None = None, heading: np.ndarray | None = None) -> str:
    """The document of one trace (markdown): ``frame`` the canonical frame, ``sims`` {model:
    simulated heading [deg] per frame sample} (RMS and largest residual over every sample);
    ``t`` [s] and ``heading`` [deg]: the frame's columns when the caller has them already."""
    md = [f"# Trial {trial_id}", ""]
    vessel_items = ([(f.name, getattr(vessel, f.name)) for f in dataclasses.fields(vessel)]
                    if dataclasses.is_dataclass(vessel) else list(vars(vessel).items()))
    md += ["## Trial", ""]
    t = np.asarray(frame["t"], dtype=float) if t is None else t
    trial_items = [("trial_id", trial_id), ("samples", int(t.size)),
                   ("duration_s", float(t[-1] - t[0]) if t.size else None)]
    if "timestamp" in frame and len(frame):
        trial_items.append(("start_utc", frame["timestamp"].iloc[0]))
    trial_items += list((properties or {}).items())
    md += _kv_table(trial_items) + [""]
    md += ["## Vessel", ""]
    md += _kv_lines((k, f) for k, v in vessel_items if (f := fmt_value(v)) not in ("—", "", "{}")) + [""]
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
            md += ["### Warnings", ""] + [f"- {fmt_value(w)}" for w in warns] + [""]
    if kt_rows:
        cols = ["method", "K", "T", "delta_r", "status"]
        if any(r.get("reason") for r in kt_rows):
            cols.append("reason")
        md += ["## K / T estimates", ""] + _rows_table(kt_rows, cols) + [""]
    if sims:
        heading = np.asarray(frame["heading_deg"], dtype=float) if heading is None else heading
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
