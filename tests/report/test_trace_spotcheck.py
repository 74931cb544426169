"""Traces that answer a spot-check (issue #13 item 3), read back with rerun's RrdReader.

A one-vessel archive of the forward model (tests/helpers.small_archive: 10/10 and
20/20 zigzags as NMEA with dead-reckoned lat/lon, a course-keeping record as canonical CSV
without lat/lon) is run with ``--traces none``; ``seatrial trace`` then makes the traces on
demand. Expected values come from the stored Parquet and tables, and the IMO limits from the
formula of MSC.137(76) §5.3.3 computed here by hand.
"""

from __future__ import annotations

import json
import os
import re
import select
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pytest
from helpers import VESSEL, small_archive
from typer.testing import CliRunner

from seatrial.cli import app
from seatrial.report import trace_write, traces
from seatrial.run.jobs import RunOptions

runner = CliRunner()
VID = "ship0"
ZZ10, ZZ20, CK = "ship0_zz10_s", "ship0_zz20_p", "ship0_ck"


def _rows(out: Path, sql: str, params=()) -> list[dict]:
    con = duckdb.connect(str(out / "fleet.duckdb"), read_only=True)
    try:
        cur = con.execute(sql, list(params))
        cols = [d[0] for d in cur.description]
        return [dict(zip(cols, r)) for r in cur.fetchall()]
    finally:
        con.close()


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    from seatrial.run import driver

    root = tmp_path_factory.mktemp("arch")
    small_archive(root, n_vessels=1, seed=5, course_keeping=True)
    out = tmp_path_factory.mktemp("out")
    summary = driver.run(RunOptions(archive=root, out=out, executor="serial", traces="none",
                                           gaps=False, report=False))
    assert summary.ingested == 3
    # before any trace: the advice for an untraced trial must lead somewhere
    untraced = runner.invoke(app, ["show", VID, ZZ10, "--out", str(out), "--print"])
    made = {}
    for tid in (ZZ10, ZZ20, CK):
        res = runner.invoke(app, ["trace", VID, tid, "--out", str(out)])
        assert res.exit_code == 0, res.stderr
        made[tid] = Path(res.stdout.strip().splitlines()[-1])
    return out, made, untraced


def _parquet(out: Path, tid: str) -> pd.DataFrame:
    (row,) = _rows(out, "SELECT normalized_path FROM trials WHERE vessel_id = ? AND trial_id = ?", [VID, tid])
    return pd.read_parquet(out / row["normalized_path"])


def _char(out: Path, tid: str) -> dict:
    (row,) = _rows(out, "SELECT * FROM zigzag_characteristics WHERE vessel_id = ? AND trial_id = ?", [VID, tid])
    return row


def _l_over_v() -> float:
    # L/V [s] of the test vessel, by hand: Lpp 150 m over 14 kn (1 kn = 1852/3600 m/s)
    return VESSEL["lpp_m"] / (VESSEL["speed_kn"] * 1852.0 / 3600.0)


def test_untraced_trial_advice_names_the_trace_command(fleet):
    _, _, untraced = fleet
    assert untraced.exit_code == 1
    assert f"seatrial trace {VID} {ZZ10}" in untraced.stderr


def test_trace_command_writes_records_and_show_finds_it(fleet):
    out, made, _ = fleet
    for tid, path in made.items():
        assert path == traces.trace_path(out, VID, tid) and path.is_file()
        (row,) = _rows(out, "SELECT trace_path FROM trials WHERE vessel_id = ? AND trial_id = ?", [VID, tid])
        assert row["trace_path"] == str(path.relative_to(out))
        res = runner.invoke(app, ["show", VID, tid, "--out", str(out), "--print"])
        assert res.exit_code == 0 and Path(res.stdout.strip()) == path
    assert (out / "traces" / traces.BLUEPRINT_NAME).is_file()
    assert not list((out / "traces").rglob(".*tmp*"))


def test_trace_command_errors(fleet, tmp_path):
    out, _, _ = fleet
    res = runner.invoke(app, ["trace", VID, "no_such_trial", "--out", str(out)])
    assert res.exit_code == 1 and "no_such_trial" in res.stderr
    res = runner.invoke(app, ["trace", VID, ZZ10, "--out", str(tmp_path / "empty")])
    assert res.exit_code == 1 and "no database" in res.stderr


