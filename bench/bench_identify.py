"""Benchmark: detect + all three identifications on a 15-minute 10 Hz zigzag, and
output_error against the common user approach (scipy solve_ivp + least_squares with
finite-difference Jacobian, same data, same parameters).

Run: ``.venv/bin/python -m bench.bench_identify`` (or ``main()``).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from seatrial.detect import detect_trial
from seatrial.identify import identify_trial
from seatrial.physics.zigzag import LinearNomoto, simulate_zigzag
from seatrial.vessel import TrialMeta, Vessel

TRUTH = dict(K=0.06, T=40.0, delta_r=0.8)


def make_frame(seed=1):
    """A 10/10 zigzag padded to 15 min at 10 Hz: noise 0.1 deg, 0.1 deg quantisation,
    helmsman delays 0.5-3 s."""
    rng = np.random.default_rng(seed)
    zs = simulate_zigzag(LinearNomoto(TRUTH["K"], TRUTH["T"], TRUTH["delta_r"]), 10.0, 10.0,
                         n_executes=8, approach_s=60.0, helmsman_delay_s=rng.uniform(0.5, 3.0, 7), dt_out=0.1)
    n = 9000
    if zs.t.size < n:  # continue the last rudder to 15 min (simulated exactly)
        from seatrial.physics.nomoto import simulate_heading
        t_ext = zs.t[-1] + 0.1 * np.arange(n - zs.t.size + 1)
        psi_e, r_e = simulate_heading(t_ext, np.full(t_ext.size, zs.rudder_deg[-1]), TRUTH["K"], TRUTH["T"],
                                      TRUTH["delta_r"], zs.yaw_rate_deg_s[-1], zs.heading_deg[-1])
        t = np.concatenate([zs.t, t_ext[1:]]); psi = np.concatenate([zs.heading_deg, psi_e[1:]])
        d = np.concatenate([zs.rudder_deg, np.full(t_ext.size - 1, zs.rudder_deg[-1])])
    else:
        t, psi, d = zs.t[:n], zs.heading_deg[:n], zs.rudder_deg[:n]
    psi = np.round((psi + 0.1 * rng.standard_normal(psi.size)) / 0.1) * 0.1
    d = np.round(d / 0.1) * 0.1
    return pd.DataFrame({"t": t, "heading_deg": psi, "rudder_deg": d})


def user_fit(frame, p0):
    """The common approach: solve_ivp (RK45, rudder by np.interp) inside least_squares,
    finite-difference Jacobian; parameters K, T, delta_r, r0 (psi0 = first sample)."""
    t = frame.t.to_numpy(); psi = frame.heading_deg.to_numpy(); d = frame.rudder_deg.to_numpy()

    def resid(p):
        K, T, dr, r0 = p

        def rhs(tt, s):
            return [s[1], (K * (np.interp(tt, t, d) - dr) - s[1]) / T]

        sol = solve_ivp(rhs, (t[0], t[-1]), [psi[0], r0], t_eval=t, rtol=1e-6, atol=1e-8)
        if not sol.success or sol.y.shape[1] != t.size:
            return np.full(t.size, 1e3)
        return sol.y[0] - psi

    res = least_squares(resid, p0, x_scale="jac", max_nfev=200)
    return res.x, res.nfev


def main(repeat: int | None = None, quick: bool = False) -> list[dict]:
    """Print the timings and accuracies and return them as bench.results figures (quick: best of 3)."""
    repeat = repeat or (3 if quick else 20)
    vessel = Vessel(id="b", name="b", hull_form="cargo", lpp_m=150.0, beam_m=21.0, draught_m=8.5,
                    block_coefficient=0.7, speed_kn=15.0, rudder_area_m2=25.0)
    frame = make_frame()
    det = detect_trial(frame, vessel, TrialMeta())
    rows = identify_trial(frame, det, vessel)
    times = {"detect": [], "identify": [], "total": []}
    for _ in range(repeat):
        t0 = time.perf_counter(); det = detect_trial(frame, vessel, TrialMeta())
        t1 = time.perf_counter(); rows = identify_trial(frame, det, vessel)
        t2 = time.perf_counter()
        times["detect"].append(t1 - t0); times["identify"].append(t2 - t1); times["total"].append(t2 - t0)
    best = {k: 1e3 * min(v) for k, v in times.items()}
    by = {r["method"]: r for r in rows}
    # per stage, in the order identify_trial runs them (quick -> output_error -> exact_match)
    from seatrial import identify as ident
    ch = det.characteristics
    sc = ident.trial_scales(vessel, det)  # the L, U, lambda the methods nondimensionalise with
    stage = {"journee_quick": [], "output_error": [], "exact_match": []}
    for _ in range(repeat):
        a = time.perf_counter(); rq, q = ident._quick(ch, sc)
        b = time.perf_counter(); ro = ident._output_error(frame, det, sc, rq["T"])
        c = time.perf_counter(); ident._match(ch, q, sc, det.periods, (ro["K"], ro["T"], ro["delta_r"]))
        e = time.perf_counter()
        stage["journee_quick"].append(b - a); stage["output_error"].append(c - b); stage["exact_match"].append(e - c)
    best_stage = {k: 1e3 * min(v) for k, v in stage.items()}
    # output_error alone without a start (profile search over T first), for the ratio
    from seatrial.identify import output_error_fit
    ts = []
    for _ in range(repeat):
        a = time.perf_counter()
        oe = output_error_fit(frame.t.to_numpy(), frame.rudder_deg.to_numpy(), frame.heading_deg.to_numpy())
        ts.append(time.perf_counter() - a)
    t_oe = min(ts)
    p0 = [by["journee_quick"]["K"] or 0.05, by["journee_quick"]["T"] or 30.0, 0.0, 0.0]
    a = time.perf_counter()
    (Ku, Tu, dru, _), nfev = user_fit(frame, p0)
    t_user = time.perf_counter() - a
    out = {
        "n_samples": len(frame), "ms_detect": best["detect"], "ms_identify": best["identify"],
        "ms_total": best["total"], **{f"ms_{k}": v for k, v in best_stage.items()},
        "ms_output_error_no_start": 1e3 * t_oe, "s_user_solve_ivp": t_user,
        "ratio_user_over_ours": t_user / t_oe, "user_nfev": nfev,
        "err_ours_K_pct": 100 * (oe["K"] / TRUTH["K"] - 1), "err_ours_T_pct": 100 * (oe["T"] / TRUTH["T"] - 1),
        "err_ours_dr_deg": oe["delta_r"] - TRUTH["delta_r"],
        "err_user_K_pct": 100 * (Ku / TRUTH["K"] - 1), "err_user_T_pct": 100 * (Tu / TRUTH["T"] - 1),
        "err_user_dr_deg": dru - TRUTH["delta_r"],
    }
    for m, r in by.items():
        out[f"{m}_K_err_pct"] = 100 * (r["K"] / TRUTH["K"] - 1) if r["K"] else None
        out[f"{m}_T_err_pct"] = 100 * (r["T"] / TRUTH["T"] - 1) if r["T"] else None
    print(f"15-min 10 Hz trial ({len(frame)} samples), best of {repeat}, one core:")
    print(f"  detect {best['detect']:.1f} ms + identify (3 methods) {best['identify']:.1f} ms = {best['total']:.1f} ms"
          f"  (target <= 20 ms)")
    print("  per stage: " + ", ".join(f"{k} {v:.1f} ms" for k, v in best_stage.items()))
    print(f"  output_error alone (no start: profile search) {1e3 * t_oe:.1f} ms; solve_ivp + least_squares {t_user:.2f} s "
          f"({nfev} evaluations): ratio {t_user / t_oe:.0f}x")
    print(f"  errors vs truth  ours: K {out['err_ours_K_pct']:+.3f} %  T {out['err_ours_T_pct']:+.3f} %  "
          f"dr {out['err_ours_dr_deg']:+.4f} deg")
    print(f"                   user: K {out['err_user_K_pct']:+.3f} %  T {out['err_user_T_pct']:+.3f} %  "
          f"dr {out['err_user_dr_deg']:+.4f} deg")
    for m in ("journee_quick", "exact_match", "output_error"):
        print(f"  {m:14s} K {out[f'{m}_K_err_pct']} %  T {out[f'{m}_T_err_pct']} %")
    return _figures(out, repeat)


def _figures(out: dict, repeat: int) -> list[dict]:
    from bench.results import figure, ratio

    figs = []
    for k, v in out.items():
        if k == "ratio_user_over_ours":
            figs.append(ratio("identify.user_solve_ivp_over_output_error", out["s_user_solve_ivp"],
                              out["ms_output_error_no_start"] / 1e3, "identify.output_error_no_start", "s",
                              clock="wall"))
            continue
        unit = ("ms" if k.startswith("ms_") else "s" if k.startswith("s_") else "%" if k.endswith("_pct")
                else "deg" if k.endswith("_deg") else "count")
        extra = {"clock": "wall", "best_of": repeat} if unit in ("ms", "s") else {"truth": TRUTH}
        figs.append(figure(f"identify.{k}", v, unit, **extra))
    return figs


if __name__ == "__main__":
    main()
