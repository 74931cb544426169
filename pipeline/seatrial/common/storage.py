"""Archives and outputs in object storage: ``s3://bucket/prefix`` URLs beside local paths.

The one place seatrial talks to an object store (S3 or an S3-compatible server), through
fsspec and s3fs (the ``s3`` extra, imported only for a URL). A local path never comes here:
callers test :func:`is_url` first, so the local code path is the one it always was.

What the rest of the code gets:

- :class:`StorageOptions`: ``--storage-option key=value`` as data that can cross to a worker;
  its ``repr`` never shows a value (credentials are never printed, logged or stored);
- :func:`list_objects`: every object under a prefix with its size, ETag and last-modified
  time (:class:`ObjectInfo`, shaped like ``os.stat_result`` for the ledger diff), from the
  store's listing alone: no object is read;
- :func:`read_pinned`: the bytes of one object, pinned to the ETag of the listing
  (``If-Match``), hashed (sha256) as they stream in, the length checked; a dropped connection
  resumes from the last byte (``Range`` with the same ``If-Match``); an object that changed
  since the listing raises :class:`ObjectChanged`, one that is gone ``FileNotFoundError``;
- :func:`sha256_pinned`: the same, hashing only (the driver's check of a changed ETag);
- :func:`put_bytes`: one ``PutObject`` with ``Content-MD5``: S3 stores the whole object or
  none (it never adds a partial object, and a body cut or corrupted on the way fails the MD5),
  so a run killed while writing leaves either the old object or the new one, never half;
- :func:`write_atomic`, :func:`exists`, :func:`read_bytes`, :func:`join`: the few operations
  the workers' outputs need, for a local path (``common.atomic``) and a URL alike.

Faults of a network store are retried with backoff and a bound: every request by botocore's
``standard`` retry mode (throttling ``SlowDown``/503, 500, 502, 504, dropped or refused
connections; at most ``BOTO_MAX_ATTEMPTS`` attempts per request, exponential backoff with
jitter, at most 20 s a wait), and a read whose body is cut after its headers by
:func:`retrying` (at most ``READ_ATTEMPTS`` reads, each resuming at the last byte received).
s3fs's own retry loop is set to one attempt, so the bounds do not multiply: a call makes at
most ``BOTO_MAX_ATTEMPTS`` requests (a read ``READ_ATTEMPTS`` times that).

Credentials and the endpoint come from the standard places (the environment,
``~/.aws/config`` and ``~/.aws/credentials``, an instance role) unless given as storage
options; docs/object_storage.md says what runs where.
"""

from __future__ import annotations

import base64
import hashlib
import logging
import os
import random
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict, TypeGuard

__all__ = ["BACKOFF_CAP_S", "BACKOFF_S", "BOTO_MAX_ATTEMPTS", "CHANGE_RETRIES", "CHUNK", "ObjectChanged", "ObjectInfo",
           "READ_ATTEMPTS", "Read", "S3FS_RETRIES", "SCHEMES", "StorageError", "StorageOptions", "delete", "exists",
           "filesystem", "head", "is_url", "join", "list_objects", "put_bytes", "read_bytes", "read_pinned", "retrying",
           "sha256_pinned", "split", "write_atomic"]

log = logging.getLogger(__name__)

SCHEMES = ("s3://",)
# botocore's standard mode: attempts per request, the first included (SEATRIAL_STORE_ATTEMPTS:
# fewer for tests that inject a permanent fault, more for a flaky store)
BOTO_MAX_ATTEMPTS = int(os.environ.get("SEATRIAL_STORE_ATTEMPTS", "5"))
S3FS_RETRIES = 1        # s3fs's own attempts per call: one (botocore retries the request; no product of bounds)
READ_ATTEMPTS = 4       # read_pinned: attempts of a read whose body was cut (each resumes where the last stopped)
CHANGE_RETRIES = 2      # worker: re-reads of an object that changed between listing and read
BACKOFF_S = 0.2         # first wait of retrying(); doubled each time, with jitter
BACKOFF_CAP_S = 5.0
CHUNK = 1 << 20         # bytes per streamed read


def is_url(location: object) -> TypeGuard[str]:
    """Whether ``location`` (a str or a path) is an object-store URL (``s3://...``)."""
    return isinstance(location, str) and location.startswith(SCHEMES)


class StorageError(OSError):
    """An object-store location that cannot be used (bad URL, missing extra, no bucket)."""


class ObjectChanged(OSError):
    """The object's ETag is no longer the one listed: it was overwritten since."""


# --------------------------------------------------------------------------- options

_BOOL_OPTIONS = {"anon", "use_ssl", "requester_pays", "version_aware"}
_CLIENT_OPTIONS = {"region_name", "verify"}  # passed to the botocore client


