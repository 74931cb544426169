"""MMG 3-DOF manoeuvring model of KVLCC2: an independent nonlinear forward model.

The standard MMG method of Yasukawa & Yoshimura (2015), "Introduction of MMG
standard method for ship maneuvering predictions", J. Mar. Sci. Technol.
20:37-52 (cited below as Y&Y), with the KVLCC2 coefficients of its tables
(Table 1 principal particulars, Table 3 hydrodynamic coefficients). The paper's
body was not available to this work (only its introduction): table and equation
numbers are as recalled, not verified; every value is the one on which at least two
independent public implementations agree (docs/mmg.md lists them, with the
disagreements and the choice made). It shares no
physics with seatrial.physics.nomoto / zigzag / effects: hull, propeller and
rudder forces, surge-sway-yaw coupling and the speed loss in turns all come out
of the force model, nothing is a Nomoto index.

Coordinates and signs (Y&Y §2.1, Fig. 1): body axes at midship, x forward,
y to starboard, z down; earth axes x0 north, y0 east. Heading psi [rad] from
north, clockwise (this project's heading, in radians inside). u [m/s] surge,
v_m [m/s] sway at midship (+ to starboard), r [rad/s] yaw rate = dpsi/dt
(+ bow to starboard). Drift angle beta = atan2(-v_m, u). Rudder delta [rad]:
Y&Y's sign makes a positive delta give a negative rudder side force Y_R and a
positive yaw moment N_R (x_R + a_H x_H < 0), i.e. a turn to starboard, which
is the project's convention (rudder + = bow to starboard): no conversion.
Checked by tests/physics/test_mmg.py::test_positive_rudder_turns_to_starboard.

Units: SI inside (m, s, kg, N, rad); the drivers in seatrial.sim.mmg_trials
convert to degrees at their edge.

Equations (Y&Y §2):
* motion around midship (Y&Y Eq. 4)
    (m + m_x) u' - (m + m_y) v_m r - x_G m r^2 = X
    (m + m_y) v_m' + x_G m r' + (m + m_x) u r  = Y
    (I_zG + x_G^2 m + J_z) r' + x_G m (v_m' + u r) = N_m
  with X = X_H + X_R + X_P, Y = Y_H + Y_R, N_m = N_H + N_R;
* hull (Y&Y §2.3): X_H = 1/2 rho L d U^2 X'_H(v', r'),
  X'_H = -R'_0 + X'_vv v'^2 + X'_vr v' r' + X'_rr r'^2 + X'_vvvv v'^4,
  Y'_H = Y'_v v' + Y'_r r' + Y'_vvv v'^3 + Y'_vvr v'^2 r' + Y'_vrr v' r'^2 + Y'_rrr r'^3,
  N'_H likewise (N_H = 1/2 rho L^2 d U^2 N'_H), v' = v_m/U, r' = r L/U;
* propeller (Y&Y §2.4): X_P = (1 - t_P) rho n_P^2 D_P^4 K_T(J_P),
  K_T = k0 + k1 J_P + k2 J_P^2, J_P = u (1 - w_P) / (n_P D_P),
  (1 - w_P)/(1 - w_P0) = 1 + (1 - exp(-C1 |beta_P|)) (C2 - 1), beta_P = beta - x'_P r',
  C2 = 1.6 for beta_P > 0, 1.1 otherwise;
* rudder (Y&Y §2.5): X_R = -(1 - t_R) F_N sin(delta),
  Y_R = -(1 + a_H) F_N cos(delta), N_R = -(x_R + a_H x_H) F_N cos(delta),
  F_N = 1/2 rho A_R U_R^2 f_alpha sin(alpha_R), alpha_R = delta - atan2(v_R, u_R),
  u_R = eps u (1 - w_P) sqrt(eta {1 + kappa (sqrt(1 + 8 K_T/(pi J_P^2)) - 1)}^2 + 1 - eta),
  v_R = U gamma_R beta_R, beta_R = beta - l'_R r' (gamma_R by the sign of beta_R).

Steering gear: the rudder moves at most ``rate`` [rad/s] towards its command
(IMO MSC.137(76): 2.32 deg/s at full scale; Froude-scaled: x sqrt(lambda) on a
model). Within one integration step the gear rate is held, so the rudder is
exactly piecewise linear (the same gear as seatrial.physics.zigzag).

Froude scaling: every coefficient is nondimensional, so a model of scale
1/lambda (lengths / lambda, volume / lambda^3, speed / sqrt(lambda)) behaves
like the ship with time / sqrt(lambda); :meth:`MMGShip.scaled` builds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["BLOCK_COEFFICIENT", "DESIGN_SPEED_KN", "KVLCC2", "KempfZigzag", "MMGRun", "MMGShip", "accelerations",
           "hull_forces", "kempf_controller", "propeller_force", "propeller_revolution", "rudder_forces", "scalar_rhs",
           "simulate", "turning_indices"]

DESIGN_SPEED_KN = 15.5  # KVLCC2 design speed (Y&Y Table 1; SIMMAN 2008)


@dataclass(frozen=True)
class MMGShip:
    """Principal particulars [SI] and the nondimensional MMG coefficients of one ship.

    Primes (') are the nondimensional values of Y&Y (forces / (1/2 rho L d U^2),
    moments / (1/2 rho L^2 d U^2), masses / (1/2 rho L^2 d), inertia / (1/2 rho L^4 d)).
    """

    name: str
    L: float  # length between perpendiculars [m]
    B: float  # breadth [m]
    d: float  # draught [m]
    volume: float  # displacement volume [m^3]
    x_G: float  # longitudinal centre of gravity from midship, + forward [m]
    D_P: float  # propeller diameter [m]
    H_R: float  # rudder span [m]
    A_R: float  # rudder profile area [m^2]
    rho: float = 1025.0  # water density [kg/m^3]
    scale_ratio: float = 1.0  # lambda: full-scale length / this length
    # added masses (Y&Y Table 3)
    m_x: float = 0.022
    m_y: float = 0.223
    J_z: float = 0.011
    # hull (Y&Y Table 3)
    R_0: float = 0.022
    X_vv: float = -0.040
    X_vr: float = 0.002
    X_rr: float = 0.011
    X_vvvv: float = 0.771
    Y_v: float = -0.315
    Y_r: float = 0.083
    Y_vvv: float = -1.607
    Y_vvr: float = 0.379
    Y_vrr: float = -0.391
    Y_rrr: float = 0.008
    N_v: float = -0.137
    N_r: float = -0.049
    N_vvv: float = -0.030
    N_vvr: float = -0.294
    N_vrr: float = 0.055
    N_rrr: float = -0.013
    # propeller (Y&Y Table 3; C1, C2 of the wake model: Y&Y §2.4)
    t_P: float = 0.220
    w_P0: float = 0.40
    k0: float = 0.2931
    k1: float = -0.2753
    k2: float = -0.1385
    x_P: float = -0.48  # x'_P, propeller position / L
    C1: float = 2.0
    C2_pos: float = 1.6  # beta_P > 0
    C2_neg: float = 1.1  # beta_P <= 0
    # rudder (Y&Y Table 3)
    t_R: float = 0.387
    a_H: float = 0.312
    x_H: float = -0.464  # x'_H
    x_R: float = -0.5  # x'_R
    gamma_R_neg: float = 0.395  # beta_R < 0
    gamma_R_pos: float = 0.640  # beta_R > 0
    l_R: float = -0.710  # l'_R
    epsilon: float = 1.09
    kappa: float = 0.50
    f_alpha: float = 2.747

    @property
    def mass(self) -> float:
        """Displacement mass m = rho * volume [kg]."""
        return self.rho * self.volume

    @property
    def I_zG(self) -> float:
        """Yaw moment of inertia about G [kg m^2]: m (0.25 L)^2 (Y&Y §4, radius of gyration 0.25 L)."""
        return self.mass * (0.25 * self.L) ** 2

    @property
    def eta(self) -> float:
        """D_P / H_R [-]."""
        return self.D_P / self.H_R

    def scaled(self, scale_ratio: float) -> "MMGShip":
        """The Froude-scaled model of this ship at 1/``scale_ratio`` (relative to this one)."""
        lam = float(scale_ratio)
        if not lam > 0:
            raise ValueError(f"Parameter `scale_ratio`: must be > 0, got {scale_ratio}")
        return replace(self, L=self.L / lam, B=self.B / lam, d=self.d / lam, volume=self.volume / lam ** 3,
                       x_G=self.x_G / lam, D_P=self.D_P / lam, H_R=self.H_R / lam, A_R=self.A_R / lam ** 2,
                       scale_ratio=self.scale_ratio * lam)


# KVLCC2 at full scale (Y&Y Table 1): L 320 m, B 58 m, d 20.8 m, displacement 312,600 m^3,
# x_G 11.2 m, C_b 0.810, D_P 9.86 m, H_R 15.80 m, A_R 112.5 m^2. The 1/45.7 model (L7,
# the SIMMAN/MARIN scale) is KVLCC2.scaled(45.7): 7.00 m, 1.27 m, 0.455 m, 3.28 m^3.
KVLCC2 = MMGShip(name="KVLCC2", L=320.0, B=58.0, d=20.8, volume=312_600.0, x_G=11.2, D_P=9.86,
                 H_R=15.80, A_R=112.5)
BLOCK_COEFFICIENT = 0.810  # KVLCC2 (Y&Y Table 1)


class _Np:
    sqrt, exp, sin, cos, atan2 = np.sqrt, np.exp, np.sin, np.cos, np.arctan2


class _Math:
    sqrt, exp, sin, cos, atan2 = math.sqrt, math.exp, math.sin, math.cos, math.atan2


def _fn(*xs):
    """numpy for arrays, math for plain floats (the closed loop is scalar and must be fast)."""
    return _Np if any(isinstance(x, np.ndarray) for x in xs) else _Math


def hull_forces(ship: MMGShip, u, vm, r):
    """Hull forces X_H, Y_H and moment N_H about midship (Y&Y §2.3).

    Floats or arrays (broadcast).

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    u : float or ndarray
        Surge velocity [m/s].
    vm : float or ndarray
        Sway velocity at midship, + to starboard [m/s].
    r : float or ndarray
        Yaw rate, + bow to starboard [rad/s].

    Returns
    -------
    X : float or ndarray
        Surge force X_H [N].
    Y : float or ndarray
        Sway force Y_H [N].
    N : float or ndarray
        Yaw moment N_H about midship [N m].
    """
    f = _fn(u, vm, r)
    U2 = u * u + vm * vm
    U = f.sqrt(U2)
    v = vm / U
    rp = r * ship.L / U
    q = 0.5 * ship.rho * ship.L * ship.d * U2
    X = q * (-ship.R_0 + ship.X_vv * v * v + ship.X_vr * v * rp + ship.X_rr * rp * rp + ship.X_vvvv * v ** 4)
    Y = q * (ship.Y_v * v + ship.Y_r * rp + ship.Y_vvv * v ** 3 + ship.Y_vvr * v * v * rp
             + ship.Y_vrr * v * rp * rp + ship.Y_rrr * rp ** 3)
    N = q * ship.L * (ship.N_v * v + ship.N_r * rp + ship.N_vvv * v ** 3 + ship.N_vvr * v * v * rp
                      + ship.N_vrr * v * rp * rp + ship.N_rrr * rp ** 3)
    return X, Y, N


def _propeller(ship: MMGShip, u, vm, r, n_P, f):
    """(1 - w_P, J_P, K_T, X_P) of Y&Y §2.4 (see the module docstring)."""
    U = f.sqrt(u * u + vm * vm)
    beta = f.atan2(-vm, u)
    beta_P = beta - ship.x_P * r * ship.L / U
    C2 = ship.C2_neg + (ship.C2_pos - ship.C2_neg) * (beta_P > 0)
    one_w = (1.0 - ship.w_P0) * (1.0 + (1.0 - f.exp(-ship.C1 * abs(beta_P))) * (C2 - 1.0))
    J = u * one_w / (n_P * ship.D_P)
    K_T = ship.k0 + ship.k1 * J + ship.k2 * J * J
    X_P = (1.0 - ship.t_P) * ship.rho * n_P * n_P * ship.D_P ** 4 * K_T
    return one_w, J, K_T, X_P


def propeller_force(ship: MMGShip, u, vm, r, n_P):
    """Propeller surge force X_P at revolutions n_P (Y&Y §2.4).

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    u : float or ndarray
        Surge velocity [m/s].
    vm : float or ndarray
        Sway velocity at midship, + to starboard [m/s].
    r : float or ndarray
        Yaw rate, + bow to starboard [rad/s].
    n_P : float or ndarray
        Propeller revolutions [1/s].

    Returns
    -------
    float or ndarray
        Propeller surge force X_P [N].
    """
    return _propeller(ship, u, vm, r, n_P, _fn(u, vm, r, n_P))[3]


def rudder_forces(ship: MMGShip, u, vm, r, delta, n_P):
    """Rudder forces X_R, Y_R and moment N_R about midship (Y&Y §2.5).

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    u : float or ndarray
        Surge velocity [m/s].
    vm : float or ndarray
        Sway velocity at midship, + to starboard [m/s].
    r : float or ndarray
        Yaw rate, + bow to starboard [rad/s].
    delta : float or ndarray
        Rudder angle, + = bow to starboard (positive N_R) [rad].
    n_P : float or ndarray
        Propeller revolutions [1/s].

    Returns
    -------
    X_R : float or ndarray
        Surge force [N].
    Y_R : float or ndarray
        Sway force [N].
    N_R : float or ndarray
        Yaw moment about midship [N m].
    """
    f = _fn(u, vm, r, delta, n_P)
    one_w, J, K_T, _ = _propeller(ship, u, vm, r, n_P, f)
    return _rudder(ship, u, vm, r, delta, one_w, J, K_T, f)


def _rudder(ship, u, vm, r, delta, one_w, J, K_T, f):
    U = f.sqrt(u * u + vm * vm)
    beta = f.atan2(-vm, u)
    rp = r * ship.L / U
    eta, kap = ship.eta, ship.kappa
    u_R = ship.epsilon * u * one_w * f.sqrt(
        eta * (1.0 + kap * (f.sqrt(1.0 + 8.0 * K_T / (math.pi * J * J)) - 1.0)) ** 2 + (1.0 - eta))
    beta_R = beta - ship.l_R * rp
    gamma_R = ship.gamma_R_neg + (ship.gamma_R_pos - ship.gamma_R_neg) * (beta_R > 0)
    v_R = U * gamma_R * beta_R
    alpha_R = delta - f.atan2(v_R, u_R)
    F_N = 0.5 * ship.rho * ship.A_R * (u_R * u_R + v_R * v_R) * ship.f_alpha * f.sin(alpha_R)
    cd = f.cos(delta)
    X_R = -(1.0 - ship.t_R) * F_N * f.sin(delta)
    Y_R = -(1.0 + ship.a_H) * F_N * cd
    N_R = -(ship.x_R + ship.a_H * ship.x_H) * ship.L * F_N * cd
    return X_R, Y_R, N_R


def accelerations(ship: MMGShip, u, vm, r, delta, n_P):
    """The accelerations from Y&Y Eq. 4 (module docstring).

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    u : float or ndarray
        Surge velocity [m/s].
    vm : float or ndarray
        Sway velocity at midship, + to starboard [m/s].
    r : float or ndarray
        Yaw rate, + bow to starboard [rad/s].
    delta : float or ndarray
        Rudder angle, + = bow to starboard (positive N_R) [rad].
    n_P : float or ndarray
        Propeller revolutions [1/s].

    Returns
    -------
    du : float or ndarray
        du/dt [m/s^2].
    dv : float or ndarray
        dv_m/dt [m/s^2].
    dr : float or ndarray
        dr/dt [rad/s^2].
    """
    f = _fn(u, vm, r, delta, n_P)
    XH, YH, NH = hull_forces(ship, u, vm, r)
    one_w, J, K_T, XP = _propeller(ship, u, vm, r, n_P, f)
    XR, YR, NR = _rudder(ship, u, vm, r, delta, one_w, J, K_T, f)
    q2 = 0.5 * ship.rho * ship.L ** 2 * ship.d
    m, xG = ship.mass, ship.x_G
    mx, my, Jz = ship.m_x * q2, ship.m_y * q2, ship.J_z * q2 * ship.L ** 2
    du = (XH + XR + XP + (m + my) * vm * r + xG * m * r * r) / (m + mx)
    # [m+my, xG m; xG m, IzG + xG^2 m + Jz] [v'; r'] = [Y - (m+mx) u r; N - xG m u r]
    a11, a12, a22 = m + my, xG * m, ship.I_zG + xG * xG * m + Jz
    b1 = YH + YR - (m + mx) * u * r
    b2 = NH + NR - xG * m * u * r
    det = a11 * a22 - a12 * a12
    dv = (a22 * b1 - a12 * b2) / det
    dr = (a11 * b2 - a12 * b1) / det
    return du, dv, dr


def propeller_revolution(ship: MMGShip, u0: float) -> float:
    """n_P at which the straight run at u0 is steady: X_H(u0, 0, 0) + X_P = 0.

    At v = r = delta = 0 the wake is w_P0 and X_R = 0, so the surge balance is the
    quadratic (1 - t_P) rho D^4 (k0 n^2 + k1 (u_a/D) n + k2 (u_a/D)^2) = R_0' 1/2 rho L d u0^2
    in n, u_a = u0 (1 - w_P0); its positive root.

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    u0 : float
        Approach speed, > 0 [m/s].

    Returns
    -------
    float
        Propeller revolutions n_P [1/s].
    """
    if not u0 > 0:
        raise ValueError(f"Parameter `u0`: the approach speed must be > 0, got {u0}")
    R = 0.5 * ship.rho * ship.L * ship.d * u0 * u0 * ship.R_0
    c = R / ((1.0 - ship.t_P) * ship.rho * ship.D_P ** 4)
    a_ = u0 * (1.0 - ship.w_P0) / ship.D_P
    # k0 n^2 + k1 a n + (k2 a^2 - c) = 0
    disc = (ship.k1 * a_) ** 2 - 4.0 * ship.k0 * (ship.k2 * a_ * a_ - c)
    return float((-ship.k1 * a_ + math.sqrt(disc)) / (2.0 * ship.k0))


@dataclass(frozen=True)
class MMGRun:
    """A simulated run on the output grid.

    t [s]; u, vm [m/s]; r [rad/s]; psi [rad] (unwrapped, from north clockwise);
    x, y [m] midship position north / east of the start; delta [rad] actual rudder;
    delta_cmd [rad] ordered rudder; n_P [1/s]; execute_times_s, trigger_times_s [s].
    """

    t: np.ndarray
    u: np.ndarray
    vm: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    x: np.ndarray
    y: np.ndarray
    delta: np.ndarray
    delta_cmd: np.ndarray
    n_P: float
    execute_times_s: np.ndarray
    trigger_times_s: np.ndarray

    @property
    def speed(self) -> np.ndarray:
        """Speed through water U = sqrt(u^2 + v_m^2) [m/s] (no current: also over ground)."""
        return np.hypot(self.u, self.vm)

    @property
    def course(self) -> np.ndarray:
        """Course over ground of midship [rad] (heading minus drift angle)."""
        return self.psi + np.arctan2(self.vm, self.u)


def scalar_rhs(ship: MMGShip, n_P: float):
    """The state derivative as one fused scalar function (the closed loop's hot path).

    The same equations as :func:`accelerations` (tests/physics/test_mmg.py checks they agree to
    rounding) plus the kinematics x' = u cos psi - v_m sin psi (north),
    y' = u sin psi + v_m cos psi (east), psi' = r.
    Constants are folded once; only ``math`` on floats inside (about 3 us per call).

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    n_P : float
        Propeller revolutions, constant [1/s].

    Returns
    -------
    callable
        rhs(u, vm, r, psi, delta) -> (du, dvm, dr, dpsi, dx, dy): floats in SI units
        ([m/s], [m/s], [rad/s], [rad], [rad] in; [m/s^2], [m/s^2], [rad/s^2], [rad/s],
        [m/s], [m/s] out).
    """
    sh = ship
    sqrt, exp, sin, cos, atan2 = math.sqrt, math.exp, math.sin, math.cos, math.atan2
    L, rho = sh.L, sh.rho
    qf = 0.5 * rho * L * sh.d
    q2 = qf * L
    m, xG = sh.mass, sh.x_G
    mx, my, Jz = sh.m_x * q2, sh.m_y * q2, sh.J_z * q2 * L * L
    a11, a12, a22 = m + my, xG * m, sh.I_zG + xG * xG * m + Jz
    det = a11 * a22 - a12 * a12
    mmx, mmy = m + mx, m + my
    R0, Xvv, Xvr, Xrr, Xvvvv = sh.R_0, sh.X_vv, sh.X_vr, sh.X_rr, sh.X_vvvv
    Yv, Yr, Yvvv, Yvvr, Yvrr, Yrrr = sh.Y_v, sh.Y_r, sh.Y_vvv, sh.Y_vvr, sh.Y_vrr, sh.Y_rrr
    Nv, Nr, Nvvv, Nvvr, Nvrr, Nrrr = sh.N_v, sh.N_r, sh.N_vvv, sh.N_vvr, sh.N_vrr, sh.N_rrr
    xP, C1, C2p, C2n, one_w0 = sh.x_P, sh.C1, sh.C2_pos, sh.C2_neg, 1.0 - sh.w_P0
    nD = n_P * sh.D_P
    thrust = (1.0 - sh.t_P) * rho * n_P * n_P * sh.D_P ** 4
    k0, k1, k2 = sh.k0, sh.k1, sh.k2
    eta, kap, eps, lR, gpos, gneg = sh.eta, sh.kappa, sh.epsilon, sh.l_R, sh.gamma_R_pos, sh.gamma_R_neg
    fN = 0.5 * rho * sh.A_R * sh.f_alpha
    cX, cY, cN = -(1.0 - sh.t_R), -(1.0 + sh.a_H), -(sh.x_R + sh.a_H * sh.x_H) * L

    def rhs(u, vm, r, psi, delta):
        U2 = u * u + vm * vm
        U = sqrt(U2)
        v = vm / U
        rp = r * L / U
        beta = atan2(-vm, u)
        q = qf * U2
        vv, rr = v * v, rp * rp
        XH = q * (-R0 + Xvv * vv + Xvr * v * rp + Xrr * rr + Xvvvv * vv * vv)
        YH = q * (Yv * v + Yr * rp + Yvvv * vv * v + Yvvr * vv * rp + Yvrr * v * rr + Yrrr * rr * rp)
        NH = q * L * (Nv * v + Nr * rp + Nvvv * vv * v + Nvvr * vv * rp + Nvrr * v * rr + Nrrr * rr * rp)
        bP = beta - xP * rp
        one_w = one_w0 * (1.0 + (1.0 - exp(-C1 * abs(bP))) * ((C2p if bP > 0 else C2n) - 1.0))
        J = u * one_w / nD
        KT = k0 + k1 * J + k2 * J * J
        XP = thrust * KT
        uR = eps * u * one_w * sqrt(eta * (1.0 + kap * (sqrt(1.0 + 8.0 * KT / (math.pi * J * J)) - 1.0)) ** 2
                                    + (1.0 - eta))
        bR = beta - lR * rp
        vR = U * (gpos if bR > 0 else gneg) * bR
        FN = fN * (uR * uR + vR * vR) * sin(delta - atan2(vR, uR))
        cd = cos(delta)
        b1 = YH + cY * FN * cd - mmx * u * r
        b2 = NH + cN * FN * cd - a12 * u * r
        c, s_ = cos(psi), sin(psi)
        return ((XH + cX * FN * sin(delta) + XP + mmy * vm * r + a12 * r * r) / mmx,
                (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det, r,
                u * c - vm * s_, u * s_ + vm * c)
    return rhs


def _rk4(rhs, s, delta, dd, h):
    """One RK4 step of the 6 states with the rudder delta + dd (t - t0) (exact linear gear)."""
    u, vm, r, psi, x, y = s
    k1 = rhs(u, vm, r, psi, delta)
    hh = 0.5 * h
    dm = delta + hh * dd
    k2 = rhs(u + hh * k1[0], vm + hh * k1[1], r + hh * k1[2], psi + hh * k1[3], dm)
    k3 = rhs(u + hh * k2[0], vm + hh * k2[1], r + hh * k2[2], psi + hh * k2[3], dm)
    k4 = rhs(u + h * k3[0], vm + h * k3[1], r + h * k3[2], psi + h * k3[3], delta + h * dd)
    h6 = h / 6.0
    return tuple(a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))


def simulate(ship: MMGShip, *, u0: float, duration_s: float, dt_out: float, controller,
             rudder_rate_rad_s: float, psi0: float = 0.0, n_P: float | None = None,
             h_max: float | None = None, state0: tuple | None = None, delta0: float = 0.0,
             cmd0: float | None = None) -> MMGRun:
    """Fixed-step RK4 of the state (u, v_m, r, psi, x, y, delta) from a straight run at u0.

    A controller with ``locate(t0, psi0, t1, psi1, cmd)`` (returning (t_event, new_cmd)
    or None) has its events found inside a step: the step is split there, so a trigger is
    executed at the instant the heading passes it, not on the step grid. The gear moves the
    rudder at ``rudder_rate_rad_s`` towards the command; a step is also split where the
    rudder arrives, so the rudder is exactly the rate-limited piecewise-linear one.
    Steps: ``m`` per output interval ``dt_out``, h = dt_out / m <= ``h_max``.

    Parameters
    ----------
    ship : MMGShip
        The ship (particulars [SI] and coefficients: :class:`MMGShip`).
    u0 : float
        Approach speed [m/s]; with ``state0`` it sets only the default n_P.
    duration_s : float
        Duration of the run, > 0 [s].
    dt_out : float
        Output interval, > 0 [s].
    controller : callable
        controller(t, psi, delta_cmd) -> delta_cmd [rad], asked at every step start (closed
        loop, e.g. :class:`KempfZigzag`).
    rudder_rate_rad_s : float
        Steering gear rate [rad/s].
    psi0 : float
        Initial heading [rad].
    n_P : float or None
        Propeller revolutions; default :func:`propeller_revolution` at u0 (constant, as in
        Y&Y's tests) [1/s].
    h_max : float or None
        Longest step; default 0.2 s at full scale, Froude-scaled: 0.2 s * sqrt(L / 320 m) [s].
    state0 : tuple or None
        (u, v_m, r, psi, x, y) [m/s, m/s, rad/s, rad, m, m] to start from instead of the
        straight run (a run continued from another's last state, seatrial.sim.trial_day).
    delta0 : float
        Initial rudder angle [rad].
    cmd0 : float or None
        Initial rudder command; default ``delta0``: a rudder at rest [rad].

    Returns
    -------
    MMGRun
        The run on the output grid (fields and units: :class:`MMGRun`).
    """
    if not (dt_out > 0 and duration_s > 0):
        raise ValueError(f"Parameters `dt_out`, `duration_s`: must be > 0, got {dt_out}, {duration_s}")
    n_P = propeller_revolution(ship, u0) if n_P is None else float(n_P)
    h_max = 0.2 * math.sqrt(ship.L / 320.0) if h_max is None else h_max
    m = max(1, int(math.ceil(dt_out / h_max - 1e-9)))
    h = dt_out / m
    n_out = int(math.floor(duration_s / dt_out + 1e-9)) + 1
    rhs = scalar_rhs(ship, n_P)
    locate = getattr(controller, "locate", None)
    rate = float(rudder_rate_rad_s)
    out = np.empty((n_out, 8))
    s = (float(u0), 0.0, 0.0, float(psi0), 0.0, 0.0) if state0 is None else tuple(float(v) for v in state0)
    if len(s) != 6:
        raise ValueError(f"Parameter `state0`: (u, v_m, r, psi, x, y), got {len(s)} values")
    delta = float(delta0)
    cmd = delta if cmd0 is None else float(cmd0)
    out[0] = s + (delta, cmd)
    execs, trigs = [], []

    def order(t, new):
        nonlocal cmd
        if new != cmd:
            if cmd != 0.0:
                trigs.append(t)
            execs.append(t)
            cmd = new

    def advance(s, delta, t, hs):
        """Integrate over [t, t + hs] with the command fixed, splitting where the rudder arrives."""
        while hs > 0.0:
            gap = cmd - delta
            if gap == 0.0:
                return _rk4(rhs, s, delta, 0.0, hs), delta
            dd = rate if gap > 0 else -rate
            ha = abs(gap) / rate
            if ha >= hs:
                return _rk4(rhs, s, delta, dd, hs), delta + dd * hs
            s = _rk4(rhs, s, delta, dd, ha)
            delta, t, hs = cmd, t + ha, hs - ha
        return s, delta

    for i in range(1, n_out):
        for j in range(m):
            t = (i - 1) * dt_out + j * h
            order(t, controller(t, s[3], cmd))
            s1, d1 = advance(s, delta, t, h)
            if locate is not None:
                ev = locate(t, s[3], t + h, s1[3], cmd)
                if ev is not None and t < ev[0] < t + h:
                    te, new = ev
                    sa, da = advance(s, delta, t, te - t)
                    order(te, new)
                    s1, d1 = advance(sa, da, te, t + h - te)
            s, delta = s1, d1
        out[i] = s + (delta, cmd)
    t_out = np.arange(n_out) * dt_out
    return MMGRun(t=t_out, u=out[:, 0], vm=out[:, 1], r=out[:, 2], psi=out[:, 3], x=out[:, 4],
                  y=out[:, 5], delta=out[:, 6], delta_cmd=out[:, 7], n_P=n_P,
                  execute_times_s=np.asarray(execs, dtype=float), trigger_times_s=np.asarray(trigs, dtype=float))


@dataclass(frozen=True)
class KempfZigzag:
    """Kempf's zigzag rule (IMO MSC.137(76) §5.3.3, no helmsman delay): rudder 0 until
    ``execute_s`` [s], then ``first_side * rudder_rad``; reversed when the heading deviation
    psi - psi0 [rad] passes the trigger on the side the rudder is turning the ship to.
    A controller for :func:`simulate` (``__call__`` and ``locate``)."""

    rudder_rad: float
    trigger_rad: float
    first_side: int
    psi0: float
    execute_s: float

    def __post_init__(self):
        if self.first_side not in (1, -1):
            raise ValueError(f"Parameter `first_side`: +1 (starboard) or -1 (port), got {self.first_side}")

    def __call__(self, t, psi, cmd):
        if t < self.execute_s:
            return 0.0
        if cmd == 0.0:
            return self.first_side * self.rudder_rad
        dev = psi - self.psi0
        if cmd > 0 and dev >= self.trigger_rad:
            return -self.rudder_rad
        if cmd < 0 and dev <= -self.trigger_rad:
            return self.rudder_rad
        return cmd

    def locate(self, t0, psi_0, t1, psi_1, cmd):
        """The next order inside (t0, t1): (instant [s], command [rad]) or None (heading linear in the step)."""
        if cmd == 0.0:
            return (self.execute_s, self.first_side * self.rudder_rad) if t0 < self.execute_s < t1 else None
        d0, d1 = psi_0 - self.psi0, psi_1 - self.psi0
        lim = self.trigger_rad if cmd > 0 else -self.trigger_rad
        if (cmd > 0 and d0 < lim <= d1) or (cmd < 0 and d0 > lim >= d1):
            return t0 + (lim - d0) / (d1 - d0) * (t1 - t0), -cmd
        return None


def kempf_controller(rudder_rad: float, trigger_rad: float, first_side: int, psi0: float,
                     execute_s: float) -> KempfZigzag:
    """:class:`KempfZigzag` (kept as a function for callers that build controllers by name).

    Parameters
    ----------
    rudder_rad : float
        Rudder angle of the zigzag [rad].
    trigger_rad : float
        Heading deviation that reverses the rudder [rad].
    first_side : int
        +1 starboard or -1 port first.
    psi0 : float
        Reference heading [rad].
    execute_s : float
        Time of the first execute [s].

    Returns
    -------
    KempfZigzag
        The controller (fields: :class:`KempfZigzag`).
    """
    return KempfZigzag(rudder_rad, trigger_rad, int(first_side), psi0, execute_s)


def turning_indices(run: MMGRun) -> dict:
    """Advance, transfer (at 90 deg heading change) and tactical diameter (at 180 deg).

    Measured from midship at the first execute (IMO MSC.137(76) §4.1), linear
    interpolation between samples. Also the steady speed ratio U/U0 after 360 deg
    (or at the end).

    Parameters
    ----------
    run : MMGRun
        A simulated turning circle (:func:`simulate`).

    Returns
    -------
    dict
        ``advance_m``, ``transfer_m``, ``tactical_diameter_m`` [m] (NaN where the heading
        change is not reached) and ``speed_ratio`` [-].
    """
    if run.execute_times_s.size == 0:
        raise ValueError("Parameter `run`: no rudder execute in this run")
    i0 = int(np.searchsorted(run.t, run.execute_times_s[0]))
    p0 = run.psi[i0]
    side = 1.0 if run.delta_cmd[-1] > 0 else -1.0
    turned = side * (run.psi - p0)
    c, s = math.cos(p0), math.sin(p0)
    along = (run.x - run.x[i0]) * c + (run.y - run.y[i0]) * s
    across = side * (-(run.x - run.x[i0]) * s + (run.y - run.y[i0]) * c)

    def at(angle, arr):
        j = int(np.argmax(turned >= angle))
        if turned[j] < angle:
            return float("nan")
        w = (angle - turned[j - 1]) / (turned[j] - turned[j - 1])
        return float(arr[j - 1] + w * (arr[j] - arr[j - 1]))
    U = run.speed
    j360 = int(np.argmax(turned >= 2 * math.pi)) if (turned >= 2 * math.pi).any() else U.size - 1
    return {"advance_m": at(math.pi / 2, along), "transfer_m": at(math.pi / 2, across),
            "tactical_diameter_m": at(math.pi, across), "speed_ratio": float(U[j360] / U[0])}
