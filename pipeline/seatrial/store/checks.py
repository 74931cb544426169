"""Data checks: the queries of ``sql/checks/*.sql``, each of which must return zero rows.

A check file holds one SELECT whose first line is ``-- description``; every row it
returns is a violation (STYLE.md §12). ``run_checks`` runs them all on an open
connection and reports the number of offending rows and a few of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import duckdb

from seatrial.common import resources

__all__ = ["CHECKS_DIR", "CheckResult", "SAMPLE_ROWS", "check_files", "description", "ensure_views", "run_check",
           "run_checks"]

CHECKS_DIR = resources.SQL_DIR / "checks"
SAMPLE_ROWS = 5


@dataclass(frozen=True)
class CheckResult:
    """One check: ``n_rows`` offending rows (0 = healthy), the first few as dicts."""

    name: str
    description: str
    n_rows: int
    sample: list[dict] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return self.n_rows == 0


def check_files(checks_dir: Path = CHECKS_DIR) -> list[Path]:
    return sorted(Path(checks_dir).glob("*.sql"))


def description(sql: str) -> str:
    """The first non-empty line of ``sql`` when it is a ``--`` comment, else ''."""
    first = next((ln for ln in sql.splitlines() if ln.strip()), "")
    return first.strip()[2:].strip() if first.strip().startswith("--") else ""


def run_check(con: duckdb.DuckDBPyConnection, path: Path) -> CheckResult:
    sql = Path(path).read_text()
    rows = con.execute(sql).df()
    sample = rows.head(SAMPLE_ROWS).astype(object).where(rows.head(SAMPLE_ROWS).notna(), None)
    return CheckResult(name=Path(path).stem, description=description(sql), n_rows=len(rows),
                       sample=sample.to_dict("records"))


def ensure_views(con: duckdb.DuckDBPyConnection, views_dir: Path = resources.SQL_DIR / "views") -> list[str]:
    """Checks read the staging views (``zigzag_trials``, ``usable_estimates``). A database whose
    views were never created (schema only, e.g. a run that stopped before the views) gets the
    missing ones as TEMP views of this connection: nothing is written, read-only works too.
    Returns the names created."""
    have = {r[0] for r in con.execute("SELECT view_name FROM duckdb_views() WHERE NOT internal").fetchall()}
    pending = [f for f in sorted(Path(views_dir).glob("*.sql")) if f.stem not in have]
    made: list[str] = []
    while pending:
        failed = []
        for f in pending:
            sql = f.read_text().replace("CREATE OR REPLACE VIEW", "CREATE OR REPLACE TEMP VIEW", 1)
            try:
                con.execute(sql)
                made.append(f.stem)
            except duckdb.CatalogException as exc:
                failed.append((f, exc))
        if len(failed) == len(pending):
            raise failed[0][1]
        pending = [f for f, _ in failed]
    return made


def run_checks(con: duckdb.DuckDBPyConnection, checks_dir: Path = CHECKS_DIR) -> list[CheckResult]:
    """Run every check of ``checks_dir`` in name order on ``con`` (read-only use; missing views
    are created as TEMP views first, see ``ensure_views``)."""
    ensure_views(con)
    return [run_check(con, f) for f in check_files(checks_dir)]
