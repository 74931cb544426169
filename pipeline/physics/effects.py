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
   0.02 s);
3. its description in :data:`EFFECTS` (name, parameters with units, scope,
   one-line physical explanation, residual signature it explains).

The model-gap fit (seatrial.gaps) runs on a coarse uniform grid with the rudder
as exact cell means (:func:`cell_average`): :func:`simulate_cells` (exact for
cell-constant input) and :func:`etd_cells` (exponential integrator of the cubic
and speed-scaled models, exactly :func:`simulate_cells` when they vanish).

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
- ``heading_drift``: measured heading = ship heading + b t (compass drift, current).
- ``wave_yaw``: measured heading = ship heading + A sin(2 pi t / Tw + phi)
  (first-order wave-induced yaw at the encounter period).

All functions are pure: arrays in, arrays out; angles in degrees, times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter

from seatrial.physics.nomoto import _check_uniform, simulate_heading
from seatrial.physics.zigzag import LinearNomoto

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

    t [s] increasing, x any unit, tau_s [s] >= 0.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if tau_s == 0.0:
        return x.copy()
    return np.interp(t - tau_s, t, x, left=x[0])


def heading_drift(t: np.ndarray, drift_deg_min: float) -> np.ndarray:
    """Linear heading drift b t [deg] for a drift rate b [deg/min]; t [s]."""
    return np.asarray(t, dtype=float) * drift_deg_min / 60.0


def wave_yaw(t: np.ndarray, amplitude_deg: float, period_s: float, phase_deg: float) -> np.ndarray:
    """First-order wave-induced yaw ``A sin(2 pi t / Tw + phi)`` [deg]; t [s], Tw [s], phi [deg]."""
    return amplitude_deg * np.sin(2.0 * np.pi * np.asarray(t, dtype=float) / period_s
                                  + np.radians(phase_deg))


