"""The ``seatrial`` command line (Typer). Wiring only: stages do the work.

Exit codes of ``run`` (also in ``seatrial run --help``; outcome.EXIT_*): 0 ok; 1 fatal
(archive missing, database held by a writer, a damaged database, an output that cannot be
written, internal error); 2 usage error (Typer; --out inside the archive or a file);
3 with ``--strict`` when a file is rejected in the ledger; 4 a data check failed (also the
code of ``seatrial check``); 143 stopped by SIGTERM.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, Optional

import typer

from seatrial.common.errors import OutputFolderError, SeatrialError
from seatrial.report.traces import DEFAULT_TRACE_POLICY, TRACE_POLICIES
from seatrial.run.executor import DEFAULT_EXECUTOR, EXECUTORS
from seatrial.run.jobs import RunOptions
from seatrial.run.outcome import EXIT_CHECKS_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, RunInterrupted

__all__ = ["DATA_OUT_HELP", "EXECUTOR_HELP", "FORMAT_OPT", "OUTPUT_OPT", "OUT_OPT", "PARAM_OPT", "STORAGE_OPTION_HELP",
           "TRACES_HELP", "TRIAL_ARG", "charts", "check", "gaps", "main", "query", "report_cmd", "run", "show",
           "simulate", "simulate_day", "sql_cmd", "trace"]

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="seatrial: sea-trial archives -> Nomoto K/T, Hasegawa's J, IMO checks, model gaps.")

def _version_callback(value: bool) -> None:
    if value:
        from seatrial import __version__

        typer.echo(f"seatrial {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version_callback, is_eager=True,
                                       help="Print the version and exit."),
          verbose: int = typer.Option(0, "--verbose", "-v", count=True,
                                      help="More log on stderr: -v run start/end and per vessel, -vv debug."),
          quiet: bool = typer.Option(False, "--quiet", "-q",
                                     help="Errors only on stderr (`run` also prints only its one-line result)."),
          log_format: str = typer.Option("text", "--log-format",
                                         help="text | json (one JSON object per stderr line: time, level, "
                                              "logger, message, vessel/trial where known).")):
    """seatrial: sea-trial archives -> Nomoto K/T, Hasegawa's J, IMO checks, model gaps.

    Results go to stdout, diagnostics (warnings, errors, -v progress notes) to stderr.
    """
    from seatrial.common import logs

    if log_format not in logs.FORMATS:
        raise typer.BadParameter("must be text or json", param_hint="--log-format")
    logs.configure(verbosity=verbose, quiet=quiet, fmt=log_format)


def _err(msg: str, **fields) -> None:
    """An error line on stderr through logging (``error: msg``, or JSON with --log-format json)."""
    import logging

    from seatrial.common import logs

    logs.ensure_configured()
    logging.getLogger("seatrial.cli").error(msg, extra=fields)


OUT_OPT = typer.Option(Path("out"), "--out", "-o", help="Output folder (fleet.duckdb, normalized/, traces/).")
EXECUTOR_HELP = " | ".join(EXECUTORS)
TRACES_HELP = " | ".join(TRACE_POLICIES)


def _one_of(choices) -> str:
    return ", ".join(choices[:-1]) + " or " + choices[-1]


def _fatal(msg: str) -> NoReturn:
    _err(msg)
    raise typer.Exit(1)


def _console():
    from rich.console import Console

    probe = Console()
    # a terminal keeps its width; a pipe or log file gets room for the wide tables
    return Console(width=probe.width if probe.is_terminal else 200)


DATA_OUT_HELP = ("Where the workers write the normalized Parquet and the traces: a folder or an s3://BUCKET/PREFIX "
                 "URL (default: OUT). The database and the report stay in OUT.")
STORAGE_OPTION_HELP = ("An option of the object store (s3fs), repeatable: endpoint_url=http://host:9000, "
                       "region_name=..., profile=..., key=..., secret=..., anon=true. Never printed or stored; "
                       "credentials default to the environment and ~/.aws (docs/object_storage.md).")


def _storage_arguments(archive: str, data_out: Optional[str], pairs: Optional[list[str]]):
    """The archive and --data-out as a URL string or a Path, and the --storage-option pairs as
    ``StorageOptions`` (None without a URL); a malformed pair is a usage error (exit 2)."""
    from seatrial.common.storage import StorageError, StorageOptions, is_url, split

    try:
        opts = StorageOptions.parse(pairs)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--storage-option") from None
    for value, hint in ((archive, "ARCHIVE"), (data_out, "--data-out")):
        if value is not None and "://" in value:
            try:
                split(value)
            except StorageError as exc:
                raise typer.BadParameter(str(exc), param_hint=hint) from None
    remote = is_url(archive) or is_url(data_out)
    if opts.items and not remote:
        raise typer.BadParameter("is for an s3:// archive or --data-out", param_hint="--storage-option")
    return (archive if is_url(archive) else Path(archive),
            None if data_out is None else data_out if is_url(data_out) else Path(data_out),
            opts if remote else None)


@app.command()
def run(archive: str = typer.Argument(..., help="Archive folder: ARCHIVE/<vessel_id>/vessel.toml + trial logs, "
                                              "or an s3://BUCKET/PREFIX URL."),
        out: Path = OUT_OPT,
        executor: str = typer.Option(DEFAULT_EXECUTOR, "--executor", "-e", help=EXECUTOR_HELP),
        scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler tcp://HOST:PORT"),
        workers: Optional[int] = typer.Option(None, "--workers", "-w", min=1,
                                              help="Worker processes, at least 1 (default: cores, at most 8)."),
        traces: str = typer.Option(DEFAULT_TRACE_POLICY, "--traces", help=TRACES_HELP),
        gaps: bool = typer.Option(True, "--gaps/--no-gaps", help="Run the model-gap workflow."),
        report: bool = typer.Option(True, "--report/--no-report",
                                    help="Write the HTML fleet report OUT/report/index.html."),
        progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
        strict: bool = typer.Option(False, "--strict",
                                    help="Exit 3 when any file is rejected in the ledger (this run or earlier)."),
        max_log_mb: Optional[float] = typer.Option(None, "--max-log-mb", min=0.001,
                                                   help="Size limit of one trial log [MiB] beyond which it is "
                                                        "rejected too_large (default 256)."),
        rebuild: bool = typer.Option(False, "--rebuild",
                                     help="Build a new fleet.duckdb from the archive instead of updating the old "
                                          "one (e.g. a damaged database); every trial is analysed again."),
        quiet: bool = typer.Option(False, "--quiet", "-q",
                                   help="Print only the one-line result (failed data checks still go to stderr)."),
        formats: Optional[Path] = typer.Option(None, "--formats", file_okay=False,
                                               help="Folder of format files NAME.toml, searched before "
                                                    "ARCHIVE/formats/ and the built-in ones."),
        data_out: Optional[str] = typer.Option(None, "--data-out", help=DATA_OUT_HELP),
        storage_option: Optional[list[str]] = typer.Option(None, "--storage-option", metavar="KEY=VALUE",
                                                           help=STORAGE_OPTION_HELP),
        tables: bool = typer.Option(False, "--tables",
                                    help="After the run summary, print the per-trial tables (K, T by method, IMO, "
                                         "λ, J, model-gap narratives, rejected files); also `seatrial show --tables`.")):
    """Ingest new trial logs, analyse them, write out/fleet.duckdb and traces.

    Prints what the run changed: one block (files new, changed, rejected; trials; vessels
    failing IMO with their worst margin; vessels whose K', T' moved; failed checks), then one
    line per vessel the run changed. The same is `digest` in OUT/run_summary.json.

    Exit codes: 0 ok; 1 fatal (archive missing, database held by another writer, a damaged
    database, an output that cannot be written: full disk, file-size limit, read-only folder,
    internal error); 2 usage error (also --out inside the archive or a file); 3 with --strict,
    a file is rejected in the ledger (rejected in this run or an earlier one and still in the
    archive); 4 a data check failed (wins over 3); 143 stopped by SIGTERM (workers stopped, the
    batches written so far are kept).
    """
    from seatrial.common import logs

    quiet = quiet or logs.current().quiet  # `run -q` and `seatrial -q run` are one switch
    if quiet:
        logs.set_quiet()
    _check_choice(traces, TRACE_POLICIES, "--traces")
    _check_choice(executor, EXECUTORS, "--executor")
    bar, on_progress = _progress_bar(progress and not quiet)
    archive_arg, data_out_arg, storage_opts = _storage_arguments(archive, data_out, storage_option)
    opts = RunOptions(archive=archive_arg, out=out, executor=executor, workers=workers,
                      scheduler=scheduler, traces=traces, gaps=gaps, progress=on_progress,
                      strict=strict, report=report, rebuild=rebuild,
                      max_log_bytes=int(max_log_mb * 2**20) if max_log_mb else None,
                      data_out=data_out_arg, storage=storage_opts, formats=_formats_dir(formats))
    summary = _run_or_exit(opts, bar)
    _print_run(summary, out, quiet=quiet, strict=strict, tables=tables)
    raise typer.Exit(summary.exit_code)


def _check_choice(value: str, choices, hint: str) -> None:
    """A usage error (exit 2) unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise typer.BadParameter(f"must be {_one_of(choices)}", param_hint=hint)


