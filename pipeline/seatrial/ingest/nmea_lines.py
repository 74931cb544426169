"""What the NMEA parser's paths give back (``ingest.nmea``): the per-line arrays of a text
(:class:`Lines`), their compact form of the used lines only (:class:`CompactLines`, what a chunk
of a streamed log keeps), and the sentence table the paths read (:class:`SentenceTable`, built
by ``ingest.nmea`` from its ``SENTENCES`` and ``_FIELDS``, where the sentence tables live)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CompactLines", "Lines", "SentenceTable"]

@dataclass(frozen=True)
class SentenceTable:
    """The used sentence types and fields, as the paths read them: ``codes`` (type -> 3-letter
    code as an int), ``fields`` (type -> (numeric fields, letter fields), 1-based after the
    address), ``type_index`` (type -> index in SENTENCES), ``num_slot``/``let_slot`` ((type,
    field) -> column of the per-line arrays), ``num_slots``/``let_slots`` (their widths), and
    the compiled kernel's copies of them (``kernel_*``)."""

    codes: dict
    fields: dict
    type_index: dict
    num_slot: dict
    let_slot: dict
    num_slots: int
    let_slots: int
    kernel_codes: np.ndarray
    kernel_num_j: np.ndarray
    kernel_let_j: np.ndarray


@dataclass
class Lines:
    """Per-line results of a parser path, one entry per non-empty line.

    ``checksum_ok``: sentence (and TAG block) checksums valid (``~checksum_ok`` are the bad
    lines); ``tcode``: index in SENTENCES of a valid line of a used type, else -1;
    ``tag_row``/``iso_row``: a valid line stamped by a TAG block / an ISO prefix;
    ``line_time`` [s since 1970]: that stamp (NaN when none or invalid); ``num``/``let``: the
    numeric fields [as logged] and first letters (byte, 0 when empty) of the used fields,
    in the columns of SentenceTable.num_slot / let_slot.
    """

    nlines: int
    unterminated_last: bool
    checksum_ok: np.ndarray
    tcode: np.ndarray
    tag_row: np.ndarray
    iso_row: np.ndarray
    line_time: np.ndarray
    num: np.ndarray
    let: np.ndarray
    # lines by the general path (keyword-only: the arrays' positions end with ``let``)
    lines_general: int = field(default=0, kw_only=True)

    _ARRAYS = ("checksum_ok", "tcode", "tag_row", "iso_row", "line_time", "num", "let")

    @classmethod
    def concat(cls, parts: list[Lines]) -> Lines:
        """The lines of consecutive blocks as one."""
        return cls(sum(p.nlines for p in parts), parts[-1].unterminated_last,
                   *[np.concatenate([getattr(p, k) for p in parts]) for k in cls._ARRAYS],
                   lines_general=sum(p.lines_general for p in parts))

    @classmethod
    def empty(cls, nlines: int, unterminated_last: bool, tb: SentenceTable) -> Lines:
        return cls(nlines, unterminated_last, np.zeros(nlines, dtype=bool),
                   np.full(nlines, -1, dtype=np.int8), np.zeros(nlines, dtype=bool),
                   np.zeros(nlines, dtype=bool), np.full(nlines, np.nan),
                   np.full((nlines, tb.num_slots), np.nan), np.zeros((nlines, tb.let_slots), dtype=np.uint8))

    def put(self, idx: np.ndarray, other: Lines) -> None:
        """Set the lines ``idx`` from ``other`` (its lines in order)."""
        for name in self._ARRAYS:
            getattr(self, name)[idx] = getattr(other, name)

    def compact(self, first_line: int = 0) -> CompactLines:
        """The used lines only (``tcode >= 0``) with their line numbers (``first_line`` + index)
        and the counts of the others: what ``_finish`` needs (the stamps that time the other
        lines are those of used lines), at about 70 bytes per used line instead of the text."""
        keep = np.flatnonzero(self.tcode >= 0)
        bad = ~self.checksum_ok
        return CompactLines(
            nlines=self.nlines, line=keep.astype(np.int64) + first_line, tcode=self.tcode[keep],
            line_time=self.line_time[keep], num=self.num[keep], let=self.let[keep],
            n_bad=int(bad.sum()), n_other=int((self.checksum_ok & (self.tcode < 0)).sum()),
            last_bad=bool(self.nlines and bad[-1]), unterminated_last=self.unterminated_last,
            n_tag=int(np.isfinite(self.line_time[self.tag_row]).sum()),
            n_iso=int(np.isfinite(self.line_time[self.iso_row]).sum()), lines_general=self.lines_general)


@dataclass
class CompactLines:
    """The used lines of a text (``Lines.compact``) or of consecutive chunks of it
    (``CompactLines.concat``): ``line`` [index among the non-empty lines], ``tcode``,
    ``line_time``, ``num``, ``let`` as in ``Lines``; ``nlines`` non-empty lines, ``n_bad``
    failing a checksum, ``n_other`` valid of another type, ``last_bad``/``unterminated_last`` of
    the last line, ``n_tag``/``n_iso`` valid lines with a TAG / ISO stamp."""

    nlines: int
    line: np.ndarray
    tcode: np.ndarray
    line_time: np.ndarray
    num: np.ndarray
    let: np.ndarray
    n_bad: int
    n_other: int
    last_bad: bool
    unterminated_last: bool
    n_tag: int
    n_iso: int
    lines_general: int = 0

    @classmethod
    def concat(cls, parts: list[CompactLines]) -> CompactLines:
        """Consecutive chunks as one text (their ``line`` numbers already offset)."""
        if len(parts) == 1:
            return parts[0]
        last = next((p for p in reversed(parts) if p.nlines), parts[-1])  # the chunk of the last line
        return cls(nlines=sum(p.nlines for p in parts),
                   **{k: np.concatenate([getattr(p, k) for p in parts])
                      for k in ("line", "tcode", "line_time", "num", "let")},
                   n_bad=sum(p.n_bad for p in parts), n_other=sum(p.n_other for p in parts),
                   last_bad=last.last_bad,
                   unterminated_last=last.unterminated_last, n_tag=sum(p.n_tag for p in parts),
                   n_iso=sum(p.n_iso for p in parts), lines_general=sum(p.lines_general for p in parts))
