"""A raw trial file read as a stream (issue #26 class 3: memory bounded by design).

:class:`LogSource` opens the file and reads it in pieces of ``CHUNK_BYTES``: the encoding is
decided from the first bytes (a UTF-16 BOM, ASCII in UTF-16 without one, a UTF-8 BOM), the
first 64 KiB of the text decide an empty or binary file (``head``, ``is_blank``) without the
rest being read, the size limit (``DEFAULT_MAX_LOG_BYTES``, ``seatrial run --max-log-mb``)
rejects a larger file before it is parsed (``too_large``), and the readers get the text as
chunks cut right after a line end (:func:`line_chunks`: CR or LF, a CRLF never split), UTF-16
transcoded to UTF-8 chunk by chunk. Peak memory then follows what a reader keeps of a chunk,
not the file (bench/bench_memory.py measures it).
"""

from __future__ import annotations

import codecs
import io
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

from seatrial.common.errors import TrialDataError

__all__ = ["BINARY_CONTROL_FRACTION", "CHUNK_BYTES", "DEFAULT_MAX_LOG_BYTES", "HEAD_BYTES", "LogSource",
           "UTF16_NUL_FRACTION", "line_chunks", "split_at_line_ends", "utf16_encoding"]

CHUNK_BYTES = 8 << 20  # a piece of the file read at a time, and about the size of a parsed chunk
HEAD_BYTES = 65536  # the first bytes of the text that decide an empty or binary file
# The size limit of one trial log [bytes]: a 15-minute 10 Hz NMEA trial is 1.5 MB, a day of it
# about 140 MB; a larger file is rejected (too_large) before it is parsed. Peak memory of a log
# at the limit is measured by bench/bench_memory.py. `seatrial run --max-log-mb N` changes it.
DEFAULT_MAX_LOG_BYTES = 256 << 20
UTF16_NUL_FRACTION = 0.9  # NULs at this share of the odd (LE) / even (BE) bytes: UTF-16, no BOM
BINARY_CONTROL_FRACTION = 0.01  # control bytes (other than tab/CR/LF) in the first 64 KiB


def _last_line_end(buf: bytes | bytearray) -> int:
    """The index just after the last line end of ``buf`` that cannot be the CR of a CRLF whose
    LF is still to come (a CR as the last byte is not a cut), or -1."""
    i = max(buf.rfind(b"\n"), buf.rfind(b"\r", 0, len(buf) - 1))
    return i + 1 if i >= 0 else -1


def line_chunks(pieces: Iterable[bytes], size: int = CHUNK_BYTES) -> Iterator[bytes]:
    """``pieces`` (consecutive bytes of a text) re-cut into chunks of at least ``size`` bytes
    (the last one shorter) that end right after a line end; a line longer than ``size`` stays
    whole. Never an empty chunk; the chunks concatenate to the pieces."""
    buf = bytearray()
    for piece in pieces:
        buf += piece
        if len(buf) < size:
            continue
        cut = _last_line_end(buf)
        if cut > 0:
            yield bytes(buf[:cut])
            del buf[:cut]
    if buf:
        yield bytes(buf)


def split_at_line_ends(data: bytes, size: int) -> list[bytes]:
    """``data`` as the chunks :func:`line_chunks` cuts (tests compare a chunked parse with the
    parse of the whole)."""
    return list(line_chunks((data[i:i + size] for i in range(0, len(data), size)), size))


