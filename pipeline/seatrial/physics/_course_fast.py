"""The Kalman-filter likelihood of the course-keeping grey box as a compiled kernel.

One function, :func:`kalman_loglike`: the exact (time-invariant, sequentially processed)
Kalman filter of ``x[k+1] = Phi x[k] + c[k] + w``, ``w ~ N(0, Q)``, measured by the rows of
``Z`` with independent noises ``R`` (a NaN measurement is skipped), from ``x0 ~ N(m0, P0)``.
It returns the Gaussian log-likelihood of the innovations (prediction-error decomposition,
Harvey 1989 §3.4; Durbin & Koopman 2012 §7.2; the univariate treatment of the
measurements, D&K §6.4). When the predicted covariance has converged (no element moves by
more than ``tol`` times the largest one over a step, all measurements present) the gains are
frozen: the steady-state filter, as statsmodels' ``tolerance`` does. Checked against
statsmodels' ``MLEModel.loglike`` (tests/physics/test_course_model.py, 1e-9 relative).

Why not statsmodels at run time: its filter took 9-13 ms of CPU per likelihood of a 30-min
1 Hz stretch (5 states, 2 measurements, measured under load), and a fit with its intervals
needs 1000-2000 of them (bench/bench_course.py measures both per likelihood). Compiled with
numba (a core dependency) at the first call; without numba the same Python function runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["LOG_2PI", "expm", "kalman_loglike"]

LOG_2PI = math.log(2.0 * math.pi)


# one compiled loop nest, kept whole (C901 waived): split into functions, numba compiles
# separate calls and the hot loop loses its fusion
def _kalman_loglike(phi, c, Q, Z, R, y, m0, P0, tol):  # noqa: C901
    """Log-likelihood [-] (module docstring). phi (n, n), c (N, n), Q (n, n), Z (p, n),
    R (p,) variances, y (N, p) (NaN = missing), m0 (n,), P0 (n, n); the state at row k of
    ``y`` is predicted from row k-1 with ``c[k - 1]``."""
    n = phi.shape[0]
    p = Z.shape[0]
    N = y.shape[0]
    x = m0.copy()
    xn = np.empty(n)
    P = P0.copy()          # the covariance, predicted then updated in place
    Ppred = P0.copy()      # the last predicted covariance (for the convergence test)
    tmp = np.empty((n, n))
    Pz = np.empty(n)
    gains = np.zeros((p, n))
    svar = np.zeros(p)
    ll = 0.0
    steady = False
    for k in range(N):
        present = True
        for i in range(p):
            if y[k, i] != y[k, i]:
                present = False
        if steady and not present:  # a missing value: back to the full recursion
            steady = False
            for a in range(n):
                for b in range(n):
                    P[a, b] = Ppred[a, b]
        # update with each measurement in turn (diagonal R: exact)
        for i in range(p):
            yi = y[k, i]
            if yi != yi:  # NaN: missing
                continue
            v = yi
            for a in range(n):
                v -= Z[i, a] * x[a]
            if steady:
                s = svar[i]
                for a in range(n):
                    x[a] += gains[i, a] * v
            else:
                for a in range(n):
                    acc = 0.0
                    for b in range(n):
                        acc += P[a, b] * Z[i, b]
                    Pz[a] = acc
                s = R[i]
                for a in range(n):
                    s += Z[i, a] * Pz[a]
                if not s > 0.0:
                    return -np.inf
                for a in range(n):
                    g = Pz[a] / s
                    gains[i, a] = g
                    x[a] += g * v
                for a in range(n):
                    for b in range(n):
                        P[a, b] -= Pz[a] * Pz[b] / s
                svar[i] = s
            ll -= 0.5 * (LOG_2PI + math.log(s) + v * v / s)
        if k == N - 1:
            break
        # predict the state
        for a in range(n):
            acc = c[k, a]
            for b in range(n):
                acc += phi[a, b] * x[b]
            xn[a] = acc
        for a in range(n):
            x[a] = xn[a]
        if steady:
            continue
        # predict the covariance: Phi P Phi' + Q
        for a in range(n):
            for b in range(n):
                acc = 0.0
                for j in range(n):
                    acc += phi[a, j] * P[j, b]
                tmp[a, b] = acc
        big = 0.0
        moved = 0.0
        for a in range(n):
            for b in range(n):
                acc = Q[a, b]
                for j in range(n):
                    acc += tmp[a, j] * phi[b, j]
                d = abs(acc - Ppred[a, b])
                if d > moved:
                    moved = d
                if abs(acc) > big:
                    big = abs(acc)
                P[a, b] = acc
                Ppred[a, b] = acc
        # steady state: the predicted covariance no longer moves and this step had every
        # measurement (the frozen gains and innovation variances are this step's)
        if k > 2 and present and moved <= tol * big:
            steady = True
    return ll


# one compiled loop nest, kept whole (C901 waived): split into functions, numba compiles
# separate calls and the hot loop loses its fusion
def _expm(A):  # noqa: C901
    """exp(A) of a small matrix: scaling and squaring with a degree-18 Taylor series on
    A / 2^s, ||A / 2^s||_1 <= 0.5 (truncation below 1e-22 relative). Plain loops: scipy's
    Pade path calls LAPACK, whose threads cost 7 ms per 10x10 call on a loaded machine."""
    n = A.shape[0]
    norm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(A[i, j])
        if col > norm:
            norm = col
    s = 0
    while norm > 0.5:
        norm *= 0.5
        s += 1
    scale = 0.5 ** s
    X = A * scale
    E = np.eye(n)
    term = np.eye(n)
    tmp = np.empty((n, n))
    for k in range(1, 19):
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for q in range(n):
                    acc += term[i, q] * X[q, j]
                tmp[i, j] = acc / k
        for i in range(n):
            for j in range(n):
                term[i, j] = tmp[i, j]
                E[i, j] += tmp[i, j]
    for _ in range(s):
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for q in range(n):
                    acc += E[i, q] * E[q, j]
                tmp[i, j] = acc
        for i in range(n):
            for j in range(n):
                E[i, j] = tmp[i, j]
    return E


_kalman_compiled: Callable[..., Any]  # a numba Dispatcher, or the Python function itself
_expm_compiled: Callable[..., Any]
try:  # compiled; the same Python functions run without numba
    import numba

    _kalman_compiled = numba.njit(cache=True, nogil=True)(_kalman_loglike)
    _expm_compiled = numba.njit(cache=True, nogil=True)(_expm)
    COMPILED = True
except Exception:  # pragma: no cover - numba missing or failing
    _kalman_compiled = _kalman_loglike
    _expm_compiled = _expm
    COMPILED = False


def expm(A) -> np.ndarray:
    """Matrix exponential of a small square matrix (``_expm``; checked against scipy's)."""
    return _expm_compiled(np.ascontiguousarray(A, dtype=np.float64))


def kalman_loglike(phi, c, Q, Z, R, y, m0, P0, tol: float = 1e-11) -> float:
    """Gaussian log-likelihood of ``y`` under the linear state-space model (module docstring).

    Parameters
    ----------
    phi : ndarray (n, n)   state transition over one sample interval
    c : ndarray (N, n)     known state increments (the input's effect) from row k to k + 1
    Q : ndarray (n, n)     process-noise covariance over one interval
    Z : ndarray (p, n)     measurement rows
    R : ndarray (p,)       measurement-noise variances (independent)
    y : ndarray (N, p)     measurements (NaN = missing)
    m0, P0                 mean (n,) and covariance (n, n) of the state at row 0
    tol : float            relative convergence of the predicted covariance (steady state)

    Returns
    -------
    float: the log-likelihood [-] (``-inf`` for a covariance that is not positive)
    """
    f = np.ascontiguousarray
    return float(_kalman_compiled(f(phi, dtype=np.float64), f(c, dtype=np.float64), f(Q, dtype=np.float64),
                                  f(Z, dtype=np.float64), f(R, dtype=np.float64), f(y, dtype=np.float64),
                                  f(m0, dtype=np.float64), f(P0, dtype=np.float64), float(tol)))
