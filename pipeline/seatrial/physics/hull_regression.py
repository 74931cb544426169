"""What the hull's particulars predict of Nomoto's K', T': a plausibility check of an
identification (seatrial.identify), not an identification.

K' and T' each hinge on the yaw stability of the hull, and a full hull sits at its limit: with
Clarke's regression below and a lifting-line rudder, KVLCC2 comes out stable (K' 5, T' 8) or
unstable (K' -4, T' -15) as the rudder's inflow changes by 30 %, where the free-running tests
give K' 1-4.4 and T' 1.6-9.5 (amplitude dependent). Their ratio does not: K'/T' is the yaw
acceleration one radian of rudder gives the ship at rest in yaw (the first instant of Nomoto's
first-order response, T r' + r = K delta), set by the rudder force and the yaw inertia with its
added mass, far from any stability limit. So the check compares the ratio.

Prediction: the initial yaw acceleration of the linear sway-yaw model M x' + N x = b delta,
x = (v', r') (non-dimensional: v' = v/U, r' = r L/U, t' = t U/L), g' = (M^-1 b)_2, times
CALIBRATION (a first-order fit's K'/T' is lower than the initial acceleration of the ship's
higher-order response: measured 0.34-0.79 of g' on KVLCC2 (MARIN and HSVA free-running
zigzags), the Mariner (Fossen 2011: K' 3.86, T' 5.1) and the sample fleet).

Sources:

- Added inertia: D. Clarke, P. Gedling, G. Hine, *The application of manoeuvring criteria in
  hull design using linear theory*, Trans. RINA 125 (1983) 45-68, multiple linear regression of
  PMM data (the coefficients as in T. I. Fossen, *Handbook of Marine Craft Hydrodynamics and
  Motion Control*, Wiley 2021, and his PythonVehicleSimulator ``clarke83``), S = pi (T/L)^2:
  Y'v. = -S (1 + 0.16 C_B B/T - 5.1 (B/L)^2), Y'r. = -S (0.67 B/L - 0.0033 (B/T)^2),
  N'v. = -S (1.1 B/L - 0.041 B/T), N'r. = -S (1/12 + 0.017 C_B B/T - 0.33 B/L); the damping
  derivatives (:func:`clarke_derivatives`) for reference.
- Rudder: normal-force slope f_alpha = 6.13 Lambda / (Lambda + 2.25) (Fujii's formula, as in the
  MMG standard method, H. Yasukawa, Y. Yoshimura, J. Mar. Sci. Technol. 20 (2015) 37-52), the
  hull's share a_H = 0.312 at x'_H = -0.464 and the rudder at x'_R = -0.5 (their KVLCC2 values),
  inflow at the ship's speed: Y'd = -(1 + a_H) f_alpha A_R / L^2,
  N'd = -(x'_R + a_H x'_H) f_alpha A_R / L^2 (per radian; + = bow to starboard).
- Rigid body: m' = 2 C_B B T / L^2, I'z = m' (1/4)^2 (yaw radius of gyration L/4), x'_G = 0.

Measured K'/T' over the prediction (output_error fits; tests/physics/test_hull_regression.py for the
published ones): 0.72-0.80 on the four MARIN KVLCC2 runs, 0.67-1.07 on the 13 HSVA KVLCC2 model
zigzags, 0.93 on the Mariner, 0.87-1.58 on the sample archive's four hulls; the Esso Osaka pond
model of issue #21 3.9-9.3 at the speed of its execute (its propeller slipstream), and 30-60 with
the 60-s approach speed it was stored with (K' 6.5-7.9, T' 0.2-0.25).
"""

from __future__ import annotations

import math

__all__ = ["A_H", "CALIBRATION", "DEFAULT_ASPECT_RATIO", "PREDICTION_FACTOR", "RADIUS_OF_GYRATION", "X_H", "X_R",
           "clarke_derivatives", "predicted_kt_ratio", "prediction_reason", "vessel_kt_ratio"]

