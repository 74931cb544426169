"""Effects library: open-loop simulations agree with the closed-loop plants and
reduce to the base model when the effect vanishes (seatrial.physics.effects)."""

import numpy as np
import pytest

from seatrial.physics import cells, gap_model, plants
from seatrial.physics import effects as fx
from seatrial.physics.nomoto import simulate_heading
from seatrial.physics.zigzag import LinearNomoto, simulate_zigzag

K, T = 0.1, 20.0


def _zz(plant, amp=10.0):
    return simulate_zigzag(plant, amp, n_executes=5, dt_out=0.5, dt=0.05, max_half_cycle_s=400)


def test_every_effect_is_described():
    for name, info in fx.EFFECTS.items():
        assert info.name == name and info.explanation and info.signature
        assert info.scope in ("vessel", "trial")
        for p in info.params:
            assert p.unit and p.lower <= p.x0 <= p.upper


@pytest.mark.parametrize("effect, kw, params, extra", [
    ("neutral_rudder", {"delta_r_deg": 1.0}, {"delta_r_deg": 1.0}, {}),
    ("nonlinear_damping", {"alpha": 0.5}, {"alpha_s2_deg2": 0.5}, {}),
    ("second_order", {"T2": 3.0, "T3": 1.5}, {"T2_s": 3.0, "T3_s": 1.5}, {}),
    ("dead_time", {"tau_s": 2.0}, {"tau_s": 2.0}, {}),
    ("heading_drift", {"drift_deg_min": 1.0}, {}, {"drift_deg_min": 1.0}),
    ("wave_yaw", {"amplitude_deg": 0.5, "period_s": 9.0, "phase_deg": 30.0}, {}, {"wave": (0.5, 9.0, 30.0)}),
])
def test_open_loop_reproduces_closed_loop_plant(effect, kw, params, extra):
    z = _zz(plants.make_plant(effect, K, T, **kw))
    psi, _ = fx.simulate_extended(z.t, z.rudder_deg, K, T, params, 0.0, 0.0, **extra)
    psi = psi - psi[0] + z.heading_deg[0]  # both start from the measured heading
    # the open-loop rudder is linear between 0.5 s samples; the plant saw the exact ramps:
    # kinks inside a sample interval cost ~0.01 deg (well below the 0.05 deg logger noise)
    assert np.max(np.abs(psi - z.heading_deg)) < 0.02


def test_speed_loss_plant_and_open_loop():
    plant = plants.SpeedLossPlant(K, T, 8.0, k_u=0.1, T_u_s=60.0)
    z = _zz(plant)
    U = plant.speed_trace(z.t, z.yaw_rate_deg_s)
    assert 7.0 < U.min() < 7.99 and U.max() == pytest.approx(8.0)
    psi, _ = fx.simulate_extended(z.t, z.rudder_deg, K, T, {"exponent": 1.0}, 0.0, 0.0, speed_mps=U)
    assert np.max(np.abs(psi - z.heading_deg)) < 0.02


def test_effects_vanish_to_the_base_model():
    z = _zz(LinearNomoto(K, T))
    base, _ = simulate_heading(z.t, z.rudder_deg, K, T)
    for params in ({"alpha_s2_deg2": 0.0}, {"tau_s": 0.0}, {"T2_s": 2.0, "T3_s": 2.0}):
        psi, _ = fx.simulate_extended(z.t, z.rudder_deg, K, T, params)
        # RK4 at h/T = 0.025 and the 1e-4 split of equal time constants: < 1e-4 deg
        assert np.max(np.abs(psi - base)) < 1e-4
    psi, _ = fx.simulate_norrbin(z.t, z.rudder_deg, K, T, 0.0)
    assert np.max(np.abs(psi - base)) < 1e-4


def test_norrbin_steady_turn():
    # steady state of r + alpha r^3 = K delta (Norrbin 1963)
    t = np.arange(0, 400, 0.5)
    _, r = fx.simulate_norrbin(t, np.full(t.size, 10.0), K, T, 0.5)
    r_ss = r[-1]
    assert r_ss + 0.5 * r_ss ** 3 == pytest.approx(K * 10.0, rel=1e-6)