def _progress_bar(show: bool) -> tuple[Any, Callable[[str, int, int], None] | None]:
    """``run --progress``: a transient rich progress bar (one task per kind of work) and the
    callback the driver calls, or ``(None, None)``."""
    if not show:
        return None, None
    from rich.progress import Progress

    bar = Progress(transient=True)
    tasks: dict[str, Any] = {}

    def on_progress(kind: str, done: int, total: int) -> None:
        if kind not in tasks:
            tasks[kind] = bar.add_task(kind, total=total)
        bar.update(tasks[kind], completed=done)
    return bar, on_progress


def _run_or_exit(opts, bar) -> Any:
    """The run (inside the progress bar, if any); its errors as exit codes: stopped by SIGTERM
    143, an --out inside the archive or a file 2 (usage), any other seatrial error 1 (fatal)."""
    from seatrial.run import driver

    try:
        with bar if bar is not None else contextlib.nullcontext():
            return driver.run(opts)
    except RunInterrupted as exc:
        _err(str(exc))
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except OutputFolderError as exc:  # --out inside the archive, or a file: a usage error
        _err(str(exc))
        raise typer.Exit(EXIT_USAGE) from None
    except SeatrialError as exc:
        _fatal(str(exc))


def _print_run(summary, out: Path, *, quiet: bool, strict: bool, tables: bool) -> None:
    """What the run changed: the full summary, or (``-q``) its one line; failed data checks and
    (``--strict`` or ``-q``) the files rejected in the ledger, on stderr when they set the exit code."""
    from seatrial.report import render

    if not quiet:
        render.print_run(_console(), summary, tables=tables)
    else:
        typer.echo(render.one_line(summary))
        for name, n, desc in summary.failed_checks:  # never hidden: stderr even with -q
            _err(f"data check failed: {name} ({n} rows): {desc}")
    if summary.rejected_in_ledger and (strict or quiet):  # the full report lists them already
        msg = (f"{summary.rejected_in_ledger} file(s) rejected in the ledger "
               f"({summary.rejected} in this run): `seatrial query rejected_files --out {out}`")
        if strict:
            _err(msg)
        else:
            typer.echo(msg)
    if summary.failed_checks:
        names = ", ".join(name for name, _, _ in summary.failed_checks)
        _err(f"{len(summary.failed_checks)} data check(s) failed: {names} "
             f"(exit {summary.exit_code}; `seatrial check --out {out}` lists them)")