#: a first-order fit's K'/T' over the model's initial yaw-acceleration gain (module docstring) [-]
CALIBRATION = 0.5
#: K'/T' beyond this factor of the prediction, either way, is not plausible [-]. Ships at their
#: service speed lie within 1.6x (module docstring); a free-running model at a low advance ratio
#: (the pond's Esso Osaka, J about 0.13) drives its rudder with a propeller slipstream of several
#: times the dynamic pressure of its speed (MMG: u_R^2 ~ 1 + 8 K_T / (pi J^2)), which the prediction
#: leaves out: its measured K'/T' is 3.9-9.3x. The factor flags the 20-60x of a wrong speed or of a
#: turning circle fitted as a zigzag (issue #21)
PREDICTION_FACTOR = 10.0
#: hull-rudder interaction and rudder position (Yasukawa & Yoshimura 2015, KVLCC2) [-]
A_H = 0.312
X_H = -0.464
X_R = -0.5
#: rudder aspect ratio when vessel.toml gives none [-] (the KVLCC2's 1.83; merchant ships 1.5-2)
DEFAULT_ASPECT_RATIO = 1.8
#: yaw radius of gyration over L [-]
RADIUS_OF_GYRATION = 0.25


def clarke_derivatives(lpp_m: float, beam_m: float, draught_m: float, cb: float) -> dict[str, float]:
    """Clarke et al. (1983) linear derivatives, non-dimensional (prime system; module docstring).

    Parameters
    ----------
    lpp_m : float
        Length between perpendiculars L [m].
    beam_m : float
        Beam B [m].
    draught_m : float
        Draught T [m].
    cb : float
        Block coefficient C_B [-].

    Returns
    -------
    dict of str to float
        The derivatives [-] (prime system) by name: ``Yv``, ``Yr``, ``Nv``, ``Nr`` (damping) and
        ``Yvdot``, ``Yrdot``, ``Nvdot``, ``Nrdot`` (added inertia).

    Notes
    -----
    Damping: Y'v = -S (1 + 0.40 C_B B/T), Y'r = -S (-1/2 + 2.2 B/L - 0.080 B/T),
    N'v = -S (1/2 + 2.4 T/L), N'r = -S (1/4 + 0.039 B/T - 0.56 B/L); added inertia as in the
    module docstring; S = pi (T/L)^2.
    """
    L, B, T = float(lpp_m), float(beam_m), float(draught_m)
    S = math.pi * (T / L) ** 2
    return {
        "Yv": -S * (1.0 + 0.40 * cb * B / T),
        "Yr": -S * (-0.5 + 2.2 * B / L - 0.080 * B / T),
        "Nv": -S * (0.5 + 2.4 * T / L),
        "Nr": -S * (0.25 + 0.039 * B / T - 0.56 * B / L),
        "Yvdot": -S * (1.0 + 0.16 * cb * B / T - 5.1 * (B / L) ** 2),
        "Yrdot": -S * (0.67 * B / L - 0.0033 * (B / T) ** 2),
        "Nvdot": -S * (1.1 * B / L - 0.041 * B / T),
        "Nrdot": -S * (1.0 / 12.0 + 0.017 * cb * B / T - 0.33 * B / L),
    }


