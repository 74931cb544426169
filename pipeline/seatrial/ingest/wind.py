"""Wind as data: the NMEA wind sentences, the canonical wind columns and their checks (issue #22).

Canonical columns (schemas/columns.toml, docs/conventions.md §2 "Wind"): ``wind_rel_speed_mps``
and ``wind_rel_angle_deg`` (apparent wind: where it comes from, relative to the bow, clockwise,
+ = from starboard, -180..180), ``wind_true_speed_mps`` and ``wind_true_dir_deg`` (true wind:
where it comes from, clockwise from north, 0..360). Directions are the meteorological "from"
direction in NMEA 0183 as in every logger export met so far (the FRT-DS-ESSO pond files: the
relative angle rebuilt from the true wind and the model's velocity, exactly).

NMEA 0183 (fields after the address, 1-based; pynmea2's field names in brackets):

- ``MWV`` wind speed and angle: 1 angle 0..359 deg [wind_angle], 2 reference ``R`` relative /
  ``T`` theoretical (true, still relative to the bow) [reference], 3 speed [wind_speed], 4 its unit
  ``K`` km/h, ``M`` m/s, ``N`` knots, ``S`` statute miles/h [wind_speed_units], 5 status ``A``
  valid [status];
- ``MWD`` wind direction and speed: 1 true direction [direction_true], 3 magnetic direction,
  5 speed in knots [wind_speed_knots], 7 speed in m/s [wind_speed_meters].

Pure functions of arrays: :func:`decode_mwv` and :func:`decode_mwd` (called by the NMEA parser's
last step on the decoded fields), :func:`nmea_wind` (the signals at the heading instants),
:func:`clean_wind` (normalize's check of the wind signals).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from seatrial.physics.units import KNOT

__all__ = ["MAX_WIND_MPS", "MWV_UNITS", "WIND_COLUMNS", "clean_wind", "decode_mwd", "decode_mwv", "nmea_wind",
           "relative_angle"]

#: speed units of MWV field 4 -> factor to m/s
MWV_UNITS = {ord("M"): 1.0, ord("N"): KNOT, ord("K"): 1.0 / 3.6, ord("S"): 1609.344 / 3600.0}
#: the raw-signal / frame names of the wind columns
WIND_COLUMNS = ("wind_rel_speed_mps", "wind_rel_angle_deg", "wind_true_speed_mps", "wind_true_dir_deg")
MAX_WIND_MPS = 100.0  # no anemometer on a ship reads more (hurricane gusts are about 90 m/s)


def relative_angle(a_deg: np.ndarray) -> np.ndarray:
    """An angle [deg] as -180 < a <= 180 (the canonical relative wind angle)."""
    a = np.mod(np.asarray(a_deg, dtype=float) + 180.0, 360.0) - 180.0
    return np.where(a == -180.0, 180.0, a)


def decode_mwv(angle: np.ndarray, ref: np.ndarray, speed: np.ndarray, unit: np.ndarray,
               status: np.ndarray) -> dict[str, np.ndarray]:
    """The fields of MWV lines: ``angle_deg`` [deg, 0..360 as logged], ``speed_mps`` [m/s] (NaN
    unless status A and a known unit), ``relative`` (reference R), ``true`` (reference T).

    ``ref``, ``unit``, ``status``: the first byte of fields 2, 4, 5 (0 when empty)."""
    factor = np.full(unit.shape, np.nan)
    for code, f in MWV_UNITS.items():
        factor[unit == code] = f
    valid = status == ord("A")
    return {"angle_deg": np.where(valid, angle, np.nan), "speed_mps": np.where(valid, speed * factor, np.nan),
            "relative": ref == ord("R"), "true": ref == ord("T")}


def decode_mwd(dir_true: np.ndarray, dir_mag: np.ndarray, speed_kn: np.ndarray,
               speed_ms: np.ndarray) -> dict[str, np.ndarray]:
    """The fields of MWD lines: ``dir_true_deg`` [deg] (the magnetic direction is not used: the
    deviation is not known), ``speed_mps`` [m/s] (field 7, else field 5 in knots)."""
    return {"dir_true_deg": np.asarray(dir_true, dtype=float),
            "speed_mps": np.where(np.isfinite(speed_ms), speed_ms, speed_kn * KNOT)}


def nmea_wind(sentences: dict, heading_deg: np.ndarray,
              at: Callable[[np.ndarray, np.ndarray, bool], np.ndarray | None]) -> tuple[dict, dict]:
    """The wind signals at the heading instants from MWV and MWD lines, and their source fields.

    ``at(time_s, values, angle)`` resamples a sentence's values onto the heading instants (the
    NMEA reader's ``_resample``). The relative wind from MWV ``R``; the true wind from MWD
    (direction from north), else from MWV ``T`` (its angle is relative to the bow: the true
    direction is heading + angle). Returns ({column: array or None}, {column: source})."""
    out: dict[str, np.ndarray | None] = dict.fromkeys(WIND_COLUMNS)
    fields: dict[str, str] = {}
    mwv = sentences.get("MWV")
    if mwv is not None and mwv["line"].size:
        for ref, spd, ang in (("relative", "wind_rel_speed_mps", "wind_rel_angle_deg"),
                              ("true", "wind_true_speed_mps", "wind_true_dir_deg")):
            sel = mwv[ref]
            if not sel.any():
                continue
            t = mwv["time_s"][sel]
            out[spd] = at(t, mwv["speed_mps"][sel], False)
            a = at(t, mwv["angle_deg"][sel], True)
            if a is not None:
                a = relative_angle(a) if ref == "relative" else np.mod(a + heading_deg, 360.0)
            out[ang] = a
            fields[spd] = fields[ang] = f"MWV ({'R' if ref == 'relative' else 'T'}) wind"
    mwd = sentences.get("MWD")
    if mwd is not None and mwd["line"].size:
        d = at(mwd["time_s"], mwd["dir_true_deg"], True)
        s = at(mwd["time_s"], mwd["speed_mps"], False)
        if d is not None and np.isfinite(d).any():
            out["wind_true_dir_deg"], out["wind_true_speed_mps"] = d, s
            fields["wind_true_dir_deg"] = fields["wind_true_speed_mps"] = "MWD wind"
    return out, fields


def clean_wind(sig: dict, path: str, fields: dict, warnings: list[str]) -> None:
    """Normalize's check of the wind signals in ``sig`` (in place): a speed that is negative,
    beyond MAX_WIND_MPS or infinite is NaN, with one warning naming the file and field (the wind
    is auxiliary: never a reason to reject a trial); angles brought to the canonical ranges."""
    for k in ("wind_rel_speed_mps", "wind_true_speed_mps"):
        v = sig.get(k)
        if v is None:
            continue
        with np.errstate(invalid="ignore"):
            bad = np.isinf(v) | (v < 0) | (v > MAX_WIND_MPS)
        if bad.any():
            sig[k] = np.where(bad, np.nan, v)
            warnings.append(f"{path}: {int(bad.sum())} wind speed sample(s) negative or beyond "
                            f"{MAX_WIND_MPS:g} m/s in {fields.get(k, k)} set to NaN")
    if sig.get("wind_rel_angle_deg") is not None:
        sig["wind_rel_angle_deg"] = relative_angle(sig["wind_rel_angle_deg"])
    if sig.get("wind_true_dir_deg") is not None:
        sig["wind_true_dir_deg"] = np.mod(sig["wind_true_dir_deg"], 360.0)
