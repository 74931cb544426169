"""What a run changed, in tens of lines: the run summary printed first at default verbosity and
stored as ``digest`` in ``OUT/run_summary.json`` (issue #24 item 1).

``snapshot(con)`` reads the state before a run writes (the ledger and each vessel's K', T');
``digest(con, before, summary)`` compares it with the state after the run and returns plain
data (JSON-able):

* ``run``: files new / changed / unchanged / rejected / missing, trials ingested, vessels;
* ``imo_failing``: the vessels failing IMO MSC.137(76), worst margin first;
* ``kt_moved``: the vessels whose median K' or T' (output_error) moved by more than
  ``MOVE_FRACTION`` since the run before (``kt_new``: vessels with no K', T' before);
* ``failed_checks``: the data checks that returned rows;
* ``vessels``: one row per vessel this run changed: trials, K', T', IMO verdict and worst
  margin, J with the ship's and the J-optimal autopilot, the model gap's first effect with its
  fitted values.

``report.render.print_digest(console, digest)`` prints it; ``log_trial_details(con, summary)`` logs one
debug line per trial the run analysed (``-vv``). The per-trial tables are
``render.print_tables`` (``seatrial run --tables``, ``seatrial show [VESSEL] --tables``).
The statements are the files ``sql/report/digest_*.sql`` (``store.queries.report_sql``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import pandas as pd

from seatrial.store.queries import report_sql

__all__ = ["MOVE_FRACTION", "Snapshot", "digest", "digest_lines", "log_trial_details", "snapshot", "vessel_frame"]

log = logging.getLogger(__name__)

#: a vessel's median K' or T' "moved" when it changed by more than this fraction (2 %: the
#: scatter of the output-error fit between zigzags of one ship is under 1 % on the forward model,
#: docs/journee_accuracy.md; a fouled hull's T' rises by a few percent a year)
MOVE_FRACTION = 0.02


@dataclass
class Snapshot:
    """The state a run starts from: the ledger ``{path: (sha256, config_hash, status)}`` and
    each vessel's median K', T' (output_error, zigzag trials)."""

    files: dict = field(default_factory=dict)
    kt: dict = field(default_factory=dict)


def snapshot(con) -> Snapshot:
    """The ledger and the vessels' K', T' before the run writes (an empty database: empty)."""
    try:
        files = {p: (sha, ch, st) for p, sha, ch, st in
                 con.execute(report_sql("digest_ledger")).fetchall()}
        kt = {v: (k, t) for v, k, t, _ in con.execute(report_sql("digest_kt_medians")).fetchall()}
    except Exception:  # noqa: BLE001 - a database without the tables yet (a first run): nothing before
        return Snapshot()
    return Snapshot(files=files, kt=kt)


def _num(v):
    """A float for JSON: None for NULL / NaN."""
    if v is None or v is pd.NA:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(f) else f


def _rel_change(before, after):
    if before is None or after is None or before == 0:
        return None
    return (after - before) / abs(before)


def _file_counts(con, before: Snapshot, summary) -> dict:
    now = {p: (sha, ch, st) for p, sha, ch, st in
           con.execute(report_sql("digest_ledger")).fetchall()}
    new = changed = unchanged = 0
    for p, (sha, ch, st) in now.items():
        if st == "missing":
            continue
        old = before.files.get(p)
        if old is None or old[2] == "missing":
            new += 1
        elif old[0] != sha or old[1] != ch:
            changed += 1
        else:
            unchanged += 1
    codes: dict[str, int] = {}
    for _path, reason in summary.rejects:
        code = (reason or "").split(":", 1)[0].strip() or "rejected"
        codes[code] = codes.get(code, 0) + 1
    return {"files_seen": summary.files_seen, "files_new": new, "files_changed": changed,
            "files_unchanged": unchanged, "files_rejected": summary.rejected,
            "rejected_by_reason": dict(sorted(codes.items(), key=lambda kv: (-kv[1], kv[0]))),
            "files_rejected_in_ledger": summary.rejected_in_ledger, "files_missing": summary.missing}


