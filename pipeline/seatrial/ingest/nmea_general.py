"""The general path of the NMEA parser (``ingest.nmea``): every line shape (more TAG fields,
``!`` sentences, a stray ``$`` or ``*``, a cut line), each line's delimiters found by
``np.searchsorted`` over their positions in the whole text. The reference the common paths are
tested against (``nmea.general_parse``, tests/ingest/test_ingest_nmea_paths.py, the fuzz targets)."""

from __future__ import annotations

import numpy as np

from seatrial.ingest.nmea_decode import (
    PrefixXor,
    byte_at,
    hex2,
    iso_seconds,
    next_pos,
    parse_decimal,
    prev_pos,
)
from seatrial.ingest.nmea_lines import Lines, SentenceTable

__all__ = ["general_lines", "with_general"]

_DOLLAR, _BANG, _STAR, _COMMA, _BSLASH, _NL, _CR = 36, 33, 42, 44, 92, 10, 13


def with_general(data: bytes, lines: Lines, odd: np.ndarray, odd_starts: np.ndarray,
                  odd_ends: np.ndarray, tb: SentenceTable) -> Lines | None:
    """``lines`` with its ``odd`` lines (``data[odd_starts[i]:odd_ends[i]]``) parsed by
    :func:`general_lines` on a buffer of those lines alone; None when more than half of the
    lines are odd (the general path on the whole text is then the cheaper one)."""
    if odd.size:
        if odd.size > lines.nlines // 2:
            return None
        last_open = lines.unterminated_last and odd[-1] == lines.nlines - 1
        sub = b"\n".join([data[a:b] for a, b in zip(odd_starts.tolist(), odd_ends.tolist())])
        rest = general_lines(sub if last_open else sub + b"\n", tb)
        assert rest.nlines == odd.size, (rest.nlines, odd.size)
        lines.put(odd, rest)
        lines.lines_general = int(odd.size)
    return lines



