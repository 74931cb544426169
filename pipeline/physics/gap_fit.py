"""Numerical core of the model-gap fit (seatrial.gaps, docs/conventions.md §6).

Pure numpy/scipy, no rows or narrative: the per-trial fit data on the vessel's
common grid (:class:`Trial`), the model specs and the variable-projection
output-error problem (:class:`Spec`, :class:`Problem`), the fit itself
(:func:`fit_model`, coarse grid then polish; :func:`base_start`, :func:`start_for`,
:func:`_wave_period_scan`), the whitening used for BIC selection (:func:`_tau_int`,
:func:`noise_q`, :func:`whiten`) and the evaluation of a fitted model on a trial
it was not fitted on (:func:`evaluate`). Units: time [s], heading and rudder
[deg], yaw rate [deg/s], K [1/s], T [s].

The stage (trial preparation, selection loop, ``model_gaps`` rows, narrative) is
:mod:`seatrial.gaps`, which re-exports the constants below.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from seatrial.physics import cells as _cells
from seatrial.physics import effects as fx

# the compiled cell cores (seatrial.physics._cells_fast: numba compiles or loads them from its cache
# here, once per process; the executor's workers import the stages at start, so no vessel pays for
# it). Without numba, or with SEATRIAL_CELLS_NUMPY=1, the NumPy cores run: the same numbers.
_cells._kernels()
# least_squares' ``workers`` map (scipy >= 1.16; pyproject allows 1.13): without it every
# forward-difference copy is simulated (the same Jacobian to round-off, see Problem.fd_map)
_LSQ_WORKERS = "workers" in inspect.signature(least_squares).parameters

MIN_RSS_REDUCTION = 0.05  # below this a "significant" step is fitting quantisation structure (measured)
MAX_SUBSTEPS = 16  # integrator sub-steps per fit cell (bounds the cost of a very stiff cubic)
COARSE_MAX_S = 4.0  # largest cell [s] of the coarse grid the integrator cores (Norrbin, speed loss) are fitted on (at most T/15)
POLISH_NFEV = 3  # evaluations on the common grid after a coarse-grid fit
LIN_CACHE = 4  # last residuals of the linear core kept for its finite-difference K copies (fd_map)
# Bounds of the search (docs/model_gaps.md "Bounds"): nondimensional, K' = K L/U, T' = T U/L,
# alpha r_max^2 (cubic over linear damping at the largest measured yaw rate).
K_PRIME_BOUNDS = (0.01, 100.0)
T_PRIME_BOUNDS = (0.02, 200.0)
ALPHA_R2_BOUNDS = (-0.3, 50.0)
AT_BOUND_REL = 1e-3  # a parameter within this fraction of a bound (or of its scale) is "at the bound"
DR_SPAN_REL = 1e-9  # delta_r column left after the per-trial projection, relative: below it delta_r is in their span


# ----------------------------------------------------------------------------- data


@dataclass
class Trial:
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
    approach: dict = field(default_factory=dict)  # straight run before the first execute (seatrial.gaps._approach)

    @property
    def n(self) -> int:
        return self.t.size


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
class Spec:
    effects: tuple[str, ...]

    def vessel_params(self) -> list[str]:
        names = ["K", "T"]
        for e in self.effects:
            names += [p.name for p in fx.EFFECTS[e].params]
        return names

    @property
    def core(self) -> str:
        if "nonlinear_damping" in self.effects or "course_instability" in self.effects:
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
class Fit:
    spec: Spec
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
    polished: bool = True  # False: coarse-grid optimum only (see fit_model)
    rms_raw: float = float("nan")  # heading RMS error at the full logged rate
    at_bound: dict = field(default_factory=dict)  # vessel parameter -> "lower" / "upper" (not identified)

    def params(self) -> dict[str, float]:
        return dict(zip(self.names, self.x[:len(self.names)]))


def search_bounds(names: list[str], scale: dict, h: float,
            unstable: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper bounds and scales of the search (docs/model_gaps.md "Bounds").

    K and T from nondimensional ranges (K_PRIME_BOUNDS, T_PRIME_BOUNDS with
    ``scale["L_over_U"]`` [s]); Norrbin's alpha from ALPHA_R2_BOUNDS over r_max^2
    (``unstable``: course instability, alpha >= 0: only the cubic holds the yaw rate)."""
    lo, hi, sc = [], [], []
    rmax = scale["rmax"]
    lu = float(scale.get("L_over_U", 15.0))
    for nm in names:
        if nm == "K":
            b = (K_PRIME_BOUNDS[0] / lu, K_PRIME_BOUNDS[1] / lu, scale["K"])
        elif nm == "T":
            b = (T_PRIME_BOUNDS[0] * lu, T_PRIME_BOUNDS[1] * lu, scale["T"])
        elif nm == "alpha_s2_deg2":
            b = ((0.0 if unstable else ALPHA_R2_BOUNDS[0]) / rmax ** 2, ALPHA_R2_BOUNDS[1] / rmax ** 2,
                 1.0 / rmax ** 2)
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


