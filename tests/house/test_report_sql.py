"""The report's SQL lives in ``sql/report/`` (issue #20 item 3), not in Python strings.

(a) No string constant of the report modules (and ``run/trace_command.py``) starts with a SQL
    statement's verb, f-string pieces included; a self-test shows the check catches one.
(b) Every file of ``sql/report/`` is loaded by some module (``report_sql("name")`` with a
    literal name), every name loaded is a file, and the header's ``-- used by:`` names the
    modules that load it; the package data of pyproject.toml ships the folder.
(c) Every file parses and binds in DuckDB: ``PREPARE`` against the schema and views of a freshly
    created database (``db.open_database`` + ``db.apply_views``), its slots at their defaults.
"""

from __future__ import annotations

import ast
import fnmatch
import re
import tomllib
from pathlib import Path

import duckdb
import pytest

from seatrial.store import db
from seatrial.store.queries import REPORT_SQL_DIR, load_query, report_sql

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "pipeline" / "seatrial"
#: the modules whose SQL moved to sql/report/ (issue #20 item 3)
MODULES = ["report/fleet_data.py", "report/run_digest.py", "report/trace_data.py", "report/course_section.py",
           "report/turning_report.py", "run/trace_command.py"]
#: a statement's first word: what a string constant must not start with
SQL_START = re.compile(r"^\s*(SELECT|WITH|INSERT|UPDATE|DELETE)\b", re.IGNORECASE)
REPORT_FILES = sorted(REPORT_SQL_DIR.glob("*.sql"))


def inline_sql(source: str) -> list[tuple[int, str]]:
    """(line, text) of every string constant of ``source`` that starts like a SQL statement
    (the literal pieces of f-strings are constants too)."""
    return [(node.lineno, node.value[:60]) for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and SQL_START.match(node.value)]


