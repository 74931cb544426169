"""Rich rendering of run summaries and query results for the terminal (CLI layer)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from seatrial.physics.imo import zigzag_label

__all__ = ["ID_NAMES", "WARNINGS_SHOWN", "WRAP", "WRAP_MIN", "cell_len_title", "is_free_text", "is_id_column",
           "kt_speed_cells", "layout", "log_warnings", "one_line", "print_digest", "print_frame", "print_gaps",
           "print_run", "print_tables", "warning_fields"]

def _fmt(v, nd=3):
    if v is None or (isinstance(v, float) and math.isnan(v)) or v is pd.NA:
        return "-"
    if isinstance(v, float):
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.3g}"
        return f"{v:.{nd}f}"
    return str(v)


#: free-text columns: in a terminal they wrap (and shrink) before any id or number is cut
WRAP = ("estimated_inputs", "reason", "narrative", "notes", "warnings", "explanation", "parameters", "message",
        "description", "fitted_values", "failed_zigzags", "trial_ids", "imo_reason", "worst_half_cycle",
        "model gap: first effect", "failing_trials", "rule", "disturbance")
#: id columns: never cut, never wrapped
ID_NAMES = ("vessel", "trial", "path", "file", "check", "vessel_id", "trial_id", "group", "group_name", "query")
#: a free-text column keeps at least this many characters a line when it shrinks
WRAP_MIN = 24


def is_id_column(name: str) -> bool:
    """An id: ``vessel_id``, ``trial_id``, ``path``, any ``*_id``, the CLI's ``vessel`` and ``trial``."""
    n = str(name)
    return n in ID_NAMES or n.endswith("_id")


def is_free_text(name: str, cells: list[str]) -> bool:
    """A free-text column: a known name (``WRAP``), or a non-id column whose cells hold spaces
    and run past 40 characters."""
    n = str(name)
    if n in WRAP:
        return True
    if is_id_column(n):
        return False
    return any(len(c) > 40 and " " in c for c in cells)


def layout(df_cells: dict[str, list[str]], width: int | None) -> tuple[dict[str, int], list[str], list[str]]:
    """Column widths for a table of text cells ``{column: cells}`` in ``width`` characters
    (None: not a terminal: every column at its full width, whatever the total).

    In a terminal: ids and numbers keep their full width; free-text columns wrap, shrinking
    (widest first) down to ``WRAP_MIN``; if the table is still too wide, the rightmost columns
    that are neither ids nor free text are left out, then free-text ones. Ids are never cut
    (a table of ids alone wider than the terminal is printed wider). Returns (widths of the
    shown columns, the wrapped columns, the left-out columns)."""
    from rich.cells import cell_len

    natural = {c: max([cell_len(str(c))] + [cell_len(x) for x in cells]) for c, cells in df_cells.items()}
    if width is None:
        return natural, [], []
    cols = list(df_cells)
    free = [c for c in cols if is_free_text(c, df_cells[c])]

    def total(ws):
        return sum(ws.values()) + 3 * len(ws) + 1   # padding and borders of rich's box

    widths = dict(natural)
    wrapped: list[str] = []
    while total(widths) > width:
        over = [c for c in free if c in widths and widths[c] > max(WRAP_MIN, cell_len(str(c)))]
        if not over:
            break
        c = max(over, key=lambda x: widths[x])
        floor = max(WRAP_MIN, cell_len(str(c)))
        widths[c] = max(floor, widths[c] - (total(widths) - width))
        if c not in wrapped:
            wrapped.append(c)
    dropped: list[str] = []
    for group in ([c for c in reversed(cols) if not is_id_column(c) and c not in free],
                  [c for c in reversed(cols) if c in free]):
        for c in group:
            if total(widths) <= width:
                break
            if len(widths) > 1:
                widths.pop(c)
                dropped.append(c)
    return widths, [c for c in wrapped if c in widths], dropped


def print_frame(console, df: pd.DataFrame, title: str | None = None, nd: int = 3) -> None:
    """``df`` as a rich table that never cuts an id (issue #24 item 2). Not a terminal (a pipe,
    a file): whole rows, every column at its full width, however wide. A terminal: free text
    wraps first (``layout``); a column that still does not fit is left out and a note under
    the table names it (``--format csv`` or a pipe gives every column)."""
    from rich.markup import escape
    from rich.table import Table

    cells = {str(c): [_fmt(v, nd) for v in df[c]] for c in df.columns}
    terminal = console.is_terminal
    widths, wrapped, dropped = layout(cells, console.width if terminal else None)
    # units such as "[s]" or "[deg]" must not be read as rich markup
    table = Table(title=escape(title) if title else None, show_lines=False)
    shown = [c for c in cells if c in widths]
    for c in shown:
        wrap = c in wrapped
        table.add_column(escape(c), width=widths[c], no_wrap=not wrap, overflow="fold" if wrap else "ignore")
    for i in range(len(df)):
        table.add_row(*(escape(cells[c][i]) for c in shown))
    need = sum(widths.values()) + 3 * len(widths) + 1
    old = console.width
    try:
        if not terminal or need > old:
            console.width = max(need, cell_len_title(title))
        console.print(table)
    finally:
        console.width = old
    if dropped:
        console.print(f"note: column(s) {', '.join(dropped)} left out to fit the {old}-column terminal "
                      f"(a pipe or --format csv prints every column)", markup=False, highlight=False)


