"""The rules that turn a converged estimate into one that is not ok (seatrial.plausibility) and the
unit check of the measured speed (seatrial.physics.speed.unit_mismatch), on rows and numbers
built here; each rule's data check is exercised in tests/run/test_records.py.

Truths: the documented accuracies (docs/journee_accuracy.md), the unit factors (1 kn = 1852/3600
m/s), and issue #26 item 5's probe (SOG in m/s under sog_kn: 3.95 m/s measured, 7.67 nominal)."""

from __future__ import annotations

import pytest

from seatrial import plausibility as pl
from seatrial.physics.speed import unit_mismatch
from seatrial.physics.units import KNOT as KNOT_MPS


def _row(method, K, T, status="ok"):
    return {"method": method, "K": K, "T": T, "status": status, "reason": None, "K_prime": 2.0, "T_prime": 2.0,
            "flags": None}


def test_the_quick_method_beyond_its_documented_accuracy_is_not_ok():
    rows = [_row("journee_quick", 0.05, 4.0 * 40.0), _row("exact_match", 0.05, 40.0), _row("output_error", 0.05, 40.2)]
    why = pl.methods_disagree(rows)
    assert set(why) == {"journee_quick"} and "documented accuracy" in why["journee_quick"]
    ok = [_row("journee_quick", 0.055, 1.6 * 40.0), _row("exact_match", 0.05, 40.0), _row("output_error", 0.05, 40.1)]
    assert pl.methods_disagree(ok) == {}  # 10 % in K, 60 % in T: within 20 % / 70 %


def test_the_exact_methods_apart_beyond_their_spread_are_both_not_ok():
    rows = [_row("journee_quick", 0.05, 40.0), _row("exact_match", 0.05, 30.0), _row("output_error", 0.05, 60.0)]
    why = pl.methods_disagree(rows)
    assert set(why) == {"exact_match", "output_error", "journee_quick"}
    assert "not one" in why["exact_match"]


def test_demote_clears_the_values_and_keeps_the_reason():
    r = pl.demote(_row("output_error", 0.05, 40.0), "implausible: x")
    assert r["status"] == "implausible" and r["reason"] == "implausible: x" and r["K"] is None and r["T"] is None
    failed = _row("exact_match", None, None, status="failed")
    assert pl.demote(failed, "y") is failed


def test_the_probe_of_issue_26_speed_in_m_s_under_a_knots_header():
    nominal = 7.67
    measured = 7.67 * KNOT_MPS  # read as knots
    why = unit_mismatch(measured, nominal, typical_mps=measured * 1.01)
    assert why is not None and "m/s logged as kn" in why
    # knots read as m/s, km/h read as m/s
    assert "kn logged as m/s" in unit_mismatch(nominal / KNOT_MPS, nominal)
    assert "km/h logged as m/s" in unit_mismatch(nominal * 3.6, nominal)


@pytest.mark.parametrize("measured, typical, positions", [
    (7.4, 7.5, None),                    # a real approach a little below the nominal speed
    (0.165, 0.37, None),                 # the pond model accelerating: its approach alone at 0.53x
    (7.67 * KNOT_MPS, 3.9, 7.67 * KNOT_MPS * 1.05),  # positions confirm the logged speed
])
def test_no_unit_flag_where_the_speed_is_no_unit_mistake(measured, typical, positions):
    nominal = 7.67 if measured > 1 else 0.309
    assert unit_mismatch(measured, nominal, positions, typical_mps=typical) is None