def _formats_dir(formats: Optional[Path]) -> Optional[Path]:
    """``run --formats DIR``: the folder, absolute (workers may run elsewhere), or a usage error."""
    if formats is None:
        return None
    if not formats.is_dir():
        raise typer.BadParameter(f"{formats}: not a folder of format files", param_hint="--formats")
    return formats.resolve()


@app.command("report")
def report_cmd(out: Path = OUT_OPT):
    """Write the fleet report OUT/report/index.html (one self-contained page, no network)."""
    from seatrial.report import html as fleet_report

    fleet_report.report_command(out)


@app.command()
def simulate(out: Path = typer.Argument(..., help="Folder to write a synthetic fleet archive into."),
             vessels: int = typer.Option(4, "--vessels", help="Number of vessels."),
             trials: int = typer.Option(5, "--trials", help="Trials per vessel."),
             seed: int = typer.Option(0, "--seed", help="Random seed (the archive is deterministic)."),
             rate_hz: float = typer.Option(10.0, "--rate-hz", help="Logger sample rate [Hz]."),
             duration_s: Optional[float] = typer.Option(None, "--duration-s", help="Pad each trial to this length [s]."),
             years: float = typer.Option(0.0, "--years", help="Spread each vessel's trial dates over this many years."),
             loading: Optional[list[str]] = typer.Option(None, "--loading", help="Loading conditions cycled over the "
                                                         "trials (repeatable: laden, ballast)."),
             fouling: float = typer.Option(0.0, "--fouling", help="Hull fouling: T' rises this many percent a year "
                                                                  "since the last docking."),
             docking_every: Optional[float] = typer.Option(None, "--docking-every", help="A docking (T' reset) every "
                                                           "this many years."),
             course_changes: int = typer.Option(0, "--course-changes", help="Course-keeping records get this many "
                                                "+-5 deg set-course changes (30 min, moderate sea): K, T from course keeping."),
             course_keeping_every: int = typer.Option(6, "--course-keeping-every", help="Every n-th trial of a vessel "
                                                      "is a course-keeping record.")):
    """Write a synthetic fleet archive with known K, T and effects (and, with --years, --loading,
    --fouling, --course-changes, something to trend)."""
    from seatrial.sim.schedules import LOADING_FACTORS
    from seatrial.sim.simulate import simulate_fleet

    bad = [x for x in loading or [] if x not in LOADING_FACTORS]
    if bad:
        typer.echo(f"error: --loading {bad[0]!r}: known {', '.join(LOADING_FACTORS)}", err=True)
        raise typer.Exit(2)
    truth = simulate_fleet(out, vessels, trials, seed, rate_hz=rate_hz, duration_s=duration_s, years=years,
                           loadings=loading or None, fouling_pct_per_year=fouling, docking_every_years=docking_every,
                           course_changes=course_changes, course_keeping_every=course_keeping_every)
    typer.echo(f"wrote {len(truth)} trials of {vessels} vessels to {out}")


