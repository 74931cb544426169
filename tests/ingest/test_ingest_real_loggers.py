"""Input that real loggers write (issue #10 item 3) and the physics-bounded rudder-sign check
(issue #10 item 2, last paragraph).

Every input is a trial of the forward model (``seatrial.sim.simulate``, seeded) written by the
raw writers (``seatrial.sim.rawwriters``) and then mutated as a logger would: mixed or CR-only
line endings, UTF-16, quoted CSV fields, single bad samples, headings in -180..180, a rudder
in radians. The reference for each is the unmutated file (same rows, same frame) and, for
NMEA, pynmea2 parsing the same lines one by one.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import cargo_vessel, compare_with_pynmea2, sentence

from seatrial.common.errors import TrialDataError
from seatrial.common.resources import FORMATS_DIR
from seatrial.ingest import ingest_file
from seatrial.ingest.nmea import parse_nmea
from seatrial.physics.units import KNOT
from seatrial.physics.zigzag import LinearNomoto
from seatrial.sim import rawwriters
from seatrial.sim import simulate as sim
from seatrial.sim.rawwriters import (
    write_bridgelog_eu,
    write_canonical_csv,
    write_nmea_bare,
    write_nmea_iso,
    write_nmea_tag,
)
from seatrial.vessel import TrialMeta, load_sidecar, load_vessel

normalize_mod = importlib.import_module("seatrial.ingest.normalize")

BRIDGELOG = TrialMeta(format="bridgelog_eu")
V = cargo_vessel()  # helpers.cargo_vessel: L = 150 m, 14.9 kn
U = V.speed_mps
# K' = 2, T' = 2 (a cargo ship, docs/conventions.md §2): K = K' U/L [1/s], T = T' L/U [s]
PLANT = LinearNomoto(K=2.0 * U / V.lpp_m, T=2.0 * V.lpp_m / U)


@pytest.fixture(scope="module")
def rec():
    """A 10/10 zigzag at 5 Hz starting at 350 deg (the heading wraps through 360)."""
    return sim.simulate_zigzag_record(PLANT, 10.0, 10.0, rate_hz=5.0, rng=np.random.default_rng(10),
                                      speed_mps=U, start_heading_deg=350.0, n_executes=5)


def _bytes(writer, tmp_path: Path, rec, name: str, **kw) -> bytes:
    return writer(tmp_path / name, rec, **kw).read_bytes()


def _mixed_eol(data: bytes, seed: int = 0, choices=(b"\r\n", b"\r", b"\n")) -> bytes:
    """The LF file's lines, each ended by a line end drawn from ``choices``."""
    lines = data.rstrip(b"\n").split(b"\n")
    pick = np.random.default_rng(seed).integers(0, len(choices), len(lines))
    return b"".join(ln + choices[k] for ln, k in zip(lines, pick))


def _ingest(tmp_path: Path, name: str, data: bytes, meta: TrialMeta | None = None, v=V):
    p = tmp_path / name
    p.write_bytes(data)
    return ingest_file(p, v, meta or TrialMeta())


def _rejected(tmp_path: Path, name: str, data: bytes, reason: str, meta: TrialMeta | None = None, v=V):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(TrialDataError) as exc:
        ingest_file(p, v, meta or TrialMeta())
    assert exc.value.reason == reason, str(exc.value)
    assert str(exc.value).startswith(f"{p}: ")  # the message names the file
    return exc.value


def _same_result(a, b) -> None:
    """Two ingests of the same log: same rows, same counts, same frame."""
    assert (a.lines_total, a.lines_bad, a.source_format) == (b.lines_total, b.lines_bad, b.source_format)
    pd.testing.assert_frame_equal(a.frame, b.frame)


def _lf(data: bytes) -> bytes:
    return data.replace(b"\r\n", b"\n")


# --------------------------------------------------------------------------- line endings

NMEA_WRITERS = [(write_nmea_tag, "t.nmea"), (write_nmea_iso, "i.log"), (write_nmea_bare, "b.txt")]


