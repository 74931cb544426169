"""The single DuckDB writer: schema from ``sql/``, version checks, upserts.

Only the driver process opens the database for writing (DuckDB allows one
writing process per file). Every table is created from the
files in ``sql/schema/`` (one statement per file, applied in name order); the
inline ``-- comment`` of each column becomes a ``COMMENT ON COLUMN`` so the
units live next to the data. Views come from ``sql/views/``.
"""

from __future__ import annotations

import contextlib
import os
import re
import weakref
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import duckdb
import pandas as pd
import pyarrow as pa

from seatrial.common.errors import SeatrialError
from seatrial.common.resources import SQL_DIR

__all__ = ["DB_NAME", "DatabaseError", "MIGRATIONS", "PREVIOUS_SUFFIX", "SANDBOX_CONFIG", "SCHEMA_VERSION",
           "STORAGE_VERSION", "STORAGE_VERSION_NUMBER", "TRIAL_KEY", "apply_schema", "apply_views", "check_integrity",
           "connect", "current_version", "delete_keys", "open_database", "open_for_writing", "previous_path",
           "recovery_hint", "remove_temp", "replace_children", "sandbox", "schema_files", "storage_version_number",
           "table_columns", "temp_path", "transaction", "upsert", "verify_database"]

DB_NAME = "fleet.duckdb"  # the database's file name in the output folder
SCHEMA_VERSION = 9
# Migrations: version -> list of SQL files (relative to sql/migrations) taking a
# database from that version to the next, run in the same transaction as the schema.
#   1 -> 2: version 1 keyed a trial by trial_id, version 2 by (vessel_id, trial_id)
#           (trials, zigzag_periods, zigzag_characteristics, kt_estimates rebuilt).
#   2 -> 3: speed_constraint, delta_bic renames; trials.trial_date a DATE, trials.loading, notes.
#   3 -> 4: new columns of issue #12 (measured trigger, approach speed, full-scale K, T, scale_ratio).
#   4 -> 5: issue #23: criterion.kt_source (the table course_keeping_estimates is new: sql/schema).
#   5 -> 6: files.etag (issue #25: archives in object storage).
#   6 -> 7: the normalized Parquet's hash, size, mtime and problem; runs.worker_retries (issue #26).
#   7 -> 8: a record's manoeuvres (issue #21): trials.file_trial_id, manoeuvre, record_t0_s/t1_s,
#           the unit check's speed columns, zigzag_characteristics.base_course_from, max_hole_s,
#           kt_estimates.kt_ratio_predicted; the table record_stretches (sql/schema).
#   8 -> 9: the vessel's windage areas and centroid (issue #22): vessels.windage_*.
MIGRATIONS: dict[int, list[str]] = {1: ["002_trial_key_vessel_trial.sql"], 2: ["003_sql_surface.sql"],
                                    3: ["004_real_ships.sql"], 4: ["005_course_keeping.sql"],
                                    5: ["006_object_storage.sql"], 6: ["007_faults.sql"],
                                    7: ["008_records.sql"], 8: ["009_windage.sql"]}
TRIAL_KEY = ("vessel_id", "trial_id")


class DatabaseError(SeatrialError, RuntimeError):
    """The database cannot be opened or has an incompatible schema."""


_COLUMN_RE = re.compile(r'^\s*"?([A-Za-z_][A-Za-z0-9_]*)"?\s+[A-Za-z].*?--\s*(.+?)\s*$')
_TABLE_RE = re.compile(r"CREATE\s+TABLE\s+IF\s+NOT\s+EXISTS\s+([A-Za-z_][A-Za-z0-9_]*)", re.I)


def schema_files(sql_dir: Path = SQL_DIR) -> list[Path]:
    return sorted((sql_dir / "schema").glob("*.sql"))


def _column_comments(sql: str) -> tuple[str | None, list[tuple[str, str]]]:
    m = _TABLE_RE.search(sql)
    if not m:
        return None, []
    out = []
    for line in sql.splitlines()[1:]:
        cm = _COLUMN_RE.match(line)
        if cm and cm.group(1).upper() not in ("PRIMARY", "UNIQUE", "CHECK", "FOREIGN", "CONSTRAINT"):
            out.append((cm.group(1), cm.group(2)))
    return m.group(1), out


