"""The two paths of the NMEA parser give the same result (issue #14 item 2).

``parse_nmea`` parses the lines of the common shapes (a TAG block ``\\c:<time>*hh\\``, an ISO
prefix, a bare sentence) by the direct path and only the other lines by the general path;
``general_parse`` runs the general path (the parser before issue #14, every line searched) on
every line. The reference is the general path, itself checked field by field against pynmea2
(tests/ingest/test_ingest_nmea.py): on every input here the two results are equal in every count,
every array and every time, and the fleet formats never reach the general path. The fuzz
targets (tests/fuzz_targets.py, tests/ingest/test_fuzz.py, `make fuzz`) check the same on random and
mutated files. The direct path has two implementations, a compiled one-pass kernel
(seatrial.ingest._nmea_fast, numba) and the NumPy one (the fallback without numba):
:func:`fuzz_targets.assert_same_paths` runs both on every input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fuzz_targets import assert_same_parse, assert_same_paths
from helpers import EPOCH_2026, checksum, nmea_lines, sentence, tag, zigzag
from hypothesis import given, settings
from hypothesis import strategies as st

from seatrial.ingest.nmea import NmeaParse, general_parse, parse_nmea
from seatrial.ingest.nmea_decode import POW10_F, parse_decimal
from seatrial.physics.zigzag import LinearNomoto
from seatrial.sim import simulate as sim
from seatrial.sim.rawwriters import write_nmea_bare, write_nmea_iso, write_nmea_tag

SAMPLE = Path(__file__).resolve().parents[2] / "sample_trials"
SAMPLE_NMEA = sorted(p for p in SAMPLE.rglob("*") if p.suffix in (".nmea", ".log", ".txt"))


def both(data: bytes) -> NmeaParse:
    """The compiled and the NumPy common paths and the general path: one result."""
    return assert_same_paths(data)


@pytest.fixture(scope="module")
def rec():
    """A 10/10 zigzag at 10 Hz through 360 deg (the forward model, seeded)."""
    return sim.simulate_zigzag_record(LinearNomoto(0.05, 30.0), 10.0, 10.0, rate_hz=10.0,
                                      rng=np.random.default_rng(14), start_heading_deg=355.0,
                                      n_executes=4)


@pytest.mark.parametrize("path", SAMPLE_NMEA, ids=lambda p: p.name)
def test_sample_files_same_by_both_paths(path):
    data = path.read_bytes()
    res = both(data)  # asserts compiled == NumPy == general path
    # every non-empty line is counted once, and a sample log gives headings
    assert res.lines_total == sum(1 for ln in data.splitlines() if ln.strip())
    assert 0 <= res.lines_bad + res.lines_other <= res.lines_total


@pytest.mark.parametrize("writer,kw", [(write_nmea_tag, {"tag_time": "s"}), (write_nmea_tag, {"tag_time": "ms"}),
                                       (write_nmea_tag, {"eol": "\n"}), (write_nmea_iso, {}),
                                       (write_nmea_iso, {"eol": "\r\n"}), (write_nmea_bare, {})])
def test_writer_formats_take_the_direct_path_only(tmp_path, rec, writer, kw):
    """The simulator's formats: every line by the direct path (before issue #14 there was
    only the general path: lines_general did not exist), the same result as the general path."""
    data = writer(tmp_path / "x.nmea", rec, **kw).read_bytes()
    res = both(data)
    assert res.lines_general == 0 and res.lines_bad == 0 and res.lines_total > 1000
    # a cut last line and a few broken lines: still the direct path for the rest
    lines = data.splitlines(keepends=True)
    broken = bytearray(b"".join(lines[:-1]) + lines[-1][:-9])
    broken[len(lines[0]) + len(lines[1].rstrip()) - 5] ^= 0x01  # a flipped bit in a sentence: a checksum failure
    res = both(bytes(broken))
    assert res.truncated_last and res.lines_bad == 1 and res.lines_general == 0


def test_fleet_trial_same_by_both_paths(tmp_path):
    """A 15-minute 10 Hz trial of the fleet simulator (the format of the fleet bench)."""
    rows = sim.simulate_fleet(tmp_path, 1, 1, seed=3, rate_hz=10.0, duration_s=900.0, formats=["nmea_tag"],
                              effects=())
    data = (tmp_path / rows[0]["file"]).read_bytes()
    res = both(data)
    assert res.lines_general == 0 and res.lines_total >= 27000 and res.time_source == "tag"


def _odd_lines() -> list[str]:
    """Lines of other shapes, each a case of the general path (and of the reference)."""
    body = "HEHDT,123.4,T"
    cs = checksum(body)
    return [
        "\\s:GP01,c:1772445600*" + checksum("s:GP01,c:1772445600") + "\\$" + body + "*" + cs,  # more TAG fields
        "\\c:1772445600,s:GP01*" + checksum("c:1772445600,s:GP01") + "\\$" + body + "*" + cs,
        "\\c:17724x5600*" + checksum("c:17724x5600") + "\\$" + body + "*" + cs,  # TAG time no number
        "\\c:1772445600*00\\$" + body + "*" + cs,  # bad TAG checksum
        "\\c:1772445600*" + checksum("c:1772445600") + "\\ $" + body + "*" + cs,  # blank before $
        "!AIVDM,1,1,,A,13aG?P0P00PD;88MD5MTDww@2<0L,0*" + checksum("AIVDM,1,1,,A,13aG?P0P00PD;88MD5MTDww@2<0L,0"),
        "$HEHDT,12$3.4,T*" + checksum("HEHDT,12$3.4,T"),  # two $
        "HEHDT,123.4,T*" + cs,  # no $
        "2026-03-02T10:00:00.100Z\t$" + body + "*" + cs,  # a tab before the sentence
        "2026-03-02T10:00:00.100Z  $" + body + "*" + cs,
        "$" + body + "*" + cs.lower(),
        "$" + body + "*" + cs + " ",  # a blank after the checksum
        "$*00", "$", "*", "\\", "\\c:1*", "$HEHDT*" + checksum("HEHDT"), "$HEHDT" + "*" + checksum("HEHDT,"),
        "$HEHD,1.0,T*" + checksum("HEHD,1.0,T"),  # a 4-letter address
        "$HEHDT,1*2,T*" + checksum("HEHDT,1*2,T"),  # a * inside
        "\\c:1772445600.5*" + checksum("c:1772445600.5") + "\\$AGRSA,-3.5,A,,V*" + checksum("AGRSA,-3.5,A,,V"),
        # the edges of the kernel's one-go TAG read (digits only, 1 to 15 of them, "*hh\\$")
        "\\c:1772445600000123*" + checksum("c:1772445600000123") + "\\$" + body + "*" + cs,  # 16 digits
        "\\c:177244560000012*" + checksum("c:177244560000012") + "\\$" + body + "*" + cs,  # 15 digits
        "\\c:*" + checksum("c:") + "\\$" + body + "*" + cs,  # no digit
        "\\c:-1772445600*" + checksum("c:-1772445600") + "\\$" + body + "*" + cs,  # a sign
        "\\c:1772445600*" + checksum("c:1772445600").lower() + "\\$" + body + "*" + cs,  # lower-case hex
        "\\c:1772445600*" + checksum("c:1772445600") + "\\$" + body + "$*" + cs,  # a second $
        "\\c:1772445600*" + checksum("c:1772445600") + "\\!" + body + "*" + cs,  # "!" for "$"
        "\\c:1772445600*" + checksum("c:1772445600")[0],  # cut in the TAG checksum
        "\\c:1772445600*" + checksum("c:1772445600") + "\\",  # cut before the sentence
    ]


@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
def test_odd_lines_among_common_ones_same_by_both_paths(eol):
    tr = zigzag(duration_s=120.0, rate_hz=2.0, seed=5)
    lines = nmea_lines(tr, "tag", rate_hz=2.0)
    odd = _odd_lines()
    for k, ln in enumerate(odd):  # spread over the log
        lines.insert(7 * k + 3, ln)
    res = both((eol.join(lines) + eol).encode())
    assert 0 < res.lines_general <= len(odd) and res.lines_bad > 0 and res.lines_other > 0
    res = both(eol.join(lines + [odd[0]]).encode())  # an odd, unterminated last line
    assert res.lines_general >= 1


def test_every_line_odd_and_empty_inputs_same_by_both_paths():
    odd = "\n".join(_odd_lines()) + "\n"
    res = both(odd.encode())  # asserts compiled == NumPy == general path
    assert 0 < res.lines_general <= res.lines_total  # odd shapes reach the general path
    for data in (b"", b"\n", b"\r\n\r\n", b"$", b"\\", b"garbage without structure", b"\x00\x01\x02"):
        res = both(data)
        assert all(v["line"].size == 0 for v in res.sentences.values()), data  # no sentence in any


def test_iso_and_bare_lines_same_by_both_paths():
    tr = zigzag(duration_s=120.0, rate_hz=2.0, seed=6)
    for style in ("iso", "bare"):
        lines = nmea_lines(tr, style, rate_hz=2.0)
        lines[5] = lines[5].replace("2026", "2O26")  # an ISO stamp that is no time
        res = both(("\n".join(lines) + "\n").encode())  # asserts compiled == NumPy == general path
        assert res.lines_total == len(lines) and res.time_source == ("iso" if style == "iso" else "rmc")
    stamped = [f"2026-03-02T10:00:{k:02d}{suffix} " + sentence("HEHDT,1.0,T")
               for k, suffix in enumerate(["Z", "+01:00", "+0100", "-05", ".5Z", ".123456789Z", "X"])]
    both(("\n".join(stamped) + "\n").encode())
    both(("\n".join([tag("c:" + str(int(EPOCH_2026)))]) + "\n").encode())


@pytest.mark.parametrize("block", [64, 333, 4096])
@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
def test_blocks_of_any_size_same_by_both_paths(monkeypatch, block, eol):
    """The file is parsed in blocks that end after a CR or LF (a CRLF may be cut in two, a
    line longer than a block keeps it whole): the same result for every block size."""
    import seatrial.ingest.nmea_common as nmea_common  # the NumPy path's blocks live there

    tr = zigzag(duration_s=60.0, rate_hz=2.0, seed=8)
    lines = nmea_lines(tr, "tag", rate_hz=2.0)
    for k, ln in enumerate(_odd_lines()):
        lines.insert(5 * k + 2, ln)
    lines.insert(40, "$GPTXT," + "x" * 5000 + "*00")  # longer than the blocks
    data = (eol.join(lines) + eol).encode()
    ref = general_parse(data)
    monkeypatch.setattr(nmea_common, "BLOCK_BYTES", block)
    assert len(nmea_common.line_blocks(data)) > 3
    for compiled in (False, True):
        assert_same_parse(parse_nmea(data, compiled=compiled), ref)
        assert_same_parse(parse_nmea(data[:-7], compiled=compiled), general_parse(data[:-7]))  # a cut last line


def test_compiled_kernel_loads_and_is_the_default(rec, tmp_path):
    """numba is a core dependency: the kernel compiles (or loads from numba's cache) at import,
    and parse_nmea uses it unless told otherwise (before issue #14 item 2 there was no kernel)."""
    import seatrial.ingest.nmea as nmea

    assert nmea.COMPILED, nmea.COMPILED_ERROR
    data = write_nmea_tag(tmp_path / "x.nmea", rec).read_bytes()
    buf = np.frombuffer(data + bytes(32), dtype=np.uint8)
    out = nmea._fast.common_scan(buf, len(data), POW10_F, nmea._KERNEL_CODES, nmea._KERNEL_NUM_J,
                                 nmea._KERNEL_LET_J)
    nl, chk, odd = out[0], out[1], out[8]
    assert nl == len(data.splitlines()) and odd.size == 0 and chk[:nl].all()
    # arrays too short for the text: the kernel stops (never writes past them) and says so
    small = nmea._fast.workspace(nl - 1, nmea._NUM_SLOTS, nmea._LET_SLOTS)
    assert nmea._fast.scan_into(buf, len(data), POW10_F, nmea._KERNEL_CODES, nmea._KERNEL_NUM_J,
                                nmea._KERNEL_LET_J, *small)[0] == -1
    # the line count of any mix of line ends: a workspace of exactly that many lines suffices
    mixed = b"$A*00\r\n\r$B*00\r\r\n\n$C*00\n\r$D*00\r"
    count = mixed.count(b"\n") + mixed.count(b"\r") - mixed.count(b"\r\n") + 1
    mbuf = np.frombuffer(mixed, dtype=np.uint8)
    assert nmea._fast.line_capacity(mbuf, len(mixed)) == count
    ws = nmea._fast.workspace(count, nmea._NUM_SLOTS, nmea._LET_SLOTS)
    got = nmea._fast.scan_into(mbuf, len(mixed), POW10_F, nmea._KERNEL_CODES, nmea._KERNEL_NUM_J,
                               nmea._KERNEL_LET_J, *ws)
    assert got[0] == len(mixed.splitlines()) - mixed.splitlines().count(b"") == 4


def test_without_numba_the_numpy_path_runs(tmp_path, rec):
    """SEATRIAL_NMEA_NUMPY=1 (as an install without numba): the NumPy common path, the same result."""
    import json
    import os
    import subprocess
    import sys

    path = write_nmea_tag(tmp_path / "x.nmea", rec)
    code = ("import json, sys; from seatrial.ingest import nmea; r = nmea.parse_nmea(open(sys.argv[1], 'rb').read()); "
            "print(json.dumps([nmea.COMPILED, nmea.COMPILED_ERROR, r.lines_total, r.lines_general, "
            "float(r.sentences['HDT']['heading_deg'].sum())]))")
    env = dict(os.environ, SEATRIAL_NMEA_NUMPY="1")
    done = subprocess.run([sys.executable, "-c", code, str(path)], env=env, capture_output=True, text=True,
                          check=True)
    compiled, why, total, general, hsum = json.loads(done.stdout)
    ref = general_parse(path.read_bytes())
    assert not compiled and "SEATRIAL_NMEA_NUMPY" in why
    assert (total, general) == (ref.lines_total, 0)
    assert hsum == float(ref.sentences["HDT"]["heading_deg"].sum())


_NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.integers(0, 9).flatmap(lambda p: st.decimals(-1e9, 1e9, allow_nan=False, allow_infinity=False,
                                                    places=p)).map(str),
    st.text(alphabet="0123456789.+-e ", max_size=18))


@settings(max_examples=400, deadline=None, derandomize=True)
@given(_NUMBER_TEXT)
def test_kernel_decimal_equals_python_float(text):
    """The kernel's number decoder against Python's float(): the same value bit for bit on every
    text of the NMEA syntax (sign, 1-15 digits, at most one dot), NaN on every other text, and
    the same as nmea_decode.parse_decimal (the NumPy decoder)."""
    import seatrial.ingest.nmea as nmea

    raw = text.encode()
    buf = np.frombuffer(b"," + raw + b"," + bytes(32), dtype=np.uint8)
    got = nmea._fast._decimal(buf, 1, 1 + len(raw), POW10_F)
    body = text[1:] if text[:1] in "+-" else text
    syntax = (body != "" and set(body) <= set("0123456789.") and body.count(".") <= 1
              and 1 <= sum(ch.isdigit() for ch in body) <= 15)
    if syntax:
        want = float(text)
        assert got == want and np.signbit(got) == np.signbit(want), (text, got, want)
    else:
        assert np.isnan(got), (text, got)
    ref = parse_decimal(buf, np.array([1]), np.array([1 + len(raw)]))[0]
    assert got == ref or (np.isnan(got) and np.isnan(ref)), (text, got, ref)


def test_kernel_cache_goes_to_numba_cache_dir(tmp_path):
    """The compiled kernel is cached where NUMBA_CACHE_DIR points (an installed wheel's folder
    may be read-only; numba then uses the user's cache folder, or this variable): a fresh
    process compiles and writes its index there, the next one loads it and runs the kernel."""
    import os
    import subprocess
    import sys

    code = "from seatrial.ingest import nmea; print(nmea.COMPILED, nmea.COMPILED_ERROR)"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("SEATRIAL_NMEA_NUMPY", None)
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert done.stdout.split()[0] == "True", done.stdout + done.stderr
    index = [p.name for p in tmp_path.rglob("*.nbi")]
    assert any(name.startswith("_nmea_fast.") for name in index), index
