"""The glossary of canonical columns (``schemas/columns.toml``) and frame validation."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from seatrial.common.resources import COLUMNS_TOML

__all__ = ["Column", "column_names", "load_columns", "validate_frame"]

@dataclass(frozen=True)
class Column:
    """One canonical column: name, unit, dtype (Arrow spelling), required, meaning."""

    name: str
    unit: str
    dtype: str
    required: bool
    meaning: str


@lru_cache(maxsize=4)
def load_columns(path: str | None = None) -> tuple[Column, ...]:
    """The canonical columns, in glossary order (read once per path; immutable)."""
    data = tomllib.loads(Path(path or COLUMNS_TOML).read_text(encoding="utf-8"))
    return tuple(Column(name=k, unit=v["unit"], dtype=v["dtype"], required=bool(v.get("required", False)),
                        meaning=v["meaning"]) for k, v in data["columns"].items())


def column_names() -> list[str]:
    """Names of the canonical columns, in glossary order."""
    return [c.name for c in load_columns()]


def validate_frame(frame: pd.DataFrame) -> list[str]:
    """Problems of a normalized frame against the glossary (an empty list when valid).

    Checks: every column present and no extra ones, dtypes (float64, bool,
    tz-aware UTC timestamps), ``t`` starting at 0 and strictly increasing,
    required float columns finite.
    """
    problems = []
    cols = load_columns()
    names = [c.name for c in cols]
    missing = [n for n in names if n not in frame.columns]
    extra = [n for n in frame.columns if n not in names]
    if missing:
        problems.append(f"missing columns {missing}")
    if extra:
        problems.append(f"unknown columns {extra}")
    for c in cols:
        if c.name not in frame.columns:
            continue
        s = frame[c.name]
        if c.dtype == "float64":
            if s.dtype != np.float64:
                problems.append(f"column '{c.name}' has dtype {s.dtype}, expected float64 [{c.unit}]")
            elif c.required and not np.isfinite(s.to_numpy()).all():
                problems.append(f"column '{c.name}' has non-finite values")
        elif c.dtype == "bool":
            if s.dtype != bool:
                problems.append(f"column '{c.name}' has dtype {s.dtype}, expected bool")
        elif c.dtype.startswith("timestamp"):
            if not isinstance(s.dtype, pd.DatetimeTZDtype) or str(s.dtype.tz) != "UTC":
                problems.append(f"column '{c.name}' has dtype {s.dtype}, expected UTC timestamps")
    if "t" in frame.columns and len(frame):
        t = frame["t"].to_numpy()
        if t[0] != 0.0:
            problems.append(f"column 't' starts at {t[0]}, expected 0")
        if (np.diff(t) <= 0).any():
            problems.append("column 't' is not strictly increasing")
    return problems