@contextlib.contextmanager
def transaction(con: duckdb.DuckDBPyConnection) -> Iterator[duckdb.DuckDBPyConnection]:
    """``with transaction(con):`` runs the block in one transaction: BEGIN, then COMMIT when
    the block ends normally, ROLLBACK when it raises anything (``KeyboardInterrupt`` and the
    driver's ``RunInterrupted`` included), and the exception propagates. All the block's
    writes land together or none does.

    Nesting is refused: DuckDB has no savepoints, so a ``transaction`` inside another one
    (or inside a hand-opened ``BEGIN``) raises ``DatabaseError`` before running the block,
    and the outer transaction is left open for its own ``with`` to roll back. A ROLLBACK
    that itself fails (the connection is gone) does not hide the block's exception."""
    try:
        con.execute("BEGIN TRANSACTION")
    except duckdb.TransactionException as exc:
        raise DatabaseError(f"a transaction is already open on this connection; transactions do not "
                            f"nest (DuckDB has no savepoints): {str(exc).splitlines()[0]}") from None
    try:
        yield con
        con.execute("COMMIT")
    except BaseException:
        with contextlib.suppress(duckdb.Error):  # after a failed COMMIT there may be nothing to roll back
            con.execute("ROLLBACK")
        raise


# The configuration of every read-only connection (`seatrial sql`, `query`, `check`, the report's
# reads): no file outside the database is read or written (COPY ... TO, read_text/read_csv/
# read_parquet, ATTACH, EXPORT), no extension is installed or loaded (INSTALL httpfs tried the
# network), and the configuration is locked, so no SET gives any of it back. Checked with DuckDB
# 1.3.2 and 2.0.1 (tests/store/test_sql_sandbox.py): the database file itself still opens.
SANDBOX_CONFIG = {"enable_external_access": False, "autoinstall_known_extensions": False,
                  "autoload_known_extensions": False, "lock_configuration": True}


def sandbox(con: duckdb.DuckDBPyConnection) -> duckdb.DuckDBPyConnection:
    """Lock an open connection (the run's own, before its data checks) the way SANDBOX_CONFIG
    opens a read-only one: external access off, then the configuration locked (for the rest
    of the connection's life)."""
    con.execute("SET enable_external_access = false")
    con.execute("SET lock_configuration = true")
    return con


def check_integrity(con: duckdb.DuckDBPyConnection, path: Path) -> None:
    """Read every value of every table of ``con`` (DuckDB checks each block's checksum as it
    reads it): a damaged block anywhere raises ``DatabaseError`` naming ``path``
    and how to recover (``recovery_hint``), also when the statement a command runs would not
    have read that block (the probe's corrupt block let `check` and `query` exit 0)."""
    try:
        names = [r[0] for r in con.execute("SELECT table_name FROM duckdb_tables() WHERE NOT temporary "
                                           "AND database_name = current_database()").fetchall()]
        for t in names:  # a sum of every column's hashes reads every value, inside DuckDB
            con.execute(f'SELECT sum(hash(COLUMNS(*))) FROM "{t}"').fetchall()
    except duckdb.Error as exc:
        raise DatabaseError(f"{path}: the database is damaged ({str(exc).splitlines()[0]})"
                            f"{recovery_hint(path)}") from None


