"""Hasegawa's criterion physics: Table 1 reproduction, closed forms against simulation, LQR optimality."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_are

from seatrial.physics import hasegawa as hg
from seatrial.physics import units

G = units.G

# Hasegawa (1980) Table 1 (OCR read as docs/conventions.md §7): model particulars and derivatives
# (x 1e-3 in the table), the full-scale length of §3.4, and the paper's lambda2, lambda3 (§3.4).
# X'rr signs as printed (A negative, B and C positive: "sometimes change even their signs", §3.2).
TABLE1 = {
    "A": dict(L=4.000, B=0.571, d=0.229, CB=0.700, Fn=0.200, my=11.40e-3, xvr=-1.95e-3,
              xvv=-2.56e-3, xrr=-0.802e-3, ruu=0.796e-3, L_ship=150.0, lam2=388.0, lam3=2853.0),
    "B": dict(L=3.000, B=0.467, d=0.181, CB=0.810, Fn=0.163, my=13.16e-3, xvr=-1.88e-3,
              xvv=-2.73e-3, xrr=0.673e-3, ruu=0.978e-3, L_ship=276.0, lam2=485.0, lam3=2342.0),
    "C": dict(L=4.000, B=0.800, d=0.253, CB=0.827, Fn=0.137, my=15.98e-3, xvr=-1.92e-3,
              xvv=None, xrr=2.03e-3, ruu=1.35e-3, L_ship=350.0, lam2=607.0, lam3=2460.0),
}


def _lambda3(m):
    """lambda3 of a Table 1 model at full scale (ITTC-1957 2-D scaling at equal Fn, docs/conventions.md §7)."""
    mp = hg.nondimensional_mass(m["L"], m["B"], m["d"], m["CB"])
    rrr = hg.resistance_rr(mp, m["my"], m["xvr"], m["xvv"], m["xrr"])
    s_l2 = hg.mumford_wetted_surface(m["L"], m["B"], m["d"], m["CB"]) / m["L"] ** 2
    sc = hg.scale_r_uu(m["ruu"], m["L"], m["L_ship"], m["Fn"], s_l2, hg.NU_BASIN, hg.NU_SEA, 0.0)
    return hg.weighting_factors(sc.r_uu_ship, 0.0, rrr, "constant_speed").lambda3, sc


# REGRESSION VALUES: our own outputs for Table 1's inputs, with the scaling of docs/conventions.md
# §7 (equal Fn, ITTC-1957 C_F, 2-D method, nu 1.14e-6 basin / 1.19e-6 sea, C_A = 0, Mumford S),
# tabulated in docs/hasegawa.md §2. They are not published numbers: they pin the implementation
# (a change of the scaling shows up here at 0.5 %); the paper's values beside them are what the
# implementation is judged against, with the tolerances explained at each test.
REGRESSION_CLARKE_MY = {"A": 12.10e-3, "B": 13.85e-3, "C": 15.26e-3}   # Clarke's -Y'vdot
REGRESSION_LAMBDA3 = {"A": 2947.0, "B": 3429.0, "C": 2241.0}
REGRESSION_LAMBDA2_A = 392.5
REGRESSION_RTOL = 0.005
# Hasegawa (1980) §3.4: the paper's lambda3 (also in TABLE1 as lam3) and lambda2 of model A
PAPER_LAMBDA3 = {name: m["lam3"] for name, m in TABLE1.items()}  # A 2853, B 2342, C 2460
PAPER_LAMBDA2_A = TABLE1["A"]["lam2"]                             # 388


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_clarke_added_mass_within_7_percent_of_table1(name):
    """Clarke's -Y'vdot (regression 12.10e-3 / 13.85e-3 / 15.26e-3) against Table 1's measured
    11.40e-3 / 13.16e-3 / 15.98e-3: +6.2 %, +5.2 %, -4.5 % (docs/hasegawa.md §2). 7 %: Clarke's
    regression itself scatters by several percent against captive tests."""
    m = TABLE1[name]
    my = hg.clarke_added_mass(m["L"], m["B"], m["d"], m["CB"])
    assert my == pytest.approx(REGRESSION_CLARKE_MY[name], rel=REGRESSION_RTOL)  # regression
    assert my == pytest.approx(m["my"], rel=0.07)                                # paper


# Tolerance to the paper's lambda3: the paper does not state its scaling (friction line, C_A,
# viscosity, wetted surface), and lambda3 = 100 R'rr/R'uu moves with the ship's R'uu: the
# correlation allowance alone, C_A from 0 to 0.4e-3, lowers lambda3 by 17-20 % (A 2947 -> 2455,
# C 2241 -> 1928, computed with scale_r_uu). So agreement to the paper is not decidable better
# than that; the tolerances are the observed difference rounded up (A +3.3 % -> 5 %, C -8.9 % ->
# 10 %): they fail a change that moves us away from the paper, the regression values any change.
PAPER_LAMBDA3_RTOL = {"A": 0.05, "C": 0.10}


@pytest.mark.parametrize("name", ["A", "C"])
def test_lambda3_models_a_and_c_against_the_paper(name):
    # Table 1 inputs -> lambda3 (eq. 24 with phase term 1)
    lam3, _ = _lambda3(TABLE1[name])
    assert lam3 == pytest.approx(REGRESSION_LAMBDA3[name], rel=REGRESSION_RTOL)           # regression
    assert lam3 == pytest.approx(PAPER_LAMBDA3[name], rel=PAPER_LAMBDA3_RTOL[name])       # paper


def test_lambda3_model_b_documented_mismatch():
    # Model B is a documented mismatch (docs/hasegawa.md §2), not fudged: 3429 (regression)
    # against the paper's 2342 (+46 %). Its model C_T is only 6 % above the ITTC-1957 C_F (a
    # form factor of 0.06 for a C_B = 0.81 tanker is implausible), so Table 1's R'uu for model B
    # looks garbled. No scaling choice closes a 46 % gap: the test asserts the mismatch.
    lam3, sc = _lambda3(TABLE1["B"])
    assert lam3 == pytest.approx(REGRESSION_LAMBDA3["B"], rel=REGRESSION_RTOL)  # regression
    assert lam3 / PAPER_LAMBDA3["B"] - 1 > 0.40                                  # paper: mismatch
    assert sc.c_t_model / sc.c_f_model == pytest.approx(1.06, abs=0.01)


def test_fujii_f_alpha_reproduces_table1():
    # Table 1: Lambda = 2.17 -> f_alpha 3.01 (A), 1.40 -> 2.35 (B); eq. 14.
    assert hg.fujii_f_alpha(2.17) == pytest.approx(3.01, abs=0.005)
    assert hg.fujii_f_alpha(1.40) == pytest.approx(2.35, abs=0.005)


def test_lambda2_model_a():
    # lambda2 = 100 R'dd/R'uu (eq. 24). Table 1 column A: 1-w = 0.665, eps = 0.868, kappa = 0.675,
    # K_T = 0.209, J = 0.741, f_alpha = 3.01. Table 1 gives no rudder area: with the customary
    # A_R = L d / 60 our lambda2 is within 3 % of the paper's 388 (§3.4); the paper's value
    # implies A_R = L d / 60.7. Models B and C: their kappa..1-w rows are scrambled by the OCR.
    m = TABLE1["A"]
    _, sc = _lambda3(m)
    L = m["L_ship"]
    d = m["d"] * L / m["L"]
    rdd = hg.resistance_dd(L * d / 60.0, L, 1 - 0.665, 0.868, 0.675, 0.209 / 0.741 ** 2, 3.01)
    lam2 = hg.weighting_factors(sc.r_uu_ship, rdd, 0.0, "constant_speed").lambda2
    assert lam2 == pytest.approx(REGRESSION_LAMBDA2_A, rel=REGRESSION_RTOL)  # regression (392)
    # paper 388: +1.2 %; 3 % because the rudder area is assumed (L d / 60, not in Table 1)
    assert lam2 == pytest.approx(PAPER_LAMBDA2_A, rel=0.03)


def test_xvr_estimate_matches_cb_rule():
    # (X'vr - Y'vdot)/(-Y'vdot) = C_B when X'vr is missing (paper §3.2).
    got = hg.resistance_rr(0.01, 0.012, None, None, None, block_coefficient=0.7)
    assert got == pytest.approx(0.5 * (0.01 + 0.7 * 0.012))


def test_weighting_factors_lambda1_and_bad_constraint():
    assert hg.weighting_factors(1e-3, 1e-3, 1e-2, "on_schedule").lambda1 == 150.0
    with pytest.raises(ValueError, match="constraint"):
        hg.weighting_factors(1e-3, 1e-3, 1e-2, "fast")


# ---------------------------------------------------------------------------
# Closed forms against a time-domain simulation
# ---------------------------------------------------------------------------

K, T, L, U = 0.08, 45.0, 150.0, 7.67  # a model-A-like cargo ship (K' = 1.6, T' = 2.3)
WEIGHTS = hg.weighting_factors(0.4033e-3, 1.60e-3, 11.89e-3, "constant_speed")  # model A: R'uu, R'dd, R'rr (docs/hasegawa.md §2)
DIST = hg.YawDisturbance(sigma_deg=1.0, tau_s=30.0)


def _simulate_J(gains, seed, n_ships=800, duration_s=3000.0, burn_s=1000.0, h=0.2):
    """Monte Carlo J: n_ships independent records, digital autopilot at step h, exact plant steps.

    The plant (psi, r) is stepped exactly (matrix exponential, input held over the step); the
    disturbance delta_w by its exact AR(1) form. Independent of the Lyapunov solution.
    """
    rng = np.random.default_rng(seed)
    kp, kd, kw = gains
    A = np.array([[0.0, 1.0], [0.0, -1.0 / T]])
    Bc = np.array([[0.0], [K / T]])
    M = expm(np.block([[A, Bc], [np.zeros((1, 3))]]) * h)
    Ad, Bd = M[:2, :2], M[:2, 2]
    sigma = np.deg2rad(DIST.sigma_deg)
    a = np.exp(-h / DIST.tau_s)
    q = sigma * np.sqrt(1 - a * a)
    x = np.zeros((2, n_ships))
    w = sigma * rng.standard_normal(n_ships)
    n_burn, n_run = int(burn_s / h), int(duration_s / h)
    s_psi = s_r = s_d = 0.0
    for k in range(n_burn + n_run):
        delta = -kp * x[0] - kd * x[1] - kw * w
        if k >= n_burn:
            s_psi += np.mean(x[0] ** 2)
            s_r += np.mean(x[1] ** 2)
            s_d += np.mean(delta ** 2)
        x = Ad @ x + np.outer(Bd, delta + w)
        w = a * w + q * rng.standard_normal(n_ships)
    s_psi, s_r, s_d = s_psi / n_run, s_r / n_run, s_d / n_run
    return WEIGHTS.lambda1 * s_psi + WEIGHTS.lambda2 * s_d + WEIGHTS.lambda3 * (L / U) ** 2 * s_r


def test_closed_form_pd_matches_simulation():
    kp, kd = hg.default_pd_gains(K, T)
    closed = hg.predicted_criterion_pd(K, T, kp, kd, WEIGHTS, L, U, DIST)
    sim = _simulate_J((kp, kd, 0.0), seed=1)
    assert sim == pytest.approx(closed.J, rel=0.03)  # Monte Carlo scatter ~1 %, sample-and-hold < 1 %


def test_closed_form_lqr_matches_simulation():
    opt = hg.lqr_autopilot(K, T, WEIGHTS, L, U, DIST)
    sim = _simulate_J((opt.kp, opt.kd, opt.kw), seed=2)
    assert sim == pytest.approx(opt.J, rel=0.03)


def test_lqr_cost_equals_are_trace_and_two_state_gains():
    opt = hg.lqr_autopilot(K, T, WEIGHTS, L, U, DIST)
    assert opt.J == pytest.approx(hg.lqr_cost_trace(K, T, WEIGHTS, L, U, DIST), rel=1e-8)
    # kp, kd equal the two-state Nomoto LQR (delta_w is exogenous)
    A = np.array([[0.0, 1.0], [0.0, -1.0 / T]])
    B = np.array([[0.0], [K / T]])
    S = solve_continuous_are(A, B, np.diag([WEIGHTS.lambda1, WEIGHTS.lambda3 * (L / U) ** 2]),
                             np.array([[WEIGHTS.lambda2]]))
    k2 = (B.T @ S / WEIGHTS.lambda2).ravel()
    np.testing.assert_allclose([opt.kp, opt.kd], k2, rtol=1e-8)


def test_lqr_gains_beat_every_perturbation():
    opt = hg.lqr_autopilot(K, T, WEIGHTS, L, U, DIST)
    base = np.array([opt.kp, opt.kd, opt.kw])
    rng = np.random.default_rng(3)
    factors = [np.diag(1 + s * np.eye(3)[i]) for i in range(3) for s in (-0.3, -0.1, 0.1, 0.3)]
    factors += [np.diag(f) for f in np.exp(0.3 * rng.standard_normal((20, 3)))]
    for f in factors:
        g = f @ base
        p = hg._closed_loop(K, T, g, WEIGHTS, L, U, DIST)
        assert p.J > opt.J
    # and a PD autopilot (no feed-forward) is never better, e.g. the fleet default
    kp, kd = hg.default_pd_gains(K, T)
    assert hg.predicted_criterion_pd(K, T, kp, kd, WEIGHTS, L, U, DIST).J > opt.J


def test_predicted_J_scales_with_sigma_squared_and_checks_inputs():
    kp, kd = hg.default_pd_gains(K, T)
    j1 = hg.predicted_criterion_pd(K, T, kp, kd, WEIGHTS, L, U, hg.YawDisturbance(1.0, 30.0)).J
    j2 = hg.predicted_criterion_pd(K, T, kp, kd, WEIGHTS, L, U, hg.YawDisturbance(2.0, 30.0)).J
    assert j2 == pytest.approx(4 * j1, rel=1e-9)
    with pytest.raises(ValueError, match="Parameter `T`"):
        hg.predicted_criterion_pd(K, -5.0, kp, kd, WEIGHTS, L, U)
    with pytest.raises(ValueError, match="tau_s"):
        hg.YawDisturbance(1.0, 0.0)


def test_criterion_terms_and_wave_filter():
    t = np.arange(0.0, 600.0, 0.5)
    slow = np.sin(2 * np.pi * 0.01 * t)
    wave = 0.5 * np.sin(2 * np.pi * 0.15 * t)
    out = hg.wave_filter_yaw_rate(slow + wave, 0.5)
    inner = slice(200, -200)  # away from the record ends
    np.testing.assert_allclose(out[inner], slow[inner], atol=0.01)  # wave yaw removed, steering kept
    c = hg.criterion(np.full(4, 0.1), np.full(4, 0.2), np.full(4, 0.3), 50, 400, 3000)
    assert (c.J_course, c.J_rudder, c.J_rate) == pytest.approx((0.5, 16.0, 270.0))
    assert c.J == pytest.approx(286.5)