def _first_effects(con) -> dict[str, str]:
    """Per vessel, the model gap's first effect with its fitted values (view gap_parameters):
    'neutral_rudder (delta_r_deg +0.299 deg)'; 'none' when the base model is kept."""
    out: dict[str, str] = {}
    steps = con.execute(report_sql("digest_gap_last_step")).fetchall()
    for vid, last in steps:
        out[vid] = "none (the first-order model explains the trials)" if not last else ""
    try:
        rows = con.execute(report_sql("digest_first_effect")).fetchall()
    except Exception:  # noqa: BLE001 - no gap_parameters view (an old database): the effect alone
        rows = con.execute(report_sql("digest_first_effect_no_view")).fetchall()
    parts: dict[str, list[str]] = {}
    effects: dict[str, str] = {}
    for vid, effect, par, value, unit, at_bound, ident in rows:
        effects[vid] = effect
        if par is not None and value is not None:
            if at_bound or ident is False:  # no estimate (issue #22 item 4): no number
                parts.setdefault(vid, []).append(f"{par} " + ("at a search bound" if at_bound else "not identified"))
                continue
            num = f"{value:+.2f}" if unit in ("deg", "deg/s") and abs(value) < 1000 else f"{value:+.3g}"
            parts.setdefault(vid, []).append(f"{par} {num} {unit or ''}".rstrip())
    for vid, effect in effects.items():
        out[vid] = effect + (f" ({', '.join(parts[vid])})" if parts.get(vid) else "")
    return out


def digest(con, before: Snapshot, summary) -> dict:
    """The run's summary as plain data (module docstring); ``con``: the run's connection after
    its writes, the views created."""
    run = _file_counts(con, before, summary)
    n_trials, n_vessels = con.execute(report_sql("digest_counts")).fetchone()
    run.update({"trials_ingested": summary.ingested, "trials_in_database": n_trials, "vessels": n_vessels,
                "vessels_analysed": len(summary.vessels_analysed), "warnings": len(summary.warnings),
                "exit_code": summary.exit_code})
    verdicts = con.execute(report_sql("digest_imo_verdicts")).fetchall()
    verdict = {v[0]: v for v in verdicts}
    imo_failing = [{"vessel_id": v, "worst_margin_deg": _num(m), "worst_trial_id": t, "worst_zigzag": z,
                    "n_failed": nf, "n_zigzags": nz}
                   for v, vd, m, t, z, nf, nz in verdicts if vd == "fail"]
    kt_after = {v: (k, t) for v, k, t, _ in con.execute(report_sql("digest_kt_medians")).fetchall()}
    moved, new_kt = [], []
    for vid, (k, t) in sorted(kt_after.items()):
        if vid not in before.kt:
            new_kt.append(vid)
            continue
        k0, t0 = before.kt[vid]
        dk, dt = _rel_change(k0, k), _rel_change(t0, t)
        if any(d is not None and abs(d) > MOVE_FRACTION for d in (dk, dt)):
            moved.append({"vessel_id": vid, "K_prime_before": _num(k0), "K_prime": _num(k),
                          "K_prime_change": _num(dk), "T_prime_before": _num(t0), "T_prime": _num(t),
                          "T_prime_change": _num(dt)})
    counts = dict(con.execute(report_sql("digest_trials_per_vessel")).fetchall())
    try:
        j = {v: (g, o) for v, g, o in con.execute(report_sql("digest_j")).fetchall()}
    except Exception:  # noqa: BLE001 - an old database without the view
        j = {}
    effects = _first_effects(con)
    changed = sorted(set(summary.vessels_analysed) | {v for v, c in summary.per_vessel.items()
                                                      if c.get("ingested") and v in counts})
    vessels = []
    for vid in changed:
        vd = verdict.get(vid)
        k, t = kt_after.get(vid, (None, None))
        jg, jo = j.get(vid, (None, None))
        vessels.append({"vessel_id": vid, "trials": counts.get(vid, 0), "K_prime": _num(k), "T_prime": _num(t),
                        "imo_verdict": vd[1] if vd else "not assessed",
                        "worst_margin_deg": _num(vd[2]) if vd else None,
                        "J_given_autopilot": _num(jg), "J_optimal_autopilot": _num(jo),
                        "first_gap_effect": effects.get(vid)})
    return {"run": run, "imo_failing": imo_failing, "kt_moved": moved, "kt_new": new_kt,
            "move_fraction": MOVE_FRACTION,
            "failed_checks": [{"check": n, "rows": r, "description": d} for n, r, d in summary.failed_checks],
            "vessels": vessels}


def _f(v, fmt: str, empty: str = "-") -> str:
    return empty if v is None else format(v, fmt)


#: the failing vessels named one by one in the IMO line; the rest are counted
IMO_NAMED = 8