def loaded_names(source: str) -> set[str]:
    """The names passed to ``report_sql(...)`` in ``source``; a name that is not a literal
    string fails (the orphan check could not see it)."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "report_sql":
            arg = node.args[0] if node.args else None
            assert isinstance(arg, ast.Constant) and isinstance(arg.value, str), \
                f"line {node.lineno}: report_sql's name must be a literal string"
            names.add(arg.value)
    return names


def _module_name(rel: str) -> str:
    return "seatrial." + rel.removesuffix(".py").removesuffix("/__init__").replace("/", ".")


def _used_by(path: Path) -> set[str]:
    """The modules of the header line ``-- used by: seatrial.pkg.module.function, ...``."""
    line = next((ln for ln in path.read_text().splitlines() if ln.startswith("-- used by:")), None)
    assert line, f"{path.name}: no '-- used by:' header line"
    return {name.strip().rsplit(".", 1)[0] for name in line.split(":", 1)[1].split(",")}


# ------------------------------------------------------------------ (a) no inline SQL

def test_inline_sql_check_catches_a_statement():
    snippet = ('x = con.execute("""\n    select a FROM t""")\n'
               'y = f"  WITH q AS (SELECT 1) SELECT * FROM {name}"\n'
               'z = "delete FROM t WHERE a = ?"\n'
               'ok = "a table with columns, updated"\n')
    assert sorted(ln for ln, _ in inline_sql(snippet)) == [1, 3, 4]   # the f-string piece too
    assert not inline_sql('sql = report_sql("fleet_kt", lam="1.0")\ntext = "selected rows"\n')


@pytest.mark.parametrize("rel", MODULES)
def test_no_inline_sql_in_the_report_modules(rel):
    found = inline_sql((PACKAGE / rel).read_text())
    assert not found, f"{rel}: SQL in Python strings (move it to sql/report/): {found}"


# ------------------------------------------------------------------ (b) no orphan, no missing file

def test_every_report_sql_file_is_loaded_and_every_name_exists():
    users: dict[str, set[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):   # any module of the package may load one
        rel = path.relative_to(PACKAGE).as_posix()
        for name in loaded_names(path.read_text()):
            users.setdefault(name, set()).add(_module_name(rel))
    files = {p.stem for p in REPORT_FILES}
    assert files, f"no statement in {REPORT_SQL_DIR}"
    assert not set(users) - files, f"loaded but not in sql/report/: {sorted(set(users) - files)}"
    assert not files - set(users), f"orphans in sql/report/ (no module loads them): {sorted(files - set(users))}"
    for p in REPORT_FILES:
        assert _used_by(p) == users[p.stem], f"{p.name}: '-- used by:' says {_used_by(p)}, loaded by {users[p.stem]}"


def test_loaded_names_refuses_a_computed_name():
    with pytest.raises(AssertionError, match="literal string"):
        loaded_names('report_sql(f"fleet_{x}")')


@pytest.mark.parametrize("path", REPORT_FILES, ids=lambda p: p.name)
def test_report_sql_header_says_what_it_answers_and_its_parameters(path):
    q = load_query(path.stem, REPORT_SQL_DIR)
    assert len(q.description) > 20, f"{path.name}: the first '--' line must say what it answers"
    body = "\n".join(ln for ln in q.sql.splitlines() if not ln.lstrip().startswith("--"))
    assert "?" not in body, f"{path.name}: use named $parameters, documented in the header"
    used = set(re.findall(r"\$([A-Za-z_][A-Za-z0-9_]*)", body))
    assert used == {p.name for p in q.params}, f"{path.name}: $parameters {used} vs '-- param' lines {q.params}"
    slots = set(re.findall(r"\{([A-Za-z_][A-Za-z0-9_]*)\}", body))
    assert slots == {s.name for s in q.slots}, f"{path.name}: {{slots}} {slots} vs '-- slot' lines {q.slots}"


def test_report_sql_fills_slots_and_refuses_an_unknown_one():
    assert '{lam}' not in report_sql("fleet_vessels")
    assert "v.lpp_m * 1.0 " in report_sql("fleet_vessels", lam="1.0")
    assert "coalesce(v.scale_ratio, 1.0)" in report_sql("fleet_vessels")   # the default
    with pytest.raises(Exception, match="no slot lamda"):
        report_sql("fleet_vessels", lamda="1.0")


def test_the_wheel_ships_sql_report():
    """pyproject's package data covers every file of sql/report/ (tests/e2e/test_wheel.py builds
    the wheel and finds each one in it)."""
    patterns = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["seatrial"]
    for p in REPORT_FILES:
        rel = p.relative_to(PACKAGE).as_posix()
        assert any(fnmatch.fnmatch(rel, pat) for pat in patterns), f"{rel} matches no package-data pattern"


# ------------------------------------------------------------------ (c) each file binds in DuckDB

@pytest.fixture(scope="module")
def fresh_db(tmp_path_factory):
    con = db.open_database(tmp_path_factory.mktemp("reportsql") / db.DB_NAME)
    db.apply_views(con)
    yield con
    con.close()


@pytest.mark.parametrize("path", REPORT_FILES, ids=lambda p: p.name)
def test_report_sql_binds_against_a_fresh_database(fresh_db, path):
    """PREPARE parses and binds (tables, views, columns, functions) without running it; the
    UPDATE of trace_set_path.sql included."""
    sql = report_sql(path.stem)
    try:
        fresh_db.execute(f"PREPARE report_stmt AS {sql}")
    except duckdb.Error as exc:
        pytest.fail(f"{path.name} does not bind against the schema: {exc}")
    (params,) = fresh_db.execute("SELECT parameter_types FROM duckdb_prepared_statements() "
                                 "WHERE name = 'report_stmt'").fetchone()
    fresh_db.execute("DEALLOCATE PREPARE report_stmt")
    # the statement as DuckDB bound it takes exactly the file's $parameters (NULL: none)
    assert len(params or []) == len(set(re.findall(r"\$(\w+)", sql))), f"{path.name}: its $parameters as bound"


def test_binding_catches_a_wrong_column(fresh_db):
    with pytest.raises(duckdb.BinderException):
        fresh_db.execute("PREPARE report_bad AS " + report_sql("fleet_traces").replace("trace_path", "trace_paths"))