@app.command("simulate-day")
def simulate_day(out: Path = typer.Argument(..., help="Archive folder to write the trial day into."),
                 rate_hz: float = typer.Option(2.0, "--rate-hz", help="Logger sample rate [Hz]."),
                 seed: int = typer.Option(0, "--seed", help="Seed of the sensor noise and the wave yaw."),
                 separate: bool = typer.Option(False, "--separate",
                                               help="Also write each manoeuvre as its own file (OUT/kvlcc2-files).")):
    """Write a sea-trial day of the MMG KVLCC2 in one NMEA log: OUT/kvlcc2-day (docs/conventions.md §8)."""
    from seatrial.sim import trial_day

    day = trial_day.simulate_trial_day(trial_day.DAY_PROGRAMME, rate_hz=rate_hz, seed=seed)
    path = trial_day.write_trial_day(Path(out) / "kvlcc2-day", day)
    typer.echo(f"wrote {path}: {len(day.manoeuvres)} manoeuvres in {day.record.t[-1] / 3600:.1f} h")
    if separate:
        files = trial_day.write_manoeuvre_files(Path(out) / "kvlcc2-files", day)
        typer.echo(f"wrote {len(files)} manoeuvre files to {Path(out) / 'kvlcc2-files'}")


@app.command()
def charts(out: Path = typer.Option(Path("out/charts"), "--out", "-o", help="Folder for PNGs and tables."),
           db_out: Optional[Path] = typer.Option(Path("out"), "--db-out",
                                                 help="Output folder whose fleet.duckdb receives the "
                                                      "journee_coefficients table ('' to skip).")):
    """Regenerate Journée's Figures 4–7 and the C1–C5 tables by simulation."""
    from seatrial.report.charts import make_charts
    from seatrial.run import driver
    from seatrial.store.db import DB_NAME

    try:
        res = make_charts(out)
    except SeatrialError as exc:  # e.g. matplotlib missing: names the extra to install
        _fatal(str(exc))
    for p in res.get("figures", []) + res.get("tables", []):
        typer.echo(f"wrote {p}")
    if db_out and str(db_out):
        try:
            n = driver.write_table(db_out, "journee_coefficients", res["journee_coefficients"])
        except SeatrialError as exc:
            _fatal(str(exc))
        typer.echo(f"journee_coefficients: {n} rows in {db_out / DB_NAME}")


