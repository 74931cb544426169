"""Model-gap workflow per vessel (DESIGN.md §6, issue #6).

1. Fit the base model, first-order Nomoto ``T r' + r = K delta`` (K, T shared by
   all the vessel's zigzag trials; per trial an initial yaw rate r0 and a heading
   offset), by output error: simulate with the measured rudder (exact FOH,
   pipeline.physics.nomoto) and minimise the heading error over all trials at once.
2. Measure the gap: heading RMS error, overshoot-angle errors and period errors,
   localised per half-cycle, per side (port/starboard first) and per amplitude.
3. Selection loop over the effects of :mod:`pipeline.physics.effects`: fit each
   candidate added to the current model (vessel-level parameters on all trials
   together, per-trial linear parameters projected out), keep the one with the
   lowest BIC if it is significant, refit, repeat until nothing significant is left.

Significance (false-positive control). Output-error residuals are autocorrelated
and even the true model leaves a random walk (the rudder-indicator noise
integrated through K), so a plain BIC names effects that are not there. Per step,
a local-level noise model (random walk + white, ratio from the variogram of the
current residual) whitens every candidate's residual (steady-state Kalman
innovations), and on those::

    dBIC = n_eff ln(RSS_new / RSS_old) + (k_new - k_old) ln(n_eff)

with n_eff from the innovations' lag-1 autocorrelation. An effect is accepted
when dBIC < ``BIC_THRESHOLD`` (-10, "very strong" on the Kass-Raftery scale), it
removes at least ``MIN_RSS_REDUCTION`` (5 %) of the whitened RSS, and its
predicted residual signature is seen (vessel-level effects must improve at least
half of the trials; wave-induced yaw must sit at a period well below the zigzag
half-cycle; speed loss needs a measured speed that varies). Accepted candidates
are ranked on one common n_eff; within ``TIE_BIC`` the one with fewer parameters
wins. Standard errors come from the Jacobian, inflated by sqrt(n / n_eff).

Cost (it runs nightly over the fleet): one 1 s fit grid with cell-mean rudder;
the Norrbin / speed-loss cores (an exponential integrator, a Python loop over
cells) searched on a coarse grid and scored on the common one; at most
``MAX_FIT_TRIALS`` zigzags fitted per vessel, the others evaluated with the final
model. docs/model_gaps.md has the measured thresholds, false-positive rate and times.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from pipeline.errors import IdentificationError
from pipeline.physics import effects as fx
from pipeline.physics.nomoto import simulate_heading

BIC_THRESHOLD = -10.0
MIN_RSS_REDUCTION = 0.05  # below this a "significant" step is fitting quantisation structure (measured)
MAX_STEPS = 4
MAX_SUBSTEPS = 16  # integrator sub-steps per fit cell (bounds the cost of a very stiff cubic)
TIE_BIC = 10.0  # dBIC difference below which two candidates are indistinguishable
FIT_DT_S = 1.0  # fit grid [s]: heading dynamics with T >= 10 s need no more; gaps are validated at the logged rate
COARSE_MAX_S = 4.0  # largest cell [s] of the coarse grid the integrator cores (Norrbin, speed loss) are fitted on (at most T/15)
POLISH_NFEV = 3  # evaluations on the common grid after a coarse-grid fit
MAX_FIT_TRIALS = 8  # zigzags a vessel's model is fitted on; the others are evaluated with it (cost)


@dataclass(frozen=True)
class GapReport:
    """Result of :func:`vessel_gaps`.

    rows: ``model_gaps`` rows; narrative: text for a naval architect;
    simulations: trial_id -> {"base", "extended"} heading [deg] on the frame's
    instants (for the traces); effects: the effects named, in order;
    steps: per step the model, parameters and gaps (for reporting).
    """

    rows: list[dict]
    narrative: str
    simulations: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    effects: tuple[str, ...] = ()
    steps: list[dict] = field(default_factory=list)


# ----------------------------------------------------------------------------- data


@dataclass
class _Trial:
    trial_id: str
    t: np.ndarray  # fit grid [s] from 0, step h (common to the vessel)
    heading: np.ndarray  # [deg] at the grid nodes (interpolated)
    ubar: np.ndarray  # rudder mean over each grid cell [deg] (n - 1)
    t_raw: np.ndarray  # valid logged instants [s] on the same origin
    rudder_raw: np.ndarray  # [deg]
    heading_raw: np.ndarray  # [deg]
    speed_cells: np.ndarray | None  # smoothed speed per cell / speed at the start [-]
    speed_varies: bool  # the measured speed changes by more than its noise
    t_frame: np.ndarray  # all frame instants on the same origin [s]
    amp_deg: float
    trigger_deg: float
    first_side: int
    r0_guess: float
    psi0: float
    hc_start: np.ndarray  # index into t_raw of each half-cycle start (rudder reversal)
    hc_side: np.ndarray  # +1 starboard / -1 port rudder in that half-cycle

    @property
    def n(self) -> int:
        return self.t.size


def _half_cycles(rudder: np.ndarray, amp: float) -> tuple[np.ndarray, np.ndarray]:
    """Half-cycle starts (where the rudder starts moving to the new side) and sides."""
    side = np.zeros(rudder.size, dtype=int)
    side[rudder > 0.5 * amp] = 1
    side[rudder < -0.5 * amp] = -1
    idx = np.where(side != 0, np.arange(side.size), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = side[idx]  # last non-zero side carried forward (0 before the first)
    change = np.nonzero((filled[1:] != filled[:-1]) & (filled[1:] != 0))[0] + 1
    starts = []
    for k in change:
        j = k
        while j > 0 and (rudder[j - 1] - rudder[j]) * filled[k] < 0 and abs(rudder[j - 1]) < 1.5 * amp:
            j -= 1
        starts.append(j)
    hc_side = filled[change] if change.size else np.zeros(0, dtype=int)
    return np.asarray(starts, dtype=int), hc_side


def _speed_on_cells(tr_raw, s_raw, t_nodes) -> tuple[np.ndarray | None, bool]:
    """Smoothed speed per cell over the speed at the start, and whether it varies.

    The speed "varies" when the range (5-95 %) of its 30 s running mean exceeds
    both 1 % of the speed and 6 times the noise left in that mean (noise from the
    sample-to-sample differences). A constant speed with SOG noise fails this, so
    speed loss (which rescales K and T with the measured speed) is never fitted
    to noise.
    """
    fin = np.isfinite(s_raw) & (s_raw > 0.1)
    if fin.mean() <= 0.8 or fin.sum() < 10:
        return None, False
    ts, ss = tr_raw[fin], s_raw[fin]
    noise = float(np.std(np.diff(ss)) / math.sqrt(2.0))
    dt = float(np.median(np.diff(ts)))
    w = max(1, int(round(30.0 / dt)))
    if w > 1 and ss.size > w:
        c = np.concatenate([[0.0], np.cumsum(ss)])
        run = (c[w:] - c[:-w]) / w
    else:
        run = ss
    p5, p95 = np.percentile(run, [5, 95])
    varies = bool(p95 - p5 > max(0.01 * np.median(ss), 6.0 * noise / math.sqrt(w)))
    w4 = max(1, int(round(4.0 / dt)))  # 4 s moving average against SOG noise
    if w4 > 1 and ss.size > w4:
        pad = np.pad(ss, (w4 // 2, w4 - 1 - w4 // 2), mode="edge")
        ss = np.convolve(pad, np.ones(w4) / w4, mode="valid")
    cells = fx.cell_average(t_nodes, ts, ss)
    return cells / cells[0], varies


def _prepare(trial_id: str, frame, detection, h: float) -> _Trial:
    t_raw = np.asarray(frame["t"], dtype=float)
    psi_raw = np.asarray(frame["heading_deg"], dtype=float)
    d_raw = np.asarray(frame["rudder_deg"], dtype=float)
    ok = np.isfinite(t_raw) & np.isfinite(psi_raw) & np.isfinite(d_raw)
    if ok.sum() < 20:
        raise IdentificationError(f"{trial_id}: fewer than 20 valid heading/rudder samples")
    t0 = t_raw[ok][0]
    tr, pr, dr = t_raw[ok] - t0, psi_raw[ok], d_raw[ok]
    n = int(math.floor(tr[-1] / h)) + 1
    if n < 20:
        raise IdentificationError(f"{trial_id}: record shorter than 20 fit intervals of {h:g} s")
    t = np.arange(n) * h
    heading = np.interp(t, tr, pr)
    ubar = fx.cell_average(t, tr, dr)
    speed, varies = None, False
    if "speed_mps" in frame:
        speed, varies = _speed_on_cells(tr, np.asarray(frame["speed_mps"], dtype=float)[ok], t)
    r0 = 0.0
    if "yaw_rate_deg_s" in frame:
        yr = np.asarray(frame["yaw_rate_deg_s"], dtype=float)[ok]
        head = yr[tr <= 2.0]
        if np.isfinite(head).any():
            r0 = float(np.nanmean(head))  # only a start value: r0 is fitted per trial
    amp = getattr(detection, "rudder_nominal_deg", None)
    if amp is None or not np.isfinite(amp) or amp <= 0:
        amp = float(np.round(np.percentile(np.abs(dr), 95)))
    trig = getattr(detection, "trigger_nominal_deg", None)
    if trig is None or not np.isfinite(trig) or trig <= 0:
        trig = amp
    hc_start, hc_side = _half_cycles(dr, float(amp))
    fs = getattr(detection, "first_side", None)
    first_side = int(fs) if fs in (1, -1) else (int(hc_side[0]) if hc_side.size else 1)
    k_exec = int(hc_start[0]) if hc_start.size else 0
    return _Trial(trial_id, t, heading, ubar, tr, dr, pr, speed, varies, t_raw - t0, float(amp),
                  float(trig), first_side, r0, float(pr[k_exec]), hc_start, hc_side)


# ----------------------------------------------------------------------------- model
#
# For given nonlinear parameters theta, the heading of every trial is
#     psi_i = f_i(theta) + sum_j beta_j c_ij(theta)
# with the linear parameters beta: per trial the heading offset, the initial yaw
# rate r0 (for a dynamics core linear in its state), a drift, a wave sine/cosine;
# shared by all trials the neutral rudder angle (linear core). Variable projection:
# least_squares only sees theta; beta is solved exactly for each theta. Norrbin's
# cubic core is nonlinear in r0 and delta_r, which then join theta.


@dataclass(frozen=True)
class _Spec:
    effects: tuple[str, ...]

    def vessel_params(self) -> list[str]:
        names = ["K", "T"]
        for e in self.effects:
            names += [p.name for p in fx.EFFECTS[e].params]
        return names

    @property
    def core(self) -> str:
        if "nonlinear_damping" in self.effects:
            return "cubic"  # exponential integrator (fx.etd_cells), nonlinear in r0 and delta_r
        if "speed_loss" in self.effects:
            return "ltv"  # exponential integrator, linear time-varying
        return "lti"  # exact cell-constant (zero-order hold of cell means)

    def theta_names(self, n_trials: int) -> list[str]:
        """Nonlinear parameters (least_squares); the rest are solved linearly."""
        names = [nm for nm in self.vessel_params() if nm != "delta_r_deg" or self.core == "cubic"]
        if self.core == "cubic":
            names += [f"r0_{i}" for i in range(n_trials)]
        return names


@dataclass
class _Fit:
    spec: _Spec
    x: np.ndarray  # vessel params then r0 per trial
    names: list[str]
    se: np.ndarray
    rss: float  # on the fit grid
    n: int
    k: int  # total parameters incl. projected ones
    n_eff: float
    resid: list[np.ndarray]  # per trial on the fit grid
    model: list[np.ndarray]  # per trial on the fit grid, incl. projected parts
    lin: list[np.ndarray]  # per trial [offset, (drift), (sin, cos)]
    lin_se: list[np.ndarray]
    model_raw: list[np.ndarray] = field(default_factory=list)  # on the logged instants
    polished: bool = True  # False: coarse-grid optimum only (see _fit)
    rms_raw: float = float("nan")  # heading RMS error at the full logged rate

    def params(self) -> dict[str, float]:
        return dict(zip(self.names, self.x[:len(self.names)]))


def _bounds(names: list[str], scale: dict, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi, sc = [], [], []
    rmax = scale["rmax"]
    for nm in names:
        if nm == "K":
            b = (1e-5, 5.0, scale["K"])
        elif nm == "T":
            b = (0.2, 5000.0, scale["T"])
        elif nm == "alpha_s2_deg2":
            b = (-0.3 / rmax ** 2, 50.0 / rmax ** 2, 1.0 / rmax ** 2)
        elif nm == "T2_s":
            b = (1e-3, 5.0 * scale["T"], 0.1 * scale["T"])
        elif nm == "T3_s":
            b = (0.0, 5.0 * scale["T"], 0.1 * scale["T"])
        elif nm == "period_s":
            b = (max(2.5 * h, 2.0), fx.EFFECTS["wave_yaw"].params[0].upper, 1.0)
        elif nm.startswith("r0_"):
            b = (-5.0, 5.0, max(0.01, 0.05 * rmax))
        else:
            p = next(q for e in fx.EFFECTS.values() for q in e.params if q.name == nm)
            b = (p.lower, p.upper, max(abs(p.x0), 0.1))
        lo.append(b[0]); hi.append(b[1]); sc.append(b[2])
    return np.asarray(lo), np.asarray(hi), np.asarray(sc)


def _row(col: np.ndarray, i: int, n: int) -> np.ndarray:
    """Trial i's first n values of a column: shared by all trials (1-D) or per trial (2-D)."""
    return col[:n] if col.ndim == 1 else col[i, :n]


