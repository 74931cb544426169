"""Byte-level decoders of the NMEA parser (seatrial.ingest.nmea), on the file as a uint8 array.

Vectorised over lines: the position of the next / previous delimiter, a byte or two hex digits at
given offsets, decimal fields as float64 (eight digits per 64-bit word, SWAR), NMEA times and dates,
ISO 8601 stamps, the XOR checksum of any byte range by prefix XOR. Pure functions of (buffer,
offsets); the parser (nmea.py) decides which offsets to decode. Split from nmea.py, unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LOW_BYTES", "POW10_F", "PrefixXor", "byte_at", "days_from_civil", "ddmm_to_deg", "hex2", "hms_to_s",
           "iso_seconds", "next_pos", "parse_decimal", "parse_decimal_matrix", "prev_pos", "words_at"]

_HEX = np.full(256, -1, dtype=np.int16)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    _HEX[_c] = _i
for _i, _c in enumerate(b"abcdef"):
    _HEX[_c] = 10 + _i


def next_pos(pos: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Position of the first element of sorted ``pos`` that is >= ``at`` (or a huge value)."""
    k = np.searchsorted(pos, at, side="left")
    out = np.full(at.shape, np.iinfo(np.int64).max, dtype=np.int64)
    ok = k < pos.size
    out[ok] = pos[k[ok]]
    return out


def prev_pos(pos: np.ndarray, before: np.ndarray) -> np.ndarray:
    """Position of the last element of sorted ``pos`` that is < ``before`` (or -1)."""
    k = np.searchsorted(pos, before, side="left") - 1
    out = np.full(before.shape, -1, dtype=np.int64)
    ok = k >= 0
    out[ok] = pos[k[ok]]
    return out


