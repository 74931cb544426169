"""Delimited text exports: the canonical CSV and the exports described by format files.

Both are read with pandas' C parser into :class:`~pipeline.ingest.normalize.RawSignals`
(canonical units: deg, deg/s, m/s; the format's signs applied).
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.errors import TrialDataError
from pipeline.ingest.formats import CANONICAL_CSV_COLUMNS, UNITS, FormatSpec
from pipeline.ingest.normalize import RawSignals


@dataclass
class TabularRead:
    """Signals plus the line counts of a tabular file."""

    raw: RawSignals
    lines_total: int  # data rows (non-blank lines after the header)
    lines_bad: int  # rows dropped: unparseable numbers or time
    warnings: list[str]


def _text(data: bytes, encoding: str, path: str) -> str:
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise TrialDataError(f"not valid {encoding} text at byte {exc.start}", path=path,
                             reason="binary_garbage") from None


def _drop_truncated(text: str, path: str, warnings: list[str], n_fields: int | None, sep: str | None
                    ) -> str:
    """Drop an unterminated last line with fewer fields than the header (a truncated write)."""
    if not text or text.endswith("\n"):
        return text
    head, _, last = text.rpartition("\n")
    if n_fields is not None:
        parts = last.split() if sep is None else last.split(sep)
        if len(parts) >= n_fields and all(p.strip() for p in parts[:n_fields]):
            return text
    warnings.append(f"{path}: truncated last line dropped ({last[:40]!r})")
    return head + "\n"


def _numeric(s: pd.Series) -> np.ndarray:
    return pd.to_numeric(s, errors="coerce").to_numpy(dtype=np.float64)


def read_canonical_csv(data: bytes, path: str) -> TabularRead:
    """Read the canonical CSV: ``timestamp`` (ISO-8601 UTC) or ``t_s`` [s], ``heading_deg``,
    ``rudder_deg``, ``rot_deg_min`` or ``yaw_rate_deg_s``, ``sog_kn`` (more in
    :data:`~pipeline.ingest.formats.CANONICAL_CSV_COLUMNS`)."""
    warnings: list[str] = []
    text = _text(data, "utf-8-sig", path)
    first = text.split("\n", 1)[0].strip()
    names = [c.strip() for c in first.split(",")]
    if "heading_deg" not in names and "rudder_deg" not in names:
        raise TrialDataError(f"not a canonical CSV: header {first[:80]!r} (expected "
                             "timestamp,heading_deg,rudder_deg,rot_deg_min,sog_kn; other exports "
                             "need `format = \"NAME\"` in the sidecar)", path=path, field="header",
                             reason="unsupported_type")
    text = _drop_truncated(text, path, warnings, len(names), ",")
    df = pd.read_csv(io.StringIO(text), dtype=str, skip_blank_lines=True, keep_default_na=False)
    df.columns = [c.strip() for c in df.columns]
    n = len(df)
    if "timestamp" in df.columns:
        ts = pd.to_datetime(df["timestamp"].str.strip(), utc=True, errors="coerce", format="ISO8601")
        t = _ts_seconds(ts)
        tfield = "timestamp"
    elif "t_s" in df.columns:
        t = _numeric(df["t_s"])
        tfield = "t_s"
    else:
        raise TrialDataError("no time column (`timestamp` or `t_s`)", path=path, field="timestamp",
                             reason="no_time_source")
    sig: dict[str, np.ndarray] = {}
    fields = {"time": tfield}
    yaw_unit = "deg/s"
    for col, (target, unit) in CANONICAL_CSV_COLUMNS.items():
        if col in df.columns and target not in sig:
            sig[target] = _numeric(df[col]) * UNITS[unit][1]
            fields[target] = col
            if target == "yaw_rate":
                yaw_unit = unit
    bad = ~np.isfinite(t)
    if "heading" in sig:
        bad |= ~np.isfinite(sig["heading"])
    raw = _raw(t, sig, fields, heading_wrapped=True, rudder_sign=1.0, yaw_unit=yaw_unit,
               sign_hint="negate the rudder_deg column of the export")
    return TabularRead(raw=raw, lines_total=n, lines_bad=int(bad.sum()), warnings=warnings)


def _ts_seconds(ts: pd.Series) -> np.ndarray:
    """UTC seconds since 1970 of a tz-aware datetime Series (NaN for NaT)."""
    vals = ts.dt.tz_convert("UTC").dt.tz_localize(None).to_numpy(dtype="datetime64[us]")
    out = vals.astype(np.int64).astype(np.float64) / 1e6
    out[np.isnat(vals)] = np.nan
    return out


def _raw(t, sig, fields, heading_wrapped, rudder_sign, yaw_unit, sign_hint) -> RawSignals:
    key = {"heading": "heading_deg", "rudder": "rudder_deg", "yaw_rate": "yaw_rate_deg_s",
           "sog": "sog_mps", "stw": "stw_mps", "cog": "cog_deg", "lat": "lat_deg", "lon": "lon_deg"}
    stw = sig.get("stw")
    if stw is None and "u" in sig:
        stw = np.hypot(sig["u"], sig["v"]) if "v" in sig else np.abs(sig["u"])
        fields["stw"] = "+".join(fields[k] for k in ("u", "v") if k in fields)
    out_fields = {key[k]: v for k, v in fields.items() if k in key}
    out_fields["time"] = fields.get("time", "time")
    return RawSignals(time_s=t, heading_deg=sig.get("heading"), rudder_deg=sig.get("rudder"),
                      yaw_rate_deg_s=sig.get("yaw_rate"), sog_mps=sig.get("sog"), stw_mps=stw,
                      cog_deg=sig.get("cog"), lat_deg=sig.get("lat"), lon_deg=sig.get("lon"),
                      heading_wrapped=heading_wrapped, rudder_sign=rudder_sign, fields=out_fields,
                      yaw_rate_unit=yaw_unit, sign_hint=sign_hint)


def read_with_format(data: bytes, path: str, spec: FormatSpec, date: str | None = None) -> TabularRead:
    """Read an export described by ``spec`` (a format file); ``date`` is the sidecar date
    (ISO, used when the time base is an interval or seconds with ``epoch = "date"``)."""
    warnings: list[str] = []
    text = _text(data, spec.encoding, path).lstrip("\ufeff")
    sep = None if spec.delimiter == "whitespace" else spec.delimiter
    lines = text.split("\n", spec.skip_lines + 1)
    if len(lines) <= spec.skip_lines:
        raise TrialDataError(f"only {len(lines)} lines; the format skips {spec.skip_lines} title lines",
                             path=path, field="skip_lines", reason="too_short")
    body = lines[spec.skip_lines] if len(lines) > spec.skip_lines else ""
    rest = lines[spec.skip_lines + 1] if len(lines) > spec.skip_lines + 1 else ""
    names: list[str] | None = None
    if spec.header:
        names = [c.strip() for c in (body.split() if sep is None else body.split(sep))]
        table_text = rest
    else:
        table_text = body + ("\n" + rest if rest else "")
    n_fields = len(names) if names else None
    if n_fields is None:
        first_data = next((ln for ln in table_text.split("\n", 50) if ln.strip()), "")
        n_fields = len(first_data.split() if sep is None else first_data.split(sep))
    table_text = _drop_truncated(table_text, path, warnings, n_fields, sep)
    try:
        df = pd.read_csv(io.StringIO(table_text), sep=r"\s+" if sep is None else sep, header=None,
                         dtype=str, skip_blank_lines=True, keep_default_na=False, engine="c")
    except pd.errors.ParserError as exc:
        raise TrialDataError(f"cannot be read with format '{spec.name}': {exc}", path=path,
                             field="format", reason="bad_format_file") from None
    except pd.errors.EmptyDataError:
        df = pd.DataFrame()
    n = len(df)

    def column(target_label: str, name: str | None, position: int | None) -> pd.Series:
        if name is not None:
            if names is None or name not in names:
                raise TrialDataError(f"column {name!r} of format '{spec.name}' is not in the header "
                                     f"{names}", path=path, field=name, reason="bad_format_file")
            position = names.index(name)
        if position is None or position >= df.shape[1]:
            raise TrialDataError(f"column {position} of format '{spec.name}' is missing "
                                 f"({df.shape[1]} columns)", path=path, field=target_label,
                                 reason="bad_format_file")
        s = df[position].astype(str).str.strip()
        return s

    def number(s: pd.Series) -> np.ndarray:
        if spec.decimal == ",":
            s = s.str.replace(",", ".", regex=False)
        return _numeric(s)

    fields: dict[str, str] = {}
    sig: dict[str, np.ndarray] = {}
    for target, cs in spec.columns.items():
        sig[target] = number(column(cs.label, cs.name, cs.position)) * cs.factor
        fields[target] = cs.label
    tspec = spec.time
    if tspec.interval_s is not None:
        t = np.arange(n) * tspec.interval_s + _epoch(tspec.epoch, date, path, warnings, spec.name)
        fields["time"] = f"row index × {tspec.interval_s} s"
    else:
        lbl = tspec.column if isinstance(tspec.column, str) else f"column {tspec.column}"
        s = column(lbl, tspec.column if isinstance(tspec.column, str) else None,
                   tspec.column if isinstance(tspec.column, int) else None)
        if tspec.format is not None:
            ts = pd.to_datetime(s, format=tspec.format, utc=True, errors="coerce")
            t = _ts_seconds(ts)
        else:
            t = number(s) + _epoch(tspec.epoch, date, path, warnings, spec.name)
        fields["time"] = str(lbl)
    bad = ~np.isfinite(t) | ~np.isfinite(sig["heading"])
    raw = _raw(t, sig, fields, heading_wrapped=spec.columns["heading"].wrapped, rudder_sign=1.0,
               yaw_unit=spec.columns["yaw_rate"].unit if "yaw_rate" in spec.columns else "deg/s",
               sign_hint=f"flip `sign` of [columns.rudder] in {spec.path or spec.name + '.toml'}")
    return TabularRead(raw=raw, lines_total=n, lines_bad=int(bad.sum()), warnings=warnings)


def _epoch(epoch: str, date: str | None, path: str, warnings: list[str], fmt: str) -> float:
    """Start time [s since 1970] of a relative time base, with a warning naming it."""
    if epoch == "date":
        if date:
            ts = pd.Timestamp(date)
            ts = ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")
            warnings.append(f"{path}: no absolute time in the file (format {fmt}); timestamps start at "
                            f"the sidecar date {ts.isoformat()}")
            return ts.value / 1e9
        warnings.append(f"{path}: no absolute time in the file (format {fmt}) and no sidecar date; "
                        "timestamps start at 1970-01-01T00:00:00Z")
        return 0.0
    ts = pd.Timestamp(epoch)
    ts = ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")
    warnings.append(f"{path}: no absolute time in the file (format {fmt}); timestamps start at the "
                    f"format's epoch {ts.isoformat()}")
    return ts.value / 1e9
