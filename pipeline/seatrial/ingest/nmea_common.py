"""The NumPy common path of the NMEA parser (``ingest.nmea``): the lines of the common shapes
(one ``$``/``!``, no TAG block or the block ``\\c:<time>*hh\\`` right before the ``$``) on
blocks of about 256 KiB cut after a line end (a block's temporaries stay in the CPU cache); the
other lines of a block go to the general path (``nmea_general``). The fallback of the compiled
path (``nmea_compiled``) without numba; the same per-line arrays (tests/ingest/test_ingest_nmea_paths.py)."""

from __future__ import annotations

import numpy as np

from seatrial.ingest.nmea_decode import (
    LOW_BYTES,
    hex2,
    iso_seconds,
    parse_decimal,
    parse_decimal_matrix,
    words_at,
)
from seatrial.ingest.nmea_general import general_lines, with_general
from seatrial.ingest.nmea_lines import Lines, SentenceTable

__all__ = ["BLOCK_BYTES", "block_lines", "line_blocks"]

_DOLLAR, _BANG, _STAR, _COMMA, _BSLASH, _NL, _CR = 36, 33, 42, 44, 92, 10, 13


BLOCK_BYTES = 1 << 18  # about 6000 lines: the temporaries of a block stay in the CPU cache


def line_blocks(data: bytes) -> list[tuple[int, int]]:
    """Bounds of blocks of about BLOCK_BYTES that end right after a CR or LF (lines are
    independent of each other, so the blocks are parsed one by one)."""
    out, a, n = [], 0, len(data)
    while a < n:
        b = a + BLOCK_BYTES
        if b >= n:
            out.append((a, n))
            break
        cut = max(data.rfind(b"\n", a, b), data.rfind(b"\r", a, b))
        if cut < 0:  # no line end in the block: up to the next one
            nxt = [k for k in (data.find(b"\n", b), data.find(b"\r", b)) if k >= 0]
            cut = min(nxt) if nxt else n - 1
        out.append((a, cut + 1))
        a = cut + 1
    return out


def block_lines(data: bytes, tb: SentenceTable) -> Lines:
    """The per-line arrays of a block: its common lines by :func:`_common_lines`, the others
    by :func:`general_lines` on a buffer of those lines alone."""
    fast = _common_lines(data, tb)
    if fast is None:
        lines = general_lines(data, tb)
        lines.lines_general = lines.nlines
        return lines
    common, odd, starts, ends = fast
    merged = with_general(data, common, odd, starts[odd], ends[odd], tb)
    if merged is None:  # mostly other shapes: the general path on the whole block
        merged = general_lines(data, tb)
        merged.lines_general = merged.nlines
    return merged




