"""Named SQL queries (``sql/queries/*.sql``), ad-hoc SQL and trace lookup, read-only on fleet.duckdb.

A named query's header: the first ``--`` line is its description, then one line per parameter,
``-- param NAME[ = DEFAULT]: description``; the SQL reads it as the DuckDB prepared parameter
``$NAME`` (a parameter without default is NULL when not given: the query reads that as "all").
The report's own statements (``sql/report/*.sql``, :func:`report_sql`) have the same header,
plus ``-- slot NAME = DEFAULT: description`` lines for the few parts Python fills in.
Results come back as Arrow tables, so csv / json / parquet output is written unrounded with the
database's types (``write_result``); the CLI's ``table`` format is the only rounded one.
"""

from __future__ import annotations

import datetime as _dt
import decimal
import functools
import itertools
import json
import math
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import duckdb
import pandas as pd

from seatrial.common import resources
from seatrial.common.errors import SeatrialError
from seatrial.store import db

__all__ = ["FORMATS", "NamedQuery", "QUERIES_DIR", "QueryParam", "QueryUsageError", "REPORT_SQL_DIR", "bind_params",
           "describe_params", "execute", "find_trial", "list_queries", "load_query", "parse_params", "report_sql",
           "run_named", "run_query", "to_csv", "to_json", "trace_for", "write_result"]

QUERIES_DIR = resources.SQL_DIR / "queries"
#: the statements the report, the run digest and the on-demand trace read with (not named queries
#: of ``seatrial query``: they are the code's own, loaded by :func:`report_sql`)
REPORT_SQL_DIR = resources.SQL_DIR / "report"
FORMATS = ("table", "csv", "json", "parquet")

# a parameter line of a named query's header: ``-- param NAME[ = DEFAULT]: description``; a
# parameter without a default is NULL when not given (the query reads that as "no filter")
_PARAM_RE = re.compile(r"^--\s*param\s+([A-Za-z_][A-Za-z0-9_]*)\s*(?:=\s*([^:]*?))?\s*:\s*(.*?)\s*$")
# a slot line of a report statement's header: ``-- slot NAME = DEFAULT: description``; the SQL has
# ``{NAME}`` where Python puts a piece of SQL (an expression for a column an older database lacks)
_SLOT_RE = re.compile(r"^--\s*slot\s+([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*?)\s*:\s+(.*?)\s*$")


class QueryUsageError(SeatrialError, ValueError):
    """A named query, parameter or output format that does not exist, or a malformed
    ``NAME=VALUE``: a usage error (the CLI exits 2)."""


@dataclass(frozen=True)
class QueryParam:
    """One ``$name`` parameter of a named query: its default (None = NULL, no filter)."""

    name: str
    default: str | None
    description: str


@dataclass(frozen=True)
class NamedQuery:
    name: str
    description: str
    params: tuple[QueryParam, ...]
    sql: str
    #: the ``-- slot`` lines of a report statement (sql/report/): ``{NAME}`` pieces of SQL, their defaults
    slots: tuple[QueryParam, ...] = ()


def _description(lines: list[str]) -> str:
    first = next((ln for ln in lines if ln.strip()), "")
    desc = first[2:].strip() if first.startswith("--") else ""
    if desc.lower().startswith("description:"):
        desc = desc[len("description:"):].strip()
    return desc


def load_query(name: str, folder: Path = QUERIES_DIR) -> NamedQuery:
    """The named query ``sql/queries/<name>.sql`` (``folder``: another folder of ``sql/``, e.g.
    :data:`REPORT_SQL_DIR`): description (first ``--`` line), the parameters of its header
    (``-- param NAME[ = DEFAULT]: text``), its slots (``-- slot NAME = DEFAULT: text``) and its SQL."""
    f = folder / f"{name}.sql"
    if not f.is_file():
        known = ", ".join(n for n, _ in list_queries(folder))
        where = "" if folder == QUERIES_DIR else f" in {folder}"
        raise SeatrialError(f"no named query '{name}'{where}; known: {known}")
    sql = f.read_text()
    lines = sql.splitlines()
    params, slots = [], []
    for ln in itertools.takewhile(lambda x: x.strip().startswith("--"), lines):
        m = _PARAM_RE.match(ln.strip())
        if m:
            params.append(QueryParam(m.group(1), m.group(2) or None, m.group(3)))
        m = _SLOT_RE.match(ln.strip())
        if m:
            slots.append(QueryParam(m.group(1), m.group(2), m.group(3)))
    return NamedQuery(name=name, description=_description(lines), params=tuple(params), sql=sql,
                      slots=tuple(slots))


