"""Closed-loop Kempf zigzag manoeuvre: a rate-limited steering gear, a helmsman
who orders the next rudder when the heading passes the trigger, and a plant.

The manoeuvre (Journée (1970) §3, IMO MSC.137(76) §5.3.3): straight approach
with the rudder held at ``hold_rudder_deg``; at the first execute the rudder
moves at ``rudder_rate_deg_s`` to ``first_side * rudder_deg``; when the course
deviation y = psi - psi0 passes ``first_side * trigger_deg`` the helmsman
(after his reaction delay) orders the opposite rudder, and so on. The record
ends when y passes the trigger after the last execute.

The plant is any object with ``run(t, rudder_deg, state) -> (psi, r, state)``
(``t`` a uniform absolute time grid starting at the state's instant, ``psi``
and ``r`` sampled on it, ``psi[0]`` the current heading). :class:`LinearNomoto`
is the first-order model, simulated exactly (seatrial.physics.nomoto).
Effects (seatrial.sim.simulate) supply other plants.

Execute instants are snapped to the internal grid ``dt`` (default 0.01 s);
that and the ramp end falling between grid points are the only approximations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seatrial.physics.imo import STEERING_RATE_DEG_S
from seatrial.physics.nomoto import simulate_heading

__all__ = ["LinearNomoto", "ZigzagSim", "simulate_zigzag"]

@dataclass(frozen=True)
class LinearNomoto:
    """First-order Nomoto plant ``T r' + r = K (delta - delta_r)``.

    K [1/s] (> 0), T [s], delta_r_deg [deg]. State: (psi [deg], r [deg/s]).
    """

    K: float
    T: float
    delta_r_deg: float = 0.0

    def initial_state(self, psi0_deg: float = 0.0, r0_deg_s: float = 0.0):
        return (float(psi0_deg), float(r0_deg_s))

    def run(self, t, rudder_deg, state):
        psi, r = simulate_heading(t, rudder_deg, self.K, self.T, self.delta_r_deg,
                                  r0_deg_s=state[1], psi0_deg=state[0])
        return psi, r, (float(psi[-1]), float(r[-1]))


@dataclass(frozen=True)
class ZigzagSim:
    """A simulated zigzag sampled every ``dt_out`` [s]; angles [deg], rates [deg/s]."""

    t: np.ndarray
    rudder_deg: np.ndarray
    heading_deg: np.ndarray
    yaw_rate_deg_s: np.ndarray
    execute_times_s: np.ndarray  # rudder starts moving (start of ramp)
    trigger_times_s: np.ndarray  # heading passed the trigger after execute i (t1 of the next reversal)
    psi0_deg: float
    first_side: int
    info: dict = field(default_factory=dict)


def _rudder_segment(n: int, dt: float, start: float, target: float, rate: float) -> np.ndarray:
    tau = np.arange(n) * dt
    step = np.sign(target - start) * rate * tau
    out = start + step
    return np.where(np.abs(step) >= abs(target - start), target, out)


def simulate_zigzag(plant, rudder_deg: float, trigger_deg: float | None = None, *,
                    first_side: int = 1, n_executes: int = 7,
                    rudder_rate_deg_s: float = STEERING_RATE_DEG_S, approach_s: float = 30.0,
                    helmsman_delay_s=0.0, hold_rudder_deg: float | None = None,
                    psi0_deg: float = 0.0, dt_out: float = 0.5, dt: float = 0.01,
                    max_half_cycle_s: float = 3000.0) -> ZigzagSim:
    """Simulate a zigzag of ``plant``.

    Parameters
    ----------
    plant : plant
        Object with ``run`` and ``initial_state`` (module docstring).
    rudder_deg : float
        Nominal rudder angle d [deg] (10 for a 10/10).
    trigger_deg : float, optional
        Heading trigger [deg] (defaults to rudder_deg).
    first_side : {+1, -1}
        +1 = first rudder to starboard.
    n_executes : int
        Rudder orders including the first (7 = 3 full periods).
    rudder_rate_deg_s : float
        Steering gear rate |d delta/dt| [deg/s] (default
        seatrial.physics.imo.STEERING_RATE_DEG_S, 2.32 deg/s).
    approach_s : float
        Straight approach before the first execute [s].
    helmsman_delay_s : float or sequence of float
        Reaction delay after each trigger crossing [s].
    hold_rudder_deg : float, optional
        Rudder during the approach [deg] (default: plant's delta_r).
    psi0_deg : float
        Heading at the start of the approach [deg] (the base course).
    dt_out : float
        Output sample interval [s] (a multiple of the internal step).
    dt : float
        Internal step [s] (rounded so that it divides dt_out).
    max_half_cycle_s : float
        Longest time from an execute to the next trigger crossing [s] before the heading
        counts as never reaching the trigger.

    Returns
    -------
    ZigzagSim
        The record sampled every ``dt_out`` and its execute and trigger times (fields and
        units documented on :class:`ZigzagSim`).

    Raises
    ------
    ValueError
        Naming the parameter, if the heading never reaches the trigger.
    """
    if trigger_deg is None:
        trigger_deg = rudder_deg
    if first_side not in (1, -1):
        raise ValueError(f"Parameter `first_side`: must be +1 or -1, got {first_side}")
    m = max(1, int(np.ceil(dt_out / dt - 1e-9)))
    dt = dt_out / m
    delays = np.broadcast_to(np.asarray(helmsman_delay_s, dtype=float), (max(n_executes - 1, 1),))
    hold = getattr(plant, "delta_r_deg", 0.0) if hold_rudder_deg is None else hold_rudder_deg

    t_parts, d_parts, psi_parts, r_parts = [], [], [], []
    state = plant.initial_state(psi0_deg, 0.0)
    n_app = int(round(approach_s / dt))
    t0 = 0.0
    if n_app > 0:
        tg = t0 + np.arange(n_app + 1) * dt
        dg = np.full(n_app + 1, hold, dtype=float)
        psi, r, state = plant.run(tg, dg, state)
        t_parts.append(tg[:-1]); d_parts.append(dg[:-1]); psi_parts.append(psi[:-1]); r_parts.append(r[:-1])
        t0 = tg[-1]
    current = hold
    executes, triggers = [], []
    side = first_side
    for i in range(n_executes):
        last = i == n_executes - 1  # after the last execute: run to the trigger, then stop
        target = side * rudder_deg
        executes.append(t0)
        n_win = int(round(min(600.0, max_half_cycle_s) / dt))
        while True:
            tg = t0 + np.arange(n_win + 1) * dt
            dg = _rudder_segment(n_win + 1, dt, current, target, rudder_rate_deg_s)
            psi, r, _ = plant.run(tg, dg, state)
            y = side * (psi - psi0_deg)
            hit = np.nonzero(y >= trigger_deg)[0]
            hit = hit[hit > 0]
            if hit.size or n_win * dt >= max_half_cycle_s:
                break
            n_win *= 2
        if not hit.size:
            raise ValueError(f"Parameter `trigger_deg`: the heading never reached {side * trigger_deg:+.1f} deg "
                             f"within {max_half_cycle_s:.0f} s (too small a rudder angle or K)")
        kc = int(hit[0])
        # linear interpolation of the crossing instant between grid points
        y0, y1 = y[kc - 1], y[kc]
        triggers.append(tg[kc - 1] + dt * (trigger_deg - y0) / (y1 - y0) if y1 != y0 else tg[kc])
        kend = kc if last else kc + int(round(delays[min(i, delays.size - 1)] / dt))
        if kend > n_win:  # reaction delay runs past the window: recompute to cover it
            tg = t0 + np.arange(kend + 1) * dt
            dg = _rudder_segment(kend + 1, dt, current, target, rudder_rate_deg_s)
            psi, r, _ = plant.run(tg, dg, state)
        if last:  # keep the sample at the final crossing too
            kend += 1
        t_parts.append(tg[:kend]); d_parts.append(dg[:kend]); psi_parts.append(psi[:kend]); r_parts.append(r[:kend])
        if last:
            break
        _, _, state = plant.run(tg[:kend + 1], dg[:kend + 1], state)
        current = float(dg[kend])
        t0 = float(tg[kend])
        side = -side
    t = np.concatenate(t_parts)[::m]
    return ZigzagSim(
        t=t - t[0], rudder_deg=np.concatenate(d_parts)[::m],
        heading_deg=np.concatenate(psi_parts)[::m], yaw_rate_deg_s=np.concatenate(r_parts)[::m],
        execute_times_s=np.asarray(executes), trigger_times_s=np.asarray(triggers),
        psi0_deg=psi0_deg, first_side=first_side,
        info={"rudder_deg": rudder_deg, "trigger_deg": trigger_deg,
              "rudder_rate_deg_s": rudder_rate_deg_s, "dt_internal": dt})
