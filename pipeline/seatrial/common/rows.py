"""Values for table rows: NaN -> None (SQL NULL), numpy scalars -> Python.

The stages build their rows (zigzag_periods, zigzag_characteristics, kt_estimates) with
these, so a missing number is NULL in every table, never NaN (ARCHITECTURE.md "Contracts").
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["finite_or_none", "number_or_none", "row_value"]

def finite_or_none(v) -> float | None:
    """``v`` as a Python float, or None when it is None, NaN or infinite."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def number_or_none(x) -> float | None:
    """Like :func:`finite_or_none`, for values that may not be numbers at all (a text field of a
    table row): None for anything ``float()`` cannot read."""
    try:
        return finite_or_none(x)
    except (TypeError, ValueError):
        return None


def row_value(v):
    """A table cell: floats through :func:`finite_or_none`; numpy ints and bools to Python;
    anything else (str, None, int, bool) unchanged."""
    if isinstance(v, (np.floating, float)):
        return finite_or_none(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v
