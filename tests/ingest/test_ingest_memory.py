"""Memory bounded by design (issue #26 class 3): a raw file is read as a stream.

The probe: ``ingest_file`` read the whole file before it looked at its first 64 KiB, so a
2 GiB sparse file (rejected from its first bytes) peaked at 2.4-2.9 GB of RSS, and a log took
15-19 bytes of RSS per byte. Now the first bytes decide rejection without the rest being read,
a file beyond the size limit is rejected ``too_large`` before it is parsed, and NMEA is parsed
chunk by chunk (the chunked parse equals the whole one: tests/fuzz_targets.assert_same_paths).
The figures for large logs are bench/bench_memory.py's (make bench)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import cargo_vessel, nmea_lines, zigzag

from seatrial.common.errors import TrialDataError
from seatrial.ingest import ingest_file, source
from seatrial.ingest.nmea import parse_nmea, parse_nmea_chunks
from seatrial.ingest.source import DEFAULT_MAX_LOG_BYTES
from seatrial.vessel import TrialMeta

PEAK = """
import resource, sys
from pathlib import Path
sys.path.insert(0, {tests!r})
from helpers import cargo_vessel
from seatrial.common.errors import TrialDataError
from seatrial.ingest import ingest_file
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    ingest_file(Path({path!r}), cargo_vessel(), None, None, max_bytes={limit})
    print("ingested", end=" ")
except TrialDataError as exc:
    print(exc.reason, end=" ")
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1024)
"""


def _peak_mb(path, limit) -> tuple[str, float]:
    from pathlib import Path

    code = PEAK.format(tests=str(Path(__file__).resolve().parents[1]), path=str(path), limit=limit)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    reason, mb = done.stdout.split()
    return reason, float(mb)


def test_a_2_gib_sparse_file_is_rejected_from_its_first_bytes(tmp_path):
    """Target (issue #26): <= 500 MB peak; before: 2.4-2.9 GB. Measured here as the growth of
    the process's peak RSS over what the imports took; no limit, so the first bytes decide."""
    p = tmp_path / "sparse.nmea"
    with open(p, "wb") as fh:
        fh.truncate(2 << 30)
    reason, grew_mb = _peak_mb(p, None)
    assert reason == "binary_garbage"
    assert grew_mb < 64, f"peak RSS grew by {grew_mb:.0f} MB for a file rejected from its first 64 KiB"


def test_a_file_beyond_the_limit_is_too_large_and_not_parsed(tmp_path):
    tr = zigzag(duration_s=120.0, seed=3)
    p = tmp_path / "big.nmea"
    p.write_text("\n".join(nmea_lines(tr, "tag")) + "\n")
    with pytest.raises(TrialDataError, match=r"too large: [\d,]+ bytes \([\d.]+ MiB\), beyond the limit of 0.000954 MiB") as err:
        ingest_file(p, cargo_vessel(), TrialMeta(), max_bytes=1000)
    assert err.value.reason == "too_large" and err.value.field == "size"
    assert ingest_file(p, cargo_vessel(), TrialMeta(), max_bytes=None).frame.shape[0] == tr.t.size
    assert DEFAULT_MAX_LOG_BYTES == 256 << 20


@pytest.mark.parametrize("enc", ["utf-16-le", "utf-16-be", "utf-8-sig"])
def test_a_streamed_log_in_small_chunks_ingests_as_the_whole(tmp_path, monkeypatch, enc):
    """Chunks of 4 KiB (a UTF-16 file decoded piece by piece): the frame of a one-chunk read."""
    tr = zigzag(duration_s=120.0, seed=4)
    text = "\r\n".join(nmea_lines(tr, "iso")) + "\r\n"
    p = tmp_path / "z.log"
    p.write_bytes(text.encode(enc) if enc == "utf-8-sig" else b"\xff\xfe" * (enc == "utf-16-le")
                  + b"\xfe\xff" * (enc == "utf-16-be") + text.encode(enc))
    whole = ingest_file(p, cargo_vessel(), TrialMeta())
    monkeypatch.setattr(source, "CHUNK_BYTES", 4096)
    monkeypatch.setattr(source.LogSource.__init__, "__defaults__", (4096, None, None))  # chunk_bytes, data, name
    small = ingest_file(p, cargo_vessel(), TrialMeta())
    assert small.frame.equals(whole.frame) and small.warnings == whole.warnings
    assert small.lines_total == whole.lines_total == parse_nmea(text.encode()).lines_total


def test_chunks_end_after_line_ends_and_never_split_a_crlf():
    data = b"a\r\nbb\rccc\ndddd\r\n\r\neeeee"
    for size in range(1, len(data) + 2):
        chunks = source.split_at_line_ends(data, size)
        assert b"".join(chunks) == data and all(chunks)
        for c in chunks[:-1]:
            assert c[-1:] in (b"\n", b"\r")
        for a, b in zip(chunks, chunks[1:]):
            assert not (a.endswith(b"\r") and b.startswith(b"\n")), (size, chunks)
    assert parse_nmea_chunks([]).lines_total == 0


def test_the_limit_is_an_option_of_the_run(tmp_path):
    from helpers import small_archive
    from typer.testing import CliRunner

    from seatrial.cli import app

    small_archive(tmp_path / "a", n_vessels=1, seed=11, course_keeping=False)
    res = CliRunner().invoke(app, ["run", str(tmp_path / "a"), "--out", str(tmp_path / "o"), "--no-progress",
                                   "--executor", "serial", "--no-gaps", "--traces", "none", "--no-report",
                                   "--max-log-mb", "0.01", "-q", "--strict"])
    assert res.exit_code == 3, res.stdout  # both logs rejected
    res = CliRunner().invoke(app, ["query", "rejected_files", "--out", str(tmp_path / "o"), "--format", "csv"])
    assert res.stdout.count(",too_large,") == 2 and "beyond the limit of 0.01 MiB" in res.stdout