def test_trace_command_takes_the_run_lock(fleet):
    from seatrial.run.lock import RunLock

    out, made, _ = fleet
    before = made[ZZ10].stat().st_mtime_ns
    with RunLock(out):
        res = runner.invoke(app, ["trace", VID, ZZ10, "--out", str(out)])
    assert res.exit_code == 1 and "another seatrial run" in res.stderr
    assert made[ZZ10].stat().st_mtime_ns == before  # nothing written while another writer holds it


def test_entity_paths(fleet):
    from rerun.chunk import RrdReader

    out, made, _ = fleet
    paths = set(RrdReader(str(made[ZZ10])).store().schema().entity_paths())
    expected = {"/zigzag/heading_dev", "/rudder/measured", "/zigzag/trigger_plus", "/zigzag/trigger_minus",
                "/zigzag/imo_first_plus", "/zigzag/imo_first_minus", "/zigzag/imo_second_plus",
                "/zigzag/imo_second_minus", "/map/track", "/map/position", "/events"}
    assert expected <= paths
    paths20 = set(RrdReader(str(made[ZZ20])).store().schema().entity_paths())
    assert {"/zigzag/imo_first_plus", "/zigzag/imo_first_minus"} <= paths20
    assert not {"/zigzag/imo_second_plus", "/zigzag/imo_second_minus"} & paths20  # none set for 20/20


