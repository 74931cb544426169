"""Plants with the model-gap effects for the closed-loop zigzag simulator.

Each has the interface of :mod:`seatrial.physics.zigzag` (``initial_state(psi0, r0)`` and
``run(t_abs_uniform, rudder, state)``), so closed-loop trials can be generated WITH an
effect (seatrial.sim); nonlinear plants integrate with RK4 on sub-steps of at most
``h_max`` (default 0.02 s). :func:`make_plant` builds one by effect name (the names and
sources of :data:`seatrial.physics.effects.EFFECTS`). Angles [deg], times [s], K [1/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from seatrial.physics.cells import second_order_split
from seatrial.physics.nomoto import check_uniform, simulate_heading
from seatrial.physics.zigzag import LinearNomoto

__all__ = ["CourseUnstablePlant", "DeadTimePlant", "DelayedInputPlant", "DisturbedPlant", "HeadingDriftPlant",
           "NeutralRudderPlant", "NorrbinPlant", "OutputDisturbancePlant", "PLANT_EFFECTS", "Plant", "SecondOrderPlant",
           "SpeedLossPlant", "WaveYawPlant", "WindPlant", "apparent_wind", "make_plant", "spiral_loop_half_width"]

class Plant(Protocol):
    """The plant interface of :mod:`seatrial.physics.zigzag` (module docstring): the state is
    each plant's own (a tuple)."""

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0) -> Any: ...

    def run(self, t: Any, rudder_deg: Any, state: Any) -> tuple[Any, Any, Any]: ...


def _substep_grid(t: np.ndarray, h_max: float) -> tuple[int, float]:
    h = check_uniform(t)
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

    Norrbin (1963); Fossen (2011) §7.2. An unstable ship must be simulated in closed loop
    (the zigzag controller of seatrial.physics.zigzag). The spiral loop spans
    ``delta_r +- (2/3) |n1| sqrt(|n1| / (3 n3)) / K`` (docs/model_gaps.md).

    Parameters
    ----------
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    n1 : float
        Linear yaw damping; < 0: course-unstable, the straight course is an unstable
        equilibrium [-].
    n3 : float
        Cubic yaw damping, > 0 [s^2/deg^2].
    delta_r_deg : float
        Neutral rudder angle [deg].
    h_max : float
        Longest RK4 sub-step [s].

    Returns
    -------
    NorrbinPlant
        The plant (its fields and units: :class:`NorrbinPlant`).
    """
    return NorrbinPlant(K, T, n3, delta_r_deg, None, h_max, n1)


def spiral_loop_half_width(K: float, n1: float, n3: float) -> float:
    """Half-width of the rudder range over which the steady turn of ``n1 r + n3 r^3 = K delta`` is multi-valued.

    ``(2/3) |n1| sqrt(|n1| / (3 n3)) / K`` for n1 < 0 < n3, 0 for a stable ship
    (docs/model_gaps.md).

    Parameters
    ----------
    K : float
        Gain [1/s].
    n1 : float
        Linear yaw damping, < 0 course-unstable [-].
    n3 : float
        Cubic yaw damping [s^2/deg^2].

    Returns
    -------
    float
        Half-width of the spiral loop [deg].
    """
    if n1 >= 0 or n3 <= 0:
        return 0.0
    return (2.0 / 3.0) * abs(n1) * math.sqrt(abs(n1) / (3.0 * n3)) / K


def SpeedLossPlant(K: float, T: float, U0_mps: float, k_u: float = 0.05, T_u_s: float = 60.0,
                   exponent: float = 1.0, delta_r_deg: float = 0.0, h_max: float = 0.02) -> NorrbinPlant:
    """Plant whose speed drops with yaw rate and whose K, T follow the speed.

    Steady speed loss ``U = U0 (1 - k_u r^2)`` (r [deg/s]) approached with time constant
    T_u_s; ``K = K0 (U/U0)^p``, ``T = T0 (U0/U)^p`` (p = exponent, 1 = Nomoto scaling).
    Use ``plant.speed_trace(sim.t, sim.yaw_rate_deg_s)`` for the speed column.

    Parameters
    ----------
    K : float
        Gain at the approach speed [1/s].
    T : float
        Time constant at the approach speed [s].
    U0_mps : float
        Approach speed [m/s].
    k_u : float
        Steady speed loss per squared yaw rate [1/(deg/s)^2].
    T_u_s : float
        Time constant of the speed [s].
    exponent : float
        Exponent p of the speed scaling of K and T [-].
    delta_r_deg : float
        Neutral rudder angle [deg].
    h_max : float
        Longest RK4 sub-step [s].

    Returns
    -------
    NorrbinPlant
        The plant (its fields and units: :class:`NorrbinPlant`).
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

    inner: Plant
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

    inner: Plant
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
    """Plant with a linear heading drift on the measured heading.

    Parameters
    ----------
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    drift_deg_min : float
        Heading drift rate [deg/min].
    delta_r_deg : float
        Neutral rudder angle [deg].

    Returns
    -------
    OutputDisturbancePlant
        The plant (its fields and units: :class:`OutputDisturbancePlant`).
    """
    return OutputDisturbancePlant(K, T, delta_r_deg, drift_deg_min=drift_deg_min)