def cell_len_title(title: str | None) -> int:
    from rich.cells import cell_len

    return cell_len(title or "") + 2


def one_line(summary) -> str:
    return (f"{summary.files_seen} files: {summary.ingested} ingested, {summary.rejected} rejected, "
            f"{summary.unchanged} unchanged, {summary.missing} missing from archive "
            f"({summary.timings.get('total', 0):.1f} s)")


def print_run(console, summary, *, tables: bool = False) -> None:
    """The end of a run: what it changed (``run_digest``: one block, one line per vessel it
    changed), the -vv trial lines, the warnings (stderr), and with ``tables`` the per-trial
    tables (``print_tables``)."""
    from seatrial.report import run_digest
    from seatrial.store import db

    digest = getattr(summary, "digest", None)
    if digest:
        print_digest(console, digest, summary)
    else:
        console.print(f"seatrial run {summary.archive} -> {summary.out}", markup=False)
        console.print(one_line(summary), markup=False)
    if summary.stale_lock_recovered:
        console.print("note: recovered a stale lock left by a killed run")
    con = db.connect(Path(summary.out) / db.DB_NAME, read_only=True)
    try:
        run_digest.log_trial_details(con, summary)
        if tables:
            print_tables(console, con, narratives=summary.narratives)
    finally:
        con.close()
    log_warnings(summary)
    if tables or not digest:
        for name, n, desc in summary.failed_checks:
            console.print(f"data check failed: {name} ({n} rows): {desc}", markup=False)
    if getattr(summary, "report_path", None):
        console.print(f"fleet report: {summary.report_path} (open it in a browser)", markup=False)
    if not tables:
        console.print(f"per-trial tables: seatrial show --tables --out {summary.out} "
                      f"(one vessel: seatrial show VESSEL --tables)", markup=False, highlight=False)


def print_tables(console, con, vessels: list[str] | None = None, narratives: dict | None = None) -> None:
    """The per-trial tables of the stored results (all vessels, or ``vessels``): the vessels,
    K, T per zigzag trial by method with the IMO verdict, λ1-λ3, the predicted J, the model-gap
    narratives and the rejected files."""
    from seatrial.report import trace_data as reporting

    frames = reporting.summary_frames(con)
    if vessels is not None:
        keep = set(vessels)
        for k in ("vessels", "kt", "lambda", "criterion", "narratives"):
            if not frames[k].empty:
                frames[k] = frames[k][frames[k]["vessel_id"].isin(keep)]
        rej = frames["rejects"]
        frames["rejects"] = rej[[p.split("/", 1)[0] in keep for p in rej["path"]]] if not rej.empty else rej
    v = frames["vessels"]
    if not v.empty:
        print_frame(console, v, title="Vessels")
    kt = frames["kt"]
    if not kt.empty:
        from seatrial.identify import METHODS

        method_order = {m: i for i, m in enumerate(METHODS)}
        full_scale = "scale_ratio" in kt and bool((kt["scale_ratio"].fillna(1.0) != 1.0).any())
        # one sort and one pass (a groupby with a sort per trial took 3.5 s for 1000 trials);
        # d, trig, first_side and imo_pass are the trial's, the same on each of its rows
        kt = kt.assign(_order=kt["method"].map(method_order)).sort_values(
            ["vessel_id", "trial_id", "_order"], kind="stable", na_position="last")
        firsts = ~kt.duplicated(["vessel_id", "trial_id"]).to_numpy()
        rows = []
        r: Any  # a row of DuckDB's columns: pandas-stubs types each field as any scalar
        for first, r in zip(firsts, kt.itertuples(index=False)):
            if first:
                label = zigzag_label(r.d, r.trig)
                zz = f"{label} {r.first_side or ''}".strip() if label else "-"
                imo = {True: "pass", False: "FAIL"}.get(r.imo_pass, "-") if pd.notna(r.imo_pass) else "-"
            ok = r.status == "ok"
            rows.append({"vessel": r.vessel_id if first else "", "trial": r.trial_id if first else "",
                         "zigzag": zz if first else "", "method": r.method,
                         "K [1/s]": f"{r.K:.4g}" if ok else "-", "T [s]": f"{r.T:.4g}" if ok else "-",
                         "K'": f"{r.K_prime:.3f}" if ok else "-", "T'": f"{r.T_prime:.3f}" if ok else "-",
                         "δr [°]": f"{r.delta_r:+.2f}" if ok and pd.notna(r.delta_r) else "-",
                         **kt_speed_cells(r, ok, first=first, full_scale=full_scale),
                         "status": r.status, "IMO": imo if first else ""})
        print_frame(console, pd.DataFrame(rows), title="Nomoto K, T per zigzag trial by method; IMO verdict"
                    + ("; full scale by Froude scaling (scale_ratio)" if full_scale else ""))
    lam = frames["lambda"]
    if not lam.empty:
        print_frame(console, lam[["vessel_id", "speed_constraint", "lambda1", "lambda2", "lambda3", "estimated_inputs"]],
                    title="Hasegawa weighting factors λ1 [%/rad²], λ2 [%/rad²], λ3 [%]", nd=1)
    crit = frames["criterion"]
    if not crit.empty:
        print_frame(console, crit, title="Predicted J [%] per vessel: given and J-optimal autopilot")
    stored = frames["narratives"]
    texts = dict(zip(stored["vessel_id"], stored["narrative"])) if not stored.empty else {}
    texts.update({k: t for k, t in (narratives or {}).items() if t and (vessels is None or k in vessels)})
    for vid, text in sorted(texts.items()):
        console.print(f"[bold]Model gaps, {vid}[/bold]")
        console.print(text, markup=False)
    rej = frames["rejects"]
    if not rej.empty:
        print_frame(console, rej, title=f"Rejected files ({len(rej)})")


