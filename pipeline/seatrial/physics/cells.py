"""Cell-average simulations on the model-gap fit's uniform grid (seatrial.physics.gap_fit).

The rudder enters as its exact mean over each cell (:func:`cell_average`); the cores are
exact for cell-constant input: :func:`simulate_cells` (first-order Nomoto, one ``lfilter``
call), :func:`simulate_cells_second_order` (two first-order branches,
:func:`second_order_split`) and :func:`etd_cells` (an exponential integrator of Norrbin's
cubic and of the speed-scaled model, exactly :func:`simulate_cells` when they vanish).
Pure and vectorised over leading batch axes; angles [deg], times [s] (docs/model_gaps.md
"Method").
"""

from __future__ import annotations

import math
import os

import numpy as np
from scipy.signal import lfilter

__all__ = ["COMPILED_ERROR", "cell_average", "compiled_kernels", "cumulative_integral", "etd_cells",
           "second_order_split", "simulate_cells", "simulate_cells_second_order"]

#: The compiled recurrences (:mod:`seatrial.physics._cells_fast`): None until the first call of a
#: core (:func:`compiled_kernels`), then the module, or False when numba is not there, cannot compile, or
#: ``SEATRIAL_CELLS_NUMPY=1`` is set (the NumPy path below, the same numbers bit for bit).
_FAST = None
COMPILED_ERROR: str | None = None


def compiled_kernels():
    """The compiled kernels module, or None for the NumPy path (loaded once per process).

    Returns
    -------
    module or None
        ``seatrial.physics._cells_fast`` when numba compiled (or loaded) it; None when
        ``SEATRIAL_CELLS_NUMPY`` is set or the import failed (``COMPILED_ERROR`` says why).
    """
    global _FAST, COMPILED_ERROR
    if _FAST is None:
        if os.environ.get("SEATRIAL_CELLS_NUMPY", "") not in ("", "0"):
            _FAST, COMPILED_ERROR = False, "SEATRIAL_CELLS_NUMPY is set"
        else:
            try:
                from seatrial.physics import _cells_fast

                _cells_fast.warm_up()
                _FAST = _cells_fast
            except Exception as exc:  # no numba, or it cannot compile here: the NumPy path
                _FAST, COMPILED_ERROR = False, f"{type(exc).__name__}: {exc}"
    return _FAST or None


def _use(compiled: bool | None):
    """The kernels for ``compiled`` (None: when available; False: never; True: required)."""
    if compiled is False:
        return None
    k = compiled_kernels()
    if k is None and compiled:
        raise RuntimeError(f"the compiled cell cores are not available: {COMPILED_ERROR}")
    return k


def _w(x: np.ndarray) -> np.ndarray:
    """x as a writeable C-contiguous float64 array (a copy only when it is not one): the one
    array type the kernels are compiled for."""
    if x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable:
        return x
    return np.array(x, dtype=np.float64, order="C")


def second_order_split(K: float, T1: float, T2: float, T3: float) -> tuple[float, float, float, float]:
    """Partial fractions of ``K (1 + s T3) / ((1 + s T1)(1 + s T2))``.

    The response = K1/(1 + s Ta) + K2/(1 + s Tb),
    K1 = K (T1 - T3)/(T1 - T2), K2 = K (T3 - T2)/(T1 - T2); K1 + K2 = K.
    Equal time constants are separated by 1e-4 relative (the limit is smooth).

    Parameters
    ----------
    K : float
        Gain of the second-order model [1/s].
    T1 : float
        First time constant [s].
    T2 : float
        Second time constant [s].
    T3 : float
        Time constant of the rudder-rate term [s].

    Returns
    -------
    K1 : float
        Gain of the first branch [1/s].
    Ta : float
        Time constant of the first branch [s].
    K2 : float
        Gain of the second branch [1/s].
    Tb : float
        Time constant of the second branch [s].
    """
    if abs(T1 - T2) < 1e-4 * max(T1, T2):
        T2 = T1 * (1.0 - 1e-4)
    return K * (T1 - T3) / (T1 - T2), T1, K * (T3 - T2) / (T1 - T2), T2