@pytest.mark.parametrize("writer,name", NMEA_WRITERS)
def test_mixed_line_endings_nmea_give_the_rows_of_lf(tmp_path, rec, writer, name):
    lf = _lf(_bytes(writer, tmp_path, rec, "w" + name, eol="\n"))
    mixed = _mixed_eol(lf)
    assert mixed.count(b"\r\n") and mixed.count(b"\r") > mixed.count(b"\r\n") and b"\n\r" not in mixed
    a, b = _ingest(tmp_path, "lf" + name, lf), _ingest(tmp_path, "mixed" + name, mixed)
    n_lines = lf.count(b"\n")
    assert a.lines_total == n_lines and a.lines_bad == 0  # before: two thirds of the lines lost
    _same_result(a, b)
    assert len(b.frame) == rec.t.size
    # field by field against pynmea2, which parses the lines one by one
    lines = lf.decode("ascii").split("\n")[:-1]
    res = parse_nmea(mixed)
    assert (res.lines_total, res.lines_bad) == (n_lines, 0)
    sentences = [ln[ln.index("$"):] if "\\" not in ln else ln for ln in lines]
    assert compare_with_pynmea2(res, sentences) == n_lines


def test_mixed_line_endings_count_bad_lines_so_the_50_percent_rule_fires(tmp_path, rec):
    lf = _lf(_bytes(write_nmea_tag, tmp_path, rec, "w.nmea", eol="\n"))
    lines = lf.split(b"\n")[:-1]
    rng = np.random.default_rng(1)
    for share in (0.2, 0.6):
        bad = rng.random(len(lines)) < share
        text = b"\n".join(ln[:-2] + (b"00" if ln[-2:] != b"00" else b"01") if k else ln
                          for ln, k in zip(lines, bad)) + b"\n"
        if share < 0.5:
            a, b = _ingest(tmp_path, "lf.nmea", text), _ingest(tmp_path, "mixed.nmea", _mixed_eol(text))
            assert (b.lines_total, b.lines_bad) == (len(lines), int(bad.sum()))
            _same_result(a, b)
        else:
            err_lf = _rejected(tmp_path, "x.nmea", text, "too_few_valid_lines")
            err = _rejected(tmp_path, "x.nmea", _mixed_eol(text), "too_few_valid_lines")
            assert f"{int(bad.sum())} of {len(lines)} failed the checksum" in str(err)
            assert str(err) == str(err_lf)


@pytest.mark.parametrize("kind", ["canonical_csv", "bridgelog_eu"])
def test_mixed_line_endings_tabular_give_the_rows_of_lf(tmp_path, rec, kind):
    writer, meta = (write_canonical_csv, None) if kind == "canonical_csv" else (write_bridgelog_eu, BRIDGELOG)
    lf = _bytes(writer, tmp_path, rec, "w.csv")
    a = _ingest(tmp_path, "lf.csv", lf, meta)
    assert a.lines_total == rec.t.size and a.lines_bad == 0
    for seed in (0, 1):
        b = _ingest(tmp_path, "mixed.csv", _mixed_eol(lf, seed), meta)
        _same_result(a, b)
        assert b.warnings == a.warnings


@pytest.mark.parametrize("writer,name,meta", [(write_nmea_tag, "c.nmea", None), (write_nmea_iso, "c.log", None),
                                              (write_canonical_csv, "c.csv", None),
                                              (write_bridgelog_eu, "c.csv", BRIDGELOG)])
def test_cr_only_files_just_work(tmp_path, rec, writer, name, meta):
    lf = _lf(_bytes(writer, tmp_path, rec, "w_" + name))
    a = _ingest(tmp_path, "lf_" + name, lf, meta)
    b = _ingest(tmp_path, "cr_" + name, lf.replace(b"\n", b"\r"), meta)
    _same_result(a, b)
    assert b.warnings == a.warnings  # no "truncated last line", no malformed rows


# --------------------------------------------------------------------------- encodings

@pytest.mark.parametrize("codec,bom", [("utf-16-le", b"\xff\xfe"), ("utf-16-be", b"\xfe\xff"),
                                       ("utf-16-le", b"")])
@pytest.mark.parametrize("writer,name,meta", [(write_nmea_tag, "u.nmea", None), (write_canonical_csv, "u.csv", None),
                                              (write_bridgelog_eu, "u.csv", BRIDGELOG)])
def test_utf16_logs_are_decoded(tmp_path, rec, codec, bom, writer, name, meta):
    utf8 = _bytes(writer, tmp_path, rec, "w_" + name)
    a = _ingest(tmp_path, "a_" + name, utf8, meta)
    b = _ingest(tmp_path, "b_" + name, bom + utf8.decode("utf-8").encode(codec), meta)
    _same_result(a, b)
    assert any(w == f"{tmp_path / ('b_' + name)}: {codec.upper()} text decoded" for w in b.warnings)


