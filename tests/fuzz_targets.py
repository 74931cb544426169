"""Fuzz targets for the raw-file readers (issue #7 item 5), shared by the test
suite (a few hundred examples) and `make fuzz` (10^4 and more).

Property: whatever the bytes, ``ingest_file`` returns an IngestResult or raises
the project's TrialDataError; never another exception, never a hang; and the NMEA
parser's direct path (compiled and NumPy) plus general path give what the general path
alone gives (:func:`assert_same_paths`, issue #14).
"""

from __future__ import annotations

import tempfile
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from seatrial.common.errors import TrialDataError
from seatrial.ingest import IngestResult, ingest_file, nmea, nmea_common
from seatrial.ingest.nmea import NmeaParse, general_parse, parse_nmea, parse_nmea_chunks
from seatrial.ingest.source import split_at_line_ends
from seatrial.physics.zigzag import LinearNomoto
from seatrial.sim.rawwriters import write_canonical_csv, write_nmea_bare, write_nmea_iso, write_nmea_tag
from seatrial.sim.simulate import simulate_zigzag_record
from seatrial.vessel import TrialMeta, parse_vessel

VESSEL = parse_vessel({"id": "fz", "name": "fuzz", "hull_form": "cargo", "lpp_m": 150.0, "beam_m": 21.0,
                       "draught_m": 8.5, "block_coefficient": 0.7, "speed_kn": 15.0,
                       "rudder_area_m2": 26.0})
# Hang detector, not a speed test (speed is bench material): ingest_file takes 14-22 ms on the
# valid 13-76 kB files of valid_files() (measured on this 2-core machine, warm), so 60 s is more
# than three orders of magnitude above the normal time and no load on a shared machine reaches it;
# only a reader stuck in a loop (a hang) does.
MAX_SECONDS = 60.0


@lru_cache(maxsize=None)
def valid_files() -> dict[str, bytes]:
    """Valid raw files of each reader, 3 minutes at 1 Hz (forward model, fixed seed)."""
    rec = simulate_zigzag_record(LinearNomoto(0.08, 40.0), 10, rate_hz=1.0, n_executes=3,
                                 rng=np.random.default_rng(0))
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for _name, (writer, ext) in {"tag": (write_nmea_tag, ".nmea"), "iso": (write_nmea_iso, ".log"),
                                    "bare": (write_nmea_bare, ".txt"),
                                    "csv": (write_canonical_csv, ".csv")}.items():
            p = Path(d) / f"x{ext}"
            writer(p, rec)
            out[ext] = p.read_bytes()
    return out


def assert_same_parse(a: NmeaParse, b: NmeaParse) -> None:
    """Every count, the time source, every sentence array (NaN equal to NaN)."""
    assert (a.lines_total, a.lines_bad, a.lines_other, a.truncated_last, a.time_source) == \
        (b.lines_total, b.lines_bad, b.lines_other, b.truncated_last, b.time_source)
    assert a.sentences.keys() == b.sentences.keys()
    for name, d in a.sentences.items():
        assert d.keys() == b.sentences[name].keys(), name
        for key, v in d.items():
            np.testing.assert_array_equal(v, b.sentences[name][key], err_msg=f"{name}.{key}")


