"""Declarative format files ``schemas/formats/NAME.toml`` (one per foreign logger export).

A format file describes a delimited text export; adding a logger means adding
one such file, no code. Keys::

    name = "bridgelog_eu"            # must equal the file stem
    description = "..."
    encoding = "utf-8"               # optional (default utf-8)
    delimiter = ";"                  # a character, or "whitespace" (runs of blanks/tabs)
    decimal = ","                    # optional (default ".")
    skip_lines = 2                   # lines before the header (or before the data when header = false)
    header = true                    # whether a line of column names follows

    [time]                           # exactly one time base:
    column = "Zeit"                  #   a column (name or 0-based position) ...
    format = "%d.%m.%Y %H:%M:%S,%f"  #   ... parsed with this strptime format (UTC), or
    # unit = "s"                     #   ... holding seconds since `epoch`, or
    # interval_s = 0.1353            #   a fixed sample interval (row index × interval)
    # epoch = "1970-01-01T00:00:00Z" #   start for seconds / interval: an ISO time or "date" (the sidecar date)

    [columns.heading]                # targets: heading, rudder, yaw_rate, sog, stw, u, v, cog, lat, lon, x, y,
                                     #   set_heading, wind_rel_speed, wind_rel_angle, wind_true_speed, wind_true_dir
    name = "Kurs [°]"                # or position = 4 (0-based)
    unit = "deg"                     # see UNITS (angles: "deg" or "rad")
    sign = 1                         # optional: -1 when the export's positive is ours negative
    wrapped = true                   # heading only: false when it is already continuous (any range)

``u``/``v`` (surge and sway speed) give the speed through water ``hypot(u, v)`` and are kept as
``u_mps``/``v_mps``; ``x``/``y`` [m] are positions in the logger's local frame (``x_m``/``y_m``:
x along the heading-0 direction, y 90° clockwise of it), used by the turning tests. The wind targets
map to the canonical wind columns (:data:`WIND_TARGETS`; where the wind comes from: the relative
angle from the bow, clockwise, the true direction from north; seatrial.ingest.wind).
"""

from __future__ import annotations

import codecs
import datetime
import math
import tomllib
from dataclasses import dataclass, field

import pandas as pd

from seatrial.common.errors import TrialDataError

# the format search path lives in common.resources (the driver's scan needs it without ingest)
from seatrial.common.resources import find_format, format_folders
from seatrial.physics.units import KNOT

__all__ = ["CANONICAL_CSV_COLUMNS", "ColumnSpec", "FormatSpec", "TARGETS", "TimeSpec", "UNITS", "WIND_TARGETS",
           "load_format", "parse_format"]

# unit name -> (quantity, factor to the canonical unit)
UNITS: dict[str, tuple[str, float]] = {
    "deg": ("angle", 1.0),
    "rad": ("angle", 180.0 / math.pi),
    "deg/s": ("rate", 1.0),
    "deg/min": ("rate", 1.0 / 60.0),
    "rad/s": ("rate", 180.0 / math.pi),
    "m/s": ("speed", 1.0),
    "kn": ("speed", KNOT),
    "km/h": ("speed", 1.0 / 3.6),
    "m": ("length", 1.0),
}
TARGETS: dict[str, str] = {  # target -> quantity
    "heading": "angle", "rudder": "angle", "yaw_rate": "rate", "sog": "speed", "stw": "speed",
    "u": "speed", "v": "speed", "cog": "angle", "lat": "angle", "lon": "angle",
    "set_heading": "angle",  # the autopilot's set heading (issue #23)
    "x": "length", "y": "length",  # positions in a local frame (x_m, y_m; seatrial.turning)
}
# wind (issue #22; seatrial.ingest.wind, docs/conventions.md §2 "Wind"): where the wind comes from;
# the relative angle from the bow, clockwise (+ = from starboard); the true direction from north
WIND_TARGETS: dict[str, str] = {  # target -> canonical column
    "wind_rel_speed": "wind_rel_speed_mps", "wind_rel_angle": "wind_rel_angle_deg",
    "wind_true_speed": "wind_true_speed_mps", "wind_true_dir": "wind_true_dir_deg",
}
TARGETS.update({"wind_rel_speed": "speed", "wind_rel_angle": "angle", "wind_true_speed": "speed",
                "wind_true_dir": "angle"})


