"""The compiled common path of the NMEA parser (``ingest.nmea``): the numba kernel
:func:`._nmea_fast.scan_into` over a whole text (a chunk of a streamed log), its outputs kept per
thread; the ISO stamps it locates are decoded here. Imported by ``ingest.nmea`` only when numba
loads (``nmea.COMPILED``); the same per-line arrays as the NumPy path (``nmea_common``)."""

from __future__ import annotations

import threading

import numpy as np

from seatrial.ingest import _nmea_fast as _fast
from seatrial.ingest.nmea_decode import (
    POW10_F,
    iso_seconds,
)
from seatrial.ingest.nmea_lines import Lines, SentenceTable

__all__ = ["common_lines_compiled"]

_DOLLAR, _BANG, _STAR, _COMMA, _BSLASH, _NL, _CR = 36, 33, 42, 44, 92, 10, 13


_WORKSPACE = threading.local()


def _workspace(cap: int, tb: SentenceTable) -> tuple[np.ndarray, ...]:
    """The kernel's output arrays for ``cap`` lines, kept between calls (one set per thread):
    a fresh 2 MB is paged in on its first write, which costs about as much as the scan itself.
    Only views of them live in a :class:`Lines`, and :func:`_finish` copies what it keeps."""
    ws = getattr(_WORKSPACE, "arrays", None)
    if ws is None or ws[0].size < cap:
        ws = _fast.workspace(cap + cap // 4, tb.num_slots, tb.let_slots)
        _WORKSPACE.arrays = ws
    return ws


def common_lines_compiled(data: bytes, tb: SentenceTable) -> tuple[Lines, np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`_common_lines` by the compiled one-pass kernel (:func:`._nmea_fast.common_scan`):
    the same arrays and odd lines; returns (lines, odd line indices, their starts, their ends).
    The ISO stamps it locates are decoded here."""
    n = len(data)
    buf = np.frombuffer(data, dtype=np.uint8)  # the kernel reads nothing past the end
    ws = _workspace(_fast.line_capacity(buf, n), tb)
    nl, nodd, niso = _fast.scan_into(buf, n, POW10_F, tb.kernel_codes, tb.kernel_num_j, tb.kernel_let_j, *ws)
    if nl < 0:
        raise AssertionError("the NMEA kernel's line count disagrees with the text's line ends")
    if nl == 0:
        return None
    chk, tcode, tag_row, iso_row, line_time, num, let, odd, odd_a, odd_b, iso, iso_a, iso_b = ws
    odd, odd_a, odd_b, iso, iso_a, iso_b = odd[:nodd], odd_a[:nodd], odd_b[:nodd], iso[:niso], iso_a[:niso], iso_b[:niso]
    out = Lines(nl, data[-1] not in (_NL, _CR), chk[:nl], tcode[:nl], tag_row[:nl], iso_row[:nl],
                 line_time[:nl], num[:, :nl].T, let[:, :nl].T)
    if iso.size:  # with the NumPy path's zeros after the end (the stamp decoder reads 40 bytes)
        out.line_time[iso] = iso_seconds(np.frombuffer(data + bytes(32), dtype=np.uint8), iso_a, iso_b)
    return out, odd, odd_a, odd_b