def test_second_order_dc_gain_and_split():
    K1, Ta, K2, Tb = cells.second_order_split(K, 20.0, 3.0, 1.0)
    assert K1 + K2 == pytest.approx(K)
    t = np.arange(0, 600, 0.5)
    _, r = fx.simulate_second_order(t, np.full(t.size, 5.0), K, 20.0, 3.0, 1.0)
    assert r[-1] == pytest.approx(K * 5.0, rel=1e-6)


def test_unknown_effect_named():
    with pytest.raises(ValueError, match="unknown effect"):
        plants.make_plant("magic", K, T)


def test_etd_cells_exact_linear_and_converged_cubic():
    # the exponential integrator of the gap fit (seatrial.gaps) on cell-constant rudder
    rng = np.random.default_rng(3)
    u = np.repeat(rng.choice([-20.0, 10.0, 20.0], 12), 40)[None, :] + rng.normal(0, 0.05, (1, 480))
    lin, _ = cells.simulate_cells(1.0, u, K, T, 0.1)
    psi, _ = cells.etd_cells(1.0, u, [K], [T], [0.0], [0.1])
    assert np.max(np.abs(psi - lin)) < 1e-9  # alpha = 0: the exact zero-order hold of the cell means
    # sub-steps of 0.5 s = 0.08 of the cubic's time constant T / (3 alpha r^2) at 20 deg rudder
    # (the rule of seatrial.gaps): against its own 32-fold refinement, second-order error
    # < 0.01 deg over 480 s (the logger noise is 0.05 deg)
    coarse, _ = cells.etd_cells(1.0, u, [K], [T], [0.3], [0.1], n_sub=2)
    fine, _ = cells.etd_cells(1.0, u, [K], [T], [0.3], [0.1], n_sub=64)
    assert np.max(np.abs(coarse - fine)) < 0.01
    _, r = cells.etd_cells(1.0, np.full((1, 400), 10.0), [K], [T], [0.5], [0.0])
    assert r[0, -1] + 0.5 * r[0, -1] ** 3 == pytest.approx(K * 10.0, rel=1e-6)  # Norrbin steady turn


def test_spiral_loop_width_is_the_multivalued_range_of_the_steady_turn():
    # independent of the closed form: the rudder range over which n1 r + n3 r^3 = K delta has
    # three real roots r (numpy.roots), scanned on a 0.001 deg grid
    Kc, n1, n3 = 0.1, -0.6, 0.8
    d = np.arange(-10.0, 10.0, 0.001)
    three = [np.sum(np.abs(np.roots([n3, 0.0, n1, -Kc * x]).imag) < 1e-9) == 3 for x in d]
    multi = d[np.asarray(three)]
    assert plants.spiral_loop_half_width(Kc, n1, n3) == pytest.approx(multi.max(), abs=2e-3)
    assert -multi.min() == pytest.approx(multi.max(), abs=2e-3)
    assert plants.spiral_loop_half_width(Kc, 0.5, n3) == 0.0  # a stable ship has no loop


def test_course_unstable_plant_and_the_negated_exponential_integrator_agree():
    # T r' + n1 r + n3 r^3 = K delta with n1 < 0, closed loop (the only way to run it), against the
    # fit's core: etd_cells with K, T, alpha negated after normalising |n1| = 1 (seatrial.gaps)
    n1, n3 = -0.5, 1.0
    plant = plants.CourseUnstablePlant(K, T, n1, n3)
    assert plant.effect == "course_instability"
    z = simulate_zigzag(plant, 10.0, n_executes=5, dt_out=0.5, dt=0.05, max_half_cycle_s=400)
    h = 0.5
    ubar = cells.cell_average(z.t, z.t, z.rudder_deg)[None, :]
    s = abs(n1)
    psi, _ = cells.etd_cells(h, ubar, [-K / s], [-T / s], [-n3 / s], [0.0], n_sub=8)
    # the rudder is linear between the 0.5 s samples for the cell means, exact ramps in the plant
    assert np.max(np.abs(psi[0] + z.heading_deg[0] - z.heading_deg)) < 0.05
    # steady turn on the stable branch at 10 deg: n1 r + n3 r^3 = K delta
    t = np.arange(0, 600, 0.5)
    _, r, _ = plant.run(t, np.full(t.size, 10.0), plant.initial_state(0.0, 0.5))
    assert n1 * r[-1] + n3 * r[-1] ** 3 == pytest.approx(K * 10.0, rel=1e-6)