def test_undecodable_utf16_is_rejected_with_unsupported_encoding(tmp_path, rec):
    utf8 = _bytes(write_canonical_csv, tmp_path, rec, "w.csv")
    data = b"\xff\xfe" + utf8.decode().encode("utf-16-le")
    data = data[:1000] + "\ud800".encode("utf-16-le", "surrogatepass") + b"A\x00" + data[1000:]  # a lone surrogate
    p = tmp_path / "bad16.csv"
    err = _rejected(tmp_path, "bad16.csv", data, "unsupported_encoding")
    assert str(err).startswith(f"{p}: UTF-16 text: re-export as UTF-8 or ASCII")


# --------------------------------------------------------------------------- quoted CSV

def _quote(line: str, sep: str) -> str:
    return sep.join(f'"{f}"' for f in line.split(sep))


def test_quoted_csv_fields_parse(tmp_path, rec):
    text = _bytes(write_canonical_csv, tmp_path, rec, "w.csv").decode()
    quoted = "\n".join(_quote(ln, ",") for ln in text.rstrip("\n").split("\n")) + "\n"
    assert quoted.split("\n")[1].startswith('"2026-03-02T10:00:00.000Z","')
    _same_result(_ingest(tmp_path, "a.csv", text.encode()), _ingest(tmp_path, "q.csv", quoted.encode()))


def test_quoted_fields_of_a_format_file_export(tmp_path, rec):
    text = _bytes(write_bridgelog_eu, tmp_path, rec, "w.csv").decode()
    lines = text.rstrip("\n").split("\n")
    quoted = "\n".join(lines[:2] + [_quote(ln, ";") for ln in lines[2:]]) + "\n"  # "12,5": decimal comma
    row = quoted.split("\n")[3]
    assert row.startswith('"') and '";"' in row and "," in row  # quoted fields holding decimal commas
    a = _ingest(tmp_path, "a.csv", text.encode(), BRIDGELOG)
    q = _ingest(tmp_path, "q.csv", quoted.encode(), BRIDGELOG)
    assert len(q.frame) == len(a.frame) > 0 and q.lines_bad == 0
    _same_result(a, q)


# --------------------------------------------------------------------------- single bad samples

def _csv_rows(tmp_path, rec) -> list[list[str]]:
    text = _bytes(write_canonical_csv, tmp_path, rec, "w.csv").decode()
    return [ln.split(",") for ln in text.rstrip("\n").split("\n")]


def _csv(rows: list[list[str]]) -> bytes:
    return ("\n".join(",".join(r) for r in rows) + "\n").encode()


def test_single_bad_samples_are_dropped_with_a_warning(tmp_path, rec):
    rows = _csv_rows(tmp_path, rec)
    assert rows[0] == ["timestamp", "heading_deg", "rudder_deg", "rot_deg_min", "sog_kn"]
    ref = _ingest(tmp_path, "ref.csv", _csv(rows)).frame
    i_speed, i_head, i_rud = 200, 400, 600  # data rows (1-based after the header)
    rows[i_speed][4] = "inf"
    rows[i_head][1] = "361.0"
    rows[i_rud][2] = "99.9"
    p = tmp_path / "spikes.csv"
    res = _ingest(tmp_path, "spikes.csv", _csv(rows))
    assert f"{p}: field 'sog_kn': 1 sample beyond 30 m/s or infinite dropped" in " ".join(res.warnings)
    assert f"{p}: field 'heading_deg': 1 sample outside -180..360 deg or infinite dropped" in " ".join(res.warnings)
    assert f"{p}: field 'rudder_deg': 1 sample beyond ±60 deg or infinite dropped" in " ".join(res.warnings)
    f = res.frame
    assert len(f) == len(ref) - 1  # the heading sample's row is gone (heading is required)
    t_head = ref["t"].iloc[i_head - 1]
    assert t_head not in set(f["t"])
    # the rudder sample is interpolated between its neighbours, the speed sample is NaN
    k = i_rud - 2  # frame row of the rudder sample (one row before it was dropped)
    assert f["t"].iloc[k] == ref["t"].iloc[i_rud - 1]
    assert f["rudder_deg"].iloc[k] == pytest.approx(0.5 * (f["rudder_deg"].iloc[k - 1] + f["rudder_deg"].iloc[k + 1]))
    assert np.isnan(f["speed_mps"].iloc[i_speed - 1]) and np.isfinite(f["speed_mps"]).sum() == len(f) - 1
    keep = ref["t"] != t_head
    for col in ("heading_deg", "yaw_rate_deg_s"):
        np.testing.assert_array_equal(f[col].to_numpy(), ref.loc[keep, col].to_numpy())


