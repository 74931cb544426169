"""NMEA 0183 ingest: the vectorised parser against pynmea2 (the oracle, tests only),
TAG/ISO/RMC time sources, checksums, CRLF/LF, and the canonical frame."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pynmea2
import pytest
from helpers import EPOCH_2026, cargo_vessel, checksum, nmea_lines, same_value, sentence, tag, zigzag
from helpers import compare_with_pynmea2 as _compare_with_pynmea2

from seatrial.common.columns import validate_frame
from seatrial.ingest import ingest_file
from seatrial.ingest.nmea import parse_nmea
from seatrial.ingest.nmea_decode import parse_decimal
from seatrial.physics.units import KNOT
from seatrial.vessel import TrialMeta


def _realistic_lines() -> list[str]:
    """A mixed log: several talkers, all sentence types, empty fields, invalid statuses."""
    tr = zigzag(duration_s=120.0, rate_hz=2.0, seed=3)
    lines = nmea_lines(tr, "tag", rate_hz=2.0)
    extra = [
        "GPGGA,100000.00,5400.1234,N,01000.5678,E,1,08,0.9,12.3,M,46.9,M,,",
        "GNGGA,100001.50,3348.0000,S,15112.5000,W,2,10,0.8,5.0,M,20.0,M,,",
        "VWVHW,123.4,T,120.1,M,12.3,N,22.8,K",
        "VWVHW,,T,,M,,N,18.5,K",
        "GPZDA,100002.00,02,03,2026,00,00",
        "IIHDT,0.0,T", "IIHDT,359.9,T",
        "AGRSA,,V,-3.5,A", "AGRSA,-12.3,A,-12.1,A", "AGRSA,4.0,V,,V",
        "TIROT,-0.5,A", "TIROT,25.0,V", "HEROT,,A",
        "GPVTG,359.9,T,,M,0.1,N,0.2,K,A", "GPVTG,10.0,T,8.0,M,,N,20.0,K,A",
        "GPRMC,235959.99,A,0000.0010,S,17959.9990,W,0.0,0.0,311299,,,A",
        "GPRMC,100003.00,V,,,,,,,020326,,,N",
    ]
    lines += [tag(f"c:{int(EPOCH_2026 * 1000) + 500 * k}") + sentence(b) for k, b in enumerate(extra)]
    return lines


def test_every_field_equals_pynmea2():
    lines = _realistic_lines()
    res = parse_nmea(("\r\n".join(lines) + "\r\n").encode())
    assert res.lines_bad == 0 and res.lines_total == len(lines)
    assert _compare_with_pynmea2(res, lines) == len(lines)  # every line of the log compared


SAMPLE = Path(__file__).resolve().parents[2] / "sample_trials"
SAMPLE_NMEA = sorted(p for p in SAMPLE.rglob("*") if p.suffix in (".nmea", ".log", ".txt")
                     and p.stat().st_size > 0 and "garbage" not in p.name)


@pytest.mark.parametrize("path", SAMPLE_NMEA, ids=lambda p: p.name)
def test_sample_nmea_files_every_field_equals_pynmea2(path):
    """Issue #2: on the committed sample NMEA files every parsed field equals pynmea2's."""
    data = path.read_bytes()
    res = parse_nmea(data)
    lines = [ln for ln in data.decode("ascii", "replace").splitlines() if ln.strip()]
    assert res.lines_total == len(lines)
    # a line before the sentence may be a TAG block (\...\) or an ISO time: pynmea2 gets the sentence
    sentences = ["$" + ln.split("$", 1)[1] if "$" in ln else ln for ln in lines]
    good = [i for i, s in enumerate(sentences) if _pynmea2_ok(s)]
    assert len(good) == len(lines) - res.lines_bad  # the same lines pass the checksum
    assert _compare_with_pynmea2(res, sentences) == len(good) - res.lines_other


def _pynmea2_ok(sentence: str) -> bool:
    try:
        pynmea2.parse(sentence, check=True)
        return True
    except (pynmea2.ParseError, pynmea2.ChecksumError, ValueError, AttributeError):
        return False


def test_ths_and_statuses():
    body = ["HETHS,123.4,A", "HETHS,124.0,V", "HETHS,,A"]
    res = parse_nmea("\n".join(tag(f"c:{1772445600 + i}") + sentence(b) for i, b in enumerate(body)).encode())
    np.testing.assert_array_equal(res.sentences["THS"]["heading_deg"], [123.4, np.nan, np.nan])


