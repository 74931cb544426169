"""Delimited text exports: the canonical CSV and the exports described by format files.

Both are read with pandas' C parser into :class:`~seatrial.ingest.normalize.RawSignals`
(canonical units: deg, deg/s, m/s; the format's signs applied).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np
import pandas as pd

from seatrial.common.errors import TrialDataError
from seatrial.ingest.formats import CANONICAL_CSV_COLUMNS, UNITS, WIND_TARGETS, FormatSpec
from seatrial.ingest.normalize import RawSignals

__all__ = ["TabularRead", "read_canonical_csv", "read_with_format"]

@dataclass
class TabularRead:
    """Signals plus the line counts of a tabular file."""

    raw: RawSignals
    lines_total: int  # data rows (non-blank lines after the header)
    lines_bad: int  # rows dropped: malformed (field count), unparseable time or heading
    warnings: list[str]


def _text(data: bytes, encoding: str, path: str) -> str:
    """The decoded text with every line ending (CRLF, CR, LF, in any mix) turned into LF."""
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise TrialDataError(f"not valid {encoding} text at byte {exc.start}", path=path,
                             reason="binary_garbage") from None
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text


def _split(line: str, sep: str | None) -> list[str]:
    """Fields of one line: runs of blanks (``sep`` None), else ``sep`` with CSV quoting
    (``"2026-03-02T10:00:00Z","12.5"``: the quotes removed, a quoted ``sep`` kept in its field)."""
    if sep is None:
        return line.split()
    if '"' in line and line.count('"') % 2 == 0:  # an unbalanced quote quotes nothing: a bad value
        return next(csv.reader([line], delimiter=sep, quotechar='"'), [])
    return line.split(sep)


def _drop_truncated(text: str, path: str, warnings: list[str], n_fields: int | None, sep: str | None
                    ) -> str:
    """Drop an unterminated last line with fewer fields than the header (a truncated write)."""
    if not text or text.endswith("\n"):
        return text
    head, _, last = text.rpartition("\n")
    if n_fields is not None:
        parts = _split(last, sep)
        if len(parts) >= n_fields and all(p.strip() for p in parts[:n_fields]):
            return text
    warnings.append(f"{path}: truncated last line dropped ({last[:40]!r})")
    return head + "\n"


def _numeric(s: pd.Series) -> np.ndarray:
    return pd.to_numeric(s, errors="coerce").to_numpy(dtype=np.float64)


def _read_rows(table_text: str, path: str, sep: str | None, n_fields: int, first_line: int,
               warnings: list[str]) -> tuple[pd.DataFrame, int, int]:
    """The data rows of ``table_text`` as a frame of strings with columns ``0..n_fields-1``.

    ``table_text`` has LF line ends only (:func:`_text`). Rows with another
    number of fields, or with a NUL, are malformed: dropped, counted and named
    in a warning (``first_line`` is the file line number of the first line of
    ``table_text``), so that pandas' tokenizer only ever sees rectangular,
    unquoted rows. Quoted fields (``"12.5"``) are read by the csv module
    instead when the text has a double quote. Blank lines are skipped.
    Returns (frame, data rows, malformed rows).
    """
    lines = table_text.split("\n")
    if sep is not None and '"' in table_text:
        return _read_quoted_rows(lines, path, sep, n_fields, first_line, warnings)
    if sep is None:  # runs of blanks/tabs; rebuilt with one blank so pandas splits exactly the same
        lines = [" ".join([p for p in ln.replace("\t", " ").split(" ") if p]) for ln in lines]
        counts = [ln.count(" ") + 1 for ln in lines]
    else:
        counts = [ln.count(sep) + 1 for ln in lines]
    keep, blank, bad_at = [], 0, []
    for i, (ln, c) in enumerate(zip(lines, counts)):
        if not ln.strip():
            blank += 1
        elif c == n_fields and "\x00" not in ln:
            keep.append(ln)
        else:
            bad_at.append(first_line + i)
    n_rows = len(lines) - blank
    _warn_malformed(path, bad_at, n_fields, warnings)
    if not keep:
        return pd.DataFrame(columns=range(n_fields)), n_rows, len(bad_at)
    try:
        df = pd.read_csv(io.StringIO("\n".join(keep)), sep=" " if sep is None else sep, header=None,
                         names=list(range(n_fields)), dtype=str, keep_default_na=False,
                         skip_blank_lines=False, quoting=csv.QUOTE_NONE, index_col=False, engine="c")
    except (pd.errors.ParserError, ValueError) as exc:  # not expected after the checks above
        raise TrialDataError(f"malformed table near line {first_line}: {exc}", path=path,
                             reason="too_few_valid_lines") from None
    if len(df) != len(keep):
        raise TrialDataError(f"malformed table: {len(keep)} rows read as {len(df)}", path=path,
                             reason="too_few_valid_lines")
    return df, n_rows, len(bad_at)


def _warn_malformed(path: str, bad_at: list[int], n_fields: int, warnings: list[str]) -> None:
    if bad_at:
        warnings.append(f"{path}: {len(bad_at)} malformed rows dropped (not {n_fields} fields; first "
                        f"at line {bad_at[0]})")


def _read_quoted_rows(lines: list[str], path: str, sep: str, n_fields: int, first_line: int,
                      warnings: list[str]) -> tuple[pd.DataFrame, int, int]:
    """:func:`_read_rows` for text with CSV quoting: every line split by the csv module.

    One reader over all lines (a C loop); a quote left open on a line would make
    the reader run on into the next lines, so then each line is split alone
    (:func:`_split`: a line with an unbalanced quote is split as it is, and the
    field with the stray quote is an unparseable value).
    """
    rows = list(csv.reader(lines, delimiter=sep, quotechar='"'))
    if len(rows) != len(lines):
        rows = [_split(ln, sep) for ln in lines]
    keep, blank, bad_at = [], 0, []
    for i, (ln, row) in enumerate(zip(lines, rows)):
        if not ln.strip():
            blank += 1
        elif len(row) == n_fields and "\x00" not in ln:
            keep.append(row)
        else:
            bad_at.append(first_line + i)
    _warn_malformed(path, bad_at, n_fields, warnings)
    df = pd.DataFrame(keep, columns=range(n_fields), dtype=str) if keep else pd.DataFrame(columns=range(n_fields))
    return df, len(lines) - blank, len(bad_at)


def read_canonical_csv(data: bytes, path: str) -> TabularRead:
    """Read the canonical CSV: ``timestamp`` (ISO-8601 UTC) or ``t_s`` [s], ``heading_deg``,
    ``rudder_deg``, ``rot_deg_min`` or ``yaw_rate_deg_s``, ``sog_kn`` (more in
    :data:`~seatrial.ingest.formats.CANONICAL_CSV_COLUMNS`)."""
    warnings: list[str] = []
    text = _text(data, "utf-8-sig", path)
    first, _, table_text = text.partition("\n")
    first = first.strip()
    names = [c.strip().strip('"') for c in _split(first, ",")]
    if "heading_deg" not in names and "rudder_deg" not in names:
        raise TrialDataError(f"not a canonical CSV: header {first[:80]!r} (expected "
                             "timestamp,heading_deg,rudder_deg,rot_deg_min,sog_kn; other exports "
                             "need `format = \"NAME\"` in the sidecar)", path=path, field="header",
                             reason="unsupported_type")
    table_text = _drop_truncated(table_text, path, warnings, len(names), ",")
    df, n, n_malformed = _read_rows(table_text, path, ",", len(names), 2, warnings)
    _need_rows(n, path)
    pos: dict[str, int] = {}
    for i, c in enumerate(names):
        pos.setdefault(c, i)  # a repeated name: the first column
    if "timestamp" in pos:
        ts = pd.to_datetime(df[pos["timestamp"]].str.strip(), utc=True, errors="coerce", format="ISO8601")
        t = _ts_seconds(ts)
        tfield = "timestamp"
    elif "t_s" in pos:
        t = _numeric(df[pos["t_s"]])
        tfield = "t_s"
    else:
        raise TrialDataError("no time column (`timestamp` or `t_s`)", path=path, field="timestamp",
                             reason="no_time_source")
    sig: dict[str, np.ndarray] = {}
    fields = {"time": tfield}
    yaw_unit, rudder_unit = "deg/s", "deg"
    for col, (target, unit) in CANONICAL_CSV_COLUMNS.items():
        if col in pos and target not in sig:
            sig[target] = _numeric(df[pos[col]]) * UNITS[unit][1]
            fields[target] = col
            if target == "yaw_rate":
                yaw_unit = unit
            elif target == "rudder":
                rudder_unit = unit
    bad = ~np.isfinite(t)
    if "heading" in sig:
        bad |= ~np.isfinite(sig["heading"])
    raw = _raw(t, sig, fields, heading_wrapped=True, rudder_sign=1.0, yaw_unit=yaw_unit,
               sign_hint="negate the rudder_deg column of the export", rudder_unit=rudder_unit,
               rudder_unit_hint='declare unit = "rad" in the format file (or name the canonical '
                                'CSV column rudder_rad)')
    return TabularRead(raw=raw, lines_total=n, lines_bad=int(bad.sum()) + n_malformed, warnings=warnings)


def _need_rows(n: int, path: str) -> None:
    """TrialDataError ``no_samples`` for a table with a header and no data row (was: 'no
    heading signal', which sent the user looking for a column that is there)."""
    if n == 0:
        raise TrialDataError("no data rows after the header (the export holds no samples)", path=path,
                             field="rows", reason="no_samples")


def _ts_seconds(ts: pd.Series) -> np.ndarray:
    """UTC seconds since 1970 of a tz-aware datetime Series (NaN for NaT)."""
    vals = ts.dt.tz_convert("UTC").dt.tz_localize(None).to_numpy(dtype="datetime64[us]")
    out = vals.astype(np.int64).astype(np.float64) / 1e6
    out[np.isnat(vals)] = np.nan
    return out


def _raw(t, sig, fields, heading_wrapped, rudder_sign, yaw_unit, sign_hint, rudder_unit="deg",
         rudder_unit_hint='declare unit = "rad" in the format file') -> RawSignals:
    key = {"heading": "heading_deg", "rudder": "rudder_deg", "yaw_rate": "yaw_rate_deg_s",
           "sog": "sog_mps", "stw": "stw_mps", "cog": "cog_deg", "lat": "lat_deg", "lon": "lon_deg",
           "x": "x_m", "y": "y_m", "u": "u_mps", "v": "v_mps", "set_heading": "set_heading_deg",
           **WIND_TARGETS}
    stw = sig.get("stw")
    if stw is None and "u" in sig:
        stw = np.hypot(sig["u"], sig["v"]) if "v" in sig else np.abs(sig["u"])
        fields["stw"] = "+".join(fields[k] for k in ("u", "v") if k in fields)
    out_fields = {key[k]: v for k, v in fields.items() if k in key}
    out_fields["time"] = fields.get("time", "time")
    return RawSignals(time_s=t, heading_deg=sig.get("heading"), rudder_deg=sig.get("rudder"),
                      yaw_rate_deg_s=sig.get("yaw_rate"), sog_mps=sig.get("sog"), stw_mps=stw,
                      cog_deg=sig.get("cog"), lat_deg=sig.get("lat"), lon_deg=sig.get("lon"),
                      set_heading_deg=sig.get("set_heading"),
                      x_m=sig.get("x"), y_m=sig.get("y"), u_mps=sig.get("u"), v_mps=sig.get("v"),
                      **{col: sig.get(target) for target, col in WIND_TARGETS.items()},
                      heading_wrapped=heading_wrapped, rudder_sign=rudder_sign, fields=out_fields,
                      yaw_rate_unit=yaw_unit, sign_hint=sign_hint, rudder_unit=rudder_unit,
                      rudder_unit_hint=rudder_unit_hint)


def read_with_format(data: bytes, path: str, spec: FormatSpec, date: str | None = None,
                     encoding: str | None = None) -> TabularRead:
    """Read an export described by ``spec`` (a format file); ``date`` is the sidecar date
    (ISO, used when the time base is an interval or seconds with ``epoch = "date"``);
    ``encoding`` overrides the format's (the bytes were transcoded from a BOM's encoding)."""
    warnings: list[str] = []
    text = _text(data, encoding or spec.encoding, path).lstrip("\ufeff")
    sep = None if spec.delimiter == "whitespace" else spec.delimiter
    lines = text.split("\n", spec.skip_lines + 1)
    if len(lines) <= spec.skip_lines:
        raise TrialDataError(f"only {len(lines)} lines; the format skips {spec.skip_lines} title lines",
                             path=path, field="skip_lines", reason="too_short")
    body = lines[spec.skip_lines] if len(lines) > spec.skip_lines else ""
    rest = lines[spec.skip_lines + 1] if len(lines) > spec.skip_lines + 1 else ""
    names: list[str] | None = None
    if spec.header:
        names = [c.strip() for c in _split(body, sep)]
        table_text = rest
    else:
        table_text = body + ("\n" + rest if rest else "")
    n_fields = len(names) if names else None
    if n_fields is None:
        first_data = next((ln for ln in table_text.split("\n", 50) if ln.strip()), "")
        n_fields = len(_split(first_data, sep))
    table_text = _drop_truncated(table_text, path, warnings, n_fields, sep)
    first_line = spec.skip_lines + (2 if spec.header else 1)
    df, n, n_malformed = _read_rows(table_text, path, sep, max(n_fields, 1), first_line, warnings)
    _need_rows(n, path)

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
            try:
                ts = pd.to_datetime(s, format=tspec.format, utc=True, errors="coerce")
            except ValueError as exc:  # a directive pandas does not take (formats.parse_format checks Python's)
                raise TrialDataError(f"time format {tspec.format!r} of format '{spec.name}' cannot be used: {exc}",
                                     path=path, field="time.format", reason="bad_format_file") from None
            t = _ts_seconds(ts)
        else:
            t = number(s) + _epoch(tspec.epoch, date, path, warnings, spec.name)
        fields["time"] = str(lbl)
    bad = ~np.isfinite(t) | ~np.isfinite(sig["heading"])
    raw = _raw(t, sig, fields, heading_wrapped=spec.columns["heading"].wrapped, rudder_sign=1.0,
               yaw_unit=spec.columns["yaw_rate"].unit if "yaw_rate" in spec.columns else "deg/s",
               sign_hint=f"flip `sign` of [columns.rudder] in {spec.path or spec.name + '.toml'}",
               rudder_unit=spec.columns["rudder"].unit,
               rudder_unit_hint=f'declare unit = "rad" in the format file ([columns.rudder] of '
                                f'{spec.path or spec.name + ".toml"})')
    return TabularRead(raw=raw, lines_total=n, lines_bad=int(bad.sum()) + n_malformed, warnings=warnings)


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