@dataclass(frozen=True)
class ColumnSpec:
    """Where a signal is in the export and how to convert it to canonical units and sign."""

    target: str
    name: str | None = None  # header name
    position: int | None = None  # 0-based column position
    unit: str = "deg"
    sign: float = 1.0
    wrapped: bool = True  # heading only

    @property
    def factor(self) -> float:
        """Multiplier to the canonical unit (deg, deg/s, m/s), sign included."""
        return UNITS[self.unit][1] * self.sign

    @property
    def label(self) -> str:
        return self.name if self.name is not None else f"column {self.position}"


@dataclass(frozen=True)
class TimeSpec:
    """Time base: a column parsed with ``format``, a seconds column, or a fixed interval [s]."""

    column: str | int | None = None
    format: str | None = None
    unit: str | None = None  # "s" for a seconds column
    interval_s: float | None = None
    epoch: str = "1970-01-01T00:00:00Z"  # ISO time, or "date" = the sidecar's date


@dataclass(frozen=True)
class FormatSpec:
    """A parsed and validated format file."""

    name: str
    delimiter: str
    decimal: str = "."
    skip_lines: int = 0
    header: bool = True
    encoding: str = "utf-8"
    time: TimeSpec = field(default_factory=TimeSpec)
    columns: dict[str, ColumnSpec] = field(default_factory=dict)
    description: str = ""
    path: str = ""


def _bad(msg: str, path: str, key: str | None = None) -> TrialDataError:
    return TrialDataError(msg, path=path, field=key, reason="bad_format_file")


def parse_format(data: dict, path: str) -> FormatSpec:
    """Validate a parsed format-file mapping; raise TrialDataError(bad_format_file) naming the key.

    One validator per section, in the order of the file: the top-level keys, ``[time]``,
    ``[columns.*]``, then the encoding.
    """
    name, delim, decimal, skip, header = _check_top_level(data, path)
    time = _parse_time(data.get("time"), header, path)
    columns = _parse_columns(data.get("columns"), header, path)
    encoding = _check_encoding(data, path)
    return FormatSpec(name=name, delimiter=delim, decimal=decimal, skip_lines=skip, header=header,
                      encoding=encoding, time=time, columns=columns,
                      description=str(data.get("description", "")), path=path)


_TOP_KEYS = {"name", "description", "encoding", "delimiter", "decimal", "skip_lines", "header", "time", "columns"}
_TIME_KEYS = {"column", "format", "unit", "interval_s", "epoch"}
_COLUMN_KEYS = {"name", "position", "unit", "sign", "wrapped"}
_DEFAULT_UNIT = {"angle": "deg", "rate": "deg/s", "speed": "m/s", "length": "m"}  # quantity -> unit


