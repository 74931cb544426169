"""Causes that fit the setting (issue #22 item 3; docs/model_gaps.md "Causes").

Each effect the workflow names is a pattern, not a cause. Its candidate causes carry a plausible
range with a source, and the setting rules some out:

- **Gyrocompass.** IMO Res. A.424(XI) (1979), the performance standard of a ship's gyrocompass:
  a settle point error within +-0.75 deg x sec(latitude); ISO 8728 / the Class A standard: a
  dynamic error within +-1.0 deg x sec(latitude) at turn rates below 5 deg/s. Up to 60 deg of
  latitude the heading error stays within +-2 deg, so over a record of R minutes a gyro drifts at
  most GYRO_BAND_DEG / R deg/min.
- **Current.** A uniform current moves the ship's track, not its heading: the hull's forces come
  from its motion relative to the water, which the current does not change (Fossen 2011 §8.3);
  only a current gradient over the ship's length turns it. A current is no cause of a heading
  drift or of a port/starboard asymmetry.
- **Model basin or pond** (scale_ratio != 1): no current; a free-running model's heading comes
  from its own sensor or the tracking, not a ship's gyrocompass, so neither story applies.
- **Rudder indicator.** About +-0.5 deg near midships, +-1.5 deg at hard over (Sperry 1995, quoted
  by SeaMetrics' rudder indicator note): an offset of that size looks like a neutral rudder angle.
- **Wind.** Where it is logged, the wind candidate (seatrial.physics.wind) is fitted; where it
  is not, a wind stays a candidate cause (a drift that follows the lateral wind would be one).

A fitted effect outside every plausible cause is an unexplained asymmetry; the text then says what
would separate the causes (a logged wind, a second run of each zigzag the other way, a spiral test).
"""

from __future__ import annotations

import numpy as np

__all__ = ["GYRO_BAND_DEG", "INDICATOR_DEG", "SEPARATE", "asymmetry_causes", "drift_causes", "gyro_limit_deg_min",
           "is_model_test", "setting_text"]

GYRO_BAND_DEG = 4.0  # +-2 deg (dynamic error +-1 deg x sec 60 deg): at most 4 deg of drift over a record
INDICATOR_DEG = (0.5, 1.5)  # rudder indicator accuracy near midships, at hard over (Sperry 1995)
SEPARATE = ("a logged wind (MWV/MWD, or wind columns of the export)", "a second run of each zigzag the "
            "other way (a drift that reverses with the run is the environment, one that does not the ship)",
            "a spiral test (a one-sided course instability shows as an offset loop)")


def is_model_test(scale_ratio: float) -> bool:
    return abs(float(scale_ratio) - 1.0) > 1e-12


def setting_text(scale_ratio: float) -> str:
    """The sentence on what the setting rules out."""
    if is_model_test(scale_ratio):
        return ("a free-running model test (scale 1:%g) in a basin or pond: there is no current, and the heading "
                "comes from the model's own sensor or tracking, not a ship's gyrocompass" % scale_ratio)
    return ("at sea a current moves the track but does not turn the heading (it acts on the hull only through "
            "the motion relative to the water)")


def gyro_limit_deg_min(record_min: float) -> float:
    """The largest heading drift [deg/min] a gyrocompass within its standard's error band shows
    over a record of ``record_min`` minutes (module docstring)."""
    return GYRO_BAND_DEG / max(record_min, 1e-9)


def drift_causes(drifts: list[float], identified: list[bool], scale_ratio: float, record_min: float,
                 wind_logged: bool, wind_named: bool) -> str:
    """The causes of per-trial heading drifts [deg/min, full scale] with their plausible ranges,
    and the verdict: within a cause's range, or an unexplained asymmetry with what would separate
    the causes."""
    d = np.array([v for v, ok in zip(drifts, identified) if ok], dtype=float)
    big = float(np.max(np.abs(d))) if d.size else 0.0
    same = bool(d.size >= 2 and (np.all(d > 0) or np.all(d < 0)))
    parts = [f"The drift is a pattern, not a cause; here {setting_text(scale_ratio)}."]
    explained = False
    if not is_model_test(scale_ratio):
        lim = gyro_limit_deg_min(record_min)
        parts.append(f"A gyrocompass within IMO A.424(XI) / ISO 8728 (error within ±2° up to 60° latitude) drifts "
                     f"at most {lim:.2g} °/min over records of {record_min:.0f} min")
        explained = big <= lim
        parts[-1] += " (every identified drift is within it)." if explained else f"; the drifts reach {big:.2g} °/min."
    if wind_named:
        parts.append("The logged wind is in the model already: these drifts are what remains beyond it.")
    elif not wind_logged:
        parts.append("No wind is logged: a wind is a candidate (its drifts would follow the lateral wind).")
    if same:
        parts.append(f"All identified drifts turn the same way ({'to starboard' if d[0] > 0 else 'to port'}), "
                     "what a steady yaw moment or a rudder offset does in every run.")
    if not explained:  # a logged wind separates nothing more where the wind is logged
        sep = SEPARATE[1:] if wind_logged or wind_named else SEPARATE
        parts.append("No plausible cause covers drifts of this size: this is an unexplained asymmetry. "
                     f"What would separate the causes: {'; '.join(sep)}.")
    return " ".join(parts)


def asymmetry_causes(scale_ratio: float, wind_logged: bool, wind_named: bool) -> str:
    """The candidate causes of a port/starboard asymmetry (a fitted neutral rudder angle) with their
    ranges, the setting's exclusions said."""
    causes = ["a neutral rudder angle from a propeller or hull asymmetry",
              f"a rudder-indicator offset (indicators are accurate to about ±{INDICATOR_DEG[0]:g}° near midships, "
              f"±{INDICATOR_DEG[1]:g}° at hard over: Sperry 1995)",
              "a one-sided course instability"]
    if wind_named:
        causes.append("not the logged wind alone (it is in the model already)")
    elif not wind_logged:
        causes.append("a wind (not logged)")
    else:
        causes.append("the logged wind (tried as its own candidate)")
    tail = ("no current (a model basin or pond)" if is_model_test(scale_ratio)
            else "not a current (it moves the track, not the heading)")
    return "candidate causes: " + ", ".join(causes) + "; " + tail
