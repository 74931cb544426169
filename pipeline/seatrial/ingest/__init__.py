"""Ingest stage: one raw trial file -> the canonical frame (ARCHITECTURE.md "Contracts").

``ingest_file(path, vessel, meta, formats_dir=None) -> IngestResult``. The
reader is chosen by the sidecar's ``format = "NAME"`` (a file in
``schemas/formats/``), else by the suffix: ``.nmea``/``.log``/``.txt`` NMEA 0183
(time from TAG blocks, ISO prefixes or RMC/ZDA fixes, detected from the
content), ``.csv`` the canonical CSV. Anything else, including ``.dat`` without
a named format, is ``unsupported_type``.

The file is read as a stream (:class:`~seatrial.ingest.source.LogSource`): UTF-16 text
(with a BOM, or ASCII text with every other byte NUL) is decoded to UTF-8 piece by piece and a
UTF-8 BOM is dropped; the first 64 KiB decide an empty or binary file without the rest being
read; a file beyond the size limit (``max_bytes``, default ``DEFAULT_MAX_LOG_BYTES``) is
rejected ``too_large``; NMEA is parsed chunk by chunk (``nmea.parse_nmea_chunks``). Every
reader takes CRLF, CR and LF line ends in any mix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from seatrial.common.errors import TrialDataError
from seatrial.common.names import CSV_SUFFIXES, NMEA_SUFFIXES
from seatrial.ingest import wind
from seatrial.ingest.formats import load_format
from seatrial.ingest.nmea import NmeaParse, parse_nmea_chunks
from seatrial.ingest.normalize import RawSignals, normalize
from seatrial.ingest.source import DEFAULT_MAX_LOG_BYTES, LogSource
from seatrial.ingest.tabular import TabularRead, read_canonical_csv, read_with_format
from seatrial.physics.units import KNOT
from seatrial.vessel import TrialMeta, Vessel

__all__ = ["MAX_BAD_FRACTION", "IngestResult", "ingest_file"]

MAX_BAD_FRACTION = 0.5  # more bad lines than this: too_few_valid_lines


@dataclass
class IngestResult:
    """Canonical frame of one trial plus what the ledger records about the file.

    ``source_format``: ``nmea_tag`` | ``nmea_iso`` | ``nmea_rmc`` | ``canonical_csv``
    | the format-file name; ``lines_total``/``lines_bad``: non-empty lines (NMEA)
    or data rows (tabular), and those dropped as invalid; ``sample_rate_hz`` [Hz]:
    1 / median sample interval.
    """

    frame: pd.DataFrame
    source_format: str
    lines_total: int
    lines_bad: int
    sample_rate_hz: float
    warnings: list[str] = field(default_factory=list)


def _resample(t_target: np.ndarray, t_sig: np.ndarray, v_sig: np.ndarray, angle: bool = False,
              cache: dict | None = None) -> np.ndarray | None:
    """Values of a signal at ``t_target`` [s], linear in time; NaN farther than 3 intervals from a sample.

    ``cache`` (a dict kept by the caller) keeps the far-from-a-sample mask of a time base
    whose samples are all finite, for the next signal on the same ``t_sig`` array.
    """
    fin = np.isfinite(t_sig) & np.isfinite(v_sig)
    if not fin.any():
        return None
    every = bool(fin.all())
    ts, vs = (t_sig, v_sig) if every else (t_sig[fin], v_sig[fin])
    d = np.diff(ts)
    if not (d >= 0).all():
        order = np.argsort(ts, kind="stable")
        ts, vs = ts[order], vs[order]
        d = np.diff(ts)
    if angle:
        vs = np.unwrap(vs, period=360.0)
    if ts.shape == t_target.shape and (d > 0).all() and np.array_equal(ts, t_target):
        # logged at the target instants (ROT and RSA with the HDT stamps): the values themselves
        return np.mod(vs, 360.0) if angle else vs.copy()
    out = np.interp(t_target, ts, vs)
    if angle:
        out = np.mod(out, 360.0)
    key = (id(t_sig), id(t_target))
    far = cache.get(key) if (cache is not None and every) else None
    if far is None:
        d = d[d > 0]
        tol = 3.0 * float(np.median(d)) if d.size else 1e-6
        k = np.searchsorted(ts, t_target)
        left = ts[np.clip(k - 1, 0, ts.size - 1)]
        right = ts[np.clip(k, 0, ts.size - 1)]
        dist = np.minimum(np.abs(t_target - left), np.abs(right - t_target))
        far = ~(dist <= tol)
        if cache is not None and every:
            cache[key] = far
    out[far] = np.nan
    return out


def nmea_signals(parse: NmeaParse, path: str) -> RawSignals:
    """Signals of a parsed NMEA log at the heading instants (other sentences interpolated).

    Heading from HDT (THS when there is no HDT); rudder from RSA; yaw rate from
    ROT [deg/min] / 60; SOG/COG from VTG (RMC when there is no VTG); STW from
    VHW; position from RMC and GGA; wind from MWV and MWD (seatrial.ingest.wind). Speeds
    converted from knots to m/s.
    """
    s = parse.sentences
    if parse.time_source is None:
        raise TrialDataError("no time source: no TAG block times, no ISO-8601 prefixes and fewer than "
                             "two RMC/ZDA fixes with a date", path=path, field="time",
                             reason="no_time_source")
    head_src = "HDT" if np.isfinite(s["HDT"]["heading_deg"]).any() else "THS"
    h = s[head_src]
    t = h["time_s"]
    if not np.isfinite(h["heading_deg"]).any():
        head_src = "HDT/THS"
    fields = {"heading_deg": f"{head_src} heading", "rudder_deg": "RSA rudder",
              "yaw_rate_deg_s": "ROT rate of turn", "time": f"{parse.time_source} time"}

    cache: dict = {}  # the far-from-a-sample masks of the time bases (VTG: SOG and COG; RMC+GGA)

    def at(name: str, key: str, angle: bool = False):
        d = s[name]
        if d["line"].size == 0:
            return None
        return _resample(t, d["time_s"], d[key], angle=angle, cache=cache)

    rot = at("ROT", "rot_deg_min")
    sog = at("VTG", "sog_kn")
    cog = at("VTG", "cog_deg", angle=True)
    if sog is None:
        sog = at("RMC", "sog_kn")
        cog = at("RMC", "cog_deg", angle=True)
        fields["sog_mps"] = "RMC speed over ground"
    else:
        fields["sog_mps"] = "VTG speed over ground"
    stw = at("VHW", "stw_kn")
    fields["stw_mps"] = "VHW speed through water"
    pos_t = np.concatenate((s["RMC"]["time_s"], s["GGA"]["time_s"]))
    lat = (_resample(t, pos_t, np.concatenate((s["RMC"]["lat_deg"], s["GGA"]["lat_deg"])), cache=cache)
           if pos_t.size else None)
    lon = (_resample(t, pos_t, np.concatenate((s["RMC"]["lon_deg"], s["GGA"]["lon_deg"])), cache=cache)
           if pos_t.size else None)
    set_heading, set_src = None, None
    for name in ("HTD", "HTC", "HSC"):  # the controller's own data first, then the commands
        if s[name]["line"].size and np.isfinite(s[name]["set_heading_deg"]).any():
            set_heading, set_src = at(name, "set_heading_deg", angle=True), name
            break
    if set_src:
        fields["set_heading_deg"] = f"{set_src} heading to steer"
    # no mask cache here: the wind's time bases are fresh arrays (a cache key is an array's id)
    wind_sig, wind_fields = wind.nmea_wind(s, h["heading_deg"], lambda ts, v, angle: _resample(t, ts, v, angle=angle))
    fields.update(wind_fields)
    return RawSignals(
        **wind_sig,
        time_s=t, heading_deg=h["heading_deg"], rudder_deg=at("RSA", "rudder_deg"),
        set_heading_deg=set_heading,
        yaw_rate_deg_s=None if rot is None else rot / 60.0,
        sog_mps=None if sog is None else sog * KNOT, stw_mps=None if stw is None else stw * KNOT,
        cog_deg=cog, lat_deg=lat, lon_deg=lon, heading_wrapped=True, rudder_sign=1.0,
        fields=fields, yaw_rate_unit="deg/min (ROT)",
        sign_hint="check the RSA sensor wiring (NMEA RSA is positive to starboard)",
        rudder_unit_hint='declare unit = "rad" in the format file (NMEA RSA is in degrees: '
                         "convert the logger's rudder output, or export a table with a format file)")


def ingest_file(path, vessel: Vessel, meta: TrialMeta | None = None,
                formats_dir: str | Path | None = None, max_bytes: int | None = DEFAULT_MAX_LOG_BYTES,
                source: bytes | None = None) -> IngestResult:
    """Read one raw trial file and return its canonical frame (see the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The file (a path, or a URL with ``source``): it names the file in messages and gives
        its suffix.
    vessel : Vessel
        The vessel the trial belongs to.
    meta : TrialMeta or None
        The trial's sidecar (its ``format`` names a format file, its ``date`` dates that
        format's time base when it has no date); None: an empty one.
    formats_dir : str or pathlib.Path or None
        Search path of format files (os.pathsep-joined folders,
        :func:`seatrial.ingest.formats.load_format`); None: the built-in ``schemas/formats/``.
    max_bytes : int or None
        The size limit [bytes] beyond which the file is rejected ``too_large`` (None: no
        limit).
    source : bytes or None
        The file's bytes when they were read elsewhere (an object in a store, read on the
        worker pinned to its ETag: ``run.driver.process_trial_batch``); ``path`` (then a URL
        or a path) names the file in messages and gives its suffix.

    Returns
    -------
    result : IngestResult
        The canonical frame and what the ledger records about the file (fields and units on
        the ``IngestResult`` dataclass; the frame's columns in schemas/columns.toml).

    Raises
    ------
    seatrial.common.errors.TrialDataError
        Message naming the file and field, ``reason`` one of the codes of ARCHITECTURE.md.
    """
    p = path if isinstance(path, str) and "://" in path else str(Path(path))  # a URL keeps its //
    path = Path(path)
    meta = meta or TrialMeta()
    with LogSource(path, data=source, name=p) as src:
        return _ingest(src, path, p, vessel, meta, formats_dir, max_bytes)


def _ingest(src: LogSource, path: Path, p: str, vessel: Vessel, meta: TrialMeta, formats_dir: str | Path | None,
            max_bytes: int | None) -> IngestResult:
    suffix = path.suffix.lower()
    warnings: list[str] = []
    transcoded = src.transcoded
    if transcoded:
        warnings.append(f"{p}: {transcoded.upper()} text decoded")
    if meta.format:
        spec = load_format(meta.format, formats_dir)
        src.check_text(max_bytes)
        read: TabularRead | None = read_with_format(src.read_all(), p, spec, date=meta.date,
                                                    encoding="utf-8" if transcoded else None)
        source_format = spec.name
    elif suffix in NMEA_SUFFIXES:
        src.check_text(max_bytes)
        read = None
        parse = parse_nmea_chunks(src.chunks())
        lines_total, lines_bad = parse.lines_total, parse.lines_bad
        if parse.truncated_last:
            warnings.append(f"{p}: truncated last line dropped")
        valid = lines_total - lines_bad - int(parse.truncated_last)
        if valid <= 0 or lines_bad > MAX_BAD_FRACTION * lines_total:
            raise TrialDataError(f"too few valid NMEA lines: {lines_bad} of {lines_total} failed the "
                                 "checksum or are not NMEA sentences", path=p, field="checksum",
                                 reason="too_few_valid_lines")
        if lines_bad:
            warnings.append(f"{p}: {lines_bad} of {lines_total} lines dropped (bad checksum or malformed)")
        raw = nmea_signals(parse, p)
        source_format = f"nmea_{parse.time_source}"
    elif suffix in CSV_SUFFIXES:
        src.check_text(max_bytes)
        read = read_canonical_csv(src.read_all(), p)
        source_format = "canonical_csv"
    else:
        hint = (" (a .dat export needs `format = \"NAME\"` in the sidecar, e.g. \"marin_kvlcc2\")"
                if suffix == ".dat" else "")
        raise TrialDataError(f"unsupported file type '{suffix or path.name}'; known: "
                             f"{', '.join(NMEA_SUFFIXES + CSV_SUFFIXES)} or a sidecar format{hint}",
                             path=p, field="suffix", reason="unsupported_type")
    if read is not None:
        raw = read.raw
        lines_total, lines_bad = read.lines_total, read.lines_bad
        warnings.extend(read.warnings)
        if lines_total and lines_bad > MAX_BAD_FRACTION * lines_total:
            raise TrialDataError(f"too few valid rows: {lines_bad} of {lines_total} are malformed or "
                                 "have no valid time or heading", path=p, field=raw.fields.get("heading_deg"),
                                 reason="too_few_valid_lines")
        if lines_bad:
            warnings.append(f"{p}: {lines_bad} of {lines_total} rows dropped (malformed, or no valid time or heading)")
    frame, more = normalize(raw, p, vessel)
    warnings.extend(more)
    dt = np.diff(frame["t"].to_numpy())
    rate = 1.0 / float(np.median(dt)) if dt.size else float("nan")
    return IngestResult(frame=frame, source_format=source_format, lines_total=int(lines_total),
                        lines_bad=int(lines_bad), sample_rate_hz=rate, warnings=warnings)
