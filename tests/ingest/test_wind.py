"""Wind as data (issue #22 item 1; seatrial.ingest.wind, docs/conventions.md §2 "Wind"): the NMEA
MWV and MWD sentences against pynmea2 on every parser path, the canonical wind columns from NMEA,
the canonical CSV and a format file (the real pond records of ../shared/data/esso_osaka_3m), and a
run that carries them into the normalized Parquet and the traces."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from helpers import (
    EPOCH_2026,
    cargo_vessel,
    compare_with_pynmea2,
    fix_sentences,
    nmea_lines,
    sample_sentences,
    sentence,
    tag,
    zigzag,
)

from seatrial.ingest import ingest_file, nmea
from seatrial.ingest.wind import relative_angle
from seatrial.run.jobs import RunOptions
from seatrial.vessel import TrialMeta

UNITS = {"M": 1.0, "N": 1852.0 / 3600.0, "K": 1.0 / 3.6, "S": 1609.344 / 3600.0}


def _wind_lines(tr, rng, mwd: bool = True, every: int = 10, t0: float = EPOCH_2026):
    """The zigzag's NMEA lines with TAG blocks (HDT, ROT, RSA per sample, RMC and VTG at 1 Hz) and
    MWV R and T (random units, one in ten invalid) and MWD at 1 Hz. Returns (lines, the relative
    wind logged [(t, angle deg, speed m/s)], the true wind [(t, MWV T angle, MWD direction, m/s)])."""
    out, rel, true = [], [], []
    for i in range(tr.t.size):
        stamp = tag(f"c:{int(round((t0 + tr.t[i]) * 1000))}")
        group = (fix_sentences(tr, i, t0 + tr.t[i]) if i % every == 0 else []) + sample_sentences(tr, i)
        if i % every == 0:
            unit = "MNKS"[rng.integers(4)]
            a_rel, v = rng.uniform(0, 359.9), rng.uniform(0.5, 25.0)
            status = "A" if rng.random() > 0.1 else "V"
            group.append(sentence(f"WIMWV,{a_rel:.1f},R,{v / UNITS[unit]:.1f},{unit},{status}"))
            rel.append((tr.t[i], round(a_rel, 1) if status == "A" else math.nan,
                        round(v / UNITS[unit], 1) * UNITS[unit] if status == "A" else math.nan))
            a_true, vt, d = rng.uniform(0, 359.9), rng.uniform(0.5, 25.0), rng.uniform(3, 359.9)
            group.append(sentence(f"WIMWV,{a_true:.1f},T,{vt:.1f},M,A"))
            if mwd:
                group.append(sentence(f"WIMWD,{d:.1f},T,{d - 3:.1f},M,{vt / UNITS['N']:.1f},N,{vt:.1f},M"))
            true.append((tr.t[i], round(a_true, 1), round(d, 1) if mwd else math.nan, round(vt, 1)))
        out += [stamp + s for s in group]
    return out, rel, true


def test_mwv_mwd_are_read_like_pynmea2_on_every_parser_path():
    tr = zigzag(duration_s=120.0, seed=3)
    lines, rel, _ = _wind_lines(tr, np.random.default_rng(1))
    lines.append(tag("c:1772445700000,s:WI01") + sentence("WIMWV,10.0,R,5.0,N,A"))  # a general-path line
    data = ("\r\n".join(lines) + "\r\n").encode()
    paths = {"general": nmea.general_parse(data), "numpy": nmea.parse_nmea(data, compiled=False)}
    if nmea.COMPILED:
        paths["compiled"] = nmea.parse_nmea(data, compiled=True)
    for name, res in paths.items():
        n_mwv, n_mwd = res.sentences["MWV"]["line"].size, res.sentences["MWD"]["line"].size
        assert n_mwv == 2 * len(rel) + 1 and n_mwd == len(rel) == 121, name  # 1 Hz over 120 s, the odd line
        assert compare_with_pynmea2(res, lines) > 3 * len(rel)
        for key, arr in res.sentences["MWV"].items():  # every path: the same arrays
            np.testing.assert_array_equal(arr, paths["general"].sentences["MWV"][key], err_msg=f"{name} {key}")
    assert paths["numpy"].lines_general == 1  # the TAG block with two fields: the general path


def test_nmea_wind_columns_relative_and_true(tmp_path):
    tr = zigzag(duration_s=120.0, seed=4)
    rng = np.random.default_rng(2)
    for mwd in (True, False):
        lines, rel, true = _wind_lines(tr, rng, mwd=mwd)
        path = tmp_path / f"w{mwd}.nmea"
        path.write_text("\n".join(lines) + "\n")
        res = ingest_file(path, cargo_vessel(), TrialMeta(kind="zigzag"))
        f = res.frame
        t = f["t"].to_numpy()
        for (ti, a, v) in rel:  # at the MWV instants the resampled value is the logged one
            k = int(np.argmin(np.abs(t - ti)))
            if math.isnan(a):
                continue  # status V: no value there (interpolated from the neighbours)
            assert f["wind_rel_angle_deg"].iloc[k] == pytest.approx(relative_angle(a), abs=1e-9)
            assert -180.0 < f["wind_rel_angle_deg"].iloc[k] <= 180.0
            assert f["wind_rel_speed_mps"].iloc[k] == pytest.approx(v, rel=1e-12)
        for (ti, a_true, d, vt) in true:
            k = int(np.argmin(np.abs(t - ti)))
            want = d if mwd else (a_true + f["heading_deg"].iloc[k]) % 360.0  # MWV T: from the bow
            got = f["wind_true_dir_deg"].iloc[k]
            assert abs((got - want + 180.0) % 360.0 - 180.0) < 1e-6, (mwd, ti)
            assert f["wind_true_speed_mps"].iloc[k] == pytest.approx(vt, rel=1e-9)
    # a log without wind sentences: the columns are there, NaN
    path = tmp_path / "nowind.nmea"
    path.write_text("\n".join(nmea_lines(tr, "tag")) + "\n")
    f = ingest_file(path, cargo_vessel(), TrialMeta(kind="zigzag")).frame
    assert f[["wind_rel_speed_mps", "wind_true_dir_deg"]].isna().all().all()


def test_canonical_csv_reads_the_wind_columns(tmp_path):
    tr = zigzag(duration_s=120.0, seed=5)
    n = tr.t.size
    rows = ["t_s,heading_deg,rudder_deg,rot_deg_min,sog_kn,wind_rel_speed_kn,wind_rel_angle_deg,"
            "wind_true_speed_mps,wind_true_dir_deg"]
    ang = np.linspace(-170.0, 350.0, n)  # a logger's 0..360 angles as well
    for i in range(n):
        rows.append(f"{tr.t[i]:.3f},{tr.heading[i]:.1f},{tr.rudder[i]:.1f},{tr.rot[i]:.1f},{tr.sog_kn[i]:.1f},"
                    f"{10.0:.1f},{ang[i]:.2f},{7.5:.1f},{(ang[i] + 400) % 360:.2f}")
    path = tmp_path / "w.csv"
    path.write_text("\n".join(rows) + "\n")
    f = ingest_file(path, cargo_vessel(), TrialMeta(kind="zigzag")).frame
    assert np.allclose(f["wind_rel_speed_mps"], 10.0 * 1852 / 3600)
    assert np.allclose(f["wind_rel_angle_deg"], relative_angle(np.round(ang, 2)))
    assert f["wind_rel_angle_deg"].between(-180.0, 180.0).all()
    assert np.allclose(f["wind_true_speed_mps"], 7.5)
    assert f["wind_true_dir_deg"].between(0.0, 360.0).all()


def test_bad_wind_samples_are_dropped_with_a_warning_not_rejected(tmp_path):
    tr = zigzag(duration_s=120.0, seed=6)
    rows = ["t_s,heading_deg,rudder_deg,rot_deg_min,sog_kn,wind_rel_speed_mps,wind_rel_angle_deg"]
    for i in range(tr.t.size):
        v = -3.0 if i % 97 == 0 else (500.0 if i % 89 == 0 else 6.0)
        rows.append(f"{tr.t[i]:.3f},{tr.heading[i]:.1f},{tr.rudder[i]:.1f},{tr.rot[i]:.1f},{tr.sog_kn[i]:.1f},{v},30")
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(rows) + "\n")
    res = ingest_file(path, cargo_vessel(), TrialMeta(kind="zigzag"))
    bad = res.frame["wind_rel_speed_mps"].isna()
    assert bad.sum() == sum(1 for i in range(tr.t.size) if i % 97 == 0 or i % 89 == 0)
    assert any("wind speed sample" in w and "bad.csv" in w and "wind_rel_speed_mps" in w for w in res.warnings)


@pytest.mark.shared_data("esso_osaka_3m")
def test_a_format_file_maps_the_pond_wind():
    # the pond's own records through the format file with the wind targets (tests/data/formats):
    # the canonical columns equal the file's columns converted (rad -> deg, relative angle to
    # -180..180), and the relative wind is the true wind seen from the moving model
    from data_paths import shared_dir
    from gap_vessels import FORMATS

    from seatrial.vessel import load_sidecar, load_vessel

    src = shared_dir("esso_osaka_3m") / "archive" / "esso-osaka-3m"
    stem = "zigzag_31-Jul-2020_13_04_24"
    f = ingest_file(src / f"{stem}.csv", load_vessel(src / "vessel.toml"), load_sidecar(src / f"{stem}.toml"),
                    FORMATS).frame
    raw = pd.read_csv(src / f"{stem}.csv").dropna()
    assert len(f) == len(raw)
    np.testing.assert_allclose(f["wind_rel_speed_mps"], raw["wind_velo_relative_mid [m/s]"], rtol=1e-12)
    np.testing.assert_allclose(f["wind_rel_angle_deg"],
                               relative_angle(np.degrees(raw["wind_dir_relative_mid [rad]"])), atol=1e-9)
    np.testing.assert_allclose(f["wind_true_dir_deg"], np.degrees(raw["wind_dir_true [rad]"]) % 360.0, atol=1e-9)
    # physics: air velocity seen from the model = true wind - the model's velocity (u, v at psi);
    # to 0.003 m/s and 0.2 deg (measured: 0.0024 m/s; the logger's own rounding of its inputs)
    psi = np.radians(f["heading_deg"].to_numpy())
    th = np.radians(f["wind_true_dir_deg"].to_numpy())
    vt = f["wind_true_speed_mps"].to_numpy()
    wx, wy = -vt * np.cos(th), -vt * np.sin(th)  # the air moves opposite to where it comes from
    bx, by = wx * np.cos(psi) + wy * np.sin(psi), -wx * np.sin(psi) + wy * np.cos(psi)
    ax, ay = bx - raw["u_velo [m/s]"].to_numpy(), by - raw["vm_velo [m/s]"].to_numpy()
    np.testing.assert_allclose(np.hypot(ax, ay), f["wind_rel_speed_mps"], atol=0.003)
    d = relative_angle(np.degrees(np.arctan2(-ay, -ax)) - f["wind_rel_angle_deg"].to_numpy())
    assert np.abs(d).max() < 0.2


def test_a_run_carries_the_wind_into_the_parquet_and_the_traces(tmp_path):
    from helpers import VESSEL

    from seatrial.report.traces import read_trace
    from seatrial.run import driver
    from seatrial.sim.rawwriters import write_sidecar, write_vessel_toml

    vdir = tmp_path / "arch" / "windy"
    vdir.mkdir(parents=True)
    write_vessel_toml(vdir / "vessel.toml", dict(VESSEL, id="windy", name="Windy"))
    lines, rel, _ = _wind_lines(zigzag(duration_s=300.0, seed=7), np.random.default_rng(3))
    (vdir / "zz.nmea").write_text("\n".join(lines) + "\n")
    write_sidecar(vdir / "zz.toml", {"kind": "zigzag", "rudder_deg": 10, "trigger_deg": 10})
    summary = driver.run(RunOptions(archive=tmp_path / "arch", out=tmp_path / "out", executor="serial",
                                           traces="all", gaps=False, report=False))
    assert summary.ingested == 1
    (pqf,) = (tmp_path / "out" / "normalized").rglob("*.parquet")
    table = pq.read_table(pqf)
    for c in ("wind_rel_speed_mps", "wind_rel_angle_deg", "wind_true_speed_mps", "wind_true_dir_deg"):
        assert table.schema.field(c).type == "double"
    assert np.isfinite(table.column("wind_rel_speed_mps").to_numpy()).mean() > 0.9
    (rrd,) = (tmp_path / "out" / "traces").rglob("*.rrd")
    tr = read_trace(rrd)
    assert {"wind/relative_speed", "wind/relative_angle"} <= set(tr)
    speeds = np.asarray(tr["wind/relative_speed"]["values"], dtype=float)
    logged = [v for _, a, v in rel if not math.isnan(v)]
    assert min(logged) - 1e-9 <= np.nanmin(speeds) and np.nanmax(speeds) <= max(logged) + 1e-9
