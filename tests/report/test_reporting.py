"""What the pipeline's reports show: traces read back with rerun's RrdReader (sample_trials run);
the fleet report and the CLI table on a small archive of real-ship cases (issue #12): zigzags
named rudder/trigger (10/5, 20/10), a free-running model test at λ = 45.7 with K and T at full
scale and the IMO limits of its full-scale L/V; figures that stay laid out with long ids."""

from __future__ import annotations

import io
import math
import re
import shutil
import warnings
from html.parser import HTMLParser
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest

from seatrial.physics.units import KNOT
from seatrial.physics.zigzag import LinearNomoto
from seatrial.report import fleet_data, fleet_figures
from seatrial.report import html as fleet_report
from seatrial.report.traces import read_trace
from seatrial.run.jobs import RunOptions
from seatrial.sim.rawwriters import write_nmea_tag, write_sidecar, write_vessel_toml
from seatrial.sim.simulate import simulate_zigzag_record


def test_pipeline_traces_match_the_normalized_parquet(sample_run):
    out, summary = sample_run
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    rows = con.execute("SELECT t.trial_id, t.normalized_path, t.trace_path, c.imo_pass FROM trials t "
                       "LEFT JOIN zigzag_characteristics c USING (trial_id) WHERE t.trace_path IS NOT NULL "
                       "ORDER BY t.trial_id").fetchall()
    failing = {r[0] for r in con.execute("SELECT trial_id FROM zigzag_characteristics WHERE NOT imo_pass").fetchall()}
    kt = con.execute("SELECT trial_id, method FROM kt_estimates WHERE status = 'ok'").fetchall()
    gaps = con.execute("SELECT count(*) FROM model_gaps").fetchone()[0]
    con.close()
    assert rows, "the flagged policy traced nothing on the sample archive"
    assert (out / "traces" / "seatrial.rbl").is_file()  # the layout shared by all traces
    # --traces flagged (report.traces.select_traces): per vessel the worst IMO fail is traced,
    # and at most FLAGGED_PER_VESSEL trials
    from seatrial.report.traces import FLAGGED_PER_VESSEL

    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    worst = {r[0] for r in con.execute(
        "SELECT arg_min(trial_id, imo_margin_deg) FROM zigzag_trials WHERE NOT imo_pass GROUP BY vessel_id").fetchall()}
    per_vessel = con.execute("SELECT max(n) FROM (SELECT count(*) AS n FROM trials WHERE trace_path IS NOT NULL "
                             "GROUP BY vessel_id)").fetchone()[0]
    con.close()
    assert worst and worst <= {r[0] for r in rows} and failing >= worst
    assert per_vessel <= FLAGGED_PER_VESSEL
    for trial_id, norm, trace, _imo in rows:
        frame = pd.read_parquet(out / norm)
        tr = read_trace(out / trace)
        h = tr["heading/measured"]
        assert len(h["values"]) == len(frame)
        np.testing.assert_allclose(h["values"], frame["heading_deg"].to_numpy(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(h["time"], frame["t"].to_numpy(), atol=1e-9)
        methods = {m for t, m in kt if t == trial_id}
        for m in methods:  # every identified model is drawn, with its residual
            assert f"heading/{m}" in tr and f"residual/{m}" in tr
            # models and residuals are curves at 1 Hz (trace_write.CURVE_HZ) on a subset of the frame's instants
            hm = np.interp(tr[f"heading/{m}"]["time"], h["time"], h["values"])
            np.testing.assert_allclose(tr[f"residual/{m}"]["values"], hm - tr[f"heading/{m}"]["values"], atol=1e-9)
        if gaps:
            assert "heading/gap_base" in tr and "heading/gap_extended" in tr
        assert len(tr["rudder/execute"]["values"]) >= 3
        assert len(tr["heading/overshoot"]["values"]) >= 3
        assert any("execute" in t for t in tr["events"]["text"])


# --------------------------------------------------------------------------- real-ship cases

# A 7 m free-running model of KVLCC2 at 1.18 m/s (issue #12's model tests; ship L 320 m, so
# λ = 320 / 7 = 45.7) and a 150 m cargo ship, both linear Nomoto ships with K' = 2.0, T' = 2.5
# (the forward model, seatrial.sim). Zigzags rudder/trigger as the sidecar names them.
LAMBDA = 45.7
MODEL = {"id": "model-k", "name": "KVLCC2 model", "hull_form": "tanker", "lpp_m": 7.0, "beam_m": 1.27,
         "draught_m": 0.455, "block_coefficient": 0.81, "speed_kn": 1.18 / KNOT, "rudder_area_m2": 0.0539,
         "scale_ratio": LAMBDA}
SHIP = {"id": "ship-a", "name": "Ship A", "hull_form": "cargo", "lpp_m": 150.0, "beam_m": 25.0, "draught_m": 9.0,
        "block_coefficient": 0.7, "speed_kn": 14.0, "rudder_area_m2": 28.0}
K_PRIME, T_PRIME = 2.0, 2.5
TRIALS = {"ship-a": [(10, 5), (20, 10), (10, 10)], "model-k": [(10, 10), (20, 20), (10, 5)]}


@pytest.fixture(scope="module")
def real_ships(tmp_path_factory):
    """The two vessels run through the pipeline (serial, no gaps, no traces); (out, summary)."""
    from seatrial.run import driver

    root = tmp_path_factory.mktemp("real_ships")
    archive, out = root / "archive", root / "out"
    rng = np.random.default_rng(5)
    for v, rate in ((SHIP, 2.0), (MODEL, 5.0)):
        vdir = archive / v["id"]
        vdir.mkdir(parents=True)
        write_vessel_toml(vdir / "vessel.toml", v)
        U, L = v["speed_kn"] * KNOT, v["lpp_m"]
        plant = LinearNomoto(K_PRIME * U / L, T_PRIME * L / U, 0.0)
        for d, trig in TRIALS[v["id"]]:
            rec = simulate_zigzag_record(plant, d, trig, rate_hz=rate, rng=rng, speed_mps=U)
            write_nmea_tag(vdir / f"zz{d}-{trig}.nmea", rec)
            write_sidecar(vdir / f"zz{d}-{trig}.toml",
                          {"kind": "zigzag", "rudder_deg": d, "trigger_deg": trig, "date": "2026-03-02"})
    summary = driver.run(RunOptions(archive=archive, out=out, executor="serial", traces="none", gaps=False))
    assert summary.rejected == 0, summary.rejects
    return out, summary


class _Tables(HTMLParser):
    """The cells of every <table id=...> with a <thead>: id -> (headers, rows of cell texts)."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, tuple[list[str], list[list[str]]]] = {}
        self._id = None
        self._head = False
        self._cell = None
        self._row = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table" and a.get("id"):
            self._id = a["id"]
            self.tables[self._id] = ([], [])
        elif self._id and tag == "thead":
            self._head = True
        elif self._id and tag == "tr":
            self._row = []
        elif self._id and tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "table":
            self._id = None
        elif self._id and tag == "thead":
            self._head = False
        elif self._id and tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif self._id and tag == "tr" and self._row is not None:
            head, rows = self.tables[self._id]
            if self._head:
                head.extend(self._row)
            else:
                rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def page_tables(page: str) -> dict[str, list[dict[str, str]]]:
    """id -> rows as {header: cell}, for the tables with a header row."""
    p = _Tables()
    p.feed(page)
    out = {}
    for tid, (head, rows) in p.tables.items():
        if not head:
            continue
        assert len(set(head)) == len(head), f"{tid}: a header twice: {head}"
        out[tid] = [dict(zip(head, r)) for r in rows]
    return out


def _page(out: Path) -> str:
    return fleet_report.write_report(out).read_text(encoding="utf-8")


def _figure_texts(page: str, fig_id: str) -> list[str]:
    """The texts of one figure (matplotlib writes each text drawn as paths after a comment)."""
    i = page.index(f'<figure id="{fig_id}"')
    return re.findall(r"<!-- (.*?) -->", page[i:page.index("</figure>", i)])


def test_every_zigzag_is_named_rudder_over_trigger(real_ships):
    """A 10/5 trial is "10/5" and a 20/10 "20/10" (issue #12 item 1: the CLI printed rudder/rudder,
    "10/10" and "20/20"): in the report's IMO and K, T tables, the legend of the trend figure and
    the CLI's end-of-run table."""
    from rich.console import Console

    from seatrial.report.render import print_run

    out, summary = real_ships
    page = _page(out)
    tables = page_tables(page)
    expected = {(v, f"zz{d}-{t}"): f"{d}/{t}" for v, trials in TRIALS.items() for d, t in trials}
    for tid in ("imo-trials", "kt-table"):
        shown = {(r["vessel"], r["trial"]): r["zigzag"] for r in tables[tid]}
        assert shown == expected, tid
    legend = _figure_texts(page, "fig-kt-dates-ship-a")
    assert {"10/5, loading: unknown", "20/10, loading: unknown", "10/10, loading: unknown"} <= set(legend), legend
    console = Console(file=io.StringIO(), width=250, record=True)
    print_run(console, summary, tables=True)
    text = console.export_text()
    for (vid, tid), name in expected.items():
        row = next(line for line in text.splitlines() if f" {tid} " in line and f" {vid} " in line)
        assert re.search(rf"│ {re.escape(name)} ", row), row


def test_figures_name_shared_trial_ids_by_vessel_and_do_not_zoom_into_noise(real_ships):
    """Both vessels have a zz10-10 and a zz10-5: the IMO figure names each bar vessel: trial. All
    ten estimates are K' = 2.0, T' = 2.5 to 0.1 % (one forward model): the K′-T′ figure shows them
    as one cluster with plain ticks, not an offset "+2" and a 0.0002 grid."""
    out, _ = real_ships
    page = _page(out)
    imo = _figure_texts(page, "fig-imo-margins")
    assert {"model-k: zz10-10", "ship-a: zz10-10"} <= set(imo), imo
    kt = _figure_texts(page, "fig-kt-hull-form")
    assert not any(t.startswith(("+", "−", "-")) or "1e" in t for t in kt), kt
    ticks = [float(t) for t in kt if re.fullmatch(r"\d+\.\d+", t)]
    assert ticks and max(ticks) - min(ticks) > 0.1, ticks


def test_zigzag_names_keep_a_measured_trigger():
    """The report's names are seatrial.physics.imo.zigzag_label's: a trigger that is not a whole
    degree keeps its tenth ("15/1.4", not "15/1"); unknown angles read "zigzag"."""
    assert fleet_figures.zigzag_names([15.0, 10.0, 20.0, math.nan], [1.4, 5.0, 10.0, 5.0]) == [
        "15/1.4", "10/5", "20/10", "zigzag"]
    assert fleet_figures.zigzag_names(pd.Series([10.0, None]), pd.Series([pd.NA, 5.0], dtype="Float64")) == [
        "zigzag", "zigzag"]


def _kt_rows(tables, vessel_id):
    return [r for r in tables["kt-table"] if r["vessel"] == vessel_id]


def test_model_test_shows_full_scale_k_t_and_full_scale_imo_limits(real_ships, tmp_path):
    """A model test at λ = 45.7: the overview says so (λ, model and full-scale Lpp); K and T are
    given at full scale too; the IMO limits are those of the full-scale L/V.

    Truth: the forward model's ship at full scale (Froude scaling, ITTC 7.5-02-06-01: lengths
    × λ, speeds and times × √λ): L = 7 m × 45.7 = 319.9 m, U = 1.18 m/s × √45.7 = 7.977 m/s, so
    K = K' U / L = 0.04987 1/s and T = T' L / U = 100.3 s with K' = 2.0, T' = 2.5;
    L/V = 40.10 s, so MSC.137(76) §5.4.2 gives the 10/10 limits 20° (L/V ≥ 30 s) and 40°."""
    out, _ = real_ships
    L_full, U_full = 7.0 * LAMBDA, 1.18 * math.sqrt(LAMBDA)
    K_full, T_full = K_PRIME * U_full / L_full, T_PRIME * L_full / U_full
    page = _page(out)
    tables = page_tables(page)
    note = re.sub(r"<[^>]+>", "", page[page.index('id="model-tests"'):page.index("</div>", page.index('id="model-tests"'))])
    assert "model-k: a free-running model test at scale 1:45.7" in note
    assert "model Lpp 7.00 m, full-scale Lpp 319.9 m" in note and "ship-a" not in note
    vessels = {r["vessel"]: r for r in tables["vessels-table"]}
    assert vessels["model-k"]["scale"] == "model 1:45.7" and vessels["model-k"]["Lpp full scale [m]"] == "319.9"
    assert vessels["ship-a"]["scale"] == "full scale" and vessels["ship-a"]["Lpp full scale [m]"] == "150.0"

    def check(tables):
        model = _kt_rows(tables, "model-k")
        assert len(model) == 3
        for r in model:
            k, t = float(r["K full scale [1/s]"]), float(r["T full scale [s]"])
            assert k == pytest.approx(K_full, rel=0.01) and t == pytest.approx(T_full, rel=0.01), r
            assert k == pytest.approx(float(r["K as tested [1/s]"]) / math.sqrt(LAMBDA), rel=2e-3)
            assert t == pytest.approx(float(r["T as tested [s]"]) * math.sqrt(LAMBDA), rel=2e-3)
            assert float(r["K′ [-]"]) == pytest.approx(K_PRIME, rel=0.01)
        for r in _kt_rows(tables, "ship-a"):   # a ship: full scale is as tested
            assert r["K full scale [1/s]"] == r["K as tested [1/s]"] and r["T full scale [s]"] == r["T as tested [s]"]

    check(tables)
    imo = {(r["vessel"], r["trial"]): r for r in tables["imo-trials"]}
    zz10 = imo[("model-k", "zz10-10")]
    assert float(zz10["L/V full scale [s]"]) == pytest.approx(L_full / U_full, abs=0.05)
    assert (zz10["1st limit [deg]"], zz10["2nd limit [deg]"]) == ("20.0", "40.0"), zz10

    # once the identification stores K_full_scale, T_full_scale (schema 4), the page shows the same
    copy = tmp_path / "out"
    copy.mkdir()
    shutil.copy(out / "fleet.duckdb", copy / "fleet.duckdb")
    con = duckdb.connect(str(copy / "fleet.duckdb"))
    try:
        con.execute(f"UPDATE kt_estimates SET K_full_scale = K / sqrt({LAMBDA}), T_full_scale = T * sqrt({LAMBDA}) "
                    "WHERE vessel_id = 'model-k'")
        con.execute("UPDATE kt_estimates SET K_full_scale = K, T_full_scale = T WHERE vessel_id = 'ship-a'")
        con.execute("UPDATE kt_estimates SET speed_mps = 1.18 WHERE vessel_id = 'model-k'")  # the U of K', T'
    finally:
        con.close()
    stored = page_tables(_page(copy))
    check(stored)
    speed = "U of K′, T′ [m/s]"
    # the identification stores the U of K', T' (kt_estimates.speed_mps: the trial's measured approach
    # speed, docs/conventions.md §5): the column shows it; the copy's overwritten 1.18 shows through
    assert all(r[speed] for r in tables["kt-table"] if r["K′ [-]"])
    assert [r.pop(speed) for r in stored["kt-table"] if r["vessel"] == "model-k"] == ["1.180"] * 3
    for r in tables["kt-table"]:
        r.pop(speed)
    assert [r for r in stored["kt-table"] if r["vessel"] == "model-k"] == \
        [r for r in tables["kt-table"] if r["vessel"] == "model-k"]


def test_a_fleet_of_full_scale_ships_shows_no_model_columns(sample_run):
    """With no model test in the fleet the overview and K, T table keep their plain columns."""
    out, _ = sample_run
    data = fleet_data.load_report_data(out)
    tables = page_tables(fleet_report.render_html(data))
    assert "scale" not in tables["vessels-table"][0] and "Lpp [m]" in tables["vessels-table"][0]
    assert "K [1/s]" in tables["kt-table"][0] and "K full scale [1/s]" not in tables["kt-table"][0]
    assert 'id="model-tests"' not in fleet_report.render_html(data)


LONG_TRIAL = "zz10_" + "x" * 230    # a 235-character trial id (tests/run/test_archive_identity.py's file name)
LONG_VESSEL = "ship-" + "y" * 200


@pytest.mark.parametrize("name, draw", [
    ("imo", lambda: fleet_figures.figure_imo_margins(pd.DataFrame(
        {"trial_id": [LONG_TRIAL, "zz20"], "first_margin_deg": [3.0, -1.0], "second_margin_deg": [5.0, 2.0]}))),
    ("kt", lambda: fleet_figures.figure_kt_hull_form(pd.DataFrame(
        {"vessel_id": [LONG_VESSEL], "hull_form": ["cargo"], "K_prime": [2.0], "T_prime": [2.5]}))),
    ("j", lambda: fleet_figures.figure_j_ranking(pd.DataFrame(
        {"vessel_id": [LONG_VESSEL], "J_optimal_autopilot": [1.0], "J_given_autopilot": [2.0]}))),
    ("gaps", lambda: fleet_figures.figure_gap_chain(pd.DataFrame(
        {"step": [0], "effect": ["base " + "z" * 200], "gap_before_deg": [1.0], "gap_after_deg": [0.5]}), "v")),
])
def test_long_ids_leave_the_figures_laid_out(name, draw):
    """A 235-character trial id (legal: tests/run/test_archive_identity.py) as a tick or legend label
    made matplotlib give up the layout ("constrained_layout not applied because axes sizes
    collapsed to zero", on every fleet run with such a file): ids are cut in the middle in the
    figures, the tables keep them whole."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        svg = draw()
    texts = re.findall(r"<!-- (.*?) -->", svg)
    whole = [t for t in texts if LONG_TRIAL in t or LONG_VESSEL in t or "z" * 200 in t]
    assert whole == [], whole
    cut = [t for t in texts if "…" in t]
    assert cut and all(len(t.split(" (")[0]) <= fleet_figures.LABEL_CHARS for t in cut), cut


def test_imo_figure_of_a_large_fleet_has_one_bar_pair_per_vessel():
    """Up to MAX_TRIAL_BARS trials the figure names each trial; beyond, each vessel with its
    smallest margins (136 trials of 8 simulated vessels made a figure 3.7 m tall)."""
    n = fleet_figures.MAX_TRIAL_BARS + 1
    imo = pd.DataFrame({"vessel_id": [f"v{i % 3}" for i in range(n)], "trial_id": [f"t{i:03d}" for i in range(n)],
                        "first_margin_deg": np.linspace(-2.0, 8.0, n), "second_margin_deg": np.linspace(1.0, 20.0, n)})
    texts = re.findall(r"<!-- (.*?) -->", fleet_figures.figure_imo_margins(imo))
    assert {"v0", "v1", "v2"} <= set(texts) and not any(t.startswith("t0") for t in texts), texts
    assert any("smallest per vessel" in t for t in texts)
    few = re.findall(r"<!-- (.*?) -->", fleet_figures.figure_imo_margins(imo.iloc[:5]))
    assert {f"t{i:03d}" for i in range(5)} <= set(few) and any("per trial" in t for t in few)


def test_kt_figure_of_a_fleet_names_hull_forms():
    """50 vessels (the fleet bench's size) gave a legend of 50 entries, taller than the axes:
    "constrained_layout not applied" on every fleet run. Beyond MAX_LEGEND_VESSELS vessels the
    legend names the hull forms with their vessel counts."""
    rng = np.random.default_rng(1)
    forms = ["tanker", "bulker", "cargo", "roro", "ferry"]
    kt = pd.DataFrame({"vessel_id": [f"v{i:04d}" for i in range(50) for _ in range(17)],
                       "hull_form": [forms[i % 5] for i in range(50) for _ in range(17)],
                       "K_prime": rng.uniform(1, 3, 850), "T_prime": rng.uniform(1, 4, 850)})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        texts = re.findall(r"<!-- (.*?) -->", fleet_figures.figure_kt_hull_form(kt))
    assert {f"{f} (10 vessels)" for f in forms} <= set(texts), texts
    assert "hull form: vessel median (marker), trials (dots); 50 vessels" in texts, texts
    # vessels are named only as outliers of their hull form (at most MAX_OUTLIER_LABELS), never all 50
    med = kt.groupby("vessel_id").agg(hull_form=("hull_form", "first"), K_prime=("K_prime", "median"),
                                      T_prime=("T_prime", "median"))
    named = sorted(t for t in texts if t.startswith("v00"))
    assert named == sorted(fleet_figures.outlier_vessels(med)) and len(named) <= fleet_figures.MAX_OUTLIER_LABELS
    few = re.findall(r"<!-- (.*?) -->", fleet_figures.figure_kt_hull_form(kt[kt["vessel_id"] < "v0003"]))
    assert {"v0000 (tanker)", "v0001 (bulker)", "v0002 (cargo)"} <= set(few), few


def test_per_vessel_figures_drawn_in_parallel_are_the_same_page(real_ships, monkeypatch):
    """The per-vessel figures are drawn in a process pool for a large fleet (render_many; a 50-vessel
    fleet's 100 figures: 10.9 s serial, 6.4 s on 2 workers, measured on the 1000-trial bench fleet);
    the page must be byte-identical to the one drawn in this process."""
    import os

    from seatrial.report import fleet_figures

    pids = fleet_figures.render_many([(os.getpid, ())] * fleet_figures.PARALLEL_MIN_FIGURES, workers=2)
    assert os.getpid() not in pids              # the pool really drew them
    out, _ = real_ships
    data = fleet_data.load_report_data(out)
    serial = fleet_report.render_html(data, "out", workers=1)
    monkeypatch.setattr(fleet_figures, "PARALLEL_MIN_FIGURES", 2)
    assert len(fleet_report.vessel_figure_calls(data)) >= 2
    assert fleet_report.render_html(data, "out", workers=2) == serial


def test_the_run_draws_the_figures_on_its_workers_and_the_page_takes_them(sample_run, tmp_path, monkeypatch):
    """Issue #14: the page's figures (100 for a 50-vessel fleet, ~9 CPU-s) are drawn on the run's
    workers into OUT/report/.figures while the executor is still up (run.driver
    _draw_report_figures); the page written after the database is in place finds every one of them
    by its inputs (figure_key), draws none, and is the page drawn without the cache, byte for byte."""
    src, summary = sample_run
    out = tmp_path / "out"
    shutil.copytree(src, out, ignore=shutil.ignore_patterns("normalized", ".seatrial.lock"))
    cache = fleet_report.figure_cache_dir(out)
    data = fleet_data.load_report_data(out)
    keys = {fleet_figures.figure_key(c) for c in fleet_report.figure_calls(data).values()}
    assert len(keys) >= 5 and {p.stem for p in cache.glob("*.svg")} == keys  # drawn by the run, every one
    assert "report_figures" in summary.timings and not [w for w in summary.warnings if "figures" in w]
    plain = fleet_report.render_html(data, str(out), workers=1)               # no cache: all drawn here

    def no_drawing(call):
        raise AssertionError(f"drew {call[0].__name__}: not found in the figure cache")

    monkeypatch.setattr(fleet_figures, "_draw", no_drawing)
    assert fleet_report.render_html(data, str(out), workers=1, cache=cache) == plain
    # the cache holds this page's figures only: one left from another fleet state goes
    (cache / ("0" * 64 + ".svg")).write_text("<svg/>")
    page = fleet_report.write_report(out).read_text(encoding="utf-8")  # written piece by piece
    assert {p.stem for p in cache.glob("*.svg")} == keys
    stamp = re.compile(r" · generated [^<]*</p>")
    assert stamp.sub("", page) == stamp.sub("", plain)


def test_figure_key_follows_the_values_not_the_objects():
    """Equal inputs give the same key however the frame was built; a change of one value in the
    last bit, of a column's type or of a label gives another."""
    kt = pd.DataFrame({"vessel_id": ["v1"] * 4, "trial_date": ["2026-01-01", "2026-02-01", None, "2026-03-01"],
                       "K_prime": [1.5, 1.6, np.nan, 1.7], "T_prime": [2.0, 2.1, 2.2, 2.3]})
    call = (fleet_figures.figure_kt_dates, (kt, "v1"))
    rebuilt = pd.concat([kt.iloc[:2], kt.iloc[2:]])[list(kt.columns)]           # other blocks, other objects
    rebuilt["vessel_id"] = ["".join(["v", "1"]) for _ in range(4)]
    key = fleet_figures.figure_key(call)
    assert fleet_figures.figure_key((fleet_figures.figure_kt_dates, (rebuilt, "v1"))) == key
    bumped = kt.copy()
    bumped.loc[3, "K_prime"] = np.nextafter(1.7, 2.0)
    as_float = kt.copy()
    as_float["T_prime"] = as_float["T_prime"].astype("float32")
    for other in [(fleet_figures.figure_kt_dates, (bumped, "v1")), (fleet_figures.figure_kt_dates, (kt, "v2")),
                  (fleet_figures.figure_kt_dates, (as_float, "v1")), (fleet_figures.figure_gap_chain, (kt, "v1"))]:
        assert fleet_figures.figure_key(other) != key


def test_a_fleet_chart_marks_each_vessel_and_names_its_outliers():
    """Issue #24 item 5: over 12 vessels the K'-T' chart draws one marker per vessel (its median)
    and names the vessels far from their hull form; a gap chart on the fleet's common axis draws
    a 0.06 deg residual small (its axis ends past the fleet's largest gap, not at 0.06)."""
    from matplotlib.figure import Figure

    rng = np.random.default_rng(1)
    rows = [{"vessel_id": f"tanker-{i:02d}", "hull_form": "tanker", "K_prime": 1.8 + rng.normal(0, 0.01),
             "T_prime": 3.0 + rng.normal(0, 0.02)} for i in range(20) for _ in range(3)]
    rows += [{"vessel_id": "odd-one", "hull_form": "tanker", "K_prime": 1.8, "T_prime": 4.0}] * 3
    kt = pd.DataFrame(rows)
    med = kt.groupby("vessel_id").agg(hull_form=("hull_form", "first"), K_prime=("K_prime", "median"),
                                      T_prime=("T_prime", "median"))
    assert fleet_figures.outlier_vessels(med) == ["odd-one"]
    texts = re.findall(r"<!-- (.*?) -->", fleet_figures.figure_kt_hull_form(kt))
    assert "odd-one" in texts and not any(t.startswith("tanker-") for t in texts), texts
    drawn = {}
    real = Figure.savefig

    def spy(self, *a, **kw):   # the axes' limits and the smallest text of the figure as drawn
        ax = self.axes[0]
        drawn["xlim"] = ax.get_xlim()
        drawn["font"] = min(t.get_fontsize() for t in self.findobj(lambda o: hasattr(o, "get_fontsize"))
                            if getattr(t, "get_text", lambda: "")())
        return real(self, *a, **kw)

    chain = pd.DataFrame({"step": [0], "effect": ["base"], "gap_before_deg": [None], "gap_after_deg": [0.06]})
    Figure.savefig = spy
    try:
        fleet_figures.figure_gap_chain(chain, "tanker-c", 8.05)
    finally:
        Figure.savefig = real
    assert drawn["xlim"][1] >= 8.05 and drawn["font"] >= fleet_figures.FONT_PT


def test_the_report_shows_the_checks_it_is_given_and_does_not_run_them_again(sample_run, tmp_path, monkeypatch):
    """A run runs the data checks once (run.driver._check_and_count) and hands their results to
    the fleet report (write_report(out, check_results)): the page shows those, and the checks
    are not run a second time (1.2 s on the 1000-trial bench fleet). Without results the report
    runs them itself, as `seatrial report` does."""
    from seatrial.store import checks as store_checks

    src, _ = sample_run
    out = tmp_path / "out"
    shutil.copytree(src, out, ignore=shutil.ignore_patterns("normalized", ".seatrial.lock"))
    given = [store_checks.CheckResult("given_check_one", "a check the caller ran", 0),
             store_checks.CheckResult("given_check_two", "another, failing", 3)]

    def no_checks(con):
        raise AssertionError("the report ran the checks again")

    with monkeypatch.context() as m:
        m.setattr(store_checks, "run_checks", no_checks)
        page = fleet_report.write_report(out, given).read_text(encoding="utf-8")
    assert "given_check_one" in page and "given_check_two" in page
    own = fleet_report.write_report(out).read_text(encoding="utf-8")
    assert "given_check_one" not in own and "kt_positive" in own
