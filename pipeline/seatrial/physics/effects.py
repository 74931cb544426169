"""Model extensions ("effects") of Nomoto's first-order steering model.

Base model (docs/conventions.md §2)::

    T r' + r = K (delta - delta_r),   psi' = r          r [deg/s], delta [deg]

Each effect adds a few parameters with a physical meaning. For each one this
module gives

1. an open-loop simulation driven by a sampled (measured) rudder, fast enough
   for an output-error fit loop: exact first-order-hold (FOH) discretisation
   with ``scipy.signal.lfilter`` where the model is linear with constant
   coefficients (seatrial.physics.nomoto), a tight fixed-step RK4 over the
   sample grid (rudder linear between samples) where it is nonlinear or
   time-varying; never a general ODE solver;
2. a plant with the interface of :mod:`seatrial.physics.zigzag`
   (``initial_state(psi0, r0)`` and ``run(t_abs_uniform, rudder, state)``)
   so that closed-loop trials can be generated WITH the effect; nonlinear
   plants integrate with RK4 on sub-steps of at most ``h_max`` (default
   0.02 s) (:mod:`seatrial.physics.plants`);
3. its description in :data:`EFFECTS` (name, parameters with units, scope,
   one-line physical explanation, residual signature it explains).

The model-gap fit (seatrial.gaps) runs on a coarse uniform grid with the rudder
as exact cell means (``cell_average``): ``simulate_cells`` (exact for
cell-constant input) and ``etd_cells`` (exponential integrator of the cubic
and speed-scaled models, exactly ``simulate_cells`` when they vanish), in
:mod:`seatrial.physics.cells`.

Effects and sources
-------------------
- ``neutral_rudder``: delta_r, rudder angle that holds a straight course
  (propeller-induced asymmetry). Journée (1970) eq. 1.
- ``nonlinear_damping``: Norrbin's cubic ``T r' + r + alpha r^3 = K delta``
  (Norrbin 1963; Fossen, *Handbook of Marine Craft Hydrodynamics*, 2011, §7.2).
- ``course_instability``: Norrbin's model with a negative linear term,
  ``T r' + n1 r + n3 r^3 = K delta``, n1 < 0 (normalised to n1 = -1 in the fit):
  the straight course is unstable and the steady turn has a spiral loop of
  half-width ``(2/3) |n1| sqrt(|n1| / (3 n3)) / K`` (:func:`spiral_loop_half_width`;
  Norrbin 1963, Fossen 2011 §7.2). Plant: :func:`CourseUnstablePlant` (closed loop).
- ``second_order``: Nomoto's second-order model
  ``T1 T2 r'' + (T1 + T2) r' + r = K (delta + T3 delta')`` (Nomoto et al. 1957),
  simulated exactly as the sum of two first-order FOH filters (partial fractions).
- ``dead_time``: the yaw responds to ``delta(t - tau)`` (steering-gear/rudder
  feedback lag, logger misalignment).
- ``speed_loss``: K = K' U/L, T = T' L/U with U the measured speed
  (non-dimensional indices constant, docs/conventions.md §2); generalised to
  ``K = K0 (U/U0)^p``, ``T = T0 (U0/U)^p`` with p fitted (p = 1 is Nomoto scaling).
- ``wind``: the logged apparent wind as a rudder offset G q(t) (Blendermann 1994 and the
  leeway's hull moment; :mod:`seatrial.physics.wind`), one gain G; only where wind is logged.
- ``heading_drift``: measured heading = ship heading + b t (a per-trial asymmetry: no
  gyrocompass drifts degrees per minute and a current does not turn the heading;
  docs/model_gaps.md "Causes").
- ``wave_yaw``: measured heading = ship heading + A sin(2 pi t / Tw + phi)
  (first-order wave-induced yaw at the encounter period).

All functions are pure: arrays in, arrays out; angles in degrees, times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seatrial.physics.cells import (
    second_order_split,
)
from seatrial.physics.nomoto import check_uniform, simulate_heading

__all__ = ["EFFECTS", "EFFECT_NAMES", "EffectInfo", "ParamInfo", "delay_signal", "heading_drift", "simulate_dead_time",
           "simulate_extended", "simulate_norrbin", "simulate_second_order", "simulate_speed_loss", "wave_yaw"]

# --------------------------------------------------------------------------------------
# Descriptions
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParamInfo:
    """One effect parameter: name, unit, start value and bounds for a fit."""

    name: str
    unit: str
    x0: float
    lower: float
    upper: float


@dataclass(frozen=True)
class EffectInfo:
    """Description of a candidate effect.

    scope: 'vessel' (parameters shared by all trials of a vessel) or 'trial'
    (the effect has per-trial linear parameters, listed in ``trial_params``,
    which the fit projects out; ``params`` are still vessel-level).
    ``excludes``: effects it cannot be combined with (a different dynamics core).
    """

    name: str
    label: str
    params: tuple[ParamInfo, ...]
    scope: str
    explanation: str
    signature: str
    trial_params: tuple[tuple[str, str], ...] = ()
    excludes: tuple[str, ...] = ()
    needs_speed: bool = False
    needs_wind: bool = False  # tried only where the wind is logged on every trial


EFFECTS: dict[str, EffectInfo] = {e.name: e for e in (
    EffectInfo(
        "neutral_rudder", "port/starboard asymmetry as a neutral rudder angle",
        (ParamInfo("delta_r_deg", "deg", 0.0, -10.0, 10.0),),
        "vessel",
        "equal port and starboard rudder do not give equal yaw: the response is that of a rudder "
        "offset by delta_r; candidate causes: a neutral rudder angle from a propeller or hull "
        "asymmetry, wind or current, a one-sided course instability, a rudder-indicator offset",
        "port/starboard asymmetry: overshoots larger on one side, residual heading ramps "
        "with the same sign in every half-cycle",
    ),
    EffectInfo(
        "wind", "wind yaw moment (Blendermann 1994, with the leeway's hull moment)",
        (ParamInfo("wind_gain_deg", "deg", 0.0, -1e6, 1e6),),
        "vessel",
        "the logged apparent wind turns the ship: its yaw moment and the hull's moment at the leeway "
        "it causes act as a rudder offset G q(t) that varies along the record with the wind's speed "
        "and angle (q: Blendermann's coefficients and the hull's lateral-force centre, "
        "seatrial.physics.wind); one gain G for the vessel",
        "an asymmetry that follows the logged wind: per-trial offsets and drifts that order with the "
        "lateral wind, changing within a trial as the heading swings the wind angle",
        needs_wind=True,
    ),
    EffectInfo(
        "nonlinear_damping", "nonlinear yaw damping (Norrbin)",
        (ParamInfo("alpha_s2_deg2", "s^2/deg^2", 0.0, -50.0, 500.0),),
        "vessel",
        "yaw damping grows with yaw rate (cubic Norrbin term), so the ship is relatively "
        "less responsive at large rudder angles: one linear K, T cannot fit 10/10 and 20/20 together",
        "amplitude dependence: the linear model overshoots the large-amplitude (20/20) trials "
        "and undershoots the small ones, error largest at peak yaw rate",
        excludes=("second_order", "course_instability"),
    ),
    EffectInfo(
        "course_instability", "course instability (Norrbin, negative linear damping)",
        (ParamInfo("alpha_s2_deg2", "s^2/deg^2", 0.0, 0.0, 500.0),),
        "vessel",
        "the linear yaw damping is negative (T r' - r + alpha r^3 = K delta, Norrbin's model with "
        "n1 < 0): the straight course is unstable, only the cubic damping holds the yaw rate, and "
        "the steady turn r(delta) has a spiral loop (hysteresis) around the neutral rudder angle",
        "amplitude dependence stronger than a stable cubic gives: the small-amplitude (10/10) "
        "zigzags overshoot far more than a linear model predicts, the yaw rate keeps growing "
        "after small rudder",
        excludes=("second_order", "nonlinear_damping"),
    ),
    EffectInfo(
        "second_order", "second-order yaw dynamics (Nomoto T1, T2, T3)",
        (ParamInfo("T2_s", "s", 2.0, 0.01, 200.0), ParamInfo("T3_s", "s", 1.0, 0.0, 200.0)),
        "vessel",
        "sway-yaw coupling gives a second time constant T2 and a rudder zero T3: the yaw "
        "response starts slower/faster than a single exponential",
        "short error transients right after each rudder reversal, same in every half-cycle "
        "and amplitude",
        excludes=("nonlinear_damping", "speed_loss", "course_instability"),
    ),
    EffectInfo(
        "dead_time", "response dead time",
        (ParamInfo("tau_s", "s", 0.5, 0.0, 30.0),),
        "vessel",
        "the ship responds to the rudder a few seconds late (steering-gear feedback lag or "
        "logger time misalignment between rudder and heading)",
        "every heading extreme of the simulation comes early by the same time; the error "
        "changes sign at each reversal",
    ),
    EffectInfo(
        "speed_loss", "speed loss (K, T scaled with measured speed)",
        (ParamInfo("exponent", "-", 1.0, -3.0, 5.0),),
        "vessel",
        "the ship slows down during the manoeuvre; with constant non-dimensional indices "
        "K = K' U/L grows smaller and T = T' L/U larger as speed drops",
        "the model fits the first half-cycles but drifts in the later ones as speed falls; "
        "periods lengthen through the record",
        excludes=("second_order",), needs_speed=True,
    ),
    EffectInfo(
        "heading_drift", "heading drift",
        (),
        "trial",
        "the measured heading drifts linearly (gyro/compass drift, or a current turning the "
        "ship's track); fitted per trial",
        "a residual heading that grows linearly with time, independent of the rudder",
        trial_params=(("drift_deg_min", "deg/min"),),
    ),
    EffectInfo(
        "wave_yaw", "wave-induced yaw",
        (ParamInfo("period_s", "s", 10.0, 2.0, 60.0),),
        "trial",
        "waves make the heading oscillate at the encounter period; amplitude and phase per trial",
        "a periodic residual at one period much shorter than the zigzag period, "
        "unrelated to the rudder",
        trial_params=(("amplitude_deg", "deg"), ("phase_deg", "deg")),
    ),
)}

#: candidate order (ties are broken by this order)
EFFECT_NAMES: tuple[str, ...] = tuple(EFFECTS)


# --------------------------------------------------------------------------------------
# Open-loop simulations
# --------------------------------------------------------------------------------------


def delay_signal(t: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """``x(t - tau)`` on the grid ``t`` by linear interpolation; x[0] held before t[0].

    Parameters
    ----------
    t : ndarray
        Sample times, increasing [s].
    x : ndarray
        The signal at ``t``, any unit [unit of x].
    tau_s : float
        Delay, >= 0 [s].

    Returns
    -------
    ndarray
        The delayed signal at ``t`` [unit of x].
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if tau_s == 0.0:
        return x.copy()
    return np.interp(t - tau_s, t, x, left=x[0])


