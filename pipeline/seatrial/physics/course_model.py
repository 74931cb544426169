"""Closed-loop identification of Nomoto's K, T from autopilot course keeping.

The direct prediction-error method (Ljung, System Identification, 2nd ed. 1999, ch. 13;
Forssell & Ljung, Automatica 35 (1999) 1215-1241): the measured rudder is the input of a
continuous-time grey box whose noise model is part of the fit, and the parameters maximise
the Gaussian likelihood of the one-step prediction errors of a Kalman filter. Under feedback
(the autopilot makes the rudder a function of the noisy heading) this is consistent when the
noise model can describe the disturbances and the data are informative (set-course changes);
output-error or least-squares fits are not (they gave K 59-97 % low on course keeping). Ship
steering precedent: Astrom & Kallstrom, Automatica 12 (1976) 9-22; Kallstrom & Astrom,
Automatica 17 (1981) 187-198.

The grey box (degrees, seconds; docs/course_keeping.md)::

    psi'  = r
    T r'  + n1 r + alpha r^3 = K (delta - delta_r + b)      Nomoto (alpha = 0, n1 = 1) or Norrbin
    b'    = -b / tau_b + sqrt(2 sigma_b^2 / tau_b) w_b        a Gauss-Markov rudder bias (a random
                                                           walk as tau_b grows: wind, current)
    xi''  + 2 zeta w0 xi' + w0^2 xi = q w_xi                  wave-frequency yaw (std sigma_xi)
    heading = psi + xi + e_psi,   rate of turn = r + xi' + e_r

The rudder is linear between samples (first-order hold, exact as in seatrial.physics.nomoto);
the model is discretised exactly (matrix exponentials, Van Loan 1978 for the noise). Norrbin's
cubic enters with the yaw rate taken from the zero-phase low-passed rate of turn (the
wave-frequency yaw removed): a pseudo-linear treatment that keeps the model linear in the
state; the slow yaw rate of course keeping is measured far better than its cube matters.

Records sampled faster than ``COARSE_DT_S`` are filtered on that grid (every m-th measurement)
with the input integrated over every fine sample: a 10 Hz record costs what a 1 Hz one does.
The likelihood is the compiled kernel of :mod:`seatrial.physics._course_fast`.

Intervals: the profile likelihood of log K and log T (the others re-optimised), reported
when they agree with the Hessian's (:data:`AGREE_FACTOR`); where they do not, the likelihood
is far from quadratic and the caller declares the stretch not informative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from scipy.signal import butter, sosfiltfilt

from seatrial.physics._course_fast import expm, kalman_loglike

__all__ = ["AGREE_FACTOR", "CHI2_95", "COARSE_DT_S", "Fit", "K_PRIME_BOUNDS", "ModelSpec", "NORRBIN_RATE_CUTOFF_HZ",
           "PARAMS", "Scale", "StretchData", "T_PRIME_BOUNDS", "Z95", "bounds", "fit", "free_params", "hessian",
           "loglike", "profile_interval", "starts", "system"]

#: the filter's sample interval: faster records are filtered on this grid [s]
COARSE_DT_S = 1.0
#: chi-square(1) 95 % quantile: the profile-likelihood interval 2 (l_max - l) <= 3.841
CHI2_95 = 3.841458820694124
Z95 = 1.959963984540054
#: the profile and Hessian half-widths (in log K, log T) agree when within this factor
AGREE_FACTOR = 1.5
#: low-pass of the rate of turn for Norrbin's cubic [Hz]: wave yaw has periods under 20 s
NORRBIN_RATE_CUTOFF_HZ = 0.05

#: parameter names, units and transforms ("log": optimised as the logarithm)
PARAMS = (
    ("K", "1/s", "log"), ("T", "s", "log"), ("delta_r", "deg", "lin"),
    ("bias_std", "deg", "log"), ("bias_tau", "s", "log"),
    ("wave_period", "s", "log"), ("wave_zeta", "-", "log"), ("wave_std", "deg", "log"),
    ("heading_noise", "deg", "log"), ("rate_noise", "deg/s", "log"), ("alpha", "s^2/deg^2", "lin"),
)
_NAMES = tuple(p[0] for p in PARAMS)


@dataclass(frozen=True)
class StretchData:
    """One course-keeping stretch on a uniform grid (degrees, seconds).

    ``t`` [s] uniform at ``dt``; ``heading_deg`` unwrapped; ``rate_deg_s`` the measured rate
    of turn (None when the record has none: heading alone is measured); ``rudder_deg``.
    Derived: the filter's grid (every ``m``-th sample) and the low-passed rate for Norrbin."""

    t: np.ndarray
    heading_deg: np.ndarray
    rudder_deg: np.ndarray
    rate_deg_s: np.ndarray | None
    dt: float
    m: int = field(init=False)
    y: np.ndarray = field(init=False, repr=False)
    rate_slow: np.ndarray = field(init=False, repr=False)
    psi_ref: float = field(init=False)

    def __post_init__(self):
        m = max(1, int(round(COARSE_DT_S / self.dt))) if self.dt < COARSE_DT_S else 1
        n = (self.t.size - 1) // m * m + 1  # whole coarse steps
        object.__setattr__(self, "m", m)
        for name in ("t", "heading_deg", "rudder_deg"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float)[:n])
        psi_ref = float(self.heading_deg[0])
        object.__setattr__(self, "psi_ref", psi_ref)
        cols = [self.heading_deg[::m] - psi_ref]
        rate = None if self.rate_deg_s is None else np.asarray(self.rate_deg_s, dtype=float)[:n]
        object.__setattr__(self, "rate_deg_s", rate)
        if rate is not None:
            cols.append(rate[::m])
        object.__setattr__(self, "y", np.ascontiguousarray(np.column_stack(cols)))
        if rate is not None and self.t.size > 30:
            sos = butter(2, NORRBIN_RATE_CUTOFF_HZ, fs=1.0 / self.dt, output="sos")
            slow = sosfiltfilt(sos, rate)
        else:
            slow = np.gradient(self.heading_deg, self.dt)
            if self.t.size > 30:
                sos = butter(2, NORRBIN_RATE_CUTOFF_HZ, fs=1.0 / self.dt, output="sos")
                slow = sosfiltfilt(sos, slow)
        object.__setattr__(self, "rate_slow", slow)

    @property
    def h(self) -> float:
        """The filter's sample interval [s]."""
        return self.m * self.dt

    @property
    def has_rate(self) -> bool:
        return self.rate_deg_s is not None

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class ModelSpec:
    """Which grey box: ``n1`` = +1 (course-stable) or -1 (course-unstable, Norrbin),
    ``norrbin`` whether alpha is fitted (else 0)."""

    n1: float = 1.0
    norrbin: bool = False

    @property
    def name(self) -> str:
        if not self.norrbin:
            return "nomoto"
        return "norrbin" if self.n1 > 0 else "norrbin_unstable"


