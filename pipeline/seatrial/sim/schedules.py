"""Schedules of the simulated fleets: set-course changes in a course-keeping stretch, and the
K', T' of a fouling hull in a loading condition on a date.

Pure functions of their arguments, imported by the simulator (``sim.simulate``) and by the
course-keeping scenarios (``sim.course_keeping``) alike, so neither imports the other for them.
The numbers are the simulator's stated choices, not a hydrodynamic model of fouling.
"""

from __future__ import annotations

from datetime import date
from typing import Sequence

import numpy as np

__all__ = ["LOADING_FACTORS", "course_change_schedule", "fouled_indices"]

#: K', T' of a loading condition relative to the design (full load) condition (a stated choice:
#: a ballast ship has less draught, less lateral area and answers faster)
LOADING_FACTORS = {"laden": (1.0, 1.0), "ballast": (1.15, 0.85)}


def course_change_schedule(duration_s: float, n_changes: int, amplitude_deg: float,
                           rng: np.random.Generator | None = None, settle_s: float = 240.0,
                           ) -> list[tuple[float, float]]:
    """Set-course changes ``(t_s, change_deg)``: ``n_changes`` changes of +-``amplitude_deg``
    [deg] alternating in sign (the first to starboard or port at random when ``rng`` is given),
    spread evenly over ``duration_s`` [s] after ``settle_s`` [s], each instant jittered by up
    to 10 % of the spacing."""
    if n_changes <= 0:
        return []
    space = (duration_s - settle_s) / n_changes
    sign = 1.0 if rng is None or rng.random() < 0.5 else -1.0
    out = []
    for i in range(n_changes):
        jitter = 0.0 if rng is None else float(rng.uniform(-0.1, 0.1)) * space
        out.append((round(settle_s + i * space + jitter, 1), sign * amplitude_deg * (1 if i % 2 == 0 else -1)))
    return out


def fouled_indices(k_prime: float, t_prime: float, when: date, dockings: Sequence[date],
                   fouling_pct_per_year: float, loading: str = "laden", start: date | None = None
                   ) -> tuple[float, float]:
    """K', T' of a fouling hull on ``when``: T' x (1 + fouling_pct_per_year/100 x years since the
    last docking before ``when``, or since ``start``), both x the :data:`LOADING_FACTORS` of
    ``loading``. ``k_prime``, ``t_prime``: the clean hull's at full load."""
    if loading not in LOADING_FACTORS:
        raise ValueError(f"Parameter `loading`: unknown {loading!r}; known: {', '.join(LOADING_FACTORS)}")
    last = max([d for d in dockings if d <= when], default=start or when)
    years = (when - last).days / 365.25
    fk, ft = LOADING_FACTORS[loading]
    return k_prime * fk, t_prime * (1.0 + fouling_pct_per_year / 100.0 * years) * ft
