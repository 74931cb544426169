"""Hasegawa's performance criterion of autopilot navigation, its weights and closed forms.

Energy increase due to yawing, in percent (Hasegawa (1980) eqs. 7, 25, 27)::

    J = lambda1 mean(psi^2) + lambda2 mean(delta^2) + lambda3 mean(r'^2)

psi course deviation [rad], delta rudder angle [rad], r' = r L / U [-] (r in
rad/s). lambda1 = 50 (constant speed, eq. 25) or 150 (on schedule, eq. 27);
lambda2 = 100 R'dd / R'uu, lambda3 = 100 R'rr / R'uu (eq. 24).

Every function is pure and vectorised where its inputs are arrays. Signs and
symbols follow docs/conventions.md §7 (the OCR of the paper garbles several of them);
the Nomoto model is ``T dr/dt + r = K (delta + delta_w)`` with K > 0
(docs/conventions.md §2) and delta_w an equivalent rudder disturbance.

References
----------
Hasegawa, K. (1980), On a performance criterion of autopilot navigation,
    J. Kansai Soc. Naval Arch. Japan.
Clarke, D., Gedling, P., Hine, G. (1983), The application of manoeuvring
    criteria in hull design using linear theory, Trans. RINA 125.
Fujii, H., Tsuda, T. (1961), Experimental researches on rudder performance (2),
    J. SNAJ 110 (Hasegawa's ref. 9, eq. 14).
ITTC (1957) model-ship correlation line; Mumford's wetted-surface formula;
Watanabe's form factor; Harvald (1983) wake fraction (each cited where used).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov
from scipy.signal import butter, sosfiltfilt

from seatrial.physics.units import G as G_ACC  # standard gravity [m/s^2]

__all__ = ["CONSTRAINTS", "CriterionTerms", "DEFAULT_KP", "DEFAULT_ZETA", "LAMBDA1", "NU_BASIN", "NU_SEA",
           "PredictedCriterion", "ScaledResistance", "TABLE1", "Table1Model", "WAVE_CUTOFF_HZ", "WAVE_FILTER_ORDER",
           "WeightingFactors", "YawDisturbance", "clarke_added_mass", "criterion", "default_pd_gains", "fujii_f_alpha",
           "ittc57_cf", "lqr_autopilot", "lqr_cost_trace", "mumford_wetted_surface", "nondimensional_mass",
           "predicted_criterion_pd", "propeller_loading", "r_uu_from_ct", "resistance_dd", "resistance_rr",
           "scale_r_uu", "watanabe_form_factor", "wave_filter_yaw_rate", "weighting_factors"]

NU_BASIN = 1.14e-6  # kinematic viscosity of the model basin (fresh water ~15 degC) [m^2/s]
NU_SEA = 1.19e-6  # kinematic viscosity of sea water (15 degC, ITTC) [m^2/s]

#: Hasegawa (1980) Table 1, the three models (read from an OCR copy of the paper):
#: lpp, beam, draught [m], cb [-], fn (Froude number) [-], ar (rudder aspect ratio) [-],
#: one_minus_w (1 - wake fraction) [-], eps and kappa (rudder inflow factors) [-], and
#: m_y (-Y'vdot), x_vr, x_vv, x_rr, r_uu (R'uu) [-], all x 1e-3. None where the OCR is
#: illegible: model C's X'vv and aspect ratio, B's and C's 1 - w, B's and C's kappa (the
#: kappa..1-w rows are unambiguous only for model A). B's and C's X'rr are printed without
#: a minus sign (0.673, 2.03) and are kept as printed (docs/conventions.md §7).
class Table1Model(TypedDict):
    """One model of :data:`TABLE1` (a plain dict; None where the OCR is illegible)."""

    lpp: float
    beam: float
    draught: float
    cb: float
    fn: float
    ar: float | None
    one_minus_w: float | None
    eps: float
    kappa: float | None
    m_y: float
    x_vr: float
    x_vv: float | None
    x_rr: float
    r_uu: float


TABLE1: dict[str, Table1Model] = {
    "A": Table1Model(lpp=4.000, beam=0.571, draught=0.229, cb=0.700, fn=0.200, ar=2.17, one_minus_w=0.665,
                     eps=0.868, kappa=0.675, m_y=11.40, x_vr=-1.95, x_vv=-2.56, x_rr=-0.802, r_uu=0.796),
    "B": Table1Model(lpp=3.000, beam=0.467, draught=0.181, cb=0.810, fn=0.163, ar=1.40, one_minus_w=None,
                     eps=1.408, kappa=None, m_y=13.16, x_vr=-1.88, x_vv=-2.73, x_rr=0.673, r_uu=0.978),
    "C": Table1Model(lpp=4.000, beam=0.800, draught=0.253, cb=0.827, fn=0.137, ar=None, one_minus_w=None,
                     eps=1.759, kappa=None, m_y=15.98, x_vr=-1.92, x_vv=None, x_rr=2.03, r_uu=1.35),
}

CONSTRAINTS = ("constant_speed", "on_schedule")
#: lambda1 per constraint: 100 * 1/2 (eq. 25) and 100 * 3/2 (eq. 27) [%/rad^2]
LAMBDA1 = {"constant_speed": 50.0, "on_schedule": 150.0}


# ---------------------------------------------------------------------------
# Hull: mass, added mass, resistance increment due to yawing (R'rr)
# ---------------------------------------------------------------------------

def clarke_added_mass(lpp_m, beam_m, draught_m, block_coefficient):
    """Sway added mass -Y'v_dot [-] by Clarke's formula (non-dimensional by rho/2 L^3).

    Parameters
    ----------
    lpp_m : float or ndarray
        Length between perpendiculars L [m].
    beam_m : float or ndarray
        Beam B [m].
    draught_m : float or ndarray
        Draught d [m].
    block_coefficient : float or ndarray
        Block coefficient C_B [-].

    Returns
    -------
    ndarray
        -Y'v_dot [-] (0-d for scalar inputs).

    Notes
    -----
    ``-Y'v_dot = pi (d/L)^2 (1 + 0.16 C_B B/d - 5.1 (B/L)^2)``
    (Clarke et al. 1983; docs/conventions.md §7). Within 4.5–6.2 % of Hasegawa (1980)
    Table 1 for models A, B and C.
    """
    L, B, d, cb = (np.asarray(x, dtype=float) for x in (lpp_m, beam_m, draught_m, block_coefficient))
    return np.pi * (d / L) ** 2 * (1.0 + 0.16 * cb * B / d - 5.1 * (B / L) ** 2)


def nondimensional_mass(lpp_m, beam_m, draught_m, block_coefficient):
    """Ship mass m' = m / (rho/2 L^3) = 2 nabla / L^3 [-], nabla = C_B L B d [m^3].

    Parameters
    ----------
    lpp_m : float or ndarray
        Length between perpendiculars L [m].
    beam_m : float or ndarray
        Beam B [m].
    draught_m : float or ndarray
        Draught d [m].
    block_coefficient : float or ndarray
        Block coefficient C_B [-].

    Returns
    -------
    ndarray
        m' [-] (0-d for scalar inputs).

    Notes
    -----
    Hasegawa (1980) eq. 24 ("nondimensionalizing the mass by rho/2 L^3").
    """
    L, B, d, cb = (np.asarray(x, dtype=float) for x in (lpp_m, beam_m, draught_m, block_coefficient))
    return 2.0 * cb * L * B * d / L ** 3


def resistance_rr(m_prime, my_prime, x_vr=None, x_vv=None, x_rr=None, block_coefficient=None,
                  phase=1.0):
    """Resistance increment coefficient due to yawing R'rr [-] (non-dim by rho/2 L^4).

    Parameters
    ----------
    m_prime : float
        m' = 2 nabla / L^3 [-].
    my_prime : float
        Sway added mass -Y'v_dot [-].
    x_vr, x_vv, x_rr : float or None
        Hasegawa's Table 1 derivatives [-].
    block_coefficient : float, optional
        Block coefficient [-], used when ``x_vr`` is None.
    phase : float
        cos(phi_v - phi_r) [-], taken as 1 (paper §3.2).

    Returns
    -------
    float
        R'rr [-].

    Notes
    -----
    ``R'rr = 1/2 (m' + X'vr - Y'v_dot) cos(phi_v - phi_r) - 1/4 X'vv - X'rr``
    (Hasegawa (1980) eq. 24 with v0 = -L/2 r0, eq. 22). When X'vr is missing,
    ``(X'vr - Y'v_dot)/(-Y'v_dot) = c_m ~ C_B`` (paper §3.2, Fig. 3), i.e.
    ``X'vr - Y'v_dot = C_B my'``. Missing X'vv, X'rr are taken as 0
    (paper §3.4: their effect "is not so large").
    """
    if x_vr is None:
        if block_coefficient is None:
            raise ValueError("Parameter `block_coefficient`: needed when `x_vr` is missing")
        coupling = block_coefficient * my_prime  # X'vr - Y'v_dot
    else:
        coupling = x_vr + my_prime
    x_vv = 0.0 if x_vv is None else x_vv
    x_rr = 0.0 if x_rr is None else x_rr
    return 0.5 * (m_prime + coupling) * phase - 0.25 * x_vv - x_rr


# ---------------------------------------------------------------------------
# Straight-running resistance R'uu at full scale
# ---------------------------------------------------------------------------

def ittc57_cf(reynolds):
    """ITTC-1957 model-ship correlation line C_F = 0.075 / (log10 Re - 2)^2 [-].

    Parameters
    ----------
    reynolds : float or ndarray
        Reynolds number Re = U L / nu [-].

    Returns
    -------
    ndarray
        C_F [-] (0-d for a scalar input).
    """
    re = np.asarray(reynolds, dtype=float)
    return 0.075 / (np.log10(re) - 2.0) ** 2


def mumford_wetted_surface(lpp_m, beam_m, draught_m, block_coefficient):
    """Wetted surface S [m^2] by Mumford's formula S = 1.025 L (C_B B + 1.7 d).

    Parameters
    ----------
    lpp_m : float or ndarray
        Length between perpendiculars L [m].
    beam_m : float or ndarray
        Beam B [m].
    draught_m : float or ndarray
        Draught d [m].
    block_coefficient : float or ndarray
        Block coefficient C_B [-].

    Returns
    -------
    ndarray
        S [m^2] (0-d for scalar inputs).
    """
    L, B, d, cb = (np.asarray(x, dtype=float) for x in (lpp_m, beam_m, draught_m, block_coefficient))
    return 1.025 * L * (cb * B + 1.7 * d)


def watanabe_form_factor(lpp_m, beam_m, draught_m, block_coefficient):
    """Form factor k [-] (1 + k multiplies C_F) by Watanabe's formula.

    Parameters
    ----------
    lpp_m : float or ndarray
        Length between perpendiculars L [m].
    beam_m : float or ndarray
        Beam B [m].
    draught_m : float or ndarray
        Draught d [m].
    block_coefficient : float or ndarray
        Block coefficient C_B [-].

    Returns
    -------
    ndarray
        k [-] (0-d for scalar inputs).

    Notes
    -----
    ``k = -0.095 + 25.6 C_B / ((L/B)^2 sqrt(B/d))``. Used only when a vessel
    has no resistance data: C_T ~ (1 + k) C_F at full scale (wave resistance
    neglected at the low Froude numbers of merchant ships).
    """
    L, B, d, cb = (np.asarray(x, dtype=float) for x in (lpp_m, beam_m, draught_m, block_coefficient))
    return -0.095 + 25.6 * cb / ((L / B) ** 2 * np.sqrt(B / d))


def r_uu_from_ct(c_t, wetted_surface_m2, lpp_m):
    """R'uu = R0 / (rho/2 L^2 U^2) = C_T S / L^2 [-] from a total resistance coefficient.

    Parameters
    ----------
    c_t : float or ndarray
        Total resistance coefficient C_T [-].
    wetted_surface_m2 : float or ndarray
        Wetted surface S [m^2].
    lpp_m : float or ndarray
        Length between perpendiculars L [m].

    Returns
    -------
    ndarray
        R'uu [-] (0-d for scalar inputs).

    Notes
    -----
    Hasegawa (1980) eq. 24 and docs/conventions.md §7.
    """
    return np.asarray(c_t, dtype=float) * np.asarray(wetted_surface_m2, dtype=float) / np.asarray(lpp_m, dtype=float) ** 2


@dataclass(frozen=True)
class ScaledResistance:
    """Result of :func:`scale_r_uu` (all non-dimensional unless stated)."""

    r_uu_ship: float  # full-scale R'uu [-]
    c_t_model: float
    c_f_model: float
    c_t_ship: float
    c_f_ship: float
    re_model: float
    re_ship: float
    froude: float


def scale_r_uu(model_r_uu, model_lpp_m, ship_lpp_m, froude, s_over_l2, nu_model=NU_BASIN,
               nu_ship=NU_SEA, c_a=0.0):
    """Scale a model-test R'uu to full scale at equal Froude number (ITTC-1957, 2-D method).

    Parameters
    ----------
    model_r_uu : float
        R0 / (rho/2 L^2 V^2) of the model [-].
    model_lpp_m, ship_lpp_m : float
        Length between perpendiculars of the model and of the ship [m].
    froude : float
        Fn = V / sqrt(g L) [-], equal for model and ship.
    s_over_l2 : float
        Wetted surface / L^2 [-] (geometric, the same at both scales).
    nu_model, nu_ship : float
        Kinematic viscosity [m^2/s], 1.14e-6 (basin) and 1.19e-6 (sea) by default.
    c_a : float
        Correlation allowance [-], 0 by default.

    Returns
    -------
    ScaledResistance
        The full-scale R'uu and the intermediate coefficients [-] and Reynolds numbers [-]
        (fields documented on :class:`ScaledResistance`).

    Notes
    -----
    ``C_T = R'uu L^2 / S``; ``C_T,ship = C_T,model - C_F(Re_m) + C_F(Re_s) + C_A`` with
    ``C_F = 0.075 / (log10 Re - 2)^2`` (ITTC 1957), ``Re = Fn sqrt(g L) L / nu``;
    back to ``R'uu,ship = C_T,ship S / L^2``. docs/conventions.md §7; Hasegawa (1980) §3.4
    ("the ordinary sequence used in the field of ship resistance").
    """
    re_m = froude * np.sqrt(G_ACC * model_lpp_m) * model_lpp_m / nu_model
    re_s = froude * np.sqrt(G_ACC * ship_lpp_m) * ship_lpp_m / nu_ship
    ct_m = model_r_uu / s_over_l2
    cf_m, cf_s = float(ittc57_cf(re_m)), float(ittc57_cf(re_s))
    ct_s = ct_m - cf_m + cf_s + c_a
    return ScaledResistance(r_uu_ship=float(ct_s * s_over_l2), c_t_model=float(ct_m), c_f_model=cf_m,
                            c_t_ship=float(ct_s), c_f_ship=cf_s, re_model=float(re_m),
                            re_ship=float(re_s), froude=float(froude))


# ---------------------------------------------------------------------------
# Resistance due to steering R'dd
# ---------------------------------------------------------------------------

def fujii_f_alpha(aspect_ratio):
    """Slope of the rudder normal-force coefficient f_alpha(Lambda) [1/rad] (Fujii's formula).

    Parameters
    ----------
    aspect_ratio : float or ndarray
        Rudder aspect ratio Lambda [-].

    Returns
    -------
    ndarray
        f_alpha [1/rad] (0-d for a scalar input).

    Notes
    -----
    ``f_alpha = 6.13 Lambda / (Lambda + 2.25)`` (Hasegawa (1980) eq. 14, Fujii & Tsuda 1961).
    Table 1: Lambda = 2.17 -> 3.01 (model A), 1.40 -> 2.35 (model B).
    """
    lam = np.asarray(aspect_ratio, dtype=float)
    return 6.13 * lam / (lam + 2.25)


def propeller_loading(r_uu, lpp_m, propeller_diameter_m, wake_fraction, thrust_deduction):
    """Propeller loading K_T / J^2 [-] from the straight-running thrust balance.

    Parameters
    ----------
    r_uu : float or ndarray
        Straight-running resistance R'uu = R0 / (rho/2 L^2 U^2) [-].
    lpp_m : float or ndarray
        Length between perpendiculars L [m].
    propeller_diameter_m : float
        Propeller diameter D [m].
    wake_fraction : float
        Effective wake fraction w at the propeller [-].
    thrust_deduction : float
        Thrust deduction fraction t [-].

    Returns
    -------
    ndarray
        K_T / J^2 [-] (0-d for scalar inputs).

    Notes
    -----
    ``T (1 - t) = R0`` (Hasegawa (1980) §2.4), ``T = K_T rho n^2 D^4`` and
    ``J = u_P / (n D)``, ``u_P = (1 - w) U``, hence
    ``K_T / J^2 = T / (rho u_P^2 D^2) = R'uu L^2 / (2 (1 - t) (1 - w)^2 D^2)``.
    Used when a vessel gives no propeller loading.
    """
    return (np.asarray(r_uu, dtype=float) * np.asarray(lpp_m, dtype=float) ** 2
            / (2.0 * (1.0 - thrust_deduction) * (1.0 - wake_fraction) ** 2 * propeller_diameter_m ** 2))


def resistance_dd(rudder_area_m2, lpp_m, wake_fraction, epsilon, kappa, kt_over_j2, f_alpha):
    """Resistance coefficient due to steering R'dd [-] (non-dim by rho/2 L^2 U0^2, per rad^2).

    Parameters
    ----------
    rudder_area_m2 : float
        Rudder area A_R [m^2].
    lpp_m : float
        Length between perpendiculars L [m].
    wake_fraction : float
        Effective wake fraction w at the propeller [-].
    epsilon : float
        Ratio of rudder to propeller wake, (1 - w_R)/(1 - w_P) [-] (MMG).
    kappa : float
        Propeller-slipstream factor of the rudder inflow [-] (MMG).
    kt_over_j2 : float
        Propeller loading K_T / J^2 [-].
    f_alpha : float
        Rudder normal-force slope [1/rad], :func:`fujii_f_alpha`.

    Returns
    -------
    ndarray
        R'dd [-] per rad^2 (0-d for scalar inputs).

    Notes
    -----
    ``R'dd = (A_R/L^2) (1 - w)^2 eps^2 (1 + kappa (8/pi) K_T/J^2) f_alpha(Lambda)``
    (Hasegawa (1980) eq. 16 made non-dimensional in eq. 24; F_N sin delta ~ -R_dd delta^2).
    """
    return (np.asarray(rudder_area_m2, dtype=float) / np.asarray(lpp_m, dtype=float) ** 2
            * (1.0 - wake_fraction) ** 2 * epsilon ** 2
            * (1.0 + kappa * (8.0 / np.pi) * kt_over_j2) * f_alpha)


@dataclass(frozen=True)
class WeightingFactors:
    """Hasegawa's weights for one constraint. lambda in [% per rad^2], coefficients [-]."""

    constraint: str
    lambda1: float
    lambda2: float
    lambda3: float
    R_uu: float
    R_dd: float
    R_rr: float


def weighting_factors(R_uu, R_dd, R_rr, constraint):
    """lambda1..lambda3 [%/rad^2] from R'uu, R'dd, R'rr [-] for ``constraint``.

    Parameters
    ----------
    R_uu : float
        Straight-running resistance coefficient R'uu [-] (> 0).
    R_dd : float
        Resistance coefficient due to steering R'dd [-] (:func:`resistance_dd`).
    R_rr : float
        Resistance increment coefficient due to yawing R'rr [-] (:func:`resistance_rr`).
    constraint : {'constant_speed', 'on_schedule'}
        The voyage constraint (CONSTRAINTS) that sets lambda1.

    Returns
    -------
    WeightingFactors
        lambda1..3 [%/rad^2] and the coefficients [-] (fields documented on
        :class:`WeightingFactors`).

    Notes
    -----
    ``lambda1 = 50`` (constant speed, eq. 25) or ``150`` (on schedule, eq. 27);
    ``lambda2 = 100 R'dd / R'uu``, ``lambda3 = 100 R'rr / R'uu`` (Hasegawa (1980) eq. 24).
    """
    if constraint not in LAMBDA1:
        raise ValueError(f"Parameter `constraint`: must be one of {CONSTRAINTS}, got {constraint!r}")
    if not R_uu > 0:
        raise ValueError(f"Parameter `R_uu`: must be > 0, got {R_uu}")
    return WeightingFactors(constraint=constraint, lambda1=LAMBDA1[constraint],
                            lambda2=float(100.0 * R_dd / R_uu), lambda3=float(100.0 * R_rr / R_uu),
                            R_uu=float(R_uu), R_dd=float(R_dd), R_rr=float(R_rr))


# ---------------------------------------------------------------------------
# J of a record
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class CriterionTerms:
    """J [%] and its three terms: course deviation, rudder, rate of turn."""

    J: float
    J_course: float
    J_rudder: float
    J_rate: float


def criterion(psi_dev_rad, delta_rad, r_prime, lambda1, lambda2, lambda3):
    """J = lambda1 mean(psi^2) + lambda2 mean(delta^2) + lambda3 mean(r'^2) [%].

    Parameters
    ----------
    psi_dev_rad : ndarray
        Course deviation [rad].
    delta_rad : ndarray
        Rudder angle [rad].
    r_prime : ndarray
        Non-dimensional rate of turn r L / U [-] (r in rad/s).
    lambda1, lambda2, lambda3 : float
        Hasegawa's weights [%/rad^2] (:func:`weighting_factors`).

    Returns
    -------
    CriterionTerms
        J [%] and its three terms [%] (fields documented on :class:`CriterionTerms`).

    Notes
    -----
    Hasegawa (1980) §3.4 ("Generally J = ..."), means over equally weighted
    samples of a uniform grid (resample first if the record is not uniform).
    """
    psi, dlt, rp = (np.asarray(x, dtype=float) for x in (psi_dev_rad, delta_rad, r_prime))
    for name, x in (("psi_dev_rad", psi), ("delta_rad", dlt), ("r_prime", rp)):
        if x.size == 0 or not np.all(np.isfinite(x)):
            raise ValueError(f"Parameter `{name}`: needs at least one sample and only finite values")
    jc, jd, jr = lambda1 * np.mean(psi ** 2), lambda2 * np.mean(dlt ** 2), lambda3 * np.mean(rp ** 2)
    return CriterionTerms(J=float(jc + jd + jr), J_course=float(jc), J_rudder=float(jd), J_rate=float(jr))


#: default cut-off of the wave filter [Hz]: periods below 20 s are wave-frequency yaw
WAVE_CUTOFF_HZ = 0.05
WAVE_FILTER_ORDER = 4


def wave_filter_yaw_rate(r, dt_s, cutoff_hz=WAVE_CUTOFF_HZ, order=WAVE_FILTER_ORDER):
    """Remove wave-frequency yaw from a yaw-rate record (Hasegawa (1980) §4.1).

    Parameters
    ----------
    r : ndarray
        Yaw rate on a uniform grid [any unit, e.g. deg/s].
    dt_s : float
        Sample interval [s].
    cutoff_hz : float
        -3 dB cut-off [Hz] (applied twice: zero phase).
    order : int
        Butterworth order.

    Returns
    -------
    ndarray
        The steering-frequency part of r [same unit as ``r``].

    Notes
    -----
    Zero-phase Butterworth low-pass (``scipy.signal.sosfiltfilt``), cut-off
    0.05 Hz by default: wave encounter periods of 5–15 s lie above it, the
    steering motions of merchant ships (periods of one to several minutes,
    Hasegawa's dominant steering frequency ~0.01 rad/s) well below. The paper
    asks for "a certain filter designed for the proper separation" (§4.1);
    offline batch analysis allows the non-causal zero-phase form. The paper's
    alternative, the "model reference" method, needs K and T and is what the
    predicted J (:func:`predicted_criterion_pd`) amounts to.
    """
    r = np.asarray(r, dtype=float)
    nyq = 0.5 / dt_s
    if not 0 < cutoff_hz < nyq:
        raise ValueError(f"Parameter `cutoff_hz`: must lie in (0, Nyquist={nyq:g} Hz), got {cutoff_hz}")
    sos = butter(order, cutoff_hz / nyq, btype="low", output="sos")
    return sosfiltfilt(sos, r)


# ---------------------------------------------------------------------------
# Predicted J of a vessel: Nomoto model under a standard disturbance
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class YawDisturbance:
    """Standard yaw disturbance: an equivalent rudder angle delta_w as a Gauss–Markov process.

    ``d delta_w/dt = -delta_w / tau + sqrt(2 sigma^2 / tau) xi(t)`` (xi unit white
    noise), so delta_w is stationary with rms ``sigma_deg`` [deg] and
    autocorrelation ``exp(-|s| / tau_s)`` [s]. It enters the Nomoto model as
    ``T dr/dt + r = K (delta + delta_w)``.

    Defaults sigma = 1 deg, tau = 30 s: the low-frequency yaw moment of wind
    gusts and wave drift that an autopilot must (and can) counteract is
    commonly a rudder offset of order one degree, varying over tens of
    seconds to a minute; wave-frequency yaw (periods < 20 s) is excluded, as
    the paper excludes it from the rate-of-turn term (§4.1). J is
    proportional to sigma^2 (linear model), so with sigma = 1 deg the
    predicted J reads "per (1 deg)^2 of disturbance"; tau sets which ships it
    hurts most (slow ships, large T, feel slow disturbances more).
    """

    sigma_deg: float = 1.0
    tau_s: float = 30.0

    def __post_init__(self):
        if not self.sigma_deg > 0:
            raise ValueError(f"Parameter `sigma_deg`: must be > 0, got {self.sigma_deg}")
        if not self.tau_s > 0:
            raise ValueError(f"Parameter `tau_s`: must be > 0, got {self.tau_s}")

    def describe(self) -> str:
        return (f"equivalent rudder disturbance, first-order Gauss-Markov: "
                f"sigma={self.sigma_deg:g} deg, tau={self.tau_s:g} s")


@dataclass(frozen=True)
class PredictedCriterion:
    """Closed-form J [%] of the Nomoto model under a YawDisturbance, with its terms.

    kp [rad/rad = deg/deg], kd [s], kw [-] (disturbance feed-forward, 0 for PD);
    variances in rad^2, (rad/s)^2.
    """

    J: float
    J_course: float
    J_rudder: float
    J_rate: float
    kp: float
    kd: float
    kw: float
    var_psi: float
    var_delta: float
    var_r: float


def _nomoto_state_space(K, T, disturbance):
    """State x = [psi, r, delta_w] (rad, rad/s, rad): dx = A x dt + B delta dt + G dW."""
    if not K > 0:
        raise ValueError(f"Parameter `K`: must be > 0 [1/s], got {K}")
    if not T > 0:
        raise ValueError(f"Parameter `T`: must be > 0 [s], got {T}")
    tau = disturbance.tau_s
    A = np.array([[0.0, 1.0, 0.0], [0.0, -1.0 / T, K / T], [0.0, 0.0, -1.0 / tau]])
    B = np.array([[0.0], [K / T], [0.0]])
    sigma = np.deg2rad(disturbance.sigma_deg)
    Gq = np.zeros((3, 3))
    Gq[2, 2] = 2.0 * sigma ** 2 / tau  # spectral density of the white noise driving delta_w
    return A, B, Gq


def _closed_loop(K, T, gains, w, lpp_m, speed_mps, disturbance):
    A, B, Gq = _nomoto_state_space(K, T, disturbance)
    gains = np.asarray(gains, dtype=float).reshape(1, 3)
    Acl = A - B @ gains
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        raise ValueError(f"Parameter `gains`: closed loop unstable for gains {gains.ravel().tolist()}")
    P = solve_continuous_lyapunov(Acl, -Gq)
    var_psi, var_r = P[0, 0], P[1, 1]
    var_delta = float((gains @ P @ gains.T)[0, 0])
    scale = (lpp_m / speed_mps) ** 2  # r' = r L / U
    jc, jd, jr = w.lambda1 * var_psi, w.lambda2 * var_delta, w.lambda3 * scale * var_r
    return PredictedCriterion(J=float(jc + jd + jr), J_course=float(jc), J_rudder=float(jd),
                              J_rate=float(jr), kp=float(gains[0, 0]), kd=float(gains[0, 1]),
                              kw=float(gains[0, 2]), var_psi=float(var_psi),
                              var_delta=var_delta, var_r=float(var_r))


def predicted_criterion_pd(K, T, kp, kd, weights, lpp_m, speed_mps, disturbance=YawDisturbance()):
    """Stationary J [%] of the Nomoto model with a PD autopilot, in closed form.

    Parameters
    ----------
    K : float
        Nomoto gain index [1/s] (> 0).
    T : float
        Nomoto time constant [s] (> 0).
    kp : float
        Proportional gain [deg/deg] of the autopilot delta = -kp psi - kd r.
    kd : float
        Derivative gain [s] of the same autopilot.
    weights : WeightingFactors
        lambda1..3 [%/rad^2] (:func:`weighting_factors`).
    lpp_m : float
        Length between perpendiculars L [m], for r' = r L / U.
    speed_mps : float
        Speed U [m/s], for r' = r L / U.
    disturbance : YawDisturbance
        The standard yaw disturbance (sigma [deg], tau [s]).

    Returns
    -------
    PredictedCriterion
        J [%], its terms [%], the gains and the variances (fields and units documented on
        :class:`PredictedCriterion`).

    Notes
    -----
    Closed loop ``dx = (A - B k) x dt + G dW`` with x = [psi, r, delta_w]; the
    stationary covariance P solves ``(A - B k) P + P (A - B k)^T + G Q G^T = 0``
    (``scipy.linalg.solve_continuous_lyapunov``); then mean(psi^2) = P00,
    mean(r^2) = P11, mean(delta^2) = k P k^T and J follows Hasegawa (1980) §3.4.
    """
    return _closed_loop(K, T, [kp, kd, 0.0], weights, lpp_m, speed_mps, disturbance)


def lqr_autopilot(K, T, weights, lpp_m, speed_mps, disturbance=YawDisturbance()):
    """J-optimal autopilot of the Nomoto model (LQR with J's weights) and its J [%].

    Parameters
    ----------
    K : float
        Nomoto gain index [1/s] (> 0).
    T : float
        Nomoto time constant [s] (> 0).
    weights : WeightingFactors
        lambda1..3 [%/rad^2] (:func:`weighting_factors`).
    lpp_m : float
        Length between perpendiculars L [m], for r' = r L / U.
    speed_mps : float
        Speed U [m/s], for r' = r L / U.
    disturbance : YawDisturbance
        The standard yaw disturbance (sigma [deg], tau [s]).

    Returns
    -------
    PredictedCriterion
        J [%], its terms [%], the gains kp [deg/deg], kd [s], kw [-] and the variances
        (fields and units documented on :class:`PredictedCriterion`).

    Notes
    -----
    Minimises ``lambda1 E psi^2 + lambda2 E delta^2 + lambda3 (L/U)^2 E r^2``
    over state feedback ``delta = -kp psi - kd r - kw delta_w`` on the model of
    :func:`predicted_criterion_pd`: ``Q = diag(lambda1, lambda3 (L/U)^2, 0)``,
    ``R = lambda2``, ``k = R^-1 B^T S`` with S from
    ``scipy.linalg.solve_continuous_are``. Because delta_w is exogenous (not
    controllable), kp and kd equal the LQR gains of the two-state Nomoto model
    (psi, r); kw is the feed-forward of the disturbance, which with measured
    psi and r is observable (delta_w = (T dr/dt + r)/K - delta). With full
    state information the LQR is the minimum-J causal controller, so its J is
    a lower bound for every autopilot of this ship under this disturbance.
    The same J also equals ``trace(S G Q G^T)``.
    """
    A, B, _ = _nomoto_state_space(K, T, disturbance)
    if not weights.lambda2 > 0:
        raise ValueError(f"Parameter `weights`: lambda2 must be > 0, got {weights.lambda2}")
    Q = np.diag([weights.lambda1, weights.lambda3 * (lpp_m / speed_mps) ** 2, 0.0])
    R = np.array([[weights.lambda2]])
    S = solve_continuous_are(A, B, Q, R)
    k = (B.T @ S) / weights.lambda2
    return _closed_loop(K, T, k.ravel(), weights, lpp_m, speed_mps, disturbance)


def lqr_cost_trace(K, T, weights, lpp_m, speed_mps, disturbance=YawDisturbance()):
    """Optimal J [%] as ``trace(S G Q G^T)`` (the ARE form; a cross-check of lqr_autopilot).

    Parameters
    ----------
    K : float
        Nomoto gain index [1/s] (> 0).
    T : float
        Nomoto time constant [s] (> 0).
    weights : WeightingFactors
        lambda1..3 [%/rad^2] (:func:`weighting_factors`).
    lpp_m : float
        Length between perpendiculars L [m], for r' = r L / U.
    speed_mps : float
        Speed U [m/s], for r' = r L / U.
    disturbance : YawDisturbance
        The standard yaw disturbance (sigma [deg], tau [s]).

    Returns
    -------
    float
        The optimal J [%].
    """
    A, B, Gq = _nomoto_state_space(K, T, disturbance)
    Q = np.diag([weights.lambda1, weights.lambda3 * (lpp_m / speed_mps) ** 2, 0.0])
    S = solve_continuous_are(A, B, Q, np.array([[weights.lambda2]]))
    return float(np.trace(S @ Gq))


#: fleet-default PD autopilot: proportional gain [deg/deg] (default_pd_gains)
DEFAULT_KP = 1.5
#: fleet-default closed-loop damping ratio [-] that fixes the default kd (default_pd_gains)
DEFAULT_ZETA = 0.8


def default_pd_gains(K, T, kp=DEFAULT_KP, zeta=DEFAULT_ZETA):
    """Fleet-default PD gains: kp [deg/deg] given, kd [s] for closed-loop damping ``zeta``.

    Parameters
    ----------
    K : float
        Nomoto gain index [1/s] (> 0).
    T : float
        Nomoto time constant [s] (> 0).
    kp : float
        Proportional gain [deg/deg] (DEFAULT_KP).
    zeta : float
        Closed-loop damping ratio [-] (DEFAULT_ZETA).

    Returns
    -------
    kp : float
        Proportional gain [deg/deg].
    kd : float
        Derivative gain [s], floored at 0.

    Notes
    -----
    The one source of the default autopilot: the criterion's vessel scope
    (seatrial.criterion) and the simulated course keeping (seatrial.sim) use it.

    The PD loop ``T psi'' + (1 + K kd) psi' + K kp psi = 0`` has
    ``omega_n = sqrt(K kp / T)`` and ``zeta = (1 + K kd) / (2 sqrt(T K kp))``;
    hence ``kd = (2 zeta sqrt(T K kp) - 1) / K``, floored at 0.
    kp = 1.5 is a common rudder-ratio setting of merchant autopilots (1–3),
    zeta = 0.8 a common design damping.
    """
    if not (K > 0 and T > 0):
        raise ValueError(f"Parameters `K`, `T`: must be > 0, got K={K}, T={T}")
    kd = (2.0 * zeta * np.sqrt(K * kp * T) - 1.0) / K
    return float(kp), float(max(kd, 0.0))
