"""What the data determine (issue #22 item 4; docs/model_gaps.md "Identified or not").

Per fitted model, each vessel-level parameter with its 95 % interval and whether it is
**identified**: not at a bound of its search, both ends of its interval closed by the data, and
zero outside it (for K, T, T2, alpha, ...: the interval lies on one side of zero). The interval is
the Hessian's value +- 1.96 se, or the profile likelihood's (seatrial.physics.gap_fit.
profile_interval) where the Hessian is doubtful (relative se above PROFILE_REL_SE) and the two
differ by more than DIFFER_REL of the Hessian's half-width at either end, or an end is open.

Where parameters are correlated the data determine combinations: the rate form of the models,
``r' = (K/T) delta - (1/T) r - (alpha/T) r^3``, gives K/T [1/s^2] (the yaw acceleration per
degree of rudder), 1/T [1/s] (the linear yaw damping, 0 = neutral course stability) and alpha/T
[s/deg^2]; they are reported with their intervals (delta method on the fit's covariance; 1/T's
from T's profile, which is invariant under the change of parameter) and the correlations of the
parameters. Units: K [1/s], T [s], alpha [s^2/deg^2], angles [deg].
"""

from __future__ import annotations

import math

import numpy as np

from seatrial.physics import effects as fx
from seatrial.physics.gap_fit import profile_interval
from seatrial.physics.gap_model import Fit, Trial

__all__ = ["COMBINATIONS", "DIFFER_REL", "PROFILE_REL_SE", "RIDGE_CORR", "UNITS", "Z95", "correlations", "estimates",
           "identified", "record_length", "ridge"]

Z95 = 1.96
PROFILE_REL_SE = 0.2  # the Hessian's interval is checked against the profile above this relative se
DIFFER_REL = 0.2  # the profile interval is reported when an end differs by more than this of the Hessian's half-width
RIDGE_CORR = 0.95  # |correlation| above which two parameters are reported by their identified combination

UNITS = {"K": "1/s", "T": "s", "K_over_T": "1/s^2", "inv_T": "1/s", "alpha_over_T": "s/deg^2"}
for _e in fx.EFFECTS.values():
    for _p in _e.params:
        UNITS[_p.name] = _p.unit
#: the identified combinations of the rate form (name -> what it is)
COMBINATIONS = {"K_over_T": "K/T", "inv_T": "1/T", "alpha_over_T": "alpha/T"}


def identified(value: float, lo: float | None, hi: float | None, lo_open: bool = False,
               hi_open: bool = False) -> bool:
    """A number the data determine: a finite, closed 95 % interval that excludes zero."""
    if lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)) or lo_open or hi_open:
        return False
    return bool(lo > 0.0 or hi < 0.0)


def _entry(value: float, se: float, unit: str) -> dict:
    ok = np.isfinite(se) and se >= 0
    lo, hi = (value - Z95 * se, value + Z95 * se) if ok else (None, None)
    return {"value": float(value), "se": float(se) if ok else None, "unit": unit, "lo": lo, "hi": hi,
            "interval": "hessian", "identified": identified(value, lo, hi)}


def _differs(e: dict, lo: float, hi: float, lo_open: bool, hi_open: bool) -> bool:
    if e["lo"] is None or lo_open or hi_open:
        return True
    half = max(e["hi"] - e["value"], 1e-300)
    return abs(lo - e["lo"]) > DIFFER_REL * half or abs(hi - e["hi"]) > DIFFER_REL * half


def estimates(fit: Fit, trials: list[Trial]) -> dict:
    """``{name: entry}`` for the fit's vessel-level parameters and the identified combinations,
    plus ``"correlation": {"A,B": rho}`` of the optimiser's parameters. An entry: value, se (None
    at a bound or when undetermined), unit, lo, hi (95 %), interval ('hessian' | 'profile' |
    'bound'), lo_open / hi_open (profile: the data do not close that end), identified, at_bound.
    Computed once per fit (cached on it): profiles refit the model."""
    if fit.estimates is not None:
        return fit.estimates
    out: dict = {}
    for j, nm in enumerate(fit.names):
        v, se = float(fit.x[j]), float(fit.se[j])
        e = _entry(v, se, UNITS.get(nm, ""))
        if nm in fit.at_bound:
            e.update(se=None, lo=None, hi=None, interval="bound", identified=False, at_bound=fit.at_bound[nm])
        elif nm in fit.theta_names and (not np.isfinite(se) or se > PROFILE_REL_SE * abs(v)):
            iv = profile_interval(fit, trials, nm)
            if iv is not None and _differs(e, *iv):
                lo, hi, lo_open, hi_open = iv
                e.update(lo=lo, hi=hi, interval="profile", lo_open=lo_open, hi_open=hi_open,
                         identified=identified(v, lo, hi, lo_open, hi_open))
        out[nm] = e
    out.update(_combinations(fit, out))
    out["correlation"] = correlations(fit)
    fit.estimates = out
    return out