def _common_lines(data: bytes, tb: SentenceTable) -> tuple[Lines, np.ndarray, np.ndarray, np.ndarray] | None:
    """The per-line arrays of the lines of the common shapes, and the indices of the others.

    A line of a common shape has one ``$`` (or ``!``) and, when it starts with a TAG
    block, the block is ``\\\\c:<number>*hh\\\\`` right before the ``$``
    (``[<ISO time> ]$...`` and bare ``$...`` lines have no other condition). The
    ``$``, the ``*`` (3 bytes before the end), the TAG block's ``*`` and ``\\\\`` are then
    at known offsets, so no search is needed: the line ends (CR, LF), the ``$`` and the
    commas are each found by one pass over the file. Every other line (no or two ``$``,
    a TAG block with more fields, a TAG time that is no number) is left to
    :func:`general_lines`. Returns (lines, odd line indices, line starts, line ends),
    or None when no line is of a common shape.
    """
    n = len(data)
    buf = np.frombuffer(data + bytes(32), dtype=np.uint8)  # zeros after the end for the word reads
    raw = buf[:n]
    # one pass for the line ends, the "$"/"!" and the commas (the positions of the three, sorted)
    mask = raw <= _CR
    mask |= raw == _COMMA
    mask |= raw == _DOLLAR
    if b"!" in data:
        mask |= raw == _BANG
    pos = np.flatnonzero(mask)
    kind = raw[pos]
    cpos = pos[kind == _COMMA]
    dpos = pos[(kind == _DOLLAR) | (kind == _BANG)]
    nl = pos[(kind == _NL) | (kind == _CR)]
    starts = np.concatenate(([0], nl + 1))
    ends = np.concatenate((nl, [n]))
    keep = ends > starts
    starts, ends = starts[keep], ends[keep]
    nlines = starts.size
    if nlines == 0:
        return None
    if dpos.size == nlines and bool(((dpos >= starts) & (dpos < ends)).all()):
        rows = np.arange(nlines)  # one "$" in every line: the usual case
        sidx = dpos
    else:  # the lines with exactly one "$"
        line = np.searchsorted(starts, dpos, side="right") - 1
        inside = (line >= 0) & (dpos < ends[np.maximum(line, 0)])
        line, dpos = line[inside], dpos[inside]
        count = np.bincount(line, minlength=nlines)
        one = count[line] == 1
        rows, sidx = line[one], dpos[one]
    s, e = starts[rows], ends[rows]
    star = e - 3
    tagged = buf[s] == _BSLASH
    # TAG block "\c:<number>*hh\" right before the "$"; the number is checked by its decode
    tstar = sidx - 4
    simple_tag = (tagged & (buf[np.maximum(sidx - 1, 0)] == _BSLASH) & (buf[np.maximum(tstar, 0)] == _STAR)
                  & (buf[s + 1] == ord("c")) & (buf[s + 2] == ord(":")) & (tstar > s + 3))
    tag_k = np.flatnonzero(simple_tag)
    tval = _tag_times(buf, s[tag_k] + 3, tstar[tag_k])
    good_tag = np.isfinite(tval)
    common = ~tagged
    common[tag_k[good_tag]] = True
    is_odd = np.ones(nlines, dtype=bool)
    is_odd[rows[common]] = False
    keep_k = np.flatnonzero(common)
    rows, sidx, s, e, star, tagged = rows[keep_k], sidx[keep_k], s[keep_k], e[keep_k], star[keep_k], tagged[keep_k]
    tk = np.flatnonzero(tagged)
    sum_s, sum_t = _segment_xor(buf, n, sidx + 1, star, s[tk] + 1, sidx[tk] - 4, tk)
    chk = (star > sidx) & (buf[star] == _STAR) & (sum_s == hex2(buf, star + 1))
    chk[tk] &= sum_t == hex2(buf, sidx[tk] - 3)
    sw = words_at(buf, sidx)  # "$" t t s s s "," ...: the 3 type letters are bytes 3..5
    addr = (((sw >> np.uint64(48)) & np.uint64(0xFF)) == _COMMA) | (star == sidx + 6)
    valid = chk & addr
    code = (((sw >> np.uint64(24)) & np.uint64(0xFF)) << np.uint64(16)
            | ((sw >> np.uint64(32)) & np.uint64(0xFF)) << np.uint64(8)
            | ((sw >> np.uint64(40)) & np.uint64(0xFF))).astype(np.int64)
    out = Lines.empty(nlines, data[-1] not in (_NL, _CR), tb)
    out.checksum_ok[rows] = chk
    # time stamps: TAG (decoded above), ISO before the "$"
    tv = valid[tk]
    trows = rows[tk[tv]]
    out.line_time[trows] = tval[good_tag][tv]
    out.tag_row[trows] = True
    iso = np.flatnonzero(valid & ~tagged & (sidx > s))
    if iso.size:
        a, b = s[iso], sidx[iso]
        for _ in range(4):  # the blanks between the stamp and the sentence
            blank = (buf[b - 1] == 32) | (buf[b - 1] == 9)
            b = b - (blank & (b > a))
        out.line_time[rows[iso]] = iso_seconds(buf, a, b)
        out.iso_row[rows[iso]] = True
    # the used fields of the used sentence types: all numbers in one decode
    cpos = np.concatenate((cpos, [n + 1] * 12))  # past the last comma: beyond every "*"
    vcode = np.where(valid, code, -1)
    # (line rows, field columns, starts, ends) of the numbers / letters
    parts: dict[bool, list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = {True: [], False: []}
    for name, (nums, lets) in tb.fields.items():
        sel = np.flatnonzero(vcode == tb.codes[name])
        if not sel.size:
            continue
        r = rows[sel]
        out.tcode[r] = tb.type_index[name]
        k0 = np.searchsorted(cpos, sidx[sel])  # the first comma of the sentence
        c = cpos[k0[:, None] + np.arange(max(nums + lets) + 1)]  # its commas, one row per line
        st = star[sel, None]
        for is_num, js, slot in ((True, nums, tb.num_slot), (False, lets, tb.let_slot)):
            if js:
                j = np.array(js)
                # field j: after comma j, up to the next comma or the "*"; absent (b < a) beyond the "*"
                parts[is_num].append((r, np.array([slot[(name, x)] for x in js]), c[:, j - 1] + 1,
                                      np.minimum(c[:, j], st)))
    for is_num, p in parts.items():
        if not p:
            continue
        r = np.concatenate([np.repeat(x[0], x[1].size) for x in p])
        col = np.concatenate([np.tile(x[1], x[0].size) for x in p])
        a = np.concatenate([x[2].ravel() for x in p])
        b = np.concatenate([x[3].ravel() for x in p])
        if is_num:
            out.num[r, col] = parse_decimal(buf, a, b)
        else:
            out.let[r, col] = np.where(b > a, buf[np.minimum(a, n)], 0)
    return out, np.flatnonzero(is_odd), starts, ends



def _segment_xor(buf: np.ndarray, n: int, a: np.ndarray, b: np.ndarray, ta: np.ndarray, tb: np.ndarray,
                 tk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """XOR of the bytes ``buf[a:b]`` of every line and of ``buf[ta:tb]`` of the lines ``tk``
    (the sentence and TAG block checksums), by one ``np.bitwise_xor.reduceat``.

    The segments are in file order (``ta < tb < a`` in a line, lines in order); a line
    without a TAG segment gets the empty one ``[a, a)``. An empty segment is 0; -2 (no
    checksum) where ``b < a``.
    """
    t0 = a.copy()
    t1 = a.copy()
    t0[tk] = ta
    t1[tk] = tb
    idx = np.column_stack((t0, t1, a, b)).ravel()
    if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= n):
        idx = np.clip(idx, 0, n - 1)
    x = np.bitwise_xor.reduceat(buf[:n], idx).astype(np.int64)
    sums = np.where(b > a, x[2::4], np.where(b == a, 0, -2))
    tsums = np.where(tb > ta, x[0::4][tk], np.where(tb == ta, 0, -2))
    return sums, tsums


def _tag_times(buf: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """TAG block times ``buf[a:b]`` [s since 1970] (unix s, or ms above 1e11), NaN when no number.

    Consecutive lines of one sample carry the same stamp: a text equal to the one before
    (same length, same 16 bytes) takes its value without a decode.
    """
    if a.size == 0:
        return np.full(0, np.nan)
    length = b - a
    lo = words_at(buf, a)  # the first 8 and the next 8 characters, masked to the text
    hi = words_at(buf, a + 8)
    lo &= LOW_BYTES[np.clip(length, 0, 8)]
    hi &= LOW_BYTES[np.clip(length - 8, 0, 8)]
    same = np.zeros(a.size, dtype=bool)
    same[1:] = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1]) & (length[1:] == length[:-1]) & (length[1:] <= 16)
    new = np.flatnonzero(~same)
    a, b = a[new], b[new]
    # both decoders are exact; the byte matrix is the faster one for integers (unix ms)
    if (length[new] <= 15).all() and not (buf[np.maximum(b - 4, 0)] == ord(".")).any():
        val = parse_decimal_matrix(buf, a, b)
    else:
        val = parse_decimal(buf, a, b)
    val = np.where(val > 1e11, val / 1000.0, val)
    return val[np.cumsum(~same) - 1]

