"""The NMEA parser's common path compiled with numba (issue #14 item 2).

:func:`common_scan` is one pass over the bytes of a block, line by line: it finds
the line ends (CR, LF, any mix), the one ``$``/``!`` of the line and the commas of
the sentence, XORs the sentence and the TAG block as it goes (both checksums), and
writes the sentence type and the numeric and letter fields that
:mod:`seatrial.ingest.nmea` uses into preallocated per-line arrays. It reproduces
``nmea._common_lines`` (the NumPy version, kept as the fallback when numba cannot
be imported) exactly: the same lines are left to the general path ("odd": not
exactly one ``$``/``!``, or a TAG block other than ``\\c:<number>*hh\\`` right before
the ``$``), the same checksum verdicts, the same numbers (:func:`_decimal` equals
``float(text)`` bit for bit, like ``nmea.parse_decimal``). ISO prefixes are only
located here (their bounds after the blanks are trimmed); ``nmea_decode.iso_seconds``
decodes them.

Compiled with ``cache=True``: the machine code is written next to this file
(``__pycache__``) or, when that folder is read-only (an installed wheel), under the
user's cache folder (numba's own fallback, ``numba.core.caching._UserWideCacheLocator``);
``NUMBA_CACHE_DIR`` overrides both. :func:`warm_up` compiles (or loads) the kernel once,
at import of :mod:`seatrial.ingest.nmea`, so no trial pays for it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["WARM_UP_TEXT", "common_scan", "line_capacity", "scan_into", "warm_up", "workspace"]

# 1 for the bytes the line scan stops at (LF, CR, "$", "!", ","), 0 for the others
_CLASS = np.zeros(256, dtype=np.uint8)
_CLASS[[10, 13, 36, 33, 44]] = 1


@njit(cache=True, nogil=True)
def _hex(c):
    if 48 <= c <= 57:
        return c - 48
    if 65 <= c <= 70:
        return c - 55
    if 97 <= c <= 102:
        return c - 87
    return -1


@njit(cache=True, nogil=True)
def _hex2(buf, at):
    """Value of the hex digits ``buf[at]``, ``buf[at + 1]`` (-1 when either is no hex digit)."""
    hi = _hex(buf[at])
    lo = _hex(buf[at + 1])
    if hi < 0 or lo < 0:
        return -1
    return hi * 16 + lo


@njit(cache=True, nogil=True)
def _decimal(buf, a, b, pow10):
    """``float(buf[a:b])`` for the NMEA number syntax, NaN when empty or not a number.

    An optional sign, then digits with at most one dot, 1 to 15 digits (nmea.parse_decimal's
    rule); the integer mantissa (exact below 10**15 < 2**53) divided by an exact power of ten
    is the correctly rounded value, as ``float(text)``.
    """
    if b <= a:
        return np.nan
    neg = False
    c = buf[a]
    if c == 45 or c == 43:
        neg = c == 45
        a += 1
        if b <= a:
            return np.nan
    mant = 0
    ndig = 0
    dot = -1
    for k in range(a, b):
        c = buf[k]
        if 48 <= c <= 57:
            mant = mant * 10 + (c - 48)
            ndig += 1
            if ndig > 15:
                return np.nan
        elif c == 46 and dot < 0:
            dot = k
        else:
            return np.nan
    if ndig == 0:
        return np.nan
    nfrac = b - 1 - dot if dot >= 0 else 0
    v = mant / pow10[nfrac]
    return -v if neg else v


@njit(cache=True, nogil=True)
def common_scan(buf, n, pow10, codes, num_j, let_j):
    """Per-line arrays of the text ``buf[:n]`` (no byte at or after ``n`` is read), in new arrays.

    ``codes[k]``: the 3-letter code of sentence type k (``nmea._CODES`` in SENTENCES order);
    ``num_j[k, slot]`` / ``let_j[k, slot]``: the field (1-based after the address) read into
    that row of ``num`` / ``let`` (0: none; one row per column of nmea_lines.Lines). Returns (nlines,
    checksum_ok, tcode, tag_row, iso_row, line_time, num, let, odd, odd_start, odd_end, iso,
    iso_start, iso_end): arrays of the non-empty lines (only the first nlines entries are used),
    the lines left to the general path ("odd", index among the non-empty lines, start, end) and
    the ISO-stamped lines (index, the stamp's bounds). :func:`scan_into` does the work.
    """
    ws = workspace(line_capacity(buf, n), num_j.shape[1], let_j.shape[1])
    nl, nodd, niso = scan_into(buf, n, pow10, codes, num_j, let_j, *ws)
    (chk_ok, tcode, tag_row, iso_row, line_time, num, let, odd_at, odd_s, odd_e, iso_at, iso_a, iso_b) = ws
    return (nl, chk_ok, tcode, tag_row, iso_row, line_time, num, let, odd_at[:nodd], odd_s[:nodd],
            odd_e[:nodd], iso_at[:niso], iso_a[:niso], iso_b[:niso])


@njit(cache=True, nogil=True)
def line_capacity(buf, n):
    """Line ends of ``buf[:n]`` (LF, CR; a CRLF counts once) + 1: the most lines :func:`scan_into`
    can find (one pass; ``bytes.count`` takes 4x longer per byte value)."""
    cap = 1
    for i in range(n):
        c = buf[i]
        if c == 10 or (c == 13 and (i + 1 == n or buf[i + 1] != 10)):
            cap += 1
    return cap


@njit(cache=True, nogil=True)
def workspace(cap, num_slots, let_slots):
    """The output arrays of :func:`scan_into` for up to ``cap`` lines (uninitialised: the scan
    writes every entry of every line it finds)."""
    return (np.empty(cap, np.bool_), np.empty(cap, np.int8), np.empty(cap, np.bool_),
            np.empty(cap, np.bool_), np.empty(cap, np.float64), np.empty((num_slots, cap), np.float64),
            np.empty((let_slots, cap), np.uint8), np.empty(cap, np.int64), np.empty(cap, np.int64),
            np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.int64),
            np.empty(cap, np.int64))


# one compiled loop nest, kept whole (C901 waived): split into functions, numba compiles
# separate calls and the hot loop loses its fusion
@njit(cache=True, nogil=True)
def scan_into(buf, n, pow10, codes, num_j, let_j, chk_ok, tcode, tag_row, iso_row, line_time, num, let,  # noqa: C901
              odd_at, odd_s, odd_e, iso_at, iso_a, iso_b):
    """:func:`common_scan` into given arrays of at least (line ends + 1) lines, a CRLF one end (the
    arrays of :func:`workspace`, kept between calls by nmea.py: fresh memory is paged in on
    its first write, which costs more than the scan). Returns (nlines, nodd, niso): the first
    ``nlines`` entries of the line arrays, ``nodd`` of the odd lists and ``niso`` of the ISO
    lists are written; nlines is -1 when the arrays hold fewer lines than the text has."""
    cap = chk_ok.shape[0]
    nodd = 0
    niso = 0
    ntypes = codes.shape[0]
    commas = np.empty(12, np.int64)
    li = 0
    i = 0
    while i < n:
        s = i
        x = 0  # XOR of the bytes since the line start, then since the "$"
        pre = 0  # XOR of the bytes before the "$"
        ndollar = 0
        sidx = -1
        ncomma = 0
        fused = False  # the TAG block "\c:<digits>*hh\" read, decoded and summed in one go
        tval = np.nan
        tag_ok = False
        if i + 2 < n and buf[i] == 92 and buf[i + 1] == 99 and buf[i + 2] == 58:
            q = i + 3
            v = 0
            tx = 99 ^ 58  # XOR of "c:" and the digits (the TAG checksum's text)
            while q < n:
                c = buf[q]
                if c < 48 or c > 57:
                    break
                v = v * 10 + (c - 48)
                tx ^= c
                q += 1
            nd = q - i - 3
            if (1 <= nd <= 15 and q + 4 < n and buf[q] == 42 and buf[q + 3] == 92 and buf[q + 4] == 36
                    and _hex2(buf, q + 1) >= 0):
                fused = True
                tval = float(v)  # exact: v < 10**15 (as _decimal of the digits)
                if tval > 1e11:  # unix milliseconds
                    tval = tval / 1000.0
                tag_ok = tx == _hex2(buf, q + 1)
                sidx = q + 4
                ndollar = 1
                i = sidx + 1  # the generic scan goes on after the "$"
        while i < n:
            c = buf[i]
            if c > 44 or _CLASS[c] == 0:  # most bytes (digits, letters, "."): no line end, "$", "!" or ","
                x ^= c
                i += 1
                continue
            if c == 10 or c == 13:
                break
            if c == 36 or c == 33:
                ndollar += 1
                if ndollar == 1:
                    sidx = i
                    pre = x
                    x = 0
                    i += 1
                    continue
            elif c == 44 and ndollar == 1 and ncomma < 12:
                commas[ncomma] = i
                ncomma += 1
            x ^= c
            i += 1
        e = i
        i += 1  # past the line end
        if e == s:
            continue  # blank line (or the LF of a CRLF)
        k = li
        if k >= cap:
            return -1, 0, 0  # more lines than the arrays hold (the caller's count was wrong)
        li += 1
        chk_ok[k] = False
        tcode[k] = -1
        tag_row[k] = False
        iso_row[k] = False
        line_time[k] = np.nan
        for q in range(num.shape[0]):
            num[q, k] = np.nan
        for q in range(let.shape[0]):
            let[q, k] = 0
        if ndollar != 1:
            odd_at[nodd], odd_s[nodd], odd_e[nodd] = k, s, e
            nodd += 1
            continue
        tagged = buf[s] == 92
        if tagged and not fused:
            tstar = sidx - 4
            if not (tstar > s + 3 and buf[sidx - 1] == 92 and buf[tstar] == 42
                    and buf[s + 1] == 99 and buf[s + 2] == 58):
                odd_at[nodd], odd_s[nodd], odd_e[nodd] = k, s, e
                nodd += 1
                continue
            tval = _decimal(buf, s + 3, tstar, pow10)
            if tval > 1e11:  # unix milliseconds
                tval = tval / 1000.0
            if not np.isfinite(tval):
                odd_at[nodd], odd_s[nodd], odd_e[nodd] = k, s, e
                nodd += 1
                continue
        star = e - 3
        chk = star > sidx and buf[star] == 42
        if chk:
            # x: XOR of buf[sidx + 1 : e]; take out "*hh"
            sent = x ^ buf[star] ^ buf[star + 1] ^ buf[star + 2]
            chk = sent == _hex2(buf, star + 1)
        if chk and fused:
            chk = tag_ok
        elif chk and tagged:
            # pre: XOR of buf[s : sidx]; the TAG checksum covers buf[s + 1 : sidx - 4]
            tsum = pre ^ buf[s] ^ buf[sidx - 4] ^ buf[sidx - 3] ^ buf[sidx - 2] ^ buf[sidx - 1]
            chk = tsum == _hex2(buf, sidx - 3)
        chk_ok[k] = chk
        if not chk:
            continue
        if not ((sidx + 6 < n and buf[sidx + 6] == 44) or star == sidx + 6):
            continue  # no 5-letter address: counted as checksum-valid, of no used type
        if tagged:
            line_time[k] = tval
            tag_row[k] = True
        elif sidx > s:
            a = s
            b = sidx
            for _ in range(4):  # the blanks between the stamp and the sentence
                if b > a and (buf[b - 1] == 32 or buf[b - 1] == 9):
                    b -= 1
            iso_row[k] = True
            iso_at[niso], iso_a[niso], iso_b[niso] = k, a, b
            niso += 1
        code = (np.int64(buf[sidx + 3]) << 16) | (np.int64(buf[sidx + 4]) << 8) | np.int64(buf[sidx + 5])
        t = -1
        for q in range(ntypes):
            if codes[q] == code:
                t = q
                break
        if t < 0:
            continue
        tcode[k] = t
        # the commas of the sentence before the "*" (comma 1 ends the address)
        nc = 0
        while nc < ncomma and commas[nc] < star:
            nc += 1
        for slot in range(num_j.shape[1]):
            j = num_j[t, slot]
            if j > 0 and j <= nc:
                fa = commas[j - 1] + 1
                fb = commas[j] if j < nc else star
                num[slot, k] = _decimal(buf, fa, fb, pow10)
        for slot in range(let_j.shape[1]):
            j = let_j[t, slot]
            if j > 0 and j <= nc:
                fa = commas[j - 1] + 1
                fb = commas[j] if j < nc else star
                if fb > fa:
                    let[slot, k] = buf[fa]
    return li, nodd, niso


WARM_UP_TEXT = b"\\c:1772445600000*00\\$HEHDT,1.0,T*00\r\n2026-03-02T10:00:00Z $GPRMC,1,A*00\n"


def warm_up(pow10, codes, num_j, let_j) -> None:
    """Compile (or load from the cache) :func:`common_scan` and the functions it calls, on
    :data:`WARM_UP_TEXT` (a TAG line and an ISO line)."""
    common_scan(np.frombuffer(WARM_UP_TEXT, dtype=np.uint8), len(WARM_UP_TEXT), pow10, codes, num_j, let_j)
