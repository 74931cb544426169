"""Writers of the raw formats of ARCHITECTURE.md "Raw formats" (split out of seatrial.sim.simulate).

:func:`write_nmea_tag`, :func:`write_nmea_iso`, :func:`write_nmea_bare`,
:func:`write_canonical_csv`, :func:`write_bridgelog_eu`, plus
:func:`write_vessel_toml` and :func:`write_sidecar`. Each writes a temporary
name in the same folder and renames it. Lines are built column-wise with
pyarrow string kernels and NMEA checksums by one ``np.bitwise_xor.reduceat``
(no per-line Python), so a 15-minute 10 Hz trial takes milliseconds.

They take a :class:`seatrial.sim.simulate.TrialRecord`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from seatrial.common.atomic import write_bytes_atomic

if TYPE_CHECKING:
    from seatrial.sim.simulate import TrialRecord

__all__ = ["BRIDGELOG_HEADER", "DECIMALS", "DEFAULT_TALKERS", "WRITERS", "write_bridgelog_eu", "write_canonical_csv",
           "write_nmea_bare", "write_nmea_iso", "write_nmea_tag", "write_sidecar", "write_vessel_toml"]

# written precision (decimals) of each logged quantity, shared by all writers
DECIMALS = {"heading": 2, "rudder": 1, "rot": 1, "speed": 2, "cog": 1}
DEFAULT_TALKERS = {"HDT": "HE", "ROT": "HE", "RSA": "AG", "RMC": "GP", "VTG": "GP", "ZDA": "GP", "HTD": "AG"}


# --------------------------------------------------------------------------- string kernels

_HEX = pa.array([f"{i:02X}" for i in range(256)])


def _s(x) -> pa.Array:
    return x if isinstance(x, pa.Array) else pa.array(x)


def _join(*parts, sep: str = "") -> pa.Array:
    """Element-wise concatenation of string arrays / python str scalars."""
    # pyarrow-stubs types *strings as all arrays or all scalars of one type; the kernel takes
    # str scalars and string arrays mixed, the separator last
    return pc.binary_join_element_wise(*parts, sep)  # type: ignore[call-overload]  # stub limit (above)


def _fixed(x: np.ndarray, decimals: int, int_width: int = 0) -> pa.Array:
    """Fixed-point decimal strings of ``x`` ("-12.3"), vectorised.

    ``int_width`` left-pads the integer part with zeros (NMEA ddmm / dddmm).
    """
    scale = 10 ** decimals
    v = np.rint(np.asarray(x, dtype=float) * scale).astype(np.int64)
    neg = v < 0
    a = np.abs(v)
    ip = pc.cast(pa.array(a // scale), pa.string())
    if int_width:
        ip = pc.utf8_lpad(ip, width=int_width, padding="0")
    if decimals:
        fp = pc.utf8_lpad(pc.cast(pa.array(a % scale), pa.string()), width=decimals, padding="0")
        out = _join(ip, ".", fp)
    else:
        out = ip
    if neg.any():
        out = pc.if_else(pa.array(neg), _join("-", out), out)
    return out


def _string_buffers(arr: pa.Array) -> tuple[np.ndarray, pa.Buffer]:
    """The int32 offsets (``len(arr) + 1``, from ``arr.offset``) and the data buffer of a string array."""
    _, offsets, data = arr.buffers()
    if offsets is None or data is None:  # a string array always has both (even when empty)
        raise ValueError(f"not a string array: {arr.type}")
    n = len(arr)
    return np.frombuffer(memoryview(offsets), dtype=np.int32)[arr.offset:arr.offset + n + 1], data


def _xor_checksum_hex(bodies: pa.Array) -> pa.Array:
    """NMEA checksum (XOR of the bytes between $ and *) as two upper hex digits."""
    bodies = pa.array(bodies, type=pa.string()) if not isinstance(bodies, pa.Array) else bodies
    if isinstance(bodies, pa.ChunkedArray):
        bodies = bodies.combine_chunks()
    bodies = pc.cast(bodies, pa.string())
    off, buf = _string_buffers(bodies)
    data = np.frombuffer(memoryview(buf), dtype=np.uint8)[:off[-1]]
    if np.any(np.diff(off) == 0):
        raise ValueError("empty NMEA body")
    cs = np.bitwise_xor.reduceat(data, off[:-1].astype(np.int64))
    return pc.take(_HEX, pa.array(cs.astype(np.int32), type=pa.int32()))


def _sentence(body: pa.Array) -> pa.Array:
    return _join("$", body, "*", _xor_checksum_hex(body))


def _write_atomic(path: Path, data: bytes) -> None:
    write_bytes_atomic(path, data)


def _lines_bytes(lines: pa.Array, eol: str) -> bytes:
    joined = _join(lines, eol)
    if isinstance(joined, pa.ChunkedArray):
        joined = joined.combine_chunks()
    off, data = _string_buffers(joined)
    return data.to_pybytes()[off[0]:off[-1]]


def _interleave(groups: list[tuple[np.ndarray, pa.Array]]) -> pa.Array:
    """Merge line arrays by sort key (stable: ties keep the group order)."""
    keys = np.concatenate([g[0] for g in groups])
    lines = pa.concat_arrays([pc.cast(g[1], pa.string()) for g in groups])
    order = np.argsort(keys, kind="stable")
    return pc.take(lines, pa.array(order, type=pa.int64()))


def _fix_indices(rec: TrialRecord) -> np.ndarray:
    """Samples that carry a 1 Hz fix: the first sample of each whole second."""
    ms = rec.unix_ms
    sec = ms // 1000
    first = np.concatenate([[True], sec[1:] != sec[:-1]])
    return np.nonzero(first)[0]


def _hhmmss(ms: np.ndarray) -> pa.Array:
    day_ms = np.mod(ms, 86_400_000)
    hh, mm = day_ms // 3_600_000, (day_ms // 60_000) % 60
    ss = (day_ms % 60_000) / 1000.0
    return _join(_fixed(hh, 0, 2), _fixed(mm, 0, 2), _fixed(ss, 2, 2))


def _date_parts(ms: np.ndarray):
    d = ms.astype("datetime64[ms]").astype("datetime64[D]")
    y = d.astype("datetime64[Y]").astype(int) + 1970
    mo = d.astype("datetime64[M]").astype(int) % 12 + 1
    dd = (d - d.astype("datetime64[M]")).astype(int) + 1
    return y, mo, dd


def _latlon_fields(lat: np.ndarray, lon: np.ndarray):
    def one(x, width):
        a = np.abs(x)
        deg = np.floor(a)
        minutes = np.round((a - deg) * 60.0, 4)
        carry = minutes >= 60.0
        deg, minutes = np.where(carry, deg + 1, deg), np.where(carry, 0.0, minutes)
        return _join(_fixed(deg, 0, width), _fixed(minutes, 4, 2))
    ns = pc.if_else(pa.array(lat < 0), "S", "N")
    ew = pc.if_else(pa.array(lon < 0), "W", "E")
    return one(lat, 2), ns, one(lon, 3), ew


def _talk(talkers: dict | None, key: str) -> str:
    return (talkers or {}).get(key, DEFAULT_TALKERS[key])


def _sample_sentences(rec: TrialRecord, talkers: dict | None) -> list[pa.Array]:
    """HDT, ROT, RSA sentences (with $ and checksum) for every sample."""
    hdg = _fixed(np.mod(np.round(rec.heading_deg, DECIMALS["heading"]), 360.0), DECIMALS["heading"])
    hdt = _sentence(_join(_talk(talkers, "HDT") + "HDT", hdg, "T", sep=","))
    rot = _sentence(_join(_talk(talkers, "ROT") + "ROT", _fixed(rec.rot_deg_min, DECIMALS["rot"]), "A", sep=","))
    rsa = _sentence(_join(_talk(talkers, "RSA") + "RSA", _fixed(rec.rudder_deg, DECIMALS["rudder"]),
                          "A,,V", sep=","))
    return [hdt, rot, rsa]


def _fix_sentences(rec: TrialRecord, idx: np.ndarray, talkers: dict | None, *, vtg: bool = True,
                   zda: bool = False) -> list[pa.Array]:
    """RMC (+ VTG, + ZDA) sentences at the samples ``idx``."""
    ms = rec.unix_ms[idx]
    hms = _hhmmss(ms)
    y, mo, dd = _date_parts(ms)
    ddmmyy = _join(_fixed(dd, 0, 2), _fixed(mo, 0, 2), _fixed(y % 100, 0, 2))
    la, ns, lo, ew = _latlon_fields(rec.lat_deg[idx], rec.lon_deg[idx])
    sog = _fixed(rec.speed_kn[idx], DECIMALS["speed"])
    cog = _fixed(np.mod(np.round(rec.cog_deg[idx], 1), 360.0), DECIMALS["cog"])
    out = [_sentence(_join(_talk(talkers, "RMC") + "RMC", hms, "A", la, ns, lo, ew, sog, cog, ddmmyy,
                           "", "", "A", sep=","))]
    if zda:
        out.append(_sentence(_join(_talk(talkers, "ZDA") + "ZDA", hms, _fixed(dd, 0, 2), _fixed(mo, 0, 2),
                                   _fixed(y, 0, 4), "00", "00", sep=",")))
    if vtg:
        kmh = _fixed(rec.speed_kn[idx] * 1.852, 2)
        out.append(_sentence(_join(_talk(talkers, "VTG") + "VTG", cog, "T", "", "M", sog, "N", kmh,
                                   "K", "A", sep=",")))
    if rec.set_heading_deg is not None:  # the autopilot's data (IEC 61162-1 HTD), heading control
        out.append(_htd_sentences(rec, idx, talkers))
    return out


def _htd_sentences(rec: TrialRecord, idx: np.ndarray, talkers: dict | None) -> pa.Array:
    """HTD at the samples ``idx``: no override (V), stand-alone heading control (S), turn mode
    not controlled (N), heading-to-steer (field 10) = the set heading, reference true (T),
    statuses A, vessel heading (field 17)."""
    if rec.set_heading_deg is None:
        raise ValueError("HTD sentences need a record that logs the set heading (set_heading_deg)")
    seth = _fixed(np.mod(np.round(rec.set_heading_deg[idx], 1), 360.0), 1)
    hdg = _fixed(np.mod(np.round(rec.heading_deg[idx], 1), 360.0), 1)
    return _sentence(_join(_talk(talkers, "HTD") + "HTD", "V", "", "", "S", "N", "", "", "", "", seth,
                           "", "", "T", "A", "A", "A", hdg, sep=","))


def _nmea_lines(rec: TrialRecord, talkers: dict | None, prefix_fn) -> pa.Array:
    """All lines of a timed NMEA file; ``prefix_fn(idx) -> pa.Array`` gives each line's time prefix."""
    n = rec.t.size
    k = np.arange(n)
    fix = _fix_indices(rec)
    groups = []
    samp = _sample_sentences(rec, talkers)
    pre_all = prefix_fn(k)
    for j, s in enumerate(samp):
        groups.append((k * 8 + j, _join(pre_all, s)))
    pre_fix = pc.take(pre_all, pa.array(fix))
    for j, s in enumerate(_fix_sentences(rec, fix, talkers)):
        groups.append((fix * 8 + 3 + j, _join(pre_fix, s)))
    return _interleave(groups)