def cumulative_integral(t_raw: np.ndarray, x_raw: np.ndarray) -> np.ndarray:
    """Trapezoid integral of x from t_raw[0] to each sample; x linear between samples.

    The part of :func:`cell_average` that does not depend on the delay (``cum``).

    Parameters
    ----------
    t_raw : ndarray
        Sample times [s].
    x_raw : ndarray
        Samples of x [unit of x].

    Returns
    -------
    ndarray
        The running integral at each sample, 0 at the first [unit of x times s].
    """
    t_raw = np.asarray(t_raw, dtype=float)
    x_raw = np.asarray(x_raw, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (x_raw[1:] + x_raw[:-1]) * np.diff(t_raw))])


def cell_average(t_nodes: np.ndarray, t_raw: np.ndarray, x_raw: np.ndarray,
                 tau_s: float = 0.0, cum: np.ndarray | None = None,
                 compiled: bool | None = None) -> np.ndarray:
    """Mean of ``x(t - tau)`` over each cell ``[t_nodes[k], t_nodes[k+1]]``.

    x is taken linear between its (not necessarily uniform) samples ``t_raw`` and
    held at ``x_raw[0]`` before the first one; the means are exact for that signal
    (cumulative trapezoid, evaluated at the cell edges).

    Parameters
    ----------
    t_nodes : ndarray
        Cell edges [s].
    t_raw : ndarray
        Sample times of x, not necessarily uniform [s].
    x_raw : ndarray
        Samples of x [unit of x].
    tau_s : float
        Delay, >= 0 [s].
    cum : ndarray or None
        :func:`cumulative_integral` of (t_raw, x_raw) when the caller has it (a fit over
        many delays computes it once) [unit of x times s].
    compiled : bool or None
        By the numba kernel (``_cells_fast.cell_means``, bit-identical to ``numpy.interp``
        and the NumPy lines below; None: when numba is available) or by NumPy (False).

    Returns
    -------
    ndarray
        The ``t_nodes.size - 1`` cell means [unit of x].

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
    fast = _use(compiled)
    tn = np.asarray(t_nodes, dtype=float)
    if fast is not None and tn.ndim == 1 and tn.size >= 1 and t_raw.ndim == 1 and t_raw.size >= 2 \
            and x_raw.shape == t_raw.shape and np.shape(c) == t_raw.shape:
        out = np.empty(tn.size - 1)
        if fast.cell_means(_w(tn), _w(t_raw), _w(x_raw), _w(np.asarray(c, dtype=float)), float(tau_s), out):
            return out
    q = np.asarray(t_nodes, dtype=float) - tau_s
    cq = np.interp(q, t_raw, c)
    before = q < t_raw[0]
    cq[before] = x_raw[0] * (q[before] - t_raw[0])
    after = q > t_raw[-1]
    cq[after] = c[-1] + x_raw[-1] * (q[after] - t_raw[-1])
    return np.diff(cq) / np.diff(t_nodes)


def simulate_cells(h: float, ubar: np.ndarray, K: float, T: float,
                   r0_deg_s: np.ndarray | float = 0.0,
                   cum_u: np.ndarray | None = None,
                   compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """First-order Nomoto ``T r' + r = K u`` for an input constant over each cell.

    Exact (zero-order hold of the cell means): ``a = exp(-h/T)``,
    ``r[k+1] = a r[k] + K (1 - a) u[k]``, ``psi[k+1] = psi[k] + K h u[k] - T (r[k+1] - r[k])``.
    Vectorised over leading (batch) axes: one lfilter call.

    Parameters
    ----------
    h : float
        Cell length [s].
    ubar : ndarray
        Cell means of the input, shape (..., n-1) [deg].
    K : float
        Gain [1/s].
    T : float
        Time constant [s].
    r0_deg_s : ndarray or float
        Initial yaw rate, broadcastable to ubar.shape[:-1] [deg/s].
    cum_u : ndarray or None
        ``np.cumsum(ubar, axis=-1)`` when the caller has it (a fit simulates the same input
        with many K, T) [deg].
    compiled : bool or None
        The recurrence by the numba kernel (:mod:`seatrial.physics._cells_fast`,
        bit-identical to ``lfilter``; None: when numba is available) or by ``lfilter`` (False).

    Returns
    -------
    psi : ndarray
        Heading from 0, shape (..., n) [deg].
    r : ndarray
        Yaw rate, shape (..., n) [deg/s].
    """
    u = np.asarray(ubar, dtype=float)
    a = math.exp(-h / T)
    r0 = np.broadcast_to(np.asarray(r0_deg_s, dtype=float), u.shape[:-1])
    b0 = K * (-math.expm1(-h / T))
    fast = _use(compiled) if u.ndim >= 1 and u.shape[-1] > 0 else None
    if fast is not None:
        cs = np.cumsum(u, axis=-1) if cum_u is None else cum_u
        shape = u.shape[:-1] + (u.shape[-1] + 1,)
        u2, cs2 = _w(u.reshape(-1, u.shape[-1])), _w(np.asarray(cs, dtype=float).reshape(-1, u.shape[-1]))
        psi, r = np.empty((u2.shape[0], shape[-1])), np.empty((u2.shape[0], shape[-1]))
        fast.first_order_cells(u2, cs2, a, float(b0), float(K * h), float(T), _w(r0.reshape(-1)), psi, r)
        return psi.reshape(shape), r.reshape(shape)
    # y[k] = r[k+1]: y[k] = a y[k-1] + K (1 - a) u[k], y[-1] = r0
    rr, _ = lfilter([b0], [1.0, -a], u, axis=-1, zi=(a * r0)[..., None])
    r = np.concatenate([r0[..., None], rr], axis=-1)
    psi = np.zeros(r.shape)
    psi[..., 1:] = K * h * (np.cumsum(u, axis=-1) if cum_u is None else cum_u)
    psi -= T * (r - r0[..., None])
    return psi, r


def simulate_cells_second_order(h, ubar, K, T1, T2, T3, r0_deg_s=0.0, cum_u=None, compiled=None):
    """Nomoto's second-order model for cell-constant input.

    Two exact first-order branches (:func:`second_order_split`), the initial yaw rate
    on the T1 branch.

    Parameters
    ----------
    h : float
        Cell length [s].
    ubar : ndarray
        Cell means of the input, shape (..., n-1) [deg].
    K : float
        Gain [1/s].
    T1 : float
        First time constant [s].
    T2 : float
        Second time constant [s].
    T3 : float
        Time constant of the rudder-rate term [s].
    r0_deg_s : ndarray or float
        Initial yaw rate, on the T1 branch [deg/s].
    cum_u : ndarray or None
        ``np.cumsum(ubar, axis=-1)`` when the caller has it (as :func:`simulate_cells`) [deg].
    compiled : bool or None
        As :func:`simulate_cells`.

    Returns
    -------
    psi : ndarray
        Heading from 0, shapes as :func:`simulate_cells` [deg].
    r : ndarray
        Yaw rate, shapes as :func:`simulate_cells` [deg/s].
    """
    K1, Ta, K2, Tb = second_order_split(K, T1, T2, T3)
    if cum_u is None:
        cum_u = np.cumsum(np.asarray(ubar, dtype=float), axis=-1)
    u = np.asarray(ubar, dtype=float)
    fast = _use(compiled) if u.ndim >= 1 and u.shape[-1] > 0 else None
    if fast is not None:  # both branches in one pass, summed as pa + pb, ra + rb
        M = u.shape[-1]
        shape = u.shape[:-1] + (M + 1,)
        r0 = np.broadcast_to(np.asarray(r0_deg_s, dtype=float), u.shape[:-1])
        u2, cs2 = _w(u.reshape(-1, M)), _w(np.asarray(cum_u, dtype=float).reshape(-1, M))
        psi, r = np.empty((u2.shape[0], M + 1)), np.empty((u2.shape[0], M + 1))
        fast.second_order_cells(u2, cs2, math.exp(-h / Ta), float(K1 * (-math.expm1(-h / Ta))), float(K1 * h),
                                float(Ta), math.exp(-h / Tb), float(K2 * (-math.expm1(-h / Tb))), float(K2 * h),
                                float(Tb), _w(r0.reshape(-1)), psi, r)
        return psi.reshape(shape), r.reshape(shape)
    pa, ra = simulate_cells(h, ubar, K1, Ta, r0_deg_s, cum_u, compiled)
    pb, rb = simulate_cells(h, ubar, K2, Tb, 0.0, cum_u, compiled)
    return pa + pb, ra + rb


def etd_cells(h: float, ubar: np.ndarray, K: np.ndarray, T: np.ndarray, alpha: np.ndarray,
              r0_deg_s: np.ndarray, gain: np.ndarray | None = None,
              n_sub: int = 1, compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Batched exponential integrator of Norrbin's ``T r' + r + alpha r^3 = K u``.

    With cell-constant input u and optional cell-constant speed factor.

    Parameters
    ----------
    h : float
        Cell length [s].
    ubar : ndarray
        Cell means of the input, shape (B, n-1) [deg].
    K : ndarray
        Gain per row, shape (B,) [1/s].
    T : ndarray
        Time constant per row, shape (B,) [s].
    alpha : ndarray
        Cubic damping per row, shape (B,) [s^2/deg^2].
    r0_deg_s : ndarray
        Initial yaw rate per row, shape (B,) [deg/s].
    gain : ndarray or None
        Optional speed factor q per cell, shape (B, n-1), already raised to the exponent
        by the caller: the model uses ``K q`` and ``T / q`` [-].
    n_sub : int
        Sub-steps per cell; they bound the cubic's stiffness (``3 alpha r^2 h / T`` small).
    compiled : bool or None
        The loop over cells by the numba kernels (:mod:`seatrial.physics._cells_fast`,
        bit-identical; None: when numba is available) or by NumPy (False).

    Returns
    -------
    psi : ndarray
        Heading from 0, shape (B, n) [deg].
    r : ndarray
        Yaw rate, shape (B, n) [deg/s].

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
    linear time-varying model. About half the array operations of
    a classical RK4 step: the loop over cells is the cost of the Norrbin fit.

    A trial point far from the data (a large alpha, or a course-unstable copy whose
    yaw rate runs away) can overflow: its rows become inf/nan, with no warning printed
    (the fitter rejects a non-finite residual as it rejects any worse step).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        return _etd_cells(h, ubar, K, T, alpha, r0_deg_s, gain, n_sub, _use(compiled))


def _etd_cells(h, ubar, K, T, alpha, r0_deg_s, gain, n_sub, fast=None):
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
    if fast is not None and m > 0:
        a, cmix, amix = _w(a), _w(cmix), _w(amix)
        if cubic:
            alw = _w(alw)
            if n_sub == 1:
                fast.etd_rate_cubic1(a, cmix, amix, alw, rk, r)
                r3_all = r * r
                r3_all *= r
                S = r3_all[:-1] + r3_all[1:]
            else:
                S = np.empty((m, B))
                fast.etd_rate_cubic(a, cmix, amix, alw, rk, int(n_sub), r, S)
            d = n_sub * ch - Tk * (r[1:] - r[:-1]) - hal * S
        else:
            fast.etd_rate_linear(a, cmix, rk, int(n_sub), r)
            d = n_sub * ch - Tk * (r[1:] - r[:-1])
    elif cubic:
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