def heading_drift(t: np.ndarray, drift_deg_min: float) -> np.ndarray:
    """Linear heading drift b t for a drift rate b.

    Parameters
    ----------
    t : ndarray
        Time [s].
    drift_deg_min : float
        Drift rate b [deg/min].

    Returns
    -------
    ndarray
        The drift b t [deg].
    """
    return np.asarray(t, dtype=float) * drift_deg_min / 60.0


def wave_yaw(t: np.ndarray, amplitude_deg: float, period_s: float, phase_deg: float) -> np.ndarray:
    """First-order wave-induced yaw ``A sin(2 pi t / Tw + phi)``.

    Parameters
    ----------
    t : ndarray
        Time [s].
    amplitude_deg : float
        Amplitude A [deg].
    period_s : float
        Wave period Tw [s].
    phase_deg : float
        Phase phi [deg].

    Returns
    -------
    ndarray
        The wave yaw [deg].
    """
    return amplitude_deg * np.sin(2.0 * np.pi * np.asarray(t, dtype=float) / period_s
                                  + np.radians(phase_deg))


def _rk4_yaw(h: float, u: list[float], K: list[float] | float, T: list[float] | float, alpha: float,
             r0: float, n_sub: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """RK4 of ``T r' + r + alpha r^3 = K u``, ``psi' = r`` on a uniform grid.

    u, K, T sampled on the grid (lists or scalars for K, T), linear between
    samples; ``n_sub`` RK4 sub-steps per interval. Returns (psi from 0, r).
    """
    n = len(u)
    psi = [0.0] * n
    r = [0.0] * n
    r[0] = rk = float(r0)
    pk = 0.0
    hs = h / n_sub
    for k in range(n - 1):
        ua, ub = u[k], u[k + 1]
        Ka, Kb = (K, K) if isinstance(K, float) else (K[k], K[k + 1])
        Ta, Tb = (T, T) if isinstance(T, float) else (T[k], T[k + 1])
        for j in range(n_sub):
            s0 = j / n_sub
            s1 = (j + 0.5) / n_sub
            s2 = (j + 1.0) / n_sub
            u0 = ua + (ub - ua) * s0
            u1 = ua + (ub - ua) * s1
            u2 = ua + (ub - ua) * s2
            K0 = Ka + (Kb - Ka) * s0
            K1 = Ka + (Kb - Ka) * s1
            K2 = Ka + (Kb - Ka) * s2
            T0 = Ta + (Tb - Ta) * s0
            T1 = Ta + (Tb - Ta) * s1
            T2 = Ta + (Tb - Ta) * s2
            k1 = (K0 * u0 - rk - alpha * rk * rk * rk) / T0
            ra = rk + 0.5 * hs * k1
            k2 = (K1 * u1 - ra - alpha * ra * ra * ra) / T1
            rb = rk + 0.5 * hs * k2
            k3 = (K1 * u1 - rb - alpha * rb * rb * rb) / T1
            rc = rk + hs * k3
            k4 = (K2 * u2 - rc - alpha * rc * rc * rc) / T2
            pk += hs * (rk + 2.0 * ra + 2.0 * rb + rc) / 6.0
            rk += hs * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        psi[k + 1] = pk
        r[k + 1] = rk
    return np.asarray(psi), np.asarray(r)


def _n_sub(h: float, T_min: float, alpha: float, r_scale: float) -> int:
    """RK4 sub-steps so that each step is at most a tenth of the effective time constant."""
    t_eff = T_min / (1.0 + 3.0 * max(alpha, 0.0) * r_scale ** 2)
    return max(1, int(math.ceil(h / (0.1 * max(t_eff, 1e-6)))))


def simulate_norrbin(t: np.ndarray, rudder_deg: np.ndarray, K: float, T: float, alpha: float,
                     delta_r_deg: float = 0.0, r0_deg_s: float = 0.0, psi0_deg: float = 0.0,
                     speed_mps: np.ndarray | None = None, speed_ref_mps: float | None = None,
                     exponent: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Heading and yaw rate of Norrbin's model ``T r' + r + alpha r^3 = K (delta - delta_r)``.

    Parameters
    ----------
    t : ndarray
        Equally spaced sample times [s].
    rudder_deg : ndarray
        Rudder angle, positive = bow to starboard [deg].
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    alpha : float
        Cubic damping; 0 = first-order Nomoto [s^2/deg^2].
    delta_r_deg : float
        Neutral rudder angle [deg].
    r0_deg_s : float
        Initial yaw rate [deg/s].
    psi0_deg : float
        Initial heading [deg].
    speed_mps : ndarray or None
        Optional speed scaling: the speed U at ``t``,
        ``K(t) = K (U/U0)^p``, ``T(t) = T (U0/U)^p`` (p = 1: constant K', T') [m/s].
    speed_ref_mps : float or None
        The reference speed U0 of the speed scaling [m/s].
    exponent : float
        The exponent p of the speed scaling [-].

    Returns
    -------
    psi : ndarray
        Heading [deg].
    r : ndarray
        Yaw rate [deg/s].

    Notes
    -----
    Norrbin (1963); Fossen (2011) §7.2. Fixed-step RK4 on the sample grid,
    rudder (and speed) linear between samples, sub-steps when h exceeds T_eff/10.
    """
    h = check_uniform(t)
    u = np.asarray(rudder_deg, dtype=float) - delta_r_deg
    if speed_mps is not None and exponent != 0.0:
        if speed_ref_mps is None:
            raise ValueError("simulate_norrbin: speed scaling (speed_mps with exponent != 0) needs speed_ref_mps")
        ratio = np.asarray(speed_mps, dtype=float) / float(speed_ref_mps)
        Kt = (K * ratio ** exponent)
        Tt = (T * ratio ** (-exponent))
        T_min = float(np.min(Tt))
        Kl, Tl = Kt.tolist(), Tt.tolist()
    else:
        T_min = T
        Kl, Tl = float(K), float(T)
    # yaw-rate scale for the step-size rule: the steady state of r + alpha r^3 = K u
    ku = abs(K) * float(np.max(np.abs(u))) if u.size else 0.0
    r_scale = min(ku, (ku / alpha) ** (1.0 / 3.0)) if alpha > 0 else ku
    psi, r = _rk4_yaw(h, u.tolist(), Kl, Tl, float(alpha), r0_deg_s, _n_sub(h, T_min, alpha, r_scale))
    return psi + psi0_deg, r


def simulate_speed_loss(t, rudder_deg, speed_mps, K, T, exponent=1.0, speed_ref_mps=None,
                        delta_r_deg=0.0, r0_deg_s=0.0, psi0_deg=0.0):
    """First-order Nomoto with K, T scaled by the measured speed U(t).

    ``K(t) = K (U/U0)^p``, ``T(t) = T (U0/U)^p``; p = 1 keeps K' = K L/U and
    T' = T U/L constant (docs/conventions.md §2). RK4 (time-varying).

    Parameters
    ----------
    t : ndarray
        Equally spaced sample times [s].
    rudder_deg : ndarray
        Rudder angle, positive = bow to starboard [deg].
    speed_mps : ndarray
        Measured speed U at ``t`` [m/s].
    K : float
        Gain at U0 [1/s].
    T : float
        Time constant at U0 [s].
    exponent : float
        Exponent p [-].
    speed_ref_mps : float or None
        Reference speed U0; default U at t[0] [m/s].
    delta_r_deg : float
        Neutral rudder angle [deg].
    r0_deg_s : float
        Initial yaw rate [deg/s].
    psi0_deg : float
        Initial heading [deg].

    Returns
    -------
    psi : ndarray
        Heading [deg].
    r : ndarray
        Yaw rate [deg/s].
    """
    speed = np.asarray(speed_mps, dtype=float)
    U0 = float(speed[0]) if speed_ref_mps is None else float(speed_ref_mps)
    return simulate_norrbin(t, rudder_deg, K, T, 0.0, delta_r_deg, r0_deg_s, psi0_deg,
                            speed_mps=speed, speed_ref_mps=U0, exponent=exponent)


def simulate_second_order(t, rudder_deg, K, T1, T2, T3, delta_r_deg=0.0, r0_deg_s=0.0,
                          psi0_deg=0.0, r2_0_deg_s=0.0):
    """Nomoto's second-order model, exact for a rudder linear between samples.

    ``T1 T2 r'' + (T1 + T2) r' + r = K (delta - delta_r + T3 delta')``.
    Simulated as two first-order branches (exact FOH,
    one lfilter each): r = r_a + r_b, initial yaw rate r0 split as
    (r0 - r2_0, r2_0). Equivalent first-order T ≈ T1 + T2 - T3.
    Reference: Nomoto et al. (1957).

    Parameters
    ----------
    t : ndarray
        Equally spaced sample times [s].
    rudder_deg : ndarray
        Rudder angle, positive = bow to starboard [deg].
    K : float
        Gain [1/s].
    T1 : float
        First time constant [s].
    T2 : float
        Second time constant [s].
    T3 : float
        Time constant of the rudder-rate term [s].
    delta_r_deg : float
        Neutral rudder angle [deg].
    r0_deg_s : float
        Initial yaw rate [deg/s].
    psi0_deg : float
        Initial heading [deg].
    r2_0_deg_s : float
        Initial yaw rate r2_0 of the second branch (part of r0) [deg/s].

    Returns
    -------
    psi : ndarray
        Heading [deg].
    r : ndarray
        Yaw rate [deg/s].
    """
    K1, Ta, K2, Tb = second_order_split(K, T1, T2, T3)
    pa, ra = simulate_heading(t, rudder_deg, K1, Ta, delta_r_deg, r0_deg_s - r2_0_deg_s, 0.0)
    pb, rb = simulate_heading(t, rudder_deg, K2, Tb, delta_r_deg, r2_0_deg_s, 0.0)
    return psi0_deg + pa + pb, ra + rb


def simulate_dead_time(t, rudder_deg, K, T, tau_s, delta_r_deg=0.0, r0_deg_s=0.0, psi0_deg=0.0):
    """First-order Nomoto driven by the rudder delayed by ``tau_s``.

    Exact FOH of the linearly interpolated delayed rudder.

    Parameters
    ----------
    t : ndarray
        Equally spaced sample times [s].
    rudder_deg : ndarray
        Rudder angle, positive = bow to starboard [deg].
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    tau_s : float
        Dead time of the rudder, >= 0 [s].
    delta_r_deg : float
        Neutral rudder angle [deg].
    r0_deg_s : float
        Initial yaw rate [deg/s].
    psi0_deg : float
        Initial heading [deg].

    Returns
    -------
    psi : ndarray
        Heading [deg].
    r : ndarray
        Yaw rate [deg/s].
    """
    return simulate_heading(t, delay_signal(t, rudder_deg, tau_s), K, T, delta_r_deg,
                            r0_deg_s, psi0_deg)


def simulate_extended(t: np.ndarray, rudder_deg: np.ndarray, K: float, T: float,
                      params: dict | None = None, r0_deg_s: float = 0.0, psi0_deg: float = 0.0,
                      speed_mps: np.ndarray | None = None, speed_ref_mps: float | None = None,
                      drift_deg_min: float = 0.0, wave: tuple[float, float, float] | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop simulation of the base model plus any combination of effects.

    Dynamics core: exact FOH (linear, constant coefficients), two-branch FOH
    (second order) or RK4 (cubic damping and/or speed scaling).

    Parameters
    ----------
    t : ndarray
        Equally spaced sample times [s].
    rudder_deg : ndarray
        Rudder angle, positive = bow to starboard [deg].
    K : float
        Gain [1/s].
    T : float
        Time constant [s] (T1 of the second-order model).
    params : dict or None
        Effect parameters by name (see :data:`EFFECTS`, units in their names):
        delta_r_deg, alpha_s2_deg2, T2_s and T3_s, tau_s, exponent (needs speed_mps).
    r0_deg_s : float
        Initial yaw rate [deg/s].
    psi0_deg : float
        Initial heading [deg].
    speed_mps : ndarray or None
        Measured speed, for the ``exponent`` effect [m/s].
    speed_ref_mps : float or None
        Reference speed of the speed scaling; default the first speed [m/s].
    drift_deg_min : float
        Additive output effect: heading drift [deg/min].
    wave : tuple of float or None
        Additive output effect: wave yaw ``(A, Tw, phi)`` as :func:`wave_yaw`
        (A [deg], Tw [s], phi [deg]).

    Returns
    -------
    psi : ndarray
        Heading [deg].
    r : ndarray
        Yaw rate [deg/s].
    """
    p = params or {}
    t = np.asarray(t, dtype=float)
    u = np.asarray(rudder_deg, dtype=float)
    if p.get("tau_s", 0.0):
        u = delay_signal(t, u, p["tau_s"])
    dr = p.get("delta_r_deg", 0.0)
    alpha = p.get("alpha_s2_deg2", 0.0)
    expo = p.get("exponent", 0.0) if speed_mps is not None else 0.0
    if "T2_s" in p:
        psi, r = simulate_second_order(t, u, K, T, p["T2_s"], p.get("T3_s", 0.0), dr, r0_deg_s, 0.0)
    elif alpha != 0.0 or expo != 0.0:
        U0 = float(np.asarray(speed_mps)[0]) if (speed_mps is not None and speed_ref_mps is None) \
            else speed_ref_mps
        psi, r = simulate_norrbin(t, u, K, T, alpha, dr, r0_deg_s, 0.0,
                                  speed_mps=speed_mps, speed_ref_mps=U0, exponent=expo)
    else:
        psi, r = simulate_heading(t, u, K, T, dr, r0_deg_s, 0.0)
    psi = psi + psi0_deg
    if drift_deg_min:
        psi = psi + heading_drift(t - t[0], drift_deg_min)
        r = r + drift_deg_min / 60.0
    if wave is not None:
        A, Tw, ph = wave
        psi = psi + wave_yaw(t, A, Tw, ph)
        r = r + A * (2 * np.pi / Tw) * np.cos(2 * np.pi * t / Tw + np.radians(ph))
    return psi, r