FORMAT_OPT = typer.Option("table", "--format", "-f",
                          help="table (rounded, for reading) | csv | json | parquet (unrounded, full precision)")
OUTPUT_OPT = typer.Option(None, "--output", help="Write the result to FILE instead of stdout (needed for parquet; "
                          "--format table with --output writes csv).")
PARAM_OPT = typer.Option(None, "--param", "-p", metavar="NAME=VALUE",
                         help="A query parameter ($NAME in the SQL), repeatable: --param vessel=cargo-a.")


def _emit(table, fmt: str, output: Optional[Path], title: str) -> None:
    from seatrial.store import queries

    if fmt == "table" and output is None:
        from seatrial.report import render

        render.print_frame(_console(), table.to_pandas(), title=title)
        return
    try:
        queries.write_result(table, "csv" if fmt == "table" else fmt, output)
    except queries.QueryUsageError as exc:
        raise typer.BadParameter(str(exc), param_hint="--format/--output") from None
    except OSError as exc:
        _fatal(f"{output}: cannot write: {exc.strerror or exc}")


def _check_format(fmt: str, output: Optional[Path]) -> None:
    from seatrial.store import queries

    if fmt not in queries.FORMATS:
        raise typer.BadParameter(f"must be one of {', '.join(queries.FORMATS)}", param_hint="--format")
    if fmt == "parquet" and output is None:
        raise typer.BadParameter("parquet writes a file: give --output FILE.parquet", param_hint="--format")


@app.command()
def query(name: Optional[str] = typer.Argument(None, help="Named query (see --list)."),
          out: Path = OUT_OPT,
          fmt: str = FORMAT_OPT,
          output: Optional[Path] = OUTPUT_OPT,
          param: Optional[list[str]] = PARAM_OPT,
          list_: bool = typer.Option(False, "--list", "-l", help="List the named queries and their parameters.")):
    """Run a named SQL query from sql/queries/ against out/fleet.duckdb (read-only).

    Exit codes: 0 ok; 1 no database, unknown query or the query failed; 2 usage error
    (unknown --param, malformed NAME=VALUE, bad --format, parquet without --output)."""
    from seatrial.store import queries

    if list_ or name is None:
        for qname, desc in queries.list_queries():
            ps = queries.describe_params(queries.load_query(qname))
            typer.echo(f"{qname:28s} {desc}" + (f"  [params: {ps}]" if ps else ""))
        return
    _check_format(fmt, output)
    try:
        q = queries.load_query(name)
        params = queries.bind_params(q, queries.parse_params(param))
    except queries.QueryUsageError as exc:
        raise typer.BadParameter(str(exc), param_hint="--param") from None
    except SeatrialError as exc:
        _fatal(str(exc))
    try:
        table = queries.execute(q.sql, out, params, what=f"query '{name}'")
    except SeatrialError as exc:
        _fatal(str(exc))
    _emit(table, fmt, output, name)


@app.command("sql")
def sql_cmd(statement: str = typer.Argument(..., help='SQL to run, e.g. "SELECT * FROM vessel_imo_verdict".'),
            out: Path = OUT_OPT,
            fmt: str = FORMAT_OPT,
            output: Optional[Path] = OUTPUT_OPT,
            param: Optional[list[str]] = PARAM_OPT):
    """Run ad-hoc SQL against out/fleet.duckdb on a read-only connection (tables, views:
    docs/schema.md). Same formats as `query`; --param NAME=VALUE binds $NAME.

    Exit codes: 0 ok; 1 no database or the SQL failed (syntax, unknown name, a write);
    2 usage error (malformed --param, bad --format, parquet without --output)."""
    from seatrial.store import queries

    _check_format(fmt, output)
    try:
        params = queries.parse_params(param)
    except queries.QueryUsageError as exc:
        raise typer.BadParameter(str(exc), param_hint="--param") from None
    try:
        table = queries.execute(statement, out, params or None)
    except SeatrialError as exc:
        _fatal(str(exc))
    _emit(table, fmt, output, "sql")