def test_parse_decimal_equals_python_float():
    texts = ["0", "-0.5", "+12.25", "123.456789", "007.10", "", "1.2.3", "12a", "-", ".5", "5.", "359.99"]
    data = ",".join(texts).encode()
    buf = np.frombuffer(data, np.uint8)
    starts, pos = [], 0
    for t in texts:
        starts.append(pos)
        pos += len(t) + 1
    a = np.array(starts)
    b = a + np.array([len(t) for t in texts])
    got = parse_decimal(buf, a, b)
    for t, g in zip(texts, got):
        try:
            want = float(t) if t not in ("", "-") and t.count(".") <= 1 else math.nan
        except ValueError:
            want = math.nan
        assert same_value(g, want), (t, g, want)


def test_checksums_dropped_and_counted():
    lines = _realistic_lines()
    good = len(lines)
    bad_sentence = sentence("HEHDT,10.0,T")[:-2] + "00"
    tag_text = "c:1772445600000"
    bad_tag = f"\\{tag_text}*{int(checksum(tag_text), 16) ^ 1:02X}\\" + sentence("HEHDT,11.0,T")
    lowercase_ok = sentence("HEHDT,12.0,T").lower().replace("$hehdt", "$HEHDT")  # hex in lower case is fine
    res = parse_nmea("\n".join(lines + [bad_sentence, bad_tag, lowercase_ok, "garbage line"]).encode())
    assert res.lines_total == good + 4
    assert res.lines_bad == 3  # bad sentence checksum, bad TAG checksum, not NMEA


def test_crlf_and_lf_give_the_same_result():
    lines = _realistic_lines()
    a = parse_nmea(("\r\n".join(lines) + "\r\n").encode())
    b = parse_nmea(("\n".join(lines) + "\n").encode())
    for name in a.sentences:
        for k in a.sentences[name]:
            np.testing.assert_array_equal(a.sentences[name][k], b.sentences[name][k])


def test_other_sentences_counted_and_skipped():
    lines = [tag("c:1772445600") + sentence(b) for b in ("GPGSV,3,1,11,03,03,111,00", "HEHDT,10.0,T",
                                                           "PSXN,23,1,2", "AIVDM,1,1,,A,13aG?P0P00PD;88MD5MTDww@2<0L,0")]
    res = parse_nmea("\n".join(lines).encode())
    assert res.lines_other == 3 and res.lines_bad == 0
    assert res.sentences["HDT"]["heading_deg"].tolist() == [10.0]


@pytest.mark.parametrize("style,ext,source", [("tag", ".nmea", "nmea_tag"), ("iso", ".log", "nmea_iso"),
                                              ("bare", ".txt", "nmea_rmc")])
def test_ingest_nmea_variants(tmp_path, style, ext, source):
    tr = zigzag(duration_s=200.0, psi0=355.0)
    p = tmp_path / f"trial{ext}"
    p.write_text("\r\n".join(nmea_lines(tr, style)) + "\r\n")
    res = ingest_file(p, cargo_vessel(), TrialMeta())
    f = res.frame
    assert res.source_format == source
    assert validate_frame(f) == []
    assert res.lines_bad == 0 and res.warnings == []
    assert res.sample_rate_hz == pytest.approx(10.0, rel=1e-9)
    # times to the microsecond (the stamps are whole milliseconds; RMC spreads samples evenly)
    np.testing.assert_allclose(f["t"], tr.t, atol=1e-6)
    assert f["timestamp"].iloc[0].timestamp() == pytest.approx(EPOCH_2026, abs=1e-6)
    # heading wraps through 360 in the file and is unwrapped here
    assert f["heading_deg"].max() > 360.0
    assert np.abs(np.diff(f["heading_deg"])).max() < 1.0
    np.testing.assert_allclose(np.mod(f["heading_deg"], 360.0), tr.heading, atol=1e-9)
    np.testing.assert_array_equal(f["rudder_deg"], tr.rudder)
    np.testing.assert_allclose(f["yaw_rate_deg_s"], tr.rot / 60.0, rtol=1e-12)
    assert not f["yaw_rate_derived"].any()
    # SOG from VTG at 1 Hz, interpolated to the samples (exact at the fixes) [m/s]
    np.testing.assert_allclose(f["sog_mps"].to_numpy()[::10], tr.sog_kn[::10] * KNOT, rtol=1e-12)
    assert np.isfinite(f["lat_deg"]).all() and np.isfinite(f["speed_mps"]).all()