def assert_same_paths(data: bytes) -> NmeaParse:
    """The compiled common path, the NumPy common path (each with the general path for the
    other lines) and the general path alone give the same parse; the two common paths leave
    the same lines to the general path (in a text of one block: the rule "more than half of
    the lines of other shapes: the general path for all" is applied per block). Returns the
    compiled parse."""
    ref = general_parse(data)
    by_numpy = parse_nmea(data, compiled=False)
    assert_same_parse(by_numpy, ref)
    if not nmea.COMPILED:  # numba is a core dependency: its absence is a broken install
        raise AssertionError(f"the compiled NMEA parser did not load: {nmea.COMPILED_ERROR}")
    by_kernel = parse_nmea(data, compiled=True)
    assert_same_parse(by_kernel, ref)
    if len(nmea_common.line_blocks(data)) == 1:  # (the kernel takes the whole text, NumPy blocks of BLOCK_BYTES)
        assert by_kernel.lines_general == by_numpy.lines_general
    # a streamed log: chunks cut after line ends (of about 40 and 4 KiB), parsed one by one (issue #26)
    chunks = split_at_line_ends(data, max(64, len(data) // 40))
    assert b"".join(chunks) == data
    assert_same_parse(parse_nmea_chunks(chunks, compiled=True), ref)
    assert_same_parse(parse_nmea_chunks(split_at_line_ends(data, 4096), compiled=False), ref)
    return by_kernel


def check_ingest(data: bytes, suffix: str) -> None:
    """The fuzz property for one input."""
    if suffix != ".csv":
        assert_same_paths(data)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"fuzz{suffix}"
        p.write_bytes(data)
        t0 = time.perf_counter()
        try:
            res = ingest_file(p, VESSEL, TrialMeta())
        except TrialDataError as exc:
            assert str(p) in str(exc), f"error does not name the file: {exc}"
            res = None
        elapsed = time.perf_counter() - t0
        assert elapsed < MAX_SECONDS, f"reader took {elapsed:.1f} s"
        if res is not None:
            assert isinstance(res, IngestResult)
            t = res.frame["t"].to_numpy()
            assert np.all(np.diff(t) > 0), "time must be strictly increasing"
            assert np.isfinite(res.frame["heading_deg"]).all()


SUFFIXES = st.sampled_from([".nmea", ".log", ".txt", ".csv"])


@st.composite
def mutated(draw):
    """A valid file with random byte edits, line deletions, duplications and a truncation."""
    suffix = draw(SUFFIXES)
    data = bytearray(valid_files()[suffix])
    for _ in range(draw(st.integers(0, 30))):
        kind = draw(st.sampled_from(["flip", "insert", "delete", "dupline", "swap"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[i] = draw(st.integers(0, 255))
        elif kind == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=20))
        elif kind == "delete":
            del data[i:i + draw(st.integers(1, 200))]
        elif kind == "dupline":
            j = data.find(b"\n", i)
            k = data.rfind(b"\n", 0, i)
            if j > k >= 0:
                data[j:j] = data[k:j]
        elif kind == "swap":
            j = draw(st.integers(0, len(data) - 1))
            a, b = sorted((i, j))
            n = min(50, b - a)
            data[a:a + n], data[b:b + n] = data[b:b + n], data[a:a + n]
    if draw(st.booleans()):
        data = data[:draw(st.integers(0, len(data)))]
    return bytes(data), suffix


random_bytes = st.tuples(st.binary(max_size=4000), SUFFIXES)
random_text = st.tuples(st.text(alphabet=st.sampled_from(list("$*,.\\:0123456789ABCDEFGHRTSVZ-\r\n;")),
                                max_size=3000).map(lambda s: s.encode()), SUFFIXES)
# TAG-block lines around the compiled kernel's one-go TAG read (seatrial.ingest._nmea_fast):
# a "c:" value of 0 to 18 digits, dots and signs, real checksums (or a lower-case, a cut, a
# wrong one), "$" or "!", a sentence, any line end
def _xor(text: str) -> str:
    x = 0
    for ch in text.encode():
        x ^= ch
    return f"{x:02X}"


@st.composite
def _tag_line(draw) -> str:
    body = "c:" + draw(st.one_of(st.sampled_from(["1772445600", "1772445600123", "177244560012345",
                                                  "1772445600123456"]),
                                 st.text(alphabet="0123456789", min_size=1, max_size=17),
                                 st.text(alphabet="0123456789.-+", max_size=18)))
    cs = _xor(body)
    wrong = f"{int(cs, 16) ^ 1:02X}"
    cs = draw(st.sampled_from([cs, cs, wrong, wrong, cs.lower(), cs[:1], ""]))
    sentence = draw(st.sampled_from(["HEHDT,12.5,T", "HEROT,-3.0,A", "AGRSA,1.5,A,,V", "GPTXT,x", "HEHDT"]))
    lead = draw(st.sampled_from(["\\$", "\\$", "\\$", "\\$", "\\!", "\\ $", "$", "/$", "\\$$"]))
    return "\\" + body + "*" + cs + lead + sentence + "*" + _xor(sentence) + draw(st.sampled_from(["\r\n", "\n", "\r"]))


tag_text = st.tuples(st.lists(_tag_line(), min_size=8, max_size=40).map(lambda p: "".join(p).encode()),
                     st.sampled_from([".nmea"]))