def test_single_bad_nmea_samples_are_dropped(tmp_path, rec):
    lines = _lf(_bytes(write_nmea_tag, tmp_path, rec, "w.nmea", eol="\n")).decode().split("\n")[:-1]
    hdt = [i for i, ln in enumerate(lines) if "HDT," in ln]
    rsa = [i for i, ln in enumerate(lines) if "RSA," in ln]

    def resentence(line: str, body: str) -> str:
        return line.rpartition("\\")[0] + "\\" + sentence(body)

    lines[hdt[300]] = resentence(lines[hdt[300]], "HEHDT,361.00,T")
    lines[rsa[500]] = resentence(lines[rsa[500]], "AGRSA,99.9,A,,V")
    p = tmp_path / "spikes.nmea"
    res = _ingest(tmp_path, "spikes.nmea", ("\n".join(lines) + "\n").encode())
    w = " ".join(res.warnings)
    assert f"{p}: field 'HDT heading': 1 sample outside -180..360 deg or infinite dropped" in w
    assert f"{p}: field 'RSA rudder': 1 sample beyond ±60 deg or infinite dropped" in w
    assert len(res.frame) == rec.t.size - 1 and res.lines_bad == 0


@pytest.mark.parametrize("col,value,match", [
    (2, "99.9", r"field 'rudder_deg': rudder angles up to 99.9 deg are beyond ±60 deg on \d+ of \d+ samples"),
    (1, "361.0", r"field 'heading_deg': heading values .* deg are outside -180..360 on \d+ of \d+ samples"),
    (4, "inf", r"field 'sog_kn': speeds up to inf m/s are implausible on \d+ of \d+ samples")])
def test_many_bad_samples_still_reject(tmp_path, rec, col, value, match):
    rows = _csv_rows(tmp_path, rec)
    n = len(rows) - 1
    every = 15  # 6.7 % of the samples: more than MAX_BAD_SAMPLE_FRACTION
    assert 1 / every > normalize_mod.MAX_BAD_SAMPLE_FRACTION
    for i in range(1, n + 1, every):
        rows[i][col] = value
    err = _rejected(tmp_path, "many.csv", _csv(rows), "implausible_units")
    assert re.search(match, str(err)), str(err)


# --------------------------------------------------------------------------- heading -180..180

@pytest.mark.parametrize("psi0", [350.0, 178.0])  # crossing 0/360, and crossing ±180
def test_heading_logged_in_minus_180_180(tmp_path, psi0):
    r = sim.simulate_zigzag_record(PLANT, 10.0, 10.0, rate_hz=2.0, rng=np.random.default_rng(4), speed_mps=U,
                                   start_heading_deg=psi0, n_executes=3)
    rows = _csv_rows(tmp_path, r)
    h = np.array([float(x[1]) for x in rows[1:]])
    signed = np.round(np.where(h > 180.0, h - 360.0, h), 2)
    assert signed.min() < -5 and signed.max() > 5 if psi0 == 350.0 else signed.min() < -170
    for x, v in zip(rows[1:], signed):
        x[1] = f"{v:.2f}"
    a = _ingest(tmp_path, "a.csv", _csv(_csv_rows(tmp_path, r)))
    b = _ingest(tmp_path, "b.csv", _csv(rows))  # before: rejected as outside 0..360
    _same_result(a, b)


# --------------------------------------------------------------------------- rudder in radians

def _radian_rudder(rec):
    return dataclasses.replace(rec, rudder_deg=np.radians(rec.rudder_deg))


def _format_dir(tmp_path: Path, unit: str) -> Path:
    d = tmp_path / f"formats_{unit}"
    d.mkdir(exist_ok=True)
    text = (FORMATS_DIR / "bridgelog_eu.toml").read_text(encoding="utf-8")
    text = text.replace('[columns.rudder]\nname = "Ruderlage [°]"\nunit = "deg"',
                        f'[columns.rudder]\nname = "Ruderlage [°]"\nunit = "{unit}"')
    assert f'unit = "{unit}"\nsign = -1' in text
    (d / "bridgelog_eu.toml").write_text(text, encoding="utf-8")
    return d


