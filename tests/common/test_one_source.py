"""One source for each fact (issue #11 item 4): the constants, tables and helpers that
several modules need are defined once, and the committed sample archive still
regenerates byte for byte."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from seatrial import criterion
from seatrial.common.rows import finite_or_none, row_value
from seatrial.physics import hasegawa as hg
from seatrial.physics import plants, units
from seatrial.physics.grid import resample, uniform_grid
from seatrial.physics.zigzag import LinearNomoto, simulate_zigzag
from seatrial.sim import rawwriters, sample_archive, simulate

REPO = Path(__file__).resolve().parents[2]


def test_units_are_the_defined_values():
    # 1 international nautical mile = 1852 m exactly (BIPM SI Brochure, 9th ed., Table 8);
    # standard gravity g_n = 9.80665 m/s^2 exactly (3rd CGPM 1901; ISO 80000-3)
    assert units.KNOT == 1852.0 / 3600.0
    assert units.G == 9.80665
    from seatrial import vessel
    assert vessel.KNOT is units.KNOT and hg.G_ACC is units.G


def test_default_autopilot_gains_give_the_stated_damping():
    # The one default autopilot (criterion's vessel scope, the simulated course keeping):
    # closed loop T psi'' + (1 + K kd) psi' + K kp psi = 0; its poles' damping ratio
    # -Re(p)/|p| (pole algebra, independent of the closed form in the code) is zeta.
    K, T = 0.06, 45.0
    kp, kd = hg.default_pd_gains(K, T)
    assert kp == hg.DEFAULT_KP == 1.5
    p = np.roots([T, 1.0 + K * kd, K * kp])
    assert -p[0].real / abs(p[0]) == pytest.approx(hg.DEFAULT_ZETA, rel=1e-12)
    assert not hasattr(simulate, "default_autopilot_gains")
    assert (criterion.CriterionConfig().fleet_kp, criterion.CriterionConfig().fleet_zeta) == (
        hg.DEFAULT_KP, hg.DEFAULT_ZETA)


def test_hasegawa_table1_is_typed_once():
    # Hasegawa (1980) Table 1 (OCR reading, docs/conventions.md §7): C_B and eps of models A, B, C
    assert sample_archive.TABLE1 is hg.TABLE1
    assert criterion.TABLE1_CB_EPSILON == ((0.700, 0.868), (0.810, 1.408), (0.827, 1.759))
    assert criterion.KAPPA_ESTIMATE == 0.675
    assert hg.TABLE1["A"]["m_y"] == 11.40 and hg.TABLE1["C"]["x_vv"] is None


def test_simulate_holds_no_rawwriters_shim():
    for name in ("write_nmea_bare", "write_nmea_iso", "write_bridgelog_eu", "_iso", "DECIMALS"):
        assert hasattr(rawwriters, name)
        assert not hasattr(simulate, name), name
    assert not hasattr(simulate, "make_plant")


@pytest.mark.parametrize("effect, params, direct", [
    ("second_order", {"T1": 40.0, "T2": 6.0, "T3": 3.0}, lambda K, dr: plants.SecondOrderPlant(K, 40.0, 6.0, 3.0, dr)),
    ("dead_time", {"tau_s": 2.0}, lambda K, dr: plants.DeadTimePlant(K, 35.0, 2.0, dr)),
    ("heading_drift", {"drift_deg_min": 0.2}, lambda K, dr: plants.HeadingDriftPlant(K, 35.0, 0.2, dr)),
])
def test_fleet_plant_is_the_effects_plant(effect, params, direct):
    # the fleet's plants are seatrial.physics.plants' plants (forward model), not a second copy
    K, T, dr = 0.05, 35.0, 0.4
    a = simulate.fleet_plant(K, T, dr, effect, params, 7.0)
    b = direct(K, dr)
    assert type(a) is type(b)
    za, zb = (simulate_zigzag(p, 10.0, n_executes=3, dt_out=1.0, dt=0.05) for p in (a, b))
    np.testing.assert_array_equal(za.heading_deg, zb.heading_deg)
    assert simulate.fleet_plant(K, T, dr) == LinearNomoto(K=K, T=T, delta_r_deg=dr)
    with pytest.raises(ValueError, match="unknown effect"):
        simulate.fleet_plant(K, T, dr, "magic")


def test_uniform_grid_and_resample():
    g = uniform_grid(10.0, 11.0, 0.1)
    assert g.size == 11 and g[0] == 10.0 and g[-1] == pytest.approx(11.0, abs=1e-12)
    t = np.array([0.0, 1.0, 3.0, 4.0])
    y = np.array([0.0, np.nan, 3.0, 4.0])
    np.testing.assert_allclose(resample(np.array([0.0, 1.5, 2.0, 4.0]), t, y), [0.0, 1.5, 2.0, 4.0])
    assert np.isnan(resample(g, t, np.array([np.nan, np.nan, 1.0, np.nan]))).all()


def test_row_values_are_sql_ready():
    assert finite_or_none(np.float64("nan")) is None and finite_or_none(math.inf) is None
    assert finite_or_none(None) is None and finite_or_none(np.float32(2.5)) == 2.5
    v = row_value(np.int64(3))
    assert v == 3 and type(v) is int
    assert row_value(np.bool_(True)) is True and row_value("x") == "x" and row_value(None) is None
    assert row_value(np.float64("nan")) is None and type(row_value(np.float64(1.0))) is float


def test_sample_archive_regenerates_byte_identical(tmp_path):
    # sample_trials/ is committed; G_FLEET (9.81, not units.G) is what it was generated with
    assert simulate.G_FLEET == 9.81
    sample_archive.generate(tmp_path)
    committed = sorted(p.relative_to(REPO / "sample_trials") for p in (REPO / "sample_trials").rglob("*")
                       if p.is_file())
    made = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert made == committed
    for rel in committed:
        assert (tmp_path / rel).read_bytes() == (REPO / "sample_trials" / rel).read_bytes(), rel