@dataclass(frozen=True)
class StorageOptions:
    """``--storage-option key=value`` pairs (s3fs's ``S3FileSystem`` keywords: ``endpoint_url``,
    ``key``, ``secret``, ``token``, ``profile``, ``anon``, ``region_name``, ...).

    Plain picklable data, so a job can carry it to a worker that has no AWS configuration of
    its own. Its ``repr`` and ``str`` list the keys only: a value (a secret) never reaches a
    log line, a traceback, the database or run_summary.json."""

    items: tuple[tuple[str, str], ...] = ()

    @classmethod
    def parse(cls, pairs: list[str] | None) -> StorageOptions:
        """From ``["key=value", ...]``; raises ValueError naming the malformed pair (not its value)."""
        items = []
        for i, p in enumerate(pairs or [], 1):
            key, sep, value = p.partition("=")
            key = key.strip()
            if not sep or not key:  # not echoed: it may be a secret pasted without its key
                raise ValueError(f"--storage-option expects KEY=VALUE: option {i} has no key before an '='")
            items.append((key, value))
        return cls(tuple(items))

    def kwargs(self) -> dict:
        """The keywords of ``S3FileSystem``: booleans parsed, client keys in ``client_kwargs``."""
        out: dict = {}
        for k, v in self.items:
            if k in _BOOL_OPTIONS:
                out[k] = v.strip().lower() in ("1", "true", "yes", "on")
            elif k in _CLIENT_OPTIONS:
                out.setdefault("client_kwargs", {})[k] = v
            else:
                out[k] = v
        return out

    def __repr__(self) -> str:
        return f"StorageOptions(keys={[k for k, _ in self.items]})"

    __str__ = __repr__


# --------------------------------------------------------------------------- the filesystem

_FS: dict = {}


def filesystem(options: StorageOptions | None = None):
    """The s3fs filesystem of ``options`` (one per process and options), with bounded retries
    and no listing cache (a long-lived worker must see the store as it is now)."""
    options = options or StorageOptions()
    fs = _FS.get(options)
    if fs is None:
        from seatrial.common.resources import import_extra

        s3fs = import_extra("s3fs", "s3", "an s3:// location")
        kw = options.kwargs()
        config = dict(kw.pop("config_kwargs", {}) or {})
        config.setdefault("retries", {"total_max_attempts": BOTO_MAX_ATTEMPTS, "mode": "standard"})
        fs = s3fs.S3FileSystem(use_listings_cache=False, skip_instance_cache=True, config_kwargs=config, **kw)
        fs.retries = S3FS_RETRIES  # a class attribute of S3FileSystem (attempts of _error_wrapper)
        _FS[options] = fs
    return fs


def split(url: str) -> tuple[str, str]:
    """``s3://bucket/a/b`` -> (``bucket``, ``a/b``). Refuses credentials in the URL."""
    if not is_url(url):
        raise StorageError(f"{url}: not an s3:// URL")
    rest = url[len("s3://"):]
    bucket, _, key = rest.partition("/")
    if not bucket or "@" in bucket or ":" in bucket:
        raise StorageError("an s3:// URL is s3://BUCKET/PREFIX (credentials never go in the URL: give them "
                           "in the environment, ~/.aws/credentials or --storage-option)")
    return bucket, key.strip("/")


def join(base, rel: str):
    """``base`` / ``rel``: a Path for a local base, a URL string for a URL."""
    if is_url(base):
        return base.rstrip("/") + "/" + rel.lstrip("/")
    return Path(base) / rel


def _run(fs, coro_fn, *args):
    from fsspec.asyn import sync

    return sync(fs.loop, coro_fn, *args)


# --------------------------------------------------------------------------- retry

def _retryable(exc: BaseException) -> bool:
    """Transient faults of a read: a cut body, a dropped or refused connection, a timeout."""
    if isinstance(exc, (FileNotFoundError, PermissionError, ObjectChanged, IsADirectoryError)):
        return False
    names = {c.__name__ for c in type(exc).__mro__}
    return bool(names & {"ClientPayloadError", "IncompleteRead", "ClientConnectionError", "ServerDisconnectedError",
                         "TimeoutError", "ConnectionError", "EndpointConnectionError", "ReadTimeoutError",
                         "ConnectTimeoutError", "ResponseStreamingError", "HTTPClientError", "ShortRead"})