def test_a_runaway_integrator_copy_is_non_finite_without_a_warning():
    """A course-unstable trial point whose yaw rate runs away (T < 0 with a destabilising cubic) overflows; the
    user's console must not fill with numpy RuntimeWarnings (seen on `seatrial run` of the MMG
    KVLCC2 1:45.7 model archive with 5/1 to 35/5 zigzags), and the rows are non-finite."""
    import warnings

    from seatrial.physics.cells import etd_cells

    ubar = np.full((2, 4000), 10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        psi, r = etd_cells(1.0, ubar, np.array([-0.5, 0.05]), np.array([-2.0, 20.0]),
                           np.array([0.01, 0.01]), np.array([1.0, 0.0]))
    assert not np.isfinite(psi[0, -1]) and np.all(np.isfinite(psi[1]))


# ---- the compiled cell cores (seatrial.physics._cells_fast, issue #14 item 1) -----------------
# The truth is the NumPy path of seatrial.physics.cells (lfilter and the NumPy loop of etd_cells,
# the code before the kernels): the kernels must give the same doubles bit for bit, or the model
# gaps of a fleet would move (the workflow's choices follow least_squares' path, which amplifies
# round-off).


def _cores_available():
    from seatrial.physics import cells

    if cells.compiled_kernels() is None:
        pytest.fail(f"numba is a core dependency; the compiled cell cores are missing: {cells.COMPILED_ERROR}")
    return cells


def test_compiled_first_and_second_order_cores_equal_lfilter_bit_for_bit():
    cells = _cores_available()
    rng = np.random.default_rng(14)
    for _ in range(60):
        R, M = int(rng.integers(1, 12)), int(rng.integers(1, 900))
        u = rng.normal(0.0, 10.0, (R, M))
        Kx, Tx, h = rng.uniform(0.01, 0.5), rng.uniform(1.0, 200.0), float(rng.choice([0.5, 1.0, 4.0]))
        r0 = rng.normal(0.0, 1.0, R)
        for args in [(h, u, Kx, Tx, r0), (h, u, Kx, Tx, 0.0), (h, u, Kx, Tx, r0, np.cumsum(u, axis=-1))]:
            for a, b in zip(cells.simulate_cells(*args, compiled=False), cells.simulate_cells(*args, compiled=True)):
                assert a.shape == b.shape and np.array_equal(a, b)
        T2, T3 = rng.uniform(0.1, 20.0), rng.uniform(0.0, 20.0)
        for a, b in zip(cells.simulate_cells_second_order(h, u, Kx, Tx, T2, T3, r0, compiled=False),
                        cells.simulate_cells_second_order(h, u, Kx, Tx, T2, T3, r0, compiled=True)):
            assert np.array_equal(a, b)
    # leading batch axes and a 1-D input keep their shapes
    u3, r03 = rng.normal(0.0, 5.0, (3, 4, 50)), rng.normal(size=(3, 4))
    for a, b in zip(cells.simulate_cells(1.0, u3, K, T, r03, compiled=False),
                    cells.simulate_cells(1.0, u3, K, T, r03, compiled=True)):
        assert a.shape == b.shape == (3, 4, 51) and np.array_equal(a, b)
    for f in (cells.simulate_cells, lambda *a, **k: cells.simulate_cells_second_order(*a[:4], 3.0, 1.0, *a[4:], **k)):
        for a, b in zip(f(1.0, u3[0, 0], K, T, 0.3, compiled=False), f(1.0, u3[0, 0], K, T, 0.3, compiled=True)):
            assert a.shape == b.shape == (51,) and np.array_equal(a, b)


def test_compiled_exponential_integrator_equals_numpy_bit_for_bit():
    """Every branch of etd_cells (linear, speed gain, cubic with one and with several sub-steps,
    course-unstable copies that overflow to inf/nan) compiled and in NumPy."""
    cells = _cores_available()
    rng = np.random.default_rng(7)
    n_nonfinite = 0
    for it in range(120):
        R, M = int(rng.integers(1, 12)), int(rng.integers(1, 600))
        u = rng.normal(0.0, 10.0, (R, M))
        sgn = -1.0 if it % 3 == 0 else 1.0
        Kb, Tb = sgn * rng.uniform(0.01, 0.5, R), sgn * rng.uniform(1.0, 200.0, R)
        al = sgn * rng.uniform(0.0, 2.0, R) * (it % 5 != 0) * (10.0 if it % 7 == 0 else 1.0)
        g = rng.uniform(0.6, 1.1, (R, M)) if it % 2 else None
        ns = int((1, 1, 2, 5, 16)[it % 5])
        r0 = rng.normal(0.0, 1.0, R)
        a = cells.etd_cells(1.0, u, Kb, Tb, al, r0, g, ns, compiled=False)
        b = cells.etd_cells(1.0, u, Kb, Tb, al, r0, g, ns, compiled=True)
        for x, y in zip(a, b):
            assert np.array_equal(x, y, equal_nan=True)
        n_nonfinite += not np.all(np.isfinite(a[0]))
    # a runaway course-unstable copy next to a stable one (test_a_runaway_integrator_copy_...)
    for ns in (1, 3):
        args = (1.0, np.full((2, 4000), 10.0), np.array([-0.5, 0.05]), np.array([-2.0, 20.0]),
                np.array([0.01, 0.01]), np.array([1.0, 0.0]), None, ns)
        a, b = cells.etd_cells(*args, compiled=False), cells.etd_cells(*args, compiled=True)
        for x, y in zip(a, b):
            assert np.array_equal(x, y, equal_nan=True)
        n_nonfinite += not np.all(np.isfinite(a[0]))
    assert n_nonfinite >= 2  # the overflowing rows were exercised


def test_the_fit_runs_on_the_compiled_cores(monkeypatch):
    """The mechanism of the speed-up: a Problem's simulations go through the kernels (LTI first and
    second order, the cubic and speed-scaled integrator), counted here."""
    cells = _cores_available()
    from seatrial.physics import _cells_fast

    calls = {}
    for name in ("first_order_cells", "second_order_cells", "etd_rate_linear", "etd_rate_cubic1", "etd_rate_cubic",
                 "cell_means"):
        real = getattr(_cells_fast, name)
        monkeypatch.setattr(_cells_fast, name, lambda *a, _r=real, _n=name: calls.__setitem__(_n, calls.get(_n, 0) + 1)
                            or _r(*a))
    rng = np.random.default_rng(2)
    t = np.arange(201.0)
    rud = np.where(np.sin(t / 25.0) > 0, 10.0, -10.0)
    tr = gap_model.Trial("t0", t, np.cumsum(rud) * 0.01, rud[:-1], t, rud, np.zeros(t.size),
                  1.0 - 0.001 * t[:-1], True, t, 10.0, 10.0, 1, 0.0, 0.0, np.array([0]), np.array([1]))
    for effects, key in [((), "first_order_cells"), (("second_order",), "second_order_cells"),
                         (("speed_loss",), "etd_rate_linear"), (("nonlinear_damping",), "etd_rate_cubic1")]:
        prob = gap_model.Problem(gap_model.Spec(effects), [tr], 1.0, sub_frac=10.0)
        p = {"K": 0.1, "T": 20.0, "T2_s": 2.0, "T3_s": 1.0, "exponent": 1.0, "alpha_s2_deg2": 0.01, "r0_0": 0.0}
        prob.simulate([np.array([p[n] for n in prob.tnames])])
        assert calls.get(key, 0) == 1, (effects, calls)
    cells.etd_cells(1.0, rng.normal(size=(2, 30)), [K, K], [T, T], [0.3, 0.3], [0.0, 0.0], n_sub=4)
    assert calls.get("etd_rate_cubic") == 1
    prob = gap_model.Problem(gap_model.Spec(("dead_time",)), [tr], 1.0)
    prob.simulate([np.array([0.1, 20.0, 0.7])])  # a new delay: the rudder's cell means at t - tau
    assert prob.tnames == ["K", "T", "tau_s"] and calls.get("cell_means") == 1


def test_compiled_cell_average_equals_numpy_interp_bit_for_bit():
    """cell_average's kernel against numpy.interp and the NumPy lines (ties and repeated instants in
    the log, nodes on samples, delays, nodes past both ends); a log whose instants go back falls back."""
    cells = _cores_available()
    rng = np.random.default_rng(5)
    for it in range(150):
        nr = int(rng.integers(2, 3000))
        dt = rng.uniform(0.05, 0.5)
        tr = np.cumsum(rng.uniform(0.2, 1.8, nr) * dt) - dt
        if it % 4 == 0:
            tr = np.round(tr, 1)  # nodes on samples, repeated instants
        tr = np.maximum.accumulate(tr)
        x = rng.normal(0.0, 10.0, nr)
        h = float(rng.choice([0.5, 1.0, 2.0, 4.0]))
        tn = np.arange(int(max(tr[-1], h) / h) + (5 if it % 7 == 0 else 1)) * h
        for tau in (0.0, 0.2, rng.uniform(0.0, 5.0), tr[min(3, nr - 1)]):
            a = cells.cell_average(tn, tr, x, tau, compiled=False)
            assert np.array_equal(a, cells.cell_average(tn, tr, x, tau, compiled=True), equal_nan=True)
    tr, x = np.array([0.0, 1.0, 0.5, 2.0, 3.0]), np.arange(5.0)
    assert np.array_equal(cells.cell_average(np.arange(4.0), tr, x, 0.3, compiled=False),
                          cells.cell_average(np.arange(4.0), tr, x, 0.3, compiled=True))


def test_speed_scaling_without_its_reference_speed_is_named():
    """simulate_norrbin's speed scaling divides by speed_ref_mps: without it the error names the
    argument (it was a TypeError from float(None)); the callers that default U0 = U(t0) still run."""
    t = np.arange(0.0, 50.0, 0.5)
    rud = np.full(t.size, 10.0)
    speed = np.full(t.size, 7.0)
    with pytest.raises(ValueError, match="speed_ref_mps"):
        fx.simulate_norrbin(t, rud, K, T, 0.0, speed_mps=speed, exponent=1.0)
    psi, _ = fx.simulate_speed_loss(t, rud, speed, K, T)  # U0 = U(t0): constant speed, K and T as given
    assert np.allclose(psi, simulate_heading(t, rud, K, T)[0], atol=1e-6)


def test_speed_loss_problem_without_the_trials_speed_is_named():
    """A speed_loss Problem needs every trial's speed per cell: a trial without it (speed_cells None)
    is named in a ValueError (it was a TypeError from None[-1])."""

    t = np.arange(201.0)
    rud = np.where(np.sin(t / 25.0) > 0, 10.0, -10.0)
    tr = gap_model.Trial("no-speed", t, np.cumsum(rud) * 0.01, rud[:-1], t, rud, np.zeros(t.size),
                  None, False, t, 10.0, 10.0, 1, 0.0, 0.0, np.array([0]), np.array([1]))
    with pytest.raises(ValueError, match="no-speed.*speed_loss"):
        gap_model.Problem(gap_model.Spec(("speed_loss",)), [tr], 1.0)
    assert gap_model.Problem(gap_model.Spec(()), [tr], 1.0).tnames == ["K", "T"]  # the speed is needed by speed_loss only


def test_make_plant_builds_every_effect_but_the_wind():
    """``plants.PLANT_EFFECTS`` (make_plant's error message) is the effects' list: every effect
    of ``effects.EFFECTS`` but the wind (WindPlant, from the weather), and the base."""
    from seatrial.physics.effects import EFFECT_NAMES
    from seatrial.physics.plants import PLANT_EFFECTS, make_plant

    assert set(PLANT_EFFECTS) == {"base"} | (set(EFFECT_NAMES) - {"wind"})
    with pytest.raises(ValueError, match="known: base, neutral_rudder"):
        make_plant("no_such_effect", 0.1, 10.0)