def WaveYawPlant(K: float, T: float, amplitude_deg: float, period_s: float, phase_deg: float = 0.0,
                 delta_r_deg: float = 0.0):
    """Plant with wave-induced yaw ``A sin(2 pi t / Tw + phi)`` on the measured heading.

    Parameters
    ----------
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    amplitude_deg : float
        Wave yaw amplitude A [deg].
    period_s : float
        Wave period Tw [s].
    phase_deg : float
        Phase phi [deg].
    delta_r_deg : float
        Neutral rudder angle [deg].

    Returns
    -------
    OutputDisturbancePlant
        The plant (its fields and units: :class:`OutputDisturbancePlant`).
    """
    return OutputDisturbancePlant(K, T, delta_r_deg, wave_amplitude_deg=amplitude_deg,
                                  wave_period_s=period_s, wave_phase_deg=phase_deg)


def apparent_wind(heading_deg, wind_speed_mps: float, wind_from_deg: float, ship_speed_mps: float):
    """The apparent wind on a ship moving ahead (no sway) in a true wind.

    The relation the FRT-DS-ESSO pond logs obey (tests/ingest/test_wind.py).

    Parameters
    ----------
    heading_deg : float or array_like
        Ship heading [deg].
    wind_speed_mps : float
        True wind speed [m/s].
    wind_from_deg : float
        Direction the true wind comes from [deg].
    ship_speed_mps : float
        Ship speed ahead [m/s].

    Returns
    -------
    speed : ndarray
        Apparent wind speed [m/s].
    angle : ndarray
        Where the apparent wind comes from, relative to the bow, clockwise [deg].
    """
    psi = np.radians(np.asarray(heading_deg, dtype=float))
    b = math.radians(wind_from_deg)
    ax = -wind_speed_mps * math.cos(b) - ship_speed_mps * np.cos(psi)  # air velocity over ground minus ship's
    ay = -wind_speed_mps * math.sin(b) - ship_speed_mps * np.sin(psi)
    bx, by = ax * np.cos(psi) + ay * np.sin(psi), -ax * np.sin(psi) + ay * np.cos(psi)  # in the ship's axes
    return np.hypot(bx, by), np.degrees(np.arctan2(-by, -bx))