def _rk4_yaw(h: float, u: list, K: list | float, T: list | float, alpha: float,
             r0: float, n_sub: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """RK4 of ``T r' + r + alpha r^3 = K u``, ``psi' = r`` on a uniform grid.

    u, K, T sampled on the grid (lists or scalars for K, T), linear between
    samples; ``n_sub`` RK4 sub-steps per interval. Returns (psi from 0, r).
    """
    n = len(u)
    Kc = isinstance(K, float)
    Tc = isinstance(T, float)
    psi = [0.0] * n
    r = [0.0] * n
    r[0] = rk = float(r0)
    pk = 0.0
    hs = h / n_sub
    for k in range(n - 1):
        ua, ub = u[k], u[k + 1]
        Ka = K if Kc else K[k]
        Kb = K if Kc else K[k + 1]
        Ta = T if Tc else T[k]
        Tb = T if Tc else T[k + 1]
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
    t : ndarray [s]            equally spaced
    rudder_deg : ndarray [deg] positive = bow to starboard
    K [1/s], T [s], alpha [s^2/deg^2] (cubic damping; 0 = first-order Nomoto)
    delta_r_deg [deg], r0_deg_s [deg/s], psi0_deg [deg]
    speed_mps, speed_ref_mps, exponent : optional speed scaling
        ``K(t) = K (U/U0)^p``, ``T(t) = T (U0/U)^p`` (p = 1: constant K', T').

    Notes
    -----
    Norrbin (1963); Fossen (2011) §7.2. Fixed-step RK4 on the sample grid,
    rudder (and speed) linear between samples, sub-steps when h exceeds T_eff/10.
    """
    h = _check_uniform(t)
    u = np.asarray(rudder_deg, dtype=float) - delta_r_deg
    if speed_mps is not None and exponent != 0.0:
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
    """First-order Nomoto with K, T scaled by the measured speed U(t) [m/s].

    ``K(t) = K (U/U0)^p``, ``T(t) = T (U0/U)^p``; p = 1 keeps K' = K L/U and
    T' = T U/L constant (docs/conventions.md §2). U0 defaults to U at t[0]. RK4 (time-varying).
    """
    speed = np.asarray(speed_mps, dtype=float)
    U0 = float(speed[0]) if speed_ref_mps is None else float(speed_ref_mps)
    return simulate_norrbin(t, rudder_deg, K, T, 0.0, delta_r_deg, r0_deg_s, psi0_deg,
                            speed_mps=speed, speed_ref_mps=U0, exponent=exponent)


def second_order_split(K: float, T1: float, T2: float, T3: float) -> tuple[float, float, float, float]:
    """Partial fractions of ``K (1 + s T3) / ((1 + s T1)(1 + s T2))``.

    Returns (K1, Ta, K2, Tb) with the response = K1/(1 + s Ta) + K2/(1 + s Tb),
    K1 = K (T1 - T3)/(T1 - T2), K2 = K (T3 - T2)/(T1 - T2); K1 + K2 = K.
    Equal time constants are separated by 1e-4 relative (the limit is smooth).
    """
    if abs(T1 - T2) < 1e-4 * max(T1, T2):
        T2 = T1 * (1.0 - 1e-4)
    return K * (T1 - T3) / (T1 - T2), T1, K * (T3 - T2) / (T1 - T2), T2


def simulate_second_order(t, rudder_deg, K, T1, T2, T3, delta_r_deg=0.0, r0_deg_s=0.0,
                          psi0_deg=0.0, r2_0_deg_s=0.0):
    """Nomoto's second-order model, exact for a rudder linear between samples.

    ``T1 T2 r'' + (T1 + T2) r' + r = K (delta - delta_r + T3 delta')``;
    K [1/s], T1, T2, T3 [s]. Simulated as two first-order branches (exact FOH,
    one lfilter each): r = r_a + r_b, initial yaw rate r0 split as
    (r0 - r2_0, r2_0). Equivalent first-order T ≈ T1 + T2 - T3.
    Returns (psi, r). Reference: Nomoto et al. (1957).
    """
    K1, Ta, K2, Tb = second_order_split(K, T1, T2, T3)
    pa, ra = simulate_heading(t, rudder_deg, K1, Ta, delta_r_deg, r0_deg_s - r2_0_deg_s, 0.0)
    pb, rb = simulate_heading(t, rudder_deg, K2, Tb, delta_r_deg, r2_0_deg_s, 0.0)
    return psi0_deg + pa + pb, ra + rb


def simulate_dead_time(t, rudder_deg, K, T, tau_s, delta_r_deg=0.0, r0_deg_s=0.0, psi0_deg=0.0):
    """First-order Nomoto driven by the rudder delayed by ``tau_s`` [s] (exact FOH of the
    linearly interpolated delayed rudder). Returns (psi [deg], r [deg/s])."""
    return simulate_heading(t, delay_signal(t, rudder_deg, tau_s), K, T, delta_r_deg,
                            r0_deg_s, psi0_deg)


def simulate_extended(t: np.ndarray, rudder_deg: np.ndarray, K: float, T: float,
                      params: dict | None = None, r0_deg_s: float = 0.0, psi0_deg: float = 0.0,
                      speed_mps: np.ndarray | None = None, speed_ref_mps: float | None = None,
                      drift_deg_min: float = 0.0, wave: tuple[float, float, float] | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop simulation of the base model plus any combination of effects.

    ``params`` holds effect parameters by name (see :data:`EFFECTS`):
    delta_r_deg, alpha_s2_deg2, T2_s and T3_s, tau_s, exponent (needs speed_mps).
    Additive output effects: ``drift_deg_min`` and ``wave = (A, Tw, phi)``.
    Dynamics core: exact FOH (linear, constant coefficients), two-branch FOH
    (second order) or RK4 (cubic damping and/or speed scaling).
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


# --------------------------------------------------------------------------------------
# Plants for the closed-loop zigzag simulator (seatrial.physics.zigzag interface)
# --------------------------------------------------------------------------------------


def _substep_grid(t: np.ndarray, h_max: float) -> tuple[int, float]:
    h = _check_uniform(t)
    return max(1, int(math.ceil(h / h_max - 1e-9))), h


@dataclass(frozen=True)
class NeutralRudderPlant(LinearNomoto):
    """First-order Nomoto with a neutral rudder angle ``delta_r_deg`` [deg] (exact FOH):
    :class:`seatrial.physics.zigzag.LinearNomoto` labelled with its effect.

    The zigzag simulator holds ``delta_r_deg`` during the approach (straight course).
    """

    effect: str = field(default="neutral_rudder", init=False)


@dataclass(frozen=True)
class NorrbinPlant:
    """Norrbin plant ``T r' + r + alpha r^3 = K (delta - delta_r)``.

    K [1/s], T [s], alpha [s^2/deg^2], delta_r_deg [deg]. Optional speed loss:
    ``speed_loss = (k_u [1/(deg/s)^2], T_u [s], U0 [m/s], exponent)`` makes the
    speed obey ``U' = (U0 (1 - k_u r^2) - U) / T_u`` and scales K, T as in
    :func:`simulate_norrbin`. RK4 with sub-steps of at most ``h_max`` [s].
    State: (psi [deg], r [deg/s], U [m/s]).
    """

    K: float
    T: float
    alpha: float = 0.0
    delta_r_deg: float = 0.0
    speed_loss: tuple[float, float, float, float] | None = None
    h_max: float = 0.02
    n1: float = 1.0  # linear yaw damping: T r' + n1 r + alpha r^3 = K (delta - delta_r); < 0 course-unstable

    @property
    def effect(self) -> str:
        return "course_instability" if self.n1 < 0 else "nonlinear_damping"

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        U0 = self.speed_loss[2] if self.speed_loss else 1.0
        return (float(psi0_deg), float(r0_deg_s), float(U0))

    def run(self, t, rudder_deg, state):
        m, h = _substep_grid(t, self.h_max)
        u = (np.asarray(rudder_deg, dtype=float) - self.delta_r_deg).tolist()
        n = len(u)
        K, T, a, n1 = float(self.K), float(self.T), float(self.alpha), float(self.n1)
        if self.speed_loss:
            k_u, T_u, U0, p = (float(x) for x in self.speed_loss)
        else:
            k_u, T_u, U0, p = 0.0, 1.0, 1.0, 0.0
        sl = self.speed_loss is not None

        def f(r, U, uu):
            if sl:
                q = U / U0
                Kq = K * q ** p
                Tq = T * q ** (-p)
                dU = (U0 * (1.0 - k_u * r * r) - U) / T_u
            else:
                Kq, Tq, dU = K, T, 0.0
            return (Kq * uu - n1 * r - a * r * r * r) / Tq, dU

        psi = [0.0] * n
        rr = [0.0] * n
        US = [0.0] * n
        pk, rk, Uk = (float(x) for x in state)
        psi[0], rr[0], US[0] = pk, rk, Uk
        hs = h / m
        for k in range(n - 1):
            ua, ub = u[k], u[k + 1]
            for j in range(m):
                u0 = ua + (ub - ua) * (j / m)
                u1 = ua + (ub - ua) * ((j + 0.5) / m)
                u2 = ua + (ub - ua) * ((j + 1.0) / m)
                k1, l1 = f(rk, Uk, u0)
                ra, Ua = rk + 0.5 * hs * k1, Uk + 0.5 * hs * l1
                k2, l2 = f(ra, Ua, u1)
                rb, Ub = rk + 0.5 * hs * k2, Uk + 0.5 * hs * l2
                k3, l3 = f(rb, Ub, u1)
                rc, Uc = rk + hs * k3, Uk + hs * l3
                k4, l4 = f(rc, Uc, u2)
                pk += hs * (rk + 2 * ra + 2 * rb + rc) / 6.0
                rk += hs * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
                Uk += hs * (l1 + 2 * l2 + 2 * l3 + l4) / 6.0
            psi[k + 1], rr[k + 1], US[k + 1] = pk, rk, Uk
        psi_a = np.asarray(psi)
        r_a = np.asarray(rr)
        return psi_a, r_a, (float(psi_a[-1]), float(r_a[-1]), float(US[-1]))

    def speed_trace(self, t, yaw_rate_deg_s, U_start: float | None = None) -> np.ndarray:
        """Speed U(t) [m/s] of the speed-loss model driven by a yaw-rate record.

        Integrates ``U' = (U0 (1 - k_u r^2) - U) / T_u`` (trapezoid with r linear
        between samples, exact enough for a speed time constant of tens of seconds).
        Use it to give simulated trials a ``speed_mps`` column consistent with the plant.
        """
        t = np.asarray(t, dtype=float)
        r = np.asarray(yaw_rate_deg_s, dtype=float)
        if not self.speed_loss:
            return np.full(t.shape, np.nan)
        k_u, T_u, U0, _ = self.speed_loss
        U = np.empty_like(t)
        U[0] = U0 if U_start is None else U_start
        target = U0 * (1.0 - k_u * r * r)
        for k in range(t.size - 1):
            h = t[k + 1] - t[k]
            a = math.exp(-h / T_u)
            # exact for a target linear between samples (FOH of a first-order lag)
            g = (1.0 - a) * T_u / h
            U[k + 1] = a * U[k] + (g - a) * target[k] + (1.0 - g) * target[k + 1]
        return U


def CourseUnstablePlant(K: float, T: float, n1: float, n3: float, delta_r_deg: float = 0.0,
                        h_max: float = 0.02) -> NorrbinPlant:
    """Norrbin plant with the linear term of either sign, ``T r' + n1 r + n3 r^3 = K (delta - delta_r)``.

    K [1/s], T [s], n1 [-] (< 0: course-unstable, the straight course is an unstable
    equilibrium), n3 [s^2/deg^2] > 0. Norrbin (1963); Fossen (2011) §7.2. An unstable
    ship must be simulated in closed loop (the zigzag controller of seatrial.physics.zigzag).
    The spiral loop spans ``delta_r +- (2/3) |n1| sqrt(|n1| / (3 n3)) / K`` (docs/model_gaps.md)."""
    return NorrbinPlant(K, T, n3, delta_r_deg, None, h_max, n1)


def spiral_loop_half_width(K: float, n1: float, n3: float) -> float:
    """Half-width [deg] of the rudder range over which the steady turn of
    ``n1 r + n3 r^3 = K delta`` is multi-valued: ``(2/3) |n1| sqrt(|n1| / (3 n3)) / K``
    for n1 < 0 < n3, 0 for a stable ship (docs/model_gaps.md). K [1/s], n3 [s^2/deg^2]."""
    if n1 >= 0 or n3 <= 0:
        return 0.0
    return (2.0 / 3.0) * abs(n1) * math.sqrt(abs(n1) / (3.0 * n3)) / K


def SpeedLossPlant(K: float, T: float, U0_mps: float, k_u: float = 0.05, T_u_s: float = 60.0,
                   exponent: float = 1.0, delta_r_deg: float = 0.0, h_max: float = 0.02) -> NorrbinPlant:
    """Plant whose speed drops with yaw rate and whose K, T follow the speed.

    K [1/s], T [s] at the approach speed U0_mps [m/s]; steady speed loss
    ``U = U0 (1 - k_u r^2)`` (r [deg/s]) approached with time constant T_u_s [s];
    ``K = K0 (U/U0)^p``, ``T = T0 (U0/U)^p`` (p = exponent, 1 = Nomoto scaling).
    Use ``plant.speed_trace(sim.t, sim.yaw_rate_deg_s)`` for the speed column.
    """
    return NorrbinPlant(K, T, 0.0, delta_r_deg, (k_u, T_u_s, U0_mps, exponent), h_max)


@dataclass(frozen=True)
class SecondOrderPlant:
    """Nomoto second-order plant (exact, two first-order FOH branches).

    K [1/s], T1, T2, T3 [s], delta_r_deg [deg]. State: (psi, r_a, r_b).
    """

    K: float
    T1: float
    T2: float
    T3: float
    delta_r_deg: float = 0.0
    effect: str = field(default="second_order", init=False)

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        return (float(psi0_deg), float(r0_deg_s), 0.0)

    def run(self, t, rudder_deg, state):
        K1, Ta, K2, Tb = second_order_split(self.K, self.T1, self.T2, self.T3)
        # the rudder derivative acts through the branch gains; the rudder itself is continuous
        pa, ra = simulate_heading(t, rudder_deg, K1, Ta, self.delta_r_deg, state[1], 0.0)
        pb, rb = simulate_heading(t, rudder_deg, K2, Tb, self.delta_r_deg, state[2], 0.0)
        psi = state[0] + pa + pb
        return psi, ra + rb, (float(psi[-1]), float(ra[-1]), float(rb[-1]))


@dataclass(frozen=True)
class DeadTimePlant:
    """First-order Nomoto responding to the rudder ``tau_s`` [s] late (exact FOH on the grid).

    State: (psi, r, history_t, history_rudder) with the last ``tau_s`` of rudder.
    Before the first sample the rudder is taken as ``delta_r_deg`` (straight approach).
    """

    K: float
    T: float
    tau_s: float
    delta_r_deg: float = 0.0
    effect: str = field(default="dead_time", init=False)

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        return (float(psi0_deg), float(r0_deg_s), np.array([-1e9]), np.array([self.delta_r_deg]))

    def run(self, t, rudder_deg, state):
        t = np.asarray(t, dtype=float)
        d = np.asarray(rudder_deg, dtype=float)
        ht, hd = state[2], state[3]
        keep = ht < t[0]
        tt = np.concatenate([ht[keep], t])
        dd = np.concatenate([hd[keep], d])
        u = np.interp(t - self.tau_s, tt, dd)
        psi, r = simulate_heading(t, u, self.K, self.T, self.delta_r_deg, state[1], state[0])
        cut = tt >= t[-1] - self.tau_s - 2.0 * (t[1] - t[0] if t.size > 1 else 0.0)
        cut[max(0, np.argmax(cut) - 1)] = True  # keep one sample before the window
        return psi, r, (float(psi[-1]), float(r[-1]), tt[cut].copy(), dd[cut].copy())


@dataclass(frozen=True)
class OutputDisturbancePlant:
    """First-order Nomoto whose measured heading carries a drift and/or wave-induced yaw.

    psi_measured = psi_ship + drift_deg_min/60 * t + A sin(2 pi t / Tw + phi);
    t is the absolute time of the zigzag grid [s]. K [1/s], T [s], delta_r_deg [deg],
    drift_deg_min [deg/min], wave_amplitude_deg [deg], wave_period_s [s], wave_phase_deg [deg].
    State: (psi_ship, r_ship, t) so that the disturbance is continuous across calls.
    """

    K: float
    T: float
    delta_r_deg: float = 0.0
    drift_deg_min: float = 0.0
    wave_amplitude_deg: float = 0.0
    wave_period_s: float = 10.0
    wave_phase_deg: float = 0.0

    @property
    def effect(self) -> str:
        return "wave_yaw" if self.wave_amplitude_deg else "heading_drift"

    def _dist(self, t):
        w = 2 * np.pi / self.wave_period_s
        ph = np.radians(self.wave_phase_deg)
        d = self.drift_deg_min / 60.0 * t + self.wave_amplitude_deg * np.sin(w * t + ph)
        dr = self.drift_deg_min / 60.0 + self.wave_amplitude_deg * w * np.cos(w * t + ph)
        return d, dr

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        # psi0 is the measured heading at t = 0; r0 the ship's own yaw rate
        d0, _ = self._dist(np.array([0.0]))
        return (float(psi0_deg - d0[0]), float(r0_deg_s), 0.0)

    def run(self, t, rudder_deg, state):
        t = np.asarray(t, dtype=float)
        psi_s, r_s = simulate_heading(t, rudder_deg, self.K, self.T, self.delta_r_deg,
                                      r0_deg_s=state[1], psi0_deg=state[0])
        d, dr = self._dist(t)
        return psi_s + d, r_s + dr, (float(psi_s[-1]), float(r_s[-1]), float(t[-1]))


@dataclass(frozen=True)
class DelayedInputPlant:
    """Any plant responding to the rudder ``tau_s`` [s] late: ``inner`` sees delta(t - tau).

    For effects in combination (dead time + speed loss, ...). The rudder before the first
    sample is the inner plant's ``delta_r_deg`` (straight approach). State:
    (inner state, history_t, history_rudder). Delegates ``speed_trace`` and ``delta_r_deg``."""

    inner: object
    tau_s: float

    @property
    def delta_r_deg(self) -> float:
        return getattr(self.inner, "delta_r_deg", 0.0)

    @property
    def effect(self) -> str:
        return "dead_time"

    def speed_trace(self, *a, **kw):
        return self.inner.speed_trace(*a, **kw)

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        return (self.inner.initial_state(psi0_deg, r0_deg_s), np.array([-1e9]), np.array([self.delta_r_deg]))

    def run(self, t, rudder_deg, state):
        t = np.asarray(t, dtype=float)
        d = np.asarray(rudder_deg, dtype=float)
        ht, hd = state[1], state[2]
        keep = ht < t[0]
        tt = np.concatenate([ht[keep], t])
        dd = np.concatenate([hd[keep], d])
        psi, r, inner_state = self.inner.run(t, np.interp(t - self.tau_s, tt, dd), state[0])
        cut = tt >= t[-1] - self.tau_s - 2.0 * (t[1] - t[0] if t.size > 1 else 0.0)
        cut[max(0, np.argmax(cut) - 1)] = True
        return psi, r, (inner_state, tt[cut].copy(), dd[cut].copy())


@dataclass(frozen=True)
class DisturbedPlant:
    """Any plant whose measured heading carries a drift and/or wave-induced yaw
    (:class:`OutputDisturbancePlant` around an arbitrary ``inner`` plant; same units).
    State: (inner state, t)."""

    inner: object
    drift_deg_min: float = 0.0
    wave_amplitude_deg: float = 0.0
    wave_period_s: float = 10.0
    wave_phase_deg: float = 0.0

    @property
    def delta_r_deg(self) -> float:
        return getattr(self.inner, "delta_r_deg", 0.0)

    def _dist(self, t):
        return OutputDisturbancePlant._dist(self, t)

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        d0, _ = self._dist(np.array([0.0]))
        return (self.inner.initial_state(psi0_deg - d0[0], r0_deg_s), 0.0)

    def run(self, t, rudder_deg, state):
        t = np.asarray(t, dtype=float)
        psi, r, inner_state = self.inner.run(t, rudder_deg, state[0])
        d, dr = self._dist(t)
        return psi + d, r + dr, (inner_state, float(t[-1]))


def HeadingDriftPlant(K: float, T: float, drift_deg_min: float, delta_r_deg: float = 0.0):
    """Plant with a linear heading drift [deg/min] on the measured heading."""
    return OutputDisturbancePlant(K, T, delta_r_deg, drift_deg_min=drift_deg_min)


def WaveYawPlant(K: float, T: float, amplitude_deg: float, period_s: float, phase_deg: float = 0.0,
                 delta_r_deg: float = 0.0):
    """Plant with wave-induced yaw ``A sin(2 pi t / Tw + phi)`` on the measured heading."""
    return OutputDisturbancePlant(K, T, delta_r_deg, wave_amplitude_deg=amplitude_deg,
                                  wave_period_s=period_s, wave_phase_deg=phase_deg)


def make_plant(effect: str | None, K: float, T: float, **kw):
    """Plant for ``effect`` (a name of :data:`EFFECTS` or None for the base model).

    Keyword arguments are the effect's physical parameters:
    neutral_rudder: delta_r_deg; nonlinear_damping: alpha; second_order: T2, T3;
    dead_time: tau_s; speed_loss: U0_mps, k_u, T_u_s, exponent; heading_drift:
    drift_deg_min; wave_yaw: amplitude_deg, period_s, phase_deg.
    """
    if effect is None or effect == "base":
        return NeutralRudderPlant(K, T, kw.get("delta_r_deg", 0.0))
    if effect == "neutral_rudder":
        return NeutralRudderPlant(K, T, kw["delta_r_deg"])
    if effect == "nonlinear_damping":
        return NorrbinPlant(K, T, kw["alpha"], kw.get("delta_r_deg", 0.0))
    if effect == "course_instability":
        return CourseUnstablePlant(K, T, kw["n1"], kw["n3"], kw.get("delta_r_deg", 0.0))
    if effect == "second_order":
        return SecondOrderPlant(K, T, kw["T2"], kw["T3"], kw.get("delta_r_deg", 0.0))
    if effect == "dead_time":
        return DeadTimePlant(K, T, kw["tau_s"], kw.get("delta_r_deg", 0.0))
    if effect == "speed_loss":
        return SpeedLossPlant(K, T, kw["U0_mps"], kw.get("k_u", 0.05), kw.get("T_u_s", 60.0),
                              kw.get("exponent", 1.0), kw.get("delta_r_deg", 0.0))
    if effect == "heading_drift":
        return HeadingDriftPlant(K, T, kw["drift_deg_min"], kw.get("delta_r_deg", 0.0))
    if effect == "wave_yaw":
        return WaveYawPlant(K, T, kw["amplitude_deg"], kw["period_s"], kw.get("phase_deg", 0.0),
                            kw.get("delta_r_deg", 0.0))
    raise ValueError(f"Parameter `effect`: unknown effect {effect!r}; known: {', '.join(EFFECT_NAMES)}")


# --------------------------------------------------------------------------------------
# Cell-average simulations on a coarse uniform grid (the model-gap fit, seatrial.gaps)
# --------------------------------------------------------------------------------------


def cumulative_integral(t_raw: np.ndarray, x_raw: np.ndarray) -> np.ndarray:
    """Trapezoid integral of x from t_raw[0] to each sample [unit of x times s]; x linear between
    samples. The part of :func:`cell_average` that does not depend on the delay (``cum``)."""
    t_raw = np.asarray(t_raw, dtype=float)
    x_raw = np.asarray(x_raw, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (x_raw[1:] + x_raw[:-1]) * np.diff(t_raw))])


def cell_average(t_nodes: np.ndarray, t_raw: np.ndarray, x_raw: np.ndarray,
                 tau_s: float = 0.0, cum: np.ndarray | None = None) -> np.ndarray:
    """Mean of ``x(t - tau)`` over each cell ``[t_nodes[k], t_nodes[k+1]]``.

    ``cum``: :func:`cumulative_integral` of (t_raw, x_raw) when the caller has it (a fit over
    many delays computes it once).

    x is taken linear between its (not necessarily uniform) samples ``t_raw`` and
    held at ``x_raw[0]`` before the first one; the means are exact for that signal
    (cumulative trapezoid, evaluated at the cell edges). t [s], tau_s [s] >= 0.
    Returns an array of ``t_nodes.size - 1`` cell means (unit of x).

    Notes
    -----
    On a grid coarser than the log, point samples of the rudder joined linearly
    cut the corners of every rudder ramp; the heading integrates that error into a
    random walk of steps ``K * area`` (0.03-0.1 deg per reversal at 1-3 s), which
    a per-trial heading drift then "explains". Cell means keep the rudder
    integral exact, so the heading error is only a transient of the yaw rate.
    """
    t_raw = np.asarray(t_raw, dtype=float)
    x_raw = np.asarray(x_raw, dtype=float)
    c = cumulative_integral(t_raw, x_raw) if cum is None else cum
    q = np.asarray(t_nodes, dtype=float) - tau_s
    cq = np.interp(q, t_raw, c)
    before = q < t_raw[0]
    cq[before] = x_raw[0] * (q[before] - t_raw[0])
    after = q > t_raw[-1]
    cq[after] = c[-1] + x_raw[-1] * (q[after] - t_raw[-1])
    return np.diff(cq) / np.diff(t_nodes)


def simulate_cells(h: float, ubar: np.ndarray, K: float, T: float,
                   r0_deg_s: np.ndarray | float = 0.0,
                   cum_u: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """First-order Nomoto ``T r' + r = K u`` for an input constant over each cell.

    Exact (zero-order hold of the cell means): ``a = exp(-h/T)``,
    ``r[k+1] = a r[k] + K (1 - a) u[k]``, ``psi[k+1] = psi[k] + K h u[k] - T (r[k+1] - r[k])``.
    h [s]; ubar (..., n-1) cell means [deg]; K [1/s]; T [s]; r0_deg_s broadcastable
    to ubar.shape[:-1] [deg/s]. Returns psi (..., n) from 0 [deg] and r (..., n) [deg/s].
    Vectorised over leading (batch) axes: one lfilter call. ``cum_u``: ``np.cumsum(ubar, axis=-1)``
    when the caller has it (a fit simulates the same input with many K, T).
    """
    u = np.asarray(ubar, dtype=float)
    a = math.exp(-h / T)
    r0 = np.broadcast_to(np.asarray(r0_deg_s, dtype=float), u.shape[:-1])
    # y[k] = r[k+1]: y[k] = a y[k-1] + K (1 - a) u[k], y[-1] = r0
    rr, _ = lfilter([K * (-math.expm1(-h / T))], [1.0, -a], u, axis=-1, zi=(a * r0)[..., None])
    r = np.concatenate([r0[..., None], rr], axis=-1)
    psi = np.zeros(r.shape)
    psi[..., 1:] = K * h * (np.cumsum(u, axis=-1) if cum_u is None else cum_u)
    psi -= T * (r - r0[..., None])
    return psi, r


def simulate_cells_second_order(h, ubar, K, T1, T2, T3, r0_deg_s=0.0, cum_u=None):
    """Nomoto's second-order model for cell-constant input: two exact first-order
    branches (:func:`second_order_split`), the initial yaw rate on the T1 branch.
    Returns (psi from 0 [deg], r [deg/s]), shapes as :func:`simulate_cells`."""
    K1, Ta, K2, Tb = second_order_split(K, T1, T2, T3)
    if cum_u is None:
        cum_u = np.cumsum(np.asarray(ubar, dtype=float), axis=-1)
    pa, ra = simulate_cells(h, ubar, K1, Ta, r0_deg_s, cum_u)
    pb, rb = simulate_cells(h, ubar, K2, Tb, 0.0, cum_u)
    return pa + pb, ra + rb


def etd_cells(h: float, ubar: np.ndarray, K: np.ndarray, T: np.ndarray, alpha: np.ndarray,
              r0_deg_s: np.ndarray, gain: np.ndarray | None = None,
              n_sub: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Batched exponential integrator of Norrbin's ``T r' + r + alpha r^3 = K u``
    with cell-constant input u and optional cell-constant speed factor.

    ubar (B, n-1) cell means [deg]; K [1/s], T [s], alpha [s^2/deg^2], r0 [deg/s]
    of shape (B,); ``gain`` (B, n-1) optional speed factor q per cell (already
    raised to the exponent by the caller): the model uses ``K q`` and ``T / q``.
    Returns psi (B, n) from 0 [deg], r (B, n) [deg/s].

    Notes
    -----
    Norrbin (1963); Fossen (2011) §7.2. The linear part is integrated exactly
    (``a = exp(-h/T)``, the zero-order hold of :func:`simulate_cells`), the cubic
    by the second-order exponential Runge-Kutta scheme ETDRK2 of Cox & Matthews
    (2002, J. Comput. Phys. 176, eq. 22) (K, T, alpha all negative give the course-unstable
    ``|T| r' - r + |alpha| r^3 = |K| u``: the formulas hold unchanged, ``a = exp(h/|T|)``)::

        a_k   = a r_k + (1 - a) (K u - alpha r_k^3)
        r_k+1 = a_k - alpha (a_k^3 - r_k^3) (T/h) (a - 1 + h/T)

    and ``psi_k+1 - psi_k = K u h - T (r_k+1 - r_k) - alpha h (r_k^3 + r_k+1^3)/2``
    (the integral of the ODE). With alpha = 0 and no gain it is exactly
    :func:`simulate_cells`; with a gain it is exact per cell for the
    linear time-varying model. ``n_sub`` sub-steps per cell bound the cubic's
    stiffness (``3 alpha r^2 h / T`` small). About half the array operations of
    a classical RK4 step: the loop over cells is the cost of the Norrbin fit.
    """
    u = np.asarray(ubar, dtype=float)
    B, m = u.shape
    K = np.broadcast_to(np.asarray(K, dtype=float), (B,))
    T = np.broadcast_to(np.asarray(T, dtype=float), (B,))
    al = np.broadcast_to(np.asarray(alpha, dtype=float), (B,))
    hs = h / n_sub
    if gain is None:
        c = (K[:, None] * u).T  # (m, B)
        Tk = np.broadcast_to(T, (m, B))
    else:
        g = np.asarray(gain, dtype=float)
        c = (K[:, None] * g * u).T
        Tk = (T[:, None] / g).T
    a = np.exp(-hs / Tk)
    one_a = -np.expm1(-hs / Tk)
    alw = al[None, :] * (Tk / hs) * (hs / Tk - one_a)  # alpha (T/h)(a - 1 + h/T)
    alw = np.broadcast_to(alw, (m, B))
    cmix = np.ascontiguousarray(one_a * c)
    amix = np.ascontiguousarray(np.broadcast_to(one_a * al[None, :], (m, B)))
    a = np.ascontiguousarray(np.broadcast_to(a, (m, B)))
    ch = np.ascontiguousarray(c * hs)
    Tk = np.ascontiguousarray(Tk)
    hal = 0.5 * hs * al
    # Only the yaw rate is stepped in the loop; the heading follows from the integral of the
    # ODE per cell, sum_sub (K u hs - T (r_j+1 - r_j) - alpha hs (r_j^3 + r_j+1^3)/2), whose
    # middle term telescopes: the loop keeps the cell's sum of r_j^3 + r_j+1^3 (cubic only).
    r = np.empty((m + 1, B))
    rk = np.array(np.broadcast_to(np.asarray(r0_deg_s, dtype=float), (B,)), dtype=float)
    r[0] = rk
    cubic = bool(np.any(al != 0.0))
    if cubic:
        r3 = rk * rk * rk
        x = np.empty(B)
        x3 = np.empty(B)
        rn3 = np.empty(B)
        tmp = np.empty(B)
        if n_sub == 1:
            # one step per cell: the cell's r_k^3 + r_k+1^3 follows from r after the loop
            # (the same products in the same order: bit-identical to summing in the loop)
            for k in range(m):
                np.multiply(a[k], rk, out=x)
                x += cmix[k]
                np.multiply(amix[k], r3, out=tmp)
                x -= tmp
                np.multiply(x, x, out=x3)
                x3 *= x
                x3 -= r3
                x3 *= alw[k]
                rk = x - x3
                r[k + 1] = rk
                np.multiply(rk, rk, out=r3)
                r3 *= rk
            r3_all = r * r
            r3_all *= r
            S = r3_all[:-1] + r3_all[1:]
        else:
            S = np.zeros((m, B))
            for k in range(m):
                ak_, cm, am, aw, sk = a[k], cmix[k], amix[k], alw[k], S[k]
                for _ in range(n_sub):
                    np.multiply(ak_, rk, out=x)
                    x += cm
                    np.multiply(am, r3, out=tmp)
                    x -= tmp
                    np.multiply(x, x, out=x3)
                    x3 *= x
                    x3 -= r3
                    x3 *= aw
                    rk = x - x3
                    np.multiply(rk, rk, out=rn3)
                    rn3 *= rk
                    sk += r3
                    sk += rn3
                    r3, rn3 = rn3, r3
                r[k + 1] = rk
        d = n_sub * ch - Tk * (r[1:] - r[:-1]) - hal * S
    else:
        for k in range(m):
            ak_, cm = a[k], cmix[k]
            for _ in range(n_sub):
                rk = ak_ * rk + cm
            r[k + 1] = rk
        d = n_sub * ch - Tk * (r[1:] - r[:-1])
    psi = np.empty((m + 1, B))
    psi[0] = 0.0
    np.cumsum(d, axis=0, out=psi[1:])
    return psi.T.copy(), r.T.copy()