def _tag_prefix(rec: TrialRecord, tag_time: str):
    ms = rec.unix_ms

    def fn(idx):
        m = ms[idx]
        if tag_time == "ms":
            tstr = pc.cast(pa.array(m), pa.string())
        else:
            tstr = _join(pc.cast(pa.array(m // 1000), pa.string()), ".",
                         pc.utf8_lpad(pc.cast(pa.array(m % 1000), pa.string()), width=3, padding="0"))
        body = _join("c:", tstr)
        return _join("\\", body, "*", _xor_checksum_hex(body), "\\")
    return fn


def _iso(ms: np.ndarray, fmt: str = "%Y-%m-%dT%H:%M:%S") -> pa.Array:
    """UTC strings with milliseconds ("...:SS.fff") from Unix ms.

    strftime runs once per distinct second; the milliseconds are appended.
    """
    ms = np.asarray(ms, dtype=np.int64)
    sec = ms // 1000
    uniq, inv = np.unique(sec, return_inverse=True)
    whole = pc.strftime(pa.array((uniq * 1000).astype("datetime64[ms]").astype("datetime64[s]")), format=fmt)
    frac = pc.utf8_lpad(pc.cast(pa.array(ms - sec * 1000), pa.string()), width=3, padding="0")
    return _join(pc.take(whole, pa.array(inv, type=pa.int64())), ".", frac)


def write_nmea_tag(path, rec: TrialRecord, *, talkers: dict | None = None, tag_time: str = "s",
                   eol: str = "\r\n") -> Path:
    """NMEA 0183 with NMEA-4 TAG blocks (``.nmea``): ``\\c:<unix s.fff>*hh\\$HEHDT,...*hh``.

    HDT, ROT, RSA at every sample; RMC and VTG at 1 Hz. ``tag_time`` "s"
    (seconds with 3 decimals) or "ms" (integer milliseconds). The TAG checksum
    covers ``c:<time>``.
    """
    if tag_time not in ("s", "ms"):
        raise ValueError(f"Parameter `tag_time`: 's' or 'ms', got {tag_time!r}")
    lines = _nmea_lines(rec, talkers, _tag_prefix(rec, tag_time))
    _write_atomic(Path(path), _lines_bytes(lines, eol))
    return Path(path)


def write_nmea_iso(path, rec: TrialRecord, *, talkers: dict | None = None, eol: str = "\n") -> Path:
    """NMEA with a leading ISO-8601 UTC time (``.log``): ``2026-03-02T10:00:00.100Z $HEHDT,...*hh``."""
    ms = rec.unix_ms
    iso = _join(_iso(ms), "Z ")
    lines = _nmea_lines(rec, talkers, lambda idx: pc.take(iso, pa.array(idx, type=pa.int64())))
    _write_atomic(Path(path), _lines_bytes(lines, eol))
    return Path(path)


def write_nmea_bare(path, rec: TrialRecord, *, talkers: dict | None = None, eol: str = "\r\n") -> Path:
    """Bare NMEA (``.txt``) timed only by RMC (hhmmss.ss, ddmmyy) and ZDA fixes at 1 Hz.

    At each fix sample: RMC, ZDA, then HDT, ROT, RSA of that sample; the other
    samples' HDT, ROT, RSA follow until the next fix (ingest spreads them evenly).
    """
    n = rec.t.size
    k = np.arange(n)
    fix = _fix_indices(rec)
    groups = [(fix * 8 + j, s) for j, s in enumerate(_fix_sentences(rec, fix, talkers, vtg=False, zda=True))]
    groups += [(k * 8 + 3 + j, s) for j, s in enumerate(_sample_sentences(rec, talkers))]
    _write_atomic(Path(path), _lines_bytes(_interleave(groups), eol))
    return Path(path)


def write_canonical_csv(path, rec: TrialRecord) -> Path:
    """Canonical CSV: ``timestamp,heading_deg,rudder_deg,rot_deg_min,sog_kn`` (ISO UTC, 'Z')."""
    cols = [_join(_iso(rec.unix_ms), "Z"),
            _fixed(np.mod(np.round(rec.heading_deg, DECIMALS["heading"]), 360.0), DECIMALS["heading"]),
            _fixed(rec.rudder_deg, DECIMALS["rudder"]), _fixed(rec.rot_deg_min, DECIMALS["rot"]),
            _fixed(rec.speed_kn, DECIMALS["speed"])]
    header = b"timestamp,heading_deg,rudder_deg,rot_deg_min,sog_kn"
    if rec.set_heading_deg is not None:  # the autopilot's set heading, when the record logs it
        cols.append(_fixed(np.mod(np.round(rec.set_heading_deg, 1), 360.0), 1))
        header += b",set_heading_deg"
    body = _lines_bytes(_join(*cols, sep=","), "\n")
    _write_atomic(Path(path), header + b"\n" + body)
    return Path(path)


BRIDGELOG_HEADER = "Zeit;Kurs [°];Ruderlage [°];Drehrate [°/min];Fahrt [kn]"


def write_bridgelog_eu(path, rec: TrialRecord, *, vessel_name: str = "MS Beispiel") -> Path:
    """bridgelog_eu export: 2 title lines, header, ``;``, decimal comma, ``DD.MM.YYYY HH:MM:SS,fff``.

    Rudder is written positive = PORT (the value written is -rudder_deg); UTF-8.
    """
    def dc(arr):
        return pc.replace_substring(arr, ".", ",")
    ts = pc.replace_substring(_iso(rec.unix_ms, "%d.%m.%Y %H:%M:%S"), ".", ",")
    # the date part also has dots: restore them (only the last "." is the decimal one)
    ts = pc.replace_substring_regex(ts, r"^(\d\d),(\d\d),(\d{4})", r"\1.\2.\3")
    cols = [ts,
            dc(_fixed(np.mod(np.round(rec.heading_deg, DECIMALS["heading"]), 360.0), DECIMALS["heading"])),
            dc(_fixed(-rec.rudder_deg, DECIMALS["rudder"])), dc(_fixed(rec.rot_deg_min, DECIMALS["rot"])),
            dc(_fixed(rec.speed_kn, DECIMALS["speed"]))]
    start = rec.start.strftime("%d.%m.%Y %H:%M:%S")
    head = (f"Brueckenlogger BL-400 Datenexport\nSchiff: {vessel_name}; Beginn: {start} UTC\n"
            f"{BRIDGELOG_HEADER}\n").encode("utf-8")
    _write_atomic(Path(path), head + _lines_bytes(_join(*cols, sep=";"), "\n"))
    return Path(path)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml(d: dict, comments: dict | None = None) -> str:
    lines, tables = [], []
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            c = f"  # {comments[k]}" if comments and k in comments else ""
            lines.append(f"{k} = {_toml_value(v)}{c}")
    for name, tab in tables:
        items = {k: v for k, v in tab.items() if v is not None}
        if items:
            lines.append("")
            lines.append(f"[{name}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in items.items())
    return "\n".join(lines) + "\n"


def write_vessel_toml(path, vessel: dict, *, header: str | None = None) -> Path:
    """vessel.toml (keys of docs/conventions.md §3; nested dicts become tables, None is omitted)."""
    text = (f"# {header}\n" if header else "") + _toml(vessel)
    _write_atomic(Path(path), text.encode("utf-8"))
    return Path(path)


def write_sidecar(path, meta: dict) -> Path:
    """Trial sidecar ``<trial_id>.toml`` (keys of seatrial.vessel.TrialMeta)."""
    _write_atomic(Path(path), _toml(meta).encode("utf-8"))
    return Path(path)


#: format -> (writer, file extension); the writers' keyword options differ (talkers, vessel_name, ...)
WRITERS: dict[str, tuple[Callable[..., Path], str]] = {
    "nmea_tag": (write_nmea_tag, "nmea"),
    "nmea_iso": (write_nmea_iso, "log"),
    "nmea_bare": (write_nmea_bare, "txt"),
    "csv": (write_canonical_csv, "csv"),
    "bridgelog_eu": (write_bridgelog_eu, "csv"),
}