class _Problem:
    """One model spec on one vessel's trials: simulation, projection, residuals."""

    def __init__(self, spec: _Spec, trials: list[_Trial], h: float, sub_frac: float = 0.1):
        self.spec, self.trials, self.h = spec, trials, h
        self.sub_frac = sub_frac  # sub-step of the cubic integrator / its time constant
        self.N = len(trials)
        self.sizes = [tr.n for tr in trials]
        self.m = max(self.sizes)
        self.tnames = spec.theta_names(self.N)
        self.vnames = spec.vessel_params()
        self.shared_dr = "neutral_rudder" in spec.effects and spec.core != "cubic"
        U = np.zeros((self.N, self.m - 1))
        for i, tr in enumerate(trials):
            U[i, :tr.n - 1] = tr.ubar
        self.U = U
        if "speed_loss" in spec.effects:
            S = np.ones((self.N, self.m - 1))
            for i, tr in enumerate(trials):
                S[i, :tr.n - 1] = tr.speed_cells
                S[i, tr.n - 1:] = tr.speed_cells[-1]
            self.S = S
        self._tau_cache: dict[float, np.ndarray] = {}

    # --- simulation (batched over copies of theta) ---------------------------------
    def _inputs(self, tau: float) -> np.ndarray:
        if tau == 0.0:
            return self.U
        U = self._tau_cache.get(tau)
        if U is None:
            U = np.zeros((self.N, self.m - 1))
            for i, tr in enumerate(self.trials):
                U[i, :tr.n - 1] = fx.cell_average(tr.t, tr.t_raw, tr.rudder_raw, tau)
            if len(self._tau_cache) > 64:
                self._tau_cache.clear()
            self._tau_cache[tau] = U
        return U

    def _n_sub(self, K, T, alpha) -> int:
        """Sub-steps per cell of the exponential integrator (fx.etd_cells).

        Its linear part is exact, so only the cubic's stiffness counts: the local
        rate 3 alpha r^2 / T. ETDRK2's heading error grows with the square of the
        sub-step: 0.1 of that time constant keeps it below ~0.008 deg over a 480 s
        20/20 zigzag with alpha = 0.3 (measured, tests/test_effects.py); the coarse
        search of :func:`_fit` uses 1.0 (stable, ~1 deg there: it only has to find the
        neighbourhood of the optimum), the polish and scoring on the common
        grid 0.1."""
        a = float(np.max(alpha))
        if a <= 0:
            return 1
        ku = float(np.max(np.abs(K)) * max(np.max(np.abs(self.U)), 1.0))
        r_scale = min(ku, (ku / a) ** (1.0 / 3.0))
        T_min = float(np.min(T))
        if "speed_loss" in self.spec.effects:
            T_min /= float(np.max(self.S)) ** 5  # |exponent| <= 5 bound, conservative
            T_min = max(T_min, 0.5 * float(np.min(T)))
        t_nl = T_min / (3.0 * a * r_scale ** 2)
        return int(min(max(1, math.ceil(self.h / (self.sub_frac * max(t_nl, 1e-6)))), MAX_SUBSTEPS))

    def simulate(self, thetas: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray | None, np.ndarray | None]]:
        """For each theta: (forced heading (N, m), delta_r column or None, r0 column or None).

        The columns are d psi / d delta_r and d psi / d r0 (linear cores only).
        """
        P = [dict(zip(self.tnames, th)) for th in thetas]
        core = self.spec.core
        out = []
        if core == "lti":
            for p in P:
                u = self._inputs(float(p.get("tau_s", 0.0)))
                K, T = p["K"], p["T"]
                X = np.concatenate([u, np.full((1, self.m - 1), -1.0), np.zeros((1, self.m - 1))])
                r0 = np.zeros(self.N + 2)
                r0[-1] = 1.0  # rows: trials (forced), delta_r column, r0 column
                if "T2_s" in p:
                    psi, _ = fx.simulate_cells_second_order(self.h, X, K, T, p["T2_s"], p["T3_s"], r0)
                else:
                    psi, _ = fx.simulate_cells(self.h, X, K, T, r0)
                out.append((psi[:self.N], psi[self.N] if self.shared_dr else None, psi[self.N + 1]))
            return out
        if core == "ltv":
            return self._simulate_ltv(P)
        # cubic core: one integrator batch for all copies of theta (trials x copies)
        rows_u, rows_r0, K, T, al, g = [], [], [], [], [], []
        for p in P:
            u = self._inputs(float(p.get("tau_s", 0.0)))
            rows_u.append(u - p.get("delta_r_deg", 0.0))
            rows_r0.append(np.array([p[f"r0_{i}"] for i in range(self.N)]))
            K.append(np.full(self.N, p["K"])); T.append(np.full(self.N, p["T"]))
            al.append(np.full(self.N, p["alpha_s2_deg2"]))
            if "speed_loss" in self.spec.effects:
                g.append(self.S ** p["exponent"])
        K, T, al = np.concatenate(K), np.concatenate(T), np.concatenate(al)
        psi, _ = fx.etd_cells(self.h, np.concatenate(rows_u), K, T, al, np.concatenate(rows_r0),
                              np.concatenate(g) if g else None, self._n_sub(K, T, al))
        return [(psi[c * self.N:(c + 1) * self.N], None, None) for c in range(len(P))]

    def _simulate_ltv(self, P):
        N, m = self.N, self.m
        rows_u, K, T, g = [], [], [], []
        for p in P:
            u = self._inputs(float(p.get("tau_s", 0.0)))
            rows_u += [u, -np.ones((N, m - 1)), np.zeros((N, m - 1))]
            gp = self.S ** p["exponent"]
            g += [gp, gp, gp]
            K.append(np.full(3 * N, p["K"])); T.append(np.full(3 * N, p["T"]))
        r0 = np.tile(np.concatenate([np.zeros(2 * N), np.ones(N)]), len(P))
        K = np.concatenate(K); T = np.concatenate(T)
        psi, _ = fx.etd_cells(self.h, np.concatenate(rows_u), K, T, np.zeros(K.size), r0,
                              np.concatenate(g), self._n_sub(K, T, np.zeros(1)))
        out = []
        for c in range(len(P)):
            b = psi[3 * N * c:3 * N * (c + 1)]
            out.append((b[:N], b[N:2 * N] if self.shared_dr else None, b[2 * N:3 * N]))
        return out

    # --- projection ------------------------------------------------------------------
    def _trial_cols(self, i: int, theta: dict) -> np.ndarray:
        tr = self.trials[i]
        cols = [np.ones(tr.n)]
        if "heading_drift" in self.spec.effects:
            cols.append(tr.t / 60.0)  # coefficient = drift [deg/min]
        if "wave_yaw" in self.spec.effects:
            w = 2 * np.pi / theta["period_s"]
            cols += [np.sin(w * tr.t), np.cos(w * tr.t)]
        return np.column_stack(cols)

    def solve(self, theta: np.ndarray, sim) -> dict:
        """Linear parameters for one theta; residuals and model per trial.

        Per trial the few columns A (r0 response, offset, drift, wave pair) are
        projected out through their Gram matrix (at most 5 x 5, columns of order
        one: well conditioned); the shared delta_r column last, over all trials.
        """
        p = dict(zip(self.tnames, theta))
        f, gcol, qcol = sim
        zc, gc, B, Cz, Cg = [], [], [], [], []
        for i, tr in enumerate(self.trials):
            n = tr.n
            A = self._trial_cols(i, p)
            if qcol is not None:
                A = np.column_stack([_row(qcol, i, n), A])
            B.append(A)
            zi = tr.heading - f[i, :n]
            R = np.column_stack([zi, _row(gcol, i, n)]) if gcol is not None else zi[:, None]
            G = A.T @ A
            try:
                C = np.linalg.solve(G, A.T @ R)
            except np.linalg.LinAlgError:
                C = np.linalg.lstsq(A, R, rcond=None)[0]
            E = R - A @ C  # projected rhs
            zc.append(E[:, 0]); Cz.append(C[:, 0])
            if gcol is not None:
                gc.append(E[:, 1]); Cg.append(C[:, 1])
        dr = 0.0
        if gcol is not None:
            den = sum(float(v @ v) for v in gc)
            dr = sum(float(a @ b) for a, b in zip(gc, zc)) / den if den > 0 else 0.0
        resid, model, coefs = [], [], []
        for i, tr in enumerate(self.trials):
            if gcol is not None:
                e = zc[i] - dr * gc[i]
                coef = Cz[i] - dr * Cg[i]
            else:
                e, coef = zc[i], Cz[i]
            resid.append(e); model.append(tr.heading - e); coefs.append(coef)
        return {"resid": resid, "model": model, "coef": coefs, "dr": dr, "B": B, "gcol": gcol}

    def residual(self, theta: np.ndarray) -> np.ndarray:
        return np.concatenate(self.solve(theta, self.simulate([theta])[0])["resid"])

    def jac(self, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray, sc: np.ndarray,
            with_f0: bool = False):
        """Forward differences, all copies of theta simulated in one batch."""
        steps, copies = [], [theta]
        r0_cols = [j for j, nm in enumerate(self.tnames) if nm.startswith("r0_")]
        groups = [[j] for j in range(theta.size) if j not in r0_cols]
        if r0_cols:
            groups.append(r0_cols)  # each r0 moves only its own trial: one copy for all
        for grp in groups:
            th = theta.copy()
            st = np.zeros(theta.size)
            for j in grp:
                s = 1e-6 * max(abs(theta[j]), sc[j])
                st[j] = s if theta[j] + s <= hi[j] else -s
                th[j] += st[j]
            copies.append(th)
            steps.append(st)
        sims = self.simulate(copies)
        f0 = np.concatenate(self.solve(theta, sims[0])["resid"])
        J = np.zeros((f0.size, theta.size))
        offs = np.concatenate([[0], np.cumsum(self.sizes)])
        for grp, st, sim, th in zip(groups, steps, sims[1:], copies[1:]):
            d = (np.concatenate(self.solve(th, sim)["resid"]) - f0)
            if len(grp) == 1:
                J[:, grp[0]] = d / st[grp[0]]
            else:
                for i, j in enumerate(grp):
                    J[offs[i]:offs[i + 1], j] = d[offs[i]:offs[i + 1]] / st[j]
        return (J, f0) if with_f0 else J