def correlations(fit: Fit) -> dict:
    """``{"A,B": rho}`` of the vessel-level parameters the optimiser fitted (the projected linear
    ones, delta_r of the linear core and the per-trial columns, are not in the covariance)."""
    if fit.cov is None:
        return {}
    names = [n for n in fit.theta_names if not n.startswith("r0_")]
    idx = [fit.theta_names.index(n) for n in names]
    d = np.sqrt(np.clip(np.diag(fit.cov), 0, None))
    out = {}
    for a in range(len(idx)):
        for b in range(a + 1, len(idx)):
            ia, ib = idx[a], idx[b]
            if d[ia] > 0 and d[ib] > 0:
                out[f"{names[a]},{names[b]}"] = float(np.clip(fit.cov[ia, ib] / (d[ia] * d[ib]), -1, 1))
    return out


def _delta(fit: Fit, value: float, grad: dict) -> float:
    """Standard error of a function of the optimiser's parameters by the delta method."""
    if fit.cov is None:
        raise ValueError("the delta method needs the fit's covariance (fit.cov is None)")
    g = np.zeros(len(fit.theta_names))
    for nm, dv in grad.items():
        g[fit.theta_names.index(nm)] = dv
    var = float(g @ fit.cov @ g)
    return math.sqrt(var) if var >= 0 else float("nan")


def _combinations(fit: Fit, params: dict) -> dict:
    """K/T, 1/T and alpha/T (when the model has a cubic) with their intervals."""
    if fit.cov is None or "K" not in fit.theta_names or "T" not in fit.theta_names:
        return {}
    p = fit.params()
    K, T = p["K"], p["T"]
    out = {"K_over_T": _entry(K / T, _delta(fit, K / T, {"K": 1.0 / T, "T": -K / T ** 2}), UNITS["K_over_T"])}
    inv = _entry(1.0 / T, _delta(fit, 1.0 / T, {"T": -1.0 / T ** 2}), UNITS["inv_T"])
    t = params.get("T", {})
    if params.get("K", {}).get("at_bound") or t.get("at_bound"):  # where the search stopped: no estimate
        out["K_over_T"].update(se=None, lo=None, hi=None, interval="bound", identified=False)
    if t.get("interval") == "profile":  # the profile's interval carries over to 1/T (monotone)
        lo, hi = t["lo"], t["hi"]
        inv.update(lo=1.0 / hi if hi > 0 else None, hi=1.0 / lo if lo > 0 else None, interval="profile",
                   lo_open=bool(t.get("hi_open")), hi_open=bool(t.get("lo_open")))
        inv["identified"] = identified(inv["value"], inv["lo"], inv["hi"], inv["lo_open"], inv["hi_open"])
    elif t.get("interval") == "bound":
        inv.update(se=None, lo=None, hi=None, interval="bound", identified=False)
    out["inv_T"] = inv
    if "alpha_s2_deg2" in fit.theta_names:
        a = p["alpha_s2_deg2"]
        out["alpha_over_T"] = _entry(a / T, _delta(fit, a / T, {"alpha_s2_deg2": 1.0 / T, "T": -a / T ** 2}),
                                     UNITS["alpha_over_T"])
        if params.get("alpha_s2_deg2", {}).get("at_bound") or t.get("at_bound"):
            out["alpha_over_T"].update(se=None, lo=None, hi=None, interval="bound", identified=False)
    for k, formula in COMBINATIONS.items():
        if k in out:
            out[k]["combination"] = formula
    return out


def ridge(est: dict, a: str, b: str) -> bool:
    """Whether ``a`` and ``b`` are to be reported by their combination: either not identified,
    or correlated beyond RIDGE_CORR."""
    if a not in est or b not in est:
        return False
    rho = est.get("correlation", {}).get(f"{a},{b}", est.get("correlation", {}).get(f"{b},{a}", 0.0))
    return not (est[a]["identified"] and est[b]["identified"]) or abs(rho) >= RIDGE_CORR


def record_length(trials: list[Trial]) -> float:
    """The longest record [s] (the time a yaw time constant is compared with)."""
    return max(float(tr.t[-1]) for tr in trials) if trials else float("nan")
