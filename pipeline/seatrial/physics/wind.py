"""The wind's yaw moment as a rudder-equivalent offset (issue #22 item 2; docs/model_gaps.md "Wind").

Wind-coefficient model: **Blendermann (1994)**, W. Blendermann, *Parameter identification of wind
loads on ships*, J. Wind Eng. Ind. Aerodyn. 51, 339-351, with his coefficients per ship type as
tabulated in Fossen's Marine Systems Simulator (``GNC/blendermann94.m``; Fossen, *Handbook of
Marine Craft Hydrodynamics and Motion Control*, 2011, §8.1)::

    C_Y(g) = -CD_t sin g / den,   den = 1 - (delta/2) (1 - CD_l / CD_t) sin^2(2 g),
    CD_l = CD_lAF A_F / A_L,      C_N(g) = (s_L / L - 0.18 (|g| - pi/2)) C_Y(g)

in this project's signs: g = where the apparent wind comes from, relative to the bow, + = from
starboard; C_Y + = force to starboard; C_N + = bow to starboard. Why Blendermann: five
coefficients per ship type (17 types, loaded tanker among them) plus the windage areas A_L, A_F
and the centroid s_L of A_L, all available from vessel.toml or estimated from the particulars;
Isherwood (1972) needs the superstructure's lateral area, the perimeter of the lateral
projection and the number of masts, Fujiwara et al. (2006) the deck structures' area, the
bridge height and the height of the lateral centroid: none of them in vessel.toml.

**Steady leeway.** A lateral wind force makes the hull drift (sway in balance, Y_w + Y_v v + Y_d d
= 0), and the hull's own moment at that drift, N_v v, turns the bow into the wind (its lateral
force centre x_v = N_v / Y_v lies forward of midship). With yaw held by the rudder the wind acts
as a rudder offset (the Nomoto input delta + delta_w)::

    delta_w = (N_w - x_v Y_w) / (N_d - x_v Y_d)
            = (rho_a / rho_w) (V_R / U_R)^2 (A_L / A_R) (C_N - x_v' C_Y) / (f_alpha (x_d' + (1 + a_H) x_v'))

with the rudder force of Yasukawa & Yoshimura (2015) (F_N = 0.5 rho_w A_R U_R^2 f_alpha delta,
Y_d = -(1 + a_H) F_N, N_d = -(x_R + a_H x_H) F_N = x_d' L F_N; their KVLCC2 a_H = 0.312,
x_d' = 0.645) and x_v' = N'_v / Y'_v from Clarke, Gedling & Hine (1983):
Y'_v = -pi (T/L)^2 (1 + 0.40 C_B B/T), N'_v = -pi (T/L)^2 (0.50 + 2.4 T/L).

The gap fit takes the shape ``q(t) = (V_R / U)^2 (C_N - x_v' C_Y)`` (U: the trial's speed) and
fits one gain G [deg], delta_w = G q; :func:`predicted_gain` is what the particulars predict for
G (its range from the unknown rudder inflow U_R / U of 1..2 and the windage estimate).
Pure functions: arrays in, arrays out; angles [deg], speeds [m/s], areas [m^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["AF_OVER_LB", "AL_OVER_L2", "A_H", "BLENDERMANN", "ESTIMATE_FACTOR", "ESTIMATE_FACTOR_OTHER",
           "ESTIMATE_SOURCE", "HULL_FORM_TYPE", "RHO_AIR", "RHO_FRESH", "RHO_SEA", "UR_OVER_U", "Windage", "X_DELTA",
           "clarke_xv_prime", "windage_of"]

RHO_AIR = 1.225  # [kg/m^3] ISA sea level, 15 C
RHO_SEA, RHO_FRESH = 1025.0, 1000.0  # [kg/m^3]: a ship; a model basin or pond

#: Blendermann (1994) per ship type: (CD_t, CD_lAF at the bow (|g| <= 90 deg), at the stern, delta,
#: kappa), as tabulated in MSS GNC/blendermann94.m (rows 1-17; kappa is for the roll moment, unused)
BLENDERMANN: dict[str, tuple[float, float, float, float, float]] = {
    "car carrier": (0.95, 0.55, 0.60, 0.80, 1.2),
    "cargo vessel, loaded": (0.85, 0.65, 0.55, 0.40, 1.7),
    "cargo vessel, container on deck": (0.85, 0.55, 0.50, 0.40, 1.4),
    "container ship, loaded": (0.90, 0.55, 0.55, 0.40, 1.4),
    "destroyer": (0.85, 0.60, 0.65, 0.65, 1.1),
    "diving support vessel": (0.90, 0.60, 0.80, 0.55, 1.7),
    "drilling vessel": (1.00, 0.85, 0.925, 0.10, 1.7),
    "ferry": (0.90, 0.45, 0.50, 0.80, 1.1),
    "fishing vessel": (0.95, 0.70, 0.70, 0.40, 1.1),
    "liquefied natural gas tanker": (0.70, 0.60, 0.65, 0.50, 1.1),
    "offshore supply vessel": (0.90, 0.55, 0.80, 0.55, 1.2),
    "passenger liner": (0.90, 0.40, 0.40, 0.80, 1.2),
    "research vessel": (0.85, 0.55, 0.65, 0.60, 1.4),
    "speed boat": (0.90, 0.55, 0.60, 0.60, 1.1),
    "tanker, loaded": (0.70, 0.90, 0.55, 0.40, 3.1),
    "tanker, in ballast": (0.70, 0.75, 0.55, 0.40, 2.2),
    "tender": (0.85, 0.55, 0.55, 0.65, 1.1),
}
#: vessel.toml hull_form -> Blendermann's ship type (a bulk carrier is none of his types: the
#: loaded cargo vessel, the closest full-form hull with an aft deckhouse)
HULL_FORM_TYPE = {"cargo": "cargo vessel, loaded", "tanker": "tanker, loaded",
                  "container": "container ship, loaded", "ferry": "ferry", "bulker": "cargo vessel, loaded",
                  "roro": "car carrier", "naval": "destroyer", "other": "cargo vessel, loaded"}

# Yasukawa & Yoshimura (2015) KVLCC2 rudder coefficients (docs/mmg.md): rudder force increase a_H,
# the rudder's yaw lever x_d' = -(x_R' + a_H x_H') = 0.5 + 0.312 * 0.464
A_H = 0.312
X_DELTA = 0.5 + 0.312 * 0.464
#: rudder inflow speed over the ship speed, U_R / U: about 1 for a ship at service speed (KVLCC2
#: MMG: the slipstream of a lightly loaded propeller), up to about 2 for a model or a ship at low
#: speed with a heavily loaded propeller (the slipstream dominates); the prediction's range
UR_OVER_U = (1.0, 2.0)

# Windage estimate when vessel.toml gives none: the above-water proportions of the KVLCC2 (a
# full-form tanker with an aft deckhouse) in ShipMMG.jl's example of Fujiwara's wind model
# (ShipMMG/ShipMMG.jl src/data.jl, get_example_ship_wind_force_moment_params: L 7.00 m, B 1.27 m,
# d 0.46 m, depth D 0.6563 m, deck structures' lateral area A_OD 0.65 m^2, bridge top 0.85 m above
# the waterline, lateral centroid at midship): A_L = (D - d) L + A_OD = 0.0413 L^2,
# A_F = B * 0.85 m = 0.121 L B (a full-width deckhouse), s_L = 0.
AL_OVER_L2 = ((0.6563 - 0.46) * 7.0 + 0.65) / 7.0 ** 2
AF_OVER_LB = 0.85 / 7.0
ESTIMATE_SOURCE = ("estimated from the particulars with the KVLCC2's above-water proportions (ShipMMG.jl's "
                   "Fujiwara example): A_L = 0.0413 L^2, A_F = 0.121 L B, centroid at midship")
#: the estimate's uncertainty (a factor either way): container ships and car carriers carry
#: several times a tanker's lateral windage, so their factor is wider
ESTIMATE_FACTOR = {"tanker": 2.0, "bulker": 2.0, "cargo": 2.5}
ESTIMATE_FACTOR_OTHER = 4.0


@dataclass(frozen=True)
class Windage:
    """The windage of a hull: lateral and frontal projected areas A_L, A_F [m^2], the horizontal
    distance s_L [m] of A_L's centroid forward of midship, the length L [m], Blendermann's ship
    type, whether the areas are estimated (and from what), the lateral-force centre x_v' = N'_v /
    Y'_v [-] of the hull, the rudder area A_R [m^2] and f_alpha [1/rad], the water density [kg/m^3]."""

    lateral_m2: float
    frontal_m2: float
    centroid_m: float
    length_m: float
    ship_type: str
    estimated: bool
    source: str
    xv_prime: float
    rudder_area_m2: float
    f_alpha: float
    rho_water: float
    estimate_factor: float = 1.0

    def coefficients(self, gamma_deg) -> tuple[np.ndarray, np.ndarray]:
        """(C_Y, C_N) of Blendermann (1994) at the apparent wind angles ``gamma_deg`` [deg]
        (module docstring: this project's signs)."""
        cdt, cdl_bow, cdl_stern, delta, _ = BLENDERMANN[self.ship_type]
        g = np.radians(np.asarray(gamma_deg, dtype=float))
        ag = np.abs(g)
        cdl = np.where(ag <= 0.5 * math.pi, cdl_bow, cdl_stern) * self.frontal_m2 / self.lateral_m2
        den = 1.0 - 0.5 * delta * (1.0 - cdl / cdt) * np.sin(2.0 * g) ** 2
        cy = -cdt * np.sin(g) / den
        cn = (self.centroid_m / self.length_m - 0.18 * (ag - 0.5 * math.pi)) * cy
        return cy, cn

    def load(self, wind_speed_mps, gamma_deg, speed_mps) -> np.ndarray:
        """The wind load shape ``q = (V_R / U)^2 (C_N - x_v' C_Y)`` [-] (module docstring) of the
        apparent wind (speed [m/s], angle [deg]) on a ship at speed U [m/s]: the rudder-equivalent
        offset is G q with the gain G of :func:`predicted_gain` (+ q = acts like starboard rudder)."""
        cy, cn = self.coefficients(gamma_deg)
        return (np.asarray(wind_speed_mps, dtype=float) / speed_mps) ** 2 * (cn - self.xv_prime * cy)

    def predicted_gain(self, ur_over_u: float = 1.0) -> float:
        """G [deg] of ``delta_w = G q`` predicted by the particulars for a rudder inflow U_R / U:
        (180/pi) (rho_a / rho_w) (A_L / A_R) (U / U_R)^2 / (f_alpha (x_d' + (1 + a_H) x_v'))."""
        return (math.degrees(1.0) * RHO_AIR / self.rho_water * self.lateral_m2 / self.rudder_area_m2
                / ur_over_u ** 2 / (self.f_alpha * (X_DELTA + (1.0 + A_H) * self.xv_prime)))

    def plausible_gain(self) -> tuple[float, float]:
        """The range of G [deg] the particulars allow: U_R / U over UR_OVER_U, times the windage
        estimate's factor either way (1 when vessel.toml gives the areas)."""
        lo = self.predicted_gain(UR_OVER_U[1]) / self.estimate_factor
        hi = self.predicted_gain(UR_OVER_U[0]) * self.estimate_factor
        return lo, hi


