"""The archive scan of ``seatrial run s3://bucket/prefix``: the same entries as
``run.scan.scan_archive`` gives for a folder, from the store's listing.

One listing of the prefix (ListObjectsV2, 1000 keys a page) gives every object's key, size,
ETag and last-modified time; the classification, the trial ids and the config hashes are
those of a local archive (``run.scan``'s rules and helpers; a test compares the entries of
one archive on disk and in the store). The only objects read are the vessel.toml files and
the sidecars, and only when their ETag is not in the driver's config cache
(``OUT/.store-cache/``: bytes by URL and ETag): a second run over an unchanged bucket lists
and reads nothing. An object store has no links, FIFOs or unreadable folders: every object
is a regular file. Keys ending in ``/`` (folder markers of some tools) are not objects.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from pathlib import Path, PurePosixPath

from seatrial.common import storage
from seatrial.common.atomic import write_bytes_atomic
from seatrial.common.errors import VesselConfigError
from seatrial.common.resources import ARCHIVE_FORMATS, find_format, format_search_path
from seatrial.run.jobs import OUTPUT_LAYOUT
from seatrial.run.scan import TRIAL_SUFFIXES, ArchiveEntry, ArchiveError, assign_trial_ids, bytes_or_empty
from seatrial.version import __version__
from seatrial.vessel import TrialMeta, Vessel, parse_sidecar, parse_vessel

__all__ = ["CACHE_DIR", "ConfigCache", "scan_store"]

CACHE_DIR = ".store-cache"  # OUT/<this>: the archive's config files by URL and ETag (driver only)


class ConfigCache:
    """The bytes of the archive's small config objects (vessel.toml, sidecars) on the driver's
    disk, by (URL, ETag): an object whose ETag is cached is not read again. ``hits``/``reads``
    count what the scan took from the cache and from the store. ``prune`` keeps what this
    scan used."""

    def __init__(self, folder: Path | None, options: storage.StorageOptions | None):
        self.folder = Path(folder) if folder is not None else None
        self.options = options
        self.used: set[str] = set()
        self.memo: dict[str, bytes] = {}
        self.hits = self.reads = 0

    def _name(self, info: storage.ObjectInfo) -> str:
        return hashlib.sha256(f"{info.url}\0{info.etag}\0{info.st_size}".encode()).hexdigest()[:40] + ".bin"

    def get(self, info: storage.ObjectInfo) -> bytes:
        name = self._name(info)
        self.used.add(name)
        if name in self.memo:
            return self.memo[name]
        if self.folder is not None:
            try:
                data = (self.folder / name).read_bytes()
                if len(data) == info.st_size:
                    self.hits += 1
                    self.memo[name] = data
                    return data
            except OSError:
                pass
        fetched = storage.read_pinned(info.url, info.etag or None, self.options).data
        assert fetched is not None  # keep=True (the default) keeps the bytes
        data = fetched
        self.reads += 1
        self.memo[name] = data
        if self.folder is not None:
            try:
                write_bytes_atomic(self.folder / name, data)
            except OSError:  # a cache that cannot be written costs the next run a GET
                pass
        return data

    def prune(self) -> None:
        if self.folder is None or not self.folder.is_dir():
            return
        for p in self.folder.iterdir():
            if p.suffix == ".bin" and p.name not in self.used:
                p.unlink(missing_ok=True)


def _toml(data: bytes, where: str) -> dict:
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise VesselConfigError(f"not valid TOML: {exc}", path=where) from None


def _vessel(data: bytes | None, url: str, vid: str) -> tuple[Vessel | None, str | None]:
    """As ``scan._load_vessel``: the vessel, or None and the coded reason of its trials."""
    try:
        if data is None:
            raise VesselConfigError("vessel.toml is missing (every vessel folder needs one)", path=url)
        return parse_vessel(_toml(data, url), url, folder_name=vid), None
    except VesselConfigError as exc:
        return None, f"{'unknown_vessel' if data is None else 'invalid_vessel_toml'}: {exc}"
    except OSError as exc:
        return None, f"io_error: {url}: {exc}"


def _meta(data: bytes | None, url: str) -> tuple[TrialMeta, str | None]:
    """As ``scan._load_meta``: the sidecar (empty when absent) or the reason it is invalid."""
    if data is None:
        return TrialMeta(), None
    try:
        return parse_sidecar(_toml(data, url), url), None
    except VesselConfigError as exc:
        return TrialMeta(), f"invalid_sidecar: {exc}"


def scan_store(url: str, options: storage.StorageOptions | None = None,
               cache_dir: Path | None = None, formats_dir: Path | None = None) -> list[ArchiveEntry]:
    """Every object under the prefix ``url`` as ``ArchiveEntry`` (``path``: the object's URL;
    ``info``: its listing), classified as ``scan.scan_archive`` classifies the files of a
    folder. Raises ArchiveError when the prefix holds no object or the bucket is missing.

    Format files: ``formats_dir`` (``--formats DIR``, a folder the workers can read), then the
    built-in ones. The objects of ``ARCHIVE/formats/`` are not read from a store (a worker
    would need them on its own disk): each is in the ledger with role ``format``, rejected
    ``format_in_store`` naming ``--formats DIR`` instead."""
    root = url.rstrip("/")
    search = os.pathsep.join(str(d) for d in format_search_path(None, formats_dir))
    try:
        objects = storage.list_objects(root, options)
    except storage.StorageError as exc:
        raise ArchiveError(str(exc)) from None
    except PermissionError as exc:
        raise ArchiveError(f"{root}: the archive cannot be listed: {exc}") from None
    if not objects:
        raise ArchiveError(f"{root}: no object under this prefix (the archive is empty or the URL is wrong)")
    cache = ConfigCache(cache_dir, options)
    by_vessel: dict[str, list[tuple[str, storage.ObjectInfo]]] = {}
    entries: list[ArchiveEntry] = []
    for info in objects:
        rel = info.url[len(root) + 1:]
        if "/" not in rel:
            entries.append(ArchiveEntry(info.url, rel, "other", None, None, "-", info=info,
                                        reject=f"unknown_vessel: {rel}: not inside a vessel folder "
                                               f"(put trial logs in ARCHIVE/<vessel_id>/)"))
            continue
        by_vessel.setdefault(rel.split("/", 1)[0], []).append((rel, info))
    fmts = by_vessel.get(ARCHIVE_FORMATS, [])
    if fmts and not any(rel == f"{ARCHIVE_FORMATS}/vessel.toml" for rel, _ in fmts):
        del by_vessel[ARCHIVE_FORMATS]
        entries += [ArchiveEntry(info.url, rel, "format", None, None, "-", info=info,
                                 reject=f"format_in_store: {rel}: format files are not read from an object "
                                        f"store; pass the folder with --formats DIR") for rel, info in fmts]
    version_hash = hashlib.sha256(__version__.encode()).hexdigest()
    for vid in sorted(by_vessel):
        entries += _scan_vessel(root, vid, by_vessel[vid], version_hash, cache, search)
    cache.prune()
    return sorted(entries, key=lambda e: e.rel)


def _scan_vessel(root: str, vid: str, objects: list[tuple[str, storage.ObjectInfo]], version_hash: str,
                 cache: ConfigCache, search: str) -> list[ArchiveEntry]:
    """One vessel folder's entries, as ``scan._scan_vessel`` (the same roles, reasons, ids and
    config hashes)."""
    by_rel = dict(objects)
    vrel = f"{vid}/vessel.toml"
    vinfo = by_rel.get(vrel)
    vbytes = cache.get(vinfo) if vinfo is not None else None
    vessel, verr = _vessel(vbytes, f"{root}/{vrel}", vid)
    vbytes = vbytes or b""
    entries: list[ArchiveEntry] = []
    logs: list[tuple[str, storage.ObjectInfo, TrialMeta, str | None, bytes]] = []
    sidecars: list[tuple[str, storage.ObjectInfo]] = []
    for rel, info in objects:
        p = PurePosixPath(rel)
        if rel == vrel:
            entries.append(ArchiveEntry(info.url, rel, "vessel_config", vid, None,
                                        hashlib.sha256(vbytes).hexdigest(), vessel, verr, info=info))
            continue
        if p.suffix.lower() == ".toml":
            sidecars.append((rel, info))
            continue
        srel = str(p.with_suffix(".toml"))
        sinfo = by_rel.get(srel)
        sbytes = cache.get(sinfo) if sinfo is not None else None
        meta, merr = _meta(sbytes, f"{root}/{srel}")
        if p.suffix.lower() in TRIAL_SUFFIXES or meta.format:
            logs.append((rel, info, meta, merr, sbytes or b""))
            continue
        entries.append(ArchiveEntry(info.url, rel, "other", vid, None, version_hash, info=info,
                                    reject=f"not_a_trial_log: {rel}: '{p.suffix or p.name}' is not a trial-log "
                                           f"type (known: {', '.join(TRIAL_SUFFIXES)}, or any file whose "
                                           f"sidecar names a format); it takes no trial id"))
    in_vessel = lambda rel: rel[len(vid) + 1:]  # noqa: E731 - the path inside the vessel folder
    ids = assign_trial_ids([in_vessel(rel) for rel, *_ in logs])
    for rel, info, meta, merr, sbytes in logs:
        fmt_path = find_format(meta.format, search) if meta.format else None
        h = hashlib.sha256(vbytes + b"\0" + sbytes + b"\0" + bytes_or_empty(fmt_path) + b"\0"
                           + __version__.encode() + b"\0" + str(OUTPUT_LAYOUT).encode())
        entries.append(ArchiveEntry(info.url, rel, "trial", vid, ids[in_vessel(rel)], h.hexdigest(),
                                    vessel, verr, meta, merr, info=info, formats_dir=search))
    owned = {str(PurePosixPath(rel).with_suffix(".toml")) for rel, *_ in logs}
    for rel, info in sidecars:
        e = ArchiveEntry(info.url, rel, "sidecar", vid, None, hashlib.sha256(cache.get(info)).hexdigest(), info=info)
        if rel not in owned:
            e.reject = (f"orphan_sidecar: {rel}: no trial log named {PurePosixPath(rel).stem}.* beside it "
                        f"(trial logs: {', '.join(TRIAL_SUFFIXES)})")
        entries.append(e)
    return entries