def free_params(data: StretchData, spec: ModelSpec) -> tuple[str, ...]:
    """Names of the fitted parameters (rate noise only with a measured rate, alpha only Norrbin).

    Parameters
    ----------
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    spec : ModelSpec
        Which grey box (:class:`ModelSpec`).

    Returns
    -------
    tuple of str
        The names, in the order of :data:`PARAMS`.
    """
    return tuple(n for n in _NAMES if (n != "rate_noise" or data.has_rate) and (n != "alpha" or spec.norrbin))


def _full(theta: np.ndarray, names: tuple[str, ...]) -> dict:
    """Physical values of a transformed parameter vector."""
    out = {"alpha": 0.0, "rate_noise": math.nan}
    tr = {p[0]: p[2] for p in PARAMS}
    for v, n in zip(theta, names):
        out[n] = math.exp(v) if tr[n] == "log" else float(v)
    return out


def _foh_input(h: float, n1: float, K: float, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plant block (psi, r) over ``h``: Phi_p (2, 2) and the FOH input vectors G0, G1 (2,):
    x[k+1] = Phi_p x[k] + G0 u[k] + G1 u[k+1] for u linear between samples (Van Loan)."""
    M = np.zeros((4, 4))
    M[0, 1] = 1.0
    M[1, 1] = -n1 / T
    M[1, 2] = K / T
    M[2, 3] = 1.0 / h
    E = expm(M * h)
    ga, gb = E[:2, 2], E[:2, 3]
    return E[:2, :2], ga - gb, gb


def system(p: dict, data: StretchData, spec: ModelSpec):
    """The discrete model of parameters ``p`` (physical values).

    The state is (psi [deg], r [deg/s], b [deg], xi [deg], xi' [deg/s]) (module docstring).

    Parameters
    ----------
    p : dict
        Physical value per parameter name (units in :data:`PARAMS`).
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    spec : ModelSpec
        Which grey box (:class:`ModelSpec`).

    Returns
    -------
    Phi : ndarray
        State transition over one filter step, (5, 5) [-, in the state's units].
    c : ndarray
        The rudder's contribution to the state per step, (n, 5) [state units].
    Q : ndarray
        Process noise covariance per step, (5, 5) [state units squared].
    Z : ndarray
        Measurement matrix (heading; rate of turn when measured) [-].
    R : ndarray
        Measurement noise variances [deg^2, (deg/s)^2].
    m0 : ndarray
        Initial state mean [state units].
    P0 : ndarray
        Initial state covariance [state units squared].
    """
    K, T, n1 = p["K"], p["T"], spec.n1
    tau, sb = p["bias_tau"], p["bias_std"]
    w0 = 2.0 * math.pi / p["wave_period"]
    zeta, sx = p["wave_zeta"], p["wave_std"]
    A = np.zeros((5, 5))
    A[0, 1] = 1.0
    A[1, 1] = -n1 / T
    A[1, 2] = K / T
    A[2, 2] = -1.0 / tau
    A[3, 4] = 1.0
    A[4, 3] = -w0 * w0
    A[4, 4] = -2.0 * zeta * w0
    Qc = np.zeros((5, 5))
    Qc[2, 2] = 2.0 * sb * sb / tau
    Qc[4, 4] = 4.0 * zeta * w0 ** 3 * sx * sx
    h = data.h
    # Van Loan (1978): exp([[-A, Qc], [0, A']] h) -> Phi and Q
    V = np.zeros((10, 10))
    V[:5, :5] = -A
    V[:5, 5:] = Qc
    V[5:, 5:] = A.T
    E = expm(V * h)
    phi = E[5:, 5:].T
    Q = phi @ E[:5, 5:]
    Q = 0.5 * (Q + Q.T)
    # the input over the fine samples, accumulated per filter step
    u = data.rudder_deg - p["delta_r"]
    if spec.norrbin and p["alpha"] != 0.0:
        u = u - (p["alpha"] / K) * data.rate_slow ** 3
    m = data.m
    phi_f, g0, g1 = _foh_input(data.dt, n1, K, T)
    d0 = u[:-1] * g0[0] + u[1:] * g1[0]  # the fine steps' input effect on psi and r
    d1 = u[:-1] * g0[1] + u[1:] * g1[1]
    if m > 1:
        # accumulated over the m fine steps of a filter step: sum_j Phi_f^(m-1-j) d_j, with
        # Phi_f = [[1, beta], [0, a]], Phi_f^i = [[1, beta (1 - a^i) / (1 - a)], [0, a^i]]
        a, beta = phi_f[1, 1], phi_f[0, 1]
        w = a ** np.arange(m - 1, -1, -1)
        D0, D1 = d0.reshape(-1, m), d1.reshape(-1, m)
        c1 = D1 @ w
        s1 = D1.sum(axis=1)
        c0 = D0.sum(axis=1) + (beta / (1.0 - a)) * (s1 - c1) if a != 1.0 else D0.sum(axis=1)
        d = np.column_stack((c0, c1))
    else:
        d = np.column_stack((d0, d1))
    c = np.zeros((data.y.shape[0], 5))
    c[:-1, :2] = d
    if data.has_rate:
        Z = np.array([[1.0, 0, 0, 1.0, 0], [0, 1.0, 0, 0, 1.0]])
        R = np.array([p["heading_noise"] ** 2, p["rate_noise"] ** 2])
    else:
        Z = np.array([[1.0, 0, 0, 1.0, 0]])
        R = np.array([p["heading_noise"] ** 2])
    m0 = np.zeros(5)
    m0[0] = data.y[0, 0]
    m0[1] = data.y[0, 1] if data.has_rate else 0.0
    P0 = np.diag([1.0, 0.05 ** 2 + (0.1 if not data.has_rate else 0.0) ** 2, sb * sb, sx * sx,
                  (w0 * sx) ** 2])
    return phi, c, Q, Z, R, m0, P0


def loglike(theta: np.ndarray, data: StretchData, spec: ModelSpec, names: tuple[str, ...]) -> float:
    """Log-likelihood of the transformed parameters ``theta`` (order ``names``).

    Parameters
    ----------
    theta : ndarray
        The transformed parameters: log of the physical value (units in :data:`PARAMS`);
        delta_r [deg] and alpha [s^2/deg^2] as they are.
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    spec : ModelSpec
        Which grey box (:class:`ModelSpec`).
    names : tuple of str
        The fitted parameters, in order (:func:`free_params`).

    Returns
    -------
    float
        The Gaussian log-likelihood of the one-step prediction errors; -inf where the model
        cannot be built [-].
    """
    p = _full(theta, names)
    try:
        phi, c, Q, Z, R, m0, P0 = system(p, data, spec)
    except (ValueError, OverflowError, np.linalg.LinAlgError):
        return -math.inf
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(c)) and np.all(np.isfinite(Q))):
        return -math.inf
    return kalman_loglike(phi, c, Q, Z, R, data.y, m0, P0)


# --------------------------------------------------------------------------- bounds and starts

@dataclass(frozen=True)
class Scale:
    """L [m] and U [m/s] of the stretch: the bounds of K, T in K' = K L/U, T' = T U/L."""

    lpp_m: float
    speed_mps: float

    @property
    def lv(self) -> float:
        return self.lpp_m / self.speed_mps


#: search bounds (physical): K' and T' as identify.K_PRIME_RANGE / T_PRIME_ABS_RANGE
K_PRIME_BOUNDS = (0.05, 20.0)
T_PRIME_BOUNDS = (0.05, 50.0)


def bounds(names: tuple[str, ...], data: StretchData, scale: Scale) -> list[tuple[float, float]]:
    """Bounds of the transformed parameters (docs/course_keeping.md "Bounds").

    Parameters
    ----------
    names : tuple of str
        The fitted parameters, in order (:func:`free_params`).
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    scale : Scale
        L [m] and U [m/s] of the stretch (:class:`Scale`).

    Returns
    -------
    list of tuple of float
        (lower, upper) per name: log of the physical value (units in :data:`PARAMS`);
        delta_r [deg] and alpha [s^2/deg^2] as they are.
    """
    lv = scale.lv
    b = {
        "K": (math.log(K_PRIME_BOUNDS[0] / lv), math.log(K_PRIME_BOUNDS[1] / lv)),
        "T": (math.log(T_PRIME_BOUNDS[0] * lv), math.log(T_PRIME_BOUNDS[1] * lv)),
        "delta_r": (-10.0, 10.0),
        "bias_std": (math.log(1e-3), math.log(30.0)),
        "bias_tau": (math.log(5.0), math.log(1e5)),
        "wave_period": (math.log(max(2.5 * data.h, 2.0)), math.log(40.0)),
        "wave_zeta": (math.log(0.005), math.log(1.0)),
        "wave_std": (math.log(1e-4), math.log(20.0)),
        "heading_noise": (math.log(1e-3), math.log(5.0)),
        "rate_noise": (math.log(1e-4), math.log(2.0)),
        "alpha": (0.0, 50.0 / max(float(np.percentile(np.abs(data.rate_slow), 98)), 1e-3) ** 2),
    }
    return [b[n] for n in names]


def _wave_start(data: StretchData) -> tuple[float, float]:
    """Period [s] and std [deg] of the wave-frequency heading (band 4-25 s) from its spectrum."""
    y = data.y[:, 0]
    h = data.h
    if y.size < 64:
        return 9.0, 0.1
    hp = y - sosfiltfilt(butter(2, 1.0 / 30.0, fs=1.0 / h, output="sos"), y)
    f = np.fft.rfftfreq(hp.size, h)
    sp = np.abs(np.fft.rfft(hp)) ** 2
    band = (f > 1.0 / 25.0) & (f < min(1.0 / 4.0, 0.4 / h))
    if not band.any():
        return 9.0, float(np.std(hp)) + 1e-3
    fpk = f[band][int(np.argmax(sp[band]))]
    return float(1.0 / fpk), float(np.std(hp)) + 1e-3


def starts(names: tuple[str, ...], data: StretchData, scale: Scale, spec: ModelSpec,
           kt_guesses: list[tuple[float, float]] | None = None) -> list[np.ndarray]:
    """Start vectors: the guesses of (K', T') given (the vessel's zigzags, hull-form typical).

    Parameters
    ----------
    names : tuple of str
        The fitted parameters, in order (:func:`free_params`).
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    scale : Scale
        L [m] and U [m/s] of the stretch (:class:`Scale`).
    spec : ModelSpec
        Which grey box (:class:`ModelSpec`).
    kt_guesses : list of tuple of float or None
        (K', T') pairs to start from [-].

    Returns
    -------
    list of ndarray
        Start vectors of the transformed parameters, order ``names``: log of the physical
        value (units in :data:`PARAMS`); delta_r [deg] and alpha [s^2/deg^2] as they are.
    """
    lv = scale.lv
    period, wstd = _wave_start(data)
    noise = max(float(np.std(np.diff(data.y[:, 0], 2))) / math.sqrt(6.0), 0.01)
    guesses = list(kt_guesses or []) + [(2.0, 2.5), (1.5, 5.0)]
    out = []
    for kp, tp in guesses:
        p = {"K": kp / lv, "T": tp * lv, "delta_r": float(np.median(data.rudder_deg)), "bias_std": 0.5,
             "bias_tau": 100.0, "wave_period": period, "wave_zeta": 0.1, "wave_std": wstd,
             "heading_noise": noise, "rate_noise": 0.01, "alpha": 0.0}
        tr = {q[0]: q[2] for q in PARAMS}
        out.append(np.array([math.log(p[n]) if tr[n] == "log" else p[n] for n in names]))
    return out


# --------------------------------------------------------------------------- the fit

@dataclass
class Fit:
    """A maximum-likelihood fit: the transformed optimum, its log-likelihood, the Hessian's
    covariance (transformed), parameter names, which parameters stopped at a bound."""

    spec: ModelSpec
    names: tuple[str, ...]
    theta: np.ndarray
    loglike: float
    n_obs: int
    cov: np.ndarray | None = None
    hessian_ok: bool = False
    at_bound: tuple[str, ...] = ()
    evaluations: int = 0
    profile: dict = field(default_factory=dict)  # name -> (lo, hi) transformed, or None
    hessian: np.ndarray | None = None
    free: np.ndarray | None = None  # parameters not at a bound (the Hessian's block)

    @property
    def values(self) -> dict:
        return _full(self.theta, self.names)

    def se(self, name: str) -> float:
        """Standard error of the transformed parameter ``name`` (NaN without a Hessian)."""
        if self.cov is None or name not in self.names:
            return math.nan
        i = self.names.index(name)
        return float(math.sqrt(self.cov[i, i])) if self.cov[i, i] > 0 else math.nan

    @property
    def n_params(self) -> int:
        return len(self.names)

    @property
    def bic(self) -> float:
        return -2.0 * self.loglike + self.n_params * math.log(self.n_obs)


class _Counter:
    def __init__(self, fun):
        self.fun, self.n = fun, 0

    def __call__(self, x):
        self.n += 1
        v = self.fun(x)
        return 1e30 if not math.isfinite(v) else -v


def _optimise(nll, x0, bnds, maxiter=300):
    res = minimize(nll, x0, method="L-BFGS-B", bounds=bnds,
                   options={"maxiter": maxiter, "ftol": 1e-11, "gtol": 1e-6, "eps": 1e-6})
    return res.x, -float(res.fun)


def _grid_start(counter, x0: np.ndarray, names, scale: Scale, bnds) -> np.ndarray:
    """The best of a coarse grid of (K', T') with the other parameters at ``x0`` (one
    likelihood each): the optimiser then starts in the right valley."""
    lv = scale.lv
    iK, iT = names.index("K"), names.index("T")
    best, best_ll = x0, -counter(x0)
    for kp in (0.7, 1.5, 3.0, 6.0):
        for tp in (0.7, 1.5, 3.0, 6.0, 12.0):
            x = x0.copy()
            x[iK], x[iT] = math.log(kp / lv), math.log(tp * lv)
            x = np.clip(x, [b[0] for b in bnds], [b[1] for b in bnds])
            ll = -counter(x)
            if ll > best_ll:
                best, best_ll = x, ll
    return best


def fit(data: StretchData, scale: Scale, spec: ModelSpec = ModelSpec(),
        kt_guesses: list[tuple[float, float]] | None = None, theta0=None) -> Fit:
    """The maximum-likelihood fit of ``spec`` to ``data``.

    With its Hessian covariance and the parameters at a bound.

    Parameters
    ----------
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    scale : Scale
        L [m] and U [m/s] of the stretch (:class:`Scale`).
    spec : ModelSpec
        Which grey box (:class:`ModelSpec`).
    kt_guesses : list of tuple of float or None
        (K', T') pairs to start from, e.g. the vessel's zigzag estimates [-]; the best of
        them and of a coarse (K', T') grid is the start when ``theta0`` is not given.
    theta0 : ndarray or list of ndarray or None
        Start vector(s) of the transformed parameters (a list: the one of highest
        likelihood): log of the physical value (units in :data:`PARAMS`); delta_r [deg] and alpha [s^2/deg^2] as they are.

    Returns
    -------
    Fit
        The fit (fields and units: :class:`Fit`).
    """
    names = free_params(data, spec)
    bnds = bounds(names, data, scale)
    lo = np.array([b[0] for b in bnds])
    hi = np.array([b[1] for b in bnds])
    counter = _Counter(lambda th: loglike(th, data, spec, names))
    if theta0 is not None:
        cands = [np.clip(x, lo, hi) for x in (theta0 if isinstance(theta0, list) else [theta0])]
        x0 = max(cands, key=lambda x: -counter(x))
        if isinstance(theta0, list):
            x0 = _grid_start(counter, x0, names, scale, bnds)
    else:
        cands = [np.clip(x, lo, hi) for x in starts(names, data, scale, spec, kt_guesses)]
        x0 = max(cands, key=lambda x: -counter(x))
        x0 = _grid_start(counter, x0, names, scale, bnds)
    x, ll = _optimise(counter, x0, bnds)
    x2, ll2 = _optimise(counter, x, bnds)  # a restart (L-BFGS-B stops early in flat valleys)
    if ll2 > ll:
        x, ll = x2, ll2
    f = Fit(spec=spec, names=names, theta=x, loglike=ll, n_obs=int(data.y.size))
    span = np.maximum(hi - lo, 1e-12)
    near = (x - lo <= 1e-3 * span) | (hi - x <= 1e-3 * span)
    if spec.norrbin:  # alpha = 0 (no cubic) is an estimate, its upper bound is not
        ia = names.index("alpha")
        near[ia] = hi[ia] - x[ia] <= 1e-3 * span[ia]
    f.at_bound = tuple(n for n, a in zip(names, near) if a)
    free = ~near
    free[[names.index("K"), names.index("T")]] = True
    H = hessian(lambda th: loglike(th, data, spec, names), x, counter)
    f.hessian = H
    f.free = free
    try:
        # parameters at a bound are held there (their rows and columns left out)
        Hf = -H[np.ix_(free, free)]
        ok = bool(np.all(np.isfinite(Hf)) and np.all(np.linalg.eigvalsh(Hf) > 0))
        if ok:
            cov = np.zeros_like(H)
            cov[np.ix_(free, free)] = np.linalg.inv(Hf)
            f.cov = cov
        f.hessian_ok = ok
    except np.linalg.LinAlgError:
        f.cov, f.hessian_ok = None, False
    f.evaluations = counter.n
    return f


def hessian(fun, x: np.ndarray, counter: _Counter | None = None, step: float = 1e-3) -> np.ndarray:
    """Central-difference Hessian of ``fun`` at ``x`` (steps ``step`` in each coordinate).

    Parameters
    ----------
    fun : callable
        The function of a vector (here the log-likelihood, :func:`loglike`).
    x : ndarray
        The point [units of fun's argument].
    counter : _Counter or None
        When given, its count of evaluations is increased by the evaluations made here.
    step : float
        The difference step in each coordinate [units of x].

    Returns
    -------
    ndarray
        The (n, n) Hessian [units of fun per units of x squared].
    """
    n = x.size
    H = np.zeros((n, n))
    f0 = fun(x)
    if counter is not None:
        counter.n += 1
    e = np.eye(n) * step

    def f(z):
        if counter is not None:
            counter.n += 1
        return fun(z)

    fp = [f(x + e[i]) for i in range(n)]
    fm = [f(x - e[i]) for i in range(n)]
    for i in range(n):
        H[i, i] = (fp[i] - 2.0 * f0 + fm[i]) / step ** 2
        for j in range(i + 1, n):
            v = (f(x + e[i] + e[j]) - fp[i] - fp[j] + 2.0 * f0 - fm[i] - fm[j] + f(x - e[i] - e[j])) / (2 * step ** 2)
            H[i, j] = H[j, i] = v
    return H


def _profile_value(f: Fit, i: int, v: float, data: StretchData, steps: int = 3) -> float:
    """The profile log-likelihood at theta_i = v: the other free parameters re-optimised by
    Newton steps with the Hessian block of the optimum (a quasi-Newton with fixed curvature;
    central-difference gradients), started on the Hessian's conditional optimum."""
    names = f.names
    if f.free is None or f.hessian is None:
        raise ValueError("a profile needs the fit's Hessian (Fit.hessian and Fit.free, set by the fit)")
    others = [j for j in np.flatnonzero(f.free) if j != i]
    Hoo = f.hessian[np.ix_(others, others)]
    Hoi = f.hessian[others, i]
    th = f.theta.copy()
    th[i] = v
    th[others] = f.theta[others] - np.linalg.solve(Hoo, Hoi * (v - f.theta[i]))

    def ll(z):
        f.evaluations += 1
        return loglike(z, data, f.spec, names)
    best = ll(th)
    eps = 1e-4
    for _ in range(steps):
        g = np.empty(len(others))
        for k, j in enumerate(others):
            e = np.zeros_like(th)
            e[j] = eps
            g[k] = (ll(th + e) - ll(th - e)) / (2 * eps)
        step = -np.linalg.solve(Hoo, g)
        t = 1.0
        for _ls in range(4):  # backtracking: never accept a lower likelihood
            cand = th.copy()
            cand[others] = th[others] + t * step
            val = ll(cand)
            if val > best:
                th, best = cand, val
                break
            t *= 0.5
        else:
            break
        if float(np.max(np.abs(t * step))) < 1e-5:
            break
    return best


def profile_interval(f: Fit, name: str, data: StretchData, max_iter: int = 3
                     ) -> tuple[float, float] | None:
    """The 95 % profile-likelihood interval of the transformed parameter ``name``.

    The values where 2 (l_max - l_profile) = CHI2_95 (the others re-optimised,
    :func:`_profile_value`), found by secant steps in sqrt(deviance) from the Hessian's
    bounds. Stored in ``f.profile[name]``.

    Parameters
    ----------
    f : Fit
        The fit (:class:`Fit`).
    name : str
        The parameter, one of ``f``'s names.
    data : StretchData
        The stretch (fields and units: :class:`StretchData`).
    max_iter : int
        Secant steps per end.

    Returns
    -------
    tuple of float or None
        (lo, hi) of the transformed parameter: log of the physical value (units in
        :data:`PARAMS`); delta_r [deg] and alpha [s^2/deg^2] as they are. None without a
        Hessian.
    """
    if f.cov is None:
        return None
    i = f.names.index(name)
    se = math.sqrt(f.cov[i, i])
    out = []
    for side in (-1.0, 1.0):
        v = f.theta[i] + side * Z95 * se
        for _ in range(max_iter):
            D = max(2.0 * (f.loglike - _profile_value(f, i, v, data)), 1e-12)
            if abs(D - CHI2_95) < 0.1:
                break
            v = f.theta[i] + (v - f.theta[i]) * math.sqrt(CHI2_95 / D)
        out.append(v)
    f.profile[name] = (out[0], out[1])
    return out[0], out[1]