class Problem:
    """One model spec on one vessel's trials: simulation, projection, residuals."""

    def __init__(self, spec: Spec, trials: list[Trial], h: float, sub_frac: float = 0.1):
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
        self._cum: list[np.ndarray] | None = None
        self._lti_cache: tuple | None = None
        self._const_basis: np.ndarray | None = None
        self.jac_bounds: tuple | None = None  # (lo, hi, sc): residual() also computes the Jacobian
        self._jcache: tuple | None = None
        self._last_jac: tuple | None = None  # (theta, J, f0) of jac(with_f0=True)
        self._lin_cache: list = []  # linear core: (theta, residual, projected forced heading), fd_map
        self._iK = self.tnames.index("K") if spec.core == "lti" else None
        self._mask = np.zeros((self.N, self.m))
        self._heading = np.zeros((self.N, self.m))
        for i, tr in enumerate(trials):
            self._mask[i, :tr.n] = 1.0
            self._heading[i, :tr.n] = tr.heading
        # every trial's grid is a prefix of the longest one's (t = k h from 0)
        self._tmax = trials[int(np.argmax(self.sizes))].t
        self._bmask = self._mask.astype(bool)
        self._equal_sizes = len(set(self.sizes)) == 1
        self._size_groups = [(n, np.flatnonzero(np.asarray(self.sizes) == n)) for n in sorted(set(self.sizes))]

    # --- simulation (batched over copies of theta) ---------------------------------
    def _inputs(self, tau: float) -> np.ndarray:
        if tau == 0.0:
            return self.U
        U = self._tau_cache.get(tau)
        if U is None:
            if self._cum is None:  # the rudder's running integral: the same for every delay
                self._cum = [fx.cumulative_integral(tr.t_raw, tr.rudder_raw) for tr in self.trials]
            U = np.zeros((self.N, self.m - 1))
            for i, tr in enumerate(self.trials):
                U[i, :tr.n - 1] = fx.cell_average(tr.t, tr.t_raw, tr.rudder_raw, tau, cum=self._cum[i])
            if len(self._tau_cache) > 64:
                self._tau_cache.clear()
            self._tau_cache[tau] = U
        return U

    def _lti_input(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Input rows of the linear core (trials, then the delta_r and r0 columns' inputs -1
        and 0) and their running sums; kept for the last delay (every K, T of a fit without a
        dead time reuses them)."""
        if self._lti_cache is None or self._lti_cache[0] != tau:
            u = self._inputs(tau)
            X = np.concatenate([u, np.full((1, self.m - 1), -1.0), np.zeros((1, self.m - 1))])
            self._lti_cache = (tau, X, np.cumsum(X, axis=-1))
        return self._lti_cache[1], self._lti_cache[2]

    def _n_sub(self, K, T, alpha) -> int:
        """Sub-steps per cell of the exponential integrator (fx.etd_cells).

        Its linear part is exact, so only the cubic's stiffness counts: the local
        rate 3 alpha r^2 / T. ETDRK2's heading error grows with the square of the
        sub-step: 0.1 of that time constant keeps it below ~0.008 deg over a 480 s
        20/20 zigzag with alpha = 0.3 (measured, tests/test_effects.py); the coarse
        search of :func:`fit_model` uses 1.0 (stable, ~1 deg there: it only has to find the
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
            r0 = np.zeros(self.N + 2)
            r0[-1] = 1.0  # rows: trials (forced), delta_r column, r0 column
            for p in P:
                X, cs = self._lti_input(float(p.get("tau_s", 0.0)))
                K, T = p["K"], p["T"]
                if "T2_s" in p:
                    psi, _ = fx.simulate_cells_second_order(self.h, X, K, T, p["T2_s"], p["T3_s"], r0, cs)
                else:
                    psi, _ = fx.simulate_cells(self.h, X, K, T, r0, cs)
                out.append((psi[:self.N], psi[self.N] if self.shared_dr else None, psi[self.N + 1]))
            return out
        if core == "ltv":
            return self._simulate_ltv(P)
        # cubic core: one integrator batch for all copies of theta (trials x copies)
        rows_u, rows_r0, K, T, al, g = [], [], [], [], [], []
        # course instability: T r' - r + alpha r^3 = K u is Norrbin's form with K, T, alpha negated
        sgn = -1.0 if "course_instability" in self.spec.effects else 1.0
        for p in P:
            u = self._inputs(float(p.get("tau_s", 0.0)))
            rows_u.append(u - p.get("delta_r_deg", 0.0))
            rows_r0.append(np.array([p[f"r0_{i}"] for i in range(self.N)]))
            K.append(np.full(self.N, sgn * p["K"])); T.append(np.full(self.N, sgn * p["T"]))
            al.append(np.full(self.N, sgn * p["alpha_s2_deg2"]))
            if "speed_loss" in self.spec.effects:
                g.append(self.S ** p["exponent"])
        K, T, al = np.concatenate(K), np.concatenate(T), np.concatenate(al)
        psi, _ = fx.etd_cells(self.h, np.concatenate(rows_u), K, T, al, np.concatenate(rows_r0),
                              np.concatenate(g) if g else None, self._n_sub(np.abs(K), np.abs(T), np.abs(al)))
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
    def _basis(self, theta: dict) -> np.ndarray:
        """The linear columns shared by every trial on the common grid t = k h, (m, p): the
        heading offset, the drift t / 60 (coefficient in deg/min), the wave sine and cosine;
        not masked (trial i uses its first n_i rows: the grids are prefixes of the longest)."""
        if self._const_basis is None:
            cols = [np.ones(self.m)]
            if "heading_drift" in self.spec.effects:
                cols.append(self._tmax / 60.0)  # coefficient = drift [deg/min]
            self._const_basis = np.column_stack(cols)
        if "wave_yaw" not in self.spec.effects:
            return self._const_basis
        w = 2 * np.pi / theta["period_s"]
        return np.column_stack([self._const_basis, np.sin(w * self._tmax), np.cos(w * self._tmax)])

    def _gram(self, B: np.ndarray) -> np.ndarray:
        """Per trial the Gram matrix of its first n_i rows of B (m, p): (N, p, p), one product
        per distinct trial length."""
        G = np.empty((self.N, B.shape[1], B.shape[1]))
        for n, idx in self._size_groups:
            Bn = B[:n]
            G[idx] = Bn.T @ Bn
        return G

    def _project(self, theta: np.ndarray, sim, extra: np.ndarray | None = None):
        """The variable projection for one theta (see :meth:`solve`): returns the projected
        residual (N, m) (zero beyond each trial's end), the per-trial coefficients (N, p), the
        shared delta_r, the basis (m, p) and the per-trial r0 column (N, m) or None.

        Every linear column but a per-trial r0 response (speed loss) is one row shared by
        all trials, so the Gram matrices and right-hand sides are products with that basis
        (the same sums as the per-trial design, without building it)."""
        p = dict(zip(self.tnames, theta))
        f, gcol, qcol = sim
        mask = self._mask
        B = self._basis(p)
        q2 = None
        if qcol is not None:
            if qcol.ndim == 1:
                B = np.column_stack([qcol, B])  # the r0 response: the same row for every trial
            else:
                q2 = qcol if self._equal_sizes else qcol * mask
        full = self._equal_sizes  # every trial on the whole grid: the masks are all ones (x * 1.0 == x)
        z = self._heading - f if full else (self._heading - f) * mask
        rhs = [z]
        if gcol is not None:
            g = np.broadcast_to(gcol, f.shape) if gcol.ndim == 1 else gcol
            rhs.append(g if full else g * mask)
        if extra is not None:  # projected like z (the linear core's forced heading: see fd_map)
            rhs.append(extra if full else extra * mask)
        G = self._gram(B)
        R = np.stack([r @ B for r in rhs], axis=-1)  # (N, p, 1 or 2)
        if q2 is not None:
            qB = q2 @ B
            G = np.concatenate([np.concatenate([np.einsum("ij,ij->i", q2, q2)[:, None, None], qB[:, None, :]], axis=2),
                                np.concatenate([qB[:, :, None], G], axis=2)], axis=1)
            R = np.concatenate([np.stack([np.einsum("ij,ij->i", q2, r) for r in rhs], axis=-1)[:, None, :], R], axis=1)
        try:
            C = np.linalg.solve(G, R)
        except np.linalg.LinAlgError:
            A = self._design(B, q2)
            C = np.stack([np.linalg.lstsq(A[i], np.stack([r[i, :n] for r in rhs], axis=-1), rcond=None)[0]
                          for i, n in enumerate(self.sizes)])
        E = []
        for c, r in enumerate(rhs):
            Cc = C[:, :, c]
            fitted = Cc @ B.T if q2 is None else Cc[:, 1:] @ B.T
            if not full:
                fitted *= mask
            if q2 is not None:
                fitted += Cc[:, :1] * q2
            E.append(r - fitted)
        zc, Cz = E[0], C[:, :, 0]
        ec, Ce = (E[-1], C[:, :, -1]) if extra is not None else (None, None)
        dr = 0.0
        if gcol is not None:
            gc, Cg = E[1], C[:, :, 1]
            den = float(np.einsum("ij,ij->", gc, gc))
            g_all = float(np.einsum("ij,ij->", rhs[1], rhs[1]))
            drift_j = None
            if den > DR_SPAN_REL * g_all:
                dr = float(np.einsum("ij,ij->", gc, zc)) / den
            elif "heading_drift" in self.spec.effects:
                # with a per-trial drift and a free r0 the delta_r column -K (t - T (1 - e^(-t/T)))
                # lies in the span of each trial's own columns (docs/model_gaps.md, the twins):
                # what is left of it after their projection is round-off (its ratio gave
                # drifts of -8e8 deg/min). Every delta_r fits alike; the one taken gives the
                # smallest drifts: delta_r carries the ramp common to the trials, the drifts
                # what differs between them.
                drift_j = (0 if qcol is None else 1) + 1  # column of the drift after the offset
                cg = Cg[:, drift_j]
                den_d = float(cg @ cg)
                dr = float(Cz[:, drift_j] @ cg) / den_d if den_d > 0 else 0.0
            else:
                dr = 0.0
            zc = zc - dr * gc
            Cz = Cz - dr * Cg
            if ec is not None:  # the same linear map as for z
                if den > DR_SPAN_REL * g_all:
                    de = float(np.einsum("ij,ij->", gc, ec)) / den
                elif drift_j is not None:
                    de = float(Ce[:, drift_j] @ Cg[:, drift_j]) / den_d if den_d > 0 else 0.0
                else:
                    de = 0.0
                ec = ec - de * gc
        if extra is not None:
            return zc, Cz, dr, B, q2, ec
        return zc, Cz, dr, B, q2

    def _design(self, B: np.ndarray, q2: np.ndarray | None) -> list[np.ndarray]:
        """Per trial its design matrix (n_i, p): [r0 response,] offset[, drift][, sin, cos]."""
        if q2 is None:
            return [B[:n] for n in self.sizes]
        return [np.column_stack([q2[i, :n], B[:n]]) for i, n in enumerate(self.sizes)]

    def _flat(self, zc: np.ndarray) -> np.ndarray:
        """Trial rows of an (N, m) array, concatenated (each trial's first n_i values)."""
        return zc.reshape(-1) if self._equal_sizes else zc[self._bmask]

    def solve(self, theta: np.ndarray, sim) -> dict:
        """Linear parameters for one theta; residuals and model per trial.

        Per trial the few columns A (r0 response, offset, drift, wave pair) are
        projected out through their Gram matrix (at most 5 x 5, columns of order
        one: well conditioned), all trials in one batched solve on the common grid
        (zero-padded beyond each trial's end, which adds nothing to the sums); the
        shared delta_r column last, over all trials.
        """
        zc, Cz, dr, B, q2 = self._project(theta, sim)
        gcol = sim[1]
        resid, model = [], []
        for i, tr in enumerate(self.trials):
            e = zc[i, :tr.n]
            resid.append(e); model.append(tr.heading - e)
        return {"resid": resid, "model": model, "coef": list(Cz), "dr": dr, "B": self._design(B, q2),
                "gcol": gcol}

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """Residuals at theta (all trials, concatenated). With ``jac_bounds`` set (integrator
        cores), the finite-difference copies are simulated in the same batch and the Jacobian
        kept for the :meth:`jac` call that least_squares makes at an accepted point: the
        integrator's cost is its loop over cells, nearly the same for 5 copies as for one, so
        this saves one integration per accepted step. Bit-identical to the separate calls
        (same sub-steps, rows integrated independently); skipped when the copies would need
        other sub-steps than theta alone."""
        self._jcache = None
        if self.jac_bounds is not None and self.spec.core != "lti":
            groups, steps, copies = self._fd_copies(theta, *self.jac_bounds)
            if self.spec.core != "cubic" or self._n_sub_of([theta]) == self._n_sub_of(copies):
                last, self._last_jac = self._last_jac, None
                if last is not None and np.array_equal(last[0], theta):  # fit_model's check at th0
                    self._jcache = (theta.copy(), last[1])
                    return last[2].copy()
                J, f0 = self._fd_jac(theta, groups, steps, copies, self.simulate(copies))
                self._jcache = (theta.copy(), J)
                return f0
        sim = self.simulate([theta])[0]
        if self.spec.core != "lti":
            return self._flat(self._project(theta, sim)[0])
        zc, *_, pf = self._project(theta, sim, extra=sim[0])
        res = self._flat(zc)
        self._lin_cache = [c for c in self._lin_cache[-(LIN_CACHE - 1):] if not np.array_equal(c[0], theta)]
        self._lin_cache.append((theta.copy(), res, self._flat(pf)))
        return res

    def fd_map(self, fun, thetas):
        """The ``workers`` map of least_squares' forward differences (linear core): the copy
        that moves only K is not simulated. The linear core's forced heading f and its delta_r
        column are proportional to K, its r0 column does not depend on K, and delta_r's
        projection does not depend on the scale of its column, so the residual at K + dK is
        ``res - (dK / K) P f`` with ``P f`` the projected forced heading kept by
        :meth:`residual` at the point of the Jacobian (equal to re-simulating to round-off).
        Every other copy is ``fun(theta)``."""
        out = []
        iK = self._iK
        for th in thetas:
            hit = None
            if iK is not None:
                for c in reversed(self._lin_cache):
                    # only K differs (every other element equal; a NaN equals nothing, as in array_equal)
                    if c[0].shape == th.shape and th[iK] != c[0][iK]:
                        d = th != c[0]
                        d[iK] = False
                        if not d.any():
                            hit = c
                            break
            if hit is None:
                out.append(fun(th))
            else:
                K0 = hit[0][self._iK]
                out.append(hit[1] - ((th[self._iK] - K0) / K0) * hit[2])
        return out

    def _n_sub_of(self, thetas: list[np.ndarray]) -> int:
        """Sub-steps :meth:`simulate` uses for a batch of copies (cubic core)."""
        P = [dict(zip(self.tnames, th)) for th in thetas]
        K = np.array([abs(p["K"]) for p in P]); T = np.array([abs(p["T"]) for p in P])
        al = np.array([abs(p["alpha_s2_deg2"]) for p in P])
        return self._n_sub(K, T, al)

    def _fd_copies(self, theta, lo, hi, sc):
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
        return groups, steps, copies

    def jac(self, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray, sc: np.ndarray,
            with_f0: bool = False):
        """Forward differences, all copies of theta simulated in one batch (or the Jacobian
        :meth:`residual` computed at this theta)."""
        jc, self._jcache = self._jcache, None
        if jc is not None and not with_f0 and np.array_equal(jc[0], theta):
            return jc[1]
        groups, steps, copies = self._fd_copies(theta, lo, hi, sc)
        J, f0 = self._fd_jac(theta, groups, steps, copies, self.simulate(copies))
        if with_f0:  # the same batch as residual(theta) makes with these bounds: kept for it
            self._last_jac = (theta.copy(), J, f0)
            return J, f0
        return J

    def _fd_jac(self, theta, groups, steps, copies, sims):
        f0 = self._flat(self._project(theta, sims[0])[0])
        J = np.zeros((f0.size, theta.size))
        offs = np.concatenate([[0], np.cumsum(self.sizes)])
        for grp, st, sim, th in zip(groups, steps, sims[1:], copies[1:]):
            d = self._flat(self._project(th, sim)[0]) - f0
            if len(grp) == 1:
                J[:, grp[0]] = d / st[grp[0]]
            else:
                for i, j in enumerate(grp):
                    J[offs[i]:offs[i + 1], j] = d[offs[i]:offs[i + 1]] / st[j]
        return J, f0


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


def noise_q(resid: list[np.ndarray], h: float) -> float:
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


def whiten(resid: list[np.ndarray], q: float) -> tuple[float, float]:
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


def _coarse_factor(spec: Spec, trials: list[Trial], x0: dict, h: float) -> int:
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


def _coarsen(tr: Trial, f: int) -> Trial:
    """The trial on every f-th node of its grid; cell means averaged exactly."""
    nc = (tr.n - 1) // f + 1
    m = (nc - 1) * f
    ub = tr.ubar[:m].reshape(nc - 1, f).mean(axis=1)
    sp = None if tr.speed_cells is None else tr.speed_cells[:m].reshape(nc - 1, f).mean(axis=1)
    return Trial(tr.trial_id, tr.t[:m + 1:f], tr.heading[:m + 1:f], ub, tr.t_raw, tr.rudder_raw,
                  tr.heading_raw, sp, tr.speed_varies, tr.t_frame, tr.amp_deg, tr.trigger_deg,
                  tr.first_side, tr.r0_guess, tr.psi0, tr.hc_start, tr.hc_side)


def fit_model(spec: Spec, trials: list[Trial], x0: dict, scale: dict, h: float, max_nfev: int = 30,
         rss_ref: float | None = None) -> Fit:
    """Output-error fit of one model spec on all trials (variable projection).

    Integrator-core specs (Norrbin, speed loss) are fitted on a coarse grid (:func:`_coarse_factor`), then
    polished on the common grid. With ``rss_ref`` (the current model's RSS) the
    polish is skipped when the coarse optimum, evaluated on the common grid,
    removes less than half the RSS floor: the candidate is still scored, on that
    (conservative) RSS; :func:`seatrial.gaps._select` polishes it should it win.
    """
    prob = Problem(spec, trials, h)
    lo, hi, sc = search_bounds(prob.tnames, scale, h, "course_instability" in spec.effects)
    th0 = np.array([x0[nm] for nm in prob.tnames], dtype=float)
    th0 = np.clip(th0, lo + 1e-9 * sc, hi - 1e-9 * sc)
    f = _coarse_factor(spec, trials, x0, h)
    nfev_fine = max_nfev
    if f > 1:
        # fit on the coarse grid, then polish and score on the vessel's common grid
        # (every candidate's RSS and whitening on the same samples)
        cprob = Problem(spec, [_coarsen(tr, f) for tr in trials], f * h, sub_frac=1.0)
        cprob.jac_bounds = (lo, hi, sc)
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
        if spec.core != "lti":
            prob.jac_bounds = (lo, hi, sc)
        sol = least_squares(prob.residual, th0, jac=jac, bounds=(lo, hi), x_scale=sc, method="trf",
                            max_nfev=nfev_fine, xtol=1e-8, ftol=1e-10,
                            **({"workers": prob.fd_map} if spec.core == "lti" and _LSQ_WORKERS else {}))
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
    lin_idx = []
    col = 0
    for B in res["B"]:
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
    fit = Fit(spec, x, names, se, rss, n, k, n_eff, resid, res["model"], lin, lin_se)
    fit.polished = polished
    fit.at_bound = _at_bound(prob.tnames, th, lo, hi, sc, names)
    if "delta_r_deg" in names and "delta_r_deg" not in prob.tnames:  # projected: bounds not enforced
        dr, p = p_th["delta_r_deg"], fx.EFFECTS["neutral_rudder"].params[0]
        if not p.lower < dr < p.upper:
            fit.at_bound["delta_r_deg"] = "lower" if dr <= p.lower else "upper"
    _validate_full_rate(fit, trials)
    return fit


def _at_bound(tnames, th, lo, hi, sc, vessel_names) -> dict:
    """Vessel parameters that ended at (within AT_BOUND_REL of) a bound of the search.

    Such a value is where the search stopped, not an estimate: the data would have
    taken it further (or the model is on a ridge), and its standard error is meaningless."""
    out = {}
    for nm, v, a, b, s in zip(tnames, th, lo, hi, sc):
        if nm not in vessel_names:
            continue
        if v - a <= AT_BOUND_REL * max(abs(a), s):
            out[nm] = "lower"
        elif b - v <= AT_BOUND_REL * max(abs(b), s):
            out[nm] = "upper"
    return out


def _validate_full_rate(fit: Fit, trials: list[Trial]) -> None:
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


def base_start(trials: list[Trial], L: float, U: float, h: float) -> tuple[float, float]:
    """Coarse grid over K' = K L/U, T' = T U/L (offset and r0 projected out; cheap)."""
    prob = Problem(Spec(()), trials, h)
    best = (np.inf, 2.0 * U / L, 2.0 * L / U)
    for Kp in np.geomspace(0.3, 10.0, 7):
        for Tp in np.geomspace(0.3, 20.0, 7):
            th = np.array([Kp * U / L, Tp * L / U])
            e = prob.residual(th)
            rss = float(e @ e)
            if rss < best[0]:
                best = (rss, th[0], th[1])
    return best[1], best[2]


def start_for(cand: str, cur: Fit, trials: list[Trial], h: float, rmax: float | None = None) -> dict | None:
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
        elif p.name == "alpha_s2_deg2" and cand == "course_instability":
            # T r' - r + alpha r^3 = K delta with the current K, T: at alpha = 2 / r_max^2 its
            # secant damping (alpha r^2 - 1) r equals the current linear one at r_max
            if rmax is None:
                rmax = max(float(np.percentile(np.abs(np.gradient(tr.heading, tr.t)), 98)) for tr in trials)
            x0[p.name] = 2.0 / max(rmax, 0.05) ** 2
        elif p.name in ("alpha_s2_deg2", "exponent", "delta_r_deg"):
            x0[p.name] = 0.0
        elif p.name == "tau_s":
            x0[p.name] = 0.2
        else:
            x0[p.name] = p.x0
    return x0


def _wave_period_scan(cur: Fit, trials: list[Trial], h: float) -> float | None:
    """Period [s] whose sine/cosine pair (per trial) removes most of the current residual."""
    lo = max(2.5 * h, 2.0)
    hc = mean_half_cycle(trials)
    hi = min(60.0, 0.25 * hc) if np.isfinite(hc) else 60.0
    if hi <= lo:
        return None
    pers = np.geomspace(lo, hi, 160)
    w = 2 * np.pi / pers
    gain = np.zeros(pers.size)
    # the trials' grids are prefixes of the longest one (t = k h): one sine/cosine table for all
    ph = np.outer(w, max((tr.t for tr in trials), key=len))
    S, C = np.sin(ph), np.cos(ph)
    for tr, e in zip(trials, cur.resid):
        s, c = S[:, :tr.n], C[:, :tr.n]
        es, ec = s @ e, c @ e
        ss, cc, sc = np.einsum("ij,ij->i", s, s), np.einsum("ij,ij->i", c, c), np.einsum("ij,ij->i", s, c)
        det = ss * cc - sc ** 2
        a = (cc * es - sc * ec) / det
        b = (ss * ec - sc * es) / det
        gain += a * es + b * ec  # explained sum of squares of the least-squares pair
    return float(pers[int(np.argmax(gain))])


def mean_half_cycle(trials: list[Trial]) -> float:
    d = [np.diff(tr.t_raw[tr.hc_start]) for tr in trials if tr.hc_start.size > 1]
    d = np.concatenate(d) if d else np.array([])
    return float(np.mean(d)) if d.size else float("nan")


def evaluate(fit: Fit, tr: Trial, h: float, scale: dict) -> np.ndarray:
    """The model of ``fit`` (vessel-level parameters fixed) on a trial it was not
    fitted on: only the trial's own parameters (r0, offset, drift, wave pair) are
    fitted. Returns the model heading on the trial's logged instants [deg]."""
    prob = Problem(fit.spec, [tr], h)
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
        lo, hi, sc = search_bounds(["r0_0"], scale, h)

        def res(x):
            t2 = th.copy(); t2[j] = x[0]
            return solve(t2)["resid"][0]
        sol = least_squares(res, [np.clip(th[j], lo[0], hi[0])], bounds=(lo, hi), x_scale=sc, max_nfev=20)
        th[j] = sol.x[0]
    return np.interp(tr.t_raw, tr.t, solve(th)["model"][0])