def retrying(fn: Callable, attempts: int = READ_ATTEMPTS, what: str = "request"):
    """``fn()``, retried on transient faults (``_retryable``) at most ``attempts`` times in
    all, waiting ``BACKOFF_S * 2**i`` (capped at ``BACKOFF_CAP_S``, jittered) between tries;
    the last failure raised as an OSError (botocore's and aiohttp's own exceptions too)."""
    for i in range(attempts):
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - filtered by _retryable
            if i == attempts - 1 or not _retryable(exc):
                if isinstance(exc, OSError):
                    raise
                # botocore's and aiohttp's own exceptions, as the OSError the callers handle
                raise OSError(f"{what}: {type(exc).__name__}: {exc}") from exc
            wait = min(BACKOFF_CAP_S, BACKOFF_S * 2 ** i) * (0.5 + random.random() / 2)
            log.debug("%s: %s (attempt %d of %d), retrying in %.2f s", what, type(exc).__name__, i + 1,
                      attempts, wait)
            time.sleep(wait)
    raise AssertionError("unreachable")  # pragma: no cover


def _translate(exc: BaseException, url: str) -> BaseException:
    """s3fs's translation of a precondition failure (412, an OSError EINVAL 'pre-conditions')
    as ObjectChanged; other exceptions as they are."""
    text = str(exc)
    if isinstance(exc, OSError) and ("pre-conditions" in text or "PreconditionFailed" in text):
        return ObjectChanged(f"{url}: the object changed since it was listed")
    return exc


# --------------------------------------------------------------------------- listing

@dataclass(frozen=True)
class ObjectInfo:
    """What the store's listing says of one object, named like ``os.stat_result``'s fields
    (``st_size`` [bytes], ``st_mtime_ns`` [ns since 1970, from LastModified]) so the ledger
    diff reads a listing entry as it reads a stat; ``etag`` without its quotes."""

    url: str
    st_size: int
    st_mtime_ns: int
    etag: str


def _info_of(url: str, d: dict) -> ObjectInfo:
    lm = d.get("LastModified")
    mtime_ns = int(lm.timestamp() * 1_000_000_000) if lm is not None and hasattr(lm, "timestamp") else 0
    return ObjectInfo(url=url, st_size=int(d.get("size", d.get("Size", 0)) or 0), st_mtime_ns=mtime_ns,
                      etag=str(d.get("ETag", "")).strip('"'))


def list_objects(url: str, options: StorageOptions | None = None) -> list[ObjectInfo]:
    """Every object under the prefix ``url`` (recursively), sorted by URL, from the listing
    alone (ListObjectsV2, 1000 keys a page). Keys ending in ``/`` (folder markers) are left
    out. Raises StorageError when the bucket does not exist."""
    fs = filesystem(options)
    bucket, prefix = split(url)
    root = f"{bucket}/{prefix}".rstrip("/")
    try:
        found = retrying(lambda: fs.find(root, detail=True), attempts=1, what=f"list {url}")
    except FileNotFoundError:
        raise StorageError(f"{url}: no such bucket or prefix") from None
    out = []
    for name, d in found.items():
        if name.endswith("/") or d.get("type") == "directory":
            continue
        out.append(_info_of("s3://" + name, d))
    return sorted(out, key=lambda i: i.url)


def head(url: str, options: StorageOptions | None = None) -> ObjectInfo:
    """The object's current size, ETag and last-modified time (one HEAD). FileNotFoundError
    when it is gone."""
    fs = filesystem(options)
    bucket, key = split(url)

    async def go():
        return await fs._call_s3("head_object", Bucket=bucket, Key=key)

    r = retrying(lambda: _run(fs, go), attempts=1, what=f"head {url}")
    return ObjectInfo(url=url, st_size=int(r.get("ContentLength", 0)),
                      st_mtime_ns=int(r["LastModified"].timestamp() * 1e9) if r.get("LastModified") else 0,
                      etag=str(r.get("ETag", "")).strip('"'))


def exists(target, options: StorageOptions | None = None) -> bool:
    """Whether the file or object ``target`` exists."""
    if not is_url(target):
        return Path(target).is_file()
    try:
        head(target, options)
        return True
    except FileNotFoundError:
        return False


# --------------------------------------------------------------------------- reading

@dataclass
class Read:
    """The bytes of one object as read (``data`` None when only hashed), their sha256 (hex),
    and the object's size, ETag and last-modified time at the read."""

    data: bytes | None
    sha256: str
    info: ObjectInfo


class _ReadState(TypedDict):
    """What ``read_pinned``'s retried GETs share: bytes received, the pinned ETag, the
    Content-Length and LastModified [ns] of the first response (None/0 until it came)."""

    got: int
    etag: str | None
    total: int | None
    mtime_ns: int