def _tau_int(e: np.ndarray) -> float:
    """Integrated autocorrelation time [samples] of a residual (Geyer's initial positive sequence).

    n / tau is the effective number of independent samples. A lag-1 estimate
    (1 + rho)/(1 - rho) misses slow structure (timing jitter of interpolated NMEA
    times, rudder-corner errors): with it, spurious drifts passed a -10 BIC (measured).
    """
    n = e.size
    if n < 8 or not np.any(e):
        return 1.0
    x = e - e.mean()
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0]
    lmax = min(n // 4, 400)
    s = 0.0
    for k in range(0, lmax - 1, 2):
        g = ac[k] + ac[k + 1]
        if g <= 0:
            break
        s += g
    return float(max(1.0, 2.0 * s - 1.0))


def _noise_q(resid: list[np.ndarray], h: float) -> float:
    """Random-walk to white variance ratio q of the residual (local-level noise model).

    The logged rudder carries indicator noise (0.05 deg); the model integrates it
    through K into a heading random walk (step K h sigma_rudder), so even the true
    model leaves a slowly wandering residual. Pooled variogram over the trials:
    ``V(L) = <(e[k+L] - e[k])^2>/2 = s_v^2 + L s_w^2 / 2`` for lags up to 120 s.
    """
    lags = np.arange(1, max(2, int(120.0 / h)))
    V = np.zeros(lags.size)
    for j, L in enumerate(lags):
        num, cnt = 0.0, 0
        for e in resid:
            if e.size > 4 * L:
                d = e[L:] - e[:-L]
                num += float(d @ d); cnt += d.size
        V[j] = 0.5 * num / cnt if cnt else np.nan
    ok = np.isfinite(V)
    if ok.sum() < 3:
        return 0.0
    b, a = np.polyfit(lags[ok], V[ok], 1)
    if a <= 0:
        return 1.0
    return float(np.clip(2.0 * b / a, 0.0, 1.0))


def _whiten(resid: list[np.ndarray], q: float) -> tuple[float, float]:
    """Innovations of the steady-state Kalman filter of the local-level model with ratio q.

    Returns (sum of squared innovations, effective sample size from their lag-1
    autocorrelation). q = 0 leaves the residual as it is.
    """
    P = 0.5 * (q + math.sqrt(q * q + 4.0 * q))
    g = P / (1.0 + P)
    rss, n_eff = 0.0, 0.0
    for e in resid:
        if g > 0:
            s_hat = lfilter([0.0, g], [1.0, -(1.0 - g)], e, zi=[(1.0 - g) * e[0]])[0]
            v = (e - s_hat)[1:]
        else:
            v = e
        rss += float(v @ v)
        d = float(v @ v)
        rho = float(np.clip((v[1:] @ v[:-1]) / d, 0.0, 0.99)) if d > 0 else 0.0
        n_eff += v.size * (1 - rho) / (1 + rho)
    return rss, n_eff


def _coarse_factor(spec: _Spec, trials: list[_Trial], x0: dict, h: float) -> int:
    """Cells of the fine grid merged into one cell of the coarse fit grid of the integrator cores.

    The integrator cores (Norrbin, speed loss, fx.etd_cells) are a Python loop over cells, so their cost
    is the number of cells. A cell of at most T/15 (and at most COARSE_MAX_S) loses
    nothing the fit can see: the cell means keep the rudder integral exact and the
    yaw rate changes by less than 7 % of its transient within a cell.
    """
    if spec.core == "lti" or not np.isfinite(x0.get("T", np.nan)):
        return 1
    hc = min(COARSE_MAX_S, float(x0["T"]) / 15.0)
    f = int(math.floor(hc / h + 1e-9))
    return max(1, min(f, min(tr.n for tr in trials) // 40))


def _coarsen(tr: _Trial, f: int) -> _Trial:
    """The trial on every f-th node of its grid; cell means averaged exactly."""
    nc = (tr.n - 1) // f + 1
    m = (nc - 1) * f
    ub = tr.ubar[:m].reshape(nc - 1, f).mean(axis=1)
    sp = None if tr.speed_cells is None else tr.speed_cells[:m].reshape(nc - 1, f).mean(axis=1)
    return _Trial(tr.trial_id, tr.t[:m + 1:f], tr.heading[:m + 1:f], ub, tr.t_raw, tr.rudder_raw,
                  tr.heading_raw, sp, tr.speed_varies, tr.t_frame, tr.amp_deg, tr.trigger_deg,
                  tr.first_side, tr.r0_guess, tr.psi0, tr.hc_start, tr.hc_side)


def _fit(spec: _Spec, trials: list[_Trial], x0: dict, scale: dict, h: float, max_nfev: int = 30,
         rss_ref: float | None = None) -> _Fit:
    """Output-error fit of one model spec on all trials (variable projection).

    Integrator-core specs (Norrbin, speed loss) are fitted on a coarse grid (:func:`_coarse_factor`), then
    polished on the common grid. With ``rss_ref`` (the current model's RSS) the
    polish is skipped when the coarse optimum, evaluated on the common grid,
    removes less than half the RSS floor: the candidate is still scored, on that
    (conservative) RSS; :func:`_select` polishes it should it win.
    """
    prob = _Problem(spec, trials, h)
    lo, hi, sc = _bounds(prob.tnames, scale, h)
    th0 = np.array([x0[nm] for nm in prob.tnames], dtype=float)
    th0 = np.clip(th0, lo + 1e-9 * sc, hi - 1e-9 * sc)
    f = _coarse_factor(spec, trials, x0, h)
    nfev_fine = max_nfev
    if f > 1:
        # fit on the coarse grid, then polish and score on the vessel's common grid
        # (every candidate's RSS and whitening on the same samples)
        cprob = _Problem(spec, [_coarsen(tr, f) for tr in trials], f * h, sub_frac=1.0)
        csol = least_squares(cprob.residual, th0, jac=lambda th: cprob.jac(th, lo, hi, sc),
                             bounds=(lo, hi), x_scale=sc, method="trf", max_nfev=max_nfev,
                             xtol=1e-8, ftol=1e-10)
        th0 = np.clip(csol.x, lo + 1e-9 * sc, hi - 1e-9 * sc)
        nfev_fine = POLISH_NFEV
    polished = True
    if f > 1 and rss_ref is not None:
        J, e0 = prob.jac(th0, lo, hi, sc, with_f0=True)
        if 1.0 - float(e0 @ e0) / rss_ref < 0.5 * MIN_RSS_REDUCTION:
            polished = False
    if polished:
        jac = (lambda th: prob.jac(th, lo, hi, sc)) if spec.core != "lti" else "2-point"
        sol = least_squares(prob.residual, th0, jac=jac, bounds=(lo, hi), x_scale=sc, method="trf",
                            max_nfev=nfev_fine, xtol=1e-8, ftol=1e-10)
        th = sol.x
        J = sol.jac if isinstance(sol.jac, np.ndarray) else prob.jac(th, lo, hi, sc)
    else:
        th = th0
    sim = prob.simulate([th])[0]
    res = prob.solve(th, sim)
    resid = res["resid"]
    rss = float(sum(float(e @ e) for e in resid))
    n = int(sum(prob.sizes))
    n_eff = float(sum(e.size / _tau_int(e) for e in resid))
    # parameter count: theta + linear (shared delta_r + per-trial columns)
    m_lin = sum(B.shape[1] for B in res["B"]) + (1 if res["gcol"] is not None else 0)
    k = th.size + m_lin
    n_eff = max(n_eff, float(k + 2))
    infl = n / n_eff
    s2 = rss / max(n - k, 1)
    # standard errors: theta from the projected Jacobian; linear parameters from the full design
    se_th = np.sqrt(np.clip(np.diag(np.linalg.pinv(J.T @ J)), 0, None) * s2 * infl)
    blocks, lin_idx = [], []
    col = 0
    for i, B in enumerate(res["B"]):
        lin_idx.append(np.arange(col, col + B.shape[1])); col += B.shape[1]
    A = np.zeros((n, col + (1 if res["gcol"] is not None else 0)))
    offs = np.concatenate([[0], np.cumsum(prob.sizes)])
    for i, B in enumerate(res["B"]):
        A[offs[i]:offs[i + 1], lin_idx[i]] = B
        if res["gcol"] is not None:
            A[offs[i]:offs[i + 1], -1] = _row(res["gcol"], i, prob.sizes[i])
    se_lin = np.sqrt(np.clip(np.diag(np.linalg.pinv(A.T @ A)), 0, None) * s2 * infl)
    # assemble x = vessel params, then r0 per trial (the reporting layout)
    p_th = dict(zip(prob.tnames, th))
    s_th = dict(zip(prob.tnames, se_th))
    has_q = spec.core != "cubic"
    lin, lin_se = [], []
    for i in range(len(trials)):
        c, s = res["coef"][i], se_lin[lin_idx[i]]
        if has_q:
            p_th[f"r0_{i}"], s_th[f"r0_{i}"] = float(c[0]), float(s[0])
            c, s = c[1:], s[1:]
        lin.append(np.asarray(c)); lin_se.append(np.asarray(s))
    if res["gcol"] is not None:
        p_th["delta_r_deg"], s_th["delta_r_deg"] = res["dr"], float(se_lin[-1])
    names = prob.vnames
    keys = names + [f"r0_{i}" for i in range(len(trials))]
    x = np.array([p_th[kk] for kk in keys])
    se = np.array([s_th[kk] for kk in keys])
    fit = _Fit(spec, x, names, se, rss, n, k, n_eff, resid, res["model"], lin, lin_se)
    fit.polished = polished
    _validate_full_rate(fit, trials)
    return fit


def _validate_full_rate(fit: _Fit, trials: list[_Trial]) -> None:
    """The model on the logged instants (linear between grid nodes) and its RMS error there."""
    sq, cnt = 0.0, 0
    fit.model_raw = []
    for tr, m in zip(trials, fit.model):
        mr = np.interp(tr.t_raw, tr.t, m)
        e = tr.heading_raw - mr
        keep = tr.t_raw <= tr.t[-1]
        sq += float(e[keep] @ e[keep]); cnt += int(keep.sum())
        fit.model_raw.append(mr)
    fit.rms_raw = math.sqrt(sq / max(cnt, 1))


def _base_start(trials: list[_Trial], L: float, U: float, h: float) -> tuple[float, float]:
    """Coarse grid over K' = K L/U, T' = T U/L (offset and r0 projected out; cheap)."""
    prob = _Problem(_Spec(()), trials, h)
    best = (np.inf, 2.0 * U / L, 2.0 * L / U)
    for Kp in np.geomspace(0.3, 10.0, 7):
        for Tp in np.geomspace(0.3, 20.0, 7):
            th = np.array([Kp * U / L, Tp * L / U])
            e = prob.residual(th)
            rss = float(e @ e)
            if rss < best[0]:
                best = (rss, th[0], th[1])
    return best[1], best[2]


def _start_for(cand: str, cur: _Fit, trials: list[_Trial], h: float) -> dict | None:
    x0 = dict(cur.params())
    for i in range(len(trials)):
        x0[f"r0_{i}"] = float(cur.x[len(cur.names) + i])
    for p in fx.EFFECTS[cand].params:
        if p.name in ("T2_s", "T3_s"):
            x0[p.name] = 0.1 * x0["T"]  # T2 = T3: pole-zero cancellation = current model
        elif p.name == "period_s":
            per = _wave_period_scan(cur, trials, h)
            if per is None:
                return None
            x0[p.name] = per
        elif p.name in ("alpha_s2_deg2", "exponent", "delta_r_deg"):
            x0[p.name] = 0.0
        elif p.name == "tau_s":
            x0[p.name] = 0.2
        else:
            x0[p.name] = p.x0
    return x0


def _wave_period_scan(cur: _Fit, trials: list[_Trial], h: float) -> float | None:
    """Period [s] whose sine/cosine pair (per trial) removes most of the current residual."""
    lo = max(2.5 * h, 2.0)
    hc = _mean_half_cycle(trials)
    hi = min(60.0, 0.25 * hc) if np.isfinite(hc) else 60.0
    if hi <= lo:
        return None
    pers = np.geomspace(lo, hi, 160)
    w = 2 * np.pi / pers
    gain = np.zeros(pers.size)
    for tr, e in zip(trials, cur.resid):
        ph = np.outer(w, tr.t)
        s, c = np.sin(ph), np.cos(ph)
        es, ec = s @ e, c @ e
        ss, cc, sc = np.einsum("ij,ij->i", s, s), np.einsum("ij,ij->i", c, c), np.einsum("ij,ij->i", s, c)
        det = ss * cc - sc ** 2
        a = (cc * es - sc * ec) / det
        b = (ss * ec - sc * es) / det
        gain += a * es + b * ec  # explained sum of squares of the least-squares pair
    return float(pers[int(np.argmax(gain))])


def _mean_half_cycle(trials: list[_Trial]) -> float:
    d = [np.diff(tr.t_raw[tr.hc_start]) for tr in trials if tr.hc_start.size > 1]
    d = np.concatenate(d) if d else np.array([])
    return float(np.mean(d)) if d.size else float("nan")


# ----------------------------------------------------------------------------- gap metrics
# (on the logged instants: the fit grid is only for the optimiser)


def _half_cycle_metrics(tr: _Trial, psi_model: np.ndarray) -> list[dict]:
    out = []
    n = tr.t_raw.size
    bounds = list(tr.hc_start) + [n]
    for i in range(len(tr.hc_start)):
        a, b = bounds[i], bounds[i + 1]
        if b - a < 3:
            continue
        s = int(tr.hc_side[i])
        # the heading extreme (overshoot of the previous swing) falls after the reversal:
        # in a half-cycle with rudder side s the heading is still swinging towards -s
        ym = -s * (tr.heading_raw[a:b] - tr.psi0)
        ys = -s * (psi_model[a:b] - tr.psi0)
        km, ks = int(np.argmax(ym)), int(np.argmax(ys))
        interior = i > 0 and 0 < km < b - a - 1 and 0 < ks < b - a - 1
        e = tr.heading_raw[a:b] - psi_model[a:b]
        out.append({
            "index": i + 1, "side": "starboard" if s > 0 else "port",
            "rms_deg": float(np.sqrt(np.mean(e ** 2))),
            "overshoot_meas_deg": float(ym[km] - tr.trigger_deg) if interior else None,
            "overshoot_error_deg": float(ys[ks] - ym[km]) if interior else None,
            "t_ext_meas": float(tr.t_raw[a + km]) if interior else None,
            "t_ext_model": float(tr.t_raw[a + ks]) if interior else None,
        })
    return out


def _trial_gap(tr: _Trial, psi_model: np.ndarray) -> dict:
    e = tr.heading_raw - psi_model
    hcs = _half_cycle_metrics(tr, psi_model)
    os_err = [h["overshoot_error_deg"] for h in hcs if h["overshoot_error_deg"] is not None]
    tm = [h["t_ext_meas"] for h in hcs]
    ts = [h["t_ext_model"] for h in hcs]
    per_err = []
    for j in range(len(hcs) - 2):
        if None not in (tm[j], tm[j + 2], ts[j], ts[j + 2]):
            per_err.append((ts[j + 2] - ts[j]) - (tm[j + 2] - tm[j]))
    worst = max(hcs, key=lambda h: h["rms_deg"]) if hcs else None
    return {
        "rms_deg": float(np.sqrt(np.mean(e ** 2))),
        "overshoot_error_deg": float(np.mean(np.abs(os_err))) if os_err else None,
        "period_error_s": float(np.mean(np.abs(per_err))) if per_err else None,
        "half_cycles": hcs,
        "worst": (f"half-cycle {worst['index']} ({worst['side']} rudder): {worst['rms_deg']:.2f} deg rms"
                  if worst else None),
    }


def _gaps(fit: _Fit, trials: list[_Trial]) -> dict[str, dict]:
    return {tr.trial_id: _trial_gap(tr, m) for tr, m in zip(trials, fit.model_raw)}


def _rms_all(fit: _Fit) -> float:
    return fit.rms_raw


# ----------------------------------------------------------------------------- selection


def _signature_ok(cand: str, old: _Fit, new: _Fit, trials: list[_Trial]) -> tuple[bool, str]:
    info = fx.EFFECTS[cand]
    if info.scope == "vessel" and len(trials) > 1:
        better = sum(float(en @ en) < float(eo @ eo) for en, eo in zip(new.resid, old.resid))
        if better < 0.5 * len(trials):
            return False, f"improves only {better} of {len(trials)} trials"
    if cand == "wave_yaw":
        per = new.params()["period_s"]
        hc = _mean_half_cycle(trials)
        if np.isfinite(hc) and per > 0.25 * hc:
            return False, f"period {per:.1f} s is not well below the half-cycle {hc:.0f} s"
    if cand == "speed_loss" and not all(tr.speed_varies for tr in trials):
        return False, "the measured speed does not vary by more than its noise"
    return True, ""


def _candidates(spec: _Spec, trials: list[_Trial]) -> list[str]:
    """Candidates not yet in the model, cheapest first; speed loss only when the
    measured speed varies by more than its noise (otherwise it can only fit noise)."""
    out = []
    for name in fx.EFFECT_NAMES:
        info = fx.EFFECTS[name]
        if name in spec.effects or any(name in fx.EFFECTS[e].excludes or e in info.excludes
                                       for e in spec.effects):
            continue
        if name == "nonlinear_damping" and len({tr.amp_deg for tr in trials}) < 2:
            continue  # its signature is the amplitude dependence: needs two rudder angles
        if info.needs_speed and not all(tr.speed_cells is not None and tr.speed_varies for tr in trials):
            continue
        out.append(name)
    cost = {"lti": 0, "ltv": 1, "cubic": 2}
    return sorted(out, key=lambda c: cost[_Spec(spec.effects + (c,)).core])


def _select(trials: list[_Trial], scale: dict, base: _Fit, h: float) -> tuple[list[dict], _Fit]:
    cur = base
    steps = []
    for _ in range(MAX_STEPS):
        tried = []
        for cand in _candidates(cur.spec, trials):
            x0 = _start_for(cand, cur, trials, h)
            if x0 is None:
                continue
            spec = _Spec(cur.spec.effects + (cand,))
            try:
                new = _fit(spec, trials, x0, scale, h, rss_ref=cur.rss)
            except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                continue
            if not np.isfinite(new.rss) or new.rss <= 0:
                continue
            d_bic = new.n_eff * math.log(new.rss / cur.rss) + (new.k - cur.k) * math.log(new.n_eff)
            red = 1.0 - new.rss / cur.rss
            sig_ok, why = _signature_ok(cand, cur, new, trials)
            tried.append((d_bic, cand, new, red, sig_ok, why))
        if not tried:
            break
        # Significance and ranking on whitened residuals, one noise model for the step
        # (from the current model; conservative): raw output-error residuals carry a
        # random walk from the integrated rudder-indicator noise, which a per-trial drift
        # or a speed scaling "explains" (sample archive: drift named with dBIC -70 on
        # clean data). Each candidate used to be scored with its own n_eff: against a poor
        # model n_eff ln(RSS_new/RSS_old) is dominated by n_eff, and four per-trial drifts
        # beat one neutral rudder angle by ~5800 only through a smaller lag-1 autocorrelation.
        q = _noise_q(cur.resid, h)
        w_cur, _ = _whiten(cur.resid, q)
        scored = []
        for _, cand, new, _, sig_ok, why in tried:
            w_new, n_eff = _whiten(new.resid, q)
            n_eff = max(n_eff, new.k + 2.0)
            d_bic = n_eff * math.log(w_new / w_cur) + (new.k - cur.k) * math.log(n_eff)
            scored.append((d_bic, cand, new, 1.0 - w_new / w_cur, sig_ok, why, w_new, n_eff))
        tried = scored
        ok = [c for c in tried if c[0] < BIC_THRESHOLD and c[3] >= MIN_RSS_REDUCTION and c[4]]
        if not ok:
            break
        n_ref = min(c[7] for c in ok)
        score = {c[1]: n_ref * math.log(c[6]) + c[2].k * math.log(n_ref) for c in ok}
        best = min(score.values())
        # candidates the data cannot tell apart: the one with fewer parameters
        close = [c for c in ok if score[c[1]] <= best + TIE_BIC]
        d_bic, cand, new = min(close, key=lambda c: (c[2].k, score[c[1]]))[:3]
        if not new.polished:  # scored on its coarse optimum: polish before reporting
            x0 = dict(zip(new.names, new.x[:len(new.names)]))
            x0.update({f"r0_{i}": float(new.x[len(new.names) + i]) for i in range(len(trials))})
            new = _fit(new.spec, trials, x0, scale, h)
        steps.append({"effect": cand, "fit": new, "before": cur, "d_bic": d_bic,
                      "candidates": {c[1]: round(c[0], 1) for c in tried}})
        cur = new
    return steps, cur


# ----------------------------------------------------------------------------- output


_UNITS = {"K": "1/s", "T": "s"}
for _e in fx.EFFECTS.values():
    for _p in _e.params:
        _UNITS[_p.name] = _p.unit


def _param_json(fit: _Fit, names: list[str] | None = None) -> dict:
    out = {}
    for j, nm in enumerate(fit.names):
        if names is None or nm in names:
            out[nm] = {"value": float(fit.x[j]), "se": float(fit.se[j]), "unit": _UNITS.get(nm, "")}
    return out


def _trial_params(fit: _Fit, i: int, trial: _Trial) -> dict:
    nv = len(fit.names)
    out = {"r0_deg_s": {"value": float(fit.x[nv + i]), "se": float(fit.se[nv + i]), "unit": "deg/s"},
           "heading_offset_deg": {"value": float(fit.lin[i][0]), "se": float(fit.lin_se[i][0]), "unit": "deg"}}
    j = 1
    if "heading_drift" in fit.spec.effects:
        out["drift_deg_min"] = {"value": float(fit.lin[i][j]), "se": float(fit.lin_se[i][j]), "unit": "deg/min"}
        j += 1
    if "wave_yaw" in fit.spec.effects:
        a, b = fit.lin[i][j], fit.lin[i][j + 1]
        amp = float(math.hypot(a, b))
        se = float(np.hypot(fit.lin_se[i][j], fit.lin_se[i][j + 1]) / math.sqrt(2))
        out["amplitude_deg"] = {"value": amp, "se": se, "unit": "deg"}
        out["phase_deg"] = {"value": float(math.degrees(math.atan2(b, a))), "se": None, "unit": "deg"}
    return out


def _fmt_param(nm: str, v: float, se: float) -> str:
    unit = _UNITS.get(nm, "")
    mag = max(abs(v), abs(se) if np.isfinite(se) else 0, 1e-12)
    digits = max(2, 3 - int(math.floor(math.log10(mag))))
    return f"{nm} = {v:.{digits}g} ± {se:.2g} {unit}".rstrip() if np.isfinite(se) else f"{nm} = {v:.4g} {unit}"


def _concentration(trials: list[_Trial], fit: _Fit, gaps: dict) -> str:
    parts = []
    by_amp: dict[float, list[np.ndarray]] = {}
    by_side: dict[int, list[np.ndarray]] = {}
    for tr, m in zip(trials, fit.model_raw):
        e = tr.heading_raw - m
        by_amp.setdefault(tr.amp_deg, []).append(e)
        by_side.setdefault(tr.first_side, []).append(e)

    def rms(es):
        c = np.concatenate(es)
        return float(np.sqrt(np.mean(c ** 2)))

    if len(by_amp) > 1:
        parts.append("by amplitude " + ", ".join(f"{a:g}/{a:g}: {rms(es):.2f}°" for a, es in sorted(by_amp.items())))
    if len(by_side) > 1:
        parts.append("by first side " + ", ".join(f"{'starboard' if s > 0 else 'port'} first: {rms(es):.2f}°"
                                                  for s, es in sorted(by_side.items(), reverse=True)))
    hcs = [(tid, h) for tid, g in gaps.items() for h in g["half_cycles"]]
    if hcs:
        side_rms = {}
        for s in ("starboard", "port"):
            v = [h["rms_deg"] for _, h in hcs if h["side"] == s]
            if v:
                side_rms[s] = float(np.sqrt(np.mean(np.square(v))))
        if len(side_rms) == 2:
            parts.append(f"by rudder side starboard {side_rms['starboard']:.2f}°, port {side_rms['port']:.2f}°")
        tid, h = max(hcs, key=lambda x: x[1]["rms_deg"])
        parts.append(f"worst: {tid} half-cycle {h['index']} ({h['side']} rudder) {h['rms_deg']:.2f}°")
    return "; ".join(parts)


def _gap_line(fit: _Fit, gaps: dict) -> str:
    os_e = [g["overshoot_error_deg"] for g in gaps.values() if g["overshoot_error_deg"] is not None]
    pe = [g["period_error_s"] for g in gaps.values() if g["period_error_s"] is not None]
    s = f"heading RMS error {_rms_all(fit):.2f}°"
    if os_e:
        s += f", mean |overshoot error| {np.mean(os_e):.2f}°"
    if pe:
        s += f", mean |period error| {np.mean(pe):.1f} s"
    return s


def _rows_for(vessel_id, step, effect, fit, before, trials, gaps, gaps_before, d_bic, explanation,
              params_json):
    os_e = [g["overshoot_error_deg"] for g in gaps.values() if g["overshoot_error_deg"] is not None]
    pe = [g["period_error_s"] for g in gaps.values() if g["period_error_s"] is not None]
    worst = max(gaps.items(), key=lambda kv: kv[1]["rms_deg"])
    model = "+".join(("base",) + fit.spec.effects)
    rows = [{
        "vessel_id": vessel_id, "trial_id": "", "step": step, "effect": effect, "model": model,
        "parameters": json.dumps(params_json), "gap_before_deg": None if before is None else _rms_all(before),
        "gap_after_deg": _rms_all(fit),
        "overshoot_error_deg": float(np.mean(os_e)) if os_e else None,
        "period_error_s": float(np.mean(pe)) if pe else None,
        "worst_half_cycle": f"{worst[0]} {worst[1]['worst']}" if worst[1]["worst"] else None,
        "criterion": d_bic, "n_eff": fit.n_eff, "explanation": explanation,
    }]
    for i, tr in enumerate(trials):
        g = gaps[tr.trial_id]
        rows.append({
            "vessel_id": vessel_id, "trial_id": tr.trial_id, "step": step, "effect": effect, "model": model,
            "parameters": json.dumps(_trial_params(fit, i, tr)),
            "gap_before_deg": None if gaps_before is None else gaps_before[tr.trial_id]["rms_deg"],
            "gap_after_deg": g["rms_deg"], "overshoot_error_deg": g["overshoot_error_deg"],
            "period_error_s": g["period_error_s"], "worst_half_cycle": g["worst"],
            "criterion": None, "n_eff": None, "explanation": explanation,
        })
    return rows


def _on_frame(tr: _Trial, model: np.ndarray) -> np.ndarray:
    return np.interp(tr.t_frame, tr.t_raw, model)


def _choose_fit_trials(trials: list[_Trial], cap: int) -> tuple[list[int], list[int]]:
    """Indices of at most ``cap`` trials to fit on, the rest to evaluate only.

    Round robin over the (amplitude, first side) groups, in log order within a
    group, so that the fitted set covers both amplitudes (Norrbin's signature) and
    both sides (the neutral rudder angle's) whenever the vessel has them.
    """
    if len(trials) <= cap:
        return list(range(len(trials))), []
    groups: dict[tuple, list[int]] = {}
    for i, tr in enumerate(trials):
        groups.setdefault((tr.amp_deg, tr.first_side), []).append(i)
    queues = [list(v) for _, v in sorted(groups.items())]
    chosen: list[int] = []
    while len(chosen) < cap:
        for q in queues:
            if q and len(chosen) < cap:
                chosen.append(q.pop(0))
    chosen.sort()
    return chosen, [i for i in range(len(trials)) if i not in chosen]


def _evaluate(fit: _Fit, tr: _Trial, h: float, scale: dict) -> np.ndarray:
    """The model of ``fit`` (vessel-level parameters fixed) on a trial it was not
    fitted on: only the trial's own parameters (r0, offset, drift, wave pair) are
    fitted. Returns the model heading on the trial's logged instants [deg]."""
    prob = _Problem(fit.spec, [tr], h)
    p = fit.params()
    dr = p.get("delta_r_deg", 0.0)
    fixed = [p[nm] if not nm.startswith("r0_") else tr.r0_guess for nm in prob.tnames]
    th = np.array(fixed, dtype=float)

    def solve(theta):
        f, gcol, qcol = prob.simulate([theta])[0]
        if gcol is not None:  # the shared delta_r is a vessel parameter: fixed, not refitted
            f, gcol = f + dr * gcol, None
        return prob.solve(theta, (f, gcol, qcol))

    if prob.spec.core == "cubic":  # r0 is nonlinear there: fit it alone
        j = prob.tnames.index("r0_0")
        lo, hi, sc = _bounds(["r0_0"], scale, h)

        def res(x):
            t2 = th.copy(); t2[j] = x[0]
            return solve(t2)["resid"][0]
        sol = least_squares(res, [np.clip(th[j], lo[0], hi[0])], bounds=(lo, hi), x_scale=sc, max_nfev=20)
        th[j] = sol.x[0]
    return np.interp(tr.t_raw, tr.t, solve(th)["model"][0])


def vessel_gaps(vessel, trials) -> GapReport:
    """Model-gap workflow for one vessel.

    Parameters
    ----------
    vessel : pipeline.vessel.Vessel (lpp_m [m], speed_mps [m/s] give the starting grid)
    trials : list of (trial_id, frame, detection); only zigzag trials are used
        (detection.kind == 'zigzag'); at most MAX_FIT_TRIALS of them, covering both
        amplitudes and sides, are fitted on, the others get the final model's gap
        (one row each at the last step); frame has t [s], heading_deg [deg],
        rudder_deg [deg, + = starboard], optionally yaw_rate_deg_s, speed_mps.

    Returns
    -------
    GapReport(rows for ``model_gaps``, narrative, simulations, effects, steps)

    Raises
    ------
    IdentificationError if no zigzag trial is usable.
    """
    vid = getattr(vessel, "id", "vessel")
    zz = [(str(tid), fr, det) for tid, fr, det in trials if getattr(det, "kind", "zigzag") == "zigzag"]
    # one fit grid for the vessel: FIT_DT_S, or the coarsest logging interval if coarser
    dts = [float(np.median(np.diff(np.asarray(fr["t"], dtype=float)))) for _, fr, _ in zz if len(fr) > 1]
    h = max([FIT_DT_S] + [d for d in dts if np.isfinite(d)])
    prepared = []
    skipped = []
    speeds = []
    for trial_id, frame, det in zz:
        try:
            prepared.append(_prepare(trial_id, frame, det, h))
        except IdentificationError as exc:
            skipped.append(str(exc))
            continue
        if prepared[-1].speed_cells is not None:
            speeds.append(float(np.nanmedian(np.asarray(frame["speed_mps"], dtype=float))))
    if not prepared:
        raise IdentificationError(f"vessel {vid}: no usable zigzag trial for the model-gap workflow")
    L = float(getattr(vessel, "lpp_m", 100.0))
    U = float(getattr(vessel, "speed_mps", 7.0))
    if speeds:
        U = float(np.median(speeds))
    all_trials = prepared
    fit_idx, eval_idx = _choose_fit_trials(all_trials, MAX_FIT_TRIALS)
    prepared = [all_trials[i] for i in fit_idx]
    held = [all_trials[i] for i in eval_idx]
    K0, T0 = _base_start(prepared, L, U, h)
    rmax = max(float(np.percentile(np.abs(np.gradient(tr.heading, tr.t)), 98)) for tr in prepared)
    rmax = max(rmax, 0.05)
    scale = {"K": K0, "T": T0, "rmax": rmax}
    x0 = {"K": K0, "T": T0}
    base = _fit(_Spec(()), prepared, x0, scale, h, max_nfev=60)
    steps, final = _select(prepared, scale, base, h)

    base_gaps = _gaps(base, prepared)
    rows = _rows_for(vid, 0, "base", base, None, prepared, base_gaps, None, None,
                     "first-order Nomoto model T r' + r = K delta, K and T shared by all trials",
                     _param_json(base))
    p = base.params()
    Kp, Tp = p["K"] * L / U, p["T"] * U / L
    lines = [f"Vessel {vid}: {len(prepared)} zigzag trial(s) "
             f"({', '.join(sorted({f'{tr.amp_deg:g}/{tr.trigger_deg:g}' for tr in prepared}))}).",
             f"Base model: first-order Nomoto, K = {p['K']:.4g} ± {base.se[0]:.2g} 1/s, "
             f"T = {p['T']:.4g} ± {base.se[1]:.2g} s (K' = {Kp:.2f}, T' = {Tp:.2f}); "
             f"gap: {_gap_line(base, base_gaps)}.",
             f"  The gap concentrates {_concentration(prepared, base, base_gaps)}."]
    prev_gaps = base_gaps
    out_steps = [{"step": 0, "effect": "base", "rms_deg": _rms_all(base), "params": _param_json(base)}]
    for s, st in enumerate(steps, start=1):
        fit, name = st["fit"], st["effect"]
        info = fx.EFFECTS[name]
        g = _gaps(fit, prepared)
        pj = _param_json(fit, [q.name for q in info.params] + ["K", "T"])
        per_trial = {tr.trial_id: _trial_params(fit, i, tr) for i, tr in enumerate(prepared)}
        if info.scope == "trial":
            pj["per_trial"] = {tid: {k: v for k, v in d.items() if k in dict(info.trial_params)}
                               for tid, d in per_trial.items()}
        rows += _rows_for(vid, s, name, fit, st["before"], prepared, g, prev_gaps, st["d_bic"],
                          info.explanation, pj)
        par_txt = ", ".join(_fmt_param(q.name, fit.params()[q.name], fit.se[fit.names.index(q.name)])
                            for q in info.params)
        if info.scope == "trial":
            tp = []
            for nm, unit in info.trial_params:
                if nm == "phase_deg":
                    continue
                vals = [per_trial[tid][nm] for tid in per_trial]
                tp.append(f"{nm} per trial " + ", ".join(f"{v['value']:.3g} ± {v['se']:.2g}" for v in vals)
                          + f" {unit}")
            par_txt = ", ".join([t for t in (par_txt, "; ".join(tp)) if t])
        fp = fit.params()
        lines.append(f"Step {s}: {info.label} ({name}): {par_txt} "
                     f"[refit K = {fp['K']:.4g} 1/s, T = {fp['T']:.4g} s]; ΔBIC = {st['d_bic']:.1f}. "
                     f"{info.explanation[0].upper() + info.explanation[1:]}. "
                     f"Gap after: {_gap_line(fit, g)}.")
        out_steps.append({"step": s, "effect": name, "rms_deg": _rms_all(fit), "d_bic": st["d_bic"],
                          "params": pj, "candidates": st["candidates"]})
        prev_gaps = g
    if steps:
        lines.append(f"  Remaining gap concentrates {_concentration(prepared, final, prev_gaps)}.")
    held_sims = {}
    if held:
        last = len(steps)
        g_b, g_f = [], []
        for tr in held:
            mb = _evaluate(base, tr, h, scale)
            mf = mb if not steps else _evaluate(final, tr, h, scale)
            gb, gf = _trial_gap(tr, mb), _trial_gap(tr, mf)
            g_b.append(gb["rms_deg"]); g_f.append(gf["rms_deg"])
            held_sims[tr.trial_id] = {"base": _on_frame(tr, mb), "extended": _on_frame(tr, mf)}
            rows.append({
                "vessel_id": vid, "trial_id": tr.trial_id, "step": last,
                "effect": steps[-1]["effect"] if steps else "base",
                "model": "+".join(("base",) + final.spec.effects),
                "parameters": json.dumps({"evaluated_only": True}),
                "gap_before_deg": gb["rms_deg"] if steps else None, "gap_after_deg": gf["rms_deg"],
                "overshoot_error_deg": gf["overshoot_error_deg"], "period_error_s": gf["period_error_s"],
                "worst_half_cycle": gf["worst"], "criterion": None, "n_eff": None,
                "explanation": f"not fitted on (more than {MAX_FIT_TRIALS} zigzags): the final model "
                               "with this trial's own r0 and offset",
            })
        lines.append(f"  Fitted on {len(prepared)} of {len(all_trials)} zigzags (both amplitudes and sides); "
                     f"the other {len(held)} evaluated with the final model: heading RMS error "
                     f"{np.sqrt(np.mean(np.square(g_f))):.2f}° (base model {np.sqrt(np.mean(np.square(g_b))):.2f}°).")
    lines.append("No further significant effect." if steps else
                 "No significant effect: the base model explains the trials within the noise "
                 "(no further significant effect).")
    if skipped:
        lines.append("Skipped: " + "; ".join(skipped))
    sims = {tr.trial_id: {"base": _on_frame(tr, base.model_raw[i]), "extended": _on_frame(tr, final.model_raw[i])}
            for i, tr in enumerate(prepared)}
    sims.update(held_sims)
    return GapReport(rows=rows, narrative="\n".join(lines), simulations=sims,
                     effects=tuple(st["effect"] for st in steps), steps=out_steps)
