"""The recurrences of the model-gap fit's cell cores compiled with numba (issue #14 item 1).

:mod:`seatrial.physics.cells` steps the yaw rate of its cores cell by cell: the
first-order Nomoto recurrence through ``scipy.signal.lfilter`` and the exponential
integrator :func:`~seatrial.physics.cells.etd_cells` as a Python loop of NumPy vector
operations. At the fit's sizes (8 trials x 900 cells, a few copies of theta) both cost
far more in call overhead than in arithmetic; these kernels run the same recurrences in
one compiled loop.

They reproduce the NumPy path bit for bit: every value is the same IEEE-754
double operation in the same order (no fast-math, so no fused multiply-add and no
reassociation; the rows are independent, so the loop order over them does not
matter). :func:`first_order_rows` is ``lfilter([b0], [1, -a], u, zi=zi)``'s direct form
II transposed for one pole, written as lfilter evaluates it (the state update
``x b1 - y a1`` with ``b1 = 0``, ``a1 = -a``); :func:`etd_rate_linear`,
:func:`etd_rate_cubic1` and :func:`etd_rate_cubic` are the three loops of
``cells._etd_cells``. tests/physics/test_effects.py checks the equality on random inputs,
overflowing ones included.

Compiled with ``cache=True`` (next to this file in ``__pycache__``, or numba's user-wide
cache folder when that is read-only; ``NUMBA_CACHE_DIR`` overrides both), like the NMEA
kernel (:mod:`seatrial.ingest._nmea_fast`). :func:`warm_up` compiles (or loads) every
kernel once; :mod:`seatrial.physics.cells` calls it at the first use of a compiled core.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cell_means", "etd_rate_cubic", "etd_rate_cubic1", "etd_rate_linear", "first_order_cells",
           "first_order_rows", "second_order_cells", "warm_up"]

# one compiled loop nest, kept whole (C901 waived): split into functions, numba compiles
# separate calls and the hot loop loses its fusion
@njit(cache=True, nogil=True)
def cell_means(t_nodes, t_raw, x_raw, c, tau, out):  # noqa: C901
    """:func:`seatrial.physics.cells.cell_average` of ``x(t - tau)`` from its running integral c:
    ``numpy.interp(t_nodes - tau, t_raw, c)`` as numpy evaluates it (the last j with
    ``t_raw[j] <= q``; ``c[j]`` at a sample, else ``slope (q - t_raw[j]) + c[j]`` with
    ``slope = (c[j+1] - c[j]) / (t_raw[j+1] - t_raw[j])``, the other end when that is NaN), the
    held ends before and after the samples, then the differences over the cell widths. Writes
    out (n - 1); returns False, writing nothing, when t_raw is not non-decreasing (numpy.interp
    is not defined there: the caller keeps it)."""
    n = t_raw.size
    for j in range(n - 1):
        if not t_raw[j + 1] >= t_raw[j]:
            return False
    m = t_nodes.size
    cq = np.empty(m)
    t0 = t_raw[0]
    tl = t_raw[n - 1]
    j = 0
    for k in range(m):
        q = t_nodes[k] - tau
        if q < t0:
            v = x_raw[0] * (q - t0)
        elif q > tl:
            v = c[n - 1] + x_raw[n - 1] * (q - tl)
        elif q != q:
            v = q
        else:
            # the last j with t_raw[j] <= q (q in [t0, tl]): from the previous one when q grew
            if j >= n or t_raw[j] > q:
                j = 0
            lo, hi = j, n  # t_raw[lo] <= q < t_raw[hi] (hi = n: past the end)
            if lo + 1 < n and t_raw[lo + 1] > q:
                hi = lo + 1
            while hi - lo > 1:
                mid = (lo + hi) >> 1
                if t_raw[mid] <= q:
                    lo = mid
                else:
                    hi = mid
            j = lo
            if j == n - 1:
                v = c[j]
            elif t_raw[j] == q:
                v = c[j]
            else:
                slope = (c[j + 1] - c[j]) / (t_raw[j + 1] - t_raw[j])
                v = slope * (q - t_raw[j]) + c[j]
                if v != v:
                    v = slope * (q - t_raw[j + 1]) + c[j + 1]
                    if v != v and c[j] == c[j + 1]:
                        v = c[j]
        cq[k] = v
    for k in range(m - 1):
        out[k] = (cq[k + 1] - cq[k]) / (t_nodes[k + 1] - t_nodes[k])
    return True


@njit(cache=True, nogil=True)
def first_order_rows(u, a, b0, zi):
    """Per row i: ``y[k] = z + b0 u[k]``, ``z = u[k] * 0 - y[k] * (-a)`` from ``z = zi[i]``.

    u (R, M) float64, a and b0 floats, zi (R,): the output of
    ``lfilter([b0], [1.0, -a], u, axis=-1, zi=zi[:, None])[0]``, bit for bit."""
    R, M = u.shape
    y = np.empty((R, M))
    a1 = -a
    for i in range(R):
        z = zi[i]
        for k in range(M):
            x = u[i, k]
            yk = z + b0 * x
            y[i, k] = yk
            z = x * 0.0 - yk * a1
    return y


@njit(cache=True, nogil=True)
def first_order_cells(u, cs, a, b0, Kh, T, r0, psi, r):
    """:func:`seatrial.physics.cells.simulate_cells` on rows: writes r (R, M + 1), the yaw rate
    (:func:`first_order_rows` from ``a r0``), and psi (R, M + 1) ``= Kh cs - T (r - r0)`` with
    ``psi[:, 0] = 0 - T (r0 - r0)``, as the NumPy path evaluates them."""
    R, M = u.shape
    a1 = -a
    for i in range(R):
        q = r0[i]
        z = a * q
        r[i, 0] = q
        psi[i, 0] = 0.0 - T * (q - q)
        for k in range(M):
            x = u[i, k]
            yk = z + b0 * x
            z = x * 0.0 - yk * a1
            r[i, k + 1] = yk
            psi[i, k + 1] = Kh * cs[i, k] - T * (yk - q)


@njit(cache=True, nogil=True)
def second_order_cells(u, cs, a1_, b1, Kh1, T1, a2_, b2, Kh2, T2, r0, psi, r):
    """:func:`seatrial.physics.cells.simulate_cells_second_order` on rows: the two first-order
    branches of :func:`first_order_cells` (the initial yaw rate r0 on the first, 0 on the
    second) and their sums psi = psi1 + psi2, r = r1 + r2."""
    R, M = u.shape
    n1 = -a1_
    n2 = -a2_
    for i in range(R):
        q = r0[i]
        z1 = a1_ * q
        z2 = a2_ * 0.0
        r[i, 0] = q + 0.0
        psi[i, 0] = (0.0 - T1 * (q - q)) + (0.0 - T2 * (0.0 - 0.0))
        for k in range(M):
            x = u[i, k]
            c = cs[i, k]
            y1 = z1 + b1 * x
            z1 = x * 0.0 - y1 * n1
            y2 = z2 + b2 * x
            z2 = x * 0.0 - y2 * n2
            r[i, k + 1] = y1 + y2
            psi[i, k + 1] = (Kh1 * c - T1 * (y1 - q)) + (Kh2 * c - T2 * (y2 - 0.0))


@njit(cache=True, nogil=True)
def etd_rate_linear(a, cmix, rk, n_sub, r):
    """The linear loop of ``cells._etd_cells``: ``r_k+1 = a_k r_k + cmix_k``, n_sub times per
    cell; a, cmix (m, B); rk (B,) the initial yaw rate; writes r (m + 1, B)."""
    m, B = a.shape
    for j in range(B):
        r[0, j] = rk[j]
    for j in range(B):
        x = rk[j]
        for k in range(m):
            ak = a[k, j]
            cm = cmix[k, j]
            for _ in range(n_sub):
                x = ak * x + cm
            r[k + 1, j] = x


@njit(cache=True, nogil=True)
def etd_rate_cubic1(a, cmix, amix, alw, rk, r):
    """The cubic loop of ``cells._etd_cells`` with one step per cell (ETDRK2 of the yaw rate);
    writes r (m + 1, B)."""
    m, B = a.shape
    for j in range(B):
        r[0, j] = rk[j]
    for j in range(B):
        x0 = rk[j]
        r3 = x0 * x0
        r3 *= x0
        for k in range(m):
            x = a[k, j] * x0
            x += cmix[k, j]
            x -= amix[k, j] * r3
            x3 = x * x
            x3 *= x
            x3 -= r3
            x3 *= alw[k, j]
            x0 = x - x3
            r[k + 1, j] = x0
            r3 = x0 * x0
            r3 *= x0


@njit(cache=True, nogil=True)
def etd_rate_cubic(a, cmix, amix, alw, rk, n_sub, r, S):
    """The cubic loop of ``cells._etd_cells`` with n_sub steps per cell; writes r (m + 1, B)
    and S (m, B), the cell's sum of r_j^3 + r_j+1^3 over its sub-steps (from 0)."""
    m, B = a.shape
    for j in range(B):
        r[0, j] = rk[j]
    for j in range(B):
        x0 = rk[j]
        r3 = x0 * x0
        r3 *= x0
        for k in range(m):
            ak = a[k, j]
            cm = cmix[k, j]
            am = amix[k, j]
            aw = alw[k, j]
            sk = 0.0
            for _ in range(n_sub):
                x = ak * x0
                x += cm
                x -= am * r3
                x3 = x * x
                x3 *= x
                x3 -= r3
                x3 *= aw
                x0 = x - x3
                rn3 = x0 * x0
                rn3 *= x0
                sk += r3
                sk += rn3
                r3 = rn3
            S[k, j] = sk
            r[k + 1, j] = x0


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for its one signature."""
    u = np.zeros((2, 3))
    zi = np.zeros(2)
    tt = np.arange(4.0)
    cell_means(tt, tt, tt, tt, 0.5, np.zeros(3))
    first_order_rows(u, 0.5, 0.5, zi)
    out = np.zeros((2, 4))
    first_order_cells(u, u, 0.5, 0.5, 0.5, 2.0, zi, out, out.copy())
    second_order_cells(u, u, 0.5, 0.5, 0.5, 2.0, 0.5, 0.5, 0.5, 2.0, zi, out, out.copy())
    r = np.zeros((4, 2))
    etd_rate_linear(u.T.copy(), u.T.copy(), zi, 1, r)
    etd_rate_cubic1(u.T.copy(), u.T.copy(), u.T.copy(), u.T.copy(), zi, r)
    etd_rate_cubic(u.T.copy(), u.T.copy(), u.T.copy(), u.T.copy(), zi, 2, r, np.zeros((3, 2)))