def byte_at(buf: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``buf[idx]`` with indices clipped to the buffer (the parser's buffer ends in zero padding)."""
    return np.take(buf, idx, mode="clip")


def hex2(buf: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Value of the two hex digits at ``at``, ``at+1`` (-1 when not hex)."""
    hi = _HEX[byte_at(buf, at)]
    lo = _HEX[byte_at(buf, at + 1)]
    return np.where((hi >= 0) & (lo >= 0), hi * 16 + lo, -1)


def _right_aligned(buf: np.ndarray, b: np.ndarray, width: int) -> np.ndarray:
    """Rows ``buf[b - width : b]`` (zeros before the buffer start), as a new uint8 matrix."""
    windows = np.lib.stride_tricks.sliding_window_view(buf, width)
    start = b - width
    early = start < 0
    m = windows[np.maximum(start, 0)]  # one row gather, no per-byte index
    if early.any():
        head = np.concatenate((np.zeros(width, dtype=np.uint8), buf[: 2 * width]))
        m[early] = np.lib.stride_tricks.sliding_window_view(head, width)[start[early] + width]
    return m


def _u64(x: int) -> np.uint64:
    return np.uint64(x & 0xFFFFFFFFFFFFFFFF)


def _bytes8(x: int) -> np.uint64:
    return _u64(x * 0x0101010101010101)


LOW_BYTES = np.array([(1 << (8 * c)) - 1 for c in range(9)], dtype=np.uint64)  # the c lowest bytes
POW10_F = 10.0 ** np.arange(25)
_CHUNK = 8192  # rows per block of the word decoder
_B7F, _B80, _B30, _B76 = _bytes8(0x7F), _bytes8(0x80), _bytes8(0x30), _bytes8(0x76)
_B1E, _B1D, _B1B = _bytes8(0x1E), _bytes8(0x1D), _bytes8(0x1B)  # '.', '-', '+' after ^ '0'
_SWAR = ((_bytes8(0x0F), np.uint64(2561), np.uint64(8)),
         (_u64(0x00FF00FF00FF00FF), np.uint64(6553601), np.uint64(16)),
         (_u64(0x0000FFFF0000FFFF), np.uint64(42949672960001), np.uint64(32)))


def words_at(buf: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Little-endian uint64 words of ``buf[pos : pos + 8]`` (one unaligned 8-byte read per position)."""
    view = np.ndarray((buf.size - 7,), dtype="<u8", buffer=buf, strides=(1,))
    return view[pos]


def _zero_bytes(x: np.ndarray) -> np.ndarray:
    """0x80 in every byte of ``x`` that is zero, 0 elsewhere (exact: no carries between bytes)."""
    return ~(((x & _B7F) + _B7F) | x) & _B80


def _byte_col(bit: np.ndarray) -> np.ndarray:
    """Byte index (0..7) of the lowest flagged byte of a 0x80-per-byte mask (8 when none)."""
    return (np.bitwise_count((bit - np.uint64(1)) & ~bit).astype(np.int64) - 7) // 8 + (bit == 0)


def _eight_digits(words: np.ndarray) -> np.ndarray:
    """Value of the 8 digit bytes (0..9) of each little-endian uint64 word, first byte most significant.

    The SWAR reduction of Lemire's ``parse_eight_digits_unrolled``: neighbouring
    digits, then pairs, then quads are combined by one multiply-shift each.
    """
    for mask, mul, shift in _SWAR:
        words = ((words & mask) * mul) >> shift
    return (words & np.uint64(0xFFFFFFFF)).astype(np.int64)


_KEEP = np.array([~((1 << (8 * (8 - c))) - 1) & 0xFFFFFFFFFFFFFFFF for c in range(9)], dtype=np.uint64)
_KEEP[0] = 0  # the c highest bytes of a word (the last c characters of a text ending at the word's end)
_LEFT = np.array([(1 << (8 * c)) - 1 for c in range(8)] + [0], dtype=np.uint64)  # bytes left of column c
_NFRAC = np.array([7 - c for c in range(8)] + [0], dtype=np.int64)  # digits right of column c
_DOT = np.array([1] * 8 + [0], dtype=np.int64)  # a dot at column c (8: no dot)


def _word_digits(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid, digit value, dot column 0..7 or 8) of words whose bytes are ``text ^ '0'``.

    Valid: every byte a digit (0..9) but at most one dot (0x1E). The value is that of
    the digits with the dot taken out (the bytes left of the dot move one byte up: a
    leading zero), by :func:`_eight_digits`.
    """
    dot = (((v & _B7F) + _B76) | v) & _B80  # 0x80 in the bytes >= 10: valid when only a dot
    ff = (dot >> np.uint64(7)) * np.uint64(0xFF)  # 0xFF in those bytes
    digits = v ^ (ff & _B1E)  # a dot byte to 0, any other of those bytes to non-zero
    valid = ((digits & ff) == 0) & (np.bitwise_count(dot) <= 1)
    col = np.bitwise_count((dot - np.uint64(1)) & ~dot) >> 3  # 8 when there is no dot
    left = _LEFT[col]
    return valid, _eight_digits(((digits & left) << np.uint64(8)) | (digits & ~left)), col


def parse_decimal(buf: np.ndarray, a: np.ndarray, b: np.ndarray, max_width: int = 17) -> np.ndarray:
    """Decode the decimal numbers ``buf[a:b]`` (vectorised), NaN when empty or not a number.

    Accepts an optional sign, up to 15 digits and at most one dot (the NMEA
    number syntax); the value equals ``float(text)`` bit for bit. Numbers of up
    to 16 characters after the sign (headings, rates, rudder angles, speeds,
    positions, TAG times: every NMEA field) are decoded 64 bits at a time
    (SWAR): a leading sign moves the start by one; each number is one or two
    unaligned little-endian reads ending at ``b``; ``x ^ '0'`` turns digit
    bytes into 0..9 (the bytes before the number masked to 0, a leading zero);
    byte masks flag the other bytes and the dot (:func:`_word_digits`); the
    digits left of the dot move one byte up (the dot's column taken out) and
    :func:`_eight_digits` gives the integer mantissa, divided by a power of ten
    (exact below 2**53, so correctly rounded as ``float(text)``). Longer numbers
    take :func:`parse_decimal_matrix`.
    """
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    n = a.size
    if n == 0:
        return np.full(0, np.nan)
    src = np.ascontiguousarray(buf, dtype=np.uint8)
    if src.size < 16 or int(b.min()) < 16:  # numbers near the buffer start: a copy with zeros in front
        src = np.concatenate((np.zeros(16, dtype=np.uint8), src, np.zeros(8, dtype=np.uint8)))
        a, b = a + 16, b + 16
    first = src[np.clip(a, 0, src.size - 1)]
    signed = ((first == 45) | (first == 43)) & (b > a)
    a1 = a + signed
    length = b - a1
    out = np.full(n, np.nan)
    long = length > 16
    if long.any():
        out[long] = parse_decimal_matrix(src, a[long], b[long], max_width)
    short = length <= 8
    for rows, wide in ((np.flatnonzero(short & (length > 0)), False),
                       (np.flatnonzero(~short & ~long), True)):
        if not rows.size:
            continue
        for k in range(0, rows.size, _CHUNK):  # blocks whose temporaries stay in the CPU cache
            r = rows[k:k + _CHUNK]
            ln, bb = length[r], b[r]
            lo = (words_at(src, bb - 8) ^ _B30) & _KEEP[np.minimum(ln, 8)]
            ok, mant, col = _word_digits(lo)
            nfrac = _NFRAC[col]
            if wide:
                hi = (words_at(src, bb - 16) ^ _B30) & _KEEP[ln - 8]
                ok_hi, mant_hi, col_hi = _word_digits(hi)
                ok &= ok_hi & ((col == 8) | (col_hi == 8))
                mant = mant_hi * 10 ** (8 - _DOT[col]) + mant
                nfrac = nfrac + np.where(col_hi < 8, _NFRAC[col_hi] + 8 - _DOT[col], 0)
                ok &= ln - _DOT[col] - _DOT[col_hi] <= 15
            ok &= ln > _DOT[col]  # a digit at least
            val = mant.astype(np.float64) / POW10_F[nfrac]
            val[~ok] = np.nan
            out[r] = val
    return np.where(first == 45, -out, out)


def parse_decimal_matrix(buf: np.ndarray, a: np.ndarray, b: np.ndarray, max_width: int = 17) -> np.ndarray:
    """:func:`parse_decimal` for numbers longer than 8 characters (TAG times, positions).

    The numbers are right-aligned in a byte matrix, so every
    column has one power of ten and the integer mantissa is one matrix-vector
    product (exact: every partial sum is an integer below 2**53); the value is
    the mantissa divided by a power of ten, which equals ``float(text)`` bit for bit.
    """
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    length = b - a
    n = a.size
    if n == 0:
        return np.full(0, np.nan)
    width = int(min(max(int(length.max()), 1), max_width))
    m = _right_aligned(buf, b, width)
    cols = np.arange(width, dtype=np.int16)
    lead = (width - length).astype(np.int16)  # first column of each number
    inside = cols[None, :] >= lead[:, None]
    m *= inside
    d = m - np.uint8(48)  # wraps below '0'
    isdig = d < 10
    isdot = m == 46
    digits = (d * isdig).astype(np.float64)
    pow10 = 10.0 ** (width - 1 - np.arange(width))
    if width <= 15 and (isdig == inside).all():  # fast path: unsigned integers only (TAG times)
        out = digits @ pow10
        out[length <= 0] = np.nan
        return out
    ndots = np.count_nonzero(isdot, axis=1)
    dotcol = np.where(ndots > 0, isdot.argmax(axis=1), -1)
    full = digits @ pow10
    mant = full
    has_dot = np.flatnonzero(ndots > 0)
    if has_dot.size:  # digits left of the dot carry one power of ten less
        left = cols[None, :] < dotcol[has_dot, None]
        left_part = (digits[has_dot] * left) @ pow10
        mant = full.copy()
        mant[has_dot] = (full[has_dot] - left_part) + left_part / 10.0
    nfrac = np.where(ndots > 0, width - 1 - dotcol, 0)
    rows = np.arange(n)
    lead_c = np.clip(lead, 0, width - 1)
    first = m[rows, lead_c]
    signed = (first == 45) | (first == 43)
    other = inside & ~(isdig | isdot)
    other[rows, lead_c] &= ~signed
    ndig = np.count_nonzero(isdig, axis=1)
    bad = ((np.count_nonzero(other, axis=1) > 0) | (ndots > 1) | (ndig == 0) | (ndig > 15)
           | (length > width) | (length <= 0))
    val = mant / np.power(10.0, nfrac)
    val = np.where(first == 45, -val, val)
    val[bad] = np.nan
    return val


def days_from_civil(y: np.ndarray, m: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Days since 1970-01-01 of the proleptic Gregorian date (H. Hinnant's algorithm)."""
    y = y - (m <= 2)
    era = np.floor_divide(y, 400)
    yoe = y - era * 400
    mp = (m + 9) % 12
    doy = (153 * mp + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468


def hms_to_s(v: np.ndarray) -> np.ndarray:
    """NMEA ``hhmmss.ss`` (as a number) to seconds of the day."""
    hh = np.floor(v / 10000.0)
    mm = np.floor((v - hh * 10000.0) / 100.0)
    ss = v - hh * 10000.0 - mm * 100.0
    ok = (hh < 24) & (mm < 60) & (ss < 61)
    return np.where(ok, hh * 3600.0 + mm * 60.0 + ss, np.nan)


def ddmm_to_deg(v: np.ndarray, hemi: np.ndarray, neg_letter: int) -> np.ndarray:
    """NMEA ``dddmm.mmmm`` plus hemisphere letter to signed decimal degrees."""
    deg = np.floor(v / 100.0)
    out = deg + (v - deg * 100.0) / 60.0
    return np.where(hemi == neg_letter, -out, out)


def iso_seconds(buf: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Parse ISO-8601 UTC timestamps ``buf[a:b]`` to seconds since 1970 (NaN when invalid).

    Accepted, checked byte by byte (vectorised): ``YYYY-MM-DD`` ``T`` or blank
    ``HH:MM:SS``, an optional fraction ``.f`` (1 to 9 digits; microseconds kept,
    as ``datetime64[us]``), then nothing, ``Z`` or an offset ``±HH:MM`` /
    ``±HHMM`` / ``±HH``. Anything else (other bytes, other shapes, day 31 of
    a 30-day month, hour 24) gives NaN. No string conversion is involved: the
    numpy string-to-datetime path crashes on some non-ASCII input.
    """
    n = a.size
    out = np.full(n, np.nan)
    if n == 0:
        return out
    length = (b - a).astype(np.int64)
    width = 40
    cand = (length >= 19) & (length <= width)
    if not cand.any():
        return out
    rows = np.flatnonzero(cand)
    length = length[rows]
    m = _right_aligned(buf, a[rows] + width, width)  # rows buf[a : a + width] (a new matrix)
    cols = np.arange(width)
    m[cols[None, :] >= length[:, None]] = 0
    d = m.astype(np.int16) - 48
    isd = (d >= 0) & (d <= 9)

    def num(c0: int, c1: int) -> np.ndarray:
        v = np.zeros(rows.size, dtype=np.int64)
        for c in range(c0, c1):
            v = v * 10 + d[:, c]
        return v

    good = isd[:, [0, 1, 2, 3, 5, 6, 8, 9, 11, 12, 14, 15, 17, 18]].all(axis=1)
    good &= (m[:, 4] == 45) & (m[:, 7] == 45) & ((m[:, 10] == 84) | (m[:, 10] == 32))
    good &= (m[:, 13] == 58) & (m[:, 16] == 58)
    year, month, day = num(0, 4), num(5, 7), num(8, 10)
    hh, mi, ss = num(11, 13), num(14, 16), num(17, 19)
    leap = (year % 4 == 0) & ((year % 100 != 0) | (year % 400 == 0))
    mdays = np.array([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31])[np.clip(month - 1, 0, 11)]
    mdays = mdays + ((month == 2) & leap)
    good &= (month >= 1) & (month <= 12) & (day >= 1) & (day <= mdays)
    good &= (hh < 24) & (mi < 60) & (ss < 60)
    # fraction: "." then the run of digits from column 20
    dot = m[:, 19] == 46
    run = np.cumprod(isd[:, 20:30], axis=1).sum(axis=1)  # leading digits after the dot
    nfrac = np.where(dot, run, 0)
    good &= ~dot | (nfrac >= 1)
    us = np.zeros(rows.size, dtype=np.int64)
    for k in range(6):
        dk = np.where(nfrac > k, d[:, 20 + k], 0)
        us = us * 10 + dk
    tail = np.where(dot, 20 + nfrac, 19)  # first column after the seconds / fraction
    rest = length - tail
    r = np.arange(rows.size)

    def at(off: int) -> np.ndarray:
        return m[r, np.clip(tail + off, 0, width - 1)]

    def dig2(off: int) -> tuple[np.ndarray, np.ndarray]:
        c = np.clip(tail + off, 0, width - 2)
        return isd[r, c] & isd[r, c + 1], d[r, c] * 10 + d[r, c + 1]

    sign_b = at(0)
    is_off = (sign_b == 43) | (sign_b == 45)
    h_ok, oh = dig2(1)
    m_ok_colon, om_colon = dig2(4)
    m_ok_plain, om_plain = dig2(3)
    off_hh = is_off & h_ok & (rest == 3)
    off_colon = is_off & h_ok & (rest == 6) & (at(3) == 58) & m_ok_colon
    off_plain = is_off & h_ok & (rest == 5) & m_ok_plain
    off_min = np.where(off_colon, om_colon, np.where(off_plain, om_plain, 0))
    off_s = (oh * 3600 + off_min * 60) * np.where(sign_b == 45, -1, 1)
    good &= (rest == 0) | ((rest == 1) & (sign_b == 90)) | off_hh | off_colon | off_plain
    good &= ~(off_colon | off_plain) | (off_min < 60)
    days = days_from_civil(year, month, day)
    total_us = (days * 86400 + hh * 3600 + mi * 60 + ss - np.where(is_off, off_s, 0)) * 1_000_000 + us
    vals = total_us / 1e6
    out[rows[good]] = vals[good]
    return out


class PrefixXor:
    """XOR of ``buf[0:i]`` at any positions ``i``, from a running XOR over 64-bit words.

    The XOR of ``buf[a:b]`` is ``at(b) ^ at(a)``. Accumulating 8-byte words is
    8x less work than accumulating bytes; a position inside a word adds the XOR
    of that word's lower bytes.
    """

    _MASKS = np.array([(1 << (8 * r)) - 1 for r in range(8)], dtype=np.uint64)

    def __init__(self, buf: np.ndarray, n: int):
        nw = (n + 8) // 8
        if buf.size >= nw * 8 and not buf[n:nw * 8].any() and buf.flags.c_contiguous:
            padded = buf[:nw * 8]  # the parser's buffer already ends in zeros
        else:
            padded = np.zeros(nw * 8, dtype=np.uint8)
            padded[:n] = buf[:n]
        self.words = padded.view("<u8")
        self.prefix = np.bitwise_xor.accumulate(self.words)

    def at(self, pos: np.ndarray) -> np.ndarray:
        w = pos >> 3
        prev = np.where(w > 0, self.prefix[np.maximum(w - 1, 0)], np.uint64(0))
        x = prev ^ (self.words[w] & self._MASKS[pos & 7])
        x ^= x >> np.uint64(32)
        x ^= x >> np.uint64(16)
        x ^= x >> np.uint64(8)
        return (x & np.uint64(0xFF)).astype(np.int64)