def digest_lines(d: dict, summary) -> list[str]:
    """The run block as text lines (``report.render.print_digest`` prints them; tests read them)."""
    r = d["run"]
    rej = ", ".join(f"{c} {n}" for c, n in r["rejected_by_reason"].items())
    lines = [f"seatrial run {summary.archive} -> {summary.out}: exit {r['exit_code']} "
             f"({summary.timings.get('total', 0):.1f} s)",
             f"  files    {r['files_seen']} in the archive: {r['files_new']} new, {r['files_changed']} changed, "
             f"{r['files_unchanged']} unchanged, {r['files_missing']} missing; {r['files_rejected']} rejected"
             + (f" ({rej})" if rej else "")
             + (f"; {r['files_rejected_in_ledger']} rejected in the ledger: seatrial query rejected_files"
                if r["files_rejected_in_ledger"] else ""),
             f"  trials   {r['trials_ingested']} ingested by this run; {r['trials_in_database']} in the database, "
             f"{r['vessels']} vessels ({r['vessels_analysed']} analysed by this run)"]
    fails = d["imo_failing"]
    if fails:
        named = ", ".join(f"{f['vessel_id']} {_f(f['worst_margin_deg'], '+.1f')}° ({f['worst_trial_id']})"
                          for f in fails[:IMO_NAMED])
        more = f", and {len(fails) - IMO_NAMED} more (seatrial query imo_verdicts --param verdict=fail)" \
            if len(fails) > IMO_NAMED else ""
        lines.append(f"  IMO      {len(fails)} of {r['vessels']} vessels fail, worst margin first: {named}{more}")
    else:
        lines.append(f"  IMO      no vessel fails (of {r['vessels']})")
    moved = d["kt_moved"]
    pct = f"{d['move_fraction']:.0%}"
    if moved:
        items = ", ".join(f"{m['vessel_id']} K' {_f(m['K_prime_change'], '+.1%')} T' {_f(m['T_prime_change'], '+.1%')}"
                          for m in moved[:IMO_NAMED])
        more = f", and {len(moved) - IMO_NAMED} more" if len(moved) > IMO_NAMED else ""
        kt_line = f"  K', T'   {len(moved)} vessel(s) moved by more than {pct}: {items}{more}"
    else:
        kt_line = f"  K', T'   no vessel moved by more than {pct}"
    if d["kt_new"]:
        kt_line += f"; {len(d['kt_new'])} vessel(s) with a first K', T'"
    lines.append(kt_line)
    if d["failed_checks"]:
        lines.append(f"  checks   {len(d['failed_checks'])} FAILED: "
                     + ", ".join(f"{c['check']} ({c['rows']} rows)" for c in d["failed_checks"])
                     + " (seatrial check)")
    else:
        lines.append("  checks   all data checks pass")
    if r["warnings"]:
        lines.append(f"  warnings {r['warnings']} (on stderr; all in run_summary.json)")
    return lines


def vessel_frame(d: dict) -> pd.DataFrame:
    """One row per vessel this run changed, with the printed column names."""
    rows = [{"vessel": v["vessel_id"], "trials": v["trials"], "K'": _f(v["K_prime"], ".3f"),
             "T'": _f(v["T_prime"], ".3f"), "IMO": {"fail": "FAIL", "pass": "pass"}.get(v["imo_verdict"], "n/a"),
             "worst margin [°]": _f(v["worst_margin_deg"], "+.1f"),
             "J ship's AP [%]": _f(v["J_given_autopilot"], ".3f"),
             "J optimal AP [%]": _f(v["J_optimal_autopilot"], ".3f"),
             "model gap: first effect": v["first_gap_effect"] or "-"} for v in d["vessels"]]
    return pd.DataFrame(rows, columns=["vessel", "trials", "K'", "T'", "IMO", "worst margin [°]", "J ship's AP [%]",
                                       "J optimal AP [%]", "model gap: first effect"])


def log_trial_details(con, summary) -> None:
    """``-vv``: one debug line per trial of the vessels this run analysed (format, samples, K',
    T' of the output-error fit, IMO verdict and worst margin, warnings) and the run's timings."""
    if not log.isEnabledFor(logging.DEBUG):
        return
    vessels = sorted(set(summary.vessels_analysed))
    if vessels:
        rows = con.execute(report_sql("digest_trial_details"), {"vessel_ids": vessels}).fetchall()
        for vid, tid, kind, fmt, n, kp, tp, status, imo, margin, warns in rows:
            imo_txt = "n/a" if imo is None else ("pass" if imo else "FAIL")
            log.debug("trial %s/%s: %s, %s, %s samples; K' %s T' %s (%s); IMO %s, margin %s deg; %d warning(s)",
                      vid, tid, kind, fmt, n, _f(_num(kp), ".3f"), _f(_num(tp), ".3f"), status or "-", imo_txt,
                      _f(_num(margin), "+.2f"), len([w for w in (warns or "").split("; ") if w]),
                      extra={"vessel": vid, "trial": tid})
    for k, v in sorted(summary.timings.items()):
        log.debug("timing %s: %.2f s", k, v, extra={"timing": k, "seconds": round(v, 3)})
