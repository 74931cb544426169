"""Stage: Hasegawa's criterion — weights per vessel, J per record, predicted J per vessel.

Physics in :mod:`seatrial.physics.hasegawa`; this module gathers the inputs
from a :class:`~seatrial.vessel.Vessel` (estimating what vessel.toml lacks and
recording every estimate by name), runs the physics and returns plain row
dicts whose keys equal the columns of ``sql/schema/050_weighting_factors.sql``
and ``sql/schema/051_criterion.sql`` (docs/conventions.md §7, ARCHITECTURE.md).

Optional vessel.toml keys read here (parsed and range-checked by
:mod:`seatrial.vessel`, docs/configuration.md): ``rudder_epsilon``, ``rudder_kappa``,
``propeller_kt_over_j2`` (Hasegawa's eps, kappa and K_T/J^2, Table 1).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from seatrial.common.errors import VesselConfigError
from seatrial.physics import hasegawa as hg
from seatrial.physics.grid import resample, uniform_grid
from seatrial.physics.units import G
from seatrial.vessel import Vessel

__all__ = ["ASPECT_RATIO_ESTIMATE", "CRITERION_COLUMNS", "CriterionConfig", "DEFAULT_CONFIG", "DIAMETER_OVER_DRAUGHT",
           "KAPPA_ESTIMATE", "MIN_RECORD_S", "SCOPES", "TABLE1_CB_EPSILON", "THRUST_OVER_WAKE", "VARIANTS",
           "VesselCoefficients", "WF_COLUMNS", "record_criterion", "vessel_coefficients", "vessel_criterion",
           "weighting_factors"]

_log = logging.getLogger(__name__)

# --- stated estimates for missing inputs (each recorded by name when used) ---
#: Table 1 of Hasegawa (1980): (C_B, eps) of models A, B, C; eps is interpolated in C_B
TABLE1_CB_EPSILON = tuple((m["cb"], m["eps"]) for m in hg.TABLE1.values())
#: kappa of Table 1 model A (the only column of the kappa..1-w rows the OCR leaves unambiguous)
_KAPPA_A = hg.TABLE1["A"]["kappa"]
if _KAPPA_A is None:  # pragma: no cover - a guard on the table: model A's kappa is legible
    raise ImportError("hasegawa.TABLE1: model A needs its kappa (the rudder_kappa estimate)")
KAPPA_ESTIMATE: float = _KAPPA_A
#: rudder aspect ratio Lambda when not given (Table 1 spans 1.40–2.17)
ASPECT_RATIO_ESTIMATE = 1.8
#: propeller diameter as a fraction of the draught (single-screw merchant ships; 5.5 m / 8.59 m ~ 0.64)
DIAMETER_OVER_DRAUGHT = 0.65
#: thrust deduction as a fraction of the wake fraction (t = 0.6 w gives 0.20 for w = 0.335)
THRUST_OVER_WAKE = 0.6

SCOPES = ("record", "vessel_given_autopilot", "vessel_optimal_autopilot")
VARIANTS = ("raw", "wave_filtered", "model_reference", "predicted")
MIN_RECORD_S = 30.0  # shortest segment a J is computed for [s]

WF_COLUMNS = ("vessel_id", "speed_constraint", "lambda1", "lambda2", "lambda3", "R_uu", "R_dd", "R_rr",
              "m_prime", "my_prime", "f_alpha", "wake_fraction", "epsilon", "kappa", "kt_over_j2",
              "c_t_ship", "estimated_inputs", "notes")
CRITERION_COLUMNS = ("criterion_id", "vessel_id", "trial_id", "scope", "record_kind", "speed_constraint",
                     "variant", "segment", "t_start", "t_end", "speed_mps", "J", "J_course",
                     "J_rudder", "J_rate", "lambda1", "lambda2", "lambda3", "K", "T", "kp", "kd",
                     "kw", "disturbance", "wave_filter", "status", "reason", "notes", "kt_source")


@dataclass(frozen=True)
class CriterionConfig:
    """Fleet-wide settings of the criterion stage (a frozen object, no global defaults)."""

    nu_model: float = hg.NU_BASIN  # [m^2/s] model basin
    nu_ship: float = hg.NU_SEA  # [m^2/s] sea
    c_a: float = 0.0  # correlation allowance [-]
    wave_cutoff_hz: float = hg.WAVE_CUTOFF_HZ  # wave filter cut-off [Hz]
    fleet_kp: float = hg.DEFAULT_KP  # fleet-default PD proportional gain [deg/deg]
    fleet_zeta: float = hg.DEFAULT_ZETA  # damping ratio that fixes the fleet-default kd
    disturbance: hg.YawDisturbance = field(default_factory=hg.YawDisturbance)


DEFAULT_CONFIG = CriterionConfig()


@dataclass(frozen=True)
class VesselCoefficients:
    """Everything the weights need for one vessel; ``estimated`` lists the estimated input names."""

    m_prime: float
    my_prime: float
    R_rr: float
    R_uu: float
    R_dd: float
    f_alpha: float
    wake_fraction: float
    epsilon: float
    kappa: float
    kt_over_j2: float
    c_t_ship: float
    estimated: tuple[str, ...]
    notes: tuple[str, ...]


def vessel_coefficients(vessel: Vessel, config: CriterionConfig = DEFAULT_CONFIG) -> VesselCoefficients:
    """Gather or estimate m', -Y'v_dot, R'rr, R'uu, R'dd for ``vessel`` (docs/conventions.md §7).

    Parameters
    ----------
    vessel : Vessel
        Particulars (L, B, d [m], C_B), derivatives, resistance, rudder and propeller data of
        vessel.toml; what is missing is estimated and recorded by name.
    config : CriterionConfig
        Viscosities of basin and sea, correlation allowance (the R_uu scaling).

    Returns
    -------
    coefficients : VesselCoefficients
        The non-dimensional coefficients and what was estimated (fields on the dataclass;
        columns and units in ``sql/schema/050_weighting_factors.sql``).

    Raises
    ------
    VesselConfigError
        ``resistance.model_r_uu`` without ``resistance.model_lpp_m``.
    """
    L, B, d, cb = vessel.lpp_m, vessel.beam_m, vessel.draught_m, vessel.block_coefficient
    est: list[str] = []
    notes: list[str] = []

    def estimated(name: str, value: float, how: str) -> float:
        est.append(name)
        notes.append(f"{name}={value:.4g} ({how})")
        return value

    der = vessel.derivatives
    m_prime = float(hg.nondimensional_mass(L, B, d, cb))
    my = der.m_y if der.m_y is not None else estimated(
        "m_y", float(hg.clarke_added_mass(L, B, d, cb)), "Clarke's formula")
    if der.x_vr is None:
        estimated("x_vr", (cb - 1.0) * my, "(X'vr - Y'vdot)/(-Y'vdot) = C_B, Hasegawa 3.2")
    x_vv = der.x_vv if der.x_vv is not None else estimated("x_vv", 0.0, "taken as 0, Hasegawa 3.4")
    x_rr = der.x_rr if der.x_rr is not None else estimated("x_rr", 0.0, "taken as 0, Hasegawa 3.4")
    r_rr = float(hg.resistance_rr(m_prime, my, der.x_vr, x_vv, x_rr, block_coefficient=cb))

    res = vessel.resistance
    if res.wetted_surface_m2 is not None:
        S = res.wetted_surface_m2
    else:
        S = estimated("wetted_surface_m2", float(hg.mumford_wetted_surface(L, B, d, cb)), "Mumford")
    froude = vessel.speed_mps / math.sqrt(G * L)
    re_ship = vessel.speed_mps * L / config.nu_ship
    if res.ct_full_scale is not None:
        c_t = res.ct_full_scale
        notes.append("R_uu from full-scale C_T")
    elif res.model_r_uu is not None:
        if res.model_lpp_m is None:
            raise VesselConfigError("is needed with resistance.model_r_uu (model length for scaling)",
                                    key="resistance.model_lpp_m")
        sc = hg.scale_r_uu(res.model_r_uu, res.model_lpp_m, L, froude, S / L ** 2,
                           config.nu_model, config.nu_ship, config.c_a)
        c_t = sc.c_t_ship
        notes.append(f"R_uu scaled from a {res.model_lpp_m:g} m model at Fn={froude:.3f} (ITTC-1957, 2-D, "
                     f"nu_m={config.nu_model:g}, nu_s={config.nu_ship:g}, C_A={config.c_a:g}; "
                     f"C_T,m/C_F,m={sc.c_t_model / sc.c_f_model:.3f})")
    else:
        k = float(hg.watanabe_form_factor(L, B, d, cb))
        c_t = estimated("c_t_ship", (1.0 + k) * float(hg.ittc57_cf(re_ship)) + config.c_a,
                        f"(1+k) C_F, Watanabe k={k:.3f}, wave resistance neglected")
    r_uu = float(hg.r_uu_from_ct(c_t, S, L))

    w = vessel.wake_fraction if vessel.wake_fraction is not None else estimated(
        "wake_fraction", 0.5 * cb - 0.05, "Harvald single screw 0.5 C_B - 0.05")
    lam = vessel.rudder_aspect_ratio if vessel.rudder_aspect_ratio is not None else estimated(
        "rudder_aspect_ratio", ASPECT_RATIO_ESTIMATE, "typical, Table 1 spans 1.40-2.17")
    f_alpha = float(hg.fujii_f_alpha(lam))
    eps = vessel.rudder_epsilon
    if eps is None:
        cbs, epss = zip(*TABLE1_CB_EPSILON)
        eps = estimated("rudder_epsilon", float(np.interp(cb, cbs, epss)),
                        "Hasegawa Table 1 eps interpolated in C_B")
    kappa = vessel.rudder_kappa
    if kappa is None:
        kappa = estimated("rudder_kappa", KAPPA_ESTIMATE, "Hasegawa Table 1 model A")
    kt_j2 = vessel.propeller_kt_over_j2
    if kt_j2 is None:
        D = vessel.propeller_diameter_m if vessel.propeller_diameter_m is not None else estimated(
            "propeller_diameter_m", DIAMETER_OVER_DRAUGHT * d, f"{DIAMETER_OVER_DRAUGHT} d")
        t = vessel.thrust_deduction if vessel.thrust_deduction is not None else estimated(
            "thrust_deduction", THRUST_OVER_WAKE * w, f"{THRUST_OVER_WAKE} w")
        kt_j2 = estimated("propeller_kt_over_j2", float(hg.propeller_loading(r_uu, L, D, w, t)),
                          "thrust = R0/(1-t)")
    r_dd = float(hg.resistance_dd(vessel.rudder_area_m2, L, w, eps, kappa, kt_j2, f_alpha))
    return VesselCoefficients(m_prime=m_prime, my_prime=float(my), R_rr=r_rr, R_uu=r_uu, R_dd=r_dd,
                              f_alpha=f_alpha, wake_fraction=float(w), epsilon=float(eps),
                              kappa=float(kappa), kt_over_j2=float(kt_j2), c_t_ship=float(c_t),
                              estimated=tuple(est), notes=tuple(notes))


def _weights(vessel: Vessel, config: CriterionConfig):
    co = vessel_coefficients(vessel, config)
    return co, {c: hg.weighting_factors(co.R_uu, co.R_dd, co.R_rr, c) for c in hg.CONSTRAINTS}


def weighting_factors(vessel: Vessel, config: CriterionConfig = DEFAULT_CONFIG) -> list[dict]:
    """``weighting_factors`` rows: one per constraint (``constant_speed``, ``on_schedule``).

    Parameters
    ----------
    vessel : Vessel
        The vessel (:func:`vessel_coefficients`).
    config : CriterionConfig
        Fleet-wide settings of the criterion stage.

    Returns
    -------
    rows : list of dict
        Keyed by ``WF_COLUMNS``; columns and units in ``sql/schema/050_weighting_factors.sql``
        (docs/schema.md).
    """
    co, ws = _weights(vessel, config)
    rows = []
    for c, w in ws.items():
        rows.append({
            "vessel_id": vessel.id, "speed_constraint": c, "lambda1": w.lambda1, "lambda2": w.lambda2,
            "lambda3": w.lambda3, "R_uu": co.R_uu, "R_dd": co.R_dd, "R_rr": co.R_rr,
            "m_prime": co.m_prime, "my_prime": co.my_prime, "f_alpha": co.f_alpha,
            "wake_fraction": co.wake_fraction, "epsilon": co.epsilon, "kappa": co.kappa,
            "kt_over_j2": co.kt_over_j2, "c_t_ship": co.c_t_ship,
            "estimated_inputs": ",".join(co.estimated), "notes": "; ".join(co.notes),
        })
    return rows


# ---------------------------------------------------------------------------
# J per record
# ---------------------------------------------------------------------------

def _blank_row(**kw) -> dict:
    row = dict.fromkeys(CRITERION_COLUMNS)
    row.update(kw)
    return row


def _uniform(frame, t0: float, t1: float):
    """The record between t0 and t1 [s] on the uniform grid of its median interval
    (seatrial.physics.grid), or None when it is shorter than 10 samples or MIN_RECORD_S."""
    t = frame["t"].to_numpy(dtype=float)
    sel = (t >= t0) & (t <= t1)
    ts = t[sel]
    if ts.size < 10 or ts[-1] - ts[0] < MIN_RECORD_S:
        return None
    dt = float(np.median(np.diff(ts)))
    grid = uniform_grid(ts[0], ts[-1], dt)
    out = {"t": grid, "dt": dt}
    for col in ("heading_deg", "rudder_deg", "yaw_rate_deg_s", "speed_mps"):
        if col in frame:
            out[col] = resample(grid, ts, frame[col].to_numpy(dtype=float)[sel])
        else:
            out[col] = np.full(grid.size, np.nan)
    return out


def _record_terms(psi, dlt, rp, w, r_deg_s):
    """J's terms, or (None, reason) when J or a term is not finite (never stored as 'ok').

    A single absurd sample (a 1e308 cell in the rate of turn) makes the mean square
    overflow; the reason names the term and the largest magnitude of its input."""
    inputs = (("course", psi, "course deviation", "rad"), ("rudder", dlt, "rudder", "rad"),
              ("rate", rp, "r' = r L/U", "-"))
    terms = None
    if all(np.all(np.isfinite(x)) for _, x, _, _ in inputs):
        with np.errstate(over="ignore", invalid="ignore"):
            terms = hg.criterion(psi, dlt, rp, w.lambda1, w.lambda2, w.lambda3)
        if all(math.isfinite(v) for v in (terms.J, terms.J_course, terms.J_rudder, terms.J_rate)):
            return terms, None
    bad = []
    for name, x, label, unit in inputs:
        with np.errstate(over="ignore", invalid="ignore"):
            sq = float(np.mean(np.square(x)))
        if not math.isfinite(sq):
            big = float(np.nanmax(np.abs(x))) if np.any(~np.isnan(x)) else math.nan
            bad.append(f"{name} term ({label}, max |value| {big:.3g} {unit})")
    extra = ""
    if np.any(np.isfinite(r_deg_s)):
        extra = f"; max |yaw rate| in the segment {float(np.nanmax(np.abs(r_deg_s))):.3g} deg/s"
    return None, ("implausible: J is not finite: " + (", ".join(bad) or "overflow in the sum")
                  + extra + " (an out-of-range sample)")


def record_criterion(frame, detection, vessel: Vessel, trial_id: str | None = None,
                     config: CriterionConfig = DEFAULT_CONFIG, course_rows=None) -> list[dict]:
    """``criterion`` rows (scope ``record``) for one trial.

    Course-keeping records: one J per segment of ``detection.segments`` (the
    whole record when there are none); zigzag records: the whole record,
    ``record_kind = 'zigzag'``. Course deviation from the segment's mean
    heading; rudder as logged; r' = r L / U. U of a zigzag record is the trial's one
    speed, its approach speed (``detection.approach_speed_mps``, the speed of its K', T';
    docs/conventions.md §5); of a course-keeping segment (or a detection without an
    approach speed) the segment's mean ``speed_mps`` (Hasegawa §2.5 allows the mean
    speed), else the approach speed, else the vessel.toml speed. Both constraints; variants
    ``raw`` and ``wave_filtered`` (r through
    :func:`~seatrial.physics.hasegawa.wave_filter_yaw_rate`). A segment too
    short or without a signal gives a row with status != 'ok' and a reason; a J
    that is not finite (one absurd sample, e.g. a 1e308 rate-of-turn cell, makes the
    mean square overflow) gives status 'implausible' with the term named, never 'ok'.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical frame: ``t`` [s], ``heading_deg`` [deg], ``rudder_deg`` [deg],
        ``yaw_rate_deg_s`` [deg/s], ``speed_mps`` [m/s], ``timestamp``.
    detection : Detection
        The record's detection: ``kind``, ``segments`` ((t0, t1) [s]),
        ``approach_speed_mps`` [m/s].
    vessel : Vessel
        L (``lpp_m`` [m]), the vessel.toml speed and the weights' inputs.
    trial_id : str or None
        For ``criterion_id``; defaults to ``frame.attrs['trial_id']``, else the key uses
        the record's first timestamp (deterministic); the caller adds ``trial_id``.
    config : CriterionConfig
        Fleet-wide settings (wave filter cut-off, the weights' viscosities).
    course_rows : list of dict or None
        The record's ``course_keeping_estimates`` rows (seatrial.course). Each
        informative stretch adds the variant ``model_reference`` (Hasegawa §4.1's alternative to
        the wave filter): over the stretch, r in r' is the yaw rate of the ship's own Nomoto model
        (that stretch's K, T, delta_r) driven by the measured rudder, i.e. the steering yaw without
        the wave-frequency yaw; ``segment`` is the stretch index, ``K``, ``T`` the indices used and
        ``kt_source`` says whose they are. A stretch that is not informative gives that variant
        status 'skipped' with the reason (no J from indices the data do not determine).

    Returns
    -------
    rows : list of dict
        Keyed by ``CRITERION_COLUMNS``; columns and units in ``sql/schema/051_criterion.sql``
        (docs/schema.md).

    Raises
    ------
    ValueError
        No ``trial_id``, no ``frame.attrs['trial_id']`` and no timestamp to build
        ``criterion_id`` from.
    """
    trial_id = trial_id if trial_id is not None else frame.attrs.get("trial_id")
    if trial_id:
        key = str(trial_id)
    elif "timestamp" in frame and len(frame):
        key = "start=" + str(frame["timestamp"].iloc[0])  # deterministic fallback, unique per vessel
    else:
        raise ValueError("Parameter `trial_id`: needed to build criterion_id "
                         "(pass it, set frame.attrs['trial_id'] or give the frame a timestamp)")
    kind = detection.kind
    if kind not in ("zigzag", "course_keeping"):
        return []
    t = frame["t"].to_numpy(dtype=float)
    if kind == "course_keeping" and detection.segments:
        segments = [(float(a), float(b)) for a, b in detection.segments]
    else:
        segments = [(float(t[0]), float(t[-1]))]
    _, ws = _weights(vessel, config)
    filt = f"zero-phase Butterworth low-pass order {hg.WAVE_FILTER_ORDER}, cut-off {config.wave_cutoff_hz:g} Hz"
    rows = []
    for i, (t0, t1) in enumerate(segments):
        u = _uniform(frame, t0, t1)
        variants: dict[str, tuple[np.ndarray | None, str | None]] = {}
        speed = None
        if u is None:
            reason: str | None = f"segment shorter than {MIN_RECORD_S:g} s or 10 samples"
            variants = {"raw": (None, reason), "wave_filtered": (None, reason)}
        elif not (np.all(np.isfinite(u["heading_deg"])) and np.all(np.isfinite(u["rudder_deg"]))
                  and np.all(np.isfinite(u["yaw_rate_deg_s"]))):
            reason = "heading, rudder or yaw rate missing in the segment"
            variants = {"raw": (None, reason), "wave_filtered": (None, reason)}
        else:
            u0 = getattr(detection, "approach_speed_mps", None)
            u0 = float(u0) if u0 is not None and math.isfinite(u0) and u0 > 0 else None
            if kind == "zigzag" and u0 is not None:
                speed = u0
            else:
                spd = float(np.nanmean(u["speed_mps"])) if np.any(np.isfinite(u["speed_mps"])) else math.nan
                speed = spd if math.isfinite(spd) and spd > 0.5 else (u0 or vessel.speed_mps)
            r = u["yaw_rate_deg_s"]
            variants["raw"] = (r, None)
            try:
                with np.errstate(over="ignore", invalid="ignore"):
                    variants["wave_filtered"] = (hg.wave_filter_yaw_rate(r, u["dt"], config.wave_cutoff_hz), None)
            except ValueError:
                variants["wave_filtered"] = (None, f"wave filter not applicable: cut-off {config.wave_cutoff_hz:g} Hz "
                                                   f"at {1.0 / u['dt']:.3g} Hz sampling over {t1 - t0:.0f} s")
        for variant, (r, reason) in variants.items():
            for c, w in ws.items():
                row = _blank_row(
                    criterion_id=f"{vessel.id}/{key}/record/{c}/{variant}/{i}",
                    vessel_id=vessel.id, trial_id=trial_id, scope="record", record_kind=kind,
                    speed_constraint=c, variant=variant, segment=i, t_start=t0, t_end=t1,
                    speed_mps=speed, lambda1=w.lambda1, lambda2=w.lambda2, lambda3=w.lambda3,
                    wave_filter=filt if variant == "wave_filtered" else None)
                if r is None:
                    row.update(status="skipped", reason=reason)
                else:
                    with np.errstate(over="ignore", invalid="ignore"):
                        psi = np.deg2rad(u["heading_deg"] - np.mean(u["heading_deg"]))
                        rp = np.deg2rad(r) * vessel.lpp_m / speed
                    terms, why = _record_terms(psi, np.deg2rad(u["rudder_deg"]), rp, w, r)
                    if why:
                        row.update(status="implausible", reason=why)
                    else:
                        row.update(J=terms.J, J_course=terms.J_course, J_rudder=terms.J_rudder,
                                   J_rate=terms.J_rate, status="ok",
                                   notes="course deviation from the segment's mean heading; rudder as logged")
                rows.append(row)
    if kind == "course_keeping":
        rows += _model_reference_rows(frame, vessel, key, trial_id, course_rows or [], ws)
    return rows


def _model_reference_rows(frame, vessel: Vessel, key: str, trial_id, course_rows, ws) -> list[dict]:
    """The ``model_reference`` rows of a course-keeping record (record_criterion docstring)."""
    from seatrial.physics.nomoto import simulate_heading

    rows = []
    for cr in course_rows:
        i = int(cr.get("stretch") or 0)
        t0, t1 = float(cr["t_start"]), float(cr["t_end"])
        u = _uniform(frame, t0, t1)
        informative = cr.get("verdict") == "informative" and cr.get("K") is not None
        src = f"course_keeping {trial_id}/{i}" if informative else None
        for c, w in ws.items():
            row = _blank_row(
                criterion_id=f"{vessel.id}/{key}/record/{c}/model_reference/{i}", vessel_id=vessel.id,
                trial_id=trial_id, scope="record", record_kind="course_keeping", speed_constraint=c,
                variant="model_reference", segment=i, t_start=t0, t_end=t1, speed_mps=cr.get("speed_mps"),
                lambda1=w.lambda1, lambda2=w.lambda2, lambda3=w.lambda3, kt_source=src,
                wave_filter="Nomoto model of the stretch driven by the measured rudder (model reference)")
            if not informative:
                row.update(status="skipped", reason="no informative course-keeping K, T for this stretch ("
                                                   + str(cr.get("reason") or "not informative") + ")")
            elif u is None or not np.all(np.isfinite(u["rudder_deg"])) or not np.all(np.isfinite(u["heading_deg"])):
                row.update(status="skipped", reason="heading or rudder missing in the stretch")
            else:
                K, T, dr = float(cr["K"]), float(cr["T"]), float(cr.get("delta_r") or 0.0)
                speed = float(cr["speed_mps"])
                r0 = float(np.nanmean(u["yaw_rate_deg_s"][: max(1, int(10.0 / u["dt"]))]))
                _, r_model = simulate_heading(u["t"], u["rudder_deg"], K, T, dr,
                                              r0_deg_s=r0 if math.isfinite(r0) else 0.0)
                psi = np.deg2rad(u["heading_deg"] - np.mean(u["heading_deg"]))
                rp = np.deg2rad(r_model) * vessel.lpp_m / speed
                terms, why = _record_terms(psi, np.deg2rad(u["rudder_deg"]), rp, w, r_model)
                if why:
                    row.update(status="implausible", reason=why)
                else:
                    row.update(J=terms.J, J_course=terms.J_course, J_rudder=terms.J_rudder, J_rate=terms.J_rate,
                               K=K, T=T, status="ok",
                               notes=f"r from the Nomoto model K = {K:.4g} 1/s, T = {T:.4g} s, "
                                     f"delta_r = {dr:.3g} deg of this stretch ({cr.get('model') or 'nomoto'} fit)")
            rows.append(row)
    return rows


# ---------------------------------------------------------------------------
# Predicted J per vessel
# ---------------------------------------------------------------------------

def _median_kt(kt_rows) -> tuple[float, float, int, float]:
    """Median K [1/s], T [s] of the ``output_error`` rows with status 'ok', their number, and
    the median of those rows' speed U [m/s] (``speed_mps``: each trial's approach speed; NaN
    when none is stored)."""
    Ks, Ts, Us = [], [], []
    for row in kt_rows:
        if row.get("method") != "output_error" or row.get("status") != "ok":
            continue
        K, T = row.get("K"), row.get("T")
        if K is None or T is None or not (math.isfinite(K) and math.isfinite(T)) or K <= 0 or T <= 0:
            continue
        Ks.append(float(K))
        Ts.append(float(T))
        u = row.get("speed_mps")
        if u is not None and math.isfinite(u) and u > 0:
            Us.append(float(u))
    if not Ks:
        return math.nan, math.nan, 0, math.nan
    return float(np.median(Ks)), float(np.median(Ts)), len(Ks), float(np.median(Us)) if Us else math.nan


def vessel_criterion(vessel: Vessel, kt_rows, disturbance: hg.YawDisturbance | None = None,
                     config: CriterionConfig = DEFAULT_CONFIG) -> list[dict]:
    """``criterion`` rows of scope ``vessel_given_autopilot`` and ``vessel_optimal_autopilot``.

    K [1/s], T [s]: median over the vessel's ``output_error`` rows with status
    'ok'; U [m/s]: the median of those rows' ``speed_mps`` (the trials' approach speeds,
    the speed K and T hold at; docs/conventions.md §5), the vessel.toml speed when none.
    Given autopilot: vessel.toml ``[autopilot]`` kp, kd; a missing kd follows
    the damping rule of :func:`~seatrial.physics.hasegawa.default_pd_gains`
    and a missing kp the fleet default. Optimal: LQR with J's weights
    (gains kp, kd and disturbance feed-forward kw). Both constraints.
    Without usable K, T the rows carry status 'no_kt' and the reason.

    Parameters
    ----------
    vessel : Vessel
        The vessel: L (``lpp_m`` [m]), speed, ``[autopilot]`` gains, the weights' inputs.
    kt_rows : iterable of dict
        The vessel's ``kt_estimates`` rows (``method``, ``status``, ``K`` [1/s], ``T`` [s],
        ``speed_mps`` [m/s]).
    disturbance : seatrial.physics.hasegawa.YawDisturbance or None
        The yaw disturbance of the prediction; None: ``config.disturbance``.
    config : CriterionConfig
        Fleet-wide settings (fleet-default kp and damping ratio, disturbance).

    Returns
    -------
    rows : list of dict
        Keyed by ``CRITERION_COLUMNS``, one per scope and constraint; columns and units in
        ``sql/schema/051_criterion.sql`` (docs/schema.md).
    """
    dist = disturbance if disturbance is not None else config.disturbance
    _, ws = _weights(vessel, config)
    K, T, n, U_kt = _median_kt(kt_rows)
    # the speed K and T were identified at (median of the trials' approach speeds), else vessel.toml's
    U, L = (U_kt if math.isfinite(U_kt) else vessel.speed_mps), vessel.lpp_m
    rows = []
    for scope in ("vessel_given_autopilot", "vessel_optimal_autopilot"):
        for c, w in ws.items():
            row = _blank_row(criterion_id=f"{vessel.id}/{scope}/{c}", vessel_id=vessel.id, trial_id=None,
                             scope=scope, record_kind=None, speed_constraint=c, variant="predicted",
                             segment=0, speed_mps=U, lambda1=w.lambda1, lambda2=w.lambda2,
                             lambda3=w.lambda3, disturbance=dist.describe())
            if n == 0:
                row.update(status="no_kt", reason="no output_error K, T with status 'ok' for this vessel")
                rows.append(row)
                continue
            row.update(K=K, T=T)
            try:
                if scope == "vessel_given_autopilot":
                    ap = vessel.autopilot
                    kp = ap.kp if ap.kp is not None else config.fleet_kp
                    if ap.kd is not None:
                        kd = ap.kd
                    else:
                        kd = hg.default_pd_gains(K, T, kp, config.fleet_zeta)[1]
                    src = ("vessel.toml" if ap.kp is not None and ap.kd is not None else
                           f"fleet default (kp={config.fleet_kp:g}, kd for zeta={config.fleet_zeta:g})"
                           if ap.kp is None and ap.kd is None else
                           "vessel.toml with the fleet default for the missing gain")
                    p = hg.predicted_criterion_pd(K, T, kp, kd, w, L, U, dist)
                    note = f"PD autopilot from {src}"
                else:
                    p = hg.lqr_autopilot(K, T, w, L, U, dist)
                    pd_only = hg.predicted_criterion_pd(K, T, p.kp, p.kd, w, L, U, dist)
                    note = (f"LQR with J's weights (kw feeds forward the disturbance estimate); "
                            f"the same kp, kd without feed-forward give J={pd_only.J:.4g}")
            except ValueError as exc:
                _log.warning("vessel_criterion %s %s/%s: %s: %s", vessel.id, scope, c, type(exc).__name__, exc)
                row.update(status="failed",
                           reason=f"failed: no stationary J for K = {K:.4g} 1/s, T = {T:.4g} s with this "
                                  f"autopilot (closed loop unstable or invalid input; detail in the log)")
                rows.append(row)
                continue
            if not all(math.isfinite(v) for v in (p.J, p.J_course, p.J_rudder, p.J_rate)):
                row.update(status="implausible",
                           reason=f"implausible: predicted J is not finite (J = {p.J}) for K = {K:.4g} 1/s, "
                                  f"T = {T:.4g} s")
                rows.append(row)
                continue
            row.update(J=p.J, J_course=p.J_course, J_rudder=p.J_rudder, J_rate=p.J_rate, kp=p.kp,
                       kd=p.kd, kw=p.kw, status="ok",
                       notes=f"{note}; K, T median of {n} output_error trial(s)",
                       kt_source=f"output_error median of {n} zigzag trial(s)")
            rows.append(row)
    return rows