def test_rudder_logged_in_radians_is_rejected(tmp_path, rec):
    r = _radian_rudder(rec)
    p = write_bridgelog_eu(tmp_path / "rad.csv", r)
    with pytest.raises(TrialDataError) as exc:
        ingest_file(p, V, BRIDGELOG, formats_dir=_format_dir(tmp_path, "deg"))
    err = exc.value
    assert err.reason == "implausible_units" and err.field == "Ruderlage [°]"
    assert re.match(rf"{re.escape(str(p))}: field 'Ruderlage \[°\]': Ruderlage \[°\] peaks at 0\.[12]\d? while "
                    r"the heading swings ±\d+°: the rudder looks logged in radians; declare unit = \"rad\" in "
                    r"the format file", str(err)), str(err)
    # the named fix: unit = "rad" in the format file
    ok = ingest_file(p, V, BRIDGELOG, formats_dir=_format_dir(tmp_path, "rad"))
    written = np.round(-r.rudder_deg, 1)  # the export writes + = port with one decimal
    np.testing.assert_allclose(ok.frame["rudder_deg"], -np.degrees(written), rtol=1e-12)


@pytest.mark.parametrize("writer,name,field", [(write_nmea_tag, "rad.nmea", "RSA rudder"),
                                               (write_canonical_csv, "rad.csv", "rudder_deg")])
def test_rudder_in_radians_flagged_in_nmea_and_canonical_csv(tmp_path, rec, writer, name, field):
    p = writer(tmp_path / name, _radian_rudder(rec))
    with pytest.raises(TrialDataError, match=rf"{field} peaks at 0\.\d+ while the heading swings ±\d+°: the "
                                             r"rudder looks logged in radians") as exc:
        ingest_file(p, V, TrialMeta())
    assert exc.value.reason == "implausible_units"


def test_canonical_csv_rudder_rad_column(tmp_path, rec):
    """``rudder_rad`` in the canonical CSV: radians declared, converted to degrees."""
    rows = _csv_rows(tmp_path, rec)
    rows[0][2] = "rudder_rad"
    for x in rows[1:]:
        x[2] = f"{np.radians(float(x[2])):.8f}"
    a = _ingest(tmp_path, "deg.csv", _csv(_csv_rows(tmp_path, rec))).frame
    b = _ingest(tmp_path, "rad.csv", _csv(rows)).frame
    np.testing.assert_allclose(b["rudder_deg"], a["rudder_deg"], atol=1e-6)


def test_small_rudder_of_a_calm_course_keeping_is_not_radians(tmp_path):
    # an autopilot in calm water: rudder under 1 deg, heading within a degree: nothing is implied
    r = sim.simulate_course_keeping_record(PLANT, duration_s=600.0, rate_hz=2.0, rng=np.random.default_rng(5),
                                           speed_mps=U, disturbance_std_deg=0.02, wave_yaw_amp_deg=0.02,
                                           course_deg=90.0)
    assert 0.3 < np.abs(r.rudder_deg).max() < 1.0 and np.ptp(r.heading_deg) < 2.0
    res = ingest_file(write_canonical_csv(tmp_path / "calm.csv", r), V, TrialMeta(kind="course_keeping"))
    assert len(res.frame) == r.t.size


# --------------------------------------------------------------------------- the rudder-sign check

