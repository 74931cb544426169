"""One way to write a file so that no reader ever sees half of it.

Every output file of seatrial (normalized Parquet, rerun traces and their blueprint, the
HTML report, ``run_summary.json``, the synthetic raw logs of ``seatrial.sim``) is written
to a hidden temporary sibling (``names.temp_path``: same folder, so the rename is atomic
on a POSIX file system; under 255 bytes whatever the target's name length) and then
``os.replace``\\ d onto its name. A reader sees the old file or the new one, never a
partial one. When the writing fails (or the process is interrupted by an exception) the
temporary file is deleted and the old file is untouched. A process killed outright
leaves a ``.<name>.tmp-...`` file that the next run deletes under the run lock
(``run.driver.remove_partial_files`` for ``normalized/`` and ``traces/``).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path

from seatrial.common.errors import as_write_error
from seatrial.common.names import temp_path

__all__ = ["atomic_write", "sha256_file", "write_bytes_atomic", "write_text_atomic"]

def atomic_write(path: str | os.PathLike, write_fn: Callable[[Path], object]) -> Path:
    """Create ``path`` by ``write_fn(tmp)`` (which writes the whole file at ``tmp``), then
    rename ``tmp`` onto ``path``. The parent folder is created. Returns ``path``.

    On any exception of ``write_fn`` (or of the rename) the temporary file is removed and
    the exception propagates; ``path`` keeps its previous content (or stays absent). A failed
    write (disk full, file-size limit, I/O error, read-only folder: ``errors.write_error_cause``)
    becomes an ``OutputWriteError`` naming ``path`` and the cause."""
    path = Path(path)
    tmp = temp_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_fn(tmp)
        os.replace(tmp, path)
    except Exception as exc:
        err = as_write_error(exc, path)
        if err is None or err is exc:
            raise
        raise err from exc
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
    return path


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """``path`` holds exactly ``data`` afterwards, written atomically (``atomic_write``)."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """``path`` holds ``text`` encoded as ``encoding``, written atomically (``atomic_write``)."""
    return write_bytes_atomic(path, text.encode(encoding))


def sha256_file(path: str | os.PathLike) -> str:
    """The sha256 (hex) of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
