"""The archive scan of ``seatrial run``: every path under the archive with its role, vessel,
trial id and config hash, without reading any trial log.

The scan only lists and classifies (the file-type rules: which files are trial logs, which
are sidecars, vessel configs, or rejected ``not_a_trial_log`` / ``orphan_sidecar`` /
``not_a_regular_file``), assigns trial ids (``assign_trial_ids``, ARCHITECTURE.md "Trial
identity") and hashes the configuration a trial's results depend on. It reads vessel.toml,
sidecars and format files, never a trial log's content, never opens a FIFO or a device, and
writes nothing. The driver diffs its result with the ledger (``files`` table).
"""

from __future__ import annotations

import hashlib
import os
import stat
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING

from seatrial.common.errors import SeatrialError, VesselConfigError
from seatrial.common.names import CSV_SUFFIXES, NMEA_SUFFIXES
from seatrial.common.resources import ARCHIVE_FORMATS, find_format, format_search_path
from seatrial.run.jobs import OUTPUT_LAYOUT
from seatrial.version import __version__
from seatrial.vessel import TrialMeta, Vessel, load_sidecar, load_vessel

if TYPE_CHECKING:
    from seatrial.common.storage import ObjectInfo

__all__ = ["ArchiveEntry", "ArchiveError", "TRIAL_SUFFIXES", "assign_trial_ids", "bytes_or_empty", "io_reason",
           "scan_archive"]

class ArchiveError(SeatrialError, FileNotFoundError):
    """The archive folder is missing or unreadable (a fatal error: exit code 1)."""


def bytes_or_empty(path: Path | None) -> bytes:
    """The bytes of a regular file, else b'' (never opens a FIFO or device: it could block)."""
    try:
        return path.read_bytes() if path is not None and path.is_file() else b""
    except OSError:
        return b""


# The suffixes of trial logs the ingesters read (seatrial.ingest: NMEA .nmea/.log/.txt, the
# canonical CSV, .dat exports read through a sidecar format). Any other file is a trial log
# only when its sidecar names a format (`format = "NAME"`, schemas/formats/NAME.toml).
TRIAL_SUFFIXES = tuple(NMEA_SUFFIXES) + tuple(CSV_SUFFIXES) + (".dat",)


@dataclass
class ArchiveEntry:
    """One path under the archive as the scan found it.

    ``rel`` (relative to the archive, ``/``-separated) is its ledger key. ``role``:
    ``trial`` (a trial log), ``vessel_config`` (a vessel.toml), ``sidecar`` (a trial's
    ``.toml``) or ``other`` (rejected). ``trial_id`` is set for trial logs only.
    ``config_hash`` is the hash of everything besides the file's own bytes that its
    results depend on (vessel.toml, sidecar, format file, seatrial version, output layout);
    a change of it re-analyses the trial. ``reject`` is a reason decided by the scan (the
    file is recorded rejected without being read); ``unread`` marks a path that must not be
    opened. The driver may set ``reject``/``unread`` when the file vanished since the scan.
    In an archive in object storage (``run.scan_store``) ``path`` is the object's URL and
    ``info`` its listing (size, ETag, last-modified: ``common.storage.ObjectInfo``), which the
    ledger diff reads instead of a stat."""

    path: Path | str
    rel: str
    role: str
    vessel_id: str | None
    trial_id: str | None
    config_hash: str
    vessel: Vessel | None = None
    vessel_error: str | None = None
    meta: TrialMeta = field(default_factory=TrialMeta)
    meta_error: str | None = None
    reject: str | None = None
    unread: bool = False  # not a regular file (FIFO, device, dangling link, folder): never opened
    # where ingest looks up the sidecar's format (common.resources.format_search_path, folders joined
    # by os.pathsep): --formats DIR, ARCHIVE/formats/, the built-in schemas/formats/
    formats_dir: str = ""
    info: ObjectInfo | None = None  # an object store's listing of it, else None


def io_reason(exc: OSError) -> str:
    """The OS's short message of an I/O error (``permission denied``), for ledger reasons."""
    return (exc.strerror or type(exc).__name__).lower()


def _walk(folder: Path) -> list[tuple[Path, str]]:
    """Every path under ``folder`` that is not a folder, with its kind: ``file`` (a regular file,
    or a link to one), ``dangling`` (a link whose target is missing), ``special`` (FIFO, socket,
    device), ``dirlink`` (a link to a folder, not followed), ``unreadable_dir:<why>`` (a folder
    that cannot be listed). Links are never followed into folders (no cycles)."""
    out: list[tuple[Path, str]] = []

    def onerror(exc: OSError) -> None:
        if exc.filename is not None:
            out.append((Path(exc.filename), f"unreadable_dir:{io_reason(exc)}"))

    for dirpath, dirnames, filenames in os.walk(folder, onerror=onerror, followlinks=False):
        d = Path(dirpath)
        for name in dirnames:
            if (d / name).is_symlink():
                out.append((d / name, "dirlink"))
        for name in filenames:
            p = d / name
            try:
                mode = p.stat().st_mode
            except OSError:
                out.append((p, "dangling" if p.is_symlink() else "special"))
                continue
            out.append((p, "file" if stat.S_ISREG(mode) else "special"))
    return sorted(out)


