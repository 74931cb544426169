"""Rich rendering of run summaries and query results for the terminal (CLI layer)."""

from __future__ import annotations

import math

import pandas as pd


def _fmt(v, nd=3):
    if v is None or (isinstance(v, float) and math.isnan(v)) or v is pd.NA:
        return "-"
    if isinstance(v, float):
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.3g}"
        return f"{v:.{nd}f}"
    return str(v)


def print_frame(console, df: pd.DataFrame, title: str | None = None, nd: int = 3) -> None:
    from rich.table import Table

    table = Table(title=title, show_lines=False)
    for c in df.columns:
        table.add_column(str(c), overflow="fold")
    for row in df.itertuples(index=False):
        table.add_row(*(_fmt(v, nd) for v in row))
    console.print(table)


def one_line(summary) -> str:
    return (f"{summary.files_seen} files: {summary.ingested} ingested, {summary.rejected} rejected, "
            f"{summary.unchanged} unchanged, {summary.missing} missing from archive "
            f"({summary.timings.get('total', 0):.1f} s)")


def print_run(console, summary) -> None:
    """The end-of-run report: per vessel, per trial K/T by method and IMO verdict,
    λ and J, model gaps, rejects with reasons."""
    from pipeline import db, reporting

    console.print(f"[bold]seatrial run[/bold] {summary.archive} -> {summary.out}")
    console.print(one_line(summary))
    if summary.stale_lock_recovered:
        console.print("note: recovered a stale lock left by a killed run")
    con = db.connect(f"{summary.out}/fleet.duckdb", read_only=True)
    try:
        frames = reporting.summary_frames(con)
    finally:
        con.close()
    v = frames["vessels"]
    if not v.empty:
        print_frame(console, v, title="Vessels")
    kt = frames["kt"]
    if not kt.empty:
        wide = kt.pivot_table(index=["vessel_id", "trial_id", "d", "first_side", "imo_pass"],
                              columns="method", values=["K", "T", "K_prime", "T_prime", "delta_r"],
                              aggfunc="first", dropna=False)
        wide.columns = [f"{a}[{b[:2]}]" if False else f"{a}:{_short(b)}" for a, b in wide.columns]
        keep = [c for c in wide.columns if c.split(":")[0] in ("K", "T", "K_prime", "T_prime", "delta_r")]
        wide = wide[sorted(keep, key=lambda c: (["K", "T", "K_prime", "T_prime", "delta_r"].index(c.split(":")[0]), c))]
        wide = wide.reset_index()
        wide["imo_pass"] = wide["imo_pass"].map({True: "pass", False: "FAIL"}).fillna("-")
        print_frame(console, wide, title="K [1/s], T [s], K', T', δr [deg] per zigzag (jq = Journée quick, "
                                        "em = exact match, oe = output error); IMO verdict")
    lam = frames["lambda"]
    if not lam.empty:
        print_frame(console, lam[["vessel_id", "constraint", "lambda1", "lambda2", "lambda3", "estimated_inputs"]],
                    title="Hasegawa weighting factors λ1 [%/rad²], λ2 [%/rad²], λ3 [%]", nd=1)
    crit = frames["criterion"]
    if not crit.empty:
        print_frame(console, crit, title="Predicted J [%] per vessel: given and J-optimal autopilot")
    for vid, text in sorted(summary.narratives.items()):
        if text:
            console.print(f"[bold]Model gaps, {vid}[/bold]\n{text}")
    rej = frames["rejects"]
    if not rej.empty:
        print_frame(console, rej, title=f"Rejected files ({len(rej)})")
    for w in summary.warnings[:20]:
        console.print(f"warning: {w}")


def _short(method: str) -> str:
    return {"journee_quick": "jq", "exact_match": "em", "output_error": "oe"}.get(method, method)


def print_gaps(console, summary) -> None:
    for vid, text in sorted(summary.narratives.items()):
        console.print(f"[bold]Model gaps, {vid}[/bold]\n{text or '(no zigzag trials)'}")
    for w in summary.warnings:
        console.print(f"warning: {w}")