def connect(path: Path, *, read_only: bool = False, sandboxed: bool | None = None,
            verify: bool = False) -> duckdb.DuckDBPyConnection:
    """Open ``path``; a lock held by another process becomes a clear DatabaseError, and so does
    a file that is not a readable DuckDB database (corrupt, truncated, another format), with
    how to restore the previous generation (``previous_path``) or rebuild.

    A writing connection creates new files in storage format ``STORAGE_VERSION`` (readable
    by DuckDB 1.x clients; DuckDB 2.0 would otherwise write its own v2.0 format). Writers
    go through ``open_for_writing`` (copy, write, atomic rename), never straight to
    ``DB_NAME``. ``sandboxed`` (default: ``read_only``): SANDBOX_CONFIG."""
    sandboxed = read_only if sandboxed is None else sandboxed
    config: dict[str, str | bool | int | float | list[str]] = (
        {} if read_only else {"storage_compatibility_version": STORAGE_VERSION})
    if sandboxed:
        config.update(SANDBOX_CONFIG)
    try:
        con = duckdb.connect(str(path), read_only=read_only, config=config)
    except duckdb.IOException as exc:
        msg = str(exc)
        if "lock" in msg.lower():
            raise DatabaseError(f"{path}: the database is locked by another process "
                                f"(another seatrial run or an open DuckDB shell): {msg.splitlines()[0]}") from None
        raise DatabaseError(f"{path}: cannot open the database: {msg.splitlines()[0]}{recovery_hint(path)}") from None
    except duckdb.Error as exc:  # a corrupt block, a truncated file, not a database
        raise DatabaseError(f"{path}: the database is damaged and cannot be opened "
                            f"({str(exc).splitlines()[0]}){recovery_hint(path)}") from None
    if verify:  # ``verify``: every block read once (check_integrity), the commands' reads
        try:
            check_integrity(con, path)
        except BaseException:
            con.close()
            raise
    return con


def recovery_hint(path: Path) -> str:
    """How to get a good database back: the previous generation, or a rebuild from the archive."""
    path = Path(path)
    prev = previous_path(path)
    how = (f"; restore the previous generation with `mv {prev} {path}`, or rebuild it from the archive "
           f"with `seatrial run ARCHIVE --out {path.parent} --rebuild`" if prev.exists() else
           f"; rebuild it from the archive with `seatrial run ARCHIVE --out {path.parent} --rebuild`")
    return how


def current_version(con: duckdb.DuckDBPyConnection) -> int | None:
    count = con.execute("SELECT count(*) FROM information_schema.tables WHERE table_name = 'schema_meta'").fetchone()
    assert count is not None  # count(*) returns one row
    if not count[0]:
        return None
    row = con.execute("SELECT value FROM schema_meta WHERE key = 'version'").fetchone()
    return int(row[0]) if row else None


def apply_schema(con: duckdb.DuckDBPyConnection, sql_dir: Path = SQL_DIR) -> None:
    """Create or upgrade the schema; refuse a database written by a newer seatrial."""
    version = current_version(con)
    if version is not None and version > SCHEMA_VERSION:
        raise DatabaseError(
            f"the database has schema version {version}, newer than this seatrial's "
            f"{SCHEMA_VERSION}: upgrade seatrial, or point --out at a new folder")
    steps: list[str] = []
    if version is not None and version < SCHEMA_VERSION:
        for v in range(version, SCHEMA_VERSION):
            if MIGRATIONS.get(v) is None:
                raise DatabaseError(
                    f"the database has schema version {version} and no migration to {SCHEMA_VERSION} "
                    f"exists: move the output folder aside and rerun (inputs are never modified; "
                    f"a run rebuilds every table from the archive)")
            steps += MIGRATIONS[v]
    _ARROW_SCHEMAS.pop(con, None)  # the tables may change below
    # a migration and the schema commit together or not at all: a failed migration
    # leaves the database at its old version, unchanged
    with transaction(con):
        for rel in steps:
            for stmt in duckdb.extract_statements((sql_dir / "migrations" / rel).read_text()):
                con.execute(stmt)
        for f in schema_files(sql_dir):
            sql = f.read_text()
            con.execute(sql)
            table, comments = _column_comments(sql)
            for col, text in comments:
                con.execute(f'COMMENT ON COLUMN {table}."{col}" IS {_quote(text)}')
        con.execute("INSERT OR REPLACE INTO schema_meta VALUES ('version', ?)", [str(SCHEMA_VERSION)])


