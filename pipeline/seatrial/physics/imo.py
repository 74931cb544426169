"""IMO MSC.137(76) Standards for ship manoeuvrability, §5.3.3 (zigzag overshoot limits).

Limits (docs/conventions.md §4), with L/V [s] the ship length over the approach speed:

10/10 first overshoot   <= 10 deg              if L/V < 10 s
                        <= 5 + 0.5 (L/V) deg   if 10 <= L/V < 30 s
                        <= 20 deg              if L/V >= 30 s
10/10 second overshoot  <= 25 deg, <= 17.5 + 0.75 (L/V) deg, <= 40 deg (same bands)
20/20 first overshoot   <= 25 deg

Reference: IMO Resolution MSC.137(76) (2002), §5.3.3.1-3; IMO MSC/Circ.1053 (2002).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ImoVerdict", "STEERING_RATE_DEG_S", "imo_verdict", "overshoot_limits", "zigzag_label"]

#: steering-gear rate |d delta/dt| [deg/s] of the zigzag standards: SOLAS II-1 Reg. 29.3.2
#: (rudder from 35 deg one side to 30 deg the other in 28 s: 65/28 = 2.32 deg/s), the rate
#: MSC/Circ.1053 assumes; the default of every simulated zigzag (2.32 as written)
STEERING_RATE_DEG_S = 2.32


@dataclass(frozen=True)
class ImoVerdict:
    """Overshoot limits [deg] (None where the standard sets none) and the verdict.

    ``passed`` is None when the standard does not apply (e.g. a 20/10 zigzag).
    """

    first_limit_deg: float | None
    second_limit_deg: float | None
    passed: bool | None
    reason: str | None


def overshoot_limits(l_over_v_s: float, rudder_deg: float, trigger_deg: float):
    """(first, second) overshoot limits [deg] for a zigzag of nominal angles rudder/trigger.

    Parameters
    ----------
    l_over_v_s : float
        L/V, the ship length over the approach speed [s].
    rudder_deg, trigger_deg : float
        Nominal angles [deg] (10/10 or 20/20 are covered).

    Returns
    -------
    first_limit_deg : float or None
        Limit of the first overshoot angle [deg]; None for other manoeuvres.
    second_limit_deg : float or None
        Limit of the second overshoot angle [deg]; None for other manoeuvres and for a
        20/20 zigzag.

    Notes
    -----
    MSC.137(76) §5.3.3.
    """
    if not (l_over_v_s > 0 and math.isfinite(l_over_v_s)):
        raise ValueError(f"Parameter `l_over_v_s`: must be > 0, got {l_over_v_s}")
    lv = l_over_v_s
    if round(rudder_deg) == 10 and round(trigger_deg) == 10:
        if lv < 10:
            return 10.0, 25.0
        if lv < 30:
            return 5.0 + 0.5 * lv, 17.5 + 0.75 * lv
        return 20.0, 40.0
    if round(rudder_deg) == 20 and round(trigger_deg) == 20:
        return 25.0, None
    return None, None


def imo_verdict(l_over_v_s: float, rudder_deg: float, trigger_deg: float,
                first_overshoot_deg: float | None, second_overshoot_deg: float | None) -> ImoVerdict:
    """Compare measured overshoot angles [deg] with the MSC.137(76) §5.3.3 limits.

    Parameters
    ----------
    l_over_v_s : float
        L/V, the ship length over the approach speed [s].
    rudder_deg : float
        Nominal rudder angle of the zigzag [deg].
    trigger_deg : float
        Nominal heading trigger of the zigzag [deg].
    first_overshoot_deg : float or None
        Measured first overshoot angle [deg]; None or NaN when not measured.
    second_overshoot_deg : float or None
        Measured second overshoot angle [deg]; None or NaN when not measured.

    Returns
    -------
    ImoVerdict
        The limits [deg] and the verdict (fields documented on :class:`ImoVerdict`).
    """
    first, second = overshoot_limits(l_over_v_s, rudder_deg, trigger_deg)
    if first is None:
        return ImoVerdict(None, None, None,
                          f"no IMO overshoot criterion for a {zigzag_label(rudder_deg, trigger_deg)} zigzag")
    checks = [(first_overshoot_deg, first, "first")]
    if second is not None:
        checks.append((second_overshoot_deg, second, "second"))
    missing = [name for value, _, name in checks if value is None or not math.isfinite(value)]
    if missing:
        return ImoVerdict(first, second, None, f"{' and '.join(missing)} overshoot not measured")
    failed = [f"{name} overshoot {value:.1f} > {lim:.1f} deg" for value, lim, name in checks if value > lim]
    return ImoVerdict(first, second, not failed, "; ".join(failed) or None)


def zigzag_label(rudder_deg: float | None, trigger_deg: float | None) -> str | None:
    """The name of a zigzag, rudder/trigger [deg]: ``"10/5"``, ``"20/10"``, ``"15/1"``.

    IMO MSC.137(76) §5.3.3 and ITTC 7.5-04-02-01 name a zigzag by its rudder angle and
    heading trigger in that order (10°/10°, 20°/20°; model basins also run 5/1 to 35/5).
    The one label every table, narrative, trace and query uses.

    Parameters
    ----------
    rudder_deg : float or None
        Nominal rudder angle [deg].
    trigger_deg : float or None
        Nominal heading trigger [deg].

    Returns
    -------
    str or None
        ``"rudder/trigger"``: whole degrees print without decimals, anything else to 0.1°
        (``"15/1.4"``). None when either angle is missing or not finite.
    """
    def fmt(x: float) -> str:
        v = round(float(x), 1)
        return f"{v:.0f}" if v == round(v) else f"{v:.1f}"

    if rudder_deg is None or trigger_deg is None:
        return None
    try:
        if not (math.isfinite(float(rudder_deg)) and math.isfinite(float(trigger_deg))):
            return None
    except (TypeError, ValueError):
        return None
    return f"{fmt(rudder_deg)}/{fmt(trigger_deg)}"
