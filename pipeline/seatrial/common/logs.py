"""Logging of the command line: configured once, in the CLI callback (``seatrial -v/-q
--log-format``); stages log with ``logging.getLogger(__name__)`` and never configure.

Everything diagnostic goes to stderr (stdout holds the results: tables, paths, the
one-line summary). Levels: ``-q`` errors only; default warnings; ``-v`` info of seatrial
(run start/end, per vessel); ``-vv`` debug. Third-party loggers stay at warning (error
with ``-q``). Python ``warnings`` are routed through logging, so with ``--log-format json``
every stderr line is one JSON object:

    {"time": "2026-12-16T16:40:00.123Z", "level": "warning", "logger": "seatrial.run.driver",
     "message": "...", "vessel": "tanker-b", "trial": "zz10"}

``time`` is UTC (ISO 8601, ms); the fields of ``FIELDS`` appear when the call passes them
(``log.warning(msg, extra={"vessel": v})``); an exception adds ``exc``.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from dataclasses import dataclass

__all__ = ["FIELDS", "FORMATS", "JsonFormatter", "LogConfig", "TextFormatter", "configure", "current",
           "ensure_configured", "set_quiet"]

FORMATS = ("text", "json")
#: structured fields a log call may pass in ``extra`` (kept in the JSON object)
FIELDS = ("vessel", "trial", "path", "run_id", "exit_code", "files", "ingested", "rejected",
          "unchanged", "missing", "warnings", "seconds")
_TEXT_PREFIX = {"WARNING": "warning: ", "ERROR": "error: ", "CRITICAL": "error: ", "DEBUG": "debug: "}


@dataclass(frozen=True)
class LogConfig:
    verbosity: int = 0      # 0 warnings, 1 info, 2+ debug
    quiet: bool = False     # errors only
    fmt: str = "text"       # text | json


_config = LogConfig()


def current() -> LogConfig:
    """The configuration set by the last ``configure`` call (defaults before any)."""
    return _config


class _StderrHandler(logging.StreamHandler):
    """A stream handler on whatever ``sys.stderr`` is at emit time (Typer's CliRunner and
    pytest swap it between calls)."""

    _seatrial: bool  # set by configure: marks the handler it replaces on the next call

    def __init__(self):
        super().__init__(sys.stderr)

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value):  # logging.StreamHandler.__init__ assigns it
        pass


class TextFormatter(logging.Formatter):
    """``warning: message`` (the CLI's historical style), fields appended as ``[vessel=..]``."""

    def format(self, record: logging.LogRecord) -> str:
        msg = _TEXT_PREFIX.get(record.levelname, "") + record.getMessage()
        fields = [f"{k}={getattr(record, k)}" for k in ("vessel", "trial")
                  if getattr(record, k, None) is not None and f"{getattr(record, k)}" not in msg]
        if fields:
            msg += f" [{' '.join(fields)}]"
        if record.exc_info:
            msg += "\n" + self.formatException(record.exc_info)
        return msg


class JsonFormatter(logging.Formatter):
    """One JSON object per record, on one line (newlines inside strings are escaped)."""

    def format(self, record: logging.LogRecord) -> str:
        obj = {"time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
                       + f".{int(record.msecs):03d}Z",
               "level": record.levelname.lower(), "logger": record.name,
               "message": record.getMessage()}
        for k in FIELDS:
            v = getattr(record, k, None)
            if v is not None:
                obj[k] = v
        if record.exc_info:
            obj["exc"] = self.formatException(record.exc_info)
        return json.dumps(obj, ensure_ascii=False, default=str)


def configure(verbosity: int = 0, quiet: bool = False, fmt: str = "text") -> LogConfig:
    """Set up logging for this process (idempotent: replaces the handler of an earlier call).

    Raises ValueError naming the parameter for an unknown ``fmt``.
    """
    global _config
    if fmt not in FORMATS:
        raise ValueError(f"Parameter `fmt`: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    _config = LogConfig(verbosity=int(verbosity), quiet=bool(quiet), fmt=fmt)
    root = logging.getLogger()
    for h in list(root.handlers):
        if getattr(h, "_seatrial", False):
            root.removeHandler(h)
    handler = _StderrHandler()
    handler._seatrial = True
    handler.setFormatter(JsonFormatter() if fmt == "json" else TextFormatter())
    root.addHandler(handler)
    root.setLevel(logging.ERROR if quiet else logging.WARNING)
    if quiet:
        ours = logging.ERROR
    else:
        ours = (logging.WARNING, logging.INFO, logging.DEBUG)[min(max(int(verbosity), 0), 2)]
    logging.getLogger("seatrial").setLevel(ours)
    logging.captureWarnings(True)
    return _config


def ensure_configured() -> None:
    """Configure the defaults unless ``configure`` ran (a message before the CLI callback)."""
    if not any(getattr(h, "_seatrial", False) for h in logging.getLogger().handlers):
        configure(_config.verbosity, _config.quiet, _config.fmt)


def set_quiet() -> None:
    """Errors only from now on (``seatrial run -q``, the command's own quiet switch)."""
    if not _config.quiet:
        configure(_config.verbosity, True, _config.fmt)