def _quote(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def apply_views(con: duckdb.DuckDBPyConnection, sql_dir: Path = SQL_DIR) -> list[str]:
    """(Re)create the views of ``sql/views/``; returns their names. A view that reads another
    view (the staging views ``zigzag_trials``, ``usable_estimates``) is created after it: a file
    whose view does not bind yet is retried once the others exist. Each view's leading ``--``
    comment becomes its ``COMMENT ON VIEW``, its ``-- column NAME: text`` lines its columns'
    comments (``store.comments.comment_view``; CREATE OR REPLACE drops the old ones)."""
    pending = sorted((sql_dir / "views").glob("*.sql"))
    names: list[str] = []
    while pending:
        failed: list[tuple[Path, Exception]] = []
        for f in pending:
            sql = f.read_text()
            try:
                con.execute(sql)
            except duckdb.CatalogException as exc:
                failed.append((f, exc))
                continue
            from seatrial.store import comments

            comments.comment_view(con, f.stem, sql)   # the view's and its columns' comments
            names.append(f.stem)
        if len(failed) == len(pending):
            raise failed[0][1]
        pending = [f for f, _ in failed]
    return sorted(names)


def open_database(path: Path, sql_dir: Path = SQL_DIR) -> duckdb.DuckDBPyConnection:
    """Open ``path`` in place for writing and apply the schema. Holds DuckDB's write lock
    on ``path`` (readers elsewhere make it fail): the pipeline writes through
    ``open_for_writing`` instead; this is for fresh files and tests."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    con = connect(path)
    apply_schema(con, sql_dir)
    return con


def table_columns(con: duckdb.DuckDBPyConnection, table: str) -> list[str]:
    rows = con.execute("SELECT column_name FROM information_schema.columns WHERE table_name = ? "
                       "ORDER BY ordinal_position", [table]).fetchall()
    return [r[0] for r in rows]


def _frame(con, table: str, rows: Iterable[Mapping]) -> pd.DataFrame:
    cols = table_columns(con, table)
    if not cols:
        raise DatabaseError(f"table '{table}' does not exist: is its file missing from sql/schema/?")
    df = pd.DataFrame(list(rows))
    unknown = [c for c in df.columns if c not in cols]
    if unknown:
        raise DatabaseError(f"table '{table}' has no column(s) {unknown}; add them to its sql/schema file")
    for c in cols:
        if c not in df.columns:
            df[c] = None
    return df[cols]


# The Arrow schema of each table, per connection (a connection's schema changes only in
# apply_schema, which drops the connection's entry).
_ARROW_SCHEMAS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _arrow_schema(con, table: str) -> pa.Schema:
    per = _ARROW_SCHEMAS.setdefault(con, {})
    if table not in per:
        per[table] = con.sql(f"SELECT * FROM {table} LIMIT 0").to_arrow_table().schema
    return per[table]


def _arrow_rows(con, table: str, rows: list[Mapping]) -> pa.Table | None:
    """``rows`` as an Arrow table of every column of ``table`` in its order (a key a row
    lacks is NULL, NaN is NULL: what the pandas path gives), or None when a column's values
    fit neither the table's type nor one inferred type (the caller then takes the pandas
    path, whose casts are DuckDB's). A value of another type than the column's (an ISO
    date string for a DATE) keeps its own type and DuckDB casts it as before. Measured on
    the driver's writes of a 200-trial fleet: 0.30 s instead of 0.80 s (the pandas scan
    and the catalogue query of every call)."""
    try:
        schema = _arrow_schema(con, table)
    except duckdb.Error:
        return None
    names = set(schema.names)
    for r in rows:
        if not r.keys() <= names:
            return None  # an unknown column: the pandas path names it
    arrays = []
    for f in schema:
        vals = [r.get(f.name) for r in rows]
        try:
            arrays.append(pa.array(vals, type=f.type, from_pandas=True))
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError, OverflowError):
            try:
                arrays.append(pa.array(vals, from_pandas=True))
            except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError, OverflowError):
                return None
    return pa.Table.from_arrays(arrays, names=schema.names)


def _insert(con, table: str, df, verb: str) -> int:
    """``verb`` (INSERT / INSERT OR REPLACE) INTO ``table`` BY NAME the rows of ``df`` (a
    DataFrame or an Arrow table)."""
    con.register("_rows_df", df)
    try:
        con.execute(f"{verb} INTO {table} BY NAME SELECT * FROM _rows_df")
    finally:
        con.unregister("_rows_df")
    return len(df)


def _insert_rows(con, table: str, rows: list[Mapping], verb: str) -> int:
    """Insert ``rows`` (dicts) into ``table``: through Arrow (``_arrow_rows``) when every
    column converts, else through a DataFrame (``_frame``, which also names an unknown
    column)."""
    data = _arrow_rows(con, table, rows)
    return _insert(con, table, data if data is not None else _frame(con, table, rows), verb)


def upsert(con, table: str, rows: Sequence[Mapping], key: list[str]) -> int:
    """INSERT OR REPLACE rows BY NAME (deduplicated on ``key``, last wins: DuckDB would
    silently keep the first of duplicate keys in one batch)."""
    if not rows:
        return 0
    last = {tuple(r.get(k) for k in key): i for i, r in enumerate(rows)}
    if len(last) < len(rows):
        rows = [rows[i] for i in sorted(last.values())]
    return _insert_rows(con, table, list(rows), "INSERT OR REPLACE")


def delete_keys(con, table: str, key, ids) -> None:
    """Delete the rows of ``table`` whose ``key`` is one of ``ids``. ``key`` is a column name
    (``ids`` plain values) or a tuple of names (``ids`` tuples, e.g. TRIAL_KEY and
    ``(vessel_id, trial_id)`` pairs: a trial id alone names a trial only within its vessel)."""
    ids = list(ids)
    if not ids:
        return
    if isinstance(key, str):
        con.execute(f"DELETE FROM {table} WHERE {key} IN (SELECT unnest(?))", [ids])
        return
    key = tuple(key)
    keys = pd.DataFrame([tuple(k) for k in ids], columns=list(key)).astype(object)
    con.register("_delete_keys_df", keys)
    try:
        cond = " AND ".join(f'{table}."{c}" = k."{c}"' for c in key)
        con.execute(f"DELETE FROM {table} WHERE EXISTS (SELECT 1 FROM _delete_keys_df AS k WHERE {cond})")
    finally:
        con.unregister("_delete_keys_df")


def replace_children(con, table: str, key, ids, rows: Sequence[Mapping]) -> int:
    """Delete the rows of ``ids`` (see ``delete_keys``) then insert ``rows``."""
    delete_keys(con, table, key, ids)
    if not rows:
        return 0
    return _insert_rows(con, table, list(rows), "INSERT")


# --------------------------------------------------------------------------- writing beside readers

# The storage format every writer asks for: "v1.1.0" (header version number 64). DuckDB 1.1.0
# is the oldest client that opens the file (tests/e2e/test_compat.py, in venvs of each client):
# 1.0.0 refuses it with "SerializationException: ... found field id: 103" whatever the
# compatibility asked for, because DuckDB 2.0 serializes the primary keys' indexes in a form
# 1.0 does not read (measured: any table with a PRIMARY KEY, UNIQUE or index; "v1.0.0"
# claimed a compatibility it did not give). The tables use only BIGINT, INTEGER, DOUBLE,
# BOOLEAN, VARCHAR, VARCHAR[], DATE and TIMESTAMPTZ; a 1.1 Python client needs pytz to
# fetch TIMESTAMPTZ columns (README "Querying"). DuckDB 2.0 writes "v2.0.0" (header number
# 999) by default, which a 1.x client refuses. ARCHITECTURE.md "Commands".
STORAGE_VERSION = "v1.1.0"
STORAGE_VERSION_NUMBER = 64


def storage_version_number(path: Path) -> int | None:
    """The storage version number in the main header of the DuckDB file ``path`` (bytes
    8..11 are the magic ``DUCK``, bytes 12..19 the little-endian version number), or None
    when the file is missing or is not a DuckDB file."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(20)
    except OSError:
        return None
    if len(head) < 20 or head[8:12] != b"DUCK":
        return None
    return int.from_bytes(head[12:20], "little")