def clarke_xv_prime(lpp_m: float, beam_m: float, draught_m: float, block_coefficient: float) -> float:
    """x_v' = N'_v / Y'_v [-]: the hull's lateral-force centre forward of midship over L.

    Parameters
    ----------
    lpp_m : float
        Length between perpendiculars L [m].
    beam_m : float
        Beam B [m].
    draught_m : float
        Draught T [m].
    block_coefficient : float
        Block coefficient C_B [-].

    Returns
    -------
    float
        x_v' [-]. KVLCC2: 0.345 (Yasukawa & Yoshimura's MMG: 0.435).

    Notes
    -----
    Clarke, Gedling & Hine (1983): Y'_v = -pi (T/L)^2 (1 + 0.40 C_B B/T),
    N'_v = -pi (T/L)^2 (0.50 + 2.4 T/L).
    """
    t_l = draught_m / lpp_m
    return (0.50 + 2.4 * t_l) / (1.0 + 0.40 * block_coefficient * beam_m / draught_m)


def windage_of(vessel) -> Windage:
    """The :class:`Windage` of a vessel (seatrial.vessel.Vessel).

    Parameters
    ----------
    vessel : seatrial.vessel.Vessel
        Its ``windage_lateral_m2``, ``windage_frontal_m2``, ``windage_centroid_m`` when given,
        else the KVLCC2-proportion estimate (:data:`ESTIMATE_SOURCE`, marked estimated).
        Model-test particulars stay at model scale (the load shape and the gain are
        scale-free).

    Returns
    -------
    Windage
        Fields and units documented on :class:`Windage`.
    """
    from seatrial.physics.hasegawa import fujii_f_alpha

    L, B, d = float(vessel.lpp_m), float(vessel.beam_m), float(vessel.draught_m)
    form = getattr(vessel, "hull_form", "other")
    al = getattr(vessel, "windage_lateral_m2", None)
    af = getattr(vessel, "windage_frontal_m2", None)
    sl = getattr(vessel, "windage_centroid_m", None)
    estimated = al is None or af is None
    parts = []
    if al is None:
        al = AL_OVER_L2 * L ** 2
        parts.append(f"A_L = {al:.4g} m^2")
    if af is None:
        af = AF_OVER_LB * L * B
        parts.append(f"A_F = {af:.4g} m^2")
    if sl is None:
        sl = 0.0
    source = (f"{', '.join(parts)} {ESTIMATE_SOURCE}" if estimated
              else "vessel.toml windage_lateral_m2, windage_frontal_m2")
    aspect = getattr(vessel, "rudder_aspect_ratio", None) or 1.8  # criterion's default (vessel.py)
    lam = float(getattr(vessel, "scale_ratio", 1.0) or 1.0)
    return Windage(float(al), float(af), float(sl), L, HULL_FORM_TYPE.get(form, "cargo vessel, loaded"),
                   estimated, source, clarke_xv_prime(L, B, d, float(vessel.block_coefficient)),
                   float(vessel.rudder_area_m2), float(fujii_f_alpha(aspect)),
                   RHO_FRESH if lam != 1.0 else RHO_SEA,
                   ESTIMATE_FACTOR.get(form, ESTIMATE_FACTOR_OTHER) if estimated else 1.0)