def _check_top_level(data: dict, path: str) -> tuple[str, str, str, int, bool]:
    """The top-level keys: none unknown; name, delimiter, decimal, skip_lines, header."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _bad(f"unknown key(s) {sorted(unknown)}; known: {sorted(_TOP_KEYS)}", path, sorted(unknown)[0])
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise _bad("is required (a non-empty string)", path, "name")
    delim = data.get("delimiter")
    if not isinstance(delim, str) or not (delim == "whitespace" or len(delim) == 1):
        raise _bad(f"must be one character or \"whitespace\", got {delim!r}", path, "delimiter")
    decimal = data.get("decimal", ".")
    if decimal not in (".", ","):
        raise _bad(f"must be \".\" or \",\", got {decimal!r}", path, "decimal")
    skip = data.get("skip_lines", 0)
    if not isinstance(skip, int) or skip < 0:
        raise _bad(f"must be a non-negative integer, got {skip!r}", path, "skip_lines")
    header = data.get("header", True)
    if not isinstance(header, bool):
        raise _bad(f"must be true or false, got {header!r}", path, "header")
    return name, delim, decimal, skip, header


def _parse_time(tt: object, header: bool, path: str) -> TimeSpec:
    """The ``[time]`` table: exactly one time base (a column with a format or seconds, or an
    interval), a column name only with a header, a known strptime format, an epoch."""
    if not isinstance(tt, dict):
        raise _bad("a [time] table is required", path, "time")
    tunknown = set(tt) - _TIME_KEYS
    if tunknown:
        raise _bad(f"unknown key(s) {sorted(tunknown)}", path, f"time.{sorted(tunknown)[0]}")
    interval = tt.get("interval_s")
    if interval is not None and (not isinstance(interval, (int, float)) or interval <= 0):
        raise _bad(f"must be a positive number of seconds, got {interval!r}", path, "time.interval_s")
    col = tt.get("column")
    if interval is None:
        _check_time_column(tt, path)
    if not header and isinstance(col, str):
        raise _bad("a column name needs `header = true`; use a 0-based position", path, "time.column")
    _check_time_format(tt.get("format"), path)
    _check_epoch(str(tt.get("epoch", "1970-01-01T00:00:00Z")), path)
    return TimeSpec(column=col, format=tt.get("format"), unit=tt.get("unit"),
                    interval_s=float(interval) if interval is not None else None,
                    epoch=str(tt.get("epoch", "1970-01-01T00:00:00Z")))


def _check_time_column(tt: dict, path: str) -> None:
    """A time base with no ``interval_s``: a ``column`` with exactly one of ``format`` or ``unit = "s"``."""
    if tt.get("column") is None:
        raise _bad("needs `column` (with `format` or `unit = \"s\"`) or `interval_s`", path, "time")
    if (tt.get("format") is None) == (tt.get("unit") is None):
        raise _bad("give exactly one of `format` (strptime) or `unit = \"s\"`", path, "time")
    if tt.get("unit") not in (None, "s"):
        raise _bad(f"only \"s\" is supported, got {tt.get('unit')!r}", path, "time.unit")


def _check_epoch(epoch: str, path: str) -> None:
    """``time.epoch``: an ISO 8601 time, or ``"date"`` (the sidecar's date)."""
    if epoch == "date":
        return
    try:
        pd.Timestamp(epoch)
    except (ValueError, TypeError) as exc:
        raise _bad(f"must be an ISO 8601 time (e.g. \"2026-03-02T10:00:00Z\") or \"date\" (the sidecar's "
                   f"date), got {epoch!r} ({exc})", path, "time.epoch") from None


def _parse_columns(cols_in: object, header: bool, path: str) -> dict[str, ColumnSpec]:
    """The ``[columns.<target>]`` tables: at least one, each valid, heading and rudder among them."""
    if not isinstance(cols_in, dict) or not cols_in:
        raise _bad("a [columns.<target>] table per signal is required", path, "columns")
    columns = {target: _parse_column(target, spec, header, path) for target, spec in cols_in.items()}
    for needed in ("heading", "rudder"):
        if needed not in columns:
            raise _bad(f"a [columns.{needed}] table is required", path, f"columns.{needed}")
    return columns


def _parse_column(target: str, spec: object, header: bool, path: str) -> ColumnSpec:
    """One ``[columns.<target>]`` table: a known target; a name (with a header) or a position;
    a unit of the target's quantity; a sign of 1 or -1; ``wrapped`` true or false."""
    key = f"columns.{target}"
    if target not in TARGETS:
        raise _bad(f"unknown target; known: {sorted(TARGETS)}", path, key)
    if not isinstance(spec, dict):
        raise _bad("must be a table", path, key)
    sunknown = set(spec) - _COLUMN_KEYS
    if sunknown:
        raise _bad(f"unknown key(s) {sorted(sunknown)}", path, f"{key}.{sorted(sunknown)[0]}")
    cname, pos = spec.get("name"), spec.get("position")
    if (cname is None) == (pos is None):
        raise _bad("give exactly one of `name` or `position`", path, key)
    if cname is not None and not header:
        raise _bad("a column name needs `header = true`; use `position`", path, f"{key}.name")
    if pos is not None and (not isinstance(pos, int) or pos < 0):
        raise _bad(f"must be a 0-based integer, got {pos!r}", path, f"{key}.position")
    quantity = TARGETS[target]
    unit = spec.get("unit", _DEFAULT_UNIT[quantity])
    if unit not in UNITS or UNITS[unit][0] != quantity:
        ok = sorted(u for u, (q, _) in UNITS.items() if q == quantity)
        raise _bad(f"unit {unit!r} does not fit {target}; one of {ok}", path, f"{key}.unit")
    sign = spec.get("sign", 1)
    if sign not in (1, -1):
        raise _bad(f"must be 1 or -1, got {sign!r}", path, f"{key}.sign")
    wrapped = spec.get("wrapped", True)
    if not isinstance(wrapped, bool):
        raise _bad(f"must be true or false, got {wrapped!r}", path, f"{key}.wrapped")
    return ColumnSpec(target=target, name=cname, position=pos, unit=unit, sign=float(sign), wrapped=wrapped)


def _check_encoding(data: dict, path: str) -> str:
    """``encoding``: a Python codec name (default utf-8)."""
    encoding = str(data.get("encoding", "utf-8"))
    try:
        codecs.lookup(encoding)
    except LookupError:
        raise _bad(f"unknown encoding {encoding!r} (Python's codec names: utf-8, latin-1, cp1252, utf-16, ...)",
                   path, "encoding") from None
    return encoding


def _check_time_format(fmt, path: str) -> None:
    """A strptime ``format`` must be a string whose every ``%`` directive Python knows (a bad
    one, ``%Q``, raised ValueError deep in pandas: an internal error of every file)."""
    if fmt is None:
        return
    if not isinstance(fmt, str) or not fmt:
        raise _bad(f"must be a strptime format string, got {fmt!r}", path, "time.format")
    import _strptime

    try:
        _strptime._strptime_datetime(datetime.datetime, "", fmt)
    except ValueError as exc:
        if "directive" in str(exc) or "stray %" in str(exc):
            raise _bad(f"{exc}; see Python's strptime format codes", path, "time.format") from None


def load_format(name: str, formats_dir=None) -> FormatSpec:
    """Read and validate ``NAME.toml`` from the first folder of the search path ``formats_dir``
    that holds it (:func:`format_search_path`; default the built-in ``schemas/formats/``)."""
    path = find_format(name, formats_dir)
    if path is None:
        dirs = format_folders(formats_dir)
        have = sorted({p.stem for d in dirs if d.is_dir() for p in d.glob("*.toml")})
        where = ", ".join(str(d) for d in dirs)
        raise _bad(f"format file not found: {name}.toml in {where} (known formats: {have})",
                   str(dirs[0] / f"{name}.toml"), "format")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a UTF-8 BOM is accepted
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise _bad(f"not valid TOML: {exc}", str(path)) from None
    spec = parse_format(data, str(path))
    if spec.name != name:
        raise _bad(f"'{spec.name}' must equal the file name '{name}'", str(path), "name")
    return spec


# The canonical CSV (docs/conventions.md §3) as a built-in spec: header names, ISO timestamps or t_s.
CANONICAL_CSV_COLUMNS = {
    "heading_deg": ("heading", "deg"), "rudder_deg": ("rudder", "deg"), "rudder_rad": ("rudder", "rad"),
    "rot_deg_min": ("yaw_rate", "deg/min"), "yaw_rate_deg_s": ("yaw_rate", "deg/s"),
    "sog_kn": ("sog", "kn"), "sog_mps": ("sog", "m/s"), "stw_kn": ("stw", "kn"), "stw_mps": ("stw", "m/s"),
    "cog_deg": ("cog", "deg"), "lat_deg": ("lat", "deg"), "lon_deg": ("lon", "deg"),
    "set_heading_deg": ("set_heading", "deg"),
    "wind_rel_speed_mps": ("wind_rel_speed", "m/s"), "wind_rel_speed_kn": ("wind_rel_speed", "kn"),
    "wind_rel_angle_deg": ("wind_rel_angle", "deg"), "wind_true_speed_mps": ("wind_true_speed", "m/s"),
    "wind_true_speed_kn": ("wind_true_speed", "kn"), "wind_true_dir_deg": ("wind_true_dir", "deg"),
}
