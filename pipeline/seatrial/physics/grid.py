"""Uniform time grids and resampling onto them (pure, vectorised).

The stages that need equally spaced samples (the output-error fit of seatrial.identify,
Hasegawa's J per record in seatrial.criterion) put a record on the grid of its median
sample interval, linear in time between samples (docs/conventions.md §5, §7).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["resample", "uniform_grid"]

def uniform_grid(t0: float, t1: float, dt: float) -> np.ndarray:
    """The instants ``t0 + k dt`` [s], k = 0 .. floor((t1 - t0) / dt): from t0 up to t1.

    Parameters
    ----------
    t0 : float
        First instant [s].
    t1 : float
        Last instant allowed [s].
    dt : float
        Grid step [s] (> 0).

    Returns
    -------
    ndarray
        The instants [s]: ``t0 + dt * k`` (not a running sum): no accumulated rounding.
    """
    n = int(math.floor((t1 - t0) / dt)) + 1
    return t0 + dt * np.arange(n)


def resample(grid: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``y`` sampled at ``t`` [s], linear in time at the instants ``grid`` [s] (held at the ends).

    Parameters
    ----------
    grid : ndarray
        Instants to sample at [s].
    t : ndarray
        Sample times of ``y`` [s], increasing.
    y : ndarray
        Samples [any unit]; non-finite samples are skipped.

    Returns
    -------
    ndarray
        An array shaped like ``grid`` [unit of y]; fewer than two finite samples give NaN
        everywhere.
    """
    ok = np.isfinite(y)
    if ok.all():
        return np.interp(grid, t, y)
    if ok.sum() < 2:
        return np.full(np.shape(grid), np.nan)
    return np.interp(grid, t[ok], y[ok])

