"""NMEA 0183 parser: a compiled pass over the bytes, NumPy around it (no per-line Python loop).

This module holds the sentence tables (``SENTENCES``, ``_FIELDS``), the entry points
(:func:`parse_nmea` on bytes, :func:`parse_nmea_chunks` on a streamed log, :func:`general_parse`)
and what every path ends in (:func:`_finish`: the per-sentence arrays and their times). The
paths live beside it, one module each: ``nmea_compiled`` (the numba kernel), ``nmea_common``
(the NumPy common path, blocks), ``nmea_general`` (every line shape); ``nmea_lines`` has what
they return (``Lines``, the compact ``CompactLines`` of the used lines) and ``nmea_decode`` the
byte-level decoders. A streamed log is parsed chunk by chunk (line ends never split): each
chunk's lines are reduced to the used ones (about 70 bytes each) before the next is read, so
memory follows the used lines, not the text; the result equals :func:`parse_nmea` of the whole
text (tests/ingest/test_ingest_nmea_paths.py, the fuzz targets).

Line bounds come from the CR and LF positions (any mix of CRLF, CR and LF gives
the lines of the LF file). Two paths give the same per-line arrays (:class:`Lines`):

* the common path for lines with one ``$`` (or ``!``)
  and either no TAG block or the block ``\\c:<time>*hh\\`` right before the
  ``$`` (the fleet simulator's TAG, ISO and bare formats, and most loggers).
  By default the numba kernel :func:`._nmea_fast.common_scan` on the whole text
  (:func:`common_lines_compiled`): line by line, one pass finds the line end,
  the ``$`` and the commas, XORs both checksums as it goes, decodes the TAG time
  with the same reads and writes the type and the used fields into a per-thread
  workspace (:func:`_workspace`); compiled at the import of this module. Without
  numba (or with ``SEATRIAL_NMEA_NUMPY=1``, or ``parse_nmea(data, compiled=False)``)
  the NumPy version (:func:`_common_lines`) on blocks of about 256 KiB cut after a
  line end (a block's temporaries stay in the CPU cache):
  one pass over the bytes finds the line ends, the ``$`` and the commas; the
  ``*`` and the TAG delimiters are at fixed offsets from them, so nothing is
  searched per line; both checksums of every line come from one
  ``np.bitwise_xor.reduceat``; identical consecutive TAG stamps are decoded once;
* the general path (:func:`general_lines`, the parser before issue #14) for the
  other lines, on a buffer of those lines alone: the ``$``/``!``, ``*``, ``,``
  and ``\\`` of every line found with ``np.searchsorted``; checksums as XORs
  of a running XOR over 64-bit words.

:func:`general_parse` runs the general path on every line; tests/ingest/test_ingest_nmea_paths.py
and the fuzz targets check that the compiled, the NumPy and the general path give
the same result. Numbers are decoded exactly as ``float(text)`` (NumPy: 64 bits
at a time, SWAR, :func:`parse_decimal`; the kernel: digit by digit, the integer
mantissa over an exact power of ten); ISO stamps are checked and decoded byte by
byte (never through numpy's string conversion). A 28,800-line 15-minute 10 Hz
trial parses in about 4 ms (NumPy path: 16 ms), and ``ingest_file`` runs about
12x pynmea2 on it, same process (bench/bench_ingest.py).

Time per line, in order of precedence (docs/conventions.md §3):

* an NMEA 4 TAG block ``\\c:<unix time, s or ms>*hh\\`` (its checksum covers the
  text between the leading ``\\`` and ``*``);
* a leading ISO-8601 timestamp ``2026-03-02T10:00:00.100Z $HEHDT,...``;
* for bare sentences, the RMC/ZDA fixes: every heading sample between two fixes
  is spread evenly over the interval (see :func:`_fix_times`).

Sentences used (any talker id): HDT, THS (true heading [deg]), ROT (rate of
turn [deg/min], negative = bow to port), RSA (rudder [deg]; starboard sensor,
port sensor when the starboard field is empty; status ``A`` = valid), VTG and
RMC (SOG [kn], COG [deg]), VHW (STW [kn]), GGA and RMC (position [deg]), ZDA, the
autopilot's set heading from HTD, HTC (heading-to-steer under heading control) or HSC,
MWV and MWD (relative and true wind: seatrial.ingest.wind).
Other sentence types are counted and skipped; lines failing a checksum are
dropped and counted.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from seatrial.ingest import wind
from seatrial.ingest.nmea_common import block_lines, line_blocks
from seatrial.ingest.nmea_decode import (
    POW10_F,
    days_from_civil,
    ddmm_to_deg,
    hms_to_s,
)
from seatrial.ingest.nmea_general import general_lines, with_general
from seatrial.ingest.nmea_lines import CompactLines, Lines, SentenceTable
from seatrial.physics.units import KM_PER_NMI

__all__ = ["COMPILED", "COMPILED_ERROR", "NmeaParse", "SENTENCES", "general_parse", "nmea_checksum", "parse_nmea",
           "parse_nmea_chunks"]

def _code(name: bytes) -> int:
    return (name[0] << 16) | (name[1] << 8) | name[2]


SENTENCES = ("HDT", "THS", "ROT", "RSA", "VTG", "RMC", "VHW", "GGA", "ZDA", "HTD", "HTC", "HSC",
             "MWV", "MWD")
_CODES = {s: _code(s.encode()) for s in SENTENCES}
# the fields read of each sentence (1-based after the address): (numbers, letters)
_FIELDS = {"HDT": ((1,), ()), "THS": ((1,), (2,)), "ROT": ((1,), (2,)), "RSA": ((1, 3), (2, 4)),
           "VTG": ((1, 5, 7), ()), "VHW": ((5, 7), ()), "RMC": ((1, 3, 5, 7, 8, 9), (2, 4, 6)),
           "GGA": ((2, 4, 6), (3, 5)), "ZDA": ((1, 2, 3, 4), ()),
           # heading/track control (IEC 61162-1): field 1 override (A in use), 4 steering mode,
           # 10 commanded heading-to-steer [deg]; HSC field 1 commanded heading, true [deg]
           "HTD": ((10,), (1, 4)), "HTC": ((10,), (1, 4)), "HSC": ((1,), ()),
           "MWV": ((1, 3), (2, 4, 5)), "MWD": ((1, 3, 5, 7), ())}  # wind: seatrial.ingest.wind


_TYPE_INDEX = {s: k for k, s in enumerate(SENTENCES)}
# the column of each field in the per-line arrays of Lines (numbers and letters apart)
_NUM_SLOT = {(s, j): k for s, (nums, _) in _FIELDS.items() for k, j in enumerate(nums)}
_LET_SLOT = {(s, j): k for s, (_, lets) in _FIELDS.items() for k, j in enumerate(lets)}
_NUM_SLOTS = max(len(nums) for nums, _ in _FIELDS.values())
_LET_SLOTS = max(len(lets) for _, lets in _FIELDS.values())


@dataclass
class NmeaParse:
    """Result of :func:`parse_nmea`.

    ``sentences[TYPE]`` maps field names to arrays, one entry per valid line of
    that type: always ``line`` (0-based index among non-empty lines) and
    ``time_s`` (UTC seconds since 1970, NaN until times are assigned), plus:

    * HDT/THS: ``heading_deg`` [deg]
    * ROT: ``rot_deg_min`` [deg/min] (NaN unless status A)
    * RSA: ``rudder_stbd_deg``, ``rudder_port_deg`` [deg] (NaN unless status A),
      ``rudder_deg`` (starboard, else port)
    * VTG: ``cog_deg`` [deg], ``sog_kn`` [kn]
    * VHW: ``stw_kn`` [kn]
    * RMC: ``fix_s`` [s since 1970], ``lat_deg``, ``lon_deg``, ``sog_kn``, ``cog_deg`` (NaN unless status A)
    * GGA: ``lat_deg``, ``lon_deg`` (NaN when fix quality is 0)
    * ZDA: ``fix_s`` [s since 1970]
    * HTD/HTC: ``set_heading_deg`` [deg], the heading to steer (NaN unless the steering mode is
      S, H or T, heading control, with no override in use); HSC: ``set_heading_deg`` (true)
    * MWV: ``angle_deg`` [deg], ``speed_mps`` [m/s] (NaN unless status A), ``relative``, ``true``
      (the reference R / T); MWD: ``dir_true_deg`` [deg], ``speed_mps`` [m/s] (seatrial.ingest.wind)
    """

    lines_total: int
    lines_bad: int  # checksum failures (sentence or TAG block) and malformed lines
    lines_other: int  # valid lines of other sentence types (skipped)
    truncated_last: bool  # the last line had no newline and was dropped as incomplete
    time_source: str | None  # "tag" | "iso" | "rmc" | None
    sentences: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    lines_general: int = 0  # lines parsed by the general path (not of a common shape)



# ----------------------------------------------------------------------------- the parser

def parse_nmea(data: bytes, compiled: bool | None = None) -> NmeaParse:
    """Parse the bytes of an NMEA 0183 log (see the module docstring).

    Returns an :class:`NmeaParse` with per-sentence arrays and line counts; the
    ``time_s`` of every sentence is set from TAG blocks, ISO prefixes or the
    RMC/ZDA fixes (``time_source`` says which; None when there is none).

    Lines of the common shapes (``nmea_common._common_lines``) take the direct path;
    the other lines (a TAG block with more than ``c:``, an ``!`` sentence, a stray
    ``$`` or ``*``, a tab, a cut line) are parsed by ``nmea_general.general_lines`` on a
    buffer of those lines alone. Both give the same per-line arrays (tests/ingest/test_ingest_nmea.py
    checks the two on every test input).

    ``compiled``: the common path by the numba kernel (``nmea_compiled``, True) or by NumPy
    (False); None (default): the kernel when numba could be imported.
    """
    lines = _lines_of(data, _use_compiled(compiled))
    res = _finish(lines.compact())
    res.lines_general = lines.lines_general
    return res


def parse_nmea_chunks(chunks: Iterable[bytes], compiled: bool | None = None) -> NmeaParse:
    """:func:`parse_nmea` of the concatenation of ``chunks``, each cut right after a line end
    (CR or LF, a CRLF never split), parsed one by one: a chunk's per-line arrays are reduced
    to its used lines (``Lines.compact``) before the next chunk is parsed, so the memory held
    is about 70 bytes per used line, whatever the length of the text. The same result as
    :func:`parse_nmea` of the whole text (the lines are independent of each other)."""
    compiled = _use_compiled(compiled)
    parts: list[CompactLines] = []
    first = 0
    general = 0
    for chunk in chunks:
        lines = _lines_of(chunk, compiled)
        parts.append(lines.compact(first))
        first += lines.nlines
        general += lines.lines_general
    if not parts:
        return parse_nmea(b"", compiled)
    res = _finish(CompactLines.concat(parts))
    res.lines_general = general
    return res


def _use_compiled(compiled: bool | None) -> bool:
    if compiled is None:
        return COMPILED
    if compiled and not COMPILED:
        raise RuntimeError(f"the compiled NMEA parser is not available: {COMPILED_ERROR}")
    return compiled


def _lines_of(data: bytes, compiled: bool) -> Lines:
    """The per-line arrays of ``data`` by the compiled or the NumPy common path (with the
    general path for the other lines); the general path for all of them when more than half
    are of other shapes (or there is no line)."""
    if compiled:
        fast = common_lines_compiled(data, _TABLE)
        if fast is not None:
            lines = with_general(data, *fast, _TABLE)
            if lines is not None:
                return lines
        # more than half of the lines of other shapes (or no line): the NumPy blocks
    blocks = [block_lines(data[a:b], _TABLE) for a, b in line_blocks(data)]
    if not blocks:
        lines = general_lines(data, _TABLE)
        lines.lines_general = lines.nlines
        return lines
    return blocks[0] if len(blocks) == 1 else Lines.concat(blocks)


def general_parse(data: bytes) -> NmeaParse:
    """:func:`parse_nmea` by the general path alone (every line searched; the reference the
    common path is tested against)."""
    lines = general_lines(data, _TABLE)
    res = _finish(lines.compact())
    res.lines_general = lines.nlines
    return res


def _finish(lines: CompactLines) -> NmeaParse:
    """The :class:`NmeaParse` of the used lines of a text (every path ends here)."""
    nlines = lines.nlines
    truncated_last = bool(lines.unterminated_last and nlines and lines.last_bad)
    lines_bad = lines.n_bad - int(truncated_last)
    order = np.argsort(lines.tcode, kind="stable")
    bounds = np.searchsorted(lines.tcode[order], np.arange(0, len(SENTENCES) + 1))
    # type -> its rows of ``lines`` (in line order); lines.line[rows] are their line numbers
    type_rows = {name: order[bounds[k]:bounds[k + 1]] for k, name in enumerate(SENTENCES)}

    # a 1-D gather per field (2-D fancy indexing is slower); contiguous rows from the kernel
    num_cols = lines.num.T
    let_cols = lines.let.T
    sentences: dict[str, dict[str, np.ndarray]] = {}
    for name in _CODES:
        rows = type_rows[name]
        if not rows.size and name in _EMPTY_FIELDS:  # a type not logged: its empty arrays
            sentences[name] = {k: v.copy() for k, v in _EMPTY_FIELDS[name].items()}
            continue

        def num(j, name=name, rows=rows):
            return num_cols[_NUM_SLOT[(name, j)]].take(rows)

        def letter(j, name=name, rows=rows):
            return let_cols[_LET_SLOT[(name, j)]].take(rows)

        d: dict[str, np.ndarray] = {"line": lines.line.take(rows), "time_s": lines.line_time.take(rows)}
        d.update(_decode(name, num, letter))
        sentences[name] = d

    _remember_empty(sentences)
    result = NmeaParse(lines_total=nlines, lines_bad=lines_bad, lines_other=lines.n_other,
                       truncated_last=truncated_last, time_source=None, sentences=sentences)
    _assign_times(result, lines, type_rows, "tag" if lines.n_tag >= lines.n_iso else "iso")
    return result


_Field = Callable[[int], np.ndarray]  # field j of a sentence type's lines (its numbers or its letters)


def _decode(name: str, num: _Field, letter: _Field) -> dict[str, np.ndarray]:
    """The canonical arrays of the sentence type ``name`` from its fields ``num(j)`` (numbers)
    and ``letter(j)`` (the first byte of a letter field): one decoder per type."""
    if name in ("HDT", "THS"):
        return _decode_heading(name, num, letter)
    if name == "ROT":
        return {"rot_deg_min": np.where(letter(2) == ord("A"), num(1), np.nan)}
    if name == "RSA":
        return _decode_rsa(num, letter)
    if name == "VTG":
        sog, kmh = num(5), num(7)
        return {"cog_deg": num(1), "sog_kn": np.where(np.isfinite(sog), sog, kmh / KM_PER_NMI)}
    if name == "VHW":
        stw, kmh = num(5), num(7)
        return {"stw_kn": np.where(np.isfinite(stw), stw, kmh / KM_PER_NMI)}
    if name == "RMC":
        return _decode_rmc(num, letter)
    if name == "GGA":
        return _decode_gga(num, letter)
    if name in ("HTD", "HTC"):
        return _decode_htd(num, letter)
    if name == "HSC":
        return {"set_heading_deg": num(1)}
    if name == "ZDA":
        return _decode_zda(num)
    if name == "MWV":
        return wind.decode_mwv(num(1), letter(2), num(3), letter(4), letter(5))
    if name == "MWD":
        return wind.decode_mwd(num(1), num(3), num(5), num(7))
    return {}


def _decode_heading(name: str, num: _Field, letter: _Field) -> dict[str, np.ndarray]:
    """HDT, THS: the true heading (THS mode V = not valid: NaN)."""
    heading = num(1)
    if name == "THS":  # mode V = not valid
        heading = np.where(letter(2) == ord("V"), np.nan, heading)
    return {"heading_deg": heading}


def _decode_rsa(num: _Field, letter: _Field) -> dict[str, np.ndarray]:
    """RSA: the starboard and port rudder angles (status A), the rudder angle the starboard one
    where valid, else the port one."""
    stbd = np.where(letter(2) == ord("A"), num(1), np.nan)
    port = np.where(letter(4) == ord("A"), num(3), np.nan)
    return {"rudder_stbd_deg": stbd, "rudder_port_deg": port,
            "rudder_deg": np.where(np.isfinite(stbd), stbd, port)}


def _decode_rmc(num: _Field, letter: _Field) -> dict[str, np.ndarray]:
    """RMC: the fix time from its date and time of day, and (status A) position, SOG and COG."""
    valid = letter(2) == ord("A")
    tod = hms_to_s(num(1))
    date = num(9)
    dd = np.floor(date / 10000.0)
    mo = np.floor(date / 100.0) % 100
    yy = date % 100
    year = np.where(yy < 80, 2000 + yy, 1900 + yy)
    date_ok = np.isfinite(date) & (dd >= 1) & (dd <= 31) & (mo >= 1) & (mo <= 12)
    days = days_from_civil(np.where(date_ok, year, 1970).astype(np.int64),
                            np.where(date_ok, mo, 1).astype(np.int64),
                            np.where(date_ok, dd, 1).astype(np.int64))
    return {"fix_s": np.where(date_ok, days * 86400.0 + tod, np.nan),
            "lat_deg": np.where(valid, ddmm_to_deg(num(3), letter(4), ord("S")), np.nan),
            "lon_deg": np.where(valid, ddmm_to_deg(num(5), letter(6), ord("W")), np.nan),
            "sog_kn": np.where(valid, num(7), np.nan),
            "cog_deg": np.where(valid, num(8), np.nan)}


def _decode_gga(num: _Field, letter: _Field) -> dict[str, np.ndarray]:
    """GGA: the position where the fix quality is above 0."""
    quality = num(6)
    valid = np.isfinite(quality) & (quality > 0)
    return {"lat_deg": np.where(valid, ddmm_to_deg(num(2), letter(3), ord("S")), np.nan),
            "lon_deg": np.where(valid, ddmm_to_deg(num(4), letter(5), ord("W")), np.nan)}


def _decode_htd(num: _Field, letter: _Field) -> dict[str, np.ndarray]:
    """HTD, HTC: the commanded heading, where the steering mode holds a heading (S, H, T) and
    the override is not active."""
    mode = letter(4)
    control = (mode == ord("S")) | (mode == ord("H")) | (mode == ord("T"))
    return {"set_heading_deg": np.where(control & (letter(1) != ord("A")), num(10), np.nan)}


def _decode_zda(num: _Field) -> dict[str, np.ndarray]:
    """ZDA: the fix time from its time of day and its day, month and year."""
    tod = hms_to_s(num(1))
    dd, mo, yyyy = num(2), num(3), num(4)
    date_ok = np.isfinite(dd) & np.isfinite(mo) & np.isfinite(yyyy) & (mo >= 1) & (mo <= 12)
    days = days_from_civil(np.where(date_ok, yyyy, 1970).astype(np.int64),
                            np.where(date_ok, mo, 1).astype(np.int64),
                            np.where(date_ok, dd, 1).astype(np.int64))
    return {"fix_s": np.where(date_ok, days * 86400.0 + tod, np.nan)}


def _remember_empty(sentences: dict[str, dict[str, np.ndarray]]) -> None:
    """Keep the arrays of each type with no line, the first time one is seen (:data:`_EMPTY_FIELDS`)."""
    for name, d in sentences.items():
        if not d["line"].size and name not in _EMPTY_FIELDS:
            _EMPTY_FIELDS[name] = {k: v.copy() for k, v in d.items()}


# the arrays of a sentence type with no line (the same keys and dtypes as computed), filled
# by the first parse without that type: some 20 NumPy calls on empty arrays saved per type
_EMPTY_FIELDS: dict[str, dict[str, np.ndarray]] = {}


def _assign_times(res: NmeaParse, lines: CompactLines, type_rows: dict[str, np.ndarray], stamp_kind: str) -> None:
    """Fill ``time_s`` of every sentence from TAG/ISO stamps, else from RMC/ZDA fixes. Only
    used lines stamp (a stamp of a line of another type times nothing), so the used lines in
    line order are all it needs."""
    line_time = lines.line_time
    stamped = np.isfinite(line_time)
    if stamped.any():
        # unstamped lines take the previous line's stamp
        res.time_source = stamp_kind
        idx = np.where(stamped, np.arange(line_time.size), -1)
        np.maximum.accumulate(idx, out=idx)
        filled = np.where(idx >= 0, line_time[np.maximum(idx, 0)], np.nan)
        for name, d in res.sentences.items():
            d["time_s"] = filled[type_rows[name]]
        return
    times = _fix_times(res, lines, type_rows)
    if times is not None:
        res.time_source = "rmc"
        for name, d in res.sentences.items():
            d["time_s"] = times[type_rows[name]]


def _fix_times(res: NmeaParse, lines: CompactLines, type_rows: dict[str, np.ndarray]) -> np.ndarray | None:
    """Times of the used lines (``lines``, in line order) of a bare log from its RMC/ZDA fixes
    (None when fewer than 2 fixes).

    The heading samples (HDT/THS lines) between two fixes are spread evenly
    over the interval between the fixes: a fix line sits at the index of the
    next heading sample, and the sample time is interpolated linearly in the
    sample index (extrapolated with the nearest interval's rate outside).
    Every other line takes the time of the heading sample it follows (of the
    next one when a fix came in between, as VTG right after RMC). Without a heading line the
    lines themselves are spread (their line numbers, every non-empty line counted).
    """
    m = lines.line.size
    fix_rows, fix_t = [], []
    for name in ("RMC", "ZDA"):
        d = res.sentences.get(name)
        if d is not None and d["line"].size:
            good = np.isfinite(d["fix_s"])
            fix_rows.append(type_rows[name][good])
            fix_t.append(d["fix_s"][good])
    if not fix_rows:
        return None
    fl = np.concatenate(fix_rows)
    ft = np.concatenate(fix_t)
    order = np.argsort(fl, kind="stable")
    fl, ft = fl[order], ft[order]
    # one fix per instant (RMC and ZDA of the same second)
    _, first = np.unique(ft, return_index=True)
    first.sort()
    fl, ft = fl[first], ft[first]
    if fl.size < 2:
        return None
    is_head = np.zeros(m, dtype=bool)
    for name in ("HDT", "THS"):
        if name in res.sentences:
            is_head[type_rows[name]] = True
    if is_head.any():
        before = np.cumsum(is_head) - is_head  # heading lines strictly before each line
        # A line belongs to the sample of the last heading line before it, unless a fix
        # came in between: then it belongs with the fix to the next sample.
        is_fix = np.zeros(m, dtype=bool)
        is_fix[fl] = True
        anchor = np.where(is_head | is_fix, np.arange(m), -1)
        np.maximum.accumulate(anchor, out=anchor)
        after_fix = (anchor >= 0) & is_fix[np.maximum(anchor, 0)]
        sample_pos = np.where(is_head | after_fix, before, before - 1).astype(np.float64)
        fix_pos = before[fl].astype(np.float64)
    else:  # no heading: every non-empty line is a sample, at its line number
        sample_pos = lines.line.astype(np.float64)
        fix_pos = sample_pos[fl]
    keep = np.concatenate(([True], np.diff(fix_pos) > 0))
    fix_pos, ft = fix_pos[keep], ft[keep]
    if fix_pos.size < 2:
        return None
    t = np.interp(sample_pos, fix_pos, ft)
    lo = sample_pos < fix_pos[0]
    hi = sample_pos > fix_pos[-1]
    r0 = (ft[1] - ft[0]) / (fix_pos[1] - fix_pos[0])
    r1 = (ft[-1] - ft[-2]) / (fix_pos[-1] - fix_pos[-2])
    t[lo] = ft[0] + (sample_pos[lo] - fix_pos[0]) * r0
    t[hi] = ft[-1] + (sample_pos[hi] - fix_pos[-1]) * r1
    return t


def nmea_checksum(body: str) -> str:
    """Two-hex-digit XOR checksum of ``body`` (the text between ``$``/``\\`` and ``*``)."""
    x = 0
    for ch in body.encode("ascii"):
        x ^= ch
    return f"{x:02X}"


# the tables of the compiled kernel: the codes of SENTENCES, the field read into each column
_KERNEL_CODES = np.array([_CODES[name] for name in SENTENCES], dtype=np.int64)
_KERNEL_NUM_J = np.zeros((len(SENTENCES), _NUM_SLOTS), dtype=np.int64)
_KERNEL_LET_J = np.zeros((len(SENTENCES), _LET_SLOTS), dtype=np.int64)
for (_name, _j), _slot in _NUM_SLOT.items():
    _KERNEL_NUM_J[_TYPE_INDEX[_name], _slot] = _j
for (_name, _j), _slot in _LET_SLOT.items():
    _KERNEL_LET_J[_TYPE_INDEX[_name], _slot] = _j

# what the paths read of the tables above (nmea_lines.SentenceTable)
_TABLE = SentenceTable(codes=_CODES, fields=_FIELDS, type_index=_TYPE_INDEX, num_slot=_NUM_SLOT,
                       let_slot=_LET_SLOT, num_slots=_NUM_SLOTS, let_slots=_LET_SLOTS, kernel_codes=_KERNEL_CODES,
                       kernel_num_j=_KERNEL_NUM_J, kernel_let_j=_KERNEL_LET_J)

# The compiled common path: numba compiles (or loads from its cache) the kernel here, once per
# process (the executor's workers import the stages at start), so no trial pays for it. Without
# numba, or with SEATRIAL_NMEA_NUMPY=1, the NumPy common path runs (the same results).
COMPILED_ERROR: str | None = None
if os.environ.get("SEATRIAL_NMEA_NUMPY", "") not in ("", "0"):
    COMPILED_ERROR = "SEATRIAL_NMEA_NUMPY is set"
else:
    try:
        from seatrial.ingest import _nmea_fast as _fast
        from seatrial.ingest.nmea_compiled import common_lines_compiled

        _fast.warm_up(POW10_F, _KERNEL_CODES, _KERNEL_NUM_J, _KERNEL_LET_J)
        common_lines_compiled(_fast.WARM_UP_TEXT, _TABLE)  # the first calls from Python (13 ms) here too
    except Exception as exc:  # no numba, or it cannot compile here: the NumPy path
        COMPILED_ERROR = f"{type(exc).__name__}: {exc}"
COMPILED = COMPILED_ERROR is None