def temp_path(path: Path) -> Path:
    """The hidden name the new state of ``path`` is built under (same folder, so the final
    ``os.replace`` is an atomic rename)."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp")


def _wal(path: Path) -> Path:
    return path.with_name(path.name + ".wal")


def remove_temp(path: Path) -> int:
    """Delete the temporary copy (and its WAL) a killed writer left beside ``path``. Only
    call it while holding the run lock."""
    n = 0
    tmp = temp_path(path)
    for p in (tmp, _wal(tmp)):
        if p.exists():
            p.unlink()
            n += 1
    return n


def _refuse_if_written(path: Path) -> None:
    """A process holding ``path`` for writing (a DuckDB shell opened read-write) would lose
    its writes to the rename, and its file may be mid-transaction: stop with a clear message.
    Read-only holders do not stop a read-only open, so readers pass."""
    con = connect(path, read_only=True, verify=True)  # a damaged file is not copied on
    con.close()


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


PREVIOUS_SUFFIX = ".prev"  # fleet.duckdb.prev: the generation before the last replace


def previous_path(path: Path) -> Path:
    """``fleet.duckdb.prev``: the database as it was before the last writer replaced it (a
    hard link of the old file, no extra space while both exist; ``seatrial run`` says how to
    restore it when the current one is corrupt)."""
    path = Path(path)
    return path.with_name(path.name + PREVIOUS_SUFFIX)


def _row_counts(con) -> dict[str, int]:
    """Rows per base table of ``con`` (what the verified copy must hold)."""
    names = [r[0] for r in con.execute("SELECT table_name FROM duckdb_tables() WHERE NOT temporary "
                                       "AND database_name = current_database() ORDER BY table_name").fetchall()]
    return {t: con.execute(f'SELECT count(*) FROM "{t}"').fetchone()[0] for t in names}


def verify_database(path: Path, counts: dict[str, int] | None = None) -> None:
    """Open the closed database file ``path`` read-only (with no WAL beside it: everything is
    in the file) and check its schema version and, when given, its rows per table. Raises
    ``DatabaseError`` naming what is wrong; the caller keeps the previous database."""
    path = Path(path)
    wal = _wal(path)
    if wal.exists() and wal.stat().st_size > 0:
        raise DatabaseError(f"{path}: the checkpoint did not complete ({wal.name} is left with "
                            f"{wal.stat().st_size} bytes)")
    try:
        con = duckdb.connect(str(path), read_only=True)
    except duckdb.Error as exc:
        raise DatabaseError(f"{path}: the new database does not open: {str(exc).splitlines()[0]}") from None
    try:
        check_integrity(con, path)
        version = current_version(con)
        if version != SCHEMA_VERSION:
            raise DatabaseError(f"{path}: the new database has schema version {version}, expected {SCHEMA_VERSION}")
        if counts is not None:
            have = _row_counts(con)
            wrong = {t: (n, have.get(t)) for t, n in counts.items() if have.get(t) != n}
            if wrong:
                raise DatabaseError(f"{path}: the new database lost rows in the checkpoint "
                                    f"(table: written, found): {wrong}")
    except duckdb.Error as exc:
        raise DatabaseError(f"{path}: the new database cannot be read: {str(exc).splitlines()[0]}") from None
    finally:
        con.close()


def _write_failed(exc: BaseException, path: Path | str) -> BaseException:
    """``exc`` as the OutputWriteError of ``path`` (a path, or a text naming it) when it is a failed write, else ``exc``."""
    from seatrial.common.errors import as_write_error

    return as_write_error(exc, path) or exc


def _copy_for_writing(path: Path, tmp: Path) -> None:
    """The copy the writer works on: a byte copy, or a conversion to ``STORAGE_VERSION`` (COPY
    FROM DATABASE) of a file in another storage format or with an old writer's WAL beside it.
    A failed copy (a full disk) removes the partial copy and raises OutputWriteError."""
    import shutil

    try:
        if storage_version_number(path) == STORAGE_VERSION_NUMBER and not _wal(path).exists():
            shutil.copyfile(path, tmp)
            return
        conv = duckdb.connect(":memory:")
        try:
            conv.execute(f"ATTACH {_quote(str(path))} AS src (READ_ONLY)")
            conv.execute(f"ATTACH {_quote(str(tmp))} AS dst (STORAGE_VERSION {_quote(STORAGE_VERSION)})")
            conv.execute("COPY FROM DATABASE src TO dst")
        finally:
            conv.close()
    except BaseException as exc:
        remove_temp(path)
        err = _write_failed(exc, f"{path} (its new copy {tmp.name})")
        if err is exc:
            raise
        raise err from exc


def _readable(path: Path) -> bool:
    try:
        connect(path, read_only=True, verify=True).close()
    except DatabaseError:
        return False
    return True


def _put_in_place(path: Path, tmp: Path, old_readable: bool = True) -> None:
    """``tmp`` (verified) onto ``path``; the old file stays as ``previous_path(path)`` (a hard
    link: no copy, no extra space until the next generation; skipped where the file system has
    no hard links, and for a damaged old file: the previous generation then stays)."""
    if path.exists() and old_readable:
        prev, prev_tmp = previous_path(path), temp_path(previous_path(path))
        try:
            prev_tmp.unlink(missing_ok=True)
            os.link(path, prev_tmp)
            os.replace(prev_tmp, prev)
        except OSError:
            prev_tmp.unlink(missing_ok=True)
    _wal(path).unlink(missing_ok=True)  # an old writer's log must not be replayed onto the new file
    os.replace(tmp, path)
    _fsync_dir(path.parent)


@contextlib.contextmanager
def open_for_writing(path: Path, sql_dir: Path = SQL_DIR, *, fresh: bool = False
                     ) -> Iterator[duckdb.DuckDBPyConnection]:
    """Open the database ``path`` for writing without disturbing its readers.

    The new state is built in a copy: ``path`` is copied to ``temp_path(path)`` in the same
    folder (converted to ``STORAGE_VERSION`` with COPY FROM DATABASE when it was written in
    another format), the copy is opened and the schema applied, the caller writes. Then the
    copy is checkpointed (an explicit CHECKPOINT, whose write errors raise: a close alone
    reports none), closed and verified (``verify_database``: it opens, has the schema version
    and every table's rows as the writer saw them), and only then ``os.replace``d onto
    ``path``; the old file stays as ``fleet.duckdb.prev`` (``previous_path``). A reader that
    holds ``path`` open keeps its snapshot.

    The caller must hold the run lock (one writer per folder). When the body raises, the
    committed transactions are kept (each one is a consistent, resumable state: the batch
    design of the driver) and the verified copy still replaces ``path``, except when the
    body failed on a write (a full disk, a file-size limit: ``errors.OutputWriteError``):
    then the copy is deleted and ``path`` stays as it was. When opening, the schema, the copy,
    the checkpoint or the verification fails, ``path`` is left as it was, the temporary
    files are deleted, and the error (an OutputWriteError naming the path and the cause, or
    a DatabaseError) is raised. A process killed before the rename leaves ``path`` untouched
    and a stale copy that the next writer deletes (``remove_temp``).

    ``fresh`` (``seatrial run --rebuild``): the new state starts from an empty database, not
    from a copy (the old file may be damaged); a damaged old file is not kept as the previous
    generation (the one before it stays).
    """
    from seatrial.common.errors import OutputWriteError

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    remove_temp(path)
    old_readable = True
    if fresh:
        old_readable = path.exists() and _readable(path)
    elif path.exists():
        _refuse_if_written(path)
        _copy_for_writing(path, tmp)
    try:
        con = connect(tmp)
        try:
            apply_schema(con, sql_dir)
        except BaseException:
            con.close()
            raise
    except BaseException as exc:
        remove_temp(path)
        err = _write_failed(exc, f"{path} (its new copy {tmp.name})")
        if err is exc:
            raise
        raise err from exc
    failure: BaseException | None = None
    try:
        yield con
    except BaseException as exc:
        failure = _write_failed(exc, f"{path} (its new copy {tmp.name})")
        if isinstance(failure, OutputWriteError):  # a full disk: keep the previous database
            with contextlib.suppress(BaseException):
                con.close()
            remove_temp(path)
            if failure is exc:
                raise
            raise failure from exc
    try:
        with contextlib.suppress(duckdb.Error):  # a transaction a signal left open
            con.execute("ROLLBACK")
        counts = _row_counts(con)
        con.execute("CHECKPOINT")
        con.close()
        verify_database(tmp, counts)
    except BaseException as exc:
        with contextlib.suppress(BaseException):
            con.close()
        remove_temp(path)
        err = _write_failed(exc, f"{path} (its new copy {tmp.name})")
        if err is exc:
            raise
        raise err from (failure or exc)
    _put_in_place(path, tmp, old_readable)
    if failure is not None:
        raise failure
