"""Rerun traces: write a synthetic zigzag trial, read it back with RrdReader."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from seatrial.physics.zigzag import LinearNomoto, simulate_zigzag
from seatrial.report import trace_write, traces
from seatrial.vessel import Vessel

# The "measured" trial: a 10/10 zigzag of K = 0.08 1/s, T = 40 s at 0.5 s.
K, T = 0.08, 40.0


@pytest.fixture(scope="module")
def trial():
    return make_trial()


def make_trial() -> SimpleNamespace:
    """The synthetic trial of these tests (forward model: seatrial.physics.zigzag)."""
    sim = simulate_zigzag(LinearNomoto(K, T), 10.0)
    rng = np.random.default_rng(4)
    start = pd.Timestamp("2026-03-02T10:00:00Z")
    frame = pd.DataFrame({
        "t": sim.t,
        "timestamp": start + pd.to_timedelta(sim.t, unit="s"),
        "heading_deg": sim.heading_deg + rng.normal(0.0, 0.05, sim.t.size),
        "rudder_deg": sim.rudder_deg,
        "yaw_rate_deg_s": sim.yaw_rate_deg_s,
        "speed_mps": np.nan,
    })
    # the models' simulations: the exact plant and a slightly different one
    other = simulate_zigzag(LinearNomoto(0.9 * K, 1.1 * T), 10.0)
    n = sim.t.size
    simulations = {
        "exact_match": sim.heading_deg,
        "journee_quick": np.interp(sim.t, other.t, other.heading_deg),
        "output_error": sim.heading_deg + 0.2,
        "gap_extended": sim.heading_deg - 0.1,
    }
    periods = [{"reversal": i + 1, "t_execute_s": te, "t_trigger_s": tt,
                "t_max_s": tt + 10.0, "overshoot_deg": 3.0}
               for i, (te, tt) in enumerate(zip(sim.execute_times_s, sim.trigger_times_s))]
    detection = SimpleNamespace(kind="zigzag", rudder_nominal_deg=10.0, trigger_nominal_deg=10.0,
                                first_side=1, psi0_deg=sim.psi0_deg, periods=periods,
                                warnings=["derived yaw rate"])
    vessel = Vessel(id="v_test", name="MV Test", hull_form="cargo", lpp_m=120.0, beam_m=20.0,
                    draught_m=7.0, block_coefficient=0.72, speed_kn=14.0, rudder_area_m2=18.0)
    kt_rows = [{"method": "exact_match", "K": K, "T": T, "delta_r": 0.0, "status": "ok"},
               {"method": "journee_quick", "K": 0.9 * K, "T": 1.1 * T, "delta_r": 0.0, "status": "ok"},
               {"method": "output_error", "K": None, "T": None, "delta_r": None,
                "status": "failed", "reason": "did not converge"}]
    events = [(te, "info", f"execute {i + 1}") for i, te in enumerate(sim.execute_times_s)]
    events += [(250.0, "warning", "derived yaw rate"), (None, "error", "period 9 rejected")]
    assert all(len(v) == n for v in simulations.values())
    return SimpleNamespace(sim=sim, frame=frame, simulations=simulations, detection=detection,
                           vessel=vessel, kt_rows=kt_rows, events=events)


def golden_kwargs(trial) -> dict:
    """``write_trace`` arguments that make every entity of the table in ``traces``' docstring:
    the first 120 s of the trial above with a finite speed, a logged track (two samples without a fix) and the
    IMO check of a 10/10 zigzag (MSC.137(76) §5.3.3: first limit 10 deg, second 25 deg at
    L/V below 10 s)."""
    n = 240  # the first 120 s (a small file: most of its bytes are the 56 chunks' own headers)
    frame = trial.frame.iloc[:n].copy()
    t = frame["t"].to_numpy()
    frame["speed_mps"] = 7.0 - 0.002 * t
    frame["lat_deg"] = 57.7 + 1e-5 * t
    frame["lon_deg"] = 11.9 + 2e-5 * np.sin(t / 50.0)
    frame.loc[[3, 4], "lat_deg"] = np.nan
    imo = {"rudder_nominal_deg": 10.0, "trigger_nominal_deg": 10.0, "imo_first_limit_deg": 10.0,
           "imo_second_limit_deg": 25.0, "imo_first_overshoot_deg": 3.0, "imo_second_overshoot_deg": 3.0,
           "imo_pass": True, "imo_reason": None, "l_over_v_s": 16.7}
    return dict(vessel=trial.vessel, trial_id="zz_golden", frame=frame, detection=trial.detection,
                kt_rows=trial.kt_rows, simulations={m: v[:n] for m, v in trial.simulations.items()},
                events=trial.events, gap={"base_rms_deg": 0.8, "extended_rms_deg": 0.1},
                properties={"trial_date": "2026-03-02", "kind": "zigzag 10/10"}, imo=imo)


#: the trace of ``golden_kwargs`` written by the RecordingStream writer of commit 61bfee8 (the
#: writer before seatrial.report.trace_write; bench/bench_traces.py BASELINE_COMMIT), rerun 0.41
GOLDEN_TRACE = Path(__file__).resolve().parents[1] / "data" / "trace_golden_61bfee8.rrd"


@pytest.fixture(scope="module")
def written(trial, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    path = traces.trace_path(out, trial.vessel.id, "zz_001")
    result = trace_write.write_trace(path, vessel=trial.vessel, trial_id="zz_001", frame=trial.frame,
                                detection=trial.detection, kt_rows=trial.kt_rows,
                                simulations=trial.simulations, events=trial.events,
                                gap={"base_rms_deg": 0.8, "extended_rms_deg": 0.1},
                                properties={"trial_date": "2026-03-02", "kind": "zigzag 10/10"})
    return SimpleNamespace(path=result, out=out, data=traces.read_trace(result))


def test_trace_path_layout(tmp_path):
    assert traces.trace_path(tmp_path, "v1", "t9") == tmp_path / "traces" / "v1" / "t9.rrd"


def test_file_written_atomically(written):
    assert written.path == written.out / "traces" / "v_test" / "zz_001.rrd"
    assert written.path.stat().st_size > 0
    assert [p.name for p in written.path.parent.iterdir()] == ["zz_001.rrd"]  # no temp file left


def test_entity_paths(written, trial):
    expected = {"heading/measured", "rudder/measured", "yaw_rate/measured", "rudder/execute",
                "heading/trigger_plus", "heading/trigger_minus", "heading/overshoot",
                "events", "properties"}
    expected |= {f"heading/{m}" for m in trial.simulations}
    expected |= {f"residual/{m}" for m in trial.simulations}
    assert expected <= set(written.data)
    assert "speed/measured" not in written.data  # speed is all NaN: not logged
    from rerun.chunk import RrdReader

    reader = RrdReader(str(written.path))
    (store,) = reader.recordings()
    assert store.recording_id == trace_write.recording_id(trial.vessel.id, "zz_001")  # deterministic per trial
    assert store.application_id == "seatrial"
    assert {"/" + p for p in expected} <= set(reader.store().schema().entity_paths())


def test_blueprint_has_the_views(tmp_path):
    from rerun.chunk import RrdReader

    path = traces.write_blueprint(tmp_path)
    assert path == tmp_path / "seatrial.rbl" and not list(tmp_path.glob(".*tmp"))
    reader = RrdReader(str(path))
    (bp,) = reader.blueprints()
    paths = reader.store(store=bp).schema().entity_paths()
    views = [p for p in paths if p.startswith("/view/") and p.count("/") == 2]
    assert len(views) == 11  # zigzag, heading, rudder, yaw rate, residual, speed, wind, text log, document, map, track


def test_viewer_command_opens_trace_with_the_blueprint(tmp_path):
    cmd = traces.viewer_command(tmp_path / "a.rrd", tmp_path / "seatrial.rbl")
    assert cmd[-2:] == [str(tmp_path / "a.rrd"), str(tmp_path / "seatrial.rbl")]


def _first_of_each_second(t):
    """By hand: the first sample of each 1 s window from t[0], and the last sample."""
    keep = np.r_[True, np.floor(t[1:] - t[0]) > np.floor(t[:-1] - t[0])]
    keep[-1] = True
    return np.flatnonzero(keep)


def test_series_equal_frame(written, trial):
    d, f = written.data, trial.frame
    n = len(f)
    for entity, col in (("heading/measured", "heading_deg"), ("rudder/measured", "rudder_deg")):
        e = d[entity]
        assert e["time"].size == e["values"].size == n  # every logged sample
        # time is stored in integer nanoseconds: equal to 1 ns
        np.testing.assert_allclose(e["time"], f["t"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(e["values"], f[col], rtol=0, atol=1e-12)  # float64 round trip
    utc = d["heading/measured"]["utc"]
    np.testing.assert_array_equal(utc, f["timestamp"].dt.tz_convert(None).to_numpy("datetime64[ns]"))
    # the yaw rate is a curve: the frame's own samples, at most one per second (the 2 Hz log: half)
    k = _first_of_each_second(f["t"].to_numpy())
    assert k.size < 0.6 * n
    e = d["yaw_rate/measured"]
    np.testing.assert_allclose(e["time"], f["t"].to_numpy()[k], rtol=0, atol=1e-9)
    np.testing.assert_allclose(e["values"], f["yaw_rate_deg_s"].to_numpy()[k], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(e["utc"], utc[k])


def test_simulations_and_residuals(written, trial):
    # models and residuals on the frame's instants, at most one per second (trace_write.CURVE_HZ =
    # the gap fit's 1 s grid): the values given, not resampled
    t = trial.frame["t"].to_numpy()
    k = _first_of_each_second(t)
    measured = trial.frame["heading_deg"].to_numpy()
    for model, sim in trial.simulations.items():
        h = written.data[f"heading/{model}"]
        np.testing.assert_allclose(h["time"], t[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(h["values"], sim[k], rtol=0, atol=1e-12)
        res = written.data[f"residual/{model}"]
        np.testing.assert_allclose(res["values"], measured[k] - sim[k], rtol=0, atol=1e-12)
    names = written.data["heading/exact_match"]["static"]["SeriesLines:names"]
    assert names == ["exact_match"]
    # the properties document's residual RMS is still over every logged sample
    (doc,) = written.data["properties"]["text"]
    rms = np.sqrt(np.mean((measured - trial.simulations["output_error"]) ** 2))
    assert f"| output_error | {rms:.6g} |" in doc


def test_a_15_min_10_hz_trace_is_several_times_smaller(tmp_path):
    # a fleet trial's size (issue #14): 9001 samples, five models; the curves (models, residuals,
    # yaw rate, speed, heading deviation, track) at 1 Hz, heading and rudder at every sample.
    # Reference: the same content at every sample, 14 full-rate series (the layout before).
    n = 9001
    t = np.arange(n) * 0.1
    rng = np.random.default_rng(3)
    frame = pd.DataFrame({"t": t, "timestamp": pd.Timestamp("2026-01-05T08:00:00Z") + pd.to_timedelta(t, unit="s"),
                          "heading_deg": 10 * np.sin(t / 60) + rng.normal(0, 0.05, n),
                          "rudder_deg": 10 * np.sign(np.sin(t / 60)), "yaw_rate_deg_s": np.cos(t / 60) / 6,
                          "speed_mps": 7.0 + rng.normal(0, 0.02, n),
                          "lat_deg": 57.7 + 1e-5 * t, "lon_deg": 11.9 + 1e-5 * t})
    sims = {m: 10 * np.sin(t / 60) + i * 0.1 for i, m in
            enumerate(("exact_match", "journee_quick", "output_error", "gap_base", "gap_extended"))}
    det = SimpleNamespace(kind="zigzag", rudder_nominal_deg=10.0, trigger_nominal_deg=10.0, first_side=1,
                          psi0_deg=0.0, periods=[], warnings=[])
    vessel = Vessel(id="v", name="V", hull_form="cargo", lpp_m=120.0, beam_m=20.0, draught_m=7.0,
                    block_coefficient=0.72, speed_kn=14.0, rudder_area_m2=18.0)
    path = trace_write.write_trace(tmp_path / "big.rrd", vessel=vessel, trial_id="big", frame=frame,
                              detection=det, simulations=sims)
    # 14 series of 9001 rows: each row a 16-byte row id, two 8-byte times and a float64
    full_rate_bytes = 14 * n * (16 + 8 + 8 + 8)
    assert path.stat().st_size < full_rate_bytes / 3
    d = traces.read_trace(path)
    assert d["heading/measured"]["values"].size == n and d["rudder/measured"]["values"].size == n
    assert d["heading/gap_extended"]["values"].size == 901 and d["zigzag/heading_dev"]["values"].size == 901


def test_markers_and_trigger_lines(written, trial):
    ex = written.data["rudder/execute"]
    np.testing.assert_allclose(ex["time"], trial.sim.execute_times_s, atol=1e-9)
    np.testing.assert_allclose(ex["values"], np.interp(ex["time"], trial.frame["t"], trial.frame["rudder_deg"]))
    assert written.data["rudder/execute"]["static"]["SeriesPoints:names"] == ["execute"]
    for entity, value in (("heading/trigger_plus", 10.0), ("heading/trigger_minus", -10.0)):
        np.testing.assert_allclose(written.data[entity]["values"], trial.sim.psi0_deg + value)
        # float seconds are stored as integer ns (truncated): equal to 1 ns
        np.testing.assert_allclose(written.data[entity]["time"],
                                   trial.frame["t"].iloc[[0, -1]], rtol=0, atol=1e-9)


def test_text_log_and_document(written, trial):
    ev = written.data["events"]
    assert len(ev["text"]) == len(trial.events)
    assert {e[2] for e in trial.events} == set(ev["text"])
    assert np.all(np.diff(ev["time"]) >= 0)
    levels = dict(zip(ev["text"], ev["level"]))
    assert levels["execute 1"] == "INFO" and levels["derived yaw rate"] == "WARN"
    assert levels["period 9 rejected"] == "ERROR"
    assert ev["time"][ev["text"].index("period 9 rejected")] == 0.0  # no time: first sample
    (doc,) = written.data["properties"]["text"]
    for needle in ("# Trial zz_001", "MV Test", "| hull_form | cargo |", "2026-03-02",
                   "| exact_match | 0.08 | 40 | 0 | ok |", "did not converge",
                   "extended_rms_deg", "derived yaw rate"):
        assert needle in doc


def test_without_detection_and_models(tmp_path, trial):
    path = trace_write.write_trace(tmp_path / "r.rrd", vessel=trial.vessel, trial_id="rej",
                              frame=trial.frame[["t", "heading_deg"]], events=[(None, "error", "rejected")])
    d = traces.read_trace(path)
    assert set(d) == {"heading/measured", "events", "properties"}
    assert d["events"]["text"] == ["rejected"]


def test_bad_simulation_length_names_parameter(tmp_path, trial):
    with pytest.raises(ValueError, match="`simulations`.*'short'"):
        trace_write.write_trace(tmp_path / "x.rrd", vessel=trial.vessel, trial_id="x", frame=trial.frame,
                           simulations={"short": np.zeros(3)})
    assert list(tmp_path.iterdir()) == []


def test_failure_leaves_no_file(tmp_path, trial, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("boom")

    from seatrial.report import trace_write

    monkeypatch.setattr(trace_write, "properties_markdown", boom)
    with pytest.raises(RuntimeError, match="boom"):
        trace_write.write_trace(tmp_path / "x.rrd", vessel=trial.vessel, trial_id="x", frame=trial.frame)
    assert list(tmp_path.iterdir()) == []  # neither the final name nor the temp file


@pytest.mark.parametrize("policy, imo_pass, gap_large, warnings, expected", [
    ("none", False, True, ["w"], False),
    ("all", True, False, [], True),
    ("flagged", True, False, [], False),
    ("flagged", None, None, [], False),  # not assessed is not a failure
    ("flagged", False, False, [], True),
    ("flagged", True, True, [], True),
    ("flagged", True, False, ["derived yaw rate"], True),
    ("flagged", True, False, 2, True),
])
def test_should_trace(policy, imo_pass, gap_large, warnings, expected):
    assert traces.should_trace(policy, imo_pass=imo_pass, gap_large=gap_large,
                               warnings=warnings) is expected


def test_should_trace_rejects_unknown_policy():
    with pytest.raises(ValueError, match="`policy`.*'some'"):
        traces.should_trace("some", imo_pass=True, gap_large=False, warnings=[])


def test_viewer_command_and_no_display(tmp_path):
    f = tmp_path / "a.rrd"
    f.write_bytes(b"")
    cmd = traces.viewer_command(f)
    assert cmd[-1] == str(f)
    assert Path(cmd[0]).name.startswith("rerun") or cmd[1:3] == ["-m", "rerun_cli"]
    if traces.sys.platform.startswith("linux"):
        with pytest.raises(traces.ViewerUnavailableError, match="no display"):
            traces.open_viewer(f, env={})
    with pytest.raises(FileNotFoundError):
        traces.open_viewer(tmp_path / "missing.rrd", env={})


def _native_threads() -> int | None:
    try:
        with open("/proc/self/status") as fh:
            return int(next(line for line in fh if line.startswith("Threads:")).split()[1])
    except (OSError, StopIteration):
        return None


def _rerun_cli() -> str | None:
    cmd = traces.viewer_command("x.rrd")[:-1]
    return cmd[0] if len(cmd) == 1 and Path(cmd[0]).is_file() else None


def test_same_content_as_the_recording_stream_writer(tmp_path, trial):
    """The columnar writer (trace_write: no RecordingStream) against the trace the RecordingStream
    writer of 61bfee8 made of the same inputs (GOLDEN_TRACE): rerun's own comparison
    (``rerun rrd compare --unordered``: every chunk's entity, component descriptors, timelines
    and values, row ids aside; empty chunks ignored) must find them equal, and read_trace the
    same entities, times and values."""
    path = trace_write.write_trace(tmp_path / "new.rrd", **golden_kwargs(trial))
    new, old = traces.read_trace(path), traces.read_trace(GOLDEN_TRACE)
    assert set(new) == set(old) and len(old) == 27  # every entity of the table
    for entity, entry in old.items():
        assert set(new[entity]) == set(entry), entity
        for key, value in entry.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(new[entity][key], value, err_msg=f"{entity} {key}")
            else:
                assert new[entity][key] == value, (entity, key)
    cli = _rerun_cli()
    if cli is None:
        pytest.skip("the rerun CLI of rerun-sdk is not installed here: read_trace compared only")
    res = subprocess.run([cli, "rrd", "compare", "--unordered", "--ignore-chunks-without-components",
                          str(GOLDEN_TRACE), str(path)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    # and the comparison does see a difference: one value off by 1e-9 deg
    kw = golden_kwargs(trial)
    kw["simulations"] = {**kw["simulations"], "exact_match": kw["simulations"]["exact_match"] + 1e-9}
    off = trace_write.write_trace(tmp_path / "off.rrd", **kw)
    assert subprocess.run([cli, "rrd", "compare", "--unordered", "--ignore-chunks-without-components",
                           str(GOLDEN_TRACE), str(off)], capture_output=True).returncode != 0


def test_a_trace_is_a_few_record_batches_without_a_recording_stream(tmp_path, trial, monkeypatch):
    """The speed-up's mechanism (trace_write's docstring): no RecordingStream, one
    Chunk.from_record_batch per shared time index whatever the number of models, and the
    series' styles converted by rerun's archetypes once per distinct value."""
    import rerun as rr
    from rerun.chunk import Chunk

    from seatrial.report import trace_write

    def no_stream(*a, **k):
        raise AssertionError("a RecordingStream was made")

    monkeypatch.setattr(rr, "RecordingStream", no_stream)
    monkeypatch.setattr(rr.recording_stream, "RecordingStream", no_stream)
    calls = {"from_record_batch": 0, "from_columns": 0, "SeriesLines": 0}
    real_batch, real_lines = Chunk.from_record_batch.__func__, rr.SeriesLines.__init__

    def from_record_batch(cls, *a, **k):
        calls["from_record_batch"] += 1
        return real_batch(cls, *a, **k)

    def from_columns(cls, *a, **k):
        calls["from_columns"] += 1
        raise AssertionError("a chunk per series")

    def series_lines(self, *a, **k):
        calls["SeriesLines"] += 1
        real_lines(self, *a, **k)

    monkeypatch.setattr(Chunk, "from_record_batch", classmethod(from_record_batch))
    monkeypatch.setattr(Chunk, "from_columns", classmethod(from_columns))
    monkeypatch.setattr(rr.SeriesLines, "__init__", series_lines)
    trace_write._static_columns.cache_clear()
    kw = golden_kwargs(trial)
    counts = []
    for models in (1, 4):
        calls.update(from_record_batch=0, SeriesLines=0)
        sims = dict(list(kw["simulations"].items())[:models])
        path = trace_write.write_trace(tmp_path / f"m{models}.rrd", **{**kw, "simulations": sims})
        assert {f"heading/{m}" for m in sims} <= set(traces.read_trace(path))
        counts.append(dict(calls))
    # indexes: every sample, the curves, the two ends, executes, overshoots, map positions,
    # events; the static batch and the recording's start time (a second /__properties row)
    assert counts[0]["from_record_batch"] == counts[1]["from_record_batch"] == 9
    assert calls["from_columns"] == 0
    # styles: 1 model -> 15 series lines (measured heading, rudder, yaw rate, speed, the model and
    # its residual, 2 heading trigger lines, the deviation, 2 zigzag trigger and 4 IMO lines)
    # converted; then 4 models: only the 3 new models' 6 lines
    assert counts[0]["SeriesLines"] == 15 and counts[1]["SeriesLines"] == 6
    calls.update(SeriesLines=0)
    trace_write.write_trace(tmp_path / "again.rrd", **kw)
    assert calls["SeriesLines"] == 0  # the same trial again: every style from the cache


def test_threads_released_per_trace(tmp_path, trial):
    # a trace must leave no native thread behind (a RecordingStream per trace left 4 until
    # rerun's sweep of dropped recordings; trace_write starts none; allow 1 per trace of slack)
    frame = trial.frame.iloc[:50]
    trace_write.write_trace(tmp_path / "warm.rrd", vessel=trial.vessel, trial_id="warm", frame=frame)
    before = _native_threads()
    if before is None:
        pytest.skip("no /proc/self/status")
    for k in range(5):
        trace_write.write_trace(tmp_path / f"{k}.rrd", vessel=trial.vessel, trial_id=f"k{k}", frame=frame)
    assert _native_threads() - before <= 5


def test_memory_does_not_grow_with_traces_written(tmp_path, trial):
    """A long-lived worker writes thousands of traces: each must be freed (rerun 0.41 kept a
    recording with an embedded blueprint alive, about 2.3 MB per 15-min 10 Hz trace)."""
    def rss_mb() -> float:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6

    frame = pd.concat([trial.frame] * 4, ignore_index=True)
    frame["t"] = np.arange(len(frame)) * 0.1
    frame["timestamp"] = pd.Timestamp("2026-03-02", tz="UTC") + pd.to_timedelta(frame["t"], unit="s")
    sims = {"m": frame["heading_deg"].to_numpy()}
    for k in range(5):  # warm-up: allocator pools, imports
        trace_write.write_trace(tmp_path / f"w{k}.rrd", vessel=trial.vessel, trial_id=f"w{k}", frame=frame,
                           simulations=sims)
    before = rss_mb()
    for k in range(30):
        trace_write.write_trace(tmp_path / f"{k}.rrd", vessel=trial.vessel, trial_id=f"k{k}", frame=frame,
                           simulations=sims)
    grown = rss_mb() - before
    size = (tmp_path / "0.rrd").stat().st_size / 1e6
    assert grown < 0.5 * 30 * size, f"RSS grew {grown:.0f} MB over 30 traces of {size:.1f} MB"


def test_large_gap_flag_is_the_final_models_not_the_base_models():
    # forward model: an archive-like vessel with a neutral rudder angle of 0.3 deg (sample_trials'
    # cargo-a, seatrial.sim.gap_cases.archive_vessel). Its base model leaves 6-8 deg (step 0 rows),
    # the named delta_r about 0.1 deg: no trial has a large gap. The step-0 rows used to flag every
    # fitted trial (80 of 200 trials of the 10-vessel synthetic fleet, 27 traced for that alone).
    from seatrial.gaps import vessel_gaps
    from seatrial.run.worker import _gap_large
    from seatrial.sim.gap_cases import ARCHIVE_SHIPS, archive_vessel

    K, T, U = ARCHIVE_SHIPS["cargo-a"]
    rep = vessel_gaps(*archive_vessel(K, T, 0.3, 1, speed_mps=U))
    assert rep.effects == ("neutral_rudder",)
    tids = {r["trial_id"] for r in rep.rows if r["trial_id"]}
    base = {r["trial_id"]: r["gap_after_deg"] for r in rep.rows if r["trial_id"] and r["step"] == 0}
    final = {r["trial_id"]: r["gap_after_deg"] for r in rep.rows if r["trial_id"] and r["step"] == 1}
    assert min(base.values()) > 1.0 and max(final.values()) < 1.0
    assert not any(_gap_large(rep, tid) for tid in tids)
    tid = next(iter(tids))
    assert _gap_large(rep, tid, threshold_deg=0.5 * final[tid])  # the final row decides
    assert not _gap_large(rep, "no-such-trial")


def _cand(tid, imo=True, margin=None, gap=None, warnings=()):
    return traces.TraceCandidate(tid, imo_pass=imo, imo_margin_deg=margin, gap_deg=gap, warnings=tuple(warnings))


def test_flagged_picks_a_few_per_vessel_one_per_reason():
    """Issue #24 item 11: --traces flagged traced 611 of 1000 trials; now per vessel the worst
    IMO fail, the worst gap over 1 deg and the most-warned trial, at most FLAGGED_PER_VESSEL."""
    cands = [_cand("a", imo=False, margin=-0.5), _cand("b", imo=False, margin=-2.0, gap=3.0),
             _cand("c", imo=False, margin=-1.0), _cand("d", gap=2.5), _cand("e", gap=0.9),
             _cand("f", warnings=["x"]), _cand("g", warnings=["x", "y"]), _cand("h")]
    got = traces.select_traces("flagged", cands)
    # b is the worst fail (and the worst gap too): the gap's slot goes to the next gap, d
    assert got == {"b": "imo_fail", "d": "worst_gap", "g": "warnings"}
    assert len(got) == traces.FLAGGED_PER_VESSEL
    assert traces.select_traces("flagged", [_cand("e", gap=0.9), _cand("h")]) == {}
    assert traces.select_traces("flagged", cands, per_vessel=1) == {"b": "imo_fail"}
    assert set(traces.select_traces("all", cands)) == set("abcdefgh")
    assert traces.select_traces("none", cands) == {}
    with pytest.raises(ValueError, match="policy"):
        traces.select_traces("some", cands)
