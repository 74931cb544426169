"""Exceptions of the project. Each message names the file and the field.

They subclass builtins (python-control style) so callers can catch ValueError.
"""

from __future__ import annotations

__all__ = ["IdentificationError", "OutputFolderError", "OutputWriteError", "RunLockedError", "SeatrialError",
           "TrialDataError", "VesselConfigError", "WRITE_ERRNOS", "WRITE_ERROR_TEXTS", "as_write_error", "os_strerror",
           "write_error_cause"]

class SeatrialError(Exception):
    """Base of every error the project raises on purpose."""


class TrialDataError(SeatrialError, ValueError):
    """A raw trial file cannot be ingested or analysed.

    ``reason`` is a short machine-friendly code stored in the ledger
    (``files.reason`` starts with it), ``str(exc)`` is the full sentence.
    """

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None,
                 reason: str = "invalid"):
        self.path = path
        self.field = field
        self.reason = reason
        parts = []
        if path:
            parts.append(str(path))
        if field:
            parts.append(f"field '{field}'")
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class VesselConfigError(SeatrialError, ValueError):
    """A vessel.toml (or trial sidecar) is missing or invalid; names the key.

    ``key_in_message=False`` leaves the ``key '...'`` prefix out of the message (for a
    message that names the key itself, e.g. ``unknown key 'x' (did you mean 'y'?)``);
    ``.key`` is set either way."""

    def __init__(self, message: str, *, path: str | None = None, key: str | None = None,
                 key_in_message: bool = True):
        self.path = path
        self.key = key
        shown = key if key_in_message else None
        parts = [p for p in (str(path) if path else None, f"key '{shown}'" if shown else None) if p]
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class IdentificationError(SeatrialError, RuntimeError):
    """An identification did not converge; names the parameter that failed."""


class RunLockedError(SeatrialError, RuntimeError):
    """Another seatrial run holds the output folder."""


class OutputFolderError(SeatrialError, ValueError):
    """``--out`` cannot be the output folder: inside the archive (the next run would read the
    outputs as trial files), or an existing file. A usage error: the CLI exits 2."""


class OutputWriteError(SeatrialError, OSError):
    """An output file (the database, a normalized Parquet, a trace, the report, the run
    summary) could not be written: the disk is full (ENOSPC), a file-size limit was hit
    (EFBIG, ``ulimit -f``), an I/O error (EIO), a quota, a read-only file system or a
    permission. The message names the path and the cause; the run fails (exit 1) and keeps
    the previous database (ARCHITECTURE.md "Crash safety")."""


# the errno values and the message texts (DuckDB's and pyarrow's own errors carry the OS's
# text, not an errno) that say an output could not be written
WRITE_ERRNOS = {"ENOSPC", "EFBIG", "EIO", "EDQUOT", "EROFS", "EACCES", "EPERM", "ENOTDIR", "EEXIST", "EISDIR"}
WRITE_ERROR_TEXTS = ("No space left on device", "File too large", "Disk quota exceeded", "Input/output error",
                     "Read-only file system", "Permission denied")


def write_error_cause(exc: BaseException) -> str | None:
    """The cause of a failed write (``No space left on device (ENOSPC)``) when ``exc`` says an
    output could not be written, else None (a bug, or an input problem)."""
    import errno as _errno

    if isinstance(exc, OutputWriteError):
        return str(exc)
    code = getattr(exc, "errno", None)
    if isinstance(exc, OSError) and code is not None and _errno.errorcode.get(code) in WRITE_ERRNOS:
        return f"{exc.strerror or os_strerror(code)} ({_errno.errorcode[code]})"
    text = str(exc)
    for t in WRITE_ERROR_TEXTS:
        if t in text:
            names = {"No space left on device": "ENOSPC", "File too large": "EFBIG",
                     "Disk quota exceeded": "EDQUOT", "Input/output error": "EIO",
                     "Read-only file system": "EROFS", "Permission denied": "EACCES"}
            return f"{t} ({names[t]})"
    return None


def os_strerror(code: int) -> str:
    import os

    return os.strerror(code)


def as_write_error(exc: BaseException, path) -> OutputWriteError | None:
    """``exc`` as an OutputWriteError naming ``path`` when it is a failed write (see
    ``write_error_cause``), else None. An OutputWriteError is returned as it is."""
    if isinstance(exc, OutputWriteError):
        return exc
    cause = write_error_cause(exc)
    if cause is None:
        return None
    return OutputWriteError(f"{path}: cannot write: {cause}; nothing of this write was kept (free space or "
                            f"fix the folder's permissions and rerun: the run goes on from the last good state)")