def _special_reason(rel: str, kind: str, path: Path) -> str:
    """The ledger reason of a path that is not read (``kind`` from ``_walk``)."""
    if kind == "dangling":
        try:
            target = os.readlink(path)
        except OSError:
            target = "?"
        return f"io_error: {rel}: a symbolic link to '{target}', which does not exist"
    if kind == "dirlink":
        return f"not_a_regular_file: {rel}: a symbolic link to a folder; links to folders are not followed"
    if kind.startswith("unreadable_dir:"):
        return f"io_error: {rel}/: {kind.split(':', 1)[1]}; the folder and its files were not scanned"
    try:
        mode = path.lstat().st_mode
        what = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
    except OSError:
        what = "not a regular file"
    return f"not_a_regular_file: {rel}: {what}; only regular files are read (it was not opened)"


def assign_trial_ids(rels: list[str]) -> dict[str, str]:
    """Trial ids of the trial-log files of one vessel folder (``rels``: paths relative to the
    vessel folder, ``/``-separated). The rule (ARCHITECTURE.md "Trial identity"):

    - the id is the path without its suffix: ``zz10.nmea`` -> ``zz10``,
      ``2024/zz10.nmea`` -> ``2024/zz10`` (files at the top keep their plain stem);
    - when two or more files would get the same id (``zz10.nmea`` and ``zz10.txt``), each of
      them takes its full path with the suffix as id (``zz10.nmea``, ``zz10.txt``); so does a
      file whose id equals such a full path. No file steals another's id, none is rejected for
      it, and the result depends only on the set of names (not on their order).
    """
    rels = sorted(set(rels))
    ids = {}
    base = {r: str(PurePosixPath(r).with_suffix("")) for r in rels}
    n_base = Counter(base.values())
    for r in rels:
        ids[r] = base[r] if n_base[base[r]] == 1 else r
    while True:  # a qualified id (a full path) may equal another file's plain id
        n = Counter(ids.values())
        clash = [r for r in rels if n[ids[r]] > 1 and ids[r] != r]
        if not clash:
            return ids
        for r in clash:
            ids[r] = r


def _load_vessel(vtoml: Path, rel: str) -> tuple[Vessel | None, str | None]:
    """The vessel of a folder, or None and the coded reason every trial of it is rejected with."""
    try:
        return load_vessel(vtoml), None
    except VesselConfigError as exc:
        code = "unknown_vessel" if not vtoml.exists() and not vtoml.is_symlink() else "invalid_vessel_toml"
        return None, f"{code}: {exc}"
    except OSError as exc:
        return None, f"io_error: {rel}: {io_reason(exc)}"


def _load_meta(sidecar: Path, rel: str) -> tuple[TrialMeta, str | None]:
    """A trial's sidecar (an empty TrialMeta when absent), or the coded reason it is invalid."""
    try:
        return load_sidecar(sidecar), None
    except VesselConfigError as exc:
        return TrialMeta(), f"invalid_sidecar: {exc}"
    except OSError as exc:
        return TrialMeta(), f"invalid_sidecar: {rel}: cannot be read: {io_reason(exc)}"


def scan_archive(archive: Path, formats_dir: Path | None = None) -> list[ArchiveEntry]:
    """Every path under ``archive`` with its role, vessel, trial id and config hash (no file
    content read except vessel.toml and sidecars; FIFOs and devices are never opened).

    The key of a trial is (vessel_id, trial_id): the vessel is the top folder, the trial id
    comes from ``assign_trial_ids`` over the trial logs of that folder only, so every vessel
    folder may use the same file names. A file that is not a trial log (``notes.pdf``,
    ``zz10.jpg``: a suffix outside TRIAL_SUFFIXES and no sidecar format) is in the ledger as
    rejected ``not_a_trial_log`` and takes no trial id.

    Format files: ``formats_dir`` (``seatrial run --formats DIR``), then ``ARCHIVE/formats/``
    (a top-level folder of that name without a vessel.toml: its ``.toml`` files are in the
    ledger with role ``format``, nothing else in it is read), then the built-in ones
    (common.resources.format_search_path). The format file a trial's sidecar names is part of
    its config hash, wherever it was found."""
    archive = Path(archive)
    if not archive.is_dir():
        raise ArchiveError(f"{archive}: the archive folder does not exist or is not a folder")
    try:
        top = sorted(archive.iterdir())
    except OSError as exc:
        raise ArchiveError(f"{archive}: the archive folder cannot be read: {io_reason(exc)}") from None
    version_hash = hashlib.sha256(__version__.encode()).hexdigest()
    search = os.pathsep.join(str(d) for d in format_search_path(archive, formats_dir))
    entries: list[ArchiveEntry] = []
    for item in top:  # a vessel folder may be a link to a folder (followed, one level only)
        if item.name == ARCHIVE_FORMATS and item.is_dir() and not (item / "vessel.toml").exists():
            entries += _scan_formats(archive, item)
            continue
        if not item.is_dir():
            kind = "file" if item.is_file() else (
                "dangling" if item.is_symlink() and not item.exists() else "special")
            if kind == "file":
                entries.append(ArchiveEntry(item, item.name, "other", None, None, "-",
                                      reject=f"unknown_vessel: {item.name}: not inside a vessel folder "
                                             f"(put trial logs in ARCHIVE/<vessel_id>/)"))
            else:
                entries.append(ArchiveEntry(item, item.name, "other", None, None, "-", unread=True,
                                      reject=_special_reason(item.name, kind, item)))
            continue
        entries += _scan_vessel(archive, item, version_hash, search)
    return entries


