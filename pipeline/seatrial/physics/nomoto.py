"""Nomoto's first-order steering model, simulated exactly for a sampled rudder signal.

Model (docs/conventions.md §2, Journée (1970) eq. 1 rewritten for K > 0)::

    T dr/dt + r = K (delta - delta_r),   r = dpsi/dt

with r [deg/s], delta, delta_r [deg], K [1/s], T [s].

The rudder is taken linear between samples (first-order hold, FOH). For that
input the sampled solution is exact (no discretisation error):

    a   = exp(-h/T)
    r[k+1] = a r[k] + b0 u[k] + b1 u[k+1]
    b1  = K (1 - T (1 - a) / h),   b0 = K (T (1 - a) / h - a)
    psi[k+1] = psi[k] + K h (u[k] + u[k+1]) / 2 - T (r[k+1] - r[k])

(the heading step integrates the ODE itself: int r = K int u - T dr, and the
trapezoid is exact for a linear u). One ``scipy.signal.lfilter`` call per
simulation. A zero-order hold would bias T by about h/2 (docs/conventions.md §5).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

__all__ = ["check_uniform", "foh_coefficients", "simulate_heading"]

def check_uniform(t: np.ndarray) -> float:
    """The sample interval of a uniform time grid, or ValueError naming ``t``.

    Parameters
    ----------
    t : ndarray
        Sample times [s]: 1-D, at least 2, increasing and equally spaced (to 1e-6 of the step).

    Returns
    -------
    float
        The mean sample interval [s].
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("Parameter `t`: need a 1-D array of at least 2 samples")
    dt = np.diff(t)
    h = float(np.mean(dt))
    if not h > 0:
        raise ValueError("Parameter `t`: time must increase")
    if np.max(np.abs(dt - h)) > 1e-6 * max(h, 1.0) + 1e-9:
        raise ValueError("Parameter `t`: time values must be equally spaced")
    return h


def foh_coefficients(h: float, K: float, T: float) -> tuple[float, float, float]:
    """Exact FOH discretisation (a, b0, b1) of ``T r' + r = K u`` for step ``h`` [s].

    Parameters
    ----------
    h : float
        Sample interval [s].
    K : float
        Gain index [1/s].
    T : float
        Time constant [s] (> 0).

    Returns
    -------
    a : float
        ``exp(-h/T)`` [-].
    b0 : float
        ``K (T (1 - a) / h - a)`` [1/s], weight of u[k] in r[k+1] (module docstring).
    b1 : float
        ``K (1 - T (1 - a) / h)`` [1/s], weight of u[k+1] in r[k+1].

    Notes
    -----
    Stable for small h/T: 1 - T(1-a)/h is evaluated with expm1 to avoid cancellation.
    """
    x = h / T
    a = float(np.exp(-x))
    one_minus_a = float(-np.expm1(-x))
    g = one_minus_a / x  # T (1 - a) / h
    return a, K * (g - a), K * (1.0 - g)


def simulate_heading(t: np.ndarray, rudder_deg: np.ndarray, K: float, T: float,
                     delta_r_deg: float = 0.0, r0_deg_s: float = 0.0,
                     psi0_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Heading and yaw rate of the first-order Nomoto model for a sampled rudder.

    Parameters
    ----------
    t : ndarray
        Equally spaced sample times [s].
    rudder_deg : ndarray
        Rudder angle [deg], positive = bow to starboard.
    K : float
        Gain index [1/s] (> 0).
    T : float
        Time constant [s] (> 0).
    delta_r_deg : float
        Neutral rudder angle [deg].
    r0_deg_s : float
        Yaw rate at t[0] [deg/s].
    psi0_deg : float
        Heading at t[0] [deg].

    Returns
    -------
    psi_deg : ndarray
        Heading at ``t`` [deg].
    r_deg_s : ndarray
        Yaw rate at ``t`` [deg/s].

    Notes
    -----
    Exact for a rudder linear between samples (module docstring). Reference:
    Nomoto et al. (1957); Journée (1970) eq. 1 with K > 0 (docs/conventions.md §2).
    """
    if not (T > 0):
        raise ValueError(f"Parameter `T`: must be > 0, got {T}")
    h = check_uniform(t)
    u = np.asarray(rudder_deg, dtype=float) - delta_r_deg
    a, b0, b1 = foh_coefficients(h, K, T)
    # w[k] = r[k] - b1 u[k] obeys w[k+1] = a w[k] + (a b1 + b0) u[k]
    w0 = r0_deg_s - b1 * u[0]
    w, _ = lfilter([0.0, a * b1 + b0], [1.0, -a], u, zi=[w0])
    r = w + b1 * u
    incr = np.empty_like(u)
    incr[0] = 0.0
    incr[1:] = K * h * 0.5 * (u[1:] + u[:-1])
    psi = psi0_deg + np.cumsum(incr) - T * (r - r0_deg_s)
    return psi, r