def test_tag_unix_seconds_and_talkers(tmp_path):
    tr = zigzag(duration_s=100.0, rate_hz=1.0)
    lines = []
    for i in range(tr.t.size):
        stamp = tag(f"c:{int(EPOCH_2026 + tr.t[i])}")
        lines += [stamp + sentence(f"GPHDT,{tr.heading[i]:.1f},T"), stamp + sentence(f"IIRSA,{tr.rudder[i]:.1f},A,,V")]
    p = tmp_path / "s.nmea"
    p.write_text("\n".join(lines) + "\n")
    res = ingest_file(p, cargo_vessel(), TrialMeta())
    np.testing.assert_allclose(res.frame["t"], tr.t, atol=1e-9)
    assert res.frame["yaw_rate_derived"].all()
    assert any("derived from heading" in w for w in res.warnings)


def test_bare_nmea_timed_by_zda(tmp_path):
    tr = zigzag(duration_s=120.0, rate_hz=5.0)
    lines = []
    for i in range(tr.t.size):
        if i % 5 == 0:
            s = int(tr.t[i])
            lines.append(sentence(f"GPZDA,10{s // 60:02d}{s % 60:02d}.00,02,03,2026,00,00"))
        lines += [sentence(f"HEHDT,{tr.heading[i]:.1f},T"), sentence(f"AGRSA,,V,{tr.rudder[i]:.1f},A")]
    p = tmp_path / "z.txt"
    p.write_text("\n".join(lines))
    res = ingest_file(p, cargo_vessel(), TrialMeta())
    assert res.source_format == "nmea_rmc"
    np.testing.assert_allclose(res.frame["t"], tr.t, atol=1e-6)
    np.testing.assert_array_equal(res.frame["rudder_deg"], tr.rudder)  # port sensor used


def test_parse_decimal_random_texts_equal_python_float():
    # both decoders (one 64-bit word up to 8 characters, the byte matrix beyond) against float()
    rng = np.random.default_rng(7)
    alphabet = list("0123456789") * 4 + list(".-+ ,eE*xA")
    texts = ["".join(rng.choice(alphabet, rng.integers(0, 12))) for _ in range(4000)]
    texts += [f"{v:.{rng.integers(0, 6)}f}" for v in rng.uniform(-1e4, 1e4, 2000)]
    texts = [t.replace(",", "") for t in texts]
    for group in (texts, [t for t in texts if len(t) <= 8]):
        data = ",".join(group).encode()
        buf = np.frombuffer(data, np.uint8)
        lens = np.array([len(t) for t in group])
        a = np.concatenate(([0], np.cumsum(lens + 1)[:-1]))
        got = parse_decimal(buf, a, a + lens)
        for t, g in zip(group, got):
            ok = (t.lstrip("+-").replace(".", "", 1).isdigit() and t[1:].lstrip("0123456789.") == ""
                  and len(t.lstrip("+-").replace(".", "")) <= 15)
            want = float(t) if ok else math.nan
            assert same_value(g, want), (t, g, want)


def test_parse_decimal_long_texts_equal_python_float():
    """Issue #14: the two-word decoder (9 to 16 characters after the sign: TAG times in s or ms,
    positions) and the byte matrix beyond, against float() (the reference); texts of up to
    20 characters with digits, dots, signs and junk, and the TAG time shapes."""
    rng = np.random.default_rng(14)
    alphabet = list("0123456789") * 6 + list(".-+ eE*")
    texts = ["".join(rng.choice(alphabet, rng.integers(7, 21))) for _ in range(6000)]
    texts += [f"{v:.{rng.integers(0, 8)}f}" for v in rng.uniform(-1e9, 1e9, 3000)]
    texts += [str(int(v)) for v in rng.uniform(1.7e12, 1.8e12, 500)]  # unix ms
    texts += [f"{v:.3f}" for v in rng.uniform(1.7e9, 1.8e9, 500)]  # unix s
    texts += ["1234567890123456", "123456789012345", "-123456789012345", "+1234567.89012345",
              "12345678.9012345", "1.23456789012345", "123456789.", ".123456789", "1234567890123.4.5"]
    data = ",".join(texts).encode()
    buf = np.frombuffer(data, np.uint8)
    lens = np.array([len(t) for t in texts])
    a = np.concatenate(([0], np.cumsum(lens + 1)[:-1]))
    got = parse_decimal(buf, a, a + lens)
    n_valid = 0
    for t, g in zip(texts, got):
        body = t[1:] if t[:1] in "+-" else t
        ok = (body.replace(".", "", 1).isdigit() and len(body.replace(".", "", 1)) <= 15)
        want = float(t) if ok else math.nan
        n_valid += ok
        assert same_value(g, want), (t, g, want)
    assert n_valid > 4000  # most of the texts are numbers: the decoder is exercised, not only the NaNs