def _scan_formats(archive: Path, folder: Path) -> list[ArchiveEntry]:
    """The entries of ``ARCHIVE/formats/``: each ``.toml`` a ledger row of role ``format`` (read
    when a sidecar names it, validated then), anything else rejected ``not_a_trial_log``."""
    out = []
    for p, kind in _walk(folder):
        rel = str(p.relative_to(archive))
        if kind != "file":
            out.append(ArchiveEntry(p, rel, "other", None, None, "-", unread=True,
                                    reject=_special_reason(rel, kind, p)))
        elif p.suffix.lower() == ".toml" and p.parent == folder:
            out.append(ArchiveEntry(p, rel, "format", None, None, hashlib.sha256(bytes_or_empty(p)).hexdigest()))
        else:
            out.append(ArchiveEntry(p, rel, "other", None, None, "-",
                                    reject=f"not_a_trial_log: {rel}: {ARCHIVE_FORMATS}/ holds format files "
                                           f"(NAME.toml) only"))
    return out


def _scan_vessel(archive: Path, item: Path, version_hash: str, search: str) -> list[ArchiveEntry]:
    """The entries of one vessel folder, sorted by path: its vessel.toml, trial logs (with
    ids and config hashes), sidecars (orphans rejected) and everything else (rejected)."""
    vid = item.name
    vtoml = item / "vessel.toml"
    vessel, verr = _load_vessel(vtoml, str(vtoml.relative_to(archive)))
    vbytes = bytes_or_empty(vtoml)
    entries: list[ArchiveEntry] = []
    logs: list[tuple[Path, str, TrialMeta, str | None]] = []
    sidecars: list[Path] = []
    for p, kind in _walk(item):
        rel = str(p.relative_to(archive))
        if kind != "file":
            entries.append(ArchiveEntry(p, rel, "other", vid, None, "-", unread=True,
                                  reject=_special_reason(rel, kind, p)))
            continue
        if p == vtoml:
            entries.append(ArchiveEntry(p, rel, "vessel_config", vid, None,
                                  hashlib.sha256(vbytes).hexdigest(), vessel, verr))
            continue
        if p.suffix.lower() == ".toml":
            sidecars.append(p)
            continue
        sidecar = p.with_suffix(".toml")
        meta, merr = _load_meta(sidecar, str(sidecar.relative_to(archive)))
        if p.suffix.lower() in TRIAL_SUFFIXES or meta.format:
            logs.append((p, rel, meta, merr))
            continue
        entries.append(ArchiveEntry(p, rel, "other", vid, None, version_hash,
                              reject=f"not_a_trial_log: {rel}: '{p.suffix or p.name}' is not a trial-log "
                                     f"type (known: {', '.join(TRIAL_SUFFIXES)}, or any file whose "
                                     f"sidecar names a format); it takes no trial id"))
    ids = assign_trial_ids([p.relative_to(item).as_posix() for p, *_ in logs])
    for p, rel, meta, merr in logs:
        sidecar = p.with_suffix(".toml")
        fmt_path = find_format(meta.format, search) if meta.format else None
        h = hashlib.sha256(vbytes + b"\0" + bytes_or_empty(sidecar) + b"\0"
                           + bytes_or_empty(fmt_path) + b"\0" + __version__.encode()
                           + b"\0" + str(OUTPUT_LAYOUT).encode())
        entries.append(ArchiveEntry(p, rel, "trial", vid, ids[p.relative_to(item).as_posix()], h.hexdigest(),
                              vessel, verr, meta, merr, formats_dir=search))
    owned = {p.with_suffix(".toml") for p, *_ in logs}
    for p in sidecars:
        rel = str(p.relative_to(archive))
        e = ArchiveEntry(p, rel, "sidecar", vid, None, hashlib.sha256(bytes_or_empty(p)).hexdigest())
        if p not in owned:
            e.reject = (f"orphan_sidecar: {rel}: no trial log named {p.stem}.* beside it "
                        f"(trial logs: {', '.join(TRIAL_SUFFIXES)})")
        entries.append(e)
    return sorted(entries, key=lambda e: e.rel)