def read_pinned(url: str, etag: str | None, options: StorageOptions | None = None,
                keep: bool = True) -> Read:
    """The object ``url`` as it was when listed with ``etag`` (``If-Match``; ``None``: the
    current version, pinned to the ETag of the first response), streamed in chunks into a
    sha256, its length checked against ``Content-Length``. A body cut on the way resumes from
    the last byte received (``Range``, same ``If-Match``, ``retrying``): the bytes returned
    are one version of the object, whole, or an exception: ``ObjectChanged`` (overwritten
    since the listing), ``FileNotFoundError`` (deleted), an OSError after the retries.
    ``keep=False`` hashes without keeping the bytes (memory bounded by one chunk)."""
    fs = filesystem(options)
    bucket, key = split(url)
    h = hashlib.sha256()
    parts: list[bytes] = []
    state: _ReadState = {"got": 0, "etag": etag, "total": None, "mtime_ns": 0}

    async def go():
        kw = {"Bucket": bucket, "Key": key}
        if state["etag"]:
            kw["IfMatch"] = f'"{state["etag"]}"'
        if state["got"]:
            kw["Range"] = f"bytes={state['got']}-"
        resp = await fs._call_s3("get_object", **kw)
        body = resp["Body"]
        try:
            if state["etag"] is None:
                state["etag"] = str(resp.get("ETag", "")).strip('"')
            if state["total"] is None:
                state["total"] = int(resp.get("ContentLength", 0))
                lm = resp.get("LastModified")
                state["mtime_ns"] = int(lm.timestamp() * 1e9) if lm is not None else 0
            while True:
                chunk = await body.read(CHUNK)
                if not chunk:
                    break
                h.update(chunk)
                if keep:
                    parts.append(chunk)
                state["got"] += len(chunk)
        finally:
            body.close()
        if state["got"] < state["total"]:
            raise _ShortRead(f"{url}: {state['got']} of {state['total']} bytes received")

    def once():
        try:
            _run(fs, go)
        except Exception as exc:  # noqa: BLE001 - translated, then retried or raised
            raise _translate(exc, url) from exc

    retrying(once, what=f"get {url}")
    info = ObjectInfo(url=url, st_size=state["got"], st_mtime_ns=state["mtime_ns"], etag=state["etag"] or "")
    return Read(data=b"".join(parts) if keep else None, sha256=h.hexdigest(), info=info)


class _ShortRead(ConnectionError):
    """The body ended before Content-Length bytes (a dropped connection): resumed."""


def sha256_pinned(url: str, etag: str | None, options: StorageOptions | None = None) -> str:
    """The sha256 (hex) of the object's version ``etag``, streamed (``read_pinned``, not kept)."""
    return read_pinned(url, etag, options, keep=False).sha256


def read_bytes(target, options: StorageOptions | None = None) -> bytes:
    """The whole content of a file or object (its current version)."""
    if not is_url(target):
        return Path(target).read_bytes()
    data = read_pinned(target, None, options).data
    assert data is not None  # keep=True (the default) keeps the bytes
    return data


# --------------------------------------------------------------------------- writing

def put_bytes(url: str, data: bytes, options: StorageOptions | None = None) -> None:
    """Store ``data`` at ``url`` in one ``PutObject`` with its ``Content-MD5``: the object is
    replaced whole or not at all (S3 never adds a partial object; a body cut on the way fails
    the length or the MD5 and stores nothing). Retried on transient faults by botocore (a PUT
    is idempotent); an OSError after the last attempt."""
    fs = filesystem(options)
    bucket, key = split(url)
    md5 = base64.b64encode(hashlib.md5(data).digest()).decode()  # noqa: S324 - S3's integrity check, not security

    async def go():
        await fs._call_s3("put_object", Bucket=bucket, Key=key, Body=data, ContentMD5=md5)

    retrying(lambda: _run(fs, go), attempts=1, what=f"put {url}")


def delete(url: str, options: StorageOptions | None = None) -> None:
    """Delete one object (no error when it is gone)."""
    fs = filesystem(options)
    bucket, key = split(url)

    async def go():
        await fs._call_s3("delete_object", Bucket=bucket, Key=key)

    retrying(lambda: _run(fs, go), attempts=1, what=f"delete {url}")


def write_atomic(target, write_fn: Callable[[Path], object], options: StorageOptions | None = None):
    """``write_fn(tmp)`` writes the whole file at a local ``tmp``; then it becomes ``target``
    atomically: for a local path by ``common.atomic.atomic_write`` (temporary sibling +
    rename), for a URL by one ``put_bytes`` of the file (the temporary file is in the
    worker's own temporary folder and deleted). Returns ``target``."""
    if not is_url(target):
        from seatrial.common.atomic import atomic_write

        return atomic_write(target, write_fn)
    fd, name = tempfile.mkstemp(prefix=".seatrial-", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        tmp.unlink()  # writers expect to create the file (some refuse an existing one)
        write_fn(tmp)
        put_bytes(target, tmp.read_bytes(), options)
    finally:
        tmp.unlink(missing_ok=True)
    return target
