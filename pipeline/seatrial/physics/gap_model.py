"""The model-gap fit's problem (seatrial.physics.gap_fit fits it; docs/conventions.md §6).

Pure numpy/scipy: the per-trial fit data on the vessel's common grid (:class:`Trial`), the
model specs and fitted models (:class:`Spec`, :class:`Fit`) and the variable-projection
output-error problem (:class:`Problem`: simulation on the cells, projection of the
per-trial offsets and initial rates, the finite-difference Jacobian), with the constants
they use. Units: time [s], heading and rudder [deg], yaw rate [deg/s], K [1/s], T [s].
Split out of gap_fit.py (889 lines); the search bounds and the fit's own constants stay
there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from seatrial.physics import cells as _cells
from seatrial.physics import effects as fx

__all__ = ["DR_SPAN_REL", "Fit", "LIN_CACHE", "MAX_SUBSTEPS", "Problem", "Spec", "Trial", "trial_row"]

# the compiled cell cores (seatrial.physics._cells_fast: numba compiles or loads them from its cache
# here, once per process; the executor's workers import the stages at start, so no vessel pays for
# it). Without numba, or with SEATRIAL_CELLS_NUMPY=1, the NumPy cores run: the same numbers.
_cells.compiled_kernels()

MAX_SUBSTEPS = 16  # integrator sub-steps per fit cell (bounds the cost of a very stiff cubic)
LIN_CACHE = 4  # last residuals of the linear core kept for its finite-difference K copies (fd_map)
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
    approach: dict = field(default_factory=dict)  # straight run before the first execute (seatrial.gaps.prepare.approach_summary)
    # the wind's load shape q per cell [-] (seatrial.physics.wind.Windage.load; None: no wind logged):
    # the wind acts as the rudder offset G q, G the wind candidate's gain [deg]
    wind_load: np.ndarray | None = None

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
            return "cubic"  # exponential integrator (cells.etd_cells), nonlinear in r0 and delta_r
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
    # the optimiser's parameters theta (Spec.theta_names order), their covariance (the projected
    # Jacobian's, scaled like ``se``) and the scales of the search: for correlations, combinations
    # and profile intervals (seatrial.physics.gap_fit.profile_interval)
    theta_names: list = field(default_factory=list)
    theta: np.ndarray | None = None
    cov: np.ndarray | None = None
    scale: dict = field(default_factory=dict)
    h: float = 1.0
    estimates: dict | None = None  # seatrial.gaps.estimates.estimates(), computed once per fit

    def params(self) -> dict[str, float]:
        return dict(zip(self.names, self.x[:len(self.names)]))


def trial_row(col: np.ndarray, i: int, n: int) -> np.ndarray:
    """Trial i's first n values of a column: shared by all trials (1-D) or per trial (2-D).

    Parameters
    ----------
    col : ndarray
        The column [unit of the column]: 1-D (shared) or 2-D (trials x samples).
    i : int
        The trial's index [-].
    n : int
        Its number of values [-].

    Returns
    -------
    ndarray
        The trial's first ``n`` values [unit of the column].
    """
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
                if tr.speed_cells is None:
                    raise ValueError(f"trial {tr.trial_id}: the speed_loss effect needs the trial's speed (speed_cells)")
                S[i, :tr.n - 1] = tr.speed_cells
                S[i, tr.n - 1:] = tr.speed_cells[-1]
            self.S = S
        self.W = None  # the wind load per cell (N, m - 1), zero beyond a trial's end or where not logged
        if "wind" in spec.effects:
            self.W = np.zeros((self.N, self.m - 1))
            for i, tr in enumerate(trials):
                if tr.wind_load is not None:
                    self.W[i, :tr.n - 1] = tr.wind_load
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
    def _inputs(self, tau: float, wind_gain: float = 0.0) -> np.ndarray:
        """The input per cell [deg]: the rudder's cell means delayed by ``tau`` [s], plus the wind's
        rudder-equivalent offset ``wind_gain`` * W (the wind is not delayed)."""
        u = self._rudder(tau)
        return u + wind_gain * self.W if self.W is not None and wind_gain != 0.0 else u

    def _rudder(self, tau: float) -> np.ndarray:
        if tau == 0.0:
            return self.U
        U = self._tau_cache.get(tau)
        if U is None:
            if self._cum is None:  # the rudder's running integral: the same for every delay
                self._cum = [_cells.cumulative_integral(tr.t_raw, tr.rudder_raw) for tr in self.trials]
            U = np.zeros((self.N, self.m - 1))
            for i, tr in enumerate(self.trials):
                U[i, :tr.n - 1] = _cells.cell_average(tr.t, tr.t_raw, tr.rudder_raw, tau, cum=self._cum[i])
            if len(self._tau_cache) > 64:
                self._tau_cache.clear()
            self._tau_cache[tau] = U
        return U

    def _lti_input(self, tau: float, wind_gain: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Input rows of the linear core (trials, then the delta_r and r0 columns' inputs -1
        and 0) and their running sums; kept for the last delay and wind gain (every K, T of a
        fit without a dead time or wind reuses them)."""
        if self._lti_cache is None or self._lti_cache[0] != (tau, wind_gain):
            u = self._inputs(tau, wind_gain)
            X = np.concatenate([u, np.full((1, self.m - 1), -1.0), np.zeros((1, self.m - 1))])
            self._lti_cache = ((tau, wind_gain), X, np.cumsum(X, axis=-1))
        return self._lti_cache[1], self._lti_cache[2]

    def _n_sub(self, K, T, alpha) -> int:
        """Sub-steps per cell of the exponential integrator (cells.etd_cells).

        Its linear part is exact, so only the cubic's stiffness counts: the local
        rate 3 alpha r^2 / T. ETDRK2's heading error grows with the square of the
        sub-step: 0.1 of that time constant keeps it below ~0.008 deg over a 480 s
        20/20 zigzag with alpha = 0.3 (measured, tests/physics/test_effects.py); the coarse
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
                X, cs = self._lti_input(float(p.get("tau_s", 0.0)), float(p.get("wind_gain_deg", 0.0)))
                K, T = p["K"], p["T"]
                if "T2_s" in p:
                    psi, _ = _cells.simulate_cells_second_order(self.h, X, K, T, p["T2_s"], p["T3_s"], r0, cs)
                else:
                    psi, _ = _cells.simulate_cells(self.h, X, K, T, r0, cs)
                out.append((psi[:self.N], psi[self.N] if self.shared_dr else None, psi[self.N + 1]))
            return out
        if core == "ltv":
            return self._simulate_ltv(P)
        # cubic core: one integrator batch for all copies of theta (trials x copies)
        rows_u, rows_r0, Ks, Ts, als, g = [], [], [], [], [], []
        # course instability: T r' - r + alpha r^3 = K u is Norrbin's form with K, T, alpha negated
        sgn = -1.0 if "course_instability" in self.spec.effects else 1.0
        for p in P:
            u = self._inputs(float(p.get("tau_s", 0.0)), float(p.get("wind_gain_deg", 0.0)))
            rows_u.append(u - p.get("delta_r_deg", 0.0))
            rows_r0.append(np.array([p[f"r0_{i}"] for i in range(self.N)]))
            Ks.append(np.full(self.N, sgn * p["K"])); Ts.append(np.full(self.N, sgn * p["T"]))
            als.append(np.full(self.N, sgn * p["alpha_s2_deg2"]))
            if "speed_loss" in self.spec.effects:
                g.append(self.S ** p["exponent"])
        K, T, al = np.concatenate(Ks), np.concatenate(Ts), np.concatenate(als)
        psi, _ = _cells.etd_cells(self.h, np.concatenate(rows_u), K, T, al, np.concatenate(rows_r0),
                              np.concatenate(g) if g else None, self._n_sub(np.abs(K), np.abs(T), np.abs(al)))
        return [(psi[c * self.N:(c + 1) * self.N], None, None) for c in range(len(P))]

    def _simulate_ltv(self, P):
        N, m = self.N, self.m
        rows_u, K, T, g = [], [], [], []
        for p in P:
            u = self._inputs(float(p.get("tau_s", 0.0)), float(p.get("wind_gain_deg", 0.0)))
            rows_u += [u, -np.ones((N, m - 1)), np.zeros((N, m - 1))]
            gp = self.S ** p["exponent"]
            g += [gp, gp, gp]
            K.append(np.full(3 * N, p["K"])); T.append(np.full(3 * N, p["T"]))
        r0 = np.tile(np.concatenate([np.zeros(2 * N), np.ones(N)]), len(P))
        K = np.concatenate(K); T = np.concatenate(T)
        psi, _ = _cells.etd_cells(self.h, np.concatenate(rows_u), K, T, np.zeros(K.size), r0,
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
            dr, zc, Cz, ec = self._eliminate_dr(zc, Cz, E[1], C[:, :, 1], rhs[1], ec, Ce, qcol is not None)
        if extra is not None:
            return zc, Cz, dr, B, q2, ec
        return zc, Cz, dr, B, q2

    def _eliminate_dr(self, zc: np.ndarray, Cz: np.ndarray, gc: np.ndarray, Cg: np.ndarray, g: np.ndarray,
                      ec: np.ndarray | None, Ce: np.ndarray | None, has_r0: bool
                      ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray | None]:
        """The shared delta_r step of :meth:`_project`: its coefficient from the projected
        heading ``zc`` and delta_r column ``gc`` (``g`` the column before projection, ``Cz``,
        ``Cg`` their per-trial coefficients, ``has_r0``: a per-trial r0 column comes first),
        taken out of ``zc``, ``Cz`` and of the projected extra column ``ec`` (coefficients
        ``Ce``) by the same linear map. Returns (delta_r, zc, Cz, ec)."""
        den = float(np.einsum("ij,ij->", gc, gc))
        g_all = float(np.einsum("ij,ij->", g, g))
        # with a per-trial drift and a free r0 the delta_r column -K (t - T (1 - e^(-t/T)))
        # lies in the span of each trial's own columns (docs/model_gaps.md, the twins):
        # what is left of it after their projection is round-off (its ratio gave
        # drifts of -8e8 deg/min). Every delta_r fits alike; the one taken gives the
        # smallest drifts: delta_r carries the ramp common to the trials, the drifts
        # what differs between them.
        # column of the drift after the offset
        drift_j = (1 if has_r0 else 0) + 1 if "heading_drift" in self.spec.effects else None
        in_span = den > DR_SPAN_REL * g_all
        dr = self._dr_coefficient(gc, Cg, zc, Cz, in_span, den, drift_j)
        zc = zc - dr * gc
        Cz = Cz - dr * Cg
        if ec is not None and Ce is not None:  # (both set when extra is given) the same linear map as for z
            de = self._dr_coefficient(gc, Cg, ec, Ce, in_span, den, drift_j)
            ec = ec - de * gc
        return dr, zc, Cz, ec

    @staticmethod
    def _dr_coefficient(gc: np.ndarray, Cg: np.ndarray, y: np.ndarray, Cy: np.ndarray, in_span: bool,
                        den: float, drift_j: int | None) -> float:
        """The delta_r coefficient of one projected column ``y`` (coefficients ``Cy``): its
        least-squares ratio to ``gc`` (``den`` = gc . gc) while the projected delta_r column is
        not round-off (``in_span``: above DR_SPAN_REL of its norm); else the one that gives the
        smallest drifts (column ``drift_j``), or 0 without a drift."""
        if in_span:
            return float(np.einsum("ij,ij->", gc, y)) / den
        if drift_j is not None:
            cg = Cg[:, drift_j]
            den_d = float(cg @ cg)
            return float(Cy[:, drift_j] @ cg) / den_d if den_d > 0 else 0.0
        return 0.0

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
