"""File names derived from ids: the normalized Parquet, the traces, temporary files.

A trial id may hold ``/`` (a trial in a sub-folder of its vessel folder, ARCHITECTURE.md
"Trial identity") and may be as long as a legal file name (255 bytes): the names built
from it must stay one path component and under the 255-byte limit of common file
systems, temporary names included (``.<name>.tmp-<pid>``).
"""

from __future__ import annotations

import hashlib
import os
import uuid
from pathlib import Path

__all__ = ["COMPONENT_BUDGET", "CSV_SUFFIXES", "NAME_MAX", "NMEA_SUFFIXES", "id_component", "temp_path"]

#: suffixes of the trial logs ingest reads by content: NMEA 0183 text, and CSV (seatrial.ingest);
#: here, not in seatrial.ingest, so the driver's archive scan does not import the parsers (and
#: their compiled NMEA kernel, ~160 MB of numba/LLVM) into the driver process
NMEA_SUFFIXES = (".nmea", ".log", ".txt")
CSV_SUFFIXES = (".csv",)

NAME_MAX = 255          # bytes per path component (ext4, xfs, btrfs, APFS, NTFS in UTF-16 units)
COMPONENT_BUDGET = 180  # bytes for a derived final name: leaves room for temp decorations


def _digest(text: str, n: int = 16) -> str:
    return hashlib.sha256(text.encode("utf-8", "surrogateescape")).hexdigest()[:n]


def _cut_bytes(text: str, n: int) -> str:
    """The longest prefix of ``text`` of at most ``n`` UTF-8 bytes (never a split character)."""
    return text.encode("utf-8", "surrogateescape")[:max(n, 0)].decode("utf-8", "ignore")


def id_component(ident: str, prefix: str = "", suffix: str = "", budget: int = COMPONENT_BUDGET) -> str:
    """``prefix + encoded(ident) + suffix`` as one path component of at most ``budget`` bytes.

    ``%`` and ``/`` are percent-encoded (``%25``, ``%2F``) so the name is reversible and one
    component; when it would pass ``budget`` bytes, the encoded id is cut and
    ``~<sha256[:16]>`` of the whole id is appended (deterministic, collision-free in practice).
    """
    enc = str(ident).replace("%", "%25").replace("/", "%2F")
    name = f"{prefix}{enc}{suffix}"
    if len(name.encode("utf-8", "surrogateescape")) <= budget:
        return name
    room = budget - len(prefix.encode()) - len(suffix.encode()) - 17
    return f"{prefix}{_cut_bytes(enc, room)}~{_digest(str(ident))}{suffix}"


def temp_path(path: Path, tag: str = "") -> Path:
    """A hidden temporary sibling of ``path`` (``.<name>.tmp-<pid>-<random>``), under NAME_MAX
    bytes whatever the length of ``path.name``. The run's cleanup deletes hidden files whose
    name holds ``.tmp`` (run.driver.remove_partial_files)."""
    path = Path(path)
    deco = f".tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}{tag}"
    name = path.name
    if len(f".{name}{deco}".encode("utf-8", "surrogateescape")) > NAME_MAX:
        name = f"{_cut_bytes(name, 100)}~{_digest(name)}"
    return path.with_name(f".{name}{deco}")