def _utf16_without_bom(head: bytes) -> str | None:
    """``"utf-16-le"``/``"utf-16-be"`` when ``head`` looks like ASCII text in UTF-16 (every
    other byte NUL, the others not), else None."""
    if len(head) < 16:
        return None
    arr = np.frombuffer(head[: len(head) // 2 * 2], dtype=np.uint8)
    even, odd = arr[0::2] == 0, arr[1::2] == 0
    if odd.mean() >= UTF16_NUL_FRACTION and even.mean() < 1 - UTF16_NUL_FRACTION:
        return "utf-16-le"
    if even.mean() >= UTF16_NUL_FRACTION and odd.mean() < 1 - UTF16_NUL_FRACTION:
        return "utf-16-be"
    return None


def utf16_encoding(head: bytes) -> str | None:
    """The UTF-16 encoding of a text starting with ``head`` (BOM ``FF FE``/``FE FF``, or ASCII
    with every other byte NUL in its first 64 KiB), else None."""
    if head[:2] in (b"\xff\xfe", b"\xfe\xff"):  # the BOM says the byte order
        return "utf-16-le" if head[:2] == b"\xff\xfe" else "utf-16-be"
    return _utf16_without_bom(head[:HEAD_BYTES])


class LogSource:
    """One raw file, read piece by piece (see the module docstring). ``transcoded``: the UTF-16
    encoding the text was decoded from (None: the bytes as they are, a UTF-8 BOM dropped).
    Use as a context manager (the file is closed on the way out)."""

    def __init__(self, path: str | Path, chunk_bytes: int = CHUNK_BYTES, data: bytes | None = None,
                 name: str | None = None):
        """``data``: the file's bytes when they were read elsewhere (an object of a store, read on
        the worker pinned to its ETag), read from memory instead of ``path``; ``name``: how
        messages name the file (default ``str(path)``; a URL keeps its ``//``)."""
        self.path = Path(path)
        self.name = name or str(path)
        self.chunk_bytes = chunk_bytes
        self._fh: BinaryIO  # the bytes in memory (io.BytesIO) or the open file
        if data is not None:
            self._fh = io.BytesIO(data)
        else:
            try:
                self._fh = open(self.path, "rb")  # noqa: SIM115 - closed by close() / __exit__
            except OSError as exc:
                raise TrialDataError(f"cannot be read: {exc.strerror or exc}", path=self.name,
                                     reason="io_error") from None
        try:
            self.size = len(data) if data is not None else os.fstat(self._fh.fileno()).st_size
            first = self._read()
        except BaseException:
            self._fh.close()
            raise
        self.transcoded = utf16_encoding(first)
        self._pieces = self._text_pieces(first)
        self._ahead: list[bytes] = []  # text read ahead by head() / is_blank(), given out first
        self._done = False

    def _read(self) -> bytes:
        try:
            return self._fh.read(self.chunk_bytes)
        except OSError as exc:
            raise TrialDataError(f"cannot be read: {exc.strerror or exc}", path=self.name,
                                 reason="io_error") from None

    def _raw_pieces(self, first: bytes) -> Iterator[bytes]:
        piece = first
        while piece:
            yield piece
            piece = self._read()

    def _text_pieces(self, first: bytes) -> Iterator[bytes]:
        """The text as UTF-8 (or as it is) piece by piece: UTF-16 decoded incrementally (an odd
        last byte, a write cut short, dropped: the truncated last line goes later), the BOM
        dropped."""
        if self.transcoded is None:
            pieces = self._raw_pieces(first)
            head = next(pieces, b"")
            yield head[3:] if head[:3] == b"\xef\xbb\xbf" else head  # a UTF-8 byte order mark
            yield from pieces
            return
        decoder = codecs.getincrementaldecoder(self.transcoded)("strict")
        offset, start = 0, True
        for piece in self._raw_pieces(first):
            try:
                text = decoder.decode(piece, final=False)
            except UnicodeDecodeError as exc:
                raise TrialDataError(f"UTF-16 text: re-export as UTF-8 or ASCII (it does not decode as "
                                     f"{self.transcoded.upper()} at byte {offset + exc.start})",
                                     path=self.name, reason="unsupported_encoding") from None
            offset += len(piece)
            if start and text:
                text, start = text.lstrip("\ufeff"), False
            out = text.encode("utf-8")
            if out:
                yield out

    def _next(self) -> bytes | None:
        if self._done:
            return None
        piece = next(self._pieces, None)
        if piece is None:
            self._done = True
        return piece

    def head(self, n: int = HEAD_BYTES) -> bytes:
        """The first ``n`` bytes of the text (fewer when the text is shorter)."""
        while sum(len(p) for p in self._ahead) < n:
            piece = self._next()
            if piece is None:
                break
            self._ahead.append(piece)
        return b"".join(self._ahead)[:n]

    def is_blank(self) -> bool:
        """Whether the whole text is whitespace (read on only while it is)."""
        for p in self._ahead:
            if p and not p.isspace():
                return False
        while True:
            piece = self._next()
            if piece is None:
                return True
            self._ahead.append(piece)
            if piece and not piece.isspace():
                return False

    def pieces(self) -> Iterator[bytes]:
        """The text, piece by piece (what ``head``/``is_blank`` read first)."""
        while self._ahead:
            yield self._ahead.pop(0)
        while (piece := self._next()) is not None:
            yield piece

    def chunks(self) -> Iterator[bytes]:
        """The text in chunks cut after a line end (:func:`line_chunks`)."""
        return line_chunks(self.pieces(), self.chunk_bytes)

    def read_all(self) -> bytes:
        """The whole text (the tabular readers' input)."""
        return b"".join(self.pieces())

    def check_text(self, max_bytes: int | None) -> None:
        """TrialDataError ``empty_file`` / ``binary_garbage`` from the first 64 KiB of the text
        (the rest is not read for it), then ``too_large`` beyond ``max_bytes`` (None: no limit)."""
        head = self.head()
        p = self.name
        if not head or (head.isspace() and self.is_blank()):
            raise TrialDataError("the file is empty", path=p, reason="empty_file")
        arr = np.frombuffer(head, dtype=np.uint8)
        control = ((arr < 32) & (arr != 9) & (arr != 10) & (arr != 13)) | (arr == 127)
        if b"\x00" in head or control.mean() > BINARY_CONTROL_FRACTION:
            raise TrialDataError(f"binary garbage: {int(control.sum())} control bytes in the first "
                                 f"{len(head)} bytes; not a text log", path=p, reason="binary_garbage")
        if max_bytes is not None and self.size > max_bytes:
            raise TrialDataError(f"too large: {self.size:,} bytes ({self.size / 2**20:.1f} MiB), beyond the limit of "
                                 f"{max_bytes / 2**20:.3g} MiB per trial log (split the log, or raise the limit: "
                                 f"seatrial run --max-log-mb)",
                                 path=p, field="size", reason="too_large")

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> LogSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