def list_queries(folder: Path = QUERIES_DIR) -> list[tuple[str, str]]:
    """(name, one-line description) for every named query (of ``folder``); the description is
    the first ``-- `` comment line of the file."""
    return [(f.stem, _description(f.read_text().splitlines())) for f in sorted(folder.glob("*.sql"))]


@functools.cache
def _report_query(name: str) -> NamedQuery:
    return load_query(name, REPORT_SQL_DIR)


def report_sql(name: str, **slots: str) -> str:
    """The statement ``sql/report/<name>.sql``, its ``{NAME}`` slots filled with ``slots`` (a
    slot not given keeps the default of its ``-- slot NAME = DEFAULT`` header line). Its
    ``$name`` parameters are DuckDB's: ``con.execute(report_sql("x"), {"name": value})``. A
    slot the file does not declare is a SeatrialError (a typo would leave ``{NAME}`` in the SQL)."""
    q = _report_query(name)
    declared = {s.name: s.default for s in q.slots}
    unknown = sorted(set(slots) - set(declared))
    if unknown:
        raise SeatrialError(f"sql/report/{name}.sql has no slot {', '.join(unknown)} "
                            f"(its slots: {', '.join(declared) or 'none'})")
    sql = q.sql
    for slot, default in declared.items():
        sql = sql.replace(f"{{{slot}}}", slots.get(slot, default or ""))
    return sql


def describe_params(q: NamedQuery) -> str:
    """``vessel, method=output_error`` (what ``seatrial query --list`` prints)."""
    return ", ".join(p.name if p.default is None else f"{p.name}={p.default}" for p in q.params)


def parse_params(items: Iterable[str] | None) -> dict[str, str]:
    """``["vessel=cargo-a", ...]`` -> ``{"vessel": "cargo-a"}``; a malformed item, an empty or
    invalid name, or a name given twice is a QueryUsageError."""
    out: dict[str, str] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            raise QueryUsageError(f"--param '{item}': expected NAME=VALUE (NAME a letter or _ then letters, "
                                  f"digits, _), e.g. --param vessel=cargo-a")
        if name in out:
            raise QueryUsageError(f"--param {name} given twice")
        out[name] = value
    return out


def bind_params(q: NamedQuery, given: Mapping[str, str]) -> dict[str, str | None]:
    """Every parameter of ``q``: the given value, else its default (None = NULL); a name ``q``
    does not take is a QueryUsageError that lists the ones it takes."""
    known = {p.name: p for p in q.params}
    unknown = sorted(set(given) - set(known))
    if unknown:
        takes = ", ".join(f"{p.name} ({p.description})" for p in q.params) or "no parameters"
        raise QueryUsageError(f"query '{q.name}' has no parameter {', '.join(unknown)}; it takes {takes}")
    return {n: given.get(n, p.default) for n, p in known.items()}


def _open(out_dir: Path):
    path = Path(out_dir) / db.DB_NAME
    if not path.exists():
        raise SeatrialError(f"{path}: no database here; run `seatrial run ARCHIVE --out {out_dir}` first")
    return db.connect(path, read_only=True, verify=True)


def execute(sql: str, out_dir: Path, params: Mapping[str, object] | None = None, *, what: str = "SQL"):
    """Run ``sql`` (with ``$name`` parameters ``params``) on a read-only connection to
    ``out_dir/fleet.duckdb``; returns a ``pyarrow.Table`` with the database's types and full
    precision. A failing statement (syntax, unknown name, a write on the read-only database,
    a missing parameter) is a SeatrialError naming ``what`` and DuckDB's message."""
    con = _open(out_dir)
    try:
        try:
            rel = con.sql(sql, params=dict(params) if params else None)
            if rel is None:  # not a query (e.g. SET): nothing to show
                import pyarrow as pa

                return pa.table({})
            return rel.to_arrow_table()
        except duckdb.Error as exc:
            raise SeatrialError(f"{what} failed: {str(exc).strip()}") from None
    finally:
        con.close()


def run_named(name: str, out_dir: Path, params: Mapping[str, str] | None = None):
    """The named query ``name`` with ``params`` (see ``bind_params``) as a ``pyarrow.Table``."""
    q = load_query(name)
    return execute(q.sql, out_dir, bind_params(q, params or {}), what=f"query '{name}'")


def run_query(name: str, out_dir: Path, params: Mapping[str, str] | None = None) -> pd.DataFrame:
    """The named query ``name`` as a DataFrame."""
    return run_named(name, out_dir, params).to_pandas()