def general_lines(data: bytes, tb: SentenceTable) -> Lines:
    """The per-line arrays of any NMEA text (the general path: every line shape).

    ``$``/``!``, ``*``, ``,`` and ``\\`` of every line are found by ``np.searchsorted``
    over their positions in the whole file; lines are independent of each other.
    """
    raw = np.frombuffer(data, dtype=np.uint8)
    n = raw.size
    buf = np.zeros(n + 32, dtype=np.uint8)  # zero padding: reads past the end give 0
    buf[:n] = raw
    # a line ends at LF, CR or CRLF, in any mix (loggers switch line endings mid-file): every CR
    # and every LF ends a line, and the empty "line" between the CR and LF of a CRLF is dropped
    # with the blank lines, so any mix gives the lines of the LF version
    nl = np.flatnonzero(raw <= _CR)  # one comparison, then the CR and LF among these few bytes
    nl_byte = raw[nl]
    nl = nl[(nl_byte == _NL) | (nl_byte == _CR)]
    starts = np.concatenate(([0], nl + 1)).astype(np.int64)
    ends = np.concatenate((nl, [n])).astype(np.int64)
    keep = ends > starts
    unterminated_last = bool(n > 0 and raw[-1] != _NL and raw[-1] != _CR and keep[-1])
    starts, ends = starts[keep], ends[keep]
    nlines = starts.size

    # -- the sentence: first '$' or '!' of the line, last '*' of the line
    dpos = np.flatnonzero((raw == _DOLLAR) | (raw == _BANG)).astype(np.int64)
    spos = np.flatnonzero(raw == _STAR).astype(np.int64)
    bpos = np.flatnonzero(raw == _BSLASH).astype(np.int64)
    sidx = next_pos(dpos, starts)
    has_sentence = sidx < ends
    star = prev_pos(spos, ends)
    ok = has_sentence & (star > sidx) & (ends - star == 3)
    cs = hex2(buf, star + 1)
    px = PrefixXor(buf, n)
    sidx_c = np.where(ok, sidx, 0)
    star_c = np.where(ok, star, 0)
    calc = px.at(star_c) ^ px.at(sidx_c + 1)
    ok &= (cs >= 0) & (calc == cs)

    # -- TAG block: "\" ... "*hh" "\" before the sentence
    tagged = byte_at(buf, starts) == _BSLASH
    tag_end = next_pos(bpos, starts + 1)
    tag_star = next_pos(spos, starts + 1)
    tag_ok = tagged & (tag_end < sidx) & (tag_star < tag_end) & (tag_end - tag_star == 3)
    tstar_c = np.where(tag_ok, tag_star, 0)
    tag_calc = px.at(tstar_c) ^ px.at(np.where(tag_ok, starts + 1, 0))
    tag_ok &= (hex2(buf, tag_star + 1) == tag_calc)
    ok &= ~tagged | tag_ok


    # -- sentence type (3 letters after a 2-letter talker), and its first comma
    code = np.zeros(nlines, dtype=np.int64)
    for k in (3, 4, 5):
        code = (code << 8) | byte_at(buf, sidx_c + k).astype(np.int64)
    checksum_ok = ok.copy()
    ok &= (byte_at(buf, sidx_c + 6) == _COMMA) | (sidx_c + 6 == star_c)
    cpos = np.flatnonzero(raw == _COMMA).astype(np.int64)

    # -- per-line time stamps from TAG blocks and ISO prefixes
    line_time = np.full(nlines, np.nan)
    tag_rows = np.flatnonzero(ok & tagged)
    if tag_rows.size:
        ts = starts[tag_rows] + 1
        te = tag_star[tag_rows]
        # "c:" at the start of the block (checked directly) or after a comma (searched)
        c_at = ts.copy()
        other = np.flatnonzero((byte_at(buf, ts) != ord("c")) | (byte_at(buf, ts + 1) != ord(":")))
        if other.size:
            cc = np.flatnonzero((raw[:-1] == ord("c")) & (raw[1:] == ord(":"))).astype(np.int64)
            c_at[other] = next_pos(cc, ts[other])
        c_ok = (c_at < te) & ((c_at == ts) | (byte_at(buf, c_at - 1) == _COMMA))
        v_end = np.minimum(next_pos(cpos, c_at + 2), te)
        val = parse_decimal(buf, np.where(c_ok, c_at + 2, 0), np.where(c_ok, v_end, 0))
        val = np.where(val > 1e11, val / 1000.0, val)  # unix milliseconds
        line_time[tag_rows] = val
    iso_rows = np.flatnonzero(ok & ~tagged & (sidx > starts))
    if iso_rows.size:
        a = starts[iso_rows]
        b = sidx[iso_rows]
        # trim the blanks between the stamp and the sentence
        for _ in range(4):
            blank = (byte_at(buf, b - 1) == 32) | (byte_at(buf, b - 1) == 9)
            b = b - (blank & (b > a))
        line_time[iso_rows] = iso_seconds(buf, a, b)

    # -- fields of the sentences we use
    first_comma_k = np.searchsorted(cpos, sidx_c, side="left")

    def field_bounds(rows: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start and end of field ``j`` (1-based after the address) of ``rows``; empty when absent."""
        k = first_comma_k[rows] + (j - 1)
        st = star_c[rows]
        c0 = np.where(k < cpos.size, cpos[np.minimum(k, cpos.size - 1)], st) if cpos.size else st
        present = c0 < st
        c1 = np.where(k + 1 < cpos.size, cpos[np.minimum(k + 1, max(cpos.size - 1, 0))], st) if cpos.size else st
        c1 = np.minimum(c1, st)
        a = np.where(present, c0 + 1, 0)
        b = np.where(present, c1, 0)
        return a, b

    # every numeric and letter field of every sentence type in one decode each
    type_rows = {name: np.flatnonzero(ok & (code == cval)) for name, cval in tb.codes.items()}
    keys = [(name, j, is_num) for name, (nums, letters) in tb.fields.items()
            for j, is_num in [(j, True) for j in nums] + [(j, False) for j in letters]]
    sizes = [type_rows[name].size for name, _, _ in keys]
    all_rows = np.concatenate([type_rows[name] for name, _, _ in keys])
    all_j = np.repeat([j for _, j, _ in keys], sizes)
    fa, fb = field_bounds(all_rows, all_j)
    is_num = np.repeat([isn for _, _, isn in keys], sizes)
    values = np.full(all_rows.size, np.nan)
    values[is_num] = parse_decimal(buf, fa[is_num], fb[is_num])
    letters = np.where(fb > fa, byte_at(buf, fa), 0)
    offsets = np.concatenate(([0], np.cumsum(sizes)))

    out = Lines.empty(nlines, unterminated_last, tb)
    out.checksum_ok = checksum_ok
    out.tag_row[tag_rows] = True
    out.iso_row[iso_rows] = True
    out.line_time = line_time
    for (name, j, isn), o0, o1 in zip(keys, offsets[:-1], offsets[1:]):
        rows = type_rows[name]
        out.tcode[rows] = tb.type_index[name]
        if isn:
            out.num[rows, tb.num_slot[(name, j)]] = values[o0:o1]
        else:
            out.let[rows, tb.let_slot[(name, j)]] = letters[o0:o1]
    return out