@app.command()
def check(out: Path = OUT_OPT):
    """Run the data checks of sql/checks/ (each must return zero rows); exit 4 if any fails
    (the code `seatrial run` uses for a failed check), 1 when there is no database."""
    from seatrial.report import render
    from seatrial.store import checks, db

    path = out / db.DB_NAME
    if not path.exists():
        _fatal(f"{path}: no database here; run `seatrial run ARCHIVE --out {out}` first")
    try:
        con = db.connect(path, read_only=True, verify=True)  # every block read: a damaged one fails
    except SeatrialError as exc:
        _fatal(str(exc))
    try:
        results = checks.run_checks(con)
    finally:
        con.close()
    import pandas as pd

    render.print_frame(_console(), pd.DataFrame([{"check": r.name, "rows": r.n_rows,
                                                   "result": "ok" if r.passed else "FAILED",
                                                   "notes": r.description} for r in results]),
                       title="Data checks (each must return zero rows)")
    if any(not r.passed for r in results):
        raise typer.Exit(EXIT_CHECKS_FAILED)


def _trial_args(vessel_or_trial: str, trial: Optional[str]) -> tuple[Optional[str], str]:
    return (vessel_or_trial, trial) if trial is not None else (None, vessel_or_trial)


TRIAL_ARG = typer.Argument(..., metavar="VESSEL [TRIAL]",
                           help="Vessel id and trial id (the trial's file path in the vessel folder "
                                "without its suffix); a trial id alone is enough when only one vessel has it.")


@app.command()
def show(vessel_or_trial: Optional[str] = typer.Argument(None, metavar="VESSEL [TRIAL]",
                                                      help="Vessel id and trial id (the trial's file path in the "
                                                           "vessel folder without its suffix); a trial id alone is "
                                                           "enough when only one vessel has it. With --tables: a "
                                                           "vessel id (or nothing: every vessel)."),
         trial: Optional[str] = typer.Argument(None, metavar="", show_default=False),
         out: Path = OUT_OPT,
         tables: bool = typer.Option(False, "--tables",
                                     help="Print the per-trial tables (K, T by method, IMO, λ, J, model gaps, "
                                          "rejected files) of the vessel, or of every vessel, instead of a trace."),
         print_only: bool = typer.Option(False, "--print", help="Print the .rrd path only."),
         web: bool = typer.Option(False, "--web", help="Serve rerun's web viewer on localhost "
                                                       "(no display needed); Ctrl-C stops it."),
         port: int = typer.Option(9090, "--port", min=0, max=65535,
                                  help="HTTP port of --web (0: a free one). The recording is served over "
                                       "gRPC on another free localhost port.")):
    """Open the rerun viewer on a trial's trace with its layout (traces/seatrial.rbl):
    seatrial show VESSEL TRIAL. Without a display it prints the command that opens both
    files elsewhere; --web serves the viewer in a browser instead. `seatrial show [VESSEL]
    --tables` prints the stored per-trial tables instead (what `seatrial run --tables` prints)."""
    from seatrial.store import queries

    if tables:
        _show_tables(out, vessel_or_trial, trial)
        return
    if vessel_or_trial is None:
        raise typer.BadParameter("give VESSEL [TRIAL] (or --tables for the tables of every vessel)",
                                 param_hint="VESSEL [TRIAL]")
    vessel_id, trial_id = _trial_args(vessel_or_trial, trial)
    try:
        path = queries.trace_for(trial_id, out, vessel_id=vessel_id)
    except SeatrialError as exc:
        _fatal(str(exc))
    if print_only:
        typer.echo(str(path))
        return
    from seatrial.report import traces

    try:
        blueprint = traces.blueprint_for(path)
    except OSError as exc:  # OUT/traces not writable and the layout missing
        _fatal(f"cannot write the traces' layout beside {path}: {exc}")
    if web:
        _serve_web(traces, path, blueprint, port)
        return
    try:
        traces.open_viewer(path, blueprint=blueprint)
    except (SeatrialError, RuntimeError, FileNotFoundError) as exc:  # no display, no viewer binary
        _fatal(str(exc))
    typer.echo(f"opened the rerun viewer on {path} with the layout {blueprint}")