def _json_value(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None  # JSON has no NaN / inf
    if isinstance(v, (_dt.date, _dt.datetime, _dt.time)):
        return v.isoformat()
    if isinstance(v, _dt.timedelta):
        return v.total_seconds()
    if isinstance(v, decimal.Decimal):
        return str(v)
    if isinstance(v, (bytes, bytearray)):
        return v.hex()
    if isinstance(v, list):
        return [_json_value(x) for x in v]
    if isinstance(v, dict):
        return {k: _json_value(x) for k, x in v.items()}
    return v


def to_csv(table) -> str:
    """CSV of ``table``: floats in Python's shortest round-trip form (never rounded), dates and
    timestamps in ISO 8601, NULL as an empty field."""
    return table.to_pandas().to_csv(index=False)


def to_json(table) -> str:
    """A JSON array of records: floats written in full (shortest round-trip repr), NULL, NaN and
    inf as null, dates and timestamps in ISO 8601, DECIMAL as a string."""
    rows = [{k: _json_value(v) for k, v in r.items()} for r in table.to_pylist()]
    return json.dumps(rows, indent=1, ensure_ascii=False)


def write_result(table, fmt: str, output: Path | None, stream=None) -> None:
    """Write ``table`` as ``fmt`` (csv, json or parquet) to ``output``, or csv/json to ``stream``
    (stdout) when no output is given. Parquet keeps the database types (DATE, TIMESTAMPTZ,
    DOUBLE) and needs ``output``."""
    if fmt not in FORMATS or fmt == "table":
        raise QueryUsageError(f"--format {fmt!r}: must be one of {', '.join(FORMATS)}")
    if fmt == "parquet":
        if output is None:
            raise QueryUsageError("--format parquet writes a file: give --output FILE.parquet")
        import pyarrow.parquet as pq

        pq.write_table(table, str(output))
        return
    text = to_csv(table) if fmt == "csv" else to_json(table) + "\n"
    if output is not None:
        Path(output).write_text(text, encoding="utf-8")
    else:
        (stream or sys.stdout).write(text)


def find_trial(con, trial_id: str, vessel_id: str | None = None) -> tuple[str, str]:
    """The (vessel_id, trial_id) of a trial. A trial id names a trial only within its vessel;
    without ``vessel_id`` a trial id that exactly one vessel has is accepted, one that several
    vessels have is an error listing them."""
    if vessel_id is not None:
        row = con.execute("SELECT vessel_id, trial_id FROM trials WHERE vessel_id = ? AND trial_id = ?",
                          [vessel_id, trial_id]).fetchone()
        if row is None:
            known = [r[0] for r in con.execute("SELECT vessel_id FROM trials WHERE trial_id = ? "
                                               "ORDER BY vessel_id", [trial_id]).fetchall()]
            hint = f"; vessels with a trial '{trial_id}': {', '.join(known)}" if known else ""
            raise SeatrialError(f"no trial '{trial_id}' of vessel '{vessel_id}'{hint}")
        return row
    rows = con.execute("SELECT vessel_id, trial_id FROM trials WHERE trial_id = ? ORDER BY vessel_id",
                       [trial_id]).fetchall()
    if not rows:
        raise SeatrialError(f"no trial '{trial_id}' in any vessel")
    if len(rows) > 1:
        raise SeatrialError(f"trial id '{trial_id}' is ambiguous: {len(rows)} vessels have it "
                            f"({', '.join(r[0] for r in rows)}); give the vessel too: "
                            f"seatrial show VESSEL {trial_id}")
    return rows[0]


def trace_for(trial_id: str, out_dir: Path, vessel_id: str | None = None) -> Path:
    """The trace (.rrd) of trial (``vessel_id``, ``trial_id``); see ``find_trial``."""
    con = _open(out_dir)
    try:
        try:
            vessel_id, trial_id = find_trial(con, trial_id, vessel_id)
        except SeatrialError as exc:
            raise SeatrialError(f"{exc} ({Path(out_dir) / db.DB_NAME})") from None
        row = con.execute("SELECT vessel_id, trace_path FROM trials WHERE vessel_id = ? AND trial_id = ?",
                          [vessel_id, trial_id]).fetchone()
    finally:
        con.close()
    if row[1] is None:
        raise SeatrialError(f"trial '{trial_id}' of vessel '{vessel_id}' has no trace: make one with "
                            f"`seatrial trace {vessel_id} {trial_id} --out {out_dir}` (a run traces only new or "
                            f"changed trials: all of them with `--traces all`, by default (`flagged`) "
                            f"those that fail IMO, have a large model gap or a warning)")
    path = Path(out_dir) / row[1]
    if not path.exists():
        raise SeatrialError(f"{path}: the trace file is missing; rerun `seatrial run` to rebuild it")
    return path