def predicted_kt_ratio(lpp_m: float, beam_m: float, draught_m: float, cb: float, rudder_area_m2: float,
                       aspect_ratio: float | None = None) -> float:
    """K'/T' the hull's particulars predict [-] (module docstring).

    Parameters
    ----------
    lpp_m, beam_m, draught_m : float
        L, B, T [m] (any scale: the result is non-dimensional).
    cb : float
        Block coefficient [-].
    rudder_area_m2 : float
        Movable rudder area A_R [m^2].
    aspect_ratio : float, optional
        Rudder aspect ratio Lambda [-] (DEFAULT_ASPECT_RATIO when None).

    Returns
    -------
    float
        CALIBRATION x the initial yaw acceleration r'' per radian of rudder of the linear
        sway-yaw model [-] (K' in 1/rad, T' [-]: K = K' U/L [1/s] per radian, the unit of the
        kt_estimates K).
    """
    for name, v in (("lpp_m", lpp_m), ("beam_m", beam_m), ("draught_m", draught_m), ("cb", cb),
                    ("rudder_area_m2", rudder_area_m2)):
        if not (v is not None and math.isfinite(v) and v > 0):
            raise ValueError(f"Parameter `{name}`: must be a positive number, got {v!r}")
    L = float(lpp_m)
    lam = float(aspect_ratio) if aspect_ratio and aspect_ratio > 0 else DEFAULT_ASPECT_RATIO
    h = clarke_derivatives(lpp_m, beam_m, draught_m, cb)
    m = 2.0 * cb * beam_m * draught_m / L ** 2
    iz = m * RADIUS_OF_GYRATION ** 2
    f_alpha = 6.13 * lam / (lam + 2.25)
    ar = rudder_area_m2 / L ** 2
    b1 = -(1.0 + A_H) * f_alpha * ar
    b2 = -(X_R + A_H * X_H) * f_alpha * ar
    m11, m12, m21, m22 = m - h["Yvdot"], -h["Yrdot"], -h["Nvdot"], iz - h["Nrdot"]
    return CALIBRATION * (m11 * b2 - m21 * b1) / (m11 * m22 - m12 * m21)


def vessel_kt_ratio(vessel) -> float | None:
    """:func:`predicted_kt_ratio` of a seatrial.vessel.Vessel, None when a particular is missing.

    Parameters
    ----------
    vessel : seatrial.vessel.Vessel
        The particulars (``lpp_m``, ``beam_m``, ``draught_m``, ``block_coefficient``,
        ``rudder_area_m2``, ``rudder_aspect_ratio``).

    Returns
    -------
    float or None
        The predicted K'/T' [-]; None when a particular is missing or not valid.
    """
    try:
        return predicted_kt_ratio(vessel.lpp_m, vessel.beam_m, vessel.draught_m, vessel.block_coefficient,
                                  vessel.rudder_area_m2, getattr(vessel, "rudder_aspect_ratio", None))
    except (ValueError, TypeError, AttributeError, ZeroDivisionError):
        return None


def prediction_reason(K_prime: float | None, T_prime: float | None, predicted: float | None,
                      factor: float = PREDICTION_FACTOR) -> str | None:
    """Why K'/T' is not plausible beside the prediction ``predicted`` [-], or None.

    Parameters
    ----------
    K_prime : float or None
        Identified K' = K L/U [-].
    T_prime : float or None
        Identified T' = T U/L [-].
    predicted : float or None
        K'/T' the particulars predict [-] (:func:`predicted_kt_ratio`).
    factor : float
        Plausible ratio of measured to predicted K'/T', either way [-] (PREDICTION_FACTOR).

    Returns
    -------
    str or None
        The reason; None when plausible, also when a value is missing, or T' <= 0 (a
        course-unstable fit is judged by the physical range only).
    """
    if K_prime is None or T_prime is None or predicted is None:
        return None
    if not (math.isfinite(K_prime) and math.isfinite(T_prime) and math.isfinite(predicted)):
        return None
    if T_prime <= 0 or K_prime <= 0 or predicted <= 0:
        return None
    ratio = (K_prime / T_prime) / predicted
    if 1.0 / factor <= ratio <= factor:
        return None
    return (f"implausible: K'/T' = {K_prime:.3g}/{T_prime:.3g} = {K_prime / T_prime:.3g} is {ratio:.2g}x the "
            f"{predicted:.3g} the hull's particulars predict (Clarke et al. 1983 added inertia, lifting-line "
            f"rudder; beyond {factor:g}x either way)")