def _fleet_trial(tmp_path: Path, seed: int, i: int, j: int, rate_hz: float, duration_s: float):
    """Trial j of vessel i of ``simulate_fleet(seed=seed, rate_hz=.., duration_s=..)``, alone.

    The vessel and the trial draw from their own seed sequences ([seed, 1, i] and
    [seed, 2, i, j] in simulate_fleet), so simulating only this job gives the same record
    (only its start time differs, which no check looks at).
    """
    from datetime import datetime, timezone
    v = sim._fleet_vessel(np.random.default_rng([seed, 1, i]), i, sim.FLEET_EFFECTS)
    rawwriters.write_vessel_toml(tmp_path / v["id"] / "vessel.toml", v["toml"])
    ck = j % 6 == 5
    rud, trig = sim.ZIGZAG_ANGLES[j % len(sim.ZIGZAG_ANGLES)]
    fmts = tuple(rawwriters.WRITERS)
    job = {"vessel": v, "trial_id": f"{v['id']}-t{j:03d}", "seed_seq": [seed, 2, i, j],
           "kind": "course_keeping" if ck else "zigzag", "rudder_deg": None if ck else rud,
           "trigger_deg": None if ck else trig, "first_side": None if ck else (1 if (j // 2) % 2 == 0 else -1),
           "format": fmts[(i + j) % len(fmts)], "rate_hz": rate_hz, "duration_s": duration_s,
           "start": datetime(2026, 1, 5, 8, tzinfo=timezone.utc), "out_dir": str(tmp_path),
           "effects": sim.FLEET_EFFECTS, "dt_internal": 0.02}
    row = sim._fleet_trial(job)
    p = tmp_path / row["file"]
    return p, load_vessel(p.parent / "vessel.toml"), load_sidecar(p.with_suffix(".toml")), row


def test_seed3_course_keeping_record_is_not_rejected(tmp_path):
    """issue #10: v0003-ferry-t017 of `seatrial simulate --vessels 10 --trials 20 --seed 3 --rate-hz 10
    --duration-s 900` was rejected ("correlate negatively (-0.84 at lag 140.8 s)")."""
    p, v, meta, row = _fleet_trial(tmp_path, seed=3, i=3, j=17, rate_hz=10.0, duration_s=900.0)
    assert (row["vessel_id"], row["kind"], p.suffix) == ("v0003-ferry", "course_keeping", ".nmea")
    res = ingest_file(p, v, meta)
    f = res.frame
    t, d, y = f["t"].to_numpy(), f["rudder_deg"].to_numpy(), f["yaw_rate_deg_s"].to_numpy()
    # the record of the issue: the unbounded search (lags up to a quarter of the record) finds it
    corr, lag = normalize_mod.best_lagged_correlation(t, d, y, max_lag_s=0.25 * t[-1])
    assert corr == pytest.approx(-0.84, abs=0.01) and lag == pytest.approx(140.8, abs=0.2)
    # bounded by the physics, 4 L/V = 4 x 185.3 m / 10.16 m/s = 73 s: the yaw response is positive
    lv = normalize_mod.yaw_response_time_s(v, f["speed_mps"].to_numpy())
    assert lv == pytest.approx(row["lpp_m"] / row["speed_mps"], rel=0.01)
    assert normalize_mod.best_lagged_correlation(t, d, y, max_lag_s=4 * lv)[0] > 0.5
    assert normalize_mod.nomoto_rudder_gain(t, d, y, 0.25 * lv) > 0
    # ... and with the logged rudder's sign flipped (a real wiring error) it is caught
    flipped = dataclasses.replace(v, rudder_sign="port")
    with pytest.raises(TrialDataError) as exc:
        ingest_file(p, flipped, meta)
    assert exc.value.reason == "rudder_sign"


FLEET_SEEDS = (0, 1, 15)  # seed 15: v0003-roro-t005 was rejected by the unbounded check


@pytest.fixture(scope="module")
def small_fleets(tmp_path_factory):
    root = tmp_path_factory.mktemp("fleets")
    for seed in FLEET_SEEDS:
        sim.simulate_fleet(root / f"seed{seed}", 4, 6, seed, rate_hz=2.0, course_keeping_every=3,
                           dt_internal=0.05)
    return root


def _fleet_files(root: Path):
    for vdir in sorted(root.iterdir()):
        v = load_vessel(vdir / "vessel.toml")
        for p in sorted(vdir.iterdir()):
            if p.suffix != ".toml":
                yield p, v, load_sidecar(p.with_suffix(".toml"))


def test_every_trial_of_small_fleets_is_ingested(small_fleets):
    n, rejected = 0, []
    for seed in FLEET_SEEDS:
        for p, v, meta in _fleet_files(small_fleets / f"seed{seed}"):
            n += 1
            try:
                ingest_file(p, v, meta)
            except TrialDataError as exc:
                rejected.append(f"seed {seed}: {exc.reason}: {exc}")
    assert n == 3 * 4 * 6
    assert rejected == []


def test_flipped_rudder_sign_on_fleet_zigzags_is_caught(small_fleets):
    caught, zigzags = 0, 0
    for seed in FLEET_SEEDS:
        for p, v, meta in _fleet_files(small_fleets / f"seed{seed}"):
            if meta.kind != "zigzag":
                continue
            zigzags += 1
            with pytest.raises(TrialDataError, match="rudder sign contradicts the yaw response") as exc:
                ingest_file(p, dataclasses.replace(v, rudder_sign="port"), meta)
            caught += exc.value.reason == "rudder_sign"
    assert zigzags == 3 * 4 * 4 and caught == zigzags


def test_speed_and_length_bound_the_lag(tmp_path, rec):
    """L/V from the logged speed when there is one, else from vessel.toml's speed_kn."""
    assert normalize_mod.yaw_response_time_s(V, np.full(10, 5.0)) == pytest.approx(V.lpp_m / 5.0)
    assert normalize_mod.yaw_response_time_s(V, np.full(10, np.nan)) == pytest.approx(V.lpp_m / (14.9 * KNOT))