def kt_speed_cells(r, ok: bool, *, first: bool, full_scale: bool) -> dict:
    """The CLI K/T table's speed and scale cells of one kt_estimates row: U [m/s], the speed
    of K', T' (the trial's approach speed; "nominal" marks the vessel.toml fallback), and K, T
    at full scale when any vessel is a model test."""
    u = getattr(r, "speed_mps", None)
    src = getattr(r, "approach_speed_source", None)
    cells = {"U [m/s]": (f"{u:.3g}" + (" nominal" if src == "nominal" else "")) if first and pd.notna(u) else ""}
    if full_scale:
        kf, tf = getattr(r, "K_full_scale", None), getattr(r, "T_full_scale", None)
        cells["K full [1/s]"] = f"{kf:.4g}" if ok and pd.notna(kf) else "-"
        cells["T full [s]"] = f"{tf:.4g}" if ok and pd.notna(tf) else "-"
    return cells


#: warnings shown in the text log at the default verbosity (all with -v or --log-format json)
WARNINGS_SHOWN = 20


def warning_fields(warning: str, vessels) -> dict:
    """``{"vessel": ...}`` of a run warning ``"<vessel_id>: ..."`` when it names a known vessel."""
    for v in sorted((str(v) for v in vessels), key=len, reverse=True):
        if warning.startswith(f"{v}: "):
            return {"vessel": v}
    return {}


def log_warnings(summary, limit: int | None = WARNINGS_SHOWN) -> None:
    """The run's warnings on stderr through logging (level WARNING: hidden by -q), each
    with its vessel as a field. At the default verbosity in text, the first ``limit``
    and a count of the rest (all are in run_summary.json)."""
    import logging

    from seatrial.common import logs

    log = logging.getLogger(__name__)
    cfg = logs.current()
    if cfg.fmt == "json" or cfg.verbosity > 0:
        limit = None
    vessels = set(getattr(summary, "per_vessel", {}) or {}) | set(getattr(summary, "vessels_analysed", []) or [])
    shown = summary.warnings if limit is None else summary.warnings[:limit]
    for w in shown:
        log.warning("%s", w, extra=warning_fields(w, vessels))
    if len(shown) < len(summary.warnings):
        log.warning("... and %d more warnings (run_summary.json; -v shows all)",
                    len(summary.warnings) - len(shown))


def print_gaps(console, summary) -> None:
    for vid, text in sorted(summary.narratives.items()):
        console.print(f"[bold]Model gaps, {vid}[/bold]")
        console.print(text or "(no zigzag trials)", markup=False)
    log_warnings(summary, limit=None)


def print_digest(console, d: dict, summary) -> None:
    """The run block, then one line per vessel this run changed (a table)."""
    from seatrial.report import run_digest

    for ln in run_digest.digest_lines(d, summary):
        console.print(ln, markup=False, highlight=False, soft_wrap=True)
    vf = run_digest.vessel_frame(d)
    if vf.empty:
        console.print("No vessel changed by this run.", markup=False)
        return
    print_frame(console, vf, title=f"Vessels changed by this run ({len(vf)}); K', T' median output-error "
                                   f"fit, J at constant speed")