def _show_tables(out: Path, vessel: Optional[str], trial: Optional[str]) -> None:
    """``seatrial show [VESSEL] --tables``: the per-trial tables from the database (read-only)."""
    from seatrial.report import render
    from seatrial.store import db

    if trial is not None:
        raise typer.BadParameter("--tables takes a vessel id (or none), not a trial", param_hint="--tables")
    path = out / db.DB_NAME
    if not path.exists():
        _fatal(f"{path}: no database here; run `seatrial run ARCHIVE --out {out}` first")
    con = db.connect(path, read_only=True)
    try:
        if vessel is not None:
            known = [r[0] for r in con.execute("SELECT vessel_id FROM vessels ORDER BY 1").fetchall()]
            if vessel not in known:
                _fatal(f"no vessel '{vessel}' in {path} (vessels: {', '.join(known[:20])}"
                       f"{', ...' if len(known) > 20 else ''})")
        render.print_tables(_console(), con, vessels=None if vessel is None else [vessel])
    finally:
        con.close()


def _serve_web(traces, path: Path, blueprint: Path, port: int) -> None:
    """Run ``rerun --serve-web`` in the foreground, bound to localhost, until Ctrl-C or SIGTERM
    (the viewer process is stopped with us). Its own output goes to stderr."""
    import signal
    import subprocess

    web_port = port or traces.free_port()
    grpc_port = traces.free_port()
    cmd = traces.web_viewer_command(path, blueprint, web_port=web_port, grpc_port=grpc_port)
    try:
        # its own process group: the `rerun` entry point is a Python wrapper that starts the
        # native viewer, so stopping means signalling the whole group
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=sys.stderr.fileno(),
                                start_new_session=True)
    except OSError as exc:
        _fatal(f"cannot start the rerun web viewer ({' '.join(cmd)}): {exc}")
    typer.echo(f"serving the rerun web viewer on {traces.web_viewer_url(web_port, grpc_port)}")
    typer.echo(f"trace {path}, layout {blueprint}; Ctrl-C stops it")
    sys.stdout.flush()

    def _stop(signum, _frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, _stop)
    try:
        rc = proc.wait()
    except KeyboardInterrupt:
        rc = 0
    finally:
        signal.signal(signal.SIGTERM, old)
        _stop_group(proc)
    if rc:
        _fatal(f"the rerun web viewer stopped with exit code {rc} ({' '.join(cmd)})")


def _stop_group(proc) -> None:
    """SIGTERM the process group of ``proc`` (started with start_new_session), SIGKILL after 10 s."""
    import os
    import signal
    import subprocess

    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 10)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
        try:  # the wrapper is gone; give the native viewer of its group the same signal
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        break


@app.command()
def trace(vessel_or_trial: str = TRIAL_ARG,
          trial: Optional[str] = typer.Argument(None, metavar="", show_default=False),
          out: Path = OUT_OPT):
    """Write a trial's trace now from the stored data (takes the run lock; records it, so
    `seatrial show VESSEL TRIAL` opens it). Prints the .rrd path."""
    from seatrial.run.trace_command import make_trace

    vessel_id, trial_id = _trial_args(vessel_or_trial, trial)
    try:
        path, vessel_id, trial_id = make_trace(out, trial_id, vessel_id=vessel_id)
    except SeatrialError as exc:
        _fatal(str(exc))
    import logging

    logging.getLogger(__name__).info("trace written: %s", path, extra={"vessel": vessel_id, "trial": trial_id})
    typer.echo(str(path))


@app.command()
def gaps(out: Path = OUT_OPT,
         vessel: Optional[str] = typer.Option(None, "--vessel", help="Only this vessel."),
         traces: str = typer.Option(DEFAULT_TRACE_POLICY, "--traces", help=TRACES_HELP)):
    """Run the model-gap workflow on the stored trials and print its narrative."""
    from seatrial.report import render
    from seatrial.run import driver

    try:
        summary = driver.run_gaps(out, vessel=vessel, traces=traces)
    except SeatrialError as exc:
        _fatal(str(exc))
    render.print_gaps(_console(), summary)


def main() -> None:
    """Console entry: a fatal error is one line naming what failed, never a bare traceback
    (set SEATRIAL_DEBUG=1 to see the traceback)."""
    import os

    try:
        app()
    except Exception as exc:  # noqa: BLE001 - the last line of defence for the CLI
        if os.environ.get("SEATRIAL_DEBUG"):
            raise
        _err(f"internal error: {type(exc).__name__}: {exc} (rerun with SEATRIAL_DEBUG=1 for the traceback)")
        sys.exit(1)


if __name__ == "__main__":
    main()