def test_imo_limit_lines_are_msc137_numbers(fleet):
    out, made, _ = fleet
    lv = _l_over_v()  # 20.83 s
    assert 10.0 <= lv < 30.0
    # MSC.137(76) §5.3.3.1 (10/10 first overshoot, 10 <= L/V < 30 s): 5 + 0.5 L/V deg;
    # §5.3.3.2 (10/10 second overshoot): 17.5 + 0.75 L/V deg; §5.3.3.3 (20/20 first): 25 deg.
    # The heading deviation may reach trigger + limit: lines at ±(10 + limit), ±(20 + 25).
    d10 = traces.read_trace(made[ZZ10])
    expected = {"imo_first_plus": 10 + (5 + 0.5 * lv), "imo_first_minus": -(10 + (5 + 0.5 * lv)),
                "imo_second_plus": 10 + (17.5 + 0.75 * lv), "imo_second_minus": -(10 + (17.5 + 0.75 * lv))}
    for name, value in expected.items():
        e = d10[f"zigzag/{name}"]
        np.testing.assert_allclose(e["values"], [value, value], rtol=0, atol=1e-9)
    t = _parquet(out, ZZ10)["t"].to_numpy()
    np.testing.assert_allclose(d10["zigzag/imo_first_plus"]["time"], t[[0, -1]], atol=1e-9)  # across the trial
    np.testing.assert_allclose(d10["zigzag/trigger_plus"]["values"], [10.0, 10.0])
    d20 = traces.read_trace(made[ZZ20])
    np.testing.assert_allclose(d20["zigzag/imo_first_plus"]["values"], [45.0, 45.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(d20["zigzag/imo_first_minus"]["values"], [-45.0, -45.0], rtol=0, atol=1e-9)


def test_verdict_is_the_last_event_with_margins(fleet):
    out, made, _ = fleet
    lv = _l_over_v()
    char = _char(out, ZZ10)
    ev = traces.read_trace(made[ZZ10])["events"]
    text, level = ev["text"][-1], ev["level"][-1]
    assert ev["time"][-1] == pytest.approx(_parquet(out, ZZ10)["t"].iloc[-1], abs=1e-9)
    assert text.startswith("IMO MSC.137(76) 10/10 zigzag")
    checks = [(char["imo_first_overshoot_deg"], 5 + 0.5 * lv, "first"),
              (char["imo_second_overshoot_deg"], 17.5 + 0.75 * lv, "second")]
    passed = all(ov <= lim for ov, lim, _ in checks)
    assert (": PASS" in text) is passed and (": FAIL" in text) is (not passed)
    assert level == ("INFO" if passed else "WARN")
    for ov, lim, name in checks:
        assert f"{name} overshoot {ov:.2f}°" in text
        assert f"{lim:.2f}° (margin {lim - ov:+.2f}°)" in text


def test_failing_verdict_names_the_negative_margin(tmp_path):
    # an invented 10/10 trial of L/V 20 s whose first overshoot of 16 deg exceeds 5 + 0.5*20 = 15 deg
    frame = pd.DataFrame({"t": np.arange(50.0), "heading_deg": np.zeros(50), "rudder_deg": np.zeros(50)})
    imo = {"rudder_nominal_deg": 10.0, "trigger_nominal_deg": 10.0, "imo_first_limit_deg": 15.0,
           "imo_second_limit_deg": 32.5, "imo_first_overshoot_deg": 16.0, "imo_second_overshoot_deg": 20.0,
           "imo_pass": False, "imo_reason": "first overshoot 16.0 > 15.0 deg", "l_over_v_s": 20.0}
    path = trace_write.write_trace(tmp_path / "f.rrd", vessel=VESSEL_NS, trial_id="f", frame=frame, imo=imo,
                              events=[(10.0, "info", "execute 1")])
    ev = traces.read_trace(path)["events"]
    assert ev["level"][-1] == "WARN" and ev["time"][-1] == 49.0
    assert ": FAIL" in ev["text"][-1] and "first overshoot 16.00° > 15.00° (margin -1.00°)" in ev["text"][-1]
    assert "second overshoot 20.00° <= 32.50° (margin +12.50°)" in ev["text"][-1]


class _V:
    id = "v"
    name = "invented"


VESSEL_NS = _V()


def test_heading_deviation_and_rudder_in_one_view(fleet):
    out, made, _ = fleet
    f = _parquet(out, ZZ10)
    psi0 = _char(out, ZZ10)["psi0_deg"]
    d = traces.read_trace(made[ZZ10])
    dev = d["zigzag/heading_dev"]
    np.testing.assert_allclose(dev["time"], f["t"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(dev["values"], f["heading_deg"] - psi0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["rudder/measured"]["values"], f["rudder_deg"], rtol=0, atol=1e-12)
    assert "zigzag/rudder" not in d  # shown in the zigzag view by the layout, not logged twice
    # the zigzag swings past the trigger both ways (the classic plot shows both sides)
    assert dev["values"].max() > 10.0 and dev["values"].min() < -10.0


def test_map_equals_the_logged_lat_lon(fleet):
    out, made, _ = fleet
    f = _parquet(out, ZZ10)
    ok = np.isfinite(f["lat_deg"]) & np.isfinite(f["lon_deg"])
    assert ok.sum() > 0.9 * len(f)  # the forward model's NMEA carries positions
    expected = np.column_stack([f["lat_deg"][ok], f["lon_deg"][ok]])
    d = traces.read_trace(made[ZZ10])
    (line,) = d["map/track"]["static"]["GeoLineStrings:line_strings"]
    np.testing.assert_allclose(np.asarray(line, dtype=float), expected, rtol=0, atol=1e-12)
    # the position at the time cursor: the first logged sample of each second (1 Hz log: all)
    t = f["t"][ok].to_numpy()
    keep = np.r_[True, np.floor(t[1:] - t[0]) > np.floor(t[:-1] - t[0])]
    pos = d["map/position"]
    np.testing.assert_allclose(pos["time"], t[keep], atol=1e-9)
    np.testing.assert_allclose(pos["lat_lon"], expected[keep], rtol=0, atol=1e-12)


def test_map_positions_of_a_10_hz_log_are_one_per_second(tmp_path):
    t = np.arange(0.0, 30.0, 0.1)
    lat, lon = 57.7 + 1e-5 * t, 11.9 - 2e-5 * t
    lat[5] = np.nan  # a dropped fix is left out of the track
    frame = pd.DataFrame({"t": t, "heading_deg": np.zeros_like(t), "lat_deg": lat, "lon_deg": lon})
    d = traces.read_trace(trace_write.write_trace(tmp_path / "m.rrd", vessel=VESSEL_NS, trial_id="m", frame=frame))
    np.testing.assert_allclose(d["map/position"]["time"], np.arange(30.0), atol=1e-6)
    np.testing.assert_allclose(d["map/position"]["lat_lon"][:, 0], 57.7 + 1e-5 * np.arange(30.0), rtol=0, atol=1e-9)
    (line,) = d["map/track"]["static"]["GeoLineStrings:line_strings"]
    # the track through the same per-second positions and the last fix (29.9 s)
    np.testing.assert_allclose(np.asarray(line)[:, 0], 57.7 + 1e-5 * np.r_[np.arange(30.0), 29.9], rtol=0, atol=1e-9)


def test_no_map_without_lat_lon(fleet, tmp_path):
    out, made, _ = fleet
    f = _parquet(out, CK)
    assert not (np.isfinite(f["lat_deg"]) & np.isfinite(f["lon_deg"])).any()  # canonical CSV: none logged
    d = traces.read_trace(made[CK])
    assert not [e for e in d if e.startswith("map")]
    assert "heading/measured" in d
    bare = trace_write.write_trace(tmp_path / "b.rrd", vessel=VESSEL_NS, trial_id="b", frame=f[["t", "heading_deg"]])
    assert not [e for e in traces.read_trace(bare) if e.startswith("map")]


def test_blueprint_has_the_zigzag_and_map_views(tmp_path):
    from rerun.chunk import RrdReader

    path = traces.write_blueprint(tmp_path)
    reader = RrdReader(str(path))
    (bp,) = reader.blueprints()
    rb = [c.to_record_batch() for c in reader.store(store=bp).stream().to_chunks()]
    origins = set()
    for b in rb:
        for name in b.schema.names:
            if name.endswith("space_origin"):
                for v in b.column(name).to_pylist():
                    origins.update(v if isinstance(v, list) else [v])
    assert {"/zigzag", "/map"} <= origins, origins
    # the zigzag view holds the rudder too (the classic plot): its contents query
    views = {}
    for c in reader.store(store=bp).stream().to_chunks():
        b = c.to_record_batch()
        for name in b.schema.names:
            if name.endswith("space_origin"):
                views[c.entity_path] = b.column(name).to_pylist()[-1]
            if name == "ViewContents:query":
                views[c.entity_path] = b.column(name).to_pylist()[-1]
    (zz,) = [p for p, o in views.items() if o in ("/zigzag", ["/zigzag"])]
    assert "/rudder/measured" in views[f"{zz}/ViewContents"]


def test_show_without_display_advises_trace_and_layout(fleet, monkeypatch):
    if not sys.platform.startswith("linux"):
        pytest.skip("the no-display check is Linux's (DISPLAY / WAYLAND_DISPLAY)")
    out, made, _ = fleet
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    bp = out / "traces" / traces.BLUEPRINT_NAME
    bp.unlink()  # show must still give the layout (it writes it again)
    res = runner.invoke(app, ["show", VID, ZZ10, "--out", str(out)])
    assert res.exit_code == 1
    m = re.search(r"`rerun (\S+) (\S+)`", res.stderr)
    assert m, res.stderr
    assert Path(m.group(1)) == made[ZZ10].resolve()
    assert Path(m.group(2)) == bp.resolve() and bp.is_file()
    from rerun.chunk import RrdReader

    assert len(RrdReader(m.group(2)).blueprints()) == 1  # the advised file is a layout


def test_show_opens_the_viewer_with_the_layout(fleet, monkeypatch):
    out, made, _ = fleet
    calls = []

    class FakePopen:
        def __init__(self, cmd, **kw):
            calls.append(cmd)

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(traces.subprocess, "Popen", FakePopen)
    res = runner.invoke(app, ["show", VID, ZZ10, "--out", str(out)])
    assert res.exit_code == 0, res.stderr
    (cmd,) = calls
    assert cmd[-2:] == [str(made[ZZ10]), str(out / "traces" / traces.BLUEPRINT_NAME)]


def _read_line(proc, deadline: float) -> str:
    buf = b""
    while time.monotonic() < deadline and not buf.endswith(b"\n"):
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            ch = os.read(proc.stdout.fileno(), 1)
            if not ch:
                break
            buf += ch
    return buf.decode()


def test_show_web_serves_the_web_viewer(fleet):
    out, made, _ = fleet
    port = traces.free_port()
    proc = subprocess.Popen([sys.executable, "-m", "seatrial", "show", VID, ZZ10, "--out", str(out),
                             "--web", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        line = _read_line(proc, deadline)
        assert line.startswith(f"serving the rerun web viewer on http://127.0.0.1:{port}/"), line
        body = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
                    body = r.read().decode(errors="replace")
                    ctype = r.headers.get("Content-Type", "")
                break
            except OSError:
                time.sleep(0.5)
        assert body is not None, "the web viewer did not answer"
        assert "text/html" in ctype and "<html" in body.lower() and "rerun" in body.lower()
        assert "web viewer" in body.lower()  # "Rerun SDK-bundled web viewer" of rerun 0.41
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)  # seatrial stops its rerun child
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        proc.stdout.close()
    # the viewer went with it: the port is free again (bounded wait)
    import socket

    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) != 0:
                break
        time.sleep(0.5)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"port {port} still served after seatrial show --web stopped")


def test_run_summary_json_untouched_by_trace(fleet):
    # `seatrial trace` is not a run: the runs table keeps one row
    out, _, _ = fleet
    assert len(_rows(out, "SELECT * FROM runs")) == 1
    assert json.loads((out / "run_summary.json").read_text())["ingested"] == 3