@dataclass(frozen=True)
class WindPlant:
    """First-order Nomoto in a steady true wind: ``T r' + r = K (delta - delta_r + G q)`` with the
    wind load q of the apparent wind (seatrial.physics.wind.Windage.load; it changes with the
    heading as the ship turns), G [deg] the rudder-equivalent gain. RK4 with sub-steps of at most
    ``h_max`` [s], the load at each stage's heading. State (psi [deg], r [deg/s])."""

    K: float
    T: float
    gain_deg: float
    windage: object  # seatrial.physics.wind.Windage
    wind_speed_mps: float
    wind_from_deg: float
    ship_speed_mps: float
    delta_r_deg: float = 0.0
    h_max: float = 0.05
    effect: str = field(default="wind", init=False)

    def load(self, heading_deg):
        """The wind load q [-] at the heading(s) [deg]."""
        v, g = apparent_wind(heading_deg, self.wind_speed_mps, self.wind_from_deg, self.ship_speed_mps)
        return self.windage.load(v, g, self.ship_speed_mps)

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        return (float(psi0_deg), float(r0_deg_s))

    def run(self, t, rudder_deg, state):
        m, h = _substep_grid(t, self.h_max)
        u = np.asarray(rudder_deg, dtype=float) - self.delta_r_deg
        K, T, G = float(self.K), float(self.T), float(self.gain_deg)
        # the load depends on the heading only (steady wind, constant speed): tabulated every
        # 0.1 deg and interpolated linearly (the stages need it 4 times per sub-step)
        step = 0.1
        table = self.load(np.arange(0.0, 360.0 + 2 * step, step)).tolist()

        def f(psi, r, uu):
            x = (psi % 360.0) / step
            i = int(x)
            q = table[i] + (x - i) * (table[i + 1] - table[i])
            return (K * (uu + G * q) - r) / T

        n = u.size
        psi_out, r_out = np.empty(n), np.empty(n)
        pk, rk = (float(x) for x in state)
        psi_out[0], r_out[0] = pk, rk
        hs = h / m
        for k in range(n - 1):
            ua, ub = u[k], u[k + 1]
            for j in range(m):
                u0 = ua + (ub - ua) * (j / m)
                u1 = ua + (ub - ua) * ((j + 0.5) / m)
                u2 = ua + (ub - ua) * ((j + 1.0) / m)
                k1 = f(pk, rk, u0)
                k2 = f(pk + 0.5 * hs * rk, rk + 0.5 * hs * k1, u1)
                rb = rk + 0.5 * hs * k2
                k3 = f(pk + 0.5 * hs * (rk + 0.5 * hs * k1), rb, u1)
                rc = rk + hs * k3
                k4 = f(pk + hs * rb, rc, u2)
                pk += hs * (rk + 2.0 * (rk + 0.5 * hs * k1) + 2.0 * rb + rc) / 6.0
                rk += hs * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
            psi_out[k + 1], r_out[k + 1] = pk, rk
        return psi_out, r_out, (float(pk), float(rk))


def make_plant(effect: str | None, K: float, T: float, **kw):
    """Plant for ``effect`` (a name of :data:`EFFECTS` or None for the base model).

    Parameters
    ----------
    effect : str or None
        The effect's name (:data:`PLANT_EFFECTS`), None or "base" for the base model.
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    **kw
        The effect's physical parameters:
        neutral_rudder: delta_r_deg; nonlinear_damping: alpha; second_order: T2, T3;
        dead_time: tau_s; speed_loss: U0_mps, k_u, T_u_s, exponent; heading_drift:
        drift_deg_min; wave_yaw: amplitude_deg, period_s, phase_deg (units in their names
        and in the plants' docstrings).

    Returns
    -------
    Plant
        The plant (the :class:`Plant` protocol: ``initial_state`` and ``run``).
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
    raise ValueError(f"Parameter `effect`: unknown effect {effect!r}; known: {', '.join(PLANT_EFFECTS)}")


#: the effects ``make_plant`` builds (the wind's plant is ``WindPlant``, built from the weather)
PLANT_EFFECTS = ("base", "neutral_rudder", "nonlinear_damping", "course_instability", "second_order", "dead_time",
                 "speed_loss", "heading_drift", "wave_yaw")
